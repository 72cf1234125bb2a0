//! Registration-based propagation on a synthetic sequence (or real frames,
//! `DATA` below), in process through the library's [`Skeletonizer`]:
//! per-frame metrics of the forward skeletons, then the sequence's forward
//! and final metrics. `cargo run --release --example propagate_eval
//! [SHAPE] [FRAMES] [KEY_EVERY] [--scan] [--forward-only] [--render=DIR]`
//! (`RENDER_FRAMES=1,5`: which frames' forward and final skeletons to
//! draw; KEY_EVERY 0: keys at the first and last frames only).
//! Environment: `SET="path=value;path=value"` (any setting of the
//! configuration, as `skelstream run --set` takes them, e.g.
//! `SET="propagate.conform=0.06;track.rounds=2"`), `SEED` (the synthetic
//! sequence's), `SPEED` (its motion's speed factor, `synth --speed`; not
//! with `DATA`), `KEY_GT=1` (the rig as key skeletons, a stand-in for
//! user-corrected ones), `DATA=DIR` (the frames of `DIR/frames` and the rig
//! of `DIR/gt.json`, e.g. a real character in `../shared/data`, instead of
//! a synthetic sequence), `EVENTS=FILE` (write every event there). Last,
//! how kinked the forward and final skeletons are ([`sharp_turns`]) and how
//! many endpoints they have beyond the rig's leaves ([`extra_ends`]); on a
//! scan, how much of the rig the frames show ([`observed_line`]).

use clap::ValueEnum;
use skelstream::config::{Config, KeyPolicy};
use skelstream::lab::eval::Report;
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::output::event::{Event, Stage};
use skelstream::{Frame, Skeletonizer};
use std::time::Instant;

#[path = "../common/mod.rs"]
mod common;
use common::env_or;

