//! Approximate geodesic neighbourhoods on a sampled surface: the points are
//! grouped into small patches, neighbouring patches are linked where their
//! points are neighbours, and distances run along those links. Two limbs
//! that nearly touch are close in space but far apart along the surface;
//! this is what tells them apart.

use crate::geometry::dijkstra::Ordered;
use crate::geometry::kdtree::PointTree;
use crate::types::Point;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Patches of a point set and the graph between them.
#[derive(Debug, Clone)]
pub struct SurfaceGraph {
    /// Patch of every input point.
    pub patch_of: Vec<u32>,
    /// Patch centres (the seed point of each patch).
    pub centres: Vec<Point>,
    /// Neighbouring patches with the distance between their centres.
    adj: Vec<Vec<(u32, f64)>>,
    /// Median distance of a point to its `k`-th nearest neighbour: the
    /// sampling spacing (input units).
    pub spacing: f64,
}

/// Each point's `k` nearest other points (with itself first: `k + 1`
/// entries, nearest first) and the sampling spacing, the median distance
/// to the `k`-th neighbour.
fn nearest_with_spacing(
    points: &[Point],
    tree: &PointTree,
    k: usize,
) -> (Vec<Vec<(usize, f64)>>, f64) {
    use rayon::prelude::*;
    let knn: Vec<Vec<(usize, f64)>> = points
        .par_iter()
        .map(|p| tree.nearest_n(p, k + 1))
        .collect();
    let mut kth: Vec<f64> = knn.iter().filter_map(|n| n.last().map(|x| x.1)).collect();
    kth.sort_by(f64::total_cmp);
    let spacing = kth.get(kth.len() / 2).copied().unwrap_or(0.0);
    (knn, spacing)
}

/// A set of patches, as bits.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchSet(Vec<u64>);

impl PatchSet {
    /// Whether `patch` is in the set.
    pub fn contains(&self, patch: u32) -> bool {
        let p = patch as usize;
        self.0.get(p / 64).is_some_and(|w| w >> (p % 64) & 1 == 1)
    }
}

impl SurfaceGraph {
    /// Groups `points` into patches of radius about `patch_radius` (seeds
    /// taken in index order, each point joining the nearest seed) and links
    /// two patches when one of the `k` nearest neighbours of a point lies in
    /// the other, closer than `link_factor` × the median distance of points
    /// to their `k`-th neighbour (so sparse clouds stay linked and gaps
    /// wider than the sampling are not bridged). Lengths in input units.
    pub fn new(
        points: &[Point],
        tree: &PointTree,
        patch_radius: f64,
        k: usize,
        link_factor: f64,
    ) -> Self {
        let mut seeds: Vec<usize> = Vec::new();
        let cell = patch_radius;
        let key = |p: &Point| {
            (
                (p.x / cell).floor() as i64,
                (p.y / cell).floor() as i64,
                (p.z / cell).floor() as i64,
            )
        };
        let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> =
            std::collections::HashMap::new();
        let r2 = patch_radius * patch_radius;
        for (i, p) in points.iter().enumerate() {
            let (a, b, c) = key(p);
            let mut near = false;
            'look: for da in -1..=1 {
                for db in -1..=1 {
                    for dc in -1..=1 {
                        if let Some(v) = grid.get(&(a + da, b + db, c + dc)) {
                            if v.iter().any(|&s| (points[s] - p).norm_squared() < r2) {
                                near = true;
                                break 'look;
                            }
                        }
                    }
                }
            }
            if !near {
                grid.entry((a, b, c)).or_default().push(i);
                seeds.push(i);
            }
        }
        let centres: Vec<Point> = seeds.iter().map(|&i| points[i]).collect();
        let ctree = PointTree::new(&centres);
        let patch_of: Vec<u32> = points
            .iter()
            .map(|p| ctree.nearest(p).map_or(0, |(k, _)| k as u32))
            .collect();
        let (knn, spacing) = nearest_with_spacing(points, tree, k);
        let link_max = link_factor * spacing;
        let mut adj: Vec<Vec<(u32, f64)>> = vec![Vec::new(); centres.len()];
        for (i, nbrs) in knn.iter().enumerate() {
            for &(j, d) in nbrs {
                if d > link_max {
                    continue;
                }
                let (a, b) = (patch_of[i], patch_of[j]);
                if a != b && !adj[a as usize].iter().any(|&(x, _)| x == b) {
                    let w = (centres[a as usize] - centres[b as usize]).norm();
                    adj[a as usize].push((b, w));
                    adj[b as usize].push((a, w));
                }
            }
        }
        for a in &mut adj {
            a.sort_by_key(|&(b, _)| b);
        }
        SurfaceGraph {
            patch_of,
            centres,
            adj,
            spacing,
        }
    }

    /// Number of patches.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// True when there are no patches.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// The patches within graph distance `radius` of `from` (input units).
    pub fn disc(&self, from: u32, radius: f64) -> PatchSet {
        let mut bits = vec![0u64; self.len().div_ceil(64)];
        let mut dist = vec![f64::INFINITY; self.len()];
        let mut heap = BinaryHeap::new();
        dist[from as usize] = 0.0;
        heap.push((Reverse(Ordered(0.0)), from));
        while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
            if d > dist[u as usize] {
                continue;
            }
            bits[u as usize / 64] |= 1 << (u % 64);
            for &(v, w) in &self.adj[u as usize] {
                let nd = d + w;
                if nd <= radius && nd < dist[v as usize] {
                    dist[v as usize] = nd;
                    heap.push((Reverse(Ordered(nd)), v));
                }
            }
        }
        PatchSet(bits)
    }

    /// Graph distance from patch `a` to patch `b` if it is at most `limit`
    /// (input units).
    pub fn distance(&self, a: u32, b: u32, limit: f64) -> Option<f64> {
        crate::geometry::dijkstra::dijkstra(&[a as usize], limit, Some(b as usize), |u, visit| {
            for &(v, w) in &self.adj[u] {
                visit(v as usize, w);
            }
        })
        .dist
        .get(&(b as usize))
        .copied()
    }
}

