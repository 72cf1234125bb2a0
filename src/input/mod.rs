//! Frame input (DESIGN.md "Input frames"): files, directories and standard
//! input, read as a stream, one frame in memory at a time.
//!
//! Every frame the input holds comes out of [`FrameReader`] exactly once,
//! either as a [`Frame`] or as a [`FrameError`] naming its source, so the
//! pipeline can account for every frame. A bad frame never stops the
//! stream: PLY streams resynchronise on the next `ply` line, XYZ streams on
//! the next blank line.

mod bytes;
mod ply;
mod text;
pub mod watch;

use crate::types::{Frame, Point};
use bytes::ByteReader;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Limits that protect the reader from absurd input.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReadLimits {
    /// Largest vertex count a frame may declare or hold (the CLI takes at
    /// most 200,000,000, as the neighbour graphs index a frame's links
    /// with 32 bits). A header declaring more is refused before any
    /// allocation.
    pub max_points: u64,
    /// Fewest valid (finite) points a frame needs to be processed; fewer is
    /// an error for that frame.
    pub min_points: usize,
}

impl Default for ReadLimits {
    fn default() -> Self {
        ReadLimits {
            max_points: 50_000_000,
            min_points: 10,
        }
    }
}

/// A frame that could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameError {
    /// Arrival index the frame would have had.
    pub index: usize,
    /// File path or `stdin#k`.
    pub source: String,
    /// What is wrong, for a person.
    pub message: String,
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (frame {}): {}",
            self.source, self.index, self.message
        )
    }
}

impl std::error::Error for FrameError {}

/// File extensions read as frames, lower case.
pub const FRAME_EXTENSIONS: [&str; 4] = ["ply", "xyz", "obj", "off"];

/// Compares file names in natural order: digit runs compare as numbers, so
/// `frame_2` sorts before `frame_10`.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return std::cmp::Ordering::Equal,
            (None, _) => return std::cmp::Ordering::Less,
            (_, None) => return std::cmp::Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let da = a.iter().take_while(|c| c.is_ascii_digit()).count();
                let db = b.iter().take_while(|c| c.is_ascii_digit()).count();
                let (na, nb) = (trim_zeros(&a[..da]), trim_zeros(&b[..db]));
                let ord = na.len().cmp(&nb.len()).then(na.cmp(nb)).then(da.cmp(&db));
                if ord.is_ne() {
                    return ord;
                }
                a = &a[da..];
                b = &b[db..];
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                a = &a[1..];
                b = &b[1..];
            }
        }
    }
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let k = d.iter().take_while(|&&c| c == b'0').count();
    &d[k..]
}

/// The frame files of a directory (by extension, case-insensitive), in
/// natural order of their names.
pub fn list_frame_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && format_of(p).is_some())
        .collect();
    files.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    Ok(files)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ply,
    Xyz,
    Obj,
    Off,
}

fn format_of(path: &Path) -> Option<Format> {
    match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "ply" => Some(Format::Ply),
        "xyz" | "txt" | "pts" => Some(Format::Xyz),
        "obj" => Some(Format::Obj),
        "off" => Some(Format::Off),
        _ => None,
    }
}

/// One input named on the command line.
enum Input {
    Stdin,
    Path(PathBuf),
    /// A folder being filled ([`watch`]).
    Watch(Box<watch::Watcher>),
    /// The bytes of one file, with its name (the extension gives the
    /// format).
    Bytes(String, Vec<u8>),
}

/// A frame as read, before checking: its points and warnings, or why it
/// could not be read.
type RawFrame = Result<(Vec<Point>, Vec<String>), String>;

/// An open stream of frames.
struct Stream {
    reader: ByteReader,
    /// Path, or `stdin`.
    name: String,
    /// Frames taken from this stream so far.
    taken: usize,
    format: Format,
    /// Whether this is a stream of several frames (stdin) rather than a file.
    multi: bool,
    /// Whether the last frame failed: the bytes up to the next frame are its
    /// unread rest, already reported with it.
    failed: bool,
}

/// The first frame of one input (`-`, a frame file, or a directory of
/// them), read and checked within `limits`; or why there is none.
pub fn read_one_frame(input: &str, limits: ReadLimits) -> Result<Frame, FrameError> {
    match FrameReader::new(&[input.to_string()], limits).next() {
        Some(f) => f,
        None => Err(FrameError {
            index: 0,
            source: input.to_string(),
            message: "no frame".into(),
        }),
    }
}

