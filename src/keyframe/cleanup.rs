//! The clean-up passes of the level-set graph (the steps of
//! [`crate::keyframe::LEVEL_SET_STEPS`]): junctions moved into the body,
//! bumps and uncentred spurs pruned, limbs carried into their junctions,
//! tips drawn into their end caps.

use crate::geometry::kdtree::PointTree;
use crate::keyframe::reeb_graph::Surface;
use crate::keyframe::KeyframeParams;
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rayon::prelude::*;

/// How near the surface the tip of an endpoint branch lies where it ends a
/// limb, as a fraction of the diagonal ([`KeyframeParams::min_centred`]; the
/// distance to the nearest points, so a tip off the surface or in a hole
/// counts as deep too). On a walker scan frame its limbs' tips lay
/// 0.1–0.6% deep, the branches inside its half shells ended 1–1.1% deep;
/// a deeper bound left more stray ends on the synthetic scans for hardly
/// any recall (docs/results.md, "Moved from doc comments").
pub const SPUR_TIP_DEPTH: f64 = 0.004;

/// The longest endpoint branch [`KeyframeParams::min_centred`] prunes, as a
/// fraction of the diagonal: the branches inside the synthetic scans'
/// half shells are 0.11–0.15 long; a limb seen in pieces, whose sections
/// fail where the pieces are bridged, is longer (an octopus's arm: 0.2
/// and more). Of the lengths tried, 0.15 removed most of the stray ends
/// for the least recall (docs/results.md, "Moved from doc comments").
pub const SPUR_MAX_LENGTH: f64 = 0.15;

/// `s` without the endpoint branches that no cross-section closes round:
/// at most [`SPUR_MAX_LENGTH`] × `diag` long, fewer than `min_centred` of
/// their chain nodes centred (`centred`: one flag per node of `s`), and
/// their tip deeper than [`SPUR_TIP_DEPTH`] × `diag` (`depth`: distance to
/// the surface, input units). A branch without chain nodes stays; only
/// nodes that were chain nodes in `s` count (a junction that a pruning
/// turns into one was never cut). Pruned at most one branch per junction
/// a round (the shortest), until none is left: once a fork's stray branch
/// has gone, the rest may be one limb again. Returns the pruned skeleton
/// (the kept nodes in order, with their ids) and `centred` for its nodes.
pub(crate) fn uncentred_spurs_pruned(
    s: &Skeleton,
    centred: &[bool],
    depth: &dyn Fn(&Point) -> f64,
    diag: f64,
    min_centred: f64,
) -> (Skeleton, Vec<bool>) {
    debug_assert_eq!(centred.len(), s.len());
    let chain_node: Vec<bool> = s.degrees().iter().map(|&d| d == 2).collect();
    let mut s = s.clone();
    // While branches go, a node's id is its index in the input: what
    // `centred` and `chain_node` are looked up by.
    let index = (0..s.len() as u64).collect();
    let ids = std::mem::replace(&mut s.ids, index);
    loop {
        let deg = s.degrees();
        let original = |k: usize| s.ids[k] as usize;
        let next = crate::geometry::graph_ops::prune_spurs_if(&s, |b, len| {
            if len > SPUR_MAX_LENGTH * diag {
                return false;
            }
            let chain: Vec<usize> = b
                .iter()
                .copied()
                .filter(|&i| deg[i] == 2 && chain_node[original(i)])
                .collect();
            let hits = chain.iter().filter(|&&i| centred[original(i)]).count();
            let tip = if deg[b[0]] == 1 { b[0] } else { b[b.len() - 1] };
            (hits as f64) < min_centred * chain.len() as f64
                && depth(&s.nodes[tip]) > SPUR_TIP_DEPTH * diag
        });
        if next.len() == s.len() {
            break;
        }
        s = next;
    }
    let kept: Vec<bool> = s.ids.iter().map(|&k| centred[k as usize]).collect();
    s.ids = s.ids.iter().map(|&k| ids[k as usize]).collect();
    (s, kept)
}

