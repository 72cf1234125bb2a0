//! Joining traced branches into one skeleton graph through the samples
//! left between them (Huang et al. 2013's bridge points), keeping the
//! loops the shape has and not inventing others.

use crate::geometry::kdtree::PointTree;
use crate::types::skeleton::{Skeleton, UnionFind};
use crate::types::Point;

/// The branches and bridge points a contraction produced.
#[derive(Debug, Clone, Default)]
pub struct Pieces {
    /// Sample positions.
    pub points: Vec<Point>,
    /// Branches: chains of indices into `points`.
    pub chains: Vec<Vec<usize>>,
}

/// Links the pieces into a graph (input units for the radii):
/// 1. the chain edges;
/// 2. a spanning forest over the chains and bridge points (every sample
///    not in a chain) from the links shorter than `link_radius`, shortest
///    first, each link touching a chain end or a bridge point (never two
///    chain interiors);
/// 3. loop closing (see `close_loops`): a chain end linked to a sample
///    the graph reaches only the long way round, when that cycle goes round
///    a hole — a handle's cycle;
/// 4. bridge points left dangling are dropped, and what is still apart is
///    joined by the shortest links between components, largest first.
///
/// Every link must pass `opts.valid(a, b)` (for instance: the two samples are
/// near each other along the surface, so the link does not jump between
/// separate limbs); step 4 falls back to invalid links only when no valid
/// one joins a component.
pub fn connect(p: &Pieces, link_radius: f64, close_radius: f64, opts: &Loops) -> Skeleton {
    let valid = opts.valid;
    let n = p.points.len();
    let mut in_chain = vec![false; n];
    let mut is_end = vec![false; n];
    let mut edges: Vec<[usize; 2]> = Vec::new();
    for c in &p.chains {
        for &i in c {
            in_chain[i] = true;
        }
        if let (Some(&a), Some(&b)) = (c.first(), c.last()) {
            is_end[a] = true;
            is_end[b] = true;
        }
        edges.extend(c.windows(2).map(|w| [w[0], w[1]]));
    }
    let connector = |i: usize| is_end[i] || !in_chain[i];
    let tree = PointTree::new(&p.points);
    let mut uf = UnionFind::new(n);
    for &[a, b] in &edges {
        uf.union(a, b);
    }
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for i in (0..n).filter(|&i| connector(i)) {
        tree.within(&p.points[i], link_radius, |j, d2| {
            if j != i && (!connector(j) || j > i) {
                cand.push((d2, i.min(j), i.max(j)));
            }
        });
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    cand.dedup_by(|a, b| a.1 == b.1 && a.2 == b.2);
    for &(_, a, b) in &cand {
        if uf.find(a) != uf.find(b) && valid(a, b) {
            uf.union(a, b);
            edges.push([a, b]);
        }
    }
    close_loops(p, &tree, &mut edges, close_radius, opts);
    let alive = dangling_bridges_removed(n, &edges, &in_chain);
    join_components(&p.points, &mut edges, &alive, valid);
    crate::geometry::graph_ops::keep_nodes(&Skeleton::new(p.points.clone(), edges), &alive)
}

/// Closes the cycles the shape has: for a chain end, each link (valid,
/// within `radius`) to a sample that the graph reaches only the long way
/// round — more than `max(4 × the link, min_cycle)` — is added when the
/// cycle it closes passes `hole(cycle)` (it goes round a hole of the shape
/// rather than through solid). Links are tried shortest first; at most
/// three cycles are tested per chain end.
fn close_loops(
    p: &Pieces,
    tree: &PointTree,
    edges: &mut Vec<[usize; 2]>,
    radius: f64,
    opts: &Loops,
) {
    let n = p.points.len();
    let mut ends: Vec<usize> = p
        .chains
        .iter()
        .filter(|c| c.len() >= 2)
        .flat_map(|c| [c[0], c[c.len() - 1]])
        .collect();
    ends.sort_unstable();
    ends.dedup();
    for e in ends {
        let mut near: Vec<(f64, usize)> = Vec::new();
        tree.within(&p.points[e], radius, |j, d2| {
            if j != e {
                near.push((d2, j));
            }
        });
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let adj = adjacency(n, edges);
        let mut tried = 0;
        for &(d2, j) in &near {
            let gap = d2.sqrt();
            let limit = (4.0 * gap).max(opts.min_cycle);
            if adj[e].contains(&j)
                || graph_distance(&p.points, &adj, e, j, limit).is_some()
                || !(opts.valid)(e, j)
            {
                continue;
            }
            tried += 1;
            let Some(cycle) = shortest_path(&p.points, &adj, e, j) else {
                continue;
            };
            if (opts.hole)(&cycle) {
                edges.push([e, j]);
                break;
            }
            if tried == 3 {
                break;
            }
        }
    }
}

/// Whether a cycle of skeleton points goes round a hole of the sampled
/// shape: its centroid, or the midpoint of one of eight chords across it
/// (from a point to the one half way round), is [`outside`] the shape.
/// The chords find the hole of a lopsided cycle whose centroid falls in
/// the solid part.
pub fn surrounds_hole(cycle: &[Point], surface: &PointTree, eps: f64, reach: f64) -> bool {
    probes(cycle).any(|c| outside(surface, &c, eps, reach))
}

/// How many of the probes of [`surrounds_hole`] (the centroid and the
/// chords' midpoints) lie in the opening the cycle spans: off the surface
/// (beyond `2 eps`), and the line across the cycle through the probe (its
/// normal, the direction its points vary least in) meets no surface point
/// within `reach` either way. A hole the cycle goes round
/// holds several, a slit beside it one; a cycle round a curved sheet (a
/// web between two tentacles) none, though lines along the sheet escape
/// from a probe beside it.
pub fn hole_probes(cycle: &[Point], surface: &PointTree, eps: f64, reach: f64) -> usize {
    let Some(normal) = crate::geometry::least_varying(cycle) else {
        return 0;
    };
    probes(cycle)
        .filter(|c| off_surface(surface, c, eps) && open_along(surface, c, &normal, eps, reach))
        .count()
}

/// Whether `c` lies beyond `2 eps` of every surface point.
fn off_surface(surface: &PointTree, c: &Point, eps: f64) -> bool {
    surface.nearest(c).is_some_and(|(_, d)| d >= 2.0 * eps)
}

/// Whether the line through `c` along unit `d` [`escapes`] both ways.
fn open_along(
    surface: &PointTree,
    c: &Point,
    d: &crate::types::Vector,
    eps: f64,
    reach: f64,
) -> bool {
    escapes(surface, c, d, eps, reach) && escapes(surface, c, &-d, eps, reach)
}

/// Whether a ray from `c` along unit `d`, marched in steps of `eps` up to
/// `reach`, never comes within `eps` of a surface point.
fn escapes(surface: &PointTree, c: &Point, d: &crate::types::Vector, eps: f64, reach: f64) -> bool {
    let steps = (reach / eps).ceil() as usize;
    (1..=steps).all(|k| {
        surface
            .nearest(&(c + d * (k as f64 * eps)))
            .is_none_or(|(_, r)| r >= eps)
    })
}

/// The centroid of a cycle of at least three points, then the midpoints
/// of up to eight chords across it (each from a point to the one half way
/// round).
fn probes(cycle: &[Point]) -> impl Iterator<Item = Point> + '_ {
    let n = cycle.len();
    let centroid = (n >= 3).then(|| {
        Point::from(cycle.iter().map(|p| p.coords).sum::<crate::types::Vector>() / n as f64)
    });
    let chords = if n >= 3 { 8.min(n / 2) } else { 0 };
    centroid.into_iter().chain((0..chords).map(move |k| {
        let i = k * n / (2 * chords);
        nalgebra::center(&cycle[i], &cycle[(i + n / 2) % n])
    }))
}

