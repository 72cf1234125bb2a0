//! A small fuzzer for the frame readers that runs on stable Rust: seed
//! frames of every format (and concatenated streams) are mutated — bit
//! flips, inserted and deleted bytes, edited header numbers, truncations,
//! splices of two inputs, huge declared counts — and read through the
//! library's readers, checking that nothing panics or hangs, that no
//! allocation is larger than the point limit allows, and that every frame
//! is accounted for (a frame or an error, indices in order).
//!
//! Shared by `tests/fuzz_readers.rs` (a short run) and the
//! `fuzz_readers` tool (a long one).
#![allow(dead_code)]

use skelstream::input::{FrameReader, ReadLimits};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The global allocator of a fuzzing binary: the system's, recording the
/// largest single request since [`CountingAlloc::reset`].
pub struct CountingAlloc {
    largest: AtomicUsize,
}

impl CountingAlloc {
    /// A counter at zero.
    pub const fn new() -> Self {
        CountingAlloc {
            largest: AtomicUsize::new(0),
        }
    }

    /// Forgets the largest request so far.
    pub fn reset(&self) {
        self.largest.store(0, Ordering::SeqCst);
    }

    /// The largest request since the last reset, in bytes.
    pub fn largest(&self) -> usize {
        self.largest.load(Ordering::SeqCst)
    }
}

// SAFETY: every call is passed to the system allocator unchanged; the
// counter only reads the layout's size.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.largest.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc` is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        self.largest.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: the caller's contract for `realloc` is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// A deterministic pseudo-random generator (SplitMix64).
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

/// How a seed is read: as one file of a format (by its name's extension),
/// or as a stream on standard input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// One file named so.
    File(&'static str),
    /// A stream of concatenated frames.
    Stream,
}

/// One seed input.
pub struct Seed {
    /// What it is, for the report.
    pub name: &'static str,
    /// How it is read.
    pub source: Source,
    /// Its bytes.
    pub bytes: Vec<u8>,
}

/// Points of a small tripod, as text lines `x y z`.
fn points(n: usize, dx: f64) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
            let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
            [dx + t, 0.1 * a.cos(), 0.1 * a.sin()]
        })
        .collect()
}

fn ply_ascii(p: &[[f64; 3]]) -> Vec<u8> {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        p.len()
    );
    for q in p {
        s += &format!("{} {} {}\n", q[0], q[1], q[2]);
    }
    s.into_bytes()
}

fn ply_binary(p: &[[f64; 3]], big: bool, double: bool) -> Vec<u8> {
    let t = if double { "double" } else { "float" };
    let endian = if big { "big" } else { "little" };
    let mut b = format!(
        "ply\nformat binary_{endian}_endian 1.0\nelement vertex {}\nproperty {t} x\nproperty {t} y\nproperty {t} z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
        p.len()
    )
    .into_bytes();
    for q in p {
        for c in q {
            match (double, big) {
                (true, true) => b.extend(c.to_be_bytes()),
                (true, false) => b.extend(c.to_le_bytes()),
                (false, true) => b.extend((*c as f32).to_be_bytes()),
                (false, false) => b.extend((*c as f32).to_le_bytes()),
            }
        }
    }
    b
}

fn xyz(p: &[[f64; 3]]) -> Vec<u8> {
    p.iter()
        .map(|q| format!("{} {} {}\n", q[0], q[1], q[2]))
        .collect::<String>()
        .into_bytes()
}

fn obj(p: &[[f64; 3]]) -> Vec<u8> {
    let mut s = String::from("# tripod\n");
    for q in p {
        s += &format!("v {} {} {}\n", q[0], q[1], q[2]);
    }
    s += "f 1 2 3\n";
    s.into_bytes()
}

fn off(p: &[[f64; 3]]) -> Vec<u8> {
    let mut s = format!("OFF\n{} 1 0\n", p.len());
    for q in p {
        s += &format!("{} {} {}\n", q[0], q[1], q[2]);
    }
    s += "3 0 1 2\n";
    s.into_bytes()
}

