//! Thin-plate spline warps in 3D (the paper's §5.2, its reference \[13\]):
//! `f(x) = A x + t + Σ_k w_k U(‖x − c_k‖)` with the 3D biharmonic kernel
//! `U(r) = r`, fitted to control pairs `c_k → d_k` with a regulariser λ so
//! that near-duplicate controls cannot make the system singular.
//!
//! The spline is fitted to the displacements `d_k − c_k` with a small ridge
//! on their affine part: controls along one limb are collinear, which
//! leaves the affine part undetermined across it (a singular system whose
//! solution stretches and shears); the ridge makes the warp the identity
//! in the directions the controls do not see.

use crate::types::{Point, Vector};
use nalgebra::{DMatrix, Matrix3};

/// A fitted thin-plate spline.
#[derive(Debug, Clone, PartialEq)]
pub struct Tps {
    controls: Vec<Point>,
    weights: Vec<Vector>,
    affine: Matrix3<f64>,
    translation: Vector,
}

impl Tps {
    /// Fits the spline mapping each `controls[k]` to `targets[k]`.
    /// `lambda` is the smoothing regulariser in input units (added to the
    /// kernel's diagonal; 0 interpolates exactly). With fewer than 4
    /// controls only a translation (one or two controls) or nothing is
    /// fitted: `None` when there are no controls or the system is singular.
    pub fn fit(controls: &[Point], targets: &[Point], lambda: f64) -> Option<Tps> {
        let n = controls.len();
        if n == 0 || n != targets.len() {
            return None;
        }
        if n < 4 {
            let shift = targets
                .iter()
                .zip(controls)
                .map(|(t, c)| t - c)
                .sum::<Vector>()
                / n as f64;
            return Some(Tps {
                controls: Vec::new(),
                weights: Vec::new(),
                affine: Matrix3::identity(),
                translation: shift,
            });
        }
        // [K + λI  P] [W]   [D]
        // [P^T     0] [a] = [0]
        let m = n + 4;
        let mut l = DMatrix::<f64>::zeros(m, m);
        for i in 0..n {
            for j in 0..n {
                l[(i, j)] = (controls[i] - controls[j]).norm();
            }
            l[(i, i)] += lambda;
            let c = controls[i];
            for (k, v) in [1.0, c.x, c.y, c.z].into_iter().enumerate() {
                l[(i, n + k)] = v;
                l[(n + k, i)] = v;
            }
        }
        // Ridge on the affine part of the displacement, relative to the
        // kernel's scale.
        let scale = (0..n).map(|i| l[(i, (i + 1) % n)]).sum::<f64>() / n as f64;
        for k in 0..4 {
            l[(n + k, n + k)] = -1e-6 * scale.max(1e-12);
        }
        let mut rhs = DMatrix::<f64>::zeros(m, 3);
        for (i, (t, c)) in targets.iter().zip(controls).enumerate() {
            for d in 0..3 {
                rhs[(i, d)] = t[d] - c[d];
            }
        }
        let sol = l.lu().solve(&rhs)?;
        if sol.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let weights = (0..n)
            .map(|i| Vector::new(sol[(i, 0)], sol[(i, 1)], sol[(i, 2)]))
            .collect();
        let translation = Vector::new(sol[(n, 0)], sol[(n, 1)], sol[(n, 2)]);
        let mut affine = Matrix3::identity();
        for r in 0..3 {
            for d in 0..3 {
                affine[(d, r)] += sol[(n + 1 + r, d)];
            }
        }
        Some(Tps {
            controls: controls.to_vec(),
            weights,
            affine,
            translation,
        })
    }

    /// The warped position of `x`.
    pub fn apply(&self, x: &Point) -> Point {
        let mut p = self.affine * x.coords + self.translation;
        for (c, w) in self.controls.iter().zip(&self.weights) {
            p += w * (x - c).norm();
        }
        Point::from(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_controls_and_keeps_affine_maps_exact() {
        let c: Vec<Point> = (0..12)
            .map(|i| {
                let f = i as f64;
                Point::new(
                    (f * 0.754).fract(),
                    (f * 0.569).fract(),
                    (f * 0.347).fract(),
                )
            })
            .collect();
        // An affine map is reproduced everywhere.
        let a = |p: &Point| Point::new(2.0 * p.x + 0.1, p.y - p.z, 0.5 * p.z + 3.0);
        let t: Vec<Point> = c.iter().map(a).collect();
        let tps = Tps::fit(&c, &t, 0.0).unwrap();
        let q = Point::new(0.3, 0.7, 0.2);
        // Up to the small ridge on the affine part.
        assert!((tps.apply(&q) - a(&q)).norm() < 1e-4);
        // A bend is interpolated at the controls.
        let bent: Vec<Point> = c
            .iter()
            .map(|p| p + Vector::new(0.0, 0.2 * p.x * p.x, 0.0))
            .collect();
        let tps = Tps::fit(&c, &bent, 0.0).unwrap();
        for (p, b) in c.iter().zip(&bent) {
            assert!((tps.apply(p) - b).norm() < 1e-9);
        }
        // Duplicated controls: singular without λ, fine with it.
        let mut cd = c.clone();
        cd.push(c[0]);
        let mut td = bent.clone();
        td.push(bent[0] + Vector::new(0.01, 0.0, 0.0));
        assert!(Tps::fit(&cd, &td, 1e-3).is_some());
    }
}
