//! Debug view of the L1-medial graph stages of one synthetic frame.
//! `cargo run --release --example l1_debug SHAPE T OUT.png`
use clap::ValueEnum;
use skelstream::l1_medial::{contract, L1Params};
use skelstream::synth::{Shape, Synth, SynthOptions};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let out = a.get(3).map_or("/tmp/dbg.png", |s| s).to_string();
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            ..Default::default()
        },
    );
    let pts = synth.frame_points(t);
    let p = L1Params::default();
    let c = contract(&pts, &p, 1, &mut |_, _| {});
    println!(
        "h {:.3} rounds {} samples {} chains {:?}",
        c.h / skelstream::frame::diagonal(&pts),
        c.rounds,
        c.pieces.points.len(),
        c.pieces.chains.iter().map(|c| c.len()).collect::<Vec<_>>()
    );
    let raw = skelstream::l1_medial::link(&c, &pts, &p);
    println!("raw {:?}", raw.topology());
    skelstream::render::render(&pts, Some(&raw), std::path::Path::new(&out), 400).unwrap();
    let mut edges = Vec::new();
    for ch in &c.pieces.chains {
        edges.extend(ch.windows(2).map(|w| [w[0], w[1]]));
    }
    let chains = skelstream::Skeleton::new(c.pieces.points.clone(), edges);
    skelstream::render::render(
        &pts,
        Some(&chains),
        std::path::Path::new(&out.replace(".png", "_chains.png")),
        400,
    )
    .unwrap();
}
