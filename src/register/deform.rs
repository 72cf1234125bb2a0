//! Embedded-deformation fine alignment of a skeleton (the paper's §5.3,
//! after Sumner et al.'s embedded deformation): graph nodes `g_i` — key
//! points that have a target — each carry an affine map `(A_i, b_i)`, found
//! by Gauss–Newton on
//!
//! ```text
//! E = α_sh E_shape + α_f E_fit + α_s E_smooth + α_r E_rigid          (8)
//! E_smooth = Σ_i Σ_j w̄_ij ‖A_i (g_j − g_i) + g_i + b_i − (g_j + b_j)‖²   (4)
//!            w̄_ij = max(0, 1 − d_ij²/r²)³, d_ij geodesic along the skeleton
//! E_rigid  = Σ_i (a1·a2)² + (a1·a3)² + (a2·a3)² + Σ_k (1 − a_k·a_k)²    (5)
//! E_fit    = Σ_i ‖g_i + b_i − x'_i‖²                                    (6)
//! E_shape  = Σ_(i,j) (‖g_i − g_j‖² − ‖g̃_i − g̃_j‖²)²                     (7)
//! ```
//!
//! with α_sh = 1, α_f = 1, α_s = 10, α_r = 100, the regularisers relaxed
//! step by step (halved after each round of iterations) to avoid local
//! minima. The normal equations are sparse (12 unknowns a node, blocks
//! only between nearby nodes) and are solved with faer's sparse Cholesky.
//! Every other skeleton node follows the graph nodes nearest to it along
//! the skeleton.

use crate::register::sparse::SymmetricBuilder;
use crate::types::skeleton::Skeleton;
use crate::types::{Point, Vector};
use nalgebra::Matrix3;

/// Parameters of [`deform`]; lengths are fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeformParams {
    /// Influence radius `r` of a graph node.
    pub radius: f64,
    /// Graph nodes are thinned to at least this spacing.
    pub node_spacing: f64,
    /// α_sh, the weight of E_shape in eq. (8).
    pub shape: f64,
    /// α_f, the weight of E_fit in eq. (8).
    pub fit: f64,
    /// α_s, the weight of E_smooth in eq. (8).
    pub smooth: f64,
    /// α_r, the weight of E_rigid in eq. (8).
    pub rigid: f64,
    /// Gauss–Newton iterations per relaxation step.
    pub iterations: usize,
    /// Relaxation steps: α_s and α_r are halved after each.
    pub relaxations: usize,
}

impl Default for DeformParams {
    fn default() -> Self {
        DeformParams {
            radius: 0.12,
            node_spacing: 0.035,
            shape: 1.0,
            fit: 1.0,
            smooth: 10.0,
            rigid: 100.0,
            iterations: 2,
            relaxations: 3,
        }
    }
}

/// A fitting constraint: node `node` of the skeleton should move to
/// `target`, with weight `weight` (1 for a correspondence; less for an
/// anchor that only holds an unmatched part in place).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Skeleton node.
    pub node: usize,
    /// Where it should go (input units).
    pub target: Point,
    /// Weight in E_fit.
    pub weight: f64,
}

/// One graph node's affine map.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Affine {
    a: Matrix3<f64>,
    b: Vector,
}

