//! Synthetic animated point clouds of articulated shapes with a
//! ground-truth rig (DESIGN.md "Ground truth and metrics").
//!
//! A [`Shape`] is a tree of joints (plus, for [`Shape::Handle`], one extra
//! bone closing a loop); every bone is a tube (a [`Capsule`] around the
//! segment between its joints). Frame `t` is the boundary of the union of
//! the tubes of the active bones, posed analytically at `t` and sampled
//! afresh (no correspondence between frames), optionally as a single-view
//! scan with noise, outliers and holes. The ground truth bones are exactly
//! the tube axes.
//!
//! Everything is deterministic in `(shape, options, t)`: frame `t` uses
//! random streams derived from `(seed, t)` only, so frames can be generated
//! in any order, alone, or in parallel.

mod rig;
mod scan;
mod surface;
#[cfg(test)]
mod tests;

pub use surface::Capsule;

use crate::lab::gt::GroundTruth;
use crate::output::files::write_point_cloud_ply;
use crate::types::Point;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rig::{Motion, Posed};
use std::io::{self, BufWriter, Write};
use std::path::Path;
use surface::{Sample, Tubes};

/// The articulated shapes the generator can animate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Shape {
    /// Humanoid (17 joints, 5 leaves: head, hands, feet) walking along a
    /// wide circle with swinging, bending arms and legs.
    Walker,
    /// Trotting four-legged animal (22 joints, 6 leaves: head, four feet,
    /// tail tip) with a five-joint tail swaying in a travelling wave.
    Quadruped,
    /// Eight-armed creature (58 joints, 9 leaves: head, arm tips), each arm
    /// a chain of seven joints curling with travelling waves.
    Octopus,
    /// The quadruped with a two-bone horn (24 joints) that is absent in the
    /// first third of the sequence and grows from zero to full length over
    /// the second third (6 leaves, then 7).
    Grower,
    /// Standing humanoid (17 joints, one link) with its right hand on its
    /// hip: the arm, a hand-to-pelvis bone and the torso form one loop
    /// around a clear hole. It sways and waves its left arm (4 leaves).
    Handle,
}

impl Shape {
    /// Every shape, in declaration order.
    pub const ALL: [Shape; 5] = [
        Shape::Walker,
        Shape::Quadruped,
        Shape::Octopus,
        Shape::Grower,
        Shape::Handle,
    ];

    /// The shape's command-line name (`walker`, `quadruped`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Shape::Walker => "walker",
            Shape::Quadruped => "quadruped",
            Shape::Octopus => "octopus",
            Shape::Grower => "grower",
            Shape::Handle => "handle",
        }
    }
}

/// How a synthetic sequence is generated.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SynthOptions {
    /// Number of frames in the sequence.
    #[arg(long, default_value_t = 60)]
    pub frames: usize,
    /// Surface points per frame, about: each frame draws its own count
    /// uniformly within ±8% (before holes and outliers). With --scan, the
    /// number of visible points kept.
    #[arg(long, default_value_t = 20000)]
    pub points: usize,
    /// Random seed; the same seed gives the same frames.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Animation rate: 2 moves twice as far per frame.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Gaussian noise: standard deviation per coordinate as a fraction of
    /// the ground-truth diagonal.
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Outliers as a fraction of the frame's points, uniform in its
    /// bounding box grown by 10%.
    #[arg(long, default_value_t = 0.0)]
    pub outliers: f64,
    /// Single-view scan: keep only surface seen from a fixed virtual
    /// camera (front-facing and not occluded).
    #[arg(long)]
    pub scan: bool,
    /// Holes per frame: points within 4% of the diagonal of this many
    /// random surface points are removed.
    #[arg(long, default_value_t = 0)]
    pub holes: usize,
    /// Write ASCII PLY instead of binary little-endian.
    #[arg(long)]
    pub ascii: bool,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            frames: 60,
            points: 20000,
            seed: 1,
            speed: 1.0,
            noise: 0.0,
            outliers: 0.0,
            scan: false,
            holes: 0,
            ascii: false,
        }
    }
}

impl SynthOptions {
    /// These options as the single-view scan variant that the quality
    /// targets name (DESIGN.md): `scan` on, noise 0.5% and outliers 1% of
    /// the diagonal, when `scan`; unchanged otherwise.
    pub fn scanned(self, scan: bool) -> Self {
        if scan {
            SynthOptions {
                scan: true,
                noise: 0.005,
                outliers: 0.01,
                ..self
            }
        } else {
            self
        }
    }
}

/// Hole radius as a fraction of the diagonal.
const HOLE_RADIUS: f64 = 0.04;
/// Camera distance from the scene centre, in diagonals.
const CAMERA_DISTANCE: f64 = 3.0;

