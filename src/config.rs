//! The one configuration of a run: every setting that changes the output,
//! gathered from the stages that own them.
//!
//! Each stage states its defaults once, in its own `*Params`'
//! `Default`; [`Config::default`] gathers them for the default mode, and
//! [`Config::for_mode`] is the explicit preset of each other mode. Every
//! length is a fraction of the frame's bounding-box diagonal, so the same
//! configuration gives the same skeleton whatever the input's units.

use crate::compare::baseline::BaselineParams;
use crate::compare::contraction::ContractionParams;
use crate::initial::InitialParams;
use crate::input::ReadLimits;
use crate::keyframe::KeyframeParams;
use crate::propagate::segment::{PropagateParams, SegmentParams};
use crate::propagate::track::TrackParams;
use crate::register::RegisterParams;
use crate::types::Skeleton;
use crate::window::WindowParams;

pub use crate::types::Mode;

/// Key frames every this many frames by default: a segment of about a
/// second at 30 frames/s, short enough that the propagation does not
/// drift far from its key skeletons.
pub const KEY_EVERY: usize = 30;

/// Which extractor gives the key frames' complete skeletons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeyExtractor {
    /// The solid's medial tree where the surface closes round a body, the
    /// level sets where it does not ([`crate::keyframe::keyframe_skeleton`]).
    Auto,
    /// As `Auto`, but a frame whose surface does not close gets the
    /// skeleton of the solid behind its visible side, a single-view scan's
    /// body under the round-body prior
    /// ([`crate::keyframe::keyframe_skeleton_seen`]). Experimental: on
    /// the real scans it runs inside the body where the level sets tangle,
    /// but it recalls less of what the scan shows.
    SeenSolid,
    /// Level sets of the distance along the surface, centred on
    /// cross-sections, for every frame
    /// ([`crate::keyframe::level_set_skeleton`]).
    LevelSets,
    /// Huang et al.'s L1-medial contraction, the paper's
    /// ([`crate::compare::contraction`]), for comparison.
    Contraction,
}

/// Which frames are key frames.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyPolicy {
    /// Every `every`-th frame (0, N, 2N, ...) is a key frame; 0 turns this
    /// off.
    pub every: usize,
    /// Frames named as key frames (`--keys 0,45,90`).
    pub explicit: Vec<usize>,
    /// Key skeletons supplied by the user (`--key-skeleton FRAME=FILE`):
    /// those frames are key frames and skip extraction. Not part of the
    /// configuration's JSON ([`Config::to_json`]).
    #[serde(skip)]
    pub user: Vec<(usize, Skeleton)>,
}

impl Default for KeyPolicy {
    fn default() -> Self {
        KeyPolicy {
            every: KEY_EVERY,
            explicit: Vec::new(),
            user: Vec::new(),
        }
    }
}

impl KeyPolicy {
    /// Whether frame `index` is scheduled as a key frame (the last frame of
    /// the stream is one too, and a scheduled frame that cannot be read
    /// passes its role to the next readable one).
    pub fn scheduled(&self, index: usize) -> bool {
        (self.every > 0 && index.is_multiple_of(self.every))
            || self.explicit.contains(&index)
            || self.is_user(index)
    }

    /// Whether the user supplied frame `index`'s key skeleton.
    pub fn is_user(&self, index: usize) -> bool {
        self.user.iter().any(|(k, _)| *k == index)
    }
}

/// Configuration of a run. Every field can be read and set by its dotted
/// path ([`Config::set`], `skelstream run --set PATH=VALUE`), and
/// `skelstream config` prints the whole of it as JSON.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Seed of every random choice. Same input and seed give the same
    /// output.
    pub seed: u64,
    /// Which extractor runs ([`Mode`]).
    pub mode: Mode,
    /// Input limits.
    pub limits: ReadLimits,
    /// The temporal window: radius `r` (frame `s` sees `s-r..s+r`) and the
    /// rigid pre-alignment.
    pub window: WindowParams,
    /// Key frames.
    pub keys: KeyPolicy,
    /// Which extractor gives key skeletons (default [`KeyExtractor::Auto`]).
    pub key_extractor: KeyExtractor,
    /// The key-frame skeleton (key frames, `--mode independent`).
    pub keyframe: KeyframeParams,
    /// The legacy contraction, with [`KeyExtractor::Contraction`].
    pub contraction: ContractionParams,
    /// The spatio-temporal initial skeletons.
    pub initial: InitialParams,
    /// Registration and merging of the propagation.
    pub register: RegisterParams,
    /// Tracking of propagated skeletons onto each frame's points.
    pub track: TrackParams,
    /// The propagation's own settings: key reconciliation, the backward
    /// pass's combine, smoothing of what is written.
    pub propagate: PropagateParams,
    /// The baseline extractor (`--mode baseline`).
    pub baseline: BaselineParams,
    /// Also write the initial skeletons as `stage:"initial"` events.
    pub emit_initial: bool,
    /// Skip the backward pass: final skeletons are the forward ones.
    pub forward_only: bool,
    /// Capacity of each channel between the threaded driver's stages, in
    /// messages (does not change the output).
    pub channel_capacity: usize,
}

