//! Where two parts of a body touch: the slits between surfaces that face
//! each other across less than the solid's thickened shell.
//!
//! The shell is thickened before the flood ([`super::solid`]) so that the
//! gaps of a random sampling do not let the flood in; the slit between a
//! hanging arm and the torso, or between a tucked knee and the chest, is
//! narrower than that and fills, so both parts are one solid there and a
//! branch may run from one into the other (a hand drawn from the hip). The
//! points' own sides find the slit: each point's normal (the direction its
//! neighbours vary least in, [`outward_normals`]) is turned to the side
//! where it meets the flood first, and handed on along the surface where
//! it meets nothing; followed outward, a normal that meets a point whose
//! normal faces it has crossed a slit ([`slit_voxels`]). A thin part's two
//! faces (an ear, a fin) face away from each other, so thin parts are not
//! slits.
//!
//! Not every slit parts two limbs: a mouth parts two jaws, a fold of the
//! belly a flap from a leg, and parting them all draws those as branches.
//! So the solid is parted only at the slits a branch drawn on the whole
//! solid runs through ([`crossed_slits`]), and the key frame takes the
//! parted solid's skeleton if it has no more endpoints and leaves no part
//! out (`keyframe::closed_solid_skeleton`).

use crate::geometry::kdtree::PointTree;
use crate::geometry::voxels::Grid;
use crate::types::{Point, Vector};
use rayon::prelude::*;

/// Neighbours a point's normal is fitted to: enough for a plane through a
/// random sampling, few enough to stay on one side of a thin part.
pub const NORMAL_NEIGHBOURS: usize = 10;

/// Step, in voxels, of every march along a normal: two steps a voxel, so
/// no voxel is stepped over.
pub const MARCH_STEP: f64 = 0.5;

/// Step, in voxels, at which a segment is sampled for the voxels it
/// passes through.
pub const SAMPLE_STEP: f64 = 0.25;

/// Largest |cos| between a neighbour's offset and a point's normal for the
/// normal's side to be handed on to it: a neighbour along the surface, not
/// across a slit or a thin part.
pub const ALONG_SURFACE: f64 = 0.5;

/// Largest cos between two normals that face each other across a slit
/// (120°: two surfaces that meet at an angle, as an arm does the torso
/// at the armpit, still face each other).
pub const FACING: f64 = -0.5;

/// Each point's unit normal (the direction its [`NORMAL_NEIGHBOURS`] vary
/// least in) turned outward, away from the solid, or `None` where neither
/// side could be told. `outside` marks the grid's flooded voxels, `closing` the
/// layers the shell was thickened by: a normal is followed
/// [`MARCH_STEP`] at a time up to `closing` + 1 voxels either way (past
/// the thickened shell of its own surface), and turned to the side where
/// it meets the flood first; the others take the side of a neighbour
/// along the surface ([`ALONG_SURFACE`]), breadth-first from those that
/// met it (in the points' order).
pub fn outward_normals(
    points: &[Point],
    tree: &PointTree,
    grid: &Grid,
    outside: &[bool],
    closing: usize,
) -> Vec<Option<Vector>> {
    let neighbours: Vec<Vec<usize>> = points
        .par_iter()
        .map(|p| {
            tree.nearest_n(p, NORMAL_NEIGHBOURS + 1)
                .into_iter()
                .map(|(i, _)| i)
                .collect()
        })
        .collect();
    let mut normal: Vec<Option<Vector>> = neighbours
        .par_iter()
        .map(|nb| {
            let pts: Vec<Point> = nb.iter().map(|&i| points[i]).collect();
            crate::geometry::least_varying(&pts)
        })
        .collect();
    let out_at = |x: &Point| grid.voxel_of(x).is_none_or(|i| outside[i]);
    let orient_steps = ((closing + 1) as f64 / MARCH_STEP).round() as usize;
    let mut known = vec![false; points.len()];
    let mut queue = std::collections::VecDeque::new();
    for (i, p) in points.iter().enumerate() {
        let Some(n) = normal[i] else { continue };
        let first = |d: Vector| {
            (1..=orient_steps).find(|&k| out_at(&(p + d * (MARCH_STEP * k as f64 * grid.h))))
        };
        let side = match (first(n), first(-n)) {
            (Some(a), Some(b)) if a < b => Some(n),
            (Some(a), Some(b)) if b < a => Some(-n),
            (Some(_), None) => Some(n),
            (None, Some(_)) => Some(-n),
            _ => None,
        };
        if let Some(s) = side {
            normal[i] = Some(s);
            known[i] = true;
            queue.push_back(i);
        }
    }
    // Handed on along the surface, breadth-first from the points that met
    // the flood.
    while let Some(i) = queue.pop_front() {
        let ni = normal[i].expect("a known point has a normal");
        for &j in &neighbours[i] {
            if known[j] {
                continue;
            }
            let Some(nj) = normal[j] else { continue };
            let d = points[j] - points[i];
            let len = d.norm();
            if len == 0.0 || d.dot(&ni).abs() > ALONG_SURFACE * len {
                continue;
            }
            normal[j] = Some(if nj.dot(&ni) < 0.0 { -nj } else { nj });
            known[j] = true;
            queue.push_back(j);
        }
    }
    normal
        .into_iter()
        .zip(known)
        .map(|(n, k)| n.filter(|_| k))
        .collect()
}

