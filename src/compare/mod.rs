//! Extractors kept as points of comparison, not used by the propagation.

pub mod baseline;
pub mod contraction;
