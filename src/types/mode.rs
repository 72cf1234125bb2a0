//! Which extractor a run uses.

/// Which extractor `skelstream run` uses. (The variants' doc comments are
/// also the CLI's `--help` text, so they name modules in plain text, not
/// as doc links.)
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The per-frame baseline (module `compare::baseline`): L1-median
    /// contraction, clustering, minimum spanning tree, spur pruning. No
    /// temporal coherence.
    Baseline,
    /// The complete key-frame skeleton of every frame on its own (module
    /// `keyframe`) with one parameter set: the paper's per-frame
    /// comparison (its Figure 2, top row). No ids across frames.
    Independent,
    /// Spatio-temporal initial skeletons (module `initial`, eq. 2) for
    /// every frame, live as `forward` events; key frames get the complete
    /// key-frame skeleton beside the live path. `final` events (the initial
    /// skeleton, the key skeleton on key frames) follow when the next key
    /// frame or the end of the stream closes the segment.
    Initial,
    /// The paper's method (§5): the complete skeleton is propagated from
    /// frame to frame by registration onto each initial skeleton, written
    /// live as `forward` events; when the next key frame closes a segment,
    /// a backward pass from it revises the segment's frames into their
    /// `final` events.
    Propagate,
}

impl Mode {
    /// Whether the mode uses key frames (and the key extractor).
    pub fn uses_keys(self) -> bool {
        matches!(self, Mode::Initial | Mode::Propagate)
    }
}
