//! Drivers of the stage graph: the synchronous [`Skeletonizer`] and the
//! threaded one of `skelstream run` ([`threads`]), over the same stage
//! functions ([`stages`]); the threaded driver's statistics and progress.

pub mod progress;
pub mod skeletonizer;
pub mod stages;
pub mod stats;
pub mod threads;

pub use skeletonizer::Skeletonizer;
