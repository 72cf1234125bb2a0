//! Skeleton branch detection and tracing (Huang et al. 2013, §4): chains
//! of highly directional contracted samples, followed along their
//! principal direction.

use crate::geometry::kdtree::PointTree;
use crate::types::{Point, Vector};

/// Parameters of [`trace_branches`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TraceParams {
    /// Samples with directionality σ at least this are branch candidates.
    pub sigma: f64,
    /// Fewest samples a branch has.
    pub min_len: usize,
    /// Largest angle between the tracing direction and the step to the next
    /// sample, in degrees.
    pub max_angle_deg: f64,
    /// Free samples closer than this to a chain sample are absorbed by the
    /// chain (removed as redundant), which also sets the chain's spacing;
    /// fraction of the diagonal.
    pub absorb: f64,
}

impl Default for TraceParams {
    fn default() -> Self {
        TraceParams {
            sigma: 0.9,
            min_len: 5,
            max_angle_deg: 35.0,
            absorb: 0.012,
        }
    }
}

/// Branches found by [`trace_branches`].
#[derive(Debug, Clone, Default)]
pub struct Traced {
    /// Chains of sample indices, in order along each chain.
    pub chains: Vec<Vec<usize>>,
    /// Samples absorbed by a chain: redundant, to be removed.
    pub absorbed: Vec<usize>,
}

/// Contracted samples as tracing sees them.
#[derive(Clone, Copy)]
pub struct Directional<'a> {
    /// Sample positions.
    pub samples: &'a [Point],
    /// Directionality σ of each sample.
    pub sigma: &'a [f64],
    /// Principal direction of each sample (unit).
    pub direction: &'a [Vector],
    /// How far a chain may step from each sample (input units).
    pub radius: &'a [f64],
}

/// Traces branches through the samples not yet `used`: seeds are the
/// candidates (σ ≥ `p.sigma`) in order of decreasing σ; from a seed the
/// chain grows both ways along the principal direction. At each chain
/// sample every free sample within `absorb` (input units) is absorbed, and
/// so is every free sample beside it — within half the sample's `radius`
/// of the chain's line and no more than `absorb` along it — so one branch
/// is traced once, not as parallel chains; then the chain steps to the
/// nearest candidate within `radius` inside the cone of
/// `p.max_angle_deg`, its direction following the chain; a step must pass
/// `valid(from, to)` (for instance: the two samples are close along the
/// surface). Chains shorter than `p.min_len` are dropped (and absorb
/// nothing). Marks the samples it takes or absorbs in `used`.
pub fn trace_branches(
    d: &Directional,
    used: &mut [bool],
    absorb: f64,
    p: &TraceParams,
    valid: &dyn Fn(usize, usize) -> bool,
) -> Traced {
    let Directional {
        samples,
        sigma,
        direction,
        radius,
    } = *d;
    let tree = PointTree::new(samples);
    let cos_max = p.max_angle_deg.to_radians().cos();
    let mut seeds: Vec<usize> = (0..samples.len())
        .filter(|&i| !used[i] && sigma[i] >= p.sigma)
        .collect();
    seeds.sort_by(|&a, &b| sigma[b].total_cmp(&sigma[a]).then(a.cmp(&b)));
    let mut out = Traced::default();
    let walk = Walk {
        samples,
        sigma,
        direction,
        tree: &tree,
        radius,
        absorb,
        cos_max,
        min_sigma: p.sigma,
        valid,
    };
    for s in seeds {
        if used[s] {
            continue;
        }
        used[s] = true;
        let mut absorbed = walk.absorb_around(s, &direction[s], used);
        let (forward, fa) = walk.grow(s, direction[s], used);
        let (backward, ba) = walk.grow(s, -direction[s], used);
        absorbed.extend(fa);
        absorbed.extend(ba);
        let chain: Vec<usize> = backward
            .iter()
            .rev()
            .copied()
            .chain(std::iter::once(s))
            .chain(forward)
            .collect();
        if chain.len() >= p.min_len {
            out.chains.push(chain);
            out.absorbed.extend(absorbed);
        } else {
            for &i in chain.iter().chain(&absorbed) {
                used[i] = false;
            }
        }
    }
    out.absorbed.sort_unstable();
    out
}

/// What a chain walk needs to know.
struct Walk<'a> {
    samples: &'a [Point],
    sigma: &'a [f64],
    direction: &'a [Vector],
    tree: &'a PointTree,
    radius: &'a [f64],
    absorb: f64,
    cos_max: f64,
    min_sigma: f64,
    valid: &'a dyn Fn(usize, usize) -> bool,
}

