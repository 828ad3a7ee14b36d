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
//! null space from a Householder QR of `B_L`, and take its smallest and largest
//! eigenvalues: a Householder tridiagonalisation of the lower triangle (into
//! preallocated storage: no allocation), then bisection on the Sturm sequence of
//! the tridiagonal matrix for the two extreme eigenvalues only (to an absolute
//! accuracy of a few units of rounding of its norm, as a full eigensolver; the
//! other eigenvalues are never needed).
//!
//! The tridiagonalisation is the unblocked LAPACK `dsytd2` algorithm, written
//! here rather than taken from faer: on the projected stiffness of a converged
//! basis (90 x 90) faer's blocked `tridiag_in_place` took 380-460 us on the
//! benchmark machine and this one 150 us (its dot products keep four partial
//! sums, so they vectorise); at these sizes the matrix stays in cache and the
//! blocking only adds work.
//! By Sylvester's law of inertia this is the same test as "the bordered KKT
//! matrix `[[H, B_L], [B_L^T, 0]]` has exactly `n_L` negative eigenvalues".

use nalgebra::DMatrix;

/// Relative threshold of the stability test: the smallest projected eigenvalue
/// must exceed this times the largest one in magnitude (rounding of the
/// exact tangent is about `1e-15` of it).
pub const STABILITY_TOLERANCE: f64 = 1e-12;