/// The seeds: a frame of every format, and streams of three PLY and of
/// three XYZ frames.
pub fn seeds() -> Vec<Seed> {
    let p = points(40, 0.0);
    let mut ply_stream = Vec::new();
    let mut xyz_stream = Vec::new();
    for k in 0..3 {
        let q = points(30 + k, 0.1 * k as f64);
        if k == 1 {
            ply_stream.extend(ply_binary(&q, false, false));
        } else {
            ply_stream.extend(ply_ascii(&q));
        }
        xyz_stream.extend(xyz(&q));
        xyz_stream.push(b'\n');
    }
    vec![
        Seed {
            name: "ply-ascii",
            source: Source::File("f.ply"),
            bytes: ply_ascii(&p),
        },
        Seed {
            name: "ply-le",
            source: Source::File("f.ply"),
            bytes: ply_binary(&p, false, false),
        },
        Seed {
            name: "ply-be-double",
            source: Source::File("f.ply"),
            bytes: ply_binary(&p, true, true),
        },
        Seed {
            name: "xyz",
            source: Source::File("f.xyz"),
            bytes: xyz(&p),
        },
        Seed {
            name: "obj",
            source: Source::File("f.obj"),
            bytes: obj(&p),
        },
        Seed {
            name: "off",
            source: Source::File("f.off"),
            bytes: off(&p),
        },
        Seed {
            name: "ply-stream",
            source: Source::Stream,
            bytes: ply_stream,
        },
        Seed {
            name: "xyz-stream",
            source: Source::Stream,
            bytes: xyz_stream,
        },
    ]
}

/// `seed` mutated one to four times; `other` is another seed, for splices.
pub fn mutate(rng: &mut Rng, seed: &[u8], other: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(8) {
            0 => {
                // Bit flips.
                for _ in 0..1 + rng.below(8) {
                    if !b.is_empty() {
                        let i = rng.below(b.len());
                        b[i] ^= 1 << rng.below(8);
                    }
                }
            }
            1 => {
                // Inserted random bytes.
                let at = rng.below(b.len() + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(at..at, bytes);
            }
            2 => {
                // A deleted range.
                if !b.is_empty() {
                    let at = rng.below(b.len());
                    let n = (1 + rng.below(32)).min(b.len() - at);
                    b.drain(at..at + n);
                }
            }
            3 => {
                // A header number edited: a run of digits in the first 256
                // bytes replaced by another number, small, negative or huge.
                let head = b.len().min(256);
                let runs: Vec<(usize, usize)> = digit_runs(&b[..head]);
                if !runs.is_empty() {
                    let (a, e) = runs[rng.below(runs.len())];
                    let n = match rng.below(5) {
                        0 => "0".to_string(),
                        1 => "-1".to_string(),
                        2 => (rng.below(100)).to_string(),
                        3 => u64::MAX.to_string(),
                        _ => "999999999999".to_string(),
                    };
                    b.splice(a..e, n.into_bytes());
                }
            }
            4 => {
                // Truncated.
                let n = rng.below(b.len() + 1);
                b.truncate(n);
            }
            5 => {
                // A splice: the start of this one and the end of another.
                let a = rng.below(b.len() + 1);
                let o = rng.below(other.len() + 1);
                b.truncate(a);
                b.extend_from_slice(&other[o..]);
            }
            6 => {
                // A huge declared count.
                let huge = b"element vertex 4000000000\n";
                if let Some(i) = find(&b, b"element vertex ") {
                    let end = b[i..]
                        .iter()
                        .position(|&c| c == b'\n')
                        .map_or(b.len(), |e| i + e + 1);
                    b.splice(i..end, huge.iter().copied());
                } else {
                    let at = rng.below(b.len() + 1);
                    b.splice(at..at, b"1000000000 1 0\n".iter().copied());
                }
            }
            _ => {
                // A repeated piece (a stream that stutters).
                if !b.is_empty() {
                    let a = rng.below(b.len());
                    let n = (1 + rng.below(64)).min(b.len() - a);
                    let piece = b[a..a + n].to_vec();
                    b.splice(a..a, piece);
                }
            }
        }
    }
    b
}

fn digit_runs(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let s = i;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn find(h: &[u8], n: &[u8]) -> Option<usize> {
    h.windows(n.len()).position(|w| w == n)
}

/// What reading one input gave.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// Frames read.
    pub frames: usize,
    /// Errors (frames that could not be read).
    pub errors: usize,
    /// Something wrong: a panic's message, items out of order, nothing read
    /// from a file.
    pub fault: Option<String>,
}

