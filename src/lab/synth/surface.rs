//! Capsules (tubes around bones) and uniform sampling of the boundary of
//! their union.

use crate::types::{Point, Vector};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use std::f64::consts::TAU;

/// A capsule: every point within `r` of the segment `a`–`b` (input units).
///
/// The tube of one bone: `a` and `b` are its joints, `r` its radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis (the parent joint of a bone).
    pub a: Point,
    /// The other end of the axis (the child joint of a bone).
    pub b: Point,
    /// Radius, > 0.
    pub r: f64,
}

impl Capsule {
    /// Length of the axis segment.
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }

    /// Surface area: cylinder `2πrL` plus the two hemispheres `4πr²`.
    pub fn area(&self) -> f64 {
        TAU * self.r * self.length() + 2.0 * TAU * self.r * self.r
    }

    /// The point of the axis segment nearest `p`.
    pub fn closest_on_axis(&self, p: &Point) -> Point {
        let d = self.b - self.a;
        let dd = d.norm_squared();
        if dd <= 0.0 {
            return self.a;
        }
        let u = ((p - self.a).dot(&d) / dd).clamp(0.0, 1.0);
        self.a + d * u
    }

    /// Distance from `p` to the axis segment.
    pub fn axis_distance(&self, p: &Point) -> f64 {
        (p - self.closest_on_axis(p)).norm()
    }

    /// Signed distance from `p` to the capsule surface: negative inside.
    pub fn signed_distance(&self, p: &Point) -> f64 {
        self.axis_distance(p) - self.r
    }

    /// Outward unit normal of the capsule surface nearest `p` (`p` off the
    /// axis).
    pub fn normal_at(&self, p: &Point) -> Vector {
        (p - self.closest_on_axis(p)).normalize()
    }

    /// Axis-aligned bounding box `(min, max)`; exact for a capsule.
    pub fn bounds(&self) -> (Point, Point) {
        let r = Vector::repeat(self.r);
        (self.a.inf(&self.b) - r, self.a.sup(&self.b) + r)
    }

    /// Whether the segment `p`–`q` passes strictly inside the capsule.
    pub fn hit_by_segment(&self, p: &Point, q: &Point) -> bool {
        segment_segment_dist2(p, q, &self.a, &self.b) < self.r * self.r * (1.0 - 1e-9)
    }
}

