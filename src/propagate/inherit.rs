//! The ids a new key skeleton inherits from the propagated skeleton it
//! replaces: the key redrawn through the propagated nodes' places on its
//! curves, so a key frame moves the body's points and does not rename
//! them.
//!
//! A key skeleton is extracted afresh, with its own node spacing; matching
//! its nodes one to one with the propagated ones ([`inherit_ids`]) leaves a
//! propagated node without a partner wherever the propagation has bunched
//! nodes together (a limb it shrank), and that node's id ends at the key
//! frame. [`redrawn_with_ids`] instead puts a node of the key at the place
//! on its curves nearest to each propagated node: the key's curves, graph
//! and spacing, the propagated pass's ids.

use crate::geometry::kdtree::PointTree;
use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// Two nodes of a redrawn branch lie at least this many of the key's
/// median edge lengths apart along it: bunched places are pulled apart
/// that far, not to the full spacing, so ids move along a branch little.
pub const MIN_GAP: f64 = 0.6;

/// A gap along a redrawn branch longer than this many of the key's median
/// edge lengths is filled with new nodes about one such length apart.
pub const MAX_GAP: f64 = 1.5;

/// Curve samples a median edge length of the key: how finely a branch is
/// sampled to find the place nearest to a propagated node.
const SAMPLES_AN_EDGE: f64 = 4.0;

/// Gives `fresh` the ids of `old` where its nodes lie within `radius` of a
/// node of `old` (nearest first, each old id used once); the others get new
/// ids from `next`. Node by node, without moving any: what the endpoints
/// and junctions of a redrawn key take ([`redrawn_with_ids`]), and the
/// whole key when it cannot be redrawn.
pub fn inherit_ids(fresh: &mut Skeleton, old: &Skeleton, radius: f64, next: &mut u64) {
    let all = vec![true; fresh.len()];
    let ids = matched(fresh, &all, old, &vec![true; old.len()], radius);
    fresh.ids = ids
        .into_iter()
        .map(|id| id.unwrap_or_else(|| take(next)))
        .collect();
}

/// The next new id.
fn take(next: &mut u64) -> u64 {
    *next += 1;
    *next - 1
}

/// For each node of `fresh` with `want[i]`, the id of the node of `old`
/// (with `free[j]`) nearest to it within `radius`: pairs nearest first,
/// each node of either side in one pair at most.
fn matched(
    fresh: &Skeleton,
    want: &[bool],
    old: &Skeleton,
    free: &[bool],
    radius: f64,
) -> Vec<Option<u64>> {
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
    let mut ids = vec![None; fresh.len()];
    let mut used = vec![false; old.len()];
    for (_, i, j) in cand {
        if ids[i].is_none() && !used[j] {
            ids[i] = Some(old.ids[j]);
            used[j] = true;
        }
    }
    ids
}

