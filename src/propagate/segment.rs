//! The segment store and the events it releases (the paper's §5.5,
//! streaming).
//!
//! - Live: every frame's initial skeleton arrives in order. In `propagate`
//!   mode the complete skeleton of the frame before is moved rigidly onto
//!   it, warped onto the initial skeleton and merged with it
//!   ([`crate::register::propagate`]): that is the frame's `forward`
//!   skeleton, written at once. Node ids travel with the propagation.
//! - Key skeletons arrive later, from their own thread. When the key
//!   skeleton of the key frame that ends the open segment is there, the
//!   segment closes: the key skeleton inherits the ids of the forward
//!   skeleton it replaces, is propagated backward through the segment, and
//!   each frame's `final` skeleton is the combination of its forward and
//!   backward skeletons ([`crate::register::combine`]); that backward
//!   pass is a [`Closing`], which the store runs itself or, with
//!   [`SegmentStore::defer_closing`] (the pipeline), hands to another thread
//!   while it propagates the next segment. A fixed number of
//!   frames after each key frame the forward chain is rebuilt from its key
//!   skeleton, so drift does not carry over from segment to segment.
//!
//! The store holds skeleton-sized data only: per frame of the open segment
//! its initial and forward skeletons and a subsample of its points.

use crate::geometry::icp::Rigid;
use crate::output::event::{ErrorEvent, Event, SkeletonEvent, Stage};
use crate::propagate::articulate::{branches_followed, ArticulateParams};
use crate::propagate::radius::{better_fitting, radii};
use crate::propagate::track::{track, Cloud, TrackParams};
use crate::register::{combine, conformed, inherit_ids, moved, propagate, RegisterParams};
use crate::types::skeleton::Skeleton;
use crate::types::Mode;
use crate::types::Point;
use std::collections::HashMap;
use std::sync::Arc;

/// What the live path delivers for one readable frame.
#[derive(Debug, Clone)]
pub struct LiveFrame {
    /// Arrival index.
    pub index: usize,
    /// Whether the frame is a key frame.
    pub key: bool,
    /// Valid input points of the frame.
    pub points: usize,
    /// What the reader repaired.
    pub warnings: Vec<String>,
    /// The frame's live skeleton: the spatio-temporal initial skeleton, or
    /// the per-frame skeleton in the `baseline` and `independent` modes.
    pub skeleton: Skeleton,
    /// The previous readable frame and the rigid motion of this frame onto
    /// it (from the window's ICP).
    pub to_prev: Option<(usize, Rigid)>,
    /// Bounding-box diagonal of the frame (input units).
    pub diag: f64,
    /// A few thousand of the frame's points with their densities: what the
    /// propagated skeleton is tracked onto, and what tells whether a branch
    /// is there in this frame.
    pub cloud: Arc<Cloud>,
}

/// One item of the live path, in arrival order.
#[derive(Debug, Clone)]
pub enum Live {
    /// A readable frame.
    Frame(LiveFrame),
    /// A frame that could not be read.
    Error(ErrorEvent),
}

/// The propagation's own settings (beyond the registration and the
/// tracking, which [`SegmentParams`] holds beside them); lengths are
/// fractions of the diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PropagateParams {
    /// A new key skeleton takes the id of a forward node within this
    /// distance.
    pub inherit: f64,
    /// A new key skeleton whose curves lie within this distance of the
    /// propagated skeleton's, joined differently, is drawn in the
    /// propagated skeleton's graph ([`conformed`]), so the topology changes
    /// at a key frame only when the key shows a part the propagation did
    /// not have. The same distance tells whether the forward pass reached
    /// a closing key frame with the key's skeleton (same topology, curves
    /// within it), and so whether the forward graph serves the whole
    /// segment's final skeletons or the key's graph takes over in its
    /// second half.
    pub conform: f64,
    /// A branch only the backward pass knows is kept as far as its nodes
    /// stay within this distance of the frame's points.
    pub support: f64,
    /// Whether each registered branch is checked against the key frame's
    /// radii ([`better_fitting`]): a branch is replaced by its rigidly
    /// moved placement where that keeps the radii better and the surface
    /// closes round it ([`crate::propagate::radius::MAX_OPENNESS`]). Off,
    /// every step takes the paper's registration as it is.
    pub check_radii: bool,
    /// How each branch first follows the points round it from the frame
    /// the propagation comes from (the previous frame forward, the next
    /// one backward) by its own rigid motion
    /// ([`crate::propagate::articulate::branches_followed`]; `None` skips
    /// it).
    pub articulate: Option<ArticulateParams>,
    /// The forward chain switches to a new key skeleton this many frames
    /// after its key frame: late enough that key extraction has usually
    /// finished, so the live path does not wait.
    pub rebase_lag: usize,
    /// Passes of [`smoothed_in_time`] over a segment's final skeletons (0
    /// leaves them as the forward and backward passes give them).
    pub time_smoothing: usize,
    /// Laplacian steps (λ = [`OUTPUT_LAMBDA`], chain nodes only:
    /// [`crate::geometry::graph_ops::smooth`]) on every propagated
    /// skeleton written: each forward event (the chain itself goes on
    /// unsmoothed), and each final one (after the combine of the forward
    /// and backward ones and the merge's own steps; also forward-only
    /// finals and those the end of the stream leaves open). Key frames'
    /// skeletons are written as extracted (or as the user gave them).
    /// Where the two passes were drawn on different graphs, or on a scan's
    /// noisy sections, the chains kinked from node to node.
    pub output_smoothing: usize,
}

impl Default for PropagateParams {
    fn default() -> Self {
        PropagateParams {
            inherit: 0.05,
            conform: 0.08,
            support: 0.04,
            check_radii: true,
            articulate: Some(ArticulateParams::default()),
            rebase_lag: 8,
            time_smoothing: 1,
            output_smoothing: 2,
        }
    }
}

/// λ of the Laplacian steps on written skeletons
/// ([`PropagateParams::output_smoothing`]).
pub const OUTPUT_LAMBDA: f64 = 0.5;

