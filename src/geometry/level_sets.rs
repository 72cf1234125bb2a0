//! Level sets of a distance along a surface graph: bands of the distance,
//! and the connected pieces of each band with the contacts between them.

use crate::geometry::neighbour_graph::NeighbourGraph;

/// The level-set graph (a discrete Reeb graph) of a distance function on a
/// [`NeighbourGraph`]: the points are binned by `⌊f / width⌋`; every
/// connected piece of a bin (linked by graph edges inside the bin) is a
/// node; two nodes are linked when a graph edge joins their pieces. On a
/// tube, with `f` the distance along the surface from a far point, the
/// pieces are rings round the tube and the nodes follow its axis.
#[derive(Debug, Clone, Default)]
pub struct LevelSets {
    /// Node of every point (`u32::MAX` where `f` is infinite).
    pub node_of: Vec<u32>,
    /// Points of every node, ascending.
    pub members: Vec<Vec<usize>>,
    /// Bin of every node.
    pub level: Vec<i64>,
    /// Links between nodes, `[a, b]` with `a < b`, sorted.
    pub edges: Vec<[usize; 2]>,
    /// Strength of every link: how many graph edges join the two pieces
    /// (both ways), the length of their common boundary in points. A tube
    /// ring meets the next ring all round; two parts that merely touch
    /// meet at a few points.
    pub contact: Vec<usize>,
}

impl LevelSets {
    /// Bins `f` (one value per point of `g`) by `width`.
    pub fn new(g: &NeighbourGraph, f: &[f64], width: f64) -> Self {
        let n = g.len();
        let bin: Vec<i64> = f
            .iter()
            .map(|&x| {
                if x.is_finite() {
                    (x / width).floor() as i64
                } else {
                    -1
                }
            })
            .collect();
        let mut node_of = vec![u32::MAX; n];
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut level = Vec::new();
        let mut stack = Vec::new();
        for s in 0..n {
            if bin[s] < 0 || node_of[s] != u32::MAX {
                continue;
            }
            let id = members.len() as u32;
            let mut m = vec![s];
            node_of[s] = id;
            stack.push(s);
            while let Some(u) = stack.pop() {
                for (v, _) in g.neighbours(u) {
                    if bin[v] == bin[s] && node_of[v] == u32::MAX {
                        node_of[v] = id;
                        m.push(v);
                        stack.push(v);
                    }
                }
            }
            m.sort_unstable();
            members.push(m);
            level.push(bin[s]);
        }
        let mut links: Vec<[usize; 2]> = Vec::new();
        for u in 0..n {
            let a = node_of[u];
            if a == u32::MAX {
                continue;
            }
            for (v, _) in g.neighbours(u) {
                let b = node_of[v];
                if b != u32::MAX && a != b {
                    links.push([a.min(b) as usize, a.max(b) as usize]);
                }
            }
        }
        links.sort_unstable();
        let mut edges: Vec<[usize; 2]> = Vec::new();
        let mut contact = Vec::new();
        for l in links {
            if edges.last() == Some(&l) {
                *contact.last_mut().unwrap() += 1;
            } else {
                edges.push(l);
                contact.push(1);
            }
        }
        LevelSets {
            node_of,
            members,
            level,
            edges,
            contact,
        }
    }
}
