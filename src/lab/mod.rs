//! The laboratory: synthetic animated shapes with their rigs, ground truth
//! and the metrics that score skeletons against it.

pub mod eval;
pub mod gt;
pub mod synth;
#[cfg(test)]
pub(crate) mod test_shapes;
