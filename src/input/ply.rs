//! Strict streaming PLY reader: ASCII, binary little and big endian; `x y z`
//! of any scalar type from the `vertex` element, every other property and
//! element read past and ignored.
//!
//! Written here rather than taken from `ply-rs-bw` because a frame stream
//! must resynchronise after a bad frame (the reader may not consume the next
//! frame's `ply` line while failing on this one), must name the line or byte
//! where a frame goes wrong, and must refuse absurd element counts before
//! reading them.

use super::bytes::ByteReader;
use crate::types::Point;

/// Whether a line is the PLY magic line that starts a frame.
pub(crate) fn is_magic(line: &[u8]) -> bool {
    line == MAGIC
}

/// The first line of a PLY file.
pub(crate) const MAGIC: &[u8] = b"ply";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    BinaryLe,
    BinaryBe,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// Decodes one value from the first `size()` bytes of `b`.
    fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:literal) => {{
                let a: [u8; $n] = b[..$n].try_into().unwrap();
                (if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => num!(i16, 2),
            Scalar::U16 => num!(u16, 2),
            Scalar::I32 => num!(i32, 4),
            Scalar::U32 => num!(u32, 4),
            Scalar::F32 => num!(f32, 4),
            Scalar::F64 => num!(f64, 8),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone, PartialEq)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug, Clone, PartialEq)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
}

#[derive(Debug, Clone, PartialEq)]
struct Header {
    encoding: Encoding,
    elements: Vec<Element>,
}

/// Header lines allowed before `end_header`.
const MAX_HEADER_LINES: usize = 4096;
/// Longest list accepted in a list property.
const MAX_LIST: u64 = 1 << 20;

/// How one PLY frame read went.
pub(crate) struct PlyFrame {
    /// Every vertex, finite or not.
    pub points: Vec<Point>,
    /// Whether the body was ASCII (extra numeric lines after it then mean a
    /// vertex count that does not match the data).
    pub ascii: bool,
    /// Number of properties of the vertex element.
    pub vertex_props: usize,
}

/// Reads one frame, starting at its `ply` line. `max_points` caps the
/// declared vertex count (and 16 × that any other element's count) before
/// anything is allocated. On error the reader is left somewhere inside the
/// frame, never past the next frame's `ply` line.
pub(crate) fn read_frame(r: &mut ByteReader, max_points: u64) -> Result<PlyFrame, String> {
    let header = read_header(r)?;
    let vi = header
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or("header has no 'vertex' element")?;
    let vertex = &header.elements[vi];
    let coord = |c: &str| -> Result<usize, String> {
        let k = vertex
            .props
            .iter()
            .position(|p| p.name == c)
            .ok_or_else(|| format!("vertex element has no '{c}' property"))?;
        match vertex.props[k].kind {
            Kind::Scalar(_) => Ok(k),
            Kind::List { .. } => Err(format!("vertex property '{c}' is a list")),
        }
    };
    let xyz = [coord("x")?, coord("y")?, coord("z")?];
    for e in &header.elements {
        let cap = if e.name == "vertex" {
            max_points
        } else {
            max_points.saturating_mul(16)
        };
        if e.count > cap {
            return Err(format!(
                "header declares {} {} elements, more than the limit of {cap} (see --max-points)",
                e.count, e.name
            ));
        }
    }
    let mut points = Vec::new();
    for (k, e) in header.elements.iter().enumerate() {
        let want = if k == vi {
            Some((&mut points, xyz))
        } else {
            None
        };
        match header.encoding {
            Encoding::Ascii => read_ascii(r, e, want)?,
            enc => read_binary(r, e, want, enc == Encoding::BinaryBe)?,
        }
    }
    Ok(PlyFrame {
        points,
        ascii: header.encoding == Encoding::Ascii,
        vertex_props: vertex.props.len(),
    })
}