/// Whether point `c` lies outside the sampled shape, in a hole or gap that
/// the shape surrounds: rays are marched from `c` in steps of `eps` up to
/// `reach` (input units) along the 13 axis and diagonal lines; a ray that
/// never comes within `eps` of a surface point escapes, and `c` is outside
/// when both rays of one line escape. Inside solid no ray escapes; inside
/// an open scan (missing back side) rays escape one way only. A point on
/// the surface (within `2 eps`) is not outside.
pub fn outside(surface: &PointTree, c: &Point, eps: f64, reach: f64) -> bool {
    if !off_surface(surface, c, eps) {
        return false;
    }
    let lines = [
        (1, 0, 0),
        (0, 1, 0),
        (0, 0, 1),
        (1, 1, 0),
        (1, -1, 0),
        (1, 0, 1),
        (1, 0, -1),
        (0, 1, 1),
        (0, 1, -1),
        (1, 1, 1),
        (1, 1, -1),
        (1, -1, 1),
        (1, -1, -1),
    ];
    lines.iter().any(|&(x, y, z)| {
        let d = crate::types::Vector::new(x as f64, y as f64, z as f64).normalize();
        open_along(surface, c, &d, eps, reach)
    })
}

/// What [`connect`] needs to know to accept a link or a loop.
pub struct Loops<'a> {
    /// Whether two samples may be linked at all.
    pub valid: &'a dyn Fn(usize, usize) -> bool,
    /// Whether a cycle (sample indices in order) goes round a hole.
    pub hole: &'a dyn Fn(&[usize]) -> bool,
    /// Shortest cycle worth closing (input units).
    pub min_cycle: f64,
}

