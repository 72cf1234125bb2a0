//! Key-frame skeletons: the complete curve skeleton of one raw point cloud.
//!
//! The paper extracts its key-frame skeletons with Huang et al. 2013's
//! L1-medial skeleton (its reference \[3\], eq. 1). That pipeline is here as
//! [`Structure::Contraction`]; the default, [`Structure::LevelSets`],
//! deviates from it where it failed on thick parts and junctions
//! (measured with `examples/keyframe_eval` on the synthetic shapes, 20k
//! points, 4 poses each):
//!
//! | | contraction | level sets |
//! | --- | --- | --- |
//! | precision (% diag) | 0.86–1.49 | 0.13–0.44 |
//! | recall | 77–93% | 98.3–100% |
//! | endpoints − rig leaves | 0..+5 | −1..0 |
//! | handle loop kept | 3 of 4 | 4 of 4 |
//! | scan recall (0.5% noise, 1% outliers) | 52–67% | 74–100% |
//! | ms per 20k-point frame (2 cores, shared) | 1400–3200 | 65–130 |
//!
//! Contracted samples on a torso, hips or a mantle stalled on rings or
//! scattered, and bridging through them zig-zagged; per-sample radii,
//! geodesic support and parameter changes moved recall by a few points
//! either way. The level-set pipeline instead takes the branches from the
//! surface's own structure and the geometry from its cross-sections:
//!
//! 1. **Level sets** (`Surface`): a k-nearest-neighbour graph of the
//!    points ([`NeighbourGraph`]: gaps wider than the sampling are not
//!    linked, outliers stay alone, pieces smaller than `p.min_piece` are
//!    dropped); on each piece the graph distance from a far point (end of
//!    a double sweep); bands `p.band` wide; every connected piece of a band
//!    a node at its centroid ([`LevelSets`]). On a tube these pieces are
//!    rings and the nodes follow the axis; the graph is a discrete Reeb
//!    graph, a tree unless the shape has a handle.
//! 2. **Graph** (`Surface::level_set_graph`): the spanning forest that
//!    keeps the strongest contacts between pieces (a touch between two
//!    parts is where a false cycle is cut), plus the cycles that go round
//!    a hole ([`crate::keyframe::bridge::surrounds_hole`]); links through the contact
//!    between two pieces; the surface's pieces (a scan's) joined by their
//!    shortest links.
//! 3. **Junctions** (`junctions_deepened`): a fork of the level sets lies
//!    where parts separate, on the surface; it climbs the distance to the
//!    surface into the middle of the thick part, the branches follow
//!    (straight where that stays inside, along its way where not), and
//!    forks a short branch joins are merged.
//! 4. **Clean-up**: bumps and parallel spurs pruned
//!    ([`crate::geometry::graph_ops::prune_bumps`]), resampled, smoothed.
//! 5. **Centring** ([`crate::keyframe::recentre`]): every chain node moves to the centre
//!    of a circle fitted to the surface's planar cross-section through it
//!    (a slab perpendicular to the chain, the connected piece round the
//!    node), which also centres a scan's half rings; short branches that
//!    no section closes round and that end inside the body (a scan's half
//!    shells and rims) are pruned (`uncentred_spurs_pruned`,
//!    [`KeyframeParams::min_centred`]); a limb's axis is
//!    carried on into the junction it meets (`limbs_extended`: through
//!    the hip joint up to the pelvis's height, then in); a limb whose
//!    branch runs on past its root to a fork behind it (an arm hanging
//!    beside the torso, joined below the shoulder) is attached at its root
//!    instead (`limbs_rerooted`); tips are drawn back from the surface to
//!    the centre of their end caps.
//!
//! Everything is relative to the bounding-box diagonal and the sampling
//! spacing, so a scaled cloud gives the scaled skeleton, and no step is
//! random: the level-set skeleton does not depend on the seed, and is the
//! same whatever the thread count.
//!
//! The contraction ([`contract`], [`link`]): a random sample `X` of `Q`,
//! `h0 = 2·diag/∛|Q|`; rounds of the localized L1 median with repulsion
//! along branches ([`crate::median::l1_median::contract_step`]); after each round
//! branches traced through the directional samples ([`crate::median::trace`]) and
//! fixed, the radius grown for the samples that stalled; the branches
//! joined through the bridge points ([`crate::keyframe::bridge`]); spurs pruned,
//! resampled, smoothed.

pub mod bridge;
pub mod recentre;

use crate::geometry::kdtree::PointTree;
use crate::geometry::surface::{LevelSets, NeighbourGraph, PatchSet, SurfaceGraph};
use crate::keyframe::bridge::{connect, Pieces};
use crate::median::l1_median::{contract_step, directionality, inverse_density, Samples, Support};
use crate::median::trace::{trace_branches, Directional, TraceParams};
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rand::SeedableRng;
use rayon::prelude::*;

/// Parameters of [`keyframe_skeleton`]. Lengths are fractions of the
/// bounding-box diagonal; the defaults serve every synthetic shape. The
/// contraction's parameters (`samples` to `patch`, `trace`, `final_sigma`)
/// matter only with [`Structure::Contraction`]; `band` to `junction_merge`
/// only with [`Structure::LevelSets`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyframeParams {
    /// Samples contracted (default 1000; fewer if the frame has fewer
    /// points).
    pub samples: usize,
    /// `h0 = h0_scale · diag / ∛|Q|` (default 2, Huang et al.'s choice).
    pub h0_scale: f64,
    /// `Δh = dh_scale · h0` (default 0.5).
    pub dh_scale: f64,
    /// Repulsion weight μ (default 0.35).
    pub mu: f64,
    /// Most rounds of growing `h` (default 8).
    pub rounds: usize,
    /// Most contraction steps a round (default 15).
    pub iterations: usize,
    /// A round ends when the mean move of the free samples drops below this
    /// (default 0.0005).
    pub settle: f64,
    /// Branch tracing.
    pub trace: TraceParams,
    /// Directionality threshold of the last tracing round, for what is
    /// still free after the others (default 0.75).
    pub final_sigma: f64,
    /// Endpoint branches shorter than this beyond the depth of their
    /// junction are pruned (default 0.04).
    pub spur: f64,
    /// Node spacing of the output (default 0.012).
    pub spacing: f64,
    /// Shortest loop kept (default 0.15).
    pub min_cycle: f64,
    /// Geodesic support: a sample is attracted only by the input points
    /// within `geodesic · h` of its starting point along the surface (0
    /// turns it off and gives Huang et al.'s Euclidean neighbourhoods;
    /// default 2). Limbs that nearly touch then contract to their own axes
    /// instead of to the middle of the gap.
    pub geodesic: f64,
    /// Patch radius of the surface graph behind the geodesic support
    /// (default 0.015).
    pub patch: f64,
    /// How the branches are found (default [`Structure::LevelSets`]).
    pub structure: Structure,
    /// Width of the level-set bands (default 0.03). Narrower bands break
    /// into more pieces (2%: more spurs and cycles to clean, recall ±3
    /// points); wider ones blur forks.
    pub band: f64,
    /// Neighbours of a point in the surface graph (default 10).
    pub neighbours: usize,
    /// Longest surface-graph link, in sampling spacings (the median
    /// distance to the `neighbours`-th neighbour; default 1.5).
    pub link: f64,
    /// Smallest piece of surface skeletonized, as a fraction of the points
    /// (default 0.005): smaller pieces are outliers.
    pub min_piece: f64,
    /// Rounds of moving the chain nodes to the centres of the surface's
    /// cross-sections (default 3).
    pub recentre: usize,
    /// A short endpoint branch (at most [`SPUR_MAX_LENGTH`]) whose chain
    /// nodes were centred on a section of their own less often than this
    /// fraction in the last centring round is pruned, unless its tip lies
    /// on the surface (within [`SPUR_TIP_DEPTH`]): a branch no section
    /// closes round, ending inside a thick part — on a single-view scan,
    /// the level sets of a torso's or mantle's half shell and its rims
    /// (default 0.2; 0 keeps them, as does `recentre` 0, which centres
    /// nothing). Beyond the paper. Measured
    /// (`keyframe_eval --scan`, seeds 1–2, four poses): endpoints beyond
    /// the rig's leaves, mean per frame, walker 2.4 → 1.6, quadruped 2.2 →
    /// 1.5, octopus 4.5 → 2.4, grower 2.1 → 0.1, handle 3.6 → 2.8;
    /// precision better on all five (octopus 2.19 → 2.03%), recall 0–0.5
    /// points lower (what the branches happened to pass near); clean
    /// frames unchanged.
    pub min_centred: f64,
    /// Junctions joined by a branch shorter than this many times their
    /// depth are merged (default 1.5; 0 turns junction placement off).
    pub junction_merge: f64,
}

