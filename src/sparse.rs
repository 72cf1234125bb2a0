//! Sparse symmetric positive definite solves with faer's sparse Cholesky
//! (see ../shared/CRATES.md: nalgebra-sparse does not reorder and is far
//! too slow for the normal equations of embedded deformation).

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

/// Accumulates a sparse symmetric matrix by its lower triangle, as a list
/// of entries that faer sums where they repeat (no hashing per entry).
#[derive(Debug, Clone, Default)]
pub struct SymmetricBuilder {
    n: usize,
    entries: Vec<Triplet<usize, usize, f64>>,
}

impl SymmetricBuilder {
    /// An `n × n` zero matrix.
    pub fn new(n: usize) -> Self {
        SymmetricBuilder {
            n,
            entries: Default::default(),
        }
    }

    /// Adds `v` at `(r, c)` (and so at `(c, r)`).
    pub fn add(&mut self, r: usize, c: usize, v: f64) {
        let (r, c) = if r >= c { (r, c) } else { (c, r) };
        self.entries.push(Triplet::new(r, c, v));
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
/// systems of one pattern again and again, and the ordering is about
/// half the cost of a factorization.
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
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(a.n, a.n, &a.entries).ok()?;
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
