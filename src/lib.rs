//! skelstream: temporally coherent curve skeletons from streams of animated
//! point-cloud frames.
//!
//! A stream of [`Frame`]s (unorganized point sets of a moving, deforming
//! object) goes in; one [`Skeleton`] per frame comes out as [`Event`]s.
//! The method is "registration based propagation" of key-frame skeletons.
//!
//! Lengths are in the input's units unless a doc comment says "fraction of
//! the diagonal": every scale-dependent parameter is relative to the
//! bounding-box diagonal of the frame.

pub mod compare;
pub mod config;
pub mod error;
pub mod geometry;
pub mod initial;
pub mod input;
pub mod keyframe;
pub mod lab;
pub mod median;
pub mod output;
pub mod propagate;
pub mod register;
pub mod stream;
pub mod types;
pub mod window;

pub use config::{Config, Mode};
pub use error::{Error, Result};
pub use lab::gt::GroundTruth;
pub use output::event::{Event, Stage};
pub use stream::Skeletonizer;
pub use types::{Frame, Point, Skeleton, Vector};
