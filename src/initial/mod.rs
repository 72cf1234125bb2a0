//! Spatio-temporal initial skeletons (the paper's §4, eq. 2): frame `s` is
//! contracted with the points of frames `s-r..s+r`, each rigidly aligned
//! onto `s` and weighted by its temporal distance ψ_t and its similarity
//! φ_t, with one uniform parameter set for every frame. The result holds
//! the clearly formed branches only; it may be incomplete. Beyond the
//! paper (all three on for `--mode initial`, off in the propagation): the
//! neighbours' aligned points are carried onto the centre frame's by a
//! smooth displacement field ([`InitialParams::flow`]), tracing has
//! hysteresis ([`InitialParams::hysteresis`]), and the warm-started
//! samples take in the branches the frame's own points give from a cold
//! start where they have none ([`InitialParams::adopt_every`]).
//!
//! ```text
//! x_i ← Σ_t ψ_t φ_t Σ_j p_tj α_ij / Σ_t ψ_t φ_t Σ_j α_ij + μ w_i Σ_i' (x_i − x_i') β_ii' / Σ_i' β_ii'
//! ψ_t = exp(−(t−s)²/2)/√(2π),  φ_t = exp(−D_ts²/2σ)/√(2π),  w_i = ω1 σ_i + ω2 σ̄_i
//! ```

use crate::geometry::icp::Rigid;
use crate::geometry::kdtree::PointTree;
use crate::median::l1_median::{along_branch, principal, theta};
use crate::median::trace::{trace_branches, Directional, TraceParams};
use crate::types::skeleton::Skeleton;
use crate::types::{Point, Vector};
use crate::window::{Neighbour, WindowFrame, Windowed};
use nalgebra::Matrix3;
use rand::SeedableRng;
use rayon::prelude::*;

/// Parameters of [`initial_skeleton`], uniform for all frames; lengths are
/// fractions of the bounding-box diagonal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialParams {
    /// Samples contracted.
    pub samples: usize,
    /// Support radius `h`.
    pub h: f64,
    /// Contraction steps from a cold start (the first frame's samples then
    /// settle further over the warm-started frames after it).
    pub iterations: usize,
    /// Contraction steps from a warm start.
    pub warm_iterations: usize,
    /// Start from the previous frame's contracted samples, moved by the
    /// rigid motion between the frames.
    pub warm_start: bool,
    /// Repulsion weight μ.
    pub mu: f64,
    /// ω1, ω2: weights of the sample directionality σ_i and of the
    /// spatio-temporal directionality σ̄_i in w_i.
    pub omega: [f64; 2],
    /// Residual scale of φ_t: `σ` in `exp(−D²/2σ)` is this squared, with
    /// `D` the ICP residual as a fraction of the diagonal: a frame whose
    /// residual equals this scale weighs e^-½.
    pub similarity: f64,
    /// Branch tracing on w_i, with a lower threshold than tracing on σ_i
    /// alone: the input points around a tube's axis spread across it as
    /// well as along it, so σ̄_i, and with it w_i, stays well below σ_i.
    pub trace: TraceParams,
    /// Node spacing of the output.
    pub spacing: f64,
    /// Tracing hysteresis, in units of w_i (which is in 0..1 and compared
    /// with `trace.sigma`): a warm-started sample that was on a traced
    /// branch in the previous frame is traced with its w_i raised by this
    /// much, so a branch near the threshold does not come and go from
    /// frame to frame. The boost does not wear off: such a sample stays
    /// a candidate while its w_i is at least `trace.sigma − hysteresis`,
    /// and it comes earlier in the seed order. 0 turns it off. Beyond the
    /// paper.
    pub hysteresis: f64,
    /// Scale of the displacement field that carries each neighbour
    /// frame's aligned points onto the centre frame's (`flowed`, private),
    /// as a fraction of the diagonal; 0 turns it off. Beyond the paper:
    /// the rigid alignment follows the torso, and swinging limbs blur in
    /// the window without it.
    pub flow: f64,
    /// Every this many frames (by frame index; 0: never), when the frame
    /// is warm-started (not the first frame, not after a gap, not with
    /// `warm_start` false), also contract the frame's own points alone
    /// from a cold start (what the frame extracted by itself gives) and
    /// take in the branches it traces where no traced warm branch is
    /// (`adopt`, private): a part that the warm samples left while it was
    /// hidden, or never reached, comes back when the frame shows it again.
    /// Beyond the paper.
    pub adopt_every: usize,
}