/// Distance, in voxels, within which a march along a normal meets a point.
pub const MET: f64 = 0.5;

/// Least run, in voxels, of the solid behind each side of a slit along
/// its normal for the slit to be parted: two parts that touch, not an ear
/// or a fin against the head or the body (their run behind is their
/// thickness).
pub const MIN_THICK: f64 = 3.0;

/// The voxels between surface points that face each other across a slit.
/// From each point with an outward normal ([`outward_normals`]) the normal
/// is followed [`MARCH_STEP`] at a time, while it stays in the solid
/// (`inside`), up to 2 `closing` + 1 voxels (the widest slit the thickened
/// shell fills); the first point met (within [`MET`] voxels) that lies ahead
/// and whose normal faces the first ([`FACING`]) closes a slit, and every
/// voxel `inside` on the segment between the two is in it, where the
/// solid runs on behind both for [`MIN_THICK`] voxels. The march ends at
/// the first point met: one that does not face it is of its own part.
pub fn slit_voxels(
    points: &[Point],
    tree: &PointTree,
    normals: &[Option<Vector>],
    grid: &Grid,
    inside: &[bool],
    closing: usize,
) -> Vec<bool> {
    let h = grid.h;
    let step = MARCH_STEP * h;
    let thick_steps = (MIN_THICK / MARCH_STEP).round() as usize;
    let slit_steps = ((2 * closing + 1) as f64 / MARCH_STEP).round() as usize;
    let thick = |q: &Point, n: &Vector| {
        (1..=thick_steps).all(|k| {
            grid.voxel_of(&(q - n * (step * k as f64)))
                .is_some_and(|v| inside[v])
        })
    };
    // The point each point faces across a slit, if any.
    let across: Vec<Option<usize>> = (0..points.len())
        .into_par_iter()
        .map(|a| {
            let p = &points[a];
            let na = normals[a]?;
            for k in 1..=slit_steps {
                let x = p + na * (step * k as f64);
                if grid.voxel_of(&x).is_none_or(|v| !inside[v]) {
                    return None;
                }
                let (b, d) = tree.nearest(&x)?;
                if d > MET * h || (points[b] - p).dot(&na) <= 0.0 {
                    continue;
                }
                let facing = normals[b].filter(|nb| nb.dot(&na) < FACING);
                return facing
                    .filter(|nb| thick(&points[b], nb) && thick(p, &na))
                    .map(|_| b);
            }
            None
        })
        .collect();
    let mut slit = vec![false; grid.len()];
    for (a, b) in across.into_iter().enumerate() {
        let Some(b) = b else { continue };
        for v in voxels_on_segment(grid, &points[a], &points[b]) {
            slit[v] |= inside[v];
        }
    }
    slit
}

