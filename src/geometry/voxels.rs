//! A regular voxel grid over a bounding box, with the two sweeps the
//! volumetric key-frame skeleton needs: a 6-connected flood fill and the
//! exact squared Euclidean distance transform (Felzenszwalb and
//! Huttenlocher's separable algorithm, "Distance Transforms of Sampled
//! Functions", 2012).

use crate::types::Point;

/// A grid of `dims` cubic voxels of side `h` whose voxel `(0, 0, 0)` has
/// its centre at `origin`. Voxel `(x, y, z)` has index `x + nx (y + ny z)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Voxels along x, y and z.
    pub dims: [usize; 3],
    /// Centre of voxel `(0, 0, 0)`.
    pub origin: Point,
    /// Side of a voxel (input units).
    pub h: f64,
}

/// The 26 neighbour offsets of a voxel, faces first (the first 6 are its
/// face neighbours).
pub const NEIGHBOURS_26: [[i32; 3]; 26] = {
    let mut out = [[0i32; 3]; 26];
    // Faces first, then edges, then corners.
    let faces = [
        [1, 0, 0],
        [-1, 0, 0],
        [0, 1, 0],
        [0, -1, 0],
        [0, 0, 1],
        [0, 0, -1],
    ];
    let mut k = 0;
    while k < 6 {
        out[k] = faces[k];
        k += 1;
    }
    let mut order = 2;
    while order <= 3 {
        let mut z = -1;
        while z <= 1 {
            let mut y = -1;
            while y <= 1 {
                let mut x = -1;
                while x <= 1 {
                    let nonzero = (x != 0) as i32 + (y != 0) as i32 + (z != 0) as i32;
                    if nonzero == order {
                        out[k] = [x, y, z];
                        k += 1;
                    }
                    x += 1;
                }
                y += 1;
            }
            z += 1;
        }
        order += 1;
    }
    out
};

impl Grid {
    /// A grid of voxels of side `h` covering `lo..hi` with `margin` empty
    /// voxels on every side.
    pub fn covering(lo: &Point, hi: &Point, h: f64, margin: usize) -> Self {
        let dims = [0, 1, 2].map(|a| ((hi[a] - lo[a]) / h).ceil() as usize + 1 + 2 * margin);
        let origin = Point::new(
            lo.x - margin as f64 * h,
            lo.y - margin as f64 * h,
            lo.z - margin as f64 * h,
        );
        Grid { dims, origin, h }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// True for a grid without voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The index of voxel `(x, y, z)`.
    pub fn index(&self, [x, y, z]: [usize; 3]) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// The voxel coordinates of index `i`.
    pub fn coords(&self, i: usize) -> [usize; 3] {
        let x = i % self.dims[0];
        let y = (i / self.dims[0]) % self.dims[1];
        let z = i / (self.dims[0] * self.dims[1]);
        [x, y, z]
    }

    /// The voxel containing `p`, if it lies in the grid.
    pub fn voxel_of(&self, p: &Point) -> Option<usize> {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let v = ((p[a] - self.origin[a]) / self.h).round();
            if v < 0.0 || v >= self.dims[a] as f64 {
                return None;
            }
            c[a] = v as usize;
        }
        Some(self.index(c))
    }

    /// The centre of voxel `i`.
    pub fn centre(&self, i: usize) -> Point {
        let [x, y, z] = self.coords(i);
        Point::new(
            self.origin.x + x as f64 * self.h,
            self.origin.y + y as f64 * self.h,
            self.origin.z + z as f64 * self.h,
        )
    }

    /// The neighbour of voxel `i` at offset `d`, if it lies in the grid.
    pub fn offset(&self, i: usize, d: [i32; 3]) -> Option<usize> {
        let c = self.coords(i);
        let mut n = [0usize; 3];
        for a in 0..3 {
            let v = c[a] as i64 + d[a] as i64;
            if v < 0 || v >= self.dims[a] as i64 {
                return None;
            }
            n[a] = v as usize;
        }
        Some(self.index(n))
    }

