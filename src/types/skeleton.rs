//! The curve skeleton of one frame: a graph of 3D nodes with persistent ids,
//! and what can be read off its structure (branches, components, loops).

use crate::types::Point;

/// A curve skeleton `X_t`: nodes in the input's units, undirected edges
/// between node indices, and one persistent identity per node.
///
/// `ids[k]` names node `k` across frames: the same id in two frames is the
/// same body point carried along by propagation. Extractors that do not
/// track identity give fresh ids.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Skeleton {
    /// Node positions.
    pub nodes: Vec<Point>,
    /// Undirected edges `[a, b]` with `a != b`, each pair at most once.
    pub edges: Vec<[usize; 2]>,
    /// Persistent node identities, one per node.
    pub ids: Vec<u64>,
}

/// A branch: a maximal chain of nodes whose inner nodes have degree 2,
/// running between two endpoints or junctions (or around a closed cycle of
/// degree-2 nodes, in which case the first node is repeated at the end).
pub type Branch = Vec<usize>;

/// Counts that summarise a skeleton's topology.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Topology {
    /// Nodes of degree 1.
    pub endpoints: usize,
    /// Nodes of degree 3 or more.
    pub junctions: usize,
    /// Connected components (isolated nodes count as components).
    pub components: usize,
    /// Independent cycles: the cycle rank `|E| - |V| + components`.
    pub loops: usize,
}

