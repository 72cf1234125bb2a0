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
use crate::register::fuse::{merge, MergeParams};
use crate::register::tps::Tps;
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rand::SeedableRng;

/// Parameters of [`propagate`]; lengths are fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegisterParams {
    /// Correspondence search radius.
    pub radius: f64,
    /// Branches correspond with more than this many pairs.
    pub min_pairs: usize,
    /// Pairs from other branches added to a local TPS.
    pub others: usize,
    /// TPS regulariser λ.
    pub lambda: f64,
    /// Nodes farther than this from every match are anchored.
    pub anchor: f64,
    /// Anchors are thinned to this spacing.
    pub anchor_spacing: f64,
    /// Weight of an anchor in the deformation's E_fit.
    pub anchor_weight: f64,
    /// A stage moving a node farther than this is not applied. It is about
    /// what a limb of the synthetic sequences moves between two frames once
    /// the frame's rigid motion and each branch's own
    /// ([`crate::propagate::articulate`]) are taken out: a larger warp comes
    /// from correspondences with the wrong part of an incomplete initial
    /// skeleton, and the tracking onto the frame's points that follows does
    /// better without it. A fraction of the diagonal, so it is tuned to
    /// motion of that speed.
    pub max_move: f64,
    /// Fine alignment, with few Gauss–Newton iterations per relaxation
    /// step: more give the same skeletons once they are tracked, for more
    /// time.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::test_shapes::bent;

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
}
