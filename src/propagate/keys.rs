//! A new key skeleton reconciled with the propagated skeleton of its frame:
//! drawn in the propagated graph where it shows the same curves, given the
//! propagated ids by position, extended by a part only the key shows or
//! completed by one only the propagation has.

use crate::geometry::kdtree::PointTree;
use crate::propagate::combine::combine;
use crate::propagate::inherit::{with_inherited_ids, FAR, NEAR};
use crate::propagate::segment::{LiveFrame, SegmentParams};
use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// The rules that reconcile a new key skeleton with the forward pass's
/// skeleton of its frame, tried in the order of [`KEY_RULES`]; the first
/// that applies decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyRule {
    /// The key draws the same curves as the forward pass, joined
    /// differently (two forks close together against one): it is drawn in
    /// the forward pass's graph and ids ([`conformed`]), so the topology
    /// does not flip at every key frame.
    Conformed,
    /// The key has the forward pass's topology and its curves lie within
    /// [`crate::propagate::segment::PropagateParams::conform`] of them: it
    /// takes the forward pass's ids by position ([`with_inherited_ids`]), and the
    /// forward pass's graph serves the whole segment.
    Agreed,
    /// The key shows a part the forward pass could not know (more
    /// endpoints, every forward curve near the key's): drawn as the forward
    /// pass plus that part (`extended_key`).
    Extended,
    /// The key lacks a part the forward pass has inside the body: completed
    /// by that part (`completed_key`; never on a scan's open half shells).
    Completed,
    /// None of the above: the key as it is, with the ids it inherits from
    /// as far as [`FAR`] (its graph replaces the propagated one,
    /// so a part the propagation carried off is found where the key draws
    /// it); the segment's second half is drawn on its graph.
    AsItIs,
}

impl KeyRule {
    /// The rule's name, for debug tools and logs.
    pub fn name(self) -> &'static str {
        match self {
            KeyRule::Conformed => "conformed",
            KeyRule::Agreed => "agreed",
            KeyRule::Extended => "extended",
            KeyRule::Completed => "completed",
            KeyRule::AsItIs => "as it is",
        }
    }
}

/// The key rules, in the order they are tried.
pub const KEY_RULES: [KeyRule; 5] = [
    KeyRule::Conformed,
    KeyRule::Agreed,
    KeyRule::Extended,
    KeyRule::Completed,
    KeyRule::AsItIs,
];

/// A key skeleton as [`reconciled`] leaves it.
#[derive(Debug, Clone)]
pub struct Reconciled {
    /// The key skeleton, with its ids.
    pub key: Skeleton,
    /// Whether the forward pass's graph serves the whole segment's final
    /// skeletons (else the key's graph takes over in its second half).
    pub agreed: bool,
    /// The rule that decided.
    pub rule: KeyRule,
}

