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
//!
//! # Metrics (lengths as fractions of `diag`)
//! - `coverage`: fraction of GT frames that are present.
//! - `precision`: per present frame, the mean distance from the skeleton
//!   samples to the GT; the report gives the mean over present frames.
//! - `recall`: per frame, the fraction of GT bone samples within
//!   [`RECALL_RADIUS`] of the skeleton (a missing frame scores 0); the
//!   report gives the mean over all GT frames.
//! - `jitter`: for consecutive frames `t, t+1`, both present, and every bone
//!   sample `(bone, k)` active in both, `o_t` = (exact nearest point on the
//!   skeleton of frame `t`) − (sample at `t`); jitter is the mean of
//!   `|o_{t+1} − o_t|` over all such samples and pairs.
//! - `connected`: fraction of GT frames that are present and have exactly
//!   one connected component.
//! - `topo_flips`: among consecutive frame pairs with both frames present,
//!   the fraction whose endpoint count (degree 1) or junction count
//!   (degree ≥ 3) differs.
//! - `id_drift`: for consecutive present frames `t, t+1` and every id in
//!   both, take the GT bone sample nearest to the node at `t` among the
//!   samples active in both frames, keep the node's offset from it (not
//!   rotated), and move the sample to `t+1`; the drift is the distance from
//!   the node at `t+1` to that prediction. The report gives the mean over
//!   all such nodes and pairs, `None` when no id repeats.
//! - `id_part_changes`: for the same ids of the same pairs, the share
//!   whose node at `t+1` lies nearest a bone that is neither the bone of
//!   the sample nearest its node at `t` nor shares a joint with it: an id
//!   handed to another part of the body (a leg's id on the other leg),
//!   which `id_drift`, a mean distance, dilutes. `None` when no id repeats.
//! - `id_kept`: for frames `t ≥ 1` with `t-1` and `t` present, the fraction
//!   of frame `t`'s distinct ids also in frame `t-1`; the report gives the
//!   mean over such frames, `None` when there is none.
//! - `id_returns`, `id_return_part_changes`: the times an id is present in
//!   a frame, absent from the present frame before it and present in an
//!   earlier one (it came back), and the share of those whose node lies
//!   nearest a bone neither the one it was nearest when last present nor
//!   sharing a joint with it (it came back on another part).
//! - `seen`, `recall_seen` (with [`EvalOptions::seen`], a single-view scan
//!   and the clean frames of the same motion): a bone sample is *seen* in a
//!   frame when some point of the scan frame lies within [`SEEN_FACTOR`]
//!   times the sample's distance to the nearest clean point, plus
//!   [`SEEN_MARGIN`]; `seen` is the mean over frames of the share of
//!   samples seen, `recall_seen` the mean over frames with a seen sample of
//!   the recall over the seen samples only (a missing frame scores 0): how
//!   much of what the scanner shows the skeleton gets.
//! - Ids: when an id occurs on several nodes of one frame, the first node
//!   counts; nodes with id [`NO_ID`] (what [`SkeletonEvent::skeleton`] fills
//!   in for missing ids) are ignored by `id_drift` and `id_kept`, so events
//!   without ids give `None` for both.

use crate::geometry::kdtree::PointTree;
use crate::lab::gt::{BoneSample, GroundTruth};
use crate::output::event::{Event, SkeletonEvent, Stage};
use crate::types::skeleton::{Skeleton, Topology};
use crate::types::{Point, Vector};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::collections::HashMap;

/// Spacing of GT bone samples and skeleton samples, as a fraction of the
/// diagonal (DESIGN.md: "bone samples every 0.5% of diag").
pub const SAMPLE_STEP: f64 = 0.005;

/// A GT bone sample counts as recalled when the skeleton passes within this
/// distance of it, as a fraction of the diagonal (DESIGN.md: 3%).
pub const RECALL_RADIUS: f64 = 0.03;

/// A bone sample is seen by a scan when a scan point lies within this many
/// times the sample's distance to the clean surface (plus [`SEEN_MARGIN`]):
/// the bone lies inside the body, at its depth below the surface, and the
/// scan must show the surface near it.
pub const SEEN_FACTOR: f64 = 1.5;

/// What is added to the seen distance, a fraction of the diagonal: the
/// scan's noise and its sampling, which a surface-distance factor alone
/// would not allow for near the surface.
pub const SEEN_MARGIN: f64 = 0.01;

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
    /// Share of the repeated ids of all consecutive present frame pairs that
    /// moved to another part of the rig: to a bone neither the one they
    /// were nearest nor one sharing a joint with it. `None` when no id
    /// repeats.
    pub id_part_changes: Option<f64>,
    /// Mean over frames `t ≥ 1` (with `t-1` and `t` present and frame `t`
    /// carrying ids) of the fraction of frame `t`'s distinct ids that frame
    /// `t-1` also has. `None` when there is no such frame.
    pub id_kept: Option<f64>,
    /// The distance within which a GT bone sample counts as recalled
    /// (fraction of diag; [`RECALL_RADIUS`] unless [`EvalOptions::tau`]
    /// says otherwise).
    pub tau: f64,
    /// Mean over present frames of the independent cycles of the skeleton
    /// (`|E| − |V| + components`; the rigs are trees but for their links).
    pub loops: f64,
    /// Mean over present frames of the skeleton's endpoints minus the
    /// leaves of the scored rig (the tree of `parents` plus `links`):
    /// spurs and split tips above 0, missing limbs below.
    pub extra_ends: f64,
    /// Mean over present frames of the skeleton's total edge length over
    /// the scored rig's total bone length.
    pub length: f64,
    /// Share of the first present frame's ids still present in the last
    /// present frame: what the frame-to-frame `id_kept` compounds to over
    /// the sequence. `None` without ids.
    pub id_survival: Option<f64>,
    /// Mean number of frames an id is present in, over every id of the
    /// sequence. `None` without ids.
    pub id_lifetime: Option<f64>,
    /// Times an id came back: present in a frame, absent from the present
    /// frame before it, present in some frame before that. A part that a
    /// key frame left out and a later one shows again takes its old ids
    /// back; `id_drift` and `id_part_changes`, which compare consecutive
    /// frames, do not see where they come back.
    #[serde(default)]
    pub id_returns: usize,
    /// Share of [`Report::id_returns`] whose node lies nearest a bone that
    /// is neither the one it was nearest when last present nor shares a
    /// joint with it: an id that came back on another part of the body.
    /// `None` when no id came back.
    #[serde(default)]
    pub id_return_part_changes: Option<f64>,
    /// With [`EvalOptions::seen`]: the mean over frames of the share of the
    /// rig's samples the scan sees. `None` otherwise.
    pub seen: Option<f64>,
    /// With [`EvalOptions::seen`]: the mean, over frames where the scan sees
    /// some sample, of the share of the seen samples within `tau` of the
    /// skeleton (a missing frame scores 0). `None` otherwise.
    pub recall_seen: Option<f64>,
    /// For the `final` stage: the mean over frames with both of the share of
    /// a frame's final ids that its `forward` skeleton already had (what a
    /// live viewer keeps when the finals replace the live skeletons).
    /// `None` for other stages or without forward events.
    pub id_live_final: Option<f64>,
    /// Recall per chain of the rig ([`GroundTruth::chains`]), in the rig's
    /// order: which limbs the skeleton misses, where `recall` alone says
    /// how much.
    pub chains: Vec<ChainRecall>,
    /// One score per GT frame, in frame order.
    pub per_frame: Vec<FrameScore>,
}

/// The recall of one chain of the rig over the whole sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChainRecall {
    /// The chain's name: the joint it ends in.
    pub name: String,
    /// Its share of the rig's samples over all frames (its share of the
    /// rig's length).
    pub share: f64,
    /// Share of its samples over all frames within `tau` of the skeleton
    /// (the samples of a frame without a skeleton count as missed).
    pub recall: f64,
}

