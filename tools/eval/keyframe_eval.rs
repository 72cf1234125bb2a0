//! Key-frame skeleton quality and speed on the synthetic shapes: for each
//! shape and a few poses, the key-frame skeleton of one frame scored
//! against the rig (precision, recall, components, loops, endpoints vs. the
//! rig's leaves) with its time.
//!
//! `cargo run --release --example keyframe_eval [points] [SHAPE] [--scan]
//! [--contraction|--level-sets] [--bones] [--bone=NAME] [--poses=0,13,27,41]`:
//! `--contraction` runs Huang et al.'s contraction and `--level-sets` the
//! level sets on every frame instead of the default (the solid's medial
//! tree where the surface closes),
//! `--bones` prints the bones with missed samples (`name:hit/total`),
//! `--bone=NAME` every sample of one bone with its distance. `SEED` sets
//! the synthetic sequence's seed (default 1).

use skelstream::config::KeyExtractor;
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::stream::stages::key_skeleton;
use skelstream::Frame;
use std::time::Instant;

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let points: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let scan = args.iter().any(|a| a == "--scan");
    // SET="keyframe.band=0.04": parameter studies (any setting, as
    // `skelstream run --set` takes them).
    let mut config = common::config_from_env(skelstream::Config::default());
    if args.iter().any(|a| a == "--contraction") {
        config.key_extractor = KeyExtractor::Contraction;
    } else if args.iter().any(|a| a == "--level-sets") {
        config.key_extractor = KeyExtractor::LevelSets;
    }
    let only: Option<&String> = args
        .iter()
        .skip(1)
        .find(|a| !a.starts_with("--") && a.parse::<usize>().is_err());
    let poses: Vec<usize> = args
        .iter()
        .find_map(|a| a.strip_prefix("--poses="))
        .map(|s| s.split(',').filter_map(|t| t.parse().ok()).collect())
        .unwrap_or_else(|| vec![0, 13, 27, 41]);
    println!(
        "{points} points, poses {poses:?}{}",
        if scan {
            ", scan + 0.5% noise + 1% outliers"
        } else {
            ""
        }
    );
    for shape in Shape::ALL {
        if only.is_some_and(|o| o != shape.name()) {
            continue;
        }
        let opts = SynthOptions {
            frames: 60,
            points,
            // SEED: the synthetic sequence's seed (default 1).
            seed: common::env_or("SEED", 1),
            ..Default::default()
        }
        .scanned(scan);
        let synth = Synth::new(shape, &opts);
        let gt = synth.ground_truth();
        for &t in &poses {
            let frame = Frame::new(t, "synth", synth.frame_points(t));
            let start = Instant::now();
            // Index 0: the seed (the contraction's) is `config.seed` itself.
            let s = key_skeleton(&Frame::new(0, "synth", frame.points.clone()), &config);
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let r = skelstream::lab::eval::evaluate_skeleton(gt, t, &s);
            let topo = s.topology();
            let (seen, seen_recall) = observed(&synth, t, &frame.points, &s);
            if args.iter().any(|a| a == "--bones") {
                let sk = s.sample(0.002 * gt.diag);
                let tree = skelstream::geometry::kdtree::PointTree::new(&sk);
                let bones = gt.bones();
                let mut per = vec![(0usize, 0usize); bones.len()];
                for b in gt.bone_samples(t, 0.005 * gt.diag) {
                    let d = tree.nearest(&b.at).map_or(f64::INFINITY, |x| x.1);
                    per[b.bone].1 += 1;
                    per[b.bone].0 += (d <= 0.03 * gt.diag) as usize;
                }
                let worst: Vec<String> = per
                    .iter()
                    .enumerate()
                    .filter(|(_, (h, n))| h < n)
                    .map(|(k, (h, n))| format!("{}:{}/{}", gt.joints[bones[k].1], h, n))
                    .collect();
                println!("    missed: {}", worst.join(" "));
                if let Some(name) = args.iter().find_map(|a| a.strip_prefix("--bone=")) {
                    for b in gt.bone_samples(t, 0.005 * gt.diag) {
                        if gt.joints[bones[b.bone].1] == name {
                            let (k, d) = tree.nearest(&b.at).unwrap();
                            println!(
                                "      {:?} -> {:.3} diag (nearest {:?})",
                                b.at.coords.as_slice(),
                                d / gt.diag,
                                sk[k].coords.as_slice()
                            );
                        }
                    }
                }
            }
            println!(
                "{:>9} t={t:<2} {:6.0} ms  precision {:5.2}%  recall {:5.1}%  observed {:5.1}%  recall of observed {:5.1}%  components {}  loops {}  endpoints {} (rig leaves {})  junctions {}  nodes {}",
                shape.name(),
                ms,
                r.precision * 100.0,
                r.recall * 100.0,
                seen * 100.0,
                seen_recall * 100.0,
                topo.components,
                topo.loops,
                topo.endpoints,
                gt.leaf_count(t),
                topo.junctions,
                s.len()
            );
        }
    }
}

/// How much of frame `t`'s rig its points show ([`Synth::observed`]) and
/// how much of that the skeleton `s` recalls: (observed fraction, recall
/// over observed samples).
fn observed(
    synth: &Synth,
    t: usize,
    points: &[skelstream::Point],
    s: &skelstream::Skeleton,
) -> (f64, f64) {
    let gt = synth.ground_truth();
    let seen = synth.observed(t, points);
    let sk = skelstream::geometry::kdtree::PointTree::new(&s.sample(0.002 * gt.diag));
    let samples = gt.bone_samples(t, skelstream::lab::eval::SAMPLE_STEP * gt.diag);
    let hit = samples
        .iter()
        .zip(&seen)
        .filter(|(b, &o)| {
            o && sk
                .nearest(&b.at)
                .is_some_and(|x| x.1 <= skelstream::lab::eval::RECALL_RADIUS * gt.diag)
        })
        .count();
    let n = seen.iter().filter(|&&o| o).count();
    (
        n as f64 / seen.len().max(1) as f64,
        hit as f64 / n.max(1) as f64,
    )
}
