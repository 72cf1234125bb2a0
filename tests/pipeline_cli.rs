//! End-to-end: synth → run → eval through the binary; stdin and directory
//! forms agree; determinism.

mod common;
use common::*;
use std::process::Command;

fn synth(shape: &str, dir: &std::path::Path, extra: &[&str]) {
    let mut args = vec![
        "synth",
        shape,
        dir.to_str().unwrap(),
        "--frames",
        "6",
        "--points",
        "4000",
    ];
    args.extend_from_slice(extra);
    let out = Command::new(bin()).args(&args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The skeleton event lines, forward ones first then final ones, each in
/// the order written. (Events of one stage come in frame order; how the
/// stages interleave depends on thread timing, their content does not.)
fn skeleton_lines(stdout: &[u8]) -> Vec<String> {
    let text = String::from_utf8(stdout.to_vec()).unwrap();
    let of = |stage: &str| {
        text.lines()
            .filter(|l| {
                l.contains("\"type\":\"skeleton\"") && l.contains(&format!("\"stage\":\"{stage}\""))
            })
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let mut out = of("forward");
    out.extend(of("final"));
    out
}

#[test]
fn piped_stream_gives_the_same_events_as_the_directory() {
    let dir = tempfile::tempdir().unwrap();
    synth("walker", dir.path(), &[]);
    let frames = dir.path().join("frames");
    let from_dir = Command::new(bin())
        .args(["run", frames.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(from_dir.status.success());
    let mut cat = Vec::new();
    for f in skelstream::input::list_frame_files(&frames).unwrap() {
        cat.extend(std::fs::read(f).unwrap());
    }
    let from_stdin = run(&["run", "-"], &cat);
    assert!(from_stdin.status.success());
    let (a, b) = (
        skeleton_lines(&from_dir.stdout),
        skeleton_lines(&from_stdin.stdout),
    );
    assert_eq!(
        a.len(),
        12,
        "a forward and a final event for each of 6 frames"
    );
    assert_eq!(a, b, "cat frames | run - must equal run DIR");
}

#[test]
fn synth_is_deterministic_and_seed_matters() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    synth(
        "quadruped",
        a.path(),
        &[
            "--seed",
            "5",
            "--noise",
            "0.005",
            "--outliers",
            "0.01",
            "--scan",
            "--holes",
            "2",
        ],
    );
    synth(
        "quadruped",
        b.path(),
        &[
            "--seed",
            "5",
            "--noise",
            "0.005",
            "--outliers",
            "0.01",
            "--scan",
            "--holes",
            "2",
        ],
    );
    synth(
        "quadruped",
        c.path(),
        &[
            "--seed",
            "6",
            "--noise",
            "0.005",
            "--outliers",
            "0.01",
            "--scan",
            "--holes",
            "2",
        ],
    );
    let read = |d: &tempfile::TempDir, f: &str| std::fs::read(d.path().join(f)).unwrap();
    for f in ["frames/frame_0000.ply", "frames/frame_0005.ply", "gt.json"] {
        assert_eq!(read(&a, f), read(&b, f), "{f} differs between equal seeds");
    }
    assert_ne!(
        read(&a, "frames/frame_0003.ply"),
        read(&c, "frames/frame_0003.ply")
    );
}

#[test]
fn run_is_deterministic_and_eval_scores_it() {
    let dir = tempfile::tempdir().unwrap();
    synth("octopus", dir.path(), &[]);
    let frames = dir.path().join("frames");
    let run1 = Command::new(bin())
        .args(["run", frames.to_str().unwrap()])
        .output()
        .unwrap();
    let run2 = Command::new(bin())
        .args(["--threads", "1", "run", frames.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        skeleton_lines(&run1.stdout),
        skeleton_lines(&run2.stdout),
        "thread count changed the output"
    );
    let events = dir.path().join("e.ndjson");
    std::fs::write(&events, &run1.stdout).unwrap();
    let json = dir.path().join("report.json");
    let gt = dir.path().join("gt.json");
    let out = Command::new(bin())
        .args([
            "eval",
            gt.to_str().unwrap(),
            events.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = String::from_utf8(out.stdout).unwrap();
    assert!(
        line.contains("recall") && line.contains("frames 6"),
        "{line}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    assert_eq!(report["per_frame"].as_array().unwrap().len(), 6);
    let recall = report["recall"].as_f64().unwrap();
    assert!(recall > 0.3 && recall <= 1.0, "{recall}");
}

#[test]
fn demo_runs_and_prints_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin())
        .args([
            "demo",
            "--dir",
            dir.path().to_str().unwrap(),
            "--frames",
            "4",
            "--points",
            "3000",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("recall") && text.contains("events:"),
        "{text}"
    );
    assert!(dir.path().join("frame_0000.png").exists());
    assert!(dir.path().join("skeletons/frame_0003.ply").exists());
}

/// `render --truth` draws the rig with the skeleton; a frame index the
/// ground truth does not have is a clear error naming the file.
#[test]
fn render_draws_the_truth_and_rejects_a_frame_it_lacks() {
    let dir = tempfile::tempdir().unwrap();
    synth("walker", dir.path(), &[]);
    let frame = dir.path().join("frames/frame_0002.ply");
    let gt = dir.path().join("gt.json");
    let png = dir.path().join("t.png");
    let render = |index: &str| {
        Command::new(bin())
            .arg("render")
            .arg(&frame)
            .arg("--truth")
            .arg(&gt)
            .args(["--index", index, "-o"])
            .arg(&png)
            .output()
            .unwrap()
    };
    let out = render("2");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG"), "not a PNG");
    let out = render("99");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gt.json") && err.contains("no frame 99"),
        "{err}"
    );
}
