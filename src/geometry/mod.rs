//! Geometry the stages share: neighbour queries, rigid alignment, graph
//! operations on skeletons, shortest paths, and the sampled surface with
//! its patches, neighbour graph, level sets, cross-sections and circle
//! fits, and the voxel grid; the direction a set of points varies least
//! in (a plane's normal).

pub mod circle;
pub mod dijkstra;
pub mod graph_ops;
pub mod icp;
pub mod kdtree;
pub mod level_sets;
pub mod limb_end;
pub mod neighbour_graph;
pub mod sections;
pub mod surface;
pub mod voxels;

use crate::types::{Point, Vector};

/// The unit direction `points` (at least three) vary least in: the
/// eigenvector of the smallest eigenvalue of their scatter.
pub fn least_varying(points: &[Point]) -> Option<Vector> {
    if points.len() < 3 {
        return None;
    }
    let mean = points.iter().map(|p| p.coords).sum::<Vector>() / points.len() as f64;
    let mut c = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = p.coords - mean;
        c.ger(1.0, &d, &d, 1.0);
    }
    let eig = nalgebra::SymmetricEigen::new(c);
    let k = eig.eigenvalues.imin();
    Some(eig.eigenvectors.column(k).into_owned())
}
