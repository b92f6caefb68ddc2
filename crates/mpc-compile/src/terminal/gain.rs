//! Step 1: a local linear gain K that stabilises every vertex system.
//!
//! K is the discrete LQR gain of the average system (Ā, B̄) = (mean A_j, mean B_j) with the
//! quadratic weights QᵀQ and RᵀR of the cost's rows (the ∞-/1-norm weights have no LQR of
//! their own; these have the same scaling). It is then checked at every vertex: the
//! spectral radius of A_j + B_j K must be below 1. That is necessary for a common
//! contraction, not sufficient; step 2 (a contractive polytope of all closed loops at once)
//! is the robust check.

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat as FMat;

use super::{Mat, TerminalError, VertexSystems};
use crate::tolerances::TERMINAL_RICCATI_CONVERGED;

/// Largest number of Riccati iterations.
pub(crate) const MAX_RICCATI_ITERATIONS: usize = 100_000;

/// Why [`lqr`] or [`spectral_radius`] gave no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum GainError {
    /// `R + BᵀXB` has no inverse.
    #[error("R + BᵀXB is singular (give R full column rank)")]
    Singular,
    /// The Riccati iterate left the finite numbers below `bound`.
    #[error("the Riccati iterate grew past {bound:.1e}: the average system is not stabilisable")]
    Diverged {
        /// The largest entry allowed.
        bound: f64,
    },
    /// No convergence within `iterations`.
    #[error(
        "the Riccati iteration did not converge in {iterations} iterations: the average system \
         is not stabilisable (or an unstable mode is not weighted by Q)"
    )]
    NotConverged {
        /// The iterations made ([`MAX_RICCATI_ITERATIONS`]).
        iterations: usize,
    },
    /// faer's eigenvalue computation failed.
    #[error("eigenvalue computation failed: {0:?}")]
    Eigenvalues(faer::linalg::evd::EvdError),
}

/// The local gain and its check.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LocalGain {
    /// K, nu × nz.
    pub k: Mat,
    /// max_j spectral radius of A_j + B_j K.
    pub spectral_radius: f64,
}

fn to_faer(m: &Mat, rows: usize, cols: usize) -> FMat<f64> {
    FMat::from_fn(rows, cols, |i, j| m[i][j])
}

fn mean(ms: &[&Mat], rows: usize, cols: usize) -> FMat<f64> {
    let n = ms.len() as f64;
    FMat::from_fn(rows, cols, |i, j| {
        ms.iter().map(|m| m[i][j]).sum::<f64>() / n
    })
}

fn max_abs(m: &FMat<f64>) -> f64 {
    let mut out = 0.0f64;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            out = out.max(m[(i, j)].abs());
        }
    }
    out
}

/// The discrete LQR gain K = −(R + BᵀXB)⁻¹BᵀXA of (A, B) with weights (Q, R), X the
/// stabilising solution of the Riccati equation, by value iteration from X = Q.
/// Errors when the iteration does not converge (A, B not stabilisable, or Q does not see an
/// unstable mode) or meets a singular R + BᵀXB.
pub(crate) fn lqr(
    a: &FMat<f64>,
    b: &FMat<f64>,
    q: &FMat<f64>,
    r: &FMat<f64>,
) -> Result<FMat<f64>, GainError> {
    let mut x = q.clone();
    for _ in 0..MAX_RICCATI_ITERATIONS {
        let bt_x = b.transpose() * &x;
        let s = r + &bt_x * b;
        let inv = s.partial_piv_lu().inverse();
        let k = -(&inv * (&bt_x * a));
        let acl = a + b * &k;
        // Joseph form: X = Q + KᵀRK + A_clᵀ X A_cl stays symmetric positive semidefinite.
        let next = q + k.transpose() * r * &k + acl.transpose() * &x * &acl;
        let scale = max_abs(&next);
        if !scale.is_finite() || scale > 1e100 {
            return Err(GainError::Diverged { bound: 1e100 });
        }
        let change = max_abs(&(&next - &x));
        x = next;
        if change <= TERMINAL_RICCATI_CONVERGED * scale.max(f64::MIN_POSITIVE) {
            let bt_x = b.transpose() * &x;
            let s = r + &bt_x * b;
            let k = -(s.partial_piv_lu().inverse() * (&bt_x * a));
            if (0..k.nrows()).any(|i| (0..k.ncols()).any(|j| !k[(i, j)].is_finite())) {
                return Err(GainError::Singular);
            }
            return Ok(k);
        }
    }
    Err(GainError::NotConverged {
        iterations: MAX_RICCATI_ITERATIONS,
    })
}