/// Random streams of a frame besides the sampling chunks (which use
/// streams `0..16`).
const STREAM_COUNT: u64 = 1 << 32;
const STREAM_HOLES: u64 = STREAM_COUNT + 1;
const STREAM_NOISE: u64 = STREAM_COUNT + 2;
const STREAM_OUTLIERS: u64 = STREAM_COUNT + 3;

/// One animated sequence: its ground truth, and frames generated on demand.
#[derive(Debug, Clone)]
pub struct Synth {
    shape: Shape,
    opts: SynthOptions,
    motion: Motion,
    gt: GroundTruth,
    centre: Point,
    eye: Point,
}

impl Synth {
    /// Sets up `shape` animated with `opts`: poses every frame's joints for
    /// the ground truth (cheap; no surface is sampled).
    pub fn new(shape: Shape, opts: &SynthOptions) -> Synth {
        let motion = Motion {
            speed: opts.speed,
            frames: opts.frames,
        };
        let poses: Vec<Posed> = (0..opts.frames.max(1))
            .map(|t| rig::pose(shape, t, motion))
            .collect();
        let boxes: Vec<(Point, Point)> = poses
            .iter()
            .map(|p| {
                Tubes::new(&p.capsules())
                    .bounds()
                    .expect("every shape has active bones")
            })
            .collect();
        let diag = boxes.iter().map(|(lo, hi)| (hi - lo).norm()).sum::<f64>() / boxes.len() as f64;
        let (lo, hi) = boxes
            .iter()
            .copied()
            .reduce(|(lo, hi), (l, h)| (lo.inf(&l), hi.sup(&h)))
            .expect("at least one frame");
        let centre = nalgebra::center(&lo, &hi);
        let eye = centre + scan::camera_direction() * (CAMERA_DISTANCE * diag);
        let first = &poses[0];
        let gt = GroundTruth {
            joints: first.names.clone(),
            parents: first.parents.clone(),
            frames: poses
                .iter()
                .take(opts.frames)
                .map(|p| p.joints.iter().map(|q| [q.x, q.y, q.z]).collect())
                .collect(),
            active: poses
                .iter()
                .take(opts.frames)
                .map(|p| p.active.clone())
                .collect(),
            diag,
            links: first.links.iter().map(|(l, _)| *l).collect(),
        };
        Synth {
            shape,
            opts: opts.clone(),
            motion,
            gt,
            centre,
            eye,
        }
    }

    /// The shape animated.
    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// The options it was made with.
    pub fn options(&self) -> &SynthOptions {
        &self.opts
    }

    /// Ground truth of frames `0..frames`: joint names, parent tree, joint
    /// positions and activity per frame, links, and `diag`, the mean over
    /// the frames of the bounding-box diagonal of the clean surface (the
    /// union of the active tubes, computed exactly, before scan, noise,
    /// outliers or holes). Metrics are fractions of `diag`.
    pub fn ground_truth(&self) -> &GroundTruth {
        &self.gt
    }

    /// Position of the virtual scanner: 3 diagonals from the centre of the
    /// whole sequence's bounding box, towards −y (front), slightly right
    /// (+x) and above (+z). Fixed for the sequence; used by `scan`.
    pub fn camera(&self) -> Point {
        self.eye
    }

    /// Which of frame `t`'s GT bone samples the cloud `points` shows: one
    /// flag per sample of `ground_truth().bone_samples(t, SAMPLE_STEP ×
    /// diag)` (eval's samples, same order), true when at least 5 points
    /// lie within the sample's tube radius + 2% of the diagonal (its tube:
    /// the widest capsule whose axis passes through it). On a single-view
    /// scan the samples not shown (limbs behind the body) bound what a
    /// skeleton of that frame alone can recall.
    pub fn observed(&self, t: usize, points: &[Point]) -> Vec<bool> {
        let diag = self.gt.diag;
        let caps = self.capsules(t);
        let cloud = crate::geometry::kdtree::PointTree::new(points);
        self.gt
            .bone_samples(t, crate::lab::eval::SAMPLE_STEP * diag)
            .iter()
            .map(|b| {
                let r = caps
                    .iter()
                    .filter(|c| c.axis_distance(&b.at) <= 1e-6 * diag)
                    .map(|c| c.r)
                    .fold(0.0, f64::max);
                let mut n = 0;
                cloud.within(&b.at, r + 0.02 * diag, |_, _| n += 1);
                n >= 5
            })
            .collect()
    }

    /// Centre of the bounding box of the whole sequence's clean surface.
    pub fn centre(&self) -> Point {
        self.centre
    }

    /// The tubes of frame `t` (one per active bone, tree bones in joint
    /// order, then links): the clean surface is the boundary of their
    /// union. Works for any `t`, also beyond `frames`.
    pub fn capsules(&self, t: usize) -> Vec<Capsule> {
        rig::pose(self.shape, t, self.motion).capsules()
    }

