//! The stage graph of `skelstream run` (DESIGN.md "Data flow"): threads
//! joined by bounded crossbeam channels, so a slow consumer of the output
//! slows the reader instead of growing memory, with rayon inside the
//! stages.
//!
//! ```text
//! reader ─frames─▶ window ─windowed─▶ initial extractor ─live─▶ merger ─events─▶ writer
//!                    └──key frames──▶ key extractor ──key skeletons──┘  └─closed segments─▶ closer ─events─┘
//! ```
//! The window holds `2r + 1` frames and aligns each to the one before; the
//! initial extractor runs the spatio-temporal median on every frame (the
//! live path); the key extractor computes complete skeletons of key frames
//! beside it, and the live path waits for one only where it is not done
//! `propagate.rebase_lag` frames after its key frame; the merger keeps the
//! open segment (skeleton-sized), propagates forward and releases the live
//! events; the closer runs each closed segment's backward pass and writes
//! its final events, beside the forward pass of the next segment (so a
//! backward pass does not hold up the live events of the frames after its
//! key frame); the writer prints them. Every input frame ends in exactly
//! one `final` skeleton event or one `error` event; the writer ends the
//! stream with a `summary` event.
//!
//! The stages are the functions of [`crate::stream::stages`] and the
//! segment store, which the synchronous [`crate::Skeletonizer`] runs on one
//! thread: the two drivers give the same events (their interleaving of
//! `forward` and `final` events aside).

use crate::config::Config;
use crate::error::{Error, Result};
use crate::input::{FrameError, FrameReader};
use crate::output::event::{event_line, write_line, Event, Stage, SummaryEvent};
use crate::output::files::{frame_file_name, write_skeleton, SkeletonFormat};
use crate::output::live::hub::Hub;
use crate::propagate::backward::Closing;
use crate::propagate::segment::{Live, SegmentStore};
use crate::stream::progress::Progress;
use crate::stream::stages::{key_skeleton, KeySchedule, LiveExtractor};
use crate::types::{Frame, Skeleton};
use crate::window::{Window, WindowFrame, Windowed};
use crossbeam_channel::{bounded, select, Receiver, RecvTimeoutError, Sender};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where the results of a run go.
pub struct Sink {
    /// The NDJSON event stream (normally stdout).
    pub events: Box<dyn Write + Send>,
    /// Optional directory for one skeleton file per frame, and its format.
    pub files: Option<(PathBuf, SkeletonFormat)>,
    /// Whether to show progress on stderr.
    pub progress: bool,
    /// The frame count, when known beforehand (a progress bar's total).
    pub total: Option<u64>,
    /// A live view to publish to: each frame's points as it is read, and
    /// every event as it is written.
    pub live: Option<Arc<Hub>>,
}

/// Process-wide actions the threaded driver may take for a long stream;
/// both off by default, as a library embedded in another program should
/// not touch the process (the `skelstream` binary turns both on).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Housekeeping {
    /// Run the key extractor's thread and worker at the lowest scheduling
    /// priority (nice +19, Linux), so that a key frame's long extraction
    /// does not take the cores from the live path.
    pub lower_key_priority: bool,
    /// Hand the heap's free pages back to the system after each closed
    /// segment (glibc's `malloc_trim`), so the resident size does not creep
    /// up over a long stream.
    pub trim_heap: bool,
}

/// How often the window stage looks at the stop flag while no frame comes.
const STOP_POLL: Duration = Duration::from_millis(50);

/// Busy time of one stage.
#[derive(Debug, Clone, PartialEq)]
pub struct StageTime {
    /// Stage name.
    pub stage: &'static str,
    /// Items the stage handled (frames, or key frames for the key extractor).
    pub items: usize,
    /// Time spent working (not waiting on channels).
    pub busy: Duration,
}

impl StageTime {
    fn new(stage: &'static str) -> Self {
        StageTime {
            stage,
            items: 0,
            busy: Duration::ZERO,
        }
    }

    fn add(&mut self, since: Instant) {
        self.items += 1;
        self.busy += since.elapsed();
    }

