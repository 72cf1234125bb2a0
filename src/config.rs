//! All tunable parameters in one plain struct with documented defaults.
//!
//! Every length is a fraction of the frame's bounding-box diagonal, so the
//! same configuration gives the same skeleton whatever the input's units.

use crate::compare::baseline::BaselineParams;
use crate::initial::InitialParams;
use crate::input::ReadLimits;
use crate::keyframe::L1Params;
use crate::propagate::track::TrackParams;
use crate::register::RegisterParams;
use crate::types::skeleton::Skeleton;
use crate::window::WindowParams;

pub use crate::types::Mode;

/// Which frames are key frames.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KeyPolicy {
    /// Every `every`-th frame (0, N, 2N, ...) is a key frame; 0 turns this
    /// off (default 30).
    pub every: usize,
    /// Frames named as key frames (`--keys 0,45,90`).
    pub explicit: Vec<usize>,
    /// Key skeletons supplied by the user (`--key-skeleton FRAME=FILE`):
    /// those frames are key frames and skip extraction.
    pub user: Vec<(usize, Skeleton)>,
}

impl KeyPolicy {
    /// Whether frame `index` is scheduled as a key frame (the last frame of
    /// the stream is one too, and a scheduled frame that cannot be read
    /// passes its role to the next readable one).
    pub fn scheduled(&self, index: usize) -> bool {
        (self.every > 0 && index.is_multiple_of(self.every))
            || self.explicit.contains(&index)
            || self.user.iter().any(|(k, _)| *k == index)
    }
}

/// Configuration of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Seed of every random choice (default 1). Same input and seed give
    /// the same output.
    pub seed: u64,
    /// Which extractor runs (default [`Mode::Propagate`]).
    pub mode: Mode,
    /// Input limits.
    pub limits: ReadLimits,
    /// The temporal window: radius `r` (frame `s` sees `s-r..s+r`, default
    /// 2) and the rigid pre-alignment.
    pub window: WindowParams,
    /// Key frames.
    pub keys: KeyPolicy,
    /// Parameters of the baseline extractor.
    pub baseline: BaselineParams,
    /// Parameters of the L1-medial skeleton (key frames, `independent`).
    pub l1: L1Params,
    /// Parameters of the spatio-temporal initial skeletons (as
    /// [`Config::initial_params`] applies them).
    pub initial: InitialParams,
    /// Also write the initial skeletons as `stage:"initial"` events
    /// (default false).
    pub emit_initial: bool,
    /// Registration and merging of the propagation.
    pub register: RegisterParams,
    /// Tracking of propagated skeletons onto each frame's points.
    pub track: TrackParams,
    /// Skip the backward pass (default false): final skeletons are the
    /// forward ones.
    pub forward_only: bool,
    /// Capacity of each channel between stages, in messages (default 4).
    pub channel_capacity: usize,
}

/// Most contraction steps of a warm-started initial skeleton in the
/// propagation ([`Config::initial_params`]). With 3 instead of 4,
/// `propagate_eval S 60 30 [--scan]` over 5 shapes × 4 seeds: clean final
/// recall 99.60 → 99.61% mean (min 98.3 → 98.4), scans 87.19 → 87.09%
/// (single sequences move by up to ±3 points either way, as they do for
/// any change of rounding); `skelstream run`, 150 walker frames of 20k
/// points, four runs of each taken in turn: 24.9–27.1 → 26.8–28.5
/// frames/s (26.1 → 27.6 mean; this machine's speed drifts by 15% from
/// run to run).
pub const PROPAGATION_WARM_ITERATIONS: usize = 3;

impl Config {
    /// The initial extractor's parameters for this run's mode: `initial`
    /// as it is, except that the propagation traces without hysteresis,
    /// without the displacement field and without adopted branches
    /// (`hysteresis`, `flow` and `adopt_every` 0).
    /// The merge (eq. 9) weighs each frame's own evidence against the
    /// propagated skeleton, which carries the past already; tracing
    /// biased towards the previous frame's branches made the final
    /// skeletons slightly worse (`propagate_eval`, 5 shapes × 2 seeds:
    /// clean recall 99.75 → 99.54% mean, scans' topo_flips max 18.6 →
    /// 25.4%), and so did the field (clean recall 99.78 → 99.53% mean, min
    /// 99.6 → 98.3; it also costs the live path ~4 ms a frame), while both
    /// make `--mode initial`'s skeletons much steadier. And its warm-started
    /// frames take at most [`PROPAGATION_WARM_ITERATIONS`] steps (3, not 4):
    /// the initial extractor had become the live path's slowest stage, and
    /// the fourth step does not show in the final skeletons. Nor does it
    /// take in cold-start branches (`adopt_every` 0): every third frame,
    /// scans' final recall 88.26 → 87.23 % mean and precision 1.39 →
    /// 1.44 % (5 shapes × 2 seeds), at a cold contraction's cost on the
    /// live path.
    pub fn initial_params(&self) -> InitialParams {
        match self.mode {
            Mode::Propagate => InitialParams {
                hysteresis: 0.0,
                flow: 0.0,
                adopt_every: 0,
                warm_iterations: self
                    .initial
                    .warm_iterations
                    .min(PROPAGATION_WARM_ITERATIONS),
                ..self.initial
            },
            _ => self.initial,
        }
    }
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 1,
            mode: Mode::Propagate,
            limits: ReadLimits::default(),
            window: WindowParams::default(),
            keys: KeyPolicy {
                every: 30,
                ..KeyPolicy::default()
            },
            baseline: BaselineParams::default(),
            l1: L1Params::default(),
            initial: InitialParams::default(),
            emit_initial: false,
            register: RegisterParams::default(),
            track: TrackParams::default(),
            forward_only: false,
            channel_capacity: 4,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_propagation_traces_without_hysteresis_and_flow_in_fewer_steps() {
        let mut c = Config::default();
        assert!(c.initial.hysteresis > 0.0 && c.initial.flow > 0.0);
        assert_eq!(c.mode, Mode::Propagate);
        assert_eq!(c.initial_params().hysteresis, 0.0);
        assert_eq!(c.initial_params().flow, 0.0);
        assert!(c.initial.warm_iterations > PROPAGATION_WARM_ITERATIONS);
        assert_eq!(
            c.initial_params().warm_iterations,
            PROPAGATION_WARM_ITERATIONS
        );
        c.mode = Mode::Initial;
        assert_eq!(c.initial_params(), c.initial);
    }
}
