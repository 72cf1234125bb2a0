//! Live latency of the whole pipeline (`skelstream run -`, default mode,
//! key frame every 30) with frames paced as a scanner sends them: a walker
//! of 20k points a frame written to stdin at `FPS` frames a second; for
//! each frame, the time from its write to its first `forward` event and to
//! its `final` event (mean, 95th percentile, largest). A forward event
//! cannot come before frame `s + r` (r = 2) is read: at 20 frames/s that
//! is 100 ms of waiting in any run.
//!
//! `cargo run --release --example latency_bench [FRAMES] [FPS]` (default
//! 150 frames at 20 frames/s; build the binary first: `cargo build
//! --release`).

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let bin = common::skelstream_binary();
    let arg = |k: usize, d: f64| {
        std::env::args()
            .nth(k)
            .and_then(|a| a.parse().ok())
            .unwrap_or(d)
    };
    let (n, fps) = (arg(1, 150.0) as usize, arg(2, 20.0));
    use skelstream::lab::synth::{stream_frames, Shape, SynthOptions};
    let options = SynthOptions {
        frames: n,
        points: 20_000,
        ..Default::default()
    };
    let frames = stream_frames(Shape::Walker, &options);
    let mut child = Command::new(&bin)
        .args(["run", "-", "--quiet"])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("run");
    std::thread::sleep(Duration::from_millis(1000));
    let start = Instant::now();
    let mut stdin = child.stdin.take().expect("stdin");
    let feeder = std::thread::spawn(move || {
        let mut written = Vec::with_capacity(frames.len());
        for (k, f) in frames.iter().enumerate() {
            let due = Duration::from_secs_f64(k as f64 / fps);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            written.push(start.elapsed());
            stdin.write_all(f).expect("write");
            stdin.flush().expect("flush");
        }
        written
    });
    let (mut forward, mut last) = (vec![None; n], vec![None; n]);
    for line in BufReader::new(child.stdout.take().expect("stdout")).lines() {
        let v: serde_json::Value = serde_json::from_str(&line.expect("line")).expect("json");
        let (Some(f), Some(stage)) = (v["frame"].as_u64(), v["stage"].as_str()) else {
            continue;
        };
        let at = start.elapsed();
        match stage {
            "forward" => forward[f as usize].get_or_insert(at),
            "final" => last[f as usize].get_or_insert(at),
            _ => continue,
        };
    }
    let written = feeder.join().expect("feeder");
    assert!(child.wait().expect("wait").success(), "run failed");
    let report = |name: &str, at: &[Option<Duration>]| {
        let mut ms: Vec<f64> = at
            .iter()
            .zip(&written)
            .filter_map(|(a, w)| a.map(|a| (a.saturating_sub(*w)).as_secs_f64() * 1e3))
            .collect();
        ms.sort_by(f64::total_cmp);
        let mean = ms.iter().sum::<f64>() / ms.len().max(1) as f64;
        let p95 = ms.get(ms.len() * 95 / 100).copied().unwrap_or(0.0);
        println!(
            "{name:8} {} frames: mean {mean:.0} ms, 95% {p95:.0} ms, max {:.0} ms",
            ms.len(),
            ms.last().copied().unwrap_or(0.0)
        );
    };
    println!("{n} frames of 20k points at {fps} frames/s");
    report("forward", &forward);
    report("final", &last);
}
