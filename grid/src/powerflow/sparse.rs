//! A real sparse matrix in CSC form with a fixed pattern, and faer's sparse LU over it: the
//! symbolic analysis (fill-reducing ordering, elimination tree) runs once per pattern, every
//! later factorisation only redoes the numeric part into reused memory.

use dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::lu::partial_pivoting::factor::PartialPivLuParams;
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuSymbolicParams, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Spec};

/// Column-compressed pattern plus values.
#[derive(Debug, Clone, Default)]
pub(crate) struct CscMatrix {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    pub values: Vec<f64>,
}

impl CscMatrix {
    /// Build the pattern from (row, col) pairs, duplicates merged. Returns the matrix (values
    /// zero) and, for each input pair, the index of its value.
    pub fn from_pattern(n: usize, entries: &[(usize, usize)]) -> (CscMatrix, Vec<usize>) {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_unstable_by_key(|&e| (entries[e].1, entries[e].0));
        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::with_capacity(entries.len());
        let mut slot = vec![0usize; entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &e in &order {
            let (r, c) = entries[e];
            if last != Some((r, c)) {
                row_idx.push(r);
                col_ptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[e] = row_idx.len() - 1;
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        let nnz = row_idx.len();
        (CscMatrix { n, col_ptr, row_idx, values: vec![0.0; nnz] }, slot)
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    fn symbolic(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx)
    }
}

/// Sparse LU with the symbolic factorisation kept for as long as the pattern lives.
pub(crate) struct SparseLu {
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
    mem: MemBuffer,
    factorized: bool,
}

impl SparseLu {
    /// Symbolic analysis of `a`'s pattern.
    pub fn analyze(a: &CscMatrix) -> Result<SparseLu, String> {
        let symbolic = factorize_symbolic_lu(a.symbolic(), LuSymbolicParams::default()).map_err(|e| format!("{e:?}"))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Spec::<PartialPivLuParams, f64>::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        Ok(SparseLu { symbolic, numeric: NumericLu::new(), mem: MemBuffer::new(req), factorized: false })
    }

    /// Numeric factorisation of `a` (same pattern as at `analyze`).
    pub fn factorize(&mut self, a: &CscMatrix) -> Result<(), String> {
        self.factorized = false;
        let mat = SparseColMatRef::new(a.symbolic(), &a.values);
        let stack = MemStack::new(&mut self.mem);
        self.symbolic
            .factorize_numeric_lu(&mut self.numeric, mat, Par::Seq, stack, Spec::<PartialPivLuParams, f64>::default())
            .map_err(|e| format!("{e:?}"))?;
        self.factorized = true;
        Ok(())
    }

    /// Solve `A x = rhs` in place with the last factorisation.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), String> {
        if !self.factorized {
            return Err("solve before a successful factorisation".into());
        }
        let lu = faer::sparse::linalg::lu::LuRef::new_unchecked(&self.symbolic, &self.numeric);
        let n = rhs.len();
        let x = MatMut::from_column_major_slice_mut(rhs, n, 1);
        let stack = MemStack::new(&mut self.mem);
        lu.solve_in_place_with_conj(Conj::No, x, Par::Seq, stack);
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("singular matrix (non-finite solution)".into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_system_and_reuses_the_symbolic_part() {
        // [[4, 1, 0], [1, 3, 1], [0, 1, 2]]
        let entries = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (1, 2), (2, 2)];
        let (mut a, slot) = CscMatrix::from_pattern(3, &entries);
        let vals = [4.0, 1.0, 1.0, 3.0, 1.0, 1.0, 2.0];
        for (k, v) in vals.iter().enumerate() {
            a.values[slot[k]] += v;
        }
        let mut lu = SparseLu::analyze(&a).unwrap();
        lu.factorize(&a).unwrap();
        let mut b = vec![5.0, 5.0, 3.0]; // x = [1, 1, 1]
        lu.solve_in_place(&mut b).unwrap();
        for v in &b {
            assert!((v - 1.0).abs() < 1e-12);
        }
        // new values, same pattern
        for v in a.values.iter_mut() {
            *v *= 2.0;
        }
        lu.factorize(&a).unwrap();
        let mut b = vec![5.0, 5.0, 3.0];
        lu.solve_in_place(&mut b).unwrap();
        for v in &b {
            assert!((v - 0.5).abs() < 1e-12);
        }
    }

    #[test]
    fn duplicates_are_merged() {
        let (a, slot) = CscMatrix::from_pattern(2, &[(0, 0), (0, 0), (1, 1), (1, 0)]);
        assert_eq!(a.nnz(), 3);
        assert_eq!(slot[0], slot[1]);
        assert_eq!(a.col_ptr, vec![0, 2, 3]);
    }

    #[test]
    fn a_singular_matrix_is_an_error_not_nan() {
        let (mut a, slot) = CscMatrix::from_pattern(2, &[(0, 0), (1, 0), (0, 1), (1, 1)]);
        for (k, v) in [1.0, 1.0, 1.0, 1.0].iter().enumerate() {
            a.values[slot[k]] = *v;
        }
        let mut lu = SparseLu::analyze(&a).unwrap();
        let failed = lu.factorize(&a).is_err() || lu.solve_in_place(&mut [1.0, 2.0]).is_err();
        assert!(failed);
    }
}
