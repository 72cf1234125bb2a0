//! A frame's final skeleton from its forward and backward skeletons (the
//! paper's §5.5, bi-directional propagation): blended by shared ids,
//! weighted towards the nearer key frame, with what only the backward pass
//! has added where it is a part of the body of its own; on the closing
//! key's graph, a part both show is drawn with the forward pass's nodes
//! ([`thinned_to_known`]), so that the final keeps the ids a live viewer
//! saw.

use crate::geometry::kdtree::PointTree;
use crate::register::correspond::{correspond, Branched};
use crate::register::fuse::merge_weighted;
use crate::register::RegisterParams;
use crate::types::skeleton::Skeleton;
use crate::types::Point;

/// The final skeleton of a frame from its forward and backward
/// propagations (§5.5), by the merge operator (eq. 9) on `forward`'s graph
/// and ids. The two skeletons share most ids (the closing key skeleton
/// inherits them from the forward pass), and nodes with the same id
/// correspond; their merged position starts at the blend weighted
/// `backward_weight` towards the backward one — the nearer the frame is to
/// the closing key frame, the more the backward pass knows. (When fewer
/// than half the nodes share an id, the correspondence of §5.1 is used.)
///
/// Branches of `backward` with ids `forward` does not have (a part the
/// forward pass could not know, such as a branch that grows in later) are
/// added, attached where they join, as far as the frame's points support
/// them: through nodes within `support` (input units) of some point of
/// `surface` (a k-d tree of the frame's points); with `support` `None`
/// none is added (the blend on `forward`'s graph alone). A piece that
/// joins the rest at more than one place is a stretch of a part forward
/// has too, under other ids (`joins_of_pieces`), and is not added. A
/// piece is kept only where some node of it is farther from forward's
/// nodes than twice its distance to the surface plus 1% of the diagonal
/// (in a part of the body
/// of its own), and only as many pieces, the farthest reaching first, as
/// `backward` has endpoints more than `forward`: a new branch is a new
/// endpoint. Of a kept piece that forks, only as many of its tips (the
/// farthest from forward's nodes first) are added, each with its path
/// to where the piece joins, as that count allows (`kept_paths`).
pub fn combine(
    forward: &Skeleton,
    backward: &Skeleton,
    backward_weight: f64,
    surface: &PointTree,
    diag: f64,
    support: Option<f64>,
    p: &RegisterParams,
) -> Skeleton {
    if forward.is_empty() {
        return backward.clone();
    }
    if backward.is_empty() {
        return forward.clone();
    }
    let index_of: std::collections::HashMap<u64, usize> = backward
        .ids
        .iter()
        .enumerate()
        .map(|(j, &id)| (id, j))
        .collect();
    let mut pairs: Vec<(usize, usize)> = forward
        .ids
        .iter()
        .enumerate()
        .filter_map(|(i, id)| index_of.get(id).map(|&j| (i, j)))
        .collect();
    if pairs.len() * 2 < forward.len() {
        let (fb, bb) = (Branched::new(forward), Branched::new(backward));
        pairs = correspond(&fb, &bb, p.radius * diag, p.min_pairs).pairs;
    }
    let mut out = merge_weighted(forward, backward, &pairs, backward_weight, &p.merge);
    let Some(support) = support else {
        return out;
    };
    // Backward-only parts: nodes whose ids forward does not have.
    let known: std::collections::HashSet<u64> = forward.ids.iter().copied().collect();
    let forward_of: std::collections::HashMap<u64, usize> = forward
        .ids
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    let surface_tree = surface;
    let supported = |q: &Point| surface_tree.nearest(q).is_some_and(|(_, d)| d <= support);
    let adj = backward.adjacency();
    let joins = joins_of_pieces(backward, &adj, &known);
    let mut placed: std::collections::HashMap<usize, usize> = Default::default();
    let mut queue: std::collections::VecDeque<(usize, usize)> = Default::default();
    for (j, &id) in backward.ids.iter().enumerate() {
        if known.contains(&id) || joins[j] > 1 {
            continue;
        }
        for &k in &adj[j] {
            if let Some(&i) = forward_of.get(&backward.ids[k]) {
                queue.push_back((j, i));
            }
        }
    }
    while let Some((j, parent)) = queue.pop_front() {
        if placed.contains_key(&j) || !supported(&backward.nodes[j]) {
            continue;
        }
        let k = out.nodes.len();
        out.nodes.push(backward.nodes[j]);
        out.ids.push(backward.ids[j]);
        out.edges.push([parent, k]);
        placed.insert(j, k);
        for &n in &adj[j] {
            if !known.contains(&backward.ids[n]) && !placed.contains_key(&n) {
                queue.push_back((n, k));
            }
        }
    }
    // An added piece is a part of its own (a branch that grew in) only if
    // some node of it is farther from forward's nodes than twice its
    // distance to the surface; otherwise it lies in a part that forward
    // has already, sampled differently (a spur inside a torso), and is
    // dropped: it would be a topology flip.
    let nf = forward.len();
    if out.len() == nf {
        return out;
    }
    let forward_tree = PointTree::new(&forward.nodes);
    let mut root: Vec<usize> = (0..out.len()).collect();
    for &[a, b] in &out.edges[forward.edges.len()..] {
        // Added edges run parent → child, parents first.
        root[b] = if a < nf { b } else { root[a] };
    }
    // Each added node's distance to forward's nodes (input units).
    let apart: Vec<f64> = out.nodes[nf..]
        .iter()
        .map(|x| forward_tree.nearest(x).map_or(f64::INFINITY, |(_, d)| d))
        .collect();
    // How far each piece reaches into a part of its own (0: not at all).
    let mut own: std::collections::BTreeMap<usize, f64> = Default::default();
    for ((x, &r), &apart) in out.nodes.iter().zip(&root).skip(nf).zip(&apart) {
        let depth = surface_tree.nearest(x).map_or(0.0, |(_, d)| d);
        let reach = own.entry(r).or_insert(0.0);
        if apart > 2.0 * depth + 0.01 * diag {
            *reach = reach.max(apart);
        }
    }
    // A new branch is a new endpoint: keep no more pieces than backward
    // has endpoints beyond forward's (elsewhere forward and backward
    // place a part differently, and a piece would only duplicate it).
    let extra = backward
        .topology()
        .endpoints
        .saturating_sub(forward.topology().endpoints);
    let mut ranked: Vec<(usize, f64)> = own.into_iter().filter(|&(_, r)| r > 0.0).collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let kept: std::collections::HashSet<usize> =
        ranked.into_iter().take(extra).map(|(r, _)| r).collect();
    let keep = kept_paths(&out, nf, forward.edges.len(), &root, &kept, &apart, extra);
    if keep.iter().all(|&k| k) {
        out
    } else {
        crate::geometry::graph_ops::keep_nodes(&out, &keep)
    }
}