/// How [`evaluate_with`] scores.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// Recall radius, fraction of the diagonal (the real rigs, which are
    /// not medial axes, are scored at 3 % and 6 %).
    pub tau: f64,
    /// For a single-view scan: its frames' points and those of the clean
    /// frames of the same motion, to score `seen` and `recall_seen`.
    pub seen: Option<SeenBy>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            tau: RECALL_RADIUS,
            seen: None,
        }
    }
}

/// A scan's frames and the clean frames of the same motion, frame by frame
/// (frame `t` of each with frame `t` of the ground truth; frames beyond
/// either are not scored for `seen`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SeenBy {
    /// The scan's points, per frame.
    pub scan: Vec<Vec<Point>>,
    /// The clean frames' points, per frame.
    pub clean: Vec<Vec<Point>>,
}

impl SeenBy {
    /// For each of `samples` (of frame `t`), whether the scan sees it;
    /// `None` when either sequence lacks frame `t`.
    pub fn mask(&self, t: usize, samples: &[BoneSample], diag: f64) -> Option<Vec<bool>> {
        let (scan, clean) = (self.scan.get(t)?, self.clean.get(t)?);
        if clean.is_empty() {
            return None;
        }
        let scan = (!scan.is_empty()).then(|| PointTree::new(scan));
        let clean = PointTree::new(clean);
        Some(
            samples
                .iter()
                .map(|s| {
                    let depth = clean.nearest(&s.at).map_or(0.0, |(_, d)| d);
                    let reach = SEEN_FACTOR * depth + SEEN_MARGIN * diag;
                    scan.as_ref()
                        .and_then(|tree| tree.nearest(&s.at))
                        .is_some_and(|(_, d)| d <= reach)
                })
                .collect(),
        )
    }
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
    /// Endpoints minus the rig's leaves in this frame; `None` when absent.
    pub extra_ends: Option<i64>,
    /// Skeleton length over the rig's bone length in this frame; `None`
    /// when absent or when the frame has no active bone.
    pub length: Option<f64>,
    /// Share of the rig's samples the scan sees; `None` without
    /// [`EvalOptions::seen`] for this frame.
    pub seen: Option<f64>,
    /// Recall over the seen samples; `None` without a seen sample.
    pub recall_seen: Option<f64>,
    /// Recall of each chain of the rig in this frame, in the order of
    /// [`Report::chains`]; `None` for a chain without an active bone.
    pub chains: Vec<Option<f64>>,
}

/// Scores one skeleton `s` against frame `t` of `gt` alone (a one-frame
/// [`evaluate`]): precision, recall, connectivity of that frame; no
/// temporal metric. For studies of single key skeletons.
pub fn evaluate_skeleton(gt: &GroundTruth, t: usize, s: &Skeleton) -> Report {
    let mut one = gt.clone();
    one.frames = vec![gt.frames[t].clone()];
    one.active = gt
        .active
        .get(t)
        .map(|a| vec![a.clone()])
        .unwrap_or_default();
    let frame = crate::types::Frame::new(0, "", Vec::new());
    let ev = [Event::Skeleton(SkeletonEvent::new(
        &frame,
        Stage::Final,
        true,
        s,
    ))];
    evaluate(&one, &ev, Stage::Final)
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
    evaluate_with(gt, events, stage, &EvalOptions::default())
}

/// [`evaluate`] with the options `o` (another recall radius).
pub fn evaluate_with(gt: &GroundTruth, events: &[Event], stage: Stage, o: &EvalOptions) -> Report {
    let n = gt.frames.len();
    let chosen = select(events, stage, n);
    let step = SAMPLE_STEP * gt.diag;
    let sampler = BoneSampler::new(gt, step);
    let bones = gt.bones();
    let chains = gt.chains();

    let mut per_frame = Vec::with_capacity(n);
    let mut acc = Totals::default();
    let mut prev: Option<FrameData> = None;
    let mut returns = Returns::default();
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let mut data: Vec<FrameData> = (start..end)
            .into_par_iter()
            .map(|t| frame_data(gt, &sampler, &chains, t, chosen[t], o))
            .collect();
        let pairs: Vec<Option<PairScore>> = (0..data.len())
            .into_par_iter()
            .map(|i| {
                let before = if i == 0 {
                    prev.as_ref()
                } else {
                    Some(&data[i - 1])
                };
                before.and_then(|b| pair_score(b, &data[i], &bones))
            })
            .collect();
        for (i, (d, p)) in data.iter().zip(&pairs).enumerate() {
            per_frame.push(acc.add(start + i, d, p.as_ref(), gt.diag));
            if d.skel.is_some() {
                returns.add(&d.id_bones, &bones);
            }
        }
        prev = data.pop();
    }
    let mut r = acc.report(stage, n, per_frame, o.tau);
    r.id_returns = returns.count.0;
    r.id_return_part_changes =
        (returns.count.0 > 0).then(|| returns.count.1 as f64 / returns.count.0 as f64);
    let samples: usize = acc.chains.iter().map(|c| c.1).sum();
    r.chains = chains
        .0
        .into_iter()
        .zip(&acc.chains)
        .map(|(name, &(hits, count))| ChainRecall {
            name,
            share: mean(count as f64, samples),
            recall: mean(hits as f64, count),
        })
        .collect();
    let ids = |c: &[Option<&SkeletonEvent>]| -> Vec<Option<std::collections::HashSet<u64>>> {
        c.iter()
            .map(|e| {
                e.filter(|e| !e.nodes.is_empty())
                    .map(|e| e.ids.iter().copied().filter(|&i| i != NO_ID).collect())
            })
            .collect()
    };
    let sets = ids(&chosen);
    (r.id_survival, r.id_lifetime) = lasting(&sets);
    if stage == Stage::Final {
        let forward = ids(&select(events, Stage::Forward, n));
        let shares: Vec<f64> = sets
            .iter()
            .zip(&forward)
            .filter_map(|(f, l)| match (f, l) {
                (Some(f), Some(l)) if !f.is_empty() => {
                    Some(f.iter().filter(|i| l.contains(i)).count() as f64 / f.len() as f64)
                }
                _ => None,
            })
            .collect();
        r.id_live_final =
            (!shares.is_empty()).then(|| shares.iter().sum::<f64>() / shares.len() as f64);
    }
    r
}

/// `id_survival` and `id_lifetime` of a sequence of frames' id sets (`None`
/// where a frame is absent).
fn lasting(sets: &[Option<std::collections::HashSet<u64>>]) -> (Option<f64>, Option<f64>) {
    let present: Vec<&std::collections::HashSet<u64>> = sets.iter().flatten().collect();
    let (Some(first), Some(last)) = (present.first(), present.last()) else {
        return (None, None);
    };
    if first.is_empty() {
        return (None, None);
    }
    let survival = first.iter().filter(|i| last.contains(i)).count() as f64 / first.len() as f64;
    let mut frames: HashMap<u64, usize> = HashMap::new();
    for s in &present {
        for &i in s.iter() {
            *frames.entry(i).or_default() += 1;
        }
    }
    let lifetime = frames.values().sum::<usize>() as f64 / frames.len().max(1) as f64;
    (Some(survival), Some(lifetime))
}