/// Everything the segment store needs: the run's mode and flags, and the
/// parameters of the registration, the tracking and the propagation
/// (gathered by [`crate::config::Config::segment_params`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    /// Which mode the run is in.
    pub mode: Mode,
    /// Write initial skeletons as `stage:"initial"` events.
    pub emit_initial: bool,
    /// Skip the backward pass: final skeletons are the forward ones
    /// (key frames keep their key skeleton).
    pub forward_only: bool,
    /// Seed of the random choices.
    pub seed: u64,
    /// Registration and merging.
    pub register: RegisterParams,
    /// Tracking onto the frame's points after each registration.
    pub track: TrackParams,
    /// The propagation's own settings.
    pub propagate: PropagateParams,
}

impl Default for SegmentParams {
    /// `Mode::Propagate` with every stage's defaults, no initial events,
    /// with the backward pass, seed 1.
    fn default() -> Self {
        SegmentParams {
            mode: Mode::Propagate,
            emit_initial: false,
            forward_only: false,
            seed: 1,
            register: RegisterParams::default(),
            track: TrackParams::default(),
            propagate: PropagateParams::default(),
        }
    }
}

impl SegmentParams {
    /// How the propagation writes skeleton `s` (a forward or final one,
    /// not a key skeleton): with [`PropagateParams::output_smoothing`]'s
    /// Laplacian steps in `Mode::Propagate`, as it is otherwise.
    fn shown(&self, s: &Skeleton) -> Skeleton {
        match self.mode {
            Mode::Propagate => crate::geometry::graph_ops::smooth(
                s,
                OUTPUT_LAMBDA,
                self.propagate.output_smoothing,
            ),
            _ => s.clone(),
        }
    }
}

/// The first id of the key skeletons of the modes that do not propagate
/// (`initial`), apart from the ids of the live skeletons below it.
pub const KEY_IDS: u64 = 1 << 40;

/// A frame of the open segment.
#[derive(Debug, Clone)]
struct Entry {
    live: LiveFrame,
    /// Its forward skeleton (complete, with ids).
    forward: Skeleton,
}

/// The segment store.
pub struct SegmentStore {
    p: SegmentParams,
    /// The key frame that opened the current segment, with its skeleton.
    start: Option<(usize, Skeleton)>,
    /// Frames after it, waiting for their final events.
    segment: Vec<Entry>,
    /// Key skeletons that arrived, by frame.
    keys: HashMap<usize, Skeleton>,
    /// The latest forward skeleton and its frame: the live chain.
    chain: Option<(usize, Skeleton)>,
    /// The key frame the chain descends from.
    chain_from: Option<usize>,
    next_id: u64,
    /// The next id of a key skeleton in the modes that do not propagate
    /// ([`KEY_IDS`] up): key skeletons close in frame order, live frames
    /// come in frame order, and the two interleave by thread timing, so
    /// they draw from separate counters.
    next_key_id: u64,
    /// The radii of the key skeleton the chain descends from, by id
    /// ([`crate::propagate::radius::radii`] on its frame).
    radii: HashMap<u64, f64>,
    /// The radii of the key skeleton that opened the current segment.
    start_radii: HashMap<u64, f64>,
    /// The cloud of the chain's frame (where its branches' points are).
    chain_cloud: Option<Arc<Cloud>>,
    /// The cloud of the key frame that opened the current segment.
    start_cloud: Option<Arc<Cloud>>,
    /// Whether closings are handed over ([`Self::defer_closing`]).
    defer: bool,
    /// Closed segments not yet taken ([`Self::take_closings`]).
    closings: Vec<Closing>,
}

impl SegmentStore {
    /// An empty store.
    pub fn new(p: SegmentParams) -> Self {
        SegmentStore {
            p,
            start: None,
            segment: Vec::new(),
            keys: HashMap::new(),
            chain: None,
            chain_from: None,
            next_id: 0,
            next_key_id: KEY_IDS,
            radii: HashMap::new(),
            start_radii: HashMap::new(),
            chain_cloud: None,
            start_cloud: None,
            defer: false,
            closings: Vec::new(),
        }
    }

    /// Frames held (skeleton-sized data only).
    pub fn held(&self) -> usize {
        self.segment.len()
    }

    /// The key frame that opened the current segment.
    pub fn segment_start(&self) -> Option<usize> {
        self.start.as_ref().map(|(k, _)| *k)
    }

    fn fresh_ids(&mut self, s: &mut Skeleton) {
        s.ids = (self.next_id..self.next_id + s.len() as u64).collect();
        self.next_id += s.len() as u64;
    }

    fn event(f: &LiveFrame, stage: Stage, skeleton: &Skeleton) -> Event {
        let meta = crate::types::Frame {
            index: f.index,
            source: String::new(),
            points: Vec::new(),
            warnings: f.warnings.clone(),
        };
        let mut e = SkeletonEvent::new(&meta, stage, f.key, skeleton);
        e.points = f.points;
        Event::Skeleton(e)
    }

    /// The next live item; returns the events it releases.
    pub fn live(&mut self, item: Live) -> Vec<Event> {
        let mut f = match item {
            Live::Error(e) => return vec![Event::Error(e)],
            Live::Frame(f) => f,
        };
        match self.p.mode {
            Mode::Baseline | Mode::Independent => {
                self.fresh_ids(&mut f.skeleton);
                return vec![Self::event(&f, Stage::Final, &f.skeleton)];
            }
            Mode::Initial => self.fresh_ids(&mut f.skeleton),
            Mode::Propagate => {}
        }
        let mut out = Vec::new();
        if self.p.emit_initial {
            out.push(Self::event(&f, Stage::Initial, &f.skeleton));
        }
        let forward = match self.p.mode {
            Mode::Propagate => self.forward_step(&f),
            _ => f.skeleton.clone(),
        };
        out.push(Self::event(&f, Stage::Forward, &self.p.shown(&forward)));
        self.segment.push(Entry { live: f, forward });
        out.extend(self.close_ready(false));
        out
    }

