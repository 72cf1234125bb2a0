//! The synchronous driver: frames in, events out, on the caller's thread.

use crate::config::Config;
use crate::input::FrameError;
use crate::output::event::{Event, Stage, SummaryEvent};
use crate::propagate::segment::{Live, SegmentStore};
use crate::stream::stages::{key_skeleton, KeySchedule, LiveExtractor};
use crate::types::Frame;
use crate::window::{Window, Windowed};
use std::time::Instant;

/// Turns a stream of frames into skeleton events, one call at a time: the
/// same key policy, segments, `forward` and `final` events as `skelstream
/// run`, computed on the calling thread (rayon parallelises the inner
/// loops on its global pool).
///
/// Frames are numbered by arrival: the `n`-th frame pushed (errors
/// included) is frame `n - 1`, whatever its [`Frame::index`] said. A frame
/// comes out of the temporal window `r` frames after it went in
/// ([`crate::window::WindowParams::radius`]), so [`Self::push`] returns
/// the events of earlier frames; key skeletons are computed inside the
/// call that releases their frame, and a segment's `final` events come
/// from the call that releases its closing key frame. [`Self::finish`]
/// flushes the rest and ends with a `summary` event. Every frame pushed
/// ends in exactly one `final` skeleton event or one `error` event.
///
/// ```
/// use skelstream::lab::synth::{Shape, Synth, SynthOptions};
/// use skelstream::{Config, Event, Frame, Skeletonizer, Stage};
///
/// let opts = SynthOptions { frames: 8, points: 4000, ..Default::default() };
/// let synth = Synth::new(Shape::Walker, &opts);
/// let mut skel = Skeletonizer::new(Config::default());
/// let mut events = Vec::new();
/// for t in 0..opts.frames {
///     events.extend(skel.push(Frame::new(t, "synth", synth.frame_points(t))));
/// }
/// events.extend(skel.finish());
/// let finals: Vec<_> = events
///     .iter()
///     .filter_map(|e| match e {
///         Event::Skeleton(s) if s.stage == Stage::Final => Some(s.skeleton()),
///         _ => None,
///     })
///     .collect();
/// assert_eq!(finals.len(), 8);
/// // A walker: one connected graph with its head, hands and feet.
/// assert!(finals.iter().all(|s| s.topology().components == 1));
/// assert!(finals.iter().all(|s| s.topology().endpoints >= 4));
/// ```
pub struct Skeletonizer {
    config: Config,
    window: Window,
    schedule: KeySchedule,
    live: LiveExtractor,
    store: SegmentStore,
    /// Frames pushed so far: the next frame's arrival index.
    pushed: usize,
    /// Frames that ended in a final or an error event so far.
    done: usize,
    errors: usize,
    start: Instant,
}

impl Skeletonizer {
    /// A skeletonizer for `config` (see [`Config::for_mode`] for the
    /// presets); the user's key skeletons ([`crate::config::KeyPolicy::user`])
    /// are taken in at once.
    pub fn new(config: Config) -> Self {
        let mut store = SegmentStore::new(config.segment_params());
        if config.mode.uses_keys() {
            for (k, s) in &config.keys.user {
                // Nothing is open yet: a user key releases no event.
                let early = store.key(*k, s.clone());
                debug_assert!(early.is_empty());
            }
        }
        Skeletonizer {
            window: Window::new(config.window),
            schedule: KeySchedule::default(),
            live: LiveExtractor::default(),
            store,
            pushed: 0,
            done: 0,
            errors: 0,
            start: Instant::now(),
            config,
        }
    }

    /// The configuration this skeletonizer runs.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Frames pushed so far.
    pub fn frames_pushed(&self) -> usize {
        self.pushed
    }

    /// The next frame; returns the events it releases (of this frame or
    /// earlier ones).
    pub fn push(&mut self, frame: Frame) -> Vec<Event> {
        self.push_read(Ok(frame))
    }

    /// The next item of a reader ([`crate::input::FrameReader`]): a frame,
    /// or the error that takes its place (and becomes its `error` event).
    pub fn push_read(&mut self, item: Result<Frame, FrameError>) -> Vec<Event> {
        let index = self.pushed;
        self.pushed += 1;
        let item = match item {
            Ok(mut f) => {
                f.index = index;
                Ok(f)
            }
            Err(mut e) => {
                e.index = index;
                Err(e)
            }
        };
        let released = self.window.push_read(item);
        let mut out = Vec::new();
        for w in released {
            let key = self.schedule.is_key(&self.config.keys, &w, false);
            out.extend(self.released(w, key));
        }
        out
    }

    /// End of the stream: the frames still in the window, the open
    /// segment (closed by the last readable frame as its key frame), and a
    /// `summary` event last.
    pub fn finish(mut self) -> Vec<Event> {
        let rest = self.window.finish();
        let keys = self.schedule.finish(&self.config.keys, &rest);
        let mut out = Vec::new();
        for (w, key) in rest.into_iter().zip(keys) {
            out.extend(self.released(w, key));
        }
        let last = self.store.finish();
        self.count(&last);
        out.extend(last);
        out.push(Event::Summary(SummaryEvent {
            frames: self.done,
            errors: self.errors,
            seconds: self.start.elapsed().as_secs_f64(),
            interrupted: false,
        }));
        out
    }

    /// A whole sequence at once: every event of `frames`, the summary last.
    pub fn run(config: Config, frames: impl IntoIterator<Item = Frame>) -> Vec<Event> {
        let mut s = Skeletonizer::new(config);
        let mut out = Vec::new();
        for f in frames {
            out.extend(s.push(f));
        }
        out.extend(s.finish());
        out
    }

    /// One frame the window released: its key skeleton first where it is a
    /// key frame (so the store never waits for one), then its live item.
    fn released(&mut self, w: Windowed, key: bool) -> Vec<Event> {
        let mut out = Vec::new();
        if let (true, Ok(f)) = (key && self.config.mode.uses_keys(), &w.center) {
            if !self.config.keys.is_user(f.frame.index) {
                let s = key_skeleton(&f.frame, &self.config);
                out.extend(self.store.key(f.frame.index, s));
            }
        }
        let live: Live = self.live.step(&self.config, &w, key);
        out.extend(self.store.live(live));
        self.count(&out);
        out
    }

    fn count(&mut self, events: &[Event]) {
        for e in events {
            match e {
                Event::Skeleton(s) if s.stage == Stage::Final => self.done += 1,
                Event::Error(_) => {
                    self.done += 1;
                    self.errors += 1;
                }
                _ => {}
            }
        }
    }
}