impl Report {
    /// One line per chain of the rig, largest share first (ties in the
    /// rig's order): `chain Tail_7  share 12.3%  recall@6% 53.0%`.
    pub fn chain_lines(&self) -> Vec<String> {
        let mut chains: Vec<&ChainRecall> = self.chains.iter().collect();
        chains.sort_by(|a, b| b.share.total_cmp(&a.share));
        chains
            .into_iter()
            .map(|c| {
                format!(
                    "chain {}  share {}  recall@{} {}",
                    c.name,
                    pct(c.share, 1),
                    pct(self.tau, 0),
                    pct(c.recall, 1)
                )
            })
            .collect()
    }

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
        let recall = if (self.tau - RECALL_RADIUS).abs() < 1e-12 {
            "recall".to_string()
        } else {
            format!("recall@{}", pct(self.tau, 0))
        };
        let num = |x: f64, signed: bool| match (x.is_finite(), signed) {
            (false, _) => "-".to_string(),
            (true, true) => format!("{x:+.2}"),
            (true, false) => format!("{x:.2}"),
        };
        let opt = |x: Option<f64>, d: usize| match x {
            Some(v) if v.is_finite() => format!("{v:.d$}"),
            _ => "-".to_string(),
        };
        let mut live = match self.stage {
            Stage::Final => format!("  id_live_final {}", opt(self.id_live_final, 3)),
            _ => String::new(),
        };
        if let (Some(seen), Some(rs)) = (self.seen, self.recall_seen) {
            let name = recall.replacen("recall", "recall_seen", 1);
            live += &format!("  seen {}  {name} {}", pct(seen, 1), pct(rs, 1));
        }
        format!(
            "stage {stage}  frames {}  coverage {}  precision {}  {recall} {}  jitter {}  \
             connected {}  topo_flips {}  id_drift {}  id_part_changes {}  id_kept {kept}  \
             loops {}  extra_ends {}  length {}  id_survival {}  id_lifetime {}  id_returns {}  \
             id_return_part_changes {}{live}",
            self.frames,
            pct(self.coverage, 1),
            pct(self.precision, 2),
            pct(self.recall, 1),
            pct(self.jitter, 2),
            pct(self.connected, 1),
            pct(self.topo_flips, 1),
            pct(self.id_drift.unwrap_or(f64::NAN), 2),
            pct(self.id_part_changes.unwrap_or(f64::NAN), 2),
            num(self.loops, false),
            num(self.extra_ends, true),
            num(self.length, false),
            opt(self.id_survival, 3),
            opt(self.id_lifetime, 1),
            self.id_returns,
            pct(self.id_return_part_changes.unwrap_or(f64::NAN), 1),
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

/// [`GroundTruth::bone_samples`] for every frame at the cost of one frame:
/// `bone_samples` rescans the whole sequence for each bone's sample count,
/// which makes a per-frame call O(frames). The counts are computed once
/// here with the same rule; if the replica disagrees with `bone_samples` on
/// the first or last frame, `bone_samples` itself is used.
struct BoneSampler {
    /// Sample spacing (input units).
    step: f64,
    bones: Vec<(usize, usize)>,
    /// Samples per bone, `None` to defer to `bone_samples`.
    counts: Option<Vec<usize>>,
}

impl BoneSampler {
    fn new(gt: &GroundTruth, step: f64) -> Self {
        let bones = gt.bones();
        let counts = bones
            .iter()
            .map(|&(p, c)| {
                let longest = (0..gt.frames.len())
                    .map(|t| (gt.joint(t, c) - gt.joint(t, p)).norm())
                    .fold(0.0, f64::max);
                ((longest / step).ceil() as usize + 1).max(2)
            })
            .collect();
        let mut s = BoneSampler {
            step,
            bones,
            counts: Some(counts),
        };
        let n = gt.frames.len();
        if n > 0
            && [0, n - 1]
                .iter()
                .any(|&t| s.samples(gt, t) != gt.bone_samples(t, step))
        {
            s.counts = None;
        }
        s
    }

    /// The bone samples of frame `t`, equal to `gt.bone_samples(t, step)`.
    fn samples(&self, gt: &GroundTruth, t: usize) -> Vec<BoneSample> {
        let Some(counts) = &self.counts else {
            return gt.bone_samples(t, self.step);
        };
        let mut out = Vec::new();
        for (bone, (&(p, c), &n)) in self.bones.iter().zip(counts).enumerate() {
            if !gt.bone_active(t, (p, c)) {
                continue;
            }
            let (a, b) = (gt.joint(t, p), gt.joint(t, c));
            for k in 0..n {
                let u = k as f64 / (n - 1) as f64;
                out.push(BoneSample {
                    bone,
                    k,
                    at: a + (b - a) * u,
                });
            }
        }
        out
    }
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
    /// Per chain of the rig: samples within the recall radius, samples.
    chain_hits: Vec<(usize, usize)>,
    /// Topology counts (zero when absent).
    topo: Topology,
    /// Endpoints minus the rig's leaves, when present.
    extra_ends: Option<i64>,
    /// Skeleton length over the rig's, when present and the rig has bones.
    length: Option<f64>,
    /// Share of the samples the scan sees, and the recall over them.
    seen: Option<f64>,
    recall_seen: Option<f64>,
    /// Each valid id's bone: the bone of the sample nearest its first node,
    /// in node order (the order of `pair_score`'s ids).
    id_bones: Vec<(u64, usize)>,
}

/// Single-frame scores of frame `t`.
fn frame_data(
    gt: &GroundTruth,
    sampler: &BoneSampler,
    chains: &(Vec<String>, Vec<usize>),
    t: usize,
    event: Option<&SkeletonEvent>,
    o: &EvalOptions,
) -> FrameData {
    let step = sampler.step;
    let samples = sampler.samples(gt, t);
    let radius = o.tau * gt.diag;
    let chain_hits = |samples: &[BoneSample], hit: &dyn Fn(usize) -> bool| {
        let mut out = vec![(0, 0); chains.0.len()];
        for (i, s) in samples.iter().enumerate() {
            let c = &mut out[chains.1[s.bone]];
            c.0 += usize::from(hit(i));
            c.1 += 1;
        }
        out
    };
    let mask = o.seen.as_ref().and_then(|by| by.mask(t, &samples, gt.diag));
    let seen = mask
        .as_ref()
        .filter(|m| !m.is_empty())
        .map(|m| m.iter().filter(|&&v| v).count() as f64 / m.len() as f64);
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
            chain_hits: chain_hits(&samples, &|_| false),
            samples,
            bone_start,
            offsets: Vec::new(),
            precision: None,
            recall: 0.0,
            topo: Topology::default(),
            extra_ends: None,
            length: None,
            recall_seen: mask.as_ref().filter(|m| m.contains(&true)).map(|_| 0.0),
            seen,
            id_bones: Vec::new(),
        };
    };

    let bones = gt_curve(gt, t);
    let precision = if bones.edges.is_empty() {
        None
    } else {
        let gt_curve = Curve::new(&bones, step);
        let mut scratch = Scratch::default();
        let pts = sk.sample(step);
        let sum: f64 = pts
            .iter()
            .map(|p| (gt_curve.nearest(p, &mut scratch) - p).norm())
            .sum();
        Some(sum / pts.len() as f64)
    };

    let curve = Curve::new(&sk, step);
    let mut scratch = Scratch::default();
    let offsets: Vec<Vector> = samples
        .iter()
        .map(|s| curve.nearest(&s.at, &mut scratch) - s.at)
        .collect();
    let recall = if samples.is_empty() {
        1.0
    } else {
        offsets.iter().filter(|o| o.norm() <= radius).count() as f64 / samples.len() as f64
    };
    let recall_seen = mask.as_ref().and_then(|m| {
        let seen: Vec<&Vector> = offsets
            .iter()
            .zip(m)
            .filter(|(_, &v)| v)
            .map(|(o, _)| o)
            .collect();
        (!seen.is_empty())
            .then(|| seen.iter().filter(|o| o.norm() <= radius).count() as f64 / seen.len() as f64)
    });
    let chain_hits = chain_hits(&samples, &|i| offsets[i].norm() <= radius);
    let id_bones = nearest_bones(&sk, &samples);
    let topo = sk.topology();
    let rig_length: f64 = gt.segments(t).iter().map(|[a, b]| (b - a).norm()).sum();
    FrameData {
        extra_ends: Some(topo.endpoints as i64 - gt.leaf_count(t) as i64),
        length: (rig_length > 0.0).then(|| sk.length() / rig_length),
        seen,
        recall_seen,
        skel: Some(sk),
        samples,
        bone_start,
        offsets,
        precision,
        recall,
        chain_hits,
        topo,
        id_bones,
    }
}

