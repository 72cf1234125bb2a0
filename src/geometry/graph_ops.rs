//! Graph clean-up operations on skeletons.

use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// Removes endpoint branches (chains from a degree-1 node to a junction)
/// shorter than `min_length` (input units), one round, then drops nodes left
/// isolated and the degree-2 structure stays as it is. A component that is a
/// single chain is never removed.
pub fn prune_spurs(s: &Skeleton, min_length: f64) -> Skeleton {
    prune_spurs_beyond(s, min_length, |_| 0.0)
}

/// [`prune_spurs`] where a spur must reach `min_length` beyond
/// `allowance(junction)` — for instance the radius of the part the junction
/// sits in: a spur that does not leave a thick body is a bump, not a limb.
pub fn prune_spurs_beyond(
    s: &Skeleton,
    min_length: f64,
    allowance: impl Fn(usize) -> f64,
) -> Skeleton {
    let deg = s.degrees();
    prune_spurs_where(s, |b, len| {
        let junction = if deg[b[0]] >= 3 { b[0] } else { b[b.len() - 1] };
        len < min_length + allowance(junction)
    })
}

/// One round of pruning like [`prune_spurs_beyond`], with `allowance(k)`
/// the depth of node `k` (its distance to the surface) and at most the
/// shortest spur of each junction (call it until nothing changes), that
/// also prunes
/// - a spur whose tip is no farther than `min_length + depth(junction)`
///   from its junction in a straight line: a branch that winds about inside
///   a thick part without leaving it is a bump however long its path;
/// - a spur shorter than twice that whose tip lies in the tube round
///   another branch (within `depth(k) + min_length / 4` of one of its nodes
///   `k`): a second, parallel line through a part that already has one.
pub fn prune_bumps(s: &Skeleton, min_length: f64, depth: impl Fn(usize) -> f64) -> Skeleton {
    let deg = s.degrees();
    let tree = crate::geometry::kdtree::PointTree::new(&s.nodes);
    let prune = |b: &[usize], len: f64| {
        let (first, last) = (b[0], b[b.len() - 1]);
        let (junction, tip) = if deg[first] >= 3 {
            (first, last)
        } else {
            (last, first)
        };
        let reach = min_length + depth(junction);
        if len < reach || (s.nodes[tip] - s.nodes[junction]).norm() < reach {
            return true;
        }
        if len >= 2.0 * reach {
            return false;
        }
        let mut inside = false;
        let r = 0.25 * min_length;
        tree.within(&s.nodes[tip], 2.0 * reach, |k, d2| {
            if !inside && !b.contains(&k) && d2.sqrt() <= depth(k) + r {
                inside = true;
            }
        });
        inside
    };
    prune_spurs_if(s, prune)
}

/// Removes endpoint branches (chains from an endpoint to a junction, node
/// indices of `s` in either direction) for which `prune(branch, length)`
/// holds (length in input units): one round, at most the shortest such
/// branch of each junction; junctions stay, the kept nodes keep their
/// order and ids (indices compacted); see [`prune_spurs`].
pub(crate) fn prune_spurs_if(s: &Skeleton, prune: impl Fn(&[usize], f64) -> bool) -> Skeleton {
    prune_spurs_at_most(s, prune, true)
}

/// Removes the endpoint branches (endpoint to junction) for which
/// `prune(branch, length)` holds, one round; see [`prune_spurs`].
fn prune_spurs_where(s: &Skeleton, prune: impl Fn(&[usize], f64) -> bool) -> Skeleton {
    prune_spurs_at_most(s, prune, false)
}

