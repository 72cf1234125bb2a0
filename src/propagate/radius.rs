//! Radii of a propagated skeleton: how far each body point's node lies
//! from the surface, measured on a key frame ([`radii`]), and the choice,
//! branch by branch, between two placements of one skeleton by how well
//! they keep those radii on a later frame ([`better_fitting`]), and the
//! nodes left far outside the body drawn back onto it ([`drawn_in`]).
//!
//! Beyond the paper: the registration of §5 warps the propagated skeleton
//! onto the frame's initial skeleton, which often holds two or three limbs
//! and puts them where its samples contracted; a limb it matched wrongly
//! (a waving forearm) is pulled off its body part, and the tracking onto
//! the points cannot bring it back. A part keeps its thickness from frame
//! to frame, so a node that has moved off its part's axis no longer lies
//! at its radius from the surface.

use crate::propagate::track::Cloud;
use crate::types::{Point, Skeleton, Vector};
use std::collections::HashMap;

/// Per id of `s`, its node's distance to the surface of `cloud` (input
/// units; [`Cloud::depth`]): for a chain node on a part's axis, the
/// part's radius; for a tip, the radius of its end cap.
pub fn radii(s: &Skeleton, cloud: &Cloud) -> HashMap<u64, f64> {
    s.ids
        .iter()
        .zip(&s.nodes)
        .map(|(&id, x)| (id, cloud.depth(x)))
        .collect()
}

/// How one-sided the surface of `cloud` is around `x`: the length of the
/// mean unit vector from `x` to the points within 1.5 times its depth.
/// Near 0 where the surface closes round `x`, higher where it sees half
/// a shell (a single-view scan), 1 where no point is that near.
pub fn openness(x: &Point, cloud: &Cloud) -> f64 {
    let d = cloud.depth(x);
    let mut sum = Vector::zeros();
    let mut n = 0usize;
    cloud.tree.within(x, 1.5 * d, |j, _| {
        if let Some(u) = (cloud.points[j] - x).try_normalize(1e-12) {
            sum += u;
            n += 1;
        }
    });
    if n == 0 {
        1.0
    } else {
        sum.norm() / n as f64
    }
}

/// Branches whose surface is more open than this ([`openness`], mean over
/// the branch) keep the registered placement: on half a shell, a node
/// behind the axis is as far from the visible points as one on it, so the
/// radius does not tell the better placement. The limit lies between the
/// typical openness of clean synthetic branches and that of scanned ones.
pub const MAX_OPENNESS: f64 = 0.45;

/// On a surface more open than [`MAX_OPENNESS`], the rigid placement still
/// replaces the registered one where it keeps the radii better by more
/// than this fraction of the branch's mean radius: a branch
/// the registration pulled off its part, out of the points, misfits even
/// on half a shell. Of the margins tried on the synthetic scans, this one
/// gave the best recall with fewer topology flips, and left the clean
/// sequences unchanged.
pub const OPEN_MARGIN: f64 = 0.25;