/// The bone of the sample of `samples` nearest to the first node of every
/// valid id of `s`, in node order (empty without samples).
fn nearest_bones(s: &Skeleton, samples: &[BoneSample]) -> Vec<(u64, usize)> {
    if samples.is_empty() {
        return Vec::new();
    }
    let pts: Vec<[f64; 3]> = samples.iter().map(|x| [x.at.x, x.at.y, x.at.z]).collect();
    let tree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(&pts).expect("sample count fits u32");
    let mut seen = std::collections::HashSet::new();
    s.ids
        .iter()
        .zip(&s.nodes)
        .filter(|(&id, _)| id != NO_ID && seen.insert(id))
        .map(|(&id, p)| {
            let nn = tree
                .query(&[p.x, p.y, p.z])
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute();
            (id, samples[nn.item as usize].bone)
        })
        .collect()
}

/// Whether bones `x` and `y` of `bones` are one or share a joint.
fn joined(bones: &[(usize, usize)], x: usize, y: usize) -> bool {
    let ((p, q), (u, v)) = (bones[x], bones[y]);
    x == y || p == u || p == v || q == u || q == v
}

/// Ids that come back: per id, the bone it was nearest when last present;
/// an id present in a frame but not in the present frame before it, that
/// some earlier frame had, returns, and returns to another part when its
/// bone is not joined to the remembered one ([`joined`]).
#[derive(Default)]
struct Returns {
    last_bone: HashMap<u64, usize>,
    before: std::collections::HashSet<u64>,
    /// Returns, and those to another part.
    count: (usize, usize),
}

impl Returns {
    /// Takes in the next present frame's id bones.
    fn add(&mut self, id_bones: &[(u64, usize)], bones: &[(usize, usize)]) {
        for &(id, bone) in id_bones {
            if let Some(&was) = self.last_bone.get(&id) {
                if !self.before.contains(&id) {
                    self.count.0 += 1;
                    self.count.1 += usize::from(!joined(bones, was, bone));
                }
            }
            self.last_bone.insert(id, bone);
        }
        self.before = id_bones.iter().map(|&(id, _)| id).collect();
    }
}

/// The active bones of frame `t` as a graph: the joints on an active bone
/// as nodes, the active bones as edges (so it has no isolated nodes).
fn gt_curve(gt: &GroundTruth, t: usize) -> Skeleton {
    let mut node_of = vec![usize::MAX; gt.joints.len()];
    let mut s = Skeleton::default();
    for (a, b) in gt.bones() {
        if !gt.bone_active(t, (a, b)) {
            continue;
        }
        for j in [a, b] {
            if node_of[j] == usize::MAX {
                node_of[j] = s.nodes.len();
                s.nodes.push(gt.joint(t, j));
                s.ids.push(j as u64);
            }
        }
        s.edges.push([node_of[a], node_of[b]]);
    }
    s
}

/// Scores of a consecutive pair of present frames (in input units).
struct PairScore {
    /// Sum and count of offset changes over common samples.
    jitter: (f64, usize),
    /// Endpoint or junction count changed.
    flip: bool,
    /// Sum and count of id drifts over repeated ids.
    drift: (f64, usize),
    /// Repeated ids that moved to another part of the rig, and of how many.
    part_changes: (usize, usize),
    /// Fraction of the later frame's ids also in the earlier one.
    kept: Option<f64>,
}

/// Pair metrics of frames `a` (at `t`) and `b` (at `t+1`); `None` unless
/// both are present.
fn pair_score(a: &FrameData, b: &FrameData, bones: &[(usize, usize)]) -> Option<PairScore> {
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
    let mut part_changes = (0, 0);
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
        // `b.id_bones` is in the order of `order_b`: the bone of each id's
        // node at `t+1`.
        for (&(id, kb), &(id_b, bone_b)) in order_b.iter().zip(&b.id_bones) {
            debug_assert_eq!(id, id_b);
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
            part_changes.0 += usize::from(!joined(bones, s.bone, bone_b));
            part_changes.1 += 1;
        }
    }
    Some(PairScore {
        jitter,
        flip,
        drift,
        part_changes,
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
    part_changes: (usize, usize),
    kept: (f64, usize),
    loops: (f64, usize),
    extra_ends: (f64, usize),
    length: (f64, usize),
    seen: (f64, usize),
    recall_seen: (f64, usize),
    /// Per chain: samples recalled, samples.
    chains: Vec<(usize, usize)>,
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
        self.chains.resize(d.chain_hits.len(), (0, 0));
        for (total, hits) in self.chains.iter_mut().zip(&d.chain_hits) {
            total.0 += hits.0;
            total.1 += hits.1;
        }
        if present && d.topo.components == 1 {
            self.connected += 1;
        }
        if present {
            self.loops.0 += d.topo.loops as f64;
            self.loops.1 += 1;
        }
        if let Some(x) = d.extra_ends {
            self.extra_ends.0 += x as f64;
            self.extra_ends.1 += 1;
        }
        if let Some(x) = d.length {
            self.length.0 += x;
            self.length.1 += 1;
        }
        if let Some(x) = d.seen {
            self.seen.0 += x;
            self.seen.1 += 1;
        }
        if let Some(x) = d.recall_seen {
            self.recall_seen.0 += x;
            self.recall_seen.1 += 1;
        }
        let (mut jitter, mut id_drift, mut id_kept) = (None, None, None);
        if let Some(p) = p {
            self.pairs += 1;
            self.flips += usize::from(p.flip);
            self.jitter.0 += p.jitter.0 / diag;
            self.jitter.1 += p.jitter.1;
            self.drift.0 += p.drift.0 / diag;
            self.drift.1 += p.drift.1;
            self.part_changes.0 += p.part_changes.0;
            self.part_changes.1 += p.part_changes.1;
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
            extra_ends: d.extra_ends,
            length: d.length,
            seen: d.seen,
            recall_seen: d.recall_seen,
            chains: d
                .chain_hits
                .iter()
                .map(|&(hits, count)| (count > 0).then(|| hits as f64 / count as f64))
                .collect(),
        }
    }

    /// The whole-sequence report over `frames` GT frames.
    fn report(&self, stage: Stage, frames: usize, per_frame: Vec<FrameScore>, tau: f64) -> Report {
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
            id_part_changes: (self.part_changes.1 > 0)
                .then(|| self.part_changes.0 as f64 / self.part_changes.1 as f64),
            id_kept: (self.kept.1 > 0).then(|| self.kept.0 / self.kept.1 as f64),
            tau,
            loops: mean(self.loops.0, self.loops.1),
            extra_ends: mean(self.extra_ends.0, self.extra_ends.1),
            length: mean(self.length.0, self.length.1),
            id_survival: None,
            id_lifetime: None,
            id_returns: 0,
            id_return_part_changes: None,
            seen: (self.seen.1 > 0).then(|| mean(self.seen.0, self.seen.1)),
            recall_seen: (self.recall_seen.1 > 0)
                .then(|| mean(self.recall_seen.0, self.recall_seen.1)),
            id_live_final: None,
            chains: Vec::new(),
            per_frame,
        }
    }
}