fn main() {
    // RUST_LOG=skelstream=debug shows the merger's decisions on stderr.
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let frames: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(30);
    let every: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(30);
    let scan = a.iter().any(|x| x == "--scan");
    let opts = SynthOptions {
        frames,
        seed: env_or("SEED", 1),
        // SPEED: the synthetic motion's speed factor (`synth --speed`).
        speed: env_or("SPEED", SynthOptions::default().speed),
        ..Default::default()
    }
    .scanned(scan);
    let synth = Synth::new(shape, &opts);
    // DATA=DIR: the frames of DIR/frames and the rig of DIR/gt.json (the
    // real character in ../shared/data) instead of a synthetic sequence;
    // SHAPE and FRAMES are then ignored.
    let data = std::env::var("DATA").ok();
    let (points, truth): (
        Vec<Vec<skelstream::Point>>,
        skelstream::lab::gt::GroundTruth,
    ) = match &data {
        Some(dir) => {
            let reader =
                skelstream::input::FrameReader::new(&[format!("{dir}/frames")], Default::default());
            let points = reader.map(|f| f.expect("readable frame").points).collect();
            let gt = skelstream::lab::gt::GroundTruth::load(std::path::Path::new(&format!(
                "{dir}/gt.json"
            )))
            .expect("gt.json");
            (points, gt)
        }
        // As written to PLY files (float32), which is what `skelstream run`
        // reads from `synth`'s output.
        None => (
            (0..frames)
                .map(|t| {
                    synth
                        .frame_points(t)
                        .iter()
                        .map(|p| p.cast::<f32>().cast::<f64>())
                        .collect()
                })
                .collect(),
            synth.ground_truth().clone(),
        ),
    };
    let frames = points.len();
    let mut config = common::config_from_env(Config::default());
    config.forward_only |= a.iter().any(|x| x == "--forward-only");
    if every == 0 {
        config.keys = KeyPolicy {
            every: 0,
            explicit: vec![0],
            ..KeyPolicy::default()
        };
    } else {
        config.keys.every = every;
    }
    if std::env::var("KEY_GT").is_ok_and(|v| v == "1") {
        let scheduled = (0..frames).filter(|&t| config.keys.scheduled(t) || t + 1 == frames);
        config.keys.user = scheduled.map(|t| (t, truth_skeleton(&truth, t))).collect();
    }
    let t = Instant::now();
    let events = Skeletonizer::run(
        config,
        points
            .iter()
            .enumerate()
            .map(|(t, p)| Frame::new(t, "synth", p.clone())),
    );
    let seconds = t.elapsed().as_secs_f64();
    // EVENTS=FILE: every event, as `skelstream run` writes them.
    if let Ok(path) = std::env::var("EVENTS") {
        common::write_events(&path, &events);
    }
    if let Some(dir) = a.iter().find_map(|x| x.strip_prefix("--render=")) {
        std::fs::create_dir_all(dir).unwrap();
        for e in &events {
            if let Event::Skeleton(s) = e {
                let wanted: Vec<usize> = std::env::var("RENDER_FRAMES")
                    .ok()
                    .map(|v| v.split(',').filter_map(|t| t.parse().ok()).collect())
                    .unwrap_or_else(|| vec![1, 5, 10, 20, 28]);
                if s.stage != Stage::Initial && wanted.contains(&s.frame) {
                    let path = std::path::Path::new(dir).join(format!(
                        "{}_{:02}.png",
                        if s.stage == Stage::Final {
                            "final"
                        } else {
                            "forward"
                        },
                        s.frame
                    ));
                    skelstream::output::render::render(
                        &points[s.frame],
                        &truth.segments(s.frame),
                        Some(&s.skeleton()),
                        &path,
                        400,
                    )
                    .unwrap();
                }
            }
        }
    }
    let gt = &truth;
    let fwd = skelstream::lab::eval::evaluate(gt, &events, Stage::Forward);
    for f in fwd
        .per_frame
        .iter()
        .step_by(if frames > 40 { 5 } else { 1 })
    {
        println!(
            "frame {:3}: forward precision {:.2}% recall {:.1}% nodes {} components {}",
            f.frame,
            f.precision.unwrap_or(f64::NAN) * 100.0,
            f.recall * 100.0,
            f.nodes,
            f.components
        );
    }
    println!(
        "{:.1} ms a frame in process (window, initial, key frames, forward and backward passes)",
        seconds * 1e3 / frames.max(1) as f64
    );
    let fin = skelstream::lab::eval::evaluate(gt, &events, Stage::Final);
    println!("{}", fwd.summary_line());
    println!("{}", fin.summary_line());
    println!(
        "sharp turns (chain nodes turning by more than 45 degrees): forward {:.2}%, final {:.2}%",
        sharp_turns(&events, Stage::Forward) * 100.0,
        sharp_turns(&events, Stage::Final) * 100.0
    );
    println!(
        "endpoints beyond the rig's leaves, mean per frame: forward {:.2}, final {:.2}",
        extra_ends(gt, &fwd),
        extra_ends(gt, &fin)
    );
    if data.is_none() && (scan || a.iter().any(|x| x == "--bones")) {
        println!("{}", observed_line(&synth, &events));
    }
}

/// How kinked the skeletons of `stage` are: per frame, the fraction of
/// chain nodes (degree 2) whose two edges turn by more than 45°; the mean
/// over the frames. (Clean synthetic finals: about 0.2–2%; kinks from node
/// to node show as 5–10%.)
fn sharp_turns(events: &[Event], stage: Stage) -> f64 {
    let per_frame: Vec<f64> = events
        .iter()
        .filter_map(|e| match e {
            Event::Skeleton(s) if s.stage == stage => Some(s.skeleton()),
            _ => None,
        })
        .map(|s| {
            let adj = s.adjacency();
            let (mut chain, mut sharp) = (0usize, 0usize);
            for (i, nb) in adj.iter().enumerate() {
                if let [a, b] = nb[..] {
                    let (u, v) = (s.nodes[i] - s.nodes[a], s.nodes[b] - s.nodes[i]);
                    if u.norm() > 0.0 && v.norm() > 0.0 {
                        chain += 1;
                        sharp += usize::from(u.angle(&v) > std::f64::consts::FRAC_PI_4);
                    }
                }
            }
            sharp as f64 / chain.max(1) as f64
        })
        .collect();
    per_frame.iter().sum::<f64>() / per_frame.len().max(1) as f64
}

