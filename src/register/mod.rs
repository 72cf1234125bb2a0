//! One step of registration-based propagation (the paper's §5.1–5.4): a
//! complete skeleton is warped onto the next frame's initial skeleton —
//! sample and branch correspondence, local TPS per branch pair, global TPS,
//! embedded-deformation fine alignment — merged with it (eq. 9), re-linked
//! by the complete skeleton's connectivity and smoothed. Topology and ids
//! of the complete skeleton are kept.

pub mod correspond;
pub mod deform;
pub mod fuse;
pub mod sparse;
pub mod tps;

use crate::geometry::kdtree::PointTree;
use crate::register::correspond::{controls, correspond, Branched};
use crate::register::deform::{deform, DeformParams, Fit};
use crate::register::fuse::{merge, merge_weighted, MergeParams};
use crate::register::tps::Tps;
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rand::SeedableRng;

/// Parameters of [`propagate`]; lengths are fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegisterParams {
    /// Correspondence search radius (default 0.08).
    pub radius: f64,
    /// Branches correspond with more than this many pairs (default 4).
    pub min_pairs: usize,
    /// Pairs from other branches added to a local TPS (default 4).
    pub others: usize,
    /// TPS regulariser λ (default 0.01).
    pub lambda: f64,
    /// Nodes farther than this from every match are anchored (default
    /// 0.08).
    pub anchor: f64,
    /// Anchors are thinned to this spacing (default 0.05).
    pub anchor_spacing: f64,
    /// Weight of an anchor in the deformation's E_fit (default 0.2).
    pub anchor_weight: f64,
    /// A stage moving a node farther than this is not applied (default
    /// 0.02: about what a limb of the synthetic sequences moves between
    /// two frames once the frame's rigid motion and each branch's own
    /// ([`crate::propagate::articulate`]) are taken out; a larger warp comes from
    /// correspondences with the wrong part of an incomplete initial
    /// skeleton, and the tracking onto the frame's points that follows
    /// does better without it. A fraction of the diagonal, so it is tuned
    /// to motion of that speed; at twice the speed it still did better on
    /// average. Measured against 0.1, 0.025 and 0.04: README.md, "Where
    /// we depart from the paper".)
    pub max_move: f64,
    /// Fine alignment (default: [`DeformParams`] with one Gauss–Newton
    /// iteration per relaxation step; two give the same skeletons once
    /// they are tracked, for 5% more time in the whole pipeline).
    pub deform: DeformParams,
    /// Merging.
    pub merge: MergeParams,
}

impl Default for RegisterParams {
    fn default() -> Self {
        RegisterParams {
            radius: 0.08,
            min_pairs: 4,
            others: 4,
            lambda: 0.01,
            anchor: 0.08,
            anchor_spacing: 0.05,
            anchor_weight: 0.2,
            max_move: 0.02,
            deform: DeformParams {
                iterations: 1,
                ..DeformParams::default()
            },
            merge: MergeParams::default(),
        }
    }
}