/// The key skeleton `key` redrawn with the ids of `old` (the propagated
/// skeleton of the same frame), new ids from `next` for what only the key
/// has.
///
/// 1. The key's endpoints and junctions keep their places and take the ids
///    of `old`'s nodes within `radius`, nearest first ([`inherit_ids`]'s
///    matching): of the same kind (endpoint, junction) first, then of any.
/// 2. Every other node of `old` within `radius` of the key's curves is
///    placed at the nearest point of them, on one of the key's branches.
/// 3. Along each branch, the places keep their order and move apart as
///    little as brings them [`MIN_GAP`] of the key's median edge lengths
///    apart ([`spread`]); a branch takes as many as its length has room
///    for at one median edge length apart or as it has inner nodes, the
///    nearest to the curve first
///    (so a skeleton does not grow denser key after key); gaps longer than
///    [`MAX_GAP`] get new nodes.
/// 4. The new nodes take the ids of `old`'s nodes not carried over within
///    `radius`, nearest first; only what is left gets new ids.
///
/// The result has the key's curves (every node on them) and graph
/// (branch by branch); a node of `old` farther than `radius` from them (a
/// part the key does not show) is not carried over. A key without edges
/// is given ids node by node.
pub fn redrawn_with_ids(key: &Skeleton, old: &Skeleton, radius: f64, next: &mut u64) -> Skeleton {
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
        for (i, id) in matched(key, &want, old, &free, radius)
            .into_iter()
            .enumerate()
        {
            if let Some(id) = id {
                end_ids[i] = Some(id);
                old_used[old.ids.iter().position(|&x| x == id).expect("an old id")] = true;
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
    // 3. Each branch drawn through its places.
    let mut out = Skeleton::default();
    let first_new = *next;
    let mut index = vec![usize::MAX; key.len()];
    let node = |out: &mut Skeleton, p: Point, id: u64| {
        out.nodes.push(p);
        out.ids.push(id);
        out.nodes.len() - 1
    };
    for i in (0..key.len()).filter(|&i| is_end[i]) {
        let id = end_ids[i].unwrap_or_else(|| take(next));
        index[i] = node(&mut out, key.nodes[i], id);
    }
    for (c, curve) in curves.iter().enumerate() {
        let b = &branches[c];
        let mut cands = std::mem::take(&mut placed[c]);
        cands.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(a.1.total_cmp(&b.1))
                .then(a.2.cmp(&b.2))
        });
        // As many as the branch has room for at the key's median spacing,
        // or as it has inner nodes (so redrawing does not make a skeleton
        // denser key after key), the
        // nearest to the curve first, spread apart in their order along it.
        let gap = MIN_GAP * spacing;
        let fit = ((curve.length / spacing).round() as usize)
            .saturating_sub(1)
            .max(b.len().saturating_sub(2));
        cands.truncate(fit);
        cands.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
        let wanted: Vec<f64> = cands.iter().map(|c| c.1).collect();
        let kept: Vec<(f64, u64)> = spread(&wanted, gap, curve.length)
            .into_iter()
            .zip(cands.iter().map(|c| c.2))
            .collect();
        let mut prev = (0.0, index[b[0]]);
        let last = index[*b.last().expect("a branch has nodes")];
        let stops = kept
            .into_iter()
            .map(|(s, id)| (s, Some(id)))
            .chain(std::iter::once((curve.length, None)));
        for (s, id) in stops {
            let gap_len = s - prev.0;
            if gap_len > MAX_GAP * spacing {
                let parts = (gap_len / spacing).round().max(2.0) as usize;
                let from = prev.0;
                for k in 1..parts {
                    let t = from + gap_len * k as f64 / parts as f64;
                    let n = node(&mut out, curve.point(t), take(next));
                    out.edges.push([prev.1, n]);
                    prev = (t, n);
                }
            }
            let n = match id {
                Some(id) => node(&mut out, curve.point(s), id),
                None => last,
            };
            if n != prev.1 {
                out.edges.push([prev.1, n]);
            }
            prev = (s, n);
        }
    }
    // 4. The new nodes of the gaps take the ids left over, node by node.
    let carried: std::collections::HashSet<u64> = out
        .ids
        .iter()
        .copied()
        .filter(|&id| id < first_new)
        .collect();
    let new: Vec<bool> = out.ids.iter().map(|&id| id >= first_new).collect();
    let left: Vec<bool> = old.ids.iter().map(|id| !carried.contains(id)).collect();
    for (i, id) in matched(&out, &new, old, &left, radius)
        .into_iter()
        .enumerate()
    {
        if let Some(id) = id {
            out.ids[i] = id;
        }
    }
    // A branch of a single edge between two ends that are joined twice
    // (two parallel branches without inner nodes) would repeat an edge.
    let mut seen = std::collections::HashSet::new();
    out.edges
        .retain(|&[a, b]| a != b && seen.insert((a.min(b), a.max(b))));
    out
}

