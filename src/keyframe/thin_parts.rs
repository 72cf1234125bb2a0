//! The thin parts a solid's skeleton misses, taken from the surface's
//! level sets: a tail that hangs against a thigh or lies along the rump.
//!
//! The solid's voxels are a few sampling spacings wide and its shell is
//! thickened before the flood ([`super::solid`]), so a part thinner than
//! that, or lying closer than that against another part, is welded to the
//! part it touches: its medial path is that part's, or a bump the spur
//! test prunes. The surface graph does not link across a gap wider than
//! the sampling, and its level sets follow such a part out to its end
//! ([`super::level_set_skeleton`]). The solid's skeleton keeps the thick
//! parts, where the level sets tangle; the level sets lend it what it does
//! not reach:
//!
//! 1. **Explained points** ([`explained`]): a point is explained by the
//!    skeleton when it lies within [`EXPLAINED_RADII`] times the radius of
//!    the nearest place on the skeleton (its distance to the surface),
//!    plus a sampling spacing: the body the skeleton describes, its balls.
//! 2. **Unexplained nodes**: a level-set node whose own points (those
//!    nearest to it) are more than [`UNEXPLAINED_SHARE`] unexplained lies
//!    in a part outside that body.
//! 3. **Thin parts**: a connected run of such nodes that joins the rest of
//!    the body, reaches at least `spur` of the diagonal from where it
//!    joins, and is at least `thin_parts` times as long as its nodes lie
//!    deep (a wire, not a corner of a thick part the balls leave out),
//!    with the pieces of the level-set graph that hang off it alone (a
//!    tail's tip that lies against a hock, inside the balls of the leg);
//!    not where such a piece ends within `spur` of the skeleton's own tip
//!    (then the run is a stretch of a limb it has, drawn elsewhere).
//! 4. **Grafted**: each joined by one edge from its node nearest to the
//!    skeleton, of those where it joins, to the skeleton's node nearest to
//!    that; where that node is on a limb's last `spur`, the limb's rest
//!    beyond it goes and the part carries the limb on (a foot the solid
//!    cut short, not a fork).

use crate::geometry::kdtree::PointTree;
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rayon::prelude::*;

/// A point lies in the body a skeleton describes within this many times
/// the radius of the nearest place on it (plus a sampling spacing): a
/// torso's section is not round, its far sides lie beyond one radius of
/// its axis.
pub const EXPLAINED_RADII: f64 = 1.5;

/// A level-set node lies outside the skeleton's body when more than this
/// share of its own points is unexplained.
pub const UNEXPLAINED_SHARE: f64 = 0.5;

/// Each of `points` explained by `s` (see the module documentation):
/// within [`EXPLAINED_RADII`] × the radius of the nearest place on `s`
/// plus `spacing`. The radius of a node is its depth in the points
/// (`tree`), interpolated along each edge, which is sampled at most
/// `spacing` apart. All unexplained when `s` has no nodes.
pub fn explained(s: &Skeleton, points: &[Point], tree: &PointTree, spacing: f64) -> Vec<bool> {
    if s.is_empty() || spacing <= 0.0 {
        return vec![false; points.len()];
    }
    let radius: Vec<f64> = s.nodes.par_iter().map(|n| tree.depth(n)).collect();
    let mut places = s.nodes.clone();
    let mut place_radius = radius.clone();
    for &[a, b] in &s.edges {
        let (pa, pb) = (s.nodes[a], s.nodes[b]);
        let n = ((pb - pa).norm() / spacing).ceil() as usize;
        for k in 1..n {
            let u = k as f64 / n as f64;
            places.push(pa + (pb - pa) * u);
            place_radius.push(radius[a] + (radius[b] - radius[a]) * u);
        }
    }
    let near = PointTree::new(&places);
    points
        .par_iter()
        .map(|x| {
            near.nearest(x)
                .is_some_and(|(i, d)| d <= EXPLAINED_RADII * place_radius[i] + spacing)
        })
        .collect()
}

