//! Pólya relaxation of "for all θ in the unit simplex" constraints.
//!
//! Θ = {θ ∈ R^nθ : θ ≥ 0, Σθ = 1}. A robust row is a polynomial p(θ) whose coefficients are
//! affine forms in ξ (decision variables and mpLP parameter). The requirement p(θ) ≥ 0 on Θ is
//! replaced by the sufficient condition "every coefficient of p(θ)·(Σθ)^Np is ≥ 0" after
//! homogenising p (paper Algorithm 1, P1–P4). Each such coefficient is an affine form in ξ,
//! hence an LP row.
//!
//! * [`mod@monomials`]: exponent vectors and their canonical order (lexicographically descending;
//!   the order of coefficients, rows and per-monomial laws everywhere).
//! * [`poly`]: [`AffineForm`], [`HomogeneousPoly`], mixed-degree [`AffinePoly`] and
//!   homogenisation.
//! * [`expand`]: [`PolyaOperator`], the cached sparse integer map of the expansion.
//! * [`reduce`]: [`reduce_rows_with`], cheap duplicate / trivial-row removal (no LP).
//! * [`bound`]: Powers–Reznick bound, grid estimate of the minimum, scalar certification.
//!
//! # Examples
//!
//! p(θ) = θ1² − θ1θ2 + θ2² is positive on the simplex (its minimum is 1/4 at θ = (½, ½)), but
//! its coefficient list `[1, −1, 1]` (canonical order θ1², θ1θ2, θ2²) has a negative entry,
//! so Np = 0 does not certify it. Multiplying once by θ1 + θ2 does:
//! p·(θ1 + θ2) = θ1³ + 0·θ1²θ2 + 0·θ1θ2² + θ2³.
//!
//! ```
//! use mpc_compile::polya::{certified, monomials, PolyaOperator};
//!
//! let p = [1.0, -1.0, 1.0];
//! assert_eq!(monomials(2, 2), vec![vec![2, 0], vec![1, 1], vec![0, 2]]);
//!
//! let op = PolyaOperator::new(2, 2, 1).unwrap(); // nθ = 2, degree D = 2, Np = 1
//! assert_eq!((op.n_inputs(), op.n_outputs()), (3, 4));
//! assert_eq!(op.apply_scalar(&p).unwrap(), vec![1.0, 0.0, 0.0, 1.0]);
//!
//! assert!(!certified(&p, 2, 2, 0).unwrap());
//! assert!(certified(&p, 2, 2, 1).unwrap());
//! ```
//!
//! In the compiler the coefficients are affine forms in ξ = (decision variables, parameter)
//! and every output is one LP row `lin · ξ + constant ≥ 0`. The robust row
//! "u(θ) ≤ 1 for all θ" with u(θ) = θ1 u1 + θ2 u2 (ξ = (u1, u2)) is, after homogenising the
//! constant to 1 = θ1 + θ2, the degree-1 polynomial θ1 (1 − u1) + θ2 (1 − u2) ≥ 0:
//!
//! ```
//! use mpc_compile::polya::{AffineForm, HomogeneousPoly, PolyaOperator};
//!
//! let forms = [
//!     AffineForm { lin: vec![-1.0, 0.0], constant: 1.0 }, // coefficient of θ1
//!     AffineForm { lin: vec![0.0, -1.0], constant: 1.0 }, // coefficient of θ2
//! ];
//! let p = HomogeneousPoly::from_forms(2, 1, 2, &forms).unwrap();
//! let rows = PolyaOperator::new(2, 1, 1).unwrap().apply(&p).unwrap();
//! // Coefficients of θ1², θ1θ2, θ2² in p·(θ1 + θ2): 1 − u1, 2 − u1 − u2, 1 − u2.
//! let expect = [(vec![-1.0, 0.0], 1.0), (vec![-1.0, -1.0], 2.0), (vec![0.0, -1.0], 1.0)];
//! assert_eq!(rows.len(), 3);
//! for (row, (lin, c)) in rows.iter().zip(expect) {
//!     assert_eq!((row.lin.clone(), row.constant), (lin, c));
//! }
//! ```

pub(crate) mod bound;
pub(crate) mod expand;
pub(crate) mod monomials;
pub(crate) mod poly;
pub(crate) mod reduce;

#[cfg(test)]
mod tests;

pub use bound::certified;
pub(crate) use bound::powers_reznick_diagnostic;
pub use expand::PolyaOperator;
pub use monomials::{monomial_count, monomials};
pub(crate) use poly::AffinePoly;
pub use poly::{AffineForm, HomogeneousPoly};
pub(crate) use reduce::reduce_rows_grouped;
pub use reduce::{reduce_rows_with, ReduceOptions, ReductionStats};

/// Errors of the Pólya module (bad sizes or inputs; nothing here panics).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolyaError {
    /// An option outside its domain ([`ReduceOptions::validate`](reduce::ReduceOptions::validate)).
    #[error("options: {0}")]
    Options(#[from] crate::options::OptionsError),
    /// nθ = 0: the simplex needs at least one parameter.
    #[error("the parameter simplex needs at least one variable (ntheta = 0)")]
    NoTheta,
    /// A size (monomial count, operator, allocation) exceeds the supported limits.
    #[error("problem size exceeds the supported limits")]
    TooLarge,
    /// A vector has the wrong length.
    #[error("length mismatch: expected {expected}, got {got}")]
    LengthMismatch {
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A monomial or polynomial has the wrong degree.
    #[error("degree mismatch: expected {expected}, got {got}")]
    DegreeMismatch {
        /// Expected (or maximal) degree.
        expected: u32,
        /// Given degree.
        got: u64,
    },
    /// An index (monomial or variable) is out of range.
    #[error("index {index} out of range (length {len})")]
    IndexOutOfRange {
        /// Given index.
        index: usize,
        /// Valid range is 0..len.
        len: usize,
    },
    /// Homogenisation to a degree below a non-zero part.
    #[error("a non-zero part of degree {degree} exceeds the target degree {target}")]
    DegreeAboveTarget {
        /// Degree of the offending part.
        degree: u32,
        /// Requested degree.
        target: u32,
    },
    /// A NaN or infinite value.
    #[error("non-finite value (row {row})")]
    NonFinite {
        /// Index of the offending row (0 for a single polynomial).
        row: usize,
    },
    /// The Powers–Reznick bound needs λ > 0.
    #[error("the minimum lambda = {lambda} must be positive and finite")]
    NotPositive {
        /// The value given.
        lambda: f64,
    },
}
