//! Dijkstra's shortest paths for local searches on large graphs: the
//! skeleton's node graph, a surface's patch graph, a sample graph. The
//! graph is given by a function listing a node's edges, so one search
//! serves every representation; memory grows with what the search reaches,
//! not with the graph.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

/// What a search reached: each node's distance from the nearest source and
/// the node before it on a shortest path.
#[derive(Debug, Clone, Default)]
pub struct Reached {
    /// Distance of every reached node (the graph's length units).
    pub dist: HashMap<usize, f64>,
    /// The node before each reached non-source node on a shortest path.
    pub prev: HashMap<usize, usize>,
}

impl Reached {
    /// The nodes of the shortest path from a source to `b`, both included,
    /// if `b` was reached.
    pub fn path_to(&self, b: usize) -> Option<Vec<usize>> {
        self.dist.get(&b)?;
        let mut path = vec![b];
        while let Some(&p) = self.prev.get(path.last()?) {
            path.push(p);
        }
        path.reverse();
        Some(path)
    }
}

/// Shortest paths from `sources` along the edges `edges(u, visit)` lists
/// (it calls `visit(v, w)` for each edge from `u` to `v` of length
/// `w ≥ 0`), out to distance `limit`; the search stops once `target`, if
/// given, is settled. Of equally near nodes the highest-numbered is
/// settled first: the result does not depend on hashing.
pub fn dijkstra(
    sources: &[usize],
    limit: f64,
    target: Option<usize>,
    mut edges: impl FnMut(usize, &mut dyn FnMut(usize, f64)),
) -> Reached {
    let mut r = Reached::default();
    let mut heap = BinaryHeap::new();
    for &s in sources {
        r.dist.insert(s, 0.0);
        heap.push((Reverse(Ordered(0.0)), s));
    }
    while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
        if d > r.dist[&u] {
            continue;
        }
        if Some(u) == target {
            break;
        }
        edges(u, &mut |v, w| {
            let nd = d + w;
            if nd <= limit && r.dist.get(&v).is_none_or(|&old| nd < old) {
                r.dist.insert(v, nd);
                r.prev.insert(v, u);
                heap.push((Reverse(Ordered(nd)), v));
            }
        });
    }
    r
}

/// A totally ordered f64, for Dijkstra heaps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ordered(pub(crate) f64);
impl Eq for Ordered {}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Ordered {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square 0-1-2-3-0 with unit sides and a long diagonal 0-2 of 3.
    fn square(u: usize, visit: &mut dyn FnMut(usize, f64)) {
        let edges = [
            (0, 1, 1.0),
            (1, 2, 1.0),
            (2, 3, 1.0),
            (3, 0, 1.0),
            (0, 2, 3.0),
        ];
        for &(a, b, w) in &edges {
            if a == u {
                visit(b, w);
            }
            if b == u {
                visit(a, w);
            }
        }
    }

    #[test]
    fn finds_the_shortest_path_and_respects_the_limit() {
        let r = dijkstra(&[0], f64::INFINITY, Some(2), square);
        assert_eq!(r.dist[&2], 2.0);
        // Two paths of length 2 (through 1 or 3); the diagonal is longer.
        let path = r.path_to(2).unwrap();
        assert!(path == [0, 1, 2] || path == [0, 3, 2], "{path:?}");
        let near = dijkstra(&[0], 1.5, None, square);
        let mut got: Vec<usize> = near.dist.keys().copied().collect();
        got.sort();
        assert_eq!(got, vec![0, 1, 3]);
        assert_eq!(near.path_to(2), None);
    }
}
