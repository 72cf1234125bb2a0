//! Branches that leave a junction side by side, zipped into one: where two
//! curves of a skeleton run together inside one part of the body, closer
//! to each other than the part is thick, they draw that part twice.
//!
//! A thick torso's medial paths from several limbs often reach one deep
//! junction and run to it together (a lizard's legs and tail, an
//! elephant's hind legs): a star whose rays lie side by side, about
//! twice the body's length in curves and no fork where the limbs part.
//! Zipping a pair replaces the stretch the two share by their midline and
//! moves their fork to where they part, so the star becomes the tree of a
//! spine and its limbs. Two limbs that merely start at one fork (thighs
//! at the pelvis, fingers at a palm) are about two of their radii apart
//! as soon as they leave it and are not zipped.

use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// Two branches run side by side while their nodes at equal steps from
/// the junction are at most this many times the body's depth at their
/// midpoint apart: both lie inside one part, near its axis.
pub const SIDE_BY_SIDE_DEPTHS: f64 = 0.5;

/// A shared stretch is zipped only when it is at least this many times
/// the depth at its junction long: two limbs that part at 10° or more
/// are farther apart than [`SIDE_BY_SIDE_DEPTHS`] within it
/// (0.5 / (2 sin 5°) ≈ 2.9).
pub const MIN_STRETCH_DEPTHS: f64 = 3.0;

/// One zip: the two chains from their junction and how many inner nodes
/// of each (from the junction) they share, and how long that stretch is.
struct Zip {
    a: Vec<usize>,
    b: Vec<usize>,
    shared: usize,
    stretch: f64,
}

/// The longest zip `s` allows, if any (ties to the first found, junctions
/// in index order: deterministic).
fn longest_zip(s: &Skeleton, depth: &dyn Fn(&Point) -> f64) -> Option<Zip> {
    let branches = s.branches();
    let deg = s.degrees();
    let mut best: Option<Zip> = None;
    for j in (0..s.len()).filter(|&j| deg[j] >= 3) {
        // Every branch at `j`, from `j` out (a loop at `j` both ways).
        let mut chains: Vec<Vec<usize>> = Vec::new();
        for b in &branches {
            if b[0] == j {
                chains.push(b.clone());
            }
            if b.last() == Some(&j) {
                chains.push(b.iter().rev().copied().collect());
            }
        }
        for x in 0..chains.len() {
            for y in x + 1..chains.len() {
                let (a, b) = (&chains[x], &chains[y]);
                // Two chains that end at the same node (a loop, or one
                // branch taken both ways) are not a pair of limbs.
                if a.last() == b.last() {
                    continue;
                }
                // Inner nodes only: each keeps at least its far end.
                let most = (a.len() - 1).min(b.len() - 1);
                let mut shared = 0;
                for i in 1..most {
                    let (p, q) = (s.nodes[a[i]], s.nodes[b[i]]);
                    let mid = nalgebra::center(&p, &q);
                    if (p - q).norm() > SIDE_BY_SIDE_DEPTHS * depth(&mid) {
                        break;
                    }
                    shared = i;
                }
                if shared == 0 {
                    continue;
                }
                let stretch = s
                    .path_length(&a[..=shared])
                    .min(s.path_length(&b[..=shared]));
                if stretch < MIN_STRETCH_DEPTHS * depth(&s.nodes[j]) {
                    continue;
                }
                if best.as_ref().is_none_or(|z| stretch > z.stretch) {
                    best = Some(Zip {
                        a: a.clone(),
                        b: b.clone(),
                        shared,
                        stretch,
                    });
                }
            }
        }
    }
    best
}

