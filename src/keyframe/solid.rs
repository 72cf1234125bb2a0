//! The body as a solid: the voxels the sampled surface encloses, and each
//! voxel's depth (its distance to the outside).
//!
//! Voxels that hold a point are the shell; the shell thickened by
//! [`SolidParams::closing`] voxels keeps out a flood from the grid's border,
//! which fills the outside; what the flood does not reach is the solid.
//! A surface that does not close (a single-view scan's half shell) lets the
//! flood in everywhere: then the solid is the thickened shell alone, which
//! [`Solid::closed`] tells. The slits of a closed solid, where two parts
//! touch across less than the thickened shell, are marked
//! ([`crate::keyframe::contact`]), not removed: the key frame parts the
//! solid there only where its skeleton needs it.

use crate::geometry::kdtree::PointTree;
use crate::geometry::voxels::Grid;
use crate::types::Point;

/// How a frame is made a solid; lengths in sampling spacings (the median
/// distance from a point to its nearest neighbour) or in voxels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolidParams {
    /// Voxel side, in sampling spacings: wide enough that the shell of a
    /// randomly sampled surface has no gap a face step passes through once
    /// thickened by `closing`.
    pub voxel: f64,
    /// Most voxels along the longest side of the bounding box (a bound on
    /// the time of dense frames).
    pub max_cells: usize,
    /// Layers of voxels the shell is thickened by before the flood.
    pub closing: usize,
    /// The surface counts as closed when voxels beyond the thickened shell
    /// make up at least this share of the solid.
    pub min_interior: f64,
    /// Whether a closed solid's slits, where two parts touch, are marked
    /// ([`Solid::slit`]) for the key frame to part the solid where its
    /// skeleton crosses one ([`crate::keyframe::contact`]).
    pub part_contacts: bool,
}

impl Default for SolidParams {
    fn default() -> Self {
        SolidParams {
            voxel: 3.0,
            max_cells: 160,
            closing: 1,
            min_interior: 0.02,
            part_contacts: true,
        }
    }
}

/// The bounding box of `points` and the voxel side over it: [`SolidParams::voxel`]
/// sampling spacings, or the side that keeps [`SolidParams::max_cells`]
/// along the longest side if that is wider. `None` for a cloud without
/// extent.
pub fn voxel_box(
    points: &[Point],
    tree: &PointTree,
    p: &SolidParams,
) -> Option<(Point, Point, f64)> {
    let (lo, hi) = crate::types::frame::bounds(points)?;
    let extent = (hi - lo).max();
    if extent <= 0.0 {
        return None;
    }
    let h = (p.voxel * sampling_spacing(points, tree)).max(extent / p.max_cells.max(1) as f64);
    Some((lo, hi, h))
}

/// A frame as a solid of voxels.
#[derive(Debug, Clone)]
pub struct Solid {
    /// The voxel grid over the frame.
    pub grid: Grid,
    /// Per voxel: inside the body.
    pub inside: Vec<bool>,
    /// Per voxel: distance to the nearest outside voxel, input units (0
    /// outside).
    pub depth: Vec<f64>,
    /// Whether the surface closes round an interior ([`SolidParams::min_interior`]).
    pub closed: bool,
    /// Per voxel: in a slit between two parts that touch
    /// ([`crate::keyframe::contact::slit_voxels`]; `None` where
    /// [`SolidParams::part_contacts`] is off or the surface does not close).
    pub slit: Option<Vec<bool>>,
}

/// Empty voxels kept round the frame, so the flood goes all the way round.
const MARGIN: usize = 2;

/// Points whose nearest neighbour sets the sampling spacing (a strided
/// subsample: the median of a few thousand is as good as of all).
const SPACING_SAMPLE: usize = 2000;

