//! Tracking a propagated skeleton onto the current frame's points: the
//! skeleton, moved rigidly and registered onto the frame's initial
//! skeleton (§5), is followed onto the frame's surface by its
//! cross-sections ([`follow`]): chain nodes go to the centres of the
//! sections cut through them, limb tips are laid along their limbs, and
//! the rest moves with an embedded deformation fitted to those moves.
//! What the registration of §5 cannot do for a part the initial skeleton
//! missed (an initial skeleton often holds two or three limbs), this does
//! from the points. Topology and ids are kept: nodes move across their
//! chains, so ids stay on their body point.

use crate::geometry::kdtree::PointTree;
use crate::geometry::limb_end::{cap_centre, surface_end, tail_on_ray, AXIS_DIRECTION_NODES};
use crate::geometry::neighbour_graph::NeighbourGraph;
use crate::keyframe::recentre::CrossSections;
use crate::register::deform::{deform, DeformParams, Fit};
use crate::types::skeleton::Skeleton;
use crate::types::{Point, Vector};

/// Parameters of [`track`]; lengths are fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackParams {
    /// Points of the frame's subsample that the skeleton is followed onto:
    /// enough for sections as good as those of the whole frame, which only
    /// cost more time; far fewer put the sections off the axis.
    pub points: usize,
    /// Neighbours of a point in the cloud's graph: few, as a denser graph
    /// gives the same sections for more time.
    pub neighbours: usize,
    /// Rounds of [`follow`] a step of the live forward pass.
    pub rounds: usize,
    /// Rounds of [`follow`] a step of the backward pass, which gives the
    /// final skeletons: with the registration checked by the key's radii, a
    /// second round gains little recall for a large share of the merger's
    /// time.
    pub backward_rounds: usize,
    /// Largest total move of a node.
    pub max_move: f64,
    /// Largest share by which the tracking may lengthen a branch
    /// ([`kept_lengths`]).
    pub max_stretch: f64,
    /// The deformation that moves the nodes without a section of their own,
    /// with few Gauss–Newton iterations and relaxations: more give the same
    /// skeletons for much more time.
    pub fill: DeformParams,
    /// The cross-sections, with no second try: a propagated node is near
    /// its axis, and the retries would cost time for nothing.
    pub sections: crate::keyframe::recentre::RecentreParams,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams {
            points: 6000,
            neighbours: 6,
            rounds: 1,
            backward_rounds: 1,
            max_move: 0.05,
            max_stretch: 0.05,
            fill: DeformParams {
                node_spacing: 0.02,
                iterations: 1,
                relaxations: 1,
                ..DeformParams::default()
            },
            sections: crate::keyframe::recentre::RecentreParams {
                retry: false,
                ..Default::default()
            },
        }
    }
}

/// The frame's surface as a skeleton is tracked onto it: an evenly strided
/// subsample of the frame's points with its k-d tree and neighbour graph.
/// Built once per frame (points, tree and graph) and kept while the
/// frame's segment is open, for the forward and the backward pass.
pub struct Cloud {
    /// Points (input units).
    pub points: Vec<Point>,
    /// Their k-d tree.
    pub tree: PointTree,
    /// Their neighbour graph.
    pub graph: NeighbourGraph,
}

impl Cloud {
    /// About `p.points` of `points`, evenly strided, with their tree and
    /// graph (`p.neighbours` neighbours a point, links up to 1.5 spacings).
    pub fn new(points: &[Point], p: &TrackParams) -> Self {
        let points = crate::geometry::icp::strided(points, p.points);
        let tree = PointTree::new(&points);
        let graph = NeighbourGraph::new(&points, &tree, p.neighbours, 1.5);
        Cloud {
            points,
            tree,
            graph,
        }
    }

    /// Distance from `x` to the surface ([`PointTree::depth`]).
    pub fn depth(&self, x: &Point) -> f64 {
        self.tree.depth(x)
    }
}

impl std::fmt::Debug for Cloud {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Cloud({} points)", self.points.len())
    }
}

