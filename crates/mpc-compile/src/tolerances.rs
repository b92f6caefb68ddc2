//! Every tolerance of the compiler, in one place, each with what it compares and why it
//! has its value.
//!
//! Naming: `<WHERE>_<WHAT>`. *Where* names the object or tool the comparison is about
//! (`LP`, `MPLP` rows, critical `REGION`s, `POLYTOPE` rows, the `VALUE` function
//! exploration, the region `CERTIFY`cate, the `COVERAGE` check, the `APPROXIMATE` first
//! stage, the stored `TABLE`, `VERIFY`, `CLOSED_LOOP`); *what* names the decision:
//! `ROW_ZERO` (a row counts as identically zero), `REDUNDANCY` (a row counts as implied),
//! `VERTEX_TIGHT` (a vertex counts as on a row), `MEMBERSHIP` (a point counts as inside),
//! `ACCEPT` / `VIOLATION` / `GAP` (a check passes).
//!
//! The values are part of the output: the pipeline's ones (`LP`, `MPLP`, `REGION`,
//! `POLYTOPE`, `VALUE`, `TABLE_REGION_MEMBERSHIP`) shape the stored tables, whose bytes
//! `make check-tables` compares; the checks' ones decide what passes.
//!
//! (The simplex's own tolerances are [`crate::lp::simplex::SimplexOptions`]; the runtime's
//! are in `mpc_runtime`, which has no dependency on this crate.)

// ---- Foundations: LP and polytopes -------------------------------------------------

/// A direction `d` (largest entry ±1) is a ray of an LP `min c'y s.t. G y <= h` when
/// `c'd < −this · ‖c‖₁` (and every row has `G_i d <= 0` within the simplex's primal
/// tolerance): well above the round-off of an LP whose optimum is `d = 0`, far below the
/// descent of a true ray (of order one on normalised rows).
pub const LP_RAY_DESCENT: f64 = 1e-9;

/// A polytope row whose normalised coefficients all lie below this is treated as
/// `0 <= b` (and the set as empty if `b` is below minus this): the rows of the
/// compiler's polytopes are built from data of order one, so only exact cancellation
/// comes this close to zero.
pub const POLYTOPE_ROW_ZERO: f64 = 1e-12;

/// Pivot floor of the brute-force vertex enumeration of the spec's sets
/// ([`crate::geometry::HPolytope::vertices`]): a subset of rows whose elimination meets a
/// pivot of magnitude at most this has no unique intersection point. Absolute, as the rows
/// have unit norm.
pub const POLYTOPE_VERTEX_PIVOT: f64 = 1e-10;

// ---- The mpLP: rows, regions, value function ---------------------------------------

/// An affine row of the mpLP or of a critical region (rows scaled to unit largest
/// coefficient) whose decision or parameter part has a norm at most this counts as
/// identically zero: a parameter-only row, a region row that vanishes under the law
/// (structural degeneracy), a Farkas cut that excludes every parameter. Coarser than
/// [`POLYTOPE_ROW_ZERO`]: region rows are products `G_j K − S_j` that carry the
/// round-off of a basis inverse.
pub const MPLP_ROW_ZERO: f64 = 1e-10;

/// A row of a region, a piece or the domain (normalised) counts as redundant when it cuts
/// off less than this (also the polygon clipping tolerance): coarse enough that rows
/// repeated by round-off go, fine enough to keep the thin regions of width about 1e-6
/// that the exploration finds.
pub const REGION_REDUNDANCY: f64 = 1e-9;

/// Relative tolerance of "tight" in the n-D region construction's double description
/// (rows cutting less than this off the region are redundant).
pub const REGION_VERTEX_TIGHT: f64 = 1e-10;

/// Relative tolerance of equal value pieces and of a Farkas cut missing its vertex in
/// the value-function exploration.
pub const VALUE_PIECE_EQUAL: f64 = 1e-9;

/// Relative tolerance of "tight" in the value-function exploration's double description,
/// which is also the threshold of "q(v) above t_v". It must stay far below the accuracy
/// wanted of J: with 1e-9 on lpv6 (t ≈ 10), vertices within 2e-8 of a new piece were kept
/// as tight, their neighbours went unchecked, and J was missed by up to 9e-7 at some
/// points; with 1e-11 the pieces equal those of the full partition.
pub const VALUE_VERTEX_TIGHT: f64 = 1e-11;

// ---- Checks of an mpLP solution ----------------------------------------------------

/// Tolerance of the command-line `--certify` (relative): the accuracy asked of the LP
/// optimum; a region certificate passes when its primal violation, dual residual and
/// value mismatch are below it.
pub const CERTIFY_ACCEPT: f64 = 1e-7;

/// A row is active along a region's law when its residual is below this at every vertex
/// (relative to the row's scale): an affine function zero at the vertices of a
/// full-dimensional polytope is zero on it.
pub const CERTIFY_ROW_ACTIVE: f64 = 1e-9;

