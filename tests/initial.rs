//! End-to-end tests of the spatio-temporal initial skeletons (`run --mode
//! initial --emit-initial`) through the binary: synth → run → eval.

mod common;
use common::{run_and_eval, succeed, summary, synth_scan};

/// The window's point (the paper's §4): contracting frame `s` with its
/// aligned neighbours `s-2..s+2` gives steadier initial skeletons than the
/// same extractor on each frame alone (`--window 0`), and no less of the
/// shape: jitter at least 30% lower, recall no worse (here: within half
/// a point). Stricter than the floor, which is against frames
/// extracted alone (the next test): this extractor still carries its
/// samples from frame to frame. On the walker the rigidly aligned window
/// blurs the swinging legs unless the displacement field carries them
/// (`InitialParams::flow`): without it its recall was 37.6 against 42.1%
/// alone. Measured (30 frames): octopus jitter 1.22 vs 2.20%, recall 62.9
/// vs 62.4%; walker 1.87 vs 3.25%, 42.7 vs 42.1% (the same with
/// `InitialParams::adopt_every` on in both runs and off).
#[test]
fn the_window_steadies_initial_skeletons() {
    for shape in ["octopus", "walker"] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        succeed(["synth", shape, d.to_str().unwrap(), "--frames", "30"]);
        let args = |r: &'static str| ["--mode", "initial", "--emit-initial", "--window", r];
        let windowed = run_and_eval(d, &args("2"), "initial");
        let alone = run_and_eval(d, &args("0"), "initial");
        let (w, a) = (summary(&windowed), summary(&alone));
        let jitter = |m: &serde_json::Value| m["jitter"].as_f64().unwrap();
        let recall = |m: &serde_json::Value| m["recall"].as_f64().unwrap();
        assert!(
            jitter(&windowed) <= 0.7 * jitter(&alone),
            "{shape} window 2: {w}\nwindow 0: {a}"
        );
        assert!(
            recall(&windowed) >= recall(&alone) - 0.005,
            "{shape} window 2: {w}\nwindow 0: {a}"
        );
    }
}

/// The comparison proper: the spatio-temporal initial skeletons
/// against frames each extracted alone with the same parameters (`--window
/// 0 --no-warm-start`, what `--mode independent` would be with the
/// initial extractor), on the octopus's single-view scan, where arms come
/// and go behind the mantle: jitter at least 30 % lower, recall no lower.
/// Before the warm samples took in the branches of a cold start
/// (`InitialParams::adopt_every`), the window's recall was 47.7 % against
/// 48.9 % alone on these 60 frames; measured now 53.3 % (jitter 2.00 %
/// against 4.19 %).
#[test]
fn the_window_beats_frames_extracted_alone_on_a_scan() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    synth_scan("octopus", d, 1);
    let windowed = run_and_eval(d, &["--mode", "initial", "--emit-initial"], "initial");
    let alone = run_and_eval(
        d,
        &[
            "--mode",
            "initial",
            "--emit-initial",
            "--window",
            "0",
            "--no-warm-start",
        ],
        "initial",
    );
    let (w, a) = (summary(&windowed), summary(&alone));
    let metric = |m: &serde_json::Value, k: &str| m[k].as_f64().unwrap();
    assert!(
        metric(&windowed, "jitter") <= 0.7 * metric(&alone, "jitter"),
        "window 2: {w}\nalone: {a}"
    );
    assert!(
        metric(&windowed, "recall") >= metric(&alone, "recall"),
        "window 2: {w}\nalone: {a}"
    );
}
