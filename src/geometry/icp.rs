//! Rigid alignment of two frames by trimmed point-to-point ICP: the
//! transform that brings frame `t` onto frame `s` and the residual `D_ts`
//! that the frame-similarity weight φ_t of the paper's eq. (2) uses.

use crate::geometry::kdtree::PointTree;
use crate::types::{Point, Vector};
use nalgebra::{Matrix3, Rotation3};

/// A rigid motion `p ↦ R p + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// Rotation `R`.
    pub rotation: Rotation3<f64>,
    /// Translation `t` (input units).
    pub translation: Vector,
}

impl Default for Rigid {
    fn default() -> Self {
        Rigid::identity()
    }
}

impl Rigid {
    /// The identity motion.
    pub fn identity() -> Self {
        Rigid {
            rotation: Rotation3::identity(),
            translation: Vector::zeros(),
        }
    }

    /// Applies the motion to a point.
    pub fn apply(&self, p: &Point) -> Point {
        self.rotation * p + self.translation
    }

    /// The inverse motion.
    pub fn inverse(&self) -> Rigid {
        let r = self.rotation.inverse();
        Rigid {
            rotation: r,
            translation: -(r * self.translation),
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn then_after(&self, other: &Rigid) -> Rigid {
        Rigid {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }
}

/// Parameters of [`align`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcpParams {
    /// Source points used (evenly strided).
    pub samples: usize,
    /// Most iterations.
    pub iterations: usize,
    /// Fraction of correspondences kept, the closest ones: the trim that
    /// makes ICP robust to parts that moved.
    pub keep: f64,
    /// Stop when the transform changes less than this fraction of the
    /// diagonal.
    pub tolerance: f64,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            samples: 500,
            iterations: 10,
            keep: 0.8,
            tolerance: 1e-5,
        }
    }
}

/// A rigid alignment and how well it fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Motion taking the source onto the target.
    pub transform: Rigid,
    /// Root mean square distance of the kept correspondences after
    /// alignment (input units): `D_ts`.
    pub residual: f64,
}

/// Evenly strided subsample of about `n` points (at least `n`, fewer than
/// `2n`; all of them when there are fewer).
pub fn strided(points: &[Point], n: usize) -> Vec<Point> {
    let step = (points.len() / n.max(1)).max(1);
    points.iter().step_by(step).copied().collect()
}

/// Trimmed ICP of `source` onto the points behind `target` (its tree),
/// from `init`; `diag` scales the stopping tolerance. Deterministic.
pub fn align(
    source: &[Point],
    target: &PointTree,
    target_points: &[Point],
    init: Rigid,
    diag: f64,
    p: &IcpParams,
) -> Alignment {
    let src = strided(source, p.samples);
    let mut t = init;
    for _ in 0..p.iterations {
        let pairs = matches(&src, target, target_points, &t, p.keep);
        if pairs.len() < 3 {
            break;
        }
        let step = kabsch(&pairs);
        let moved: f64 = src
            .iter()
            .map(|q| (step.apply(&t.apply(q)) - t.apply(q)).norm())
            .fold(0.0, f64::max);
        t = step.then_after(&t);
        if moved < p.tolerance * diag {
            break;
        }
    }
    // The residual at the final motion only: the loop stops on how far
    // the source moved, not on the residual.
    let residual = rms(&matches(&src, target, target_points, &t, p.keep));
    Alignment {
        transform: t,
        residual,
    }
}

/// Residual `D_ts` of a given motion: trimmed RMS distance from the moved
/// source sample to the target.
pub fn residual(
    source: &[Point],
    target: &PointTree,
    target_points: &[Point],
    t: &Rigid,
    p: &IcpParams,
) -> f64 {
    rms(&matches(
        &strided(source, p.samples),
        target,
        target_points,
        t,
        p.keep,
    ))
}

/// Closest-point pairs (moved source, target), the `keep` closest fraction.
fn matches(
    src: &[Point],
    target: &PointTree,
    target_points: &[Point],
    t: &Rigid,
    keep: f64,
) -> Vec<(Point, Point)> {
    let mut pairs: Vec<(f64, Point, Point)> = src
        .iter()
        .filter_map(|q| {
            let m = t.apply(q);
            target.nearest(&m).map(|(j, d)| (d, m, target_points[j]))
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = ((pairs.len() as f64 * keep).ceil() as usize).min(pairs.len());
    pairs.truncate(n);
    pairs.into_iter().map(|(_, a, b)| (a, b)).collect()
}

fn rms(pairs: &[(Point, Point)]) -> f64 {
    if pairs.is_empty() {
        return f64::INFINITY;
    }
    (pairs
        .iter()
        .map(|(a, b)| (a - b).norm_squared())
        .sum::<f64>()
        / pairs.len() as f64)
        .sqrt()
}

/// The rigid motion that best maps the first points of `pairs` onto the
/// second (least squares, Kabsch with reflection guard).
fn kabsch(pairs: &[(Point, Point)]) -> Rigid {
    let n = pairs.len() as f64;
    let ca = pairs.iter().map(|(a, _)| a.coords).sum::<Vector>() / n;
    let cb = pairs.iter().map(|(_, b)| b.coords).sum::<Vector>() / n;
    let mut h = Matrix3::zeros();
    for (a, b) in pairs {
        h += (a.coords - ca) * (b.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let rotation = Rotation3::from_matrix_unchecked(r);
    Rigid {
        rotation,
        translation: cb - rotation * ca,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_motion() {
        let pts: Vec<Point> = (0..3000)
            .map(|i| {
                let f = i as f64;
                Point::new(
                    (f * 0.754).fract() * 2.0,
                    (f * 0.569).fract(),
                    (f * 0.347).fract() * 0.5,
                )
            })
            .collect();
        let truth = Rigid {
            rotation: Rotation3::from_euler_angles(0.05, -0.03, 0.08),
            translation: Vector::new(0.03, -0.02, 0.01),
        };
        let target: Vec<Point> = pts.iter().map(|p| truth.apply(p)).collect();
        let tree = PointTree::new(&target);
        let a = align(
            &pts,
            &tree,
            &target,
            Rigid::identity(),
            2.3,
            &IcpParams {
                keep: 1.0,
                iterations: 60,
                ..Default::default()
            },
        );
        let err = pts
            .iter()
            .map(|p| (a.transform.apply(p) - truth.apply(p)).norm())
            .fold(0.0, f64::max);
        assert!(err < 1e-3, "max error {err}, residual {}", a.residual);
        assert!(a.residual < 1e-3);
        let round = truth.inverse().then_after(&truth);
        assert!(
            (round.apply(&Point::new(1.0, 2.0, 3.0)) - Point::new(1.0, 2.0, 3.0)).norm() < 1e-12
        );
    }
}
