//! Pictures of a frame: its points and skeleton from three orthographic
//! views (front x–z, side y–z, top x–y), junctions and endpoints marked.
//! PNG or SVG by the file's extension. No text (no font dependency).

use crate::types::skeleton::Skeleton;
use crate::types::Point;
use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use std::path::Path;

/// Colours of the drawing.
const POINT: RGBColor = RGBColor(170, 170, 180);
const EDGE: RGBColor = RGBColor(20, 60, 160);
const JUNCTION: RGBColor = RGBColor(220, 30, 30);
const ENDPOINT: RGBColor = RGBColor(20, 160, 60);
const TRUTH: RGBColor = RGBColor(240, 140, 20);

/// Draws `points` (grey), the ground-truth bones `truth` (orange segments,
/// drawn first, so under the skeleton) and `skeleton` (blue edges, red
/// junctions, green endpoints, black dots for isolated nodes) into `path`
/// (`.png` or `.svg`), three views side by side, each `panel` pixels
/// square. At most 30,000 points are drawn (evenly strided).
pub fn render(
    points: &[Point],
    truth: &[[Point; 2]],
    skeleton: Option<&Skeleton>,
    path: &Path,
    panel: u32,
) -> crate::Result<()> {
    let size = (3 * panel, panel);
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let err = |message: String| crate::Error::Render {
        path: path.display().to_string(),
        message,
    };
    if svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw(&root, points, truth, skeleton).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw(&root, points, truth, skeleton).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    points: &[Point],
    truth: &[[Point; 2]],
    skeleton: Option<&Skeleton>,
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let all: Vec<Point> = points
        .iter()
        .chain(skeleton.map_or(&[][..], |s| &s.nodes[..]))
        .chain(truth.iter().flatten())
        .copied()
        .collect();
    let Some((lo, hi)) = crate::types::frame::bounds(&all) else {
        return Ok(());
    };
    let extent = (hi - lo).max().max(1e-12);
    let centre = nalgebra::center(&lo, &hi);
    let panels = root.split_evenly((1, 3));
    let views: [(usize, usize); 3] = [(0, 2), (1, 2), (0, 1)];
    let stride = (points.len() / 30_000).max(1);
    for (area, (u, v)) in panels.iter().zip(views) {
        let (w, h) = area.dim_in_pixel();
        let side = w.min(h) as f64 * 0.9;
        let px = |p: &Point| -> (i32, i32) {
            let x = (p[u] - centre[u]) / extent * side + w as f64 / 2.0;
            let y = h as f64 / 2.0 - (p[v] - centre[v]) / extent * side;
            (x as i32, y as i32)
        };
        area.draw(&Rectangle::new(
            [(0, 0), (w as i32 - 1, h as i32 - 1)],
            RGBColor(225, 225, 225),
        ))
        .map_err(e)?;
        for p in points.iter().step_by(stride) {
            area.draw(&Pixel::new(px(p), POINT)).map_err(e)?;
        }
        for [a, b] in truth {
            area.draw(&PathElement::new(vec![px(a), px(b)], TRUTH.stroke_width(3)))
                .map_err(e)?;
        }
        let Some(s) = skeleton else { continue };
        for &[a, b] in &s.edges {
            area.draw(&PathElement::new(
                vec![px(&s.nodes[a]), px(&s.nodes[b])],
                EDGE.stroke_width(2),
            ))
            .map_err(e)?;
        }
        for (k, d) in s.degrees().into_iter().enumerate() {
            let style = match d {
                0 => {
                    area.draw(&Circle::new(px(&s.nodes[k]), 1, BLACK.filled()))
                        .map_err(e)?;
                    continue;
                }
                1 => ENDPOINT.filled(),
                d if d >= 3 => JUNCTION.filled(),
                _ => continue,
            };
            area.draw(&Circle::new(px(&s.nodes[k]), 4, style))
                .map_err(e)?;
        }
    }
    Ok(())
}