/// Closest point to `p` on segment `ab` (exact projection, clamped).
pub(crate) fn closest_on_segment(p: &Point, a: &Point, b: &Point) -> Point {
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
    /// Largest spacing of tree points along a primitive (input units).
    step: f64,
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
            step,
            slack: 0.5 * step * (1.0 + 1e-9) + 1e-12 * step,
        }
    }

    /// Exact closest point to `q` on primitive `i`.
    fn closest(&self, q: &Point, i: usize) -> Point {
        let [a, b] = self.prims[i];
        closest_on_segment(q, &self.skel.nodes[a], &self.skel.nodes[b])
    }

    /// The exact nearest point to `q` on the skeleton.
    ///
    /// Any upper bound `U` on the true distance `d` makes the search exact:
    /// the primitive holding the true nearest point has a tree point within
    /// `d + step/2 ≤ U + step/2`, so testing the primitives of all tree
    /// points in that ball finds it. `U` is the exact distance to the
    /// previous query's nearest primitive (`scratch.hint`) when that is
    /// small (consecutive queries are usually close), else the distance to
    /// the nearest tree point. Every primitive at the minimal distance lies
    /// in the ball, and ties go to the lowest primitive index, so the result
    /// does not depend on the hint.
    fn nearest(&self, q: &Point, scratch: &mut Scratch) -> Point {
        let qa = [q.x, q.y, q.z];
        let near = 4.0 * self.step;
        let hinted = scratch
            .hint
            .map(|i| (self.closest(q, i) - q).norm())
            .filter(|&u| u <= near);
        scratch.cand.clear();
        let bound = match hinted {
            Some(u) => {
                scratch.cand.push(scratch.hint.expect("hinted"));
                u
            }
            None => {
                let nn = self
                    .tree
                    .query(&qa)
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute();
                scratch.cand.push(self.tags[nn.item as usize]);
                nn.distance.sqrt()
            }
        };
        let r = bound + self.slack;
        let cand = &mut scratch.cand;
        self.tree
            .query(&qa)
            .within::<SquaredEuclidean<f64>>(r * r)
            .unsorted()
            .visit(|m| cand.push(self.tags[m.item as usize]));
        cand.sort_unstable();
        cand.dedup();
        let mut best = (f64::INFINITY, usize::MAX, *q);
        for &i in cand.iter() {
            let c = self.closest(q, i);
            let d = (c - q).norm_squared();
            if d < best.0 {
                best = (d, i, c);
            }
        }
        scratch.hint = Some(best.1);
        best.2
    }
}

/// Reusable per-thread state of [`Curve::nearest`].
#[derive(Default)]
struct Scratch {
    /// Candidate primitives.
    cand: Vec<usize>,
    /// Nearest primitive of the previous query.
    hint: Option<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::event::{ErrorEvent, SummaryEvent};

    const DIAG: f64 = 2.0;

    /// A 3-joint chain a-b-c (two unit bones) translating rigidly.
    fn chain_gt(frames: usize) -> GroundTruth {
        GroundTruth {
            joints: vec!["a".into(), "b".into(), "c".into()],
            parents: vec![-1, 0, 1],
            frames: (0..frames)
                .map(|t| {
                    let (dx, dy) = (0.1 * t as f64, 0.05 * t as f64);
                    vec![
                        [dx, dy, 0.0],
                        [1.0 + dx, dy, 0.0],
                        [1.0 + dx, 1.0 + dy, 0.0],
                    ]
                })
                .collect(),
            active: vec![],
            diag: DIAG,
            links: vec![],
        }
    }

    /// The chain plus a joint `d` hanging off `b`, active from frame 2 on.
    fn chain_with_inactive(frames: usize) -> GroundTruth {
        let mut gt = chain_gt(frames);
        gt.joints.push("d".into());
        gt.parents.push(1);
        for (t, f) in gt.frames.iter_mut().enumerate() {
            let b = f[1];
            f.push([b[0], b[1] - 0.5, 0.0]);
            gt.active.push(vec![true, true, true, t >= 2]);
        }
        gt
    }

    /// A skeleton on the active bones of frame `t`, shifted by `shift`:
    /// one node per active joint (id = joint index) and `per_bone - 1`
    /// inner nodes per bone (ids that follow the body).
    fn on_bones(gt: &GroundTruth, t: usize, per_bone: usize, shift: Vector) -> Skeleton {
        let (mut nodes, mut ids, mut edges) = (Vec::new(), Vec::new(), Vec::new());
        let mut joint_node = vec![usize::MAX; gt.joints.len()];
        for (j, jn) in joint_node.iter_mut().enumerate() {
            if gt.is_active(t, j) {
                *jn = nodes.len();
                nodes.push(gt.joint(t, j) + shift);
                ids.push(j as u64);
            }
        }
        for (b, (p, c)) in gt.bones().into_iter().enumerate() {
            if !gt.bone_active(t, (p, c)) {
                continue;
            }
            let (a, e) = (gt.joint(t, p), gt.joint(t, c));
            let mut prev = joint_node[p];
            for i in 1..per_bone {
                let u = i as f64 / per_bone as f64;
                nodes.push(a + (e - a) * u + shift);
                ids.push(1000 * (b as u64 + 1) + i as u64);
                edges.push([prev, nodes.len() - 1]);
                prev = nodes.len() - 1;
            }
            edges.push([prev, joint_node[c]]);
        }
        Skeleton { nodes, edges, ids }
    }

    fn event(frame: usize, stage: Stage, s: &Skeleton) -> Event {
        Event::Skeleton(SkeletonEvent::new(
            &crate::types::Frame::new(frame, "t", vec![]),
            stage,
            false,
            s,
        ))
    }

    #[test]
    fn an_id_that_comes_back_is_counted_and_where() {
        // Three limbs, exact skeletons; limb 0's tip (id 3, joint l0j2) is
        // left out of frames 2 and 3.
        let gt = star_gt(6, 3);
        let sks = |back_on_limb_1: bool| -> Vec<Skeleton> {
            (0..6)
                .map(|t| {
                    let mut s = on_bones(&gt, t, 4, Vector::zeros());
                    let tip = s.ids.iter().position(|&i| i == 3).unwrap();
                    if t == 2 || t == 3 {
                        let keep: Vec<bool> = (0..s.len()).map(|i| i != tip).collect();
                        s = crate::geometry::graph_ops::keep_nodes(&s, &keep);
                    } else if t >= 4 && back_on_limb_1 {
                        // Id 3 comes back on limb 1's tip; limb 0's tip
                        // takes a new id.
                        let other = s.ids.iter().position(|&i| i == 6).unwrap();
                        s.ids[other] = 3;
                        s.ids[tip] = 99;
                    }
                    s
                })
                .collect()
        };
        let r = evaluate(&gt, &final_events(&sks(false)), Stage::Final);
        assert_eq!(r.id_returns, 1);
        assert_eq!(r.id_return_part_changes, Some(0.0));
        // Frame-to-frame measures do not see the gap.
        assert!(r.id_part_changes.unwrap() < 1e-12);
        let r = evaluate(&gt, &final_events(&sks(true)), Stage::Final);
        assert_eq!(r.id_returns, 1);
        assert_eq!(r.id_return_part_changes, Some(1.0));
        // Without a gap nothing comes back.
        let r = evaluate(&gt, &final_events(&exact(&gt, 4)), Stage::Final);
        assert_eq!((r.id_returns, r.id_return_part_changes), (0, None));
    }

