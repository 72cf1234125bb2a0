//! Stability of the key-frame skeleton under resampling: for every frame
//! of a sequence, the skeleton of the whole frame and of `SUBSETS` random
//! 70 % subsets of its points; a frame is stable when every subset's
//! skeleton has the whole frame's loops and endpoints.
//!
//! `cargo run --release --example resample_eval -- DIR...` (each `DIR` a
//! folder of frame files, e.g. `../shared/data/real/horse_walk/frames`);
//! `SET="keyframe.teasar.margin=0.04"` for any setting, `STRIDE=2` for
//! every second frame. Prints one line per folder: stable frames, and the
//! mean of |Δ ends| and |Δ loops| over all subsets.

#[path = "../common/mod.rs"]
mod common;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use skelstream::input::FrameReader;
use skelstream::stream::stages::key_skeleton;
use skelstream::Frame;

/// Random subsets per frame.
const SUBSETS: u64 = 5;
/// Share of the points a subset keeps.
const KEEP: f64 = 0.7;

fn main() {
    let config = common::config_from_env(skelstream::Config::default());
    let stride: usize = common::env_or("STRIDE", 1);
    for dir in std::env::args().skip(1) {
        let (mut frames, mut stable) = (0usize, 0usize);
        let (mut d_ends, mut d_loops, mut n) = (0usize, 0usize, 0usize);
        let reader = FrameReader::new(std::slice::from_ref(&dir), Default::default());
        for (t, item) in reader.enumerate().step_by(stride.max(1)) {
            let frame = match item {
                Ok(frame) => frame,
                Err(e) => {
                    eprintln!("{dir}: {e}");
                    continue;
                }
            };
            let whole = key_skeleton(&frame, &config).topology();
            let mut same = true;
            for seed in 0..SUBSETS {
                let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ (t as u64) << 8);
                let mut pts = frame.points.clone();
                pts.shuffle(&mut rng);
                pts.truncate((KEEP * pts.len() as f64) as usize);
                let sub = key_skeleton(&Frame::new(frame.index, "subset", pts), &config).topology();
                d_ends += whole.endpoints.abs_diff(sub.endpoints);
                d_loops += whole.loops.abs_diff(sub.loops);
                n += 1;
                same &= sub.endpoints == whole.endpoints && sub.loops == whole.loops;
            }
            frames += 1;
            stable += usize::from(same);
        }
        if frames == 0 {
            eprintln!("{dir}: no frame read (a folder of frame files, e.g. DIR/frames)");
            continue;
        }
        println!(
            "{dir}: stable {stable}/{frames} frames ({:.1} %), mean |d ends| {:.2}, mean |d loops| {:.2}",
            100.0 * stable as f64 / frames as f64,
            d_ends as f64 / n.max(1) as f64,
            d_loops as f64 / n.max(1) as f64
        );
    }
}