    /// The forward skeleton of `f`: the chain's skeleton propagated onto
    /// it; its key skeleton if that is known already; its initial skeleton
    /// with fresh ids at the very start.
    fn forward_step(&mut self, f: &LiveFrame) -> Skeleton {
        self.rebase(f.index);
        if self.chain.is_none() {
            if let Some(mut key) = self.keys.get(&f.index).cloned().filter(|_| f.key) {
                self.fresh_ids(&mut key);
                self.radii = radii(&key, &f.cloud);
                self.chain_cloud = Some(f.cloud.clone());
                self.chain_from = Some(f.index);
                self.chain = Some((f.index, key.clone()));
                return key;
            }
        }
        let forward = match &self.chain {
            Some((k, s)) => {
                let t = motion_from(*k, f);
                step_from(
                    &self.p,
                    s,
                    t,
                    self.chain_cloud.as_deref(),
                    f,
                    false,
                    &self.radii,
                )
            }
            None => {
                let mut s = f.skeleton.clone();
                self.fresh_ids(&mut s);
                s
            }
        };
        self.chain = Some((f.index, forward.clone()));
        self.chain_cloud = Some(f.cloud.clone());
        forward
    }

    /// The key frame live frame `s` must wait for, if any: a key frame `k`
    /// already seen live with `k + rebase_lag <= s` whose key skeleton has
    /// not arrived. The forward chain of frame `s` descends from that key
    /// skeleton, whatever the thread timing, so the stage feeding the store
    /// waits for it (only when key extraction takes longer than
    /// `rebase_lag` frames).
    /// The very first key frame (`key` says whether `s` is one) is waited
    /// for too, when nothing has been propagated yet: the chain starts from
    /// a complete skeleton rather than from an incomplete initial one.
    pub fn waiting_for(&self, s: usize, key: bool) -> Option<usize> {
        if self.p.mode != Mode::Propagate {
            return None;
        }
        if key && self.chain.is_none() && !self.keys.contains_key(&s) {
            return Some(s);
        }
        self.segment
            .iter()
            .find(|e| {
                e.live.key
                    && e.live.index + self.p.propagate.rebase_lag <= s
                    && !self.keys.contains_key(&e.live.index)
            })
            .map(|e| e.live.index)
    }

    /// From live frame `s` on, the forward chain descends from the latest
    /// key skeleton `k` with `k + rebase_lag <= s`: when that is newer than
    /// the chain's, the chain is rebuilt from it through the frames since.
    /// (Which frame switches is fixed by the lag, not by when the key
    /// skeleton arrived: the output does not depend on thread timing.)
    fn rebase(&mut self, s: usize) {
        let Some((k, key)) = &self.start else { return };
        if *k + self.p.propagate.rebase_lag > s || self.chain_from.is_some_and(|c| c >= *k) {
            return;
        }
        let mut chain = (*k, key.clone());
        let mut cloud = self.start_cloud.clone();
        self.radii = self.start_radii.clone();
        let mut rebuilt = Vec::new();
        for e in self
            .segment
            .iter()
            .filter(|e| e.live.index > *k && e.live.index < s)
        {
            let t = motion_from(chain.0, &e.live);
            let f = step_from(
                &self.p,
                &chain.1,
                t,
                cloud.as_deref(),
                &e.live,
                false,
                &self.radii,
            );
            rebuilt.push((e.live.index, f.clone()));
            chain = (e.live.index, f);
            cloud = Some(e.live.cloud.clone());
        }
        for e in self.segment.iter_mut() {
            if let Some((_, f)) = rebuilt.iter().find(|(i, _)| *i == e.live.index) {
                e.forward = f.clone();
            }
        }
        self.chain_from = Some(*k);
        self.chain = Some(chain);
        self.chain_cloud = cloud;
    }

    /// The key skeleton of frame `index` arrived; returns the events it
    /// releases.
    pub fn key(&mut self, index: usize, skeleton: Skeleton) -> Vec<Event> {
        self.keys.insert(index, skeleton);
        self.close_ready(false)
    }

    /// Closes every segment whose end key frame has both its live item and
    /// its key skeleton, and whose frames' forward skeletons are settled:
    /// in `propagate` mode the forward chain must have been rebuilt from
    /// the segment's opening key skeleton first ([`Self::rebase`]), unless
    /// the stream has ended (`at_end`). A segment shorter than
    /// [`PropagateParams::rebase_lag`] would otherwise get its final
    /// skeletons from forward skeletons of the older chain or the rebuilt
    /// one depending on when its closing key skeleton arrived: on thread
    /// timing.
    fn close_ready(&mut self, at_end: bool) -> Vec<Event> {
        let mut out = Vec::new();
        loop {
            let settled = at_end
                || self.p.mode != Mode::Propagate
                || self
                    .start
                    .as_ref()
                    .is_none_or(|(k1, _)| self.chain_from.is_some_and(|c| c >= *k1));
            let end = self
                .segment
                .iter()
                .position(|e| e.live.key && self.keys.contains_key(&e.live.index));
            match end {
                Some(end) if settled => out.extend(self.close(end)),
                _ => return out,
            }
        }
    }

