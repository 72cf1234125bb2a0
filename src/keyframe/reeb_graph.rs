//! The level sets of the distance along a frame's surface and the graph of
//! their pieces: a discrete Reeb graph of the surface, the raw key-frame
//! skeleton before its clean-up.

use crate::geometry::kdtree::PointTree;
use crate::geometry::level_sets::LevelSets;
use crate::geometry::neighbour_graph::NeighbourGraph;
use crate::keyframe::KeyframeParams;
use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// The input as the level-set skeleton sees it: its points, their k-d
/// tree and [`NeighbourGraph`], and the level sets of the distance along
/// the surface with the centroid of every piece.
pub(crate) struct Surface<'a> {
    pub(crate) points: &'a [Point],
    pub(crate) diag: f64,
    pub(crate) tree: &'a PointTree,
    pub(crate) graph: &'a NeighbourGraph,
    pub(crate) sets: LevelSets,
    pub(crate) centroids: Vec<Point>,
}

impl<'a> Surface<'a> {
    /// On each connected piece of the [`NeighbourGraph`] with at least
    /// `p.min_piece` of the points, the distance along the surface from a
    /// far point (the far end of a double sweep), binned into bands
    /// `p.band` wide ([`LevelSets`]).
    /// `tree` and `g` are those of `points`, `g` with `p.neighbours` and
    /// `p.link` ([`NeighbourGraph::new`]).
    pub(crate) fn new(
        points: &'a [Point],
        tree: &'a PointTree,
        g: &'a NeighbourGraph,
        p: &KeyframeParams,
    ) -> Self {
        let diag = crate::types::frame::diagonal(points);
        let (label, count) = g.components();
        let mut size = vec![0usize; count];
        for &l in &label {
            size[l] += 1;
        }
        let min_size = ((p.min_piece * points.len() as f64).ceil() as usize).max(p.neighbours + 1);
        let kept: Vec<bool> = size.iter().map(|&s| s >= min_size).collect();
        // Double sweep per piece: from its first point to the farthest
        // point, then from that point.
        let mut first = vec![usize::MAX; count];
        for (i, &l) in label.iter().enumerate() {
            if kept[l] && first[l] == usize::MAX {
                first[l] = i;
            }
        }
        let starts: Vec<usize> = first.iter().copied().filter(|&i| i != usize::MAX).collect();
        let d0 = g.distances(&starts);
        let mut far = vec![usize::MAX; count];
        for (i, &l) in label.iter().enumerate() {
            if kept[l] && (far[l] == usize::MAX || d0[i] > d0[far[l]]) {
                far[l] = i;
            }
        }
        let sources: Vec<usize> = far.iter().copied().filter(|&i| i != usize::MAX).collect();
        let f = g.distances(&sources);
        let sets = LevelSets::new(g, &f, p.band * diag);
        let centroids: Vec<Point> = sets
            .members
            .iter()
            .map(|m| {
                let s: crate::types::Vector = m.iter().map(|&i| points[i].coords).sum();
                Point::from(s / m.len() as f64)
            })
            .collect();
        Surface {
            points,
            diag,
            tree,
            graph: g,
            sets,
            centroids,
        }
    }

