//! Planar cross-sections of a sampled surface: the points in a slab
//! perpendicular to an axis, the connected piece round a point, and the
//! circle fitted to it.

use crate::geometry::circle::circle_fit;
use crate::geometry::kdtree::PointTree;
use crate::geometry::neighbour_graph::NeighbourGraph;
use crate::types::Point;

/// A cross-section of the surface: the circle fitted to the points of one
/// connected piece of a planar slab.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Centre of the fitted circle, in the slab's plane.
    pub centre: Point,
    /// Its radius.
    pub radius: f64,
    /// Points in the piece.
    pub count: usize,
    /// Root mean square distance of the piece's points from the circle.
    pub rms: f64,
}

/// Where [`section`] cuts: the plane through `through` perpendicular to the
/// unit vector `normal`, thickened to `half_width` either side, out to
/// `reach` from `through`, with `trim_rounds` rounds of trimming.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slab {
    /// A point of the plane (the skeleton node).
    pub through: Point,
    /// Unit normal of the plane (the skeleton's direction there).
    pub normal: crate::types::Vector,
    /// Half the slab's thickness.
    pub half_width: f64,
    /// How far from `through` the section may reach.
    pub reach: f64,
    /// Distance from `through` to the surface ([`PointTree::depth`]):
    /// where the search for the slab's point nearest to it starts.
    pub depth: f64,
    /// Rounds of refitting on the points near the last circle.
    pub trim_rounds: usize,
}

/// Two unit vectors `(e1, e2)` that span the plane perpendicular to unit
/// `v`, `(e1, e2, v)` a right-handed frame: `e1 = v × x` (`v × y` where
/// `v` lies near x, so that the product does not vanish), `e2 = v × e1`.
pub fn plane_basis(v: &crate::types::Vector) -> (crate::types::Vector, crate::types::Vector) {
    let helper = if v.x.abs() < 0.9 {
        crate::types::Vector::x()
    } else {
        crate::types::Vector::y()
    };
    let e1 = v.cross(&helper).normalize();
    (e1, v.cross(&e1))
}

