//! The hub between a run and the browsers watching it: the messages of the
//! last frames, kept for a page that connects late, and one bounded queue
//! per connected page.
//!
//! `Hub::publish` never blocks: it hands each client its message with
//! `try_send`, and a client whose queue is full misses it and is marked
//! behind. The client's own thread, once it can write again, catches up
//! from the kept frames ([`Hub::catch_up`]) instead of from the messages it
//! missed, so a stalled page costs the run one failed `try_send` a message
//! and no memory beyond its queue.

use crate::output::event::{event_line, Event, Stage};
use crate::types::Point;
use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

/// One message of the event stream: a JSON object, shared by every client,
/// and its place in the order of publication.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// 1 for the first message published, 2 for the next, ... (0 for the
    /// `hello` that opens a page's stream).
    pub seq: u64,
    /// The JSON object.
    pub json: Arc<str>,
}

/// How much a hub keeps and queues.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HubLimits {
    /// Frames whose messages are kept for pages that connect or catch up
    /// later (the newest ones); the page's frame slider spans at most these.
    pub keep_frames: usize,
    /// Messages queued for one client before it misses messages and has to
    /// catch up.
    pub client_queue: usize,
    /// Pages connected at once; more are refused (HTTP 503).
    pub max_clients: usize,
    /// Points of a frame sent to the page (an even subsample).
    pub points: usize,
}

/// Frames kept by default: a few hundred, as a page's slider needs, at
/// about 100 kB of messages each.
pub const KEEP_FRAMES: usize = 300;
/// A client's queue by default: a few seconds of a run's messages (about
/// four a frame).
pub const CLIENT_QUEUE: usize = 256;
/// Pages at once by default.
pub const MAX_CLIENTS: usize = 16;
/// Points a frame sends by default: enough to see the body's shape, few
/// enough for a browser to draw hundreds of frames.
pub const LIVE_POINTS: usize = 3000;

impl Default for HubLimits {
    fn default() -> Self {
        HubLimits {
            keep_frames: KEEP_FRAMES,
            client_queue: CLIENT_QUEUE,
            max_clients: MAX_CLIENTS,
            points: LIVE_POINTS,
        }
    }
}

/// The kept messages of one frame: its points and the newest message of
/// each kind.
#[derive(Debug, Default)]
struct FrameMessages {
    points: Option<Message>,
    initial: Option<Message>,
    forward: Option<Message>,
    last: Option<Message>,
}

impl FrameMessages {
    fn iter(&self) -> impl Iterator<Item = &Message> {
        [&self.points, &self.initial, &self.forward, &self.last]
            .into_iter()
            .flatten()
    }
}

/// Which slot of a frame a message fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Points,
    Initial,
    Forward,
    /// The frame's final skeleton or its error: the last word on it.
    Last,
}

struct Client {
    tx: Sender<Message>,
    /// Shared with the client's [`Subscription`].
    behind: Arc<AtomicBool>,
}

impl Client {
    /// Whether the client's [`Subscription`] still exists (its thread has
    /// not ended).
    fn connected(&self) -> bool {
        Arc::strong_count(&self.behind) > 1
    }
}

#[derive(Default)]
struct State {
    /// The last message's `seq`.
    seq: u64,
    frames: BTreeMap<usize, FrameMessages>,
    summary: Option<Message>,
    clients: Vec<Client>,
    closed: bool,
    stats: HubStats,
}

/// What a hub has done, for the end of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HubStats {
    /// Pages that subscribed.
    pub pages: usize,
    /// Messages a page missed because its queue was full.
    pub dropped: u64,
    /// Catch-ups of pages that had missed messages.
    pub catch_ups: u64,
}

/// What a client gets when it subscribes: the kept messages, then its
/// queue of new ones.
pub struct Subscription {
    /// The kept messages, oldest frame first.
    pub snapshot: Vec<Message>,
    /// New messages, in the order they were published.
    pub queue: Receiver<Message>,
    /// Set when the client missed a message (its queue was full).
    pub behind: Arc<AtomicBool>,
}

/// The shared state between a run (publishing) and the live view's clients
/// (subscribing). Cheap to share: put it in an [`Arc`].
pub struct Hub {
    limits: HubLimits,
    state: Mutex<State>,
    /// The clock of the messages' `t`.
    start: Instant,
    /// This hub's run, as `hello` tells it: a page that reconnects to
    /// another run starts afresh.
    run: u64,
    /// Whether it replays a finished run (`skelstream view`), published all
    /// at once: its `t` are not the run's times, and the page shows no
    /// rate or latency.
    replay: bool,
}

impl Hub {
    /// An empty hub for a run as it goes.
    pub fn new(limits: HubLimits) -> Self {
        Hub {
            replay: false,
            limits,
            state: Mutex::new(State::default()),
            start: Instant::now(),
            run: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
        }
    }

    /// An empty hub for the replay of a finished run ([`Hub::new`]
    /// otherwise).
    pub fn new_replay(limits: HubLimits) -> Self {
        Hub {
            replay: true,
            ..Hub::new(limits)
        }
    }

