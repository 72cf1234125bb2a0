//! Pictures of the L1-medial contraction round by round: samples (as
//! nodes) and traced branches (as edges) over the points.
//!
//! `cargo run --release --example l1_rounds SHAPE T OUTDIR`

use clap::ValueEnum;
use skelstream::compare::contraction::{contract, ContractionParams};
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::Skeleton;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let dir = std::path::PathBuf::from(a.get(3).map_or("/tmp/rounds", |s| s));
    std::fs::create_dir_all(&dir).unwrap();
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            ..Default::default()
        },
    );
    let pts = synth.frame_points(t);
    let diag = skelstream::types::frame::diagonal(&pts);
    let mut round = 0;
    contract(&pts, &ContractionParams::default(), 1, &mut |pieces, h| {
        let mut edges = Vec::new();
        for c in &pieces.chains {
            edges.extend(c.windows(2).map(|w| [w[0], w[1]]));
        }
        let free = pieces.points.len() - pieces.chains.iter().map(|c| c.len()).sum::<usize>();
        println!(
            "round {round}: h {:.3} diag, {} samples, {} free, {} branches",
            h / diag,
            pieces.points.len(),
            free,
            pieces.chains.len()
        );
        let s = Skeleton::new(pieces.points.clone(), edges);
        skelstream::output::render::render(
            &pts,
            &[],
            Some(&s),
            &dir.join(format!("round_{round}.png")),
            400,
        )
        .unwrap();
        round += 1;
    });
}