/// [`crate::geometry::graph_ops::prune_bumps`] until nothing more goes.
pub(crate) fn pruned(s: &Skeleton, surface: &Surface, p: &KeyframeParams) -> Skeleton {
    let mut s = s.clone();
    for _ in 0..1000 {
        let depth = |k: usize| surface.depth(&s.nodes[k]);
        let next = crate::geometry::graph_ops::prune_bumps(&s, p.spur * surface.diag, depth);
        if next.len() == s.len() {
            break;
        }
        s = next;
    }
    s
}

/// Nodes in from a limb's tip at which `tips_drawn_in` first takes the
/// limb's axis: past the tip's cap, whose nodes no section centres.
pub const TIP_AXIS_NODES: usize = 3;

/// Nodes in from a limb's tip at which `tips_drawn_in` gives up looking
/// for a node of the axis with the surface a radius beyond it (a limb
/// that long outside the points is no limb to mend here).
pub const TIP_AXIS_MAX_NODES: usize = 12;

/// Every limb's tip drawn back onto its axis to the centre of its end cap,
/// where the tracking ends limbs too ([`crate::geometry::limb_end`]): the
/// first node from [`TIP_AXIS_NODES`] in (up to [`TIP_AXIS_MAX_NODES`])
/// beyond which the surface round the line through it and the
/// [`crate::geometry::limb_end::AXIS_DIRECTION_NODES`] before it runs on for more than one radius
/// (that node's depth) is the axis's last; the tail from the tip to it is
/// laid on that line, spread as it was, out to one radius short of the
/// surface's end. Only ever drawn in: a tip short of its cap stays. A
/// solid's farthest voxels lie in the shell it is thickened by, outside
/// the points; a key frame drawn to them would give every limb a stretch
/// the propagation takes back at the next frame and the next key frame
/// adds again, with new ids.
pub(crate) fn tips_drawn_in(s: &Skeleton, points: &[Point], tree: &PointTree) -> Skeleton {
    use crate::geometry::limb_end::{cap_centre, surface_end, tail_on_ray, AXIS_DIRECTION_NODES};
    let mut out = s.clone();
    for chain in s.limbs() {
        // Path length from the tip in, node by node.
        let mut from_tip = vec![0.0; chain.len()];
        for i in 1..chain.len() {
            from_tip[i] = from_tip[i - 1] + (s.nodes[chain[i]] - s.nodes[chain[i - 1]]).norm();
        }
        let last = TIP_AXIS_MAX_NODES.min(chain.len().saturating_sub(2));
        for k in TIP_AXIS_NODES..=last {
            let m = (k + AXIS_DIRECTION_NODES).min(chain.len() - 1);
            let origin = s.nodes[chain[k]];
            let Some(u) = (origin - s.nodes[chain[m]]).try_normalize(1e-12) else {
                break;
            };
            let radius = tree.depth(&origin);
            let limit = 2.0 * from_tip[k] + 2.0 * radius;
            let Some(end) = surface_end(points, tree, &origin, &u, radius, limit) else {
                break;
            };
            let reach = cap_centre(end, radius);
            if reach >= from_tip[k] {
                break;
            }
            if reach > 0.0 {
                let arc: Vec<f64> = (0..k).map(|i| from_tip[k] - from_tip[i]).collect();
                for (&i, q) in chain.iter().zip(tail_on_ray(&origin, &u, reach, &arc)) {
                    out.nodes[i] = q;
                }
                break;
            }
        }
    }
    out
}

