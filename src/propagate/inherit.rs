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

/// The key skeleton `key` with the ids of `old` (the propagated skeleton
/// of the same frame), new ids from `next` for what only the key has.
///
/// 1. The key's endpoints and junctions take the ids of `old`'s nodes
///    within `radius`, nearest first ([`inherit_ids`]'s matching): of the
///    same kind (endpoint, junction) first, then of any.
/// 2. Every other node of `old` within `radius` of the key's curves finds
///    its place there: the nearest point, on one of the key's branches.
/// 3. Each branch's inner nodes take the ids of the places on it, as many
///    as it has nodes (the nearest to the curve first), in their order
///    along it ([`in_order`]).
/// 4. The nodes left take the ids of `old`'s nodes not carried over within
///    `radius`, nearest first; only what is left gets new ids.
///
/// Nodes, edges and curves are the key's; a node of `old` farther than
/// `radius` from the key's curves (a part the key does not show) is not
/// carried over. A key without edges is given ids node by node.
pub fn with_inherited_ids(key: &Skeleton, old: &Skeleton, radius: f64, next: &mut u64) -> Skeleton {
    let spacing = median_edge(key);
    if old.is_empty() || spacing <= 0.0 || radius <= 0.0 {
        let mut k = key.clone();
        inherit_ids(&mut k, old, radius, next);
        return k;
    }
    let branches = key.branches();
    let (key_deg, old_deg) = (key.degrees(), old.degrees());
    // 1. The branches' ends: endpoints, junctions, and where a closed
    // cycle of degree-2 nodes starts.
    let mut is_end: Vec<bool> = key_deg.iter().map(|&d| d != 2).collect();
    for b in branches.iter().filter(|b| b.first() == b.last()) {
        is_end[b[0]] = true;
    }
    let kind = |d: usize| d.min(3);
    let mut end_ids: Vec<Option<u64>> = vec![None; key.len()];
    let mut old_used = vec![false; old.len()];
    // Endpoints, junctions, cycle starts and isolated nodes with their
    // own kind; then whatever is left with any node.
    for class in [Some(1), Some(3), Some(2), Some(0), None] {
        let want: Vec<bool> = (0..key.len())
            .map(|i| {
                is_end[i] && end_ids[i].is_none() && class.is_none_or(|c| kind(key_deg[i]) == c)
            })
            .collect();
        let free: Vec<bool> = (0..old.len())
            .map(|j| !old_used[j] && class.is_none_or(|c| c == 2 || kind(old_deg[j]) == c))
            .collect();
        for (i, partner) in matched(key, &want, old, &free, radius)
            .into_iter()
            .enumerate()
        {
            if let Some(j) = partner {
                end_ids[i] = Some(old.ids[j]);
                old_used[j] = true;
            }
        }
    }
    // 2. The other old nodes' places on the branches.
    let step = spacing / SAMPLES_AN_EDGE;
    let curves: Vec<Curve> = branches.iter().map(|b| Curve::new(key, b)).collect();
    let mut samples: Vec<Point> = Vec::new();
    let mut at: Vec<(usize, f64)> = Vec::new();
    for (c, curve) in curves.iter().enumerate() {
        let n = ((curve.length / step).ceil() as usize).max(1);
        for k in 0..=n {
            let s = curve.length * k as f64 / n as f64;
            samples.push(curve.point(s));
            at.push((c, s));
        }
    }
    let tree = PointTree::new(&samples);
    let mut placed: Vec<Vec<(f64, f64, u64)>> = vec![Vec::new(); curves.len()];
    for (j, p) in old.nodes.iter().enumerate().filter(|(j, _)| !old_used[*j]) {
        if let Some((k, d)) = tree.nearest(p).filter(|&(_, d)| d <= radius) {
            let (c, s) = at[k];
            placed[c].push((d, s, old.ids[j]));
        }
    }
    // 3. Each branch's inner nodes take the places' ids in order.
    let first_new = *next;
    let mut ids: Vec<Option<u64>> = end_ids;
    for (c, curve) in curves.iter().enumerate() {
        let b = &branches[c];
        let inner = &b[1..b.len() - 1];
        let mut cands = std::mem::take(&mut placed[c]);
        cands.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(a.1.total_cmp(&b.1))
                .then(a.2.cmp(&b.2))
        });
        cands.truncate(inner.len());
        cands.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
        let wanted: Vec<f64> = cands.iter().map(|c| c.1).collect();
        let slots = &curve.at[1..curve.at.len() - 1];
        for (k, slot) in in_order(&wanted, slots).into_iter().enumerate() {
            ids[inner[slot]] = Some(cands[k].2);
        }
    }
    let mut out = key.clone();
    out.ids = ids
        .into_iter()
        .map(|id| id.unwrap_or_else(|| take(next)))
        .collect();
    // 4. The nodes left with new ids take the ids left over, node by node.
    let carried: std::collections::HashSet<u64> = out
        .ids
        .iter()
        .copied()
        .filter(|&id| id < first_new)
        .collect();
    let new: Vec<bool> = out.ids.iter().map(|&id| id >= first_new).collect();
    let left: Vec<bool> = old.ids.iter().map(|id| !carried.contains(id)).collect();
    for (i, partner) in matched(&out, &new, old, &left, radius)
        .into_iter()
        .enumerate()
    {
        if let Some(j) = partner {
            out.ids[i] = old.ids[j];
        }
    }
    out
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
/// from an anchor node that does not turn with the part.
pub const REVIVE_REACH: f64 = 2.0;