/// Reads frames from a list of inputs (`-` for standard input, files,
/// directories), in order, one at a time. An iterator of
/// `Result<Frame, FrameError>`; indices count every item.
pub struct FrameReader {
    queue: VecDeque<Input>,
    stream: Option<Stream>,
    next_index: usize,
    limits: ReadLimits,
    stdin: Option<Box<dyn std::io::Read + Send>>,
}

impl FrameReader {
    /// A reader over `inputs`: each `-` (standard input), a frame file, or a
    /// directory of frame files.
    pub fn new(inputs: &[String], limits: ReadLimits) -> Self {
        let queue = inputs
            .iter()
            .map(|s| {
                if s == "-" {
                    Input::Stdin
                } else {
                    Input::Path(PathBuf::from(s))
                }
            })
            .collect();
        FrameReader {
            queue,
            stream: None,
            next_index: 0,
            limits,
            stdin: Some(Box::new(std::io::stdin())),
        }
    }

    /// A reader that follows the folder `dir` as another program fills it
    /// ([`watch`]: frame files in natural order, each once complete), until
    /// `stop` is set, `params.timeout` passes without a new frame, or the
    /// folder holds [`watch::END_MARKER`].
    pub fn watch(
        dir: &Path,
        params: watch::WatchParams,
        stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
        limits: ReadLimits,
    ) -> Self {
        FrameReader {
            queue: VecDeque::from([Input::Watch(Box::new(watch::Watcher::new(
                dir, params, stop,
            )))]),
            stream: None,
            next_index: 0,
            limits,
            stdin: None,
        }
    }

    /// A reader of one file's bytes as if they had been read from a file
    /// called `name` (its extension gives the format, as for a path): for
    /// tests and fuzzing without files.
    pub fn from_bytes(name: &str, bytes: Vec<u8>, limits: ReadLimits) -> Self {
        FrameReader {
            queue: VecDeque::from([Input::Bytes(name.to_string(), bytes)]),
            stream: None,
            next_index: 0,
            limits,
            stdin: None,
        }
    }

    /// How many frame files `inputs` name, when none is `-` (standard
    /// input, whose length is not known): a progress bar's total. A file
    /// that holds several frames counts once.
    pub fn count_files(inputs: &[String]) -> Option<u64> {
        let mut n = 0u64;
        for input in inputs {
            if input == "-" {
                return None;
            }
            let p = Path::new(input);
            n += if p.is_dir() {
                list_frame_files(p).map_or(0, |f| f.len() as u64)
            } else {
                1
            };
        }
        Some(n)
    }

    /// A reader over one byte stream (as if it were standard input).
    pub fn from_reader(input: Box<dyn std::io::Read + Send>, limits: ReadLimits) -> Self {
        FrameReader {
            queue: VecDeque::from([Input::Stdin]),
            stream: None,
            next_index: 0,
            limits,
            stdin: Some(input),
        }
    }

    fn error(&mut self, source: String, message: String) -> Result<Frame, FrameError> {
        let index = self.next_index;
        self.next_index += 1;
        Err(FrameError {
            index,
            source,
            message,
        })
    }

    /// Checks and repairs raw points into a frame: drops non-finite points
    /// (with a warning), refuses frames with too few valid points or no
    /// extent.
    fn finish(
        &mut self,
        source: String,
        points: Vec<Point>,
        mut warnings: Vec<String>,
    ) -> Result<Frame, FrameError> {
        let total = points.len();
        let points: Vec<Point> = points
            .into_iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .collect();
        let dropped = total - points.len();
        if dropped > 0 {
            warnings.push(format!(
                "dropped {dropped} of {total} points with non-finite coordinates"
            ));
        }
        let min = self.limits.min_points;
        let problem = if total == 0 {
            Some("empty frame: no points".to_string())
        } else if points.len() < min {
            Some(format!(
                "only {} valid point{} ({dropped} non-finite dropped); a frame needs at least {min}",
                points.len(),
                if points.len() == 1 { "" } else { "s" }
            ))
        } else if crate::types::frame::diagonal(&points) <= 0.0 {
            Some("all points coincide: the frame has no extent".to_string())
        } else if !crate::types::frame::diagonal(&points).is_finite() {
            Some("coordinates too large: the bounding box overflows".to_string())
        } else {
            None
        };
        if let Some(message) = problem {
            return self.error(source, message);
        }
        let index = self.next_index;
        self.next_index += 1;
        Ok(Frame {
            index,
            source,
            points,
            warnings,
        })
    }