/// Places along a curve of length `length`: `wanted` (ascending) moved as
/// little as puts them `gap` apart and `gap` from either end, in the least
/// squares sense. With `y_i = x_i − (i + 1)·gap` the constraints become
/// `y` non-decreasing within `[0, length − (n + 1)·gap]`: the isotonic
/// regression of `wanted_i − (i + 1)·gap` (pool adjacent violators),
/// clamped to that range. Needs `(n + 1)·gap ≤ length`.
pub fn spread(wanted: &[f64], gap: f64, length: f64) -> Vec<f64> {
    let n = wanted.len();
    let hi = (length - (n as f64 + 1.0) * gap).max(0.0);
    // Blocks of pooled values: (mean, count).
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(n);
    for (i, &w) in wanted.iter().enumerate() {
        blocks.push((w - (i as f64 + 1.0) * gap, 1));
        while blocks.len() > 1 && blocks[blocks.len() - 2].0 > blocks[blocks.len() - 1].0 {
            let (m2, c2) = blocks.pop().expect("two blocks");
            let (m1, c1) = blocks.pop().expect("two blocks");
            blocks.push((
                (m1 * c1 as f64 + m2 * c2 as f64) / (c1 + c2) as f64,
                c1 + c2,
            ));
        }
    }
    let mut out = Vec::with_capacity(n);
    for (m, c) in blocks {
        for _ in 0..c {
            let i = out.len();
            out.push(m.clamp(0.0, hi) + (i as f64 + 1.0) * gap);
        }
    }
    out
}

/// Key frames a retired id is remembered for ([`Retired`]).
pub const RETIRED_KEYS: usize = 4;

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
    fn places_spread_apart_in_order_and_as_little_as_needed() {
        // Apart already: unchanged. Three bunched: pulled apart round
        // their mean. Pressed to an end: pushed in.
        assert_eq!(spread(&[1.0, 2.0, 3.0], 0.5, 5.0), vec![1.0, 2.0, 3.0]);
        let x = spread(&[2.0, 2.1, 2.2], 0.5, 5.0);
        for (a, b) in x.iter().zip([1.6, 2.1, 2.6]) {
            assert!((a - b).abs() < 1e-12, "{x:?}");
        }
        let x = spread(&[0.0, 0.1], 0.5, 5.0);
        assert!(
            (x[0] - 0.5).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12,
            "{x:?}"
        );
        let x = spread(&[4.9, 5.0], 0.5, 5.0);
        assert!(
            (x[0] - 4.0).abs() < 1e-12 && (x[1] - 4.5).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn ids_bunched_on_a_shrunken_tip_keep_every_one() {
        // The old skeleton: 20 nodes 0.05 apart, then 10 bunched 0.01
        // apart at its tip (tracking shrank it). The key: the same line,
        // its tip 0.45 longer, 31 nodes 0.05 apart. Node by node the
        // bunched ids compete for a few key nodes and most end; redrawn,
        // every old id stays, in order along the curve, every node on the
        // key's curve.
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
        let out = redrawn_with_ids(&key, &old, 0.05, &mut next);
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
        // Denser than the key only where the bunched ids were pulled
        // apart to MIN_GAP key spacings, not beyond.
        let most = (key.len() as f64 / MIN_GAP).ceil() as usize;
        assert!(out.len() <= most, "{} nodes", out.len());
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
        let out = redrawn_with_ids(&key, &old, 0.03, &mut next);
        assert_eq!(out.topology(), key.topology());
        assert!(ids_of(&old).is_subset(&ids_of(&out)));
        let new = out.ids.iter().filter(|&&id| id >= 1000).count();
        assert!((7..=9).contains(&new), "{new} new");
        // The new branch is filled at the old spacing (0.05).
        for &[a, b] in &out.edges {
            let l = (out.nodes[a] - out.nodes[b]).norm();
            assert!(l <= 0.05 * MAX_GAP, "an edge of {l}");
        }
        let back = redrawn_with_ids(&old, &out, 0.03, &mut next);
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
        let mut key1 = redrawn_with_ids(&line(21, 0.0), &forward, 0.03, &mut next);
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
        let mut key2 = redrawn_with_ids(&key2, &key1, 0.03, &mut next);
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
