//! Scoring skeleton events against ground truth (DESIGN.md "Ground truth and
//! metrics").
//!
//! [`evaluate`] takes a [`GroundTruth`] rig and an event stream and returns a
//! [`Report`]: whole-sequence metrics plus one [`FrameScore`] per GT frame.
//! Every length in a report is a fraction of [`GroundTruth::diag`]
//! (0.01 = 1% of the bounding-box diagonal); [`Report::summary_line`] prints
//! them as percentages.
//!
//! # Definitions
//! - **Frame matching.** A skeleton event belongs to GT frame `event.frame`.
//!   For each frame the *last* skeleton event of the requested stage wins;
//!   other stages, error and summary events, and events for frames beyond
//!   the GT are ignored. A frame is *present* when its winning skeleton has
//!   at least one node.
//! - **Samples.** GT bone samples are [`GroundTruth::bone_samples`] with step
//!   [`SAMPLE_STEP`]` × diag` (active bones only); skeleton samples are
//!   [`Skeleton::sample`] with the same step (nodes plus points along edges).
//! - **Distance to the skeleton** is exact: the distance to the nearest point
//!   on any edge segment or isolated node (no quantization to samples).
//!   **Distance to the GT** is the exact distance to the nearest active bone
//!   segment.
//! - **Undefined values.** A mean over nothing (no present frame, no frame
//!   pair, no GT frame) is `NaN` (serialized as `null`, printed as `-`).

use crate::event::{Event, SkeletonEvent, Stage};
use crate::gt::{BoneSample, GroundTruth};
use crate::skeleton::{Skeleton, Topology};
use crate::{Point, Vector};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::collections::HashMap;

/// Spacing of GT bone samples and skeleton samples, as a fraction of the
/// diagonal (DESIGN.md: "bone samples every 0.5% of diag").
pub const SAMPLE_STEP: f64 = 0.005;

/// A GT bone sample counts as recalled when the skeleton passes within this
/// distance of it, as a fraction of the diagonal (DESIGN.md: 3%).
pub const RECALL_RADIUS: f64 = 0.03;

/// Node id that means "no identity": [`SkeletonEvent::skeleton`] fills
/// missing ids with it. Nodes carrying it take no part in `id_drift` and
/// `id_kept`.
pub const NO_ID: u64 = u64::MAX;

/// Frames evaluated per parallel batch: bounds memory to a batch of
/// per-frame sample data, independent of the sequence length.
const CHUNK: usize = 64;

/// Whole-sequence scores of one stage's skeletons against ground truth.
///
/// Lengths are fractions of [`GroundTruth::diag`]; fractions are in `[0, 1]`.
/// A value that is a mean over nothing is `NaN`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    /// The stage whose skeleton events were scored.
    pub stage: Stage,
    /// Number of GT frames (the denominator of `coverage`, `recall`,
    /// `connected`).
    pub frames: usize,
    /// Fraction of GT frames with a skeleton of the stage (≥ 1 node).
    pub coverage: f64,
    /// Mean over present frames of the frame's mean distance from skeleton
    /// samples to the nearest active GT bone segment (fraction of diag).
    pub precision: f64,
    /// Mean over all GT frames of the fraction of GT bone samples within
    /// [`RECALL_RADIUS`] of the skeleton; a missing frame scores 0.
    pub recall: f64,
    /// Mean frame-to-frame change of the offset from a GT bone sample to its
    /// nearest skeleton point, over all samples `(bone, k)` present in both
    /// frames of all consecutive present frame pairs (fraction of diag).
    pub jitter: f64,
    /// Fraction of GT frames whose skeleton is present and has exactly one
    /// connected component.
    pub connected: f64,
    /// Fraction of consecutive frame pairs, both present, whose endpoint
    /// count or junction count differs.
    pub topo_flips: f64,
    /// Mean distance between a node at `t+1` and where the body carried the
    /// node with the same id from `t` (fraction of diag), over all repeated
    /// ids of all consecutive present frame pairs. `None` when no id repeats.
    pub id_drift: Option<f64>,
    /// Mean over frames `t ≥ 1` (with `t-1` and `t` present and frame `t`
    /// carrying ids) of the fraction of frame `t`'s distinct ids that frame
    /// `t-1` also has. `None` when there is no such frame.
    pub id_kept: Option<f64>,
    /// One score per GT frame, in frame order.
    pub per_frame: Vec<FrameScore>,
}