impl Default for InitialParams {
    /// The paper's uniform parameters, as the propagation uses them: no
    /// hysteresis, no displacement field, no adoption, and at most
    /// [`PROPAGATION_WARM_ITERATIONS`] steps from a warm start (the merge
    /// of eq. 9 weighs each frame's own evidence against a propagated
    /// skeleton that carries the past already). [`InitialParams::steady`]
    /// is the preset for `--mode initial`.
    fn default() -> Self {
        InitialParams {
            samples: 300,
            h: 0.08,
            iterations: 5,
            warm_iterations: PROPAGATION_WARM_ITERATIONS,
            warm_start: true,
            mu: 0.35,
            omega: [0.5, 0.5],
            similarity: 0.01,
            trace: TraceParams {
                sigma: 0.7,
                ..TraceParams::default()
            },
            spacing: 0.012,
            hysteresis: 0.0,
            flow: 0.0,
            adopt_every: 0,
        }
    }
}

/// Most contraction steps from a warm start in the propagation: the fourth
/// step of [`InitialParams::steady`] does not show in the propagated
/// skeletons and costs the live path a sizeable share of its time.
pub const PROPAGATION_WARM_ITERATIONS: usize = 3;

impl InitialParams {
    /// The preset of `--mode initial`, where the initial skeletons are the
    /// output: [`Self::default`] with tracing hysteresis 0.2, the
    /// displacement field at 0.02 of the diagonal, a branch adopted from a
    /// cold start every third frame and four warm steps, so that branches
    /// near the threshold do not come and go from frame to frame.
    pub fn steady() -> Self {
        InitialParams {
            warm_iterations: 4,
            hysteresis: 0.2,
            flow: 0.02,
            adopt_every: 3,
            ..Self::default()
        }
    }
}

/// An initial skeleton and the contracted samples behind it (the next
/// frame's warm start).
#[derive(Debug, Clone, Default)]
pub struct Initial {
    /// Traced branches only; may be incomplete and disconnected.
    pub skeleton: Skeleton,
    /// Contracted samples, in the frame's coordinates.
    pub samples: Vec<Point>,
    /// Per sample (same length and order as `samples`): on a traced
    /// branch (samples absorbed beside a branch are not).
    pub traced: Vec<bool>,
}

/// The warm start of a frame's extraction: the previous frame's contracted
/// samples, moved into this frame's coordinates, and which of them were on
/// a traced branch there.
#[derive(Debug, Clone, Default)]
pub struct Warm {
    /// Samples, in this frame's coordinates.
    pub samples: Vec<Point>,
    /// Per sample (same length and order as `samples`): on a traced
    /// branch of the previous frame.
    pub traced: Vec<bool>,
}

impl Initial {
    /// This frame's samples as the next frame's warm start; `to_prev` is
    /// the next frame's rigid alignment onto this one
    /// ([`WindowFrame::to_prev`]), which is inverted.
    pub fn warm_start(&self, to_prev: &Rigid) -> Warm {
        let back = to_prev.inverse();
        Warm {
            samples: self.samples.iter().map(|p| back.apply(p)).collect(),
            traced: self.traced.clone(),
        }
    }
}

