//! Sparse symmetric positive definite solves with faer's sparse Cholesky
//! (see ../shared/CRATES.md: nalgebra-sparse does not reorder and is far
//! too slow for the normal equations of embedded deformation).

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

/// Accumulates a sparse symmetric matrix by its lower triangle. The
/// unknowns come in consecutive blocks (of one size, [`Self::with_blocks`]);
/// entries inside a diagonal block are summed in place, the others kept as
/// a list of entries that faer sums where they repeat (no hashing per
/// entry). In embedded deformation a block is one node's 12 unknowns: its
/// own terms and its share of every pair term land in its diagonal block,
/// which as a list made most of the entries.
#[derive(Debug, Clone, Default)]
pub struct SymmetricBuilder {
    n: usize,
    block: usize,
    /// Each diagonal block's lower triangle, row by row, and whether each
    /// entry was touched (the pattern: an entry that sums to zero stays).
    diagonal: Vec<(f64, bool)>,
    entries: Vec<Triplet<usize, usize, f64>>,
}

impl SymmetricBuilder {
    /// An `n × n` zero matrix (blocks of one unknown).
    pub fn new(n: usize) -> Self {
        Self::with_blocks(n, 1)
    }

    /// An `n × n` zero matrix whose unknowns come in blocks of `block`
    /// (the last block may be shorter).
    pub fn with_blocks(n: usize, block: usize) -> Self {
        let block = block.max(1);
        SymmetricBuilder {
            n,
            block,
            diagonal: vec![(0.0, false); n.div_ceil(block) * block * (block + 1) / 2],
            entries: Default::default(),
        }
    }

    /// Adds `v` at `(r, c)` (and so at `(c, r)`).
    pub fn add(&mut self, r: usize, c: usize, v: f64) {
        let (r, c) = if r >= c { (r, c) } else { (c, r) };
        let b = self.block;
        if r / b == c / b {
            let at = self.slot(r / b, r % b, c % b);
            let e = &mut self.diagonal[at];
            e.0 += v;
            e.1 = true;
        } else {
            self.entries.push(Triplet::new(r, c, v));
        }
    }

    /// Where entry `(i, j)`, `i >= j`, of diagonal block `k` is kept.
    fn slot(&self, k: usize, i: usize, j: usize) -> usize {
        let b = self.block;
        k * (b * (b + 1) / 2) + i * (i + 1) / 2 + j
    }

    /// Every entry: the diagonal blocks' touched ones, then the list.
    fn triplets(&self) -> Vec<Triplet<usize, usize, f64>> {
        let b = self.block;
        let mut out = Vec::with_capacity(self.entries.len() + self.diagonal.len());
        for k in 0..self.n.div_ceil(b) {
            for i in 0..b {
                for j in 0..=i {
                    let (v, touched) = self.diagonal[self.slot(k, i, j)];
                    if touched {
                        out.push(Triplet::new(k * b + i, k * b + j, v));
                    }
                }
            }
        }
        out.extend_from_slice(&self.entries);
        out
    }

    /// Adds `w · gᵀg` for a residual whose gradient is `g` (sparse, as
    /// `(unknown, value)` pairs).
    pub fn add_outer(&mut self, g: &[(usize, f64)], w: f64) {
        for &(a, va) in g {
            for &(b, vb) in g {
                if a >= b {
                    self.add(a, b, w * va * vb);
                }
            }
        }
    }

    /// Solves `A x = b` by sparse Cholesky; `None` if `A` is not positive
    /// definite. (One system; for several of one pattern, [`Cholesky`].)
    pub fn solve(&self, b: &[f64]) -> Option<Vec<f64>> {
        Cholesky::default().solve(self, b)
    }
}

/// Sparse Cholesky solves that keep the symbolic factorization (the
/// fill-reducing ordering and the elimination tree) of the last sparsity
/// pattern: the Gauss–Newton steps of one embedded deformation solve
/// systems of one pattern again and again, and the ordering is a large
/// part of a factorization's cost.
#[derive(Debug, Clone, Default)]
pub struct Cholesky {
    /// The pattern (column pointers, row indices) and its factorization.
    symbolic: Option<(Vec<usize>, Vec<usize>, SymbolicLlt<usize>)>,
}