/// Deforms `skeleton` so that the nodes of `fits` move onto their targets
/// (input units; `diag` scales the parameters). Topology and ids are kept.
/// With no fits the skeleton is returned unchanged.
pub fn deform(skeleton: &Skeleton, fits: &[Fit], diag: f64, p: &DeformParams) -> Skeleton {
    if fits.is_empty() || skeleton.is_empty() {
        return skeleton.clone();
    }
    let adj = weighted_adjacency(skeleton);
    // Graph nodes: fitted nodes, thinned to the node spacing.
    let spacing = p.node_spacing * diag;
    let mut graph: Vec<(usize, Point)> = Vec::new();
    let mut weight: Vec<f64> = Vec::new();
    for f in fits {
        let g = skeleton.nodes[f.node];
        if graph
            .iter()
            .all(|&(j, _)| (skeleton.nodes[j] - g).norm() >= spacing)
        {
            graph.push((f.node, f.target));
            weight.push(f.weight);
        }
    }
    let n = graph.len();
    let r = p.radius * diag;
    // Geodesic neighbourhoods of the graph nodes along the skeleton.
    let near: Vec<Vec<(usize, f64)>> = graph.iter().map(|&(i, _)| geodesic(&adj, i, r)).collect();
    let graph_index: std::collections::HashMap<usize, usize> = graph
        .iter()
        .enumerate()
        .map(|(k, &(i, _))| (i, k))
        .collect();
    let mut smooth_pairs: Vec<(usize, usize, f64)> = Vec::new();
    let mut shape_pairs: Vec<(usize, usize)> = Vec::new();
    for (k, nb) in near.iter().enumerate() {
        for &(node, d) in nb {
            if let Some(&l) = graph_index.get(&node) {
                if l != k {
                    let w = (1.0 - d * d / (r * r)).max(0.0).powi(3);
                    smooth_pairs.push((k, l, w));
                    if k < l && d <= 1.5 * spacing.max(1e-12) + 1e-12 {
                        shape_pairs.push((k, l));
                    }
                }
            }
        }
    }
    let g: Vec<Point> = graph.iter().map(|&(i, _)| skeleton.nodes[i]).collect();
    let mut x = vec![
        Affine {
            a: Matrix3::identity(),
            b: Vector::zeros()
        };
        n
    ];
    let (mut a_s, mut a_r) = (p.smooth, p.rigid);
    // Every step's normal equations have one pattern: one ordering.
    let mut solver = crate::register::sparse::Cholesky::default();
    for _ in 0..p.relaxations.max(1) {
        for _ in 0..p.iterations.max(1) {
            let mut jtj = SymmetricBuilder::with_blocks(12 * n, 12);
            let mut jtr = vec![0.0; 12 * n];
            let mut add = |grad: &[(usize, f64)], res: f64, w: f64, jtr: &mut Vec<f64>| {
                jtj.add_outer(grad, w);
                for &(u, v) in grad {
                    jtr[u] += w * v * res;
                }
            };
            // Unknown layout: node k, A column-major at 12k..12k+9, b at 12k+9..12k+12.
            let ai = |k: usize, row: usize, col: usize| 12 * k + 3 * col + row;
            let bi = |k: usize, d: usize| 12 * k + 9 + d;
            for (k, xk) in x.iter().enumerate() {
                let c: [Vector; 3] = [
                    xk.a.column(0).into(),
                    xk.a.column(1).into(),
                    xk.a.column(2).into(),
                ];
                for (u, v) in [(0, 1), (0, 2), (1, 2)] {
                    let grad: Vec<(usize, f64)> = (0..3)
                        .flat_map(|d| [(ai(k, d, u), c[v][d]), (ai(k, d, v), c[u][d])])
                        .collect();
                    add(&grad, c[u].dot(&c[v]), a_r, &mut jtr);
                }
                for (u, cu) in c.iter().enumerate() {
                    let grad: Vec<(usize, f64)> =
                        (0..3).map(|d| (ai(k, d, u), -2.0 * cu[d])).collect();
                    add(&grad, 1.0 - cu.dot(cu), a_r, &mut jtr);
                }
                // E_fit on the node's own target, and a whisper of damping.
                let target = graph[k].1;
                for d in 0..3 {
                    add(
                        &[(bi(k, d), 1.0)],
                        g[k][d] + xk.b[d] - target[d],
                        p.fit * weight[k],
                        &mut jtr,
                    );
                }
            }
            for &(k, l, w) in &smooth_pairs {
                let dg = g[l] - g[k];
                let pred = x[k].a * dg + g[k].coords + x[k].b;
                let actual = g[l].coords + x[l].b;
                for d in 0..3 {
                    let mut grad: Vec<(usize, f64)> =
                        (0..3).map(|c| (ai(k, d, c), dg[c])).collect();
                    grad.push((bi(k, d), 1.0));
                    grad.push((bi(l, d), -1.0));
                    add(&grad, pred[d] - actual[d], a_s * w, &mut jtr);
                }
            }
            for &(k, l) in &shape_pairs {
                let rest = (g[k] - g[l]).norm_squared();
                let e = (g[k] + x[k].b) - (g[l] + x[l].b);
                let grad: Vec<(usize, f64)> = (0..3)
                    .flat_map(|d| [(bi(k, d), -2.0 * e[d]), (bi(l, d), 2.0 * e[d])])
                    .collect();
                add(&grad, rest - e.norm_squared(), p.shape, &mut jtr);
            }
            for u in 0..12 * n {
                jtj.add(u, u, 1e-9);
            }
            let rhs: Vec<f64> = jtr.iter().map(|v| -v).collect();
            let Some(delta) = solver.solve(&jtj, &rhs) else {
                break;
            };
            for (k, xk) in x.iter_mut().enumerate() {
                for col in 0..3 {
                    for row in 0..3 {
                        xk.a[(row, col)] += delta[ai(k, row, col)];
                    }
                }
                for d in 0..3 {
                    xk.b[d] += delta[bi(k, d)];
                }
            }
        }
        a_s *= 0.5;
        a_r *= 0.5;
    }
    apply(skeleton, &adj, &graph, &g, &x, r)
}

