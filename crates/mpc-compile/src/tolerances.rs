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
pub(crate) const LP_RAY_DESCENT: f64 = 1e-9;

/// Default primal tolerance of the simplex ([`crate::lp::simplex::SimplexOptions`]): a row
/// counts as violated when its slack, on rows of unit norm, is below minus this.
pub(crate) const LP_PRIMAL: f64 = 1e-9;

/// Default pivot tolerance of the simplex: ratio-test entries at most this are never pivots.
pub(crate) const LP_PIVOT: f64 = 1e-9;

/// A start basis is dual feasible when no multiplier is below minus this times
/// `max(1, ‖c‖∞)` (round-off of a basis that is feasible in exact arithmetic).
pub(crate) const LP_START_DUAL: f64 = 1e-9;

/// The simplex refuses a refactorised basis whose inverse has a residual `‖G W − I‖∞`
/// above this: numerically singular, far above the round-off of a well-posed basis.
pub(crate) const LP_BASIS_RESIDUAL: f64 = 1e-6;

/// Ratios of the simplex's ratio test within this of each other are ties (broken by the
/// largest pivot or Bland's rule), and a step of at most this is degenerate.
pub(crate) const LP_RATIO_TIE: f64 = 1e-12;

/// A bounding-box row of a simplex solve binds when its multiplier exceeds this: the LP is
/// then unbounded or its optimum lies outside the box (the simplex's dual round-off lies
/// far below it).
pub(crate) const LP_BOX_BINDING: f64 = 1e-9;

/// Gap (absolute and relative) and feasibility tolerance of the reference solver
/// (clarabel), tighter than its defaults: it is the independent check of the simplex.
pub(crate) const REFERENCE_LP_TOL: f64 = 1e-10;

/// A polytope row whose normalised coefficients all lie below this is treated as
/// `0 <= b` (and the set as empty if `b` is below minus this): the rows of the
/// compiler's polytopes are built from data of order one, so only exact cancellation
/// comes this close to zero.
pub(crate) const POLYTOPE_ROW_ZERO: f64 = 1e-12;

/// Pivot floor of the brute-force vertex enumeration of the spec's sets
/// ([`crate::geometry::HPolytope::vertices`]): a subset of rows whose elimination meets a
/// pivot of magnitude at most this has no unique intersection point. Absolute, as the rows
/// have unit norm.
pub(crate) const POLYTOPE_VERTEX_PIVOT: f64 = 1e-10;

/// Redundancy removal: a row whose maximum over the set's bounding box stays below its
/// right-hand side by more than this is strictly inactive, hence implied.
pub(crate) const POLYTOPE_BOX_SLACK: f64 = 1e-7;

/// Redundancy removal: a ray from the centre hits a row when its direction has a positive
/// component along the row above this.
pub(crate) const POLYTOPE_RAY_HIT: f64 = 1e-14;

/// Brute-force vertices of the spec's sets: a candidate point satisfying every row within
/// this times `1 + |x|∞` is a vertex.
pub(crate) const POLYTOPE_VERTEX_MEMBERSHIP: f64 = 1e-9;

/// Brute-force vertices of the spec's sets: two vertices within this times `1 + |x|∞`
/// (max norm) are one (above [`POLYTOPE_VERTEX_MEMBERSHIP`]: a degenerate vertex is found
/// once per subset of its rows).
pub(crate) const POLYTOPE_VERTEX_DUPLICATE: f64 = 1e-8;

/// Affine rank of a point set: a difference vector whose component orthogonal to the basis
/// found so far has a norm at most this times the points' size adds no dimension.
pub(crate) const POLYTOPE_AFFINE_RANK: f64 = 1e-7;

// ---- The mpLP: rows, regions, value function ---------------------------------------

/// An affine row of the mpLP or of a critical region (rows scaled to unit largest
/// coefficient) whose decision or parameter part has a norm at most this counts as
/// identically zero: a parameter-only row, a region row that vanishes under the law
/// (structural degeneracy), a Farkas cut that excludes every parameter. Coarser than
/// [`POLYTOPE_ROW_ZERO`]: region rows are products `G_j K − S_j` that carry the
/// round-off of a basis inverse.
pub(crate) const MPLP_ROW_ZERO: f64 = 1e-10;