/// The nodes of a shortest path between `a` and `b`, both included, from
/// `b` back to `a`.
fn shortest_path(points: &[Point], adj: &[Vec<usize>], a: usize, b: usize) -> Option<Vec<usize>> {
    let mut path = crate::geometry::dijkstra::dijkstra(&[a], f64::INFINITY, Some(b), |u, visit| {
        for &v in &adj[u] {
            visit(v, (points[u] - points[v]).norm());
        }
    })
    .path_to(b)?;
    path.reverse();
    Some(path)
}

fn adjacency(n: usize, edges: &[[usize; 2]]) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); n];
    for &[a, b] in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    adj
}

/// Length of the shortest path from `a` to `b` if it is at most `limit`.
fn graph_distance(
    points: &[Point],
    adj: &[Vec<usize>],
    a: usize,
    b: usize,
    limit: f64,
) -> Option<f64> {
    crate::geometry::dijkstra::dijkstra(&[a], limit, Some(b), |u, visit| {
        for &v in &adj[u] {
            visit(v, (points[u] - points[v]).norm());
        }
    })
    .dist
    .get(&b)
    .copied()
}

/// Which nodes stay once bridge points (not in a chain) of degree ≤ 1 are
/// removed, repeatedly, and isolated nodes too.
fn dangling_bridges_removed(n: usize, edges: &[[usize; 2]], in_chain: &[bool]) -> Vec<bool> {
    let mut alive = vec![true; n];
    let mut deg = vec![0usize; n];
    for &[a, b] in edges {
        deg[a] += 1;
        deg[b] += 1;
    }
    let adj = adjacency(n, edges);
    let mut stack: Vec<usize> = (0..n).filter(|&i| !in_chain[i] && deg[i] <= 1).collect();
    while let Some(u) = stack.pop() {
        if !alive[u] {
            continue;
        }
        alive[u] = false;
        for &v in &adj[u] {
            if alive[v] {
                deg[v] -= 1;
                if !in_chain[v] && deg[v] <= 1 {
                    stack.push(v);
                }
            }
        }
    }
    for i in 0..n {
        if deg[i] == 0 {
            alive[i] = false;
        }
    }
    alive
}

