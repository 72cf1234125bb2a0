//! The localized L1 median with repulsion: one fixed-point step of the
//! contraction of Huang et al. 2013 ("L1-medial skeleton of point cloud"),
//! the paper's eq. (1), and its spatio-temporal form, eq. (2).
//!
//! A step moves every free sample `x_i` to
//!
//! ```text
//! x_i ← Σ_t w_t Σ_j q_tj α_ij / Σ_t w_t Σ_j α_ij  +  μ σ_i Σ_i' (x_i − x_i') β_ii' / Σ_i' β_ii'
//! α_ij = θ(‖x_i − q_tj‖) / (‖x_i − q_tj‖ d_tj),   β_ii' = θ(‖x_i − x_i'‖) / ‖x_i − x_i'‖²
//! θ(r) = exp(−r² / (h/2)²)
//! ```
//!
//! where `d_tj` is the local density at input point `q_tj` (Huang et al.'s
//! density weights for uneven sampling), `w_t` the weight of support cloud
//! `t` (1 for a single frame; ψ_t φ_t for eq. 2) and `σ_i` the sample's
//! directionality. Neighbourhoods are radius-`h` queries on k-d trees, so a
//! step costs O(samples × neighbours), never O(samples × points).

use crate::geometry::kdtree::PointTree;
use crate::types::{Point, Vector};
use rayon::prelude::*;

/// The weight function θ(r) = exp(−r²/(h/2)²) of a squared distance.
pub fn theta(r2: f64, h: f64) -> f64 {
    (-r2 * 4.0 / (h * h)).exp()
}

/// Inverse density weights `1 / d_j`, `d_j = 1 + Σ_{j'≠j} θ(‖q_j − q_j'‖)`
/// over the neighbours within `h` (Huang et al. 2013, §3.3): points in
/// densely sampled regions count less, so uneven sampling does not pull
/// the median towards the dense side.
pub fn inverse_density(points: &[Point], tree: &PointTree, h: f64) -> Vec<f64> {
    points
        .par_iter()
        .map(|q| {
            let mut d = 0.0;
            tree.within(q, h, |_, r2| d += theta(r2, h));
            // `d` includes the point itself (θ(0) = 1): that is the "1 +".
            1.0 / d.max(1.0)
        })
        .collect()
}

/// One input cloud the samples are attracted to: its points, their tree,
/// their inverse densities, and the cloud's weight `w_t`.
#[derive(Clone, Copy)]
pub struct Support<'a> {
    /// The input points `q_tj`.
    pub points: &'a [Point],
    /// A k-d tree over `points`.
    pub tree: &'a PointTree,
    /// `1 / d_tj`, one per point (see [`inverse_density`]).
    pub inv_density: &'a [f64],
    /// Weight of the whole cloud (1 for a single frame).
    pub weight: f64,
}

/// The attraction term: the density-weighted localized L1 median of the
/// support points within `h` of `x`, or `None` if there are none. With
/// `mean` the 1/r factor is left out (a θ-weighted mean), which Huang et
/// al. use for the first step so samples that start on input points are
/// not pinned by the 1/r singularity.
///
/// `keep(t, j)` says whether point `j` of cloud `t` may attract this sample
/// (a geodesic neighbourhood, for instance); `|_, _| true` keeps all.
pub fn attraction(
    x: &Point,
    supports: &[Support],
    h: f64,
    mean: bool,
    keep: impl Fn(usize, usize) -> bool,
) -> Option<Point> {
    let mut acc = Vector::zeros();
    let mut wsum = 0.0;
    let eps = 1e-9 * h;
    for (t, s) in supports.iter().enumerate() {
        let mut a = Vector::zeros();
        let mut w = 0.0;
        s.tree.within(x, h, |j, r2| {
            if !keep(t, j) {
                return;
            }
            let r = r2.sqrt();
            let base = theta(r2, h) * s.inv_density[j];
            let wj = if mean {
                base
            } else if r > eps {
                base / r
            } else {
                return;
            };
            a += s.points[j].coords * wj;
            w += wj;
        });
        acc += a * s.weight;
        wsum += w * s.weight;
    }
    (wsum > 0.0).then(|| Point::from(acc / wsum))
}

