//! Polynomials in θ whose coefficients are affine forms in the variable vector ξ ∈ R^nvar.
//!
//! [`HomogeneousPoly`] holds one coefficient per monomial of a fixed degree, densely, in the
//! canonical order of [`mod@super::monomials`]; [`AffinePoly`] holds terms of mixed degree (one dense
//! homogeneous part per degree) and is turned into a homogeneous polynomial by
//! [`AffinePoly::homogenize`]. A scalar polynomial is simply the case `nvar == 0`, where each
//! coefficient is its constant.

use super::expand::PolyaOperator;
use super::monomials::{evaluate_monomial, monomial_count, monomial_index};
use super::PolyaError;
use crate::dense::dot;

/// Upper limit on the number of stored f64 values of one polynomial (guards against
/// accidental huge allocations from bad sizes).
const MAX_POLY_VALUES: usize = 1 << 28;

/// The affine form `lin · ξ + constant` in ξ ∈ R^nvar.
///
/// Used for polynomial coefficients and for the relaxed rows, which mean
/// `lin · ξ + constant ≥ 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct AffineForm {
    /// Coefficients of ξ, length nvar.
    pub lin: Vec<f64>,
    /// Constant term.
    pub constant: f64,
}

impl AffineForm {
    /// The constant form `c` in `nvar` variables.
    pub(crate) fn constant(nvar: usize, c: f64) -> Self {
        Self {
            lin: vec![0.0; nvar],
            constant: c,
        }
    }

    /// Number of variables.
    pub(crate) fn nvar(&self) -> usize {
        self.lin.len()
    }

    /// `lin · xi + constant`; `None` if `xi` has the wrong length.
    #[cfg(test)]
    pub(crate) fn eval(&self, xi: &[f64]) -> Option<f64> {
        if xi.len() != self.lin.len() {
            return None;
        }
        Some(dot(&self.lin, xi) + self.constant)
    }

    /// True if every entry is finite.
    pub(crate) fn is_finite(&self) -> bool {
        self.constant.is_finite() && self.lin.iter().all(|v| v.is_finite())
    }
}

/// Homogeneous polynomial p(θ) = Σ_{|α| = degree} c_α θ^α with affine-form coefficients c_α.
///
/// Storage is one flat row-major matrix: coefficient `i` (canonical monomial order) occupies
/// `stride() = nvar + 1` consecutive values `[lin_0, …, lin_{nvar−1}, constant]`. This layout is
/// what [`PolyaOperator`] streams over, so building by index or exponent is O(1)/O(nθ²) per
/// entry and allocation-free.
#[derive(Debug, Clone, PartialEq)]
pub struct HomogeneousPoly {
    ntheta: usize,
    degree: u32,
    nvar: usize,
    data: Vec<f64>,
}

impl HomogeneousPoly {
    /// The zero polynomial of the given degree in `ntheta ≥ 1` variables with coefficients in
    /// `nvar` variables.
    pub(crate) fn zero(ntheta: usize, degree: u32, nvar: usize) -> Result<Self, PolyaError> {
        if ntheta == 0 {
            return Err(PolyaError::NoTheta);
        }
        let count = monomial_count(ntheta, degree).ok_or(PolyaError::TooLarge)?;
        let len = count
            .checked_mul(nvar.checked_add(1).ok_or(PolyaError::TooLarge)?)
            .filter(|&l| l <= MAX_POLY_VALUES)
            .ok_or(PolyaError::TooLarge)?;
        Ok(Self {
            ntheta,
            degree,
            nvar,
            data: vec![0.0; len],
        })
    }

    /// Polynomial from one affine form per monomial (canonical order), all with `nvar`
    /// variables.
    pub fn from_forms(
        ntheta: usize,
        degree: u32,
        nvar: usize,
        forms: &[AffineForm],
    ) -> Result<Self, PolyaError> {
        let mut p = Self::zero(ntheta, degree, nvar)?;
        if forms.len() != p.len() {
            return Err(PolyaError::LengthMismatch {
                expected: p.len(),
                got: forms.len(),
            });
        }
        for (i, f) in forms.iter().enumerate() {
            p.add_form_at(i, f, 1.0)?;
        }
        Ok(p)
    }

    /// Number of θ variables.
    pub(crate) fn ntheta(&self) -> usize {
        self.ntheta
    }

    /// Degree in θ.
    pub(crate) fn degree(&self) -> u32 {
        self.degree
    }

    /// Number of ξ variables of each coefficient.
    pub(crate) fn nvar(&self) -> usize {
        self.nvar
    }

    /// Number of coefficients (monomials), C(degree + nθ − 1, nθ − 1).
    pub(crate) fn len(&self) -> usize {
        self.data.len() / self.stride()
    }

    /// Values per coefficient in the flat storage, `nvar + 1`.
    pub(crate) fn stride(&self) -> usize {
        self.nvar + 1
    }