/// Joins the components of the `alive` nodes one by one: repeatedly the
/// shortest valid link between the largest component (by length) and any
/// other; the shortest link of all when no valid one exists.
fn join_components(
    points: &[Point],
    edges: &mut Vec<[usize; 2]>,
    alive: &[bool],
    valid: &dyn Fn(usize, usize) -> bool,
) {
    let n = points.len();
    loop {
        let mut uf = UnionFind::new(n);
        for &[a, b] in edges.iter() {
            uf.union(a, b);
        }
        let roots: Vec<usize> = (0..n).map(|i| uf.find(i)).collect();
        let mut length = vec![0.0; n];
        for &[a, b] in edges.iter() {
            if alive[a] && alive[b] {
                length[roots[a]] += (points[a] - points[b]).norm();
            }
        }
        let mut comps: Vec<usize> = (0..n).filter(|&i| alive[i] && roots[i] == i).collect();
        if comps.len() <= 1 {
            return;
        }
        comps.sort_by(|&a, &b| length[b].total_cmp(&length[a]).then(a.cmp(&b)));
        let main = comps[0];
        let inside: Vec<usize> = (0..n).filter(|&i| alive[i] && roots[i] == main).collect();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for j in (0..n).filter(|&j| alive[j] && roots[j] != main) {
            for &i in &inside {
                pairs.push(((points[i] - points[j]).norm_squared(), i, j));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let pick = pairs
            .iter()
            .take(64)
            .find(|&&(_, a, b)| valid(a, b))
            .or(pairs.first());
        let &(_, a, b) = pick.expect("another component exists");
        edges.push([a, b]);
    }
}

/// `s` with its components joined one by one, each time by the shortest
/// link between the longest component and any other.
pub fn join_pieces(s: &Skeleton) -> Skeleton {
    let mut edges = s.edges.clone();
    let alive = vec![true; s.len()];
    join_components(&s.nodes, &mut edges, &alive, &|_, _| true);
    Skeleton {
        nodes: s.nodes.clone(),
        edges,
        ids: s.ids.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(from: Point, to: Point, n: usize) -> Vec<Point> {
        (0..n)
            .map(|k| from + (to - from) * (k as f64 / (n - 1) as f64))
            .collect()
    }

    #[test]
    fn joins_a_star_through_bridge_points_without_loops() {
        let c = Point::origin();
        let mut pts = Vec::new();
        let mut chains = Vec::new();
        for d in [[1.0, 0.0, 0.0], [-0.5, 0.87, 0.0], [-0.5, -0.87, 0.0]] {
            let dir = crate::types::Vector::new(d[0], d[1], d[2]);
            let start = pts.len();
            pts.extend(line(c + dir * 0.2, c + dir * 1.0, 9));
            chains.push((start..pts.len()).collect());
        }
        pts.push(c); // bridge point at the junction
        pts.push(Point::new(3.0, 3.0, 0.0)); // stray far away: must go
        let loops = Loops {
            valid: &|_, _| true,
            hole: &|_| true,
            min_cycle: 0.5,
        };
        let s = connect(
            &Pieces {
                points: pts,
                chains,
            },
            0.3,
            0.15,
            &loops,
        );
        let t = s.topology();
        assert_eq!(
            (t.components, t.loops, t.endpoints, t.junctions),
            (1, 0, 3, 1),
            "{t:?}"
        );
        assert_eq!(s.len(), 28);
    }

    #[test]
    fn a_cycle_round_a_hole_has_probes_in_it_and_one_over_a_sheet_none() {
        // A flat sheet of points 0.02 apart on z = 0, with a hole of radius
        // 0.3 round the origin. A cycle of radius 0.4 in the sheet goes
        // round the hole: its probes (all at the centre) are in it. The same
        // cycle lifted 0.1 above a sheet without a hole (the skeleton inside
        // two tentacles, a web between them) goes round no hole, though
        // every line along the sheet escapes from its centre.
        let sheet = |hole: f64| -> Vec<Point> {
            let mut pts = Vec::new();
            for i in -50..=50 {
                for j in -50..=50 {
                    let p = Point::new(0.02 * i as f64, 0.02 * j as f64, 0.0);
                    if p.coords.norm() > hole {
                        pts.push(p);
                    }
                }
            }
            pts
        };
        let cycle = |z: f64| -> Vec<Point> {
            (0..24)
                .map(|k| {
                    let a = k as f64 / 24.0 * std::f64::consts::TAU;
                    Point::new(0.4 * a.cos(), 0.4 * a.sin(), z)
                })
                .collect()
        };
        let (eps, reach) = (0.03, 0.5);
        let holed = PointTree::new(&sheet(0.3));
        assert!(hole_probes(&cycle(0.0), &holed, eps, reach) >= 2);
        let web = PointTree::new(&sheet(0.0));
        let over = cycle(0.1);
        assert!(outside(&web, &Point::new(0.0, 0.0, 0.1), eps, reach));
        assert_eq!(hole_probes(&over, &web, eps, reach), 0);
    }

    #[test]
    fn keeps_a_ring_closed() {
        let n = 40;
        let pts: Vec<Point> = (0..n)
            .map(|k| {
                let a = k as f64 / n as f64 * std::f64::consts::TAU;
                Point::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        // Two chains around the ring with small gaps between them.
        let chains = vec![(0..19).collect(), (21..39).collect()];
        let loops = Loops {
            valid: &|_, _| true,
            hole: &|_| true,
            min_cycle: 0.5,
        };
        let s = connect(
            &Pieces {
                points: pts,
                chains,
            },
            0.4,
            0.4,
            &loops,
        );
        let t = s.topology();
        assert_eq!((t.components, t.loops), (1, 1), "{t:?}");
    }
}
