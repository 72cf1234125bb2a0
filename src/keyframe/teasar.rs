//! The solid's skeleton as a tree of medial paths (TEASAR: Sato, Bitter,
//! Kaufman and Wan, "TEASAR: tree-structure extraction algorithm for
//! accurate and robust skeletons", 2000).
//!
//! From a root at the deepest voxel, every voxel of the solid gets its
//! distance along the solid (the farthest are the tips of the limbs) and a
//! path back to the root that keeps to the middle (a shortest path whose
//! steps cost more the shallower they run: by the inverse depth squared
//! rather than TEASAR's penalty field, which is flat inside thick parts).
//! The farthest voxel not yet covered starts a branch, which runs back
//! along its path until it meets the tree; every voxel within
//! [`TeasarParams::scale`] × depth + [`TeasarParams::margin`] of the branch
//! is then covered. So a part becomes a branch only where it reaches
//! farther out than the body round its root is thick: thickness decides
//! what is a limb and what a bump.
//!
//! Each branch's voxels then become roots of the medial paths too (as in
//! TEASAR, whose paths run to the tree grown so far): a later branch runs
//! to the nearest point of the tree, not beside it to the deepest voxel.
//! Inside a thick, flat torso the middle is a sheet, not a line, and paths
//! to one voxel cross it side by side; joined to the tree, the legs fork
//! from the spine at the shoulders and hips.

use crate::geometry::dijkstra::Ordered;
use crate::geometry::voxels::{Grid, NEIGHBOURS_26};
use crate::types::skeleton::Skeleton;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// How branches are chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TeasarParams {
    /// A branch covers the voxels within this many times the depth of its
    /// own voxels (plus `margin`): a part must reach out farther than that
    /// from the tree to become a branch of its own.
    pub scale: f64,
    /// Added to every covering radius, a fraction of the diagonal: the
    /// shortest limb that gets a branch.
    pub margin: f64,
    /// A step of a medial path costs its length times (deepest depth /
    /// the step's depth) to this power: 0 gives straight paths, more keeps
    /// them to the middle of every part.
    pub exponent: f64,
}

impl Default for TeasarParams {
    fn default() -> Self {
        TeasarParams {
            scale: 1.5,
            margin: 0.03,
            exponent: 2.0,
        }
    }
}

/// The branches of the solid `inside` (with `depth`, input units) as a
/// tree of voxel paths: one node per path voxel at its centre, with its
/// depth. `diag` scales [`TeasarParams::margin`].
pub fn medial_tree(
    grid: &Grid,
    inside: &[bool],
    depth: &[f64],
    diag: f64,
    p: &TeasarParams,
) -> (Skeleton, Vec<f64>) {
    let n = grid.len();
    let Some(deepest_voxel) = (0..n)
        .filter(|&i| inside[i])
        .max_by(|&a, &b| depth[a].total_cmp(&depth[b]).then(b.cmp(&a)))
    else {
        return (Skeleton::default(), Vec::new());
    };
    let deepest = depth[deepest_voxel].max(1e-12);
    let step_len: Vec<f64> = NEIGHBOURS_26
        .iter()
        .map(|d| grid.h * ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64).sqrt())
        .collect();
    let root = deepest_voxel;
    // Distance along the solid from the root, and the medial path back: a
    // step costs its length times (deepest / depth)^exponent, so a path
    // keeps to the deepest line of every part it runs through, thick or
    // thin.
    let reach = dijkstra(grid, inside, root, |_, len| len, &step_len);
    let floor = grid.h * 0.5;
    let penalty: Vec<f64> = (0..n)
        .map(|j| {
            if inside[j] {
                (deepest / depth[j].max(floor)).powf(p.exponent)
            } else {
                0.0
            }
        })
        .collect();
    let cost = |j: usize, len: f64| len * penalty[j];
    let mut medial = dijkstra(grid, inside, root, cost, &step_len);
    let mut covered = vec![false; n];
    // Per voxel: its tree node (u32: a frame's grid has far fewer voxels).
    let mut node_of = vec![NONE; n];
    let mut s = Skeleton::default();
    let mut depths = Vec::new();
    let add_node = |i: usize, s: &mut Skeleton, depths: &mut Vec<f64>, node_of: &mut [u32]| {
        node_of[i] = s.nodes.len() as u32;
        s.nodes.push(grid.centre(i));
        s.ids.push(s.ids.len() as u64);
        depths.push(depth[i]);
        s.nodes.len() - 1
    };
    let margin = p.margin * diag;
    add_node(root, &mut s, &mut depths, &mut node_of);
    let mut order: Vec<usize> = (0..n).filter(|&i| reach.dist[i].is_finite()).collect();
    order.sort_by(|&a, &b| reach.dist[b].total_cmp(&reach.dist[a]).then(a.cmp(&b)));
    for &tip in &order {
        if covered[tip] || node_of[tip] != NONE {
            continue;
        }
        // The branch: from the tip back along the medial path to the tree.
        let mut path = vec![tip];
        let mut cur = tip;
        while node_of[cur] == NONE {
            let prev = medial.prev[cur];
            if prev == NONE {
                break;
            }
            path.push(prev as usize);
            cur = prev as usize;
        }
        let joined = node_of[cur];
        let mut last = (joined != NONE).then_some(joined as usize);
        for &v in path.iter().rev().skip(usize::from(last.is_some())) {
            let k = add_node(v, &mut s, &mut depths, &mut node_of);
            if let Some(l) = last {
                s.edges.push([l, k]);
            }
            last = Some(k);
        }
        for &v in &path {
            cover(grid, inside, &mut covered, v, p.scale * depth[v] + margin);
        }
        // The tree is the root now: a later branch runs to the nearest
        // point of it, not alongside it to the deepest voxel.
        medial.add_sources(grid, inside, &path, cost, &step_len);
    }
    (s, depths)
}

