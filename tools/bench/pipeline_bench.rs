//! Speed of the whole pipeline (`skelstream run`, default mode, key frame
//! every 30) on a walker of 20k points a frame: the run on the first `N/2`
//! frames and on all `N` (default 300), each stage's mean time from
//! `--stats`, and the steady rate `N/2 / (t_N − t_{N/2})`, which leaves out
//! what a run pays once (waiting for the first key skeleton, the last
//! segment's backward pass).
//!
//! `cargo run --release --example pipeline_bench [N]` (build the binary
//! first: `cargo build --release`).

use std::process::Command;
use std::time::Instant;

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let bin = common::skelstream_binary();
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(300);
    let dir = tempfile::tempdir().expect("temp dir");
    let out = Command::new(&bin)
        .args(["synth", "walker"])
        .arg(dir.path())
        .args(["--frames", &n.to_string(), "--points", "20000"])
        .output()
        .expect("synth");
    assert!(out.status.success(), "synth failed");
    let mut files: Vec<_> = std::fs::read_dir(dir.path().join("frames"))
        .expect("frames")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    let mut times = Vec::new();
    for count in [n / 2, n] {
        let start = Instant::now();
        let run = Command::new(&bin)
            .arg("run")
            .args(&files[..count])
            .args(["--quiet", "--stats"])
            .env("RUST_LOG", "warn")
            .output()
            .expect("run");
        let seconds = start.elapsed().as_secs_f64();
        assert!(run.status.success(), "run failed");
        println!(
            "{count} frames in {seconds:.2} s: {:.1} frames/s",
            count as f64 / seconds
        );
        if count == n {
            for line in String::from_utf8_lossy(&run.stderr).lines() {
                if line.starts_with("  ") {
                    println!("{line}");
                }
            }
        }
        times.push(seconds);
    }
    println!(
        "steady rate (frames {}..{}): {:.1} frames/s",
        n / 2,
        n,
        (n - n / 2) as f64 / (times[1] - times[0])
    );
}
