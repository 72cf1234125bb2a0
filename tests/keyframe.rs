//! End-to-end tests of the key-frame skeleton (`keyframe_skeleton` with the
//! default parameters) on the synthetic shapes: quality against the rig,
//! topology, the single-view scan variant, scale invariance and
//! determinism across thread counts.
//!
//! The thresholds are the levels the method reaches on these frames with
//! some margin (see each test), not the targets where those are not
//! met: every assertion can fail.

use skelstream::geometry::kdtree::PointTree;
use skelstream::keyframe::{keyframe_skeleton, KeyframeParams};
use skelstream::lab::synth::{Shape, Synth, SynthOptions};
use skelstream::{Point, Skeleton};

/// Poses tested per shape.
const POSES: [usize; 2] = [13, 41];

fn synth(shape: Shape, points: usize, scan: bool) -> Synth {
    Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            points,
            ..Default::default()
        }
        .scanned(scan),
    )
}

/// Precision and recall (fractions of the diagonal / of the bone samples)
/// of `s` against frame `t` of `synth`'s rig.
fn score(synth: &Synth, t: usize, s: &Skeleton) -> (f64, f64) {
    let r = skelstream::lab::eval::evaluate_skeleton(synth.ground_truth(), t, s);
    (r.precision, r.recall)
}

fn skeleton(points: &[Point]) -> Skeleton {
    keyframe_skeleton(points, &KeyframeParams::default())
}

/// Clean frames, 20k points, poses [`POSES`] of seed 1: per shape the
/// precision and recall floor it reaches ([`check_clean_at`]).
fn check_clean(shape: Shape, max_precision: f64, min_recall: f64) {
    check_clean_at(shape, 1, &POSES, max_precision, min_recall);
}

/// Clean frames of sequence `seed`, 20k points, at `poses`: precision and
/// recall floors, one component, endpoints = rig leaves ± 1, loops = the
/// rig's.
fn check_clean_at(shape: Shape, seed: u64, poses: &[usize], max_precision: f64, min_recall: f64) {
    let synth = Synth::new(
        shape,
        &SynthOptions {
            frames: 60,
            points: 20_000,
            seed,
            ..Default::default()
        },
    );
    for &t in poses {
        let s = skeleton(&synth.frame_points(t));
        let (precision, recall) = score(&synth, t, &s);
        let topo = s.topology();
        let leaves = synth.ground_truth().leaf_count(t);
        let what = format!(
            "{} seed {seed} t={t}: precision {:.2}% recall {:.1}% {topo:?} leaves {leaves}",
            shape.name(),
            precision * 100.0,
            recall * 100.0
        );
        assert!(precision <= max_precision, "{what}");
        assert!(recall >= min_recall, "{what}");
        assert_eq!(topo.components, 1, "{what}");
        assert!(topo.endpoints.abs_diff(leaves) <= 1, "{what}");
        let loops = if shape == Shape::Handle { 1 } else { 0 };
        assert_eq!(topo.loops, loops, "{what}");
    }
}

// Reached (poses 13, 41): precision 0.13-0.35%, recall 98.5-100%.

#[test]
fn walker_clean() {
    check_clean(Shape::Walker, 0.005, 0.97);
}

/// The walker with its arms hanging down (pose 0 and 41 of seed 3): one
/// arm's level sets join the torso at the armpit, and its branch used to
/// meet the spine below the shoulder (recall 94.1% and 94.3%); attached at
/// its root it reaches the 95%.
#[test]
fn walker_arms_down_are_attached_at_the_shoulders() {
    check_clean_at(Shape::Walker, 3, &[0, 41], 0.005, 0.95);
}

/// The walker in mid-stride (pose 30 of seed 2): the level sets fork
/// between the legs at the crotch's surface, and the ascent from there
/// ended in a thigh, so both hips missed their upper half (recall 94.1%);
/// started from the deepest node near the fork, in the pelvis, the legs
/// meet the spine where the rig's hips do.
#[test]
fn walker_legs_meet_in_the_pelvis_not_at_the_crotch() {
    check_clean_at(Shape::Walker, 2, &[30], 0.005, 0.96);
}