/// Marks the voxels of `inside` within `radius` (input units) of voxel `v`,
/// row by row over the ball's span.
fn cover(grid: &Grid, inside: &[bool], covered: &mut [bool], v: usize, radius: f64) {
    let rv = radius / grid.h;
    let r = rv.floor() as i64;
    let r2 = rv * rv;
    let c = grid.coords(v).map(|x| x as i64);
    let dims = grid.dims.map(|d| d as i64);
    for dz in -r..=r {
        let z = c[2] + dz;
        if z < 0 || z >= dims[2] {
            continue;
        }
        for dy in -r..=r {
            let y = c[1] + dy;
            let rest = r2 - (dy * dy + dz * dz) as f64;
            if y < 0 || y >= dims[1] || rest < 0.0 {
                continue;
            }
            let span = rest.sqrt().floor() as i64;
            let (x0, x1) = ((c[0] - span).max(0), (c[0] + span).min(dims[0] - 1));
            let row = grid.index([0, y as usize, z as usize]);
            for x in x0..=x1 {
                let i = row + x as usize;
                if inside[i] {
                    covered[i] = true;
                }
            }
        }
    }
}

/// No voxel, no node.
const NONE: u32 = u32::MAX;

/// Shortest paths from `root` through the voxels of `inside`, by the
/// steps' `cost(to, length)`.
struct Paths {
    dist: Vec<f64>,
    /// The voxel before on the path from the root ([`NONE`] for none).
    prev: Vec<u32>,
}

fn dijkstra(
    grid: &Grid,
    inside: &[bool],
    root: usize,
    cost: impl Fn(usize, f64) -> f64,
    step_len: &[f64],
) -> Paths {
    let n = grid.len();
    let mut paths = Paths {
        dist: vec![f64::INFINITY; n],
        prev: vec![NONE; n],
    };
    paths.add_sources(grid, inside, &[root], cost, step_len);
    paths
}

