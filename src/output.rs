//! Writers for point clouds and skeleton files (PLY with `vertex` and `edge`
//! elements, OBJ with `l` lines, JSON).

use crate::skeleton::Skeleton;
use crate::Point;
use std::io::{self, Write};

/// File format of a written skeleton.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SkeletonFormat {
    /// ASCII PLY with a `vertex` element (x, y, z, id) and an `edge`
    /// element (vertex1, vertex2); MeshLab and Blender open it.
    Ply,
    /// Wavefront OBJ: `v` lines and `l` lines.
    Obj,
    /// The JSON of a skeleton event's `nodes`, `edges` and `ids`.
    Json,
}

impl SkeletonFormat {
    /// File extension without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            SkeletonFormat::Ply => "ply",
            SkeletonFormat::Obj => "obj",
            SkeletonFormat::Json => "json",
        }
    }

    /// The format a path's extension names, if any.
    pub fn from_path(path: &std::path::Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "ply" => Some(SkeletonFormat::Ply),
            "obj" => Some(SkeletonFormat::Obj),
            "json" => Some(SkeletonFormat::Json),
            _ => None,
        }
    }
}

/// Writes `skeleton` in `format`.
pub fn write_skeleton(
    out: &mut impl Write,
    skeleton: &Skeleton,
    format: SkeletonFormat,
) -> io::Result<()> {
    match format {
        SkeletonFormat::Ply => {
            writeln!(
                out,
                "ply\nformat ascii 1.0\ncomment skelstream curve skeleton"
            )?;
            writeln!(out, "element vertex {}", skeleton.nodes.len())?;
            writeln!(
                out,
                "property double x\nproperty double y\nproperty double z\nproperty uint id"
            )?;
            writeln!(out, "element edge {}", skeleton.edges.len())?;
            writeln!(
                out,
                "property int vertex1\nproperty int vertex2\nend_header"
            )?;
            for (p, id) in skeleton.nodes.iter().zip(&skeleton.ids) {
                writeln!(out, "{} {} {} {}", p.x, p.y, p.z, id)?;
            }
            for [a, b] in &skeleton.edges {
                writeln!(out, "{a} {b}")?;
            }
        }
        SkeletonFormat::Obj => {
            writeln!(
                out,
                "# skelstream curve skeleton: {} nodes",
                skeleton.nodes.len()
            )?;
            for p in &skeleton.nodes {
                writeln!(out, "v {} {} {}", p.x, p.y, p.z)?;
            }
            for [a, b] in &skeleton.edges {
                writeln!(out, "l {} {}", a + 1, b + 1)?;
            }
        }
        SkeletonFormat::Json => {
            let nodes: Vec<[f64; 3]> = skeleton.nodes.iter().map(|p| [p.x, p.y, p.z]).collect();
            let v =
                serde_json::json!({"nodes": nodes, "edges": skeleton.edges, "ids": skeleton.ids});
            serde_json::to_writer(&mut *out, &v).map_err(io::Error::other)?;
            writeln!(out)?;
        }
    }
    Ok(())
}

/// Writes a point cloud as PLY: binary little-endian `float x y z` when
/// `binary`, else ASCII.
pub fn write_point_cloud_ply(
    out: &mut impl Write,
    points: &[Point],
    binary: bool,
) -> io::Result<()> {
    let format = if binary {
        "binary_little_endian"
    } else {
        "ascii"
    };
    write!(
        out,
        "ply\nformat {format} 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        points.len()
    )?;
    if binary {
        let mut buf = Vec::with_capacity(points.len() * 12);
        for p in points {
            for c in [p.x, p.y, p.z] {
                buf.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        out.write_all(&buf)
    } else {
        for p in points {
            writeln!(out, "{} {} {}", p.x as f32, p.y as f32, p.z as f32)?;
        }
        Ok(())
    }
}