/// The k-nearest-neighbour graph of a sampled surface: point `i` is linked
/// to each of its `k` nearest neighbours (both ways) closer than
/// `link_factor` × the sampling spacing, so a gap wider than the sampling
/// is not bridged and isolated outliers stay alone. Stored as compressed
/// adjacency lists in index order (deterministic).
#[derive(Debug, Clone)]
pub struct NeighbourGraph {
    // Compact (u32 indices, f32 lengths, exact capacities): propagation
    // keeps one graph a frame for a whole segment.
    offsets: Vec<u32>,
    targets: Vec<u32>,
    lengths: Vec<f32>,
    /// Median distance of a point to its `k`-th nearest neighbour (input
    /// units): the sampling spacing.
    pub spacing: f64,
}

impl NeighbourGraph {
    /// Builds the graph of `points` (with `tree` over them).
    pub fn new(points: &[Point], tree: &PointTree, k: usize, link_factor: f64) -> Self {
        let (knn, spacing) = nearest_with_spacing(points, tree, k);
        let link_max = link_factor * spacing;
        // Links both ways, each point's list sorted and without repeats,
        // in flat arrays (a few allocations, not one a point).
        let n = points.len();
        let linked = |i: usize| {
            knn[i]
                .iter()
                .filter(move |&&(j, d)| j != i && d <= link_max)
                .map(|&(j, _)| j)
        };
        let mut start = vec![0usize; n + 1];
        for i in 0..n {
            for j in linked(i) {
                start[i + 1] += 1;
                start[j + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        // Indices are u32: up to 4·10⁹ links, 20 a point at most (10
        // neighbours both ways), so 2·10⁸ points: the CLI's largest
        // `--max-points`.
        assert!(start[n] <= u32::MAX as usize, "neighbour graph too large");
        let mut fill = start.clone();
        let mut raw = vec![0u32; start[n]];
        for i in 0..n {
            for j in linked(i) {
                raw[fill[i]] = j as u32;
                fill[i] += 1;
                raw[fill[j]] = i as u32;
                fill[j] += 1;
            }
        }
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0u32);
        let mut targets: Vec<u32> = Vec::with_capacity(raw.len());
        for a in 0..n {
            let list = &mut raw[start[a]..start[a + 1]];
            list.sort_unstable();
            let mut last = None;
            for &b in list.iter() {
                if last != Some(b) {
                    targets.push(b);
                    last = Some(b);
                }
            }
            offsets.push(targets.len() as u32);
        }
        targets.shrink_to_fit();
        let mut lengths = Vec::with_capacity(targets.len());
        for a in 0..n {
            let r = offsets[a] as usize..offsets[a + 1] as usize;
            lengths.extend(
                targets[r]
                    .iter()
                    .map(|&b| (points[a] - points[b as usize]).norm() as f32),
            );
        }
        NeighbourGraph {
            offsets,
            targets,
            lengths,
            spacing,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True for a graph over no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of point `i` with the distances to them (input units,
    /// stored in single precision), in index order.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.offsets[i] as usize..self.offsets[i + 1] as usize;
        self.targets[r.clone()]
            .iter()
            .zip(&self.lengths[r])
            .map(|(&j, &d)| (j as usize, d as f64))
    }

    /// Connected component of every point (labels `0..count` in order of
    /// each component's lowest index) and the count.
    pub fn components(&self) -> (Vec<usize>, usize) {
        let n = self.len();
        let mut label = vec![usize::MAX; n];
        let mut count = 0;
        let mut stack = Vec::new();
        for s in 0..n {
            if label[s] != usize::MAX {
                continue;
            }
            label[s] = count;
            stack.push(s);
            while let Some(u) = stack.pop() {
                for (v, _) in self.neighbours(u) {
                    if label[v] == usize::MAX {
                        label[v] = count;
                        stack.push(v);
                    }
                }
            }
            count += 1;
        }
        (label, count)
    }

    /// Graph distances from the nearest of `sources` (infinite where not
    /// reached).
    pub fn distances(&self, sources: &[usize]) -> Vec<f64> {
        let mut dist = vec![f64::INFINITY; self.len()];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            dist[s] = 0.0;
            heap.push((Reverse(Ordered(0.0)), s));
        }
        while let Some((Reverse(Ordered(d)), u)) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            for (v, w) in self.neighbours(u) {
                let nd = d + w;
                if nd < dist[v] {
                    dist[v] = nd;
                    heap.push((Reverse(Ordered(nd)), v));
                }
            }
        }
        dist
    }
}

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

/// A cross-section of the surface: the circle fitted to the points of one
/// connected piece of a planar slab.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Centre of the fitted circle, in the slab's plane.
    pub centre: Point,
    /// Its radius.
    pub radius: f64,
    /// Points in the piece.
    pub count: usize,
    /// Root mean square distance of the piece's points from the circle.
    pub rms: f64,
}

/// Where [`section`] cuts: the plane through `through` perpendicular to the
/// unit vector `normal`, thickened to `half_width` either side, out to
/// `reach` from `through`, with `trim_rounds` rounds of trimming.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slab {
    /// A point of the plane (the skeleton node).
    pub through: Point,
    /// Unit normal of the plane (the skeleton's direction there).
    pub normal: crate::types::Vector,
    /// Half the slab's thickness.
    pub half_width: f64,
    /// How far from `through` the section may reach.
    pub reach: f64,
    /// Distance from `through` to the surface ([`PointTree::depth`]):
    /// where the search for the slab's point nearest to it starts.
    pub depth: f64,
    /// Rounds of refitting on the points near the last circle.
    pub trim_rounds: usize,
}

