//! Reader benchmark: frames/s and MB/s for a stream of ASCII and binary PLY
//! frames of 20k points, read through the same `FrameReader` that
//! `skelstream run -` uses.
//!
//! `cargo run --release --example read_bench [frames]`

use skelstream::input::{FrameReader, ReadLimits};
use skelstream::output::files::write_point_cloud_ply;
use skelstream::Point;
use std::time::Instant;

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let n = 20_000;
    let points: Vec<Point> = (0..n)
        .map(|i| {
            let f = i as f64;
            Point::new(
                (f * 0.754).sin(),
                (f * 0.569).cos(),
                (f * 0.123).sin() * 2.0,
            )
        })
        .collect();
    println!("frames of {n} points, {frames} frames per stream");
    for (name, binary) in [("binary little-endian float", true), ("ascii", false)] {
        let mut one = Vec::new();
        write_point_cloud_ply(&mut one, &points, binary).unwrap();
        let stream: Vec<u8> = one
            .iter()
            .copied()
            .cycle()
            .take(one.len() * frames)
            .collect();
        let bytes = stream.len();
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let data = stream.clone();
            let t = Instant::now();
            let mut count = 0;
            for item in FrameReader::from_reader(
                Box::new(std::io::Cursor::new(data)),
                ReadLimits::default(),
            ) {
                let f = item.expect("frame reads");
                assert_eq!(f.points.len(), n);
                count += 1;
            }
            assert_eq!(count, frames);
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!(
            "{name:>28}: {:8.1} frames/s  {:8.1} MB/s  ({:.2} MB/frame, best of 3)",
            frames as f64 / best,
            bytes as f64 / best / 1e6,
            one.len() as f64 / 1e6
        );
    }
}
