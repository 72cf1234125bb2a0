//! Precision of one propagation step, stage by stage: the key skeleton of
//! frame 0 moved rigidly onto frame 1 (ICP), registered onto frame 1's
//! initial skeleton (§5.1–5.4), then tracked onto its points (and, for
//! comparison, tracked without the registration); each line is
//! the mean distance (percent of the diagonal) from the skeleton to the
//! ground-truth bones of frame 1, and the fraction of bone samples within
//! 3%.
//! `cargo run --release --example step_debug [SHAPE] [T] [PNG_DIR]`
use clap::ValueEnum;
use skelstream::geometry::kdtree::PointTree;
use skelstream::initial::{initial_skeleton, InitialParams};
use skelstream::keyframe::{keyframe_skeleton, KeyframeParams};
use skelstream::lab::gt::GroundTruth;
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::propagate::track::{track, Cloud, TrackParams};
use skelstream::register::{moved, propagate, RegisterParams};
use skelstream::window::{Window, WindowParams};
use skelstream::{Frame, Skeleton};

fn score(gt: &GroundTruth, t: usize, s: &Skeleton) -> String {
    let diag = gt.diag;
    let bones: Vec<_> = gt.bone_samples(t, 0.005).iter().map(|b| b.at).collect();
    let bt = PointTree::new(&bones);
    let samples = s.sample(0.005 * diag);
    let st = PointTree::new(&samples);
    let prec: f64 = samples
        .iter()
        .map(|p| bt.nearest(p).unwrap().1)
        .sum::<f64>()
        / samples.len() as f64;
    let rec = bones
        .iter()
        .filter(|b| st.nearest(b).unwrap().1 <= 0.03 * diag)
        .count() as f64
        / bones.len() as f64;
    format!(
        "precision {:.2}%  recall {:.1}%",
        prec / diag * 100.0,
        rec * 100.0
    )
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            ..Default::default()
        },
    );
    let gt = synth.ground_truth();
    // FROM=F: the key skeleton of frame F (default t − 1; t + 1 is a
    // backward step).
    let from: usize = std::env::var("FROM")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(t - 1);
    let released = Window::run(
        (0..t.max(from) + 3).map(|k| Frame::new(k, "s", synth.frame_points(k))),
        WindowParams::default(),
    );
    let at = |i: usize| {
        released
            .iter()
            .find(|w| w.center.as_ref().unwrap().frame.index == i)
            .unwrap()
    };
    let f0 = at(from).center.as_ref().unwrap().clone();
    let wt = at(t);
    let ft = wt.center.as_ref().unwrap();
    let key = keyframe_skeleton(&f0.frame.points, &KeyframeParams::default());
    println!("key on frame {from}:      {}", score(gt, from, &key));
    println!("key as is on {t}:     {}", score(gt, t, &key));
    let rigid = if from < t {
        moved(&key, &ft.to_prev.unwrap().1.transform.inverse())
    } else {
        moved(&key, &f0.to_prev.unwrap().1.transform)
    };
    println!("rigidly moved:      {}", score(gt, t, &rigid));
    let init = initial_skeleton(wt, None, &InitialParams::default(), 2).skeleton;
    println!("initial skeleton:   {}", score(gt, t, &init));
    let t0 = std::time::Instant::now();
    let reg = propagate(&rigid, &init, ft.diag, &RegisterParams::default(), 1);
    println!(
        "registered:         {}  ({:.1} ms)",
        score(gt, t, &reg),
        t0.elapsed().as_secs_f64() * 1e3
    );
    let d = TrackParams::default();
    let tr = track(&reg, &Cloud::new(&ft.frame.points, &d), ft.diag, &d);
    println!("tracked:            {}", score(gt, t, &tr));
    for n in [20000, 6000, 4000, 2000] {
        let t0 = std::time::Instant::now();
        let dn = TrackParams { points: n, ..d };
        let cloud = Cloud::new(&ft.frame.points, &dn);
        let x = track(&rigid, &cloud, ft.diag, &dn);
        println!(
            "tracked, no reg., {} points: {}  ({:.1} ms)",
            cloud.points.len(),
            score(gt, t, &x),
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    if let Some(dir) = a.get(3) {
        let dir = std::path::Path::new(dir);
        std::fs::create_dir_all(dir).unwrap();
        for (name, s) in [
            ("rigid", &rigid),
            ("init", &init),
            ("reg", &reg),
            ("tracked", &tr),
        ] {
            let truth = gt.segments(t);
            skelstream::output::render::render(
                &ft.frame.points,
                &truth,
                Some(s),
                &dir.join(format!("{name}.png")),
                400,
            )
            .unwrap();
        }
    }
    let own = keyframe_skeleton(&ft.frame.points, &KeyframeParams::default());
    println!("own key skeleton:   {}", score(gt, t, &own));
}