/// Moves the nodes of `s` onto the medial axis of `cloud` (topology and ids
/// kept): [`follow`] on the cloud's cross-sections, `p.rounds` rounds,
/// then every branch it lengthened by more than `p.max_stretch` put back
/// ([`kept_lengths`]); `diag` scales the parameters.
pub fn track(s: &Skeleton, cloud: &Cloud, diag: f64, p: &TrackParams) -> Skeleton {
    if p.rounds == 0 || s.is_empty() || cloud.points.len() < 16 {
        return s.clone();
    }
    let surface = CrossSections {
        points: &cloud.points,
        tree: &cloud.tree,
        graph: &cloud.graph,
        diag,
    };
    kept_lengths(s, &follow(s, &surface, p), p.max_stretch)
}

/// `tracked` (the tracking of `s`, same graph and ids) with each branch
/// that the tracking made longer than `1 + max_stretch` times its length
/// in `s` put back where `s` had it (its chain and end nodes; junctions
/// keep the tracked place). A body's parts keep their lengths from frame
/// to frame: a branch the tracking lengthened has been pulled into a
/// zigzag by the sections of a thick part (a torso, a head), which each
/// frame would fold further.
pub fn kept_lengths(s: &Skeleton, tracked: &Skeleton, max_stretch: f64) -> Skeleton {
    if s.ids != tracked.ids || s.nodes.len() != tracked.nodes.len() {
        return tracked.clone();
    }
    let deg = s.degrees();
    let mut out = tracked.clone();
    for b in s.branches() {
        if tracked.path_length(&b) > (1.0 + max_stretch) * s.path_length(&b) {
            for &i in b.iter().filter(|&&i| deg[i] <= 2) {
                out.nodes[i] = s.nodes[i];
            }
        }
    }
    out
}

/// Follows a skeleton onto a surface by its cross-sections: `p.rounds`
/// times, every chain node that has a clean section moves to its centre
/// ([`crate::keyframe::recentre::recentre`]), the uncentred tip of every limb is
/// laid again along the limb (`tails`), every other node (junctions,
/// and chains where sections fail) moves with the embedded deformation
/// (§5.3, [`deform`] with parameters `p.fill`) fitted to those moves, no
/// farther than the moves near it (`fill_bounds`), and
/// chains are smoothed (two Laplacian steps, λ = 0.5). A limb that has
/// swung beyond its old place so crawls after the part of it that still
/// has sections, and a junction turns with the parts around it. No node
/// ends farther than `p.max_move` (fraction of the diagonal) from where it
/// began.
pub fn follow(s: &Skeleton, surface: &CrossSections, p: &TrackParams) -> Skeleton {
    let max_move = p.max_move * surface.diag;
    let mut x = s.clone();
    for _ in 0..p.rounds {
        let (y, centred) = crate::keyframe::recentre::recentre(&x, surface, &p.sections);
        let mut d: Vec<Option<Vector>> = (0..x.len())
            .map(|i| centred[i].then(|| y.nodes[i] - x.nodes[i]))
            .collect();
        if !centred.iter().any(|&c| c) {
            break;
        }
        for (tail, moved) in tails(&x, &y, &centred, surface) {
            for (j, p) in tail.into_iter().zip(moved) {
                d[j] = Some(p - x.nodes[j]);
            }
        }
        let fits: Vec<Fit> = (0..x.len())
            .filter_map(|i| {
                d[i].map(|di| Fit {
                    node: i,
                    target: x.nodes[i] + di,
                    weight: 1.0,
                })
            })
            .collect();
        let z = deform(&x, &fits, surface.diag, &p.fill);
        let bound = fill_bounds(&x, &d, p.fill.radius * surface.diag);
        for (i, di) in d.iter_mut().enumerate() {
            if di.is_none() {
                let m = z.nodes[i] - x.nodes[i];
                let n = m.norm();
                let m = if n > bound[i] { m * (bound[i] / n) } else { m };
                *di = Some(m);
            }
        }
        for (p, di) in x.nodes.iter_mut().zip(&d) {
            *p += di.unwrap_or_else(Vector::zeros);
        }
        x = crate::geometry::graph_ops::smooth(&x, 0.5, 2);
    }
    for (p, q) in x.nodes.iter_mut().zip(&s.nodes) {
        let m = *p - q;
        if m.norm() > max_move {
            *p = q + m * (max_move / m.norm());
        }
    }
    x
}