impl Default for Config {
    /// [`Config::for_mode`]`(Mode::Propagate)`.
    fn default() -> Self {
        Config::for_mode(Mode::Propagate)
    }
}

impl Config {
    /// The preset of `mode`: every stage's defaults, and for
    /// [`Mode::Initial`], whose output is the initial skeletons themselves,
    /// [`InitialParams::steady`] (tracing hysteresis, the displacement
    /// field and adoption, which steady those skeletons but made the
    /// propagated ones slightly worse).
    pub fn for_mode(mode: Mode) -> Self {
        Config {
            seed: 1,
            mode,
            limits: ReadLimits::default(),
            window: WindowParams::default(),
            keys: KeyPolicy::default(),
            key_extractor: KeyExtractor::Auto,
            keyframe: KeyframeParams::default(),
            contraction: ContractionParams::default(),
            initial: match mode {
                Mode::Initial => InitialParams::steady(),
                _ => InitialParams::default(),
            },
            register: RegisterParams::default(),
            track: TrackParams::default(),
            propagate: PropagateParams::default(),
            baseline: BaselineParams::default(),
            emit_initial: false,
            forward_only: false,
            channel_capacity: 4,
        }
    }

    /// The configuration as pretty JSON: every setting under its path,
    /// with the values this configuration has (the user's key skeletons
    /// left out).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Sets the setting at dotted `path` (as [`Self::to_json`] names it,
    /// e.g. `keyframe.band` or `propagate.articulate`) to `value`, given as
    /// JSON (`0.03`, `true`, `null`, `"level_sets"`; a bare word is taken
    /// as a string). Fails, leaving the configuration as it was, on a path
    /// that names no setting or a value of the wrong type.
    pub fn set(&mut self, path: &str, value: &str) -> crate::Result<()> {
        let what = || format!("setting {path}");
        let mut tree = serde_json::to_value(&*self).map_err(|e| crate::Error::format(what(), e))?;
        let mut slot = &mut tree;
        for part in path.split('.') {
            slot = slot
                .as_object_mut()
                .and_then(|o| o.get_mut(part))
                .ok_or_else(|| crate::Error::format(what(), "no such setting"))?;
        }
        *slot = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        let mut next: Config =
            serde_json::from_value(tree).map_err(|e| crate::Error::format(what(), e))?;
        next.keys.user = std::mem::take(&mut self.keys.user);
        *self = next;
        Ok(())
    }

    /// Applies `PATH=VALUE` settings in order ([`Self::set`]).
    pub fn set_all<'a>(
        &mut self,
        settings: impl IntoIterator<Item = &'a str>,
    ) -> crate::Result<()> {
        for s in settings {
            let (path, value) = s
                .split_once('=')
                .ok_or_else(|| crate::Error::format(s, "expected PATH=VALUE"))?;
            self.set(path.trim(), value.trim())?;
        }
        Ok(())
    }

    /// What the segment store needs of this configuration.
    pub fn segment_params(&self) -> SegmentParams {
        SegmentParams {
            mode: self.mode,
            emit_initial: self.emit_initial,
            forward_only: self.forward_only,
            seed: self.seed,
            register: self.register,
            track: self.track,
            propagate: self.propagate,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_initial_mode_steadies_its_initial_skeletons() {
        let propagate = Config::default();
        assert_eq!(propagate.mode, Mode::Propagate);
        assert_eq!(propagate.initial, InitialParams::default());
        assert_eq!(propagate.initial.hysteresis, 0.0);
        assert_eq!(propagate.initial.flow, 0.0);
        assert_eq!(propagate.initial.adopt_every, 0);
        let initial = Config::for_mode(Mode::Initial);
        assert!(initial.initial.hysteresis > 0.0 && initial.initial.flow > 0.0);
        assert!(initial.initial.adopt_every > 0);
        assert!(initial.initial.warm_iterations > propagate.initial.warm_iterations);
        // Everything else is the same preset.
        assert_eq!(
            Config {
                initial: propagate.initial,
                mode: Mode::Propagate,
                ..initial
            },
            propagate
        );
    }

    #[test]
    fn settings_are_set_by_their_paths_and_checked() {
        let mut c = Config::default();
        c.set("keyframe.band", "0.05").unwrap();
        assert_eq!(c.keyframe.band, 0.05);
        c.set("propagate.articulate", "null").unwrap();
        assert_eq!(c.propagate.articulate, None);
        c.set("mode", "initial").unwrap();
        assert_eq!(c.mode, Mode::Initial);
        let before = c.clone();
        assert!(c.set("keyframe.no_such_thing", "1").is_err());
        assert!(c.set("keyframe.band", "wide").is_err());
        assert!(c.set_all(["seed"]).is_err());
        assert_eq!(c, before);
        // The JSON names every setting, and reads back as the same
        // configuration.
        let back: Config = serde_json::from_str(&c.to_json()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn key_frames_every_thirty_frames_and_user_keys() {
        let mut k = KeyPolicy::default();
        assert!(k.scheduled(0) && k.scheduled(KEY_EVERY) && !k.scheduled(1));
        k.user.push((7, Skeleton::default()));
        assert!(k.scheduled(7) && k.is_user(7) && !k.is_user(0));
    }
}
