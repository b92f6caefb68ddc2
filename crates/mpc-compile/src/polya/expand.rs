//! The Pólya expansion p(θ) ↦ coefficients of p(θ)·(Σθ)^Np as a fixed sparse integer map.
//!
//! For p = Σ_{|β|=D} c_β θ^β, the coefficient of θ^γ (|γ| = D + Np) in p·(Σθ)^Np is
//! Σ_{β ≤ γ, |β| = D} c_β · Np! / Π_i (γ_i − β_i)!  (multinomial theorem). The weights depend
//! only on (nθ, D, Np), so [`PolyaOperator`] builds them once (exact `u128` integer arithmetic,
//! one conversion to f64 per weight) and applies them to any number of polynomials.

use super::monomials::{binomial, monomial_count, monomial_index, monomials};
use super::poly::{AffineForm, HomogeneousPoly};
use super::PolyaError;

/// Upper limit on the number of output coefficients of one operator.
const MAX_OUTPUTS: usize = 1 << 24;
/// Upper limit on the number of stored weights of one operator.
const MAX_NNZ: usize = 1 << 26;

/// Largest multinomial weight that f64 represents exactly (2^53).
const F64_EXACT_INT: u128 = 1 << 53;

/// Sparse map from the C(D+nθ−1, nθ−1) coefficients of a degree-D homogeneous polynomial to
/// the C(D+Np+nθ−1, nθ−1) coefficients of p·(Σθ)^Np, both in canonical monomial order.
///
/// Stored output-major (CSR): output γ gathers the inputs β ≤ γ in increasing index order, so
/// the result is deterministic and each output row is written exactly once.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyaOperator {
    ntheta: usize,
    degree: u32,
    np: u32,
    n_in: usize,
    row_ptr: Vec<usize>,
    cols: Vec<u32>,
    weights: Vec<f64>,
    exact: bool,
}

impl PolyaOperator {
    /// Builds the operator for nθ ≥ 1 variables, input degree `degree` and Pólya exponent `np`.
    ///
    /// Errors: `ntheta == 0`, sizes above the built-in limits (2^24 outputs, 2^26 weights), or a
    /// multinomial that overflows `u128`.
    pub fn new(ntheta: usize, degree: u32, np: u32) -> Result<Self, PolyaError> {
        if ntheta == 0 {
            return Err(PolyaError::NoTheta);
        }
        let out_degree = degree.checked_add(np).ok_or(PolyaError::TooLarge)?;
        let n_in = monomial_count(ntheta, degree).ok_or(PolyaError::TooLarge)?;
        let n_out = monomial_count(ntheta, out_degree)
            .filter(|&n| n <= MAX_OUTPUTS)
            .ok_or(PolyaError::TooLarge)?;
        if n_in > u32::MAX as usize {
            return Err(PolyaError::TooLarge);
        }
        let mut row_ptr = Vec::with_capacity(n_out + 1);
        row_ptr.push(0);
        let mut cols = Vec::new();
        let mut weights = Vec::new();
        let mut exact = true;
        let mut beta = vec![0u32; ntheta];
        for gamma in monomials(ntheta, out_degree) {
            let mut err = None;
            for_each_sub_index(&gamma, degree, &mut beta, &mut |b| {
                if err.is_some() {
                    return;
                }
                if cols.len() >= MAX_NNZ {
                    err = Some(PolyaError::TooLarge);
                    return;
                }
                let (Some(idx), Some(w)) = (monomial_index(b), multinomial_diff(&gamma, b)) else {
                    err = Some(PolyaError::TooLarge);
                    return;
                };
                exact &= w <= F64_EXACT_INT;
                cols.push(idx as u32);
                weights.push(w as f64);
            });
            if let Some(e) = err {
                return Err(e);
            }
            row_ptr.push(cols.len());
        }
        Ok(Self {
            ntheta,
            degree,
            np,
            n_in,
            row_ptr,
            cols,
            weights,
            exact,
        })
    }