/// Scores of one GT frame. Lengths are fractions of the diagonal; the pair
/// metrics (`jitter`, `id_drift`, `id_kept`) compare this frame with the
/// previous one and are `None` when either is missing.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FrameScore {
    /// GT frame index.
    pub frame: usize,
    /// Whether a skeleton of the stage with ≥ 1 node exists for the frame.
    pub present: bool,
    /// Mean distance from skeleton samples to the nearest active GT bone
    /// segment; `None` when absent or when the frame has no active bone.
    pub precision: Option<f64>,
    /// Fraction of GT bone samples within [`RECALL_RADIUS`] of the skeleton;
    /// 0 when absent, 1 when present and the frame has no active bone.
    pub recall: f64,
    /// Skeleton node count (0 when absent).
    pub nodes: usize,
    /// Nodes of degree 1.
    pub endpoints: usize,
    /// Nodes of degree ≥ 3.
    pub junctions: usize,
    /// Connected components (isolated nodes count).
    pub components: usize,
    /// Independent cycles.
    pub loops: usize,
    /// Mean offset change vs. the previous frame over the bone samples
    /// present in both; `None` without a present previous frame or without
    /// common samples.
    pub jitter: Option<f64>,
    /// Mean id drift of the ids repeated from the previous frame; `None`
    /// when no id repeats (or no GT sample is active in both frames).
    pub id_drift: Option<f64>,
    /// Fraction of this frame's distinct ids present in the previous frame;
    /// `None` without a present previous frame or without ids.
    pub id_kept: Option<f64>,
}

/// Scores the skeleton events of `stage` in `events` against `gt`.
///
/// Inputs: a checked ground truth (see [`GroundTruth::check`]) and an event
/// stream in any order (see the module docs for frame matching). Output: a
/// [`Report`] with lengths as fractions of `gt.diag`.
///
/// Frames are evaluated in parallel (rayon) in batches of bounded size; all
/// sums are taken sequentially in frame order, so the result does not depend
/// on the thread count.
pub fn evaluate(gt: &GroundTruth, events: &[Event], stage: Stage) -> Report {
    let n = gt.frames.len();
    let chosen = select(events, stage, n);
    let step = SAMPLE_STEP * gt.diag;

    let mut per_frame = Vec::with_capacity(n);
    let mut acc = Totals::default();
    let mut prev: Option<FrameData> = None;
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let mut data: Vec<FrameData> = (start..end)
            .into_par_iter()
            .map(|t| frame_data(gt, t, chosen[t], step))
            .collect();
        let pairs: Vec<Option<PairScore>> = (0..data.len())
            .into_par_iter()
            .map(|i| {
                let before = if i == 0 {
                    prev.as_ref()
                } else {
                    Some(&data[i - 1])
                };
                before.and_then(|b| pair_score(b, &data[i]))
            })
            .collect();
        for (i, (d, p)) in data.iter().zip(&pairs).enumerate() {
            per_frame.push(acc.add(start + i, d, p.as_ref(), gt.diag));
        }
        prev = data.pop();
    }
    acc.report(stage, n, per_frame)
}

impl Report {
    /// One human-readable line: lengths and fractions as percentages,
    /// `id_kept` as a fraction, `-` for undefined values. Example:
    /// `stage final  frames 60  coverage 100.0%  precision 0.62%  recall 97.1%
    /// jitter 0.21%  connected 100.0%  topo_flips 1.7%  id_drift 0.12%  id_kept 0.990`
    /// (on one line).
    pub fn summary_line(&self) -> String {
        let stage = match self.stage {
            Stage::Initial => "initial",
            Stage::Forward => "forward",
            Stage::Final => "final",
        };
        let kept = match self.id_kept {
            Some(k) if k.is_finite() => format!("{k:.3}"),
            _ => "-".to_string(),
        };
        format!(
            "stage {stage}  frames {}  coverage {}  precision {}  recall {}  jitter {}  \
             connected {}  topo_flips {}  id_drift {}  id_kept {kept}",
            self.frames,
            pct(self.coverage, 1),
            pct(self.precision, 2),
            pct(self.recall, 1),
            pct(self.jitter, 2),
            pct(self.connected, 1),
            pct(self.topo_flips, 1),
            pct(self.id_drift.unwrap_or(f64::NAN), 2),
        )
    }
}