/// Default smallest radius of a region the exploration keeps, relative to the feasible
/// set's diameter ([`crate::mplp::MplpOptions::min_radius`]).
pub(crate) const MPLP_MIN_RADIUS: f64 = 1e-10;

/// Primal tolerance of the exploration's second LP at a point, when the basis found with
/// the normal tolerance does not cover a full-dimensional part of the piece (a simplex
/// tolerance in z-space can be a visible distance in x-space when a region row is nearly
/// flat in x).
pub(crate) const MPLP_RETRY_PRIMAL: f64 = 1e-13;

/// A stored cut is reused at a point only when it is violated there by more than this
/// (normalised rows): round-off, not a true violation, below it.
pub(crate) const MPLP_CUT_VIOLATION: f64 = 1e-9;

/// Interval propagation of a piece's box is widened by this, relative to the row's scale,
/// so that round-off never cuts a point of the piece.
pub(crate) const MPLP_BOX_WIDENING: f64 = 1e-9;

/// A region row under a basis's law fails everywhere when its right-hand side is below
/// minus this (a row with no parameter part), and is slack on the whole domain box when
/// its box maximum stays below the right-hand side by more than this times its norm.
pub(crate) const REGION_ROW_SLACK: f64 = 1e-7;

/// A row of a region, a piece or the domain (normalised) counts as redundant when it cuts
/// off less than this (also the polygon clipping tolerance): coarse enough that rows
/// repeated by round-off go, fine enough to keep the thin regions of width about 1e-6
/// that the exploration finds.
pub(crate) const REGION_REDUNDANCY: f64 = 1e-9;

/// Relative tolerance of "tight" in the n-D region construction's double description
/// (rows cutting less than this off the region are redundant).
pub(crate) const REGION_VERTEX_TIGHT: f64 = 1e-10;

/// Relative tolerance of equal value pieces and of a Farkas cut missing its vertex in
/// the value-function exploration.
pub(crate) const VALUE_PIECE_EQUAL: f64 = 1e-9;

/// Relative tolerance of "tight" in the value-function exploration's double description,
/// which is also the threshold of "q(v) above t_v". It must stay far below the accuracy
/// wanted of J: with 1e-9 on lpv6 (t ≈ 10), vertices within 2e-8 of a new piece were kept
/// as tight, their neighbours went unchecked, and J was missed by up to 9e-7 at some
/// points; with 1e-11 the pieces equal those of the full partition.
pub(crate) const VALUE_VERTEX_TIGHT: f64 = 1e-11;

// ---- Checks of an mpLP solution ----------------------------------------------------

/// Tolerance of the command-line `--certify` (relative): the accuracy asked of the LP
/// optimum; a region certificate passes when its primal violation, dual residual and
/// value mismatch are below it.
pub const CERTIFY_ACCEPT: f64 = 1e-7;

/// A row is active along a region's law when its residual is below this at every vertex
/// (relative to the row's scale): an affine function zero at the vertices of a
/// full-dimensional polytope is zero on it.
pub(crate) const CERTIFY_ROW_ACTIVE: f64 = 1e-9;

/// Relative slack by which every generator of a screened group must hold at every vertex
/// for the group's rows to be skipped by the certificate (far above
/// [`CERTIFY_ROW_ACTIVE`]).
pub(crate) const CERTIFY_GROUP_SKIP: f64 = 1e-6;

/// Pivot floor of the certificate's brute-force region vertices (absolute, unit-norm region
/// rows): finer than [`POLYTOPE_VERTEX_PIVOT`] so that the vertices of thin regions are
/// still checked.
pub(crate) const CERTIFY_VERTEX_PIVOT: f64 = 1e-12;

/// Relative tolerance of "tight" in the certificate's double description of a region
/// (used when there are too many row subsets for brute force).
pub(crate) const CERTIFY_VERTEX_TIGHT: f64 = 1e-12;

/// The certificate's brute-force region vertices: an intersection point within this times
/// `max(1, |x|∞)` of every row is a vertex.
pub(crate) const CERTIFY_VERTEX_MEMBERSHIP: f64 = 1e-9;

/// Resolution of the coverage check (relative to the feasible set's diameter):
/// 10⁴ × the smallest region radius the exploration keeps, 10 × the runtime's region
/// tolerance on the UR5 tables (diameter about 70).
pub(crate) const COVERAGE_RESOLUTION: f64 = 1e-6;

