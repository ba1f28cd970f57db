//! A real sparse matrix in CSC form with a fixed pattern, and faer's sparse LU over it.
//!
//! The symbolic part of the factorisation, the fill-reducing column order, is computed once
//! per pattern: by AMD on the bus graph (the Ybus pattern) rather than by COLAMD on every
//! matrix, since the Jacobian is that graph with two unknowns per bus and the DC matrix is
//! that graph itself. Each numeric factorisation then runs faer's simplicial (left-looking,
//! partial pivoting) LU in that order, into reused memory.

use dyn_stack::{MemBuffer, MemStack};
use faer::perm::PermRef;
use faer::sparse::linalg::lu::simplicial::{self, SimplicialLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};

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
///
/// The first factorisation of a pattern runs faer's simplicial LU (partial pivoting, the
/// fill pattern found by depth-first search). Later ones reuse its pivot sequence and the
/// patterns of L and U, and only redo the arithmetic (what KLU calls a refactorisation):
/// the Jacobian of the next Newton iteration, or of the next step on the same topology, has
/// the same structure and close values. A pivot that becomes too small sends it back to a
/// pivoting factorisation. faer has no such refactorisation, hence the code below.
pub(crate) struct SparseLu {
    col_fwd: Vec<usize>,
    col_inv: Vec<usize>,
    faer_lu: SimplicialLu<usize, f64>,
    faer_row_fwd: Vec<usize>,
    faer_row_inv: Vec<usize>,
    mem: MemBuffer,
    factors: Option<Factors>,
    work: Vec<f64>,
}

/// L (unit lower, its diagonal stored first in each column) and U (rows ascending, its
/// diagonal last), both in pivot order, and the row permutation.
struct Factors {
    l_ptr: Vec<usize>,
    l_idx: Vec<usize>,
    l_val: Vec<f64>,
    u_ptr: Vec<usize>,
    u_idx: Vec<usize>,
    u_val: Vec<f64>,
    /// pivot step -> original row
    row_fwd: Vec<usize>,
    /// The matrix' entries by pivot column: (pivot row, index in `values`), so that a
    /// refactorisation scatters a column without looking up its permutations.
    a_ptr: Vec<usize>,
    a_src: Vec<(u32, u32)>,
}

/// Below this fraction of its column's largest entry a reused pivot is refused.
const PIVOT_TOLERANCE: f64 = 1e-10;

impl SparseLu {
    /// Prepare a factorisation of `n × n` matrices eliminating columns in `col_order`.
    pub fn with_order(col_order: Vec<usize>) -> SparseLu {
        let n = col_order.len();
        let mut col_inv = vec![0usize; n];
        for (k, &c) in col_order.iter().enumerate() {
            col_inv[c] = k;
        }
        let req = simplicial::factorize_simplicial_numeric_lu_scratch::<usize, f64>(n, n);
        SparseLu {
            col_fwd: col_order,
            col_inv,
            faer_lu: SimplicialLu::new(),
            faer_row_fwd: vec![0; n],
            faer_row_inv: vec![0; n],
            mem: MemBuffer::new(req),
            factors: None,
            work: vec![0.0; n],
        }
    }

    /// Numeric factorisation of `a` (always the same pattern for one `SparseLu`).
    pub fn factorize(&mut self, a: &CscMatrix) -> Result<(), String> {
        if self.factors.is_some() && self.refactorize(a) {
            return Ok(());
        }
        self.factors = None;
        let mat = SparseColMatRef::new(a.symbolic(), &a.values[..a.nnz()]);
        let col_perm = PermRef::new_checked(&self.col_fwd, &self.col_inv, self.col_fwd.len());
        simplicial::factorize_simplicial_numeric_lu(
            &mut self.faer_row_fwd,
            &mut self.faer_row_inv,
            &mut self.faer_lu,
            mat,
            col_perm,
            MemStack::new(&mut self.mem),
        )
        .map_err(|e| format!("{e:?}"))?;
        self.factors = Some(self.extract(a));
        let f = self.factors.as_ref().unwrap();
        for j in 0..a.n {
            let d = f.u_val[f.u_ptr[j + 1] - 1];
            if !d.is_finite() || d == 0.0 {
                self.factors = None;
                return Err("singular matrix (zero pivot)".into());
            }
        }
        Ok(())
    }

    /// Copy faer's factors, sorting U's rows so a column can be computed in one sweep.
    fn extract(&self, a: &CscMatrix) -> Factors {
        let l = self.faer_lu.l_factor_unsorted();
        let u = self.faer_lu.u_factor_unsorted();
        let n = self.col_fwd.len();
        let (mut l_ptr, mut l_idx, mut l_val) = (vec![0usize], Vec::new(), Vec::new());
        let (mut u_ptr, mut u_idx, mut u_val) = (vec![0usize], Vec::new(), Vec::new());
        let (l_sym, l_v) = (l.symbolic(), l.val());
        let (u_sym, u_v) = (u.symbolic(), u.val());
        for j in 0..n {
            let mut col: Vec<(usize, f64)> = l_sym.col_range(j).map(|p| (l_sym.row_idx()[p], l_v[p])).collect();
            // diagonal (the pivot) first
            col.sort_by_key(|&(i, _)| (i != j, i));
            for (i, v) in col {
                l_idx.push(i);
                l_val.push(v);
            }
            l_ptr.push(l_idx.len());
            let mut col: Vec<(usize, f64)> = u_sym.col_range(j).map(|p| (u_sym.row_idx()[p], u_v[p])).collect();
            col.sort_by_key(|&(i, _)| i);
            for (i, v) in col {
                u_idx.push(i);
                u_val.push(v);
            }
            u_ptr.push(u_idx.len());
        }
        let row_fwd = self.faer_row_fwd.clone();
        let row_inv = &self.faer_row_inv;
        let mut a_ptr = vec![0usize];
        let mut a_src = Vec::with_capacity(a.nnz());
        for &c in &self.col_fwd {
            a_src.extend((a.col_ptr[c]..a.col_ptr[c + 1]).map(|p| (row_inv[a.row_idx[p]] as u32, p as u32)));
            a_ptr.push(a_src.len());
        }
        Factors { l_ptr, l_idx, l_val, u_ptr, u_idx, u_val, row_fwd, a_ptr, a_src }
    }

