//! Approximate geodesic neighbourhoods on a sampled surface: the points are
//! grouped into small patches, neighbouring patches are linked where their
//! points are neighbours, and distances run along those links. Two limbs
//! that nearly touch are close in space but far apart along the surface;
//! this is what tells them apart.

use crate::geometry::dijkstra::Ordered;
use crate::geometry::kdtree::{nearest_with_spacing, PointTree};
use crate::types::Point;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Patches of a point set and the graph between them.
#[derive(Debug, Clone)]
pub struct SurfaceGraph {
    /// Patch of every input point.
    pub patch_of: Vec<u32>,
    /// Patch centres (the seed point of each patch).
    pub centres: Vec<Point>,
    /// Neighbouring patches with the distance between their centres.
    adj: Vec<Vec<(u32, f64)>>,
    /// Median distance of a point to its `k`-th nearest neighbour: the
    /// sampling spacing (input units).
    pub spacing: f64,
}

/// A set of patches, as bits.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchSet(Vec<u64>);

impl PatchSet {
    /// Whether `patch` is in the set.
    pub fn contains(&self, patch: u32) -> bool {
        let p = patch as usize;
        self.0.get(p / 64).is_some_and(|w| w >> (p % 64) & 1 == 1)
    }
}

impl SurfaceGraph {
    /// Groups `points` into patches of radius about `patch_radius` (seeds
    /// taken in index order, each point joining the nearest seed) and links
    /// two patches when one of the `k` nearest neighbours of a point lies in
    /// the other, closer than `link_factor` × the median distance of points
    /// to their `k`-th neighbour (so sparse clouds stay linked and gaps
    /// wider than the sampling are not bridged). Lengths in input units.
    pub fn new(
        points: &[Point],
        tree: &PointTree,
        patch_radius: f64,
        k: usize,
        link_factor: f64,
    ) -> Self {
        let mut seeds: Vec<usize> = Vec::new();
        let cell = patch_radius;
        let key = |p: &Point| {
            (
                (p.x / cell).floor() as i64,
                (p.y / cell).floor() as i64,
                (p.z / cell).floor() as i64,
            )
        };
        let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> =
            std::collections::HashMap::new();
        let r2 = patch_radius * patch_radius;
        for (i, p) in points.iter().enumerate() {
            let (a, b, c) = key(p);
            let mut near = false;
            'look: for da in -1..=1 {
                for db in -1..=1 {
                    for dc in -1..=1 {
                        if let Some(v) = grid.get(&(a + da, b + db, c + dc)) {
                            if v.iter().any(|&s| (points[s] - p).norm_squared() < r2) {
                                near = true;
                                break 'look;
                            }
                        }
                    }
                }
            }
            if !near {
                grid.entry((a, b, c)).or_default().push(i);
                seeds.push(i);
            }
        }
        let centres: Vec<Point> = seeds.iter().map(|&i| points[i]).collect();
        let ctree = PointTree::new(&centres);
        let patch_of: Vec<u32> = points
            .iter()
            .map(|p| ctree.nearest(p).map_or(0, |(k, _)| k as u32))
            .collect();
        let (knn, spacing) = nearest_with_spacing(points, tree, k);
        let link_max = link_factor * spacing;
        let mut adj: Vec<Vec<(u32, f64)>> = vec![Vec::new(); centres.len()];
        for (i, nbrs) in knn.iter().enumerate() {
            for &(j, d) in nbrs {
                if d > link_max {
                    continue;
                }
                let (a, b) = (patch_of[i], patch_of[j]);
                if a != b && !adj[a as usize].iter().any(|&(x, _)| x == b) {
                    let w = (centres[a as usize] - centres[b as usize]).norm();
                    adj[a as usize].push((b, w));
                    adj[b as usize].push((a, w));
                }
            }
        }
        for a in &mut adj {
            a.sort_by_key(|&(b, _)| b);
        }
        SurfaceGraph {
            patch_of,
            centres,
            adj,
            spacing,
        }
    }

    /// Number of patches.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// True when there are no patches.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// The patches within graph distance `radius` of `from` (input units).
    pub fn disc(&self, from: u32, radius: f64) -> PatchSet {
        let mut bits = vec![0u64; self.len().div_ceil(64)];
        let mut dist = vec![f64::INFINITY; self.len()];
        let mut heap = BinaryHeap::new();
        dist[from as usize] = 0.0;
        heap.push((Reverse(Ordered(0.0)), from));
        while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
            if d > dist[u as usize] {
                continue;
            }
            bits[u as usize / 64] |= 1 << (u % 64);
            for &(v, w) in &self.adj[u as usize] {
                let nd = d + w;
                if nd <= radius && nd < dist[v as usize] {
                    dist[v as usize] = nd;
                    heap.push((Reverse(Ordered(nd)), v));
                }
            }
        }
        PatchSet(bits)
    }

    /// Graph distance from patch `a` to patch `b` if it is at most `limit`
    /// (input units).
    pub fn distance(&self, a: u32, b: u32, limit: f64) -> Option<f64> {
        crate::geometry::dijkstra::dijkstra(&[a as usize], limit, Some(b as usize), |u, visit| {
            for &(v, w) in &self.adj[u] {
                visit(v as usize, w);
            }
        })
        .dist
        .get(&(b as usize))
        .copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two parallel cylinders 0.25 apart (axis to axis, radius 0.1), joined
    /// at one end by a bar: close in space, far along the surface.
    #[test]
    fn near_but_separate_tubes_are_far_apart_on_the_surface() {
        let mut pts = Vec::new();
        for i in 0..6000 {
            let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
            let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
            let x0 = if i % 2 == 0 { 0.0 } else { 0.25 };
            pts.push(Point::new(x0 + 0.1 * a.cos(), 2.0 * t, 0.1 * a.sin()));
        }
        let tree = PointTree::new(&pts);
        let g = SurfaceGraph::new(&pts, &tree, 0.03, 6, 2.0);
        let p = g.patch_of[tree.nearest(&Point::new(0.1, 1.0, 0.0)).unwrap().0];
        let q = g.patch_of[tree.nearest(&Point::new(0.15, 1.0, 0.0)).unwrap().0];
        let around = g.patch_of[tree.nearest(&Point::new(-0.1, 1.0, 0.0)).unwrap().0];
        let disc = g.disc(p, 0.5);
        assert!(
            disc.contains(p) && disc.contains(around),
            "own tube reached"
        );
        assert!(!disc.contains(q), "the other tube is not");
    }
}