    /// Closes the segment at entry `end`, a key frame whose skeleton is in:
    /// the store moves on to the next segment at once; the segment's final
    /// events come from [`Closing::run`], here or, with
    /// [`Self::defer_closing`], wherever the caller runs it.
    fn close(&mut self, end: usize) -> Vec<Event> {
        let k = self.segment[end].live.index;
        let mut key = self.keys.remove(&k).expect("ready key");
        let kf = self.segment[end].live.clone();
        let propagating = self.p.mode == Mode::Propagate;
        // Whether the forward pass reached the closing key frame with the
        // key's skeleton: its topology, and its curves within `conform` of
        // the key's (then its graph serves the whole segment). Counts of
        // ends and forks alone agree where a scan's forward pass has a
        // stray branch in place of one the key shows (the grower's horn,
        // 10–18% of the diagonal apart; clean forward passes that keep
        // the key's topology are 2–5% apart).
        let mut agreed = true;
        if key.is_empty() {
            key = self.segment[end].forward.clone();
        } else if propagating {
            let diag = kf.diag;
            let forward = &self.segment[end].forward;
            match conformed(forward, &key, self.p.propagate.conform * diag) {
                Some(same) => {
                    tracing::debug!(frame = k, "key skeleton drawn in the propagated graph");
                    key = same
                }
                None => {
                    let apart = || crate::register::hausdorff(forward, &key, CURVE_STEP * diag);
                    agreed = forward.topology() == key.topology()
                        && apart() <= self.p.propagate.conform * diag;
                    if !agreed {
                        tracing::debug!(
                            frame = k,
                            apart = apart() / diag,
                            key = ?key.topology(),
                            forward = ?forward.topology(),
                            "key skeleton taken as it is"
                        );
                    }
                    inherit_ids(
                        &mut key,
                        forward,
                        self.p.propagate.inherit * diag,
                        &mut self.next_id,
                    );
                    if !agreed {
                        if let Some(extended) = extended_key(&key, forward, &kf, &self.p) {
                            tracing::debug!(
                                frame = k,
                                "key skeleton drawn as the forward pass and the part it lacks"
                            );
                            key = extended;
                            agreed = true;
                        } else if let Some(completed) = completed_key(&key, forward, &kf, &self.p) {
                            tracing::debug!(
                                frame = k,
                                "key skeleton completed by the forward pass"
                            );
                            key = completed;
                            agreed = true;
                        }
                    }
                }
            }
        } else {
            key.ids = (self.next_key_id..self.next_key_id + key.len() as u64).collect();
            self.next_key_id += key.len() as u64;
        }
        let key_radii = if propagating {
            radii(&key, &kf.cloud)
        } else {
            HashMap::new()
        };
        let before: Vec<Entry> = self.segment.drain(..end).collect();
        self.segment.remove(0);
        self.start_radii = key_radii.clone();
        self.start_cloud = Some(kf.cloud.clone());
        let closing = Closing {
            p: self.p,
            start: self.start.replace((k, key.clone())),
            before,
            key,
            kf,
            agreed,
            key_radii,
        };
        if self.defer {
            self.closings.push(closing);
            Vec::new()
        } else {
            closing.run()
        }
    }

    /// From now on, a closing segment's backward pass is not run by the
    /// call that closes it (`live`, `key`, `finish`, which then return
    /// only what is ready at once) but handed over: [`Self::take_closings`].
    /// What the pipeline does, so that the live forward pass does not wait
    /// for a segment's backward pass.
    pub fn defer_closing(&mut self) {
        self.defer = true;
    }

    /// The segments closed since the last call, in order, for
    /// [`Closing::run`] (only with [`Self::defer_closing`]).
    pub fn take_closings(&mut self) -> Vec<Closing> {
        std::mem::take(&mut self.closings)
    }

    /// End of the stream: whatever is still open becomes final with the
    /// skeletons at hand.
    pub fn finish(&mut self) -> Vec<Event> {
        let mut out = self.close_ready(true);
        for e in std::mem::take(&mut self.segment) {
            let s = match self.p.mode {
                Mode::Propagate => self.p.shown(&e.forward),
                _ => self
                    .keys
                    .remove(&e.live.index)
                    .unwrap_or_else(|| e.live.skeleton.clone()),
            };
            out.push(Self::event(&e.live, Stage::Final, &s));
        }
        out
    }
}

/// A closed segment whose final skeletons are still to be computed: the
/// backward pass from its closing key frame and its combination with the
/// forward pass (§5.5), then the smoothing along each body point's path.
/// Everything it needs is in it (the frames' live items and forward
/// skeletons, both key skeletons), so it can run on another thread while
/// the store propagates the next segment.
pub struct Closing {
    p: SegmentParams,
    /// The key frame that opened the segment, with its skeleton.
    start: Option<(usize, Skeleton)>,
    /// The segment's frames before its closing key frame.
    before: Vec<Entry>,
    /// The closing key skeleton (with its ids).
    key: Skeleton,
    /// The closing key frame's live item.
    kf: LiveFrame,
    /// Whether the forward pass's graph serves the whole segment: it
    /// reached the closing key frame with the key's skeleton, or the key
    /// was drawn on it ([`extended_key`], [`completed_key`]).
    agreed: bool,
    /// The closing key skeleton's radii, by id.
    key_radii: HashMap<u64, f64>,
}

impl std::fmt::Debug for Closing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Closing({} frames to {})",
            self.before.len(),
            self.kf.index
        )
    }
}

impl Closing {
    /// Frames whose final events [`Self::run`] gives: the segment's, in
    /// order, its closing key frame last.
    pub fn frames(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.before.iter().map(|e| e.live.index).collect();
        v.push(self.kf.index);
        v
    }

