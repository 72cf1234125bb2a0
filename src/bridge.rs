//! Joining traced branches into one skeleton graph through the samples
//! left between them (Huang et al. 2013's bridge points), keeping the
//! loops the shape has and not inventing others.

use crate::geodesic::Ordered;
use crate::neighbors::PointTree;
use crate::skeleton::{Skeleton, UnionFind};
use crate::Point;

/// The branches and bridge points a contraction produced.
#[derive(Debug, Clone, Default)]
pub struct Pieces {
    /// Sample positions.
    pub points: Vec<Point>,
    /// Branches: chains of indices into `points`.
    pub chains: Vec<Vec<usize>>,
}

/// Links the pieces into a graph (input units for the radii):
/// 1. the chain edges;
/// 2. a spanning forest over the chains and bridge points (every sample
///    not in a chain) from the links shorter than `link_radius`, shortest
///    first, each link touching a chain end or a bridge point (never two
///    chain interiors);
/// 3. loop closing: a chain end whose nearest sample ahead of it within
///    `close_radius` is connected to it only the long way round (more than
///    `4 ×` the gap along the graph) gets that link too — a handle's cycle;
/// 4. bridge points left dangling are dropped, and what is still apart is
///    joined by the shortest links between components, largest first.
///
/// Every link must pass `valid(a, b)` (for instance: the two samples are
/// near each other along the surface, so the link does not jump between
/// separate limbs); step 4 falls back to invalid links only when no valid
/// one joins a component.
pub fn connect(p: &Pieces, link_radius: f64, close_radius: f64, valid: &dyn Fn(usize, usize) -> bool) -> Skeleton {
    let n = p.points.len();
    let mut in_chain = vec![false; n];
    let mut is_end = vec![false; n];
    let mut edges: Vec<[usize; 2]> = Vec::new();
    for c in &p.chains {
        for &i in c {
            in_chain[i] = true;
        }
        if let (Some(&a), Some(&b)) = (c.first(), c.last()) {
            is_end[a] = true;
            is_end[b] = true;
        }
        edges.extend(c.windows(2).map(|w| [w[0], w[1]]));
    }
    let connector = |i: usize| is_end[i] || !in_chain[i];
    let tree = PointTree::new(&p.points);
    let mut uf = UnionFind::new(n);
    for &[a, b] in &edges {
        uf.union(a, b);
    }
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for i in (0..n).filter(|&i| connector(i)) {
        tree.within(&p.points[i], link_radius, |j, d2| {
            if j != i && (!connector(j) || j > i) {
                cand.push((d2, i.min(j), i.max(j)));
            }
        });
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    cand.dedup_by(|a, b| a.1 == b.1 && a.2 == b.2);
    for &(_, a, b) in &cand {
        if uf.find(a) != uf.find(b) && valid(a, b) {
            uf.union(a, b);
            edges.push([a, b]);
        }
    }
    close_loops(p, &tree, &mut edges, close_radius, valid);
    let alive = dangling_bridges_removed(n, &edges, &in_chain);
    join_components(&p.points, &mut edges, &alive, valid);
    crate::graph::keep_nodes(&Skeleton::new(p.points.clone(), edges), &alive)
}

/// Adds, for every chain end, the link to its nearest sample within
/// `radius` ahead of it (within 45° of the chain's outward direction) when
/// the graph can only reach that sample the long way round.
fn close_loops(p: &Pieces, tree: &PointTree, edges: &mut Vec<[usize; 2]>, radius: f64, valid: &dyn Fn(usize, usize) -> bool) {
    let n = p.points.len();
    let ends = p.chains.iter().filter(|c| c.len() >= 2).flat_map(|c| {
        let back = 3.min(c.len() - 1);
        [(c[0], c[back]), (c[c.len() - 1], c[c.len() - 1 - back])]
    });
    for (e, behind) in ends {
        let adj = adjacency(n, edges);
        let out = (p.points[e] - p.points[behind]).normalize();
        let mut best: Option<(f64, usize)> = None;
        tree.within(&p.points[e], radius, |j, d2| {
            let ahead = (p.points[j] - p.points[e]).dot(&out) >= std::f64::consts::FRAC_1_SQRT_2 * d2.sqrt();
            if j != e && ahead && !adj[e].contains(&j) && best.is_none_or(|(bd, bj)| d2 < bd || (d2 == bd && j < bj)) {
                best = Some((d2, j));
            }
        });
        let Some((d2, j)) = best else { continue };
        let gap = d2.sqrt();
        match graph_distance(&p.points, &adj, e, j, 4.0 * gap) {
            Some(_) => {}
            None if reachable(&adj, e, j) && valid(e, j) => edges.push([e, j]),
            None => {}
        }
    }
}

fn adjacency(n: usize, edges: &[[usize; 2]]) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    adj
}