/// Largest modulus of the eigenvalues of `m`.
pub(crate) fn spectral_radius(m: &Mat) -> Result<f64, GainError> {
    let n = m.len();
    let ev = to_faer(m, n, n)
        .eigenvalues()
        .map_err(GainError::Eigenvalues)?;
    Ok(ev.iter().fold(0.0f64, |acc, z| acc.max(z.norm())))
}

/// Step 1: K from the average system, checked at every vertex.
pub(crate) fn local_gain(sys: &VertexSystems<'_>) -> Result<LocalGain, TerminalError> {
    let nz = sys.a[0].len();
    let nu = sys.b[0][0].len();
    let a = mean(&sys.a, nz, nz);
    let b = mean(&sys.b, nz, nu);
    let qm = to_faer(sys.q, sys.q.len(), nz);
    let rm = to_faer(sys.r, sys.r.len(), nu);
    let q = qm.transpose() * &qm;
    let r = rm.transpose() * &rm;
    let k = lqr(&a, &b, &q, &r).map_err(TerminalError::Lqr)?;
    let k: Mat = (0..nu)
        .map(|i| (0..nz).map(|j| k[(i, j)]).collect())
        .collect();
    let closed = super::closed_loops(sys, &k);
    let mut radius = 0.0f64;
    for (acl, &j) in closed.iter().zip(&sys.index) {
        let rho = spectral_radius(acl).map_err(TerminalError::SpectralRadius)?;
        if rho >= 1.0 || !rho.is_finite() {
            return Err(TerminalError::Gain(format!(
                "the LQR gain K = {k:?} of the average system does not stabilise vertex \
                 system {j}: spectral radius of A_{j} + B_{j} K is {rho:.6} ≥ 1 (no common \
                 local gain of this kind; give P and the terminal set explicitly)"
            )));
        }
        radius = radius.max(rho);
    }
    Ok(LocalGain {
        k,
        spectral_radius: radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(v: &[&[f64]]) -> FMat<f64> {
        FMat::from_fn(v.len(), v[0].len(), |i, j| v[i][j])
    }

    /// Scalar LQR: x⁺ = a x + b u, weights q, r. The Riccati equation
    /// X = q + a²X − a²b²X²/(r + b²X) has the closed form used here.
    #[test]
    fn scalar_lqr_matches_the_closed_form() {
        let (a, b, q, r) = (1.2, 0.5, 1.0, 0.1);
        let k = lqr(&m(&[&[a]]), &m(&[&[b]]), &m(&[&[q]]), &m(&[&[r]])).unwrap()[(0, 0)];
        // b²X² + (r − a²r − q b²)X − q r = 0, positive root.
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let x = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        let k_exact = -a * b * x / (r + b * b * x);
        assert!((k - k_exact).abs() < 1e-10, "{k} vs {k_exact}");
        assert!((a + b * k).abs() < 1.0);
    }

    /// An unstable mode the input cannot reach: x⁺ = 2 x + 0 u is refused.
    #[test]
    fn unstabilisable_system_is_refused() {
        let err = lqr(&m(&[&[2.0]]), &m(&[&[0.0]]), &m(&[&[1.0]]), &m(&[&[1.0]])).unwrap_err();
        assert!(err.to_string().contains("not stabilisable"), "{err}");
        // Two states, the second unstable and unreachable.
        let a = m(&[&[0.5, 0.0], &[0.0, 1.5]]);
        let b = m(&[&[1.0], &[0.0]]);
        let err = lqr(&a, &b, &m(&[&[1.0, 0.0], &[0.0, 1.0]]), &m(&[&[1.0]])).unwrap_err();
        assert!(err.to_string().contains("not stabilisable"), "{err}");
    }

    #[test]
    fn double_integrator_gain_is_stabilising() {
        let a = m(&[&[1.0, 0.1], &[0.0, 1.0]]);
        let b = m(&[&[0.005], &[0.1]]);
        let k = lqr(&a, &b, &m(&[&[1.0, 0.0], &[0.0, 0.1]]), &m(&[&[0.01]])).unwrap();
        let acl = &a + &b * &k;
        let acl: Mat = (0..2)
            .map(|i| (0..2).map(|j| acl[(i, j)]).collect())
            .collect();
        assert!(spectral_radius(&acl).unwrap() < 1.0);
    }
}
