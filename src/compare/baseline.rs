//! The per-frame baseline extractor: contract a random sample of the points
//! to its local L1 median, cluster, connect by a minimum spanning tree and
//! prune short spurs. Honest and simple; no repulsion, no branch tracing,
//! no temporal information. Kept as a point of comparison.

use crate::geometry::kdtree::PointTree;
use crate::types::skeleton::{Skeleton, UnionFind};
use crate::types::Point;
use rand::SeedableRng;
use rayon::prelude::*;

/// Parameters of [`baseline_skeleton`]; lengths are fractions of the frame's
/// bounding-box diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaselineParams {
    /// Points sampled and contracted.
    pub samples: usize,
    /// Fixed-point iterations of the L1 median.
    pub iterations: usize,
    /// Samples closer than this become one node.
    pub merge: f64,
    /// Longest edge the spanning tree may use.
    pub link: f64,
    /// Endpoint branches shorter than this are pruned.
    pub spur: f64,
}

impl Default for BaselineParams {
    fn default() -> Self {
        BaselineParams {
            samples: 1000,
            iterations: 12,
            merge: 0.015,
            link: 0.08,
            spur: 0.05,
        }
    }
}

/// The baseline skeleton of one point set. `seed` fixes the random sample.
/// Node ids are `0..n`; the caller gives them meaning.
pub fn baseline_skeleton(points: &[Point], p: &BaselineParams, seed: u64) -> Skeleton {
    let diag = crate::types::frame::diagonal(points);
    if points.len() < 2 || diag <= 0.0 {
        return Skeleton::default();
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut pick =
        rand::seq::index::sample(&mut rng, points.len(), p.samples.min(points.len())).into_vec();
    pick.sort_unstable();
    let tree = PointTree::new(points);
    let h = 2.0 * diag / (points.len() as f64).cbrt();
    let mut x: Vec<Point> = pick.iter().map(|&i| points[i]).collect();
    for it in 0..p.iterations {
        x = x
            .par_iter()
            .map(|xi| l1_step(xi, points, &tree, h, it == 0))
            .collect();
    }
    let nodes = cluster(&x, p.merge * diag);
    let edges = spanning_tree(&nodes, p.link * diag);
    let s = Skeleton::new(nodes, edges);
    crate::geometry::graph_ops::prune_spurs(&s, p.spur * diag)
}

/// One fixed-point step of the localized L1 median (Huang et al. 2013,
/// first term of the paper's eq. 1): the θ(r)/r weighted mean of the points
/// within `h` of `x`, θ(r) = exp(−r²/(h/2)²). The first step (`mean`) uses
/// θ alone, as Huang et al. do, so samples that start on input points are
/// not pinned by the 1/r singularity.
fn l1_step(x: &Point, points: &[Point], tree: &PointTree, h: f64, mean: bool) -> Point {
    let mut acc = crate::types::Vector::zeros();
    let mut wsum = 0.0;
    let inv = 4.0 / (h * h);
    tree.within(x, h, |j, d2| {
        let r = d2.sqrt();
        if !mean && r < 1e-9 * h {
            return;
        }
        let w = if mean {
            (-d2 * inv).exp()
        } else {
            (-d2 * inv).exp() / r
        };
        acc += points[j].coords * w;
        wsum += w;
    });
    if wsum > 0.0 {
        Point::from(acc / wsum)
    } else {
        *x
    }
}

/// Greedy clustering in index order: each unassigned point takes every
/// unassigned point within `radius`; nodes are the cluster means.
fn cluster(x: &[Point], radius: f64) -> Vec<Point> {
    let tree = PointTree::new(x);
    let mut taken = vec![false; x.len()];
    let mut out = Vec::new();
    for i in 0..x.len() {
        if taken[i] {
            continue;
        }
        let mut sum = crate::types::Vector::zeros();
        let mut n = 0.0;
        for j in tree.within_sorted(&x[i], radius) {
            if !taken[j] {
                taken[j] = true;
                sum += x[j].coords;
                n += 1.0;
            }
        }
        out.push(Point::from(sum / n));
    }
    out
}

/// Kruskal's minimum spanning forest over the pairs closer than `radius`.
fn spanning_tree(nodes: &[Point], radius: f64) -> Vec<[usize; 2]> {
    let tree = PointTree::new(nodes);
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for (i, p) in nodes.iter().enumerate() {
        tree.within(p, radius, |j, d2| {
            if j > i {
                cand.push((d2, i, j));
            }
        });
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut uf = UnionFind::new(nodes.len());
    cand.into_iter()
        .filter(|&(_, a, b)| uf.union(a, b))
        .map(|(_, a, b)| [a, b])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the surface of a cylinder of radius 0.1 along x, length 2.
    fn cylinder() -> Vec<Point> {
        crate::lab::test_shapes::cylinder(4000)
    }

    #[test]
    fn cylinder_gives_one_axis_chain() {
        let s = baseline_skeleton(&cylinder(), &BaselineParams::default(), 1);
        let t = s.topology();
        assert_eq!(t.components, 1);
        assert_eq!(t.loops, 0);
        for n in &s.nodes {
            assert!(n.y.hypot(n.z) < 0.03, "node off axis: {n}");
        }
        assert!(s.length() > 1.5, "too short: {}", s.length());
        assert_eq!(
            s,
            baseline_skeleton(&cylinder(), &BaselineParams::default(), 1)
        );
    }
}
