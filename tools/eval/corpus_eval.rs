//! The real characters scored against their rigs, as the real-body floors
//! are stated: `skelstream run` and `skelstream eval --tau 0.06 --json` on
//! `wuson_walk` and every sequence of `real/` under `DATA` (default
//! `../shared/data`), once per seed, then per sequence the mean over the
//! seeds of each measure, `!` beside a mean that misses its floor, and how
//! many sequences meet each floor.
//!
//! `cargo run --release --example corpus_eval [-- --scan] [--forward]`
//! (build the binary first: `cargo build --release`). `--scan` runs the
//! single-view `_scan` twins and scores them on what they show (`eval
//! --seen`), with the scans' floors; `--forward` scores the live
//! skeletons. Environment: `SEEDS` (default `1,2,3`: one seed's recall
//! moves by a point or two with any change to the propagation), `SET`
//! (`"path=value;path=value"`, passed to `run` as `--set`), `KEEP=DIR`
//! (keep each run's events and report there).

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "../common/mod.rs"]
mod common;

/// The sequences, as folders under `DATA`.
const SEQUENCES: [&str; 8] = [
    "real/clonk_walk",
    "real/elephant_walk",
    "real/horse_walk",
    "real/mooq_walk",
    "real/ninja_backflip",
    "real/puka_walk",
    "real/squid_swim",
    "wuson_walk",
];

/// Recall is scored at this fraction of the diagonal (the real rigs'
/// bones are not on the medial axis).
const TAU: &str = "0.06";

/// A floor on one measure of `eval --json`: met when the mean lies in
/// `min..=max`.
struct Floor {
    key: &'static str,
    label: &'static str,
    min: f64,
    max: f64,
}

/// The rigs are trees (both issues' floor).
const LOOPS: Floor = Floor {
    key: "loops",
    label: "loops",
    min: f64::NEG_INFINITY,
    max: 0.1,
};

/// Short rig leaves (ears) may be missed, one more end than the rig's
/// leaves is allowed (both issues' floor).
const EXTRA_ENDS: Floor = Floor {
    key: "extra_ends",
    label: "ends",
    min: f64::NEG_INFINITY,
    max: 1.0,
};

/// The floors of the clean real bodies (final stage): structure (issue
/// 21) and lasting ids (issue 25).
const CLEAN_FLOORS: [Floor; 7] = [
    LOOPS,
    Floor {
        key: "connected",
        label: "conn",
        min: 1.0,
        max: f64::INFINITY,
    },
    EXTRA_ENDS,
    Floor {
        key: "length",
        label: "length",
        min: 0.8,
        max: 1.3,
    },
    Floor {
        key: "topo_flips",
        label: "flips",
        min: 0.0,
        max: 0.05,
    },
    Floor {
        key: "id_survival",
        label: "survival",
        min: 0.90,
        max: f64::INFINITY,
    },
    Floor {
        key: "id_live_final",
        label: "live_final",
        min: 0.95,
        max: f64::INFINITY,
    },
];

/// The floors of the single-view scans (issues 22 and 25).
const SCAN_FLOORS: [Floor; 6] = [
    LOOPS,
    EXTRA_ENDS,
    Floor {
        key: "length",
        label: "length",
        min: 0.7,
        max: 1.3,
    },
    Floor {
        key: "topo_flips",
        label: "flips",
        min: 0.0,
        max: 0.10,
    },
    Floor {
        key: "recall_seen",
        label: "rec_seen",
        min: 0.80,
        max: f64::INFINITY,
    },
    Floor {
        key: "id_survival",
        label: "survival",
        min: 0.80,
        max: f64::INFINITY,
    },
];

