//! Geometry the stages share: neighbour queries, rigid alignment, graph
//! operations on skeletons, shortest paths, and the sampled surface with
//! its patches, level sets and cross-sections.

pub mod dijkstra;
pub mod graph_ops;
pub mod icp;
pub mod kdtree;
pub mod surface;