    /// The state, also after a thread panicked while holding it (every
    /// update leaves it whole).
    fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Seconds since the hub was made, as a message's `t`.
    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Publishes a run's event: kept (a skeleton as its frame's newest of
    /// its stage, an error as the frame's last word, the summary) and sent
    /// to every client. The message is the event's JSON as on stdout with
    /// one field more, `t`: when it was published, in seconds since the
    /// hub was made (a page measures rates and latencies with it, also of
    /// frames it receives late).
    pub fn publish_event(&self, event: &Event) {
        if let Ok(line) = event_line(event) {
            self.publish_event_line(event, &line);
        }
    }

    /// [`Hub::publish_event`] with the event's line as [`event_line`] made
    /// it (the writer of the event stream has it already).
    pub fn publish_event_line(&self, event: &Event, line: &[u8]) {
        let json = String::from_utf8_lossy(line);
        let Some(json) = json.trim_end().strip_suffix('}') else {
            return;
        };
        let json = format!(r#"{json},"t":{:.4}}}"#, self.now());
        let (frame, slot) = match event {
            Event::Skeleton(s) => (
                Some(s.frame),
                match s.stage {
                    Stage::Initial => Slot::Initial,
                    Stage::Forward => Slot::Forward,
                    Stage::Final => Slot::Last,
                },
            ),
            Event::Error(e) => (Some(e.frame), Slot::Last),
            Event::Summary(_) => (None, Slot::Last),
        };
        self.publish(frame, slot, json);
    }

    /// Publishes a frame's points as it arrives, `{"type":"points",
    /// "frame":N,"t":T,"points":[[x,y,z],…]}`: an even subsample of at
    /// most [`HubLimits::points`], in single precision (a picture needs no
    /// more); `t` as in [`Hub::publish_event`].
    pub fn publish_points(&self, frame: usize, points: &[Point]) {
        let message = points_message(frame, self.now(), points, self.limits.points);
        self.publish(Some(frame), Slot::Points, message);
    }

    fn publish(&self, frame: Option<usize>, slot: Slot, json: String) {
        let mut state = self.state();
        if state.closed {
            return;
        }
        state.seq += 1;
        let message = Message {
            seq: state.seq,
            json: json.into(),
        };
        match frame {
            Some(f) => {
                let kept = state.frames.entry(f).or_default();
                let at = match slot {
                    Slot::Points => &mut kept.points,
                    Slot::Initial => &mut kept.initial,
                    Slot::Forward => &mut kept.forward,
                    Slot::Last => &mut kept.last,
                };
                *at = Some(message.clone());
                while state.frames.len() > self.limits.keep_frames.max(1) {
                    state.frames.pop_first();
                }
            }
            None => state.summary = Some(message.clone()),
        }
        let mut dropped = 0;
        state.clients.retain(|c| {
            c.connected()
                && match c.tx.try_send(message.clone()) {
                    Ok(()) => true,
                    Err(TrySendError::Full(_)) => {
                        c.behind.store(true, Ordering::SeqCst);
                        dropped += 1;
                        true
                    }
                    Err(TrySendError::Disconnected(_)) => false,
                }
        });
        state.stats.dropped += dropped;
    }

    /// Subscribes a client: the kept messages and a queue of the new ones,
    /// taken together so that none is missed or sent twice. `None` when
    /// [`HubLimits::max_clients`] are connected or the hub is closed.
    pub fn subscribe(&self) -> Option<Subscription> {
        let mut state = self.state();
        state.clients.retain(Client::connected);
        if state.closed || state.clients.len() >= self.limits.max_clients {
            return None;
        }
        let (tx, queue) = bounded(self.limits.client_queue.max(1));
        let behind = Arc::new(AtomicBool::new(false));
        state.stats.pages += 1;
        state.clients.push(Client {
            tx,
            behind: behind.clone(),
        });
        Some(Subscription {
            snapshot: snapshot(&state, &self.limits, self.run, self.replay),
            queue,
            behind,
        })
    }

    /// Catches a client up after it missed messages: empties its queue and
    /// returns in its place the kept messages published after `since` (the
    /// `seq` of the last message the client took), in the order of
    /// publication. What it missed and is no longer kept (a frame's older
    /// skeleton, frames past [`HubLimits::keep_frames`]) it does not need.
    pub fn catch_up(&self, subscription: &Subscription, since: u64) -> Vec<Message> {
        let mut state = self.state();
        state.stats.catch_ups += 1;
        while subscription.queue.try_recv().is_ok() {}
        subscription.behind.store(false, Ordering::SeqCst);
        let mut out: Vec<Message> = kept(&state).filter(|m| m.seq > since).cloned().collect();
        out.sort_by_key(|m| m.seq);
        out
    }

    /// Ends publishing: every client's queue is closed after what it holds.
    pub fn close(&self) {
        let mut state = self.state();
        state.closed = true;
        state.clients.clear();
    }

    /// Whether [`Hub::close`] was called.
    pub fn is_closed(&self) -> bool {
        self.state().closed
    }

    /// What it has done so far.
    pub fn stats(&self) -> HubStats {
        self.state().stats
    }
}

/// The kept messages, oldest frame first, the summary last.
fn kept(state: &State) -> impl Iterator<Item = &Message> {
    state
        .frames
        .values()
        .flat_map(FrameMessages::iter)
        .chain(&state.summary)
}

/// What a page gets first: a `hello` (its run, whether it is a replay, how
/// many frames to keep, how many points a frame has at most), then the
/// kept messages.
fn snapshot(state: &State, limits: &HubLimits, run: u64, replay: bool) -> Vec<Message> {
    let hello = format!(
        r#"{{"type":"hello","run":{run},"replay":{replay},"keep_frames":{},"points":{}}}"#,
        limits.keep_frames, limits.points
    );
    std::iter::once(Message {
        seq: 0,
        json: hello.into(),
    })
    .chain(kept(state).cloned())
    .collect()
}

/// The points message of a frame: every `ceil(n / limit)`-th point.
fn points_message(frame: usize, t: f64, points: &[Point], limit: usize) -> String {
    use std::fmt::Write;
    let stride = points.len().div_ceil(limit.max(1)).max(1);
    let mut out = format!(r#"{{"type":"points","frame":{frame},"t":{t:.4},"points":["#);
    for (k, p) in points.iter().step_by(stride).enumerate() {
        if k > 0 {
            out.push(',');
        }
        let _ = write!(out, "[{},{},{}]", p.x as f32, p.y as f32, p.z as f32);
    }
    out.push_str("]}");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::event::{ErrorEvent, SummaryEvent};

    fn small(keep_frames: usize, client_queue: usize) -> Hub {
        Hub::new(HubLimits {
            keep_frames,
            client_queue,
            max_clients: 2,
            points: 10,
        })
    }

    fn error(frame: usize) -> Event {
        Event::Error(ErrorEvent {
            frame,
            source: format!("f{frame}.ply"),
            message: "bad".into(),
        })
    }

    fn kinds(messages: &[Message]) -> Vec<String> {
        messages
            .iter()
            .map(|m| {
                let v: serde_json::Value = serde_json::from_str(&m.json).unwrap();
                format!("{}{}", v["type"].as_str().unwrap(), v["frame"])
            })
            .collect()
    }

    #[test]
    fn a_late_page_gets_the_kept_frames_then_the_new_ones() {
        let hub = small(2, 8);
        for f in 0..3 {
            hub.publish_points(f, &[Point::origin(); 25]);
        }
        let sub = hub.subscribe().unwrap();
        // The oldest frame is no longer kept.
        assert_eq!(kinds(&sub.snapshot), ["hellonull", "points1", "points2"]);
        hub.publish_event(&error(2));
        hub.publish_event(&Event::Summary(SummaryEvent {
            frames: 3,
            errors: 1,
            seconds: 1.0,
            interrupted: false,
        }));
        let new: Vec<Message> = sub.queue.try_iter().collect();
        assert_eq!(kinds(&new), ["error2", "summarynull"]);
        let v: serde_json::Value = serde_json::from_str(&new[0].json).unwrap();
        assert_eq!(v["source"], "f2.ply");
        assert!(v["t"].as_f64().unwrap() >= 0.0);
        // A subsample: every third point of 25, so 9.
        let p: serde_json::Value = serde_json::from_str(&sub.snapshot[1].json).unwrap();
        assert_eq!(p["points"].as_array().unwrap().len(), 9);
    }

    #[test]
    fn a_full_queue_drops_and_the_page_catches_up() {
        let hub = small(100, 2);
        let sub = hub.subscribe().unwrap();
        for f in 0..5 {
            hub.publish_points(f, &[Point::origin()]);
        }
        assert!(sub.behind.load(Ordering::SeqCst));
        assert_eq!(hub.stats().dropped, 3);
        // The page took the first message; it gets the four after it.
        let first = sub.queue.recv().unwrap();
        let caught = hub.catch_up(&sub, first.seq);
        assert_eq!(kinds(&caught), ["points1", "points2", "points3", "points4"]);
        assert!(sub.queue.is_empty());
        assert!(!sub.behind.load(Ordering::SeqCst));
        hub.publish_points(5, &[Point::origin()]);
        assert_eq!(
            kinds(&sub.queue.try_iter().collect::<Vec<_>>()),
            ["points5"]
        );
        assert_eq!(hub.stats().catch_ups, 1);
    }

    #[test]
    fn pages_are_limited_and_a_gone_page_frees_its_place() {
        let hub = small(10, 4);
        let a = hub.subscribe().unwrap();
        let _b = hub.subscribe().unwrap();
        assert!(hub.subscribe().is_none());
        drop(a);
        assert!(hub.subscribe().is_some());
        hub.close();
        assert!(hub.subscribe().is_none());
    }
}