    /// Mean busy time per item, in milliseconds.
    pub fn mean_ms(&self) -> f64 {
        self.busy.as_secs_f64() * 1e3 / self.items.max(1) as f64
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Frames seen (skeletons plus errors).
    pub frames: usize,
    /// Frames that ended in an error event.
    pub errors: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Per-stage busy times.
    pub stages: Vec<StageTime>,
    /// Mean time from a frame's arrival to its first event, milliseconds.
    pub latency_ms: f64,
    /// Whether the run was stopped by its `stop` flag before the input
    /// ended.
    pub interrupted: bool,
}

/// A message to the writer: an event and when its frame arrived.
struct Outgoing {
    event: Event,
    arrived: Option<Instant>,
}

/// A frame released by the window, for the live path.
struct Released {
    windowed: Windowed,
    key: bool,
    arrived: Instant,
}

/// A key frame for the key extractor.
struct KeyJob {
    frame: Arc<WindowFrame>,
}

/// Runs a stage with its parallel loops on `workers` threads of its own.
/// The stages of the live path run side by side (pipelined); sharing one
/// pool, their fine-grained parallel loops would queue behind each other
/// and every frame would wait on the others' work. The initial extractor
/// and the merger, the heaviest, get two each: on one worker the merger
/// (forward and backward steps) was the serial bottleneck and left the
/// cores idle part of the time (the skeletons are the same either way).
fn on_own_workers<T: Send>(workers: usize, stage: impl FnOnce() -> T + Send) -> T {
    match rayon::ThreadPoolBuilder::new().num_threads(workers).build() {
        Ok(pool) => pool.install(stage),
        Err(_) => stage(),
    }
}

/// Starts a named stage thread in `scope`.
fn spawn<'scope, T: Send + 'scope>(
    scope: &'scope std::thread::Scope<'scope, '_>,
    name: &str,
    f: impl FnOnce() -> T + Send + 'scope,
) -> Result<std::thread::ScopedJoinHandle<'scope, T>> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn_scoped(scope, f)
        .map_err(|e| Error::Thread(format!("cannot start the {name} thread: {e}")))
}

/// Runs the stage graph over `reader` until the input ends, writing events
/// to `sink`. Fails only when the output cannot be written or a stage
/// thread cannot start.
///
/// When `stop` becomes true (an interrupt), the reader stops at the next
/// frame, the frames already read go through the stage graph as at the end
/// of the stream (the last readable one closes the open segment as its key
/// frame), every one of them gets its `final` or `error` event, and the
/// `summary` says the run was interrupted.
pub fn run(
    reader: FrameReader,
    config: &Config,
    sink: Sink,
    housekeeping: Housekeeping,
    stop: Arc<AtomicBool>,
) -> Result<RunReport> {
    let start = Instant::now();
    let cap = config.channel_capacity.max(1);
    let (frame_tx, frame_rx) = bounded::<(std::result::Result<Frame, FrameError>, Instant)>(cap);
    let (win_tx, win_rx) = bounded::<Released>(cap);
    let (key_tx, key_rx) = bounded::<KeyJob>(2);
    let (keyed_tx, keyed_rx) = bounded::<(usize, Skeleton)>(cap);
    let (live_tx, live_rx) = bounded::<(Live, Instant)>(cap);
    let (ev_tx, ev_rx) = bounded::<Outgoing>(cap);
    // No closed segment waits: the merger hands one over only when the
    // closer is free, so a backward pass that cannot keep up slows the
    // merger instead of holding a second segment in memory.
    let (close_tx, close_rx) = bounded::<Handover>(0);
    let closer_ev_tx = ev_tx.clone();
    let needs_keys = config.mode.uses_keys();
    // The reader runs outside the scope: after an interrupt it may be
    // blocked in a read that never returns, and the run does not wait for
    // it.
    let reader_stop = stop.clone();
    let reader_live = sink.live.clone();
    let reader_thread = std::thread::Builder::new()
        .name("reader".into())
        .spawn(move || read_stage(reader, frame_tx, reader_live.as_deref(), &reader_stop))
        .map_err(|e| Error::Thread(format!("cannot start the reader thread: {e}")))?;
    let window_stop = stop.clone();
    let writer_stop = stop.clone();
    let report: Result<RunReport> = std::thread::scope(|scope| {
        let key_tx = needs_keys.then_some(key_tx);
        let stages = [
            spawn(scope, "window", move || {
                on_own_workers(1, || {
                    window_stage(config, frame_rx, win_tx, key_tx, &window_stop)
                })
            })?,
            spawn(scope, "key", move || {
                key_stage(config, key_rx, keyed_tx, housekeeping.lower_key_priority)
            })?,
            spawn(scope, "initial", move || {
                on_own_workers(2, || live_stage(config, win_rx, live_tx))
            })?,
            spawn(scope, "merger", move || {
                on_own_workers(2, || {
                    merge_stage(
                        config,
                        live_rx,
                        keyed_rx,
                        ev_tx,
                        close_tx,
                        housekeeping.trim_heap,
                    )
                })
            })?,
            spawn(scope, "closer", move || {
                on_own_workers(2, || {
                    close_stage(close_rx, closer_ev_tx, housekeeping.trim_heap)
                })
            })?,
        ];
        let writer = spawn(scope, "writer", move || {
            write_stage(ev_rx, sink, start, &writer_stop)
        })?;
        let (report, writer_time) = writer
            .join()
            .map_err(|_| Error::Thread("the writer thread panicked".into()))??;
        let mut times = Vec::new();
        for h in stages {
            times.push(
                h.join()
                    .map_err(|_| Error::Thread("a stage thread panicked".into()))?,
            );
        }
        times.push(writer_time);
        Ok(RunReport {
            stages: times,
            ..report
        })
    });
    let mut report = report?;
    if reader_thread.is_finished() {
        if let Ok(t) = reader_thread.join() {
            report.stages.insert(0, t);
        }
    }
    Ok(report)
}