/// Squared distance between segments `p1`–`q1` and `p2`–`q2`
/// (closest points, Ericson, "Real-Time Collision Detection" 5.1.9).
pub(crate) fn segment_segment_dist2(p1: &Point, q1: &Point, p2: &Point, q2: &Point) -> f64 {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let tiny = 1e-300;
    let (s, t);
    if a <= tiny && e <= tiny {
        return r.norm_squared();
    }
    if a <= tiny {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= tiny {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s0 = if denom > 1e-12 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    ((p1 + d1 * s) - (p2 + d2 * t)).norm_squared()
}

/// Squared distance from `c` to the segment `p`–`q`.
pub(crate) fn point_segment_dist2(c: &Point, p: &Point, q: &Point) -> f64 {
    let d = q - p;
    let dd = d.norm_squared();
    let u = if dd > 0.0 {
        ((c - p).dot(&d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (c - (p + d * u)).norm_squared()
}

/// One surface sample: position, outward normal, and the capsule it lies on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    pub p: Point,
    pub n: Vector,
    pub capsule: usize,
}

/// A capsule with what sampling and the inside test need precomputed.
#[derive(Debug, Clone)]
struct Tube {
    cap: Capsule,
    /// Unit axis (any unit vector for a zero-length capsule).
    axis: Vector,
    /// Unit vectors completing `axis` to an orthonormal frame.
    e1: Vector,
    e2: Vector,
    len: f64,
    /// Bounding sphere.
    centre: Point,
    reach: f64,
}

/// The union of a frame's capsules, ready for sampling and queries.
#[derive(Debug, Clone)]
pub(crate) struct Tubes {
    tubes: Vec<Tube>,
    /// Cumulative surface areas, for area-weighted capsule choice.
    cum_area: Vec<f64>,
}

/// Number of independently seeded chunks a frame's samples are drawn in
/// (fixed, so results do not depend on the thread count).
const CHUNKS: usize = 16;

impl Tubes {
    pub fn new(caps: &[Capsule]) -> Self {
        let tubes: Vec<Tube> = caps
            .iter()
            .map(|c| {
                let d = c.b - c.a;
                let len = d.norm();
                let axis = if len > 0.0 { d / len } else { Vector::y() };
                let (e1, e2) = crate::geometry::sections::plane_basis(&axis);
                Tube {
                    cap: *c,
                    axis,
                    e1,
                    e2,
                    len,
                    centre: nalgebra::center(&c.a, &c.b),
                    reach: 0.5 * len + c.r,
                }
            })
            .collect();
        let mut acc = 0.0;
        let cum_area = tubes
            .iter()
            .map(|t| {
                acc += t.cap.area();
                acc
            })
            .collect();
        Tubes { tubes, cum_area }
    }

    /// Bounding box of the union, `None` without capsules.
    pub fn bounds(&self) -> Option<(Point, Point)> {
        self.tubes
            .iter()
            .map(|t| t.cap.bounds())
            .reduce(|(lo, hi), (l, h)| (lo.inf(&l), hi.sup(&h)))
    }

    /// Whether `p` is strictly inside some capsule other than `skip`.
    pub fn inside_other(&self, p: &Point, skip: usize) -> bool {
        self.tubes.iter().enumerate().any(|(k, t)| {
            k != skip
                && (p - t.centre).norm_squared() < t.reach * t.reach
                && t.cap.axis_distance(p) < t.cap.r
        })
    }

    /// Whether the segment from `p` to `eye` passes inside any capsule
    /// other than `skip`.
    pub fn occluded(&self, p: &Point, eye: &Point, skip: usize) -> bool {
        self.tubes.iter().enumerate().any(|(k, t)| {
            k != skip
                && point_segment_dist2(&t.centre, p, eye) < t.reach * t.reach
                && t.cap.hit_by_segment(p, eye)
        })
    }

    /// Distance from `p` to the nearest capsule surface (unsigned), and
    /// the smallest signed distance (negative: inside some capsule).
    #[cfg(test)]
    pub fn surface_distances(&self, p: &Point) -> (f64, f64) {
        self.tubes
            .iter()
            .map(|t| t.cap.signed_distance(p))
            .fold((f64::INFINITY, f64::INFINITY), |(u, s), d| {
                (u.min(d.abs()), s.min(d))
            })
    }

    /// One area-uniform sample on the surface of one capsule (the capsule
    /// chosen by area). Requires at least one capsule.
    fn sample_any(&self, rng: &mut Xoshiro256PlusPlus) -> Sample {
        let total = *self.cum_area.last().expect("no capsules");
        let u = rng.random::<f64>() * total;
        let k = self
            .cum_area
            .partition_point(|&c| c <= u)
            .min(self.tubes.len() - 1);
        let t = &self.tubes[k];
        let r = t.cap.r;
        let cyl = TAU * r * t.len;
        let v = rng.random::<f64>() * (cyl + 2.0 * TAU * r * r);
        let (p, n) = if v < cyl {
            let h = rng.random::<f64>() * t.len;
            let phi = rng.random::<f64>() * TAU;
            let n = t.e1 * phi.cos() + t.e2 * phi.sin();
            (t.cap.a + t.axis * h + n * r, n)
        } else {
            let z = 2.0 * rng.random::<f64>() - 1.0;
            let phi = rng.random::<f64>() * TAU;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let n = t.axis * z + t.e1 * (s * phi.cos()) + t.e2 * (s * phi.sin());
            let end = if z >= 0.0 { t.cap.b } else { t.cap.a };
            (end + n * r, n)
        };
        Sample { p, n, capsule: k }
    }

    /// `n` samples uniform on the boundary of the union of the capsules,
    /// restricted to those `accept` keeps.
    ///
    /// Drawn in [`CHUNKS`] chunks in parallel; chunk `c` uses an RNG seeded
    /// with `seed_of(c)`, so the result depends only on the seeds. A chunk
    /// gives up after `200 × its quota + 1000` draws (so a filter that keeps
    /// nothing returns fewer samples instead of hanging).
    pub fn sample_boundary<S, A>(&self, n: usize, seed_of: S, accept: A) -> Vec<Sample>
    where
        S: Fn(usize) -> u64 + Sync,
        A: Fn(&Sample) -> bool + Sync,
    {
        if self.tubes.is_empty() || n == 0 {
            return Vec::new();
        }
        let chunks: Vec<Vec<Sample>> = (0..CHUNKS)
            .into_par_iter()
            .map(|c| {
                let want = n / CHUNKS + usize::from(c < n % CHUNKS);
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed_of(c));
                let mut out = Vec::with_capacity(want);
                let max_draws = 200 * want + 1000;
                for _ in 0..max_draws {
                    if out.len() >= want {
                        break;
                    }
                    let s = self.sample_any(&mut rng);
                    if !self.inside_other(&s.p, s.capsule) && accept(&s) {
                        out.push(s);
                    }
                }
                out
            })
            .collect();
        chunks.concat()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distances() {
        let p = |x, y, z| Point::new(x, y, z);
        // Crossing segments at distance 1.
        let d = segment_segment_dist2(
            &p(-1.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
            &p(0.0, -1.0, 1.0),
            &p(0.0, 1.0, 1.0),
        );
        assert!((d - 1.0).abs() < 1e-12);
        // Parallel, overlapping.
        let d = segment_segment_dist2(
            &p(0.0, 0.0, 0.0),
            &p(2.0, 0.0, 0.0),
            &p(1.0, 2.0, 0.0),
            &p(3.0, 2.0, 0.0),
        );
        assert!((d - 4.0).abs() < 1e-12);
        // End to end.
        let d = segment_segment_dist2(
            &p(0.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
            &p(2.0, 0.0, 0.0),
            &p(3.0, 1.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-12);
        // Degenerate first segment.
        let d = segment_segment_dist2(
            &p(0.0, 3.0, 0.0),
            &p(0.0, 3.0, 0.0),
            &p(-1.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
        );
        assert!((d - 9.0).abs() < 1e-12);
    }

    #[test]
    fn capsule_samples_lie_on_surface_and_cover_caps() {
        let c = Capsule {
            a: Point::new(0.0, 0.0, 0.0),
            b: Point::new(0.0, 0.0, 2.0),
            r: 0.5,
        };
        let tubes = Tubes::new(&[c]);
        let s = tubes.sample_boundary(4000, |c| c as u64, |_| true);
        assert_eq!(s.len(), 4000);
        for x in &s {
            assert!(c.signed_distance(&x.p).abs() < 1e-12);
            assert!((c.normal_at(&x.p) - x.n).norm() < 1e-9);
        }
        // Area fraction of the caps: 4πr² / (2πrL + 4πr²) = 1/3.
        let caps = s.iter().filter(|x| x.p.z < 0.0 || x.p.z > 2.0).count();
        let f = caps as f64 / s.len() as f64;
        assert!((f - 1.0 / 3.0).abs() < 0.03, "cap fraction {f}");
    }
}
