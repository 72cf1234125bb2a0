//! # skelstream
//!
//! Temporally coherent curve skeletons from streams of animated point-cloud
//! frames: a moving, deforming body (a scanned person or animal) goes in as
//! one unorganized point set a frame; one skeleton graph a frame comes out,
//! with the same topology from frame to frame and node ids that follow the
//! body.
//!
//! The method is "registration based propagation" of key-frame skeletons:
//! a few key frames get a complete skeleton; every frame gets an incomplete
//! initial skeleton from a spatio-temporal L1 median over its neighbours in
//! time; the complete skeleton is registered onto each initial skeleton and
//! merged with it, frame after frame; when the next key frame closes a
//! segment, a backward pass revises the segment.
//!
//! ## Using it
//!
//! [`Skeletonizer`] takes frames one at a time and returns the events they
//! release: each frame's live `forward` skeleton soon after it, and its
//! `final` skeleton when its segment closes.
//!
//! ```
//! use skelstream::lab::synth::{Shape, Synth, SynthOptions};
//! use skelstream::{Config, Event, Frame, Skeletonizer, Stage};
//!
//! // Twelve frames of a synthetic walking figure, made in memory.
//! let opts = SynthOptions { frames: 12, points: 4000, ..Default::default() };
//! let walker = Synth::new(Shape::Walker, &opts);
//! let mut config = Config::default();
//! config.keys.every = 6; // key frames 0, 6 and the last one
//! let mut skel = Skeletonizer::new(config);
//! let mut events = Vec::new();
//! for t in 0..opts.frames {
//!     events.extend(skel.push(Frame::new(t, "memory", walker.frame_points(t))));
//! }
//! events.extend(skel.finish());
//!
//! let finals: Vec<_> = events
//!     .iter()
//!     .filter_map(|e| match e {
//!         Event::Skeleton(s) if s.stage == Stage::Final => Some(s.skeleton()),
//!         _ => None,
//!     })
//!     .collect();
//! // One final skeleton a frame, each one connected graph.
//! assert_eq!(finals.len(), 12);
//! assert!(finals.iter().all(|s| s.topology().components == 1));
//! // The ids follow the body: most of frame 1's ids are still there in 11.
//! let first: std::collections::HashSet<_> = finals[1].ids.iter().collect();
//! let kept = finals[11].ids.iter().filter(|i| first.contains(i)).count();
//! assert!(kept * 2 > finals[11].len());
//! ```
//!
//! [`stream::threads::run`] runs the same stages on threads joined by
//! bounded channels, reading from a [`input::FrameReader`] and writing
//! NDJSON; it is what `skelstream run` does, and gives the same events.
//! [`Config`] is the one configuration: [`Config::for_mode`] gives each
//! mode's preset, [`Config::set`] any setting by its dotted path.
//!
//! ## The stage graph
//!
//! ```text
//! input ─frames─▶ window ─┬─▶ initial (every frame) ─────────▶ propagate ─forward─▶ output
//!                         └─▶ keyframe (key frames only) ─────┘    │
//!                                                                  └─ segment closed: backward pass ─final─▶ output
//! ```
//!
//! | module | computes |
//! | --- | --- |
//! | [`input`] | frames from PLY, XYZ, OBJ, OFF files, folders and streams; bad input as errors |
//! | [`window`] | the sliding window of `2r + 1` frames, each rigidly aligned to the one before |
//! | [`initial`] | spatio-temporal initial skeletons (the paper's eq. 2) |
//! | [`keyframe`] | complete key-frame skeletons (level sets, centred on cross-sections) |
//! | [`register`] | one registration: correspondences, local and global TPS, embedded deformation, the eq. 9 merge |
//! | [`propagate`] | segments: the forward pass, key reconciliation, the backward pass, tracking |
//! | [`stream`] | the two drivers ([`Skeletonizer`], [`stream::threads`]) over [`stream::stages`] |
//! | [`output`] | events, skeleton files, pictures, the live view (a local web page fed by Server-Sent Events) |
//!
//! Beside them: [`types`] (points, frames, skeletons), [`geometry`] (k-d
//! tree, rigid alignment, graph operations, shortest paths, surface
//! sections), [`median`] (the L1 median and branch tracing), [`config`],
//! [`error`], [`lab`] (synthetic shapes with their rigs, ground truth,
//! metrics) and [`compare`] (extractors kept for comparison).
//!
//! ## Units
//!
//! Lengths are in the input's units unless a doc comment says "fraction of
//! the diagonal": every scale-dependent parameter is relative to the
//! bounding-box diagonal of the frame, so a scaled input gives the scaled
//! skeleton.
#![warn(missing_docs)]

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