/// ψ_t, the temporal distance factor of frame `t` for frame `s`.
pub fn temporal_weight(dt: i64) -> f64 {
    (-(dt * dt) as f64 / 2.0).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// φ_t, the frame-similarity factor of an ICP residual `d` (fraction of the
/// diagonal) with residual scale `scale`.
pub fn similarity_weight(d: f64, scale: f64) -> f64 {
    (-(d * d) / (2.0 * scale * scale)).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// The window's input points in the centre frame's coordinates, all
/// frames in one tree, each point with its frame's ψφ.
struct Pooled {
    points: Vec<Point>,
    tree: PointTree,
    /// ψ_t φ_t of the point's frame.
    weight: Vec<f64>,
    /// ψ_t φ_t times the point's inverse density.
    density_weight: Vec<f64>,
}

/// The spatio-temporal initial skeleton of `w.center` (which must be a
/// frame, not an error). `warm`: the previous frame's extraction
/// ([`Initial::warm_start`]). Deterministic for a seed (which also draws
/// the cold start of [`InitialParams::adopt_every`]).
pub fn initial_skeleton(
    w: &Windowed,
    warm: Option<&Warm>,
    p: &InitialParams,
    seed: u64,
) -> Initial {
    let Ok(center) = &w.center else {
        return Initial::default();
    };
    let diag = center.diag;
    if center.frame.points.len() < 4 || diag <= 0.0 {
        return Initial::default();
    }
    let h = p.h * diag;
    let pool = pooled(center, &w.neighbours, p, diag);
    let warm = warm.filter(|w| p.warm_start && !w.samples.is_empty());
    debug_assert!(warm.is_none_or(|w| w.traced.len() == w.samples.len()));
    let Some(warm) = warm else {
        let (x, chains) = cold_start(center, &pool, h, p, seed, diag);
        return assemble(x, chains, p, diag);
    };
    let (mut x, mut wdir, dir) =
        contract(warm.samples.clone(), &pool, h, p, p.warm_iterations, false);
    for (w, &t) in wdir.iter_mut().zip(&warm.traced) {
        if t {
            *w += p.hysteresis;
        }
    }
    let mut chains = trace(&x, &wdir, &dir, h, p, diag);
    if p.adopt_every > 0 && center.frame.index % p.adopt_every == 0 {
        let alone = pooled(center, &[], p, diag);
        let (cx, cold_chains) = cold_start(center, &alone, h, p, seed, diag);
        adopt(&mut x, &mut chains, &cx, &cold_chains, 0.5 * h);
    }
    assemble(x, chains, p, diag)
}

/// A cold start of the centre frame contracted over `pool` for
/// `p.iterations` steps: the samples and the chains traced through them.
fn cold_start(
    center: &WindowFrame,
    pool: &Pooled,
    h: f64,
    p: &InitialParams,
    seed: u64,
    diag: f64,
) -> (Vec<Point>, Vec<Vec<usize>>) {
    let (x, wdir, dir) = contract(
        cold_samples(center, p, seed),
        pool,
        h,
        p,
        p.iterations,
        true,
    );
    let chains = trace(&x, &wdir, &dir, h, p, diag);
    (x, chains)
}

/// `p.samples` points of the centre frame (all of them when it has fewer)
/// drawn at random with `seed`: a cold start.
fn cold_samples(center: &WindowFrame, p: &InitialParams, seed: u64) -> Vec<Point> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let n = p.samples.min(center.frame.points.len());
    let mut pick = rand::seq::index::sample(&mut rng, center.frame.points.len(), n).into_vec();
    pick.sort_unstable();
    pick.iter().map(|&i| center.frame.points[i]).collect()
}

/// `steps` fixed-point steps of eq. (2) from `x` (the first one a weighted
/// mean when `cold`): the moved samples, and the w_i and principal
/// directions of the last step's starting positions (1/3 and x̂ when
/// `steps` is 0).
fn contract(
    mut x: Vec<Point>,
    pool: &Pooled,
    h: f64,
    p: &InitialParams,
    steps: usize,
    cold: bool,
) -> (Vec<Point>, Vec<f64>, Vec<Vector>) {
    let mut dir = vec![Vector::x(); x.len()];
    let mut wdir = vec![1.0 / 3.0; x.len()];
    for it in 0..steps {
        (x, wdir, dir) = st_step(&x, pool, h, p, cold && it == 0);
    }
    (x, wdir, dir)
}

/// The branches traced through contracted samples `x` with w_i `wdir`.
fn trace(
    x: &[Point],
    wdir: &[f64],
    dir: &[Vector],
    h: f64,
    p: &InitialParams,
    diag: f64,
) -> Vec<Vec<usize>> {
    let radius = vec![0.5 * h; x.len()];
    let d = Directional {
        samples: x,
        sigma: wdir,
        direction: dir,
        radius: &radius,
    };
    let mut used = vec![false; x.len()];
    trace_branches(&d, &mut used, p.spacing * diag, &p.trace, &|_, _| true).chains
}

/// Takes into `x` (warm-started samples, `chains` traced through them) the
/// chains of a cold start (`cold`, `cold_chains`) of which fewer than half
/// the samples lie within `cover` (input units) of a sample on a traced
/// warm chain: a part the warm samples had lost (they left it while it was
/// hidden, or never reached it) that the frame's own fresh samples find.
/// Each adopted sample replaces an untraced warm one, the most crowded
/// first (nearest other sample), so the count stays; a chain for which
/// too few are left is skipped. The adopted chains are appended to
/// `chains`, so they are traced in the next frame with the hysteresis of
/// the others. Beyond the paper.
fn adopt(
    x: &mut [Point],
    chains: &mut Vec<Vec<usize>>,
    cold: &[Point],
    cold_chains: &[Vec<usize>],
    cover: f64,
) {
    let mut on = vec![false; x.len()];
    for &i in chains.iter().flatten() {
        on[i] = true;
    }
    let traced: Vec<Point> = (0..x.len()).filter(|&i| on[i]).map(|i| x[i]).collect();
    let tree = PointTree::new(&traced);
    let all = PointTree::new(x);
    let mut free: Vec<(f64, usize)> = (0..x.len())
        .filter(|&i| !on[i])
        .map(|i| {
            let d = all
                .nearest_n(&x[i], 2)
                .get(1)
                .map_or(f64::INFINITY, |&(_, d)| d);
            (d, i)
        })
        .collect();
    free.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut next = 0;
    for c in cold_chains {
        let covered = c
            .iter()
            .filter(|&&i| tree.nearest(&cold[i]).is_some_and(|(_, d)| d <= cover))
            .count();
        if 2 * covered >= c.len() || free.len() - next < c.len() {
            continue;
        }
        let slots: Vec<usize> = free[next..next + c.len()].iter().map(|&(_, i)| i).collect();
        next += c.len();
        for (&s, &i) in slots.iter().zip(c) {
            x[s] = cold[i];
        }
        chains.push(slots);
    }
}

/// The initial skeleton of samples `x` and the chains traced through them.
fn assemble(x: Vec<Point>, chains: Vec<Vec<usize>>, p: &InitialParams, diag: f64) -> Initial {
    let mut edges = Vec::new();
    let mut keep = vec![false; x.len()];
    for c in &chains {
        edges.extend(c.windows(2).map(|w| [w[0], w[1]]));
        c.iter().for_each(|&i| keep[i] = true);
    }
    let chains = crate::geometry::graph_ops::keep_nodes(&Skeleton::new(x.clone(), edges), &keep);
    let skeleton = crate::geometry::graph_ops::smooth(
        &crate::geometry::graph_ops::resample(&chains, p.spacing * diag),
        0.5,
        3,
    );
    Initial {
        skeleton,
        samples: x,
        traced: keep,
    }
}

/// The centre's coarse points and its `neighbours`' moved onto it, with ψφ.
fn pooled(center: &WindowFrame, neighbours: &[Neighbour], p: &InitialParams, diag: f64) -> Pooled {
    let s = center.frame.index as i64;
    let mut points = center.coarse.clone();
    let w0 = temporal_weight(0) * similarity_weight(0.0, p.similarity);
    let mut weight = vec![w0; points.len()];
    let mut density_weight: Vec<f64> = center.coarse_inv_density.iter().map(|d| d * w0).collect();
    for n in neighbours {
        let dt = n.frame.frame.index as i64 - s;
        let wt = temporal_weight(dt) * similarity_weight(n.residual / diag, p.similarity);
        let moved: Vec<Point> = n
            .frame
            .coarse
            .iter()
            .map(|q| n.to_center.apply(q))
            .collect();
        let moved = if p.flow > 0.0 {
            flowed(&moved, &center.coarse, &center.coarse_tree, p.flow * diag)
        } else {
            moved
        };
        points.extend(moved);
        weight.extend(std::iter::repeat_n(wt, n.frame.coarse.len()));
        density_weight.extend(n.frame.coarse_inv_density.iter().map(|d| d * wt));
    }
    Pooled {
        tree: PointTree::new(&points),
        points,
        weight,
        density_weight,
    }
}

/// Anchors of the displacement field in [`flowed`].
const FLOW_ANCHORS: usize = 128;

/// `points` (a neighbour frame's, rigidly aligned onto the centre frame)
/// moved by a smooth displacement field towards the centre frame's points
/// `target` (`tree` over them), beyond the paper: each point's offset to
/// its nearest target point, averaged with Gaussian weights of scale
/// `radius` (input units) round [`FLOW_ANCHORS`] anchors strided over
/// `points`; every point then moves by the inverse-distance blend of its
/// four nearest anchors' displacements. What the rigid alignment leaves of
/// a limb's own motion (the walker's swinging legs, which otherwise blur
/// in the window and are traced less often than in the frame alone) is
/// taken out; the spread of the points round a limb is kept (the offsets
/// are averaged over a patch, not snapped point by point). Same length
/// and order as `points`.
fn flowed(points: &[Point], target: &[Point], tree: &PointTree, radius: f64) -> Vec<Point> {
    if points.len() < 8 || target.is_empty() || radius <= 0.0 {
        return points.to_vec();
    }
    let offsets: Vec<Vector> = points
        .par_iter()
        .map(|q| {
            tree.nearest(q)
                .map_or(Vector::zeros(), |(j, _)| target[j] - q)
        })
        .collect();
    let anchors = crate::geometry::icp::strided(points, FLOW_ANCHORS);
    let near = PointTree::new(points);
    let r2 = radius * radius;
    let field: Vec<Vector> = anchors
        .par_iter()
        .map(|a| {
            let (mut sum, mut wsum) = (Vector::zeros(), 0.0);
            near.within(a, 2.5 * radius, |k, d2| {
                let w = (-0.5 * d2 / r2).exp();
                sum += offsets[k] * w;
                wsum += w;
            });
            if wsum > 0.0 {
                sum / wsum
            } else {
                Vector::zeros()
            }
        })
        .collect();
    let anchor_tree = PointTree::new(&anchors);
    points
        .par_iter()
        .map(|q| {
            let (mut sum, mut wsum) = (Vector::zeros(), 0.0);
            for (k, d) in anchor_tree.nearest_n(q, 4) {
                let w = 1.0 / (d + 1e-3 * radius);
                sum += field[k] * w;
                wsum += w;
            }
            q + sum / wsum
        })
        .collect()
}

/// One fixed-point step of eq. (2) for every sample: new positions, w_i and
/// principal directions (at the old positions).
fn st_step(
    x: &[Point],
    pool: &Pooled,
    h: f64,
    p: &InitialParams,
    mean: bool,
) -> (Vec<Point>, Vec<f64>, Vec<Vector>) {
    let tree = PointTree::new(x);
    let out: Vec<(Point, f64, Vector)> = (0..x.len())
        .into_par_iter()
        .map(|i| {
            let (sigma, dir, rep) = among_samples(i, x, &tree, h);
            let (a, cov, cw) = attract(&x[i], pool, h, mean);
            let (sigma_bar, _) = principal(&cov, cw);
            let wi = p.omega[0] * sigma + p.omega[1] * sigma_bar;
            let r = along_branch(rep, wi, &dir);
            (a.unwrap_or(x[i]) + r * (p.mu * wi), wi, dir)
        })
        .collect();
    (
        out.iter().map(|o| o.0).collect(),
        out.iter().map(|o| o.1).collect(),
        out.iter().map(|o| o.2).collect(),
    )
}

/// Directionality σ_i, principal direction and repulsion of sample `i` in
/// one pass over its neighbours among the samples (what
/// [`crate::median::l1_median::directionality`] and [`repulsion`] give separately).
fn among_samples(i: usize, x: &[Point], tree: &PointTree, h: f64) -> (f64, Vector, Vector) {
    let xi = x[i];
    let mut c = Matrix3::zeros();
    let (mut cw, mut rw) = (0.0, 0.0);
    let mut rep = Vector::zeros();
    let eps2 = (1e-9 * h) * (1e-9 * h);
    tree.within(&xi, h, |k, r2| {
        if k == i {
            return;
        }
        let d = x[k] - xi;
        let th = theta(r2, h);
        c.ger(th, &d, &d, 1.0);
        cw += th;
        if r2 >= eps2 {
            let b = th / r2;
            rep -= d * b;
            rw += b;
        }
    });
    let (sigma, dir) = principal(&c, cw);
    (
        sigma,
        dir,
        if rw > 0.0 { rep / rw } else { Vector::zeros() },
    )
}

/// The attraction term of eq. (2) at `x`, and the weighted scatter of the
/// spatio-temporal neighbourhood (for σ̄_i), in one pass over the window's
/// points.
fn attract(x: &Point, pool: &Pooled, h: f64, mean: bool) -> (Option<Point>, Matrix3<f64>, f64) {
    let mut acc = Vector::zeros();
    let mut wsum = 0.0;
    let mut cov = Matrix3::zeros();
    let mut cw = 0.0;
    let eps = 1e-9 * h;
    // θ is below 4% beyond 0.9 h: the points there are left out.
    let reach = 0.9 * h;
    pool.tree.within(x, reach, |j, r2| {
        let th = theta(r2, h);
        let q = pool.points[j];
        let d = q - x;
        let tw = th * pool.weight[j];
        cov.ger(tw, &d, &d, 1.0);
        cw += tw;
        let base = th * pool.density_weight[j];
        let wj = if mean {
            base
        } else {
            let r = r2.sqrt();
            if r > eps {
                base / r
            } else {
                return;
            }
        };
        acc += q.coords * wj;
        wsum += wj;
    });
    ((wsum > 0.0).then(|| Point::from(acc / wsum)), cov, cw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_fall_with_time_and_residual() {
        assert!(temporal_weight(0) > temporal_weight(1));
        assert!(temporal_weight(1) > temporal_weight(2));
        assert_eq!(temporal_weight(-1), temporal_weight(1));
        assert!(similarity_weight(0.0, 0.01) > similarity_weight(0.02, 0.01));
    }

    #[test]
    fn the_flow_carries_a_part_that_moved_and_leaves_the_rest() {
        // A tube along x (radius 0.05, length 1); the neighbour's copy has
        // its far end (x > 0.6) moved 0.01 sideways, as a limb the rigid
        // alignment did not follow.
        let tube: Vec<Point> = (0..200)
            .flat_map(|i| {
                (0..16).map(move |k| {
                    let a = k as f64 * std::f64::consts::TAU / 16.0;
                    Point::new(i as f64 / 199.0, 0.05 * a.cos(), 0.05 * a.sin())
                })
            })
            .collect();
        let shift = Vector::new(0.0, 0.01, 0.0);
        let moved: Vec<Point> = tube
            .iter()
            .map(|p| if p.x > 0.6 { p + shift } else { *p })
            .collect();
        let tree = PointTree::new(&tube);
        let out = flowed(&moved, &tube, &tree, 0.02);
        assert_eq!(out.len(), moved.len());
        let (mut far, mut n) = (0.0, 0);
        for (i, p) in out.iter().enumerate() {
            let off = (p - tube[i]).norm();
            if tube[i].x > 0.7 {
                far += off;
                n += 1;
            } else if tube[i].x < 0.5 {
                assert!(off < 1e-3, "a part that did not move stays: {off}");
            }
        }
        // Nearest-point offsets round a ring average half the shift
        // across it: one pass takes out about half.
        assert!(far / n as f64 <= 0.7 * 0.01, "{}", far / n as f64);
    }

    /// The jitter (eval's metric, fraction of the diagonal) of the initial
    /// skeletons of 20 frames of the synthetic quadruped, r = 2.
    fn jitter_with(hysteresis: f64) -> f64 {
        use crate::lab::synth::{Shape, Synth, SynthOptions};
        use crate::output::event::{Event, SkeletonEvent, Stage};
        use crate::window::{Window, WindowParams};
        let opts = SynthOptions {
            frames: 20,
            ..Default::default()
        };
        let synth = Synth::new(Shape::Quadruped, &opts);
        let frames = (0..20).map(|t| crate::types::Frame::new(t, "synth", synth.frame_points(t)));
        let p = InitialParams {
            hysteresis,
            adopt_every: 0,
            ..InitialParams::steady()
        };
        let mut warm: Option<Initial> = None;
        let mut events = Vec::new();
        for w in Window::run(frames, WindowParams::default()) {
            let c = w.center.as_ref().unwrap();
            let start = warm
                .as_ref()
                .zip(c.to_prev)
                .map(|(last, (_, a))| last.warm_start(&a.transform));
            let out = initial_skeleton(&w, start.as_ref(), &p, c.frame.index as u64);
            events.push(Event::Skeleton(SkeletonEvent::new(
                &c.frame,
                Stage::Initial,
                false,
                &out.skeleton,
            )));
            assert_eq!(out.traced.len(), out.samples.len());
            assert!(out.traced.iter().any(|&t| t), "frame {}", c.frame.index);
            warm = Some(out);
        }
        crate::lab::eval::evaluate(synth.ground_truth(), &events, Stage::Initial).jitter
    }

    /// How much of the bone ending at joint `leaf` in frame `t` lies within
    /// 3 % of the diagonal of `s`'s nodes (fraction of 41 points along it).
    fn bone_cover(gt: &crate::lab::gt::GroundTruth, t: usize, leaf: usize, s: &Skeleton) -> f64 {
        let j = &gt.frames[t];
        let (a, b) = (
            Point::from(j[gt.parents[leaf] as usize]),
            Point::from(j[leaf]),
        );
        let tree = PointTree::new(&s.nodes);
        let n = 40;
        let near = (0..=n)
            .filter(|&k| {
                let q = a + (b - a) * (k as f64 / n as f64);
                tree.nearest(&q).is_some_and(|(_, d)| d < 0.03 * gt.diag)
            })
            .count();
        near as f64 / (n + 1) as f64
    }

    #[test]
    fn a_cold_start_gives_back_a_branch_the_warm_samples_lost() {
        use crate::lab::synth::{Shape, Synth, SynthOptions};
        use crate::window::{Window, WindowParams};
        let opts = SynthOptions {
            frames: 6,
            ..Default::default()
        };
        let synth = Synth::new(Shape::Quadruped, &opts);
        let gt = synth.ground_truth();
        let frames = (0..6).map(|t| crate::types::Frame::new(t, "synth", synth.frame_points(t)));
        let windows = Window::run(frames, WindowParams::default());
        let p = InitialParams {
            adopt_every: 0,
            ..InitialParams::steady()
        };
        let adopting = InitialParams {
            adopt_every: 1,
            ..p
        };
        let first = initial_skeleton(&windows[0], None, &p, 1);
        let c = windows[1].center.as_ref().unwrap();
        let warm = first.warm_start(&c.to_prev.unwrap().1.transform);
        for (leaf, name) in gt.joints.iter().enumerate() {
            if !name.starts_with("foot_") {
                continue;
            }
            let j = &gt.frames[1];
            let knee = Point::from(j[gt.parents[leaf] as usize]);
            let foot = Point::from(j[leaf]);
            // The warm samples lose this leg below the knee: each one
            // there is moved onto a sample elsewhere.
            let mut lost = warm.clone();
            let far: Vec<Point> = lost
                .samples
                .iter()
                .copied()
                .filter(|q| (q - foot).norm() > 0.3 * gt.diag)
                .collect();
            let mut k = 0;
            for (q, t) in lost.samples.iter_mut().zip(lost.traced.iter_mut()) {
                let along = (q.coords - knee.coords).dot(&(foot - knee).normalize());
                if (*q - foot).norm() < 0.25 * gt.diag && along > -0.02 * gt.diag {
                    *q = far[k % far.len()];
                    *t = false;
                    k += 1;
                }
            }
            let kept = initial_skeleton(&windows[1], Some(&lost), &p, 2);
            let adopted = initial_skeleton(&windows[1], Some(&lost), &adopting, 2);
            let whole = initial_skeleton(&windows[1], Some(&warm), &p, 2);
            // The other legs stay (the removal reaches into the other
            // hind leg, hence the looser bound).
            for f in (0..gt.joints.len()).filter(|&f| gt.joints[f].starts_with("foot_")) {
                let a = bone_cover(gt, 1, f, &adopted.skeleton);
                assert!(a > 0.6, "{name} removed: {} {a}", gt.joints[f]);
            }
            // A leg the warm samples hold is not taken in twice: about as
            // many skeleton nodes along it with adoption as without.
            let again = initial_skeleton(&windows[1], Some(&warm), &adopting, 2);
            let (once, twice) = (
                bone_nodes(gt, 1, leaf, &whole.skeleton),
                bone_nodes(gt, 1, leaf, &again.skeleton),
            );
            assert!(
                twice <= once + 2,
                "{name}: {once} nodes, {twice} with adoption"
            );
            let (whole, kept, adopted) = (
                bone_cover(gt, 1, leaf, &whole.skeleton),
                bone_cover(gt, 1, leaf, &kept.skeleton),
                bone_cover(gt, 1, leaf, &adopted.skeleton),
            );
            // The whole warm start holds the leg, the one without it misses
            // it, and the cold start gives most of it back.
            assert!(whole > 0.9 && kept < 0.2, "{name}: {whole} {kept}");
            assert!(adopted > 0.5, "{name}: {adopted} with the cold start");
        }
    }

    /// How many of `s`'s nodes lie within 3 % of the diagonal of the bone
    /// ending at joint `leaf` in frame `t`.
    fn bone_nodes(gt: &crate::lab::gt::GroundTruth, t: usize, leaf: usize, s: &Skeleton) -> usize {
        let j = &gt.frames[t];
        let (a, b) = (
            Point::from(j[gt.parents[leaf] as usize]),
            Point::from(j[leaf]),
        );
        s.nodes
            .iter()
            .filter(|q| {
                (*q - crate::lab::eval::closest_on_segment(q, &a, &b)).norm() < 0.03 * gt.diag
            })
            .count()
    }

    #[test]
    fn hysteresis_steadies_the_branches() {
        let (with, without) = (jitter_with(0.2), jitter_with(0.0));
        assert!(
            with < 0.8 * without,
            "jitter {with} with hysteresis, {without} without"
        );
    }
}
