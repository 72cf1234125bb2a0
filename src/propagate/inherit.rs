//! The ids a new key skeleton inherits from the propagated skeleton it
//! replaces: its nodes take the propagated nodes' ids branch by branch, in
//! their order along it, so a key frame moves the body's points and does
//! not rename them.
//!
//! A key skeleton is extracted afresh, with its own node spacing; matching
//! its nodes one to one with the propagated ones by distance alone
//! ([`inherit_ids`]) leaves a propagated node without a partner wherever
//! the propagation has bunched nodes together (a limb it shrank), and that
//! node's id ends at the key frame. [`with_inherited_ids`] instead finds
//! each propagated node's place on the key's curves and gives the ids to
//! each branch's nodes in the order of those places: the key's nodes,
//! curves and graph unchanged, the propagated pass's ids.

use crate::geometry::kdtree::PointTree;
use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// Curve samples a median edge length of the key: how finely a branch is
/// sampled to find the place nearest to a propagated node.
const SAMPLES_AN_EDGE: f64 = 4.0;

/// Gives `fresh` the ids of `old` where its nodes lie within `radius` of a
/// node of `old` (nearest first, each old id used once); the others get new
/// ids from `next`. Node by node: what the endpoints and junctions of a key
/// take ([`with_inherited_ids`]), and the whole key when it has no edges.
pub fn inherit_ids(fresh: &mut Skeleton, old: &Skeleton, radius: f64, next: &mut u64) {
    let all = vec![true; fresh.len()];
    let partners = matched(fresh, &all, old, &vec![true; old.len()], radius);
    fresh.ids = partners
        .into_iter()
        .map(|j| j.map_or_else(|| take(next), |j| old.ids[j]))
        .collect();
}

/// The next new id.
fn take(next: &mut u64) -> u64 {
    *next += 1;
    *next - 1
}

/// For each node of `fresh` with `want[i]`, the index of the node of `old`
/// (with `free[j]`) nearest to it within `radius`: pairs nearest first,
/// each node of either side in one pair at most.
fn matched(
    fresh: &Skeleton,
    want: &[bool],
    old: &Skeleton,
    free: &[bool],
    radius: f64,
) -> Vec<Option<usize>> {
    let tree = PointTree::new(&old.nodes);
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for (i, p) in fresh.nodes.iter().enumerate().filter(|(i, _)| want[*i]) {
        tree.within(p, radius, |j, d2| {
            if free[j] {
                cand.push((d2, i, j))
            }
        });
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut partner = vec![None; fresh.len()];
    let mut used = vec![false; old.len()];
    for (_, i, j) in cand {
        if partner[i].is_none() && !used[j] {
            partner[i] = Some(j);
            used[j] = true;
        }
    }
    partner
}

/// How [`with_inherited_ids`] looks for the old nodes' places on the key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// Multiples of the inherit distance, one round each, nearest first.
    pub rounds: &'static [f64],
}

/// How many ids more than it has inner nodes a key branch may take by
/// refinement ([`with_inherited_ids`]), as a fraction of those nodes. A
/// key frame resamples a part rather than renaming it; the bound keeps a
/// part the propagation bunched (a limb it drew short, a few new ids a
/// segment) from growing denser from key to key without end.
pub const MAX_REFINED: f64 = 0.5;

/// Where the key replaces the propagated graph (the key rule
/// [`crate::propagate::keys::KeyRule::AsItIs`]): rounds at 1, 2 and 3
/// times the inherit distance. A node the propagation has carried off its
/// part (a limb tracked a little short, a torso drawn a little high) lies
/// farther from the key's curves than the inherit distance, on the same
/// part of the body: the later rounds give its id to a key node still
/// without one, after every nearer node has been served.
pub const FAR: Reach = Reach {
    rounds: &[1.0, 2.0, 3.0],
};

/// Where the key is drawn on the propagated graph: one round at the
/// inherit distance (a part only the key shows is new, a branch that grows
/// in, and takes no id from a part farther off).
pub const NEAR: Reach = Reach { rounds: &[1.0] };