    /// The index steps to the 26 neighbours (in the order of
    /// [`NEIGHBOURS_26`]): `i + delta` is the neighbour of a voxel `i` that
    /// is not on the grid's outer layer.
    pub fn neighbour_deltas(&self) -> [isize; 26] {
        let (nx, ny) = (self.dims[0] as isize, self.dims[1] as isize);
        NEIGHBOURS_26.map(|[x, y, z]| x as isize + nx * (y as isize + ny * z as isize))
    }

    /// Whether voxel `i` lies on the grid's outer layer.
    pub fn on_border(&self, i: usize) -> bool {
        let c = self.coords(i);
        (0..3).any(|a| c[a] == 0 || c[a] + 1 == self.dims[a])
    }

    /// `cells` grown by `layers` steps to the 26 neighbours (on a grid one
    /// voxel deep, the 8 in its plane).
    pub fn grown(&self, cells: &[bool], layers: usize) -> Vec<bool> {
        let mut cur = cells.to_vec();
        for _ in 0..layers {
            let mut next = cur.clone();
            for (i, &c) in cur.iter().enumerate() {
                if c {
                    for d in &NEIGHBOURS_26 {
                        if let Some(j) = self.offset(i, *d) {
                            next[j] = true;
                        }
                    }
                }
            }
            cur = next;
        }
        cur
    }

    /// The voxels where `open` holds that a run of neighbours (any of the
    /// 26, every voxel of it open) joins to one of `seeds` (seeds where
    /// `open` does not hold are passed over).
    pub fn reached_from(&self, open: &[bool], seeds: impl IntoIterator<Item = usize>) -> Vec<bool> {
        let mut reached = vec![false; self.len()];
        let mut stack: Vec<usize> = seeds.into_iter().filter(|&v| open[v]).collect();
        while let Some(v) = stack.pop() {
            if reached[v] {
                continue;
            }
            reached[v] = true;
            for d in &NEIGHBOURS_26 {
                if let Some(w) = self.offset(v, *d).filter(|&w| open[w] && !reached[w]) {
                    stack.push(w);
                }
            }
        }
        reached
    }

    /// The voxels reachable from the grid's outer layer through voxels
    /// where `open` holds, by face steps (6-connectivity).
    pub fn flood_from_border(&self, open: &[bool]) -> Vec<bool> {
        let mut reached = vec![false; self.len()];
        let mut stack: Vec<usize> = (0..self.len())
            .filter(|&i| open[i] && self.on_border(i))
            .collect();
        for &i in &stack {
            reached[i] = true;
        }
        let deltas = self.neighbour_deltas();
        while let Some(i) = stack.pop() {
            let border = self.on_border(i);
            for (k, d) in NEIGHBOURS_26[..6].iter().enumerate() {
                let j = if border {
                    match self.offset(i, *d) {
                        Some(j) => j,
                        None => continue,
                    }
                } else {
                    i.wrapping_add_signed(deltas[k])
                };
                if open[j] && !reached[j] {
                    reached[j] = true;
                    stack.push(j);
                }
            }
        }
        reached
    }

    /// The squared distance, in voxels, from every voxel to the nearest
    /// voxel where `source` holds (`f64::INFINITY` where there is none).
    pub fn squared_distance_to(&self, source: &[bool]) -> Vec<f64> {
        let mut f: Vec<f64> = source
            .iter()
            .map(|&s| if s { 0.0 } else { f64::INFINITY })
            .collect();
        for axis in 0..3 {
            self.transform_along(&mut f, axis);
        }
        f
    }

