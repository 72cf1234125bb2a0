//! Text point formats: XYZ (one point a line; blank lines separate frames in
//! a stream), OBJ (`v` lines) and OFF.

use super::bytes::ByteReader;
use crate::types::Point;

/// Parses the first three whitespace-separated numbers of `line`; `None` if
/// there are fewer than three or one is not a number. Extra columns (colours,
/// normals) are ignored.
fn three_numbers<'a>(mut tokens: impl Iterator<Item = &'a [u8]>) -> Option<Point> {
    let mut v = [0.0; 3];
    for c in &mut v {
        *c = std::str::from_utf8(tokens.next()?).ok()?.parse().ok()?;
    }
    Some(Point::new(v[0], v[1], v[2]))
}

fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

fn is_blank(line: &[u8]) -> bool {
    line.iter().all(|b| b.is_ascii_whitespace())
}

fn describe_bad_line(line: &[u8], n: u64, what: &str) -> String {
    match std::str::from_utf8(line) {
        Err(_) => format!("line {n}: bytes that are not text"),
        Ok(s) => {
            let s: String = s.trim().chars().take(60).collect();
            format!("line {n}: expected {what}, found '{s}'")
        }
    }
}

/// Outcome of reading one XYZ frame.
pub(crate) enum XyzFrame {
    /// No more frames (only blank lines or comments remained).
    End,
    /// A frame's points, finite or not.
    Points(Vec<Point>),
    /// A bad frame; the reader is past its end.
    Bad(String),
}

/// Reads one XYZ frame: lines of `x y z [...]` up to a blank line (when
/// `split_on_blank`) or the end of input. `#` lines are comments.
pub(crate) fn read_xyz(
    r: &mut ByteReader,
    split_on_blank: bool,
    max_points: u64,
) -> std::io::Result<XyzFrame> {
    let mut line = Vec::new();
    let mut pts = Vec::new();
    let mut error: Option<String> = None;
    let mut started = false;
    while r.next_line(&mut line)? {
        if line.first() == Some(&b'#') {
            continue;
        }
        if is_blank(&line) {
            if started && split_on_blank {
                break;
            }
            continue;
        }
        started = true;
        if error.is_some() {
            continue;
        }
        if pts.len() as u64 >= max_points {
            error = Some(format!("more than {max_points} points (see --max-points)"));
            pts = Vec::new();
            continue;
        }
        match three_numbers(tokens(&line)) {
            Some(p) => pts.push(p),
            None => error = Some(describe_bad_line(&line, r.line_number(), "'x y z'")),
        }
    }
    Ok(match (started, error) {
        (false, _) => XyzFrame::End,
        (true, Some(e)) => XyzFrame::Bad(e),
        (true, None) => XyzFrame::Points(pts),
    })
}

/// Reads the `v x y z` lines of an OBJ file; every other line is ignored.
pub(crate) fn read_obj(r: &mut ByteReader, max_points: u64) -> Result<Vec<Point>, String> {
    let mut line = Vec::new();
    let mut pts = Vec::new();
    while r.next_line(&mut line).map_err(|e| e.to_string())? {
        let mut t = tokens(&line);
        if t.next() != Some(b"v") {
            continue;
        }
        if pts.len() as u64 >= max_points {
            return Err(format!(
                "more than {max_points} vertices (see --max-points)"
            ));
        }
        pts.push(
            three_numbers(t)
                .ok_or_else(|| describe_bad_line(&line, r.line_number(), "'v x y z'"))?,
        );
    }
    Ok(pts)
}

/// Reads an OFF file's vertices (`OFF`, `COFF`, `NOFF`, ... header; counts
/// line; vertex lines); faces are ignored.
pub(crate) fn read_off(r: &mut ByteReader, max_points: u64) -> Result<Vec<Point>, String> {
    let mut line = Vec::new();
    let content = |r: &mut ByteReader, line: &mut Vec<u8>| -> Result<bool, String> {
        loop {
            if !r.next_line(line).map_err(|e| e.to_string())? {
                return Ok(false);
            }
            if !is_blank(line) && line.first() != Some(&b'#') {
                return Ok(true);
            }
        }
    };
    if !content(r, &mut line)? {
        return Err("empty OFF file".into());
    }
    let mut t: Vec<&[u8]> = tokens(&line).collect();
    if !t.first().is_some_and(|w| w.ends_with(b"OFF")) {
        return Err("not an OFF file: first line does not start with 'OFF'".into());
    }
    t.remove(0);
    let counts_line;
    if t.is_empty() {
        if !content(r, &mut line)? {
            return Err("OFF file ends before its counts line".into());
        }
        counts_line = line.clone();
        t = tokens(&counts_line).collect();
    }
    let nv: u64 = t
        .first()
        .and_then(|w| std::str::from_utf8(w).ok()?.parse().ok())
        .ok_or_else(|| describe_bad_line(&line, r.line_number(), "'vertices faces edges'"))?;
    if nv > max_points {
        return Err(format!("OFF header declares {nv} vertices, more than the limit of {max_points} (see --max-points)"));
    }
    let mut pts = Vec::with_capacity(nv.min(1 << 20) as usize);
    while (pts.len() as u64) < nv {
        if !content(r, &mut line)? {
            return Err(format!(
                "truncated: OFF header declares {nv} vertices, the data ends after {}",
                pts.len()
            ));
        }
        pts.push(
            three_numbers(tokens(&line))
                .ok_or_else(|| describe_bad_line(&line, r.line_number(), "'x y z'"))?,
        );
    }
    Ok(pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(s: &'static [u8]) -> ByteReader {
        ByteReader::new(Box::new(s))
    }

    #[test]
    fn xyz_stream_splits_on_blank_lines() {
        let mut rd = r(b"1 2 3\n4 5 6 7\n\n\n# c\n7 8 9\n\nx y z\n1 1 1\n\n");
        let XyzFrame::Points(a) = read_xyz(&mut rd, true, 100).unwrap() else {
            panic!()
        };
        assert_eq!(a.len(), 2);
        let XyzFrame::Points(b) = read_xyz(&mut rd, true, 100).unwrap() else {
            panic!()
        };
        assert_eq!(b, vec![Point::new(7.0, 8.0, 9.0)]);
        let XyzFrame::Bad(e) = read_xyz(&mut rd, true, 100).unwrap() else {
            panic!()
        };
        assert!(e.contains("line 8"), "{e}");
        assert!(matches!(
            read_xyz(&mut rd, true, 100).unwrap(),
            XyzFrame::End
        ));
    }

    #[test]
    fn obj_and_off() {
        let p = read_obj(&mut r(b"# o\nv 1 2 3\nvn 0 0 1\nv 4 5 6 1\nf 1 2 2\n"), 10).unwrap();
        assert_eq!(p.len(), 2);
        let p = read_off(&mut r(b"OFF\n# c\n2 0 0\n1 2 3\n4 5 6\n"), 10).unwrap();
        assert_eq!(p[1], Point::new(4.0, 5.0, 6.0));
        let p = read_off(&mut r(b"COFF 1 0 0\n1 2 3 255 0 0 255\n"), 10).unwrap();
        assert_eq!(p.len(), 1);
        assert!(read_off(&mut r(b"OFF\n3 0 0\n1 2 3\n"), 10)
            .unwrap_err()
            .contains("truncated"));
        assert!(read_off(&mut r(b"OFF\n3000000000 0 0\n"), 10)
            .unwrap_err()
            .contains("limit"));
    }
}