/// The cross-section of the surface in `slab` (through `x`, perpendicular
/// to the unit vector `t`): the points within `half_width` of that plane
/// and `reach` of `x`, the connected piece (along `g`'s links inside the slab) of the one
/// nearest to `x`, and the circle fitted to it ([`circle_fit`], in the
/// plane: a half ring seen from one side gives about the same centre as
/// the whole). With `trim_rounds`, the fit is repeated that many times on
/// the points within 2.5 × the median distance from the last circle (the
/// section of the part the node is in, without a neighbouring part the
/// slab also cuts). `None` when the piece runs out to `reach` (not a closed
/// section round `x`: a junction, or the plane cuts along a part), has
/// fewer than 8 points, the trimming keeps less than half of them, or the
/// fit is degenerate.
pub fn section(
    points: &[Point],
    tree: &PointTree,
    g: &NeighbourGraph,
    slab: &Slab,
) -> Option<Section> {
    let Slab {
        through: x,
        normal: t,
        half_width,
        reach,
        depth,
        trim_rounds,
    } = *slab;
    let (x, t) = (&x, &t);
    let reach2 = reach * reach;
    let in_slab = |j: usize| {
        let d = points[j] - x;
        d.dot(t).abs() <= half_width && d.norm_squared() <= reach2
    };
    // The slab's point nearest to `x`, looked for in spheres growing from
    // about the surface's distance out to `reach` (the slab is never
    // gathered whole: on a thick part the sphere of `reach` holds
    // thousands of points, the slab's piece a few hundred).
    // A NaN or empty reach has no section (and would never be reached).
    if !reach.is_finite() || reach <= 0.0 {
        return None;
    }
    let mut r = (1.5 * depth + g.spacing).min(reach);
    if r.is_nan() || r <= 0.0 {
        r = reach;
    }
    let seed = loop {
        let mut best: Option<(f64, usize)> = None;
        tree.within(x, r, |j, _| {
            if in_slab(j) {
                let d2 = (points[j] - x).norm_squared();
                if best.is_none_or(|(b, i)| d2.total_cmp(&b).then(j.cmp(&i)).is_lt()) {
                    best = Some((d2, j));
                }
            }
        });
        match best {
            Some((_, j)) => break j,
            None if r >= reach => return None,
            None => r = (2.0 * r).min(reach),
        }
    };
    // The connected piece of the slab round the seed, along `g`'s links.
    let mut seen = vec![false; points.len()];
    let mut piece = vec![seed];
    seen[seed] = true;
    let mut k = 0;
    let edge = 0.9 * reach;
    while k < piece.len() {
        let u = piece[k];
        k += 1;
        if (points[u] - x).norm() > edge {
            return None;
        }
        for (v, _) in g.neighbours(u) {
            if !seen[v] && in_slab(v) {
                seen[v] = true;
                piece.push(v);
            }
        }
    }
    if piece.len() < 8 {
        return None;
    }
    // Plane basis.
    let a = if t.x.abs() < 0.9 {
        crate::types::Vector::x()
    } else {
        crate::types::Vector::y()
    };
    let e1 = t.cross(&a).normalize();
    let e2 = t.cross(&e1);
    let uv: Vec<(f64, f64)> = piece
        .iter()
        .map(|&j| {
            let d = points[j] - x;
            (d.dot(&e1), d.dot(&e2))
        })
        .collect();
    let fit = |keep: &[bool]| -> Option<(f64, f64, f64)> {
        let kept: Vec<(f64, f64)> = uv
            .iter()
            .zip(keep)
            .filter(|(_, &k)| k)
            .map(|(&p, _)| p)
            .collect();
        circle_fit(&kept)
    };
    let residual = |&(u, v): &(f64, f64), (cu, cv, radius): (f64, f64, f64)| {
        ((u - cu).hypot(v - cv) - radius).abs()
    };
    // Trimmed fit: the circle of the part the node is in, not pulled by a
    // neighbouring part the slab also cuts (an arm beside a scan's torso).
    let mut keep = vec![true; uv.len()];
    let mut circle = fit(&keep)?;
    for _ in 0..trim_rounds {
        let mut res: Vec<f64> = uv.iter().map(|p| residual(p, circle)).collect();
        let mut sorted = res.clone();
        sorted.sort_by(f64::total_cmp);
        let cut = (2.5 * sorted[sorted.len() / 2]).max(0.5 * g.spacing);
        for (k, r) in keep.iter_mut().zip(res.iter_mut()) {
            *k = *r <= cut;
        }
        if keep.iter().filter(|&&k| k).count() < (uv.len() / 2).max(8) {
            return None;
        }
        circle = fit(&keep)?;
    }
    let (cu, cv, radius) = circle;
    let kept: Vec<f64> = uv
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(p, _)| residual(p, circle))
        .collect();
    let sq: f64 = kept.iter().map(|r| r * r).sum();
    Some(Section {
        centre: x + e1 * cu + e2 * cv,
        radius,
        count: kept.len(),
        rms: (sq / kept.len() as f64).sqrt(),
    })
}