impl Paths {
    /// The paths with `sources` as roots too (distance 0): only the voxels
    /// that come nearer to a root are visited again, so a tree grown branch
    /// by branch costs little more than one search.
    fn add_sources(
        &mut self,
        grid: &Grid,
        inside: &[bool],
        sources: &[usize],
        cost: impl Fn(usize, f64) -> f64,
        step_len: &[f64],
    ) {
        let (dist, prev) = (&mut self.dist, &mut self.prev);
        let mut heap = BinaryHeap::new();
        for &s in sources {
            dist[s] = 0.0;
            prev[s] = NONE;
            heap.push((Reverse(Ordered(0.0)), s));
        }
        while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            for (k, off) in NEIGHBOURS_26.iter().enumerate() {
                let Some(v) = grid.offset(u, *off) else {
                    continue;
                };
                if !inside[v] {
                    continue;
                }
                let nd = d + cost(v, step_len[k]);
                if nd < dist[v] {
                    dist[v] = nd;
                    prev[v] = u as u32;
                    heap.push((Reverse(Ordered(nd)), v));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Point;

    /// The medial tree of the voxels `inside` of `g`, with their depths
    /// from the grid's distance transform, a diagonal of 50 voxels and a
    /// margin of 2 voxels.
    fn tree_of(g: &Grid, inside: &[bool]) -> (Skeleton, Vec<f64>) {
        let outside: Vec<bool> = inside.iter().map(|x| !x).collect();
        let depth: Vec<f64> = g
            .squared_distance_to(&outside)
            .iter()
            .map(|d| d.sqrt())
            .collect();
        let p = TeasarParams {
            margin: 0.04,
            ..Default::default()
        };
        medial_tree(g, inside, &depth, 50.0, &p)
    }

    /// A box 40 × 9 × 9 voxels with a side arm 9 long from its middle: a
    /// tree of three branches, and no branch for a bump of one voxel.
    #[test]
    fn a_body_with_an_arm_has_three_branches_and_no_bump() {
        let g = Grid::covering(&Point::origin(), &Point::new(44.0, 30.0, 12.0), 1.0, 1);
        let inside: Vec<bool> = (0..g.len())
            .map(|i| {
                let [x, y, z] = g.coords(i);
                let body = (2..42).contains(&x) && (2..11).contains(&y) && (2..11).contains(&z);
                let arm = (20..24).contains(&x) && (11..26).contains(&y) && (5..9).contains(&z);
                let bump = x == 10 && y == 1 && z == 6;
                body || arm || bump
            })
            .collect();
        let (s, depths) = tree_of(&g, &inside);
        let t = s.topology();
        assert_eq!((t.endpoints, t.loops, t.components), (3, 0, 1), "{t:?}");
        assert_eq!(depths.len(), s.len());
        // The arm's tip is near its end.
        assert!(s
            .nodes
            .iter()
            .any(|q| q.y > 22.0 && (q.x - 22.0).abs() < 3.0));
    }

    /// A flat slab (its deepest voxels a sheet) on four legs at its
    /// corners: each leg's branch joins the tree where it is nearest, so
    /// the legs of one end fork from the slab's middle line near that end,
    /// not all from the deepest voxel in one star.
    #[test]
    fn legs_of_a_flat_body_join_the_tree_where_they_meet_it() {
        let g = Grid::covering(&Point::origin(), &Point::new(50.0, 28.0, 24.0), 1.0, 1);
        let inside: Vec<bool> = (0..g.len())
            .map(|i| {
                let [x, y, z] = g.coords(i);
                let slab = (2..48).contains(&x) && (2..26).contains(&y) && (14..20).contains(&z);
                let corner = |c: usize, lo: usize, hi: usize| {
                    (lo..lo + 4).contains(&c) || (hi - 4..hi).contains(&c)
                };
                let leg = corner(x, 3, 47) && corner(y, 3, 25) && (1..14).contains(&z);
                slab || leg
            })
            .collect();
        let (s, _) = tree_of(&g, &inside);
        let t = s.topology();
        assert_eq!((t.loops, t.components), (0, 1), "{t:?}");
        assert!(t.endpoints >= 4, "{t:?}");
        // Where each leg's branch meets the rest: the first fork up from
        // its foot.
        let deg = s.degrees();
        let adj = s.adjacency();
        let forks: Vec<(Point, Point)> = (0..s.len())
            .filter(|&k| deg[k] == 1 && s.nodes[k].z < 4.0)
            .map(|foot| {
                let (mut prev, mut cur) = (foot, foot);
                while deg[cur] < 3 {
                    let next = *adj[cur].iter().find(|&&n| n != prev).unwrap();
                    (prev, cur) = (cur, next);
                }
                (s.nodes[foot], s.nodes[cur])
            })
            .collect();
        assert_eq!(forks.len(), 4, "{forks:?}");
        let mut places: Vec<[i64; 3]> = forks
            .iter()
            .map(|(_, f)| [f.x, f.y, f.z].map(|c| c.round() as i64))
            .collect();
        places.sort();
        places.dedup();
        assert!(places.len() >= 3, "{forks:?}");
        // Each within half the slab's length of its foot (seen from above).
        for (foot, fork) in &forks {
            assert!((foot.xy() - fork.xy()).norm() < 23.0, "{forks:?}");
        }
    }
}