/// Relative slack by which every generator of a screened group must hold at every vertex
/// for the group's rows to be skipped by the certificate (far above
/// [`CERTIFY_ROW_ACTIVE`]).
pub const CERTIFY_GROUP_SKIP: f64 = 1e-6;

/// Pivot floor of the certificate's brute-force region vertices (absolute, unit-norm region
/// rows): finer than [`POLYTOPE_VERTEX_PIVOT`] so that the vertices of thin regions are
/// still checked.
pub const CERTIFY_VERTEX_PIVOT: f64 = 1e-12;

/// Resolution of the coverage check (relative to the feasible set's diameter):
/// 10⁴ × the smallest region radius the exploration keeps, 10 × the runtime's region
/// tolerance on the UR5 tables (diameter about 70).
pub const COVERAGE_RESOLUTION: f64 = 1e-6;

/// Region membership tolerance of the coverage check (a distance): the table's
/// ([`TABLE_REGION_MEMBERSHIP`]), so that "covered" means "the runtime finds a region".
pub const COVERAGE_REGION_MEMBERSHIP: f64 = 1e-7;

/// Gaps between covered intervals shorter than this fraction of the coverage resolution
/// are round-off, not holes.
pub const COVERAGE_GAP_ROUND_OFF: f64 = 1e-3;

/// Relative flatness below which two lifted triangles of the approximate first stage
/// count as coplanar (no flip).
pub const APPROXIMATE_FLIP_COPLANAR: f64 = 1e-10;

/// Smallest positive `[approximation] tolerance_rel`: the relative accuracy of the LP values
/// the refinement and its certificate compare (below it a triangle can fail with a gap of 0).
pub const APPROXIMATION_MIN_REL: f64 = 1e-9;

/// Largest row violation (scaled as by the certificate) of a triangle's law extended to a
/// neighbour's vertex for the two to be merged into one region: the vertex solutions' own
/// round-off, far below [`CERTIFY_ACCEPT`].
pub const APPROXIMATE_LAW_EXTENSION: f64 = 1e-9;

// ---- Terminal ingredients -------------------------------------------------------------

/// Relative slack below which a new row counts as implied by the current set in the
/// terminal set recursions (the sets are invariant or contractive up to this slack,
/// relative to 1 + |rhs|).
pub const TERMINAL_ROW_IMPLIED: f64 = 1e-9;

/// Relative change of the Riccati iterate at which the local gain's iteration has converged.
pub const TERMINAL_RICCATI_CONVERGED: f64 = 1e-13;

// ---- The stored table ---------------------------------------------------------------

/// Membership tolerance stored in the table (distance in ẑ units; region rows have unit
/// 2-norm). Larger than the slivers dropped by the exploration.
pub const TABLE_REGION_MEMBERSHIP: f64 = 1e-7;

/// Pivot floor of the table writer's left inverse: the Gram matrix `VᵀV` of a piece's
/// vertices (entries of order one, as the vertices lie on the unit simplex) is singular
/// for it when a pivot's magnitude is at most this; the writer's own check
/// `‖L V − I‖_max <= 1e-10` decides in every other case.
pub const TABLE_GRAM_PIVOT: f64 = 1e-14;

/// `mpc-compile check`: a stored region row counts as of unit 2-norm when its norm is
/// within this of one (rows are normalised in double precision when written).
pub const TABLE_ROW_UNIT_NORM: f64 = 1e-9;

// ---- Tools on tables ----------------------------------------------------------------

/// `diff-tables`: a pivot of the pull-back `A(θ) z = ẑ − f(θ)` at most this times the
/// largest entry of `A(θ)` makes the sample's pull-back singular (the sample is skipped).
pub const DIFF_PULL_BACK_PIVOT: f64 = 1e-12;

/// `verify`: largest accepted gap between the table's value and the implicit LP's.
pub const VERIFY_VALUE_GAP: f64 = 1e-6;

/// `check`: a piece's vertices on the unit simplex and its left inverse `‖L V − I‖_max` within
/// this (the writer refuses 1e-10 and computes faces exactly).
pub const TABLE_LEFT_INVERSE: f64 = 1e-9;

/// `verify`: largest accepted difference between the input the runtime applies and the law
/// evaluated at the spec's λ and monomials, relative to `1 + |u|` (both evaluate the same
/// sums in a different order, so they agree to round-off).
pub const VERIFY_INPUT_MISMATCH: f64 = 1e-9;

/// `verify` and the closed loop: constraint violation accepted (absolute, in the units
/// of the spec rows).
pub const VERIFY_VIOLATION: f64 = 1e-6;

/// A completed closed-loop run violates the lower bound when
/// `J_ctrl < J_opt − CLOSED_LOOP_LOWER_BOUND · (1 + J_opt)`.
pub const CLOSED_LOOP_LOWER_BOUND: f64 = 1e-6;

/// Closed-loop runs whose optimal cost is at most this are left out of relative gaps.
pub const CLOSED_LOOP_ZERO_COST: f64 = 1e-9;