/// The voxels of `grid` the segment `p`–`q` passes through, sampled every
/// [`SAMPLE_STEP`] voxels (a voxel may come more than once).
fn voxels_on_segment<'a>(grid: &'a Grid, p: &Point, q: &Point) -> impl Iterator<Item = usize> + 'a {
    let (p, q) = (*p, *q);
    let steps = ((q - p).norm() / (SAMPLE_STEP * grid.h)).ceil().max(1.0) as usize;
    (0..=steps).filter_map(move |k| grid.voxel_of(&(p + (q - p) * (k as f64 / steps as f64))))
}

/// Voxels of `body` that no run of neighbours (26-connected) joins to
/// its deepest voxel: what a medial tree grown from there
/// ([`crate::keyframe::teasar::medial_tree`]) leaves out.
pub fn left_out(body: &crate::keyframe::solid::Solid) -> usize {
    let Some(root) = (0..body.grid.len())
        .filter(|&i| body.inside[i])
        .max_by(|&a, &b| body.depth[a].total_cmp(&body.depth[b]).then(b.cmp(&a)))
    else {
        return 0;
    };
    let joined = body.grid.reached_from(&body.inside, [root]);
    body.inside.iter().filter(|&&i| i).count() - joined.iter().filter(|&&j| j).count()
}