/// The repulsion term of sample `i`: `Σ (x_i − x_i') β / Σ β` over the
/// other samples within `h` (zero when alone).
pub fn repulsion(i: usize, samples: &[Point], tree: &PointTree, h: f64) -> Vector {
    let x = samples[i];
    let mut acc = Vector::zeros();
    let mut wsum = 0.0;
    let eps2 = (1e-9 * h) * (1e-9 * h);
    tree.within(&x, h, |k, r2| {
        if k == i || r2 < eps2 {
            return;
        }
        let b = theta(r2, h) / r2;
        acc += (x - samples[k]) * b;
        wsum += b;
    });
    if wsum > 0.0 {
        acc / wsum
    } else {
        Vector::zeros()
    }
}

/// Directionality of sample `i` from weighted PCA of its neighbours within
/// `h` (θ weights): `σ = λ_max / (λ_0 + λ_1 + λ_2)`, in [1/3, 1], near 1
/// where the neighbourhood is a line. Also returns the principal direction
/// (unit). A sample with no neighbours has σ = 1/3 and direction x.
pub fn directionality(i: usize, samples: &[Point], tree: &PointTree, h: f64) -> (f64, Vector) {
    let x = samples[i];
    let mut c = nalgebra::Matrix3::<f64>::zeros();
    let mut wsum = 0.0;
    tree.within(&x, h, |k, r2| {
        if k == i {
            return;
        }
        let d = samples[k] - x;
        let w = theta(r2, h);
        c.ger(w, &d, &d, 1.0);
        wsum += w;
    });
    principal(&c, wsum)
}

/// σ and principal direction of a weighted scatter matrix.
pub fn principal(c: &nalgebra::Matrix3<f64>, wsum: f64) -> (f64, Vector) {
    if wsum <= 0.0 {
        return (1.0 / 3.0, Vector::x());
    }
    let eig = nalgebra::SymmetricEigen::new(*c);
    let trace: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
    let (k, &lmax) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("three eigenvalues");
    if trace <= 0.0 {
        return (1.0 / 3.0, Vector::x());
    }
    let v = eig.eigenvectors.column(k).into_owned();
    (lmax.max(0.0) / trace, canonical(v))
}

/// Flips a direction so that its largest component is positive: a
/// deterministic sign for eigenvectors.
fn canonical(v: Vector) -> Vector {
    let k = v.iamax();
    if v[k] < 0.0 {
        -v
    } else {
        v
    }
}

/// The part of a repulsion `r` that a sample of directionality `sigma` and
/// principal direction `dir` feels: all of it where the neighbourhood is
/// isotropic (σ = 1/3), only its component along `dir` where it is a line
/// (σ = 1), blended linearly between. Huang et al. apply `r` whole; its
/// component across a forming branch then balances the L1 median's pull to
/// the axis and samples stall on a ring around it, short of the axis.
/// Keeping only the along-branch part preserves what the term is for —
/// spreading samples along branches — and lets them reach the axis.
pub fn along_branch(r: Vector, sigma: f64, dir: &Vector) -> Vector {
    let line = ((sigma - 1.0 / 3.0) * 1.5).clamp(0.0, 1.0);
    let along = *dir * r.dot(dir);
    along * line + r * (1.0 - line)
}

/// Result of one contraction step.
pub struct Step {
    /// New sample positions (fixed samples unchanged).
    pub samples: Vec<Point>,
    /// Directionality σ_i of every sample at the old positions.
    pub sigma: Vec<f64>,
    /// Principal direction of every sample at the old positions.
    pub direction: Vec<Vector>,
    /// Largest move of a free sample.
    pub max_move: f64,
    /// Mean move of the free samples.
    pub mean_move: f64,
    /// Move of every sample (0 for fixed ones).
    pub moves: Vec<f64>,
}

/// The samples a contraction step moves.
#[derive(Clone, Copy)]
pub struct Samples<'a> {
    /// Positions `x_i`.
    pub x: &'a [Point],
    /// Samples that no longer move (fixed in a branch).
    pub fixed: &'a [bool],
    /// Support radius of each sample (input units).
    pub h: &'a [f64],
    /// Which sampling level of the input attracts each sample.
    pub level: &'a [usize],
}