/// Per node of `x`, the farthest a node without a move of its own may
/// move with the deformation: the largest of the moves `d` of the nodes
/// within `radius` of it along the skeleton, or the move of the nearest
/// node with one where none is that near. The embedded deformation fits
/// the moves it is given; carried past them over a long lever (a stretch
/// of a thick torso without a clean section, far from the nearest one)
/// its affine maps moved nodes by a good part of the body's size.
fn fill_bounds(x: &Skeleton, d: &[Option<Vector>], radius: f64) -> Vec<f64> {
    let adj = x.adjacency();
    let edges = |u: usize, visit: &mut dyn FnMut(usize, f64)| {
        for &v in &adj[u] {
            visit(v, (x.nodes[u] - x.nodes[v]).norm());
        }
    };
    let mut bound = vec![0.0f64; x.len()];
    let mut near = vec![false; x.len()];
    let sources: Vec<usize> = (0..x.len()).filter(|&i| d[i].is_some()).collect();
    for &f in &sources {
        let m = d[f].map_or(0.0, |v| v.norm());
        let reached = crate::geometry::dijkstra::dijkstra(&[f], radius, None, |u, visit| {
            edges(u, &mut |v, w| visit(v, w))
        });
        for &v in reached.dist.keys() {
            bound[v] = bound[v].max(m);
            near[v] = true;
        }
    }
    if near.iter().all(|&n| n) || sources.is_empty() {
        return bound;
    }
    let reached = crate::geometry::dijkstra::dijkstra(&sources, f64::INFINITY, None, |u, visit| {
        edges(u, &mut |v, w| visit(v, w))
    });
    for v in (0..x.len()).filter(|&v| !near[v]) {
        if let Some(path) = reached.path_to(v) {
            bound[v] = d[path[0]].map_or(0.0, |m| m.norm());
        }
    }
    bound
}

