//! Key-frame skeleton speed: milliseconds per frame of
//! `keyframe_skeleton` with the default parameters at 5k, 20k and 80k
//! points (median of a few runs) for a few synthetic shapes, and the cost
//! per 1000 points (about constant when the cost is linear).
//!
//! `cargo run --release --example keyframe_bench [runs] [--scan]`

use skelstream::keyframe::{keyframe_skeleton, KeyframeParams};
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5).max(1);
    let scan = args.iter().any(|a| a == "--scan");
    println!(
        "median of {runs} runs, {} rayon threads{}",
        rayon::current_num_threads(),
        if scan {
            ", single-view scan + 0.5% noise + 1% outliers"
        } else {
            ""
        }
    );
    println!(
        "{:>9} {:>7} {:>9} {:>12}",
        "shape", "points", "ms/frame", "ms/1k points"
    );
    for shape in [Shape::Walker, Shape::Quadruped, Shape::Octopus] {
        for points in [5_000, 20_000, 80_000] {
            let synth = Synth::new(
                shape,
                &SynthOptions {
                    frames: 60,
                    points,
                    ..Default::default()
                }
                .scanned(scan),
            );
            let cloud = synth.frame_points(13);
            let mut ms: Vec<f64> = (0..runs)
                .map(|_| {
                    let start = Instant::now();
                    let s = keyframe_skeleton(&cloud, &KeyframeParams::default());
                    std::hint::black_box(&s);
                    start.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            ms.sort_by(f64::total_cmp);
            let median = ms[ms.len() / 2];
            println!(
                "{:>9} {:>7} {:>9.0} {:>12.2}",
                shape.name(),
                cloud.len(),
                median,
                median / (cloud.len() as f64 / 1000.0)
            );
        }
    }
}