    /// The flat coefficient matrix (see the type documentation for the layout).
    pub(crate) fn as_flat(&self) -> &[f64] {
        &self.data
    }

    /// Canonical index of the monomial θ^α of this polynomial.
    pub(crate) fn index_of(&self, alpha: &[u32]) -> Result<usize, PolyaError> {
        if alpha.len() != self.ntheta {
            return Err(PolyaError::LengthMismatch {
                expected: self.ntheta,
                got: alpha.len(),
            });
        }
        let deg: u64 = alpha.iter().map(|&a| u64::from(a)).sum();
        if deg != u64::from(self.degree) {
            return Err(PolyaError::DegreeMismatch {
                expected: self.degree,
                got: deg,
            });
        }
        monomial_index(alpha).ok_or(PolyaError::TooLarge)
    }

    fn check_index(&self, index: usize) -> Result<(), PolyaError> {
        if index >= self.len() {
            return Err(PolyaError::IndexOutOfRange {
                index,
                len: self.len(),
            });
        }
        Ok(())
    }

    /// c_α += `scale` · `form`.
    #[cfg(test)]
    pub(crate) fn add_term(
        &mut self,
        alpha: &[u32],
        form: &AffineForm,
        scale: f64,
    ) -> Result<(), PolyaError> {
        let i = self.index_of(alpha)?;
        self.add_form_at(i, form, scale)
    }

    /// Coefficient `index` += `scale` · `form`.
    pub(crate) fn add_form_at(
        &mut self,
        index: usize,
        form: &AffineForm,
        scale: f64,
    ) -> Result<(), PolyaError> {
        self.check_index(index)?;
        if form.lin.len() != self.nvar {
            return Err(PolyaError::LengthMismatch {
                expected: self.nvar,
                got: form.lin.len(),
            });
        }
        let s = self.stride();
        let row = &mut self.data[index * s..(index + 1) * s];
        for (r, &v) in row.iter_mut().zip(&form.lin) {
            *r += scale * v;
        }
        row[self.nvar] += scale * form.constant;
        Ok(())
    }

    /// Adds `value` to the coefficient of ξ_`var` in c_α.
    pub(crate) fn add_lin(
        &mut self,
        alpha: &[u32],
        var: usize,
        value: f64,
    ) -> Result<(), PolyaError> {
        let i = self.index_of(alpha)?;
        self.add_lin_at(i, var, value)
    }

    /// Adds `value` to the coefficient of ξ_`var` in coefficient `index`.
    pub(crate) fn add_lin_at(
        &mut self,
        index: usize,
        var: usize,
        value: f64,
    ) -> Result<(), PolyaError> {
        self.check_index(index)?;
        if var >= self.nvar {
            return Err(PolyaError::IndexOutOfRange {
                index: var,
                len: self.nvar,
            });
        }
        let s = self.stride();
        self.data[index * s + var] += value;
        Ok(())
    }

    /// Adds `value` to the constant of c_α.
    pub(crate) fn add_constant(&mut self, alpha: &[u32], value: f64) -> Result<(), PolyaError> {
        let i = self.index_of(alpha)?;
        self.add_constant_at(i, value)
    }

    /// Adds `value` to the constant of coefficient `index`.
    pub(crate) fn add_constant_at(&mut self, index: usize, value: f64) -> Result<(), PolyaError> {
        self.check_index(index)?;
        let s = self.stride();
        self.data[index * s + self.nvar] += value;
        Ok(())
    }

    /// Scalar coefficients c_α(ξ) obtained by plugging `xi` in (canonical order).
    pub(crate) fn substitute(&self, xi: &[f64]) -> Result<Vec<f64>, PolyaError> {
        if xi.len() != self.nvar {
            return Err(PolyaError::LengthMismatch {
                expected: self.nvar,
                got: xi.len(),
            });
        }
        Ok(self
            .data
            .chunks_exact(self.stride())
            .map(|c| dot(&c[..self.nvar], xi) + c[self.nvar])
            .collect())
    }

    /// p(θ; ξ).
    #[cfg(test)]
    pub(crate) fn evaluate(&self, theta: &[f64], xi: &[f64]) -> Result<f64, PolyaError> {
        if theta.len() != self.ntheta {
            return Err(PolyaError::LengthMismatch {
                expected: self.ntheta,
                got: theta.len(),
            });
        }
        let c = self.substitute(xi)?;
        let monos = super::monomials::monomials(self.ntheta, self.degree);
        Ok(evaluate_scalar(&monos, &c, theta))
    }

    /// True if every stored value is exactly zero.
    pub(crate) fn is_zero(&self) -> bool {
        self.data.iter().all(|&v| v == 0.0)
    }
}

/// Σ_α c_α θ^α for scalar coefficients `c` of the monomials `monos` (same order; θ of the
/// monomials' length, otherwise NaN).
pub(crate) fn evaluate_scalar(monos: &[Vec<u32>], c: &[f64], theta: &[f64]) -> f64 {
    monos
        .iter()
        .zip(c)
        .map(|(a, &ci)| ci * evaluate_monomial(a, theta).unwrap_or(f64::NAN))
        .sum()
}

