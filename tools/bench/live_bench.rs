//! The live view's cost and latency (`skelstream run - --serve`).
//!
//! 1. Speed: a walker of `POINTS` points a frame piped into `run -` as fast
//!    as it is taken, `FRAMES` frames, four ways — without the live view,
//!    serving with no page, with a page that reads the stream, with a page
//!    that never reads it (a stalled tab) — each twice, interleaved (the
//!    machine drifts): frames/s from the run's summary.
//! 2. Latency: the same frames paced at `FPS` a second into `run - --serve`
//!    with a page reading `/events`: for each frame, from its write on
//!    stdin to its first skeleton on stdout and on `/events`, and on the
//!    server's clock from its `points` message to its first skeleton
//!    message (mean and 95th percentile).
//!
//! `cargo run --release --example live_bench [FRAMES] [FPS] [POINTS]`
//! (default 150 frames, 10 frames/s, 20k points; build the binary first:
//! `cargo build --release`).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[path = "../common/mod.rs"]
mod common;

/// What reads the live view during a speed run.
#[derive(Clone, Copy, PartialEq)]
enum Page {
    /// No live view at all.
    Off,
    /// Served, no page.
    Unwatched,
    /// A page reading everything.
    Reading,
    /// A page that never reads.
    Stalled,
}

fn main() {
    let arg = |k: usize, d: f64| {
        std::env::args()
            .nth(k)
            .and_then(|a| a.parse().ok())
            .unwrap_or(d)
    };
    let (n, fps, points) = (
        arg(1, 150.0) as usize,
        arg(2, 10.0),
        arg(3, 20_000.0) as usize,
    );
    let frames = walker(n, points);
    println!("{n} walker frames of {points} points");
    println!("speed, frames fed as fast as they are taken (frames/s of the run's summary):");
    let pages = [
        ("without the live view", Page::Off),
        ("served, no page", Page::Unwatched),
        ("a page reading", Page::Reading),
        ("a stalled page", Page::Stalled),
    ];
    let mut rates = vec![Vec::new(); pages.len()];
    for _ in 0..2 {
        for (k, (_, page)) in pages.iter().enumerate() {
            rates[k].push(speed(&frames, *page));
        }
    }
    for ((name, _), r) in pages.iter().zip(&rates) {
        println!("  {name:22} {:.1} and {:.1}", r[0], r[1]);
    }
    latency(&frames, fps);
}

fn walker(n: usize, points: usize) -> Vec<Vec<u8>> {
    use skelstream::lab::synth::{stream_frames, Shape, SynthOptions};
    let options = SynthOptions {
        frames: n,
        points,
        ..Default::default()
    };
    stream_frames(Shape::Walker, &options)
}

/// Starts `run -` (with `--serve 127.0.0.1:0` when `serve`); the child and
/// the live view's address.
fn start(serve: bool) -> (Child, Option<SocketAddr>) {
    let mut args = vec!["run", "-", "--quiet"];
    if serve {
        args.extend(["--serve", "127.0.0.1:0"]);
    }
    let mut child = Command::new(common::skelstream_binary())
        .args(&args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    let mut stderr = BufReader::new(child.stderr.take().expect("stderr"));
    let addr = serve.then(|| {
        let mut line = String::new();
        loop {
            line.clear();
            assert!(
                stderr.read_line(&mut line).expect("stderr") > 0,
                "no address"
            );
            if let Some(url) = line.trim().split("live view at http://").nth(1) {
                break url.trim_end_matches('/').parse().expect("address");
            }
        }
    });
    std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink()));
    (child, addr)
}

/// Connects a page to `/events`.
fn page(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).expect("connect");
    write!(&s, "GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").expect("request");
    s
}

/// Frames/s of one unpaced run.
fn speed(frames: &[Vec<u8>], which: Page) -> f64 {
    let (mut child, addr) = start(which != Page::Off);
    let _page = match (which, addr) {
        (Page::Reading, Some(a)) => {
            let mut s = page(a);
            std::thread::spawn(move || std::io::copy(&mut s, &mut std::io::sink()));
            None
        }
        (Page::Stalled, Some(a)) => Some(page(a)),
        _ => None,
    };
    std::thread::sleep(Duration::from_millis(300));
    let mut stdin = child.stdin.take().expect("stdin");
    let data = frames.to_vec();
    let feeder = std::thread::spawn(move || {
        for f in &data {
            stdin.write_all(f).expect("write");
        }
    });
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("stdout");
    feeder.join().expect("feeder");
    assert!(child.wait().expect("wait").success(), "run failed");
    let summary: serde_json::Value =
        serde_json::from_str(out.lines().last().expect("a summary")).expect("json");
    summary["frames"].as_f64().unwrap_or(0.0) / summary["seconds"].as_f64().unwrap_or(1.0)
}