    /// Number of output coefficients (rows per expanded polynomial),
    /// C(D + Np + nθ − 1, nθ − 1).
    pub(crate) fn output_len(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// Pólya exponent Np.
    pub(crate) fn np(&self) -> u32 {
        self.np
    }

    /// Number of input coefficients, C(D + nθ − 1, nθ − 1).
    pub fn n_inputs(&self) -> usize {
        self.n_in
    }

    /// Number of output coefficients (rows per scalar constraint), C(D + Np + nθ − 1, nθ − 1).
    pub fn n_outputs(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// True if every weight is an integer ≤ 2^53, i.e. represented exactly in f64 (always the
    /// case for Np ≤ 18, since the weights are at most Np!).
    #[cfg(test)]
    pub(crate) fn weights_exact(&self) -> bool {
        self.exact
    }

    /// Exponents of the output monomials, canonical order of degree D + Np.
    #[cfg(test)]
    pub(crate) fn output_monomials(&self) -> Vec<Vec<u32>> {
        monomials(self.ntheta, self.degree + self.np)
    }

    fn check_input(&self, p: &HomogeneousPoly) -> Result<(), PolyaError> {
        if p.ntheta() != self.ntheta {
            return Err(PolyaError::LengthMismatch {
                expected: self.ntheta,
                got: p.ntheta(),
            });
        }
        if p.degree() != self.degree {
            return Err(PolyaError::DegreeMismatch {
                expected: self.degree,
                got: u64::from(p.degree()),
            });
        }
        Ok(())
    }

    /// The rows "form ≥ 0", one per output monomial (canonical order of degree D + Np): the
    /// Pólya coefficients of p·(Σθ)^Np as affine forms in ξ.
    pub fn apply(&self, p: &HomogeneousPoly) -> Result<Vec<AffineForm>, PolyaError> {
        let mut flat = Vec::new();
        self.apply_flat_into(p, &mut flat)?;
        let nvar = p.nvar();
        Ok(flat
            .chunks_exact(p.stride())
            .map(|c| AffineForm {
                lin: c[..nvar].to_vec(),
                constant: c[nvar],
            })
            .collect())
    }

    /// Same as [`Self::apply`] into a reusable flat buffer: on return `out` holds
    /// `n_outputs() × (nvar + 1)` values, row `o` = `[lin…, constant]` of output `o`. No
    /// allocation when `out` already has the capacity.
    pub fn apply_flat_into(
        &self,
        p: &HomogeneousPoly,
        out: &mut Vec<f64>,
    ) -> Result<(), PolyaError> {
        self.check_input(p)?;
        out.clear();
        out.resize(self.n_outputs() * p.stride(), 0.0);
        self.kernel(p.as_flat(), p.stride(), out);
        Ok(())
    }

    /// Adds the expansion of `p` to `out` (flat layout of [`Self::apply_flat_into`]).
    pub(crate) fn accumulate_flat(
        &self,
        p: &HomogeneousPoly,
        out: &mut [f64],
    ) -> Result<(), PolyaError> {
        self.check_input(p)?;
        if out.len() != self.n_outputs() * p.stride() {
            return Err(PolyaError::LengthMismatch {
                expected: self.n_outputs() * p.stride(),
                got: out.len(),
            });
        }
        self.kernel(p.as_flat(), p.stride(), out);
        Ok(())
    }

    /// Expansion of a scalar polynomial given by its coefficients in canonical order.
    pub fn apply_scalar(&self, coeffs: &[f64]) -> Result<Vec<f64>, PolyaError> {
        if coeffs.len() != self.n_in {
            return Err(PolyaError::LengthMismatch {
                expected: self.n_in,
                got: coeffs.len(),
            });
        }
        let mut out = vec![0.0; self.n_outputs()];
        self.kernel(coeffs, 1, &mut out);
        Ok(out)
    }

    /// out[o] += Σ_k w_k · input[col_k] row-wise; `input` and `out` have rows of `width`.
    fn kernel(&self, input: &[f64], width: usize, out: &mut [f64]) {
        // Zero input rows are common (absent monomials): skip them.
        let live: Vec<bool> = input
            .chunks_exact(width)
            .map(|r| r.iter().any(|&v| v != 0.0))
            .collect();
        for (o, orow) in out.chunks_exact_mut(width).enumerate() {
            let (s, e) = (self.row_ptr[o], self.row_ptr[o + 1]);
            for (&c, &w) in self.cols[s..e].iter().zip(&self.weights[s..e]) {
                let c = c as usize;
                if !live[c] {
                    continue;
                }
                let irow = &input[c * width..(c + 1) * width];
                for (y, &x) in orow.iter_mut().zip(irow) {
                    *y += w * x;
                }
            }
        }
    }
}

/// Calls `f(β)` for every β ≤ γ (componentwise) with |β| = `degree`, in canonical order.
fn for_each_sub_index(gamma: &[u32], degree: u32, beta: &mut [u32], f: &mut dyn FnMut(&[u32])) {
    fn rec(
        gamma: &[u32],
        pos: usize,
        remaining: u32,
        suffix_cap: &[u64],
        beta: &mut [u32],
        f: &mut dyn FnMut(&[u32]),
    ) {
        if pos == gamma.len() {
            if remaining == 0 {
                f(beta);
            }
            return;
        }
        let hi = gamma[pos].min(remaining);
        for v in (0..=hi).rev() {
            // The later positions can absorb at most suffix_cap[pos + 1].
            if u64::from(remaining - v) > suffix_cap[pos + 1] {
                break;
            }
            beta[pos] = v;
            rec(gamma, pos + 1, remaining - v, suffix_cap, beta, f);
        }
        beta[pos] = 0;
    }
    let mut suffix_cap = vec![0u64; gamma.len() + 1];
    for i in (0..gamma.len()).rev() {
        suffix_cap[i] = suffix_cap[i + 1] + u64::from(gamma[i]);
    }
    rec(gamma, 0, degree, &suffix_cap, beta, f);
}

/// Multinomial |γ−β|! / Π_i (γ_i − β_i)! as a product of binomials; `None` on overflow.
fn multinomial_diff(gamma: &[u32], beta: &[u32]) -> Option<u128> {
    let mut total: u64 = 0;
    let mut acc: u128 = 1;
    for (&g, &b) in gamma.iter().zip(beta) {
        let d = u64::from(g - b);
        total += d;
        acc = acc.checked_mul(binomial(total, d)?)?;
    }
    Some(acc)
}