fn read_stage(
    reader: FrameReader,
    tx: Sender<(std::result::Result<Frame, FrameError>, Instant)>,
    live: Option<&Hub>,
    stop: &AtomicBool,
) -> StageTime {
    let _span = tracing::info_span!("reader").entered();
    let mut time = StageTime::new("reader");
    let mut t = Instant::now();
    for item in reader {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        match (&item, live) {
            (Err(e), _) => tracing::warn!(frame = e.index, source = %e.source, "{}", e.message),
            (Ok(frame), Some(hub)) => hub.publish_points(frame.index, &frame.points),
            (Ok(_), None) => {}
        }
        time.add(t);
        if tx.send((item, Instant::now())).is_err() {
            break;
        }
        t = Instant::now();
    }
    time
}

/// Prepares and aligns frames, releases them with their neighbours, and
/// picks the key frames: the scheduled ones (a scheduled frame that cannot
/// be read passes the role to the next readable one) and the last readable
/// frame of the stream.
fn window_stage(
    config: &Config,
    rx: Receiver<(std::result::Result<Frame, FrameError>, Instant)>,
    tx: Sender<Released>,
    keys: Option<Sender<KeyJob>>,
    stop: &AtomicBool,
) -> StageTime {
    let _span = tracing::info_span!("window").entered();
    let mut time = StageTime::new("window");
    let mut window = Window::new(config.window);
    let mut schedule = KeySchedule::default();
    let mut arrivals = std::collections::VecDeque::new();
    let release = |w: Windowed, key: bool, arrivals: &mut std::collections::VecDeque<Instant>| {
        if let (true, Some(k), Ok(f)) = (key, &keys, &w.center) {
            if !config.keys.is_user(f.frame.index) && k.send(KeyJob { frame: f.clone() }).is_err() {
                return false;
            }
        }
        let arrived = arrivals.pop_front().unwrap_or_else(Instant::now);
        tx.send(Released {
            windowed: w,
            key,
            arrived,
        })
        .is_ok()
    };
    // Frames as they come; on an interrupt, the frames already read (those
    // waiting in the channel too), then the end of the stream.
    loop {
        let item = match rx.recv_timeout(STOP_POLL) {
            Ok(item) => Some(item),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let stopping = stop.load(Ordering::SeqCst);
        let items: Vec<_> = if stopping {
            item.into_iter().chain(rx.try_iter()).collect()
        } else {
            item.into_iter().collect()
        };
        for (item, at) in items {
            let t = Instant::now();
            arrivals.push_back(at);
            let released = window.push_read(item);
            time.add(t);
            for w in released {
                let key = schedule.is_key(&config.keys, &w, false);
                if !release(w, key, &mut arrivals) {
                    return time;
                }
            }
        }
        if stopping {
            break;
        }
    }
    let rest = window.finish();
    let keys = schedule.finish(&config.keys, &rest);
    for (w, key) in rest.into_iter().zip(keys) {
        if !release(w, key, &mut arrivals) {
            break;
        }
    }
    time
}

/// Worker threads of the key extractor's own pool: two, so that the level
/// sets are drawn beside the solid's steps and a key frame the live path
/// waits for takes both cores while the rest of the stage graph is stalled
/// on it; at the lowest priority (the CLI's [`Housekeeping`]) they take
/// only what the live path leaves.
const KEY_WORKERS: usize = 2;

/// Complete skeletons of key frames (or the user's, which need no work).
fn key_stage(
    config: &Config,
    rx: Receiver<KeyJob>,
    tx: Sender<(usize, Skeleton)>,
    lower: bool,
) -> StageTime {
    let _span = tracing::info_span!("key").entered();
    let mut time = StageTime::new("key extractor");
    for (k, s) in &config.keys.user {
        if config.mode.uses_keys() && tx.send((*k, s.clone())).is_err() {
            return time;
        }
    }
    // Its own workers (in the shared pool a key frame's long extraction
    // would queue ahead of the live path's work), at a lower scheduling
    // priority where asked.
    if lower {
        lower_priority();
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(KEY_WORKERS)
        .thread_name(|_| "key-worker".into())
        .start_handler(move |_| {
            if lower {
                lower_priority()
            }
        })
        .build()
        .ok();
    for job in rx {
        let t = Instant::now();
        let f = &job.frame.frame;
        let extract = || key_skeleton(f, config);
        let s = match &pool {
            Some(p) => p.install(extract),
            None => extract(),
        };
        time.add(t);
        tracing::debug!(
            frame = f.index,
            nodes = s.len(),
            ms = t.elapsed().as_millis() as u64,
            "key skeleton"
        );
        if tx.send((f.index, s)).is_err() {
            break;
        }
    }
    time
}

/// Lowers the calling thread's scheduling priority to the lowest (nice
/// +19) where the system allows it; elsewhere does nothing. At a milder
/// priority a key frame's extraction still took enough of a two-core
/// machine to delay the live events of the frames after it. The key
/// skeleton arrives later, about the end of the rebase lag (after which
/// the merger waits for it), and the pipeline runs no slower.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: `gettid` has no preconditions; `setpriority` on the calling
    // thread's id only changes that thread's nice value (raising it needs
    // no privilege) and reports failure through its return value, which
    // is ignored: a failure leaves the priority as it was.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, 19);
    }
}

