//! Registration-based propagation on a synthetic sequence (or real frames,
//! `DATA` below), in process and in order (every key skeleton available at
//! once): per-frame metrics of the forward skeletons, then the sequence's
//! forward and final metrics, and the time per propagation step.
//! `cargo run --release --example propagate_eval [SHAPE] [FRAMES] [KEY_EVERY]
//! [--scan] [--forward-only] [--render=DIR]` (`RENDER_FRAMES=1,5`: which
//! frames' forward and final skeletons to draw) (KEY_EVERY 0: keys at the
//! first and last frames only). Parameter studies: the `TRACK_*` variables
//! of [`track_params`], `SUPPORT` (the merger's support, default 0.04) and
//! `CHECK_RADII=0` (the registration unchecked by the key's radii),
//! `ARTICULATE=0` (no branch follows its own points between frames),
//! `TIME_SMOOTHING` (passes, default 1), `OUTPUT_SMOOTHING` (Laplacian
//! steps on each forward and final skeleton written, default 2), `CONFORM`
//! (the merger's conform, default 0.08), `SEED` (the synthetic
//! sequence's), `SPEED` (its motion's speed factor, `synth --speed`; not
//! with `DATA`), `KEY_GT=1` (the rig as
//! key skeletons, a stand-in for user-corrected ones), `REG_RELAX` (relaxation
//! steps of the registration's deformation, default 3), `REG_RADIUS` and
//! `REG_MAX_MOVE` (its correspondence radius and largest move, defaults
//! 0.08 and 0.02), `DATA=DIR` (the
//! frames of `DIR/frames` and the rig of `DIR/gt.json`, e.g. the real
//! character in `../shared/data`, instead of a synthetic sequence),
//! `EVENTS=FILE` (write every event there), `L1_MIN_CENTRED` (the key
//! skeletons' `L1Params::min_centred`; 0 keeps the short branches no
//! section closes round). Last, how kinked the forward and final
//! skeletons are ([`sharp_turns`]) and how many endpoints they have beyond
//! the rig's leaves ([`extra_ends`]); on a scan, how much of the rig the
//! frames show ([`observed_line`]).