    /// Clean surface samples of frame `t` (visible ones only with `scan`).
    fn samples(&self, t: usize) -> Vec<Sample> {
        let tubes = Tubes::new(&self.capsules(t));
        let seed = self.opts.seed;
        let n = (self.opts.points as f64
            * frame_rng(seed, t, STREAM_COUNT).random_range(0.92..=1.08))
        .round() as usize;
        let seed_of = |c: usize| stream_seed(seed, t, c as u64);
        if self.opts.scan {
            let eye = self.eye;
            tubes.sample_boundary(n, seed_of, |s| scan::visible(&tubes, s, &eye))
        } else {
            tubes.sample_boundary(n, seed_of, |_| true)
        }
    }

    /// The point cloud of frame `t` (input units, same frame as the ground
    /// truth).
    ///
    /// Steps: area-uniform samples on the boundary of the union of the
    /// active tubes, `points` × U(0.92, 1.08) of them; with `scan` only
    /// visible samples are kept and drawing continues until that many are
    /// visible (so the count does not drop); then `holes` holes (radius 4%
    /// of `diag`) around random points; then Gaussian noise of sigma
    /// `noise × diag`; then `round(outliers × n)` outliers uniform in the
    /// bounding box grown by 10%. Deterministic in `(shape, options, t)` and
    /// independent of any other frame.
    pub fn frame_points(&self, t: usize) -> Vec<Point> {
        let seed = self.opts.seed;
        let diag = self.gt.diag;
        let mut points: Vec<Point> = self.samples(t).into_iter().map(|s| s.p).collect();
        if self.opts.holes > 0 {
            let mut rng = frame_rng(seed, t, STREAM_HOLES);
            scan::punch_holes(&mut points, self.opts.holes, HOLE_RADIUS * diag, &mut rng);
        }
        if self.opts.noise > 0.0 {
            let mut rng = frame_rng(seed, t, STREAM_NOISE);
            scan::add_noise(&mut points, self.opts.noise * diag, &mut rng);
        }
        if self.opts.outliers > 0.0 {
            let count = (self.opts.outliers * points.len() as f64).round() as usize;
            let mut rng = frame_rng(seed, t, STREAM_OUTLIERS);
            scan::add_outliers(&mut points, count, &mut rng);
        }
        points
    }
}

/// SplitMix64 finaliser: a well-mixed 64-bit hash step.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Seed of random stream `stream` of frame `t`.
fn stream_seed(seed: u64, t: usize, stream: u64) -> u64 {
    mix(mix(mix(seed) ^ t as u64) ^ stream)
}

fn frame_rng(seed: u64, t: usize, stream: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(stream_seed(seed, t, stream))
}

/// Writes the sequence to `dir`: `dir/frames/frame_0000.ply`, ... (PLY,
/// binary little-endian `float x y z`, or ASCII with `opts.ascii`) and
/// `dir/gt.json`. Creates the directories and removes `frame_*.ply` files
/// left in `dir/frames` by an earlier run, so the folder holds exactly this
/// sequence; returns the ground truth.
pub fn write_sequence(shape: Shape, opts: &SynthOptions, dir: &Path) -> io::Result<GroundTruth> {
    let synth = Synth::new(shape, opts);
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames)?;
    for entry in std::fs::read_dir(&frames)? {
        let path = entry?.path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        if name.starts_with("frame_") && name.ends_with(".ply") {
            std::fs::remove_file(&path)?;
        }
    }
    for t in 0..opts.frames {
        let file =
            std::fs::File::create(frames.join(crate::output::files::frame_file_name(t, "ply")))?;
        let mut out = BufWriter::new(file);
        write_point_cloud_ply(&mut out, &synth.frame_points(t), !opts.ascii)?;
        out.flush()?;
    }
    synth.ground_truth().save(&dir.join("gt.json"))?;
    Ok(synth.gt)
}

/// Frames `0..opts.frames` as [`write_stream`] writes them, one PLY file's
/// bytes each, for a test or a bench that feeds them to `skelstream run -`
/// at its own pace.
pub fn stream_frames(shape: Shape, opts: &SynthOptions) -> Vec<Vec<u8>> {
    let synth = Synth::new(shape, opts);
    (0..opts.frames)
        .map(|t| {
            let mut bytes = Vec::new();
            write_point_cloud_ply(&mut bytes, &synth.frame_points(t), !opts.ascii)
                .expect("writing to memory does not fail");
            bytes
        })
        .collect()
}

/// Writes frames `0..opts.frames` to `out` as concatenated PLY files, one
/// after another (binary little-endian unless `opts.ascii`), for piping
/// into `skelstream run -`. No ground truth is written. Flushes after each
/// frame.
pub fn write_stream(shape: Shape, opts: &SynthOptions, out: &mut impl Write) -> io::Result<()> {
    let synth = Synth::new(shape, opts);
    for t in 0..opts.frames {
        write_point_cloud_ply(out, &synth.frame_points(t), !opts.ascii)?;
        out.flush()?;
    }
    Ok(())
}
