//! Debug view of the key-frame skeleton of one synthetic frame: a picture
//! of the level-set graph after every stage (`OUT` with the stage's name
//! added: `OUT_raw.png`, `OUT_deepened.png`, `OUT_merged.png`,
//! `OUT_pruned.png`, `OUT_centred.png`, `OUT_final.png`), each stage's
//! topology, and every endpoint branch of the result (length, straight
//! distance, depths, distance to the rest of the skeleton).
//!
//! `cargo run --release --example l1_debug SHAPE T OUT.png [--scan]
//! [--points=N] [--file=FRAME]` (`SEED`: the sequence's seed, default 1;
//! `SET` (any setting, e.g. `SET="keyframe.min_centred=0"`); `--file` reads the frame
//! from a file instead, e.g. one of the real character's in
//! `../shared/data`; SHAPE must still name a shape, but neither it nor T
//! is used)
use clap::ValueEnum;
use skelstream::keyframe::level_set_skeleton;
use skelstream::lab::synth::{Shape, Synth, SynthOptions};

#[path = "../common/mod.rs"]
mod common;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let out = a.get(3).map_or("/tmp/dbg.png", |s| s).to_string();
    let scan = a.iter().any(|x| x == "--scan");
    let points: usize = a
        .iter()
        .find_map(|x| x.strip_prefix("--points="))
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    let pts = match a.iter().find_map(|x| x.strip_prefix("--file=")) {
        Some(file) => {
            skelstream::input::read_one_frame(file, Default::default())
                .unwrap_or_else(|e| panic!("{e}"))
                .points
        }
        None => Synth::new(
            shape,
            &SynthOptions {
                frames: 60,
                points,
                // SEED: the sequence's seed (default 1).
                seed: common::env_or("SEED", 1),
                ..Default::default()
            }
            .scanned(scan),
        )
        .frame_points(t),
    };
    // SET="keyframe.min_centred=0": any setting, as `run --set` takes them.
    let p = common::config_from_env(skelstream::Config::default()).keyframe;
    let s = level_set_skeleton(&pts, &p, &mut |stage, g| {
        println!("{stage:>9}: {:?}", g.topology());
        let path = out.replace(".png", &format!("_{stage}.png"));
        skelstream::output::render::render(&pts, &[], Some(g), std::path::Path::new(&path), 400)
            .unwrap();
    });
    let diag = skelstream::types::frame::diagonal(&pts);
    let tree = skelstream::geometry::kdtree::PointTree::new(&pts);
    let depth = |p: &skelstream::Point| tree.nearest_n(p, 3).last().map_or(0.0, |x| x.1);
    let deg = s.degrees();
    for b in s.branches() {
        let (a, z) = (b[0], b[b.len() - 1]);
        if deg[a] != 1 && deg[z] != 1 {
            continue;
        }
        let (tip, j) = if deg[a] == 1 { (a, z) } else { (z, a) };
        let len: f64 = b
            .windows(2)
            .map(|w| (s.nodes[w[0]] - s.nodes[w[1]]).norm())
            .sum();
        let others = (0..s.len())
            .filter(|k| !b.contains(k))
            .map(|k| (s.nodes[k] - s.nodes[tip]).norm())
            .fold(f64::INFINITY, f64::min);
        println!(
            "  tip {:.3?}: length {:.3}, straight {:.3}, junction depth {:.3}, tip depth {:.3}, to others {:.3} (diag)",
            s.nodes[tip].coords.as_slice(),
            len / diag,
            (s.nodes[tip] - s.nodes[j]).norm() / diag,
            depth(&s.nodes[j]) / diag,
            depth(&s.nodes[tip]) / diag,
            others / diag
        );
    }
}
