//! Peak memory of `skelstream run` over long streams: frames are
//! synthesized on the fly by `skelstream synth walker -` and piped in, for
//! 300 and then 3000 frames of 20k points; `--stats` reports the run's peak
//! resident memory.
//!
//! `cargo run --release --example memory_bench [frames...]` (build the
//! binary first: `cargo build --release`).

use std::process::{Command, Stdio};
use std::time::Instant;

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let bin = common::skelstream_binary();
    let counts: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let counts = if counts.is_empty() {
        vec![300, 3000]
    } else {
        counts
    };
    let mut peaks = Vec::new();
    for n in counts {
        let start = Instant::now();
        let mut synth = Command::new(&bin)
            .args([
                "synth",
                "walker",
                "-",
                "--frames",
                &n.to_string(),
                "--points",
                "20000",
            ])
            .stdout(Stdio::piped())
            .spawn()
            .expect("synth");
        let run = Command::new(&bin)
            .args(["run", "-", "--quiet", "--stats"])
            .env("RUST_LOG", "warn")
            .stdin(synth.stdout.take().expect("pipe"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .expect("run");
        synth.wait().expect("synth exits");
        let stderr = String::from_utf8_lossy(&run.stderr);
        let peak = stderr
            .lines()
            .find_map(|l| {
                l.trim()
                    .strip_prefix("peak memory ")?
                    .strip_suffix(" MiB")?
                    .parse::<f64>()
                    .ok()
            })
            .expect("--stats prints the peak memory");
        let fps = stderr
            .lines()
            .find(|l| l.contains("frames/s"))
            .unwrap_or_default()
            .to_string();
        println!(
            "{n:>5} frames: peak {peak:7.1} MiB   ({fps}; {:.0} s)",
            start.elapsed().as_secs_f64()
        );
        peaks.push((n, peak));
    }
    if let (Some(a), Some(b)) = (peaks.first(), peaks.last()) {
        println!(
            "peak at {} frames / peak at {} frames = {:.3}",
            b.0,
            a.0,
            b.1 / a.1
        );
    }
}