/// Every tip drawn back along its branch to the centre of its end cap: a
/// branch ends on the surface (its last level-set piece is the cap's
/// apex), the part's axis ends a cap radius inside. Walking in from the
/// tip, a node at path length `a` inside a round cap is `a` deep; the walk
/// stops where the depth falls behind (`depth < 0.8 a`), or at `limit`.
pub(crate) fn tips_trimmed(s: &Skeleton, surface: &Surface, limit: f64) -> Skeleton {
    let deg = s.degrees();
    let mut keep = vec![true; s.len()];
    for b in s.branches() {
        let (a, z) = (b[0], b[b.len() - 1]);
        let chain: Vec<usize> = if deg[a] == 1 && deg[z] != 1 {
            b.clone()
        } else if deg[z] == 1 && deg[a] != 1 {
            b.iter().rev().copied().collect()
        } else {
            continue;
        };
        let mut along = 0.0;
        let mut cut = 0;
        for k in 1..chain.len() - 1 {
            along += (s.nodes[chain[k]] - s.nodes[chain[k - 1]]).norm();
            if along > limit || surface.depth(&s.nodes[chain[k]]) < 0.8 * along {
                break;
            }
            cut = k;
        }
        for &n in &chain[..cut] {
            keep[n] = false;
        }
    }
    crate::geometry::graph_ops::keep_nodes(s, &keep)
}

/// The way from `x` to the deepest point near it: steps away from the
/// nearest surface points while that makes the distance to the surface
/// grow, no farther from `x` than twice its starting depth plus `slack`.
/// It ends in the centre of the thick part a junction sits in, where the
/// parts meeting there have their common joint; on the way it follows the
/// ridge of the distance (the medial axis). Starts with `x`.
pub(crate) fn ascent(surface: &Surface, x: &Point, slack: f64) -> Vec<Point> {
    let (points, tree) = (surface.points, surface.tree);
    let mut path = vec![*x];
    let d0 = surface.depth(x);
    let limit = 2.0 * d0 + slack;
    let (mut cur, mut d) = (*x, d0);
    let mut step = 0.5 * d0;
    for _ in 0..60 {
        if step < 0.02 * d.max(1e-300) {
            break;
        }
        let near = tree.nearest_n(&cur, 8);
        let mean = near
            .iter()
            .fold(crate::types::Vector::zeros(), |a, &(j, _)| {
                a + points[j].coords
            })
            / near.len().max(1) as f64;
        let Some(dir) = (cur.coords - mean).try_normalize(1e-12) else {
            break;
        };
        let cand = cur + dir * step;
        let dc = surface.depth(&cand);
        if dc > d && (cand - x).norm() <= limit {
            cur = cand;
            d = dc;
            path.push(cur);
            step *= 1.2;
        } else {
            step *= 0.5;
        }
    }
    path
}

/// The depth of the thinnest part meeting at junction `k`: over the
/// `branches` of the skeleton that end at `k`, the smallest median depth
/// (the upper of two middle values) of a branch's first ten nodes after
/// `k`, the node at its other end included when that is among them.
pub(crate) fn thinnest_part(
    branches: &[Vec<usize>],
    k: usize,
    s: &Skeleton,
    surface: &Surface,
) -> f64 {
    let from_k = branches.iter().flat_map(|b| {
        let ends = [b[0] == k, b[b.len() - 1] == k];
        let forward = ends[0].then(|| b[1..].iter().take(10).copied().collect::<Vec<_>>());
        let backward = ends[1].then(|| b.iter().rev().skip(1).take(10).copied().collect());
        forward.into_iter().chain(backward)
    });
    from_k
        .filter(|c: &Vec<usize>| !c.is_empty())
        .map(|c| {
            let mut d: Vec<f64> = c.iter().map(|&i| surface.depth(&s.nodes[i])).collect();
            d.sort_by(f64::total_cmp);
            d[d.len() / 2]
        })
        .fold(f64::INFINITY, f64::min)
}

