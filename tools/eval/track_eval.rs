//! How tracking ([`skelstream::propagate::track`]) treats a skeleton that is already
//! right: the rig of frame `T` (resampled every 1% of the diagonal) is
//! tracked onto frame `T`'s own points, round after round; each line is the
//! precision and recall against the rig after that many rounds. A tracker
//! that drifts on a static frame drifts along a sequence.
//! `cargo run --release --example track_eval [SHAPE] [T] [--scan]`
use clap::ValueEnum;
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::propagate::track::{track, Cloud, TrackParams};
use skelstream::Frame;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let scan = a.iter().any(|x| x == "--scan");
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: t + 1,
            ..Default::default()
        }
        .scanned(scan),
    );
    let gt = synth.ground_truth();
    let frame = Frame::new(t, "synth", synth.frame_points(t));
    let rig = skelstream::geometry::graph_ops::resample(&gt.skeleton(t), 0.01 * gt.diag);
    let p = TrackParams::default();
    let cloud = Cloud::new(&frame.points, &p);
    let one = TrackParams { rounds: 1, ..p };
    let mut s = rig.clone();
    let score = |s: &skelstream::Skeleton| {
        let r = skelstream::lab::eval::evaluate_skeleton(gt, t, s);
        format!(
            "precision {:.2}%  recall {:.1}%",
            r.precision * 100.0,
            r.recall * 100.0
        )
    };
    println!("round  0: {}", score(&s));
    if let Some(dir) = a.iter().find_map(|x| x.strip_prefix("--render=")) {
        let truth = gt.segments(t);
        let once = track(&s, &cloud, frame.diagonal(), &one);
        let tree = skelstream::geometry::kdtree::PointTree::new(&once.sample(0.002 * gt.diag));
        let bones = gt.bones();
        let seen = synth.observed(t, &frame.points);
        let mut per = vec![(0usize, 0usize, 0usize); bones.len()];
        for (b, o) in gt.bone_samples(t, 0.005 * gt.diag).iter().zip(seen) {
            let d = tree.nearest(&b.at).map_or(f64::INFINITY, |x| x.1);
            per[b.bone].0 += (d <= 0.03 * gt.diag) as usize;
            per[b.bone].1 += 1;
            per[b.bone].2 += o as usize;
        }
        // Mean move of the nodes nearest each bone's samples.
        let samples = gt.bone_samples(t, 0.005 * gt.diag);
        let st = skelstream::geometry::kdtree::PointTree::new(
            &samples.iter().map(|b| b.at).collect::<Vec<_>>(),
        );
        let mut mv = vec![(skelstream::Vector::zeros(), 0usize); bones.len()];
        for (p, q) in s.nodes.iter().zip(&once.nodes) {
            let (j, _) = st.nearest(p).unwrap();
            mv[samples[j].bone].0 += (q - p) / gt.diag;
            mv[samples[j].bone].1 += 1;
        }
        for (k, (m, n)) in mv.iter().enumerate() {
            if *n > 0 {
                let m = m / *n as f64;
                println!(
                    "  move {:>10}: {:6.3} {:6.3} {:6.3} (|{:.3}|, {} nodes)",
                    gt.joints[bones[k].1],
                    m.x,
                    m.y,
                    m.z,
                    m.norm(),
                    n
                );
            }
        }
        for (k, (h, n, o)) in per.iter().enumerate() {
            if h < n {
                println!(
                    "  {}: {h}/{n} recalled, {o} observed",
                    gt.joints[bones[k].1]
                );
            }
        }
        std::fs::create_dir_all(dir).unwrap();
        skelstream::output::render::render(
            &cloud.points,
            &truth,
            Some(&once),
            &std::path::Path::new(dir).join("once.png"),
            500,
        )
        .unwrap();
    }
    for round in 1..=10 {
        s = track(&s, &cloud, frame.diagonal(), &one);
        if round == 1 || round % 3 == 1 || round == 10 {
            println!("round {round:2}: {}", score(&s));
        }
    }
}