impl Default for KeyframeParams {
    fn default() -> Self {
        KeyframeParams {
            samples: 1000,
            h0_scale: 2.0,
            dh_scale: 0.5,
            mu: 0.35,
            rounds: 8,
            iterations: 15,
            settle: 0.0005,
            trace: TraceParams::default(),
            final_sigma: 0.75,
            spur: 0.04,
            spacing: 0.012,
            min_cycle: 0.15,
            geodesic: 1.3,
            patch: 0.015,
            structure: Structure::LevelSets,
            band: 0.03,
            neighbours: 10,
            link: 1.5,
            min_piece: 0.005,
            recentre: 3,
            min_centred: 0.2,
            junction_merge: 1.5,
        }
    }
}

/// What the contraction left: samples, branches, and the final radius.
#[derive(Debug, Clone)]
pub struct Contracted {
    /// Branches and bridge points.
    pub pieces: Pieces,
    /// Support radius when the contraction stopped (input units).
    pub h: f64,
    /// Rounds run.
    pub rounds: usize,
    /// Index of the input point nearest to every sample: its anchor on the
    /// surface.
    pub anchor: Vec<usize>,
    /// The surface graph behind the geodesic support, if used.
    pub surface: Option<SurfaceGraph>,
}

/// The key-frame skeleton of `points` (see the module documentation).
/// Deterministic for a given `seed` whatever the thread count (only the
/// contraction uses the seed). Node ids are `0..n`.
pub fn keyframe_skeleton(points: &[Point], p: &KeyframeParams, seed: u64) -> Skeleton {
    let diag = crate::types::frame::diagonal(points);
    if points.len() < 4 || diag <= 0.0 {
        return Skeleton::default();
    }
    if p.structure == Structure::LevelSets {
        return level_set_skeleton(points, p, &mut |_, _| {});
    }
    let c = contract(points, p, seed, &mut |_, _| {});
    let raw = link(&c, points, p);
    finish(&raw, points, diag, p)
}

/// How [`keyframe_skeleton`] finds the branches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Structure {
    /// Level sets of the distance along the surface, centred on
    /// cross-sections (see [`level_set_skeleton`] and the module
    /// documentation).
    LevelSets,
    /// Huang et al.'s contraction rounds, branch tracing and bridging.
    Contraction,
}

/// The level-set skeleton of `points`; `observe(stage, graph)` sees the
/// graph after every stage (`raw`, `deepened`, `merged`, `pruned`,
/// `centred`, `final`), for pictures and debugging.
pub fn level_set_skeleton(
    points: &[Point],
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Skeleton {
    if points.len() < 4 || crate::types::frame::diagonal(points) <= 0.0 {
        return Skeleton::default();
    }
    let surface = Surface::new(points, p);
    let raw = surface.level_set_graph(p);
    finish_level_sets(&raw, &surface, p, observe)
}

/// The input as the level-set skeleton sees it: its points, their k-d
/// tree and [`NeighbourGraph`], and the level sets of the distance along
/// the surface with the centroid of every piece.
struct Surface<'a> {
    points: &'a [Point],
    diag: f64,
    tree: PointTree,
    graph: NeighbourGraph,
    sets: LevelSets,
    centroids: Vec<Point>,
}

impl<'a> Surface<'a> {
    /// On each connected piece of the [`NeighbourGraph`] with at least
    /// `p.min_piece` of the points, the distance along the surface from a
    /// far point (the far end of a double sweep), binned into bands
    /// `p.band` wide ([`LevelSets`]).
    fn new(points: &'a [Point], p: &KeyframeParams) -> Self {
        let diag = crate::types::frame::diagonal(points);
        let tree = PointTree::new(points);
        let g = NeighbourGraph::new(points, &tree, p.neighbours, p.link);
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
        let sets = LevelSets::new(&g, &f, p.band * diag);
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

    /// How deep `x` is: its distance to the third nearest input point, not
    /// the nearest, so that a stray outlier inside a part (a scan's) does
    /// not make it shallow.
    /// The surface as [`crate::keyframe::recentre::recentre`] cuts it.
    fn cross_sections(&self) -> crate::keyframe::recentre::CrossSections<'_> {
        crate::keyframe::recentre::CrossSections {
            points: self.points,
            tree: &self.tree,
            graph: &self.graph,
            diag: self.diag,
        }
    }

    fn depth(&self, x: &Point) -> f64 {
        self.tree.depth(x)
    }

