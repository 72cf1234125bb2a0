//! All tunable parameters in one plain struct with documented defaults.
//!
//! Every length is a fraction of the frame's bounding-box diagonal, so the
//! same configuration gives the same skeleton whatever the input's units.

use crate::baseline::BaselineParams;
use crate::input::ReadLimits;
use crate::l1_medial::L1Params;

/// Which extractor `skelstream run` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// The per-frame baseline of [`crate::baseline`]: L1-median
    /// contraction, clustering, minimum spanning tree, spur pruning. No
    /// temporal coherence.
    Baseline,
    /// The complete L1-medial skeleton of every frame on its own
    /// ([`crate::l1_medial`], Huang et al. 2013) with one parameter set: the
    /// paper's per-frame comparison (its Figure 2, top row).
    Independent,
}

/// Configuration of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Seed of every random choice (default 1). Same input and seed give
    /// the same output.
    pub seed: u64,
    /// Temporal window radius `r`: frame `s` sees frames `s-r..s+r`
    /// (default 2).
    pub window_radius: usize,
    /// Which extractor runs (default [`Mode::Baseline`]).
    pub mode: Mode,
    /// Input limits.
    pub limits: ReadLimits,
    /// Parameters of the baseline extractor.
    pub baseline: BaselineParams,
    /// Parameters of the L1-medial skeleton (key frames, `independent`).
    pub l1: L1Params,
    /// Capacity of each channel between stages, in messages (default 4).
    pub channel_capacity: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 1,
            window_radius: 2,
            mode: Mode::Baseline,
            limits: ReadLimits::default(),
            baseline: BaselineParams::default(),
            l1: L1Params::default(),
            channel_capacity: 4,
        }
    }
}
