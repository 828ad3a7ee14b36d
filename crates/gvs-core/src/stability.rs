//! Stability of an equilibrium: the tangent stiffness projected on the null
//! space of the length constraints.
//!
//! An equilibrium of (M8) with the length-controlled actuators held at their
//! targets is stable when the second variation of the potential energy is
//! positive on every admissible variation: with `H = K + d(B u - Q_e)/dq` the
//! tangent stiffness and `B_L` the gradients of the controlled lengths, `H` must
//! be positive definite on `{dq : B_L^T dq = 0}`. We form `Z^T H_s Z` (with
//! `H_s = (H + H^T) / 2`, so that the non-conservative part of global-frame
//! moments does not count as stiffness) with `Z` an orthonormal basis of that
//! null space from a Householder QR of `B_L`, and take its smallest eigenvalue
//! (faer's self-adjoint eigensolver into preallocated storage: no allocation).
//! By Sylvester's law of inertia this is the same test as "the bordered KKT
//! matrix `[[H, B_L], [B_L^T, 0]]` has exactly `n_L` negative eigenvalues".

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::{Mat, Par};
use nalgebra::DMatrix;

/// Relative threshold of the stability test: the smallest projected eigenvalue
/// must exceed this times the largest one in magnitude (rounding of the
/// exact tangent is about `1e-15` of it).
pub const STABILITY_TOLERANCE: f64 = 1e-12;

/// Preallocated storage of [`projected_stiffness`].
pub struct StabilityBuffer {
    n: usize,
    nl: usize,
    h: DMatrix<f64>,
    b: DMatrix<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    p: Mat<f64>,
    s: Diag<f64>,
    stack: MemBuffer,
}

impl core::fmt::Debug for StabilityBuffer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("StabilityBuffer").field("n", &self.n).field("n_constraints", &self.nl).finish()
    }
}

impl StabilityBuffer {
    /// Storage for `n` coordinates and `nl` length constraints.
    pub fn new(n: usize, nl: usize) -> Self {
        let p = n.saturating_sub(nl);
        let req = self_adjoint_evd_scratch::<f64>(p, ComputeEigenvectors::No, Par::Seq, Default::default());
        Self {
            n,
            nl,
            h: DMatrix::zeros(n, n),
            b: DMatrix::zeros(n, nl),
            v: vec![0.0; n],
            w: vec![0.0; n],
            p: Mat::zeros(p, p),
            s: Diag::zeros(p),
            stack: MemBuffer::new(req),
        }
    }
}

