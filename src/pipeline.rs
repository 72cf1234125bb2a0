//! The stage graph of `skelstream run` (DESIGN.md "Data flow"): threads
//! joined by bounded crossbeam channels, so a slow consumer of the output
//! slows the reader instead of growing memory.
//!
//! ```text
//! reader ──slots──▶ window ──windowed frames──▶ extractor ──events──▶ writer
//! ```
//! Every slot that enters (a frame or a read error) leaves as exactly one
//! `final` skeleton event or one `error` event, in arrival order; the
//! writer ends the stream with a `summary` event.

use crate::config::{Config, Mode};
use crate::event::{write_event, ErrorEvent, Event, SkeletonEvent, Stage, SummaryEvent};
use crate::input::FrameReader;
use crate::output::{write_skeleton, SkeletonFormat};
use crate::progress::Progress;
use crate::skeleton::Skeleton;
use crate::window::{Slot, Window, Windowed};
use crossbeam_channel::{bounded, Receiver, Sender};
use std::io::Write;
use std::path::PathBuf;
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
}

/// A message to the writer: an event and when its frame arrived.
struct Outgoing {
    event: Event,
    arrived: Option<Instant>,
}

/// Runs the stage graph over `reader` until the input ends, writing events
/// to `sink`. Fails only when the output cannot be written.
pub fn run(reader: FrameReader, config: &Config, sink: Sink) -> Result<RunReport, String> {
    let start = Instant::now();
    let cap = config.channel_capacity.max(1);
    let (slot_tx, slot_rx) = bounded::<(Slot, Instant)>(cap);
    let (win_tx, win_rx) = bounded::<(Windowed, Instant)>(cap);
    let (ev_tx, ev_rx) = bounded::<Outgoing>(cap);
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("reader".into())
            .spawn_scoped(scope, move || read_stage(reader, slot_tx))
            .map_err(|e| e.to_string())?;
        let radius = config.window_radius;
        std::thread::Builder::new()
            .name("window".into())
            .spawn_scoped(scope, move || window_stage(radius, slot_rx, win_tx))
            .map_err(|e| e.to_string())?;
        std::thread::Builder::new()
            .name("extractor".into())
            .spawn_scoped(scope, move || extract_stage(config, win_rx, ev_tx))
            .map_err(|e| e.to_string())?;
        let writer = std::thread::Builder::new()
            .name("writer".into())
            .spawn_scoped(scope, move || write_stage(ev_rx, sink, start))
            .map_err(|e| e.to_string())?;
        writer
            .join()
            .map_err(|_| "writer thread panicked".to_string())?
    })
}

fn read_stage(reader: FrameReader, tx: Sender<(Slot, Instant)>) {
    let _span = tracing::info_span!("reader").entered();
    for item in reader {
        let slot = item.map(Arc::new);
        if let Err(e) = &slot {
            tracing::warn!(frame = e.index, source = %e.source, "{}", e.message);
        }
        if tx.send((slot, Instant::now())).is_err() {
            return;
        }
    }
}

fn window_stage(radius: usize, rx: Receiver<(Slot, Instant)>, tx: Sender<(Windowed, Instant)>) {
    let _span = tracing::info_span!("window").entered();
    let mut window = Window::new(radius);
    let mut arrivals = std::collections::VecDeque::new();
    for (slot, at) in rx {
        arrivals.push_back(at);
        for w in window.push(slot) {
            let at = arrivals.pop_front().unwrap_or_else(Instant::now);
            if tx.send((w, at)).is_err() {
                return;
            }
        }
    }
    for w in window.finish() {
        let at = arrivals.pop_front().unwrap_or_else(Instant::now);
        if tx.send((w, at)).is_err() {
            return;
        }
    }
}

fn extract_stage(config: &Config, rx: Receiver<(Windowed, Instant)>, tx: Sender<Outgoing>) {
    let _span = tracing::info_span!("extractor").entered();
    let mut next_id = 0u64;
    for (w, arrived) in rx {
        let event = match &w.center {
            Err(e) => Event::Error(ErrorEvent {
                frame: e.index,
                source: e.source.clone(),
                message: e.message.clone(),
            }),
            Ok(frame) => {
                let t = Instant::now();
                let mut skeleton = extract_one(frame, config);
                fresh_ids(&mut skeleton, &mut next_id);
                tracing::debug!(
                    frame = frame.index,
                    nodes = skeleton.len(),
                    ms = t.elapsed().as_millis() as u64,
                    "skeleton"
                );
                Event::Skeleton(SkeletonEvent::new(frame, Stage::Final, false, &skeleton))
            }
        };
        if tx
            .send(Outgoing {
                event,
                arrived: Some(arrived),
            })
            .is_err()
        {
            return;
        }
    }
}

/// The skeleton of one frame by itself, with the extractor `config.mode`.
/// The random seed is `config.seed` mixed with the frame index.
pub fn extract_one(frame: &crate::Frame, config: &Config) -> Skeleton {
    let seed = config.seed ^ frame.index as u64;
    match config.mode {
        Mode::Baseline => crate::baseline::baseline_skeleton(&frame.points, &config.baseline, seed),
        Mode::Independent => crate::l1_medial::l1_medial_skeleton(&frame.points, &config.l1, seed),
    }
}

/// Gives every node an id never used before in this run.
fn fresh_ids(s: &mut Skeleton, next: &mut u64) {
    s.ids = (*next..*next + s.len() as u64).collect();
    *next += s.len() as u64;
}

fn write_stage(
    rx: Receiver<Outgoing>,
    mut sink: Sink,
    start: Instant,
) -> Result<RunReport, String> {
    let mut progress = Progress::new(None, sink.progress);
    let (mut frames, mut errors) = (0usize, 0usize);
    let out_err = |e: std::io::Error| format!("cannot write the event stream: {e}");
    if let Some((dir, _)) = &sink.files {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    for msg in rx {
        write_event(&mut sink.events, &msg.event).map_err(out_err)?;
        let latency: Option<Duration> = msg.arrived.map(|a| a.elapsed());
        match &msg.event {
            Event::Skeleton(s) if s.stage == Stage::Final => {
                frames += 1;
                if let Some((dir, format)) = &sink.files {
                    let path = dir.join(format!("frame_{:05}.{}", s.frame, format.extension()));
                    let mut f = std::io::BufWriter::new(
                        std::fs::File::create(&path)
                            .map_err(|e| format!("cannot write {}: {e}", path.display()))?,
                    );
                    write_skeleton(&mut f, &s.skeleton(), *format)
                        .and_then(|_| f.flush())
                        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
                }
                progress.frame_done(false, latency);
            }
            Event::Error(_) => {
                frames += 1;
                errors += 1;
                progress.frame_done(true, latency);
            }
            _ => {}
        }
    }
    progress.finish();
    let seconds = start.elapsed().as_secs_f64();
    let summary = Event::Summary(SummaryEvent {
        frames,
        errors,
        seconds,
    });
    write_event(&mut sink.events, &summary).map_err(out_err)?;
    Ok(RunReport {
        frames,
        errors,
        seconds,
    })
}