/// Reads `bytes` as `source` within `limits`: every item, checking that
/// indices run 0, 1, 2, … and that a file gives at least one item.
pub fn read_all(source: Source, bytes: Vec<u8>, limits: ReadLimits) -> Outcome {
    let run = std::panic::catch_unwind(move || {
        let reader = match source {
            Source::File(name) => FrameReader::from_bytes(name, bytes, limits),
            Source::Stream => {
                FrameReader::from_reader(Box::new(std::io::Cursor::new(bytes)), limits)
            }
        };
        let mut out = Outcome::default();
        for (k, item) in reader.enumerate() {
            let index = match &item {
                Ok(f) => {
                    out.frames += 1;
                    if f.points.len() > limits.max_points as usize {
                        out.fault = Some(format!("frame {k}: {} points", f.points.len()));
                    }
                    f.index
                }
                Err(e) => {
                    out.errors += 1;
                    e.index
                }
            };
            if index != k {
                out.fault = Some(format!("item {k} has index {index}"));
            }
        }
        if matches!(source, Source::File(_)) && out.frames + out.errors == 0 {
            out.fault = Some("a file gave neither a frame nor an error".into());
        }
        out
    });
    run.unwrap_or_else(|e| Outcome {
        fault: Some(format!(
            "panic: {}",
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        )),
        ..Default::default()
    })
}

/// Counts of a fuzzing run over one seed.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    /// Inputs read.
    pub inputs: usize,
    /// Frames and errors they gave.
    pub frames: usize,
    /// Errors among them.
    pub errors: usize,
    /// The slowest input.
    pub slowest: Duration,
    /// The largest allocation seen, bytes.
    pub largest_alloc: usize,
    /// Time of the whole run.
    pub time: Duration,
    /// Faults found, with the input that gave each (at most a few kept).
    pub faults: Vec<(String, Vec<u8>)>,
}

/// The largest allocation the readers may make within `limits`: a frame of
/// `max_points` points in a growing vector (three f64 a point, doubled), a
/// megabyte of buffers besides.
pub fn allowed_alloc(limits: &ReadLimits) -> usize {
    limits.max_points as usize * 3 * 8 * 2 + (1 << 20)
}

/// `n` mutations of seed `s` (the others as splice partners), read one by
/// one on a worker thread, each within `bound`; `alloc` the binary's
/// counting allocator.
pub fn fuzz(
    s: &Seed,
    others: &[Seed],
    n: usize,
    seed: u64,
    limits: ReadLimits,
    bound: Duration,
    alloc: &'static CountingAlloc,
) -> Tally {
    let start = Instant::now();
    let mut rng = Rng(seed);
    let mut t = Tally::default();
    let (tx, rx) = std::sync::mpsc::channel::<(Source, Vec<u8>)>();
    let (back_tx, back_rx) = std::sync::mpsc::channel::<(Outcome, usize)>();
    let worker = std::thread::spawn(move || {
        for (source, bytes) in rx {
            alloc.reset();
            let o = read_all(source, bytes, limits);
            if back_tx.send((o, alloc.largest())).is_err() {
                return;
            }
        }
    });
    for _ in 0..n {
        let other = &others[rng.below(others.len())].bytes;
        let input = mutate(&mut rng, &s.bytes, other);
        let began = Instant::now();
        if tx.send((s.source, input.clone())).is_err() {
            break;
        }
        match back_rx.recv_timeout(bound) {
            Ok((o, largest)) => {
                t.inputs += 1;
                t.frames += o.frames + o.errors;
                t.errors += o.errors;
                t.slowest = t.slowest.max(began.elapsed());
                t.largest_alloc = t.largest_alloc.max(largest);
                let fault = o.fault.or_else(|| {
                    (largest > allowed_alloc(&limits))
                        .then(|| format!("an allocation of {largest} bytes"))
                });
                if let Some(f) = fault {
                    if t.faults.len() < 5 {
                        t.faults.push((f, input));
                    }
                }
            }
            Err(_) => {
                t.faults
                    .push((format!("no answer within {bound:?}"), input));
                // The worker may be stuck: leave it.
                t.time = start.elapsed();
                return t;
            }
        }
    }
    drop(tx);
    let _ = worker.join();
    t.time = start.elapsed();
    t
}
