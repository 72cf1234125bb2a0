//! Debug view of the key-frame skeleton of one synthetic frame: the raw
//! graph (before clean-up) in `OUT`, the final skeleton in `OUT_final.png`.
//!
//! `cargo run --release --example l1_debug SHAPE T OUT.png [--scan]`
use clap::ValueEnum;
use skelstream::l1_medial::{l1_medial_skeleton, level_set_graph, L1Params};
use skelstream::synth::{Shape, Synth, SynthOptions};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let out = a.get(3).map_or("/tmp/dbg.png", |s| s).to_string();
    let scan = a.iter().any(|x| x == "--scan");
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            scan,
            noise: if scan { 0.005 } else { 0.0 },
            outliers: if scan { 0.01 } else { 0.0 },
            ..Default::default()
        },
    );
    let pts = synth.frame_points(t);
    let p = L1Params::default();
    let raw = level_set_graph(&pts, &p);
    println!("raw {:?}", raw.topology());
    skelstream::render::render(&pts, Some(&raw), std::path::Path::new(&out), 400).unwrap();
    let s = l1_medial_skeleton(&pts, &p, 1);
    println!("final {:?}", s.topology());
    let diag = skelstream::frame::diagonal(&pts);
    let tree = skelstream::neighbors::PointTree::new(&pts);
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
            "  tip {:?}: length {:.3}, straight {:.3}, junction depth {:.3}, tip depth {:.3}, to others {:.3} (diag)",
            s.nodes[tip].coords.as_slice(),
            len / diag,
            (s.nodes[tip] - s.nodes[j]).norm() / diag,
            tree.nearest(&s.nodes[j]).unwrap().1 / diag,
            tree.nearest(&s.nodes[tip]).unwrap().1 / diag,
            others / diag
        );
    }
    skelstream::render::render(
        &pts,
        Some(&s),
        std::path::Path::new(&out.replace(".png", "_final.png")),
        400,
    )
    .unwrap();
}