/// Final events after which the merger stage trims the heap
/// ([`return_free_memory`]): about once a segment at the default key
/// interval, not once a frame where finals come frame by frame.
const TRIM_AFTER_FINALS: usize = 16;

/// How many of `events` are final skeletons.
fn count_finals(events: &[Event]) -> usize {
    events
        .iter()
        .filter(|e| matches!(e, Event::Skeleton(s) if s.stage == Stage::Final))
        .count()
}

/// Hands the heap's free pages back to the system (glibc's `malloc_trim`,
/// which also releases free pages inside the heaps, not only at their
/// top); elsewhere does nothing. Called after a segment closes: its
/// frames' clouds (many small blocks) have just been freed, and without
/// this the resident size after each segment crept up over a long stream.
fn return_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns unused memory of the allocator to
    // the system; it has no preconditions and its result (whether memory
    // was released) is not needed.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// The live path: one skeleton per frame, as soon as the window releases it.
fn live_stage(config: &Config, rx: Receiver<Released>, tx: Sender<(Live, Instant)>) -> StageTime {
    let _span = tracing::info_span!("initial").entered();
    let mut time = StageTime::new("initial extractor");
    let mut extractor = LiveExtractor::default();
    for r in rx {
        let t = Instant::now();
        let live = extractor.step(config, &r.windowed, r.key);
        time.add(t);
        if tx.send((live, r.arrived)).is_err() {
            break;
        }
    }
    time
}

