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
use crate::neighbors::PointTree;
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
}

/// The L1-medial skeleton of `points`. Deterministic for a given `seed`
/// whatever the thread count. Node ids are `0..n`.
pub fn l1_medial_skeleton(points: &[Point], p: &L1Params, seed: u64) -> Skeleton {
    let diag = crate::frame::diagonal(points);
    if points.len() < 4 || diag <= 0.0 {
        return Skeleton::default();
    }
    let c = contract(points, p, seed, &mut |_, _| {});
    let raw = connect(&c.pieces, c.h, 0.5 * c.h);
    finish(&raw, diag, p)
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
    let mut fixed = vec![false; x.len()];
    let mut chains: Vec<Vec<usize>> = Vec::new();
    let mut h = h0;
    let mut rounds = 0;
    for round in 0..p.rounds {
        rounds = round + 1;
        let mut moved = 0.0;
        for it in 0..p.iterations {
            let step = contract_step(&x, &fixed, &support, h, p.mu, round == 0 && it == 0);
            x = step.samples;
            moved += step.mean_move;
            if step.mean_move < p.settle * diag {
                break;
            }
        }
        let xt = PointTree::new(&x);
        let (sigma, dirs): (Vec<f64>, Vec<crate::Vector>) =
            (0..x.len()).map(|i| directionality(i, &x, &xt, h)).unzip();
        let mut used = fixed.clone();
        let traced = trace_branches(&x, &sigma, &dirs, &mut used, 0.5 * h, p.trace.absorb * diag, &p.trace);
        for c in &traced.chains {
            for &i in c {
                fixed[i] = true;
            }
        }
        let found = !traced.chains.is_empty();
        chains.extend(traced.chains);
        // Free samples lying on a branch are redundant.
        let mut redundant = redundant_samples(&x, &fixed, &chains, p.trace.absorb * diag);
        for i in traced.absorbed {
            redundant[i] = true;
        }
        let (nx, nfixed, nchains) = compact(&x, &fixed, &chains, &redundant);
        x = nx;
        fixed = nfixed;
        chains = nchains;
        tracing::trace!(round, h, samples = x.len(), branches = chains.len(), moved, "l1 round");
        observe(
            &Pieces {
                points: x.clone(),
                chains: chains.clone(),
            },
            h,
        );
        if fixed.iter().all(|&f| f) || (!found && moved < p.settle * diag) {
            break;
        }
        h += p.dh_scale * h0;
    }
    Contracted {
        pieces: Pieces { points: x, chains },
        h,
        rounds,
    }
}

/// Free samples within `radius` of a branch sample.
fn redundant_samples(x: &[Point], fixed: &[bool], chains: &[Vec<usize>], radius: f64) -> Vec<bool> {
    let branch_pts: Vec<Point> = chains.iter().flatten().map(|&i| x[i]).collect();
    let t = PointTree::new(&branch_pts);
    (0..x.len())
        .map(|i| !fixed[i] && t.nearest(&x[i]).is_some_and(|(_, d)| d < radius))
        .collect()
}

/// Drops the samples marked `drop`, renumbering chains.
fn compact(x: &[Point], fixed: &[bool], chains: &[Vec<usize>], drop: &[bool]) -> (Vec<Point>, Vec<bool>, Vec<Vec<usize>>) {
    let mut remap = vec![usize::MAX; x.len()];
    let mut nx = Vec::new();
    let mut nf = Vec::new();
    for i in (0..x.len()).filter(|&i| !drop[i]) {
        remap[i] = nx.len();
        nx.push(x[i]);
        nf.push(fixed[i]);
    }
    let nc = chains.iter().map(|c| c.iter().map(|&i| remap[i]).collect()).collect();
    (nx, nf, nc)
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
