//! Huang et al. 2013's L1-medial skeleton, the paper's key-frame extractor
//! (its reference \[3\], eq. 1), kept for comparison: a random sample `X` of
//! the points, `h0 = 2·diag/∛|Q|`; rounds of the localized L1 median with
//! repulsion along branches ([`crate::median::l1_median::contract_step`]);
//! after each round branches traced through the directional samples
//! ([`crate::median::trace`]) and fixed, the radius grown for the samples
//! that stalled; the branches joined through the bridge points
//! ([`crate::keyframe::bridge`]); spurs pruned, resampled, smoothed. It
//! stalls on thick parts and junctions, where the level-set extractor
//! ([`crate::keyframe`]) does not; `Config::key_extractor` chooses.

use crate::geometry::kdtree::PointTree;
use crate::geometry::surface::{PatchSet, SurfaceGraph};
use crate::keyframe::bridge::{connect, Pieces};
use crate::median::l1_median::{contract_step, directionality, inverse_density, Samples, Support};
use crate::median::trace::{trace_branches, Directional, TraceParams};
use crate::types::skeleton::Skeleton;
use crate::types::Point;
use rand::SeedableRng;
use rayon::prelude::*;

/// Parameters of [`contraction_skeleton`]. Lengths are fractions of the
/// bounding-box diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContractionParams {
    /// Samples contracted (fewer if the frame has fewer points).
    pub samples: usize,
    /// `h0 = h0_scale · diag / ∛|Q|` (Huang et al.'s choice: 2).
    pub h0_scale: f64,
    /// `Δh = dh_scale · h0`.
    pub dh_scale: f64,
    /// Repulsion weight μ.
    pub mu: f64,
    /// Most rounds of growing `h`.
    pub rounds: usize,
    /// Most contraction steps a round.
    pub iterations: usize,
    /// A round ends when the mean move of the free samples drops below
    /// this.
    pub settle: f64,
    /// Branch tracing.
    pub trace: TraceParams,
    /// Directionality threshold of the last tracing round, for what is
    /// still free after the others.
    pub final_sigma: f64,
    /// Endpoint branches shorter than this beyond the depth of their
    /// junction are pruned.
    pub spur: f64,
    /// Node spacing of the output.
    pub spacing: f64,
    /// Shortest loop kept.
    pub min_cycle: f64,
    /// Geodesic support: a sample is attracted only by the input points
    /// within `geodesic · h` of its starting point along the surface (0
    /// turns it off and gives Huang et al.'s Euclidean neighbourhoods).
    /// Limbs that nearly touch then contract to their own axes instead of
    /// to the middle of the gap.
    pub geodesic: f64,
    /// Patch radius of the surface graph behind the geodesic support.
    pub patch: f64,
}

impl Default for ContractionParams {
    fn default() -> Self {
        ContractionParams {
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
        }
    }
}

/// The L1-medial skeleton of `points`; `seed` fixes the random sample.
/// Node ids are `0..n`.
pub fn contraction_skeleton(points: &[Point], p: &ContractionParams, seed: u64) -> Skeleton {
    let diag = crate::types::frame::diagonal(points);
    if points.len() < 4 || diag <= 0.0 {
        return Skeleton::default();
    }
    let c = contract(points, p, seed, &mut |_, _| {});
    let raw = link(&c, points, p);
    finish(&raw, points, diag, p)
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

/// Step 4's graph: the contraction's branches and bridge points joined by
/// links that stay on the shape, loops closed only around holes.
pub fn link(c: &Contracted, points: &[Point], p: &ContractionParams) -> Skeleton {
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
        p: &ContractionParams,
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
    p: &ContractionParams,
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
fn finish(raw: &Skeleton, points: &[Point], diag: f64, p: &ContractionParams) -> Skeleton {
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