    #[test]
    fn a_missing_limb_shows_in_its_chain_recall() {
        // Three limbs; the skeleton is the rig without limb 0.
        let gt = star_gt(4, 3);
        let sks: Vec<Skeleton> = (0..4)
            .map(|t| {
                let rig = gt.skeleton(t);
                let keep: Vec<bool> = (0..rig.len()).map(|i| !(1..=3).contains(&i)).collect();
                crate::geometry::graph_ops::keep_nodes(&rig, &keep)
            })
            .collect();
        let r = evaluate(&gt, &final_events(&sks), Stage::Final);
        let names: Vec<&str> = r.chains.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, vec!["l0j2", "l1j2", "l2j2"]);
        assert!(r.chains[0].recall < 0.2, "{:?}", r.chains[0]);
        assert!(r.chains[1..].iter().all(|c| c.recall == 1.0));
        let frame = &r.per_frame[2].chains;
        assert!(frame[0].is_some_and(|x| x < 0.2) && frame[1] == Some(1.0));
        assert!(r.chains.iter().all(|c| (c.share - 1.0 / 3.0).abs() < 0.02));
        let total: f64 = r.chains.iter().map(|c| c.share * c.recall).sum();
        assert!((total - r.recall).abs() < 1e-9, "{total} vs {}", r.recall);
        let lines = r.chain_lines();
        assert_eq!(lines.len(), 3);
        assert!(lines
            .iter()
            .any(|l| l.starts_with("chain l0j2  share ") && l.contains("recall@3% ")));
    }

    fn final_events(sks: &[Skeleton]) -> Vec<Event> {
        sks.iter()
            .enumerate()
            .map(|(t, s)| event(t, Stage::Final, s))
            .collect()
    }

    fn exact(gt: &GroundTruth, per_bone: usize) -> Vec<Skeleton> {
        (0..gt.frames.len())
            .map(|t| on_bones(gt, t, per_bone, Vector::zeros()))
            .collect()
    }

    /// Deterministic pseudo-random numbers in [0, 1).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn unit(&mut self) -> Vector {
            loop {
                let v = Vector::new(self.next(), self.next(), self.next()) * 2.0
                    - Vector::new(1.0, 1.0, 1.0);
                let n = v.norm();
                if n > 0.1 && n <= 1.0 {
                    return v / n;
                }
            }
        }
    }

    fn flicker(gt: &GroundTruth, per_bone: usize, amp: f64, seed: u64) -> Vec<Skeleton> {
        let mut rng = Lcg(seed);
        (0..gt.frames.len())
            .map(|t| on_bones(gt, t, per_bone, rng.unit() * amp * gt.diag))
            .collect()
    }

    #[test]
    fn skeleton_on_the_bones_scores_perfectly() {
        let gt = chain_gt(5);
        let r = evaluate(&gt, &final_events(&exact(&gt, 4)), Stage::Final);
        assert_eq!(r.frames, 5);
        assert_eq!(r.coverage, 1.0);
        assert!(r.precision < 1e-12, "{}", r.precision);
        assert_eq!(r.recall, 1.0);
        assert!(r.jitter < 1e-12, "{}", r.jitter);
        assert_eq!(r.connected, 1.0);
        assert_eq!(r.topo_flips, 0.0);
        assert!(r.id_drift.unwrap() < 1e-12, "{:?}", r.id_drift);
        assert_eq!(r.id_kept, Some(1.0));
        assert_eq!(r.per_frame.len(), 5);
        let f = &r.per_frame[3];
        assert_eq!(
            (f.nodes, f.endpoints, f.junctions, f.components, f.loops),
            (9, 2, 0, 1, 0)
        );
        assert!(r.per_frame[0].jitter.is_none() && r.per_frame[1].jitter.is_some());
        assert!(r.per_frame[0].id_kept.is_none() && r.per_frame[1].id_kept == Some(1.0));
    }

    #[test]
    fn structure_measures_count_loops_spurs_and_length() {
        let gt = chain_gt(3);
        // On the bones: a tree with the rig's two leaves and its length.
        let r = evaluate(&gt, &final_events(&exact(&gt, 4)), Stage::Final);
        assert_eq!((r.loops, r.extra_ends), (0.0, 0.0));
        assert!((r.length - 1.0).abs() < 1e-12, "{}", r.length);
        assert_eq!(r.per_frame[1].extra_ends, Some(0));
        // A spur and a loop: one end more, one cycle, the extra length.
        let mut s = on_bones(&gt, 0, 4, Vector::zeros());
        let b = s.nodes[1];
        s.nodes.push(b + Vector::new(0.0, -0.5, 0.0));
        s.ids.push(77);
        s.edges.push([1, s.nodes.len() - 1]);
        s.edges.push([3, 4]);
        let r = evaluate(&gt, &final_events(&[s.clone(), s.clone(), s]), Stage::Final);
        assert_eq!(r.extra_ends, 1.0);
        assert_eq!(r.loops, 1.0);
        assert!(r.length > 1.2, "{}", r.length);
        // A wider recall radius recalls a skeleton farther off.
        let off: Vec<Skeleton> = (0..3)
            .map(|t| on_bones(&gt, t, 4, Vector::new(0.0, 0.0, 0.08)))
            .collect();
        let narrow = evaluate(&gt, &final_events(&off), Stage::Final);
        let wide = evaluate_with(
            &gt,
            &final_events(&off),
            Stage::Final,
            &EvalOptions {
                tau: 0.06,
                ..EvalOptions::default()
            },
        );
        assert_eq!((narrow.recall, wide.recall), (0.0, 1.0));
        assert!(wide.summary_line().contains("recall@6% 100.0%"));
        assert!(narrow
            .summary_line()
            .contains("extra_ends +0.00  length 1.00"));
    }

    #[test]
    fn ids_that_last_and_ids_the_finals_keep() {
        let gt = chain_gt(4);
        let sks = exact(&gt, 4);
        let r = evaluate(&gt, &final_events(&sks), Stage::Final);
        assert_eq!(r.id_survival, Some(1.0));
        assert_eq!(r.id_lifetime, Some(4.0));
        assert_eq!(r.id_live_final, None, "no forward events");
        // Half the ids renamed in the last frame; the forward skeletons of
        // frames 1 and 2 share no id with their finals.
        let mut later = sks.clone();
        let n = later[3].ids.len();
        for id in later[3].ids.iter_mut().take(n / 2) {
            *id += 10_000;
        }
        let mut events = final_events(&later);
        for t in [1, 2] {
            let mut f = sks[t].clone();
            f.ids.iter_mut().for_each(|i| *i += 50_000);
            events.push(event(t, Stage::Forward, &f));
        }
        events.push(event(0, Stage::Forward, &sks[0]));
        let r = evaluate(&gt, &events, Stage::Final);
        assert!((r.id_survival.unwrap() - (n - n / 2) as f64 / n as f64).abs() < 1e-12);
        assert!(r.id_lifetime.unwrap() < 4.0);
        // Frame 0 keeps all, frames 1 and 2 none.
        assert!((r.id_live_final.unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert!(r.summary_line().contains("id_live_final 0.333"));
    }

    #[test]
    fn inactive_joint_is_neither_wanted_nor_allowed() {
        let gt = chain_with_inactive(5);
        let r = evaluate(&gt, &final_events(&exact(&gt, 4)), Stage::Final);
        assert_eq!(r.recall, 1.0);
        assert!(r.precision < 1e-12 && r.jitter < 1e-12);
        assert!(r.id_drift.unwrap() < 1e-12);
        // The branch appears at frame 2: one topology change in four pairs,
        // and frame 2 has ids its predecessor lacks.
        assert_eq!(r.topo_flips, 0.25);
        assert!(r.per_frame[2].id_kept.unwrap() < 1.0);
        assert_eq!(r.per_frame[3].id_kept, Some(1.0));
        // Drawing the branch before it exists costs precision, not recall.
        let mut sks = exact(&gt, 4);
        sks[0] = on_bones(&chain_with_inactive_all_active(), 0, 4, Vector::zeros());
        let r = evaluate(&gt, &final_events(&sks), Stage::Final);
        assert_eq!(r.per_frame[0].recall, 1.0);
        assert!(r.per_frame[0].precision.unwrap() > 0.01);
    }

    fn chain_with_inactive_all_active() -> GroundTruth {
        let mut gt = chain_with_inactive(5);
        gt.active.clear();
        gt
    }

    #[test]
    fn offsets_move_precision_and_recall() {
        let gt = chain_gt(5);
        let shifted = |f: f64| -> Vec<Skeleton> {
            (0..5)
                .map(|t| on_bones(&gt, t, 4, Vector::new(0.0, 0.0, f * DIAG)))
                .collect()
        };
        let far = evaluate(&gt, &final_events(&shifted(0.05)), Stage::Final);
        assert_eq!(far.recall, 0.0);
        assert!((far.precision - 0.05).abs() < 1e-9, "{}", far.precision);
        let near = evaluate(&gt, &final_events(&shifted(0.01)), Stage::Final);
        assert_eq!(near.recall, 1.0);
        assert!((near.precision - 0.01).abs() < 1e-9, "{}", near.precision);
        // A rigid shift that is the same in every frame is not flicker.
        assert!(near.jitter < 1e-12);
    }

    #[test]
    fn flicker_shows_as_jitter_and_shuffled_ids_as_drift() {
        let gt = chain_gt(5);
        let r = evaluate(&gt, &final_events(&flicker(&gt, 4, 0.01, 7)), Stage::Final);
        assert_eq!(r.recall, 1.0);
        assert!(r.jitter > 0.003, "{}", r.jitter);

        let mut rng = Lcg(3);
        let mut sks = exact(&gt, 10);
        for s in &mut sks {
            for i in (1..s.ids.len()).rev() {
                let j = (rng.next() * (i + 1) as f64) as usize;
                s.ids.swap(i, j);
            }
        }
        let r = evaluate(&gt, &final_events(&sks), Stage::Final);
        assert!(r.id_drift.unwrap() > 0.05, "{:?}", r.id_drift);
        // The same id set in every frame: ids are kept, just not tracked.
        assert_eq!(r.id_kept, Some(1.0));
        assert!(r.jitter < 1e-12);
    }

    #[test]
    fn components_and_topology_changes() {
        let gt = chain_gt(5);
        let mut sks = exact(&gt, 4);
        sks[2].edges.remove(0);
        let r = evaluate(&gt, &final_events(&sks), Stage::Final);
        assert_eq!(r.per_frame[2].components, 2);
        assert!((r.connected - 0.8).abs() < 1e-12);

        let mut sks = exact(&gt, 4);
        let b = sks[3].nodes[1]; // joint b
        sks[3].nodes.push(b + Vector::new(0.0, -0.2, 0.0));
        sks[3].ids.push(99);
        let spur = sks[3].nodes.len() - 1;
        sks[3].edges.push([1, spur]);
        let r = evaluate(&gt, &final_events(&sks), Stage::Final);
        assert_eq!((r.per_frame[3].endpoints, r.per_frame[3].junctions), (3, 1));
        assert_eq!(r.topo_flips, 0.5);
        assert_eq!(r.connected, 1.0);
    }

    #[test]
    fn frame_matching_missing_frames_and_stages() {
        let gt = chain_gt(5);
        let good = exact(&gt, 4);
        let bad = |t: usize| on_bones(&gt, t, 4, Vector::new(0.0, 0.0, 0.05 * DIAG));
        let events = vec![
            event(1, Stage::Final, &bad(1)),
            event(0, Stage::Final, &good[0]),
            event(1, Stage::Final, &good[1]), // last final event of frame 1 wins
            event(1, Stage::Forward, &bad(1)), // other stage: ignored for final
            event(2, Stage::Final, &Skeleton::default()), // empty: missing
            Event::Error(ErrorEvent {
                frame: 2,
                source: "f2.ply".into(),
                message: "bad".into(),
            }),
            event(4, Stage::Final, &good[4]),
            event(3, Stage::Final, &good[3]),
            event(10, Stage::Final, &bad(4)), // beyond the GT: ignored
            Event::Summary(SummaryEvent {
                frames: 5,
                errors: 1,
                seconds: 0.1,
                interrupted: false,
            }),
        ];
        let r = evaluate(&gt, &events, Stage::Final);
        assert!((r.coverage - 0.8).abs() < 1e-12);
        assert!((r.recall - 0.8).abs() < 1e-12);
        assert!((r.connected - 0.8).abs() < 1e-12);
        assert!(r.precision < 1e-12);
        assert!(!r.per_frame[2].present && r.per_frame[2].recall == 0.0);
        assert!(r.per_frame[2].precision.is_none() && r.per_frame[3].jitter.is_none());
        assert!(r.per_frame[1].jitter.is_some() && r.per_frame[4].jitter.is_some());
        assert_eq!(r.topo_flips, 0.0);

        let f = evaluate(&gt, &events, Stage::Forward);
        assert!((f.coverage - 0.2).abs() < 1e-12);
        assert!((f.precision - 0.05).abs() < 1e-9);
        assert!(f.jitter.is_nan() && f.topo_flips.is_nan());
        assert_eq!((f.id_drift, f.id_kept), (None, None));
        assert!(
            f.summary_line().contains("jitter -  "),
            "{}",
            f.summary_line()
        );
    }

    #[test]
    fn node_density_does_not_change_recall_or_jitter() {
        let gt = chain_with_inactive(6);
        let sparse = evaluate(&gt, &final_events(&flicker(&gt, 1, 0.02, 11)), Stage::Final);
        let dense = evaluate(
            &gt,
            &final_events(&flicker(&gt, 37, 0.02, 11)),
            Stage::Final,
        );
        assert!(sparse.jitter > 0.005);
        assert!((sparse.jitter - dense.jitter).abs() < 1e-12);
        assert!((sparse.recall - dense.recall).abs() < 1e-12);
        for (a, b) in sparse.per_frame.iter().zip(&dense.per_frame) {
            assert_eq!(a.recall, b.recall);
        }
    }

    #[test]
    fn bone_sampler_matches_ground_truth() {
        let gt = chain_with_inactive(7);
        let sampler = BoneSampler::new(&gt, 0.013);
        assert!(sampler.counts.is_some());
        for t in 0..7 {
            assert_eq!(sampler.samples(&gt, t), gt.bone_samples(t, 0.013));
        }
    }

    #[test]
    fn nearest_point_is_exact() {
        let mut rng = Lcg(5);
        let nodes: Vec<Point> = (0..40)
            .map(|_| Point::from(Vector::new(rng.next(), rng.next(), rng.next())))
            .collect();
        // A random graph with long edges plus isolated nodes 30..40.
        let edges: Vec<[usize; 2]> = (1..30)
            .map(|k| [(rng.next() * k as f64) as usize, k])
            .collect();
        let s = Skeleton::new(nodes, edges);
        let curve = Curve::new(&s, 0.01);
        let mut scratch = Scratch::default();
        // Scattered queries (no useful hint), then a random walk (the hint
        // path: consecutive queries close together).
        let mut walk = Point::new(0.5, 0.5, 0.5);
        for i in 0..4000 {
            let q = if i < 2000 {
                Point::from(Vector::new(rng.next(), rng.next(), rng.next()) * 1.4)
            } else {
                walk += rng.unit() * 0.004;
                walk
            };
            let got = (curve.nearest(&q, &mut scratch) - q).norm();
            let brute = s
                .edges
                .iter()
                .map(|&[a, b]| (closest_on_segment(&q, &s.nodes[a], &s.nodes[b]) - q).norm())
                .chain((30..40).map(|k| (s.nodes[k] - q).norm()))
                .fold(f64::INFINITY, f64::min);
            assert!((got - brute).abs() < 1e-12, "{got} vs {brute}");
        }
    }

    #[test]
    fn result_does_not_depend_on_threads_or_batches() {
        let gt = chain_with_inactive(150); // spans several batches
        let events = final_events(&flicker(&gt, 6, 0.01, 1));
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| serde_json::to_string(&evaluate(&gt, &events, Stage::Final)).unwrap())
        };
        assert_eq!(run(1), run(2));
        let r = evaluate(&gt, &events, Stage::Final);
        assert!(r.per_frame[1..].iter().all(|f| f.jitter.is_some()));
        assert!(r.per_frame[CHUNK].id_drift.is_some());
    }

    #[test]
    fn an_id_handed_to_another_part_counts_as_a_part_change() {
        // A straight rig of four bones along x (joints at x = 0..4), still.
        let gt = GroundTruth {
            joints: (0..5).map(|j| format!("j{j}")).collect(),
            parents: vec![-1, 0, 1, 2, 3],
            frames: vec![(0..5).map(|j| [j as f64, 0.0, 0.0]).collect(); 2],
            active: vec![],
            diag: DIAG,
            links: vec![],
        };
        let two = |x: [f64; 2]| {
            let mut s = Skeleton::new(
                vec![Point::new(x[0], 0.0, 0.0), Point::new(x[1], 0.0, 0.0)],
                vec![[0, 1]],
            );
            s.ids = vec![7, 8];
            s
        };
        // Ids 7 and 8 swap the first bone for the last: both change part.
        let swapped = final_events(&[two([0.5, 3.5]), two([3.5, 0.5])]);
        let r = evaluate(&gt, &swapped, Stage::Final);
        assert_eq!(r.id_part_changes, Some(1.0));
        // Moved along their bones, or onto the next bone: no change.
        let along = final_events(&[two([0.5, 3.5]), two([1.2, 3.4])]);
        assert_eq!(
            evaluate(&gt, &along, Stage::Final).id_part_changes,
            Some(0.0)
        );
    }

    #[test]
    fn summary_line_format() {
        let gt = chain_gt(5);
        let r = evaluate(&gt, &final_events(&exact(&gt, 4)), Stage::Final);
        assert_eq!(
            r.summary_line(),
            "stage final  frames 5  coverage 100.0%  precision 0.00%  recall 100.0%  \
             jitter 0.00%  connected 100.0%  topo_flips 0.0%  id_drift 0.00%  \
             id_part_changes 0.00%  id_kept 1.000  loops 0.00  extra_ends +0.00  length 1.00  \
             id_survival 1.000  id_lifetime 5.0  id_returns 0  id_return_part_changes -  \
             id_live_final -"
        );
        // Events without ids: identity metrics are undefined.
        let events: Vec<Event> = exact(&gt, 4)
            .iter()
            .enumerate()
            .map(|(t, s)| {
                let mut e = SkeletonEvent::new(
                    &crate::types::Frame::new(t, "t", vec![]),
                    Stage::Final,
                    false,
                    s,
                );
                e.ids.clear();
                Event::Skeleton(e)
            })
            .collect();
        let r = evaluate(&gt, &events, Stage::Final);
        assert_eq!((r.id_drift, r.id_kept), (None, None));
        assert_eq!(r.id_part_changes, None);
        assert!(r
            .summary_line()
            .contains("id_drift -  id_part_changes -  id_kept -  loops"));
        let json = serde_json::to_string(&r).unwrap();
        assert!(
            json.starts_with(r#"{"stage":"final","frames":5,"#),
            "{json}"
        );
    }

    /// A star of `limbs` three-bone limbs, waving; about 400 bone samples
    /// per limb at diag 2.
    fn star_gt(frames: usize, limbs: usize) -> GroundTruth {
        let mut joints = vec!["root".to_string()];
        let mut parents = vec![-1];
        for l in 0..limbs {
            for k in 0..3 {
                joints.push(format!("l{l}j{k}"));
                parents.push(if k == 0 { 0 } else { joints.len() as i64 - 2 });
            }
        }
        let frames = (0..frames)
            .map(|t| {
                let mut f = vec![[0.0; 3]];
                for l in 0..limbs {
                    let base = l as f64 * std::f64::consts::TAU / limbs as f64;
                    let wave = 0.3 * (0.1 * t as f64 + l as f64).sin();
                    for k in 1..=3 {
                        let ang = base + wave * k as f64 / 3.0;
                        let r = 0.4 * k as f64;
                        f.push([r * ang.cos(), r * ang.sin(), 0.05 * k as f64 * wave]);
                    }
                }
                f
            })
            .collect();
        GroundTruth {
            joints,
            parents,
            frames,
            active: vec![],
            diag: DIAG,
            links: vec![],
        }
    }

    #[test]
    fn evaluates_300_frames_quickly() {
        let gt = star_gt(300, 10); // ~1250 samples, ~210 nodes a frame
        let events = final_events(&flicker(&gt, 7, 0.002, 2));
        let start = std::time::Instant::now();
        let r = evaluate(&gt, &events, Stage::Final);
        let secs = start.elapsed().as_secs_f64();
        eprintln!("300 frames: {secs:.3} s  {}", r.summary_line());
        assert_eq!(r.recall, 1.0);
        assert!(r.id_drift.unwrap() < 0.01);
    }

    #[test]
    #[ignore = "timing: run with --ignored --nocapture"]
    fn evaluates_3000_frames() {
        for limbs in [10, 30] {
            let gt = star_gt(3000, limbs);
            let events = final_events(&flicker(&gt, 7, 0.002, 2));
            let start = std::time::Instant::now();
            let r = evaluate(&gt, &events, Stage::Final);
            eprintln!(
                "3000 frames, {} samples/frame, {} nodes: {:.3} s  {}",
                gt.bone_samples(0, SAMPLE_STEP * gt.diag).len(),
                r.per_frame[0].nodes,
                start.elapsed().as_secs_f64(),
                r.summary_line()
            );
        }
    }

    /// Points on a tube of `radius` around the segment `a`–`e` (`across`
    /// and `up` span the plane across it).
    fn tube(a: Point, e: Point, across: Vector, up: Vector, radius: f64) -> Vec<Point> {
        let mut out = Vec::new();
        for i in 0..=40 {
            let c = a + (e - a) * (i as f64 / 40.0);
            for k in 0..12 {
                let phi = std::f64::consts::TAU * k as f64 / 12.0;
                out.push(c + (across * phi.cos() + up * phi.sin()) * radius);
            }
        }
        out
    }

    #[test]
    fn seen_counts_what_the_scan_shows_and_recall_seen_scores_it() {
        let gt = chain_gt(1);
        let (a, b, c) = (gt.joint(0, 0), gt.joint(0, 1), gt.joint(0, 2));
        let (x, y, z) = (Vector::x(), Vector::y(), Vector::z());
        // The clean frame: tubes round both bones; the scan shows the first.
        let first = tube(a, b, y, z, 0.03);
        let mut clean = first.clone();
        clean.extend(tube(b, c, x, z, 0.03));
        // A skeleton of the first bone only.
        let s = Skeleton {
            nodes: vec![a, b],
            edges: vec![[0, 1]],
            ids: vec![0, 1],
        };
        let o = EvalOptions {
            seen: Some(SeenBy {
                scan: vec![first],
                clean: vec![clean],
            }),
            ..EvalOptions::default()
        };
        let r = evaluate_with(
            &gt,
            &final_events(std::slice::from_ref(&s)),
            Stage::Final,
            &o,
        );
        let seen = r.seen.unwrap();
        // Half the rig, and a little of the second bone where it leaves the
        // first one's tube.
        assert!((0.5..0.7).contains(&seen), "{seen}");
        assert!(r.recall < 0.6, "{}", r.recall);
        assert!(r.recall_seen.unwrap() > 0.9, "{:?}", r.recall_seen);
        assert!(r.summary_line().contains("  seen "), "{}", r.summary_line());
        // Without a scan, neither.
        let plain = evaluate(&gt, &final_events(&[s]), Stage::Final);
        assert_eq!((plain.seen, plain.recall_seen), (None, None));
        assert!(!plain.summary_line().contains("seen"));
    }
}