/// The circle through planar points `(u, v)`: centre `(u, v)` and radius
/// (the points' units), or `None` for fewer than 3 points or points that
/// are not finite (points on a line give no circle or one that does not
/// fit them; [`section`] reports the fit's rms for its callers to judge).
/// The simple algebraic (Kåsa) fit where
/// the points go round at least 270° of it ([`arc_sectors`] ≥ 12 of 16),
/// [`circle_taubin`] where they cover a partial arc (a single-view scan's
/// half ring: Kåsa's circle shrinks towards the points there, and the
/// centre with it), unless Taubin's centre lies more than Kåsa's radius
/// from Kåsa's (a piece that is no arc: where two parts meet; without
/// this test clean key frames lost precision on a few poses). What
/// [`section`] fits.
pub fn circle_fit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let kasa = circle_kasa(pts)?;
    if arc_sectors(pts, kasa) >= 12 {
        return Some(kasa);
    }
    match circle_taubin(pts) {
        Some(t) if (t.0 - kasa.0).hypot(t.1 - kasa.1) <= kasa.2 => Some(t),
        _ => Some(kasa),
    }
}

/// Kåsa's algebraic circle fit: least squares of `u² + v² + a u + b v + c`.
fn circle_kasa(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(u, v) in pts {
        let row = nalgebra::Vector3::new(u, v, 1.0);
        m += row * row.transpose();
        r -= row * (u * u + v * v);
    }
    let sol = m.cholesky()?.solve(&r);
    let (cu, cv) = (-0.5 * sol[0], -0.5 * sol[1]);
    let r2 = cu * cu + cv * cv - sol[2];
    (r2.is_finite() && r2 > 0.0).then(|| (cu, cv, r2.sqrt()))
}

