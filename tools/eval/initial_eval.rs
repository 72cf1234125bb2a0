//! The spatio-temporal initial extractor on a synthetic sequence, in
//! process: per-frame time, chain count, recall; then the sequence's
//! metrics. `cargo run --release --example initial_eval [SHAPE] [FRAMES] [R]
//! [--scan] [--cold]`; `SEED` sets the synthetic sequence's seed, `SET` the
//! configuration's settings (`SET="initial.flow=0"`), `PER_FRAME`
//! prints every frame's scores, `EVENTS=FILE` writes the skeletons' events.

use clap::ValueEnum;
use skelstream::initial::{initial_skeleton, InitialParams};
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::output::event::{Event, SkeletonEvent, Stage};
use skelstream::window::{Window, WindowFrame, WindowParams, Windowed};
use skelstream::Frame;
use std::sync::Arc;
use std::time::Instant;

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let frames: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(30);
    let radius: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(2);
    let scan = a.iter().any(|x| x == "--scan");
    let cold = a.iter().any(|x| x == "--cold");
    let opts = SynthOptions {
        frames,
        // SEED: the synthetic sequence's (default 1).
        seed: common::env_or("SEED", 1),
        ..Default::default()
    }
    .scanned(scan);
    let synth = Synth::new(shape, &opts);
    let wp = WindowParams {
        radius,
        ..Default::default()
    };
    let mut window = Window::new(wp);
    let mut released: Vec<Windowed> = Vec::new();
    let mut prep = 0.0;
    for t in 0..frames {
        let f = Frame::new(t, "synth", synth.frame_points(t));
        let s = Instant::now();
        let prev = window.last_frame().cloned();
        let wf = WindowFrame::new(f, prev.as_deref(), &wp);
        prep += s.elapsed().as_secs_f64();
        released.extend(window.push(Ok(Arc::new(wf))));
    }
    released.extend(window.finish());
    // SET="initial.trace.sigma=0.65;initial.flow=0": parameter studies
    // (any setting, as `skelstream run --set` takes them), over the preset
    // of `--mode initial`.
    let config = common::config_from_env(skelstream::Config::for_mode(skelstream::Mode::Initial));
    let p = InitialParams {
        warm_start: !cold,
        ..config.initial
    };
    let mut events = Vec::new();
    let mut warm: Option<skelstream::initial::Initial> = None;
    let mut total = 0.0;
    for w in &released {
        let Ok(c) = &w.center else { continue };
        let start = warm
            .as_ref()
            .zip(c.to_prev)
            .map(|(last, (_, a))| last.warm_start(&a.transform));
        let s = Instant::now();
        let out = initial_skeleton(w, start.as_ref(), &p, 1 ^ c.frame.index as u64);
        total += s.elapsed().as_secs_f64();
        let t = out.skeleton.topology();
        if c.frame.index % 10 == 0 {
            println!(
                "frame {:3}: {:5.1} ms  nodes {:4} components {:2} endpoints {:2} residuals {:?}",
                c.frame.index,
                s.elapsed().as_secs_f64() * 1e3,
                out.skeleton.len(),
                t.components,
                t.endpoints,
                w.neighbours
                    .iter()
                    .map(|n| format!("{:.4}", n.residual / c.diag))
                    .collect::<Vec<_>>()
            );
        }
        events.push(Event::Skeleton(SkeletonEvent::new(
            &c.frame,
            Stage::Initial,
            false,
            &out.skeleton,
        )));
        warm = Some(out);
    }
    // EVENTS=FILE: the initial skeletons' events (the extractor's own node
    // ids; `skelstream run --mode initial` gives the merger's).
    if let Ok(path) = std::env::var("EVENTS") {
        common::write_events(&path, &events);
    }
    let r = skelstream::lab::eval::evaluate(synth.ground_truth(), &events, Stage::Initial);
    println!(
        "window prep {:.1} ms/frame, initial {:.1} ms/frame",
        prep * 1e3 / frames as f64,
        total * 1e3 / frames as f64
    );
    // PER_FRAME: each frame's jitter, recall, endpoints and components.
    if std::env::var_os("PER_FRAME").is_some() {
        for f in &r.per_frame {
            println!(
                "frame {:3} jitter {:6.2}% recall {:5.1}% endpoints {:2} components {:2}",
                f.frame,
                f.jitter.unwrap_or(0.0) * 100.0,
                f.recall * 100.0,
                f.endpoints,
                f.components
            );
        }
    }
    println!("{}", r.summary_line());
}