use clap::ValueEnum;
use skelstream::config::{Config, Mode};
use skelstream::initial::{initial_skeleton, Initial, InitialParams};
use skelstream::keyframe::{l1_medial_skeleton, L1Params};
use skelstream::lab::eval::Report;
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::output::event::{Event, Stage};
use skelstream::propagate::segment::{Live, LiveFrame, Merger, MergerParams};
use skelstream::register::RegisterParams;
use skelstream::window::{Window, WindowParams};
use skelstream::Frame;
use std::sync::Arc;
use std::time::Instant;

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
    let released = Window::run(
        points
            .iter()
            .enumerate()
            .map(|(t, p)| Frame::new(t, "synth", p.clone())),
        WindowParams::default(),
    );
    let defaults = MergerParams::default();
    let mut merger = Merger::new(MergerParams {
        forward_only: a.iter().any(|x| x == "--forward-only"),
        check_radii: std::env::var("CHECK_RADII").map_or(true, |v| v != "0"),
        articulate: defaults
            .articulate
            .filter(|_| std::env::var("ARTICULATE").map_or(true, |v| v != "0")),
        register: {
            // REG_RELAX: relaxation steps of the registration's deformation.
            let d = RegisterParams::default();
            RegisterParams {
                deform: skelstream::register::deform::DeformParams {
                    relaxations: env_or("REG_RELAX", d.deform.relaxations),
                    ..d.deform
                },
                radius: env_or("REG_RADIUS", d.radius),
                max_move: env_or("REG_MAX_MOVE", d.max_move),
                ..d
            }
        },
        track: track_params(),
        conform: env_or("CONFORM", defaults.conform),
        support: env_or("SUPPORT", defaults.support),
        output_smoothing: env_or("OUTPUT_SMOOTHING", defaults.output_smoothing),
        time_smoothing: env_or("TIME_SMOOTHING", defaults.time_smoothing),
        ..defaults
    });
    let mut events: Vec<Event> = Vec::new();
    let mut warm: Option<Initial> = None;
    // What the pipeline gives its propagation.
    let initial_params = Config {
        mode: Mode::Propagate,
        ..Config::default()
    }
    .initial_params();
    // INITIAL_ADOPT: the initial extractor's adopt_every.
    let initial_params = InitialParams {
        adopt_every: env_or("INITIAL_ADOPT", initial_params.adopt_every),
        ..initial_params
    };
    // L1_MIN_CENTRED: the key skeletons' L1Params::min_centred.
    let key_params = L1Params {
        min_centred: env_or("L1_MIN_CENTRED", L1Params::default().min_centred),
        ..L1Params::default()
    };
    let (mut t_key, mut t_live, mut nk) = (0.0, 0.0, 0);
    for w in &released {
        let Ok(c) = &w.center else { continue };
        let s = c.frame.index;
        let key = s == 0 || (every > 0 && s % every == 0) || s + 1 == frames;
        if key {
            let t = Instant::now();
            let k = if std::env::var("KEY_GT").is_ok_and(|v| v == "1") {
                truth_skeleton(&truth, s)
            } else {
                l1_medial_skeleton(&c.frame.points, &key_params, 1 ^ s as u64)
            };
            t_key += t.elapsed().as_secs_f64();
            nk += 1;
            events.extend(merger.key(s, k));
        }
        let start = warm
            .as_ref()
            .zip(c.to_prev)
            .map(|(last, (_, a)): (&Initial, _)| last.warm_start(&a.transform));
        let mut init = initial_skeleton(w, start.as_ref(), &initial_params, 1 ^ s as u64);
        let skeleton = std::mem::take(&mut init.skeleton);
        warm = Some(init);
        let live = LiveFrame {
            index: s,
            key,
            points: c.frame.points.len(),
            warnings: vec![],
            skeleton,
            to_prev: c.to_prev.map(|(k, a)| (k, a.transform)),
            diag: c.diag,
            cloud: Arc::new(skelstream::propagate::track::Cloud::new(
                &c.frame.points,
                &track_params(),
            )),
        };
        let t = Instant::now();
        events.extend(merger.live(Live::Frame(live)));
        t_live += t.elapsed().as_secs_f64();
    }
    events.extend(merger.finish());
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
        "key {:.0} ms each ({nk}), merger {:.1} ms/frame (forward + backward + combine)",
        t_key * 1e3 / nk.max(1) as f64,
        t_live * 1e3 / frames as f64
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

/// Tracking parameters, from `TRACK_POINTS`, `TRACK_ROUNDS`,
/// `TRACK_BACK_ROUNDS`, `TRACK_K`, `TRACK_REACH`, `TRACK_STRIDE`,
/// `TRACK_RETRY` and `TRACK_ED_SPACING` if set.
fn track_params() -> skelstream::propagate::track::TrackParams {
    let d = skelstream::propagate::track::TrackParams::default();
    skelstream::propagate::track::TrackParams {
        points: env_or("TRACK_POINTS", d.points),
        rounds: env_or("TRACK_ROUNDS", d.rounds),
        neighbours: env_or("TRACK_K", d.neighbours),
        backward_rounds: env_or("TRACK_BACK_ROUNDS", d.backward_rounds),
        sections: skelstream::keyframe::recentre::RecentreParams {
            reach: env_or("TRACK_REACH", d.sections.reach),
            stride: env_or("TRACK_STRIDE", d.sections.stride),
            retry: env_or("TRACK_RETRY", d.sections.retry as usize) == 1,
        },
        fill: skelstream::register::deform::DeformParams {
            node_spacing: env_or("TRACK_ED_SPACING", d.fill.node_spacing),
            ..d.fill
        },
        ..d
    }
}