/// Moves every node: graph nodes to `g + b`, the others by the blend of the
/// affine maps of the graph nodes nearest along the skeleton (up to four
/// within `r`, weights `(1 − d/d_max)²`; the nearest one alone if none is
/// within `r`).
fn apply(
    s: &Skeleton,
    adj: &[Vec<(usize, f64)>],
    graph: &[(usize, Point)],
    g: &[Point],
    x: &[Affine],
    r: f64,
) -> Skeleton {
    let mut near: Vec<Vec<(usize, f64)>> = vec![Vec::new(); s.len()];
    for (k, &(i, _)) in graph.iter().enumerate() {
        for (node, d) in geodesic(adj, i, r) {
            near[node].push((k, d));
        }
    }
    let nearest = nearest_graph_node(adj, graph);
    let mut out = s.clone();
    for v in 0..s.len() {
        let p = s.nodes[v];
        let mut nb = near[v].clone();
        nb.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        if let Some(&(k, d)) = nb.first() {
            if d == 0.0 {
                out.nodes[v] = g[k] + x[k].b;
                continue;
            }
        }
        nb.truncate(5);
        let moved = |k: usize| Point::from(x[k].a * (p - g[k]) + g[k].coords + x[k].b);
        if nb.len() < 2 {
            let k = nb.first().map(|n| n.0).or(nearest[v]);
            out.nodes[v] = k.map_or(p, moved);
            continue;
        }
        let dmax = nb.last().unwrap().1.max(1e-12);
        nb.truncate(4);
        let mut sum = Vector::zeros();
        let mut wsum = 0.0;
        for &(k, d) in &nb {
            let w = (1.0 - d / dmax).max(1e-6).powi(2);
            sum += moved(k).coords * w;
            wsum += w;
        }
        out.nodes[v] = Point::from(sum / wsum);
    }
    out
}

/// Neighbours with edge lengths.
fn weighted_adjacency(s: &Skeleton) -> Vec<Vec<(usize, f64)>> {
    let mut adj = vec![Vec::new(); s.len()];
    for &[a, b] in &s.edges {
        let d = (s.nodes[a] - s.nodes[b]).norm();
        adj[a].push((b, d));
        adj[b].push((a, d));
    }
    adj
}

/// Nodes within graph distance `limit` of `from`, with their distances.
fn geodesic(adj: &[Vec<(usize, f64)>], from: usize, limit: f64) -> Vec<(usize, f64)> {
    let reached = crate::geometry::dijkstra::dijkstra(&[from], limit, None, |u, visit| {
        for &(v, w) in &adj[u] {
            visit(v, w);
        }
    });
    let mut out: Vec<(usize, f64)> = reached.dist.into_iter().collect();
    out.sort_by_key(|a| a.0);
    out
}

/// For every node, the graph node nearest along the skeleton (`None` in a
/// component without graph nodes).
fn nearest_graph_node(adj: &[Vec<(usize, f64)>], graph: &[(usize, Point)]) -> Vec<Option<usize>> {
    use crate::geometry::dijkstra::Ordered;
    use std::cmp::Reverse;
    let mut best: Vec<(f64, Option<usize>)> = vec![(f64::INFINITY, None); adj.len()];
    let mut heap = std::collections::BinaryHeap::new();
    for (k, &(i, _)) in graph.iter().enumerate() {
        best[i] = (0.0, Some(k));
        heap.push((Reverse(Ordered(0.0)), i));
    }
    while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
        if d > best[u].0 {
            continue;
        }
        for &(v, w) in &adj[u] {
            if d + w < best[v].0 {
                best[v] = (d + w, best[u].1);
                heap.push((Reverse(Ordered(d + w)), v));
            }
        }
    }
    best.into_iter().map(|b| b.1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bends_a_line_onto_its_targets_and_keeps_lengths() {
        let n = 21;
        let s = Skeleton::new(
            (0..n)
                .map(|k| Point::new(k as f64 * 0.05, 0.0, 0.0))
                .collect(),
            (0..n - 1).map(|k| [k, k + 1]).collect(),
        );
        // Targets: the same line turned by 20° about the origin.
        let (c, si) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let turned = |p: &Point| Point::new(c * p.x - si * p.y, si * p.x + c * p.y, p.z);
        let fits: Vec<Fit> = (0..n)
            .step_by(2)
            .map(|k| Fit {
                node: k,
                target: turned(&s.nodes[k]),
                weight: 1.0,
            })
            .collect();
        let out = deform(&s, &fits, 1.0, &DeformParams::default());
        assert_eq!(out.edges, s.edges);
        for k in 0..n {
            let err = (out.nodes[k] - turned(&s.nodes[k])).norm();
            assert!(err < 0.01, "node {k}: {err}");
        }
        assert!((out.length() - s.length()).abs() < 0.02);
    }
}