/// The deepest node of `s` connected to node `k` through nodes within
/// `reach` of it, if deeper than `k`.
pub(crate) fn deepest_near(
    s: &Skeleton,
    adj: &[Vec<usize>],
    k: usize,
    reach: f64,
    surface: &Surface,
) -> Option<usize> {
    let x = s.nodes[k];
    let mut best = (surface.depth(&x), k);
    let mut seen = std::collections::HashSet::from([k]);
    let mut stack = vec![k];
    while let Some(u) = stack.pop() {
        for &v in &adj[u] {
            if (s.nodes[v] - x).norm() <= reach && seen.insert(v) {
                let d = surface.depth(&s.nodes[v]);
                if d > best.0 {
                    best = (d, v);
                }
                stack.push(v);
            }
        }
    }
    (best.1 != k).then_some(best.1)
}

/// Every junction of `s` moved along its [`ascent`] into the thick part it
/// sits in (a fork of the level sets lies where the parts separate, at the
/// surface, not where their axes meet). The branches that met there are
/// attached to the deepest point of the way whose link to them stays
/// inside the shape: straight to the new junction from inside a body (a
/// leg up through the hip into the trunk), along the way where the straight
/// link would leave it (an arm round the shoulder into the chest). A
/// junction less than half as deep as the thinnest part meeting there
/// ([`thinnest_part`]) sits at the surface, where the ascent could end in
/// a limb: its way runs straight to the deepest node of the graph near it
/// ([`deepest_near`], within the ascent's own reach) and ascends from
/// there; the trunk's nodes between the fork and that node become a spur
/// that the pruning removes.
pub(crate) fn junctions_deepened(s: &Skeleton, surface: &Surface, slack: f64) -> Skeleton {
    let deg = s.degrees();
    let adj = s.adjacency();
    let branches = s.branches();
    let paths: Vec<Vec<Point>> = (0..s.len())
        .into_par_iter()
        .map(|k| {
            if deg[k] < 3 {
                return vec![s.nodes[k]];
            }
            let x = s.nodes[k];
            // A junction less than half as deep as the thinnest part that
            // meets there lies at the surface (a crotch: the fork of the
            // level sets between two legs): its ascent could end in a
            // thigh. It starts from the deepest node near it instead, in
            // the trunk above.
            let d0 = surface.depth(&x);
            if d0 >= 0.5 * thinnest_part(&branches, k, s, surface) {
                return ascent(surface, &x, slack);
            }
            match deepest_near(s, &adj, k, 2.0 * d0 + slack, surface) {
                Some(start) => {
                    let mut path = vec![x];
                    path.extend(ascent(surface, &s.nodes[start], slack));
                    path
                }
                None => ascent(surface, &x, slack),
            }
        })
        .collect();
    let mut out = s.clone();
    let mut edges: std::collections::BTreeSet<[usize; 2]> =
        s.edges.iter().map(|&[a, b]| [a.min(b), a.max(b)]).collect();
    let mut next_id = s.ids.iter().copied().max().map_or(0, |m| m + 1);
    for (k, path) in paths.iter().enumerate() {
        if path.len() < 2 {
            continue;
        }
        // Node k moves to the end of the way; the rest of the way becomes a
        // chain of new nodes, deepest last.
        let m = path.len() - 1;
        out.nodes[k] = path[m];
        let mut way = Vec::with_capacity(m + 1);
        for p in &path[..m] {
            way.push(out.nodes.len());
            out.nodes.push(*p);
            out.ids.push(next_id);
            next_id += 1;
        }
        way.push(k);
        let mut used = vec![false; way.len()];
        used[m] = true;
        // The current neighbours: an earlier junction may have taken over
        // one of the links.
        let nbrs: Vec<usize> = edges
            .iter()
            .filter_map(|&[a, b]| (a == k).then_some(b).or((b == k).then_some(a)))
            .collect();
        for n in nbrs {
            edges.remove(&[k.min(n), k.max(n)]);
            let at = (0..=m)
                .rev()
                .find(|&w| !surface.leaves(&out.nodes[way[w]], &out.nodes[n]))
                .unwrap_or(0);
            used[at] = true;
            let w = way[at];
            edges.insert([w.min(n), w.max(n)]);
        }
        let from = used.iter().position(|&u| u).unwrap_or(m);
        for w in way[from..].windows(2) {
            edges.insert([w[0].min(w[1]), w[0].max(w[1])]);
        }
    }
    out.edges = edges.into_iter().collect();
    // Way nodes never attached are left isolated: drop them.
    let deg = out.degrees();
    let keep: Vec<bool> = (0..out.len()).map(|i| i < s.len() || deg[i] > 0).collect();
    crate::geometry::graph_ops::keep_nodes(&out, &keep)
}