/// The new key skeleton `key` of live frame `kf` reconciled with the
/// forward pass's skeleton `forward` of the same frame by the first of the
/// [`KEY_RULES`] that applies; `next_id` gives ids to what is new.
pub fn reconciled(
    key: Skeleton,
    forward: &Skeleton,
    kf: &LiveFrame,
    p: &SegmentParams,
    next_id: &mut u64,
) -> Reconciled {
    let diag = kf.diag;
    let tolerance = p.propagate.conform * diag;
    let inherit_radius = p.propagate.inherit * diag;
    // The forward chain started from this very key (the stream's first
    // key frame): nothing to reconcile, its ids are the forward ones.
    if key.nodes == forward.nodes && key.edges == forward.edges {
        return Reconciled {
            key: forward.clone(),
            agreed: true,
            rule: KeyRule::Agreed,
        };
    }
    let raw = key.clone();
    let first_new = *next_id;
    let mut key = key;
    for rule in KEY_RULES {
        let done = |key: Skeleton, agreed: bool| Reconciled { key, agreed, rule };
        match rule {
            KeyRule::Conformed => {
                if let Some(same) = conformed(forward, &key, tolerance) {
                    return done(same, true);
                }
                // Every later rule works on the key with the forward ids.
                key = with_inherited_ids(&key, forward, inherit_radius, NEAR, next_id);
            }
            KeyRule::Agreed => {
                // Counts of ends and forks alone agree where a scan's
                // forward pass has a stray branch in place of one the key
                // shows: the curves must lie near each other too.
                if forward.topology() == key.topology()
                    && hausdorff(forward, &key, CURVE_STEP * diag) <= tolerance
                {
                    return done(key, true);
                }
            }
            KeyRule::Extended => {
                if let Some(extended) = extended_key(&key, forward, kf, p) {
                    return done(extended, true);
                }
            }
            KeyRule::Completed => {
                if let Some(completed) = completed_key(&key, forward, kf, p) {
                    return done(completed, true);
                }
            }
            KeyRule::AsItIs => {
                // The ids given at the near reach alone are given anew.
                *next_id = first_new;
                key = with_inherited_ids(&raw, forward, inherit_radius, FAR, next_id);
            }
        }
    }
    Reconciled {
        key,
        agreed: false,
        rule: KeyRule::AsItIs,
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

/// Spacing at which skeleton curves are sampled to compare them, a
/// fraction of the diagonal.
pub(crate) const CURVE_STEP: f64 = 0.003;

/// Whether every curve of `a` lies within `p.propagate.conform` of `b`'s (the
/// directed Hausdorff distance, [`crate::register::farthest_from`], with
/// both sampled every [`CURVE_STEP`]; `diag` the frame's diagonal).
pub(crate) fn curves_within(a: &Skeleton, b: &Skeleton, diag: f64, p: &SegmentParams) -> bool {
    farthest_from(a, b, CURVE_STEP * diag) <= p.propagate.conform * diag
}

/// The closing key skeleton `key` (with the ids it inherited from the
/// forward pass) completed by the part of `forward` (the forward pass's
/// skeleton of the same frame `kf`) it lacks, where that part is one the
/// key extraction missed inside the body: the forward pass has more
/// endpoints, every curve of the key lies within `p.propagate.conform` of the
/// forward pass's, and the forward pass's nodes farther than `p.propagate.support`
/// from the key's curves lie where the frame's surface closes round them
/// (mean [`crate::propagate::radius::openness`] at most
/// [`crate::propagate::radius::MAX_OPENNESS`]). Then the result has the forward
/// pass's graph and ids, with the key's positions where the two share ids
/// ([`combine`] weighted wholly towards the key), and the forward graph
/// serves the whole segment. `None` otherwise, also on a single-view scan,
/// whose half shells are open: there a part the key lacks is often one the
/// frame hides, and the forward pass's version of it one that drifted.
///
/// What it mends: a key skeleton that lacks a part of the body (an
/// octopus's head) would otherwise give the finals its graph from the
/// middle of the segment before it to the middle of the one after, and
/// the next key's graph from there: two changes of topology where the
/// body has none.
pub(crate) fn completed_key(
    key: &Skeleton,
    forward: &Skeleton,
    kf: &LiveFrame,
    p: &SegmentParams,
) -> Option<Skeleton> {
    if forward.topology().endpoints <= key.topology().endpoints {
        return None;
    }
    if !curves_within(key, forward, kf.diag, p) {
        return None;
    }
    let near_key = crate::geometry::kdtree::PointTree::new(&key.sample(CURVE_STEP * kf.diag));
    let extra: Vec<&Point> = forward
        .nodes
        .iter()
        .filter(|x| {
            near_key
                .nearest(x)
                .is_none_or(|(_, d)| d > p.propagate.support * kf.diag)
        })
        .collect();
    if extra.is_empty() {
        return None;
    }
    let open = extra
        .iter()
        .map(|x| crate::propagate::radius::openness(x, &kf.cloud))
        .sum::<f64>()
        / extra.len() as f64;
    (open <= crate::propagate::radius::MAX_OPENNESS).then(|| {
        combine(
            forward,
            key,
            1.0,
            &kf.cloud.tree,
            kf.diag,
            None,
            &p.register,
        )
    })
}

/// The closing key skeleton `key` (with the ids it inherited from the
/// forward pass) drawn as `forward` (the forward pass's skeleton of the
/// same frame `kf`) and the part of the key it lacks, when the key shows a
/// part the forward pass could not know (a branch that grew in) and joins
/// the rest as the forward pass does, up to where its forks fall: the key
/// has more endpoints, every curve of the forward pass lies within
/// `p.propagate.conform` of the key's, and [`combine`] (weighted wholly towards the
/// key, adding what the key frame's points support within `p.propagate.support`)
/// adds the key's extra endpoints (`conform` and `support` are fractions
/// of the frame's diagonal `kf.diag`), and every curve of the key lies
/// within `conform` of the result's. Then the result has the forward pass's
/// graph and ids, the new part attached to it, and the forward graph
/// serves the whole segment. `None` otherwise.
///
/// What it mends: a branch that grows in (the grower's horn) reached the
/// finals on the forward graph, with a fork of its own where it joins the
/// neck, and lost that fork again in mid-segment, where the closing key's
/// graph took over (the key joined it at another fork): two changes of
/// topology where the body has one.
pub(crate) fn extended_key(
    key: &Skeleton,
    forward: &Skeleton,
    kf: &LiveFrame,
    p: &SegmentParams,
) -> Option<Skeleton> {
    let ends = key.topology().endpoints;
    if ends <= forward.topology().endpoints {
        return None;
    }
    if !curves_within(forward, key, kf.diag, p) {
        return None;
    }
    let extended = combine(
        forward,
        key,
        1.0,
        &kf.cloud.tree,
        kf.diag,
        Some(p.propagate.support * kf.diag),
        &p.register,
    );
    // Every part the key draws, drawn: not the forward pass's limbs where
    // they stop short of the key's, with only the key's new ends added.
    (extended.topology().endpoints == ends && curves_within(key, &extended, kf.diag, p))
        .then_some(extended)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Vector;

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

    /// Live frame 30 whose points lie on thin tubes round `s`'s edges.
    fn frame_round(s: &Skeleton) -> LiveFrame {
        let mut pts = Vec::new();
        for p in s.sample(0.005) {
            for a in 0..12 {
                let t = a as f64 / 12.0 * std::f64::consts::TAU;
                pts.push(p + Vector::new(0.0, 0.02 * t.cos(), 0.02 * t.sin()));
                pts.push(p + Vector::new(0.02 * t.cos(), 0.0, 0.02 * t.sin()));
            }
        }
        let p = SegmentParams::default();
        LiveFrame {
            index: 30,
            key: true,
            points: pts.len(),
            warnings: Vec::new(),
            skeleton: s.clone(),
            to_prev: None,
            diag: crate::types::frame::diagonal(&pts),
            cloud: std::sync::Arc::new(crate::propagate::track::Cloud::new(&pts, &p.track)),
        }
    }

    #[test]
    fn a_key_is_extended_only_where_the_result_draws_all_of_it() {
        // The key shows a branch more (to +z) than the forward pass, which
        // has the rest within reach of the key's curves.
        let mut key = forks(0.3, 0.6, true);
        key.ids = (0..key.len() as u64).collect();
        let mut forward = forks(0.3, 0.6, false);
        forward.ids = (0..forward.len() as u64).collect();
        let kf = frame_round(&key);
        let p = SegmentParams::default();
        let extended = extended_key(&key, &forward, &kf, &p).expect("a part only the key shows");
        assert_eq!(extended.topology().endpoints, key.topology().endpoints);
        // The forward pass's −y limb stops 0.2 short of the key's (its
        // first two nodes kept, after the stem's 21 and the +y limb's 6):
        // drawn as that limb plus the key's new branch, the key would lose
        // its length.
        let (stem, limb, kept) = (21, 6, 2);
        let short: Vec<usize> = (0..stem + limb + kept).collect();
        let mut stub = Skeleton::new(
            short.iter().map(|&k| forward.nodes[k]).collect(),
            Vec::new(),
        );
        stub.edges = forward
            .edges
            .iter()
            .filter(|e| e[0] < short.len() && e[1] < short.len())
            .copied()
            .collect();
        stub.ids = (0..stub.len() as u64).collect();
        assert!(curves_within(&stub, &key, kf.diag, &p));
        assert!(extended_key(&key, &stub, &kf, &p).is_none());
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
}
