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
//! solid crosses ([`crossed_slits`]), and the key frame keeps the parted
//! skeleton only where it has no more endpoints
//! (`keyframe::closed_solid_skeleton`).

use crate::geometry::kdtree::PointTree;
use crate::geometry::voxels::Grid;
use crate::types::{Point, Vector};
use rayon::prelude::*;

/// Neighbours a point's normal is fitted to.
pub const NORMAL_NEIGHBOURS: usize = 10;

/// Steps of half a voxel a point's normal is followed either way to meet
/// the flood (two voxels: past the thickened shell of its own surface).
pub const ORIENT_STEPS: usize = 4;

/// Largest |cos| between a neighbour's offset and a point's normal for the
/// normal's side to be handed on to it: a neighbour along the surface, not
/// across a slit or a thin part.
pub const ALONG_SURFACE: f64 = 0.5;

/// Largest cos between two normals that face each other across a slit.
pub const FACING: f64 = -0.5;

/// Each point's unit normal turned outward (away from the solid), or
/// `None` where neither side could be told. `outside` marks the grid's
/// flooded voxels.
pub fn outward_normals(
    points: &[Point],
    tree: &PointTree,
    grid: &Grid,
    outside: &[bool],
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
            crate::keyframe::bridge::least_varying(&pts)
        })
        .collect();
    let out_at = |x: &Point| grid.voxel_of(x).is_none_or(|i| outside[i]);
    let mut known = vec![false; points.len()];
    let mut queue = std::collections::VecDeque::new();
    for (i, p) in points.iter().enumerate() {
        let Some(n) = normal[i] else { continue };
        let first =
            |d: Vector| (1..=ORIENT_STEPS).find(|&k| out_at(&(p + d * (0.5 * k as f64 * grid.h))));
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
    // Handed on along the surface, nearest first from the points that met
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

/// Steps of half a voxel a point's outward normal is followed to the
/// surface facing it: slits up to this wide are parted (the widest the
/// thickened shell fills is about three voxels).
pub const SLIT_STEPS: usize = 6;

/// Least run, in half voxels, of the solid behind each side of a slit
/// along its normal for the slit to be parted.
pub const MIN_THICK: usize = 6;

/// The voxels between the surface points that face each other across a
/// slit: from each point with an outward normal ([`outward_normals`]) its
/// normal is followed in steps of half a voxel until it meets a point
/// (within half a voxel), leaves the solid (`inside`) or goes
/// [`SLIT_STEPS`] far; a point met whose normal faces the first
/// ([`FACING`]) closes a slit, and every voxel `inside` along the segment
/// between the two is in it, where the solid is at least [`MIN_THICK`]
/// deep behind both (two parts that touch, not an ear against the head).
pub fn slit_voxels(
    points: &[Point],
    tree: &PointTree,
    normals: &[Option<Vector>],
    grid: &Grid,
    inside: &[bool],
) -> Vec<bool> {
    let h = grid.h;
    let thick = |q: &Point, n: &Vector| {
        (1..=MIN_THICK).all(|k| {
            grid.voxel_of(&(q - n * (0.5 * h * k as f64)))
                .is_some_and(|v| inside[v])
        })
    };
    // The point each point faces across a slit, if any.
    let across: Vec<Option<usize>> = (0..points.len())
        .into_par_iter()
        .map(|a| {
            let p = &points[a];
            let na = normals[a]?;
            for k in 1..=SLIT_STEPS {
                let x = p + na * (0.5 * h * k as f64);
                if grid.voxel_of(&x).is_none_or(|v| !inside[v]) {
                    return None;
                }
                let (b, d) = tree.nearest(&x)?;
                if d > 0.5 * h || (points[b] - p).dot(&na) <= 0.0 {
                    continue;
                }
                let facing =
                    normals[b].is_some_and(|nb| nb.dot(&na) < FACING && thick(&points[b], &nb));
                return (facing && thick(p, &na)).then_some(b);
            }
            None
        })
        .collect();
    let mut slit = vec![false; grid.len()];
    for (a, b) in across.into_iter().enumerate() {
        let Some(b) = b else { continue };
        let (p, q) = (points[a], points[b]);
        let steps = ((q - p).norm() / (0.25 * h)).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let y = p + (q - p) * (s as f64 / steps as f64);
            if let Some(v) = grid.voxel_of(&y).filter(|&v| inside[v]) {
                slit[v] = true;
            }
        }
    }
    slit
}

/// The voxels of the connected pieces (26-connected) of `slit` that an
/// edge of `s` passes through (sampled every quarter voxel): the slits a
/// branch drawn on the unparted solid crosses from one part into another.
pub fn crossed_slits(
    grid: &Grid,
    slit: &[bool],
    s: &crate::types::skeleton::Skeleton,
) -> Vec<bool> {
    let mut seeds = Vec::new();
    for &[a, b] in &s.edges {
        let (p, q) = (s.nodes[a], s.nodes[b]);
        let steps = ((q - p).norm() / (0.25 * grid.h)).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let x = p + (q - p) * (k as f64 / steps as f64);
            if let Some(v) = grid.voxel_of(&x).filter(|&v| slit[v]) {
                seeds.push(v);
            }
        }
    }
    let mut cut = vec![false; grid.len()];
    while let Some(v) = seeds.pop() {
        if cut[v] {
            continue;
        }
        cut[v] = true;
        for d in &crate::geometry::voxels::NEIGHBOURS_26 {
            if let Some(w) = grid.offset(v, *d).filter(|&w| slit[w] && !cut[w]) {
                seeds.push(w);
            }
        }
    }
    cut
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
        let normals = outward_normals(&pts, &tree, &s.grid, &outside);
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