    /// The segment's final events, in frame order, its closing key frame
    /// last.
    pub fn run(self) -> Vec<Event> {
        let Closing {
            p,
            start,
            mut before,
            key,
            kf,
            agreed,
            key_radii,
        } = self;
        let k = kf.index;
        let propagating = p.mode == Mode::Propagate;
        let mut out = Vec::new();
        if propagating && !p.forward_only && !before.is_empty() {
            // Backward from the key frame, then combine with forward.
            let mut finals = Vec::with_capacity(before.len());
            // Per frame (backward order until reversed below): whether its
            // final skeleton is drawn on the forward pass's graph.
            let mut on_forward = Vec::with_capacity(before.len());
            let mut back = key.clone();
            let mut later = kf.clone();
            // A part only the backward pass has (a branch that grew in) is
            // added back in time from the closing key frame for as long as
            // the frames support it, and not again before the first frame
            // that does not: a branch appears once, it does not flicker.
            let mut growing = true;
            // The ids of what was added to the later frame's final: an
            // earlier frame keeps only those (the part shrinks back in
            // time, as a branch that grows in does; it does not come and
            // go).
            let mut added_later: Option<std::collections::HashSet<u64>> = None;
            // A frame's cloud is done with once the pass has stepped from it
            // to the frame before: dropped then, the segment's clouds (most
            // of what it holds) leave memory as the pass goes, not after it.
            let spent = Arc::new(Cloud::new(&[], &p.track));
            for i in (0..before.len()).rev() {
                if let Some(next) = before.get_mut(i + 1) {
                    next.live.cloud = spent.clone();
                }
                let e = &before[i];
                let t = motion_to_prev(&later, e.live.index);
                back = step_from(&p, &back, t, Some(&later.cloud), &e.live, true, &key_radii);
                let support = p.propagate.support * e.live.diag;
                // How far along the segment the frame is: 0 at its opening
                // key frame, 1 at the closing one.
                let along = match start.as_ref().map(|(k1, _)| *k1) {
                    Some(k1) if k > k1 => (e.live.index - k1) as f64 / (k - k1) as f64,
                    _ => 1.0,
                };
                // When the forward pass arrived at another topology than
                // the closing key's (it lost or tore a part on the way),
                // the graph of the nearer key: forward's in the first half
                // of the segment, backward's in the second.
                let forward_graph = agreed || along <= 0.5;
                let (base, other, weight) = if forward_graph {
                    (&e.forward, &back, along)
                } else {
                    (&back, &e.forward, 1.0 - along)
                };
                // On the backward graph (the closing key's) nothing is
                // added: a part only the forward pass has is one the key
                // frame does not show.
                let adding = forward_graph && growing;
                // Of what only the backward pass has, what the later frame
                // had added: pieces it did not have are not candidates.
                let other = match (&added_later, adding) {
                    (Some(had), true) => &grown_no_further(other, base, had),
                    _ => other,
                };
                let combined = combine(
                    base,
                    other,
                    weight,
                    &e.live.cloud.tree,
                    e.live.diag,
                    adding.then_some(support),
                    &p.register,
                );
                if adding {
                    added_later = Some(added_ids(&combined, base));
                }
                let combined = p.shown(&combined);
                growing &= !forward_graph || combined.len() > base.len();
                finals.push(combined);
                on_forward.push(forward_graph);
                later = e.live.clone();
            }
            let mut finals: Vec<Skeleton> = finals.into_iter().rev().collect();
            on_forward.reverse();
            for _ in 0..p.propagate.time_smoothing {
                finals = smoothed_segment(
                    start.as_ref(),
                    &before,
                    &finals,
                    &on_forward,
                    (&kf, &key, agreed),
                );
            }
            for (e, s) in before.iter().zip(&finals) {
                out.push(SegmentStore::event(&e.live, Stage::Final, s));
            }
        } else {
            for e in &before {
                let s = if propagating {
                    p.shown(&e.forward)
                } else {
                    e.live.skeleton.clone()
                };
                out.push(SegmentStore::event(&e.live, Stage::Final, &s));
            }
        }
        out.push(SegmentStore::event(&kf, Stage::Final, &key));
        out
    }
}

/// The ids of `combined` that `base` (the skeleton it was combined on)
/// does not have: what [`combine`] added.
fn added_ids(combined: &Skeleton, base: &Skeleton) -> std::collections::HashSet<u64> {
    let known: std::collections::HashSet<u64> = base.ids.iter().copied().collect();
    combined
        .ids
        .iter()
        .copied()
        .filter(|id| !known.contains(id))
        .collect()
}

/// `s` (a skeleton sharing ids with `base`: the backward pass's, whose
/// parts [`combine`] may add to `base`) without the nodes whose ids are
/// neither `base`'s nor in `later` (what was added to the next frame's
/// final skeleton), and without those then cut off from `base`'s ids:
/// what is left for `combine` to add is what the later frame had, so
/// going back in time from the closing key frame an added part only
/// shrinks. (Before, on the real character's scan, the number of
/// added branches went 3, 0, 2, 1, 1, 2, 4, 3, 2 … over frames 14 back to
/// 2: topo_flips 34.5%.)
fn grown_no_further(
    s: &Skeleton,
    base: &Skeleton,
    later: &std::collections::HashSet<u64>,
) -> Skeleton {
    let known: std::collections::HashSet<u64> = base.ids.iter().copied().collect();
    let allowed: Vec<bool> = s
        .ids
        .iter()
        .map(|id| known.contains(id) || later.contains(id))
        .collect();
    // Reached from nodes with base's ids through allowed nodes.
    let adj = s.adjacency();
    let mut keep: Vec<bool> = s.ids.iter().map(|id| known.contains(id)).collect();
    let mut stack: Vec<usize> = (0..s.len()).filter(|&i| keep[i]).collect();
    while let Some(i) = stack.pop() {
        for &j in &adj[i] {
            if allowed[j] && !keep[j] {
                keep[j] = true;
                stack.push(j);
            }
        }
    }
    crate::geometry::graph_ops::keep_nodes(s, &keep)
}

/// [`smoothed_in_time`] for every frame of a closing segment (`before`,
/// with its final skeletons `finals`), between the opening key skeleton
/// (`start`) and the closing one (`key` of live frame `kf`, and whether
/// the forward pass's graph serves the whole segment, `agreed`), which
/// stay as they are. A frame's neighbour counts only when it is drawn on
/// the same graph. `on_forward`, per frame: on the forward pass's graph,
/// which descends from the opening key (as the closing key does too when
/// `agreed`), or else on the backward pass's, which descends from the
/// closing key. Across the change from one graph to the other an id may
/// name another body point, and averaging the two pulled nodes into
/// zigzags (the real character in `../shared/data`, frame 15: 43% of the
/// chain nodes turning by more than 45°; 14% now, 13% with no smoothing
/// in time at all). (A segment shorter than the merger's `rebase_lag`
/// has forward skeletons that still descend from the key before the
/// opening one; its first frame is then smoothed with an opening key of
/// another graph, as before this rule.)
fn smoothed_segment(
    start: Option<&(usize, Skeleton)>,
    before: &[Entry],
    finals: &[Skeleton],
    on_forward: &[bool],
    (kf, key, agreed): (&LiveFrame, &Skeleton, bool),
) -> Vec<Skeleton> {
    (0..finals.len())
        .map(|i| {
            let live = &before[i].live;
            let prev = match i {
                0 => start
                    .filter(|_| on_forward[0])
                    .and_then(|(k1, s)| motion_from(*k1, live).map(|t| moved(s, &t))),
                _ => motion_from(before[i - 1].live.index, live)
                    .filter(|_| on_forward[i - 1] == on_forward[i])
                    .map(|t| moved(&finals[i - 1], &t)),
            };
            let (next_live, next, same) = match before.get(i + 1) {
                Some(e) => (&e.live, &finals[i + 1], on_forward[i + 1] == on_forward[i]),
                None => (kf, key, agreed || !on_forward[i]),
            };
            let next = motion_to_prev(next_live, live.index)
                .filter(|_| same)
                .map(|t| moved(next, &t));
            smoothed_in_time(&finals[i], prev.as_ref(), next.as_ref())
        })
        .collect()
}

