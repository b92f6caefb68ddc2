//! Exact multiparametric LP by complement-based region exploration.
//!
//! Given `min c'z + d'x s.t. G z <= w + S x` over a bounded parameter polytope,
//! [`solve`] returns critical regions `{x : A x <= b}` with optimiser
//! `z = K x + k` and value `value_a'x + value_b`, plus the feasible parameter set.
//!
//! How degeneracy is handled (see `docs/formulation.md`):
//! * every region comes from an *optimal basis* of the exact simplex; since the
//!   dual feasible set does not depend on `x`, the law of a basis is optimal on
//!   the whole polyhedron where it is primal feasible (correct by construction);
//! * bases are found at *generic* points (the Chebyshev centre of an unexplored
//!   piece moved by a seeded pseudo-random offset), so their regions are
//!   full-dimensional; rows that vanish identically (structural primal
//!   degeneracy) impose nothing and are dropped;
//! * exploration splits the parameter set recursively: an unexplored convex
//!   piece is intersected with the region found inside it and its complement is
//!   split along the region's facets, so coverage has no holes (pieces whose
//!   inscribed ball is below `min_radius` are dropped as lower-dimensional);
//! * infeasible points give a Farkas ray, i.e. a valid inequality of the feasible
//!   set, which cuts the infeasible part away; those cuts describe the feasible set;
//! * under dual degeneracy several optimal bases exist; regions may then overlap,
//!   always with equal value. Tie rule: the first region in output order wins.
//! * after the fact, [`certify`] checks every region on its whole polytope: the law
//!   primal feasible at each vertex and dual feasible multipliers on its active rows
//!   (LP duality), independently of the basis and of the exploration's geometry;
//! * large problems (at least [`MplpOptions::parallel_min_rows`] rows) are explored in
//!   a fixed grid of parts in parallel and merged by basis; the grid does not depend
//!   on the thread count, so neither does the solution.
//!
//! # Examples
//!
//! `min_z z  s.t.  z ≥ x, z ≥ −x` over `x ∈ [−1, 1]`, i.e. `z*(x) = |x|`: two critical
//! regions, `x ≤ 0` with `z = −x` and `x ≥ 0` with `z = x`. In the form
//! `G z <= w + S x` the rows are `−z <= −x` and `−z <= x`.
//!
//! ```
//! use mpc_compile::mplp::{solve, Mplp, MplpOptions};
//!
//! let problem = Mplp {
//!     c: vec![1.0],
//!     d: vec![],
//!     g: vec![vec![-1.0], vec![-1.0]],
//!     w: vec![0.0, 0.0],
//!     s: vec![vec![-1.0], vec![1.0]],
//!     aeq: vec![],
//!     beq: vec![],
//!     seq: vec![],
//!     a_th: vec![vec![1.0], vec![-1.0]], // x <= 1, −x <= 1
//!     b_th: vec![1.0, 1.0],
//! };
//! let sol = solve(&problem, &MplpOptions::default()).unwrap();
//! assert_eq!(sol.regions.len(), 2);
//! for x in [-0.75, -0.2, 0.3, 1.0] {
//!     let r = &sol.regions[sol.locate(&[x], 1e-9).expect("x is feasible")];
//!     assert!((r.optimiser(&[x])[0] - x.abs()).abs() < 1e-12);
//!     assert!((r.value(&[x]) - x.abs()).abs() < 1e-12);
//! }
//! // The feasible parameter set is the whole box.
//! assert!(sol.feasible_set.contains(&[-1.0], 1e-9) && sol.feasible_set.contains(&[1.0], 1e-9));
//! ```
//!
//! The same problem as JSON, the input format of `mpc-compile solve-mplp`:
//!
//! ```
//! use mpc_compile::mplp::{solve, Mplp, MplpError, MplpOptions};
//!
//! let json = r#"{"c": [1], "G": [[-1], [-1]], "w": [0, 0], "S": [[-1], [1]],
//!                "A_th": [[1], [-1]], "b_th": [1, 1]}"#;
//! let problem: Mplp = serde_json::from_str(json).unwrap();
//! assert_eq!((problem.nz(), problem.nx()), (1, 1));
//! assert_eq!(solve(&problem, &MplpOptions::default()).unwrap().regions.len(), 2);
//!
//! // Malformed input is an error naming the field.
//! let mut bad = problem.clone();
//! bad.w.pop();
//! match solve(&bad, &MplpOptions::default()) {
//!     Err(MplpError::Invalid { field, .. }) => assert_eq!(field, "w"),
//!     other => panic!("expected Invalid, got {:?}", other.map(|s| s.regions.len())),
//! }
//! ```

mod approximate;
mod certify;
mod coverage;
pub mod envelope;
mod explore;
mod form;
mod found;
mod options;
mod parts;
mod point;
mod problem;
mod region;
mod screening;
mod solution;
mod value;

pub(crate) use approximate::approximate_screened;
pub use approximate::{
    approximate, certify_approximation, ApproximationError, ApproximationOptions,
    ApproximationReport,
};
pub use certify::{certify, certify_screened, RegionCertificate};
pub(crate) use coverage::check_coverage_2d;
pub use coverage::CoverageCertificate;
pub(crate) use explore::{explore_cell, solve_screened_cells, solve_screened_within};
pub use explore::{solve, solve_screened};
pub use options::MplpOptions;
pub(crate) use parts::{grid_cells, CellOutcome};
pub(crate) use point::{AtPoint, PointLp};
pub use problem::Mplp;
pub use screening::{GeneratorRows, RowScreening, ScreeningError};
pub use solution::{CriticalRegion, MplpSolution, MplpStats};
pub use value::{solve_value_function, ValueFunction};

/// Errors of the mpLP solver.
#[derive(Debug, thiserror::Error)]
pub enum MplpError {
    /// Malformed input.
    #[error("{field}: {msg}")]
    Invalid {
        /// Offending field.
        field: String,
        /// What is wrong.
        msg: String,
    },
    /// The parameter set itself is empty or unbounded.
    #[error("parameter set: {0}")]
    BadParameterSet(String),
    /// The LP is infeasible for every parameter of the set.
    #[error("the problem is infeasible for every parameter in the parameter set")]
    Infeasible,
    /// The LP is unbounded below (wherever it is feasible): certified by a ray.
    #[error("the LP is unbounded below at parameter x = {x:?}: along the ray d = {ray:?} of the decision variables every row has G d <= 0 and c'd < 0")]
    Unbounded {
        /// A parameter value where the LP is feasible.
        x: Vec<f64>,
        /// The ray `d`: `G d <= 0` (equality rows: `Aeq d = 0`) and `c'd < 0`,
        /// largest entry ±1.
        ray: Vec<f64>,
    },
    /// Numerical failure of the exact simplex.
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// The solution has more regions than the exploration's budget (the region-capped
    /// exploration of an exact first stage, against an approximate one's count).
    #[error("the exploration found more than {limit} regions, its budget")]
    RegionBudget {
        /// The budget.
        limit: usize,
    },
    /// A part of the domain needed more pieces than `MplpOptions::max_pieces` (runaway
    /// fragmentation, or a partition much larger than the limit allows).
    #[error("exploration exceeded {limit} pieces")]
    PieceLimit {
        /// The limit.
        limit: usize,
    },
    /// An option outside its domain ([`MplpOptions::validate`]).
    #[error("options: {0}")]
    Options(#[from] crate::options::OptionsError),
    /// The row screening does not fit the mpLP.
    #[error("screening: {0}")]
    Screening(#[from] ScreeningError),
}
