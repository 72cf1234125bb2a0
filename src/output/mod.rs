//! What a run writes: events, skeleton files and pictures.

pub mod event;
pub mod files;
pub mod glyphs;
pub mod render;
