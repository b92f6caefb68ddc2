//! Scalar diagnostics of the Pólya relaxation: the Powers–Reznick bound on the exponent
//! (paper Algorithm 1, step P3) and a certification test.
//!
//! Powers & Reznick (2001), Theorem 1: write a homogeneous p of degree D as
//! p = Σ_{|α|=D} a_α (D!/α!) θ^α, let L = max |a_α| and λ = min_Θ p > 0. Then every coefficient
//! of p·(Σθ)^N is positive for N > D(D−1)/2 · L/λ − D. With plain coefficients c_α
//! (p = Σ c_α θ^α) this means a_α = c_α · α!/D!.

use super::expand::PolyaOperator;
use super::monomials::{monomial_count, monomials};
use super::poly::evaluate_scalar;
use super::PolyaError;

fn check_len(p: &[f64], ntheta: usize, degree: u32) -> Result<(), PolyaError> {
    if ntheta == 0 {
        return Err(PolyaError::NoTheta);
    }
    let n = monomial_count(ntheta, degree).ok_or(PolyaError::TooLarge)?;
    if p.len() != n {
        return Err(PolyaError::LengthMismatch {
            expected: n,
            got: p.len(),
        });
    }
    if p.iter().any(|v| !v.is_finite()) {
        return Err(PolyaError::NonFinite { row: 0 });
    }
    Ok(())
}

fn factorial(k: u32) -> f64 {
    (1..=k).map(f64::from).product()
}

/// L = max_α |c_α| · α!/D! for plain coefficients `p` in canonical order.
pub(crate) fn powers_reznick_l(p: &[f64], ntheta: usize, degree: u32) -> Result<f64, PolyaError> {
    check_len(p, ntheta, degree)?;
    let d_fact = factorial(degree);
    Ok(monomials(ntheta, degree)
        .iter()
        .zip(p)
        .map(|(a, &c)| c.abs() * a.iter().map(|&k| factorial(k)).product::<f64>() / d_fact)
        .fold(0.0, f64::max))
}

/// The Powers–Reznick threshold D(D−1)/2 · L/λ − D: every Np strictly above it certifies p.
///
/// `lambda` must be a positive lower bound of min_Θ p for the result to be the theorem's
/// guarantee; with an estimate of the minimum it is only a diagnostic. Errors if `lambda` is
/// not a positive finite number.
pub(crate) fn powers_reznick_bound(
    p: &[f64],
    ntheta: usize,
    degree: u32,
    lambda: f64,
) -> Result<f64, PolyaError> {
    if !(lambda.is_finite() && lambda > 0.0) {
        return Err(PolyaError::NotPositive { lambda });
    }
    let l = powers_reznick_l(p, ntheta, degree)?;
    let d = f64::from(degree);
    Ok(d * (d - 1.0) / 2.0 * l / lambda - d)
}

/// Smallest integer Np ≥ 0 strictly above the threshold `bound` of [`powers_reznick_bound`];
/// `None` if that does not fit in `u32`.
pub(crate) fn min_np_from_bound(bound: f64) -> Option<u32> {
    if bound < 0.0 {
        return Some(0);
    }
    let n = bound.floor() + 1.0;
    (n <= f64::from(u32::MAX)).then_some(n as u32)
}

/// min of p over the grid {k/m : k ∈ N^nθ, |k| = m} of the simplex (it contains the
/// vertices), `m = resolution ≥ 1`.
///
/// This is an **upper** estimate of λ = min_Θ p (the true minimum may lie between grid
/// points), so a bound computed from it can be too small: use it as a diagnostic, not as a
/// certificate. The grid has C(m + nθ − 1, nθ − 1) points.
pub(crate) fn estimate_simplex_min(
    p: &[f64],
    ntheta: usize,
    degree: u32,
    resolution: u32,
) -> Result<f64, PolyaError> {
    check_len(p, ntheta, degree)?;
    if resolution == 0 {
        return Err(PolyaError::TooLarge);
    }
    let m = f64::from(resolution);
    let mut theta = vec![0.0; ntheta];
    let mut best = f64::INFINITY;
    let monos = monomials(ntheta, degree);
    for k in monomials(ntheta, resolution) {
        for (t, &ki) in theta.iter_mut().zip(&k) {
            *t = f64::from(ki) / m;
        }
        best = best.min(evaluate_scalar(&monos, p, &theta));
    }
    Ok(best)
}

/// Largest grid resolution m ≤ 64 whose grid has at most `max_points` points (at least 1).
pub(crate) fn grid_resolution(ntheta: usize, max_points: usize) -> u32 {
    (1..=64u32)
        .take_while(|&m| monomial_count(ntheta, m).is_some_and(|c| c <= max_points))
        .last()
        .unwrap_or(1)
}

/// Report of [`powers_reznick_diagnostic`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PolyaDiagnostic {
    /// Grid estimate of min_Θ p (an upper estimate of the true minimum).
    pub lambda_estimate: f64,
    /// L of the Powers–Reznick theorem.
    pub l: f64,
    /// Threshold from the estimate, `None` if the estimate is not positive (p is then not
    /// positive on Θ and no Np can certify it).
    pub bound: Option<f64>,
    /// Smallest Np above `bound`.
    pub min_np: Option<u32>,
}

/// L, a grid estimate of λ (grid of at most 20 000 points) and the resulting threshold.
pub(crate) fn powers_reznick_diagnostic(
    p: &[f64],
    ntheta: usize,
    degree: u32,
) -> Result<PolyaDiagnostic, PolyaError> {
    let lambda_estimate = estimate_simplex_min(p, ntheta, degree, grid_resolution(ntheta, 20_000))?;
    let l = powers_reznick_l(p, ntheta, degree)?;
    let bound = powers_reznick_bound(p, ntheta, degree, lambda_estimate).ok();
    Ok(PolyaDiagnostic {
        lambda_estimate,
        l,
        bound,
        min_np: bound.and_then(min_np_from_bound),
    })
}

/// True if every coefficient of p·(Σθ)^`np` is ≥ 0 (p scalar, canonical order), which proves
/// p ≥ 0 on Θ. Builds the operator on every call; for many polynomials apply one cached
/// [`PolyaOperator`] instead.
pub fn certified(p: &[f64], ntheta: usize, degree: u32, np: u32) -> Result<bool, PolyaError> {
    check_len(p, ntheta, degree)?;
    let op = PolyaOperator::new(ntheta, degree, np)?;
    Ok(op.apply_scalar(p)?.iter().all(|&c| c >= 0.0))
}
