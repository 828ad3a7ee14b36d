//! Strain bases (M1): shifted Legendre polynomials per strain component.
//!
//! A soft link's strain is `xi(X) = Phi(X) q + xi*` with `xi* = [0,0,0,1,0,0]`.
//! Each active component `c` with order `p_c` owns `p_c + 1` consecutive
//! columns holding `P_0..P_pc(2 X/L - 1)` in row `c`; columns are ordered by
//! component (torsion, bend_y, bend_z, elongation, shear_y, shear_z), then by
//! polynomial degree.

use crate::scalar::Real;
use nalgebra::Vector6;

/// Highest supported polynomial order per component.
pub const MAX_ORDER: usize = 15;

/// Names of the six strain components in twist order, as used in robot files.
pub const COMPONENT_NAMES: [&str; 6] = ["torsion", "bend_y", "bend_z", "elongation", "shear_y", "shear_z"];

/// The reference (straight, unstretched) strain `xi*`.
pub fn reference_strain<T: Real>() -> Vector6<T> {
    Vector6::new(T::zero(), T::zero(), T::zero(), T::one(), T::zero(), T::zero())
}

/// Orders per strain component; `None` = inactive (held at its reference value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StrainBasis {
    /// Polynomial order per component, twist order.
    pub orders: [Option<usize>; 6],
    /// First column of each active component.
    offsets: [usize; 6],
    n_dof: usize,
}

/// Values `P_0..P_MAX_ORDER` of the shifted Legendre polynomials at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BasisPoint {
    /// `P_k(2 s - 1)`, `s = X / L` the normalised arc length in the link.
    pub p: [f64; MAX_ORDER + 1],
}

impl BasisPoint {
    /// Evaluates the polynomials at normalised arc length `s` in [0, 1].
    pub fn at(s: f64) -> Self {
        let x = 2.0 * s - 1.0;
        let mut p = [0.0; MAX_ORDER + 1];
        p[0] = 1.0;
        p[1] = x;
        for k in 1..MAX_ORDER {
            // Bonnet: (k+1) P_{k+1} = (2k+1) x P_k - k P_{k-1}.
            p[k + 1] = ((2 * k + 1) as f64 * x * p[k] - k as f64 * p[k - 1]) / (k + 1) as f64;
        }
        Self { p }
    }
}

impl StrainBasis {
    /// A basis with the given orders (each at most [`MAX_ORDER`]).
    pub fn new(orders: [Option<usize>; 6]) -> Self {
        let mut offsets = [0; 6];
        let mut n = 0;
        for c in 0..6 {
            offsets[c] = n;
            if let Some(p) = orders[c] {
                assert!(p <= MAX_ORDER, "strain order {p} above MAX_ORDER");
                n += p + 1;
            }
        }
        Self { orders, offsets, n_dof: n }
    }

    /// Number of generalised coordinates of the link.
    pub fn n_dof(&self) -> usize {
        self.n_dof
    }

    /// The column of component `c`, degree `k`, if active.
    pub fn column(&self, c: usize, k: usize) -> Option<usize> {
        match self.orders[c] {
            Some(p) if k <= p => Some(self.offsets[c] + k),
            _ => None,
        }
    }

    /// `Phi(X) q + xi*` with `q` the link's own coordinates.
    #[inline(always)]
    pub fn strain<T: Real>(&self, b: &BasisPoint, q: &[T]) -> Vector6<T> {
        let mut xi = reference_strain::<T>();
        for c in 0..6 {
            if let Some(p) = self.orders[c] {
                let o = self.offsets[c];
                let mut s = T::zero();
                for k in 0..=p {
                    s += q[o + k] * b.p[k];
                }
                xi[c] += s;
            }
        }
        xi
    }

    /// `out += Phi(X)^T w`.
    #[inline(always)]
    pub fn add_transpose<T: Real>(&self, b: &BasisPoint, w: &Vector6<T>, out: &mut [T]) {
        for c in 0..6 {
            if let Some(p) = self.orders[c] {
                let o = self.offsets[c];
                for k in 0..=p {
                    out[o + k] += w[c] * b.p[k];
                }
            }
        }
    }

    /// Column `j` of `Phi(X)` as a (component, value) pair.
    #[inline]
    pub fn column_entry(&self, b: &BasisPoint, j: usize) -> (usize, f64) {
        for c in (0..6).rev() {
            if self.orders[c].is_some() && j >= self.offsets[c] {
                return (c, b.p[j - self.offsets[c]]);
            }
        }
        unreachable!("column {j} outside the basis")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shifted_legendre_values_and_orthogonality() {
        // P_2(x) = (3x^2 - 1)/2, P_3(x) = (5x^3 - 3x)/2.
        let b = BasisPoint::at(0.8);
        let x: f64 = 0.6;
        assert!((b.p[2] - (3.0 * x * x - 1.0) / 2.0).abs() < 1e-15);
        assert!((b.p[3] - (5.0 * x.powi(3) - 3.0 * x) / 2.0).abs() < 1e-15);
        // int_0^1 P_j P_k ds = delta_jk / (2k + 1), by 20-point midpoint-free Gauss via fine Simpson.
        let n = 20000;
        for j in 0..6 {
            for k in 0..6 {
                let mut acc = 0.0;
                for i in 0..=n {
                    let s = i as f64 / n as f64;
                    let w = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    let b = BasisPoint::at(s);
                    acc += w * b.p[j] * b.p[k];
                }
                acc /= 3.0 * n as f64;
                let expect = if j == k { 1.0 / (2 * k + 1) as f64 } else { 0.0 };
                assert!((acc - expect).abs() < 1e-12, "{j} {k} {acc}");
            }
        }
    }

    #[test]
    fn basis_layout_and_strain() {
        let basis = StrainBasis::new([None, Some(3), Some(3), Some(0), None, None]);
        assert_eq!(basis.n_dof(), 9);
        assert_eq!(basis.column(1, 0), Some(0));
        assert_eq!(basis.column(2, 3), Some(7));
        assert_eq!(basis.column(3, 0), Some(8));
        assert_eq!(basis.column(0, 0), None);
        let q: Vec<f64> = (0..9).map(|i| 0.1 * (i + 1) as f64).collect();
        let b = BasisPoint::at(0.25);
        let xi = basis.strain(&b, &q);
        let by: f64 = (0..4).map(|k| q[k] * b.p[k]).sum();
        assert!((xi[1] - by).abs() < 1e-15);
        assert!((xi[3] - (1.0 + q[8])).abs() < 1e-15);
        assert_eq!(xi[0], 0.0);
        // Phi^T w is the transpose of Phi q.
        let w = Vector6::new(0.3, -1.0, 2.0, 0.5, 7.0, 1.0);
        let mut out = vec![0.0; 9];
        basis.add_transpose(&b, &w, &mut out);
        let lhs: f64 = out.iter().zip(&q).map(|(a, b)| a * b).sum();
        let rhs = w.dot(&(xi - reference_strain::<f64>()));
        assert!((lhs - rhs).abs() < 1e-14);
        for j in 0..9 {
            let (c, v) = basis.column_entry(&b, j);
            let mut e = vec![0.0; 9];
            e[j] = 1.0;
            let xi = basis.strain(&b, &e) - reference_strain::<f64>();
            assert!((xi[c] - v).abs() < 1e-15);
        }
    }
}
