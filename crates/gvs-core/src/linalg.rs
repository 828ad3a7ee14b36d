//! Dense factorisations on faer with preallocated storage: a solve after the
//! first allocates nothing.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve};
use faer::perm::PermRef;
use faer::{Mat, MatMut, Par};
use nalgebra::DMatrix;

/// Reusable LU factorisation with partial pivoting of an `m x m` matrix.
pub struct DenseLu {
    lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    stack: MemBuffer,
    rhs: Mat<f64>,
    /// `min |U_ii| / max |U_ii|` of the last factorisation (a cheap conditioning signal).
    pub pivot_ratio: f64,
}

impl core::fmt::Debug for DenseLu {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DenseLu").field("dim", &self.dim()).field("pivot_ratio", &self.pivot_ratio).finish()
    }
}

impl DenseLu {
    /// Storage for `m x m` systems with one right-hand side.
    pub fn new(m: usize) -> Self {
        let req = factor::lu_in_place_scratch::<usize, f64>(m, m, Par::Seq, Default::default())
            .or(solve::solve_in_place_scratch::<usize, f64>(m, 1, Par::Seq));
        Self {
            lu: Mat::zeros(m, m),
            perm: vec![0; m],
            perm_inv: vec![0; m],
            stack: MemBuffer::new(req),
            rhs: Mat::zeros(m, 1),
            pivot_ratio: 0.0,
        }
    }

    /// Size.
    pub fn dim(&self) -> usize {
        self.perm.len()
    }

    /// Factors the top-left `m x m` block of `a`. Returns `false` when a pivot
    /// is zero or not finite (the matrix is singular to working precision).
    pub fn factor(&mut self, a: &DMatrix<f64>) -> bool {
        let m = self.dim();
        for j in 0..m {
            for i in 0..m {
                self.lu[(i, j)] = a[(i, j)];
            }
        }
        self.factor_in_place()
    }

    /// Mutable access to the matrix to factor (fill it, then call [`DenseLu::factor_in_place`]).
    pub fn matrix_mut(&mut self) -> MatMut<'_, f64> {
        self.lu.as_mut()
    }

    /// Factors the matrix currently held.
    pub fn factor_in_place(&mut self) -> bool {
        let stack = MemStack::new(&mut self.stack);
        factor::lu_in_place(self.lu.as_mut(), &mut self.perm, &mut self.perm_inv, Par::Seq, stack, Default::default());
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for i in 0..self.dim() {
            let d = self.lu[(i, i)].abs();
            lo = lo.min(d);
            hi = hi.max(d);
        }
        self.pivot_ratio = if hi > 0.0 { lo / hi } else { 0.0 };
        lo.is_finite() && hi.is_finite() && lo > 0.0 && self.pivot_ratio > 1e-15
    }

    /// Solves `A x = b` in place (`b` of length m) with the last factorisation.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        let m = self.dim();
        for (i, v) in b.iter().enumerate().take(m) {
            self.rhs[(i, 0)] = *v;
        }
        let perm = PermRef::new_checked(&self.perm, &self.perm_inv, m);
        let stack = MemStack::new(&mut self.stack);
        solve::solve_in_place(self.lu.as_ref(), self.lu.as_ref(), perm, self.rhs.as_mut(), Par::Seq, stack);
        for (i, v) in b.iter_mut().enumerate().take(m) {
            *v = self.rhs[(i, 0)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pivoting_system() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 4.0]);
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3).map(|i| (0..3).map(|j| a[(i, j)] * x[j]).sum()).collect();
        let mut lu = DenseLu::new(3);
        assert!(lu.factor(&a));
        lu.solve_in_place(&mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14);
        }
        let s = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        let mut lu = DenseLu::new(2);
        assert!(!lu.factor(&s));
    }
}
