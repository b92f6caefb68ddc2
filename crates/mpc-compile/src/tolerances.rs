//! Tolerances of the compiler, in one place.
//!
//! Naming: `<WHERE>_<WHAT>`, where names the object compared (an mpLP row, a region,
//! a polytope row, …) and what names the comparison (`ROW_ZERO`: a row counts as
//! identically zero; `REDUNDANCY`: a row counts as implied; `VERTEX_TIGHT`: a vertex
//! counts as on a row; …). Each states what it compares and why it has its value.
//! The values are part of the output: changing one changes the stored tables.

/// An affine row of the mpLP or of a critical region (rows scaled to unit largest
/// coefficient) whose decision or parameter part has a norm at most this counts as
/// identically zero: a parameter-only row, a region row that vanishes under the law
/// (structural degeneracy), a Farkas cut that excludes every parameter.
pub const MPLP_ROW_ZERO: f64 = 1e-10;

/// A row of a region or of the domain (normalised) counts as redundant when it cuts
/// off less than this: coarse enough that rows repeated by round-off go, fine enough
/// to keep the thin regions of width about 1e-6 that the exploration finds.
pub const REGION_REDUNDANCY: f64 = 1e-9;

/// Relative tolerance of "tight" in the n-D region construction's double
/// description (rows cutting less than this off the region are redundant).
pub const REGION_VERTEX_TIGHT: f64 = 1e-10;

/// A direction `d` (largest entry ±1) is a ray of an LP `min c'y s.t. G y <= h` when
/// `c'd < −this · ‖c‖₁` (and every row has `G_i d <= 0` within the simplex's primal
/// tolerance): well above round-off of an LP whose optimum is `d = 0`, far below the
/// descent of a true ray (of order one on normalised rows).
pub const LP_RAY_DESCENT: f64 = 1e-9;
