//! One step of registration-based propagation (the paper's §5.1–5.4): a
//! complete skeleton is warped onto the next frame's initial skeleton —
//! sample and branch correspondence, local TPS per branch pair, global TPS,
//! embedded-deformation fine alignment — merged with it (eq. 9), re-linked
//! by the complete skeleton's connectivity and smoothed. Topology and ids
//! of the complete skeleton are kept.

use crate::correspond::{controls, correspond, Branched};
use crate::deform::{deform, DeformParams, Fit};
use crate::merge::{merge, MergeParams};
use crate::neighbors::PointTree;
use crate::skeleton::Skeleton;
use crate::tps::Tps;
use crate::Point;
use rand::SeedableRng;

/// Parameters of [`propagate`]; lengths are fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// 0.1).
    pub max_move: f64,
    /// Fine alignment.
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
            max_move: 0.1,
            deform: DeformParams::default(),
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
pub fn moved(s: &Skeleton, t: &crate::icp::Rigid) -> Skeleton {
    Skeleton {
        nodes: s.nodes.iter().map(|p| t.apply(p)).collect(),
        ..s.clone()
    }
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
/// propagations (§5.5), by the merge operator: `backward` is warped onto
/// `forward` and the two are merged on `forward`'s graph and ids. Branches
/// of `backward` with no counterpart in `forward` (a part the forward pass
/// could not know, such as a branch that grows in later) are added, as far
/// as the frame's points support them: their nodes up to the first one
/// farther than `support` (input units) from every point in `surface`.
pub fn combine(
    forward: &Skeleton,
    backward: &Skeleton,
    surface: &[Point],
    diag: f64,
    support: f64,
    p: &RegisterParams,
    seed: u64,
) -> Skeleton {
    if forward.is_empty() {
        return backward.clone();
    }
    if backward.is_empty() {
        return forward.clone();
    }
    let warped = propagate(backward, forward, diag, p, seed);
    let fb = Branched::new(forward);
    let wb = Branched::new(&warped);
    let c = correspond(&fb, &wb, p.radius * diag, p.min_pairs);
    let mut out = merge(forward, &warped, &c.pairs, &p.merge);
    // Branches of the backward skeleton that nothing in forward matches.
    let matched: std::collections::HashSet<usize> = c.branches.iter().map(|&(_, b)| b).collect();
    let reverse = correspond(&wb, &fb, p.radius * diag, p.min_pairs);
    let matched_rev: std::collections::HashSet<usize> =
        reverse.branches.iter().map(|&(b, _)| b).collect();
    let surface_tree = PointTree::new(surface);
    let out_tree = PointTree::new(&out.nodes);
    for (b, chain) in wb.branches.iter().enumerate() {
        if matched.contains(&b) || matched_rev.contains(&b) || chain.len() < 3 {
            continue;
        }
        // Orient the chain from its end nearest to the merged skeleton.
        let d0 = out_tree
            .nearest(&warped.nodes[chain[0]])
            .map_or(f64::INFINITY, |x| x.1);
        let d1 = out_tree
            .nearest(&warped.nodes[*chain.last().unwrap()])
            .map_or(f64::INFINITY, |x| x.1);
        let chain: Vec<usize> = if d0 <= d1 {
            chain.clone()
        } else {
            chain.iter().rev().copied().collect()
        };
        let Some((attach, gap)) = out_tree.nearest(&warped.nodes[chain[0]]) else {
            continue;
        };
        if gap > p.radius * diag {
            continue;
        }
        let supported: Vec<usize> = chain
            .iter()
            .copied()
            .skip(1)
            .take_while(|&i| {
                surface_tree
                    .nearest(&warped.nodes[i])
                    .is_some_and(|(_, d)| d <= support)
            })
            .collect();
        if supported.len() < 2 {
            continue;
        }
        let mut prev = attach;
        for i in supported {
            let k = out.nodes.len();
            out.nodes.push(warped.nodes[i]);
            out.ids.push(warped.ids[i]);
            out.edges.push([prev, k]);
            prev = k;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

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

    fn l(n: usize, y: f64) -> Skeleton {
        Skeleton::new(
            (0..n)
                .map(|k| Point::new(k as f64 * 0.05, y, 0.0))
                .collect(),
            (0..n - 1).map(|k| [k, k + 1]).collect(),
        )
    }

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
}
