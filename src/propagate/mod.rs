//! Propagation of key skeletons through a segment (the paper's §5.5):
//! the segment store with its forward and backward passes, each branch
//! following its points, the key frame's radii, and tracking onto each
//! frame's points.

pub mod articulate;
pub mod backward;
pub mod combine;
pub mod inherit;
pub mod keys;
pub mod radius;
pub mod segment;
pub mod step;
pub mod track;