/// `s` with every pair of branches that leave a junction side by side
/// ([`SIDE_BY_SIDE_DEPTHS`], for at least [`MIN_STRETCH_DEPTHS`]) zipped,
/// the longest shared stretch first: the first chain's shared nodes move
/// to the midpoints of the two chains' nodes at equal steps from the
/// junction, the second's are removed, and what is left of the second is
/// joined to the end of the zipped stretch (the fork moved to where the
/// two part). `depth(x)` is the body's depth at `x` (input units); chains
/// are compared node by node, so `s` should have evenly spaced nodes
/// ([`crate::geometry::graph_ops::resample`]). Ids are renumbered `0..n`.
pub fn zipped(s: &Skeleton, depth: &dyn Fn(&Point) -> f64) -> Skeleton {
    let mut s = s.clone();
    // Each zip removes at least one node.
    for _ in 0..s.len() {
        let Some(z) = longest_zip(&s, depth) else {
            break;
        };
        let mut keep = vec![true; s.len()];
        for i in 1..=z.shared {
            s.nodes[z.a[i]] = nalgebra::center(&s.nodes[z.a[i]], &s.nodes[z.b[i]]);
            keep[z.b[i]] = false;
        }
        let (fork, rest) = (z.a[z.shared], z.b[z.shared + 1]);
        let edge = [fork.min(rest), fork.max(rest)];
        if !s
            .edges
            .iter()
            .any(|e| [e[0].min(e[1]), e[0].max(e[1])] == edge)
        {
            s.edges.push(edge);
        }
        s = crate::geometry::graph_ops::keep_nodes(&s, &keep);
    }
    s.ids = (0..s.len() as u64).collect();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A junction at the origin with a chain of `n` nodes `step` apart
    /// along each of `dirs` (unit vectors).
    fn star(dirs: &[[f64; 3]], n: usize, step: f64) -> Skeleton {
        let mut nodes = vec![Point::origin()];
        let mut edges = Vec::new();
        for d in dirs {
            let mut last = 0;
            for k in 1..=n {
                let t = k as f64 * step;
                nodes.push(Point::new(d[0] * t, d[1] * t, d[2] * t));
                edges.push([last, nodes.len() - 1]);
                last = nodes.len() - 1;
            }
        }
        Skeleton::new(nodes, edges)
    }

    /// Two rays that run 0.01 apart for half their length, then part, in
    /// a body 0.03 deep: zipped into a trunk and a fork where they part;
    /// a third ray at right angles to them is left alone.
    #[test]
    fn rays_side_by_side_become_a_trunk_and_a_fork() {
        let step = 0.01;
        let mut s = star(
            &[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            40,
            step,
        );
        // The second ray: 0.01 beside the first for 20 nodes, then away.
        for k in 1..=40 {
            let t = k as f64 * step;
            let off = if k <= 20 {
                0.01
            } else {
                0.01 + (k - 20) as f64 * step
            };
            s.nodes[40 + k] = Point::new(t, 0.0, off);
        }
        let z = zipped(&s, &|_| 0.03);
        let t = z.topology();
        assert_eq!(z.len(), s.len() - 20, "the second ray's shared nodes go");
        assert_eq!(t.endpoints, 3);
        // The old junction is a chain node of the trunk and the third ray.
        assert_eq!(t.junctions, 1, "{t:?}");
        assert_eq!(t.loops, 0);
        // The new fork is where the two part, 0.2 from the old one.
        let deg = z.degrees();
        let forks: Vec<Point> = (0..z.len())
            .filter(|&i| deg[i] == 3)
            .map(|i| z.nodes[i])
            .collect();
        assert!(
            forks
                .iter()
                .any(|f| (f.x - 0.2).abs() < 1e-9 && (f.z - 0.005).abs() < 1e-9),
            "{forks:?}"
        );
    }

    /// Rays that part at once (60° apart) are not zipped, nor are rays in
    /// a body too thin for them to lie side by side in.
    #[test]
    fn parting_rays_and_thin_bodies_stay() {
        let s = star(
            &[[1.0, 0.0, 0.0], [0.5, 0.866, 0.0], [-1.0, 0.0, 0.0]],
            30,
            0.01,
        );
        assert_eq!(zipped(&s, &|_| 0.05).nodes, s.nodes);
        let mut close = star(
            &[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
            30,
            0.01,
        );
        for k in 1..=30 {
            close.nodes[30 + k].z = 0.01;
        }
        assert_eq!(zipped(&close, &|_| 0.01).len(), close.len());
    }
}
