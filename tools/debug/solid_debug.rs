//! The volumetric key-frame skeleton of one frame, step by step: the
//! solid's grid, whether it closed, and the graph after each of the
//! `SOLID_STEPS` (of a frame that does not close, the solid behind its
//! visible side and the `SEEN_SOLID_STEPS`; a picture each with
//! `--out=PREFIX`: `PREFIX_thinned.png`, ...).
//!
//! `cargo run --release --example solid_debug FRAME [--out=PREFIX]`;
//! `SET="keyframe.medial_flux=0.4"` for any setting; `SLITS=FILE` writes
//! the centres of the solid's slit voxels (`keyframe::contact`), one
//! `x y z` a line.

#[path = "../common/mod.rs"]
mod common;

use skelstream::geometry::kdtree::PointTree;
use skelstream::keyframe::solid::{sampling_spacing, Solid};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let file = a.get(1).expect("a frame file");
    let out = a.iter().find_map(|x| x.strip_prefix("--out="));
    let p = common::config_from_env(skelstream::Config::default()).keyframe;
    let frame = skelstream::input::read_one_frame(file, Default::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let pts = &frame.points;
    let diag = frame.diagonal();
    let tree = PointTree::new(pts);
    let t = std::time::Instant::now();
    let body = Solid::new(pts, &tree, &p.solid).expect("a frame with extent");
    let inside = body.inside.iter().filter(|&&x| x).count();
    println!(
        "{} points, spacing {:.4} diag, voxel {:.4} diag, grid {:?}, {} inside, closed {}, {:.0} ms",
        pts.len(),
        sampling_spacing(pts, &tree) / diag,
        body.grid.h / diag,
        body.grid.dims,
        inside,
        body.closed,
        t.elapsed().as_secs_f64() * 1e3
    );
    if let Ok(path) = std::env::var("SLITS") {
        let slits: Vec<String> = match &body.slit {
            Some(slit) => (0..body.grid.len())
                .filter(|&i| slit[i])
                .map(|i| {
                    let c = body.grid.centre(i);
                    format!("{} {} {}", c.x, c.y, c.z)
                })
                .collect(),
            None => Vec::new(),
        };
        println!(
            "{} slit voxels (none where the surface is open)",
            slits.len()
        );
        std::fs::write(path, slits.join("\n")).unwrap_or_else(|e| panic!("{e}"));
    }
    if !body.closed {
        let t = std::time::Instant::now();
        if let Some(v) = skelstream::keyframe::seen_solid::view_direction(pts, &tree) {
            println!(
                "seen from ({:.3}, {:.3}, {:.3}), found in {:.0} ms",
                v.x,
                v.y,
                v.z,
                t.elapsed().as_secs_f64() * 1e3
            );
        }
    }
    let t = std::time::Instant::now();
    let mut last = std::time::Instant::now();
    let mut observe = |step: &str, g: &skelstream::Skeleton| {
        println!(
            "{step:>16}: {:?}, {} nodes, {:.0} ms",
            g.topology(),
            g.len(),
            last.elapsed().as_secs_f64() * 1e3
        );
        last = std::time::Instant::now();
        if let Some(prefix) = out {
            let path = format!("{prefix}_{step}.png");
            skelstream::output::render::render(pts, &[], Some(g), std::path::Path::new(&path), 400)
                .unwrap_or_else(|e| panic!("{e}"));
        }
    };
    let kind = if skelstream::keyframe::solid_skeleton(pts, &p, &mut observe).is_some() {
        "solid skeleton"
    } else if skelstream::keyframe::seen_solid_skeleton(pts, &p, &mut observe).is_some() {
        "open: the solid behind it"
    } else {
        "open: level sets"
    };
    println!("{kind} in {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
}