#[test]
fn quadruped_clean() {
    check_clean(Shape::Quadruped, 0.005, 0.97);
}

#[test]
fn octopus_clean() {
    check_clean(Shape::Octopus, 0.005, 0.97);
}

#[test]
fn grower_clean() {
    check_clean(Shape::Grower, 0.005, 0.97);
}

#[test]
fn handle_clean_keeps_its_loop() {
    // Pose 13 bends the waving arm so sharply that its elbow's outer corner
    // keeps a short branch (precision 0.58 %).
    check_clean(Shape::Handle, 0.006, 0.97);
}

/// At 5k points (sparser sampling, wider spacing) the loop count is still
/// the rig's: the handle keeps its hole, no tree gets one.
#[test]
fn loops_at_5k_points() {
    for shape in Shape::ALL {
        let points = synth(shape, 5_000, false).frame_points(27);
        let topo = skeleton(&points).topology();
        let loops = if shape == Shape::Handle { 1 } else { 0 };
        assert_eq!(topo.loops, loops, "{} {topo:?}", shape.name());
        assert_eq!(topo.components, 1, "{} {topo:?}", shape.name());
    }
}

/// Single-view scan with 0.5% noise and 1% outliers: connected, recall
/// floor per shape. Returns the endpoints beyond the rig's leaves, summed
/// over the poses.
fn check_scan(shape: Shape, min_recall: f64) -> usize {
    let synth = synth(shape, 20_000, true);
    let mut extra = 0;
    for t in POSES {
        let s = skeleton(&synth.frame_points(t));
        let (precision, recall) = score(&synth, t, &s);
        let topo = s.topology();
        let what = format!(
            "{} scan t={t}: precision {:.2}% recall {:.1}% {topo:?}",
            shape.name(),
            precision * 100.0,
            recall * 100.0
        );
        assert!(recall >= min_recall, "{what}");
        assert_eq!(topo.components, 1, "{what}");
        extra += topo
            .endpoints
            .saturating_sub(synth.ground_truth().leaf_count(t));
    }
    extra
}

/// Reached (poses 13, 41): walker 85-89%, quadruped 93-94%, octopus
/// 79-85%, grower 96%, handle 97.6-100%. Below the 85% for the
/// walker (an arm behind the body is not seen: in poses 27 and 41 only 87%
/// and 96% of the bone samples have scan points within their tube radius
/// plus 2%) and the octopus (arms seen in pieces). Endpoints beyond the
/// rigs' leaves, both poses: walker 3, quadruped 1, octopus 11, grower 0,
/// handle 11, 26 in all (35 without [`KeyframeParams::min_centred`], which
/// prunes the short branches a half shell gives inside the body: octopus
/// 18, grower 1, handle 12).
#[test]
fn scans_are_connected_and_recalled() {
    let extra = [
        (Shape::Walker, 0.75),
        (Shape::Quadruped, 0.9),
        (Shape::Octopus, 0.77),
        (Shape::Grower, 0.92),
        (Shape::Handle, 0.94),
    ]
    .map(|(shape, recall)| (shape.name(), check_scan(shape, recall)));
    let total: usize = extra.iter().map(|e| e.1).sum();
    assert!(
        total <= 30,
        "{total} endpoints beyond the rigs' leaves: {extra:?}"
    );
}

/// Largest distance from a node of `a` to the nearest node of `b`.
fn one_way(a: &Skeleton, b: &Skeleton) -> f64 {
    let tree = PointTree::new(&b.sample(1e-3 * skelstream::types::frame::diagonal(&b.nodes)));
    a.nodes
        .iter()
        .map(|p| tree.nearest(p).map_or(f64::INFINITY, |x| x.1))
        .fold(0.0, f64::max)
}