/// The projected stiffness of the bordered Jacobian `jac` (`n + nl` square:
/// tangent stiffness in the top-left `n x n` block, `B_L` in the top-right
/// `n x nl` block). Returns `(stable, smallest eigenvalue, largest |eigenvalue|)`
/// of `Z^T H_s Z`, in the units of `K`. A non-finite entry gives
/// `(false, NaN, NaN)`.
pub fn projected_stiffness(jac: &DMatrix<f64>, buf: &mut StabilityBuffer) -> (bool, f64, f64) {
    let (n, nl) = (buf.n, buf.nl);
    for j in 0..n {
        for i in 0..n {
            buf.h[(i, j)] = 0.5 * (jac[(i, j)] + jac[(j, i)]);
        }
        for l in 0..nl {
            buf.b[(j, l)] = jac[(j, n + l)];
        }
    }
    if buf.h.iter().chain(buf.b.iter()).any(|v| !v.is_finite()) {
        return (false, f64::NAN, f64::NAN);
    }
    // Householder QR of B_L; each reflector P = I - beta v v^T is applied to H
    // from both sides, so that the trailing block of H becomes Z^T H Z.
    for j in 0..nl.min(n) {
        let mut norm2 = 0.0;
        for i in j..n {
            norm2 += buf.b[(i, j)] * buf.b[(i, j)];
        }
        let norm = norm2.sqrt();
        if norm == 0.0 {
            continue;
        }
        let a = buf.b[(j, j)];
        let alpha = if a >= 0.0 { -norm } else { norm };
        for i in 0..n {
            buf.v[i] = if i < j { 0.0 } else { buf.b[(i, j)] };
        }
        buf.v[j] = a - alpha;
        let vv: f64 = buf.v[j..].iter().map(|x| x * x).sum();
        if vv == 0.0 {
            continue;
        }
        let beta = 2.0 / vv;
        // B <- P B (columns j.. only).
        for c in j..nl {
            let mut d = 0.0;
            for i in j..n {
                d += buf.v[i] * buf.b[(i, c)];
            }
            d *= beta;
            for i in j..n {
                buf.b[(i, c)] -= d * buf.v[i];
            }
        }
        // H <- P H P = H - v x^T - x v^T, x = beta H v - (beta^2 v^T H v / 2) v, on
        // the trailing block [j.., j..] only: v vanishes above j, and the rows and
        // columns before j are never read again. H stays symmetric, so H v is a
        // sum of its (contiguous) columns.
        let hs = buf.h.as_mut_slice();
        let (v, w) = (&buf.v[j..n], &mut buf.w[j..n]);
        w.fill(0.0);
        for (k, vk) in v.iter().enumerate() {
            let col = &hs[(j + k) * n + j..(j + k) * n + n];
            for (wi, hik) in w.iter_mut().zip(col) {
                *wi += hik * vk;
            }
        }
        let vw: f64 = v.iter().zip(w.iter()).map(|(a, b)| a * b).sum::<f64>() * beta;
        for (wi, vi) in w.iter_mut().zip(v) {
            *wi = beta * *wi - 0.5 * beta * vw * vi;
        }
        for (k, (vc, wc)) in v.iter().zip(w.iter()).enumerate() {
            let col = &mut hs[(j + k) * n + j..(j + k) * n + n];
            for ((h, vr), wr) in col.iter_mut().zip(v).zip(w.iter()) {
                *h -= vr * wc + wr * vc;
            }
        }
    }
    let p = n.saturating_sub(nl);
    if p == 0 {
        return (true, f64::INFINITY, 0.0);
    }
    for c in 0..p {
        for r in 0..p {
            buf.p[(r, c)] = buf.h[(nl + r, nl + c)];
        }
    }
    let stack = MemStack::new(&mut buf.stack);
    if self_adjoint_evd(buf.p.as_ref(), buf.s.as_mut(), None, Par::Seq, stack, Default::default()).is_err() {
        return (false, f64::NAN, f64::NAN);
    }
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..p {
        let e = buf.s[i];
        lo = lo.min(e);
        hi = hi.max(e.abs());
    }
    let stable = lo.is_finite() && lo > STABILITY_TOLERANCE * hi;
    (stable, lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Smallest eigenvalue of Z^T H Z by brute force: an explicit null-space
    /// basis from nalgebra's SVD and a symmetric eigen-decomposition.
    fn reference(h: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        let n = h.nrows();
        let nl = b.ncols();
        let hs = (h + h.transpose()) * 0.5;
        if nl == 0 {
            return hs.symmetric_eigenvalues().min();
        }
        let svd = b.transpose().svd(false, true);
        let vt = svd.v_t.unwrap();
        // Rows nl.. of V^T (full) span the null space; nalgebra gives a thin SVD,
        // so complete the basis by projecting the identity.
        let proj = DMatrix::<f64>::identity(n, n) - vt.transpose() * &vt;
        let sv = proj.svd(true, false);
        let u = sv.u.unwrap();
        let cols: Vec<usize> = (0..n).filter(|&k| sv.singular_values[k] > 0.5).collect();
        let z = DMatrix::from_fn(n, cols.len(), |i, c| u[(i, cols[c])]);
        assert_eq!(z.ncols(), n - nl);
        let p = z.transpose() * hs * &z;
        p.symmetric_eigenvalues().min()
    }

    #[test]
    fn matches_an_explicit_null_space_projection() {
        // A seeded pseudo-random symmetric indefinite H and a random B_L.
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for (n, nl) in [(6, 0), (7, 2), (12, 5), (18, 6)] {
            let a = DMatrix::from_fn(n, n, |_, _| rnd());
            let h = &a * a.transpose() - DMatrix::identity(n, n) * 0.8 + DMatrix::from_fn(n, n, |_, _| 0.05 * rnd());
            let b = DMatrix::from_fn(n, nl, |_, _| rnd());
            let mut jac = DMatrix::zeros(n + nl, n + nl);
            jac.view_mut((0, 0), (n, n)).copy_from(&h);
            jac.view_mut((0, n), (n, nl)).copy_from(&b);
            jac.view_mut((n, 0), (nl, n)).copy_from(&b.transpose());
            let mut buf = StabilityBuffer::new(n, nl);
            let (stable, lo, hi) = projected_stiffness(&jac, &mut buf);
            let want = reference(&h, &b);
            assert!((lo - want).abs() <= 1e-12 * hi.max(1.0), "n {n} nl {nl}: {lo} vs {want}");
            assert_eq!(stable, want > STABILITY_TOLERANCE * hi);
        }
    }

    #[test]
    fn a_constraint_can_stabilise_a_negative_direction() {
        // H = diag(-1, 2): unstable alone; constraining dq_0 = 0 leaves +2.
        let mut jac = DMatrix::zeros(3, 3);
        jac[(0, 0)] = -1.0;
        jac[(1, 1)] = 2.0;
        jac[(0, 2)] = 1.0;
        jac[(2, 0)] = 1.0;
        let (stable, lo, _) = projected_stiffness(&jac, &mut StabilityBuffer::new(2, 1));
        assert!(stable);
        assert!((lo - 2.0).abs() < 1e-14);
        let mut free = DMatrix::zeros(2, 2);
        free[(0, 0)] = -1.0;
        free[(1, 1)] = 2.0;
        let (stable, lo, _) = projected_stiffness(&free, &mut StabilityBuffer::new(2, 0));
        assert!(!stable);
        assert!((lo + 1.0).abs() < 1e-14);
    }
}
