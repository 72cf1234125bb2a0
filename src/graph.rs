//! Graph clean-up operations on skeletons.

use crate::skeleton::Skeleton;

/// Removes endpoint branches (chains from a degree-1 node to a junction)
/// shorter than `min_length` (input units), one round, then drops nodes left
/// isolated and the degree-2 structure stays as it is. A component that is a
/// single chain is never removed.
pub fn prune_spurs(s: &Skeleton, min_length: f64) -> Skeleton {
    let deg = s.degrees();
    let mut drop_node = vec![false; s.len()];
    let mut drop_edge = std::collections::HashSet::new();
    for b in s.branches() {
        let (first, last) = (b[0], *b.last().unwrap());
        let end_to_junction =
            (deg[first] == 1 && deg[last] >= 3) || (deg[last] == 1 && deg[first] >= 3);
        if !end_to_junction {
            continue;
        }
        let len: f64 = b
            .windows(2)
            .map(|w| (s.nodes[w[0]] - s.nodes[w[1]]).norm())
            .sum();
        if len >= min_length {
            continue;
        }
        for w in b.windows(2) {
            drop_edge.insert((w[0].min(w[1]), w[0].max(w[1])));
        }
        for &n in &b {
            if deg[n] < 3 {
                drop_node[n] = true;
            }
        }
    }
    let keep: Vec<usize> = (0..s.len()).filter(|&i| !drop_node[i]).collect();
    let mut remap = vec![usize::MAX; s.len()];
    for (k, &i) in keep.iter().enumerate() {
        remap[i] = k;
    }
    Skeleton {
        nodes: keep.iter().map(|&i| s.nodes[i]).collect(),
        ids: keep.iter().map(|&i| s.ids[i]).collect(),
        edges: s
            .edges
            .iter()
            .filter(|&&[a, b]| !drop_edge.contains(&(a.min(b), a.max(b))))
            .map(|&[a, b]| [remap[a], remap[b]])
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Point;

    #[test]
    fn short_spur_goes_long_branches_stay() {
        let p = |x: f64, y: f64| Point::new(x, y, 0.0);
        // A T: long bar 0-1-2, short spur at 1 to 3, long stem 1-4.
        let s = Skeleton::new(
            vec![
                p(-1.0, 0.0),
                p(0.0, 0.0),
                p(1.0, 0.0),
                p(0.0, 0.1),
                p(0.0, -1.0),
            ],
            vec![[0, 1], [1, 2], [1, 3], [1, 4]],
        );
        let out = prune_spurs(&s, 0.5);
        assert_eq!(out.len(), 4);
        assert_eq!(out.edges.len(), 3);
        assert!(out.validate().is_ok());
    }
}
