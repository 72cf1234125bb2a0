//! The solid behind a surface seen from one side: what a single-view
//! scan's half shells stand for.
//!
//! A scan shows the side of the body that faces its camera, and a ray from
//! the camera meets that surface once: the points are a height field over
//! the image plane. The body lies behind it. Its depth there is not seen;
//! the round-body prior gives it: a part whose silhouette is `2 r` wide at
//! a place is round there, as deep as it is wide, its back the mirror of
//! its front, so that a limb's half tube becomes the whole tube and its
//! axis lies at the centre of the circle the visible arc belongs to, not
//! on the visible side.
//!
//! 1. **View** ([`view_direction`]): the direction along which the fewest
//!    points lie stacked behind one another (a height field has one layer,
//!    a wrong view stacks the front and the sides), turned towards the
//!    side its outline turns away from (a body seen from outside curves
//!    away from its camera towards its silhouette).
//! 2. **Silhouette**: the image-plane cells the points fall in, closed by
//!    [`SolidParams::closing`] cells, and the visible surface's height in
//!    each.
//! 3. **Solid** ([`solid_behind`]): each cell's distance `b` to the
//!    silhouette's outline and local radius `r` (the widest disc inside
//!    the silhouette that covers it); the voxels from the visible surface
//!    back by the chord of a circle of radius `r` at `b` in from its edge,
//!    `2 sqrt(b (2 r − b))`; then each voxel's depth as for a closed body.
//!
//! An experiment, not the default key extractor (docs/results.md): on the
//! real scans it draws the body inside the visible side where the level
//! sets tangle, but misses more of what the scan shows.

use crate::geometry::kdtree::PointTree;
use crate::geometry::sections::plane_basis;
use crate::geometry::voxels::Grid;
use crate::keyframe::solid::{sampling_spacing, voxel_box, Solid, SolidParams};
use crate::types::{Point, Vector};

/// Directions tried first for the view, spread evenly over a half sphere
/// (a view and its opposite stack the points alike): about 16° apart.
pub const VIEW_DIRECTIONS: usize = 64;

/// Rounds that look again round the best view so far, each in a cap as
/// wide as the last round's gaps.
pub const VIEW_REFINEMENTS: usize = 2;

/// Directions a refining round tries.
const VIEW_DIRECTIONS_A_ROUND: usize = 16;

/// Points the view is judged on (a strided subsample).
const VIEW_SAMPLE: usize = 1500;

/// The golden angle (radians): consecutive points of a Fibonacci lattice
/// turn by it.
const GOLDEN_ANGLE: f64 = 2.399_963_229_728_653;

/// Two points are beside each other in the image plane within this many
/// sampling spacings of the points judged.
const STACK_BESIDE: f64 = 1.5;

/// ... and stacked when farther apart in depth than this many spacings: a
/// surface seen from the view rises that steeply only at its outline
/// (and the scan's noise, about a spacing, stays below it).
const STACK_DEPTH: f64 = 6.0;

/// Neighbours whose centroid, near the silhouette, lies on the camera's
/// side of a point ([`view_direction`]'s turn).
const BULGE_NEIGHBOURS: usize = 16;

/// Cells from the centre of a silhouette's outer cell to its outline: the
/// distance transform measures to the centre of the nearest cell outside,
/// a cell beyond a cell half covered by points (half a cell) whose points
/// lie anywhere in it (half a cell more). Taken off, a part is as wide,
/// and so as deep, as its points show.
const OUTLINE_INSET: f64 = 1.0;

/// Empty voxels round the solid, as for a closed body.
const MARGIN: usize = 2;