/// `x` as a percentage with `decimals` digits, or `-` when not finite.
fn pct(x: f64, decimals: usize) -> String {
    if x.is_finite() {
        format!("{:.*}%", decimals, 100.0 * x)
    } else {
        "-".to_string()
    }
}

/// `sum / count`, `NaN` when `count` is 0.
fn mean(sum: f64, count: usize) -> f64 {
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

/// The winning skeleton event of `stage` for each of the `n` GT frames.
fn select(events: &[Event], stage: Stage, n: usize) -> Vec<Option<&SkeletonEvent>> {
    let mut chosen = vec![None; n];
    for e in events {
        if let Event::Skeleton(s) = e {
            if s.stage == stage && s.frame < n {
                chosen[s.frame] = Some(s);
            }
        }
    }
    chosen
}

/// What one frame contributes, kept until its pair with the next frame is
/// scored.
struct FrameData {
    /// The skeleton, when present (≥ 1 node).
    skel: Option<Skeleton>,
    /// GT bone samples of the frame (active bones only).
    samples: Vec<BoneSample>,
    /// Index in `samples` of sample `(bone, 0)`, per bone; `None` when the
    /// bone is inactive.
    bone_start: Vec<Option<usize>>,
    /// Per GT sample: nearest skeleton point minus the sample (input units).
    /// Empty when the skeleton is absent.
    offsets: Vec<Vector>,
    /// Mean skeleton-to-GT distance (input units).
    precision: Option<f64>,
    /// Fraction of GT samples near the skeleton.
    recall: f64,
    /// Topology counts (zero when absent).
    topo: Topology,
}

/// Single-frame scores of frame `t`.
fn frame_data(gt: &GroundTruth, t: usize, event: Option<&SkeletonEvent>, step: f64) -> FrameData {
    let samples = gt.bone_samples(t, step);
    let mut bone_start = vec![None; gt.bones().len()];
    for (i, s) in samples.iter().enumerate() {
        if s.k == 0 {
            bone_start[s.bone] = Some(i);
        }
    }
    let skel = event.map(SkeletonEvent::skeleton).filter(|s| !s.is_empty());
    let Some(sk) = skel else {
        return FrameData {
            skel: None,
            samples,
            bone_start,
            offsets: Vec::new(),
            precision: None,
            recall: 0.0,
            topo: Topology::default(),
        };
    };

    let segments: Vec<(Point, Point)> = gt
        .bones()
        .into_iter()
        .filter(|&b| gt.bone_active(t, b))
        .map(|(a, b)| (gt.joint(t, a), gt.joint(t, b)))
        .collect();
    let precision = if segments.is_empty() {
        None
    } else {
        let pts = sk.sample(step);
        let sum: f64 = pts
            .iter()
            .map(|p| {
                segments
                    .iter()
                    .map(|&(a, b)| (closest_on_segment(p, &a, &b) - p).norm())
                    .fold(f64::INFINITY, f64::min)
            })
            .sum();
        Some(sum / pts.len() as f64)
    };

    let curve = Curve::new(&sk, step);
    let mut scratch = Vec::new();
    let offsets: Vec<Vector> = samples
        .iter()
        .map(|s| curve.nearest(&s.at, &mut scratch) - s.at)
        .collect();
    let radius = RECALL_RADIUS * gt.diag;
    let recall = if samples.is_empty() {
        1.0
    } else {
        offsets.iter().filter(|o| o.norm() <= radius).count() as f64 / samples.len() as f64
    };
    let topo = sk.topology();
    FrameData {
        skel: Some(sk),
        samples,
        bone_start,
        offsets,
        precision,
        recall,
        topo,
    }
}

/// Scores of a consecutive pair of present frames (in input units).
struct PairScore {
    /// Sum and count of offset changes over common samples.
    jitter: (f64, usize),
    /// Endpoint or junction count changed.
    flip: bool,
    /// Sum and count of id drifts over repeated ids.
    drift: (f64, usize),
    /// Fraction of the later frame's ids also in the earlier one.
    kept: Option<f64>,
}

/// Pair metrics of frames `a` (at `t`) and `b` (at `t+1`); `None` unless
/// both are present.
fn pair_score(a: &FrameData, b: &FrameData) -> Option<PairScore> {
    let (sa, sb) = (a.skel.as_ref()?, b.skel.as_ref()?);

    let mut jitter = (0.0, 0);
    for (s, oa) in a.samples.iter().zip(&a.offsets) {
        if let Some(j) = b.bone_start[s.bone] {
            let ob = b.offsets[j + s.k];
            jitter.0 += (ob - oa).norm();
            jitter.1 += 1;
        }
    }

    let flip = a.topo.endpoints != b.topo.endpoints || a.topo.junctions != b.topo.junctions;

    // First node of every valid id in each frame, in node order.
    let first = |s: &Skeleton| {
        let mut order = Vec::new();
        let mut map = HashMap::new();
        for (k, &id) in s.ids.iter().enumerate() {
            if id != NO_ID && !map.contains_key(&id) {
                map.insert(id, k);
                order.push((id, k));
            }
        }
        (order, map)
    };
    let (_, map_a) = first(sa);
    let (order_b, _) = first(sb);
    let kept = if order_b.is_empty() {
        None
    } else {
        let n = order_b
            .iter()
            .filter(|(id, _)| map_a.contains_key(id))
            .count();
        Some(n as f64 / order_b.len() as f64)
    };

    // GT samples of `a` whose bone is also active in `b`.
    let common: Vec<usize> = (0..a.samples.len())
        .filter(|&i| b.bone_start[a.samples[i].bone].is_some())
        .collect();
    let mut drift = (0.0, 0);
    if !common.is_empty() && order_b.iter().any(|(id, _)| map_a.contains_key(id)) {
        let pts: Vec<[f64; 3]> = common
            .iter()
            .map(|&i| {
                let p = a.samples[i].at;
                [p.x, p.y, p.z]
            })
            .collect();
        let tree: ImmutableKdTree<f64, 3> =
            ImmutableKdTree::new_from_slice(&pts).expect("sample count fits u32");
        for &(id, kb) in &order_b {
            let Some(&ka) = map_a.get(&id) else { continue };
            let node_a = sa.nodes[ka];
            let q = [node_a.x, node_a.y, node_a.z];
            let nn = tree
                .query(&q)
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute();
            let s = a.samples[common[nn.item as usize]];
            let moved = b.samples[b.bone_start[s.bone].expect("common bone") + s.k].at;
            let predicted = moved + (node_a - s.at);
            drift.0 += (sb.nodes[kb] - predicted).norm();
            drift.1 += 1;
        }
    }
    Some(PairScore {
        jitter,
        flip,
        drift,
        kept,
    })
}

/// Running sums over frames, taken sequentially in frame order.
#[derive(Default)]
struct Totals {
    present: usize,
    precision: (f64, usize),
    recall: f64,
    connected: usize,
    jitter: (f64, usize),
    pairs: usize,
    flips: usize,
    drift: (f64, usize),
    kept: (f64, usize),
}

impl Totals {
    /// Adds frame `t` and its pair with `t-1`; returns the frame's score.
    fn add(&mut self, t: usize, d: &FrameData, p: Option<&PairScore>, diag: f64) -> FrameScore {
        let present = d.skel.is_some();
        if present {
            self.present += 1;
        }
        if let Some(x) = d.precision {
            self.precision.0 += x / diag;
            self.precision.1 += 1;
        }
        self.recall += d.recall;
        if present && d.topo.components == 1 {
            self.connected += 1;
        }
        let (mut jitter, mut id_drift, mut id_kept) = (None, None, None);
        if let Some(p) = p {
            self.pairs += 1;
            self.flips += usize::from(p.flip);
            self.jitter.0 += p.jitter.0 / diag;
            self.jitter.1 += p.jitter.1;
            self.drift.0 += p.drift.0 / diag;
            self.drift.1 += p.drift.1;
            if p.jitter.1 > 0 {
                jitter = Some(p.jitter.0 / diag / p.jitter.1 as f64);
            }
            if p.drift.1 > 0 {
                id_drift = Some(p.drift.0 / diag / p.drift.1 as f64);
            }
            if let Some(k) = p.kept {
                self.kept.0 += k;
                self.kept.1 += 1;
                id_kept = Some(k);
            }
        }
        FrameScore {
            frame: t,
            present,
            precision: d.precision.map(|x| x / diag),
            recall: d.recall,
            nodes: d.skel.as_ref().map_or(0, Skeleton::len),
            endpoints: d.topo.endpoints,
            junctions: d.topo.junctions,
            components: d.topo.components,
            loops: d.topo.loops,
            jitter,
            id_drift,
            id_kept,
        }
    }

    /// The whole-sequence report over `frames` GT frames.
    fn report(&self, stage: Stage, frames: usize, per_frame: Vec<FrameScore>) -> Report {
        Report {
            stage,
            frames,
            coverage: mean(self.present as f64, frames),
            precision: mean(self.precision.0, self.precision.1),
            recall: mean(self.recall, frames),
            jitter: mean(self.jitter.0, self.jitter.1),
            connected: mean(self.connected as f64, frames),
            topo_flips: mean(self.flips as f64, self.pairs),
            id_drift: (self.drift.1 > 0).then(|| self.drift.0 / self.drift.1 as f64),
            id_kept: (self.kept.1 > 0).then(|| self.kept.0 / self.kept.1 as f64),
            per_frame,
        }
    }
}

/// Closest point to `p` on segment `ab` (exact projection, clamped).
fn closest_on_segment(p: &Point, a: &Point, b: &Point) -> Point {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 == 0.0 {
        return *a;
    }
    let u = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
    a + ab * u
}

/// A skeleton as a set of primitives (edge segments and isolated nodes)
/// with a kd-tree over points sampled along them, for exact nearest-point
/// queries.
struct Curve<'a> {
    skel: &'a Skeleton,
    /// Edges `[a, b]`, then isolated nodes as `[k, k]`.
    prims: Vec<[usize; 2]>,
    /// Primitive of every tree point.
    tags: Vec<usize>,
    tree: ImmutableKdTree<f64, 3>,
    /// Upper bound on the distance from any primitive point to the nearest
    /// tree point of the same primitive, plus a rounding margin.
    slack: f64,
}

