//! Shapes the unit tests share.

use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// `n` points spread evenly (an R2 low-discrepancy sequence over length
/// and angle) on a cylinder of radius 0.1 round the x axis, x in −1..1.
pub fn cylinder(n: usize) -> Vec<Point> {
    (0..n)
        .map(|i| {
            let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
            let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
            Point::new(2.0 * t - 1.0, 0.1 * a.cos(), 0.1 * a.sin())
        })
        .collect()
}

/// The [`cylinder`] of `n` points with its ends capped by discs of
/// `n / 10` points each: a closed tube.
pub fn capped_tube(n: usize) -> Vec<Point> {
    let mut pts = cylinder(n);
    for k in 0..n / 10 {
        let a = k as f64 * 2.399_963_229_728_653;
        let r = 0.1 * ((k as f64 + 0.5) / (n / 10) as f64).sqrt();
        for x in [-1.0, 1.0] {
            pts.push(Point::new(x, r * a.cos(), r * a.sin()));
        }
    }
    pts
}

/// A straight chain of `n` nodes 0.05 apart along x, at height `y`.
pub fn line(n: usize, y: f64) -> Skeleton {
    Skeleton::new(
        (0..n)
            .map(|k| Point::new(k as f64 * 0.05, y, 0.0))
            .collect(),
        (0..n - 1).map(|k| [k, k + 1]).collect(),
    )
}

/// A chain of `n` nodes from the origin to `len` along x, bent towards y
/// by `bend` at its far end (`y = bend · u²`, `u` in 0..1).
pub fn bent(n: usize, bend: f64, len: f64) -> Skeleton {
    Skeleton::new(
        (0..n)
            .map(|k| {
                let u = k as f64 / (n - 1) as f64;
                Point::new(u * len, bend * u * u, 0.0)
            })
            .collect(),
        (0..n - 1).map(|k| [k, k + 1]).collect(),
    )
}
