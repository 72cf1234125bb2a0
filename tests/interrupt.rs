//! Nothing lost when a run is stopped: SIGINT finishes every frame read and
//! says so; a second signal exits at once; after `kill -9` every line
//! written is a whole event.

mod common;

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A synthetic walker stream of `frames` PLY frames of 3000 points.
fn stream(frames: usize) -> Vec<u8> {
    common::succeed([
        "synth",
        "walker",
        "-",
        "--frames",
        &frames.to_string(),
        "--points",
        "3000",
    ])
    .stdout
}

/// The frame boundaries of a concatenated PLY stream.
fn frame_starts(bytes: &[u8]) -> Vec<usize> {
    let mut starts: Vec<usize> = bytes
        .windows(4)
        .enumerate()
        .filter(|(k, w)| *w == b"ply\n" && (*k == 0 || bytes[k - 1] == b'\n'))
        .map(|(k, _)| k)
        .collect();
    starts.push(bytes.len());
    starts
}

/// `skelstream run - ARGS` fed `bytes` at `fps` frames a second; after
/// `after`, `signals` are sent `gap` apart. Returns the exit code, stdout
/// and the time from the first signal to the exit.
fn interrupted_run(
    bytes: Vec<u8>,
    fps: f64,
    after: Duration,
    signals: &[i32],
    gap: Duration,
) -> (Option<i32>, Vec<u8>, Duration) {
    let mut child = Command::new(common::bin())
        .args(["run", "-", "--quiet", "--key-every", "20"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        let starts = frame_starts(&bytes);
        for w in starts.windows(2) {
            if stdin.write_all(&bytes[w[0]..w[1]]).is_err() {
                return;
            }
            std::thread::sleep(Duration::from_secs_f64(1.0 / fps));
        }
    });
    let mut out = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        std::io::Read::read_to_end(&mut out, &mut v).unwrap();
        v
    });
    std::thread::sleep(after);
    let first = Instant::now();
    for (k, &sig) in signals.iter().enumerate() {
        if k > 0 {
            std::thread::sleep(gap);
        }
        // SAFETY: kill only sends a signal to the child's pid.
        unsafe {
            libc::kill(child.id() as i32, sig);
        }
    }
    let status = child.wait().unwrap();
    let took = first.elapsed();
    let stdout = reader.join().unwrap();
    drop(feeder);
    (status.code(), stdout, took)
}

#[test]
fn an_interrupted_run_finishes_every_frame_it_read() {
    let (code, stdout, _) = interrupted_run(
        stream(200),
        15.0,
        Duration::from_millis(2500),
        &[libc::SIGINT],
        Duration::ZERO,
    );
    assert_eq!(code, Some(130));
    let text = String::from_utf8(stdout).unwrap();
    let events: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let summary = events.last().unwrap();
    assert_eq!(summary["type"], "summary");
    assert_eq!(summary["interrupted"], true);
    // Every frame 0..n once, final or error; and no frame that was seen
    // live (a forward event) is left without its final.
    let read = common::check_accounting(&events);
    // Mid-segment: more frames than one key interval, fewer than sent.
    assert!(read > 20 && read < 200, "{read} frames read");
    assert_eq!(summary["frames"].as_u64(), Some(read as u64));
    let forward: Vec<u64> = common::of_type(&events, "skeleton")
        .iter()
        .filter(|e| e["stage"] == "forward")
        .map(|e| e["frame"].as_u64().unwrap())
        .collect();
    assert!(forward.iter().all(|&f| (f as usize) < read));
    let forward = forward.len();
    eprintln!(
        "interrupt: {read} frames read, {forward} forward, {read} final, summary interrupted"
    );
}

#[test]
fn a_second_signal_exits_at_once() {
    let (code, _, took) = interrupted_run(
        stream(120),
        30.0,
        Duration::from_millis(1500),
        &[libc::SIGTERM, libc::SIGTERM],
        Duration::from_millis(20),
    );
    assert_eq!(code, Some(143));
    assert!(took < Duration::from_secs(2), "{took:?}");
}

#[test]
fn after_kill_9_every_line_is_a_whole_event() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.ply");
    std::fs::write(&input, stream(150)).unwrap();
    let output = dir.path().join("out.ndjson");
    let mut child = Command::new(common::bin())
        .args(["run", &input.display().to_string(), "--quiet"])
        .stdout(std::fs::File::create(&output).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2000));
    child.kill().unwrap();
    child.wait().unwrap();
    let text = std::fs::read_to_string(&output).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() > 5, "{} lines before the kill", lines.len());
    assert!(text.ends_with('\n'), "the last line is whole");
    for l in &lines {
        let e: serde_json::Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"));
        assert!(e["type"].is_string());
    }
    eprintln!("kill -9: {} whole lines", lines.len());
}
