//! Sample and branch correspondence between a complete skeleton and an
//! (incomplete) target skeleton (the paper's §5.1).
//!
//! For a node `x_i` with neighbours `x_{i−1}`, `x_{i+1}` along its branch
//! the plane through `x_i` with normal `n_i = ((x_{i+1} − x_i) + (x_i −
//! x_{i−1}))/2` (eq. 3) cuts the skeleton across; the target point nearest
//! to that plane, among the target points within `radius` of `x_i`, is its
//! match, if it lies within a quarter of `radius` of the plane (past the end
//! of a target branch nothing is). A target point keeps only its nearest
//! match. Branches with more
//! than `min_pairs` matches between them correspond, and the matches are
//! then re-estimated inside each branch pair.

use crate::geometry::kdtree::PointTree;
use crate::types::skeleton::Skeleton;
use crate::types::{Point, Vector};

/// Matches between two skeletons.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Correspondence {
    /// `(key node, target node)` pairs, at most one per target node.
    pub pairs: Vec<(usize, usize)>,
    /// `(key branch, target branch)` pairs, indices into the branch lists.
    pub branches: Vec<(usize, usize)>,
}

/// A skeleton's branches and, for every node, the branch it belongs to
/// (a junction belongs to the first branch that ends at it).
pub struct Branched<'a> {
    /// The skeleton.
    pub skeleton: &'a Skeleton,
    /// Its branches ([`Skeleton::branches`]).
    pub branches: Vec<Vec<usize>>,
    /// Branch of every node, `usize::MAX` for isolated nodes.
    pub branch_of: Vec<usize>,
    /// Unit normal of the cross-section plane at every node (eq. 3).
    pub normal: Vec<Vector>,
}

impl<'a> Branched<'a> {
    /// Decomposes `s` into branches and computes the plane normals.
    pub fn new(s: &'a Skeleton) -> Self {
        let branches = s.branches();
        let mut branch_of = vec![usize::MAX; s.len()];
        let mut normal = vec![Vector::zeros(); s.len()];
        for (b, chain) in branches.iter().enumerate() {
            for (k, &i) in chain.iter().enumerate() {
                let interior = k > 0 && k + 1 < chain.len();
                if interior || branch_of[i] == usize::MAX {
                    branch_of[i] = b;
                    let prev = chain[k.saturating_sub(1)];
                    let next = chain[(k + 1).min(chain.len() - 1)];
                    let n = ((s.nodes[next] - s.nodes[i]) + (s.nodes[i] - s.nodes[prev])) / 2.0;
                    normal[i] = n.try_normalize(1e-15).unwrap_or_else(Vector::x);
                }
            }
        }
        Branched {
            skeleton: s,
            branches,
            branch_of,
            normal,
        }
    }
}

/// Matches `key` to `target` (lengths in input units).
pub fn correspond(
    key: &Branched,
    target: &Branched,
    radius: f64,
    min_pairs: usize,
) -> Correspondence {
    let tree = PointTree::new(&target.skeleton.nodes);
    let all = |_: usize| true;
    let first = plane_matches(key, target, &tree, radius, &all);
    // Branch correspondence: the target branch with the most matches.
    let mut count: std::collections::BTreeMap<(usize, usize), usize> = Default::default();
    for &(i, j) in &first {
        let (bk, bt) = (key.branch_of[i], target.branch_of[j]);
        if bk != usize::MAX && bt != usize::MAX {
            *count.entry((bk, bt)).or_default() += 1;
        }
    }
    let mut best: std::collections::BTreeMap<usize, (usize, usize)> = Default::default();
    for (&(bk, bt), &c) in &count {
        if c > min_pairs && best.get(&bk).is_none_or(|&(_, bc)| c > bc) {
            best.insert(bk, (bt, c));
        }
    }
    let branches: Vec<(usize, usize)> = best.iter().map(|(&bk, &(bt, _))| (bk, bt)).collect();
    // Re-estimate inside each branch pair.
    let partner: std::collections::HashMap<usize, usize> = branches.iter().copied().collect();
    let inside = |i: usize, j: usize| {
        partner
            .get(&key.branch_of[i])
            .is_some_and(|&bt| target.branch_of[j] == bt)
    };
    let pairs = plane_matches_with(key, target, &tree, radius, &inside);
    Correspondence { pairs, branches }
}