/// The key skeleton `key` with the ids of `old` (the propagated skeleton
/// of the same frame), new ids from `next` for what only the key has.
///
/// For each of `reach.rounds` (times `radius`; [`NEAR`] or [`FAR`]), in
/// order:
/// 1. The key's endpoints and junctions still without an id take the ids
///    of `old`'s nodes not yet carried over within the reach, nearest
///    first ([`inherit_ids`]'s matching): of the same kind (endpoint,
///    junction) first, then of any.
/// 2. Every other node of `old` not yet carried over within the reach of
///    the curves of the key's branches that still have inner nodes
///    without an id finds its place there: the nearest point.
/// 3. Each branch's inner nodes without an id take the ids of the places
///    on it, as many as it has such nodes (the oldest ids first, the
///    elder rule: a key with fewer nodes on a part ends the ids given
///    last, not those a user has followed longest), in their order along
///    it ([`in_order`]).
/// 4. In the first round only: the nodes left take the ids of `old`'s
///    nodes not carried over within the reach, nearest first.
///
/// A branch that had more old nodes placed on it in the first round than
/// inner nodes to take them, where no other node took them either and
/// they lie on an old branch that gave it ids (the propagation sampled
/// the part more finely than the key, or bunched its nodes), is redrawn
/// with that many inner nodes more, at most [`MAX_REFINED`] of its own,
/// all evenly spaced along its curve (`refined`), and the rounds run
/// again on the refined key: a key frame resamples a part, it does not
/// rename it. Evenly, not where the old nodes fell: nodes bunched at the
/// tip of a limb the propagation drew short spread along the limb the
/// key draws.
///
/// What is left gets new ids. The curves are the key's, and so are the
/// nodes but those of refined branches; a node of `old` farther than the last reach
/// from the key's curves (a part the key does not show) is not carried
/// over. A key without edges is given ids node by node.
pub fn with_inherited_ids(
    key: &Skeleton,
    old: &Skeleton,
    radius: f64,
    reach: Reach,
    next: &mut u64,
) -> Skeleton {
    let spacing = key.median_edge();
    if old.is_empty() || spacing <= 0.0 || radius <= 0.0 {
        let mut k = key.clone();
        inherit_ids(&mut k, old, radius, next);
        return k;
    }
    let step = spacing / SAMPLES_AN_EDGE;
    let branches = key.branches();
    let old = OldGraph::new(old);
    let mut given = Given::rounds(key, &branches, &old, radius, reach.rounds, step);
    let mut out = if given.overflow.iter().any(|o| !o.is_empty()) {
        let refined = refined(key, &branches, &given.overflow);
        given = Given::rounds(
            &refined,
            &refined.branches(),
            &old,
            radius,
            reach.rounds,
            step,
        );
        refined
    } else {
        key.clone()
    };
    out.ids = given
        .ids
        .into_iter()
        .map(|id| id.unwrap_or_else(|| take(next)))
        .collect();
    out
}

/// `key` with each branch `c` of `branches` that has places in
/// `places[c]` (arc lengths along it; only their count matters) redrawn
/// with that many inner nodes more, at most [`MAX_REFINED`] of its own
/// (at least one), all of its inner nodes evenly spaced along its curve;
/// other branches as they are. The curves stay the key's; the new nodes'
/// ids are placeholders for [`with_inherited_ids`] to give.
fn refined(key: &Skeleton, branches: &[Vec<usize>], places: &[Vec<f64>]) -> Skeleton {
    let mut out = Skeleton {
        edges: Vec::with_capacity(key.edges.len()),
        ..key.clone()
    };
    for (b, places) in branches.iter().zip(places) {
        if places.is_empty() || b.len() < 2 {
            out.edges.extend(b.windows(2).map(|w| [w[0], w[1]]));
            continue;
        }
        let curve = Curve::new(key, b);
        let own = b.len() - 2;
        let most = (own.max(1) as f64 * MAX_REFINED).ceil() as usize;
        let inner = own + places.len().min(most);
        let mut chain = vec![b[0]];
        for k in 1..=inner {
            let p = curve.point(curve.length * k as f64 / (inner + 1) as f64);
            match b.get(k).filter(|_| k < b.len() - 1) {
                Some(&i) => {
                    out.nodes[i] = p;
                    chain.push(i);
                }
                None => {
                    out.nodes.push(p);
                    out.ids.push(u64::MAX);
                    chain.push(out.nodes.len() - 1);
                }
            }
        }
        chain.push(b[b.len() - 1]);
        out.edges.extend(chain.windows(2).map(|w| [w[0], w[1]]));
    }
    out
}

/// The old skeleton as [`Given::rounds`] reads it, worked out once for
/// both passes of a refined key.
struct OldGraph<'a> {
    s: &'a Skeleton,
    degrees: Vec<usize>,
    /// Each chain node's branch, in the order of `s.branches()`: a spilled
    /// node counts for a key branch only when its own branch also gave
    /// that key branch ids (one part sampled more finely), not when it is
    /// a part of its own lying near (a limb the key draws elsewhere).
    branch: Vec<Option<usize>>,
}

impl<'a> OldGraph<'a> {
    fn new(s: &'a Skeleton) -> Self {
        let mut branch: Vec<Option<usize>> = vec![None; s.len()];
        for (ob, b) in s.branches().iter().enumerate() {
            for &j in &b[1..b.len() - 1] {
                branch[j] = Some(ob);
            }
        }
        OldGraph {
            s,
            degrees: s.degrees(),
            branch,
        }
    }
}

/// The ids [`with_inherited_ids`] has given so far: each key node's, and
/// which nodes of the old skeleton have been carried over.
struct Given {
    ids: Vec<Option<u64>>,
    old_used: Vec<bool>,
    /// Per old node: the key branch whose inner node took its id in the
    /// first round.
    on_branch: Vec<Option<usize>>,
    /// Per branch of the key: the old nodes placed on it in the first
    /// round beyond the inner nodes it had free, with their places.
    spilled: Vec<Vec<(usize, f64)>>,
    /// Per branch of the key: the places of those no node took in the
    /// first round and that lie on an old branch the key branch took ids
    /// from.
    overflow: Vec<Vec<f64>>,
}