/// The least share of a branch's inner nodes another skeleton must have
/// for the branch to be drawn with those alone ([`thinned_to_known`]): a
/// final on the closing key's graph shows a part the live skeleton carried with
/// fewer nodes (a limb it drew short) with the live ids rather than the
/// key's new ones, at most half of its nodes left out; a branch with
/// fewer is mostly a part of its own.
pub const MIN_KNOWN: f64 = 0.5;

/// `s` drawn with the nodes another skeleton has (`known`, per node of
/// `s`) where that one has most of a part: each branch of `s` at least
/// [`MIN_KNOWN`] of whose inner nodes are known, but not all,
/// keeps those alone, where they are, joined in their order; a branch
/// with fewer is a part of its own (or a new one) and stays as it is.
/// The kept nodes keep their places and ids.
pub fn thinned_to_known(s: &Skeleton, known: &[bool]) -> Skeleton {
    let mut out = Skeleton {
        edges: Vec::with_capacity(s.edges.len()),
        ..s.clone()
    };
    let mut keep = vec![true; s.len()];
    for b in s.branches() {
        let inner: &[usize] = if b.len() > 2 { &b[1..b.len() - 1] } else { &[] };
        let with: Vec<usize> = inner.iter().copied().filter(|&i| known[i]).collect();
        let least = ((inner.len() as f64 * MIN_KNOWN).ceil() as usize).max(1);
        if with.len() == inner.len() || with.len() < least {
            out.edges.extend(b.windows(2).map(|w| [w[0], w[1]]));
            continue;
        }
        for &i in inner.iter().filter(|&&i| !known[i]) {
            keep[i] = false;
        }
        let chain: Vec<usize> = std::iter::once(b[0])
            .chain(with)
            .chain(std::iter::once(b[b.len() - 1]))
            .collect();
        out.edges.extend(chain.windows(2).map(|w| [w[0], w[1]]));
    }
    if keep.iter().all(|&k| k) {
        out
    } else {
        crate::geometry::graph_ops::keep_nodes(&out, &keep)
    }
}

