//! Re-centring a skeleton on the surface it lies in: every chain node is
//! moved to the centre of the cross-section cut through it perpendicular
//! to its chain. What puts the level-set key skeleton on the medial axis,
//! and what keeps a propagated skeleton there frame after frame.

use crate::geometry::kdtree::PointTree;
use crate::geometry::neighbour_graph::NeighbourGraph;
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rayon::prelude::*;

/// Parameters of [`recentre`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecentreParams {
    /// How far a section may reach from its node, in multiples of the
    /// node's depth (default 3: a node well off the axis, or an oval
    /// section, still closes its ring).
    pub reach: f64,
    /// Only chain nodes whose index is a multiple of this are cut (default
    /// 1, every one; nodes are numbered along their chains, so 2 cuts every
    /// other node for half the time).
    pub stride: usize,
    /// Whether a section that runs out of its reach is cut again, twice as
    /// far (default true).
    pub retry: bool,
}

impl Default for RecentreParams {
    fn default() -> Self {
        RecentreParams {
            reach: 3.0,
            stride: 1,
            retry: true,
        }
    }
}

/// A sampled surface as [`recentre`] cuts it.
#[derive(Clone, Copy)]
pub struct CrossSections<'a> {
    /// The surface points (input units).
    pub points: &'a [Point],
    /// Their k-d tree.
    pub tree: &'a PointTree,
    /// Their neighbour graph (what tells a section's connected piece).
    pub graph: &'a NeighbourGraph,
    /// The frame's bounding-box diagonal.
    pub diag: f64,
}

impl CrossSections<'_> {
    /// Distance from `x` to the surface: to its third-nearest point, which
    /// one outlier does not shorten.
    pub fn depth(&self, x: &Point) -> f64 {
        self.tree.depth(x)
    }
}

/// Rounds of trimming in a cross-section's circle fit.
const TRIM: usize = 2;

/// Every chain node (degree 2) of `s` moved to the centre of the surface's
/// cross-section through it, perpendicular to the chain
/// ([`crate::geometry::sections::section`]), where that section is a closed piece
/// round the node; other nodes stay. Returns the moved skeleton (same
/// graph and ids) and, per node, whether it was centred.
///
/// A node's slab is `max(0.004 diag, 0.75 spacing)` thick either side and
/// reaches `p.reach depth + 3 spacing` from it (twice that if the piece runs
/// out: a node near one side of a scan's half ring); the section is taken
/// only if its circle fits (rms ≤ 0.2 radius + spacing), its centre is
/// about as deep as its radius, and the node lies inside it.
pub fn recentre(
    s: &Skeleton,
    surface: &CrossSections,
    p: &RecentreParams,
) -> (Skeleton, Vec<bool>) {
    let (points, tree, g, diag) = (surface.points, surface.tree, surface.graph, surface.diag);
    let adj = s.adjacency();
    let half = (0.004 * diag).max(0.75 * g.spacing);
    let moved: Vec<(Point, bool)> = (0..s.len())
        .into_par_iter()
        .map(|i| {
            let x = s.nodes[i];
            if adj[i].len() != 2 || i % p.stride.max(1) != 0 {
                return (x, false);
            }
            let t = s.nodes[adj[i][1]] - s.nodes[adj[i][0]];
            let Some(t) = t.try_normalize(1e-12) else {
                return (x, false);
            };
            // A node off the axis of a half ring (a scan's) is near one
            // side: if the section runs out of the first reach, a second,
            // twice as far.
            let depth = surface.depth(&x);
            let first = p.reach * depth + 3.0 * g.spacing;
            let tries = if p.retry { 2 } else { 1 };
            for reach in [first, 2.0 * first].into_iter().take(tries) {
                let slab = crate::geometry::sections::Slab {
                    through: x,
                    normal: t,
                    half_width: half,
                    reach,
                    depth,
                    trim_rounds: TRIM,
                };
                let Some(sec) = crate::geometry::sections::section(points, tree, g, &slab) else {
                    continue;
                };
                let round = sec.rms <= 0.2 * sec.radius + g.spacing;
                // The centre of a true section is as deep as its radius.
                let deep = (surface.depth(&sec.centre) - sec.radius).abs()
                    <= 0.3 * sec.radius + 2.0 * g.spacing;
                // The node must be inside the circle it is centred on.
                let within = (sec.centre - x).norm() <= sec.radius;
                if within && sec.radius < reach && round && deep {
                    return (sec.centre, true);
                }
            }
            (x, false)
        })
        .collect();
    let skeleton = Skeleton {
        nodes: moved.iter().map(|m| m.0).collect(),
        edges: s.edges.clone(),
        ids: s.ids.clone(),
    };
    (skeleton, moved.iter().map(|m| m.1).collect())
}
