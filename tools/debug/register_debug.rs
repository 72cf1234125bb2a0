//! Pictures of one propagation step, stage by stage: the key skeleton of
//! frame 0 warped onto frame T's initial skeleton.
//! `cargo run --release --example register_debug [SHAPE] [T] [OUTDIR]`
use clap::ValueEnum;
use skelstream::initial::{initial_skeleton, InitialParams};
use skelstream::keyframe::{keyframe_skeleton, KeyframeParams};
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::register::correspond::{controls, correspond, Branched};
use skelstream::register::{propagate, RegisterParams};
use skelstream::window::{Window, WindowParams};
use skelstream::{Frame, Skeleton};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let shape = Shape::from_str(a.get(1).map_or("walker", |s| s), true).expect("shape");
    let t: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let dir = std::path::PathBuf::from(a.get(3).map_or("/tmp/reg", |s| s));
    std::fs::create_dir_all(&dir).unwrap();
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            ..Default::default()
        },
    );
    let released = Window::run(
        (0..t + 3).map(|k| Frame::new(k, "s", synth.frame_points(k))),
        WindowParams::default(),
    );
    let w0 = &released[0];
    let wt = released
        .iter()
        .find(|w| w.center.as_ref().unwrap().frame.index == t)
        .unwrap();
    let f0 = w0.center.as_ref().unwrap();
    let ft = wt.center.as_ref().unwrap();
    let key = keyframe_skeleton(&f0.frame.points, &KeyframeParams::default());
    let init = initial_skeleton(wt, None, &InitialParams::default(), 2).skeleton;
    let diag = ft.diag;
    let kb = Branched::new(&key);
    let tb = Branched::new(&init);
    let c = correspond(&kb, &tb, 0.08 * diag, 4);
    println!(
        "key {} nodes {} branches; initial {} nodes {} branches; pairs {} branch pairs {:?}",
        key.len(),
        kb.branches.len(),
        init.len(),
        tb.branches.len(),
        c.pairs.len(),
        c.branches
    );
    let (from, to) = controls(&key, &init, &c.pairs);
    let mut nodes = from.clone();
    nodes.extend(to.iter().copied());
    let m = from.len();
    let pairs = Skeleton::new(nodes, (0..m).map(|k| [k, m + k]).collect());
    let draw = |s: &Skeleton, name: &str| {
        skelstream::output::render::render(&ft.frame.points, &[], Some(s), &dir.join(name), 400)
            .unwrap()
    };
    draw(&pairs, "pairs.png");
    draw(&key, "key.png");
    draw(&init, "initial.png");
    let out = propagate(&key, &init, diag, &RegisterParams::default(), 1);
    draw(&out, "propagated.png");
    println!("wrote {}", dir.display());
}