/// Ids a key frame retired, looked for at the [`RETIRED_KEYS`] key frames
/// after it, so
/// that a part one key skeleton lacks and a later one shows again (an ear,
/// a tail the extractor finds in every other key) takes its old ids back
/// instead of new ones. Each is remembered by the id of the nearest node
/// that lived on (its anchor) and its offset from it, which is where it
/// is looked for again. Skeleton-sized: at most the ids of
/// [`RETIRED_KEYS`] key frames.
#[derive(Debug, Clone, Default)]
pub struct Retired {
    entries: Vec<RetiredId>,
}

#[derive(Debug, Clone)]
struct RetiredId {
    id: u64,
    anchor: u64,
    offset: crate::types::Vector,
    keys_left: usize,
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
            .filter_map(|(e, r)| at.get(&r.anchor).map(|p| (e, p + r.offset)))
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
        for (j, p) in forward.nodes.iter().enumerate() {
            if kept.contains(&forward.ids[j]) {
                continue;
            }
            if let Some((a, _)) = tree.nearest(p) {
                let anchor = alive[a];
                self.entries.push(RetiredId {
                    id: forward.ids[j],
                    anchor: forward.ids[anchor],
                    offset: p - forward.nodes[anchor],
                    keys_left: RETIRED_KEYS,
                });
            }
        }
    }
}

/// The median edge length of `s` (0 without edges).
fn median_edge(s: &Skeleton) -> f64 {
    let mut len: Vec<f64> = s
        .edges
        .iter()
        .map(|&[a, b]| (s.nodes[a] - s.nodes[b]).norm())
        .collect();
    if len.is_empty() {
        return 0.0;
    }
    len.sort_by(f64::total_cmp);
    len[len.len() / 2]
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
        let out = with_inherited_ids(&key, &old, 0.05, &mut next);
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
        let out = with_inherited_ids(&key, &old, 0.03, &mut next);
        assert_eq!(out.topology(), key.topology());
        assert!(ids_of(&old).is_subset(&ids_of(&out)));
        let new = out.ids.iter().filter(|&&id| id >= 1000).count();
        assert!((7..=9).contains(&new), "{new} new");
        assert_eq!((&out.nodes, &out.edges), (&key.nodes, &key.edges));
        let back = with_inherited_ids(&old, &out, 0.03, &mut next);
        assert_eq!(back.topology(), old.topology());
        assert_eq!(back.len(), old.len());
        assert!(ids_of(&back).is_subset(&ids_of(&out)));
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
        let mut key1 = with_inherited_ids(&line(21, 0.0), &forward, 0.03, &mut next);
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
        let mut key2 = with_inherited_ids(&key2, &key1, 0.03, &mut next);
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
}
