//! The complete L1-medial skeleton of one raw point cloud (Huang et al.
//! 2013, the paper's reference [3] and its eq. 1): key-frame skeletons.
//!
//! 1. A random sample `X` of the input `Q`; support radius
//!    `h0 = 2·diag/∛|Q|`; density weights for uneven sampling.
//! 2. Rounds of contraction ([`crate::l1_median::contract_step`]): the
//!    localized L1 median plus repulsion (μ = 0.35), iterated until the
//!    samples settle.
//! 3. After each round, branches are traced through the highly directional
//!    samples ([`crate::branch`]); their samples are fixed; free samples
//!    sitting on a new branch are removed as redundant; `h` grows by
//!    `Δh = h0/2` and the free samples contract again — until every sample
//!    is in a branch or none can move.
//! 4. The branches are joined through the remaining bridge points
//!    ([`crate::bridge`]), then cleaned: short spurs pruned, Laplacian
//!    smoothing, resampled to an even node spacing.

use crate::branch::{trace_branches, TraceParams};
use crate::bridge::{connect, Pieces};
use crate::l1_median::{contract_step, directionality, inverse_density, Support};
use crate::geodesic::{PatchSet, SurfaceGraph};
use crate::neighbors::PointTree;
use rayon::prelude::*;
use crate::skeleton::Skeleton;
use crate::Point;
use rand::SeedableRng;

/// Parameters of [`l1_medial_skeleton`]. Lengths are fractions of the
/// bounding-box diagonal; the defaults serve every synthetic shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct L1Params {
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
    /// Endpoint branches shorter than this are pruned (default 0.04).
    pub spur: f64,
    /// Node spacing of the output (default 0.012).
    pub spacing: f64,
    /// Geodesic support: a sample is attracted only by the input points
    /// within `geodesic · h` of its starting point along the surface (0
    /// turns it off and gives Huang et al.'s Euclidean neighbourhoods;
    /// default 2). Limbs that nearly touch then contract to their own axes
    /// instead of to the middle of the gap.
    pub geodesic: f64,
    /// Patch radius of the surface graph behind the geodesic support
    /// (default 0.015).
    pub patch: f64,
}

