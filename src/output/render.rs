//! Pictures of frames: points and skeleton from three orthographic views
//! (front x–z, side y–z, top x–y), junctions and endpoints marked, each
//! view labelled, a caption over each row and a legend under the picture.
//! One row is one frame ([`render`]); several rows make a contact sheet of
//! a sequence ([`render_sheet`]). PNG or SVG by the file's extension.

use crate::output::glyphs;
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
const FRAME_LINE: RGBColor = RGBColor(225, 225, 225);
const TEXT: RGBColor = RGBColor(40, 40, 40);

/// Most points drawn a view (evenly strided): enough to show the surface.
const MAX_POINTS: usize = 30_000;
/// Share of a view's side the drawing fills (a margin round it).
const FILL: f64 = 0.9;
/// Screen pixels per font pixel of the labels.
const FONT_SCALE: i32 = 2;
/// Height of a caption or legend strip, in screen pixels.
const STRIP: u32 = 24;
/// Radius of the dots marking junctions and endpoints, in pixels.
const MARK: i32 = 4;

/// The three views: the axes drawn across and up, and their label.
const VIEWS: [(usize, usize, &str); 3] =
    [(0, 2, "front x-z"), (1, 2, "side y-z"), (0, 1, "top x-y")];

/// One row of a picture: a frame's points, the rig's bones (drawn under
/// the skeleton), its skeleton and a caption (frame, stage, what it shows).
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    /// The frame's points.
    pub points: &'a [Point],
    /// Ground-truth bones, as segments.
    pub truth: &'a [[Point; 2]],
    /// The skeleton, if any.
    pub skeleton: Option<&'a Skeleton>,
    /// Written over the row (may be empty).
    pub caption: &'a str,
}

/// Draws `points` (grey), the ground-truth bones `truth` (orange segments,
/// under the skeleton) and `skeleton` (blue edges, red junctions, green
/// endpoints, black dots for isolated nodes) into `path` (`.png` or
/// `.svg`), three views side by side, each `panel` pixels square.
pub fn render(
    points: &[Point],
    truth: &[[Point; 2]],
    skeleton: Option<&Skeleton>,
    path: &Path,
    panel: u32,
) -> crate::Result<()> {
    let row = Row {
        points,
        truth,
        skeleton,
        caption: "",
    };
    render_sheet(&[row], path, panel)
}

/// Draws `rows` one under the other (a contact sheet), each as in
/// [`render`] with its caption over it, and one legend at the bottom. All
/// rows share one scale, so sizes compare from row to row.
pub fn render_sheet(rows: &[Row], path: &Path, panel: u32) -> crate::Result<()> {
    let height = rows.len().max(1) as u32 * (panel + STRIP) + STRIP;
    let size = (3 * panel, height);
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let err = |message: String| crate::Error::Render {
        path: path.display().to_string(),
        message,
    };
    // A path that cannot be written fails here with the system's words.
    std::fs::File::create(path).map_err(|e| crate::Error::io(path.display(), e))?;
    if svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_sheet(&root, rows, panel).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_sheet(&root, rows, panel).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))
    }
}

/// The bounding box of everything drawn in `rows`.
fn extent(rows: &[Row]) -> Option<(Point, Point)> {
    let all: Vec<Point> = rows
        .iter()
        .flat_map(|r| {
            r.points
                .iter()
                .chain(r.skeleton.map_or(&[][..], |s| &s.nodes[..]))
                .chain(r.truth.iter().flatten())
        })
        .copied()
        .collect();
    crate::types::frame::bounds(&all)
}

fn draw_sheet<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[Row],
    panel: u32,
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let Some(bounds) = extent(rows) else {
        return Ok(());
    };
    for (k, row) in rows.iter().enumerate() {
        let top = k as i32 * (panel + STRIP) as i32;
        label(root, row.caption, (4, top + 4), TEXT)?;
        let area = root
            .clone()
            .shrink((0, top + STRIP as i32), (3 * panel, panel));
        draw_row(&area, row, bounds)?;
    }
    legend(
        root,
        (4, rows.len().max(1) as i32 * (panel + STRIP) as i32 + 4),
    )
}

fn draw_row<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    row: &Row,
    (lo, hi): (Point, Point),
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    let extent = (hi - lo).max().max(1e-12);
    let centre = nalgebra::center(&lo, &hi);
    let panels = root.split_evenly((1, 3));
    let stride = (row.points.len() / MAX_POINTS).max(1);
    for (area, (u, v, name)) in panels.iter().zip(VIEWS) {
        let (w, h) = area.dim_in_pixel();
        let side = w.min(h) as f64 * FILL;
        let px = |p: &Point| -> (i32, i32) {
            let x = (p[u] - centre[u]) / extent * side + w as f64 / 2.0;
            let y = h as f64 / 2.0 - (p[v] - centre[v]) / extent * side;
            (x as i32, y as i32)
        };
        area.draw(&Rectangle::new(
            [(0, 0), (w as i32 - 1, h as i32 - 1)],
            FRAME_LINE,
        ))
        .map_err(e)?;
        label(area, name, (4, 4), TEXT)?;
        for p in row.points.iter().step_by(stride) {
            area.draw(&Pixel::new(px(p), POINT)).map_err(e)?;
        }
        for [a, b] in row.truth {
            area.draw(&PathElement::new(vec![px(a), px(b)], TRUTH.stroke_width(3)))
                .map_err(e)?;
        }
        let Some(s) = row.skeleton else { continue };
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
            area.draw(&Circle::new(px(&s.nodes[k]), MARK, style))
                .map_err(e)?;
        }
    }
    Ok(())
}

/// Writes `text` with its top left corner at `at`, in the 5×7 font.
fn label<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    at: (i32, i32),
    colour: RGBColor,
) -> Result<(), String> {
    for (x, y) in glyphs::cells(text) {
        let (x, y) = (at.0 + x as i32 * FONT_SCALE, at.1 + y as i32 * FONT_SCALE);
        area.draw(&Rectangle::new(
            [(x, y), (x + FONT_SCALE - 1, y + FONT_SCALE - 1)],
            colour.filled(),
        ))
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The legend: a swatch and a word for each thing drawn.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (mut x, y): (i32, i32),
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    let items = [
        (POINT, "points"),
        (EDGE, "skeleton"),
        (JUNCTION, "junction"),
        (ENDPOINT, "endpoint"),
        (TRUTH, "rig"),
    ];
    let text_h = glyphs::GLYPH_ROWS as i32 * FONT_SCALE;
    for (colour, word) in items {
        area.draw(&Rectangle::new(
            [(x, y), (x + text_h, y + text_h)],
            colour.filled(),
        ))
        .map_err(e)?;
        x += text_h + 4;
        label(area, word, (x, y), TEXT)?;
        x += glyphs::width(word) as i32 * FONT_SCALE + 16;
    }
    Ok(())
}