#[test]
fn scaled_by_1000_gives_the_same_skeleton_scaled() {
    for shape in Shape::ALL {
        let points = synth(shape, 10_000, false).frame_points(13);
        let diag = skelstream::types::frame::diagonal(&points);
        let big: Vec<Point> = points
            .iter()
            .map(|p| Point::from(p.coords * 1000.0))
            .collect();
        let s = skeleton(&points);
        let mut b = skeleton(&big);
        for n in &mut b.nodes {
            *n = Point::from(n.coords / 1000.0);
        }
        assert_eq!(s.topology(), b.topology(), "{}", shape.name());
        let d = one_way(&s, &b).max(one_way(&b, &s));
        // The voxels of a scaled frame are the scaled voxels but for a
        // point that rounds into the next one, and a voxel decides each
        // step of the solid (a slit's voxels among them): the skeletons
        // agree to within a voxel.
        let tree = PointTree::new(&points);
        let (_, _, voxel) = skelstream::keyframe::solid::voxel_box(
            &points,
            &tree,
            &skelstream::keyframe::solid::SolidParams::default(),
        )
        .expect("a frame with extent");
        assert!(
            d < voxel,
            "{}: {:.2e} diag apart, a voxel is {:.2e}",
            shape.name(),
            d / diag,
            voxel / diag
        );
    }
}

#[test]
fn same_skeleton_with_one_or_two_threads() {
    let run = |threads: usize, points: &[Point]| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| skeleton(points))
    };
    for shape in [Shape::Quadruped, Shape::Handle] {
        let points = synth(shape, 20_000, false).frame_points(27);
        let one = run(1, &points);
        let two = run(2, &points);
        assert_eq!(one, two, "{}", shape.name());
        assert!(!one.is_empty());
    }
    let scan = synth(Shape::Walker, 20_000, true).frame_points(27);
    assert_eq!(run(1, &scan), run(2, &scan));
}

/// The experimental extractor for open frames
/// (`keyframe_skeleton_seen`, the solid behind a scan's visible side) on
/// the quadruped's scan, whose capsules are what its round prior assumes:
/// one piece, at most one loop, most of the rig recalled. Reached (poses
/// 13, 41): recall at 3 % 72.9 and 86.1 % (the level sets: 93–94 %),
/// precision 3.3 and 2.1 %, 11 and 9 endpoints, one loop at 13.
#[test]
fn the_solid_behind_a_quadruped_scan_is_one_piece_that_recalls_most_of_the_rig() {
    let synth = synth(Shape::Quadruped, 20_000, true);
    for t in POSES {
        let s = skelstream::keyframe::keyframe_skeleton_seen(
            &synth.frame_points(t),
            &KeyframeParams::default(),
        );
        let (precision, recall) = score(&synth, t, &s);
        let topo = s.topology();
        let what = format!(
            "quadruped scan t={t}: precision {:.2}% recall {:.1}% {topo:?}",
            precision * 100.0,
            recall * 100.0
        );
        assert_eq!(topo.components, 1, "{what}");
        assert!(topo.loops <= 1, "{what}");
        assert!(recall >= 0.6, "{what}");
        assert!(precision <= 0.04, "{what}");
    }
}

/// Every limb of a closed body ends inside it: no key-frame tip lies
/// outside the surface of its frame (`propagate::radius::outside`, the
/// rays the propagation tells a node in the air by). The solid's farthest
/// voxels lie in its thickened shell, a voxel or two beyond the points;
/// tips drawn there were taken back by the tracking at the next frame.
#[test]
fn key_tips_of_closed_bodies_lie_inside_their_surface() {
    use skelstream::propagate::radius::outside;
    use skelstream::propagate::track::{Cloud, TrackParams};
    for shape in [Shape::Walker, Shape::Quadruped, Shape::Octopus] {
        let synth = synth(shape, 20_000, false);
        for t in POSES {
            let frame = skelstream::Frame::new(t, "synth", synth.frame_points(t));
            let s = skeleton(&frame.points);
            let cloud = Cloud::new(&frame.points, &TrackParams::default());
            let deg = s.degrees();
            let tips: Vec<usize> = (0..s.len()).filter(|&i| deg[i] == 1).collect();
            assert!(tips.len() >= 4, "{shape:?} pose {t}: {} tips", tips.len());
            for i in tips {
                assert!(
                    !outside(&s.nodes[i], &cloud, frame.diagonal()),
                    "{shape:?} pose {t}: tip {} outside",
                    s.nodes[i]
                );
            }
        }
    }
}