fn read_header(r: &mut ByteReader) -> Result<Header, String> {
    let mut line = Vec::new();
    if !r.next_line(&mut line).map_err(|e| e.to_string())? || !is_magic(&line) {
        return Err("not a PLY header: first line is not 'ply'".into());
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for _ in 0..MAX_HEADER_LINES {
        if !r.next_line(&mut line).map_err(|e| e.to_string())? {
            return Err("end of input inside the PLY header (no 'end_header')".into());
        }
        let n = r.line_number();
        let text = std::str::from_utf8(&line)
            .map_err(|_| format!("header line {n} is not text"))?
            .trim();
        if is_magic(text.as_bytes()) {
            r.unread_line(line);
            return Err("header ends without 'end_header' before the next 'ply' line".into());
        }
        let words: Vec<&str> = text.split_ascii_whitespace().collect();
        let bad = || format!("malformed header line {n}: '{}'", clip(text));
        match words.as_slice() {
            [] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::BinaryLe,
                    "binary_big_endian" => Encoding::BinaryBe,
                    _ => {
                        return Err(format!(
                            "unknown PLY format '{}' at header line {n}",
                            clip(f)
                        ))
                    }
                })
            }
            ["element", name, count] => {
                let count = count.parse::<u64>().map_err(|_| bad())?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            ["property", "list", c, i, name] => {
                let (Some(count), Some(item)) = (Scalar::parse(c), Scalar::parse(i)) else {
                    return Err(bad());
                };
                let e = elements.last_mut().ok_or_else(bad)?;
                e.props.push(Property {
                    name: name.to_string(),
                    kind: Kind::List { count, item },
                });
            }
            ["property", t, name] => {
                let t = Scalar::parse(t).ok_or_else(bad)?;
                let e = elements.last_mut().ok_or_else(bad)?;
                e.props.push(Property {
                    name: name.to_string(),
                    kind: Kind::Scalar(t),
                });
            }
            ["end_header"] => {
                let encoding = encoding.ok_or("header has no 'format' line")?;
                return Ok(Header { encoding, elements });
            }
            _ => return Err(bad()),
        }
    }
    Err(format!("header longer than {MAX_HEADER_LINES} lines"))
}

fn clip(s: &str) -> String {
    let mut out: String = s.chars().take(60).collect();
    if out.len() < s.len() {
        out.push('…');
    }
    out
}

type Want<'a> = Option<(&'a mut Vec<Point>, [usize; 3])>;

fn read_ascii(r: &mut ByteReader, e: &Element, mut want: Want) -> Result<(), String> {
    let mut line = Vec::new();
    let mut row = [0.0f64; 3];
    let mut read = 0u64;
    if let Some((pts, _)) = want.as_mut() {
        pts.reserve(e.count.min(1 << 20) as usize);
    }
    while read < e.count {
        if !r.next_line(&mut line).map_err(|e| e.to_string())? {
            return Err(format!(
                "truncated: header declares {} {} elements, the data ends after {read}",
                e.count, e.name
            ));
        }
        if line.iter().all(|b| b.is_ascii_whitespace()) {
            continue;
        }
        if is_magic(&line) {
            r.unread_line(line);
            return Err(format!(
                "vertex count does not match the data: header declares {} {} elements, {read} come before the next 'ply' line",
                e.count, e.name
            ));
        }
        let n = r.line_number();
        let mut tokens = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        for (k, p) in e.props.iter().enumerate() {
            let values = match p.kind {
                Kind::Scalar(_) => 1,
                Kind::List { .. } => {
                    let c = number(tokens.next(), n, &p.name)?;
                    if !(c >= 0.0 && c <= MAX_LIST as f64 && c.fract() == 0.0) {
                        return Err(format!("line {n}: bad list length {c} for '{}'", p.name));
                    }
                    c as usize
                }
            };
            for _ in 0..values {
                let v = number(tokens.next(), n, &p.name)?;
                if let Some((_, xyz)) = &want {
                    if let Some(c) = xyz.iter().position(|&i| i == k) {
                        row[c] = v;
                    }
                }
            }
        }
        if tokens.next().is_some() {
            return Err(format!(
                "line {n}: more values than the {} properties of '{}'",
                e.props.len(),
                e.name
            ));
        }
        if let Some((pts, _)) = want.as_mut() {
            pts.push(Point::new(row[0], row[1], row[2]));
        }
        read += 1;
    }
    Ok(())
}

fn number(token: Option<&[u8]>, line: u64, prop: &str) -> Result<f64, String> {
    let t = token.ok_or_else(|| format!("line {line}: missing value for '{prop}'"))?;
    let s = std::str::from_utf8(t).map_err(|_| format!("line {line}: bytes that are not text"))?;
    s.parse::<f64>()
        .map_err(|_| format!("line {line}: '{}' is not a number", clip(s)))
}

