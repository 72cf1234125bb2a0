//! Geometry the stages share: neighbour queries, rigid alignment, graph
//! operations on skeletons, shortest paths, and the sampled surface with
//! its patches, neighbour graph, level sets, cross-sections and circle
//! fits, and the voxel grid.

pub mod circle;
pub mod dijkstra;
pub mod graph_ops;
pub mod icp;
pub mod kdtree;
pub mod level_sets;
pub mod neighbour_graph;
pub mod sections;
pub mod surface;
pub mod voxels;
