//! Neighbour queries on a fixed point set: a thin layer over kiddo's
//! immutable k-d tree that speaks [`Point`] and `usize` indices.

use crate::types::Point;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZeroUsize;

/// A k-d tree over a fixed slice of points; results are indices into it.
pub struct PointTree {
    tree: Option<ImmutableKdTree<f64, 3>>,
    len: usize,
}

fn arr(p: &Point) -> [f64; 3] {
    [p.x, p.y, p.z]
}

impl PointTree {
    /// Builds the tree (O(n log n)); an empty slice gives a tree that finds
    /// nothing.
    pub fn new(points: &[Point]) -> Self {
        let coords: Vec<[f64; 3]> = points.iter().map(arr).collect();
        let tree = if coords.is_empty() {
            None
        } else {
            ImmutableKdTree::new_from_slice(&coords).ok()
        };
        PointTree {
            tree,
            len: points.len(),
        }
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for a tree over no points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Calls `visit(index, squared_distance)` for every point within
    /// distance `radius` of `q`, in no particular order.
    pub fn within(&self, q: &Point, radius: f64, mut visit: impl FnMut(usize, f64)) {
        if let Some(t) = &self.tree {
            t.query(&arr(q))
                .within::<SquaredEuclidean<f64>>(radius * radius)
                .unsorted()
                .visit(|n| visit(n.item as usize, n.distance));
        }
    }

    /// Indices of the points within `radius` of `q`, sorted by index (a
    /// deterministic order).
    pub fn within_sorted(&self, q: &Point, radius: f64) -> Vec<usize> {
        let mut out = Vec::new();
        self.within(q, radius, |i, _| out.push(i));
        out.sort_unstable();
        out
    }

    /// The nearest point to `q` as `(index, distance)`; `None` when empty.
    pub fn nearest(&self, q: &Point) -> Option<(usize, f64)> {
        let t = self.tree.as_ref()?;
        let n = t
            .query(&arr(q))
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        Some((n.item as usize, n.distance.sqrt()))
    }

    /// The `k` nearest points to `q` as `(index, distance)`, nearest first.
    pub fn nearest_n(&self, q: &Point, k: usize) -> Vec<(usize, f64)> {
        let (Some(t), Some(k)) = (&self.tree, NonZeroUsize::new(k)) else {
            return Vec::new();
        };
        t.query(&arr(q))
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute()
            .into_iter()
            .map(|n| (n.item as usize, n.distance.sqrt()))
            .collect()
    }

    /// How deep `q` lies in the sampled surface: its distance to the third
    /// nearest point, which one stray outlier does not shorten (input
    /// units; the distance to the farthest point when there are fewer, 0
    /// when there are none).
    pub fn depth(&self, q: &Point) -> f64 {
        self.nearest_n(q, 3).last().map_or(0.0, |&(_, d)| d)
    }
}

/// Each point's `k` nearest other points (with itself first: `k + 1`
/// entries, nearest first) and the sampling spacing, the median distance
/// to the `k`-th neighbour.
pub(crate) fn nearest_with_spacing(
    points: &[Point],
    tree: &PointTree,
    k: usize,
) -> (Vec<Vec<(usize, f64)>>, f64) {
    use rayon::prelude::*;
    let knn: Vec<Vec<(usize, f64)>> = points
        .par_iter()
        .map(|p| tree.nearest_n(p, k + 1))
        .collect();
    let mut kth: Vec<f64> = knn.iter().filter_map(|n| n.last().map(|x| x.1)).collect();
    kth.sort_by(f64::total_cmp);
    let spacing = kth.get(kth.len() / 2).copied().unwrap_or(0.0);
    (knn, spacing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queries_agree_with_brute_force() {
        let pts: Vec<Point> = (0..500)
            .map(|i| {
                let f = i as f64;
                Point::new((f * 0.37).sin(), (f * 0.71).cos(), (f * 0.13).sin())
            })
            .collect();
        let t = PointTree::new(&pts);
        let q = Point::new(0.1, 0.2, 0.3);
        let brute: Vec<usize> = (0..pts.len())
            .filter(|&i| (pts[i] - q).norm() <= 0.5)
            .collect();
        assert_eq!(t.within_sorted(&q, 0.5), brute);
        let best = (0..pts.len())
            .min_by(|&a, &b| (pts[a] - q).norm().total_cmp(&(pts[b] - q).norm()))
            .unwrap();
        assert_eq!(t.nearest(&q).unwrap().0, best);
        assert_eq!(t.nearest_n(&q, 3)[0].0, best);
        assert!(PointTree::new(&[]).nearest(&q).is_none());
    }
}