impl Skeleton {
    /// A skeleton with ids `0..n`.
    pub fn new(nodes: Vec<Point>, edges: Vec<[usize; 2]>) -> Self {
        let ids = (0..nodes.len() as u64).collect();
        Skeleton { nodes, edges, ids }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the skeleton has no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Adjacency lists: `adjacency()[k]` holds the neighbours of node `k`.
    pub fn adjacency(&self) -> Vec<Vec<usize>> {
        let mut adj = vec![Vec::new(); self.nodes.len()];
        for &[a, b] in &self.edges {
            adj[a].push(b);
            adj[b].push(a);
        }
        adj
    }

    /// Node degrees.
    pub fn degrees(&self) -> Vec<usize> {
        let mut deg = vec![0; self.nodes.len()];
        for &[a, b] in &self.edges {
            deg[a] += 1;
            deg[b] += 1;
        }
        deg
    }

    /// Component label of every node (labels `0..count`, in order of the
    /// lowest node index of each component) and the number of components.
    pub fn components(&self) -> (Vec<usize>, usize) {
        let mut uf = UnionFind::new(self.nodes.len());
        for &[a, b] in &self.edges {
            uf.union(a, b);
        }
        let mut label = vec![usize::MAX; self.nodes.len()];
        let mut root_label = vec![usize::MAX; self.nodes.len()];
        let mut count = 0;
        for (k, l) in label.iter_mut().enumerate() {
            let r = uf.find(k);
            if root_label[r] == usize::MAX {
                root_label[r] = count;
                count += 1;
            }
            *l = root_label[r];
        }
        (label, count)
    }

    /// Endpoint, junction, component and loop counts.
    pub fn topology(&self) -> Topology {
        let deg = self.degrees();
        let (_, components) = self.components();
        Topology {
            endpoints: deg.iter().filter(|&&d| d == 1).count(),
            junctions: deg.iter().filter(|&&d| d >= 3).count(),
            components,
            loops: (self.edges.len() + components).saturating_sub(self.nodes.len()),
        }
    }

    /// Decomposes the graph into branches: chains between nodes of degree
    /// other than 2, plus closed cycles made only of degree-2 nodes.
    /// Every edge belongs to exactly one branch; isolated nodes to none.
    pub fn branches(&self) -> Vec<Branch> {
        let adj = self.adjacency();
        let mut used = std::collections::HashSet::new();
        let key = |a: usize, b: usize| (a.min(b), a.max(b));
        let mut out = Vec::new();
        let walk =
            |start: usize, next: usize, used: &mut std::collections::HashSet<(usize, usize)>| {
                let mut chain = vec![start];
                let (mut prev, mut cur) = (start, next);
                used.insert(key(prev, cur));
                loop {
                    chain.push(cur);
                    if adj[cur].len() != 2 || cur == start {
                        break;
                    }
                    let nxt = if adj[cur][0] == prev {
                        adj[cur][1]
                    } else {
                        adj[cur][0]
                    };
                    if !used.insert(key(cur, nxt)) {
                        break;
                    }
                    prev = cur;
                    cur = nxt;
                }
                chain
            };
        for (s, nbrs) in adj.iter().enumerate() {
            if nbrs.len() == 2 {
                continue;
            }
            for &n in nbrs {
                if !used.contains(&key(s, n)) {
                    out.push(walk(s, n, &mut used));
                }
            }
        }
        for (s, nbrs) in adj.iter().enumerate() {
            if nbrs.len() == 2 && !used.contains(&key(s, nbrs[0])) {
                out.push(walk(s, nbrs[0], &mut used));
            }
        }
        out
    }

    /// The branches that end in an endpoint (limbs, in the order of
    /// [`Self::branches`]), each from its endpoint in; a branch with an
    /// endpoint at both ends is taken from its first.
    pub fn limbs(&self) -> Vec<Branch> {
        let deg = self.degrees();
        self.branches()
            .into_iter()
            .filter_map(|b| {
                if deg[b[0]] == 1 {
                    Some(b)
                } else if deg[b[b.len() - 1]] == 1 {
                    Some(b.into_iter().rev().collect())
                } else {
                    None
                }
            })
            .collect()
    }

    /// Length of the walk through the nodes `path` (indices, consecutive
    /// ones joined by an edge or not; input units): a branch's or a
    /// shortest path's arc length.
    pub fn path_length(&self, path: &[usize]) -> f64 {
        path.windows(2)
            .map(|w| (self.nodes[w[0]] - self.nodes[w[1]]).norm())
            .sum()
    }

    /// Total edge length (input units).
    pub fn length(&self) -> f64 {
        self.edges
            .iter()
            .map(|&[a, b]| (self.nodes[a] - self.nodes[b]).norm())
            .sum()
    }

    /// The median edge length (input units; 0 without edges): the node
    /// spacing a resampled skeleton was drawn at.
    pub fn median_edge(&self) -> f64 {
        let mut len: Vec<f64> = self
            .edges
            .iter()
            .map(|&[a, b]| (self.nodes[a] - self.nodes[b]).norm())
            .collect();
        if len.is_empty() {
            return 0.0;
        }
        len.sort_by(f64::total_cmp);
        len[len.len() / 2]
    }

    /// Points along every edge, at most `step` apart, nodes included:
    /// the skeleton as a curve, for distance queries. Isolated nodes are
    /// included as single points.
    pub fn sample(&self, step: f64) -> Vec<Point> {
        let mut out = self.nodes.clone();
        for &[a, b] in &self.edges {
            let (pa, pb) = (self.nodes[a], self.nodes[b]);
            let n = ((pb - pa).norm() / step).ceil() as usize;
            for k in 1..n {
                out.push(pa + (pb - pa) * (k as f64 / n as f64));
            }
        }
        out
    }

    /// Checks the structural invariants: edge indices in range, no
    /// self-loops or repeated edges, one id per node. Returns a description
    /// of the first violation.
    pub fn validate(&self) -> crate::Result<()> {
        self.problem()
            .map_or(Ok(()), |m| Err(crate::Error::format("skeleton", m)))
    }

    /// What makes the skeleton invalid, if anything ([`Self::validate`]).
    fn problem(&self) -> Option<String> {
        self.check().err()
    }

    fn check(&self) -> Result<(), String> {
        if self.ids.len() != self.nodes.len() {
            return Err(format!(
                "{} ids for {} nodes",
                self.ids.len(),
                self.nodes.len()
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for &[a, b] in &self.edges {
            if a >= self.nodes.len() || b >= self.nodes.len() {
                return Err(format!("edge [{a},{b}] out of range"));
            }
            if a == b {
                return Err(format!("self-loop at node {a}"));
            }
            if !seen.insert((a.min(b), a.max(b))) {
                return Err(format!("repeated edge [{a},{b}]"));
            }
        }
        Ok(())
    }
}

/// Disjoint-set forest with path halving and union by size.
#[derive(Debug, Clone)]
pub(crate) struct UnionFind {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }

    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// Joins the sets of `a` and `b`; false if they were already one set.
    pub(crate) fn union(&mut self, a: usize, b: usize) -> bool {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra;
        self.size[ra] += self.size[rb];
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limbs_run_from_their_endpoints_in_and_skip_branches_between_forks() {
        // Two forks (1, 2) joined by an edge, each with two leaves.
        let pts: Vec<Point> = (0..6).map(|k| Point::new(k as f64, 0.0, 0.0)).collect();
        let s = Skeleton::new(pts, vec![[1, 0], [1, 3], [1, 2], [2, 4], [5, 2]]);
        let limbs = s.limbs();
        assert_eq!(limbs.len(), 4);
        for l in &limbs {
            assert_eq!(s.degrees()[l[0]], 1, "{l:?}");
            assert_eq!(s.degrees()[l[1]], 3, "{l:?}");
        }
    }

    fn p(x: f64) -> Point {
        Point::new(x, 0.0, 0.0)
    }

    #[test]
    fn star_has_three_branches_one_junction() {
        let s = Skeleton::new(
            vec![p(0.0), p(1.0), p(2.0), p(3.0), p(4.0)],
            vec![[0, 1], [1, 2], [0, 3], [0, 4]],
        );
        let t = s.topology();
        assert_eq!(
            (t.endpoints, t.junctions, t.components, t.loops),
            (3, 1, 1, 0)
        );
        let mut lens: Vec<usize> = s.branches().iter().map(|b| b.len()).collect();
        lens.sort();
        assert_eq!(lens, vec![2, 2, 3]);
    }

    #[test]
    fn ring_is_one_loop_one_branch() {
        let s = Skeleton::new(
            vec![p(0.0), p(1.0), p(2.0), p(3.0)],
            vec![[0, 1], [1, 2], [2, 3], [3, 0]],
        );
        let t = s.topology();
        assert_eq!(
            (t.endpoints, t.junctions, t.components, t.loops),
            (0, 0, 1, 1)
        );
        let b = s.branches();
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].len(), 5);
        assert_eq!(b[0].first(), b[0].last());
    }

    #[test]
    fn components_and_validate() {
        let s = Skeleton::new(vec![p(0.0), p(1.0), p(5.0)], vec![[0, 1]]);
        assert_eq!(s.components().1, 2);
        assert!(s.validate().is_ok());
        let bad = Skeleton::new(vec![p(0.0)], vec![[0, 0]]);
        assert!(bad.validate().is_err());
    }

    #[test]
    fn sample_respects_step() {
        let s = Skeleton::new(vec![p(0.0), p(1.0)], vec![[0, 1]]);
        let pts = s.sample(0.1);
        assert_eq!(pts.len(), 11);
    }
}