/// Warps `complete` (already moved rigidly into the target's frame) onto
/// `target` and merges them; `diag` is the frame's diagonal. Returns
/// `complete` unchanged when nothing corresponds.
///
/// Beyond the paper: parts of the complete skeleton farther than
/// `p.anchor` from every matched node are anchored — they enter each TPS
/// as controls mapped onto themselves and the deformation as weak fits to
/// where they are — so a warp fitted to a few matched branches moves those
/// and leaves the rest in place instead of extrapolating it (an initial
/// skeleton often holds only two or three limbs). A stage that would move
/// some node farther than `p.max_move` is not applied.
pub fn propagate(
    complete: &Skeleton,
    target: &Skeleton,
    diag: f64,
    p: &RegisterParams,
    seed: u64,
) -> Skeleton {
    if complete.is_empty() || target.is_empty() {
        return complete.clone();
    }
    let radius = p.radius * diag;
    let lambda = p.lambda * diag;
    let max_move = p.max_move * diag;
    let tb = Branched::new(target);
    // 1. Correspondence.
    let kb = Branched::new(complete);
    let c = correspond(&kb, &tb, radius, p.min_pairs);
    if c.pairs.is_empty() {
        return complete.clone();
    }
    // 2a. Local TPS: each branch pair with its own pairs and a few from the
    // other branch pairs; it moves that key branch only.
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let anchors = anchors(complete, &c.pairs, p.anchor * diag, p.anchor_spacing * diag);
    let mut local = complete.clone();
    for &(bk, bt) in &c.branches {
        let own: Vec<(usize, usize)> = c
            .pairs
            .iter()
            .copied()
            .filter(|&(i, j)| kb.branch_of[i] == bk && tb.branch_of[j] == bt)
            .collect();
        let rest: Vec<(usize, usize)> = c
            .pairs
            .iter()
            .copied()
            .filter(|&(i, _)| kb.branch_of[i] != bk)
            .collect();
        let mut chosen = own.clone();
        if !rest.is_empty() {
            let k = p.others.min(rest.len());
            let mut pick = rand::seq::index::sample(&mut rng, rest.len(), k).into_vec();
            pick.sort_unstable();
            chosen.extend(pick.into_iter().map(|i| rest[i]));
        }
        let (mut from, mut to) = controls(complete, target, &chosen);
        add_anchors(complete, &anchors, &mut from, &mut to);
        if let Some(tps) = Tps::fit(&from, &to, lambda) {
            let warped: Vec<Point> = kb.branches[bk]
                .iter()
                .map(|&i| tps.apply(&complete.nodes[i]))
                .collect();
            let ok = kb.branches[bk]
                .iter()
                .zip(&warped)
                .all(|(&i, w)| (w - complete.nodes[i]).norm() <= max_move);
            if ok {
                for (&i, w) in kb.branches[bk].iter().zip(warped) {
                    local.nodes[i] = w;
                }
            }
        }
    }
    // 2b. Global TPS on correspondences recomputed after the local step.
    let lb = Branched::new(&local);
    let c2 = correspond(&lb, &tb, radius, p.min_pairs);
    let (mut from, mut to) = controls(&local, target, &c2.pairs);
    add_anchors(&local, &anchors, &mut from, &mut to);
    let global = match Tps::fit(&from, &to, lambda) {
        Some(tps) => guarded(
            &local,
            local.nodes.iter().map(|x| tps.apply(x)).collect(),
            max_move,
        ),
        None => local,
    };
    // 3. Embedded-deformation fine alignment.
    let gb = Branched::new(&global);
    let c3 = correspond(&gb, &tb, radius, p.min_pairs);
    let mut fits: Vec<Fit> = c3
        .pairs
        .iter()
        .map(|&(i, j)| Fit {
            node: i,
            target: target.nodes[j],
            weight: 1.0,
        })
        .collect();
    fits.extend(anchors.iter().map(|&i| Fit {
        node: i,
        target: global.nodes[i],
        weight: p.anchor_weight,
    }));
    let fine = deform(&global, &fits, diag, &p.deform);
    let fine = guarded(&global, fine.nodes.clone(), max_move);
    // 4. Merge with the target, re-linked by the complete skeleton's graph.
    let fb = Branched::new(&fine);
    let c4 = correspond(&fb, &tb, radius, p.min_pairs);
    merge(&fine, target, &c4.pairs, &p.merge)
}

/// Nodes farther than `distance` from every matched node, thinned to
/// `spacing`.
fn anchors(s: &Skeleton, pairs: &[(usize, usize)], distance: f64, spacing: f64) -> Vec<usize> {
    let matched: Vec<Point> = pairs.iter().map(|&(i, _)| s.nodes[i]).collect();
    let tree = PointTree::new(&matched);
    let mut out: Vec<usize> = Vec::new();
    for (i, p) in s.nodes.iter().enumerate() {
        let far = tree.nearest(p).is_none_or(|(_, d)| d > distance);
        if far && out.iter().all(|&j| (s.nodes[j] - p).norm() >= spacing) {
            out.push(i);
        }
    }
    out
}

/// Adds anchor controls (each node onto itself).
fn add_anchors(s: &Skeleton, anchors: &[usize], from: &mut Vec<Point>, to: &mut Vec<Point>) {
    for &i in anchors {
        from.push(s.nodes[i]);
        to.push(s.nodes[i]);
    }
}