/// The direction from the body towards the camera of a single-view
/// surface (unit; see the module documentation), or `None` for fewer than
/// four points or a cloud without extent.
pub fn view_direction(points: &[Point], tree: &PointTree) -> Option<Vector> {
    if points.len() < 4 {
        return None;
    }
    let spacing = sampling_spacing(points, tree);
    if spacing <= 0.0 {
        return None;
    }
    let stride = (points.len() / VIEW_SAMPLE).max(1);
    let sample: Vec<Point> = points.iter().step_by(stride).copied().collect();
    // Judged on the sample, whose spacing is wider than the cloud's.
    let spacing = spacing * (stride as f64).sqrt();
    let mut best: Option<(usize, Vector)> = None;
    let consider = |v: Vector, best: &mut Option<(usize, Vector)>| {
        let s = stacked(&sample, &v, spacing);
        if best.is_none_or(|(b, _)| s < b) {
            *best = Some((s, v));
        }
    };
    for v in half_sphere(VIEW_DIRECTIONS) {
        consider(v, &mut best);
    }
    // Each round looks again round the best so far, in a cap as wide as
    // the last round's gaps between directions.
    let mut gap = (4.0 / VIEW_DIRECTIONS as f64).sqrt();
    for _ in 0..VIEW_REFINEMENTS {
        let (_, centre) = best?;
        let (e1, e2) = plane_basis(&centre);
        for k in 0..VIEW_DIRECTIONS_A_ROUND {
            let r = gap * ((k as f64 + 0.5) / VIEW_DIRECTIONS_A_ROUND as f64).sqrt();
            let a = k as f64 * GOLDEN_ANGLE;
            let v = (centre + e1 * (r * a.cos()) + e2 * (r * a.sin())).normalize();
            consider(v, &mut best);
        }
        gap /= (VIEW_DIRECTIONS_A_ROUND as f64).sqrt();
    }
    let (_, v) = best?;
    // The camera is on the side the outline turns away from: a body seen
    // from outside curves away from its camera towards its silhouette, so
    // there a point's neighbours (all on the silhouette's inner side) lie
    // nearer the camera than it does.
    let towards: f64 = sample
        .iter()
        .map(|q| {
            let near = tree.nearest_n(q, BULGE_NEIGHBOURS);
            let c = near
                .iter()
                .fold(Vector::zeros(), |a, &(i, _)| a + points[i].coords)
                / near.len().max(1) as f64;
            (c - q.coords).dot(&v)
        })
        .sum();
    Some(if towards >= 0.0 { v } else { -v })
}

/// How many of `points` have another point beside them in the image
/// plane of view `v` (within [`STACK_BESIDE`] spacings) but far from them
/// in depth (beyond [`STACK_DEPTH`]): points stacked along the view, which
/// a surface seen from `v` does not have.
fn stacked(points: &[Point], v: &Vector, spacing: f64) -> usize {
    let (e1, e2) = plane_basis(v);
    let beside = STACK_BESIDE * spacing;
    let apart = STACK_DEPTH * spacing;
    let flat: Vec<(f64, f64, f64)> = points
        .iter()
        .map(|q| (q.coords.dot(&e1), q.coords.dot(&e2), q.coords.dot(v)))
        .collect();
    let key = |x: f64, y: f64| ((x / beside).floor() as i64, (y / beside).floor() as i64);
    let mut cells: std::collections::HashMap<(i64, i64), Vec<usize>> =
        std::collections::HashMap::new();
    for (i, &(x, y, _)) in flat.iter().enumerate() {
        cells.entry(key(x, y)).or_default().push(i);
    }
    let mut count = 0;
    for &(x, y, d) in &flat {
        let (cx, cy) = key(x, y);
        let stacked = (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                cells.get(&(cx + dx, cy + dy)).is_some_and(|ids| {
                    ids.iter().any(|&j| {
                        let (xj, yj, dj) = flat[j];
                        (xj - x).powi(2) + (yj - y).powi(2) <= beside * beside
                            && (dj - d).abs() > apart
                    })
                })
            })
        });
        count += stacked as usize;
    }
    count
}

