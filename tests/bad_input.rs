//! End-to-end: bad input gets a clear error event naming the source and the
//! frame, never a panic, and the stream goes on.

mod common;
use common::*;

const HEADER3: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n";

/// Runs on `good, bad, good` files and checks the middle frame failed with
/// a message containing `want`, the others succeeded, exit code 1.
fn sandwiched(name: &str, bad: &[u8], want: &str) {
    let dir = tempfile::tempdir().unwrap();
    let good = ply_binary(&tripod(1500, 0.0), false, false);
    let a = write(dir.path(), "a.ply", &good);
    let b = write(dir.path(), name, bad);
    let c = write(dir.path(), "c.ply", &good);
    let out = run(
        &[
            "run",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            c.to_str().unwrap(),
        ],
        b"",
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(
        out.status.code(),
        Some(1),
        "exit code 1 when a frame failed; stderr: {stderr}"
    );
    let ev = events(&out);
    assert_eq!(check_accounting(&ev), 3);
    let errors = of_type(&ev, "error");
    assert_eq!(errors.len(), 1, "{ev:?}");
    let e = errors[0];
    assert_eq!(e["frame"], 1);
    assert_eq!(e["source"], b.to_str().unwrap());
    let msg = e["message"].as_str().unwrap();
    assert!(
        msg.contains(want),
        "message {msg:?} should contain {want:?}"
    );
    assert_eq!(finals(&ev).len(), 2);
}

#[test]
fn malformed_header() {
    sandwiched(
        "m.ply",
        b"ply\nformat ascii 1.0\nelement vertex three\nend_header\n",
        "malformed header line 3",
    );
    sandwiched(
        "f.ply",
        b"ply\nformat binary_middle_endian 1.0\n",
        "unknown PLY format",
    );
    sandwiched(
        "n.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n",
        "end of input inside the PLY header",
    );
}

#[test]
fn vertex_count_that_does_not_match_the_data() {
    let mut more = HEADER3.to_string();
    for i in 0..5 {
        more += &format!("{i} 1 2\n");
    }
    sandwiched("more.ply", more.as_bytes(), "does not match");
    let fewer = format!("{HEADER3}0 0 0\n1 1 1\n");
    sandwiched("fewer.ply", fewer.as_bytes(), "truncated");
}

#[test]
fn empty_and_one_point_frames() {
    sandwiched("empty.ply", b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "empty frame");
    sandwiched("zero.xyz", b"", "empty frame");
    sandwiched("one.xyz", b"1 2 3\n", "only 1 valid point");
}

#[test]
fn truncated_binary_body() {
    let mut b = ply_binary(&tripod(100, 0.0), false, false);
    b.truncate(b.len() - 700);
    sandwiched("t.ply", &b, "truncated binary body");
}

#[test]
fn bytes_that_are_not_text_in_an_ascii_file() {
    let bad = format!("{HEADER3}0 0 0\n1 \u{1}\u{2}");
    let mut bytes = bad.into_bytes();
    bytes.extend(b"\xff\xfe 2\n3 3 3\n");
    sandwiched("bin.ply", &bytes, "not text");
    sandwiched("bin.xyz", b"0 0 0\n1 1 1\n\xff\xfe\x00 2 2\n", "not text");
}

#[test]
fn header_that_declares_billions_of_vertices() {
    let bad = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
    sandwiched("huge.ply", bad.as_bytes(), "more than the limit");
    sandwiched("huge.off", b"OFF\n4000000000 0 0\n", "more than the limit");
}

#[test]
fn missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = write(
        dir.path(),
        "a.ply",
        &ply_binary(&tripod(1500, 0.0), false, false),
    );
    let missing = dir.path().join("nope.ply");
    let out = run(
        &["run", missing.to_str().unwrap(), good.to_str().unwrap()],
        b"",
    );
    assert_eq!(out.status.code(), Some(1));
    let ev = events(&out);
    assert_eq!(check_accounting(&ev), 2);
    let e = of_type(&ev, "error")[0];
    assert_eq!(e["frame"], 0);
    assert!(
        e["message"].as_str().unwrap().contains("cannot open"),
        "{e}"
    );
}