/// `s` with `nodes`, unless some node would move farther than `max_move`.
fn guarded(s: &Skeleton, nodes: Vec<Point>, max_move: f64) -> Skeleton {
    if nodes
        .iter()
        .zip(&s.nodes)
        .all(|(a, b)| (a - b).norm() <= max_move)
    {
        Skeleton { nodes, ..s.clone() }
    } else {
        s.clone()
    }
}

/// Moves every node of `s` by the rigid motion `t`.
pub fn moved(s: &Skeleton, t: &crate::geometry::icp::Rigid) -> Skeleton {
    Skeleton {
        nodes: s.nodes.iter().map(|p| t.apply(p)).collect(),
        ..s.clone()
    }
}

/// The new key skeleton `key` drawn in the graph of the propagated skeleton
/// `forward` it replaces, when the two are the same curves joined
/// differently: same components and loops, other endpoint or junction
/// counts, and the curves within `tolerance` (input units) of each other
/// ([`hausdorff`], sampled every `tolerance / 8`). Two forks close
/// together on one and a single fork on the other (a hand touching a hip
/// just above the pelvis) are such a case: the key's graph would flip the
/// topology at the key frame, and back at the next. Returns `forward`
/// (graph and ids) with every node moved to the nearest point of `key`,
/// then one Laplacian step (λ = 0.5); `None` when the curves differ more
/// (a branch one has and the other does not: the key's topology is then
/// the news).
pub fn conformed(forward: &Skeleton, key: &Skeleton, tolerance: f64) -> Option<Skeleton> {
    let (a, b) = (forward.topology(), key.topology());
    let joined_differently = a.components == b.components
        && a.loops == b.loops
        && (a.endpoints != b.endpoints || a.junctions != b.junctions);
    if !joined_differently || tolerance <= 0.0 || forward.is_empty() || key.is_empty() {
        return None;
    }
    let step = tolerance / 8.0;
    if hausdorff(forward, key, step) > tolerance {
        return None;
    }
    let ks = key.sample(step);
    let kt = PointTree::new(&ks);
    let nodes = forward
        .nodes
        .iter()
        .map(|p| kt.nearest(p).map_or(*p, |(j, _)| ks[j]))
        .collect();
    let on_key = Skeleton {
        nodes,
        ..forward.clone()
    };
    Some(crate::geometry::graph_ops::smooth(&on_key, 0.5, 1))
}

/// The Hausdorff distance between the curves of `a` and `b` (input units),
/// both sampled every `step`: the farthest any sample of one lies from the
/// samples of the other. Infinite when one is empty and the other not.
pub fn hausdorff(a: &Skeleton, b: &Skeleton, step: f64) -> f64 {
    let (sa, sb) = (a.sample(step), b.sample(step));
    farthest(&sa, &PointTree::new(&sb)).max(farthest(&sb, &PointTree::new(&sa)))
}

/// The directed Hausdorff distance from the curves of `a` to those of `b`
/// (input units), both sampled every `step`: how far the sample of `a`
/// farthest from `b`'s samples lies. 0 when `a` is empty; infinite when
/// only `b` is.
pub fn farthest_from(a: &Skeleton, b: &Skeleton, step: f64) -> f64 {
    farthest(&a.sample(step), &PointTree::new(&b.sample(step)))
}

/// The largest distance from one of `pts` to the points of `tree`.
fn farthest(pts: &[Point], tree: &PointTree) -> f64 {
    pts.iter()
        .map(|p| tree.nearest(p).map_or(f64::INFINITY, |(_, d)| d))
        .fold(0.0, f64::max)
}