/// Polynomial in θ of mixed degree ≤ `max_degree` with affine-form coefficients, e.g.
/// `w + A(θ) z + B(θ) u(θ)` with terms of degree 0, 1 and d + 1.
///
/// Terms are accumulated into one dense [`HomogeneousPoly`] per degree (created on first use),
/// so adding a term costs one index computation plus the addition itself.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct AffinePoly {
    ntheta: usize,
    nvar: usize,
    parts: Vec<Option<HomogeneousPoly>>,
}

impl AffinePoly {
    /// Empty polynomial in `ntheta ≥ 1` variables, terms of degree at most `max_degree`.
    pub(crate) fn new(ntheta: usize, nvar: usize, max_degree: u32) -> Result<Self, PolyaError> {
        if ntheta == 0 {
            return Err(PolyaError::NoTheta);
        }
        let n_parts = usize::try_from(max_degree)
            .ok()
            .and_then(|d| d.checked_add(1))
            .ok_or(PolyaError::TooLarge)?;
        Ok(Self {
            ntheta,
            nvar,
            parts: vec![None; n_parts],
        })
    }

    /// Largest degree a term may have.
    pub(crate) fn max_degree(&self) -> u32 {
        // parts.len() = max_degree + 1 came from a u32.
        (self.parts.len() - 1) as u32
    }

    /// Highest degree with a non-zero coefficient; `None` for the zero polynomial.
    #[cfg(test)]
    pub(crate) fn degree(&self) -> Option<u32> {
        self.parts
            .iter()
            .rposition(|p| p.as_ref().is_some_and(|h| !h.is_zero()))
            .map(|d| d as u32)
    }

    fn part_mut(&mut self, alpha: &[u32]) -> Result<&mut HomogeneousPoly, PolyaError> {
        if alpha.len() != self.ntheta {
            return Err(PolyaError::LengthMismatch {
                expected: self.ntheta,
                got: alpha.len(),
            });
        }
        let deg: u64 = alpha.iter().map(|&a| u64::from(a)).sum();
        if deg > u64::from(self.max_degree()) {
            return Err(PolyaError::DegreeMismatch {
                expected: self.max_degree(),
                got: deg,
            });
        }
        let d = deg as u32;
        let slot = &mut self.parts[d as usize];
        if slot.is_none() {
            *slot = Some(HomogeneousPoly::zero(self.ntheta, d, self.nvar)?);
        }
        // The slot was filled just above.
        slot.as_mut().ok_or(PolyaError::TooLarge)
    }

    /// Coefficient of θ^α += `scale` · `form` (|α| ≤ max_degree).
    #[cfg(test)]
    pub(crate) fn add_term(
        &mut self,
        alpha: &[u32],
        form: &AffineForm,
        scale: f64,
    ) -> Result<(), PolyaError> {
        self.part_mut(alpha)?.add_term(alpha, form, scale)
    }

    /// Adds `value` to the coefficient of ξ_`var` in the coefficient of θ^α.
    pub(crate) fn add_lin(
        &mut self,
        alpha: &[u32],
        var: usize,
        value: f64,
    ) -> Result<(), PolyaError> {
        self.part_mut(alpha)?.add_lin(alpha, var, value)
    }

    /// Adds `value` to the constant of the coefficient of θ^α.
    pub(crate) fn add_constant(&mut self, alpha: &[u32], value: f64) -> Result<(), PolyaError> {
        self.part_mut(alpha)?.add_constant(alpha, value)
    }

    /// p(θ; ξ) evaluated term by term (no homogenisation).
    #[cfg(test)]
    pub(crate) fn evaluate(&self, theta: &[f64], xi: &[f64]) -> Result<f64, PolyaError> {
        let mut acc = 0.0;
        for h in self.parts.iter().flatten() {
            acc += h.evaluate(theta, xi)?;
        }
        Ok(acc)
    }

    /// The homogeneous polynomial of degree `target` equal to p on the simplex: every part of
    /// degree k is multiplied by (Σθ)^(target − k), with exact integer multinomial weights.
    ///
    /// Fails if a non-zero part has degree above `target`.
    pub(crate) fn homogenize(&self, target: u32) -> Result<HomogeneousPoly, PolyaError> {
        let mut out = HomogeneousPoly::zero(self.ntheta, target, self.nvar)?;
        for (k, part) in self.parts.iter().enumerate() {
            let Some(h) = part else { continue };
            let k = k as u32;
            if k > target {
                if h.is_zero() {
                    continue;
                }
                return Err(PolyaError::DegreeAboveTarget { degree: k, target });
            }
            let op = PolyaOperator::new(self.ntheta, k, target - k)?;
            op.accumulate_flat(h, &mut out.data)?;
        }
        Ok(out)
    }
}