impl Given {
    /// Steps 1–4 for each of `reaches` (times `radius`) on `key` and its
    /// `branches`, curves sampled every `step`.
    fn rounds(
        key: &Skeleton,
        branches: &[Vec<usize>],
        old_graph: &OldGraph,
        radius: f64,
        reaches: &[f64],
        step: f64,
    ) -> Given {
        let old = old_graph.s;
        let key_deg = key.degrees();
        // The branches' ends: endpoints, junctions, and where a closed
        // cycle of degree-2 nodes starts.
        let mut is_end: Vec<bool> = key_deg.iter().map(|&d| d != 2).collect();
        for b in branches.iter().filter(|b| b.first() == b.last()) {
            is_end[b[0]] = true;
        }
        let curves: Vec<Curve> = branches.iter().map(|b| Curve::new(key, b)).collect();
        let mut given = Given {
            ids: vec![None; key.len()],
            old_used: vec![false; old.len()],
            on_branch: vec![None; old.len()],
            spilled: vec![Vec::new(); branches.len()],
            overflow: vec![Vec::new(); branches.len()],
        };
        for (round, reach) in reaches.iter().enumerate() {
            let r = reach * radius;
            given.ends(key, &is_end, &key_deg, old_graph, r);
            given.inner_in_order(branches, &curves, old, r, step, round == 0);
            if round == 0 {
                let want: Vec<bool> = given.ids.iter().map(Option::is_none).collect();
                let free: Vec<bool> = given.old_used.iter().map(|u| !u).collect();
                given.take_matched(&matched(key, &want, old, &free, r), old);
                given.overflow = given.overflowing(&old_graph.branch);
            }
        }
        given
    }

    /// Per key branch: the places of the spilled old nodes still without a
    /// partner whose old branch (`old_branch`) gave the key branch ids.
    fn overflowing(&self, old_branch: &[Option<usize>]) -> Vec<Vec<f64>> {
        let fed: std::collections::HashSet<(usize, usize)> = self
            .on_branch
            .iter()
            .zip(old_branch)
            .filter_map(|(c, ob)| Some(((*c)?, (*ob)?)))
            .collect();
        self.spilled
            .iter()
            .enumerate()
            .map(|(c, spilled)| {
                spilled
                    .iter()
                    .filter(|&&(j, _)| {
                        !self.old_used[j] && old_branch[j].is_some_and(|ob| fed.contains(&(c, ob)))
                    })
                    .map(|&(_, s)| s)
                    .collect()
            })
            .collect()
    }

    /// Key node `i` takes the id of old node `j` for each pair of
    /// `partner` (indexed by key node).
    fn take_matched(&mut self, partner: &[Option<usize>], old: &Skeleton) {
        for (i, j) in partner.iter().enumerate() {
            if let Some(j) = *j {
                self.ids[i] = Some(old.ids[j]);
                self.old_used[j] = true;
            }
        }
    }

    /// Step 1: the key's branch ends without an id, by kind, then any
    /// (`key_deg`: the key's nodes' degrees).
    fn ends(
        &mut self,
        key: &Skeleton,
        is_end: &[bool],
        key_deg: &[usize],
        old_graph: &OldGraph,
        r: f64,
    ) {
        let (old, old_deg) = (old_graph.s, &old_graph.degrees);
        let kind = |d: usize| d.min(3);
        // Endpoints, junctions, cycle starts and isolated nodes with their
        // own kind; then whatever is left with any node.
        for class in [Some(1), Some(3), Some(2), Some(0), None] {
            let want: Vec<bool> = (0..key.len())
                .map(|i| {
                    is_end[i]
                        && self.ids[i].is_none()
                        && class.is_none_or(|c| kind(key_deg[i]) == c)
                })
                .collect();
            let free: Vec<bool> = (0..old.len())
                .map(|j| !self.old_used[j] && class.is_none_or(|c| c == 2 || kind(old_deg[j]) == c))
                .collect();
            self.take_matched(&matched(key, &want, old, &free, r), old);
        }
    }