fn plane_matches(
    key: &Branched,
    target: &Branched,
    tree: &PointTree,
    radius: f64,
    ok: &dyn Fn(usize) -> bool,
) -> Vec<(usize, usize)> {
    plane_matches_with(key, target, tree, radius, &|_, j| ok(j))
}

/// For every key node, the allowed target node within `radius` nearest to
/// its plane; then one key node per target node (the nearest).
fn plane_matches_with(
    key: &Branched,
    target: &Branched,
    tree: &PointTree,
    radius: f64,
    ok: &dyn Fn(usize, usize) -> bool,
) -> Vec<(usize, usize)> {
    let kn = &key.skeleton.nodes;
    let tn = &target.skeleton.nodes;
    let mut best_for_target: std::collections::BTreeMap<usize, (f64, usize)> = Default::default();
    for (i, &x) in kn.iter().enumerate() {
        if key.branch_of[i] == usize::MAX {
            continue;
        }
        let n = key.normal[i];
        let mut best: Option<(f64, usize)> = None;
        tree.within(&x, radius, |j, _| {
            if !ok(i, j) {
                return;
            }
            let plane = (tn[j] - x).dot(&n).abs();
            if plane > radius / 4.0 {
                return;
            }
            if best.is_none_or(|(b, bj)| plane < b || (plane == b && j < bj)) {
                best = Some((plane, j));
            }
        });
        if let Some((_, j)) = best {
            let d = (tn[j] - x).norm();
            if best_for_target
                .get(&j)
                .is_none_or(|&(bd, bi)| d < bd || (d == bd && i < bi))
            {
                best_for_target.insert(j, (d, i));
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> = best_for_target
        .into_iter()
        .map(|(j, (_, i))| (i, j))
        .collect();
    pairs.sort_unstable();
    pairs
}

/// Control pairs `(key point, target point)` of a correspondence.
pub fn controls(
    key: &Skeleton,
    target: &Skeleton,
    pairs: &[(usize, usize)],
) -> (Vec<Point>, Vec<Point>) {
    pairs
        .iter()
        .map(|&(i, j)| (key.nodes[i], target.nodes[j]))
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(y: f64, n: usize, z: f64) -> Vec<Point> {
        (0..n).map(|k| Point::new(k as f64 * 0.1, y, z)).collect()
    }

    #[test]
    fn parallel_lines_match_across() {
        // Key: two branches (an L); target: the same shifted a little, with
        // a different sampling.
        let mut kn = line(0.0, 11, 0.0);
        kn.extend((1..8).map(|k| Point::new(0.0, k as f64 * 0.1, 0.0)));
        let mut ke: Vec<[usize; 2]> = (0..10).map(|k| [k, k + 1]).collect();
        ke.push([0, 11]);
        ke.extend((11..17).map(|k| [k, k + 1]));
        let key = Skeleton::new(kn, ke);
        let tn: Vec<Point> = (0..14)
            .map(|k| Point::new(0.3 + k as f64 * 0.05, 0.02, 0.0))
            .collect();
        let target = Skeleton::new(tn, (0..13).map(|k| [k, k + 1]).collect());
        let (kb, tb) = (Branched::new(&key), Branched::new(&target));
        let c = correspond(&kb, &tb, 0.1, 4);
        assert_eq!(c.branches.len(), 1, "{c:?}");
        assert!(c.pairs.len() >= 5);
        for &(i, j) in &c.pairs {
            assert!(
                (key.nodes[i].x - target.nodes[j].x).abs() < 0.03,
                "{i}->{j}"
            );
        }
        let mut seen = std::collections::HashSet::new();
        assert!(
            c.pairs.iter().all(|&(_, j)| seen.insert(j)),
            "one key point per target point"
        );
    }
}
