//! Branch-by-branch rigid motion of a propagated skeleton between two
//! frames: each branch takes the points of the earlier frame that lie
//! round it and follows them onto the later frame by trimmed ICP, as a
//! bone of an articulated body would.
//!
//! Beyond the paper: the frames' one rigid motion (the window's ICP) moves
//! a walker's torso but not a leg that swings, and on a single-view scan
//! the tracking onto cross-sections cannot always bring such a limb back
//! (half a shell has no closed section, and a limb that left its place has
//! none at all). The points round the limb in the earlier frame know where
//! it went.

use crate::geometry::icp::{align, IcpParams, Rigid};
use crate::geometry::kdtree::PointTree;
use crate::propagate::track::Cloud;
use crate::types::{Point, Skeleton};
use rayon::prelude::*;

/// Fewest points of a frame's cloud that branches or forks are aligned
/// onto; fewer are no surface to follow.
const MIN_CLOUD_POINTS: usize = 16;

/// Parameters of [`branches_followed`]; lengths are fractions of the
/// bounding-box diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArticulateParams {
    /// A point of the earlier frame belongs to its nearest node's branch
    /// when it lies within this many times the node's depth of it, plus
    /// `slack`.
    pub reach: f64,
    /// Added to the reach.
    pub slack: f64,
    /// Fewest points a branch needs to be followed.
    pub min_points: usize,
    /// Largest move of a node a branch's motion may make; a branch whose
    /// alignment would move a node farther stays.
    pub max_move: f64,
    /// The ICP of each branch; its samples are strided over the branch's
    /// points ([`crate::geometry::icp::strided`]: at least as many as asked,
    /// fewer than twice as many).
    pub icp: IcpParams,
    /// [`forks_carried`] moves each junction with the points of the
    /// earlier frame within this many times its depth (plus `slack`): the
    /// thick part its branches meet in (default 3; 0 leaves the
    /// junctions where the tracking put them). Beyond the paper.
    pub fork_reach: f64,
}

impl Default for ArticulateParams {
    fn default() -> Self {
        ArticulateParams {
            reach: 1.5,
            slack: 0.01,
            min_points: 40,
            max_move: 0.05,
            icp: IcpParams {
                samples: 100,
                iterations: 6,
                keep: 0.8,
                tolerance: 1e-4,
            },
            fork_reach: 3.0,
        }
    }
}

/// `s` (a skeleton on the earlier frame `from`, already moved into the
/// later frame's coordinates by the frames' rigid motion `t`) with each
/// branch's chain and end nodes moved by the rigid motion that brings its
/// points of `from` (moved by `t` too) onto `to`. Junctions stay. `diag`
/// scales the parameters. Same graph and ids as `s`; deterministic.
pub fn branches_followed(
    s: &Skeleton,
    from: &Cloud,
    t: &Rigid,
    to: &Cloud,
    diag: f64,
    p: &ArticulateParams,
) -> Skeleton {
    if s.is_empty() || from.points.is_empty() || to.points.len() < MIN_CLOUD_POINTS {
        return s.clone();
    }
    let deg = s.degrees();
    let branches = s.branches();
    // The branch of every chain node and endpoint.
    let mut branch_of = vec![usize::MAX; s.len()];
    for (b, nodes) in branches.iter().enumerate() {
        for &i in nodes {
            if deg[i] <= 2 {
                branch_of[i] = b;
            }
        }
    }
    let back = t.inverse();
    // Junctions own no points: their depth is not needed.
    let depth: Vec<f64> = s
        .nodes
        .par_iter()
        .zip(&branch_of)
        .map(|(x, &b)| {
            if b == usize::MAX {
                0.0
            } else {
                from.depth(&back.apply(x))
            }
        })
        .collect();
    let nodes = PointTree::new(&s.nodes);
    let slack = p.slack * diag;
    let owners: Vec<Option<(usize, Point)>> = from
        .points
        .par_iter()
        .map(|q| {
            let q = t.apply(q);
            let (i, d) = nodes.nearest(&q)?;
            (branch_of[i] != usize::MAX && d <= p.reach * depth[i] + slack)
                .then_some((branch_of[i], q))
        })
        .collect();
    let mut patches: Vec<Vec<Point>> = vec![Vec::new(); branches.len()];
    for (b, q) in owners.into_iter().flatten() {
        patches[b].push(q);
    }
    let max_move = p.max_move * diag;
    let motions: Vec<Option<Rigid>> = patches
        .par_iter()
        .enumerate()
        .map(|(b, patch)| {
            if patch.len() < p.min_points {
                return None;
            }
            let a = align(patch, &to.tree, &to.points, Rigid::identity(), diag, &p.icp);
            let far = branches[b]
                .iter()
                .filter(|&&i| branch_of[i] == b)
                .any(|&i| (a.transform.apply(&s.nodes[i]) - s.nodes[i]).norm() > max_move);
            (!far).then_some(a.transform)
        })
        .collect();
    let mut out = s.clone();
    for (i, &b) in branch_of.iter().enumerate() {
        if let Some(Some(m)) = motions.get(b) {
            out.nodes[i] = m.apply(&s.nodes[i]);
        }
    }
    out
}