/// A closed segment handed from the merger to the closer, with the
/// arrival times of its frames (for the writer's latency figures).
type Handover = (Closing, Vec<(usize, Instant)>);

/// Feeds live frames and key skeletons to the segment store and passes its
/// live events on (forward steps as frames come, key skeletons as they
/// arrive); each closed segment goes to the closer ([`close_stage`]), so
/// the forward pass goes on during its backward pass.
fn merge_stage(
    config: &Config,
    live: Receiver<(Live, Instant)>,
    keys: Receiver<(usize, Skeleton)>,
    tx: Sender<Outgoing>,
    closer: Sender<Handover>,
    trim_heap: bool,
) -> StageTime {
    let _span = tracing::info_span!("merger").entered();
    let mut time = StageTime::new("merger");
    let mut merger = SegmentStore::new(config.segment_params());
    merger.defer_closing();
    let mut arrived: std::collections::HashMap<usize, Instant> = std::collections::HashMap::new();
    let (mut live_open, mut keys_open) = (true, true);
    // Final events since the heap was last trimmed.
    let mut finals = 0;
    let send = |events: Vec<Event>, arrived: &mut std::collections::HashMap<usize, Instant>| {
        events.into_iter().all(|event| {
            let frame = match &event {
                Event::Skeleton(s) => Some(s.frame),
                Event::Error(e) => Some(e.frame),
                Event::Summary(_) => None,
            };
            let at = frame.and_then(|f| arrived.get(&f).copied());
            // A frame's last event is its final one (or its error): forget it.
            let last = matches!(&event, Event::Error(_))
                || matches!(&event, Event::Skeleton(s) if s.stage == Stage::Final);
            if let (true, Some(f)) = (last, frame) {
                arrived.remove(&f);
            }
            tx.send(Outgoing { event, arrived: at }).is_ok()
        })
    };
    // Hands the segments closed so far to the closer.
    let hand_over = |merger: &mut SegmentStore,
                     arrived: &mut std::collections::HashMap<usize, Instant>| {
        merger.take_closings().into_iter().all(|c| {
            let at = c
                .frames()
                .into_iter()
                .filter_map(|f| arrived.remove(&f).map(|a| (f, a)))
                .collect();
            closer.send((c, at)).is_ok()
        })
    };
    // A closed channel is always ready in a select: once one is closed,
    // the loop selects on a channel that never is instead, so waiting for
    // the other (the last key skeletons, after the last live frame) does
    // not spin a core that the key extractor needs.
    let (no_live, no_keys) = (crossbeam_channel::never(), crossbeam_channel::never());
    while live_open || keys_open {
        let live_rx = if live_open { &live } else { &no_live };
        let keys_rx = if keys_open { &keys } else { &no_keys };
        let events = select! {
            recv(live_rx) -> m => match m {
                Ok((item, at)) => {
                    let (index, is_key) = match &item { Live::Frame(f) => (f.index, f.key), Live::Error(e) => (e.frame, false) };
                    // Output must not depend on thread timing: wait for a
                    // key skeleton the store needs before this frame.
                    let mut early = Vec::new();
                    while let Some(k) = merger.waiting_for(index, is_key) {
                        match keys.recv() {
                            Ok((kk, s)) => early.extend(merger.key(kk, s)),
                            Err(_) => {
                                tracing::warn!(frame = k, "key skeleton never came");
                                break;
                            }
                        }
                    }
                    finals += count_finals(&early);
                    if !send(early, &mut arrived) || !hand_over(&mut merger, &mut arrived) {
                        return time;
                    }
                    let t = Instant::now();
                    arrived.insert(index, at);
                    let ev = merger.live(item);
                    time.add(t);
                    ev
                }
                Err(_) => { live_open = false; continue; }
            },
            recv(keys_rx) -> m => match m {
                Ok((k, s)) => merger.key(k, s),
                Err(_) => { keys_open = false; continue; }
            },
        };
        finals += count_finals(&events);
        if !send(events, &mut arrived) || !hand_over(&mut merger, &mut arrived) {
            return time;
        }
        if trim_heap && finals >= TRIM_AFTER_FINALS {
            let t = Instant::now();
            return_free_memory();
            tracing::debug!(us = t.elapsed().as_micros() as u64, "heap trimmed");
            finals = 0;
        }
    }
    send(merger.finish(), &mut arrived);
    hand_over(&mut merger, &mut arrived);
    time
}