/// Region membership tolerance of the coverage check (a distance): the table's
/// ([`TABLE_REGION_MEMBERSHIP`]), so that "covered" means "the runtime finds a region".
pub const COVERAGE_REGION_MEMBERSHIP: f64 = 1e-7;

/// Coverage check: two region rows whose 2-D determinant is below this are parallel (no
/// corner).
pub(crate) const COVERAGE_PARALLEL_ROWS: f64 = 1e-12;

/// Coverage check: a corner lies on (or inside) a row within this times `1 + |x|∞`.
pub(crate) const COVERAGE_CORNER_TIGHT: f64 = 1e-9;

/// Coverage check: an edge shorter than this times `1 + |x|∞` is a point.
pub(crate) const COVERAGE_EDGE_LENGTH: f64 = 1e-12;

/// Gaps between covered intervals shorter than this fraction of the coverage resolution
/// are round-off, not holes.
pub(crate) const COVERAGE_GAP_ROUND_OFF: f64 = 1e-3;

/// Relative flatness below which two lifted triangles of the approximate first stage
/// count as coplanar (no flip).
pub(crate) const APPROXIMATE_FLIP_COPLANAR: f64 = 1e-10;

/// Approximate first stage: vertices of the feasible polygon closer than this × its diameter
/// are one vertex (support LPs in different directions that meet the same vertex return it
/// up to round-off).
pub(crate) const APPROXIMATE_DUPLICATE_VERTEX: f64 = 1e-9;

/// Approximate first stage: an edge flip is made only when the quadrilateral is convex by at
/// least this sine at both ends of the new edge. A flip of a quad that is convex by round-off
/// only (three of its vertices collinear) creates a triangle of zero area, whose excess LP then
/// measures the chord between its end vertices at its middle vertex: a gap no new sample can
/// remove, so the refinement stalls (seen with the UR5 fast CASE 2 table, whose samples near
/// the origin and at the far vertex of the feasible polygon are collinear).
pub(crate) const APPROXIMATE_FLIP_MIN_SINE: f64 = 1e-9;

/// Smallest positive `[approximation] tolerance_rel`: the relative accuracy of the LP values
/// the refinement and its certificate compare (below it a triangle can fail with a gap of 0).
pub(crate) const APPROXIMATION_MIN_REL: f64 = 1e-9;

/// Largest row violation (scaled as by the certificate) of a triangle's law extended to a
/// neighbour's vertex for the two to be merged into one region: the vertex solutions' own
/// round-off, far below [`CERTIFY_ACCEPT`].
pub(crate) const APPROXIMATE_LAW_EXTENSION: f64 = 1e-9;

/// Approximate first stage, feasible polygon by support LPs: a support point beyond an edge
/// by more than this times the polygon's diameter is a new vertex.
pub(crate) const APPROXIMATE_POLYGON_GROWTH: f64 = 1e-9;

/// Approximate first stage: a point is in a triangle when no barycentric coordinate is
/// below minus this.
pub(crate) const APPROXIMATE_BARYCENTRIC_INSIDE: f64 = 1e-12;

/// Approximate first stage: a new point whose barycentric coordinate is below this lies on
/// that edge (the edge is split instead of the triangle).
pub(crate) const APPROXIMATE_ON_EDGE: f64 = 1e-9;

/// Approximate first stage: a polygon vertex infeasible by round-off is moved this fraction
/// of the way to the centroid.
pub(crate) const APPROXIMATE_VERTEX_PULL: f64 = 1e-9;

/// Approximate first stage: slack, relative to `1 + max |J|`, of a triangle's excess for
/// the two solvers' round-off (both report optima to about 1e-9).
pub(crate) const APPROXIMATE_SOLVER_SLACK: f64 = 1e-7;

/// Approximate first stage: two region rows whose 2-D determinant is at most this are
/// parallel (no vertex).
pub(crate) const APPROXIMATE_PARALLEL_ROWS: f64 = 1e-14;

/// Merging of triangles: the rows within this of active (scaled residual above minus this)
/// at a vertex's sample decision start the law fit (they hold its optimality certificate).
pub(crate) const APPROXIMATE_ROW_START: f64 = 1e-7;

// ---- Pólya relaxation --------------------------------------------------------------------

/// Default `zero_tol` of the Pólya rows' reduction ([`crate::polya::ReduceOptions`]).
pub(crate) const POLYA_ROW_ZERO: f64 = 1e-14;