/// Spurious ends of the skeletons a report scored ([`Report::per_frame`]):
/// per frame that has one, its endpoints beyond the rig's leaves
/// ([`skelstream::lab::gt::GroundTruth::leaf_count`]; none when fewer); the
/// mean over those frames.
fn extra_ends(gt: &skelstream::lab::gt::GroundTruth, report: &Report) -> f64 {
    let extra: Vec<usize> = report
        .per_frame
        .iter()
        .filter(|f| f.present)
        .map(|f| f.endpoints.saturating_sub(gt.leaf_count(f.frame)))
        .collect();
    extra.iter().sum::<usize>() as f64 / extra.len().max(1) as f64
}

/// The rig of frame `t` as a skeleton (active bones, resampled every 1%
/// of the diagonal): a stand-in for a user-corrected key skeleton
/// (`KEY_GT=1`).
fn truth_skeleton(gt: &skelstream::lab::gt::GroundTruth, t: usize) -> skelstream::Skeleton {
    skelstream::geometry::graph_ops::resample(&gt.skeleton(t), 0.01 * gt.diag)
}

/// On a scan: how much of the rig the frames show ([`Synth::observed`]),
/// per frame and in any frame of the sequence (a bone sample named by its
/// bone and its place along it), and the final skeletons' recall over the
/// samples their own frame shows.
fn observed_line(synth: &Synth, events: &[Event]) -> String {
    use std::collections::HashSet;
    let gt = synth.ground_truth();
    let step = skelstream::lab::eval::SAMPLE_STEP * gt.diag;
    let frames = gt.frames.len();
    let seen: Vec<Vec<bool>> = (0..frames)
        .map(|t| synth.observed(t, &synth.frame_points(t)))
        .collect();
    let mut ever = HashSet::new();
    for (t, flags) in seen.iter().enumerate() {
        for (b, &o) in gt.bone_samples(t, step).iter().zip(flags) {
            if o {
                ever.insert((b.bone, b.k));
            }
        }
    }
    let (mut n, mut shown, mut shown_ever, mut hit) = (0usize, 0usize, 0usize, 0usize);
    // Per bone: samples, observed, recalled.
    let bones = gt.bones();
    let mut per = vec![[0usize; 3]; bones.len()];
    for e in events {
        let Event::Skeleton(s) = e else { continue };
        if s.stage != Stage::Final || s.frame >= frames {
            continue;
        }
        let sk =
            skelstream::geometry::kdtree::PointTree::new(&s.skeleton().sample(0.002 * gt.diag));
        for (b, &o) in gt.bone_samples(s.frame, step).iter().zip(&seen[s.frame]) {
            n += 1;
            shown += o as usize;
            shown_ever += ever.contains(&(b.bone, b.k)) as usize;
            let near = sk
                .nearest(&b.at)
                .is_some_and(|x| x.1 <= skelstream::lab::eval::RECALL_RADIUS * gt.diag);
            hit += (o && near) as usize;
            per[b.bone][0] += 1;
            per[b.bone][1] += o as usize;
            per[b.bone][2] += near as usize;
        }
    }
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let worst: Vec<String> = per
        .iter()
        .enumerate()
        .filter(|(_, c)| c[2] * 10 < c[0] * 9)
        .map(|(k, c)| {
            format!(
                "{} {:.0}/{:.0}",
                gt.joints[bones[k].1],
                pct(c[2], c[0]),
                pct(c[1], c[0])
            )
        })
        .collect();
    format!(
        "observed {:.1}% per frame, {:.1}% in some frame; final recall of observed {:.1}%\n\
         bones below 90% recall (recalled/observed %): {}",
        pct(shown, n),
        pct(shown_ever, n),
        pct(hit, shown),
        worst.join(", ")
    )
}