    /// Steps 2 and 3: the old nodes not carried over find their places on
    /// the branches with inner nodes still without an id (curves sampled
    /// every `step`), and those nodes take the places' ids in order.
    fn inner_in_order(
        &mut self,
        branches: &[Vec<usize>],
        curves: &[Curve],
        old: &Skeleton,
        r: f64,
        step: f64,
        first: bool,
    ) {
        let free_inner = |b: &[usize]| -> Vec<usize> {
            (1..b.len().saturating_sub(1))
                .filter(|&k| self.ids[b[k]].is_none())
                .collect()
        };
        let open: Vec<Vec<usize>> = branches.iter().map(|b| free_inner(b)).collect();
        let mut samples: Vec<Point> = Vec::new();
        let mut at: Vec<(usize, f64)> = Vec::new();
        for (c, curve) in curves
            .iter()
            .enumerate()
            .filter(|(c, _)| !open[*c].is_empty())
        {
            let n = ((curve.length / step).ceil() as usize).max(1);
            for k in 0..=n {
                let s = curve.length * k as f64 / n as f64;
                samples.push(curve.point(s));
                at.push((c, s));
            }
        }
        if samples.is_empty() {
            return;
        }
        let tree = PointTree::new(&samples);
        let mut placed: Vec<Vec<(f64, f64, usize)>> = vec![Vec::new(); curves.len()];
        for (j, p) in old
            .nodes
            .iter()
            .enumerate()
            .filter(|(j, _)| !self.old_used[*j])
        {
            if let Some((k, d)) = tree.nearest(p).filter(|&(_, d)| d <= r) {
                let (c, s) = at[k];
                placed[c].push((d, s, j));
            }
        }
        for (c, mut cands) in placed.into_iter().enumerate() {
            let slots = &open[c];
            // The elder rule: where a branch has fewer free nodes than
            // places, the oldest ids (the smallest: ids are given in
            // increasing order) are kept, so that what a user has followed
            // longest lasts; nearest first where nodes share an id.
            cands.sort_by(|a, b| {
                old.ids[a.2]
                    .cmp(&old.ids[b.2])
                    .then(a.0.total_cmp(&b.0))
                    .then(a.1.total_cmp(&b.1))
                    .then(a.2.cmp(&b.2))
            });
            if first {
                self.spilled[c] = cands.iter().skip(slots.len()).map(|c| (c.2, c.1)).collect();
            }
            cands.truncate(slots.len());
            cands.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
            let wanted: Vec<f64> = cands.iter().map(|c| c.1).collect();
            let at_slot: Vec<f64> = slots.iter().map(|&k| curves[c].at[k]).collect();
            for (k, slot) in in_order(&wanted, &at_slot).into_iter().enumerate() {
                let j = cands[k].2;
                self.ids[branches[c][slots[slot]]] = Some(old.ids[j]);
                self.old_used[j] = true;
                if first {
                    self.on_branch[j] = Some(c);
                }
            }
        }
    }
}

/// The order-keeping assignment of places `wanted` (ascending arc lengths)
/// to `slots` (ascending arc lengths of a branch's inner nodes, at least as
/// many): for each place, the slot it goes to, increasing, with the least
/// sum of squared differences (dynamic programming over places and slots).
pub fn in_order(wanted: &[f64], slots: &[f64]) -> Vec<usize> {
    let (n, m) = (wanted.len(), slots.len());
    if n == 0 || n > m {
        return Vec::new();
    }
    // cost[i][j]: the best cost of the first i places in the first j slots.
    let mut cost = vec![vec![f64::INFINITY; m + 1]; n + 1];
    cost[0].iter_mut().for_each(|c| *c = 0.0);
    for i in 1..=n {
        for j in i..=m {
            let skip = cost[i][j - 1];
            let take = cost[i - 1][j - 1] + (wanted[i - 1] - slots[j - 1]).powi(2);
            cost[i][j] = skip.min(take);
        }
    }
    let mut out = vec![0; n];
    let (mut i, mut j) = (n, m);
    while i > 0 {
        if j > i && cost[i][j] == cost[i][j - 1] {
            j -= 1;
        } else {
            out[i - 1] = j - 1;
            i -= 1;
            j -= 1;
        }
    }
    out
}

/// Key frames a retired id is remembered for ([`Retired`]).
pub const RETIRED_KEYS: usize = 4;

/// A retired id is looked for within this many times the inherit distance
/// (`propagate.inherit`) of its place: that place is a guess, an offset
/// from an anchor node turned as the skeleton turned at the anchor.
pub const REVIVE_REACH: f64 = 2.0;

/// Hops along the surviving skeleton from a retired id's anchor to the
/// node that gives the skeleton's direction there (a few node spacings:
/// one hop's direction is as noisy as a node's place).
pub const DIRECTION_HOPS: usize = 4;

/// Ids a key frame retired, looked for at the [`RETIRED_KEYS`] key frames
/// after it, so
/// that a part one key skeleton lacks and a later one shows again (an ear,
/// a tail the extractor finds in every other key) takes its old ids back
/// instead of new ones. Each is remembered by the id of the nearest node
/// that lived on (its anchor), its offset from it, and the id of a
/// surviving node [`DIRECTION_HOPS`] from the anchor: it is looked for
/// again at the anchor's new place plus the offset turned by the
/// rotation that takes the old direction from the anchor to that node
/// onto the new one (a part that swung at the anchor is looked for where
/// it swung to). Skeleton-sized: at most the ids of [`RETIRED_KEYS`] key
/// frames.
#[derive(Debug, Clone, Default)]
pub struct Retired {
    entries: Vec<RetiredId>,
}

#[derive(Debug, Clone)]
struct RetiredId {
    id: u64,
    anchor: u64,
    offset: crate::types::Vector,
    /// The node giving the direction at the anchor, and that direction
    /// (unit) when the id was retired.
    toward: Option<(u64, crate::types::Vector)>,
    keys_left: usize,
}