/// One propagation step from `prev`, a skeleton of the frame the
/// propagation comes from (the previous frame forward, the next one
/// backward), whose tracking cloud is `cloud`, onto live frame `f`:
/// `prev` moved by `t`, that frame's rigid motion onto `f` (as it is where
/// the motion is unknown); with `cloud`, each branch then follows its
/// points from there ([`branches_followed`]); registration onto `f`'s
/// initial skeleton, kept branch by branch where it does not move the
/// branch off its radii (`radii`, by id; [`better_fitting`]) more than its
/// placement before the registration (moved rigidly, then by its points),
/// then tracking onto its points (`backward`: with the backward pass's
/// rounds).
fn step_from(
    mp: &SegmentParams,
    prev: &Skeleton,
    t: Option<Rigid>,
    cloud: Option<&Cloud>,
    f: &LiveFrame,
    backward: bool,
    radii: &HashMap<u64, f64>,
) -> Skeleton {
    let onto = t.map_or_else(|| prev.clone(), |t| moved(prev, &t));
    let followed = match (cloud, &mp.propagate.articulate) {
        (Some(c), Some(ap)) => {
            branches_followed(&onto, c, &t.unwrap_or_default(), &f.cloud, f.diag, ap)
        }
        _ => onto,
    };
    let mut registered = propagate(
        &followed,
        &f.skeleton,
        f.diag,
        &mp.register,
        mp.seed ^ f.index as u64,
    );
    if mp.propagate.check_radii {
        registered = better_fitting(&followed, &registered, radii, &f.cloud);
    }
    let mut p = mp.track;
    if backward {
        p.rounds = p.backward_rounds;
    }
    track(&registered, &f.cloud, f.diag, &p)
}

/// Spacing at which skeleton curves are sampled to compare them, a
/// fraction of the diagonal.
const CURVE_STEP: f64 = 0.003;

/// Whether every curve of `a` lies within `p.propagate.conform` of `b`'s (the
/// directed Hausdorff distance, [`crate::register::farthest_from`], with
/// both sampled every [`CURVE_STEP`]; `diag` the frame's diagonal).
fn curves_within(a: &Skeleton, b: &Skeleton, diag: f64, p: &SegmentParams) -> bool {
    crate::register::farthest_from(a, b, CURVE_STEP * diag) <= p.propagate.conform * diag
}

/// The closing key skeleton `key` (with the ids it inherited from the
/// forward pass) completed by the part of `forward` (the forward pass's
/// skeleton of the same frame `kf`) it lacks, where that part is one the
/// key extraction missed inside the body: the forward pass has more
/// endpoints, every curve of the key lies within `p.propagate.conform` of the
/// forward pass's, and the forward pass's nodes farther than `p.propagate.support`
/// from the key's curves lie where the frame's surface closes round them
/// (mean [`crate::propagate::radius::openness`] at most
/// [`crate::propagate::radius::MAX_OPENNESS`]). Then the result has the forward
/// pass's graph and ids, with the key's positions where the two share ids
/// ([`combine`] weighted wholly towards the key), and the forward graph
/// serves the whole segment. `None` otherwise, also on a single-view scan,
/// whose half shells are open: there a part the key lacks is often one the
/// frame hides, and the forward pass's version of it one that drifted.
///
/// What it mends: a clean octopus (seed 3) whose key skeleton of frame 30
/// lacked the head; the finals took that key's graph for frames 16–44
/// (recall 96.4%) and the next key's from 45: two changes of topology in
/// 60 frames, 3.4%. With this, 0%; no other of 40 propagate_eval sequences
/// changed.
fn completed_key(
    key: &Skeleton,
    forward: &Skeleton,
    kf: &LiveFrame,
    p: &SegmentParams,
) -> Option<Skeleton> {
    if forward.topology().endpoints <= key.topology().endpoints {
        return None;
    }
    if !curves_within(key, forward, kf.diag, p) {
        return None;
    }
    let near_key = crate::geometry::kdtree::PointTree::new(&key.sample(CURVE_STEP * kf.diag));
    let extra: Vec<&Point> = forward
        .nodes
        .iter()
        .filter(|x| {
            near_key
                .nearest(x)
                .is_none_or(|(_, d)| d > p.propagate.support * kf.diag)
        })
        .collect();
    if extra.is_empty() {
        return None;
    }
    let open = extra
        .iter()
        .map(|x| crate::propagate::radius::openness(x, &kf.cloud))
        .sum::<f64>()
        / extra.len() as f64;
    (open <= crate::propagate::radius::MAX_OPENNESS).then(|| {
        combine(
            forward,
            key,
            1.0,
            &kf.cloud.tree,
            kf.diag,
            None,
            &p.register,
        )
    })
}