/// Runs each closed segment's backward pass ([`Closing::run`]) and writes
/// its final events, segment after segment, beside the live forward pass;
/// then hands the segment's freed memory back ([`return_free_memory`]).
fn close_stage(rx: Receiver<Handover>, tx: Sender<Outgoing>, trim_heap: bool) -> StageTime {
    let _span = tracing::info_span!("closer").entered();
    let mut time = StageTime::new("closer");
    for (closing, arrived) in rx {
        let t = Instant::now();
        let events = closing.run();
        time.add(t);
        for event in events {
            let frame = match &event {
                Event::Skeleton(s) => Some(s.frame),
                _ => None,
            };
            let at = frame.and_then(|f| arrived.iter().find(|(g, _)| *g == f).map(|(_, a)| *a));
            if tx.send(Outgoing { event, arrived: at }).is_err() {
                return time;
            }
        }
        if trim_heap {
            return_free_memory();
        }
    }
    time
}

fn write_stage(
    rx: Receiver<Outgoing>,
    mut sink: Sink,
    start: Instant,
    stop: &AtomicBool,
) -> Result<(RunReport, StageTime)> {
    let mut time = StageTime::new("writer");
    let mut progress = Progress::new(sink.total, sink.progress);
    let (mut frames, mut errors) = (0usize, 0usize);
    // Frames' first events come in frame order (forward ones, or finals
    // where there are none): a frame's first event is one for a frame
    // after all seen so far.
    let mut newest: Option<usize> = None;
    let mut answered = 0usize;
    let mut latency = Duration::ZERO;
    let out_err = |e: std::io::Error| Error::io("the event stream", e);
    if let Some((dir, _)) = &sink.files {
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::io(format!("cannot create {}", dir.display()), e))?;
    }
    for msg in rx {
        let t = Instant::now();
        let line = event_line(&msg.event).map_err(out_err)?;
        write_line(&mut sink.events, &line).map_err(out_err)?;
        if let Some(hub) = &sink.live {
            hub.publish_event_line(&msg.event, &line);
        }
        let frame = match &msg.event {
            Event::Skeleton(s) => Some(s.frame),
            Event::Error(e) => Some(e.frame),
            Event::Summary(_) => None,
        };
        let lat = msg.arrived.map(|a| a.elapsed());
        if let (Some(f), Some(l)) = (frame, lat) {
            if newest.is_none_or(|n| f > n) {
                newest = Some(f);
                answered += 1;
                latency += l;
            }
        }
        match &msg.event {
            Event::Skeleton(s) if s.stage == Stage::Final => {
                frames += 1;
                if let Some((dir, format)) = &sink.files {
                    let path = dir.join(frame_file_name(s.frame, format.extension()));
                    let mut f = std::io::BufWriter::new(
                        std::fs::File::create(&path).map_err(|e| Error::io(path.display(), e))?,
                    );
                    write_skeleton(&mut f, &s.skeleton(), *format)
                        .and_then(|_| f.flush())
                        .map_err(|e| Error::io(path.display(), e))?;
                }
                progress.frame_done(false, lat);
            }
            Event::Error(_) => {
                frames += 1;
                errors += 1;
                progress.frame_done(true, lat);
            }
            _ => {}
        }
        time.add(t);
    }
    progress.finish();
    let seconds = start.elapsed().as_secs_f64();
    let interrupted = stop.load(Ordering::SeqCst);
    let summary = Event::Summary(SummaryEvent {
        frames,
        errors,
        seconds,
        interrupted,
    });
    let line = event_line(&summary).map_err(out_err)?;
    write_line(&mut sink.events, &line).map_err(out_err)?;
    if let Some(hub) = &sink.live {
        hub.publish_event_line(&summary, &line);
    }
    let report = RunReport {
        frames,
        errors,
        seconds,
        stages: Vec::new(),
        latency_ms: latency.as_secs_f64() * 1e3 / answered.max(1) as f64,
        interrupted,
    };
    Ok((report, time))
}