#[test]
fn garbage_between_frames_of_a_stdin_stream() {
    let mut s = ply_binary(&tripod(1500, 0.0), false, false);
    s.extend(b"some log line that got into the pipe\n\x00\x01\x02 binary junk\n");
    s.extend(ply_ascii(&tripod(1500, 1.0)));
    s.extend(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n");
    s.extend(ply_binary(&tripod(1500, 2.0), true, true));
    s.extend(b"trailing junk\n");
    let out = run(&["run", "-"], &s);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(1));
    let ev = events(&out);
    // good, good (after garbage), truncated, good, trailing junk
    assert_eq!(check_accounting(&ev), 5, "{ev:?}");
    let sk = finals(&ev);
    assert_eq!(sk.len(), 3);
    let warned = sk.iter().find(|e| e["frame"] == 1).unwrap();
    let w = warned["warnings"][0].as_str().unwrap();
    assert!(
        w.contains("skipped") && w.contains("not a PLY frame"),
        "{w}"
    );
    let errs = of_type(&ev, "error");
    assert_eq!(errs[0]["frame"], 2);
    assert_eq!(errs[0]["source"], "stdin#2");
    assert!(
        errs[0]["message"]
            .as_str()
            .unwrap()
            .contains("does not match"),
        "{}",
        errs[0]
    );
    assert_eq!(errs[1]["frame"], 4);
    assert!(errs[1]["message"]
        .as_str()
        .unwrap()
        .contains("no PLY frame"));
}

#[test]
fn binary_junk_that_runs_into_the_next_frame() {
    // A scanner's pipe: a frame, bytes of junk with no line break after
    // them, and the next frame's `ply` straight after (as two binary frames
    // follow each other): both frames are read, the junk reported.
    let mut s = ply_binary(&tripod(1500, 0.0), false, false);
    s.extend((0..3000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8 | 0x80));
    s.extend(ply_binary(&tripod(1500, 1.0), false, false));
    s.extend(ply_binary(&tripod(1500, 2.0), false, false));
    let out = run(&["run", "-", "--mode", "independent"], &s);
    let ev = events(&out);
    assert_eq!(check_accounting(&ev), 3, "{ev:?}");
    assert!(of_type(&ev, "error").is_empty(), "{ev:?}");
    let sk = finals(&ev);
    assert_eq!(sk.len(), 3);
    let w = sk[1]["warnings"][0].as_str().unwrap();
    assert!(w.contains("skipped 3000 bytes"), "{w}");
    assert!(sk[2].get("warnings").is_none(), "{}", sk[2]);
}

#[test]
fn nan_points_are_dropped_with_a_warning() {
    let mut pts = tripod(1500, 0.0);
    for p in pts.iter_mut().step_by(10) {
        p[1] = f64::NAN;
    }
    pts[3][2] = f64::INFINITY;
    let out = run(&["run", "-"], &ply_binary(&pts, false, false));
    assert!(out.status.success());
    let ev = events(&out);
    let sk = finals(&ev);
    assert_eq!(sk[0]["points"], 1500 - 151);
    assert!(
        sk[0]["warnings"][0]
            .as_str()
            .unwrap()
            .contains("dropped 151 of 1500 points with non-finite"),
        "{}",
        sk[0]
    );
    // Too few valid points left: the frame fails.
    let nan = vec![[f64::NAN, 0.0, 0.0]; 50];
    let out = run(&["run", "-"], &ply_binary(&nan, false, false));
    assert_eq!(out.status.code(), Some(1));
    let ev = events(&out);
    assert!(of_type(&ev, "error")[0]["message"]
        .as_str()
        .unwrap()
        .contains("only 0 valid points (50 non-finite dropped)"));
}

#[test]
fn usage_errors_exit_2() {
    let out = run(&["run"], b"");
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["frobnicate"], b"");
    assert_eq!(out.status.code(), Some(2));
}