/// The cross-section of the surface in `slab` (through `x`, perpendicular
/// to the unit vector `t`): the points within `half_width` of that plane
/// and `reach` of `x`, the connected piece (along `g`'s links inside the slab) of the one
/// nearest to `x`, and the circle fitted to it ([`circle_fit`], in the
/// plane: a half ring seen from one side gives about the same centre as
/// the whole). With `trim_rounds`, the fit is repeated that many times on
/// the points within 2.5 × the median distance from the last circle (the
/// section of the part the node is in, without a neighbouring part the
/// slab also cuts). `None` when the piece runs out to `reach` (not a closed
/// section round `x`: a junction, or the plane cuts along a part), has
/// fewer than 8 points, the trimming keeps less than half of them, or the
/// fit is degenerate.
pub fn section(
    points: &[Point],
    tree: &PointTree,
    g: &NeighbourGraph,
    slab: &Slab,
) -> Option<Section> {
    let Slab {
        through: x,
        normal: t,
        half_width,
        reach,
        depth,
        trim_rounds,
    } = *slab;
    let (x, t) = (&x, &t);
    let reach2 = reach * reach;
    let in_slab = |j: usize| {
        let d = points[j] - x;
        d.dot(t).abs() <= half_width && d.norm_squared() <= reach2
    };
    // The slab's point nearest to `x`, looked for in spheres growing from
    // about the surface's distance out to `reach` (the slab is never
    // gathered whole: on a thick part the sphere of `reach` holds
    // thousands of points, the slab's piece a few hundred).
    // A NaN or empty reach has no section (and would never be reached).
    if !reach.is_finite() || reach <= 0.0 {
        return None;
    }
    let mut r = (1.5 * depth + g.spacing).min(reach);
    if r.is_nan() || r <= 0.0 {
        r = reach;
    }
    let seed = loop {
        let mut best: Option<(f64, usize)> = None;
        tree.within(x, r, |j, _| {
            if in_slab(j) {
                let d2 = (points[j] - x).norm_squared();
                if best.is_none_or(|(b, i)| d2.total_cmp(&b).then(j.cmp(&i)).is_lt()) {
                    best = Some((d2, j));
                }
            }
        });
        match best {
            Some((_, j)) => break j,
            None if r >= reach => return None,
            None => r = (2.0 * r).min(reach),
        }
    };
    // The connected piece of the slab round the seed, along `g`'s links.
    let mut seen = vec![false; points.len()];
    let mut piece = vec![seed];
    seen[seed] = true;
    let mut k = 0;
    let edge = 0.9 * reach;
    while k < piece.len() {
        let u = piece[k];
        k += 1;
        if (points[u] - x).norm() > edge {
            return None;
        }
        for (v, _) in g.neighbours(u) {
            if !seen[v] && in_slab(v) {
                seen[v] = true;
                piece.push(v);
            }
        }
    }
    if piece.len() < 8 {
        return None;
    }
    let (e1, e2) = plane_basis(t);
    let uv: Vec<(f64, f64)> = piece
        .iter()
        .map(|&j| {
            let d = points[j] - x;
            (d.dot(&e1), d.dot(&e2))
        })
        .collect();
    let fit = |keep: &[bool]| -> Option<(f64, f64, f64)> {
        let kept: Vec<(f64, f64)> = uv
            .iter()
            .zip(keep)
            .filter(|(_, &k)| k)
            .map(|(&p, _)| p)
            .collect();
        circle_fit(&kept)
    };
    let residual = |&(u, v): &(f64, f64), (cu, cv, radius): (f64, f64, f64)| {
        ((u - cu).hypot(v - cv) - radius).abs()
    };
    // Trimmed fit: the circle of the part the node is in, not pulled by a
    // neighbouring part the slab also cuts (an arm beside a scan's torso).
    let mut keep = vec![true; uv.len()];
    let mut circle = fit(&keep)?;
    for _ in 0..trim_rounds {
        let mut res: Vec<f64> = uv.iter().map(|p| residual(p, circle)).collect();
        let mut sorted = res.clone();
        sorted.sort_by(f64::total_cmp);
        let cut = (2.5 * sorted[sorted.len() / 2]).max(0.5 * g.spacing);
        for (k, r) in keep.iter_mut().zip(res.iter_mut()) {
            *k = *r <= cut;
        }
        if keep.iter().filter(|&&k| k).count() < (uv.len() / 2).max(8) {
            return None;
        }
        circle = fit(&keep)?;
    }
    let (cu, cv, radius) = circle;
    let kept: Vec<f64> = uv
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(p, _)| residual(p, circle))
        .collect();
    let sq: f64 = kept.iter().map(|r| r * r).sum();
    Some(Section {
        centre: x + e1 * cu + e2 * cv,
        radius,
        count: kept.len(),
        rms: (sq / kept.len() as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tube's section is its ring; a NaN node or reach has none (and
    /// does not hang the search).
    #[test]
    fn sections_of_a_tube_and_of_nan() {
        let pts = crate::lab::test_shapes::cylinder(6000);
        let tree = PointTree::new(&pts);
        let g = NeighbourGraph::new(&pts, &tree, 6, 1.5);
        let slab = Slab {
            through: Point::new(0.1, 0.02, 0.0),
            normal: crate::types::Vector::x(),
            half_width: 0.01,
            reach: 0.3,
            depth: tree.depth(&Point::new(0.1, 0.02, 0.0)),
            trim_rounds: 2,
        };
        let s = section(&pts, &tree, &g, &slab).expect("a ring");
        assert!(
            (s.centre - Point::new(0.1, 0.0, 0.0)).norm() < 0.005,
            "{:?}",
            s.centre
        );
        assert!((s.radius - 0.1).abs() < 0.005);
        let nan = Point::new(f64::NAN, 0.0, 0.0);
        assert!(section(
            &pts,
            &tree,
            &g,
            &Slab {
                through: nan,
                ..slab
            }
        )
        .is_none());
        assert!(section(
            &pts,
            &tree,
            &g,
            &Slab {
                reach: f64::NAN,
                ..slab
            }
        )
        .is_none());
    }
}