/// Mean and 95th percentile of milliseconds.
fn stats(mut ms: Vec<f64>) -> String {
    ms.sort_by(f64::total_cmp);
    let mean = ms.iter().sum::<f64>() / ms.len().max(1) as f64;
    let p95 = ms.get(ms.len() * 95 / 100).copied().unwrap_or(0.0);
    format!("{} frames: mean {mean:.0} ms, 95% {p95:.0} ms", ms.len())
}

fn latency(frames: &[Vec<u8>], fps: f64) {
    let n = frames.len();
    let (mut child, addr) = start(true);
    let addr = addr.expect("address");
    // The page: for each frame, when its first skeleton came (this clock)
    // and the server's `t` of its points and of that skeleton.
    let (tx, rx) = mpsc::channel();
    let stream = page(addr);
    let clock = Instant::now();
    let reader = std::thread::spawn(move || {
        let mut first = vec![None; n];
        let mut points_t = vec![None; n];
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            let Some(data) = line.strip_prefix("data: ") else {
                continue;
            };
            let v: serde_json::Value = serde_json::from_str(data).expect("json");
            let f = v["frame"].as_u64().map(|f| f as usize).filter(|&f| f < n);
            match (v["type"].as_str(), f) {
                (Some("points"), Some(f)) => points_t[f] = v["t"].as_f64(),
                (Some("skeleton"), Some(f)) if v["stage"] != "initial" && first[f].is_none() => {
                    first[f] = Some((clock.elapsed(), v["t"].as_f64()));
                }
                (Some("summary"), _) => break,
                _ => {}
            }
        }
        let _ = tx.send((first, points_t));
    });
    std::thread::sleep(Duration::from_millis(300));
    let mut stdin = child.stdin.take().expect("stdin");
    let data = frames.to_vec();
    let feeder = std::thread::spawn(move || {
        let mut written = Vec::with_capacity(data.len());
        for (k, f) in data.iter().enumerate() {
            let due = Duration::from_secs_f64(k as f64 / fps);
            if let Some(wait) = due.checked_sub(clock.elapsed()) {
                std::thread::sleep(wait);
            }
            written.push(clock.elapsed());
            stdin.write_all(f).expect("write");
        }
        written
    });
    let mut stdout_first = vec![None; n];
    for line in BufReader::new(child.stdout.take().expect("stdout"))
        .lines()
        .map_while(Result::ok)
    {
        let v: serde_json::Value = serde_json::from_str(&line).expect("json");
        if let Some(f) = v["frame"].as_u64().map(|f| f as usize).filter(|&f| f < n) {
            stdout_first[f].get_or_insert(clock.elapsed());
        }
    }
    let written = feeder.join().expect("feeder");
    assert!(child.wait().expect("wait").success(), "run failed");
    let (first, points_t) = rx.recv().expect("the page's times");
    reader.join().expect("reader");
    let since_write = |at: &[Option<Duration>]| {
        at.iter()
            .zip(&written)
            .filter_map(|(a, w)| a.map(|a| a.saturating_sub(*w).as_secs_f64() * 1e3))
            .collect::<Vec<_>>()
    };
    let sse: Vec<Option<Duration>> = first.iter().map(|f| f.map(|(at, _)| at)).collect();
    let server: Vec<f64> = first
        .iter()
        .zip(&points_t)
        .filter_map(|(f, p)| Some((f.as_ref()?.1? - (*p)?) * 1e3))
        .collect();
    println!("latency, {n} frames paced at {fps} frames/s, a page reading /events:");
    println!(
        "  write to first skeleton on stdout:   {}",
        stats(since_write(&stdout_first))
    );
    println!(
        "  write to first skeleton on /events:  {}",
        stats(since_write(&sse))
    );
    println!("  points to skeleton message (server): {}", stats(server));
}