/// The uncentred end of every limb, laid again from the centred part
/// before it. For a chain from an endpoint, its first centred node `k`
/// (walking inwards) and the centred node up to [`AXIS_DIRECTION_NODES`]
/// further in give the limb's direction `u` after re-centring (`y`). A
/// limb's rounded tip has no closed cross-section, so the nodes from the
/// endpoint to `k` are
/// placed on the ray from `k` along `u`, spread as they were, out to the
/// centre of its end cap ([`crate::geometry::limb_end`], the rule the key
/// frames end their limbs by too). Where no tip is
/// found within twice the old tail's length, the tail turns rigidly with
/// the limb instead (at most 30° a round). Moved with its nearest centred
/// node alone, a tail would bend away from a limb that swung, or poke out
/// of it. Returns each tail's nodes and their new positions.
fn tails(
    x: &Skeleton,
    y: &Skeleton,
    centred: &[bool],
    surface: &CrossSections,
) -> Vec<(Vec<usize>, Vec<Point>)> {
    let mut out = Vec::new();
    for chain in x.limbs() {
        let Some(k) = chain.iter().position(|&i| centred[i]) else {
            continue;
        };
        if k == 0 {
            continue;
        }
        let Some(m) = (k + 1..chain.len().min(k + 1 + AXIS_DIRECTION_NODES))
            .rev()
            .find(|&m| centred[chain[m]])
        else {
            continue;
        };
        let (a, c) = (chain[k], chain[m]);
        let (Some(before), Some(u)) = (
            (x.nodes[a] - x.nodes[c]).try_normalize(1e-12),
            (y.nodes[a] - y.nodes[c]).try_normalize(1e-12),
        ) else {
            continue;
        };
        let tail: Vec<usize> = chain[..k].to_vec();
        // Arc length from `a` out to each tail node, as it was.
        let mut arc = vec![0.0; k + 1];
        for i in (0..k).rev() {
            arc[i] = arc[i + 1] + (x.nodes[chain[i]] - x.nodes[chain[i + 1]]).norm();
        }
        let length = arc[0];
        let origin = y.nodes[a];
        let radius = surface.depth(&origin);
        let end = surface_end(
            surface.points,
            surface.tree,
            &origin,
            &u,
            radius,
            2.0 * length + 2.0 * radius,
        );
        let moved = match end {
            Some(end) => tail_on_ray(&origin, &u, cap_centre(end, radius), &arc[..k]),
            None => {
                let angle = before.dot(&u).clamp(-1.0, 1.0).acos();
                let axis = before.cross(&u).try_normalize(1e-12);
                let turn = axis.map_or_else(nalgebra::Rotation3::identity, |ax| {
                    nalgebra::Rotation3::from_axis_angle(
                        &nalgebra::Unit::new_unchecked(ax),
                        angle.min(std::f64::consts::FRAC_PI_6),
                    )
                });
                tail.iter()
                    .map(|&j| origin + turn * (x.nodes[j] - x.nodes[a]))
                    .collect()
            }
        };
        out.push((tail, moved));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_branch_the_tracking_folds_keeps_its_place_and_one_it_moves_goes() {
        let s = crate::lab::test_shapes::line(21, 0.0);
        // Moved across, its length kept: taken.
        let moved = crate::lab::test_shapes::line(21, 0.03);
        assert_eq!(kept_lengths(&s, &moved, 0.05).nodes, moved.nodes);
        // Folded into a zigzag over a fifth longer: put back.
        let mut folded = s.clone();
        for (k, p) in folded.nodes.iter_mut().enumerate() {
            p.y += if k % 2 == 0 { 0.0 } else { 0.04 };
        }
        assert!(folded.length() > 1.2 * s.length());
        assert_eq!(kept_lengths(&s, &folded, 0.05).nodes, s.nodes);
    }

    #[test]
    fn a_node_far_from_every_fitted_one_moves_no_farther_than_its_nearest() {
        // A chain of 21 nodes 0.05 apart; node 0 moves 0.01, node 20 moves
        // 0.03; the deformation radius reaches two edges.
        let s = crate::lab::test_shapes::line(21, 0.0);
        let mut d: Vec<Option<Vector>> = vec![None; s.len()];
        d[0] = Some(Vector::new(0.0, 0.01, 0.0));
        d[20] = Some(Vector::new(0.0, 0.03, 0.0));
        let bound = fill_bounds(&s, &d, 0.11);
        assert!((bound[1] - 0.01).abs() < 1e-12, "{bound:?}");
        assert!((bound[5] - 0.01).abs() < 1e-12, "{bound:?}");
        assert!((bound[14] - 0.03).abs() < 1e-12, "{bound:?}");
        assert!((bound[19] - 0.03).abs() < 1e-12, "{bound:?}");
    }

    #[test]
    fn an_offset_line_moves_back_onto_the_tube_axis() {
        let pts = crate::lab::test_shapes::cylinder(6000);
        let p = TrackParams {
            points: pts.len(),
            ..TrackParams::default()
        };
        let cloud = Cloud::new(&pts, &p);
        let s = Skeleton::new(
            (0..21)
                .map(|k| Point::new(-0.5 + k as f64 * 0.05, 0.04, 0.0))
                .collect(),
            (0..20).map(|k| [k, k + 1]).collect(),
        );
        let out = track(&s, &cloud, 2.0, &p);
        for (a, b) in s.nodes.iter().zip(&out.nodes) {
            assert!(b.y.abs() < 0.02, "still off axis: {b}");
            assert!(
                (a.x - b.x).abs() < 1e-9 || (a.x - b.x).abs() < 0.01,
                "slid along: {a} -> {b}"
            );
        }
    }
}
