//! A real sparse matrix in CSC form with a fixed pattern, and faer's sparse LU over it.
//!
//! The symbolic part of the factorisation, the fill-reducing column order, is computed once
//! per pattern: by AMD on the bus graph (the Ybus pattern) rather than by COLAMD on every
//! matrix, since the Jacobian is that graph with two unknowns per bus and the DC matrix is
//! that graph itself. Each numeric factorisation then runs faer's simplicial (left-looking,
//! partial pivoting) LU in that order, into reused memory.

use dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::sparse::linalg::lu::simplicial::{self, SimplicialLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};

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

/// Approximate-minimum-degree order of a square pattern (symmetrised), as a permutation
/// `perm[k]` = index eliminated k-th.
pub(crate) fn amd_order(a: &CscMatrix) -> Vec<usize> {
    let n = a.n;
    if n == 0 {
        return Vec::new();
    }
    let mut perm = vec![0usize; n];
    let mut perm_inv = vec![0usize; n];
    let req = faer::sparse::linalg::amd::order_maybe_unsorted_scratch::<usize>(n, a.nnz());
    let mut mem = MemBuffer::new(req);
    let ok = faer::sparse::linalg::amd::order_maybe_unsorted(
        &mut perm,
        &mut perm_inv,
        a.symbolic(),
        Default::default(),
        MemStack::new(&mut mem),
    );
    if ok.is_err() {
        // natural order: still correct, only more fill-in
        perm = (0..n).collect();
    }
    perm
}

/// Sparse LU with a fixed fill-reducing column order.
pub(crate) struct SparseLu {
    col_fwd: Vec<usize>,
    col_inv: Vec<usize>,
    row_fwd: Vec<usize>,
    row_inv: Vec<usize>,
    lu: SimplicialLu<usize, f64>,
    mem: MemBuffer,
    factorized: bool,
}

impl SparseLu {
    /// Prepare a factorisation of `n × n` matrices eliminating columns in `col_order`.
    pub fn with_order(col_order: Vec<usize>) -> SparseLu {
        let n = col_order.len();
        let mut col_inv = vec![0usize; n];
        for (k, &c) in col_order.iter().enumerate() {
            col_inv[c] = k;
        }
        let req = StackReq::any_of(&[
            simplicial::factorize_simplicial_numeric_lu_scratch::<usize, f64>(n, n),
            simplicial::solve_in_place_scratch::<usize, f64>(n, 1, Par::Seq),
        ]);
        SparseLu {
            col_fwd: col_order,
            col_inv,
            row_fwd: vec![0; n],
            row_inv: vec![0; n],
            lu: SimplicialLu::new(),
            mem: MemBuffer::new(req),
            factorized: false,
        }
    }

    /// Numeric factorisation of `a`.
    pub fn factorize(&mut self, a: &CscMatrix) -> Result<(), String> {
        self.factorized = false;
        let mat = SparseColMatRef::new(a.symbolic(), &a.values);
        let col_perm = PermRef::new_checked(&self.col_fwd, &self.col_inv, self.col_fwd.len());
        simplicial::factorize_simplicial_numeric_lu(
            &mut self.row_fwd,
            &mut self.row_inv,
            &mut self.lu,
            mat,
            col_perm,
            MemStack::new(&mut self.mem),
        )
        .map_err(|e| format!("{e:?}"))?;
        self.factorized = true;
        Ok(())
    }

    /// Solve `A x = rhs` in place with the last factorisation.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), String> {
        if !self.factorized {
            return Err("solve before a successful factorisation".into());
        }
        let n = rhs.len();
        let x = MatMut::from_column_major_slice_mut(rhs, n, 1);
        let row_perm = PermRef::new_checked(&self.row_fwd, &self.row_inv, n);
        let col_perm = PermRef::new_checked(&self.col_fwd, &self.col_inv, n);
        self.lu.solve_in_place_with_conj(row_perm, col_perm, Conj::No, x, Par::Seq, MemStack::new(&mut self.mem));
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

    fn tridiagonal() -> CscMatrix {
        // [[4, 1, 0], [1, 3, 1], [0, 1, 2]]
        let entries = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (1, 2), (2, 2)];
        let (mut a, slot) = CscMatrix::from_pattern(3, &entries);
        for (k, v) in [4.0, 1.0, 1.0, 3.0, 1.0, 1.0, 2.0].iter().enumerate() {
            a.values[slot[k]] += v;
        }
        a
    }

    #[test]
    fn solves_a_small_system_with_the_order_reused() {
        let mut a = tridiagonal();
        let order = amd_order(&a);
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, vec![0, 1, 2]);
        let mut lu = SparseLu::with_order(order);
        lu.factorize(&a).unwrap();
        let mut b = vec![5.0, 5.0, 3.0]; // x = [1, 1, 1]
        lu.solve_in_place(&mut b).unwrap();
        for v in &b {
            assert!((v - 1.0).abs() < 1e-12);
        }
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
        let mut lu = SparseLu::with_order(vec![0, 1]);
        let failed = lu.factorize(&a).is_err() || lu.solve_in_place(&mut [1.0, 2.0]).is_err();
        assert!(failed);
    }
}
