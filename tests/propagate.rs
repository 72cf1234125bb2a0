//! End-to-end tests of registration-based propagation (the default `run`)
//! on synthetic sequences, through the binary: synth → run → eval.
//!
//! The thresholds are the targets (precision ≤ 0.8% where the
//! issue says 1%, recall, jitter, connected, topo_flips, id_drift,
//! id_kept), not values copied from a run: every assertion can fail. One
//! bound is not an issue's target but a regression bound with margin:
//! the scans' topo_flips in `scan_finals_do_not_flicker_between_topologies`
//! (10%, against 22% before and 6.8% measured).

mod common;
use common::{run_and_eval, succeed, summary, synth_scan};
use std::path::Path;

/// `skelstream synth SHAPE DIR --frames N` (default points and seed).
fn synth(shape: &str, dir: &Path, frames: usize) {
    synth_seeded(shape, dir, frames, 1);
}

/// `skelstream synth SHAPE DIR --frames N --seed S`.
fn synth_seeded(shape: &str, dir: &Path, frames: usize, seed: u64) {
    let (frames, seed) = (frames.to_string(), seed.to_string());
    succeed([
        "synth",
        shape,
        dir.to_str().unwrap(),
        "--frames",
        &frames,
        "--seed",
        &seed,
    ]);
}

fn metric(m: &serde_json::Value, name: &str) -> f64 {
    m[name]
        .as_f64()
        .unwrap_or_else(|| panic!("no {name} in {m}"))
}

/// A clean sequence of `frames` frames (keys 0 and 30 and the last): the
/// final skeletons against the rig and against `--mode independent`.
fn check_clean(shape: &str, frames: usize) {
    check_clean_seeded(shape, frames, 1);
}

/// [`check_clean`] on the sequence of seed `seed`.
fn check_clean_seeded(shape: &str, frames: usize, seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    synth_seeded(shape, dir.path(), frames, seed);
    let m = run_and_eval(dir.path(), &[], "final");
    let line = format!("{shape}: {}", summary(&m));
    assert!(metric(&m, "coverage") == 1.0, "{line}");
    assert!(metric(&m, "precision") <= 0.008, "{line}");
    assert!(metric(&m, "recall") >= 0.95, "{line}");
    assert!(metric(&m, "jitter") <= 0.003, "{line}");
    assert!(metric(&m, "connected") >= 0.99, "{line}");
    assert!(metric(&m, "topo_flips") <= 0.02, "{line}");
    assert!(metric(&m, "id_drift") <= 0.005, "{line}");
    assert!(metric(&m, "id_kept") >= 0.95, "{line}");
    let ind = run_and_eval(dir.path(), &["--mode", "independent"], "final");
    // Beyond the rig's own change of topology (the grower's horn appears
    // once), propagation flips at most a third as often as the frames'
    // own key skeletons.
    let real = if shape == "grower" {
        1.0 / (frames - 1) as f64
    } else {
        0.0
    };
    assert!(
        (metric(&m, "topo_flips") - real).max(0.0) * 3.0
            <= (metric(&ind, "topo_flips") - real).max(0.0) + 1e-9,
        "{line}\nindependent: {}",
        summary(&ind)
    );
}

#[test]
fn walker_clean() {
    check_clean("walker", 40);
}

#[test]
fn quadruped_clean() {
    check_clean("quadruped", 40);
}

#[test]
fn octopus_clean() {
    check_clean("octopus", 40);
}

#[test]
fn handle_clean() {
    check_clean("handle", 40);
}

/// Seed 3's key skeleton of frame 30 lacks the octopus's head, which the
/// forward pass has: the key is completed by it (`merger::completed_key`)
/// rather than its graph taking over the segment's second half and
/// flipping the topology twice (3.4% of 59 frame pairs, recall 98.4%).
#[test]
fn octopus_clean_whose_key_frame_misses_the_head() {
    check_clean_seeded("octopus", 60, 3);
}

/// 60 frames: the horn grows in once (frame 21), one change of topology
/// that belongs to the shape; in 40 frames that one is already 2.6%.
#[test]
fn grower_clean() {
    check_clean("grower", 60);
}