/// `s` with the thin parts of `surface()` (the level-set skeleton of the
/// same `points`) that `s` does not explain grafted on (see the module
/// documentation); `spur` in input units, `slender` the least length over
/// depth of a part. `surface` is called only when some point is
/// unexplained; `s` itself, node for node, when there is no thin part.
/// Ids are `0..n`.
pub fn thin_parts_grafted(
    s: &Skeleton,
    points: &[Point],
    tree: &PointTree,
    spur: f64,
    slender: f64,
    surface: impl FnOnce() -> Skeleton,
) -> Skeleton {
    let mut out = s.clone();
    out.ids = (0..out.len() as u64).collect();
    if s.is_empty() {
        return out;
    }
    let spacing = crate::keyframe::solid::sampling_spacing(points, tree);
    let explained = explained(s, points, tree, spacing);
    if explained.iter().all(|&e| e) {
        return out;
    }
    let surface = surface();
    let parts = thin_parts(s, &surface, points, &explained, tree, spur, slender);
    if parts.is_empty() {
        return out;
    }
    let adj = s.adjacency();
    let limb_end = limb_ends(s, &adj, spur);
    let mut dropped = vec![false; s.len()];
    let near = PointTree::new(&s.nodes);
    let surface_adj = surface.adjacency();
    for part in &parts {
        let mut index = std::collections::HashMap::new();
        for &k in &part.nodes {
            index.insert(k, out.nodes.len());
            out.ids.push(out.nodes.len() as u64);
            out.nodes.push(surface.nodes[k]);
        }
        for &k in &part.nodes {
            for &m in &surface_adj[k] {
                if k < m {
                    if let (Some(&a), Some(&b)) = (index.get(&k), index.get(&m)) {
                        out.edges.push([a, b]);
                    }
                }
            }
        }
        let Some((j, _)) = near.nearest(&surface.nodes[part.root]) else {
            continue;
        };
        out.edges.push([index[&part.root], j]);
        for &k in limb_end.get(&j).into_iter().flatten() {
            dropped[k] = true;
        }
    }
    let keep: Vec<bool> = (0..out.len())
        .map(|i| i >= s.len() || !dropped[i])
        .collect();
    let mut out = crate::geometry::graph_ops::keep_nodes(&out, &keep);
    out.ids = (0..out.len() as u64).collect();
    out
}

/// A thin part of the level-set skeleton: its nodes, and the one it is
/// grafted by (the node of the run's boundary nearest to the skeleton).
struct ThinPart {
    nodes: Vec<usize>,
    root: usize,
}