impl Default for L1Params {
    fn default() -> Self {
        L1Params {
            samples: 1000,
            h0_scale: 2.0,
            dh_scale: 0.5,
            mu: 0.35,
            rounds: 8,
            iterations: 15,
            settle: 0.0005,
            trace: TraceParams::default(),
            spur: 0.04,
            spacing: 0.012,
            geodesic: 1.3,
            patch: 0.015,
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
    /// Index of the input point every sample started from.
    pub origin: Vec<usize>,
    /// The surface graph behind the geodesic support, if used.
    pub surface: Option<SurfaceGraph>,
}

/// The L1-medial skeleton of `points`. Deterministic for a given `seed`
/// whatever the thread count. Node ids are `0..n`.
pub fn l1_medial_skeleton(points: &[Point], p: &L1Params, seed: u64) -> Skeleton {
    let diag = crate::frame::diagonal(points);
    if points.len() < 4 || diag <= 0.0 {
        return Skeleton::default();
    }
    let c = contract(points, p, seed, &mut |_, _| {});
    let valid = |a: usize, b: usize| along_surface(&c, points, a, b, p.patch * diag);
    let raw = connect(&c.pieces, c.h, 0.5 * c.h, &valid);
    finish(&raw, diag, p)
}

/// Whether samples `a` and `b` of a contraction may be linked: their
/// starting points are near each other along the surface — no farther
/// than 1.5 × the link plus a quarter turn around each sample's tube
/// (`π r / 2`, `r` its distance to its starting point) plus two patches.
/// Two limbs that nearly touch fail this: the way from one to the other
/// along the surface goes round through the body. Without a surface graph
/// every link is valid.
pub fn along_surface(c: &Contracted, points: &[Point], a: usize, b: usize, patch: f64) -> bool {
    let Some(g) = &c.surface else { return true };
    let (pa, pb) = (c.pieces.points[a], c.pieces.points[b]);
    let (oa, ob) = (points[c.origin[a]], points[c.origin[b]]);
    let limit = 1.5 * (pa - pb).norm() + std::f64::consts::FRAC_PI_2 * ((pa - oa).norm() + (pb - ob).norm()) + 2.0 * patch;
    g.distance(g.patch_of[c.origin[a]], g.patch_of[c.origin[b]], limit).is_some()
}

/// Steps 1–3: contraction rounds with branch tracing. `observe` sees the
/// samples and branches after every round, with that round's `h` (for
/// pictures and debugging).
pub fn contract(points: &[Point], p: &L1Params, seed: u64, observe: &mut dyn FnMut(&Pieces, f64)) -> Contracted {
    let diag = crate::frame::diagonal(points);
    let tree = PointTree::new(points);
    let h0 = p.h0_scale * diag / (points.len() as f64).cbrt();
    let inv = inverse_density(points, &tree, h0);
    let support = [Support {
        points,
        tree: &tree,
        inv_density: &inv,
        weight: 1.0,
    }];
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut pick = rand::seq::index::sample(&mut rng, points.len(), p.samples.min(points.len())).into_vec();
    pick.sort_unstable();
    let mut x: Vec<Point> = pick.iter().map(|&i| points[i]).collect();
    let mut origin: Vec<usize> = pick.clone();
    let surface = (p.geodesic > 0.0).then(|| SurfaceGraph::new(points, &tree, p.patch * diag, 8, 2.5));
    let mut fixed = vec![false; x.len()];
    let mut chains: Vec<Vec<usize>> = Vec::new();
    // Every sample has its own support radius: it grows by Δh only for the
    // free samples that stalled in a round (still on a ring around a thick
    // part, or settled off any branch), so thin parts keep contracting at a
    // small radius while thick ones get a larger one.
    let dh = p.dh_scale * h0;
    let h_max = h0 + dh * p.rounds as f64;
    let mut hs = vec![h0; x.len()];
    let mut rounds = 0;
    for round in 0..p.rounds {
        rounds = round + 1;
        let discs: Option<Vec<Option<PatchSet>>> = surface.as_ref().map(|g| {
            (0..x.len())
                .into_par_iter()
                .map(|i| (!fixed[i]).then(|| g.disc(g.patch_of[origin[i]], p.geodesic * hs[i])))
                .collect()
        });
        let keep = |i: usize, _t: usize, j: usize| match (&discs, &surface) {
            (Some(d), Some(g)) => d[i].as_ref().is_none_or(|set| set.contains(g.patch_of[j])),
            _ => true,
        };
        let mut moved = vec![0.0; x.len()];
        for it in 0..p.iterations {
            let step = contract_step(&x, &fixed, &support, &hs, p.mu, round == 0 && it == 0, &keep);
            x = step.samples;
            for (m, s) in moved.iter_mut().zip(&step.moves) {
                *m += s;
            }
            if step.mean_move < p.settle * diag {
                break;
            }
        }
        let xt = PointTree::new(&x);
        let (sigma, dirs): (Vec<f64>, Vec<crate::Vector>) =
            (0..x.len()).map(|i| directionality(i, &x, &xt, hs[i])).unzip();
        let mut used = fixed.clone();
        let radius: Vec<f64> = hs.iter().map(|h| 0.5 * h).collect();
        let traced = trace_branches(&x, &sigma, &dirs, &mut used, &radius, p.trace.absorb * diag, &p.trace);
        for c in &traced.chains {
            for &i in c {
                fixed[i] = true;
            }
        }
        let found = !traced.chains.is_empty();
        chains.extend(traced.chains);
        // Free samples lying on a branch are redundant.
        let mut redundant = redundant_samples(&x, &fixed, &chains, &hs);
        for i in traced.absorbed {
            redundant[i] = true;
        }
        let stalled = |i: usize| !fixed[i] && moved[i] < 4.0 * p.settle * diag;
        let any_stalled = (0..x.len()).any(stalled);
        for i in 0..x.len() {
            if stalled(i) {
                hs[i] = (hs[i] + dh).min(h_max);
            }
        }
        let total_move: f64 = moved.iter().sum();
        let (nx, nfixed, nchains, norigin, nh) = compact(&x, &fixed, &chains, &origin, &hs, &redundant);
        x = nx;
        fixed = nfixed;
        chains = nchains;
        origin = norigin;
        hs = nh;
        let hmean = hs.iter().sum::<f64>() / hs.len().max(1) as f64;
        tracing::trace!(round, hmean, samples = x.len(), branches = chains.len(), total_move, "l1 round");
        observe(
            &Pieces {
                points: x.clone(),
                chains: chains.clone(),
            },
            hmean,
        );
        if fixed.iter().all(|&f| f) || (!found && !any_stalled && total_move < p.settle * diag) {
            break;
        }
    }
    let h = hs.iter().copied().fold(h0, f64::max);
    Contracted {
        pieces: Pieces { points: x, chains },
        h,
        rounds,
        origin,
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

type Compacted = (Vec<Point>, Vec<bool>, Vec<Vec<usize>>, Vec<usize>, Vec<f64>);

/// Drops the samples marked `drop`, renumbering chains.
fn compact(x: &[Point], fixed: &[bool], chains: &[Vec<usize>], origin: &[usize], h: &[f64], drop: &[bool]) -> Compacted {
    let mut remap = vec![usize::MAX; x.len()];
    let (mut nx, mut nf, mut no, mut nh) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in (0..x.len()).filter(|&i| !drop[i]) {
        remap[i] = nx.len();
        nx.push(x[i]);
        nf.push(fixed[i]);
        no.push(origin[i]);
        nh.push(h[i]);
    }
    let nc = chains.iter().map(|c| c.iter().map(|&i| remap[i]).collect()).collect();
    (nx, nf, nc, no, nh)
}

/// Step 4's clean-up: prune spurs, smooth, resample.
fn finish(raw: &Skeleton, diag: f64, p: &L1Params) -> Skeleton {
    let mut s = raw.clone();
    for _ in 0..3 {
        let pruned = crate::graph::prune_spurs(&s, p.spur * diag);
        if pruned.len() == s.len() {
            break;
        }
        s = pruned;
    }
    let s = crate::graph::smooth(&s, 0.5, 5);
    let mut s = crate::graph::resample(&s, p.spacing * diag);
    s.ids = (0..s.len() as u64).collect();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cylinder(n: usize) -> Vec<Point> {
        (0..n)
            .map(|i| {
                let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
                let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
                Point::new(2.0 * t - 1.0, 0.1 * a.cos(), 0.1 * a.sin())
            })
            .collect()
    }

    #[test]
    fn cylinder_is_one_chain_on_the_axis() {
        let s = l1_medial_skeleton(&cylinder(8000), &L1Params::default(), 3);
        let t = s.topology();
        assert_eq!((t.components, t.loops, t.endpoints, t.junctions), (1, 0, 2, 0), "{t:?}");
        for n in &s.nodes {
            assert!(n.y.hypot(n.z) < 0.02, "off axis: {n}");
        }
        assert!(s.length() > 1.6, "{}", s.length());
    }
}
