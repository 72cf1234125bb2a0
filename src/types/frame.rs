//! One input frame: an unorganized point set with its arrival index and source.

use crate::types::Point;

/// One frame of the animated surface: an unorganized point set `P_t`.
///
/// Points are in the input's units (whatever they are; every scale-dependent
/// parameter is relative to the bounding-box diagonal). There is no point
/// correspondence between frames and the point count may change every frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// 0-based arrival index of the frame in the input stream.
    pub index: usize,
    /// Where the frame came from: a file path, or `stdin#k` for the k-th
    /// frame of standard input.
    pub source: String,
    /// The frame's points, all finite.
    pub points: Vec<Point>,
    /// What was repaired while reading (for example non-finite points
    /// dropped); carried into the frame's events as `warnings`.
    pub warnings: Vec<String>,
}

impl Frame {
    /// A frame without warnings.
    pub fn new(index: usize, source: impl Into<String>, points: Vec<Point>) -> Self {
        Frame {
            index,
            source: source.into(),
            points,
            warnings: Vec::new(),
        }
    }

    /// Axis-aligned bounding box `(min, max)` of the points, or `None` for an
    /// empty frame.
    pub fn bounds(&self) -> Option<(Point, Point)> {
        bounds(&self.points)
    }

    /// Length of the bounding-box diagonal (input units); 0 for an empty frame.
    pub fn diagonal(&self) -> f64 {
        diagonal(&self.points)
    }
}

/// Axis-aligned bounding box `(min, max)` of `points`, `None` if empty.
pub fn bounds(points: &[Point]) -> Option<(Point, Point)> {
    let first = *points.first()?;
    Some(
        points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
    )
}

/// Length of the bounding-box diagonal of `points`; 0 when empty.
pub fn diagonal(points: &[Point]) -> f64 {
    bounds(points).map_or(0.0, |(lo, hi)| (hi - lo).norm())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_of_unit_cube_corners() {
        let f = Frame::new(
            0,
            "t",
            vec![Point::new(0.0, 0.0, 0.0), Point::new(1.0, 1.0, 1.0)],
        );
        assert!((f.diagonal() - 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(Frame::new(0, "e", vec![]).bounds(), None);
    }
}