    fn open(&mut self, input: Input) -> Option<Result<Frame, FrameError>> {
        let (name, read, format, multi): (
            String,
            Box<dyn std::io::Read + Send>,
            Option<Format>,
            bool,
        ) = match input {
            Input::Stdin => {
                let Some(stdin) = self.stdin.take() else {
                    return Some(self.error("stdin".into(), "standard input named twice".into()));
                };
                ("stdin".into(), stdin, None, true)
            }
            Input::Path(p) => {
                let name = p.display().to_string();
                if p.is_dir() {
                    match list_frame_files(&p) {
                        Ok(files) => {
                            tracing::debug!(dir = %name, files = files.len(), "frame directory");
                            for f in files.into_iter().rev() {
                                self.queue.push_front(Input::Path(f));
                            }
                            return None;
                        }
                        Err(e) => {
                            return Some(self.error(name, format!("cannot list directory: {e}")))
                        }
                    }
                }
                match std::fs::File::open(&p) {
                    Ok(f) => (name, Box::new(f), format_of(&p), false),
                    Err(e) => return Some(self.error(name, format!("cannot open: {e}"))),
                }
            }
            Input::Watch(mut w) => {
                let dir = w.dir().display().to_string();
                return match w.next_file() {
                    None => None,
                    Some(Ok(file)) => {
                        self.queue.push_front(Input::Watch(w));
                        self.queue.push_front(Input::Path(file));
                        None
                    }
                    Some(Err(message)) => Some(self.error(dir, message)),
                };
            }
            Input::Bytes(name, bytes) => {
                let format = format_of(Path::new(&name));
                (name, Box::new(std::io::Cursor::new(bytes)), format, false)
            }
        };
        let mut reader = ByteReader::new(read);
        let format = match format {
            Some(f) => f,
            None => match sniff(&mut reader) {
                Ok(f) => f,
                Err(e) => return Some(self.error(name, format!("cannot read: {e}"))),
            },
        };
        self.stream = Some(Stream {
            reader,
            name,
            taken: 0,
            format,
            multi,
            failed: false,
        });
        None
    }

    /// Takes the next frame of the open stream; `None` when it is exhausted.
    fn next_in_stream(&mut self) -> Option<Result<Frame, FrameError>> {
        let limits = self.limits;
        let s = self.stream.as_mut()?;
        let source = if s.multi {
            format!("{}#{}", s.name, s.taken)
        } else if s.taken == 0 {
            s.name.clone()
        } else {
            format!("{}#{}", s.name, s.taken)
        };
        let outcome: Option<RawFrame> = match s.format {
            Format::Ply => next_ply(s, limits.max_points),
            Format::Xyz => match text::read_xyz(&mut s.reader, s.multi, limits.max_points) {
                Err(e) => Some(Err(format!("read error: {e}"))),
                Ok(text::XyzFrame::End) => None,
                Ok(text::XyzFrame::Bad(m)) => Some(Err(m)),
                Ok(text::XyzFrame::Points(p)) => Some(Ok((p, vec![]))),
            },
            Format::Obj | Format::Off => {
                if s.taken > 0 {
                    None
                } else if s.format == Format::Obj {
                    Some(text::read_obj(&mut s.reader, limits.max_points).map(|p| (p, vec![])))
                } else {
                    Some(text::read_off(&mut s.reader, limits.max_points).map(|p| (p, vec![])))
                }
            }
        };
        let Some(outcome) = outcome else {
            if s.taken == 0 && !s.multi {
                // A file that holds no frame at all is still a (bad) frame.
                let name = s.name.clone();
                self.stream = None;
                return Some(self.finish(name, vec![], vec![]));
            }
            self.stream = None;
            return None;
        };
        s.taken += 1;
        s.failed = outcome.is_err();
        Some(match outcome {
            Ok((points, warnings)) => self.finish(source, points, warnings),
            Err(m) => self.error(source, m),
        })
    }
}

/// Takes the next PLY frame of a stream: skips (and reports) bytes that
/// are not a frame, then reads one. `None` when the stream is exhausted.
fn next_ply(s: &mut Stream, max_points: u64) -> Option<RawFrame> {
    let skipped = match s.reader.skip_until(ply::MAGIC) {
        Ok(k) => k,
        Err(e) => return Some(Err(format!("read error: {e}"))),
    };
    let after_failure = std::mem::take(&mut s.failed);
    let garbage = (skipped.is_garbage() && !after_failure).then(|| {
        let first = String::from_utf8_lossy(skipped.first.as_deref().unwrap_or_default());
        format!(
            "{} bytes that are not a PLY frame at byte {} of {} (starting '{}')",
            skipped.bytes,
            skipped.at,
            s.name,
            first.chars().take(40).collect::<String>()
        )
    });
    if skipped.at_end {
        // What remains is the unread rest of a failed frame, or garbage.
        return garbage.map(|g| Err(format!("no PLY frame where one was expected: {g}")));
    }
    let warnings: Vec<String> = garbage
        .map(|g| format!("skipped {g} before this frame"))
        .into_iter()
        .collect();
    Some(read_ply_frame(&mut s.reader, max_points).map(|p| (p, warnings)))
}

