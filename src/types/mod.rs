//! The domain types: points, frames and skeletons.

pub mod frame;
pub mod mode;
pub mod skeleton;

pub use frame::Frame;
pub use mode::Mode;
pub use skeleton::Skeleton;

/// A point in 3D space, in the input's units.
pub type Point = nalgebra::Point3<f64>;
/// A 3D vector.
pub type Vector = nalgebra::Vector3<f64>;