/// The placement of each branch of one skeleton that keeps its radii
/// better: `registered` and `rigid` have the same graph and ids (the
/// chain's skeleton warped by §5's registration, and placed without it:
/// moved rigidly, and branch by branch by
/// [`crate::propagate::articulate::branches_followed`]);
/// per branch (its chain and end nodes; junctions keep the registered
/// place, and the link to a replaced branch stretches by what the
/// registration moved them, at most its `max_move`), the mean
/// `|depth − radius|` over its nodes with a known radius decides, and the
/// rigid placement is taken only where it is lower and the surface closes
/// round the branch at the rigid placement ([`MAX_OPENNESS`]), or lower by
/// more than [`OPEN_MARGIN`] of the branch's radius where it does not.
/// Returns
/// `registered` with those branches replaced (unchanged when the two do
/// not have the same ids).
pub fn better_fitting(
    rigid: &Skeleton,
    registered: &Skeleton,
    radii: &HashMap<u64, f64>,
    cloud: &Cloud,
) -> Skeleton {
    let misfit = |s: &Skeleton, nodes: &[usize]| -> Option<f64> {
        let off: Vec<f64> = nodes
            .iter()
            .filter_map(|&i| {
                radii
                    .get(&s.ids[i])
                    .map(|r| (cloud.depth(&s.nodes[i]) - r).abs())
            })
            .collect();
        (!off.is_empty()).then(|| off.iter().sum::<f64>() / off.len() as f64)
    };
    if rigid.ids != registered.ids || rigid.nodes.len() != registered.nodes.len() {
        return registered.clone();
    }
    let deg = rigid.degrees();
    let mut out = registered.clone();
    for b in rigid.branches() {
        let nodes: Vec<usize> = b.into_iter().filter(|&i| deg[i] <= 2).collect();
        if nodes.is_empty() {
            continue;
        }
        let (Some(m_rigid), Some(m_registered)) =
            (misfit(rigid, &nodes), misfit(registered, &nodes))
        else {
            continue;
        };
        if m_rigid >= m_registered {
            continue;
        }
        let known: Vec<f64> = nodes
            .iter()
            .filter_map(|&i| radii.get(&rigid.ids[i]).copied())
            .collect();
        let mean_radius = known.iter().sum::<f64>() / known.len() as f64;
        // A misfit by more than the margin decides on any surface; below
        // it, every third node tells how open the branch's surface is.
        let closed = || {
            let sampled: Vec<usize> = nodes.iter().copied().step_by(3).collect();
            sampled
                .iter()
                .map(|&i| openness(&rigid.nodes[i], cloud))
                .sum::<f64>()
                / sampled.len() as f64
                <= MAX_OPENNESS
        };
        if m_rigid + OPEN_MARGIN * mean_radius < m_registered || closed() {
            for &i in &nodes {
                out.nodes[i] = rigid.nodes[i];
            }
        }
    }
    out
}

/// Directions of the rays [`outside`] casts: the six axes and the eight
/// diagonals of a cube.
pub const RAYS: [[f64; 3]; 14] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
    [1.0, 1.0, 1.0],
    [1.0, 1.0, -1.0],
    [1.0, -1.0, 1.0],
    [1.0, -1.0, -1.0],
    [-1.0, 1.0, 1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [-1.0, -1.0, -1.0],
];

/// Rays of [`RAYS`] that may leave the points from a node inside the
/// body: a closed surface stops every ray, one through a gap between two
/// limbs may pass.
pub const INSIDE_ESCAPES: usize = 2;

/// How near a ray must come to a point to hit the surface, as a fraction
/// of the diagonal: a few spacings of the tracking cloud's points.
pub const RAY_HIT: f64 = 0.01;

/// Whether `x` lies outside the surface of `cloud` (`diag`, its
/// diagonal): more than [`INSIDE_ESCAPES`] of the [`RAYS`] from it travel
/// a diagonal without coming within [`RAY_HIT`] of a point (each marched
/// by its distance to the nearest point, which it cannot step through;
/// [`Cloud::depth`], the third nearest, could). Unlike [`openness`],
/// which is high near any wall, this tells a node just outside a wall
/// from one just inside it.
pub fn outside(x: &Point, cloud: &Cloud, diag: f64) -> bool {
    let hit = RAY_HIT * diag;
    let mut escapes = 0;
    for r in RAYS {
        let u = Vector::new(r[0], r[1], r[2]).normalize();
        let mut t = 0.0;
        let stopped = loop {
            let Some((_, d)) = cloud.tree.nearest(&(x + u * t)) else {
                return true;
            };
            if d < hit {
                break true;
            }
            t += d;
            if t > diag {
                break false;
            }
        };
        escapes += usize::from(!stopped);
        if escapes > INSIDE_ESCAPES {
            return true;
        }
    }
    false
}

/// A node lies on its body part, for [`drawn_in`]'s test of whether the
/// surface closes round the skeleton, when its distance to the nearest
/// point is at most this many times its key radius.
pub const ON_BODY: f64 = 1.5;

/// Every how many nodes [`closed_round`] samples.
pub const CLOSED_STRIDE: usize = 4;