/// Removes endpoint branches for which `prune(branch, length)` holds, one
/// round; with `one_per_junction` only the shortest such branch at each
/// junction, so that two short branches meeting at a spurious fork (a
/// limb's end with a bump beside it) do not both go: once the bump is
/// gone, the limb's end is one longer branch again.
fn prune_spurs_at_most(
    s: &Skeleton,
    prune: impl Fn(&[usize], f64) -> bool,
    one_per_junction: bool,
) -> Skeleton {
    let deg = s.degrees();
    let mut drop_node = vec![false; s.len()];
    let mut drop_edge = std::collections::HashSet::new();
    let mut chosen: std::collections::BTreeMap<usize, (f64, Vec<usize>)> =
        std::collections::BTreeMap::new();
    let mut all = Vec::new();
    for b in s.branches() {
        let (first, last) = (b[0], *b.last().unwrap());
        let end_to_junction =
            (deg[first] == 1 && deg[last] >= 3) || (deg[last] == 1 && deg[first] >= 3);
        if !end_to_junction {
            continue;
        }
        let len = s.path_length(&b);
        if !prune(&b, len) {
            continue;
        }
        if one_per_junction {
            let junction = if deg[first] >= 3 { first } else { last };
            let better = chosen.get(&junction).is_none_or(|(l, _)| len < *l);
            if better {
                chosen.insert(junction, (len, b));
            }
        } else {
            all.push(b);
        }
    }
    all.extend(chosen.into_values().map(|(_, b)| b));
    for b in all {
        for w in b.windows(2) {
            drop_edge.insert((w[0].min(w[1]), w[0].max(w[1])));
        }
        for &n in &b {
            if deg[n] < 3 {
                drop_node[n] = true;
            }
        }
    }
    let keep: Vec<usize> = (0..s.len()).filter(|&i| !drop_node[i]).collect();
    let mut remap = vec![usize::MAX; s.len()];
    for (k, &i) in keep.iter().enumerate() {
        remap[i] = k;
    }
    Skeleton {
        nodes: keep.iter().map(|&i| s.nodes[i]).collect(),
        ids: keep.iter().map(|&i| s.ids[i]).collect(),
        edges: s
            .edges
            .iter()
            .filter(|&&[a, b]| !drop_edge.contains(&(a.min(b), a.max(b))))
            .map(|&[a, b]| [remap[a], remap[b]])
            .collect(),
    }
}

/// The skeleton restricted to the nodes with `keep[i]`, with the edges
/// between them; ids follow their nodes.
pub fn keep_nodes(s: &Skeleton, keep: &[bool]) -> Skeleton {
    let mut remap = vec![usize::MAX; s.len()];
    let mut out = Skeleton::default();
    for i in (0..s.len()).filter(|&i| keep[i]) {
        remap[i] = out.nodes.len();
        out.nodes.push(s.nodes[i]);
        out.ids.push(s.ids[i]);
    }
    out.edges = s
        .edges
        .iter()
        .filter(|&&[a, b]| keep[a] && keep[b])
        .map(|&[a, b]| [remap[a], remap[b]])
        .collect();
    out
}

/// Laplacian smoothing of the chain nodes (degree 2): `iterations` times,
/// each moves a node by `lambda` towards the mean of its two neighbours.
/// Endpoints and junctions stay.
pub fn smooth(s: &Skeleton, lambda: f64, iterations: usize) -> Skeleton {
    let adj = s.adjacency();
    let mut out = s.clone();
    for _ in 0..iterations {
        let prev = out.nodes.clone();
        for (i, nb) in adj.iter().enumerate() {
            if nb.len() == 2 {
                let mean = nalgebra::center(&prev[nb[0]], &prev[nb[1]]);
                out.nodes[i] = prev[i] + (mean - prev[i]) * lambda;
            }
        }
    }
    out
}

