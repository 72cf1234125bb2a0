//! All tunable parameters in one plain struct with documented defaults.
//!
//! Every length is a fraction of the frame's bounding-box diagonal, so the
//! same configuration gives the same skeleton whatever the input's units.

use crate::baseline::BaselineParams;
use crate::input::ReadLimits;

/// Which extractor `skelstream run` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// The per-frame baseline of [`crate::baseline`]: L1-median
    /// contraction, clustering, minimum spanning tree, spur pruning. No
    /// temporal coherence.
    Baseline,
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
            channel_capacity: 4,
        }
    }
}