impl Cholesky {
    /// Solves `A x = b` for the matrix `a` has accumulated; `None` if it is
    /// not positive definite. The symbolic factorization is reused when
    /// `a` has the pattern of the previous call.
    pub fn solve(&mut self, a: &SymmetricBuilder, b: &[f64]) -> Option<Vec<f64>> {
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(a.n, a.n, &a.triplets()).ok()?;
        let pattern = m.symbolic();
        let same = self.symbolic.as_ref().is_some_and(|(cols, rows, _)| {
            cols.as_slice() == pattern.col_ptr() && rows.as_slice() == pattern.row_idx()
        });
        if !same {
            let symbolic = SymbolicLlt::try_new(pattern, Side::Lower).ok()?;
            self.symbolic = Some((
                pattern.col_ptr().to_vec(),
                pattern.row_idx().to_vec(),
                symbolic,
            ));
        }
        let symbolic = self.symbolic.as_ref()?.2.clone();
        let llt = Llt::try_new_with_symbolic(symbolic, m.as_ref(), Side::Lower).ok()?;
        let mut rhs = Mat::<f64>::from_fn(a.n, 1, |i, _| b[i]);
        llt.solve_in_place(&mut rhs);
        let x: Vec<f64> = (0..a.n).map(|i| rhs[(i, 0)]).collect();
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_spd_system() {
        // [4 1 0; 1 3 1; 0 1 2] x = [1 2 3]
        let mut a = SymmetricBuilder::new(3);
        for (r, c, v) in [
            (0, 0, 4.0),
            (1, 0, 1.0),
            (1, 1, 3.0),
            (2, 1, 1.0),
            (2, 2, 2.0),
        ] {
            a.add(r, c, v);
        }
        let x = a.solve(&[1.0, 2.0, 3.0]).unwrap();
        let ax = [
            4.0 * x[0] + x[1],
            x[0] + 3.0 * x[1] + x[2],
            x[1] + 2.0 * x[2],
        ];
        for (got, want) in ax.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12);
        }
    }

    #[test]
    fn blocks_sum_in_place_to_the_same_matrix() {
        // One matrix built entry by entry (repeats included) in blocks of 1,
        // 3 and 4 (the last block of 4 is short): the same solution.
        let n = 10;
        let b: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let solve = |block: usize| {
            let mut a = SymmetricBuilder::with_blocks(n, block);
            for i in 0..n {
                a.add(i, i, 2.0);
                a.add(i, i, 2.0);
                for j in 0..i {
                    a.add(j, i, 1.0 / (1.0 + (i * j) as f64 + (i - j) as f64));
                }
            }
            a.solve(&b).unwrap()
        };
        let one = solve(1);
        for block in [3, 4] {
            for (x, y) in solve(block).iter().zip(&one) {
                assert!((x - y).abs() < 1e-12, "block {block}: {x} {y}");
            }
        }
        // And it is that matrix's solution: row 0 of A x is b[0].
        let row0: f64 = 4.0 * one[0] + (1..n).map(|i| one[i] / (1.0 + i as f64)).sum::<f64>();
        assert!((row0 - b[0]).abs() < 1e-9, "{row0}");
    }

    /// A tridiagonal `n × n` matrix with `d` on the diagonal and -1 beside
    /// it; `skip` leaves out the link between `skip` and `skip + 1`.
    fn tridiagonal(n: usize, d: f64, skip: Option<usize>) -> SymmetricBuilder {
        let mut a = SymmetricBuilder::new(n);
        for i in 0..n {
            a.add(i, i, d);
            if i + 1 < n && skip != Some(i) {
                a.add(i + 1, i, -1.0);
            }
        }
        a
    }

    #[test]
    fn a_kept_ordering_solves_new_values_and_a_new_pattern() {
        let b: Vec<f64> = (0..40).map(|i| (i as f64).sin()).collect();
        let mut solver = Cholesky::default();
        // Same pattern, other values; then another pattern.
        for a in [
            tridiagonal(40, 3.0, None),
            tridiagonal(40, 5.0, None),
            tridiagonal(40, 4.0, Some(7)),
        ] {
            let kept = solver.solve(&a, &b).unwrap();
            let fresh = a.solve(&b).unwrap();
            for (x, y) in kept.iter().zip(&fresh) {
                assert!((x - y).abs() < 1e-12, "{x} {y}");
            }
        }
        assert_ne!(
            solver.solve(&tridiagonal(40, 3.0, None), &b),
            solver.solve(&tridiagonal(40, 5.0, None), &b)
        );
    }
}
