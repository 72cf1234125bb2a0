//! skelstream: temporally coherent curve skeletons from streams of animated
//! point-cloud frames.
//!
//! A stream of [`Frame`]s (unorganized point sets of a moving, deforming
//! object) goes in; one [`Skeleton`] per frame comes out as [`event::Event`]s.
//! The method is "registration based propagation" of key-frame skeletons
//! (see `README.md` and DESIGN.md).
//!
//! Lengths are in the input's units unless a doc comment says "fraction of
//! the diagonal": every scale-dependent parameter is relative to the
//! bounding-box diagonal of the frame.

pub mod articulate;
pub mod baseline;
pub mod branch;
pub mod bridge;
pub mod cli;
pub mod config;
pub mod correspond;
pub mod deform;
pub mod eval;
pub mod event;
pub mod frame;
pub mod geodesic;
pub mod graph;
pub mod gt;
pub mod icp;
pub mod initial;
pub mod input;
pub mod l1_medial;
pub mod l1_median;
pub mod merge;
pub mod merger;
pub mod neighbors;
pub mod output;
pub mod pipeline;
pub mod progress;
pub mod radius;
pub mod recentre;
pub mod register;
pub mod render;
pub mod shortest_path;
pub mod skeleton;
pub mod sparse;
pub mod stats;
pub mod synth;
#[cfg(test)]
mod test_shapes;
pub mod tps;
pub mod track;
pub mod window;

/// A point in 3D space, in the input's units.
pub type Point = nalgebra::Point3<f64>;
/// A 3D vector.
pub type Vector = nalgebra::Vector3<f64>;

pub use event::{Event, Stage};
pub use frame::Frame;
pub use gt::GroundTruth;
pub use skeleton::Skeleton;