/// Every limb's axis carried on into the junction it meets: the stretch of
/// a branch between its junction `J` and its first four centred nodes (a
/// clean section each, `centred`) was a straight link; it now runs on
/// along the line of those nodes to the point `F` of that line nearest to
/// `J`, then to `J`. A thigh's axis so goes up through the hip joint to
/// the height of the pelvis, an arm's up to the shoulder, before turning
/// in; where `F` is behind the limb, farther than the junction, or a link
/// would leave the shape, the straight link stays.
pub(crate) fn limbs_extended(s: &Skeleton, centred: &[bool], surface: &Surface) -> Skeleton {
    let deg = s.degrees();
    let mut out = s.clone();
    for b in s.branches() {
        let closed = b[0] == b[b.len() - 1];
        for chain in [b.clone(), b.iter().rev().copied().collect::<Vec<_>>()] {
            let j = chain[0];
            if deg[j] < 3 || closed {
                continue;
            }
            let Some(k0) =
                (1..chain.len().saturating_sub(4)).find(|&k| (k..k + 4).all(|i| centred[chain[i]]))
            else {
                continue;
            };
            if k0 < 2 {
                continue;
            }
            let p0 = s.nodes[chain[k0]];
            let Some(u) = (p0 - s.nodes[chain[k0 + 3]]).try_normalize(1e-12) else {
                continue;
            };
            let jp = s.nodes[j];
            let reach = (jp - p0).norm();
            let along = (jp - p0).dot(&u);
            if along <= 0.0 || along > reach {
                continue;
            }
            let f = p0 + u * along;
            if (f - jp).norm() < 0.25 * surface.depth(&jp)
                || surface.leaves(&p0, &f)
                || surface.leaves(&f, &jp)
            {
                continue;
            }
            // Lay chain[1..k0] along J → F → p0 by arc length.
            let (l1, l2) = ((f - jp).norm(), (p0 - f).norm());
            let total = l1 + l2;
            for (i, &n) in chain.iter().enumerate().take(k0).skip(1) {
                let w = total * i as f64 / k0 as f64;
                out.nodes[n] = if w <= l1 {
                    jp + (f - jp) * (w / l1.max(1e-300))
                } else {
                    f + (p0 - f) * ((w - l1) / l2.max(1e-300))
                };
            }
        }
    }
    out
}

