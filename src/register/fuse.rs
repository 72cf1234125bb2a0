//! Skeleton merging (the paper's §5.4, eq. 9): the warped key skeleton and
//! the target skeleton become one, keeping the key skeleton's graph (its
//! connectivity re-links the target's pieces) with node positions `m_i`
//! that keep the edge lengths and directions of both:
//!
//! ```text
//! ξ_ij = Σ_b (|m_i − m_j| − |f^b_i − f^b_j|)² + (1 − cos∠(m_i m_j, f^b_i f^b_j))²    (9)
//! ```
//!
//! over the key skeleton's edges `(i, j)` and the skeletons `b` in which
//! both ends have a point. `m_i` starts at the average of its corresponding
//! points and moves by gradient descent, one point at a time; Laplacian
//! smoothing follows.
//!
//! Two choices the paper leaves open. Lengths are measured in mean edge
//! lengths: in input units the direction term, which grows as the inverse
//! fourth power of the edge length, outweighs the length term by orders of
//! magnitude at the usual node spacing and the descent bends the skeleton
//! off the axis over a segment. And a term `μ Σ‖m_i − m⁰_i‖²` holds each
//! point near its start: eq. 9 compares only edges, so without it nothing
//! stops the merged skeleton from drifting as a whole.

use crate::types::skeleton::Skeleton;
use crate::types::{Point, Vector};

/// Parameters of [`merge`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MergeParams {
    /// Gradient-descent sweeps over the points.
    pub sweeps: usize,
    /// Largest move of a point in one update, a fraction of the mean edge
    /// length.
    pub step: f64,
    /// Laplacian smoothing iterations afterwards (λ = 0.5).
    pub smoothing: usize,
    /// Weight `μ` of the term `μ Σ_i ‖m_i − m⁰_i‖²` holding every point
    /// near its starting average (0 is eq. 9 alone).
    pub hold: f64,
}

impl Default for MergeParams {
    fn default() -> Self {
        MergeParams {
            sweeps: 10,
            step: 0.2,
            smoothing: 2,
            hold: 1.0,
        }
    }
}

/// Merges `key` (complete, already warped onto the target) with the
/// `target` points matched to its nodes (`pairs`: key node → target node).
/// The result has the key skeleton's edges and ids.
pub fn merge(
    key: &Skeleton,
    target: &Skeleton,
    pairs: &[(usize, usize)],
    p: &MergeParams,
) -> Skeleton {
    merge_weighted(key, target, pairs, 0.5, p)
}

/// [`merge`] with the starting positions weighted: `m_i = (1 − w) k_i + w
/// t_i` with `w = target_weight` (0.5 is the paper's plain average). The
/// bidirectional merge weighs the backward skeleton by how close the frame
/// is to the key frame it came from.
pub fn merge_weighted(
    key: &Skeleton,
    target: &Skeleton,
    pairs: &[(usize, usize)],
    target_weight: f64,
    p: &MergeParams,
) -> Skeleton {
    let n = key.len();
    let w = target_weight.clamp(0.0, 1.0);
    let mut other: Vec<Option<Point>> = vec![None; n];
    for &(i, j) in pairs {
        other[i] = Some(target.nodes[j]);
    }
    let mut m: Vec<Point> = (0..n)
        .map(|i| other[i].map_or(key.nodes[i], |t| key.nodes[i] + (t - key.nodes[i]) * w))
        .collect();
    let adj = key.adjacency();
    let mean_edge = if key.edges.is_empty() {
        0.0
    } else {
        key.length() / key.edges.len() as f64
    };
    let step = p.step * mean_edge;
    // Lengths in eq. 9 are measured in mean edge lengths, so that its two
    // terms weigh the same at every scale.
    let unit = mean_edge.max(1e-12);
    let start = m.clone();
    let hold = p.hold;
    for _ in 0..p.sweeps {
        for i in 0..n {
            let (mut g, terms) = gradient(i, &m, &adj, key, &other, unit);
            g += (m[i] - start[i]) * (2.0 * hold / (unit * unit));
            // Newton step for the length and hold terms (each has
            // curvature 2 / unit² along its direction), capped at `step`:
            // a plain fixed step diverges.
            let d = g * (unit * unit) / (2.0 * (terms as f64 + hold).max(1.0));
            let len = d.norm();
            if len > 0.0 {
                m[i] -= d * (step / len).min(1.0);
            }
        }
    }
    let merged = Skeleton {
        nodes: m,
        edges: key.edges.clone(),
        ids: key.ids.clone(),
    };
    crate::geometry::graph_ops::smooth(&merged, 0.5, p.smoothing)
}

/// ∂ξ/∂m_i summed over the edges at `i`, and how many (edge, skeleton)
/// terms it sums.
fn gradient(
    i: usize,
    m: &[Point],
    adj: &[Vec<usize>],
    key: &Skeleton,
    other: &[Option<Point>],
    unit: f64,
) -> (Vector, usize) {
    let mut g = Vector::zeros();
    let mut terms = 0;
    for &j in &adj[i] {
        let e = m[i] - m[j];
        let len = e.norm();
        if len < 1e-12 {
            continue;
        }
        let u = e / len;
        let mut refs = vec![key.nodes[i] - key.nodes[j]];
        if let (Some(a), Some(b)) = (other[i], other[j]) {
            refs.push(a - b);
        }
        for f in refs {
            let fl = f.norm();
            if fl < 1e-12 {
                continue;
            }
            let fu = f / fl;
            terms += 1;
            // d/dm_i of (|e| − |f|)² = 2 (|e| − |f|) u
            g += u * (2.0 * (len - fl) / (unit * unit));
            // d/dm_i of (1 − u·fu)² = −2 (1 − u·fu) (fu − (u·fu) u) / |e|
            let c = u.dot(&fu);
            g -= (fu - u * c) * (2.0 * (1.0 - c) / len);
        }
    }
    (g, terms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_points_lie_between_and_keep_the_key_graph() {
        let key = Skeleton::new(
            (0..11)
                .map(|k| Point::new(k as f64 * 0.1, 0.0, 0.0))
                .collect(),
            (0..10).map(|k| [k, k + 1]).collect(),
        );
        let target = Skeleton::new(
            (0..6)
                .map(|k| Point::new(k as f64 * 0.1, 0.04, 0.0))
                .collect(),
            (0..5).map(|k| [k, k + 1]).collect(),
        );
        let pairs: Vec<(usize, usize)> = (0..6).map(|k| (k, k)).collect();
        let m = merge(&key, &target, &pairs, &MergeParams::default());
        assert_eq!(m.edges, key.edges);
        assert_eq!(m.ids, key.ids);
        for k in 1..5 {
            assert!(
                m.nodes[k].y > 0.005 && m.nodes[k].y < 0.035,
                "{k}: {}",
                m.nodes[k]
            );
        }
        // Unmatched tail stays near the key.
        assert!(m.nodes[10].y.abs() < 0.02);
        assert!((m.length() - key.length()).abs() < 0.05);
    }
}