/// Length of the shortest path from `a` to `b` if it is at most `limit`.
fn graph_distance(points: &[Point], adj: &[Vec<usize>], a: usize, b: usize, limit: f64) -> Option<f64> {
    use std::cmp::Reverse;
    let mut dist = std::collections::HashMap::new();
    let mut heap = std::collections::BinaryHeap::new();
    dist.insert(a, 0.0f64);
    heap.push((Reverse(Ordered(0.0)), a));
    while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
        if u == b {
            return Some(d);
        }
        if d > dist[&u] {
            continue;
        }
        for &v in &adj[u] {
            let nd = d + (points[u] - points[v]).norm();
            if nd <= limit && dist.get(&v).is_none_or(|&old| nd < old) {
                dist.insert(v, nd);
                heap.push((Reverse(Ordered(nd)), v));
            }
        }
    }
    None
}

fn reachable(adj: &[Vec<usize>], a: usize, b: usize) -> bool {
    let mut seen = vec![false; adj.len()];
    let mut stack = vec![a];
    seen[a] = true;
    while let Some(u) = stack.pop() {
        if u == b {
            return true;
        }
        for &v in &adj[u] {
            if !seen[v] {
                seen[v] = true;
                stack.push(v);
            }
        }
    }
    false
}

/// Which nodes stay once bridge points (not in a chain) of degree ≤ 1 are
/// removed, repeatedly, and isolated nodes too.
fn dangling_bridges_removed(n: usize, edges: &[[usize; 2]], in_chain: &[bool]) -> Vec<bool> {
    let mut alive = vec![true; n];
    let mut deg = vec![0usize; n];
    for &[a, b] in edges {
        deg[a] += 1;
        deg[b] += 1;
    }
    let adj = adjacency(n, edges);
    let mut stack: Vec<usize> = (0..n).filter(|&i| !in_chain[i] && deg[i] <= 1).collect();
    while let Some(u) = stack.pop() {
        if !alive[u] {
            continue;
        }
        alive[u] = false;
        for &v in &adj[u] {
            if alive[v] {
                deg[v] -= 1;
                if !in_chain[v] && deg[v] <= 1 {
                    stack.push(v);
                }
            }
        }
    }
    for i in 0..n {
        if deg[i] == 0 {
            alive[i] = false;
        }
    }
    alive
}

/// Joins the components of the `alive` nodes one by one: repeatedly the
/// shortest valid link between the largest component (by length) and any
/// other; the shortest link of all when no valid one exists.
fn join_components(points: &[Point], edges: &mut Vec<[usize; 2]>, alive: &[bool], valid: &dyn Fn(usize, usize) -> bool) {
    let n = points.len();
    loop {
        let mut uf = UnionFind::new(n);
        for &[a, b] in edges.iter() {
            uf.union(a, b);
        }
        let roots: Vec<usize> = (0..n).map(|i| uf.find(i)).collect();
        let mut length = vec![0.0; n];
        for &[a, b] in edges.iter() {
            if alive[a] && alive[b] {
                length[roots[a]] += (points[a] - points[b]).norm();
            }
        }
        let mut comps: Vec<usize> = (0..n).filter(|&i| alive[i] && roots[i] == i).collect();
        if comps.len() <= 1 {
            return;
        }
        comps.sort_by(|&a, &b| length[b].total_cmp(&length[a]).then(a.cmp(&b)));
        let main = comps[0];
        let inside: Vec<usize> = (0..n).filter(|&i| alive[i] && roots[i] == main).collect();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for j in (0..n).filter(|&j| alive[j] && roots[j] != main) {
            for &i in &inside {
                pairs.push(((points[i] - points[j]).norm_squared(), i, j));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let pick = pairs.iter().take(64).find(|&&(_, a, b)| valid(a, b)).or(pairs.first());
        let &(_, a, b) = pick.expect("another component exists");
        edges.push([a, b]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(from: Point, to: Point, n: usize) -> Vec<Point> {
        (0..n).map(|k| from + (to - from) * (k as f64 / (n - 1) as f64)).collect()
    }

    #[test]
    fn joins_a_star_through_bridge_points_without_loops() {
        let c = Point::origin();
        let mut pts = Vec::new();
        let mut chains = Vec::new();
        for d in [[1.0, 0.0, 0.0], [-0.5, 0.87, 0.0], [-0.5, -0.87, 0.0]] {
            let dir = crate::Vector::new(d[0], d[1], d[2]);
            let start = pts.len();
            pts.extend(line(c + dir * 0.2, c + dir * 1.0, 9));
            chains.push((start..pts.len()).collect());
        }
        pts.push(c); // bridge point at the junction
        pts.push(Point::new(3.0, 3.0, 0.0)); // stray far away: must go
        let s = connect(&Pieces { points: pts, chains }, 0.3, 0.15, &|_, _| true);
        let t = s.topology();
        assert_eq!((t.components, t.loops, t.endpoints, t.junctions), (1, 0, 3, 1), "{t:?}");
        assert_eq!(s.len(), 28);
    }

    #[test]
    fn keeps_a_ring_closed() {
        let n = 40;
        let pts: Vec<Point> = (0..n)
            .map(|k| {
                let a = k as f64 / n as f64 * std::f64::consts::TAU;
                Point::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        // Two chains around the ring with small gaps between them.
        let chains = vec![(0..19).collect(), (21..39).collect()];
        let s = connect(&Pieces { points: pts, chains }, 0.4, 0.4, &|_, _| true);
        let t = s.topology();
        assert_eq!((t.components, t.loops), (1, 1), "{t:?}");
    }
}