impl<'a> Curve<'a> {
    /// Samples every primitive of `skel` at most `step` apart (ends included).
    fn new(skel: &'a Skeleton, step: f64) -> Self {
        let deg = skel.degrees();
        let prims: Vec<[usize; 2]> = skel
            .edges
            .iter()
            .copied()
            .chain((0..skel.len()).filter(|&k| deg[k] == 0).map(|k| [k, k]))
            .collect();
        let mut pts = Vec::new();
        let mut tags = Vec::new();
        for (i, &[a, b]) in prims.iter().enumerate() {
            let (pa, pb) = (skel.nodes[a], skel.nodes[b]);
            let n = ((pb - pa).norm() / step).ceil().max(1.0) as usize;
            for k in 0..=n {
                let p = pa + (pb - pa) * (k as f64 / n as f64);
                pts.push([p.x, p.y, p.z]);
                tags.push(i);
            }
        }
        let tree = ImmutableKdTree::new_from_slice(&pts).expect("point count fits u32");
        Curve {
            skel,
            prims,
            tags,
            tree,
            slack: 0.5 * step * (1.0 + 1e-9) + 1e-12 * step,
        }
    }

    /// The exact nearest point to `q` on the skeleton. The nearest tree
    /// point bounds the true distance `d` from above by `d0`; the primitive
    /// holding the true nearest point has a tree point within `d + step/2 ≤
    /// d0 + step/2`, so testing exactly the primitives of the tree points in
    /// that ball is exact. Ties go to the lowest primitive index.
    fn nearest(&self, q: &Point, scratch: &mut Vec<usize>) -> Point {
        let qa = [q.x, q.y, q.z];
        let nn = self
            .tree
            .query(&qa)
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        let r = nn.distance.sqrt() + self.slack;
        scratch.clear();
        self.tree
            .query(&qa)
            .within::<SquaredEuclidean<f64>>(r * r)
            .unsorted()
            .visit(|m| scratch.push(self.tags[m.item as usize]));
        scratch.push(self.tags[nn.item as usize]);
        scratch.sort_unstable();
        scratch.dedup();
        let mut best = (f64::INFINITY, *q);
        for &i in scratch.iter() {
            let [a, b] = self.prims[i];
            let c = closest_on_segment(q, &self.skel.nodes[a], &self.skel.nodes[b]);
            let d = (c - q).norm_squared();
            if d < best.0 {
                best = (d, c);
            }
        }
        best.1
    }
}
