//! Speed of the whole pipeline (`skelstream run`, default mode, key frame
//! every 30) on a walker of 20k points a frame: the run on the first `N/2`
//! frames and on all `N` (default 300), each stage's mean time from
//! `--stats`, and the steady rate `N/2 / (t_N − t_{N/2})`, which leaves out
//! what a run pays once (waiting for the first key skeleton, the last
//! segment's backward pass).
//!
//! `cargo run --release --example pipeline_bench [N] [ROUNDS]` (build the
//! binary first: `cargo build --release`). With ROUNDS > 1 the pair of
//! runs is repeated and the median steady rate printed too: on a machine
//! whose speed drifts, one difference of two runs is a noisy number.

use std::process::Command;
use std::time::Instant;

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let bin = common::skelstream_binary();
    let arg = |k: usize, default: usize| {
        std::env::args()
            .nth(k)
            .and_then(|a| a.parse().ok())
            .unwrap_or(default)
    };
    let (n, rounds) = (arg(1, 300), arg(2, 1).max(1));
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
    let mut rates = Vec::new();
    for round in 0..rounds {
        let rate = steady_rate(&bin, &files, n, round == 0);
        println!("steady rate (frames {}..{}): {rate:.1} frames/s", n / 2, n);
        rates.push(rate);
    }
    if rounds > 1 {
        rates.sort_by(f64::total_cmp);
        println!(
            "median steady rate over {rounds} rounds: {:.1} frames/s",
            rates[rounds / 2]
        );
    }
}

/// Runs the first `n / 2` of `files` and all `n`, printing each run's rate
/// (and with `stages`, each stage's time per item of the longer run), and
/// returns the steady rate `n/2 / (t_n − t_{n/2})`.
fn steady_rate(bin: &std::path::Path, files: &[std::path::PathBuf], n: usize, stages: bool) -> f64 {
    let mut times = Vec::new();
    for count in [n / 2, n] {
        let start = Instant::now();
        let run = Command::new(bin)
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
        if count == n && stages {
            for line in String::from_utf8_lossy(&run.stderr).lines() {
                if line.starts_with("  ") {
                    println!("{line}");
                }
            }
        }
        times.push(seconds);
    }
    (n - n / 2) as f64 / (times[1] - times[0])
}