/// The closing key skeleton `key` (with the ids it inherited from the
/// forward pass) drawn as `forward` (the forward pass's skeleton of the
/// same frame `kf`) and the part of the key it lacks, when the key shows a
/// part the forward pass could not know (a branch that grew in) and joins
/// the rest as the forward pass does, up to where its forks fall: the key
/// has more endpoints, every curve of the forward pass lies within
/// `p.propagate.conform` of the key's, and [`combine`] (weighted wholly towards the
/// key, adding what the key frame's points support within `p.propagate.support`)
/// adds the key's extra endpoints (`conform` and `support` are fractions
/// of the frame's diagonal `kf.diag`). Then the result has the forward pass's
/// graph and ids, the new part attached to it, and the forward graph
/// serves the whole segment. `None` otherwise.
///
/// What it mends: the grower (clean, seed 4), whose horn the finals got at
/// frame 31 on the forward graph (a fork of its own where it joins the
/// neck) and lost the fork again at 45, where the closing key's graph took
/// over (its horn joined at the fork of the front legs): two changes of
/// topology where the body has one.
fn extended_key(
    key: &Skeleton,
    forward: &Skeleton,
    kf: &LiveFrame,
    p: &SegmentParams,
) -> Option<Skeleton> {
    let ends = key.topology().endpoints;
    if ends <= forward.topology().endpoints {
        return None;
    }
    if !curves_within(forward, key, kf.diag, p) {
        return None;
    }
    let extended = combine(
        forward,
        key,
        1.0,
        &kf.cloud.tree,
        kf.diag,
        Some(p.propagate.support * kf.diag),
        &p.register,
    );
    (extended.topology().endpoints == ends).then_some(extended)
}

/// One step of a filter along every body point's path (beyond the paper):
/// each node of `s` moves to `(p⁻ + 2 p + p⁺) / 4`, where `p⁻` and `p⁺`
/// are the nodes with its id in the frames before and after (already moved
/// into this frame by the frames' rigid motion; a missing one counts as
/// `p`). Ids persist along the propagation, so this smooths each body
/// point's path in time: a limb swinging at a steady rate keeps its place
/// (the two neighbours' offsets cancel), frame-to-frame flicker does not.
pub fn smoothed_in_time(
    s: &Skeleton,
    prev: Option<&Skeleton>,
    next: Option<&Skeleton>,
) -> Skeleton {
    let index = |o: Option<&Skeleton>| -> HashMap<u64, Point> {
        o.map(|o| o.ids.iter().copied().zip(o.nodes.iter().copied()).collect())
            .unwrap_or_default()
    };
    let (before, after) = (index(prev), index(next));
    let nodes = s
        .ids
        .iter()
        .zip(&s.nodes)
        .map(|(id, p)| {
            let a = before.get(id).unwrap_or(p);
            let b = after.get(id).unwrap_or(p);
            Point::from((a.coords + p.coords * 2.0 + b.coords) / 4.0)
        })
        .collect();
    Skeleton { nodes, ..s.clone() }
}

/// The rigid motion from frame `from` onto frame `f`, when `from` is the
/// frame `f` was aligned to.
fn motion_from(from: usize, f: &LiveFrame) -> Option<Rigid> {
    match f.to_prev {
        Some((prev, t)) if prev == from => Some(t.inverse()),
        _ => None,
    }
}