/// `tracked` (the tracking of `before`, same graph and ids; `before` on
/// the earlier frame `from`, moved into the later frame's coordinates by
/// the frames' rigid motion `t`) with every junction put where the surface
/// round it moved: the points of `from` (moved by `t` too) within
/// `p.fork_reach` times the junction's depth (plus `p.slack`) of its place
/// in `before`, aligned onto `to` by ICP ([`ArticulateParams::icp`]),
/// carry that place, unless they would move it farther than
/// `p.max_move` (or are fewer than `p.min_points`: the tracked place
/// stays). A fork sits in the thick part its branches meet in, where a
/// plane across a branch cuts the part, not the branch, and the sections'
/// pull carries a fork through the part frame after frame (a lizard's
/// into its head). `diag` scales the lengths.
#[allow(clippy::too_many_arguments)]
pub fn forks_carried(
    before: &Skeleton,
    tracked: &Skeleton,
    from: &Cloud,
    t: &Rigid,
    to: &Cloud,
    diag: f64,
    p: &ArticulateParams,
) -> Skeleton {
    let reach = p.fork_reach;
    if before.ids != tracked.ids || from.points.is_empty() || to.points.len() < MIN_CLOUD_POINTS {
        return tracked.clone();
    }
    let back = t.inverse();
    let deg = before.degrees();
    let max_move = p.max_move * diag;
    let mut out = tracked.clone();
    for j in (0..before.len()).filter(|&j| deg[j] >= 3) {
        let x = before.nodes[j];
        let x0 = back.apply(&x);
        let r = reach * from.depth(&x0) + p.slack * diag;
        let patch = from.tree.within_sorted(&x0, r);
        if patch.len() < p.min_points {
            continue;
        }
        let pts: Vec<Point> = patch.iter().map(|&k| t.apply(&from.points[k])).collect();
        let a = align(&pts, &to.tree, &to.points, Rigid::identity(), diag, &p.icp);
        let y = a.transform.apply(&x);
        if (y - x).norm() <= max_move {
            out.nodes[j] = y;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::test_shapes::{cylinder, line};
    use crate::propagate::track::TrackParams;
    use crate::types::Vector;

    /// Two tubes (radius 0.1 round the x axis, and 0.5 above it) with
    /// their axes as two chains; the upper tube moved by `shift`.
    fn tubes(shift: Vector) -> (Cloud, Skeleton) {
        let lower = cylinder(3000);
        let upper = lower.iter().map(|q| q + Vector::new(0.0, 0.5, 0.0) + shift);
        let points: Vec<Point> = lower.iter().copied().chain(upper).collect();
        let (a, b) = (line(20, 0.0), line(20, 0.5));
        let nodes = a.nodes.iter().chain(&b.nodes).copied().collect();
        let edges = a
            .edges
            .iter()
            .copied()
            .chain(b.edges.iter().map(|e| [e[0] + 20, e[1] + 20]))
            .collect();
        (
            Cloud::new(&points, &TrackParams::default()),
            Skeleton::new(nodes, edges),
        )
    }

    #[test]
    fn each_branch_follows_its_own_points() {
        let shift = Vector::new(0.0, 0.03, -0.02);
        let (from, s) = tubes(Vector::zeros());
        let (to, _) = tubes(shift);
        let p = ArticulateParams::default();
        let out = branches_followed(&s, &from, &Rigid::identity(), &to, 2.5, &p);
        assert_eq!(
            (out.edges.clone(), out.ids.clone()),
            (s.edges.clone(), s.ids.clone())
        );
        for i in 0..20 {
            assert!(
                (out.nodes[i] - s.nodes[i]).norm() < 0.005,
                "lower tube stays"
            );
            let moved = out.nodes[20 + i] - s.nodes[20 + i];
            // Along its axis a tube's points do not tell a move.
            let across = Vector::new(0.0, moved.y, moved.z);
            assert!(
                (across - shift).norm() < 0.005,
                "upper tube follows: {moved:?}"
            );
        }
        // The earlier frame in coordinates of its own, `t` taking them to
        // the later frame's (where `s` already is): the same moves.
        let t = Rigid {
            rotation: nalgebra::Rotation3::from_axis_angle(&Vector::y_axis(), 0.3),
            translation: Vector::new(0.2, -0.1, 0.05),
        };
        let own: Vec<Point> = from.points.iter().map(|q| t.inverse().apply(q)).collect();
        let own = Cloud::new(&own, &TrackParams::default());
        let again = branches_followed(&s, &own, &t, &to, 2.5, &p);
        for (a, b) in again.nodes.iter().zip(&out.nodes) {
            assert!((a - b).norm() < 1e-3, "{a} vs {b}");
        }
        // A move beyond `max_move` (here 0.025) is not taken: the upper
        // tube stays where it was.
        let tight = ArticulateParams {
            max_move: 0.01,
            ..p
        };
        let out = branches_followed(&s, &from, &Rigid::identity(), &to, 2.5, &tight);
        assert_eq!(out.nodes[20..], s.nodes[20..]);
    }

    /// A fork in the middle of a thick box that the tracking pulled 0.04
    /// aside: carried by the box's surface, it lands where the box moved
    /// its old place (the box shifted by 0.01); the chains keep the
    /// tracked places.
    #[test]
    fn a_fork_moves_with_the_surface_round_it() {
        // 1000 points on each face of a box 0.8 × 0.6 × 0.5 round the
        // origin (an R2 sequence over each face).
        let blob = |shift: Vector| -> Vec<Point> {
            let half = [0.4, 0.3, 0.25];
            let mut pts = Vec::new();
            for axis in 0..3 {
                for side in [-1.0, 1.0] {
                    for i in 0..1000 {
                        let u = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract() * 2.0 - 1.0;
                        let v = (0.5 + i as f64 * 0.569_840_290_998_053_2).fract() * 2.0 - 1.0;
                        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                        let mut q = [0.0; 3];
                        q[axis] = side * half[axis];
                        q[a] = u * half[a];
                        q[b] = v * half[b];
                        pts.push(Point::new(q[0], q[1], q[2]) + shift);
                    }
                }
            }
            pts
        };
        let shift = Vector::new(0.01, -0.005, 0.0);
        let from = Cloud::new(&blob(Vector::zeros()), &TrackParams::default());
        let to = Cloud::new(&blob(shift), &TrackParams::default());
        let mut nodes = vec![Point::origin()];
        let mut edges = Vec::new();
        for d in [Vector::x(), Vector::y(), -Vector::x()] {
            for k in 1..=5 {
                nodes.push(Point::origin() + d * (0.05 * k as f64));
                edges.push([if k == 1 { 0 } else { nodes.len() - 2 }, nodes.len() - 1]);
            }
        }
        let before = Skeleton::new(nodes, edges);
        let mut tracked = before.clone();
        tracked.nodes[0] += Vector::new(0.04, 0.0, 0.0);
        let p = ArticulateParams::default();
        let out = forks_carried(&before, &tracked, &from, &Rigid::identity(), &to, 1.0, &p);
        assert!(
            (out.nodes[0] - (Point::origin() + shift)).norm() < 2e-3,
            "{:?}",
            out.nodes[0]
        );
        assert_eq!(&out.nodes[1..], &tracked.nodes[1..]);
        // Without points round it (no reach beyond the slack) it stays.
        let none = ArticulateParams {
            fork_reach: 0.0,
            slack: 0.0,
            ..p
        };
        let kept = forks_carried(
            &before,
            &tracked,
            &from,
            &Rigid::identity(),
            &to,
            1.0,
            &none,
        );
        assert_eq!(kept.nodes, tracked.nodes);
    }
}
