//! The stage functions of the stage graph, shared by both drivers (the
//! synchronous [`crate::Skeletonizer`] and the threaded
//! [`crate::stream::threads::run`]): which released frames are key frames,
//! each frame's live skeleton, and each key frame's complete skeleton.
//! The segment store ([`crate::propagate::segment::SegmentStore`]) is the
//! last stage; the drivers differ only in where each stage runs.

use crate::config::{Config, KeyExtractor, KeyPolicy, Mode};
use crate::initial::{initial_skeleton, Initial};
use crate::output::event::ErrorEvent;
use crate::propagate::segment::{Live, LiveFrame};
use crate::propagate::track::Cloud;
use crate::types::{Frame, Skeleton};
use crate::window::{slot_index, Windowed};
use std::sync::Arc;

/// Picks key frames among the frames the window releases: the scheduled
/// ones ([`KeyPolicy::scheduled`]; a scheduled frame that cannot be read
/// passes the role to the next readable one) and the last readable frame of
/// the stream, which closes the last segment.
#[derive(Debug, Clone, Default)]
pub struct KeySchedule {
    /// A scheduled key frame was unreadable: the next readable one takes
    /// its role.
    due: bool,
}

impl KeySchedule {
    /// Whether released frame `w` is a key frame; `last` marks the last
    /// readable frame of the stream.
    pub fn is_key(&mut self, policy: &KeyPolicy, w: &Windowed, last: bool) -> bool {
        self.due |= policy.scheduled(slot_index(&w.center));
        let key = w.center.is_ok() && (self.due || last);
        if key {
            self.due = false;
        }
        key
    }

    /// The key flags of the frames the window releases at the end of the
    /// stream ([`crate::window::Window::finish`]): the last readable one of
    /// them is a key frame.
    pub fn finish(&mut self, policy: &KeyPolicy, rest: &[Windowed]) -> Vec<bool> {
        let last_ok = rest.iter().rposition(|w| w.center.is_ok());
        rest.iter()
            .enumerate()
            .map(|(k, w)| self.is_key(policy, w, Some(k) == last_ok))
            .collect()
    }
}

/// The live path's state: the previous frame's contracted samples, which
/// warm-start the next frame's initial skeleton.
#[derive(Debug, Default)]
pub struct LiveExtractor {
    warm: Option<(usize, Initial)>,
}

impl LiveExtractor {
    /// The live item of released frame `w`: its error, or its live skeleton
    /// (the spatio-temporal initial skeleton in the `initial` and
    /// `propagate` modes, the frame's own complete skeleton otherwise) with
    /// what the segment store needs of the frame.
    pub fn step(&mut self, config: &Config, w: &Windowed, key: bool) -> Live {
        let f = match &w.center {
            Err(e) => {
                return Live::Error(ErrorEvent {
                    frame: e.index,
                    source: e.source.clone(),
                    message: e.message.clone(),
                })
            }
            Ok(f) => f,
        };
        let skeleton = match config.mode {
            Mode::Initial | Mode::Propagate => {
                // The previous frame's samples, moved into this frame.
                let start = match (&self.warm, f.to_prev) {
                    (Some((k, last)), Some((prev, a))) if *k == prev => {
                        Some(last.warm_start(&a.transform))
                    }
                    _ => None,
                };
                let seed = config.seed ^ f.frame.index as u64;
                let mut out = initial_skeleton(w, start.as_ref(), &config.initial, seed);
                let skeleton = std::mem::take(&mut out.skeleton);
                self.warm = Some((f.frame.index, out));
                skeleton
            }
            Mode::Baseline | Mode::Independent => extract_one(&f.frame, config),
        };
        // Only propagation tracks skeletons onto the points.
        let cloud = match config.mode {
            Mode::Propagate => Cloud::new(&f.frame.points, &config.track),
            _ => Cloud::new(&[], &config.track),
        };
        Live::Frame(LiveFrame {
            index: f.frame.index,
            key,
            points: f.frame.points.len(),
            warnings: f.frame.warnings.clone(),
            skeleton,
            to_prev: f.to_prev.map(|(k, a)| (k, a.transform)),
            diag: f.diag,
            cloud: Arc::new(cloud),
        })
    }
}

/// The complete skeleton of key frame `frame` by the extractor
/// `config.key_extractor`; the seed (which only the contraction uses) is
/// `config.seed` mixed with the frame index.
pub fn key_skeleton(frame: &Frame, config: &Config) -> Skeleton {
    match config.key_extractor {
        KeyExtractor::Auto => crate::keyframe::keyframe_skeleton(&frame.points, &config.keyframe),
        KeyExtractor::SeenSolid => {
            crate::keyframe::keyframe_skeleton_seen(&frame.points, &config.keyframe)
        }
        KeyExtractor::LevelSets => {
            crate::keyframe::level_set_skeleton(&frame.points, &config.keyframe, &mut |_, _| {})
        }
        KeyExtractor::Contraction => crate::compare::contraction::contraction_skeleton(
            &frame.points,
            &config.contraction,
            config.seed ^ frame.index as u64,
        ),
    }
}

/// The skeleton of one frame by itself, with the per-frame extractor of
/// `config.mode` (`independent`, `initial` and `propagate` all mean the
/// key-frame skeleton here, `baseline` the baseline's). The random seed is
/// `config.seed` mixed with the frame index.
pub fn extract_one(frame: &Frame, config: &Config) -> Skeleton {
    match config.mode {
        Mode::Baseline => crate::compare::baseline::baseline_skeleton(
            &frame.points,
            &config.baseline,
            config.seed ^ frame.index as u64,
        ),
        Mode::Independent | Mode::Initial | Mode::Propagate => key_skeleton(frame, config),
    }
}
