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
    /// A node whose section's radius is more than this many times the
    /// median radius of the sections of the chain nodes within
    /// [`OUTLIER_HOPS`] of it keeps its place (default 0: no such test).
    /// A part's thickness changes slowly along it; a section far wider
    /// than its neighbours' is a circle fitted to a nearly flat piece (the
    /// side of a thick torso a single-view scan sees), and its centre lies
    /// far behind the surface. Beyond the paper.
    pub radius_outlier: f64,
}

impl Default for RecentreParams {
    fn default() -> Self {
        RecentreParams {
            reach: 3.0,
            stride: 1,
            retry: true,
            radius_outlier: 0.0,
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

/// Hops along the skeleton within which
/// [`RecentreParams::radius_outlier`] compares a section's radius with
/// its neighbours': a few node spacings, along which a part's thickness
/// hardly changes.
pub const OUTLIER_HOPS: usize = 3;

/// Fewest neighbours with a section that
/// [`RecentreParams::radius_outlier`] compares a section with.
pub const OUTLIER_NEIGHBOURS: usize = 2;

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
/// about as deep as its radius, and the node lies inside it; with
/// `p.radius_outlier`, not where its radius stands out from its
/// neighbours' ([`radius_outliers`]).
pub fn recentre(
    s: &Skeleton,
    surface: &CrossSections,
    p: &RecentreParams,
) -> (Skeleton, Vec<bool>) {
    let (points, tree, g, diag) = (surface.points, surface.tree, surface.graph, surface.diag);
    let adj = s.adjacency();
    let half = (0.004 * diag).max(0.75 * g.spacing);
    let moved: Vec<(Point, Option<f64>)> = (0..s.len())
        .into_par_iter()
        .map(|i| {
            let x = s.nodes[i];
            if adj[i].len() != 2 || i % p.stride.max(1) != 0 {
                return (x, None);
            }
            let t = s.nodes[adj[i][1]] - s.nodes[adj[i][0]];
            let Some(t) = t.try_normalize(1e-12) else {
                return (x, None);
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
                    return (sec.centre, Some(sec.radius));
                }
            }
            (x, None)
        })
        .collect();
    let radius: Vec<Option<f64>> = moved.iter().map(|m| m.1).collect();
    let outlier = if p.radius_outlier > 0.0 {
        radius_outliers(&radius, &adj, p.radius_outlier)
    } else {
        vec![false; s.len()]
    };
    let centred: Vec<bool> = (0..s.len())
        .map(|i| radius[i].is_some() && !outlier[i])
        .collect();
    let skeleton = Skeleton {
        nodes: (0..s.len())
            .map(|i| if centred[i] { moved[i].0 } else { s.nodes[i] })
            .collect(),
        edges: s.edges.clone(),
        ids: s.ids.clone(),
    };
    (skeleton, centred)
}

/// Per node of the graph `adj`, whether its section's radius (`radius`,
/// `None` for a node without a section) is more than `ratio` times the
/// median radius of the sections of the nodes within [`OUTLIER_HOPS`]
/// hops of it, where there are at least [`OUTLIER_NEIGHBOURS`] of them.
pub fn radius_outliers(radius: &[Option<f64>], adj: &[Vec<usize>], ratio: f64) -> Vec<bool> {
    (0..radius.len())
        .map(|i| {
            let Some(r) = radius[i] else {
                return false;
            };
            let mut reached = vec![i];
            let mut frontier = vec![i];
            let mut near: Vec<f64> = Vec::new();
            for _ in 0..OUTLIER_HOPS {
                let mut next = Vec::new();
                for &u in &frontier {
                    for &v in &adj[u] {
                        if !reached.contains(&v) {
                            reached.push(v);
                            next.push(v);
                            near.extend(radius[v]);
                        }
                    }
                }
                frontier = next;
            }
            if near.len() < OUTLIER_NEIGHBOURS {
                return false;
            }
            near.sort_by(f64::total_cmp);
            r > ratio * near[near.len() / 2]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of nine nodes: the node whose section is three times as wide
    /// as its neighbours' stands out, one less than twice as wide does not,
    /// and neither does a node with too few neighbours that have sections.
    #[test]
    fn a_section_far_wider_than_its_neighbours_stands_out() {
        let adj: Vec<Vec<usize>> = (0..9)
            .map(|i: usize| {
                [i.checked_sub(1), (i < 8).then_some(i + 1)]
                    .into_iter()
                    .flatten()
                    .collect()
            })
            .collect();
        let mut radius = vec![Some(1.0); 9];
        radius[4] = Some(3.0);
        radius[1] = Some(1.9);
        let out = radius_outliers(&radius, &adj, 2.0);
        assert_eq!(
            out,
            vec![false, false, false, false, true, false, false, false, false]
        );
        // Without sections round it, a wide one is not judged.
        let lonely: Vec<Option<f64>> = (0..9).map(|i| (i == 4).then_some(3.0)).collect();
        assert!(radius_outliers(&lonely, &adj, 2.0).iter().all(|&o| !o));
    }
}