impl RetiredId {
    /// Where the id is looked for, given the nodes of a skeleton by id.
    fn place(&self, at: &std::collections::HashMap<u64, Point>) -> Option<Point> {
        let anchor = at.get(&self.anchor)?;
        let turned = self
            .toward
            .and_then(|(id, old)| {
                let new = (at.get(&id)? - anchor).try_normalize(1e-12)?;
                nalgebra::Rotation3::rotation_between(&old, &new)
            })
            .map_or(self.offset, |r| r * self.offset);
        Some(anchor + turned)
    }
}

/// The node of `s` among `alive` exactly `hops` hops from `from` along
/// `s` through alive nodes (the lowest index at that depth), if any.
fn hops_away(
    s: &Skeleton,
    adj: &[Vec<usize>],
    alive: &[bool],
    from: usize,
    hops: usize,
) -> Option<usize> {
    let mut seen = vec![false; s.len()];
    seen[from] = true;
    let mut ring = vec![from];
    for _ in 0..hops {
        let mut next: Vec<usize> = ring
            .iter()
            .flat_map(|&u| adj[u].iter().copied())
            .filter(|&v| alive[v] && !seen[v])
            .collect();
        next.sort_unstable();
        next.dedup();
        if next.is_empty() {
            return None;
        }
        for &v in &next {
            seen[v] = true;
        }
        ring = next;
    }
    ring.first().copied()
}

impl Retired {
    /// Ids remembered.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no id is remembered.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// At a key frame: the nodes of `key` with new ids (`>= first_new`)
    /// take back remembered ids whose anchor is in `forward` (the forward
    /// skeleton `key` replaces) and whose place (the anchor's node there
    /// plus the offset) lies within `radius`, nearest first, one to one;
    /// then what `forward` had and `key` has not is remembered, and every
    /// older memory comes one key frame nearer its end.
    pub fn revive_and_retire(
        &mut self,
        key: &mut Skeleton,
        forward: &Skeleton,
        radius: f64,
        first_new: u64,
    ) {
        let at: std::collections::HashMap<u64, Point> = forward
            .ids
            .iter()
            .copied()
            .zip(forward.nodes.iter().copied())
            .collect();
        let places: Vec<(usize, Point)> = self
            .entries
            .iter()
            .enumerate()
            .filter_map(|(e, r)| r.place(&at).map(|p| (e, p)))
            .collect();
        if !places.is_empty() {
            let tree = PointTree::new(&places.iter().map(|(_, p)| *p).collect::<Vec<_>>());
            let mut cand: Vec<(f64, usize, usize)> = Vec::new();
            for (i, p) in key.nodes.iter().enumerate() {
                if key.ids[i] >= first_new {
                    tree.within(p, radius, |j, d2| cand.push((d2, i, j)));
                }
            }
            cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
            let mut taken = vec![false; places.len()];
            let mut given = vec![false; key.len()];
            for (_, i, j) in cand {
                if !given[i] && !taken[j] {
                    key.ids[i] = self.entries[places[j].0].id;
                    given[i] = true;
                    taken[j] = true;
                }
            }
        }
        let kept: std::collections::HashSet<u64> = key.ids.iter().copied().collect();
        self.entries.retain_mut(|r| {
            r.keys_left -= 1;
            r.keys_left > 0 && !kept.contains(&r.id)
        });
        // Anchors: the nodes of `forward` that live on in `key`.
        let alive: Vec<usize> = (0..forward.len())
            .filter(|&j| kept.contains(&forward.ids[j]))
            .collect();
        if alive.is_empty() {
            return;
        }
        let tree = PointTree::new(&alive.iter().map(|&j| forward.nodes[j]).collect::<Vec<_>>());
        let adj = forward.adjacency();
        let is_alive: Vec<bool> = forward.ids.iter().map(|id| kept.contains(id)).collect();
        for (j, p) in forward.nodes.iter().enumerate() {
            if kept.contains(&forward.ids[j]) {
                continue;
            }
            if let Some((a, _)) = tree.nearest(p) {
                let anchor = alive[a];
                let toward =
                    hops_away(forward, &adj, &is_alive, anchor, DIRECTION_HOPS).and_then(|t| {
                        let u = (forward.nodes[t] - forward.nodes[anchor]).try_normalize(1e-12)?;
                        Some((forward.ids[t], u))
                    });
                self.entries.push(RetiredId {
                    id: forward.ids[j],
                    anchor: forward.ids[anchor],
                    offset: p - forward.nodes[anchor],
                    toward,
                    keys_left: RETIRED_KEYS,
                });
            }
        }
    }
}

/// A branch as a curve parametrised by arc length.
struct Curve {
    points: Vec<Point>,
    /// Arc length at each point.
    at: Vec<f64>,
    length: f64,
}

impl Curve {
    fn new(s: &Skeleton, branch: &[usize]) -> Self {
        let points: Vec<Point> = branch.iter().map(|&i| s.nodes[i]).collect();
        let mut at = vec![0.0];
        for w in points.windows(2) {
            at.push(at.last().copied().unwrap_or(0.0) + (w[1] - w[0]).norm());
        }
        let length = *at.last().unwrap_or(&0.0);
        Curve { points, at, length }
    }