/// Default `merge_tol` of the Pólya rows' reduction: normalised duplicates.
pub(crate) const POLYA_ROW_MERGE: f64 = 1e-12;

/// Default `hash_grid` of the Pólya rows' reduction (≫ [`POLYA_ROW_MERGE`]).
pub(crate) const POLYA_HASH_GRID: f64 = 1e-9;

// ---- Terminal ingredients -------------------------------------------------------------

/// Relative slack below which a new row counts as implied by the current set in the
/// terminal set recursions (the sets are invariant or contractive up to this slack,
/// relative to 1 + |rhs|).
pub(crate) const TERMINAL_ROW_IMPLIED: f64 = 1e-9;

/// Relative change of the Riccati iterate at which the local gain's iteration has converged.
pub(crate) const TERMINAL_RICCATI_CONVERGED: f64 = 1e-13;

// ---- The dynamic program ------------------------------------------------------------

/// A row of the spec's state set Z (normalised) counts as implied when it cuts off less than
/// this before the stages intersect Z with their feasible sets: the value of
/// [`REGION_REDUNDANCY`], as Z's rows meet the same regions; a part build (`run-part`) must
/// reduce Z exactly as the whole build does to compute the same stages.
pub(crate) const DP_STATE_SET_REDUNDANCY: f64 = 1e-9;

/// The stage report takes the optimiser at the Chebyshev centre of a stage's feasible set
/// from the first region whose rows the centre satisfies within this (normalised rows, the
/// value of [`TABLE_REGION_MEMBERSHIP`]): the centre lies inside the set, so only round-off
/// on a shared facet decides, and either region's optimiser is one of the stage LP.
pub(crate) const DP_CENTRE_REGION_MEMBERSHIP: f64 = 1e-7;

/// Powers–Reznick diagnostic of a stage report: a polynomial whose grid estimate of its
/// minimum on Θ is at most this times `1 + its largest coefficient` counts as tight (zero
/// somewhere on Θ within round-off) and gets no degree bound, which would be infinite.
pub(crate) const DP_POLYA_TIGHT: f64 = 1e-9;

/// The rounding certificate multiplies the law's error terms of its input bound by this
/// (0.1 % above their sum): room for the `f64` round-off of computing the bound itself,
/// whose terms are sums of magnitudes of relative size 2⁻²⁴.
pub(crate) const DP_ROUNDING_MARGIN: f64 = 1.001;

// ---- The stored table ---------------------------------------------------------------

/// Membership tolerance stored in the table (distance in ẑ units; region rows have unit
/// 2-norm). Larger than the slivers dropped by the exploration.
pub const TABLE_REGION_MEMBERSHIP: f64 = 1e-7;

/// Pivot floor of the table writer's left inverse: the Gram matrix `VᵀV` of a piece's
/// vertices (entries of order one, as the vertices lie on the unit simplex) is singular
/// for it when a pivot's magnitude is at most this; the writer's own check
/// `‖L V − I‖_max <= 1e-10` decides in every other case.
pub(crate) const TABLE_GRAM_PIVOT: f64 = 1e-14;

/// The table writer refuses a piece whose left inverse has `‖L V − I‖_max` above this
/// ([`TABLE_LEFT_INVERSE`] is the reader's, coarser, check).
pub(crate) const TABLE_LEFT_INVERSE_WRITE: f64 = 1e-10;

/// Default relative safety margin of the point-location tree's splits
/// ([`crate::table::tree`]): far above the rounding of a row evaluation (about 1e-13).
pub(crate) const TABLE_TREE_MARGIN: f64 = 1e-7;

/// [`TABLE_TREE_MARGIN`] of an `f32` table: the runtime's `f32` dot products of a plane or a
/// region row with ẑ err by about `nz · 2⁻²⁴ · (1 + |ẑ|)` (a few 1e-7 relative), so the
/// margin is a hundred times that.
pub(crate) const TABLE_TREE_MARGIN_F32: f64 = 1e-5;

/// Membership tolerance stored in an `f32` table (distance in ẑ units, rows of unit 2-norm):
/// above the `f32` round-off of `H_i ẑ − k_i` for |ẑ| up to about 10 (a few 1e-6), so that a
/// point of a region is found in it by the `f32` evaluation.
pub(crate) const TABLE_REGION_MEMBERSHIP_F32: f64 = 1e-5;