/// How many of 16 equal sectors round the centre of `circle` hold a point.
pub fn arc_sectors(pts: &[(f64, f64)], (cu, cv, _): (f64, f64, f64)) -> usize {
    let mut sectors = [false; 16];
    for &(u, v) in pts {
        let a = (v - cv).atan2(u - cu) + std::f64::consts::PI;
        sectors[((a / std::f64::consts::TAU * 16.0) as usize).min(15)] = true;
    }
    sectors.iter().filter(|&&b| b).count()
}

/// The circle through planar points `(u, v)` by Taubin's algebraic fit
/// (G. Taubin 1991, in N. Chernov's Newton form): centre `(u, v)` and
/// radius, or `None` for fewer than 3 points or a degenerate set. Unlike
/// the simple algebraic (Kåsa) fit, it is nearly unbiased on a partial
/// arc with noise, as a single-view scan gives half a ring: Kåsa's circle
/// shrinks towards the points there.
pub fn circle_taubin(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mu, mv) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), &(u, v)| (a + u / n, b + v / n));
    let (mut mxx, mut myy, mut mxy, mut mxz, mut myz, mut mzz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for &(u, v) in pts {
        let (x, y) = (u - mu, v - mv);
        let z = x * x + y * y;
        mxx += x * x;
        myy += y * y;
        mxy += x * y;
        mxz += x * z;
        myz += y * z;
        mzz += z * z;
    }
    let (mxx, myy, mxy, mxz, myz, mzz) = (mxx / n, myy / n, mxy / n, mxz / n, myz / n, mzz / n);
    let mz = mxx + myy;
    let cov_xy = mxx * myy - mxy * mxy;
    let var_z = mzz - mz * mz;
    let a3 = 4.0 * mz;
    let a2 = -3.0 * mz * mz - mzz;
    let a1 = var_z * mz + 4.0 * cov_xy * mz - mxz * mxz - myz * myz;
    let a0 = mxz * (mxz * myy - myz * mxy) + myz * (myz * mxx - mxz * mxy) - var_z * cov_xy;
    // Newton's method on the characteristic polynomial, from 0 (where
    // the polynomial is Kåsa's); it stops where a step no longer lowers
    // |P|. A root below 0, or no stop within the steps, is no Taubin
    // circle: `None` (and `circle_fit` keeps Kåsa's).
    const NEWTON_STEPS: usize = 99;
    let (mut x, mut y) = (0.0f64, a0);
    let mut stopped = false;
    for _ in 0..NEWTON_STEPS {
        let dy = a1 + x * (2.0 * a2 + 3.0 * a3 * x);
        let xn = x - y / dy;
        if xn == x || !xn.is_finite() {
            stopped = true;
            break;
        }
        let yn = a0 + xn * (a1 + xn * (a2 + xn * a3));
        if yn.abs() >= y.abs() {
            stopped = true;
            break;
        }
        x = xn;
        y = yn;
    }
    if !stopped || x < 0.0 {
        return None;
    }
    let det = x * x - x * mz + cov_xy;
    let cx = (mxz * (myy - x) - myz * mxy) / det / 2.0;
    let cy = (myz * (mxx - x) - mxz * mxy) / det / 2.0;
    let r2 = cx * cx + cy * cy + mz;
    (cx.is_finite() && cy.is_finite() && r2.is_finite() && r2 > 0.0)
        .then(|| (cx + mu, cy + mv, r2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two parallel cylinders 0.25 apart (axis to axis, radius 0.1), joined
    /// at one end by a bar: close in space, far along the surface.
    #[test]
    fn near_but_separate_tubes_are_far_apart_on_the_surface() {
        let mut pts = Vec::new();
        for i in 0..6000 {
            let t = (0.5 + i as f64 * 0.754_877_666_246_692_7).fract();
            let a = std::f64::consts::TAU * (0.5 + i as f64 * 0.569_840_290_998_053_2).fract();
            let x0 = if i % 2 == 0 { 0.0 } else { 0.25 };
            pts.push(Point::new(x0 + 0.1 * a.cos(), 2.0 * t, 0.1 * a.sin()));
        }
        let tree = PointTree::new(&pts);
        let g = SurfaceGraph::new(&pts, &tree, 0.03, 6, 2.0);
        let p = g.patch_of[tree.nearest(&Point::new(0.1, 1.0, 0.0)).unwrap().0];
        let q = g.patch_of[tree.nearest(&Point::new(0.15, 1.0, 0.0)).unwrap().0];
        let around = g.patch_of[tree.nearest(&Point::new(-0.1, 1.0, 0.0)).unwrap().0];
        let disc = g.disc(p, 0.5);
        assert!(
            disc.contains(p) && disc.contains(around),
            "own tube reached"
        );
        assert!(!disc.contains(q), "the other tube is not");
    }

    /// A tube's section is its ring; a NaN node or reach has none (and
    /// does not hang the search).
    #[test]
    fn sections_of_a_tube_and_of_nan() {
        let pts = crate::lab::test_shapes::cylinder(6000);
        let tree = PointTree::new(&pts);
        let g = NeighbourGraph::new(&pts, &tree, 6, 1.5);
        let slab = Slab {
            through: Point::new(0.1, 0.02, 0.0),
            normal: crate::types::Vector::x(),
            half_width: 0.01,
            reach: 0.3,
            depth: tree.depth(&Point::new(0.1, 0.02, 0.0)),
            trim_rounds: 2,
        };
        let s = section(&pts, &tree, &g, &slab).expect("a ring");
        assert!(
            (s.centre - Point::new(0.1, 0.0, 0.0)).norm() < 0.005,
            "{:?}",
            s.centre
        );
        assert!((s.radius - 0.1).abs() < 0.005);
        let nan = Point::new(f64::NAN, 0.0, 0.0);
        assert!(section(
            &pts,
            &tree,
            &g,
            &Slab {
                through: nan,
                ..slab
            }
        )
        .is_none());
        assert!(section(
            &pts,
            &tree,
            &g,
            &Slab {
                reach: f64::NAN,
                ..slab
            }
        )
        .is_none());
    }

    /// A half ring of radius 1 with noise a fifth of the radius, as a
    /// single-view scan cuts a limb: Taubin's fit keeps the radius and
    /// the centre, Kåsa's shrinks the circle towards the points.
    #[test]
    fn a_noisy_half_ring_keeps_its_centre() {
        let pts: Vec<(f64, f64)> = (0..200)
            .map(|i| {
                let a = std::f64::consts::PI * (i as f64 + 0.5) / 200.0;
                let noise = 0.2 * ((i as f64 * 0.618_034).fract() - 0.5) * 2.0;
                (
                    2.0 + (1.0 + noise) * a.cos(),
                    -1.0 + (1.0 + noise) * a.sin(),
                )
            })
            .collect();
        let kasa = circle_kasa(&pts).unwrap();
        let (cu, cv, r) = circle_fit(&pts).unwrap();
        assert!(arc_sectors(&pts, kasa) < 12, "{}", arc_sectors(&pts, kasa));
        let off = (cu - 2.0).hypot(cv + 1.0);
        let kasa_off = (kasa.0 - 2.0).hypot(kasa.1 + 1.0);
        assert!(off < 0.03 && (r - 1.0).abs() < 0.03, "{cu} {cv} {r}");
        assert!(kasa_off > 2.0 * off, "Kåsa {kasa:?}");
        // A whole ring: Kåsa's fit, the same circle.
        let ring: Vec<(f64, f64)> = (0..64)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 64.0;
                (a.cos(), a.sin())
            })
            .collect();
        let (cu, cv, r) = circle_fit(&ring).unwrap();
        assert!(cu.abs() < 1e-9 && cv.abs() < 1e-9 && (r - 1.0).abs() < 1e-9);
        // No circle through two points or a NaN.
        assert!(circle_fit(&ring[..2]).is_none());
        let mut bad = pts.clone();
        bad[7].0 = f64::NAN;
        assert!(circle_fit(&bad).is_none());
    }
}