    /// Whether `x`, near the surface, lies on its outer side: beyond its
    /// nearest input point `q` as seen from the centroid of `q`'s level-set
    /// piece (the middle of the ring round the part `q` is on).
    fn beyond(&self, x: &Point) -> bool {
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
    fn leaves(&self, a: &Point, b: &Point) -> bool {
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
    fn level_set_graph(&self, p: &KeyframeParams) -> Skeleton {
        let raw = Skeleton::new(self.centroids.clone(), self.sets.edges.clone());
        let eps = self.graph.spacing.max(1e-9 * self.diag);
        let hole = |cycle: &[usize]| {
            let pts: Vec<Point> = cycle.iter().map(|&i| raw.nodes[i]).collect();
            crate::keyframe::bridge::surrounds_hole(&pts, &self.tree, eps, 0.3 * self.diag)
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
    fn through_contacts(&self, s: &Skeleton) -> Skeleton {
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

/// Step 4's graph: the contraction's branches and bridge points joined by
/// links that stay on the shape, loops closed only around holes.
pub fn link(c: &Contracted, points: &[Point], p: &KeyframeParams) -> Skeleton {
    let diag = crate::types::frame::diagonal(points);
    let tree = PointTree::new(points);
    let eps = c
        .surface
        .as_ref()
        .map_or(0.01 * diag, |g| 1.5 * g.spacing)
        .max(1e-9 * diag);
    let valid = |a: usize, b: usize| along_surface(c, points, a, b, p.patch * diag);
    let hole = |cycle: &[usize]| {
        let pts: Vec<Point> = cycle.iter().map(|&i| c.pieces.points[i]).collect();
        crate::keyframe::bridge::surrounds_hole(&pts, &tree, eps, 0.3 * diag)
    };
    let loops = crate::keyframe::bridge::Loops {
        valid: &valid,
        hole: &hole,
        min_cycle: p.min_cycle * diag,
    };
    connect(&c.pieces, c.h, 0.5 * c.h, &loops)
}

/// Whether samples `a` and `b` of a contraction may be linked: their
/// anchors (nearest input points) are near each other along the surface — no farther
/// than 1.5 × the link plus a quarter turn around each sample's tube
/// (`π r / 2`, `r` its distance to its starting point) plus two patches.
/// Two limbs that nearly touch fail this: the way from one to the other
/// along the surface goes round through the body. Without a surface graph
/// every link is valid.
pub fn along_surface(c: &Contracted, points: &[Point], a: usize, b: usize, patch: f64) -> bool {
    let Some(g) = &c.surface else { return true };
    let sample = |i: usize| (c.pieces.points[i], c.anchor[i]);
    samples_along_surface(g, points, sample(a), sample(b), patch)
}

/// [`along_surface`] for two samples given as (position, starting point).
fn samples_along_surface(
    g: &SurfaceGraph,
    points: &[Point],
    a: (Point, usize),
    b: (Point, usize),
    patch: f64,
) -> bool {
    let (oa, ob) = (points[a.1], points[b.1]);
    let limit = 1.5 * (a.0 - b.0).norm()
        + std::f64::consts::FRAC_PI_2 * ((a.0 - oa).norm() + (b.0 - ob).norm())
        + 2.0 * patch;
    g.distance(g.patch_of[a.1], g.patch_of[b.1], limit)
        .is_some()
}

/// The contraction's state: samples, whether each is fixed in a branch,
/// the branches, each sample's starting input point and support radius.
struct State {
    x: Vec<Point>,
    fixed: Vec<bool>,
    chains: Vec<Vec<usize>>,
    origin: Vec<usize>,
    h: Vec<f64>,
}

/// What a round needs besides the state.
struct Context<'a> {
    points: &'a [Point],
    levels: &'a [Level],
    supports: Vec<Vec<Support<'a>>>,
    surface: Option<&'a SurfaceGraph>,
    diag: f64,
    h0: f64,
    dh: f64,
    h_max: f64,
    /// Ray step and reach of the outside test.
    eps: f64,
    reach: f64,
}

impl Context<'_> {
    /// The coarsest sampling level whose neighbour count at radius `h` is
    /// still about that of the full input at `h0`.
    fn level_for(&self, h: f64) -> usize {
        let k = (h / self.h0).log2().floor().max(0.0) as usize;
        k.min(self.levels.len() - 1)
    }
}

/// The input at one sampling level: every `4^k`-th point of a fixed random
/// order, with its tree, inverse densities and indices into the input.
struct Level {
    points: Vec<Point>,
    tree: PointTree,
    inv_density: Vec<f64>,
    index: Vec<usize>,
}

/// Nested random subsamplings of `points`, each a quarter of the one
/// before, down to about 500 points; level `k`'s densities use radius
/// `2^k h0`.
fn levels(points: &[Point], h0: f64, seed: u64) -> Vec<Level> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ 0x5eed_1e7e1);
    let mut order: Vec<usize> = (0..points.len()).collect();
    rand::seq::SliceRandom::shuffle(&mut order[..], &mut rng);
    let mut out = Vec::new();
    let mut n = points.len();
    let mut k = 0;
    loop {
        let mut index: Vec<usize> = if k == 0 {
            (0..points.len()).collect()
        } else {
            order[..n].to_vec()
        };
        index.sort_unstable();
        let pts: Vec<Point> = index.iter().map(|&i| points[i]).collect();
        let tree = PointTree::new(&pts);
        let inv_density = inverse_density(&pts, &tree, h0 * (1u64 << k) as f64);
        out.push(Level {
            points: pts,
            tree,
            inv_density,
            index,
        });
        n /= 4;
        k += 1;
        if n < 500 || k > 6 {
            return out;
        }
    }
}

/// What a round did.
struct Round {
    found: bool,
    stalled: bool,
    moved: f64,
}

impl State {
    /// One round: contract the free samples until they settle, trace
    /// branches through those with σ ≥ `sigma`, fix them, drop redundant
    /// samples, and (with `grow`) grow the radius of the samples that
    /// stalled.
    fn round(
        &mut self,
        c: &Context,
        p: &KeyframeParams,
        first: bool,
        sigma: f64,
        grow: bool,
    ) -> Round {
        let discs: Option<Vec<Option<PatchSet>>> = c.surface.map(|g| {
            (0..self.x.len())
                .into_par_iter()
                .map(|i| {
                    (!self.fixed[i])
                        .then(|| g.disc(g.patch_of[self.origin[i]], p.geodesic * self.h[i]))
                })
                .collect()
        });
        let level: Vec<usize> = self.h.iter().map(|&h| c.level_for(h)).collect();
        let keep = |i: usize, _t: usize, j: usize| match (&discs, c.surface) {
            (Some(d), Some(g)) => d[i]
                .as_ref()
                .is_none_or(|set| set.contains(g.patch_of[c.levels[level[i]].index[j]])),
            _ => true,
        };
        let mut moved = vec![0.0; self.x.len()];
        for it in 0..p.iterations {
            let samples = Samples {
                x: &self.x,
                fixed: &self.fixed,
                h: &self.h,
                level: &level,
            };
            let step = contract_step(&samples, &c.supports, p.mu, first && it == 0, &keep);
            self.x = step.samples;
            for (m, s) in moved.iter_mut().zip(&step.moves) {
                *m += s;
            }
            if step.mean_move < p.settle * c.diag {
                break;
            }
        }
        // A sample whose radius has grown can be pulled off the shape, into
        // a hole or a gap that its support surrounds: such samples go.
        let tree = &c.levels[0].tree;
        let outside: Vec<bool> = (0..self.x.len())
            .into_par_iter()
            .map(|i| {
                !self.fixed[i]
                    && self.h[i] > 1.5 * c.h0
                    && crate::keyframe::bridge::outside(tree, &self.x[i], c.eps, c.reach)
            })
            .collect();
        if outside.iter().any(|&o| o) {
            self.compact(&outside);
        }
        // Link checks anchor every sample at its nearest input point: where it
        // is now on the surface (its starting point may be far behind).
        let anchor: Vec<usize> = self
            .x
            .par_iter()
            .map(|x| tree.nearest(x).map_or(0, |(j, _)| j))
            .collect();
        let xt = PointTree::new(&self.x);
        let (sig, dirs): (Vec<f64>, Vec<crate::types::Vector>) = (0..self.x.len())
            .into_par_iter()
            .map(|i| directionality(i, &self.x, &xt, self.h[i]))
            .unzip();
        let mut used = self.fixed.clone();
        let radius: Vec<f64> = self.h.iter().map(|h| 0.5 * h).collect();
        let trace = TraceParams { sigma, ..p.trace };
        let valid = |a: usize, b: usize| {
            c.surface.is_none_or(|g| {
                samples_along_surface(
                    g,
                    c.points,
                    (self.x[a], anchor[a]),
                    (self.x[b], anchor[b]),
                    p.patch * c.diag,
                )
            })
        };
        let d = Directional {
            samples: &self.x,
            sigma: &sig,
            direction: &dirs,
            radius: &radius,
        };
        let traced = trace_branches(&d, &mut used, p.trace.absorb * c.diag, &trace, &valid);
        for ch in &traced.chains {
            for &i in ch {
                self.fixed[i] = true;
            }
        }
        let found = !traced.chains.is_empty();
        self.chains.extend(traced.chains);
        let mut drop = redundant_samples(&self.x, &self.fixed, &self.chains, &self.h);
        for i in traced.absorbed {
            drop[i] = true;
        }
        let stalled: Vec<bool> = (0..self.x.len())
            .map(|i| !self.fixed[i] && !drop[i] && moved[i] < 0.15 * self.h[i])
            .collect();
        if grow {
            for (h, _) in self.h.iter_mut().zip(&stalled).filter(|(_, &s)| s) {
                *h = (*h + c.dh).min(c.h_max);
            }
        }
        self.compact(&drop);
        Round {
            found,
            stalled: stalled.iter().any(|&s| s),
            moved: moved.iter().sum(),
        }
    }

    /// Drops the samples marked `drop`, renumbering the chains.
    fn compact(&mut self, drop: &[bool]) {
        let mut remap = vec![usize::MAX; self.x.len()];
        let keep: Vec<usize> = (0..self.x.len()).filter(|&i| !drop[i]).collect();
        for (k, &i) in keep.iter().enumerate() {
            remap[i] = k;
        }
        self.x = keep.iter().map(|&i| self.x[i]).collect();
        self.fixed = keep.iter().map(|&i| self.fixed[i]).collect();
        self.origin = keep.iter().map(|&i| self.origin[i]).collect();
        self.h = keep.iter().map(|&i| self.h[i]).collect();
        for c in &mut self.chains {
            for i in c.iter_mut() {
                *i = remap[*i];
            }
        }
    }

    fn pieces(&self) -> Pieces {
        Pieces {
            points: self.x.clone(),
            chains: self.chains.clone(),
        }
    }
}

/// Steps 1–3: contraction rounds with branch tracing, then one last round
/// that traces the remaining samples with the lower threshold
/// `p.final_sigma` (thick parts such as a torso settle into less clean
/// lines). `observe` sees the samples and branches after every round with
/// the mean support radius (for pictures and debugging).
///
/// Every sample has its own support radius: it grows by Δh only for the
/// free samples that stalled in a round (still on a ring around a thick
/// part, or settled off any branch), so thin parts keep contracting at a
/// small radius while thick ones get a larger one.
pub fn contract(
    points: &[Point],
    p: &KeyframeParams,
    seed: u64,
    observe: &mut dyn FnMut(&Pieces, f64),
) -> Contracted {
    let diag = crate::types::frame::diagonal(points);
    let h0 = p.h0_scale * diag / (points.len() as f64).cbrt();
    let levels = levels(points, h0, seed);
    let tree = &levels[0].tree;
    let surface =
        (p.geodesic > 0.0).then(|| SurfaceGraph::new(points, tree, p.patch * diag, 8, 2.5));
    let dh = p.dh_scale * h0;
    let ctx = Context {
        points,
        levels: &levels,
        supports: levels
            .iter()
            .map(|l| {
                vec![Support {
                    points: &l.points,
                    tree: &l.tree,
                    inv_density: &l.inv_density,
                    weight: 1.0,
                }]
            })
            .collect(),
        surface: surface.as_ref(),
        diag,
        h0,
        dh,
        h_max: h0 + dh * p.rounds as f64,
        eps: surface
            .as_ref()
            .map_or(0.01 * diag, |g| 1.5 * g.spacing)
            .max(1e-9 * diag),
        reach: 0.3 * diag,
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut pick =
        rand::seq::index::sample(&mut rng, points.len(), p.samples.min(points.len())).into_vec();
    pick.sort_unstable();
    let mut st = State {
        x: pick.iter().map(|&i| points[i]).collect(),
        fixed: vec![false; pick.len()],
        chains: Vec::new(),
        h: vec![h0; pick.len()],
        origin: pick,
    };
    let mean_h = |st: &State| st.h.iter().sum::<f64>() / st.h.len().max(1) as f64;
    let mut rounds = 0;
    for round in 0..p.rounds {
        rounds = round + 1;
        let r = st.round(&ctx, p, round == 0, p.trace.sigma, true);
        tracing::trace!(
            round,
            h = mean_h(&st),
            samples = st.x.len(),
            branches = st.chains.len(),
            "l1 round"
        );
        observe(&st.pieces(), mean_h(&st));
        if st.fixed.iter().all(|&f| f) || (!r.found && !r.stalled && r.moved < p.settle * diag) {
            break;
        }
    }
    if st.fixed.iter().any(|&f| !f) {
        st.round(&ctx, p, false, p.final_sigma, false);
        observe(&st.pieces(), mean_h(&st));
    }
    let h = st.h.iter().copied().fold(h0, f64::max);
    Contracted {
        pieces: st.pieces(),
        h,
        rounds,
        anchor: st
            .x
            .iter()
            .map(|x| tree.nearest(x).map_or(0, |(j, _)| j))
            .collect(),
        surface,
    }
}

/// Free samples within a quarter of their radius `h[i]` of a branch sample
/// at least three samples from the branch's ends (samples near an end may
/// still extend it).
fn redundant_samples(x: &[Point], fixed: &[bool], chains: &[Vec<usize>], h: &[f64]) -> Vec<bool> {
    let branch_pts: Vec<Point> = chains
        .iter()
        .flat_map(|c| c.iter().skip(3).take(c.len().saturating_sub(6)))
        .map(|&i| x[i])
        .collect();
    let t = PointTree::new(&branch_pts);
    (0..x.len())
        .map(|i| !fixed[i] && t.nearest(&x[i]).is_some_and(|(_, d)| d < 0.25 * h[i]))
        .collect()
}

/// Step 4's clean-up of the contraction's graph: prune spurs, resample,
/// smooth.
///
/// A spur must reach `p.spur` beyond the depth of its junction (its distance
/// to the nearest input point, the radius of the part it sits in). The
/// graph is resampled to even spacing before smoothing so that the zig-zag
/// of links through bridge points is smoothed as much as a chain.
fn finish(raw: &Skeleton, points: &[Point], diag: f64, p: &KeyframeParams) -> Skeleton {
    let tree = PointTree::new(points);
    let mut s = raw.clone();
    for _ in 0..3 {
        let depth = |k: usize| tree.nearest(&s.nodes[k]).map_or(0.0, |(_, d)| d);
        let pruned = crate::geometry::graph_ops::prune_spurs_beyond(&s, p.spur * diag, depth);
        if pruned.len() == s.len() {
            break;
        }
        s = pruned;
    }
    let s = crate::geometry::graph_ops::resample(&s, p.spacing * diag);
    let mut s = crate::geometry::graph_ops::smooth(&s, 0.5, 10);
    s.ids = (0..s.len() as u64).collect();
    s
}

/// The clean-up of the level-set graph:
/// 1. junctions moved into the thick parts they sit in and merged
///    ([`junctions_deepened`], [`crate::geometry::graph_ops::merge_junctions`]);
/// 2. bumps and parallel spurs pruned ([`crate::geometry::graph_ops::prune_bumps`]);
/// 3. resampled to even spacing and smoothed;
/// 4. chain nodes moved to the centres of the surface's cross-sections
///    ([`recentred`]), `p.recentre` rounds with light smoothing, the short
///    branches no section closes round pruned ([`uncentred_spurs_pruned`]),
///    and the limbs' axes carried on into their junctions
///    ([`limbs_extended`]);
/// 5. pruned again on the final geometry, and every tip drawn back from
///    the surface to the centre of its end cap ([`tips_trimmed`]).
fn finish_level_sets(
    raw: &Skeleton,
    surface: &Surface,
    p: &KeyframeParams,
    observe: &mut dyn FnMut(&str, &Skeleton),
) -> Skeleton {
    let diag = surface.diag;
    let mut s = raw.clone();
    observe("raw", &s);
    if p.junction_merge > 0.0 {
        s = junctions_deepened(&s, surface, p.band * diag);
        observe("deepened", &s);
        let depth: Vec<f64> = s.nodes.iter().map(|x| surface.depth(x)).collect();
        s = crate::geometry::graph_ops::merge_junctions(&s, &depth, p.junction_merge);
        observe("merged", &s);
    }
    s = pruned(&s, surface, p);
    observe("pruned", &s);
    s = crate::geometry::graph_ops::resample(&s, p.spacing * diag);
    s = crate::geometry::graph_ops::smooth(&s, 0.5, 10);
    let mut centred = vec![false; s.len()];
    for _ in 0..p.recentre {
        (s, centred) =
            crate::keyframe::recentre::recentre(&s, &surface.cross_sections(), &Default::default());
        s = crate::geometry::graph_ops::smooth(&s, 0.5, 2);
    }
    if p.recentre > 0 && p.min_centred > 0.0 {
        let depth = |x: &Point| surface.depth(x);
        (s, centred) = uncentred_spurs_pruned(&s, &centred, &depth, diag, p.min_centred);
    }
    s = limbs_extended(&s, &centred, surface);
    s = limbs_rerooted(&s, surface);
    observe("centred", &s);
    s = pruned(&s, surface, p);
    s = tips_trimmed(&s, surface, 2.0 * p.spur * diag);
    s.ids = (0..s.len() as u64).collect();
    observe("final", &s);
    s
}

/// How near the surface the tip of an endpoint branch lies where it ends a
/// limb, as a fraction of the diagonal ([`KeyframeParams::min_centred`]; the
/// distance to the nearest points, so a tip off the surface or in a hole
/// counts as deep too). On a walker scan frame its limbs' tips lay
/// 0.1–0.6% deep, the branches inside its half shells ended 1–1.1% deep;
/// over the synthetic scans (`keyframe_eval --scan`, seeds 1–2) 0.8% left
/// more stray ends (octopus 2.4 → 3.1 a frame, grower 0.1 → 0.9) for no
/// more than 0.2 points of recall.
pub const SPUR_TIP_DEPTH: f64 = 0.004;

/// The longest endpoint branch [`KeyframeParams::min_centred`] prunes, as a
/// fraction of the diagonal: the branches inside the synthetic scans'
/// half shells are 0.11–0.15 long; a limb seen in pieces, whose sections
/// fail where the pieces are bridged, is longer (an octopus's arm: 0.2
/// and more). Of 0.1, 0.15, 0.2 and no limit (`keyframe_eval --scan`,
/// seeds 1–2), 0.15 removed most of the stray ends for the least recall
/// (no limit: octopus 80.7 → 79.5%, one frame 3 points lower).
pub const SPUR_MAX_LENGTH: f64 = 0.15;

/// `s` without the endpoint branches that no cross-section closes round:
/// at most [`SPUR_MAX_LENGTH`] × `diag` long, fewer than `min_centred` of
/// their chain nodes centred (`centred`: one flag per node of `s`), and
/// their tip deeper than [`SPUR_TIP_DEPTH`] × `diag` (`depth`: distance to
/// the surface, input units). A branch without chain nodes stays; only
/// nodes that were chain nodes in `s` count (a junction that a pruning
/// turns into one was never cut). Pruned at most one branch per junction
/// a round (the shortest), until none is left: once a fork's stray branch
/// has gone, the rest may be one limb again. Returns the pruned skeleton
/// (the kept nodes in order, with their ids) and `centred` for its nodes.
fn uncentred_spurs_pruned(
    s: &Skeleton,
    centred: &[bool],
    depth: &dyn Fn(&Point) -> f64,
    diag: f64,
    min_centred: f64,
) -> (Skeleton, Vec<bool>) {
    debug_assert_eq!(centred.len(), s.len());
    let chain_node: Vec<bool> = s.degrees().iter().map(|&d| d == 2).collect();
    let mut s = s.clone();
    // While branches go, a node's id is its index in the input: what
    // `centred` and `chain_node` are looked up by.
    let index = (0..s.len() as u64).collect();
    let ids = std::mem::replace(&mut s.ids, index);
    loop {
        let deg = s.degrees();
        let original = |k: usize| s.ids[k] as usize;
        let next = crate::geometry::graph_ops::prune_spurs_if(&s, |b, len| {
            if len > SPUR_MAX_LENGTH * diag {
                return false;
            }
            let chain: Vec<usize> = b
                .iter()
                .copied()
                .filter(|&i| deg[i] == 2 && chain_node[original(i)])
                .collect();
            let hits = chain.iter().filter(|&&i| centred[original(i)]).count();
            let tip = if deg[b[0]] == 1 { b[0] } else { b[b.len() - 1] };
            (hits as f64) < min_centred * chain.len() as f64
                && depth(&s.nodes[tip]) > SPUR_TIP_DEPTH * diag
        });
        if next.len() == s.len() {
            break;
        }
        s = next;
    }
    let kept: Vec<bool> = s.ids.iter().map(|&k| centred[k as usize]).collect();
    s.ids = s.ids.iter().map(|&k| ids[k as usize]).collect();
    (s, kept)
}

/// [`crate::geometry::graph_ops::prune_bumps`] until nothing more goes.
fn pruned(s: &Skeleton, surface: &Surface, p: &KeyframeParams) -> Skeleton {
    let mut s = s.clone();
    for _ in 0..1000 {
        let depth = |k: usize| surface.depth(&s.nodes[k]);
        let next = crate::geometry::graph_ops::prune_bumps(&s, p.spur * surface.diag, depth);
        if next.len() == s.len() {
            break;
        }
        s = next;
    }
    s
}

/// Every tip drawn back along its branch to the centre of its end cap: a
/// branch ends on the surface (its last level-set piece is the cap's
/// apex), the part's axis ends a cap radius inside. Walking in from the
/// tip, a node at path length `a` inside a round cap is `a` deep; the walk
/// stops where the depth falls behind (`depth < 0.8 a`), or at `limit`.
fn tips_trimmed(s: &Skeleton, surface: &Surface, limit: f64) -> Skeleton {
    let deg = s.degrees();
    let mut keep = vec![true; s.len()];
    for b in s.branches() {
        let (a, z) = (b[0], b[b.len() - 1]);
        let chain: Vec<usize> = if deg[a] == 1 && deg[z] != 1 {
            b.clone()
        } else if deg[z] == 1 && deg[a] != 1 {
            b.iter().rev().copied().collect()
        } else {
            continue;
        };
        let mut along = 0.0;
        let mut cut = 0;
        for k in 1..chain.len() - 1 {
            along += (s.nodes[chain[k]] - s.nodes[chain[k - 1]]).norm();
            if along > limit || surface.depth(&s.nodes[chain[k]]) < 0.8 * along {
                break;
            }
            cut = k;
        }
        for &n in &chain[..cut] {
            keep[n] = false;
        }
    }
    crate::geometry::graph_ops::keep_nodes(s, &keep)
}

/// The way from `x` to the deepest point near it: steps away from the
/// nearest surface points while that makes the distance to the surface
/// grow, no farther from `x` than twice its starting depth plus `slack`.
/// It ends in the centre of the thick part a junction sits in, where the
/// parts meeting there have their common joint; on the way it follows the
/// ridge of the distance (the medial axis). Starts with `x`.
fn ascent(surface: &Surface, x: &Point, slack: f64) -> Vec<Point> {
    let (points, tree) = (surface.points, &surface.tree);
    let mut path = vec![*x];
    let d0 = surface.depth(x);
    let limit = 2.0 * d0 + slack;
    let (mut cur, mut d) = (*x, d0);
    let mut step = 0.5 * d0;
    for _ in 0..60 {
        if step < 0.02 * d.max(1e-300) {
            break;
        }
        let near = tree.nearest_n(&cur, 8);
        let mean = near
            .iter()
            .fold(crate::types::Vector::zeros(), |a, &(j, _)| {
                a + points[j].coords
            })
            / near.len().max(1) as f64;
        let Some(dir) = (cur.coords - mean).try_normalize(1e-12) else {
            break;
        };
        let cand = cur + dir * step;
        let dc = surface.depth(&cand);
        if dc > d && (cand - x).norm() <= limit {
            cur = cand;
            d = dc;
            path.push(cur);
            step *= 1.2;
        } else {
            step *= 0.5;
        }
    }
    path
}

/// The depth of the thinnest part meeting at junction `k`: over the
/// `branches` of the skeleton that end at `k`, the smallest median depth
/// (the upper of two middle values) of a branch's first ten nodes after
/// `k`, the node at its other end included when that is among them.
fn thinnest_part(branches: &[Vec<usize>], k: usize, s: &Skeleton, surface: &Surface) -> f64 {
    let from_k = branches.iter().flat_map(|b| {
        let ends = [b[0] == k, b[b.len() - 1] == k];
        let forward = ends[0].then(|| b[1..].iter().take(10).copied().collect::<Vec<_>>());
        let backward = ends[1].then(|| b.iter().rev().skip(1).take(10).copied().collect());
        forward.into_iter().chain(backward)
    });
    from_k
        .filter(|c: &Vec<usize>| !c.is_empty())
        .map(|c| {
            let mut d: Vec<f64> = c.iter().map(|&i| surface.depth(&s.nodes[i])).collect();
            d.sort_by(f64::total_cmp);
            d[d.len() / 2]
        })
        .fold(f64::INFINITY, f64::min)
}

/// The deepest node of `s` connected to node `k` through nodes within
/// `reach` of it, if deeper than `k`.
fn deepest_near(
    s: &Skeleton,
    adj: &[Vec<usize>],
    k: usize,
    reach: f64,
    surface: &Surface,
) -> Option<usize> {
    let x = s.nodes[k];
    let mut best = (surface.depth(&x), k);
    let mut seen = std::collections::HashSet::from([k]);
    let mut stack = vec![k];
    while let Some(u) = stack.pop() {
        for &v in &adj[u] {
            if (s.nodes[v] - x).norm() <= reach && seen.insert(v) {
                let d = surface.depth(&s.nodes[v]);
                if d > best.0 {
                    best = (d, v);
                }
                stack.push(v);
            }
        }
    }
    (best.1 != k).then_some(best.1)
}

/// Every junction of `s` moved along its [`ascent`] into the thick part it
/// sits in (a fork of the level sets lies where the parts separate, at the
/// surface, not where their axes meet). The branches that met there are
/// attached to the deepest point of the way whose link to them stays
/// inside the shape: straight to the new junction from inside a body (a
/// leg up through the hip into the trunk), along the way where the straight
/// link would leave it (an arm round the shoulder into the chest). A
/// junction less than half as deep as the thinnest part meeting there
/// ([`thinnest_part`]) sits at the surface, where the ascent could end in
/// a limb: its way runs straight to the deepest node of the graph near it
/// ([`deepest_near`], within the ascent's own reach) and ascends from
/// there; the trunk's nodes between the fork and that node become a spur
/// that the pruning removes.
fn junctions_deepened(s: &Skeleton, surface: &Surface, slack: f64) -> Skeleton {
    let deg = s.degrees();
    let adj = s.adjacency();
    let branches = s.branches();
    let paths: Vec<Vec<Point>> = (0..s.len())
        .into_par_iter()
        .map(|k| {
            if deg[k] < 3 {
                return vec![s.nodes[k]];
            }
            let x = s.nodes[k];
            // A junction less than half as deep as the thinnest part that
            // meets there lies at the surface (a crotch: the fork of the
            // level sets between two legs): its ascent could end in a
            // thigh. It starts from the deepest node near it instead, in
            // the trunk above.
            let d0 = surface.depth(&x);
            if d0 >= 0.5 * thinnest_part(&branches, k, s, surface) {
                return ascent(surface, &x, slack);
            }
            match deepest_near(s, &adj, k, 2.0 * d0 + slack, surface) {
                Some(start) => {
                    let mut path = vec![x];
                    path.extend(ascent(surface, &s.nodes[start], slack));
                    path
                }
                None => ascent(surface, &x, slack),
            }
        })
        .collect();
    let mut out = s.clone();
    let mut edges: std::collections::BTreeSet<[usize; 2]> =
        s.edges.iter().map(|&[a, b]| [a.min(b), a.max(b)]).collect();
    let mut next_id = s.ids.iter().copied().max().map_or(0, |m| m + 1);
    for (k, path) in paths.iter().enumerate() {
        if path.len() < 2 {
            continue;
        }
        // Node k moves to the end of the way; the rest of the way becomes a
        // chain of new nodes, deepest last.
        let m = path.len() - 1;
        out.nodes[k] = path[m];
        let mut way = Vec::with_capacity(m + 1);
        for p in &path[..m] {
            way.push(out.nodes.len());
            out.nodes.push(*p);
            out.ids.push(next_id);
            next_id += 1;
        }
        way.push(k);
        let mut used = vec![false; way.len()];
        used[m] = true;
        // The current neighbours: an earlier junction may have taken over
        // one of the links.
        let nbrs: Vec<usize> = edges
            .iter()
            .filter_map(|&[a, b]| (a == k).then_some(b).or((b == k).then_some(a)))
            .collect();
        for n in nbrs {
            edges.remove(&[k.min(n), k.max(n)]);
            let at = (0..=m)
                .rev()
                .find(|&w| !surface.leaves(&out.nodes[way[w]], &out.nodes[n]))
                .unwrap_or(0);
            used[at] = true;
            let w = way[at];
            edges.insert([w.min(n), w.max(n)]);
        }
        let from = used.iter().position(|&u| u).unwrap_or(m);
        for w in way[from..].windows(2) {
            edges.insert([w[0].min(w[1]), w[0].max(w[1])]);
        }
    }
    out.edges = edges.into_iter().collect();
    // Way nodes never attached are left isolated: drop them.
    let deg = out.degrees();
    let keep: Vec<bool> = (0..out.len()).map(|i| i < s.len() || deg[i] > 0).collect();
    crate::geometry::graph_ops::keep_nodes(&out, &keep)
}

/// Every limb's axis carried on into the junction it meets: the stretch of
/// a branch between its junction `J` and its first four centred nodes (a
/// clean section each, `centred`) was a straight link; it now runs on
/// along the line of those nodes to the point `F` of that line nearest to
/// `J`, then to `J`. A thigh's axis so goes up through the hip joint to
/// the height of the pelvis, an arm's up to the shoulder, before turning
/// in; where `F` is behind the limb, farther than the junction, or a link
/// would leave the shape, the straight link stays.
fn limbs_extended(s: &Skeleton, centred: &[bool], surface: &Surface) -> Skeleton {
    let deg = s.degrees();
    let mut out = s.clone();
    for b in s.branches() {
        let closed = b[0] == b[b.len() - 1];
        for chain in [b.clone(), b.iter().rev().copied().collect::<Vec<_>>()] {
            let j = chain[0];
            if deg[j] < 3 || closed {
                continue;
            }
            let Some(k0) =
                (1..chain.len().saturating_sub(4)).find(|&k| (k..k + 4).all(|i| centred[chain[i]]))
            else {
                continue;
            };
            if k0 < 2 {
                continue;
            }
            let p0 = s.nodes[chain[k0]];
            let Some(u) = (p0 - s.nodes[chain[k0 + 3]]).try_normalize(1e-12) else {
                continue;
            };
            let jp = s.nodes[j];
            let reach = (jp - p0).norm();
            let along = (jp - p0).dot(&u);
            if along <= 0.0 || along > reach {
                continue;
            }
            let f = p0 + u * along;
            if (f - jp).norm() < 0.25 * surface.depth(&jp)
                || surface.leaves(&p0, &f)
                || surface.leaves(&f, &jp)
            {
                continue;
            }
            // Lay chain[1..k0] along J → F → p0 by arc length.
            let (l1, l2) = ((f - jp).norm(), (p0 - f).norm());
            let total = l1 + l2;
            for (i, &n) in chain.iter().enumerate().take(k0).skip(1) {
                let w = total * i as f64 / k0 as f64;
                out.nodes[n] = if w <= l1 {
                    jp + (f - jp) * (w / l1.max(1e-300))
                } else {
                    f + (p0 - f) * ((w - l1) / l2.max(1e-300))
                };
            }
        }
    }
    out
}

/// Every limb attached at its root: walking in from a limb's tip, its root
/// `P` is the first node past the tip's half of the limb whose depth
/// differs from the limb's (median depth of that half) by more than 40%:
/// where its tube enters a thicker part, or runs along the surface into
/// one. The limb's axis is the line through the nodes 3 and 9 past `P`
/// towards the tip. When the limb's junction `J` lies
/// behind `P` (farther back along that axis than half `P`'s depth:
/// an arm hanging beside a torso whose level sets joined it at the armpit,
/// its branch running down inside the torso to a fork below the
/// shoulder), the limb is attached at the node of the rest of the skeleton
/// nearest `P` that a straight link inside the shape reaches, and its
/// nodes from `J` to `P` are laid along that link. The fork at `J` loses
/// the branch.
fn limbs_rerooted(s: &Skeleton, surface: &Surface) -> Skeleton {
    let deg = s.degrees();
    let mut out = s.clone();
    for b in s.branches() {
        let (first, last) = (b[0], b[b.len() - 1]);
        let chain: Vec<usize> = match (deg[first], deg[last]) {
            (d, 1) if d >= 3 => b.clone(),
            (1, d) if d >= 3 => b.iter().rev().copied().collect(),
            _ => continue,
        };
        let n = chain.len();
        if n < 12 {
            continue;
        }
        let depth: Vec<f64> = chain
            .iter()
            .map(|&i| surface.depth(&out.nodes[i]))
            .collect();
        // The tip's half, from the tip in.
        let half: Vec<f64> = {
            let mut h: Vec<f64> = depth[n / 2..].to_vec();
            h.sort_by(f64::total_cmp);
            h
        };
        let limb = half[half.len() / 2];
        let Some(r) = (1..n / 2)
            .rev()
            .find(|&i| (depth[i] - limb).abs() > 0.4 * limb)
        else {
            continue;
        };
        let p = out.nodes[chain[r]];
        // The limb's axis near its root, pointing in.
        let (inner, outer) = (
            out.nodes[chain[(r + 3).min(n - 1)]],
            out.nodes[chain[(r + 9).min(n - 1)]],
        );
        let Some(u) = (inner - outer).try_normalize(1e-12) else {
            continue;
        };
        let j = out.nodes[chain[0]];
        if (j - p).dot(&u) > -0.5 * depth[r] {
            continue;
        }
        let on_chain: std::collections::HashSet<usize> = chain.iter().copied().collect();
        let odeg = out.degrees();
        // Nearest first: the straight-link test is the costly part.
        let mut near: Vec<(usize, f64)> = (0..out.len())
            .filter(|&i| odeg[i] > 0 && !on_chain.contains(&i))
            .map(|i| (i, (out.nodes[i] - p).norm()))
            .collect();
        near.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        let Some(g) = near
            .iter()
            .map(|&(i, _)| i)
            .find(|&i| !surface.leaves(&out.nodes[i], &p))
        else {
            continue;
        };
        let Some(e) = out
            .edges
            .iter()
            .position(|&[x, y]| (x, y) == (chain[0], chain[1]) || (x, y) == (chain[1], chain[0]))
        else {
            continue;
        };
        out.edges[e] = [g, chain[1]];
        let gp = out.nodes[g];
        for (k, &i) in chain.iter().enumerate().take(r).skip(1) {
            out.nodes[i] = gp + (p - gp) * (k as f64 / r as f64);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::lab::test_shapes::cylinder;

    /// A trunk along z (21 nodes 0.05 apart, ids 100–120, centred) with
    /// branches 0.01 a node from its middle node 10 (diagonal 1), each
    /// added as `(direction, nodes, centred nodes, tip depth)`; returns the
    /// skeleton, its centred flags and each node's depth.
    fn trunk_with(branches: &[([f64; 3], usize, usize, f64)]) -> (Skeleton, Vec<bool>, Vec<f64>) {
        let mut nodes: Vec<Point> = (0..21)
            .map(|k| Point::new(0.0, 0.0, k as f64 * 0.05))
            .collect();
        let mut edges: Vec<[usize; 2]> = (0..20).map(|k| [k, k + 1]).collect();
        let mut centred = vec![true; 21];
        let mut depth = vec![0.0; 21];
        for &(d, n, hits, tip_depth) in branches {
            let mut prev = 10;
            for k in 1..=n {
                let step = 0.01 * k as f64;
                nodes.push(Point::new(d[0] * step, d[1] * step, 0.5 + d[2] * step));
                edges.push([prev, nodes.len() - 1]);
                prev = nodes.len() - 1;
                centred.push(k <= hits);
                depth.push(if k == n { tip_depth } else { 0.0 });
            }
        }
        let mut s = Skeleton::new(nodes, edges);
        s.ids = (100..100 + s.len() as u64).collect();
        (s, centred, depth)
    }

    /// Of five branches from one junction, 10 nodes (0.1) long unless said:
    /// uncentred with a deep tip (inside a body) goes; uncentred with its
    /// tip on the surface (a limb's end) stays; 2 of 9 chain nodes centred
    /// stays, 1 of 9 goes (the 0.2 fraction); uncentred and deep but 0.2
    /// long stays ([`SPUR_MAX_LENGTH`]). The kept nodes keep their ids and
    /// flags; several rounds run at the one junction.
    #[test]
    fn uncentred_branches_ending_inside_the_body_are_pruned() {
        let (s, centred, depth) = trunk_with(&[
            ([1.0, 0.0, 0.0], 10, 0, 0.05),  // ids 121-130: goes
            ([-1.0, 0.0, 0.0], 10, 0, 0.0),  // 131-140: stays
            ([0.0, 1.0, 0.0], 10, 2, 0.05),  // 141-150: stays
            ([0.0, -1.0, 0.0], 10, 1, 0.05), // 151-160: goes
            ([0.7, 0.7, 0.0], 20, 0, 0.05),  // 161-180: stays (too long)
        ]);
        let at = |x: &Point| {
            s.nodes
                .iter()
                .position(|p| (p - x).norm() < 1e-12)
                .map_or(0.0, |i| depth[i])
        };
        let (out, flags) = uncentred_spurs_pruned(&s, &centred, &at, 1.0, 0.2);
        let kept: Vec<u64> = (100..121).chain(131..151).chain(161..181).collect();
        assert_eq!(out.ids, kept);
        for (k, &id) in out.ids.iter().enumerate() {
            assert_eq!(flags[k], centred[(id - 100) as usize], "flag of id {id}");
            assert_eq!(out.nodes[k], s.nodes[(id - 100) as usize]);
        }
        assert_eq!(out.topology().endpoints, 5);
        // With every node centred, or with the rule off, nothing goes.
        let all = vec![true; s.len()];
        assert_eq!(
            uncentred_spurs_pruned(&s, &all, &at, 1.0, 0.2).0.len(),
            s.len()
        );
        assert_eq!(
            uncentred_spurs_pruned(&s, &centred, &at, 1.0, 0.0).0.len(),
            s.len()
        );
    }

    #[test]
    fn cylinder_is_one_chain_on_the_axis() {
        let s = keyframe_skeleton(&cylinder(8000), &KeyframeParams::default(), 3);
        let t = s.topology();
        assert_eq!(
            (t.components, t.loops, t.endpoints, t.junctions),
            (1, 0, 2, 0),
            "{t:?}"
        );
        // The tube is open at x = ±1; away from those rims it is on the axis.
        for n in s.nodes.iter().filter(|n| n.x.abs() < 0.9) {
            assert!(n.y.hypot(n.z) < 0.02, "off axis: {n}");
        }
        assert!(s.length() > 1.6, "{}", s.length());
    }

    /// Degenerate clouds give a valid skeleton (maybe empty), no panic.
    #[test]
    fn degenerate_clouds_do_not_break_it() {
        let p = KeyframeParams::default();
        let line: Vec<Point> = (0..300).map(|i| Point::new(i as f64, 0.0, 0.0)).collect();
        let plane: Vec<Point> = (0..2000)
            .map(|i| Point::new((i % 50) as f64, (i / 50) as f64, 0.0))
            .collect();
        let same = vec![Point::new(1.0, 2.0, 3.0); 500];
        let few = vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(0.0, 0.0, 1.0),
            Point::new(1.0, 1.0, 1.0),
        ];
        let sphere: Vec<Point> = (0..4000)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / 4000.0;
                let a = i as f64 * 2.399_963_229_728_653;
                let r = (1.0 - z * z).sqrt();
                Point::new(r * a.cos(), r * a.sin(), z)
            })
            .collect();
        for cloud in [&line, &plane, &same, &few, &sphere, &Vec::new()] {
            let s = keyframe_skeleton(cloud, &p, 1);
            assert!(s.validate().is_ok(), "{:?}", s.validate());
            assert!(s
                .nodes
                .iter()
                .all(|n| n.coords.iter().all(|c| c.is_finite())));
        }
    }
}
