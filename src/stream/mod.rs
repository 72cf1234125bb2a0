//! Drivers of the stage graph: the threaded one of `skelstream run`, its
//! per-stage statistics and its progress display.

pub mod progress;
pub mod stats;
pub mod threads;
