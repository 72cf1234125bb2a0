//! What a run writes: events, skeleton files, pictures and the live view.

pub mod event;
pub mod files;
pub mod glyphs;
pub mod live;
pub mod render;