/// The rigid motion from `later` back onto frame `earlier`, when `later`
/// was aligned to it.
fn motion_to_prev(later: &LiveFrame, earlier: usize) -> Option<Rigid> {
    match later.to_prev {
        Some((prev, t)) if prev == earlier => Some(t),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(mode: Mode) -> SegmentParams {
        SegmentParams {
            mode,
            propagate: PropagateParams {
                rebase_lag: 2,
                ..PropagateParams::default()
            },
            ..SegmentParams::default()
        }
    }

    use crate::lab::test_shapes::line;

    #[test]
    fn smoothing_in_time_keeps_steady_motion_and_halves_flicker() {
        // Steady motion: frames at y = 0, 0.01, 0.02.
        let (a, b, c) = (line(5, 0.0), line(5, 0.01), line(5, 0.02));
        let s = smoothed_in_time(&b, Some(&a), Some(&c));
        assert!(s.nodes.iter().all(|p| (p.y - 0.01).abs() < 1e-12));
        // Flicker: the middle frame off by 0.01 between two at 0.
        let s = smoothed_in_time(&line(5, 0.01), Some(&a), Some(&a));
        assert!(s.nodes.iter().all(|p| (p.y - 0.005).abs() < 1e-12));
        // Ids the neighbours lack count as the node itself; the graph stays.
        let mut other = line(5, 0.02);
        other.ids = (100..105).collect();
        let s = smoothed_in_time(&b, Some(&other), None);
        assert_eq!(s.nodes, b.nodes);
        assert_eq!(s.edges, b.edges);
    }

    fn live(index: usize, key: bool) -> Live {
        Live::Frame(LiveFrame {
            index,
            key,
            points: 10,
            warnings: vec![],
            skeleton: line(12, 0.0),
            to_prev: index.checked_sub(1).map(|p| (p, Rigid::identity())),
            diag: 1.0,
            cloud: Arc::new(Cloud::new(
                &line(40, 0.0).nodes,
                &TrackParams {
                    points: 40,
                    ..Default::default()
                },
            )),
        })
    }

    fn finals(ev: &[Event]) -> Vec<usize> {
        ev.iter()
            .filter_map(|e| match e {
                Event::Skeleton(s) if s.stage == Stage::Final => Some(s.frame),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn smoothing_in_time_does_not_reach_across_a_change_of_graph() {
        // Frames 1 and 2 on the forward pass's graph, 3 on the backward
        // pass's, whose ids name other points (here 0.1 away): frame 2 is
        // smoothed with frame 1 alone, frame 3 with the closing key alone.
        let entry = |i: usize, y: f64| {
            let Live::Frame(live) = live(i, false) else {
                unreachable!()
            };
            Entry {
                live,
                forward: line(5, y),
            }
        };
        let before = [entry(1, 0.0), entry(2, 0.0), entry(3, 0.1)];
        let finals: Vec<Skeleton> = before.iter().map(|e| e.forward.clone()).collect();
        let Live::Frame(kf) = live(4, true) else {
            unreachable!()
        };
        let start = (0, line(5, 0.0));
        let key = line(5, 0.1);
        let smoothed = |on_forward: &[bool], agreed: bool| {
            smoothed_segment(
                Some(&start),
                &before,
                &finals,
                on_forward,
                (&kf, &key, agreed),
            )
        };
        let out = smoothed(&[true, true, false], false);
        let ys = |s: &Skeleton| s.nodes.iter().map(|p| p.y).collect::<Vec<_>>();
        assert_eq!(ys(&out[1]), vec![0.0; 5]);
        assert_eq!(ys(&out[2]), vec![0.1; 5]);
        // Agreed, every frame on one graph: frame 2 is pulled towards 3.
        let out = smoothed(&[true, true, true], true);
        assert!(out[1].nodes.iter().all(|p| (p.y - 0.025).abs() < 1e-12));
    }

    #[test]
    fn an_added_part_only_shrinks_back_in_time() {
        // Base: a line of 5 (ids 0..5); added: a branch 100-101-102 at
        // node 2 and one 200-201 at node 4.
        let base = line(5, 0.0);
        let mut combined = base.clone();
        let at = |x: f64, y: f64| Point::new(x, y, 0.0);
        for (id, p, parent) in [
            (100, at(0.5, 0.1), 2),
            (101, at(0.5, 0.2), 5),
            (102, at(0.5, 0.3), 6),
            (200, at(1.0, 0.1), 4),
            (201, at(1.0, 0.2), 8),
        ] {
            combined.edges.push([parent, combined.nodes.len()]);
            combined.nodes.push(p);
            combined.ids.push(id);
        }
        let ids = |s: &Skeleton| {
            let mut v = s.ids.clone();
            v.sort_unstable();
            v
        };
        // The later frame had 100 and 101: 102 and the other branch go.
        let later = [100, 101].into_iter().collect();
        let out = grown_no_further(&combined, &base, &later);
        assert_eq!(ids(&out), vec![0, 1, 2, 3, 4, 100, 101]);
        assert_eq!(out.topology().components, 1);
        // 101 and 102 without 100 are cut off from the base: they go too.
        let later = [101, 102].into_iter().collect();
        assert_eq!(
            ids(&grown_no_further(&combined, &base, &later)),
            vec![0, 1, 2, 3, 4]
        );
        assert_eq!(
            added_ids(&combined, &base),
            [100, 101, 102, 200, 201].into_iter().collect()
        );
    }

    #[test]
    fn a_deferred_closing_gives_the_same_finals_later() {
        // The same frames and keys through an inline store and a deferring
        // one: the deferring store's calls give no final of a closed
        // segment; its closings, run afterwards in order, give the same
        // final events as the inline store's.
        let feed = |m: &mut SegmentStore| {
            let mut ev = Vec::new();
            let mut run = Vec::new();
            for (i, k) in [(0, true), (1, false), (2, false), (3, true), (4, false)] {
                ev.extend(m.live(live(i, k)));
                if k {
                    ev.extend(m.key(i, line(15, 0.002 * i as f64)));
                }
                run.extend(m.take_closings());
            }
            ev.extend(m.finish());
            run.extend(m.take_closings());
            (ev, run)
        };
        let mut inline = SegmentStore::new(params(Mode::Propagate));
        let (ev, none) = feed(&mut inline);
        assert!(none.is_empty());
        let mut deferring = SegmentStore::new(params(Mode::Propagate));
        deferring.defer_closing();
        let (live_ev, closings) = feed(&mut deferring);
        // Key frame 0 closes a segment of its own, key frame 3 the frames
        // after it up to itself; frame 4, left open by the stream's end,
        // takes its forward skeleton at once.
        assert_eq!(finals(&live_ev), vec![4]);
        let frames: Vec<Vec<usize>> = closings.iter().map(Closing::frames).collect();
        assert_eq!(frames, vec![vec![0], vec![1, 2, 3]]);
        let later: Vec<Event> = closings.into_iter().flat_map(Closing::run).collect();
        let key = |e: &Event| match e {
            Event::Skeleton(s) => (s.frame, format!("{:?}", s.stage)),
            _ => (usize::MAX, String::new()),
        };
        let mut want: Vec<&Event> = ev.iter().collect();
        let mut got: Vec<&Event> = live_ev.iter().chain(&later).collect();
        want.sort_by_key(|e| key(e));
        got.sort_by_key(|e| key(e));
        assert_eq!(got, want);
    }

    #[test]
    fn segments_close_on_key_frames_and_every_frame_is_final_once() {
        for mode in [Mode::Initial, Mode::Propagate] {
            let mut m = SegmentStore::new(params(mode));
            let key = || line(15, 0.0);
            let mut all = Vec::new();
            all.extend(m.live(live(0, true)));
            assert!(finals(&all).is_empty(), "key 0 not extracted yet");
            all.extend(m.live(live(1, false)));
            all.extend(m.key(0, key()));
            assert_eq!(finals(&all), vec![0]);
            all.extend(m.live(live(2, false)));
            all.extend(m.live(live(3, true)));
            all.extend(m.live(live(4, false)));
            assert_eq!(finals(&all), vec![0]);
            all.extend(m.key(3, key()));
            assert_eq!(finals(&all), vec![0, 1, 2, 3]);
            all.extend(m.live(live(5, true)));
            all.extend(m.finish());
            assert_eq!(finals(&all), vec![0, 1, 2, 3, 4, 5], "{mode:?}");
            assert_eq!(m.held(), 0);
        }
    }

    #[test]
    fn ids_persist_through_propagation_and_key_frames() {
        let mut m = SegmentStore::new(params(Mode::Propagate));
        let mut all = Vec::new();
        all.extend(m.key(0, line(15, 0.0)));
        for t in 0..7 {
            all.extend(m.live(live(t, t % 3 == 0)));
            if t == 3 {
                all.extend(m.key(3, line(15, 0.001)));
            }
        }
        all.extend(m.key(6, line(15, 0.0)));
        all.extend(m.finish());
        let ids: Vec<Vec<u64>> = all
            .iter()
            .filter_map(|e| match e {
                Event::Skeleton(s) if s.stage == Stage::Final => Some(s.ids.clone()),
                _ => None,
            })
            .collect();
        assert_eq!(ids.len(), 7);
        for w in ids.windows(2) {
            let kept = w[1].iter().filter(|i| w[0].contains(i)).count();
            assert!(
                kept as f64 >= 0.9 * w[1].len() as f64,
                "{:?} -> {:?}",
                w[0],
                w[1]
            );
        }
    }
}