/// One fixed-point step of eq. (1)/(2): moves every sample not marked
/// `fixed` by attraction to the input plus `mu`·σ_i-scaled repulsion from
/// all samples (fixed ones included), sample `i` at its own radius `h[i]`
/// and attracted by the clouds `levels[level[i]]` (the same input at
/// coarser samplings, so that a wide radius does not mean thousands of
/// neighbours). `mean` selects the θ-weighted mean for the attraction
/// (first step). `keep(i, t, j)` says whether point `j` of cloud `t` (of
/// the sample's level) may attract sample `i`.
/// Deterministic: every sample's sums run in the k-d tree's fixed order,
/// whatever the thread count.
pub fn contract_step(
    s: &Samples,
    levels: &[Vec<Support>],
    mu: f64,
    mean: bool,
    keep: &(dyn Fn(usize, usize, usize) -> bool + Sync),
) -> Step {
    let Samples {
        x: samples,
        fixed,
        h,
        level,
    } = *s;
    let tree = PointTree::new(samples);
    let out: Vec<(Point, f64, Vector)> = (0..samples.len())
        .into_par_iter()
        .map(|i| {
            let h = h[i];
            let (sigma, dir) = directionality(i, samples, &tree, h);
            if fixed[i] {
                return (samples[i], sigma, dir);
            }
            let a = attraction(&samples[i], &levels[level[i]], h, mean, |t, j| {
                keep(i, t, j)
            })
            .unwrap_or(samples[i]);
            let r = along_branch(repulsion(i, samples, &tree, h), sigma, &dir);
            (a + r * (mu * sigma), sigma, dir)
        })
        .collect();
    let moves: Vec<f64> = out
        .iter()
        .enumerate()
        .map(|(i, o)| {
            if fixed[i] {
                0.0
            } else {
                (o.0 - samples[i]).norm()
            }
        })
        .collect();
    let max_move = moves.iter().copied().fold(0.0, f64::max);
    let free = fixed.iter().filter(|&&f| !f).count();
    let sum: f64 = moves.iter().sum();
    Step {
        samples: out.iter().map(|o| o.0).collect(),
        sigma: out.iter().map(|o| o.1).collect(),
        direction: out.iter().map(|o| o.2).collect(),
        max_move,
        mean_move: if free > 0 { sum / free as f64 } else { 0.0 },
        moves,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_is_one_at_zero_and_small_at_h() {
        assert_eq!(theta(0.0, 1.0), 1.0);
        assert!(theta(1.0, 1.0) < 0.02);
    }

    #[test]
    fn line_has_high_directionality_blob_low() {
        let line: Vec<Point> = (0..50)
            .map(|i| Point::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        let t = PointTree::new(&line);
        let (s, d) = directionality(25, &line, &t, 0.1);
        assert!(s > 0.99, "{s}");
        assert!((d - Vector::x()).norm() < 1e-9);
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let blob: Vec<Point> = (0..200)
            .map(|_| {
                Point::new(
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                ) * 0.1
            })
            .collect();
        let t = PointTree::new(&blob);
        let (mid, _) = t.nearest(&Point::new(0.05, 0.05, 0.05)).unwrap();
        let (s, _) = directionality(mid, &blob, &t, 0.3);
        assert!(s < 0.5, "{s}");
    }

    #[test]
    fn contraction_moves_ring_samples_to_the_axis() {
        // Cylinder of radius 0.1 around the x axis, length 2.
        let pts = crate::lab::test_shapes::cylinder(6000);
        let tree = PointTree::new(&pts);
        let h = 0.3;
        let inv = inverse_density(&pts, &tree, h);
        let sup = [Support {
            points: &pts,
            tree: &tree,
            inv_density: &inv,
            weight: 1.0,
        }];
        let mut x: Vec<Point> = pts.iter().step_by(30).copied().collect();
        let fixed = vec![false; x.len()];
        for it in 0..15 {
            let (hs, level) = (vec![h; x.len()], vec![0; x.len()]);
            let s = Samples {
                x: &x,
                fixed: &fixed,
                h: &hs,
                level: &level,
            };
            x = contract_step(&s, &[sup.to_vec()], 0.35, it == 0, &|_, _, _| true).samples;
        }
        let off = x
            .iter()
            .filter(|p| p.x.abs() < 0.7)
            .map(|p| p.y.hypot(p.z))
            .fold(0.0, f64::max);
        assert!(off < 0.02, "samples should reach the axis, worst {off}");
    }
}