    /// The surface as [`crate::keyframe::recentre::recentre`] cuts it.
    pub(crate) fn cross_sections(&self) -> crate::keyframe::recentre::CrossSections<'_> {
        crate::keyframe::recentre::CrossSections {
            points: self.points,
            tree: self.tree,
            graph: self.graph,
            diag: self.diag,
        }
    }

    /// How deep `x` is: its distance to the third nearest input point, not
    /// the nearest, so that a stray outlier inside a part (a scan's) does
    /// not make it shallow.
    pub(crate) fn depth(&self, x: &Point) -> f64 {
        self.tree.depth(x)
    }

    /// Whether `x`, near the surface, lies on its outer side: beyond its
    /// nearest input point `q` as seen from the centroid of `q`'s level-set
    /// piece (the middle of the ring round the part `q` is on).
    pub(crate) fn beyond(&self, x: &Point) -> bool {
        let Some((q, _)) = self.tree.nearest(x) else {
            return false;
        };
        let node = self.sets.node_of[q];
        if node == u32::MAX {
            return false;
        }
        let at = self.points[q];
        (x - at).dot(&(at - self.centroids[node as usize])) > 0.0
    }

    /// Whether the segment `a`–`b` leaves the shape: a point along it near
    /// the surface (closer than half the smaller depth of the ends) lies on
    /// the surface's outer side ([`Self::beyond`]).
    pub(crate) fn leaves(&self, a: &Point, b: &Point) -> bool {
        let floor = 0.5 * self.depth(a).min(self.depth(b));
        let step = (0.5 * self.graph.spacing).max(1e-12);
        let steps = (((b - a).norm() / step).ceil() as usize).clamp(1, 256);
        (1..steps).any(|k| {
            let x = a + (b - a) * (k as f64 / steps as f64);
            self.depth(&x) < floor && self.beyond(&x)
        })
    }

    /// The level-set graph: every connected piece of a band is a node at
    /// its centroid, linked to the pieces it touches; then the minimum
    /// spanning forest with the loops that go round holes, and the pieces
    /// of the surface joined by their shortest links.
    pub(crate) fn level_set_graph(&self, p: &KeyframeParams) -> Skeleton {
        let raw = Skeleton::new(self.centroids.clone(), self.sets.edges.clone());
        let eps = self.graph.spacing.max(1e-9 * self.diag);
        // A cycle of level-set pieces goes round a hole when any of its
        // probes lies in the opening it spans (the solid's loops ask for
        // more: its tips end against a slit too).
        let hole = |cycle: &[usize]| {
            let pts: Vec<Point> = cycle.iter().map(|&i| raw.nodes[i]).collect();
            crate::keyframe::bridge::hole_probes(&pts, self.tree, eps, 0.3 * self.diag) >= 1
        };
        // Strong contacts first: where two parts merely touch, the cycle
        // they make is cut at the touch.
        let cost = |k: usize| -(self.sets.contact[k] as f64);
        let s = crate::geometry::graph_ops::spanning_forest_with_loops(
            &raw,
            &cost,
            p.min_cycle * self.diag,
            &hole,
        );
        let s = self.through_contacts(&s);
        crate::keyframe::bridge::join_pieces(&s)
    }

    /// Every link of `s` between two touching level-set pieces broken at
    /// their contact: the mean of the ends of the graph links that cross
    /// the boundary between them. Between two rings of a tube that is on the
    /// axis anyway; between a limb's first ring and the large piece where
    /// it forks from a body it is the limb's root, so the link follows the
    /// limb into the body instead of cutting across from the body's middle.
    pub(crate) fn through_contacts(&self, s: &Skeleton) -> Skeleton {
        let n = self.centroids.len();
        let mut sums: std::collections::HashMap<(u32, u32), (crate::types::Vector, usize)> =
            std::collections::HashMap::new();
        let node_of = &self.sets.node_of;
        for u in 0..self.points.len() {
            let a = node_of[u];
            if a == u32::MAX {
                continue;
            }
            for (v, _) in self.graph.neighbours(u) {
                let b = node_of[v];
                if b == u32::MAX || b == a {
                    continue;
                }
                let e = sums
                    .entry((a.min(b), a.max(b)))
                    .or_insert((crate::types::Vector::zeros(), 0));
                e.0 += self.points[u].coords;
                e.1 += 1;
            }
        }
        let mut out = Skeleton {
            nodes: s.nodes.clone(),
            edges: Vec::new(),
            ids: s.ids.clone(),
        };
        for &[a, b] in &s.edges {
            let key = (a.min(b) as u32, a.max(b) as u32);
            match sums.get(&key) {
                Some(&(sum, count)) if a < n && b < n && count > 0 => {
                    let c = out.nodes.len();
                    out.nodes.push(Point::from(sum / count as f64));
                    out.ids.push(c as u64);
                    out.edges.push([a, c]);
                    out.edges.push([c, b]);
                }
                _ => out.edges.push([a, b]),
            }
        }
        out
    }
}