/// Share of the sampled nodes on their body part that must lie inside for
/// [`closed_round`]: on the clean real characters nearly all frames have
/// more, the single-view scans' frames nearly all fewer.
pub const CLOSED_SHARE: f64 = 0.75;

/// Whether the surface of `cloud` (`diag`, its diagonal) closes round the
/// nodes `on_body`: at least [`CLOSED_SHARE`] of every
/// [`CLOSED_STRIDE`]-th of them lies inside it (not [`outside`]). Behind
/// a single-view scan's half shells nearly every node is outside by the
/// rays; on a clean frame, nearly every node that lies at its radius from
/// the points is inside.
pub fn closed_round(on_body: &[Point], cloud: &Cloud, diag: f64) -> bool {
    let sampled: Vec<&Point> = on_body.iter().step_by(CLOSED_STRIDE).collect();
    let inside = sampled.iter().filter(|x| !outside(x, cloud, diag)).count();
    !sampled.is_empty() && inside as f64 >= CLOSED_SHARE * sampled.len() as f64
}

/// `s` with every node that lies off its body part drawn back onto it: a
/// node with a key radius `r` (`radii`, by id) whose distance `d` to the
/// nearest point of `cloud` exceeds `ratio × r + margin` and that lies
/// [`outside`] the surface (`diag`, its diagonal) is moved towards its
/// nearest point until it lies `r` from it, still outside: the next
/// step's cross-sections, which now reach it, centre it in its part. A
/// part keeps its thickness, so such a node has been left behind in the
/// air by a part that moved (a tentacle that swung), where no
/// cross-section reaches it; a node as far from the points but inside
/// (deep in a thick part) stays. Moved through the surface instead, a
/// node entered whatever part was nearest (the mantle next to a
/// tentacle). Only where the surface is [`closed_round`] the nodes that
/// lie at their radius ([`ON_BODY`]): behind a single-view scan's half
/// shells every node is outside by the rays, and drawn towards the shells
/// the scans' skeletons lost ids.
pub fn drawn_in(
    s: &Skeleton,
    radii: &HashMap<u64, f64>,
    cloud: &Cloud,
    diag: f64,
    ratio: f64,
    margin: f64,
) -> Skeleton {
    // Per node with a radius: its radius, nearest point and distance.
    let fit: Vec<Option<(f64, usize, f64)>> = s
        .ids
        .iter()
        .zip(&s.nodes)
        .map(|(id, x)| {
            let r = *radii.get(id)?;
            let (j, d) = cloud.tree.nearest(x)?;
            Some((r, j, d))
        })
        .collect();
    // The nodes off their part and outside (few, and the rays cost), then
    // whether the surface closes round the nodes on their part.
    let off: Vec<usize> = (0..s.len())
        .filter(|&i| {
            fit[i].is_some_and(|(r, _, d)| d > ratio * r + margin)
                && outside(&s.nodes[i], cloud, diag)
        })
        .collect();
    let mut out = s.clone();
    if off.is_empty() {
        return out;
    }
    let on_body: Vec<Point> = s
        .nodes
        .iter()
        .zip(&fit)
        .filter(|(_, f)| f.is_some_and(|(r, _, d)| d <= ON_BODY * r))
        .map(|(x, _)| *x)
        .collect();
    if !closed_round(&on_body, cloud, diag) {
        return out;
    }
    for i in off {
        if let Some((r, j, d)) = fit[i] {
            let q = cloud.points[j];
            out.nodes[i] = q + (s.nodes[i] - q) * (r / d);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagate::track::TrackParams;

    /// The bounding-box diagonal of [`tube`].
    const DIAG: f64 = 2.02;

    fn tube() -> Cloud {
        Cloud::new(
            &crate::lab::test_shapes::cylinder(6000),
            &TrackParams::default(),
        )
    }

    #[test]
    fn the_placement_that_keeps_the_radius_wins_branch_by_branch() {
        let cloud = tube();
        // On the axis of the tube of radius 0.1, and 0.06 off it.
        let on = crate::lab::test_shapes::line(20, 0.0);
        let off = crate::lab::test_shapes::line(20, 0.06);
        let r = radii(&on, &cloud);
        assert!(r.values().all(|&d| (d - 0.1).abs() < 0.01), "{r:?}");
        let kept = better_fitting(&on, &off, &r, &cloud);
        assert_eq!(kept.nodes, on.nodes);
        let kept = better_fitting(&off, &on, &r, &cloud);
        assert_eq!(kept.nodes, on.nodes);
    }

    #[test]
    fn on_half_a_shell_the_registration_stays() {
        // Only the half of the tube facing +y: a node behind the axis is as
        // far from it as one on the axis.
        let half: Vec<Point> = crate::lab::test_shapes::cylinder(6000)
            .into_iter()
            .filter(|p| p.y > 0.0)
            .collect();
        let cloud = Cloud::new(&half, &TrackParams::default());
        let on = crate::lab::test_shapes::line(20, 0.0);
        assert!(openness(&on.nodes[10], &cloud) > MAX_OPENNESS);
        assert!(openness(&on.nodes[10], &tube()) < MAX_OPENNESS);
        // Behind the axis keeps the radius (0.104 from the nearest points)
        // better than towards the shell (0.08), but by less than a quarter
        // radius, which says nothing here.
        let behind = crate::lab::test_shapes::line(20, -0.03);
        let front = crate::lab::test_shapes::line(20, 0.02);
        let r = radii(&on, &cloud);
        let kept = better_fitting(&behind, &front, &r, &cloud);
        assert_eq!(kept.nodes, front.nodes);
        // A registration that left the part (beyond the shell) misfits by
        // more: the rigid placement replaces it.
        let out = crate::lab::test_shapes::line(20, 0.3);
        let kept = better_fitting(&behind, &out, &r, &cloud);
        assert_eq!(kept.nodes, behind.nodes);
    }

    #[test]
    fn a_node_left_in_the_air_is_drawn_back_and_one_deep_inside_stays() {
        let cloud = tube();
        let on = crate::lab::test_shapes::line(20, 0.0);
        let r = radii(&on, &cloud);
        // The last six nodes 0.4 outside the tube of radius 0.1: drawn to
        // their radius from the nearest point (0.1 above the surface); the
        // rest, on the axis at their radius, stay.
        let mut part = on.clone();
        part.nodes[14..].iter_mut().for_each(|x| x.y = 0.5);
        assert!(outside(&part.nodes[16], &cloud, DIAG));
        let drawn = drawn_in(&part, &r, &cloud, DIAG, 2.0, 0.02);
        assert_eq!(drawn.nodes[..14], on.nodes[..14]);
        for x in &drawn.nodes[14..] {
            assert!((cloud.depth(x) - 0.1).abs() < 0.02, "{x:?}");
            assert!((x.y - 0.2).abs() < 0.02, "{x:?}");
        }
        // Deeper than its key radius (a node that was near the surface of a
        // thick part at the key), but inside: the surface closes round it.
        // (Away from the tube's open ends, through which rays leave.)
        let thin: HashMap<u64, f64> = r.keys().map(|&id| (id, 0.02)).collect();
        let mut mid = on.clone();
        mid.nodes.iter_mut().for_each(|x| x.x -= 0.5);
        assert!(!outside(&mid.nodes[10], &cloud, DIAG));
        assert_eq!(
            drawn_in(&mid, &thin, &cloud, DIAG, 2.0, 0.02).nodes,
            mid.nodes
        );
        // Round half a shell (a scan), nothing is drawn.
        let half: Vec<Point> = crate::lab::test_shapes::cylinder(6000)
            .into_iter()
            .filter(|p| p.y > 0.0)
            .collect();
        let shell = Cloud::new(&half, &TrackParams::default());
        assert!(closed_round(&on.nodes, &cloud, DIAG) && !closed_round(&on.nodes, &shell, DIAG));
        assert_eq!(
            drawn_in(&part, &r, &shell, DIAG, 2.0, 0.02).nodes,
            part.nodes
        );
    }
}
