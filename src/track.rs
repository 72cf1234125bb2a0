//! Tracking a propagated skeleton onto the current frame's points: every
//! node takes a few θ-weighted mean-shift steps (the attraction term of
//! eq. 1 without its 1/r factor: from off the axis, the localized L1
//! median leans towards the near wall, the mean goes to the middle of the
//! cross-section) with a radius of a few times its depth, moving across
//! its branch only (not along it, so branches neither shrink nor slide and
//! ids stay on their body point). What the registration of §5 cannot do
//! for a part the initial skeleton missed, this does from the points.

use crate::l1_median::{attraction, Support};
use crate::neighbors::PointTree;
use crate::skeleton::Skeleton;
use crate::{Point, Vector};
use rayon::prelude::*;

/// Parameters of [`track`]; lengths are fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// Mean-shift steps (default 4; 0 turns tracking off).
    pub steps: usize,
    /// A node's support radius is this many times its distance to the
    /// nearest point (default 3.5: a tube's axis needs about 3 radii).
    pub depth_factor: f64,
    /// Smallest support radius (default 0.03).
    pub min_radius: f64,
    /// Largest support radius (default 0.15).
    pub max_radius: f64,
    /// Largest total move of a node (default 0.03).
    pub max_move: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams {
            steps: 4,
            depth_factor: 3.5,
            min_radius: 0.03,
            max_radius: 0.15,
            max_move: 0.03,
        }
    }
}

/// The frame points a skeleton is tracked onto: a subsample with its
/// inverse densities.
#[derive(Debug, Clone)]
pub struct Cloud {
    /// Points (input units).
    pub points: Vec<Point>,
    /// Inverse density of each point.
    pub inv_density: Vec<f64>,
}

/// Moves the nodes of `s` onto the medial axis of `cloud` (topology and ids
/// kept); `diag` scales the parameters.
pub fn track(s: &Skeleton, cloud: &Cloud, diag: f64, p: &TrackParams) -> Skeleton {
    if p.steps == 0 || s.is_empty() || cloud.points.is_empty() {
        return s.clone();
    }
    let tree = PointTree::new(&cloud.points);
    let support = [Support {
        points: &cloud.points,
        tree: &tree,
        inv_density: &cloud.inv_density,
        weight: 1.0,
    }];
    let adj = s.adjacency();
    let nodes: Vec<Point> = (0..s.len())
        .into_par_iter()
        .map(|i| {
            let start = s.nodes[i];
            // Along-branch direction, to be left alone.
            let tangent = match adj[i].as_slice() {
                [a] => (start - s.nodes[*a]).try_normalize(1e-15),
                [a, b] => (s.nodes[*b] - s.nodes[*a]).try_normalize(1e-15),
                _ => None,
            };
            let mut x = start;
            for _ in 0..p.steps {
                let depth = tree.nearest(&x).map_or(0.0, |(_, d)| d);
                let h = (p.depth_factor * depth).clamp(p.min_radius * diag, p.max_radius * diag);
                let Some(m) = attraction(&x, &support, h, true, |_, _| true) else {
                    break;
                };
                let mut step: Vector = m - x;
                if let Some(t) = tangent {
                    step -= t * step.dot(&t);
                }
                x += step;
            }
            let moved = x - start;
            let cap = p.max_move * diag;
            if moved.norm() > cap {
                start + moved * (cap / moved.norm())
            } else {
                x
            }
        })
        .collect();
    Skeleton { nodes, ..s.clone() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_offset_line_moves_back_onto_the_tube_axis() {
        let pts: Vec<Point> = (0..6000)
            .map(|i| {
                let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
                let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
                Point::new(2.0 * t - 1.0, 0.1 * a.cos(), 0.1 * a.sin())
            })
            .collect();
        let inv = vec![1.0; pts.len()];
        let cloud = Cloud {
            points: pts,
            inv_density: inv,
        };
        let s = Skeleton::new(
            (0..21)
                .map(|k| Point::new(-0.5 + k as f64 * 0.05, 0.04, 0.0))
                .collect(),
            (0..20).map(|k| [k, k + 1]).collect(),
        );
        let out = track(&s, &cloud, 2.0, &TrackParams::default());
        for (a, b) in s.nodes.iter().zip(&out.nodes) {
            assert!(b.y.abs() < 0.02, "still off axis: {b}");
            assert!(
                (a.x - b.x).abs() < 1e-9 || (a.x - b.x).abs() < 0.01,
                "slid along: {a} -> {b}"
            );
        }
    }
}