/// Reads one PLY frame and checks what follows it: further numeric lines
/// after an ASCII body mean the header's vertex count is too small.
fn read_ply_frame(r: &mut ByteReader, max_points: u64) -> Result<Vec<Point>, String> {
    let frame = ply::read_frame(r, max_points)?;
    if frame.ascii {
        let mut line = Vec::new();
        loop {
            if !r.next_line(&mut line).map_err(|e| e.to_string())? {
                break;
            }
            if line.iter().all(|b| b.is_ascii_whitespace()) {
                continue;
            }
            let numeric = std::str::from_utf8(&line).is_ok_and(|s| {
                let t: Vec<&str> = s.split_ascii_whitespace().collect();
                t.len() == frame.vertex_props && t.iter().all(|w| w.parse::<f64>().is_ok())
            });
            r.unread_line(line);
            if numeric {
                return Err(format!(
                    "vertex count does not match the data: header declares {} vertices but more vertex lines follow",
                    frame.points.len()
                ));
            }
            break;
        }
    }
    Ok(frame.points)
}

/// Detects the format of an unnamed stream from its first bytes: `ply`
/// starts a PLY stream, `OFF` an OFF file, anything else is XYZ.
fn sniff(r: &mut ByteReader) -> std::io::Result<Format> {
    r.at_end()?;
    let head = r.peek()?;
    Ok(if head.starts_with(b"ply") {
        Format::Ply
    } else if head.starts_with(b"OFF") {
        Format::Off
    } else {
        Format::Xyz
    })
}

impl Iterator for FrameReader {
    type Item = Result<Frame, FrameError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if self.stream.is_some() {
                if let Some(item) = self.next_in_stream() {
                    return Some(item);
                }
                continue;
            }
            let input = self.queue.pop_front()?;
            if let Some(item) = self.open(input) {
                return Some(item);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order() {
        let mut v = vec![
            "frame_10.ply",
            "frame_2.ply",
            "frame_1.ply",
            "a.ply",
            "frame_02.ply",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            vec![
                "a.ply",
                "frame_1.ply",
                "frame_2.ply",
                "frame_02.ply",
                "frame_10.ply"
            ]
        );
    }

    fn stream(bytes: &'static [u8]) -> Vec<Result<Frame, FrameError>> {
        let limits = ReadLimits {
            min_points: 2,
            ..ReadLimits::default()
        };
        FrameReader::from_reader(Box::new(bytes), limits).collect()
    }

    const A: &[u8] = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n";

    #[test]
    fn ply_stream_resynchronises_after_garbage() {
        let mut s = A.to_vec();
        s.extend_from_slice(b"garbage here\n\xff\xfe\n");
        s.extend_from_slice(A);
        let out = stream(Box::leak(s.into_boxed_slice()));
        assert_eq!(out.len(), 2);
        let f = out[1].as_ref().unwrap();
        assert_eq!(f.index, 1);
        assert_eq!(f.source, "stdin#1");
        assert!(f.warnings[0].contains("skipped"), "{:?}", f.warnings);
    }

    #[test]
    fn ply_stream_bad_frames_do_not_stop_it() {
        let mut s = A.to_vec();
        s.extend_from_slice(b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n");
        s.extend_from_slice(A);
        s.extend_from_slice(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\nnan 0 0\n1 1 1\n");
        let out = stream(Box::leak(s.into_boxed_slice()));
        assert_eq!(out.len(), 4, "{out:?}");
        assert!(out[0].is_ok());
        assert!(
            out[1]
                .as_ref()
                .unwrap_err()
                .message
                .contains("does not match"),
            "{out:?}"
        );
        assert!(out[2].is_ok());
        assert!(out[3]
            .as_ref()
            .unwrap_err()
            .message
            .contains("only 1 valid point"));
    }

    #[test]
    fn xyz_stream_and_nan_warning() {
        let out = stream(b"0 0 0\n1 1 1\nnan 0 0\n\n2 2 2\n3 3 3\n");
        assert_eq!(out.len(), 2);
        let f = out[0].as_ref().unwrap();
        assert_eq!(f.points.len(), 2);
        assert!(f.warnings[0].contains("dropped 1 of 3"));
    }
}