/// Every limb attached at its root: walking in from a limb's tip, its root
/// `P` is the first node past the tip's half of the limb whose depth
/// differs from the limb's (median depth of that half) by more than 40%:
/// where its tube enters a thicker part, or runs along the surface into
/// one. The limb's axis is the line through the nodes 3 and 9 past `P`
/// towards the tip. When the limb's junction `J` lies
/// behind `P` (farther back along that axis than half `P`'s depth:
/// an arm hanging beside a torso whose level sets joined it at the armpit,
/// its branch running down inside the torso to a fork below the
/// shoulder), the limb is attached at the node of the rest of the skeleton
/// nearest `P` that a straight link inside the shape reaches, and its
/// nodes from `J` to `P` are laid along that link. The fork at `J` loses
/// the branch.
pub(crate) fn limbs_rerooted(s: &Skeleton, surface: &Surface) -> Skeleton {
    let deg = s.degrees();
    let mut out = s.clone();
    for b in s.branches() {
        let (first, last) = (b[0], b[b.len() - 1]);
        let chain: Vec<usize> = match (deg[first], deg[last]) {
            (d, 1) if d >= 3 => b.clone(),
            (1, d) if d >= 3 => b.iter().rev().copied().collect(),
            _ => continue,
        };
        let n = chain.len();
        if n < 12 {
            continue;
        }
        let depth: Vec<f64> = chain
            .iter()
            .map(|&i| surface.depth(&out.nodes[i]))
            .collect();
        // The tip's half, from the tip in.
        let half: Vec<f64> = {
            let mut h: Vec<f64> = depth[n / 2..].to_vec();
            h.sort_by(f64::total_cmp);
            h
        };
        let limb = half[half.len() / 2];
        let Some(r) = (1..n / 2)
            .rev()
            .find(|&i| (depth[i] - limb).abs() > 0.4 * limb)
        else {
            continue;
        };
        let p = out.nodes[chain[r]];
        // The limb's axis near its root, pointing in.
        let (inner, outer) = (
            out.nodes[chain[(r + 3).min(n - 1)]],
            out.nodes[chain[(r + 9).min(n - 1)]],
        );
        let Some(u) = (inner - outer).try_normalize(1e-12) else {
            continue;
        };
        let j = out.nodes[chain[0]];
        if (j - p).dot(&u) > -0.5 * depth[r] {
            continue;
        }
        let on_chain: std::collections::HashSet<usize> = chain.iter().copied().collect();
        let odeg = out.degrees();
        // Nearest first: the straight-link test is the costly part.
        let mut near: Vec<(usize, f64)> = (0..out.len())
            .filter(|&i| odeg[i] > 0 && !on_chain.contains(&i))
            .map(|i| (i, (out.nodes[i] - p).norm()))
            .collect();
        near.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        let Some(g) = near
            .iter()
            .map(|&(i, _)| i)
            .find(|&i| !surface.leaves(&out.nodes[i], &p))
        else {
            continue;
        };
        let Some(e) = out
            .edges
            .iter()
            .position(|&[x, y]| (x, y) == (chain[0], chain[1]) || (x, y) == (chain[1], chain[0]))
        else {
            continue;
        };
        out.edges[e] = [g, chain[1]];
        let gp = out.nodes[g];
        for (k, &i) in chain.iter().enumerate().take(r).skip(1) {
            out.nodes[i] = gp + (p - gp) * (k as f64 / r as f64);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain along the x axis from `tip_x` in to x = −0.5 (nodes 0.05
    /// apart, the tip node 0), forked there by two one-edge stubs.
    fn limb_to(tip_x: f64) -> Skeleton {
        let n = ((tip_x + 0.5) / 0.05).round() as usize + 1;
        let mut nodes: Vec<Point> = (0..n)
            .map(|k| Point::new(tip_x - k as f64 * 0.05, 0.0, 0.0))
            .collect();
        nodes.push(Point::new(-0.55, 0.03, 0.0));
        nodes.push(Point::new(-0.55, -0.03, 0.0));
        let mut edges: Vec<[usize; 2]> = (0..n - 1).map(|k| [k, k + 1]).collect();
        edges.push([n - 1, n]);
        edges.push([n - 1, n + 1]);
        Skeleton::new(nodes, edges)
    }

    #[test]
    fn a_tip_outside_the_surface_is_drawn_in_to_its_cap_centre_and_one_inside_stays() {
        // A closed tube of radius 0.1 capped at x = ±1: its cap centre on
        // the axis is about x = 0.9.
        let pts = crate::lab::test_shapes::capped_tube(8000);
        let tree = PointTree::new(&pts);
        let out = tips_drawn_in(&limb_to(1.1), &pts, &tree);
        let tip = out.nodes[0];
        assert!((tip.x - 0.9).abs() < 0.03 && tip.y.abs() < 1e-9, "{tip}");
        // The tail stays in order along the axis, and the rest in place.
        assert!(out.nodes[1].x < tip.x && out.nodes[2].x < out.nodes[1].x);
        assert_eq!(
            out.nodes[TIP_AXIS_MAX_NODES + 6],
            limb_to(1.1).nodes[TIP_AXIS_MAX_NODES + 6]
        );
        // A tip short of its cap is left where it is.
        let short = limb_to(0.7);
        assert_eq!(tips_drawn_in(&short, &pts, &tree).nodes, short.nodes);
    }

    /// A trunk along z (21 nodes 0.05 apart, ids 100–120, centred) with
    /// branches 0.01 a node from its middle node 10 (diagonal 1), each
    /// added as `(direction, nodes, centred nodes, tip depth)`; returns the
    /// skeleton, its centred flags and each node's depth.
    fn trunk_with(branches: &[([f64; 3], usize, usize, f64)]) -> (Skeleton, Vec<bool>, Vec<f64>) {
        let mut nodes: Vec<Point> = (0..21)
            .map(|k| Point::new(0.0, 0.0, k as f64 * 0.05))
            .collect();
        let mut edges: Vec<[usize; 2]> = (0..20).map(|k| [k, k + 1]).collect();
        let mut centred = vec![true; 21];
        let mut depth = vec![0.0; 21];
        for &(d, n, hits, tip_depth) in branches {
            let mut prev = 10;
            for k in 1..=n {
                let step = 0.01 * k as f64;
                nodes.push(Point::new(d[0] * step, d[1] * step, 0.5 + d[2] * step));
                edges.push([prev, nodes.len() - 1]);
                prev = nodes.len() - 1;
                centred.push(k <= hits);
                depth.push(if k == n { tip_depth } else { 0.0 });
            }
        }
        let mut s = Skeleton::new(nodes, edges);
        s.ids = (100..100 + s.len() as u64).collect();
        (s, centred, depth)
    }

    /// Of five branches from one junction, 10 nodes (0.1) long unless said:
    /// uncentred with a deep tip (inside a body) goes; uncentred with its
    /// tip on the surface (a limb's end) stays; 2 of 9 chain nodes centred
    /// stays, 1 of 9 goes (the 0.2 fraction); uncentred and deep but 0.2
    /// long stays ([`SPUR_MAX_LENGTH`]). The kept nodes keep their ids and
    /// flags; several rounds run at the one junction.
    #[test]
    fn uncentred_branches_ending_inside_the_body_are_pruned() {
        let (s, centred, depth) = trunk_with(&[
            ([1.0, 0.0, 0.0], 10, 0, 0.05),  // ids 121-130: goes
            ([-1.0, 0.0, 0.0], 10, 0, 0.0),  // 131-140: stays
            ([0.0, 1.0, 0.0], 10, 2, 0.05),  // 141-150: stays
            ([0.0, -1.0, 0.0], 10, 1, 0.05), // 151-160: goes
            ([0.7, 0.7, 0.0], 20, 0, 0.05),  // 161-180: stays (too long)
        ]);
        let at = |x: &Point| {
            s.nodes
                .iter()
                .position(|p| (p - x).norm() < 1e-12)
                .map_or(0.0, |i| depth[i])
        };
        let (out, flags) = uncentred_spurs_pruned(&s, &centred, &at, 1.0, 0.2);
        let kept: Vec<u64> = (100..121).chain(131..151).chain(161..181).collect();
        assert_eq!(out.ids, kept);
        for (k, &id) in out.ids.iter().enumerate() {
            assert_eq!(flags[k], centred[(id - 100) as usize], "flag of id {id}");
            assert_eq!(out.nodes[k], s.nodes[(id - 100) as usize]);
        }
        assert_eq!(out.topology().endpoints, 5);
        // With every node centred, or with the rule off, nothing goes.
        let all = vec![true; s.len()];
        assert_eq!(
            uncentred_spurs_pruned(&s, &all, &at, 1.0, 0.2).0.len(),
            s.len()
        );
        assert_eq!(
            uncentred_spurs_pruned(&s, &centred, &at, 1.0, 0.0).0.len(),
            s.len()
        );
    }
}