/// The measures shown besides the floors' (name in the report, column).
const SHOWN: [(&str, &str); 4] = [
    ("recall", "recall"),
    ("precision", "prec"),
    ("id_drift", "drift"),
    ("id_returns", "returns"),
];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scan = args.iter().any(|a| a == "--scan");
    let stage = if args.iter().any(|a| a == "--forward") {
        "forward"
    } else {
        "final"
    };
    let seeds: Vec<u64> = std::env::var("SEEDS")
        .unwrap_or_else(|_| "1,2,3".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    assert!(!seeds.is_empty(), "SEEDS: no seed");
    let data = PathBuf::from(std::env::var("DATA").unwrap_or_else(|_| "../shared/data".into()));
    let sets = common::settings_from_env();
    let keep = std::env::var("KEEP").ok().map(PathBuf::from);
    let scratch = tempfile::tempdir().expect("temp dir");
    let out_dir = keep.clone().unwrap_or_else(|| scratch.path().to_path_buf());
    std::fs::create_dir_all(&out_dir).expect("KEEP dir");
    let bin = common::skelstream_binary();
    // `id_live_final` is a measure of the final skeletons.
    let floors: Vec<&Floor> = if scan {
        &SCAN_FLOORS[..]
    } else {
        &CLEAN_FLOORS[..]
    }
    .iter()
    .filter(|f| stage == "final" || f.key != "id_live_final")
    .collect();

    let mut columns: Vec<(&str, &str)> = SHOWN.to_vec();
    columns.extend(floors.iter().map(|f| (f.key, f.label)));
    print!("{:<16}", "sequence");
    for (_, c) in &columns {
        print!(" {c:>10}");
    }
    println!();
    let mut met = vec![0usize; floors.len()];
    let mut scored = 0;
    for seq in SEQUENCES {
        let clean = data.join(seq);
        let dir = if scan {
            data.join(format!("{seq}_scan"))
        } else {
            clean.clone()
        };
        let name = Path::new(seq)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .to_string();
        let Some(truth) = ["gt_core.json", "gt.json"]
            .iter()
            .map(|f| dir.join(f))
            .find(|p| p.exists())
        else {
            eprintln!(
                "{name}: no gt_core.json or gt.json in {}, skipped",
                dir.display()
            );
            continue;
        };
        let mut reports = Vec::new();
        for &seed in &seeds {
            eprintln!("{name}: seed {seed}");
            let events = out_dir.join(format!("{name}.{seed}.ndjson"));
            let json = out_dir.join(format!("{name}.{seed}.{stage}.json"));
            let mut run = Command::new(&bin);
            run.arg("run")
                .arg(dir.join("frames"))
                .args(["--quiet", "--seed", &seed.to_string()]);
            for s in &sets {
                run.args(["--set", s]);
            }
            let file = std::fs::File::create(&events).expect("events file");
            let status = run.stdout(file).status().expect("skelstream run");
            assert!(status.success(), "{name}: run failed");
            let mut eval = Command::new(&bin);
            eval.arg("eval")
                .arg(&truth)
                .arg(&events)
                .args(["--tau", TAU, "--stage", stage, "--json"])
                .arg(&json);
            if scan {
                eval.arg("--seen")
                    .arg(dir.join("frames"))
                    .arg(clean.join("frames"));
            }
            let status = eval
                .stdout(std::process::Stdio::null())
                .status()
                .expect("skelstream eval");
            assert!(status.success(), "{name}: eval failed");
            let text = std::fs::read_to_string(&json).expect("report");
            reports.push(serde_json::from_str::<serde_json::Value>(&text).expect("report json"));
        }
        scored += 1;
        print!("{name:<16}");
        for (key, _) in &columns {
            let mean = mean_of(&reports, key);
            let miss = floors
                .iter()
                .find(|f| f.key == *key)
                .is_some_and(|f| !mean.is_some_and(|m| (f.min..=f.max).contains(&m)));
            let shown = mean.map_or("-".to_string(), |m| format!("{m:.3}"));
            print!(" {:>10}", format!("{shown}{}", if miss { "!" } else { "" }));
        }
        println!();
        for (k, f) in floors.iter().enumerate() {
            if mean_of(&reports, f.key).is_some_and(|m| (f.min..=f.max).contains(&m)) {
                met[k] += 1;
            }
        }
    }
    println!(
        "stage {stage}, {}, seeds {seeds:?}, recall at {TAU} of the diagonal; floors met:",
        if scan { "scans" } else { "clean" }
    );
    for (f, m) in floors.iter().zip(&met) {
        println!("  {:<14} {m} of {scored}", f.key);
    }
}

/// The mean over `reports` of the number `key` (those that have it), or
/// `None` when none has.
fn mean_of(reports: &[serde_json::Value], key: &str) -> Option<f64> {
    let v: Vec<f64> = reports.iter().filter_map(|r| r[key].as_f64()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}