/// `n` directions spread evenly over the half sphere `z ≥ 0` (a Fibonacci
/// lattice), in a fixed order.
fn half_sphere(n: usize) -> Vec<Vector> {
    (0..n)
        .map(|i| {
            let z = (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let a = i as f64 * GOLDEN_ANGLE;
            Vector::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

/// The solid behind `points`, a surface seen from `+z` (the camera far up
/// the z axis; rotate the points first): see the module documentation.
/// Its voxels are those of a closed body's solid ([`Solid::new`]), and it
/// counts as closed. `None` for a cloud without extent.
pub fn solid_behind(points: &[Point], tree: &PointTree, p: &SolidParams) -> Option<Solid> {
    let (lo, hi, h) = voxel_box(points, tree, p)?;
    // The image plane: one layer of cells over x and y.
    let mut plane = Grid::covering(
        &Point::new(lo.x, lo.y, 0.0),
        &Point::new(hi.x, hi.y, 0.0),
        h,
        MARGIN + p.closing,
    );
    plane.dims[2] = 1;
    plane.origin.z = 0.0;
    let cells = plane.len();
    let mut heights: Vec<Vec<f64>> = vec![Vec::new(); cells];
    for q in points {
        if let Some(i) = plane.voxel_of(&Point::new(q.x, q.y, 0.0)) {
            heights[i].push(q.z);
        }
    }
    let hit: Vec<bool> = heights.iter().map(|z| !z.is_empty()).collect();
    let silhouette = closed_cells(&plane, &hit, p.closing);
    // The visible surface's height in each cell: the median of its points',
    // filled in from the neighbours where the closing added the cell.
    let mut front: Vec<Option<f64>> = heights
        .iter_mut()
        .map(|z| {
            if z.is_empty() {
                return None;
            }
            z.sort_by(f64::total_cmp);
            Some(z[z.len() / 2])
        })
        .collect();
    fill_from_neighbours(&plane, &silhouette, &mut front);
    // Each cell's distance to the silhouette's outline.
    let outside: Vec<bool> = silhouette.iter().map(|s| !s).collect();
    let edge: Vec<f64> = plane
        .squared_distance_to(&outside)
        .into_iter()
        .map(|d2| {
            if d2.is_finite() {
                (d2.sqrt() - OUTLINE_INSET).max(0.0) * h
            } else {
                0.0
            }
        })
        .collect();
    let radius = local_radius(&plane, &edge);
    // A round part of radius `r` seen from the front: at distance `b` in
    // from its outline its front and back lie `sqrt(b (2 r - b))` above
    // and below its axis.
    let back = |i: usize| {
        let (b, r) = (edge[i], radius[i].max(edge[i]));
        front[i].map(|f| f - 2.0 * (b * (2.0 * r - b)).max(0.0).sqrt())
    };
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..cells {
        if let (true, Some(f), Some(b)) = (silhouette[i], front[i], back(i)) {
            zlo = zlo.min(b);
            zhi = zhi.max(f);
        }
    }
    if zlo > zhi {
        return None;
    }
    let grid = Grid::covering(
        &Point::new(lo.x, lo.y, zlo),
        &Point::new(hi.x, hi.y, zhi),
        h,
        MARGIN + p.closing,
    );
    let mut inside = vec![false; grid.len()];
    for (i, &s) in silhouette.iter().enumerate() {
        let (Some(f), Some(b), true) = (front[i], back(i), s) else {
            continue;
        };
        let c = plane.centre(i);
        let (Some(top), Some(bottom)) = (
            grid.voxel_of(&Point::new(c.x, c.y, f)),
            grid.voxel_of(&Point::new(c.x, c.y, b)),
        ) else {
            continue;
        };
        let [x, y, z_top] = grid.coords(top);
        let z_bottom = grid.coords(bottom)[2];
        for z in z_bottom..=z_top {
            inside[grid.index([x, y, z])] = true;
        }
    }
    Some(Solid::of_voxels(grid, inside, true))
}

/// `cells` of the one-layer grid `plane` grown by `layers` cells and shrunk
/// back (a morphological closing over the 8 neighbours in the plane): the
/// gaps of the sampling filled, the silhouette's outline kept.
fn closed_cells(plane: &Grid, cells: &[bool], layers: usize) -> Vec<bool> {
    let grown = plane.grown(cells, layers);
    let gaps: Vec<bool> = grown.iter().map(|c| !c).collect();
    plane.grown(&gaps, layers).iter().map(|g| !g).collect()
}

/// Each cell's local radius: the radius of the widest disc inside the
/// silhouette that covers it, `edge` being each cell's distance to the
/// silhouette's outline (input units; the widest first, each cell keeps the
/// first disc that reaches it). The radius of the part the cell lies
/// on, which the round prior makes as deep as it is wide.
fn local_radius(plane: &Grid, edge: &[f64]) -> Vec<f64> {
    let h = plane.h;
    let mut order: Vec<usize> = (0..edge.len()).filter(|&i| edge[i] > 0.0).collect();
    order.sort_by(|&a, &b| edge[b].total_cmp(&edge[a]).then(a.cmp(&b)));
    let mut radius = vec![0.0; edge.len()];
    let mut set = vec![false; edge.len()];
    let [nx, ny, _] = plane.dims;
    for i in order {
        let r = edge[i];
        let reach = (r / h).floor() as i64;
        let [x, y, _] = plane.coords(i);
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (cx, cy) = (x as i64 + dx, y as i64 + dy);
                if cx < 0 || cy < 0 || cx >= nx as i64 || cy >= ny as i64 {
                    continue;
                }
                if ((dx * dx + dy * dy) as f64) * h * h > r * r {
                    continue;
                }
                let j = plane.index([cx as usize, cy as usize, 0]);
                if !set[j] {
                    set[j] = true;
                    radius[j] = r;
                }
            }
        }
    }
    radius
}

/// The 8 neighbours of a cell in the image plane.
const PLANE_NEIGHBOURS: [[i32; 3]; 8] = [
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [1, 1, 0],
    [1, -1, 0],
    [-1, 1, 0],
    [-1, -1, 0],
];

/// Gives every cell of `silhouette` without a height the mean height of
/// its neighbours that have one, ring by ring inwards from the cells that
/// have one.
fn fill_from_neighbours(plane: &Grid, silhouette: &[bool], front: &mut [Option<f64>]) {
    loop {
        let mut filled = Vec::new();
        for i in 0..front.len() {
            if !silhouette[i] || front[i].is_some() {
                continue;
            }
            let (mut sum, mut n) = (0.0, 0);
            for d in PLANE_NEIGHBOURS {
                if let Some(f) = plane.offset(i, d).and_then(|j| front[j]) {
                    sum += f;
                    n += 1;
                }
            }
            if n > 0 {
                filled.push((i, sum / n as f64));
            }
        }
        if filled.is_empty() {
            return;
        }
        for (i, f) in filled {
            front[i] = Some(f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::test_shapes::cylinder;

    /// The visible half of a tube along x seen from `view`.
    fn half_tube(view: &Vector) -> Vec<Point> {
        cylinder(12_000)
            .into_iter()
            .filter(|p| Vector::new(0.0, p.y, p.z).dot(view) > 0.0)
            .collect()
    }

    #[test]
    fn the_view_of_a_half_tube_is_the_side_it_shows() {
        for view in [Vector::z(), Vector::new(0.0, -1.0, 0.4).normalize()] {
            let pts = half_tube(&view);
            let tree = PointTree::new(&pts);
            let v = view_direction(&pts, &tree).unwrap();
            assert!(v.dot(&view) > 0.95, "{v} for {view}");
        }
    }

    #[test]
    fn the_solid_behind_a_half_tube_is_deepest_on_its_axis() {
        let pts = half_tube(&Vector::z());
        let tree = PointTree::new(&pts);
        let s = solid_behind(&pts, &tree, &SolidParams::default()).unwrap();
        assert!(s.closed);
        let axis = s.grid.voxel_of(&Point::new(0.0, 0.0, 0.0)).unwrap();
        assert!(s.inside[axis]);
        // As deep as the tube's radius, and nothing deeper off the axis.
        assert!(
            (s.depth[axis] - 0.1).abs() < 2.5 * s.grid.h,
            "{}",
            s.depth[axis]
        );
        let deepest = s.depth.iter().copied().fold(0.0, f64::max);
        assert!(s.depth[axis] >= deepest - 1.5 * s.grid.h, "{deepest}");
    }

    /// The skeleton of a half tube runs along the tube's axis, a radius
    /// behind the visible side, not on it.
    #[test]
    fn a_half_tube_is_drawn_on_its_axis() {
        let view = Vector::new(0.0, -1.0, 0.4).normalize();
        let pts = half_tube(&view);
        let s = crate::keyframe::seen_solid_skeleton(
            &pts,
            &crate::keyframe::KeyframeParams::default(),
            &mut |_, _| {},
        )
        .expect("a cloud with extent");
        let t = s.topology();
        assert_eq!((t.endpoints, t.junctions, t.loops), (2, 0, 0), "{t:?}");
        // Away from the open ends, where a tip meets the rim.
        for n in s.nodes.iter().filter(|n| n.x.abs() < 0.9) {
            let off_axis = (n.y * n.y + n.z * n.z).sqrt();
            assert!(
                off_axis < 0.04,
                "{n} is {off_axis} off the axis (radius 0.1)"
            );
        }
        let reach = s.nodes.iter().map(|n| n.x).fold(0.0, f64::max);
        assert!(reach > 0.8, "the branch stops at x = {reach} of 1");
    }
}