    /// Left-looking LU with the stored pivots and patterns; false if a pivot is unusable.
    fn refactorize(&mut self, a: &CscMatrix) -> bool {
        let f = self.factors.as_mut().unwrap();
        let w = &mut self.work;
        let n = a.n;
        for j in 0..n {
            let mut col_max = 0.0f64;
            for &(r, p) in &f.a_src[f.a_ptr[j]..f.a_ptr[j + 1]] {
                let v = a.values[p as usize];
                w[r as usize] += v;
                col_max = col_max.max(v.abs());
            }
            let (ub, ue) = (f.u_ptr[j], f.u_ptr[j + 1] - 1);
            for q in ub..ue {
                let k = f.u_idx[q];
                let ukj = w[k];
                w[k] = 0.0;
                f.u_val[q] = ukj;
                if ukj != 0.0 {
                    for r in f.l_ptr[k] + 1..f.l_ptr[k + 1] {
                        w[f.l_idx[r]] -= f.l_val[r] * ukj;
                    }
                }
            }
            let pivot = w[j];
            w[j] = 0.0;
            f.u_val[ue] = pivot;
            let (lb, le) = (f.l_ptr[j], f.l_ptr[j + 1]);
            if !(pivot.abs() > PIVOT_TOLERANCE * col_max) || !pivot.is_finite() {
                for r in lb + 1..le {
                    w[f.l_idx[r]] = 0.0;
                }
                return false;
            }
            // a division, as faer's factorisation does, not a product by the inverse (which moved
            // the last digits): a served search, whose solver refactorises, and an in-process one
            // on a fresh solver then simulate the same numbers (tests/tests/server_http.rs)
            for r in lb + 1..le {
                let i = f.l_idx[r];
                f.l_val[r] = w[i] / pivot;
                w[i] = 0.0;
            }
        }
        true
    }

    /// Solve `A x = rhs` in place with the last factorisation.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), String> {
        let f = self.factors.as_ref().ok_or("solve before a successful factorisation")?;
        let n = rhs.len();
        let y = &mut self.work;
        for k in 0..n {
            y[k] = rhs[f.row_fwd[k]];
        }
        for k in 0..n {
            let yk = y[k];
            if yk != 0.0 {
                for r in f.l_ptr[k] + 1..f.l_ptr[k + 1] {
                    y[f.l_idx[r]] -= f.l_val[r] * yk;
                }
            }
        }
        for k in (0..n).rev() {
            let d = f.u_ptr[k + 1] - 1;
            let yk = y[k] / f.u_val[d];
            y[k] = yk;
            if yk != 0.0 {
                for q in f.u_ptr[k]..d {
                    y[f.u_idx[q]] -= f.u_val[q] * yk;
                }
            }
        }
        for k in 0..n {
            rhs[self.col_fwd[k]] = y[k];
            y[k] = 0.0;
        }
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
    fn refactorisation_matches_a_fresh_factorisation() {
        // a 4x4 unsymmetric matrix that needs row pivoting
        let entries = [(0, 0), (1, 0), (3, 0), (0, 1), (1, 1), (2, 1), (1, 2), (2, 2), (3, 2), (0, 3), (2, 3), (3, 3)];
        let (mut a, slot) = CscMatrix::from_pattern(4, &entries);
        let fill = |a: &mut CscMatrix, t: f64| {
            a.values.iter_mut().for_each(|v| *v = 0.0);
            let vals = [1e-3 + t, 4.0, 1.0, 2.0, 1.0 + t, 3.0, 5.0, -1.0, 2.0 - t, 1.0, 1.0, 6.0 + t];
            for (k, v) in vals.iter().enumerate() {
                a.values[slot[k]] += v;
            }
        };
        let order = amd_order(&a);
        let mut lu = SparseLu::with_order(order.clone());
        let b = [1.0, 2.0, 3.0, 4.0];
        for t in [0.0, 0.1, 0.5, -0.3] {
            fill(&mut a, t);
            lu.factorize(&a).unwrap();
            let mut x = b;
            lu.solve_in_place(&mut x).unwrap();
            let mut fresh = SparseLu::with_order(order.clone());
            fresh.factorize(&a).unwrap();
            let mut y = b;
            fresh.solve_in_place(&mut y).unwrap();
            assert_eq!(x, y, "t={t}: the refactorisation rounds as a fresh factorisation on this matrix");
            // and A x = b
            let mut ax = [0.0; 4];
            for c in 0..4 {
                for p in a.col_ptr[c]..a.col_ptr[c + 1] {
                    ax[a.row_idx[p]] += a.values[p] * x[c];
                }
            }
            for (p, q) in ax.iter().zip(&b) {
                assert!((p - q).abs() < 1e-12);
            }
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