/// Resamples every branch to nodes about `spacing` apart along its length
/// (at least one edge a branch); endpoints and junctions are kept where
/// they are. Ids are renumbered `0..n`.
pub fn resample(s: &Skeleton, spacing: f64) -> Skeleton {
    let deg = s.degrees();
    let mut out = Skeleton::default();
    let mut keep = vec![usize::MAX; s.len()];
    let node = |out: &mut Skeleton, keep: &mut Vec<usize>, i: usize| -> usize {
        if keep[i] == usize::MAX {
            keep[i] = out.nodes.len();
            out.nodes.push(s.nodes[i]);
        }
        keep[i]
    };
    for (i, &d) in deg.iter().enumerate() {
        if d != 2 {
            node(&mut out, &mut keep, i);
        }
    }
    for b in s.branches() {
        let pts: Vec<Point> = b.iter().map(|&i| s.nodes[i]).collect();
        let len: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        let total: f64 = len.iter().sum();
        let segments = ((total / spacing).round() as usize).max(1);
        let closed = b.first() == b.last();
        let first = if closed {
            node(&mut out, &mut keep, b[0])
        } else {
            keep[b[0]]
        };
        let last = keep[*b.last().unwrap()];
        let mut prev = first;
        let (mut k, mut acc) = (0usize, 0.0);
        for step in 1..segments {
            let target = total * step as f64 / segments as f64;
            while k < len.len() - 1 && acc + len[k] < target {
                acc += len[k];
                k += 1;
            }
            let u = if len[k] > 0.0 {
                ((target - acc) / len[k]).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let idx = out.nodes.len();
            out.nodes.push(pts[k] + (pts[k + 1] - pts[k]) * u);
            out.edges.push([prev, idx]);
            prev = idx;
        }
        if prev != last {
            out.edges.push([prev, last]);
        }
    }
    out.ids = (0..out.nodes.len() as u64).collect();
    out
}

/// The minimum spanning forest of `s` (edges by `cost(k)` of edge
/// `s.edges[k]`, cheapest first; ties by length, then index) plus the loops
/// worth keeping: an edge the forest left out is added back, cheapest
/// first, when the graph so far reaches its ends only the long way round —
/// farther than `min_cycle` — and the cycle it closes (node indices in
/// order) passes `keep(cycle)`. A handle's loop comes back; the little
/// cycles of a noisy graph do not, nor the loop two touching parts make.
pub fn spanning_forest_with_loops(
    s: &Skeleton,
    cost: &dyn Fn(usize) -> f64,
    min_cycle: f64,
    keep: &dyn Fn(&[usize]) -> bool,
) -> Skeleton {
    let n = s.len();
    let len = |&[a, b]: &[usize; 2]| (s.nodes[a] - s.nodes[b]).norm();
    let mut order: Vec<(f64, [usize; 2])> = s
        .edges
        .iter()
        .enumerate()
        .map(|(k, &[a, b])| (cost(k), [a.min(b), a.max(b)]))
        .collect();
    order.sort_by(|x, y| {
        x.0.total_cmp(&y.0)
            .then(len(&x.1).total_cmp(&len(&y.1)))
            .then(x.1.cmp(&y.1))
    });
    order.dedup_by(|x, y| x.1 == y.1);
    let order: Vec<[usize; 2]> = order.into_iter().map(|(_, e)| e).collect();
    let mut uf = crate::types::skeleton::UnionFind::new(n);
    let mut edges = Vec::new();
    let mut left = Vec::new();
    for e in order {
        if uf.union(e[0], e[1]) {
            edges.push(e);
        } else {
            left.push(e);
        }
    }
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in &edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    for [a, b] in left {
        let limit = min_cycle;
        let Some(path) = shortest_path(&s.nodes, &adj, a, b, f64::INFINITY) else {
            continue;
        };
        let path_len = s.path_length(&path);
        if path_len <= limit || !keep(&path) {
            continue;
        }
        adj[a].push(b);
        adj[b].push(a);
        edges.push([a, b]);
    }
    Skeleton {
        nodes: s.nodes.clone(),
        edges,
        ids: s.ids.clone(),
    }
}

/// Merges the junctions (degree ≥ 3) that a branch shorter than
/// `factor × max(depth)` of its two ends joins — two forks of one thick
/// part: the branch goes, and the group of junctions becomes one node at
/// its deepest member. Shortest branches first, and a group never spreads
/// farther than `factor` times its deepest member's depth from it: the
/// forks of one thick part are one, but a spine whose forks follow each
/// other a little apart (shoulders, hips) is not drawn into one star.
/// `depth[k]` is node `k`'s distance to the surface.
pub fn merge_junctions(s: &Skeleton, depth: &[f64], factor: f64) -> Skeleton {
    let deg = s.degrees();
    let n = s.len();
    let mut uf = crate::types::skeleton::UnionFind::new(n);
    let mut gone = vec![false; n];
    let mut merged = false;
    let mut joining: Vec<(f64, Vec<usize>)> = s
        .branches()
        .into_iter()
        .filter(|b| {
            let (a, z) = (b[0], *b.last().unwrap());
            a != z && deg[a] >= 3 && deg[z] >= 3
        })
        .map(|b| (s.path_length(&b), b))
        .collect();
    joining.sort_by(|x, y| x.0.total_cmp(&y.0).then_with(|| x.1.cmp(&y.1)));
    // Each group's junctions, by its union-find root.
    let mut members: Vec<Vec<usize>> = (0..n).map(|k| vec![k]).collect();
    for (len, b) in joining {
        let (a, z) = (b[0], *b.last().unwrap());
        let (ra, rz) = (uf.find(a), uf.find(z));
        if ra == rz || len >= factor * depth[a].max(depth[z]) {
            continue;
        }
        let group: Vec<usize> = members[ra].iter().chain(&members[rz]).copied().collect();
        let deepest = *group
            .iter()
            .max_by(|&&x, &&y| depth[x].total_cmp(&depth[y]).then(y.cmp(&x)))
            .unwrap();
        let reach = factor * depth[deepest];
        if group
            .iter()
            .any(|&k| (s.nodes[k] - s.nodes[deepest]).norm() > reach)
        {
            continue;
        }
        uf.union(a, z);
        let r = uf.find(a);
        members[ra].clear();
        members[rz].clear();
        members[r] = group;
        merged = true;
        for &k in &b[1..b.len() - 1] {
            gone[k] = true;
        }
    }
    if !merged {
        return s.clone();
    }
    // Deepest member of every group.
    let mut rep: Vec<usize> = (0..n).collect();
    let mut best = vec![usize::MAX; n];
    for k in 0..n {
        let r = uf.find(k);
        if best[r] == usize::MAX || depth[k] > depth[best[r]] {
            best[r] = k;
        }
    }
    for (k, rk) in rep.iter_mut().enumerate() {
        *rk = best[uf.find(k)];
    }
    let mut out = Skeleton::default();
    let mut index = vec![usize::MAX; n];
    for k in 0..n {
        if !gone[k] && rep[k] == k {
            index[k] = out.nodes.len();
            out.nodes.push(s.nodes[k]);
            out.ids.push(s.ids[k]);
        }
    }
    let mut seen = std::collections::HashSet::new();
    for &[a, b] in &s.edges {
        if gone[a] || gone[b] {
            continue;
        }
        let (x, y) = (index[rep[a]], index[rep[b]]);
        if x != y && seen.insert((x.min(y), x.max(y))) {
            out.edges.push([x, y]);
        }
    }
    out
}

/// The nodes of a shortest path from `a` to `b` (both included) no longer
/// than `limit`, by Dijkstra over `adj` with Euclidean edge lengths.
pub fn shortest_path(
    nodes: &[Point],
    adj: &[Vec<usize>],
    a: usize,
    b: usize,
    limit: f64,
) -> Option<Vec<usize>> {
    crate::geometry::dijkstra::dijkstra(&[a], limit, Some(b), |u, visit| {
        for &v in &adj[u] {
            visit(v, (nodes[u] - nodes[v]).norm());
        }
    })
    .path_to(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Point;

    #[test]
    fn short_spur_goes_long_branches_stay() {
        let p = |x: f64, y: f64| Point::new(x, y, 0.0);
        // A T: long bar 0-1-2, short spur at 1 to 3, long stem 1-4.
        let s = Skeleton::new(
            vec![
                p(-1.0, 0.0),
                p(0.0, 0.0),
                p(1.0, 0.0),
                p(0.0, 0.1),
                p(0.0, -1.0),
            ],
            vec![[0, 1], [1, 2], [1, 3], [1, 4]],
        );
        let out = prune_spurs(&s, 0.5);
        assert_eq!(out.len(), 4);
        assert_eq!(out.edges.len(), 3);
        assert!(out.validate().is_ok());
    }

    #[test]
    fn resample_keeps_topology_and_spacing() {
        let p = |x: f64, y: f64| Point::new(x, y, 0.0);
        let s = Skeleton::new(
            vec![p(-1.0, 0.0), p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0)],
            vec![[0, 1], [1, 2], [1, 3]],
        );
        let r = resample(&s, 0.1);
        assert!(r.validate().is_ok());
        assert_eq!(r.topology(), s.topology());
        assert_eq!(r.len(), 31);
        assert!((r.length() - 3.0).abs() < 1e-9);
        let ring = Skeleton::new(
            vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)],
            vec![[0, 1], [1, 2], [2, 3], [3, 0]],
        );
        let r = resample(&ring, 0.5);
        assert_eq!(r.topology().loops, 1);
        assert_eq!(r.len(), 8);
    }

    /// A spine with three forks 0.6 apart, each with a side branch, in a
    /// part 0.5 deep (merged within 1.5 × 0.5 = 0.75): two forks near
    /// each other are one, but the group does not reach 1.2 down the spine
    /// to take the third.
    #[test]
    fn merged_forks_stay_within_their_depth() {
        let p = |x: f64, y: f64| Point::new(x, y, 0.0);
        let s = Skeleton::new(
            vec![
                p(-1.0, 0.0),
                p(0.0, 0.0),
                p(0.6, 0.0),
                p(1.2, 0.0),
                p(2.2, 0.0),
                p(0.0, 1.0),
                p(0.6, 1.0),
                p(1.2, 1.0),
            ],
            vec![[0, 1], [1, 2], [2, 3], [3, 4], [1, 5], [2, 6], [3, 7]],
        );
        let depth = vec![0.5; s.len()];
        let out = merge_junctions(&s, &depth, 1.5);
        assert!(out.validate().is_ok());
        let t = out.topology();
        assert_eq!((t.junctions, t.endpoints, t.loops), (2, 5, 0), "{t:?}");
    }
}
