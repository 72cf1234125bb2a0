//! What a new user runs into first: runs that read nothing, `-` for stdin
//! and stdout, a closed stdout, exit codes in `--help`, errors in words.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};

#[test]
fn a_run_that_reads_no_frame_says_so_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    // The sequence folder instead of its frames folder.
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    common::write(
        &dir.path().join("frames"),
        "frame_0000.xyz",
        &common::xyz(&common::tripod(300, 0.0)),
    );
    let seq = dir.path().display().to_string();
    let out = common::run(&["run", &seq, "--quiet"], &[]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no frame was read"), "{err}");
    assert!(err.contains("did you mean"), "{err}");
    // Every line on stdout is still an event: the summary.
    let ev = common::events(&out);
    assert_eq!(common::of_type(&ev, "summary").len(), 1);
    // Empty stdin.
    let out = common::run(&["run", "-", "--quiet"], &[]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("standard input was empty"));
    // The exit codes are in --help.
    let help = common::succeed(["run", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("Exit codes") && help.contains("no frame"),
        "{help}"
    );
}

#[test]
fn a_closed_stdout_ends_the_run_quietly() {
    let dir = tempfile::tempdir().unwrap();
    for t in 0..8 {
        let name = format!("frame_{t:04}.xyz");
        common::write(
            dir.path(),
            &name,
            &common::xyz(&common::tripod(3000, 0.01 * t as f64)),
        );
    }
    let mut child = Command::new(common::bin())
        .args(["run", &dir.path().display().to_string(), "--quiet"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one line, then close the pipe (as `| head -1` does).
    let mut first = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(!err.contains("skelstream:"), "{err}");
}

#[test]
fn a_dash_is_stdin_or_stdout_for_events_json_and_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().display().to_string();
    common::succeed(["synth", "walker", &d, "--frames", "6", "--points", "3000"]);
    let frames = format!("{d}/frames");
    let out = common::succeed(["run", &frames, "--quiet"]);
    let events = out.stdout;
    // eval --json -: the JSON on stdout, the summary line on stderr.
    let gt = format!("{d}/gt.json");
    let out = common::run(&["eval", &gt, "-", "--json", "-"], &events);
    assert!(out.status.success());
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["frames"], 6);
    assert!(String::from_utf8_lossy(&out.stderr).contains("recall"));
    // render --events - -o -: events from stdin, a PNG on stdout.
    let frame = format!("{frames}/frame_0002.ply");
    let out = common::run(
        &["render", &frame, "--events", "-", "--index", "2", "-o", "-"],
        &events,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(&out.stdout[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn errors_are_words_not_debug_text() {
    let dir = tempfile::tempdir().unwrap();
    let f = common::write(dir.path(), "a.xyz", &common::xyz(&common::tripod(500, 0.0)));
    let out = common::run(
        &[
            "render",
            &f.display().to_string(),
            "-o",
            "/nonexistent/dir/x.png",
        ],
        &[],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/nonexistent/dir/x.png") && err.contains("No such file"),
        "{err}"
    );
    assert!(!err.contains("Os {") && !err.contains("IoError("), "{err}");
}