    /// One pass of the separable transform: every line of the grid along
    /// `axis` replaced by its lower envelope of parabolas.
    fn transform_along(&self, f: &mut [f64], axis: usize) {
        let n = self.dims[axis];
        let stride = match axis {
            0 => 1,
            1 => self.dims[0],
            _ => self.dims[0] * self.dims[1],
        };
        let mut line = vec![0.0; n];
        let mut out = vec![0.0; n];
        let mut v = vec![0usize; n];
        let mut z = vec![0.0; n + 1];
        // The first voxel of every line along `axis`.
        let [nx, ny, nz] = self.dims;
        let starts: Vec<usize> = match axis {
            0 => (0..ny * nz).map(|k| k * nx).collect(),
            1 => (0..nz)
                .flat_map(|zz| (0..nx).map(move |x| x + nx * ny * zz))
                .collect(),
            _ => (0..nx * ny).collect(),
        };
        for start in starts {
            for (k, l) in line.iter_mut().enumerate() {
                *l = f[start + k * stride];
            }
            lower_envelope(&line, &mut out, &mut v, &mut z);
            for (k, o) in out.iter().enumerate() {
                f[start + k * stride] = *o;
            }
        }
    }
}

/// The 1D squared distance transform of `f` into `d` (`v` and `z` are
/// scratch of lengths `n` and `n + 1`): `d[q] = min_p (q − p)² + f[p]`.
fn lower_envelope(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let Some(first) = (0..n).find(|&q| f[q].is_finite()) else {
        d.fill(f64::INFINITY);
        return;
    };
    let mut k = 0;
    v[0] = first;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in first + 1..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola is lower everywhere.
                v[0] = q;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    let mut k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_are_the_26_offsets_faces_first() {
        let set: std::collections::HashSet<[i32; 3]> = NEIGHBOURS_26.iter().copied().collect();
        assert_eq!(set.len(), 26);
        assert!(!set.contains(&[0, 0, 0]));
        assert!(NEIGHBOURS_26[..6]
            .iter()
            .all(|d| d.iter().map(|c| c.abs()).sum::<i32>() == 1));
    }

    #[test]
    fn the_distance_transform_is_exact_euclidean() {
        let g = Grid {
            dims: [9, 7, 5],
            origin: Point::origin(),
            h: 1.0,
        };
        let mut source = vec![false; g.len()];
        let seeds = [[1, 1, 1], [7, 5, 3], [4, 0, 4]];
        for s in seeds {
            source[g.index(s)] = true;
        }
        let d = g.squared_distance_to(&source);
        for (i, di) in d.iter().enumerate() {
            let c = g.coords(i);
            let brute = seeds
                .iter()
                .map(|s| {
                    (0..3)
                        .map(|a| (c[a] as f64 - s[a] as f64).powi(2))
                        .sum::<f64>()
                })
                .fold(f64::INFINITY, f64::min);
            assert_eq!(*di, brute, "at {c:?}");
        }
        assert!(g.squared_distance_to(&vec![false; g.len()])[0].is_infinite());
    }

    #[test]
    fn a_closed_box_keeps_the_flood_out() {
        let g = Grid::covering(&Point::origin(), &Point::new(6.0, 6.0, 6.0), 1.0, 1);
        // A hollow cube: walls at 1 and 7 of the padded grid.
        let wall: Vec<bool> = (0..g.len())
            .map(|i| {
                let c = g.coords(i);
                c.iter().all(|&v| (1..=7).contains(&v)) && c.iter().any(|&v| v == 1 || v == 7)
            })
            .collect();
        let open: Vec<bool> = wall.iter().map(|w| !w).collect();
        let outside = g.flood_from_border(&open);
        assert!(!outside[g.index([4, 4, 4])]);
        assert!(outside[g.index([0, 4, 4])]);
        assert_eq!(
            g.voxel_of(&Point::new(3.0, 3.0, 3.0)),
            Some(g.index([4, 4, 4]))
        );
        assert_eq!(g.centre(g.index([4, 4, 4])), Point::new(3.0, 3.0, 3.0));
    }
}