/// Seed 4: the closing key skeleton of frame 59 joins the horn at the fork
/// of the front legs, the forward pass (without the horn) forks at the
/// neck; the finals once got the horn at frame 31 on the forward graph and
/// changed their forks again at 45, where the key's graph took over
/// (topo_flips 3.4%). The key is now drawn as the forward pass and the
/// horn, and serves the whole segment.
#[test]
fn grower_clean_whose_closing_key_forks_elsewhere() {
    check_clean_seeded("grower", 60, 4);
}

/// The horn of `grower` grows in from frame 21 of 60. With only the first
/// and the last frames as key frames, the forward pass cannot know it; the
/// backward pass from the last key frame brings it into the final
/// skeletons: one endpoint more than forward-only over the last frames,
/// and the horn recalled.
#[test]
fn a_branch_that_grows_in_reaches_the_final_skeletons() {
    let dir = tempfile::tempdir().unwrap();
    synth("grower", dir.path(), 60);
    let keys = ["--keys", "0,59", "--key-every", "0"];
    let both = run_and_eval(dir.path(), &keys, "final");
    let mut fwd_args = keys.to_vec();
    fwd_args.push("--forward-only");
    let fwd = run_and_eval(dir.path(), &fwd_args, "final");
    let per_frame = |m: &serde_json::Value, key: &str| -> Vec<f64> {
        m["per_frame"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f[key].as_f64().unwrap())
            .collect()
    };
    let (eb, ef) = (per_frame(&both, "endpoints"), per_frame(&fwd, "endpoints"));
    let late = 40..59;
    let more = late.clone().filter(|&t| eb[t] > ef[t]).count();
    assert!(
        more * 10 >= late.len() * 8,
        "final endpoints {:?}\nforward-only {:?}",
        &eb[late.clone()],
        &ef[late]
    );
    let (rb, rf) = (per_frame(&both, "recall"), per_frame(&fwd, "recall"));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        mean(&rb[40..59]) >= 0.95 && mean(&rb[40..59]) > mean(&rf[40..59]) + 0.02,
        "recall over frames 40-58: final {:.3}, forward-only {:.3}",
        mean(&rb[40..59]),
        mean(&rf[40..59])
    );
}

/// The scan floor (single-view scan, 0.5% noise, 1% outliers:
/// recall ≥ 90%, connected ≥ 95%) on the three shapes whose points show
/// enough of their rigs (the walker's frames show 88.6% of its rig, the
/// octopus's 81%), on seed 2, where the grower's forward pass reaches its
/// closing key frame with the key's counts of ends and forks but a stray
/// branch in place of the horn (89.1% before the closing key's graph took
/// over when the curves disagree). Measured: quadruped 92.9%, grower
/// 93.3%, handle 91.7% (96.6% while the key skeletons kept the short
/// branches inside their half shells: `KeyframeParams::min_centred`).
#[test]
fn scans_reach_the_recall_floor_where_the_points_show_the_rig() {
    for shape in ["quadruped", "grower", "handle"] {
        let dir = tempfile::tempdir().unwrap();
        synth_scan(shape, dir.path(), 2);
        let m = run_and_eval(dir.path(), &[], "final");
        let line = format!("{shape} scan: {}", summary(&m));
        assert!(metric(&m, "recall") >= 0.90, "{line}");
        assert!(metric(&m, "connected") >= 0.95, "{line}");
    }
}

/// On a scan (0.5% noise, 1% outliers) the closing key often shows parts
/// the forward pass lacks, and the backward pass adds them to the first
/// half of the segment for as far back as the points support them. Added anew frame by frame, their
/// count came and went (walker, seed 2: topo_flips 22.0%); now a part only
/// shrinks back in time from the closing key frame (measured 6.8%).
#[test]
fn scan_finals_do_not_flicker_between_topologies() {
    let dir = tempfile::tempdir().unwrap();
    synth_scan("walker", dir.path(), 2);
    let m = run_and_eval(dir.path(), &[], "final");
    let line = format!("walker scan: {}", summary(&m));
    assert!(metric(&m, "topo_flips") <= 0.10, "{line}");
    assert!(metric(&m, "connected") >= 0.95, "{line}");
}