/// For each node of `backward` whose id is not `known` (forward's), the
/// number of edges by which its piece (the connected nodes with such ids)
/// joins nodes with known ids; 0 for the others. A new part joins the rest
/// at one place; a piece joined at two or more is a stretch of a part
/// forward has too, sampled differently (a key's refined branch), and
/// added as a branch of its own it would be a spur.
fn joins_of_pieces(
    backward: &Skeleton,
    adj: &[Vec<usize>],
    known: &std::collections::HashSet<u64>,
) -> Vec<usize> {
    let unknown = |j: usize| !known.contains(&backward.ids[j]);
    let mut joins = vec![0; backward.len()];
    let mut seen = vec![false; backward.len()];
    for start in (0..backward.len()).filter(|&j| unknown(j)) {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let mut piece = vec![start];
        let mut count = 0;
        let mut k = 0;
        while k < piece.len() {
            for &n in &adj[piece[k]] {
                if !unknown(n) {
                    count += 1;
                } else if !seen[n] {
                    seen[n] = true;
                    piece.push(n);
                }
            }
            k += 1;
        }
        for j in piece {
            joins[j] = count;
        }
    }
    joins
}

/// Which nodes of `out` stay after [`combine`] added pieces to forward:
/// forward's (its first `nf` nodes), and of each piece in `kept` (by its
/// first node, `root[i]` the first node of node `i`'s piece; the pieces'
/// edges are `out.edges[first_added..]`, each parent → child) the paths
/// from where it joins forward to its tips, no more tips in all than
/// `extra`: each kept piece's tip farthest from forward's nodes
/// (`apart[i - nf]`, node `i`'s distance to them) first, then the
/// farthest others of any piece. A new
/// branch is one new endpoint; a fork that would add more endpoints than
/// the backward skeleton has beyond forward's is a spur of the backward
/// pass.
fn kept_paths(
    out: &Skeleton,
    nf: usize,
    first_added: usize,
    root: &[usize],
    kept: &std::collections::HashSet<usize>,
    apart: &[f64],
    extra: usize,
) -> Vec<bool> {
    let mut up = vec![0; out.len()];
    let mut has_child = vec![false; out.len()];
    for &[a, b] in &out.edges[first_added..] {
        up[b] = a;
        has_child[a] = true;
    }
    let mut tips: Vec<(f64, usize)> = (nf..out.len())
        .filter(|&i| !has_child[i] && kept.contains(&root[i]))
        .map(|i| (apart[i - nf], i))
        .collect();
    tips.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut served = std::collections::HashSet::new();
    let mut chosen: Vec<usize> = tips
        .iter()
        .filter(|&&(_, i)| served.insert(root[i]))
        .map(|&(_, i)| i)
        .collect();
    for &(_, i) in &tips {
        if chosen.len() >= extra {
            break;
        }
        if !chosen.contains(&i) {
            chosen.push(i);
        }
    }
    let mut keep = vec![false; out.len()];
    keep[..nf].fill(true);
    for leaf in chosen {
        // Every added node's parent has a smaller index, down to a node
        // of forward's.
        let mut i = leaf;
        while i >= nf && !keep[i] {
            keep[i] = true;
            i = up[i];
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_branch_mostly_known_keeps_its_known_nodes_where_they_are() {
        // A limb of 21 nodes, the live skeleton's ids on its first 13 and
        // its tip: 12 of 19 inner nodes known. It is drawn with those, the
        // last known one joined to the tip, nothing moved.
        let s = crate::lab::test_shapes::line(21, 0.0);
        let known: Vec<bool> = (0..21).map(|k| k <= 12 || k == 20).collect();
        let out = thinned_to_known(&s, &known);
        assert_eq!(out.len(), 14);
        assert_eq!(out.topology(), s.topology());
        for (p, id) in out.nodes.iter().zip(&out.ids) {
            assert!(known[*id as usize]);
            assert_eq!(*p, s.nodes[*id as usize]);
        }
        assert!((out.length() - s.length()).abs() < 1e-12);
        // Five known inner nodes of 19 are another part lying near: the
        // branch stays as it is.
        let few: Vec<bool> = (0..21).map(|k| k <= 5).collect();
        assert_eq!(thinned_to_known(&s, &few).len(), 21);
    }

    /// A vertical line 1 long (ids 0..21) and, on a copy of it, a branch
    /// from its middle 0.3 long along x with a spur 0.06 long along z from
    /// the branch's third node: one backward-only piece that forks.
    fn line_and_forked_branch() -> (Skeleton, Skeleton) {
        let line = Skeleton::new(
            (0..21)
                .map(|k| Point::new(0.0, 0.05 * k as f64, 0.0))
                .collect(),
            (0..20).map(|k| [k, k + 1]).collect(),
        );
        let mut forked = line.clone();
        let mut add = |p: Point, parent: usize| {
            forked.nodes.push(p);
            forked.ids.push(1000 + forked.ids.len() as u64);
            forked.edges.push([parent, forked.nodes.len() - 1]);
            forked.nodes.len() - 1
        };
        let (mut at, mut fork) = (10, 0);
        for k in 1..=10 {
            at = add(Point::new(0.03 * k as f64, 0.5, 0.0), at);
            if k == 3 {
                fork = at;
            }
        }
        let mut at = fork;
        for k in 1..=3 {
            at = add(Point::new(0.09, 0.5, 0.02 * k as f64), at);
        }
        (line, forked)
    }

    fn combined(forward: &Skeleton, backward: &Skeleton) -> Skeleton {
        let surface = PointTree::new(&backward.sample(0.005));
        combine(
            forward,
            backward,
            0.5,
            &surface,
            1.0,
            Some(0.02),
            &RegisterParams::default(),
        )
    }

    fn has_node(s: &Skeleton, p: Point) -> bool {
        s.nodes.iter().any(|q| (q - p).norm() < 1e-9)
    }

    #[test]
    fn a_forked_backward_only_piece_adds_no_more_ends_than_backward_has() {
        let (line, backward) = line_and_forked_branch();
        assert_eq!(backward.topology().endpoints, 4);
        // Forward has an arm of its own that backward lacks: backward has
        // one endpoint more than forward, so one branch is added, the one
        // to the far tip, and the spur is not.
        let mut forward = line.clone();
        for k in 1..=4 {
            forward.nodes.push(Point::new(-0.05 * k as f64, 0.25, 0.0));
            forward.ids.push(500 + k);
            let n = forward.nodes.len();
            forward.edges.push([if k == 1 { 5 } else { n - 2 }, n - 1]);
        }
        let out = combined(&forward, &backward);
        let t = out.topology();
        assert_eq!((t.endpoints, t.junctions), (4, 2), "one branch added");
        assert_eq!(out.len(), forward.len() + 10, "the branch's path whole");
        assert!(has_node(&out, Point::new(0.3, 0.5, 0.0)), "far tip kept");
        assert!(out.nodes.iter().all(|p| p.z < 0.01), "spur dropped");
        // Backward has two endpoints more than a plain line: the piece
        // keeps both its tips.
        let out = combined(&line, &backward);
        let t = out.topology();
        assert_eq!((t.endpoints, t.junctions), (4, 2), "both tips added");
        assert!(has_node(&out, Point::new(0.09, 0.5, 0.06)), "spur tip kept");
    }

    #[test]
    fn a_piece_joined_at_both_ends_is_a_resampled_stretch_not_a_part() {
        // Backward: the forked branch, with two of the line's nodes (ids 8
        // and 9) under new ids, as a key's refined branch has them.
        // Forward: the line 0.03 aside (another placement), with other
        // ids there, and no branch. The branch is a part of its own,
        // joined at one place: added. The renamed stretch of the line is
        // joined at both ends: added, it would hang two one-node spurs
        // beside the line.
        let (line, mut backward) = line_and_forked_branch();
        backward.ids[8] = 2000;
        backward.ids[9] = 2001;
        let joins = joins_of_pieces(
            &backward,
            &backward.adjacency(),
            &line
                .ids
                .iter()
                .copied()
                .filter(|&id| id != 8 && id != 9)
                .collect(),
        );
        assert_eq!((joins[8], joins[9]), (2, 2));
        assert_eq!(joins[line.len()], 1, "the branch joins at one place");
        let mut forward = line.clone();
        forward.ids[8] = 3000;
        forward.ids[9] = 3001;
        for p in &mut forward.nodes {
            p.x += 0.03;
        }
        let out = combined(&forward, &backward);
        assert!(!out.ids.contains(&2000) && !out.ids.contains(&2001));
        let t = out.topology();
        assert_eq!((t.endpoints, t.junctions), (4, 2), "only the branch added");
    }
}
