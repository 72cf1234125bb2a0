//! Helpers for the end-to-end tests: frame files written by hand and the
//! binary run on them.
#![allow(dead_code)]

pub mod live;

use std::ffi::OsString;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

/// Path of the built binary.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_skelstream")
}

/// Points on a Y-shaped set of three cylinders (radius 0.08) around the
/// origin, shifted by `dx` along x: a shape any extractor should skeletonise.
pub fn tripod(n: usize, dx: f64) -> Vec<[f64; 3]> {
    let arms = [[1.0, 0.0, 0.0], [-0.5, 0.866, 0.0], [-0.5, -0.866, 0.0]];
    (0..n)
        .map(|i| {
            let arm = arms[i % 3];
            let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
            let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
            let (c, s) = (0.08 * a.cos(), 0.08 * a.sin());
            // Axis along `arm`, circle in the plane spanned by (−arm.y, arm.x, 0) and z.
            [dx + arm[0] * t - arm[1] * c, arm[1] * t + arm[0] * c, s]
        })
        .collect()
}

/// ASCII PLY bytes of `pts`.
pub fn ply_ascii(pts: &[[f64; 3]]) -> Vec<u8> {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        pts.len()
    );
    for p in pts {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    s.into_bytes()
}

/// Binary PLY bytes of `pts`: `double` coordinates when `double`, big
/// endian when `big`, with an extra `uchar` property after z.
pub fn ply_binary(pts: &[[f64; 3]], big: bool, double: bool) -> Vec<u8> {
    let t = if double { "double" } else { "float" };
    let mut b = format!(
        "ply\nformat binary_{}_endian 1.0\ncomment test\nelement vertex {}\nproperty {t} x\nproperty {t} y\nproperty {t} z\nproperty uchar flag\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
        if big { "big" } else { "little" },
        pts.len()
    )
    .into_bytes();
    for p in pts {
        for c in p {
            match (double, big) {
                (true, true) => b.extend(c.to_be_bytes()),
                (true, false) => b.extend(c.to_le_bytes()),
                (false, true) => b.extend((*c as f32).to_be_bytes()),
                (false, false) => b.extend((*c as f32).to_le_bytes()),
            }
        }
        b.push(1);
    }
    b
}

/// XYZ text of `pts`.
pub fn xyz(pts: &[[f64; 3]]) -> Vec<u8> {
    pts.iter()
        .map(|p| format!("{} {} {}\n", p[0], p[1], p[2]))
        .collect::<String>()
        .into_bytes()
}

/// Writes `bytes` to `dir/name`.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The output of the binary run with `args` (no input), after checking
/// that it succeeded (its stderr is the failure message).
pub fn succeed<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = Command::new(bin()).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs the binary with `args`, feeding `stdin`.
pub fn run(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = Command::new(bin())
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn skelstream");
    let mut input = child.stdin.take().unwrap();
    let data = stdin.to_vec();
    let feeder = std::thread::spawn(move || {
        let _ = input.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    out
}

/// The events a run printed, parsed.
pub fn events(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8(out.stdout.clone())
        .expect("stdout is UTF-8")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad event line {l:?}: {e}")))
        .collect()
}

/// Events of `kind` ("skeleton", "error", "summary").
pub fn of_type<'a>(ev: &'a [serde_json::Value], kind: &str) -> Vec<&'a serde_json::Value> {
    ev.iter().filter(|e| e["type"] == kind).collect()
}

/// Checks the stream's accounting: every frame index `0..n` has exactly one
/// final skeleton or one error, and the summary says so. Returns `n`.
pub fn check_accounting(ev: &[serde_json::Value]) -> usize {
    let summary = ev.last().expect("events");
    assert_eq!(summary["type"], "summary", "last event must be the summary");
    let n = summary["frames"].as_u64().unwrap() as usize;
    let mut seen = vec![0; n];
    for e in ev {
        let is_final = e["type"] == "skeleton" && e["stage"] == "final";
        if is_final || e["type"] == "error" {
            seen[e["frame"].as_u64().unwrap() as usize] += 1;
        }
    }
    assert!(
        seen.iter().all(|&c| c == 1),
        "frames not accounted for exactly once: {seen:?}"
    );
    assert_eq!(
        summary["errors"].as_u64().unwrap() as usize,
        of_type(ev, "error").len()
    );
    n
}

/// The `final` skeleton events, in the order written.
pub fn finals(ev: &[serde_json::Value]) -> Vec<&serde_json::Value> {
    ev.iter()
        .filter(|e| e["type"] == "skeleton" && e["stage"] == "final")
        .collect()
}

/// Runs `skelstream run DIR/frames ARGS` and scores its `stage` events
/// against `DIR/gt.json`; returns the metrics JSON of `eval --json`.
pub fn run_and_eval(dir: &Path, args: &[&str], stage: &str) -> serde_json::Value {
    let events = dir.join(format!(
        "events{}.ndjson",
        args.join("").replace(['-', ','], "")
    ));
    let mut run: Vec<OsString> = vec!["run".into(), dir.join("frames").into()];
    run.extend(args.iter().map(OsString::from));
    run.push("--quiet".into());
    std::fs::write(&events, succeed(run).stdout).unwrap();
    let json = dir.join("metrics.json");
    succeed([
        OsString::from("eval"),
        dir.join("gt.json").into(),
        events.into(),
        "--stage".into(),
        stage.into(),
        "--json".into(),
        json.clone().into(),
    ]);
    serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap()
}

/// The metrics of `m` without its per-frame values, for messages.
pub fn summary(m: &serde_json::Value) -> String {
    let mut m = m.clone();
    if let Some(o) = m.as_object_mut() {
        o.remove("per_frame");
    }
    m.to_string()
}

/// 60 frames of a single-view scan of `shape` with 0.5% noise and 1%
/// outliers (the scan variant), seed `seed`.
pub fn synth_scan(shape: &str, dir: &Path, seed: u64) {
    let seed = seed.to_string();
    succeed([
        "synth",
        shape,
        dir.to_str().unwrap(),
        "--frames",
        "60",
        "--scan",
        "--noise",
        "0.005",
        "--outliers",
        "0.01",
        "--seed",
        &seed,
    ]);
}