/// The median distance from a point of `points` to its nearest other
/// point.
pub fn sampling_spacing(points: &[Point], tree: &PointTree) -> f64 {
    let stride = (points.len() / SPACING_SAMPLE).max(1);
    let mut d: Vec<f64> = points
        .iter()
        .step_by(stride)
        .filter_map(|p| tree.nearest_n(p, 2).get(1).map(|x| x.1))
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

impl Solid {
    /// The solid `points` enclose (see the module documentation), or `None`
    /// for a frame without extent.
    pub fn new(points: &[Point], tree: &PointTree, p: &SolidParams) -> Option<Self> {
        let (lo, hi, h) = voxel_box(points, tree, p)?;
        let grid = Grid::covering(&lo, &hi, h, MARGIN + p.closing);
        let mut shell = vec![false; grid.len()];
        for q in points {
            if let Some(i) = grid.voxel_of(q) {
                shell[i] = true;
            }
        }
        let thick = grid.grown(&shell, p.closing);
        let open: Vec<bool> = thick.iter().map(|t| !t).collect();
        let outside = grid.flood_from_border(&open);
        let inside: Vec<bool> = outside.iter().map(|o| !o).collect();
        let solid = inside.iter().filter(|&&x| x).count();
        let interior = inside.iter().zip(&thick).filter(|(&i, &t)| i && !t).count();
        let closed = solid > 0 && interior as f64 >= p.min_interior * solid as f64;
        let slit = (closed && p.part_contacts).then(|| {
            let normals =
                crate::keyframe::contact::outward_normals(points, tree, &grid, &outside, p.closing);
            crate::keyframe::contact::slit_voxels(points, tree, &normals, &grid, &inside, p.closing)
        });
        let mut body = Solid::of_voxels(grid, inside, closed);
        body.slit = slit;
        Some(body)
    }

    /// The solid of the voxels of `grid` where `inside` holds, each voxel's
    /// depth its distance to the nearest voxel outside.
    pub fn of_voxels(grid: Grid, inside: Vec<bool>, closed: bool) -> Self {
        let outside: Vec<bool> = inside.iter().map(|i| !i).collect();
        let h = grid.h;
        let depth = grid
            .squared_distance_to(&outside)
            .into_iter()
            .map(|d2| if d2.is_finite() { d2.sqrt() * h } else { 0.0 })
            .collect();
        Solid {
            grid,
            inside,
            depth,
            closed,
            slit: None,
        }
    }

    /// The solid without the voxels where `cut` (one flag a voxel) holds,
    /// its depths measured anew; it has no slits of its own.
    pub fn without(&self, cut: &[bool]) -> Self {
        debug_assert_eq!(cut.len(), self.inside.len());
        let inside = self
            .inside
            .iter()
            .zip(cut)
            .map(|(&i, &c)| i && !c)
            .collect();
        Solid::of_voxels(self.grid.clone(), inside, self.closed)
    }
}

impl Solid {
    /// The least depth along the segment `a`–`b` (sampled every half
    /// voxel; 0 where it leaves the solid or the grid).
    pub fn shallowest_on_segment(&self, a: &Point, b: &Point) -> f64 {
        let steps = (((b - a).norm() / (0.5 * self.grid.h)).ceil() as usize).max(1);
        (0..=steps)
            .map(|k| {
                let x = a + (b - a) * (k as f64 / steps as f64);
                self.grid.voxel_of(&x).map_or(0.0, |i| self.depth[i])
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::test_shapes::{capped_tube, cylinder};

    #[test]
    fn a_closed_tube_is_a_solid_deepest_on_its_axis() {
        let pts = capped_tube(12_000);
        let tree = PointTree::new(&pts);
        let s = Solid::new(&pts, &tree, &SolidParams::default()).unwrap();
        assert!(s.closed);
        let axis = s.grid.voxel_of(&Point::new(0.0, 0.0, 0.0)).unwrap();
        assert!(s.inside[axis]);
        let deepest = s.depth.iter().copied().fold(0.0, f64::max);
        assert!(
            s.depth[axis] >= deepest - s.grid.h,
            "{} {deepest}",
            s.depth[axis]
        );
        // About the tube's radius (the thickened shell adds a voxel or so).
        assert!(
            (s.depth[axis] - 0.1).abs() < 2.5 * s.grid.h,
            "{}",
            s.depth[axis]
        );
    }

    #[test]
    fn an_open_tube_encloses_nothing() {
        let pts = cylinder(12_000);
        let half: Vec<Point> = pts.into_iter().filter(|p| p.y > 0.0).collect();
        let tree = PointTree::new(&half);
        let s = Solid::new(&half, &tree, &SolidParams::default()).unwrap();
        assert!(!s.closed);
    }
}
