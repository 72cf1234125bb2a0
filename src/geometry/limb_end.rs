//! Where a limb ends: how far the sampled surface round a ray from inside
//! the limb goes, and the limb's last nodes laid along that ray out to the
//! centre of its end cap. The key-frame extractor and the tracking both
//! end limbs by this one rule, so a key frame draws a limb as long as the
//! propagation then carries it.

use crate::geometry::kdtree::PointTree;
use crate::types::{Point, Vector};

/// Nodes further in from a limb's last axis node that give the axis its
/// direction: far enough to average over a node's placement, near enough
/// to follow a limb that bends.
pub const AXIS_DIRECTION_NODES: usize = 5;

/// How far along the ray from `origin` in the unit direction `u` the
/// surface around it goes: the farthest of the points within
/// `1.5 radius` of the ray, ahead of `origin` and within `limit` of it,
/// reached without a gap of more than `radius` along the ray (a limb, not
/// another part across its line). `None` when the points run on to
/// `limit`.
pub fn surface_end(
    points: &[Point],
    tree: &PointTree,
    origin: &Point,
    u: &Vector,
    radius: f64,
    limit: f64,
) -> Option<f64> {
    let mut along: Vec<f64> = Vec::new();
    tree.within(origin, limit, |j, _| {
        let d = points[j] - origin;
        let s = d.dot(u);
        if s >= 0.0 && (d - u * s).norm() <= 1.5 * radius {
            along.push(s);
        }
    });
    along.sort_by(f64::total_cmp);
    let mut end = 0.0;
    for s in along {
        if s - end > radius {
            return Some(end);
        }
        end = s;
    }
    (end < limit - radius).then_some(end)
}

/// The distance from `origin` along `u` at which a limb of `radius`
/// whose surface ends `end` out ([`surface_end`]) has the centre of its
/// end cap: one radius short of the end (the tip of a tube of that
/// radius round a bone ending there), never behind `origin`.
pub fn cap_centre(end: f64, radius: f64) -> f64 {
    (end - radius).max(0.0)
}

/// The new places of a limb's tail nodes (from its tip in), laid on the
/// ray from `origin` along `u` out to `reach` and spread as they were:
/// `arc[i]` is tail node `i`'s path length from `origin` along the old
/// tail (`arc[0]`, the tip's, the longest; input units).
pub fn tail_on_ray(origin: &Point, u: &Vector, reach: f64, arc: &[f64]) -> Vec<Point> {
    let length = arc.first().copied().unwrap_or(0.0).max(1e-12);
    arc.iter()
        .map(|&a| origin + u * (reach * a / length))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tube_ends_where_its_points_end_and_its_cap_a_radius_short() {
        // A tube of radius 0.05 along x from 0 to 1, sampled on its side.
        let mut pts = Vec::new();
        for i in 0..=200 {
            for k in 0..12 {
                let a = k as f64 * std::f64::consts::TAU / 12.0;
                pts.push(Point::new(i as f64 * 0.005, 0.05 * a.cos(), 0.05 * a.sin()));
            }
        }
        let tree = PointTree::new(&pts);
        let o = Point::new(0.5, 0.0, 0.0);
        let end = surface_end(&pts, &tree, &o, &Vector::x(), 0.05, 2.0).unwrap();
        assert!((end - 0.5).abs() < 0.006, "{end}");
        assert!((cap_centre(end, 0.05) - 0.45).abs() < 0.006);
        // Looking beyond the tube's reach: the points run on to the limit.
        assert!(surface_end(&pts, &tree, &o, &Vector::x(), 0.05, 0.3).is_none());
        let laid = tail_on_ray(&o, &Vector::x(), 0.4, &[0.2, 0.1, 0.0]);
        assert!((laid[0].x - 0.9).abs() < 1e-12 && (laid[1].x - 0.7).abs() < 1e-12);
    }
}
