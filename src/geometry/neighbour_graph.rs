//! The k-nearest-neighbour graph of a sampled surface: gaps wider than the
//! sampling are not linked, so its pieces are the surface's pieces and its
//! distances run along the surface.

use crate::geometry::dijkstra::Ordered;
use crate::geometry::kdtree::{nearest_with_spacing, PointTree};
use crate::types::Point;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The k-nearest-neighbour graph of a sampled surface: point `i` is linked
/// to each of its `k` nearest neighbours (both ways) closer than
/// `link_factor` × the sampling spacing, so a gap wider than the sampling
/// is not bridged and isolated outliers stay alone. Stored as compressed
/// adjacency lists in index order (deterministic).
#[derive(Debug, Clone)]
pub struct NeighbourGraph {
    // Compact (u32 indices, f32 lengths, exact capacities): propagation
    // keeps one graph a frame for a whole segment.
    offsets: Vec<u32>,
    targets: Vec<u32>,
    lengths: Vec<f32>,
    /// Median distance of a point to its `k`-th nearest neighbour (input
    /// units): the sampling spacing.
    pub spacing: f64,
}

impl NeighbourGraph {
    /// Builds the graph of `points` (with `tree` over them).
    pub fn new(points: &[Point], tree: &PointTree, k: usize, link_factor: f64) -> Self {
        let (knn, spacing) = nearest_with_spacing(points, tree, k);
        let link_max = link_factor * spacing;
        // Links both ways, each point's list sorted and without repeats,
        // in flat arrays (a few allocations, not one a point).
        let n = points.len();
        let linked = |i: usize| {
            knn[i]
                .iter()
                .filter(move |&&(j, d)| j != i && d <= link_max)
                .map(|&(j, _)| j)
        };
        let mut start = vec![0usize; n + 1];
        for i in 0..n {
            for j in linked(i) {
                start[i + 1] += 1;
                start[j + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        // Indices are u32: up to 4·10⁹ links, 20 a point at most (10
        // neighbours both ways), so 2·10⁸ points: the CLI's largest
        // `--max-points`.
        assert!(start[n] <= u32::MAX as usize, "neighbour graph too large");
        let mut fill = start.clone();
        let mut raw = vec![0u32; start[n]];
        for i in 0..n {
            for j in linked(i) {
                raw[fill[i]] = j as u32;
                fill[i] += 1;
                raw[fill[j]] = i as u32;
                fill[j] += 1;
            }
        }
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0u32);
        let mut targets: Vec<u32> = Vec::with_capacity(raw.len());
        for a in 0..n {
            let list = &mut raw[start[a]..start[a + 1]];
            list.sort_unstable();
            let mut last = None;
            for &b in list.iter() {
                if last != Some(b) {
                    targets.push(b);
                    last = Some(b);
                }
            }
            offsets.push(targets.len() as u32);
        }
        targets.shrink_to_fit();
        let mut lengths = Vec::with_capacity(targets.len());
        for a in 0..n {
            let r = offsets[a] as usize..offsets[a + 1] as usize;
            lengths.extend(
                targets[r]
                    .iter()
                    .map(|&b| (points[a] - points[b as usize]).norm() as f32),
            );
        }
        NeighbourGraph {
            offsets,
            targets,
            lengths,
            spacing,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True for a graph over no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of point `i` with the distances to them (input units,
    /// stored in single precision), in index order.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.offsets[i] as usize..self.offsets[i + 1] as usize;
        self.targets[r.clone()]
            .iter()
            .zip(&self.lengths[r])
            .map(|(&j, &d)| (j as usize, d as f64))
    }

    /// Connected component of every point (labels `0..count` in order of
    /// each component's lowest index) and the count.
    pub fn components(&self) -> (Vec<usize>, usize) {
        let n = self.len();
        let mut label = vec![usize::MAX; n];
        let mut count = 0;
        let mut stack = Vec::new();
        for s in 0..n {
            if label[s] != usize::MAX {
                continue;
            }
            label[s] = count;
            stack.push(s);
            while let Some(u) = stack.pop() {
                for (v, _) in self.neighbours(u) {
                    if label[v] == usize::MAX {
                        label[v] = count;
                        stack.push(v);
                    }
                }
            }
            count += 1;
        }
        (label, count)
    }

    /// Graph distances from the nearest of `sources` (infinite where not
    /// reached).
    pub fn distances(&self, sources: &[usize]) -> Vec<f64> {
        let mut dist = vec![f64::INFINITY; self.len()];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            dist[s] = 0.0;
            heap.push((Reverse(Ordered(0.0)), s));
        }
        while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            for (v, w) in self.neighbours(u) {
                let nd = d + w;
                if nd < dist[v] {
                    dist[v] = nd;
                    heap.push((Reverse(Ordered(nd)), v));
                }
            }
        }
        dist
    }
}