fn read_binary(r: &mut ByteReader, e: &Element, want: Want, big: bool) -> Result<(), String> {
    let truncated = |read: u64| {
        format!(
            "truncated binary body: header declares {} {} elements, the data ends after {read}",
            e.count, e.name
        )
    };
    let scalars: Option<Vec<Scalar>> = e
        .props
        .iter()
        .map(|p| match p.kind {
            Kind::Scalar(s) => Some(s),
            Kind::List { .. } => None,
        })
        .collect();
    let mut buf = Vec::new();
    if let Some(types) = scalars {
        // Fixed stride: read in chunks and decode in place.
        let offsets: Vec<usize> = types
            .iter()
            .scan(0, |o, t| {
                let at = *o;
                *o += t.size();
                Some(at)
            })
            .collect();
        let stride: usize = types.iter().map(|t| t.size()).sum();
        let mut want = want;
        if let Some((pts, _)) = want.as_mut() {
            pts.reserve(e.count.min(1 << 20) as usize);
        }
        let chunk = (1 << 16) as u64;
        let mut read = 0u64;
        while read < e.count {
            let n = (e.count - read).min(chunk) as usize;
            buf.clear();
            let got = r
                .read_bytes(n * stride, &mut buf)
                .map_err(|e| e.to_string())?;
            if let Some((pts, xyz)) = want.as_mut() {
                let d = |row: &[u8], c: usize| types[xyz[c]].decode(&row[offsets[xyz[c]]..], big);
                pts.extend(
                    buf[..got - got % stride.max(1)]
                        .chunks_exact(stride)
                        .map(|row| Point::new(d(row, 0), d(row, 1), d(row, 2))),
                );
            }
            if got < n * stride {
                return Err(truncated(read + (got / stride.max(1)) as u64));
            }
            read += n as u64;
        }
        return Ok(());
    }
    // Elements with list properties: property by property.
    let mut want = want;
    let mut row = [0.0f64; 3];
    for read in 0..e.count {
        for (k, p) in e.props.iter().enumerate() {
            let (n, item) = match p.kind {
                Kind::Scalar(s) => (1u64, s),
                Kind::List { count, item } => {
                    buf.clear();
                    if r.read_bytes(count.size(), &mut buf)
                        .map_err(|e| e.to_string())?
                        < count.size()
                    {
                        return Err(truncated(read));
                    }
                    let c = count.decode(&buf, big);
                    if !(c >= 0.0 && c <= MAX_LIST as f64) {
                        return Err(format!(
                            "bad list length {c} for '{}' in element {read}",
                            p.name
                        ));
                    }
                    (c as u64, item)
                }
            };
            let bytes = n as usize * item.size();
            buf.clear();
            if r.read_bytes(bytes, &mut buf).map_err(|e| e.to_string())? < bytes {
                return Err(truncated(read));
            }
            if let Some((_, xyz)) = &want {
                if let Some(c) = xyz.iter().position(|&i| i == k) {
                    row[c] = item.decode(&buf, big);
                }
            }
        }
        if let Some((pts, _)) = want.as_mut() {
            pts.push(Point::new(row[0], row[1], row[2]));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(bytes: Vec<u8>) -> Result<PlyFrame, String> {
        let mut r = ByteReader::new(Box::new(std::io::Cursor::new(bytes)));
        read_frame(&mut r, 1_000_000)
    }

    #[test]
    fn ascii_with_extra_properties_and_faces() {
        let f = read(
            b"ply\nformat ascii 1.0\ncomment hi\nelement vertex 2\nproperty float nx\nproperty float x\nproperty float y\nproperty double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n9 1 2 3\n9 4 5 6\n3 0 1 1\n".to_vec(),
        )
        .unwrap();
        assert_eq!(
            f.points,
            vec![Point::new(1.0, 2.0, 3.0), Point::new(4.0, 5.0, 6.0)]
        );
    }

    #[test]
    fn binary_both_endians_and_doubles() {
        for big in [false, true] {
            let mut b = format!(
                "ply\nformat binary_{}_endian 1.0\nelement vertex 2\nproperty double x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n",
                if big { "big" } else { "little" }
            )
            .into_bytes();
            for v in [[1.0f64, 2.0, 3.0], [-4.0, 5.5, 6.0]] {
                if big {
                    b.extend(v[0].to_be_bytes());
                    b.extend((v[1] as f32).to_be_bytes());
                    b.extend((v[2] as f32).to_be_bytes());
                } else {
                    b.extend(v[0].to_le_bytes());
                    b.extend((v[1] as f32).to_le_bytes());
                    b.extend((v[2] as f32).to_le_bytes());
                }
                b.push(7);
            }
            let f = read(b).unwrap();
            assert_eq!(
                f.points,
                vec![Point::new(1.0, 2.0, 3.0), Point::new(-4.0, 5.5, 6.0)]
            );
        }
    }

    #[test]
    fn errors_are_specific() {
        let cases: &[(&[u8], &str)] = &[
            (b"ply\nformat foo 1.0\n", "unknown PLY format"),
            (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n", "no 'y'"),
            (b"ply\nformat ascii 1.0\nelement vertex 3000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "limit"),
            (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n", "truncated"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 \xff 3\n", "not text"),
            (b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0", "truncated binary"),
            (b"ply\nformat ascii 1.0\nwhat is this\nend_header\n", "malformed header line 3"),
        ];
        for (bytes, want) in cases {
            let e = read(bytes.to_vec()).err().unwrap_or_default();
            assert!(e.contains(want), "{e:?} should mention {want:?}");
        }
    }
}
