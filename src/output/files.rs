//! Writers for point clouds and skeleton files (PLY with `vertex` and `edge`
//! elements, OBJ with `l` lines, JSON).

use crate::types::skeleton::Skeleton;
use crate::types::Point;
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

/// The file name of frame `index` with extension `ext`: `frame_0012.ply`.
/// `synth` and `run --out` both name their files so, and natural order
/// ([`crate::input::natural_cmp`]) keeps them in order past 9999.
pub fn frame_file_name(index: usize, ext: &str) -> String {
    format!("frame_{index:04}.{ext}")
}

/// Reads a skeleton file written by [`write_skeleton`] or edited by hand or
/// in a tool: ASCII PLY with a `vertex` element (x y z first among its
/// scalar properties) and an `edge` element (two vertex indices), OBJ with
/// `v` and `l` lines (a polyline `l a b c` gives edges a–b, b–c), or the
/// JSON of a skeleton event (`nodes`, `edges`, optional `ids`). The format
/// is chosen by the extension. Ids are `0..n` unless the file has them.
pub fn read_skeleton(path: &std::path::Path) -> crate::Result<Skeleton> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path.display(), e))?;
    parse_skeleton(&text, SkeletonFormat::from_path(path))
        .map_err(|m| crate::Error::format(path.display(), m))
}

/// The skeleton in `text`, of `format` ([`read_skeleton`]).
fn parse_skeleton(text: &str, format: Option<SkeletonFormat>) -> Result<Skeleton, String> {
    let s = match format {
        Some(SkeletonFormat::Json) => {
            #[derive(serde::Deserialize)]
            struct J {
                nodes: Vec<[f64; 3]>,
                edges: Vec<[usize; 2]>,
                #[serde(default)]
                ids: Vec<u64>,
            }
            let j: J = serde_json::from_str(text).map_err(|e| e.to_string())?;
            let mut s = Skeleton::new(
                j.nodes
                    .iter()
                    .map(|&[x, y, z]| Point::new(x, y, z))
                    .collect(),
                j.edges,
            );
            if j.ids.len() == s.nodes.len() {
                s.ids = j.ids;
            }
            s
        }
        Some(SkeletonFormat::Obj) => {
            let mut nodes = Vec::new();
            let mut edges = Vec::new();
            for (k, line) in text.lines().enumerate() {
                let mut t = line.split_whitespace();
                match t.next() {
                    Some("v") => {
                        let v: Vec<f64> = t
                            .take(3)
                            .map(|w| w.parse::<f64>())
                            .collect::<Result<_, _>>()
                            .map_err(|_| format!("line {}: bad vertex", k + 1))?;
                        if v.len() < 3 {
                            return Err(format!("line {}: bad vertex", k + 1));
                        }
                        nodes.push(Point::new(v[0], v[1], v[2]));
                    }
                    Some("l") => {
                        let ids: Vec<usize> = t
                            .map(|w| w.split('/').next().unwrap_or("").parse::<usize>())
                            .collect::<Result<_, _>>()
                            .map_err(|_| format!("line {}: bad line element", k + 1))?;
                        if ids.contains(&0) {
                            return Err(format!("line {}: OBJ indices start at 1", k + 1));
                        }
                        edges.extend(ids.windows(2).map(|w| [w[0] - 1, w[1] - 1]));
                    }
                    _ => {}
                }
            }
            Skeleton::new(nodes, edges)
        }
        Some(SkeletonFormat::Ply) => read_ascii_ply_skeleton(text)?,
        None => return Err("unknown skeleton format (use .ply, .obj or .json)".into()),
    };
    s.validate().map_err(|e| e.to_string())?;
    Ok(s)
}

/// An ASCII PLY skeleton: `vertex` (x y z [id]) and `edge` elements.
fn read_ascii_ply_skeleton(text: &str) -> Result<Skeleton, String> {
    let mut lines = text.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err("not a PLY file".into());
    }
    let mut elements: Vec<(String, usize, Vec<String>)> = Vec::new();
    for line in lines.by_ref() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", "ascii", _] => {}
            ["format", f, _] => return Err(format!("skeleton PLY must be ascii, not {f}")),
            ["element", name, n] => elements.push((
                name.to_string(),
                n.parse().map_err(|_| "bad element count")?,
                vec![],
            )),
            ["property", "list", ..] => elements
                .last_mut()
                .ok_or("property before element")?
                .2
                .push("list".into()),
            ["property", _, name] => elements
                .last_mut()
                .ok_or("property before element")?
                .2
                .push(name.to_string()),
            ["end_header"] => break,
            _ => {}
        }
    }
    let mut nodes = Vec::new();
    let mut ids = Vec::new();
    let mut edges = Vec::new();
    for (name, count, props) in &elements {
        for _ in 0..*count {
            let line = lines.next().ok_or("file ends before its elements")?;
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|w| w.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| format!("bad {name} line '{line}'"))?;
            let get = |p: &str| {
                props
                    .iter()
                    .position(|q| q == p)
                    .and_then(|k| v.get(k).copied())
            };
            match name.as_str() {
                "vertex" => {
                    let (Some(x), Some(y), Some(z)) = (get("x"), get("y"), get("z")) else {
                        return Err("vertex needs x y z".into());
                    };
                    nodes.push(Point::new(x, y, z));
                    ids.push(get("id").map(|i| i as u64));
                }
                "edge" => {
                    let (Some(a), Some(b)) = (get("vertex1"), get("vertex2")) else {
                        return Err("edge needs vertex1 vertex2".into());
                    };
                    edges.push([a as usize, b as usize]);
                }
                _ => {}
            }
        }
    }
    let mut s = Skeleton::new(nodes, edges);
    if ids.iter().all(|i| i.is_some()) && !ids.is_empty() {
        s.ids = ids.into_iter().flatten().collect();
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skeleton_files_round_trip() {
        let s = Skeleton {
            nodes: vec![
                Point::new(0.0, 1.0, 2.0),
                Point::new(3.0, 4.0, 5.0),
                Point::new(6.0, 7.0, 8.5),
            ],
            edges: vec![[0, 1], [1, 2]],
            ids: vec![7, 8, 9],
        };
        let dir = std::env::temp_dir().join(format!("skelstream-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for f in [
            SkeletonFormat::Ply,
            SkeletonFormat::Obj,
            SkeletonFormat::Json,
        ] {
            let path = dir.join(format!("s.{}", f.extension()));
            let mut out = Vec::new();
            write_skeleton(&mut out, &s, f).unwrap();
            std::fs::write(&path, out).unwrap();
            let back = read_skeleton(&path).unwrap();
            assert_eq!(back.nodes, s.nodes, "{f:?}");
            assert_eq!(back.edges, s.edges, "{f:?}");
            if f != SkeletonFormat::Obj {
                assert_eq!(back.ids, s.ids, "{f:?}");
            }
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