    /// The point at arc length `s` (clamped to the curve).
    fn point(&self, s: f64) -> Point {
        let k = self
            .at
            .partition_point(|&a| a <= s)
            .clamp(1, self.points.len().max(2) - 1);
        if self.points.len() < 2 {
            return self.points[0];
        }
        let (a, b) = (self.at[k - 1], self.at[k]);
        let u = if b > a {
            ((s - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.points[k - 1] + (self.points[k] - self.points[k - 1]) * u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::test_shapes::line;

    fn ids_of(s: &Skeleton) -> std::collections::HashSet<u64> {
        s.ids.iter().copied().collect()
    }

    #[test]
    fn ids_are_inherited_by_position() {
        let old = line(11, 0.0);
        let mut fresh = line(11, 0.001);
        fresh.nodes.push(Point::new(5.0, 5.0, 5.0));
        fresh.ids.push(0);
        let mut next = 1000;
        inherit_ids(&mut fresh, &old, 0.05, &mut next);
        assert_eq!(&fresh.ids[..11], &old.ids[..]);
        assert_eq!(fresh.ids[11], 1000);
    }

    #[test]
    fn places_go_to_slots_in_order_and_near() {
        assert_eq!(in_order(&[1.0, 2.0], &[0.9, 1.1, 2.1]), vec![0, 2]);
        // Bunched places spread over the slots in order.
        assert_eq!(
            in_order(&[2.0, 2.1, 2.2], &[1.0, 2.0, 3.0, 4.0]),
            vec![0, 1, 2]
        );
        assert_eq!(in_order(&[5.0], &[1.0, 2.0]), vec![1]);
        assert!(in_order(&[1.0, 2.0], &[1.0]).is_empty());
    }

    #[test]
    fn ids_bunched_on_a_shrunken_tip_keep_every_one() {
        // The old skeleton: 20 nodes 0.05 apart, then 10 bunched 0.01
        // apart at its tip (tracking shrank it). The key: the same line,
        // its tip 0.45 longer, 31 nodes 0.05 apart. Node by node the
        // bunched ids compete for a few key nodes and most end; inherited
        // along the branch, every old id stays, in order along the curve,
        // on the key's own nodes.
        let mut nodes: Vec<Point> = (0..20)
            .map(|k| Point::new(0.05 * k as f64, 0.0, 0.0))
            .collect();
        nodes.extend((1..=10).map(|k| Point::new(0.95 + 0.01 * k as f64, 0.0, 0.0)));
        let old = Skeleton::new(nodes, (0..29).map(|k| [k, k + 1]).collect());
        let mut key = Skeleton::new(
            (0..31)
                .map(|k| Point::new(0.05 * k as f64, 0.002, 0.0))
                .collect(),
            (0..30).map(|k| [k, k + 1]).collect(),
        );
        key.ids = (500..531).collect();
        let mut next = 1000;
        let mut by_node = key.clone();
        inherit_ids(&mut by_node, &old, 0.05, &mut next);
        assert!(ids_of(&old).difference(&ids_of(&by_node)).count() >= 5);
        let out = with_inherited_ids(&key, &old, 0.05, NEAR, &mut next);
        assert!(ids_of(&old).is_subset(&ids_of(&out)), "{:?}", out.ids);
        assert_eq!(out.topology(), key.topology());
        assert!(out
            .nodes
            .iter()
            .all(|p| (p.y - 0.002).abs() < 1e-9 && p.x <= 1.5 + 1e-9));
        let mut order: Vec<(f64, u64)> =
            out.nodes.iter().map(|p| p.x).zip(out.ids.clone()).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let old_order: Vec<u64> = order.iter().map(|o| o.1).filter(|&id| id < 30).collect();
        assert!(old_order.windows(2).all(|w| w[0] < w[1]), "{order:?}");
        assert_eq!((&out.nodes, &out.edges), (&key.nodes, &key.edges));
    }

    #[test]
    fn only_what_the_key_adds_is_new_and_what_it_lacks_ends() {
        // Old: a line along x. Key: the same line with a branch up from
        // its middle. The line's ids all stay; the branch's are new. And
        // the other way round: the old branch's ids end, no node of the
        // key's line piles up where it joined.
        let old = line(21, 0.0);
        let mut key = line(21, 0.0);
        let mid = 10;
        for k in 1..=8 {
            key.nodes
                .push(Point::new(old.nodes[mid].x, 0.05 * k as f64, 0.0));
            let n = key.nodes.len() - 1;
            key.edges.push([if k == 1 { mid } else { n - 1 }, n]);
        }
        key.ids = (0..key.len() as u64).map(|i| 100 + i).collect();
        let mut next = 1000;
        let out = with_inherited_ids(&key, &old, 0.03, NEAR, &mut next);
        assert_eq!(out.topology(), key.topology());
        assert!(ids_of(&old).is_subset(&ids_of(&out)));
        let new = out.ids.iter().filter(|&&id| id >= 1000).count();
        assert!((7..=9).contains(&new), "{new} new");
        assert_eq!((&out.nodes, &out.edges), (&key.nodes, &key.edges));
        let back = with_inherited_ids(&old, &out, 0.03, NEAR, &mut next);
        assert_eq!(back.topology(), old.topology());
        assert_eq!(back.len(), old.len());
        assert!(ids_of(&back).is_subset(&ids_of(&out)));
    }

    #[test]
    fn a_key_sampled_more_coarsely_is_refined_and_keeps_every_id() {
        // Old: 29 nodes 1/28 apart along x; the key: the same line with 21
        // nodes 0.05 apart. The key's branch is refined to take the old
        // nodes that spill over (8, within MAX_REFINED of its 19 inner
        // ones): every old id stays, in order, on the key's line. A key of
        // the same coarse sampling on that result gives the same count
        // again: a part keeps its node count from key to key. Old nodes
        // twice as dense (41) are more than the bound: the key takes half
        // again its inner nodes, not more.
        let along_x = |n: usize| {
            Skeleton::new(
                (0..n)
                    .map(|k| Point::new(k as f64 / (n - 1) as f64, 0.002, 0.0))
                    .collect(),
                (0..n - 1).map(|k| [k, k + 1]).collect(),
            )
        };
        let old = along_x(29);
        let key = line(21, 0.0);
        let mut next = 1000;
        let out = with_inherited_ids(&key, &old, 0.05, NEAR, &mut next);
        assert!(ids_of(&old).is_subset(&ids_of(&out)), "{:?}", out.ids);
        assert_eq!(out.len(), old.len());
        assert_eq!(out.topology(), key.topology());
        assert!(out
            .nodes
            .iter()
            .all(|p| p.y.abs() < 1e-12 && p.x <= 1.0 + 1e-12));
        let mut order: Vec<(f64, u64)> =
            out.nodes.iter().map(|p| p.x).zip(out.ids.clone()).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!(order.windows(2).all(|w| w[0].1 < w[1].1), "{order:?}");
        let again = with_inherited_ids(&key, &out, 0.05, NEAR, &mut next);
        assert_eq!(again.len(), old.len());
        assert_eq!(ids_of(&again), ids_of(&old));
        let far = with_inherited_ids(&key, &old, 0.05, FAR, &mut next);
        assert_eq!(ids_of(&far), ids_of(&old));
        let dense = with_inherited_ids(&key, &along_x(41), 0.05, FAR, &mut next);
        let inner = key.len() - 2;
        let most = (inner as f64 * MAX_REFINED).ceil() as usize;
        assert_eq!(dense.len(), key.len() + most);
    }

    #[test]
    fn where_a_key_has_fewer_nodes_the_oldest_ids_stay() {
        // Old: 41 nodes 0.025 apart along x, every other one an id given
        // long ago (below 100), the ones between younger (1000 and up,
        // lying nearer the key's line). The key: the same line with 21
        // nodes, refined by as many as MAX_REFINED allows (10): its 29
        // inner nodes take every old id and the oldest young ones, not
        // the youngest, in order along the line.
        let mut old = Skeleton::new(
            (0..41)
                .map(|k| {
                    Point::new(
                        0.025 * k as f64,
                        if k % 2 == 0 { 0.004 } else { 0.001 },
                        0.0,
                    )
                })
                .collect(),
            (0..40).map(|k| [k, k + 1]).collect(),
        );
        old.ids = (0..41u64)
            .map(|k| if k % 2 == 0 { k / 2 } else { 1000 + k })
            .collect();
        let key = line(21, 0.0);
        let mut next = 5000;
        let out = with_inherited_ids(&key, &old, 0.05, FAR, &mut next);
        let most = ((key.len() - 2) as f64 * MAX_REFINED).ceil() as u64;
        let kept: std::collections::HashSet<u64> =
            (0..21).chain((0..most).map(|k| 1001 + 2 * k)).collect();
        assert_eq!(ids_of(&out), kept, "{:?}", out.ids);
        let mut order: Vec<(f64, u64)> =
            out.nodes.iter().map(|p| p.x).zip(out.ids.clone()).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let old_x: std::collections::HashMap<u64, f64> = old
            .ids
            .iter()
            .copied()
            .zip(old.nodes.iter().map(|p| p.x))
            .collect();
        assert!(
            order.windows(2).all(|w| old_x[&w[0].1] < old_x[&w[1].1]),
            "{order:?}"
        );
    }

    #[test]
    fn a_branch_the_propagation_carried_off_keeps_its_ids_at_the_far_reach() {
        // Old: a line with a branch up from its middle, the branch's nodes
        // 0.07 off the key's branch (past the reach 0.03, within three
        // times it). At the near reach the branch's ids end; at the far
        // reaches the key's branch takes them, in their order along it,
        // and the line keeps its own.
        let branch = |dx: f64| {
            let mut s = line(21, 0.0);
            for k in 1..=8 {
                s.nodes.push(Point::new(0.5 + dx, 0.05 * k as f64, 0.0));
                let n = s.nodes.len() - 1;
                s.edges.push([if k == 1 { 10 } else { n - 1 }, n]);
            }
            s
        };
        let mut old = branch(0.07);
        old.ids = (0..old.len() as u64).collect();
        let key = branch(0.0);
        let old_branch: Vec<u64> = (21..29).collect();
        let mut next = 1000;
        let near = with_inherited_ids(&key, &old, 0.03, NEAR, &mut next);
        assert!(
            near.ids[21..].iter().all(|&id| id >= 1000),
            "{:?}",
            near.ids
        );
        let far = with_inherited_ids(&key, &old, 0.03, FAR, &mut next);
        assert_eq!(&far.ids[..21], &old.ids[..21], "the line's own ids");
        let carried: Vec<u64> = far.ids[21..]
            .iter()
            .copied()
            .filter(|&id| id < 1000)
            .collect();
        assert!(carried.len() >= 6, "{:?}", far.ids);
        assert!(
            carried.windows(2).all(|w| w[0] < w[1]),
            "in order: {carried:?}"
        );
        assert!(carried.iter().all(|id| old_branch.contains(id)));
    }

    #[test]
    fn a_part_a_key_lacks_takes_its_ids_back_when_a_later_key_shows_it() {
        // Forward: a line with a branch. Key 1 lacks the branch: its ids
        // are retired. Key 2 shows it again, with new ids: they are the
        // old ones again. After RETIRED_KEYS keys without it they are not.
        let mut forward = line(21, 0.0);
        for k in 1..=6 {
            forward.nodes.push(Point::new(0.5, 0.05 * k as f64, 0.0));
            let n = forward.nodes.len() - 1;
            forward.edges.push([if k == 1 { 10 } else { n - 1 }, n]);
        }
        forward.ids = (0..forward.len() as u64).collect();
        let branch: std::collections::HashSet<u64> = (21..27).collect();
        let mut retired = Retired::default();
        let mut next = 100;
        let mut key1 = with_inherited_ids(&line(21, 0.0), &forward, 0.03, NEAR, &mut next);
        retired.revive_and_retire(&mut key1, &forward, 0.03, 100);
        assert!(ids_of(&key1).is_disjoint(&branch));
        assert_eq!(retired.len(), 6);
        let first_new = next;
        let mut key2 = line(21, 0.0);
        for k in 1..=6 {
            key2.nodes
                .push(Point::new(0.5, 0.05 * k as f64 + 0.004, 0.0));
            let n = key2.nodes.len() - 1;
            key2.edges.push([if k == 1 { 10 } else { n - 1 }, n]);
        }
        let mut key2 = with_inherited_ids(&key2, &key1, 0.03, NEAR, &mut next);
        assert!(ids_of(&key2).is_disjoint(&branch));
        retired.revive_and_retire(&mut key2, &key1, 0.03, first_new);
        assert!(branch.is_subset(&ids_of(&key2)), "{:?}", key2.ids);
        assert!(retired.is_empty());
        // Looked for at the RETIRED_KEYS key frames after, then forgotten.
        let mut gone = Retired::default();
        let mut bare = key1.clone();
        gone.revive_and_retire(&mut bare, &forward, 0.03, 100);
        for _ in 0..RETIRED_KEYS {
            let mut same = key1.clone();
            gone.revive_and_retire(&mut same, &key1, 0.03, 100);
        }
        assert!(gone.is_empty());
    }

    #[test]
    fn a_retired_part_is_looked_for_where_the_skeleton_turned_it() {
        // A limb along x whose outer six nodes key 1 lacks; by key 2 the
        // limb has swung 90° about the origin and shows them again, with
        // new ids: they take the old ones back at the swung place (the
        // unturned offset would look for them 0.07–0.42 away).
        let mut forward = line(21, 0.0);
        for k in 1..=6 {
            forward
                .nodes
                .push(Point::new(1.0 + 0.05 * k as f64, 0.0, 0.0));
            let n = forward.nodes.len() - 1;
            forward.edges.push([n - 1, n]);
        }
        forward.ids = (0..forward.len() as u64).collect();
        let outer: std::collections::HashSet<u64> = (21..27).collect();
        let mut retired = Retired::default();
        let mut key1 = line(21, 0.0);
        retired.revive_and_retire(&mut key1, &forward, 0.03, 100);
        assert_eq!(retired.len(), 6);
        let turned = |s: &Skeleton| {
            let mut t = s.clone();
            for p in &mut t.nodes {
                *p = Point::new(-p.y, p.x, p.z);
            }
            t
        };
        let mut key2 = turned(&forward);
        key2.ids = (0..21).chain(200..206).collect();
        retired.revive_and_retire(&mut key2, &turned(&key1), 0.03, 200);
        assert!(outer.is_subset(&ids_of(&key2)), "{:?}", key2.ids);
        assert_eq!(&key2.ids[21..], &[21, 22, 23, 24, 25, 26]);
    }
}
