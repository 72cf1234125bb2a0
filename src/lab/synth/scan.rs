//! Acquisition effects: single-view visibility, holes, noise and outliers.

use super::surface::{Sample, Tubes};
use crate::types::{Point, Vector};
use rand::rngs::Xoshiro256PlusPlus;
use rand::RngExt;
use rand_distr::StandardNormal;

/// Direction from the scene centre to the virtual camera: mostly from the
/// front (−y), a little from the right (+x) and from above (+z).
pub(crate) fn camera_direction() -> Vector {
    // Front (−y after the z-up rotation), slightly right (+x) and above (+z).
    Vector::new(0.3, -1.0, 0.3).normalize()
}

/// Whether a surface sample is seen from `eye`: its normal faces the
/// camera and the segment to the camera passes inside no other capsule
/// (its own capsule is convex, so a front-facing point cannot be hidden by
/// it).
pub(crate) fn visible(tubes: &Tubes, s: &Sample, eye: &Point) -> bool {
    s.n.dot(&(eye - s.p)) > 0.0 && !tubes.occluded(&s.p, eye, s.capsule)
}

/// Removes the points within `radius` of `count` centres, each a point of
/// the cloud picked at random (centres are picked one after another from
/// the points still present).
pub(crate) fn punch_holes(
    points: &mut Vec<Point>,
    count: usize,
    radius: f64,
    rng: &mut Xoshiro256PlusPlus,
) {
    let r2 = radius * radius;
    for _ in 0..count {
        if points.is_empty() {
            return;
        }
        let c = points[rng.random_range(0..points.len())];
        points.retain(|p| (p - c).norm_squared() > r2);
    }
}

/// Adds independent Gaussian noise of standard deviation `sigma` to every
/// coordinate.
pub(crate) fn add_noise(points: &mut [Point], sigma: f64, rng: &mut Xoshiro256PlusPlus) {
    if sigma <= 0.0 {
        return;
    }
    for p in points {
        let d = Vector::new(
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
        );
        *p += d * sigma;
    }
}

/// Appends `count` points uniform in the points' bounding box grown by
/// 10% (each side's extent × 1.1 about the centre).
pub(crate) fn add_outliers(points: &mut Vec<Point>, count: usize, rng: &mut Xoshiro256PlusPlus) {
    let Some((lo, hi)) = crate::types::frame::bounds(points) else {
        return;
    };
    let centre = nalgebra::center(&lo, &hi);
    let half = (hi - lo) * 0.55;
    for _ in 0..count {
        let u = Vector::new(
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
        );
        points.push(centre + half.component_mul(&u));
    }
}
