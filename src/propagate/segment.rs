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
//!   backward skeletons ([`crate::propagate::combine::combine`]); that backward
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
use crate::propagate::articulate::ArticulateParams;
use crate::propagate::backward::Closing;
use crate::propagate::inherit::{Retired, REVIVE_REACH};
use crate::propagate::keys::reconciled;
use crate::propagate::radius::radii;
use crate::propagate::step::{motion_from, step_from};
use crate::propagate::track::{Cloud, TrackParams};
use crate::register::RegisterParams;
use crate::types::skeleton::Skeleton;
use crate::types::Mode;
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
    /// A new key skeleton takes the ids of the forward nodes within this
    /// distance of its curves
    /// ([`crate::propagate::inherit::with_inherited_ids`]).
    pub inherit: f64,
    /// A new key skeleton whose curves lie within this distance of the
    /// propagated skeleton's, joined differently, is drawn in the
    /// propagated skeleton's graph ([`crate::propagate::keys::conformed`]), so the topology changes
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
    /// radii ([`crate::propagate::radius::better_fitting`]): a branch is replaced by its rigidly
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
    /// after its key frame (the live path waits for the key skeleton when
    /// it is later). The frames in between are sent live on the old chain,
    /// with ids and a graph the key may not keep, so it is short: a key
    /// skeleton of 20k points takes about three frames' time, and on this
    /// machine two frames' lag neither slows a run nor delays its live
    /// events.
    pub rebase_lag: usize,
    /// Passes of [`crate::propagate::backward::smoothed_in_time`] over a segment's final skeletons (0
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
    /// A node farther from the frame's points than this many times its key
    /// radius, plus `off_body_margin`, and outside the surface, is drawn
    /// back to its part ([`crate::propagate::radius::drawn_in`]; 0 leaves
    /// it): a part keeps its thickness, so the node was left in the air by
    /// a part that moved.
    pub off_body: f64,
    /// The margin of `off_body`, a fraction of the diagonal.
    pub off_body_margin: f64,
}

impl Default for PropagateParams {
    fn default() -> Self {
        PropagateParams {
            inherit: 0.05,
            conform: 0.08,
            support: 0.04,
            check_radii: true,
            articulate: Some(ArticulateParams::default()),
            rebase_lag: 2,
            time_smoothing: 1,
            output_smoothing: 2,
            off_body: 4.0,
            off_body_margin: 0.02,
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
    pub(crate) fn shown(&self, s: &Skeleton) -> Skeleton {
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
pub(crate) struct Entry {
    pub(crate) live: LiveFrame,
    /// Its forward skeleton (complete, with ids).
    pub(crate) forward: Skeleton,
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
    /// Ids key frames retired, for a later key that shows their part again.
    retired: Retired,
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
            retired: Retired::default(),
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

    pub(crate) fn event(f: &LiveFrame, stage: Stage, skeleton: &Skeleton) -> Event {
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
                    &mut |_, _| {},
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
                &mut |_, _| {},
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
        let forward = &self.segment[end].forward;
        let agreed;
        (key, agreed) = if key.is_empty() {
            (forward.clone(), true)
        } else if propagating {
            let first_new = self.next_id;
            let mut r = reconciled(key, forward, &kf, &self.p, &mut self.next_id);
            self.retired.revive_and_retire(
                &mut r.key,
                forward,
                REVIVE_REACH * self.p.propagate.inherit * kf.diag,
                first_new,
            );
            tracing::debug!(
                frame = k,
                rule = r.rule.name(),
                agreed = r.agreed,
                "key skeleton"
            );
            (r.key, r.agreed)
        } else {
            key.ids = (self.next_key_id..self.next_key_id + key.len() as u64).collect();
            self.next_key_id += key.len() as u64;
            (key, true)
        };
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

#[cfg(test)]
pub(crate) mod tests {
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

    /// A live frame of a line of 12 nodes, tracked onto a line of 40.
    pub(crate) fn live(index: usize, key: bool) -> Live {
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