/// A region row counts as active at a vertex when its residual there is at most this (rows
/// of unit norm; the vertices are computed from the rows, so their residual is round-off).
/// Also the pivot floor of the vertex's system of active rows, and the least norm of a
/// sum of unit normals that gives a cap direction ([`crate::dp::caps`]).
pub(crate) const TABLE_CAP_ACTIVE_ROW: f64 = 1e-9;

/// A vertex of an `f32` table's region gets a cap ([`crate::dp::caps`]) when a unit slop on
/// its active rows moves it by more than this (∞-norm; a right angle in two dimensions
/// moves it by one, a 60° one by 1.7): below that the enlarged tip stays within twice the
/// slop.
pub(crate) const TABLE_CAP_AMPLIFICATION: f64 = 8.0;

/// Scheduling tolerance stored in an `f32` table
/// (`mpc_runtime::format::MIN_SCHEDULING_TOLERANCE_F32`): λ = L θ in `f32` errs by a few 1e-8.
pub(crate) const TABLE_SCHEDULING_F32: f64 = 1e-6;

/// `mpc-compile check`: a stored region row counts as of unit 2-norm when its norm is
/// within this of one (rows are normalised in double precision when written).
pub(crate) const TABLE_ROW_UNIT_NORM: f64 = 1e-9;

/// [`TABLE_ROW_UNIT_NORM`] of an `f32` table: each of the nz entries is rounded by up to
/// 2⁻²⁴ relative, so the norm of a unit row lies within a few 1e-7 of one.
pub(crate) const TABLE_ROW_UNIT_NORM_F32: f64 = 1e-6;

// ---- Tools on tables ----------------------------------------------------------------

/// `diff-tables`: a pivot of the pull-back `A(θ) z = ẑ − f(θ)` at most this times the
/// largest entry of `A(θ)` makes the sample's pull-back singular (the sample is skipped).
pub(crate) const DIFF_PULL_BACK_PIVOT: f64 = 1e-12;

/// `check`: default largest accepted region tolerance of a table.
pub(crate) const CHECK_MAX_REGION_TOLERANCE: f64 = 1e-6;

/// `check`: a sampled direction leaves a region through a row when its component along
/// the row exceeds this.
pub(crate) const CHECK_RAY_HIT: f64 = 1e-15;

/// `check`: a neighbour's value above a region's own by more than this, relative to
/// `1 + |J|`, breaks the convexity of the value function.
pub(crate) const CHECK_VALUE_CONVEX: f64 = 1e-7;

/// `plot`: a clipped region whose area is at most this fraction of the squared diagonal of
/// its own bounding box is not drawn (a lower-dimensional slice).
pub(crate) const PLOT_MIN_AREA: f64 = 1e-12;

/// `plot --theta`: the entries must sum to one within this.
pub(crate) const PLOT_SIMPLEX_SUM: f64 = 1e-9;

/// `verify`: largest accepted gap between the table's value and the implicit LP's.
pub const VERIFY_VALUE_GAP: f64 = 1e-6;

/// `check`: a piece's vertices on the unit simplex and its left inverse `‖L V − I‖_max` within
/// this (the writer refuses [`TABLE_LEFT_INVERSE_WRITE`] and computes faces
/// exactly).
pub(crate) const TABLE_LEFT_INVERSE: f64 = 1e-9;

/// `verify`: largest accepted difference between the input the runtime applies and the law
/// evaluated at the spec's λ and monomials, relative to `1 + |u|` (both evaluate the same
/// sums in a different order, so they agree to round-off).
pub const VERIFY_INPUT_MISMATCH: f64 = 1e-9;

/// `verify` and the closed loop: constraint violation accepted (absolute, in the units
/// of the spec rows).
pub const VERIFY_VIOLATION: f64 = 1e-6;

/// A completed closed-loop run violates the lower bound when
/// `J_ctrl < J_opt − CLOSED_LOOP_LOWER_BOUND · (1 + J_opt)`.
pub(crate) const CLOSED_LOOP_LOWER_BOUND: f64 = 1e-6;

/// Closed-loop runs whose optimal cost is at most this are left out of relative gaps.
pub(crate) const CLOSED_LOOP_ZERO_COST: f64 = 1e-9;
