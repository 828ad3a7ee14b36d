//! Gauss-Legendre rules computed independently of the library: the
//! Golub-Welsch method (eigenvalues of the Jacobi matrix of the Legendre
//! three-term recurrence, nalgebra's symmetric eigensolver).

use nalgebra::{DMatrix, SymmetricEigen};

/// Nodes (ascending) and weights of the `n`-point Gauss-Legendre rule on [0, 1].
///
/// On [-1, 1] the monic Legendre recurrence has `alpha_k = 0` and
/// `beta_k = k^2 / (4 k^2 - 1)`; the nodes are the eigenvalues of the
/// symmetric tridiagonal matrix with off-diagonal `sqrt(beta_k)`, the weights
/// `mu_0 v_0^2` with `mu_0 = int_{-1}^{1} dx = 2` and `v_0` the first component
/// of the normalised eigenvector. Mapped to [0, 1]: `x = (t + 1) / 2`, `w / 2`.
pub fn golub_welsch(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut jm = DMatrix::<f64>::zeros(n, n);
    for k in 1..n {
        let kf = k as f64;
        let b = kf / (4.0 * kf * kf - 1.0).sqrt();
        jm[(k - 1, k)] = b;
        jm[(k, k - 1)] = b;
    }
    let eig = SymmetricEigen::new(jm);
    let mut pairs: Vec<(f64, f64)> =
        (0..n).map(|i| (0.5 * (eig.eigenvalues[i] + 1.0), eig.eigenvectors[(0, i)].powi(2))).collect();
    pairs.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    pairs.into_iter().unzip()
}