/// The voxels of the connected pieces (26-connected) of `slit` that an
/// edge of `s` passes through: the slits a branch drawn on the unparted
/// solid runs through (from one part into the other, or along the slit,
/// which a branch in the middle of a part does not).
pub fn crossed_slits(
    grid: &Grid,
    slit: &[bool],
    s: &crate::types::skeleton::Skeleton,
) -> Vec<bool> {
    let seeds = s
        .edges
        .iter()
        .flat_map(|&[a, b]| voxels_on_segment(grid, &s.nodes[a], &s.nodes[b]));
    grid.reached_from(slit, seeds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keyframe::solid::{Solid, SolidParams};
    use crate::lab::test_shapes::capped_tube;
    use crate::types::skeleton::Skeleton;

    /// Two closed tubes of radius 0.1 along x, their axes `gap` + 0.2
    /// apart in y.
    fn two_tubes(gap: f64) -> Vec<Point> {
        let mut pts = capped_tube(12_000);
        let other: Vec<Point> = pts
            .iter()
            .map(|p| Point::new(p.x, p.y + 0.2 + gap, p.z))
            .collect();
        pts.extend(other);
        pts
    }

    #[test]
    fn a_tube_s_normals_all_point_away_from_its_axis() {
        let pts = capped_tube(12_000);
        let tree = PointTree::new(&pts);
        let s = Solid::new(&pts, &tree, &SolidParams::default()).unwrap();
        let outside: Vec<bool> = s.inside.iter().map(|i| !i).collect();
        let normals = outward_normals(
            &pts,
            &tree,
            &s.grid,
            &outside,
            SolidParams::default().closing,
        );
        let mut known = 0;
        for (p, n) in pts.iter().zip(&normals).filter(|(p, _)| p.x.abs() < 0.9) {
            if let Some(n) = n {
                known += 1;
                let radial = Vector::new(0.0, p.y, p.z);
                assert!(n.dot(&radial) > 0.0, "{p} {n}");
            }
        }
        assert!(known > 9_000, "{known}");
    }

    #[test]
    fn two_tubes_that_nearly_touch_have_a_slit_between_them_and_one_tube_none() {
        let pts = two_tubes(0.01);
        let tree = PointTree::new(&pts);
        let s = Solid::new(&pts, &tree, &SolidParams::default()).unwrap();
        let between = s.grid.voxel_of(&Point::new(0.0, 0.105, 0.0)).unwrap();
        // The thickened shells meet: without the slit the tubes are one.
        assert!(s.inside[between]);
        let slit = s.slit.as_ref().expect("a closed solid has its slits");
        assert!(slit[between]);
        let parted = s.without(slit);
        assert!(!parted.inside[between]);
        // Each tube keeps its own axis, as deep as its radius (0.1) less a
        // voxel and a half (the slit takes the voxels its surface points
        // are in; a voxel's centre is up to half a voxel off the axis).
        for y in [0.0, 0.21] {
            let axis = s.grid.voxel_of(&Point::new(0.0, y, 0.0)).unwrap();
            assert!(parted.inside[axis]);
            assert!(
                parted.depth[axis] > 0.1 - 1.5 * s.grid.h,
                "{y}: {}",
                parted.depth[axis]
            );
        }

        let one = capped_tube(12_000);
        let tree = PointTree::new(&one);
        let s = Solid::new(&one, &tree, &SolidParams::default()).unwrap();
        let slit = s.slit.as_ref().unwrap();
        assert_eq!(slit.iter().filter(|&&x| x).count(), 0);
    }

    #[test]
    fn tubes_apart_have_no_slit_and_a_thicker_shell_still_finds_one() {
        // Wider than the thickened shell: the flood goes between them.
        let pts = two_tubes(0.1);
        let tree = PointTree::new(&pts);
        let s = Solid::new(&pts, &tree, &SolidParams::default()).unwrap();
        let between = s.grid.voxel_of(&Point::new(0.0, 0.15, 0.0)).unwrap();
        assert!(!s.inside[between]);
        assert!(!s.slit.as_ref().unwrap().contains(&true));
        // A shell thickened by two layers: the marches reach past it.
        let pts = two_tubes(0.01);
        let tree = PointTree::new(&pts);
        let thick = SolidParams {
            closing: 2,
            ..SolidParams::default()
        };
        let s = Solid::new(&pts, &tree, &thick).unwrap();
        let between = s.grid.voxel_of(&Point::new(0.0, 0.105, 0.0)).unwrap();
        assert!(s.slit.as_ref().unwrap()[between]);
    }

    #[test]
    fn a_tree_from_the_deepest_voxel_leaves_out_a_separate_tube() {
        let one = capped_tube(12_000);
        let tree = PointTree::new(&one);
        let s = Solid::new(&one, &tree, &SolidParams::default()).unwrap();
        assert_eq!(left_out(&s), 0);
        let pts = two_tubes(0.1);
        let tree = PointTree::new(&pts);
        let s = Solid::new(&pts, &tree, &SolidParams::default()).unwrap();
        let solid = s.inside.iter().filter(|&&i| i).count();
        // One of the two, about half the solid.
        let out = left_out(&s) as f64 / solid as f64;
        assert!((out - 0.5).abs() < 0.05, "{out}");
    }

    #[test]
    fn a_branch_across_the_slit_crosses_it_and_one_along_an_axis_does_not() {
        let pts = two_tubes(0.01);
        let tree = PointTree::new(&pts);
        let s = Solid::new(&pts, &tree, &SolidParams::default()).unwrap();
        let slit = s.slit.as_ref().unwrap();
        let across = Skeleton::new(
            vec![Point::new(0.0, 0.0, 0.0), Point::new(0.0, 0.21, 0.0)],
            vec![[0, 1]],
        );
        let cut = crossed_slits(&s.grid, slit, &across);
        assert!(cut.contains(&true));
        assert!(cut.iter().zip(slit).all(|(&c, &s)| !c || s));
        let along = Skeleton::new(
            vec![Point::new(-0.8, 0.0, 0.0), Point::new(0.8, 0.0, 0.0)],
            vec![[0, 1]],
        );
        assert!(!crossed_slits(&s.grid, slit, &along).contains(&true));
    }
}