/// The thin parts of `surface` that `s` does not explain (steps 2 and 3 of
/// the module documentation), largest first; a part that shares a node
/// with a larger one is left out (a tail's unexplained tip is a run of its
/// own, and hangs off the tail's upper run too).
fn thin_parts(
    s: &Skeleton,
    surface: &Skeleton,
    points: &[Point],
    explained: &[bool],
    tree: &PointTree,
    spur: f64,
    slender: f64,
) -> Vec<ThinPart> {
    // Each level-set node's own points, and how many of them are
    // unexplained.
    let nodes = PointTree::new(&surface.nodes);
    let mut own = vec![0usize; surface.len()];
    let mut unexplained = vec![0usize; surface.len()];
    let nearest: Vec<Option<usize>> = points
        .par_iter()
        .map(|x| nodes.nearest(x).map(|(i, _)| i))
        .collect();
    for (k, i) in nearest.into_iter().enumerate() {
        let Some(i) = i else { continue };
        own[i] += 1;
        unexplained[i] += usize::from(!explained[k]);
    }
    let adj = surface.adjacency();
    let outside_own = |i: usize| unexplained[i] as f64 > UNEXPLAINED_SHARE * own[i] as f64;
    // A node without points of its own takes the verdict of its
    // neighbours that have some.
    let outside: Vec<bool> = (0..surface.len())
        .map(|i| {
            if own[i] > 0 {
                outside_own(i)
            } else {
                adj[i].iter().any(|&j| own[j] > 0 && outside_own(j))
            }
        })
        .collect();
    let node_depth: Vec<f64> = surface.nodes.par_iter().map(|n| tree.depth(n)).collect();
    let s_nodes = PointTree::new(&s.nodes);
    let s_degree = s.degrees();
    let s_tips: Vec<Point> = (0..s.len())
        .filter(|&i| s_degree[i] == 1)
        .map(|i| s.nodes[i])
        .collect();
    let s_tips = PointTree::new(&s_tips);
    let mut seen = vec![false; surface.len()];
    let mut parts = Vec::new();
    for start in 0..surface.len() {
        if !outside[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let run = reached(start, &adj, |j| {
            let admit = outside[j] && !seen[j];
            seen[j] |= admit;
            admit
        });
        let Some((part, root)) = hanging(&run, &adj) else {
            continue;
        };
        // A piece hanging off the run that ends where a limb of `s` ends
        // is that limb: the run is a stretch of it the level sets drew
        // elsewhere, not a part `s` lacks.
        let in_run: std::collections::HashSet<usize> = run.iter().copied().collect();
        let copies_a_limb = part.iter().any(|&i| {
            !in_run.contains(&i)
                && adj[i].len() == 1
                && s_tips
                    .nearest(&surface.nodes[i])
                    .is_some_and(|(_, d)| d < spur)
        });
        if copies_a_limb {
            continue;
        }
        // The run's reach from where the part joins the rest of the body.
        let from_root =
            crate::geometry::dijkstra::dijkstra(&root, f64::INFINITY, None, |u, visit| {
                for &v in &adj[u] {
                    if in_run.contains(&v) {
                        visit(v, (surface.nodes[u] - surface.nodes[v]).norm());
                    }
                }
            });
        let reach = from_root.dist.values().copied().fold(0.0, f64::max);
        let mut depths: Vec<f64> = run.iter().map(|&i| node_depth[i]).collect();
        depths.sort_by(f64::total_cmp);
        let depth = depths[depths.len() / 2];
        if reach < spur || reach < slender * depth {
            continue;
        }
        let distance = |i: usize| {
            s_nodes
                .nearest(&surface.nodes[i])
                .map_or(f64::INFINITY, |x| x.1)
        };
        let root = root
            .into_iter()
            .min_by(|&a, &b| distance(a).total_cmp(&distance(b)).then(a.cmp(&b)))
            .expect("a node joined to the rest");
        parts.push(ThinPart { nodes: part, root });
    }
    parts.sort_by_key(|part| std::cmp::Reverse(part.nodes.len()));
    let mut taken = vec![false; surface.len()];
    parts.retain(|part| {
        let free = part.nodes.iter().all(|&i| !taken[i]);
        if free {
            part.nodes.iter().for_each(|&i| taken[i] = true);
        }
        free
    });
    parts
}

/// The part a run of unexplained level-set nodes (`run`, of a graph with
/// adjacency `adj`) belongs to, and its nodes joined to the rest of the
/// body: the run with the pieces of the graph that hang off it alone (a
/// tail's tip that lies against a hock, where the skeleton's balls
/// explain it, is the tail's), joined to the largest of the pieces it
/// touches. `None` when it touches none, or when another piece it touches
/// is larger than the run itself (a run between two parts of the body is
/// no thin part).
fn hanging(run: &[usize], adj: &[Vec<usize>]) -> Option<(Vec<usize>, Vec<usize>)> {
    let in_run: std::collections::HashSet<usize> = run.iter().copied().collect();
    // The pieces of the graph without the run that touch it, by their
    // first node met.
    let mut piece = std::collections::HashMap::new();
    let mut pieces: Vec<Vec<usize>> = Vec::new();
    for &i in run {
        for &j in &adj[i] {
            if in_run.contains(&j) || piece.contains_key(&j) {
                continue;
            }
            let label = pieces.len();
            piece.insert(j, label);
            let members = reached(j, adj, |m| {
                let admit = !in_run.contains(&m) && !piece.contains_key(&m);
                if admit {
                    piece.insert(m, label);
                }
                admit
            });
            pieces.push(members);
        }
    }
    let main =
        (0..pieces.len()).max_by(|&a, &b| pieces[a].len().cmp(&pieces[b].len()).then(b.cmp(&a)))?;
    let mut part = run.to_vec();
    for (label, members) in pieces.iter().enumerate() {
        if label == main {
            continue;
        }
        if members.len() > run.len() {
            return None;
        }
        part.extend(members);
    }
    let root = run
        .iter()
        .copied()
        .filter(|&i| adj[i].iter().any(|j| piece.get(j) == Some(&main)))
        .collect();
    Some((part, root))
}

/// The nodes reached from `start` along the graph of adjacency `adj`
/// through those `admit` lets in (it marks what it admits, so that no node
/// is let in twice), breadth first, `start` first.
fn reached(start: usize, adj: &[Vec<usize>], mut admit: impl FnMut(usize) -> bool) -> Vec<usize> {
    let mut out = vec![start];
    let mut k = 0;
    while k < out.len() {
        for &j in &adj[out[k]] {
            if admit(j) {
                out.push(j);
            }
        }
        k += 1;
    }
    out
}

/// For each node on the last `spur` of a limb of `s` (adjacency `adj`),
/// measured from the tip along the limb and short of its junction: the
/// nodes beyond it, out to the tip. The tip itself has none; a branch
/// with an endpoint at both ends is a limb from either.
fn limb_ends(
    s: &Skeleton,
    adj: &[Vec<usize>],
    spur: f64,
) -> std::collections::HashMap<usize, Vec<usize>> {
    let mut out = std::collections::HashMap::new();
    for branch in s.branches() {
        let reversed: Vec<usize> = branch.iter().rev().copied().collect();
        for limb in [&branch, &reversed] {
            if adj[limb[0]].len() != 1 {
                continue;
            }
            let mut from_tip = 0.0;
            for k in 0..limb.len() {
                if k > 0 {
                    from_tip += (s.nodes[limb[k]] - s.nodes[limb[k - 1]]).norm();
                }
                if from_tip > spur || (k > 0 && adj[limb[k]].len() != 2) {
                    break;
                }
                out.insert(limb[k], limb[..k].to_vec());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the surface of a tube of `radius` round the segment from
    /// `a` to `b`, rings `step` apart along it, `step` apart round it.
    fn tube(a: Point, b: Point, radius: f64, step: f64) -> Vec<Point> {
        let axis = b - a;
        let (u, v) = crate::geometry::sections::plane_basis(&axis.normalize());
        let rings = (axis.norm() / step).ceil() as usize;
        let around = ((std::f64::consts::TAU * radius / step).ceil() as usize).max(6);
        let mut out = Vec::new();
        for i in 0..=rings {
            let c = a + axis * (i as f64 / rings as f64);
            for j in 0..around {
                let t = std::f64::consts::TAU * (j as f64 + 0.5 * (i % 2) as f64) / around as f64;
                out.push(c + (u * t.cos() + v * t.sin()) * radius);
            }
        }
        out
    }

    /// A chain of nodes about `step` apart from `a` to `b`, both included.
    fn chain(a: Point, b: Point, step: f64) -> Skeleton {
        let n = ((b - a).norm() / step).ceil() as usize;
        let nodes = (0..=n)
            .map(|k| a + (b - a) * (k as f64 / n as f64))
            .collect();
        Skeleton::new(nodes, (0..n).map(|k| [k, k + 1]).collect())
    }

    /// `s` with `part` joined to it by an edge from the part's first node
    /// to node `at` of `s`.
    fn joined(s: &Skeleton, part: &Skeleton, at: usize) -> Skeleton {
        let mut nodes = s.nodes.clone();
        nodes.extend(&part.nodes);
        let mut edges = s.edges.clone();
        edges.extend(part.edges.iter().map(|&[a, b]| [a + s.len(), b + s.len()]));
        edges.push([at, s.len()]);
        Skeleton::new(nodes, edges)
    }

    const STEP: f64 = 0.01;

    /// A torso (a tube of radius 0.15 along x from 0 to 2) and its axis.
    fn torso() -> (Vec<Point>, Skeleton) {
        let (a, b) = (Point::new(0.0, 0.0, 0.0), Point::new(2.0, 0.0, 0.0));
        (tube(a, b, 0.15, STEP), chain(a, b, 0.02))
    }

    /// The torso with a tube of `radius` hanging from its middle down to
    /// `z` (rings `step` apart): its points, the torso's axis (the solid's
    /// skeleton, without the part), and the axis with the part's (the
    /// level sets').
    fn torso_with_part(radius: f64, z: f64, step: f64) -> (Vec<Point>, Skeleton, Skeleton) {
        let (mut points, axis) = torso();
        let end = Point::new(1.0, 0.0, z);
        points.extend(tube(Point::new(1.0, 0.0, -0.15), end, radius, step));
        let surface = joined(&axis, &chain(Point::new(1.0, 0.0, -0.12), end, 0.02), 50);
        (points, axis, surface)
    }

    /// [`thin_parts_grafted`] of `points` with `axis` for the skeleton and
    /// `surface` for the level sets, spur 0.1, slenderness 15.
    fn grafted(points: &[Point], axis: &Skeleton, surface: &Skeleton) -> Skeleton {
        let tree = PointTree::new(points);
        thin_parts_grafted(axis, points, &tree, 0.1, 15.0, || surface.clone())
    }

    #[test]
    fn a_tail_the_skeleton_misses_is_grafted_and_a_torso_it_explains_is_not() {
        // A tail of radius 0.015 hanging 0.6 down from the torso's middle:
        // the solid's skeleton (the axis) does not have it, the level sets
        // (the axis and the tail) do.
        let (points, axis, surface) = torso_with_part(0.015, -0.75, STEP);
        let out = grafted(&points, &axis, &surface);
        assert_eq!(out.topology().endpoints, 3, "{:?}", out.topology());
        assert_eq!(out.topology().components, 1);
        let lowest = out.nodes.iter().map(|n| n.z).fold(f64::INFINITY, f64::min);
        assert!((lowest + 0.75).abs() < 0.03, "lowest node at z = {lowest}");
        // The level sets' own axis adds nothing: the torso is explained.
        assert_eq!(grafted(&points, &axis, &axis), axis);
    }

    #[test]
    fn a_thick_or_short_part_is_not_grafted() {
        // A stump of radius 0.1, 0.5 long: 5 times as long as it is deep.
        let (points, axis, surface) = torso_with_part(0.1, -0.65, STEP);
        assert_eq!(grafted(&points, &axis, &surface), axis);
        // A thin one shorter than the spur length.
        let (points, axis, surface) = torso_with_part(0.015, -0.22, STEP / 2.0);
        assert_eq!(grafted(&points, &axis, &surface), axis);
    }

    #[test]
    fn a_part_that_joins_a_limb_near_its_tip_carries_the_limb_on() {
        // The skeleton's limb stops 0.05 short of the torso's end; the
        // level sets go on round a bend into a thin foot 0.6 long.
        let (mut points, _) = torso();
        let axis = chain(Point::new(0.0, 0.0, 0.0), Point::new(1.95, 0.0, 0.0), 0.02);
        let (root, end) = (Point::new(2.0, 0.0, 0.0), Point::new(2.0, 0.6, 0.0));
        points.extend(tube(root, end, 0.015, STEP));
        let foot = chain(Point::new(2.0, 0.03, 0.0), end, 0.02);
        let out = grafted(&points, &axis, &joined(&axis, &foot, axis.len() - 1));
        assert_eq!(out.topology().endpoints, 2, "{:?}", out.topology());
        assert_eq!(out.topology().junctions, 0);
        let far = out
            .nodes
            .iter()
            .map(|n| n.y)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((far - end.y).abs() < 0.03, "farthest node at y = {far}");
    }
    #[test]
    fn a_run_takes_the_piece_that_hangs_off_it_and_joins_the_larger_one() {
        // A chain 0–20: the run 12–16 joins the larger piece 0–11 at 12,
        // and 17–20 hangs off it alone.
        let path = chain(Point::new(0.0, 0.0, 0.0), Point::new(2.0, 0.0, 0.0), 0.1);
        let adj = path.adjacency();
        let run: Vec<usize> = (12..=16).collect();
        let (mut part, root) = hanging(&run, &adj).expect("a part");
        part.sort_unstable();
        assert_eq!(part, (12..=20).collect::<Vec<_>>());
        assert_eq!(root, vec![12]);
        // A run between two pieces larger than itself is none.
        assert!(hanging(&[9, 10], &adj).is_none());
    }
    #[test]
    fn a_tail_unexplained_in_two_runs_is_grafted_once() {
        // A tail 1.1 long whose stretch from z = -0.8 to -0.95 lies inside
        // the balls of a short part the skeleton has beside it: its
        // level-set nodes are two unexplained runs, and the tip's hangs
        // off the upper one's.
        let (mut points, axis) = torso();
        let (top, bottom) = (Point::new(1.09, 0.0, -0.8), Point::new(1.09, 0.0, -0.95));
        points.extend(tube(top, bottom, 0.06, STEP));
        let end = Point::new(1.0, 0.0, -1.25);
        points.extend(tube(Point::new(1.0, 0.0, -0.15), end, 0.015, STEP));
        let s = joined(&axis, &chain(top, bottom, 0.02), 70);
        let tail = chain(Point::new(1.0, 0.0, -0.12), end, 0.02);
        let out = grafted(&points, &s, &joined(&s, &tail, 50));
        let mut positions: Vec<[i64; 3]> = out
            .nodes
            .iter()
            .map(|n| [(n.x * 1e6) as i64, (n.y * 1e6) as i64, (n.z * 1e6) as i64])
            .collect();
        let count = positions.len();
        positions.sort_unstable();
        positions.dedup();
        assert_eq!(positions.len(), count, "a node grafted twice");
        assert!(count > s.len(), "nothing grafted");
        assert_eq!(out.topology().loops, 0);
    }
}