/// Preallocated storage of [`projected_stiffness`].
pub struct StabilityBuffer {
    n: usize,
    nl: usize,
    b: DMatrix<f64>,
    /// Householder vectors `V` (n x nl, column-major), `W = H V`, `U`.
    vmat: Vec<f64>,
    wmat: Vec<f64>,
    umat: Vec<f64>,
    /// The compact-WY factor `T`, `V^T X` and `N` (nl x nl, column-major), scratch `y`.
    t: Vec<f64>,
    vx: Vec<f64>,
    nmat: Vec<f64>,
    y: Vec<f64>,
    /// `Z^T H_s Z` (`p x p`, column-major, lower triangle), reduced in place.
    p: Vec<f64>,
    /// Householder vector and `w` of the tridiagonalisation (length `p`).
    hv: Vec<f64>,
    hw: Vec<f64>,
    diag: Vec<f64>,
    offdiag2: Vec<f64>,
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
        Self {
            n,
            nl,
            b: DMatrix::zeros(n, nl),
            vmat: vec![0.0; n * nl],
            wmat: vec![0.0; n * nl],
            umat: vec![0.0; n * nl],
            t: vec![0.0; nl * nl],
            vx: vec![0.0; nl * nl],
            nmat: vec![0.0; nl * nl],
            y: vec![0.0; nl],
            p: vec![0.0; p * p],
            hv: vec![0.0; p],
            hw: vec![0.0; p],
            diag: vec![0.0; p],
            offdiag2: vec![0.0; p],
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
    let m = jac.nrows();
    let js = jac.as_slice();
    // Column-major entry (i, j) of the bordered Jacobian.
    let at = |i: usize, j: usize| js[j * m + i];
    for j in 0..n {
        for l in 0..nl {
            buf.b[(j, l)] = at(j, n + l);
        }
    }
    if (0..n).any(|j| js[j * m..j * m + n].iter().any(|v| !v.is_finite())) || buf.b.iter().any(|v| !v.is_finite()) {
        return (false, f64::NAN, f64::NAN);
    }
    // Householder QR of B_L: Q = P_0 ... P_{k-1}, P_j = I - beta_j v_j v_j^T, in
    // compact WY form Q = I - V T V^T (T upper triangular); Z = Q[:, nl..].
    let k = nl.min(n);
    buf.vmat.fill(0.0);
    buf.t.fill(0.0);
    for j in 0..k {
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
        let v = &mut buf.vmat[j * n..(j + 1) * n];
        v[j..].copy_from_slice(&buf.b.as_slice()[j * n + j..(j + 1) * n]);
        v[j] = a - alpha;
        let vv: f64 = v[j..].iter().map(|x| x * x).sum();
        if vv == 0.0 {
            continue;
        }
        let beta = 2.0 / vv;
        // B <- P B (columns j.. only).
        for c in j..nl {
            let mut d = 0.0;
            for i in j..n {
                d += v[i] * buf.b[(i, c)];
            }
            d *= beta;
            for i in j..n {
                buf.b[(i, c)] -= d * v[i];
            }
        }
        // T[0..j, j] = -beta T[0..j, 0..j] V[:, 0..j]^T v_j, T[j, j] = beta.
        let (before, vj) = buf.vmat.split_at(j * n);
        let vj = &vj[..n];
        for (l, x) in buf.y.iter_mut().take(j).enumerate() {
            *x = before[l * n..(l + 1) * n].iter().zip(vj).map(|(a, b)| a * b).sum();
        }
        for i in 0..j {
            let mut acc = 0.0;
            for l in i..j {
                acc += buf.t[l * k + i] * buf.y[l];
            }
            buf.t[j * k + i] = -beta * acc;
        }
        buf.t[j * k + j] = beta;
    }
    // Q^T H Q = H - U V^T - V U^T with W = H V, X = W T, N = T^T (V^T W) T,
    // U = X - V N / 2, for H = (J + J^T) / 2 (never formed: W = (J V + J^T V) / 2).
    buf.wmat.fill(0.0);
    for c in 0..n {
        let col = &js[c * m..c * m + n];
        for l in 0..k {
            let vcl = buf.vmat[l * n + c];
            let w = &mut buf.wmat[l * n..(l + 1) * n];
            for (wi, ji) in w.iter_mut().zip(col) {
                *wi += 0.5 * ji * vcl;
            }
            w[c] += 0.5 * dot(col, &buf.vmat[l * n..(l + 1) * n]);
        }
    }
    // X = W T into `u`, then M = V^T W, N = T^T M T.
    buf.umat.fill(0.0);
    add_product(&mut buf.umat, 1.0, &buf.wmat, &buf.t, n, k);
    for a in 0..k {
        for b in 0..k {
            // (V^T X)[a][b] = (V^T W T)[a][b]; N = T^T (V^T X).
            buf.vx[b * k + a] = dot(&buf.vmat[a * n..(a + 1) * n], &buf.umat[b * n..(b + 1) * n]);
        }
    }
    for a in 0..k {
        for b in 0..k {
            let mut acc = 0.0;
            for l in 0..=a {
                acc += buf.t[a * k + l] * buf.vx[b * k + l];
            }
            buf.nmat[b * k + a] = acc;
        }
    }
    add_product(&mut buf.umat, -0.5, &buf.vmat, &buf.nmat, n, k);
    let p = n.saturating_sub(nl);
    if p == 0 {
        return (true, f64::INFINITY, 0.0);
    }
    // The trailing block: Z^T H Z (its lower triangle, what the tridiagonalisation
    // reads), column by column: (J_ab + J_ba) / 2 - sum_l (U_la V_lb + V_la U_lb).
    for c in 0..p {
        let b = nl + c;
        let col = &mut buf.p[c * p + c..(c + 1) * p];
        for ((x, a), jab) in col.iter_mut().zip(b..n).zip(&js[b * m + b..b * m + n]) {
            *x = 0.5 * (jab + js[a * m + b]);
        }
        for l in 0..k {
            let (ul, vl) = (&buf.umat[l * n..(l + 1) * n], &buf.vmat[l * n..(l + 1) * n]);
            let (ub, vb) = (ul[b], vl[b]);
            for ((x, ua), va) in col.iter_mut().zip(&ul[b..]).zip(&vl[b..]) {
                *x -= ua * vb + va * ub;
            }
        }
    }
    tridiagonalise(&mut buf.p, p, &mut buf.diag, &mut buf.offdiag2, &mut buf.hv, &mut buf.hw);
    let (lo, top) = extreme_eigenvalues(&buf.diag, &buf.offdiag2[..p - 1]);
    let hi = lo.abs().max(top.abs());
    let stable = lo.is_finite() && lo > STABILITY_TOLERANCE * hi;
    (stable, lo, hi)
}

/// `a . b`, with four partial sums (a single running sum is a chain of
/// dependent additions that does not vectorise).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let q = len - len % 4;
    let mut acc = [0.0f64; 4];
    for (a4, b4) in a[..q].chunks_exact(4).zip(b[..q].chunks_exact(4)) {
        for t in 0..4 {
            acc[t] += a4[t] * b4[t];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for i in q..len {
        s += a[i] * b[i];
    }
    s
}

/// Householder reduction of the symmetric `n x n` matrix whose lower triangle is
/// in `a` (column-major; overwritten) to a tridiagonal matrix with the same
/// eigenvalues: its diagonal into `d`, its squared off-diagonal into `e2`
/// (`e2[n - 1] = 0`); `v` and `w` (length `n`) are scratch. Step `k` reflects
/// rows and columns `k + 1..` with `P = I - beta v v^T` chosen so that `P x = alpha e_1`
/// for the sub-column `x` of column `k`, and updates the trailing block by
/// `A <- A - v w^T - w v^T` with `w = beta A v - (beta^2 / 2) (v^T A v) v` (LAPACK's `dsytd2`).
fn tridiagonalise(a: &mut [f64], n: usize, d: &mut [f64], e2: &mut [f64], v: &mut [f64], w: &mut [f64]) {
    if n == 0 {
        return;
    }
    for k in 0..n - 1 {
        let m = n - k - 1;
        let off = k + 1;
        d[k] = a[k * n + k];
        let x = &a[k * n + off..(k + 1) * n];
        let norm2 = dot(x, x);
        let x0 = x[0];
        if norm2 == 0.0 || m == 1 {
            // Nothing to annihilate below the sub-diagonal.
            e2[k] = x0 * x0;
            continue;
        }
        let norm = norm2.sqrt();
        e2[k] = norm2;
        // v = x - alpha e_1 with alpha = -sign(x0) |x|: |v|^2 = 2 (|x|^2 + |x0| |x|).
        let (v, w) = (&mut v[..m], &mut w[..m]);
        v.copy_from_slice(x);
        v[0] = if x0 >= 0.0 { x0 + norm } else { x0 - norm };
        let beta = 1.0 / (norm2 + x0.abs() * norm);
        // w = A v on the trailing block (its lower triangle, column by column).
        w.fill(0.0);
        for j in 0..m {
            let c = &a[(off + j) * n + off + j..(off + j + 1) * n];
            let vj = v[j];
            for (wi, ci) in w[j + 1..].iter_mut().zip(&c[1..]) {
                *wi += ci * vj;
            }
            w[j] += c[0] * vj + dot(&c[1..], &v[j + 1..]);
        }
        let s = 0.5 * beta * beta * dot(w, v);
        for (wi, vi) in w.iter_mut().zip(v.iter()) {
            *wi = beta * *wi - s * vi;
        }
        for j in 0..m {
            let (vj, wj) = (v[j], w[j]);
            let c = &mut a[(off + j) * n + off + j..(off + j + 1) * n];
            for ((ci, vi), wi) in c.iter_mut().zip(&v[j..]).zip(&w[j..]) {
                *ci -= vi * wj + wi * vj;
            }
        }
    }
    d[n - 1] = a[n * n - 1];
    e2[n - 1] = 0.0;
}

/// `out += scale A B` for column-major `A` (`n x k`), `B` (`k x k`) and `out` (`n x k`).
fn add_product(out: &mut [f64], scale: f64, a: &[f64], b: &[f64], n: usize, k: usize) {
    for j in 0..k {
        let col = &mut out[j * n..(j + 1) * n];
        for l in 0..k {
            let c = scale * b[j * k + l];
            if c != 0.0 {
                for (o, x) in col.iter_mut().zip(&a[l * n..(l + 1) * n]) {
                    *o += c * x;
                }
            }
        }
    }
}

/// The smallest and largest eigenvalues of the symmetric tridiagonal matrix with
/// diagonal `d` and squared off-diagonal `e2`, by bisection on the number of
/// eigenvalues below a shift (Sylvester's inertia of the `LDL^T` factors of
/// `T - x I`, as LAPACK's `dstebz`), to an absolute accuracy of `4 eps |T|`.
fn extreme_eigenvalues(d: &[f64], e2: &[f64]) -> (f64, f64) {
    let n = d.len();
    // Gershgorin bounds.
    let (mut lower, mut upper) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        let r = if i > 0 { e2[i - 1].sqrt() } else { 0.0 } + if i + 1 < n { e2[i].sqrt() } else { 0.0 };
        lower = lower.min(d[i] - r);
        upper = upper.max(d[i] + r);
    }
    let norm = lower.abs().max(upper.abs());
    let pivmin = f64::MIN_POSITIVE * e2.iter().fold(1.0f64, |a, &b| a.max(b));
    let tol = 4.0 * f64::EPSILON * norm + 2.0 * pivmin;
    // Numbers of eigenvalues below x and below y: negative pivots of T - x I and
    // T - y I, in one pass (two independent division chains overlap).
    let below = |x: f64, y: f64| {
        let (mut cx, mut cy) = (0usize, 0usize);
        let (mut qx, mut qy) = (d[0] - x, d[0] - y);
        for i in 0..n {
            if i > 0 {
                qx = d[i] - x - e2[i - 1] / qx;
                qy = d[i] - y - e2[i - 1] / qy;
            }
            if qx.abs() < pivmin {
                qx = -pivmin;
            }
            if qy.abs() < pivmin {
                qy = -pivmin;
            }
            cx += usize::from(qx < 0.0);
            cy += usize::from(qy < 0.0);
        }
        (cx, cy)
    };
    // The smallest eigenvalue is where the count first exceeds 0, the largest
    // where it reaches n: both brackets are halved in the same pass.
    let (mut a0, mut b0) = (lower - tol, upper + tol);
    let (mut a1, mut b1) = (a0, b0);
    loop {
        let (m0, m1) = (0.5 * (a0 + b0), 0.5 * (a1 + b1));
        let open0 = b0 - a0 > tol && m0 > a0 && m0 < b0;
        let open1 = b1 - a1 > tol && m1 > a1 && m1 < b1;
        if !open0 && !open1 {
            break;
        }
        let (c0, c1) = below(m0, m1);
        if open0 {
            if c0 > 0 {
                b0 = m0;
            } else {
                a0 = m0;
            }
        }
        if open1 {
            if c1 > n - 1 {
                b1 = m1;
            } else {
                a1 = m1;
            }
        }
    }
    (0.5 * (a0 + b0), 0.5 * (a1 + b1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Smallest and largest |eigenvalue| of Z^T H Z by brute force: an explicit
    /// null-space basis from nalgebra's SVD and a symmetric eigen-decomposition.
    fn reference(h: &DMatrix<f64>, b: &DMatrix<f64>) -> (f64, f64) {
        let n = h.nrows();
        let nl = b.ncols();
        let hs = (h + h.transpose()) * 0.5;
        let extremes = |e: nalgebra::DVector<f64>| (e.min(), e.abs().max());
        if nl == 0 {
            return extremes(hs.symmetric_eigenvalues());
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
        extremes(p.symmetric_eigenvalues())
    }

    /// Seeded pseudo-random numbers, uniform in [-1, 1) (a linear congruential generator).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    #[test]
    fn matches_an_explicit_null_space_projection() {
        // A seeded pseudo-random symmetric indefinite H and a random B_L.
        let mut rnd = uniform(12345);
        for (n, nl) in [(6, 0), (7, 2), (12, 5), (18, 6), (40, 6), (96, 6)] {
            let a = DMatrix::from_fn(n, n, |_, _| rnd());
            let h = &a * a.transpose() - DMatrix::identity(n, n) * 0.8 + DMatrix::from_fn(n, n, |_, _| 0.05 * rnd());
            let b = DMatrix::from_fn(n, nl, |_, _| rnd());
            let mut jac = DMatrix::zeros(n + nl, n + nl);
            jac.view_mut((0, 0), (n, n)).copy_from(&h);
            jac.view_mut((0, n), (n, nl)).copy_from(&b);
            jac.view_mut((n, 0), (nl, n)).copy_from(&b.transpose());
            let mut buf = StabilityBuffer::new(n, nl);
            let (stable, lo, hi) = projected_stiffness(&jac, &mut buf);
            let (want, want_hi) = reference(&h, &b);
            assert!((lo - want).abs() <= 1e-12 * hi.max(1.0), "n {n} nl {nl}: {lo} vs {want}");
            assert!((hi - want_hi).abs() <= 1e-12 * hi.max(1.0), "n {n} nl {nl}: largest {hi} vs {want_hi}");
            assert_eq!(stable, want > STABILITY_TOLERANCE * hi);
        }
    }

    #[test]
    fn tridiagonalisation_keeps_every_eigenvalue() {
        // Random symmetric matrices of several sizes, a diagonal one (nothing to
        // annihilate) and one that is already tridiagonal with a zero sub-column.
        let mut rnd = uniform(777);
        let mut cases: Vec<DMatrix<f64>> = [1, 2, 3, 5, 17, 90]
            .iter()
            .map(|&n| {
                let a = DMatrix::from_fn(n, n, |_, _| rnd());
                &a + a.transpose()
            })
            .collect();
        cases.push(DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3.0, -1.0, 2.0, 0.5])));
        let mut t = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 2.0, 3.0, 4.0, 5.0]));
        for (i, x) in [(0, 0.5), (2, -0.7), (3, 0.0)] {
            t[(i + 1, i)] = x;
            t[(i, i + 1)] = x;
        }
        cases.push(t);
        for a in cases {
            let n = a.nrows();
            let mut lower = a.as_slice().to_vec();
            let (mut d, mut e2, mut v, mut w) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            tridiagonalise(&mut lower, n, &mut d, &mut e2, &mut v, &mut w);
            assert_eq!(e2[n - 1], 0.0);
            let mut tri = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.clone()));
            for i in 0..n.saturating_sub(1) {
                assert!(e2[i] >= 0.0);
                tri[(i + 1, i)] = e2[i].sqrt();
                tri[(i, i + 1)] = e2[i].sqrt();
            }
            let sorted = |m: DMatrix<f64>| {
                let mut e: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
                e.sort_by(f64::total_cmp);
                e
            };
            let scale = a.norm();
            for (x, y) in sorted(tri).iter().zip(sorted(a.clone())) {
                assert!((x - y).abs() <= 1e-13 * scale, "n {n}: eigenvalue {x} vs {y}");
            }
            let (lo, hi) = if n > 1 { extreme_eigenvalues(&d, &e2[..n - 1]) } else { (d[0], d[0]) };
            let want = sorted(a.clone());
            assert!((lo - want[0]).abs() <= 1e-13 * scale && (hi - want[n - 1]).abs() <= 1e-13 * scale);
        }
    }

    #[test]
    fn repeated_and_split_eigenvalues() {
        // A multiple eigenvalue (the bisection's count jumps by more than one),
        // and a tridiagonal that splits (zero off-diagonal entries).
        let (stable, lo, hi) =
            projected_stiffness(&(DMatrix::identity(10, 10) * 2.5), &mut StabilityBuffer::new(10, 0));
        assert!(stable && (lo - 2.5).abs() < 1e-14 && (hi - 2.5).abs() < 1e-14, "{lo} {hi}");
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![4.0, -3.0, 4.0, 1e-9, -3.0, 7.0]));
        let (stable, lo, hi) = projected_stiffness(&d, &mut StabilityBuffer::new(6, 0));
        assert!(!stable && (lo + 3.0).abs() < 1e-14 && (hi - 7.0).abs() < 1e-14, "{lo} {hi}");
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