impl Walk<'_> {
    /// Marks and returns the free samples within `absorb` of sample `c`,
    /// or beside it: within `lateral` of the line through `c` along `dir`
    /// and within `absorb` along it.
    fn absorb_around(&self, c: usize, dir: &Vector, used: &mut [bool]) -> Vec<usize> {
        let mut got = Vec::new();
        let at = self.samples[c];
        let lateral = (0.5 * self.radius[c]).max(self.absorb);
        self.tree.within(&at, lateral, |j, d2| {
            if used[j] {
                return;
            }
            let axial = (self.samples[j] - at).dot(dir);
            if d2 <= self.absorb * self.absorb || axial.abs() <= self.absorb {
                got.push(j);
            }
        });
        got.sort_unstable();
        for &j in &got {
            used[j] = true;
        }
        got
    }

    /// Grows a chain from `start` along `dir`; returns the samples taken, in
    /// order, and those absorbed.
    fn grow(&self, start: usize, mut dir: Vector, used: &mut [bool]) -> (Vec<usize>, Vec<usize>) {
        let mut out = Vec::new();
        let mut absorbed = Vec::new();
        let mut cur = start;
        loop {
            let c = self.samples[cur];
            let mut cand: Vec<(f64, usize)> = Vec::new();
            self.tree.within(&c, self.radius[cur], |j, d2| {
                if used[j] || self.sigma[j] < self.min_sigma {
                    return;
                }
                let step = self.samples[j] - c;
                let len = d2.sqrt();
                if len > 0.0 && step.dot(&dir) >= self.cos_max * len {
                    cand.push((d2, j));
                }
            });
            cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let Some(&(_, next)) = cand.iter().take(4).find(|&&(_, j)| (self.valid)(cur, j)) else {
                break;
            };
            let step = (self.samples[next] - c).normalize();
            let mut pd = self.direction[next];
            if pd.dot(&step) < 0.0 {
                pd = -pd;
            }
            dir = (step + pd).normalize();
            used[next] = true;
            out.push(next);
            absorbed.extend(self.absorb_around(next, &dir, used));
            cur = next;
        }
        (out, absorbed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_line_becomes_one_spaced_chain() {
        let pts: Vec<Point> = (0..400)
            .map(|i| Point::new(i as f64 * 0.0025, 0.001 * ((i * 7) % 5) as f64, 0.0))
            .collect();
        let n = pts.len();
        let mut used = vec![false; n];
        let (sigma, dirs, radius) = (vec![0.99; n], vec![Vector::x(); n], vec![0.04; n]);
        let d = Directional {
            samples: &pts,
            sigma: &sigma,
            direction: &dirs,
            radius: &radius,
        };
        let t = trace_branches(&d, &mut used, 0.02, &TraceParams::default(), &|_, _| true);
        assert_eq!(
            t.chains.len(),
            1,
            "{:?}",
            t.chains.iter().map(|c| c.len()).collect::<Vec<_>>()
        );
        let c = &t.chains[0];
        assert!(c.len() > 30 && c.len() < 60, "{}", c.len());
        assert_eq!(c.len() + t.absorbed.len(), n);
    }

    #[test]
    fn traces_two_lines_as_two_branches() {
        let mut pts = Vec::new();
        for i in 0..20 {
            pts.push(Point::new(i as f64 * 0.1, 0.0, 0.0));
        }
        for i in 0..10 {
            pts.push(Point::new(0.0, 1.0 + i as f64 * 0.1, 0.0));
        }
        let n = pts.len();
        let mut dirs = vec![Vector::x(); 20];
        dirs.extend(vec![Vector::y(); 10]);
        let sigma = vec![0.99; n];
        let mut used = vec![false; n];
        let radius = vec![0.25; n];
        let d = Directional {
            samples: &pts,
            sigma: &sigma,
            direction: &dirs,
            radius: &radius,
        };
        let t = trace_branches(&d, &mut used, 0.01, &TraceParams::default(), &|_, _| true);
        let b = &t.chains;
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].len() + b[1].len(), 30);
        assert!(t.absorbed.is_empty());
        assert!(used.iter().all(|&u| u));
        let first: Vec<usize> = b.iter().find(|c| c.len() == 20).unwrap().clone();
        assert!(first == (0..20).collect::<Vec<_>>() || first == (0..20).rev().collect::<Vec<_>>());
    }
}