/// Gives `fresh` the ids of `old` where its nodes lie within `radius` of a
/// node of `old` (nearest first, each old id used once); the others get new
/// ids from `next`. How a new key skeleton inherits the identities of the
/// propagated skeleton it replaces.
pub fn inherit_ids(fresh: &mut Skeleton, old: &Skeleton, radius: f64, next: &mut u64) {
    let tree = PointTree::new(&old.nodes);
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for (i, p) in fresh.nodes.iter().enumerate() {
        tree.within(p, radius, |j, d2| cand.push((d2, i, j)));
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut ids = vec![None; fresh.len()];
    let mut used = vec![false; old.len()];
    for (_, i, j) in cand {
        if ids[i].is_none() && !used[j] {
            ids[i] = Some(old.ids[j]);
            used[j] = true;
        }
    }
    fresh.ids = ids
        .into_iter()
        .map(|id| {
            id.unwrap_or_else(|| {
                *next += 1;
                *next - 1
            })
        })
        .collect();
}

/// The final skeleton of a frame from its forward and backward
/// propagations (§5.5), by the merge operator (eq. 9) on `forward`'s graph
/// and ids. The two skeletons share most ids (the closing key skeleton
/// inherits them from the forward pass), and nodes with the same id
/// correspond; their merged position starts at the blend weighted
/// `backward_weight` towards the backward one — the nearer the frame is to
/// the closing key frame, the more the backward pass knows. (When fewer
/// than half the nodes share an id, the correspondence of §5.1 is used.)
///
/// Branches of `backward` with ids `forward` does not have (a part the
/// forward pass could not know, such as a branch that grows in later) are
/// added, attached where they join, as far as the frame's points support
/// them: through nodes within `support` (input units) of some point of
/// `surface` (a k-d tree of the frame's points); with `support` `None`
/// none is added (the blend on `forward`'s graph alone). A piece is kept only
/// where some node of it is farther from forward's nodes than twice its
/// distance to the surface plus 1% of the diagonal (in a part of the body
/// of its own), and only as many pieces, the farthest reaching first, as
/// `backward` has endpoints more than `forward`: a new branch is a new
/// endpoint. Of a kept piece that forks, only as many of its tips (the
/// farthest from forward's nodes first) are added, each with its path
/// to where the piece joins, as that count allows ([`kept_paths`]).
pub fn combine(
    forward: &Skeleton,
    backward: &Skeleton,
    backward_weight: f64,
    surface: &PointTree,
    diag: f64,
    support: Option<f64>,
    p: &RegisterParams,
) -> Skeleton {
    if forward.is_empty() {
        return backward.clone();
    }
    if backward.is_empty() {
        return forward.clone();
    }
    let index_of: std::collections::HashMap<u64, usize> = backward
        .ids
        .iter()
        .enumerate()
        .map(|(j, &id)| (id, j))
        .collect();
    let mut pairs: Vec<(usize, usize)> = forward
        .ids
        .iter()
        .enumerate()
        .filter_map(|(i, id)| index_of.get(id).map(|&j| (i, j)))
        .collect();
    if pairs.len() * 2 < forward.len() {
        let (fb, bb) = (Branched::new(forward), Branched::new(backward));
        pairs = correspond(&fb, &bb, p.radius * diag, p.min_pairs).pairs;
    }
    let mut out = merge_weighted(forward, backward, &pairs, backward_weight, &p.merge);
    let Some(support) = support else {
        return out;
    };
    // Backward-only parts: nodes whose ids forward does not have.
    let known: std::collections::HashSet<u64> = forward.ids.iter().copied().collect();
    let forward_of: std::collections::HashMap<u64, usize> = forward
        .ids
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    let surface_tree = surface;
    let supported = |q: &Point| surface_tree.nearest(q).is_some_and(|(_, d)| d <= support);
    let adj = backward.adjacency();
    let mut placed: std::collections::HashMap<usize, usize> = Default::default();
    let mut queue: std::collections::VecDeque<(usize, usize)> = Default::default();
    for (j, &id) in backward.ids.iter().enumerate() {
        if known.contains(&id) {
            continue;
        }
        for &k in &adj[j] {
            if let Some(&i) = forward_of.get(&backward.ids[k]) {
                queue.push_back((j, i));
            }
        }
    }
    while let Some((j, parent)) = queue.pop_front() {
        if placed.contains_key(&j) || !supported(&backward.nodes[j]) {
            continue;
        }
        let k = out.nodes.len();
        out.nodes.push(backward.nodes[j]);
        out.ids.push(backward.ids[j]);
        out.edges.push([parent, k]);
        placed.insert(j, k);
        for &n in &adj[j] {
            if !known.contains(&backward.ids[n]) && !placed.contains_key(&n) {
                queue.push_back((n, k));
            }
        }
    }
    // An added piece is a part of its own (a branch that grew in) only if
    // some node of it is farther from forward's nodes than twice its
    // distance to the surface; otherwise it lies in a part that forward
    // has already, sampled differently (a spur inside a torso), and is
    // dropped: it would be a topology flip.
    let nf = forward.len();
    if out.len() == nf {
        return out;
    }
    let forward_tree = PointTree::new(&forward.nodes);
    let mut root: Vec<usize> = (0..out.len()).collect();
    for &[a, b] in &out.edges[forward.edges.len()..] {
        // Added edges run parent → child, parents first.
        root[b] = if a < nf { b } else { root[a] };
    }
    // Each added node's distance to forward's nodes (input units).
    let apart: Vec<f64> = out.nodes[nf..]
        .iter()
        .map(|x| forward_tree.nearest(x).map_or(f64::INFINITY, |(_, d)| d))
        .collect();
    // How far each piece reaches into a part of its own (0: not at all).
    let mut own: std::collections::BTreeMap<usize, f64> = Default::default();
    for ((x, &r), &apart) in out.nodes.iter().zip(&root).skip(nf).zip(&apart) {
        let depth = surface_tree.nearest(x).map_or(0.0, |(_, d)| d);
        let reach = own.entry(r).or_insert(0.0);
        if apart > 2.0 * depth + 0.01 * diag {
            *reach = reach.max(apart);
        }
    }
    // A new branch is a new endpoint: keep no more pieces than backward
    // has endpoints beyond forward's (elsewhere forward and backward
    // place a part differently, and a piece would only duplicate it).
    let extra = backward
        .topology()
        .endpoints
        .saturating_sub(forward.topology().endpoints);
    let mut ranked: Vec<(usize, f64)> = own.into_iter().filter(|&(_, r)| r > 0.0).collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let kept: std::collections::HashSet<usize> =
        ranked.into_iter().take(extra).map(|(r, _)| r).collect();
    let keep = kept_paths(&out, nf, forward.edges.len(), &root, &kept, &apart, extra);
    if keep.iter().all(|&k| k) {
        out
    } else {
        crate::geometry::graph_ops::keep_nodes(&out, &keep)
    }
}

/// Which nodes of `out` stay after [`combine`] added pieces to forward:
/// forward's (its first `nf` nodes), and of each piece in `kept` (by its
/// first node, `root[i]` the first node of node `i`'s piece; the pieces'
/// edges are `out.edges[first_added..]`, each parent → child) the paths
/// from where it joins forward to its tips, no more tips in all than
/// `extra`: each kept piece's tip farthest from forward's nodes
/// (`apart[i - nf]`, node `i`'s distance to them) first, then the
/// farthest others of any piece. A new
/// branch is one new endpoint; a fork that would add more endpoints than
/// the backward skeleton has beyond forward's is a spur of the backward
/// pass.
fn kept_paths(
    out: &Skeleton,
    nf: usize,
    first_added: usize,
    root: &[usize],
    kept: &std::collections::HashSet<usize>,
    apart: &[f64],
    extra: usize,
) -> Vec<bool> {
    let mut up = vec![0; out.len()];
    let mut has_child = vec![false; out.len()];
    for &[a, b] in &out.edges[first_added..] {
        up[b] = a;
        has_child[a] = true;
    }
    let mut tips: Vec<(f64, usize)> = (nf..out.len())
        .filter(|&i| !has_child[i] && kept.contains(&root[i]))
        .map(|i| (apart[i - nf], i))
        .collect();
    tips.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut served = std::collections::HashSet::new();
    let mut chosen: Vec<usize> = tips
        .iter()
        .filter(|&&(_, i)| served.insert(root[i]))
        .map(|&(_, i)| i)
        .collect();
    for &(_, i) in &tips {
        if chosen.len() >= extra {
            break;
        }
        if !chosen.contains(&i) {
            chosen.push(i);
        }
    }
    let mut keep = vec![false; out.len()];
    keep[..nf].fill(true);
    for leaf in chosen {
        // Every added node's parent has a smaller index, down to a node
        // of forward's.
        let mut i = leaf;
        while i >= nf && !keep[i] {
            keep[i] = true;
            i = up[i];
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Vector;

    fn bent(n: usize, bend: f64, len: f64) -> Skeleton {
        Skeleton::new(
            (0..n)
                .map(|k| {
                    let u = k as f64 / (n - 1) as f64;
                    Point::new(u * len, bend * u * u, 0.0)
                })
                .collect(),
            (0..n - 1).map(|k| [k, k + 1]).collect(),
        )
    }

    #[test]
    fn a_complete_line_follows_a_partial_bent_target() {
        let complete = bent(41, 0.0, 1.0);
        // Target: only the first 70% of the line, bent by 0.1.
        let mut target = bent(29, 0.1 * 0.49, 0.7);
        target.ids = (100..129).collect();
        let out = propagate(&complete, &target, 1.0, &RegisterParams::default(), 1);
        assert_eq!(out.edges, complete.edges);
        assert_eq!(out.ids, complete.ids);
        // The matched part now lies on the target.
        let tree = PointTree::new(&target.sample(0.005));
        let near = out
            .nodes
            .iter()
            .take(20)
            .filter(|p| tree.nearest(p).unwrap().1 < 0.01)
            .count();
        assert!(near >= 18, "{near} of the first 20 nodes on the target");
        // The unmatched tail stays attached and about as long.
        assert!(
            (out.length() - complete.length()).abs() < 0.1,
            "{}",
            out.length()
        );
    }

    /// A stem along x from 0 to 1 (nodes every 0.05), a branch to +y from
    /// x = `a` and one to −y from x = `b` (each 0.3 long, nodes every
    /// 0.05), plus `extra` (a third branch to +z from x = 0.8) if asked.
    fn forks(a: f64, b: f64, extra: bool) -> Skeleton {
        let mut nodes: Vec<Point> = (0..=20)
            .map(|k| Point::new(k as f64 * 0.05, 0.0, 0.0))
            .collect();
        let mut edges: Vec<[usize; 2]> = (0..20).map(|k| [k, k + 1]).collect();
        let mut branch = |from: usize, dir: Vector, nodes: &mut Vec<Point>| {
            let mut prev = from;
            for k in 1..=6 {
                nodes.push(nodes[from] + dir * (k as f64 * 0.05));
                edges.push([prev, nodes.len() - 1]);
                prev = nodes.len() - 1;
            }
        };
        let at = |x: f64| (x / 0.05).round() as usize;
        branch(at(a), Vector::y(), &mut nodes);
        branch(at(b), -Vector::y(), &mut nodes);
        if extra {
            branch(at(0.8), Vector::z(), &mut nodes);
        }
        let mut s = Skeleton::new(nodes, Vec::new());
        s.edges = edges;
        s
    }

    #[test]
    fn a_key_with_the_same_curves_takes_the_propagated_graph() {
        // Forward: two forks 0.1 apart; key: one fork between them.
        let mut forward = forks(0.45, 0.55, false);
        forward.ids = (500..500 + forward.len() as u64).collect();
        let key = forks(0.5, 0.5, false);
        assert_eq!(forward.topology().junctions, 2);
        assert_eq!(key.topology().junctions, 1);
        assert!(hausdorff(&forward, &key, 0.005) < 0.06);
        let out = conformed(&forward, &key, 0.06).expect("same curves");
        assert_eq!(out.edges, forward.edges);
        assert_eq!(out.ids, forward.ids);
        // Its nodes lie on the key's curves (the Laplacian step rounds
        // the corners by a little).
        let tree = PointTree::new(&key.sample(0.005));
        for p in &out.nodes {
            assert!(tree.nearest(p).unwrap().1 < 0.03, "{p} off the key");
        }
        // Same topology: nothing to conform. A branch the forward skeleton
        // lacks: the key is news.
        assert!(conformed(&key, &key, 0.06).is_none());
        assert!(conformed(&forward, &forks(0.5, 0.5, true), 0.06).is_none());
    }

    #[test]
    fn ids_are_inherited_by_position() {
        let old = bent(11, 0.0, 1.0);
        let mut fresh = bent(11, 0.01, 1.0);
        fresh.nodes.push(Point::new(5.0, 5.0, 5.0));
        fresh.ids.push(0);
        let mut next = 1000;
        inherit_ids(&mut fresh, &old, 0.05, &mut next);
        assert_eq!(&fresh.ids[..11], &old.ids[..]);
        assert_eq!(fresh.ids[11], 1000);
        assert_eq!(next, 1001);
    }
}

#[cfg(test)]
mod line_tests {
    use super::*;

    use crate::lab::test_shapes::line as l;

    #[test]
    fn a_line_onto_its_own_part_stays_put() {
        // Collinear controls (one limb) must neither stretch nor shrink it.
        let out = propagate(
            &l(15, 0.001),
            &l(12, 0.0),
            1.0,
            &RegisterParams::default(),
            1,
        );
        for (k, p) in out.nodes.iter().enumerate() {
            assert!((p.x - 0.05 * k as f64).abs() < 0.002, "node {k} at {p}");
        }
    }

    /// A vertical line 1 long (ids 0..21) and, on a copy of it, a branch
    /// from its middle 0.3 long along x with a spur 0.06 long along z from
    /// the branch's third node: one backward-only piece that forks.
    fn line_and_forked_branch() -> (Skeleton, Skeleton) {
        let line = Skeleton::new(
            (0..21)
                .map(|k| Point::new(0.0, 0.05 * k as f64, 0.0))
                .collect(),
            (0..20).map(|k| [k, k + 1]).collect(),
        );
        let mut forked = line.clone();
        let mut add = |p: Point, parent: usize| {
            forked.nodes.push(p);
            forked.ids.push(1000 + forked.ids.len() as u64);
            forked.edges.push([parent, forked.nodes.len() - 1]);
            forked.nodes.len() - 1
        };
        let (mut at, mut fork) = (10, 0);
        for k in 1..=10 {
            at = add(Point::new(0.03 * k as f64, 0.5, 0.0), at);
            if k == 3 {
                fork = at;
            }
        }
        let mut at = fork;
        for k in 1..=3 {
            at = add(Point::new(0.09, 0.5, 0.02 * k as f64), at);
        }
        (line, forked)
    }

    fn combined(forward: &Skeleton, backward: &Skeleton) -> Skeleton {
        let surface = PointTree::new(&backward.sample(0.005));
        combine(
            forward,
            backward,
            0.5,
            &surface,
            1.0,
            Some(0.02),
            &RegisterParams::default(),
        )
    }

    fn has_node(s: &Skeleton, p: Point) -> bool {
        s.nodes.iter().any(|q| (q - p).norm() < 1e-9)
    }

    #[test]
    fn a_forked_backward_only_piece_adds_no_more_ends_than_backward_has() {
        let (line, backward) = line_and_forked_branch();
        assert_eq!(backward.topology().endpoints, 4);
        // Forward has an arm of its own that backward lacks: backward has
        // one endpoint more than forward, so one branch is added, the one
        // to the far tip, and the spur is not.
        let mut forward = line.clone();
        for k in 1..=4 {
            forward.nodes.push(Point::new(-0.05 * k as f64, 0.25, 0.0));
            forward.ids.push(500 + k);
            let n = forward.nodes.len();
            forward.edges.push([if k == 1 { 5 } else { n - 2 }, n - 1]);
        }
        let out = combined(&forward, &backward);
        let t = out.topology();
        assert_eq!((t.endpoints, t.junctions), (4, 2), "one branch added");
        assert_eq!(out.len(), forward.len() + 10, "the branch's path whole");
        assert!(has_node(&out, Point::new(0.3, 0.5, 0.0)), "far tip kept");
        assert!(out.nodes.iter().all(|p| p.z < 0.01), "spur dropped");
        // Backward has two endpoints more than a plain line: the piece
        // keeps both its tips.
        let out = combined(&line, &backward);
        let t = out.topology();
        assert_eq!((t.endpoints, t.junctions), (4, 2), "both tips added");
        assert!(has_node(&out, Point::new(0.09, 0.5, 0.06)), "spur tip kept");
    }
}
