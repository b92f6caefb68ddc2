//! Why a build stops: every error of the dynamic program, its limits and its work directory.

use super::CheckpointError;
use crate::mplp::{self, MplpError};
use crate::polya::PolyaError;

/// Errors of the dynamic program.
#[derive(Debug, thiserror::Error)]
pub enum CompileError {
    /// An option outside its domain ([`CompileOptions::validate`](super::CompileOptions::validate)).
    #[error("options: {0}")]
    Options(#[from] crate::options::OptionsError),
    /// The rounding certificate of an `f32` table could not be computed.
    #[error("f32 table: the rounding certificate: {0}; no table written")]
    Rounding(#[source] super::rounding::RoundingError),
    /// The vertex caps of an `f32` table could not be computed.
    #[error("f32 table: the rounding certificate: {0}; no table written")]
    Caps(#[source] super::caps::CapsError),
    /// The certified rounding violation of an `f32` table exceeds the spec's limit.
    #[error(
        "f32 table: piece {piece}: rounding to f32 may violate the input or successor \
         constraints by {violation:.3e} (certified), above [table] max_rounding_violation = \
         {limit:e}; raise the limit, or store the table in f64; no table written"
    )]
    RoundingViolation {
        /// Piece whose bound is exceeded.
        piece: usize,
        /// Its certified violation.
        violation: f64,
        /// The spec's limit.
        limit: f64,
    },
    /// Pólya construction failed (sizes).
    #[error("stage {stage}: Pólya relaxation: {source}")]
    Polya {
        /// Stage index.
        stage: usize,
        /// Cause.
        source: PolyaError,
    },
    /// A stage mpLP is infeasible everywhere: the problem has an empty feasible set.
    #[error("stage {stage}: the problem is infeasible: no state in the stage's parameter set admits a feasible input sequence (empty feasible set)")]
    EmptyFeasibleSet {
        /// Stage index.
        stage: usize,
    },
    /// mpLP failure.
    #[error("stage {stage}: mpLP: {source}")]
    Mplp {
        /// Stage index.
        stage: usize,
        /// Cause.
        source: MplpError,
    },
    /// The envelope of a stage (nz ≥ 3) failed.
    #[error("stage {stage}, piece {piece}: approximate value function: {source}")]
    Envelope {
        /// Stage index (0 = first stage).
        stage: usize,
        /// Scheduling piece.
        piece: usize,
        /// Cause.
        source: mplp::envelope::EnvelopeError,
    },
    /// An intermediate stage's envelope reached its budget before the tolerance.
    #[error(
        "stage {stage}, piece {piece}: approximation.max_stage_pieces = {max_pieces} reached \
         before the tolerance{stalled}: the {simplices} simplices certify J̃ − J <= {bound_abs:.3e} \
         (tolerance_abs = {tolerance_abs:e}, tolerance_rel = {tolerance_rel:e}); raise \
         max_stage_pieces or the tolerances, or accept this bound (build --accept-bound); no \
         table written"
    )]
    StageApproximationBudget {
        /// Stage index.
        stage: usize,
        /// Scheduling piece.
        piece: usize,
        /// The budget.
        max_pieces: usize,
        /// Simplices reached.
        simplices: usize,
        /// " (stalled)" when the refinement stalled instead.
        stalled: &'static str,
        /// Certified bound reached.
        bound_abs: f64,
        /// Requested absolute tolerance.
        tolerance_abs: f64,
        /// Requested relative tolerance.
        tolerance_rel: f64,
    },
    /// An intermediate stage's envelope failed its independent check (`--certify`).
    #[error(
        "stage {stage}, piece {piece}: certificate: {failures} of {simplices} simplices of the \
         approximate value function are not within the tolerance when solved again by the \
         reference solver (largest excess {max_excess:.3e}); no table written"
    )]
    StageCertificate {
        /// Stage index.
        stage: usize,
        /// Scheduling piece.
        piece: usize,
        /// Simplices failing.
        failures: usize,
        /// Simplices checked.
        simplices: usize,
        /// Largest excess found.
        max_excess: f64,
    },
    /// An intermediate stage's certified excess, solved again (`--certify`), is above the
    /// bound e_j the table would store.
    #[error(
        "stage {stage}, piece {piece}: certificate: the approximate value function exceeds the \
         stage's value by up to {certified:.6e} when solved again by the reference solver, above \
         its bound e_{stage} = {bound:.6e} (solvers' slack {slack:.1e}); no table written"
    )]
    StageBoundNotCertified {
        /// Stage index.
        stage: usize,
        /// Scheduling piece.
        piece: usize,
        /// The stage's bound (`bound_abs`, the table's e_j).
        bound: f64,
        /// The certified excess.
        certified: f64,
        /// The solvers' slack allowed.
        slack: f64,
    },
    /// The approximate first stage failed.
    #[error("piece {piece}: approximate first stage: {source}")]
    Approximation {
        /// Scheduling piece.
        piece: usize,
        /// Cause.
        source: mplp::ApproximationError,
    },
    /// The region budget was reached before the tolerance.
    #[error(
        "piece {piece}: approximation.max_regions = {max_regions} reached before the tolerance: \
         the {regions} regions certify a gap of at most {bound_abs:.3e} (absolute; \
         tolerance_abs = {tolerance_abs:e}, tolerance_rel = {tolerance_rel:e}); raise max_regions \
         or the tolerances, or accept this bound (build --accept-bound); no table written"
    )]
    ApproximationBudget {
        /// Scheduling piece.
        piece: usize,
        /// The budget.
        max_regions: usize,
        /// Regions reached.
        regions: usize,
        /// Certified absolute bound reached.
        bound_abs: f64,
        /// Requested absolute tolerance.
        tolerance_abs: f64,
        /// Requested relative tolerance.
        tolerance_rel: f64,
    },
    /// The refinement stalled before the tolerance and the budget.
    #[error(
        "piece {piece}: the approximation stalled at {triangles} triangles before the \
         tolerance: the worst points of the failing triangles lie on existing samples, whose LP \
         values are not accurate to the tolerance; the result certifies a gap of at most \
         {bound_abs:.3e} (absolute; tolerance_abs = {tolerance_abs:e}, tolerance_rel = \
         {tolerance_rel:e}); raise the tolerances or accept this bound (build --accept-bound); \
         no table written"
    )]
    ApproximationStalled {
        /// Scheduling piece.
        piece: usize,
        /// Triangles reached.
        triangles: usize,
        /// Certified absolute bound reached.
        bound_abs: f64,
        /// Requested absolute tolerance.
        tolerance_abs: f64,
        /// Requested relative tolerance.
        tolerance_rel: f64,
    },
    /// Terminal cost with too many 1-norm pieces.
    #[error("cost.P has {0} nonzero rows; the 1-norm terminal cost is limited to 12 rows (4096 affine pieces)")]
    TerminalTooLarge(usize),
    /// Exploration box could not be computed.
    #[error("could not compute the exploration box of ẑ: the state set is empty or unbounded")]
    ExplorationBox,
    /// A checkpoint cannot be written.
    #[error("{0}")]
    Checkpoint(CheckpointError),
    /// A unit `merge` or `run-part` needs has no valid checkpoint.
    #[error(
        "stage {stage} piece {piece}: no valid checkpoint ({reason}); run \
         `mpc-compile run-part SPEC --work-dir DIR --stage {stage} --part {part}` first"
    )]
    MissingUnit {
        /// Stage index.
        stage: usize,
        /// Scheduling piece.
        piece: usize,
        /// Part of the stage (`plan`'s "part").
        part: usize,
        /// Missing, or why the file was not trusted.
        reason: String,
    },
    /// `run-part` was asked for a unit the plan does not have.
    #[error(
        "no unit stage {stage} part {part}: stages are 0 … {last_stage} (horizon {horizon}), \
         parts 0 … {last_part} ({pieces} scheduling pieces); see `mpc-compile plan`"
    )]
    NoSuchUnit {
        /// Stage asked for.
        stage: usize,
        /// Part asked for.
        part: usize,
        /// Horizon N.
        horizon: usize,
        /// Last stage (N − 1).
        last_stage: usize,
        /// Scheduling pieces.
        pieces: usize,
        /// Last part.
        last_part: usize,
    },
    /// A stage LP would be too large to hold in memory.
    #[error(
        "stage {stage}: the stage LP would have {rows} Pólya rows before reduction \
         ({polys} robust successor constraints: {pieces} cost-to-go pieces and the rows of the next feasible set), \
         above the limit of {limit} (about 1 GB of memory per million rows); lower \
         problem.polya_degree or problem.horizon, or raise the limit (build --max-stage-rows)"
    )]
    TooManyRows {
        /// Stage index.
        stage: usize,
        /// Rows the stage would generate.
        rows: usize,
        /// Robust constraints of the cost-to-go and successor set.
        polys: usize,
        /// Affine pieces of the next stage's cost-to-go.
        pieces: usize,
        /// The limit in force.
        limit: usize,
    },
    /// A stage LP would take more memory than allowed.
    #[error(
        "stage {stage}: the stage LP would take about {gb:.1} GB ({rows} Pólya rows of {columns} columns, \
         twice: the rows and the mpLP), above the limit of {limit_gb} GB; the columns grow with \
         nθ (system.A) and problem.input_degree, the rows also with problem.polya_degree; \
         lower them, or raise the limit (build --max-memory)",
        gb = *bytes as f64 / 1e9,
        limit_gb = *limit as f64 / 1e9
    )]
    TooMuchMemory {
        /// Stage index.
        stage: usize,
        /// Pólya rows before reduction.
        rows: usize,
        /// Columns of every row.
        columns: usize,
        /// Estimated bytes.
        bytes: u64,
        /// The limit in force (bytes).
        limit: u64,
    },
    /// One LP solve of a stage would be too much work.
    #[error(
        "stage {stage}: one LP of the stage would take about {work:.1e} operations ({rows} Pólya rows \
         × {columns}² columns), above the limit of {limit:e}; the columns grow with nθ (system.A) \
         and problem.input_degree, the rows also with problem.polya_degree; lower them, or raise \
         the limit (build --max-work)"
    )]
    TooMuchWork {
        /// Stage index.
        stage: usize,
        /// Pólya rows before reduction.
        rows: usize,
        /// Columns of every row.
        columns: usize,
        /// rows × columns².
        work: f64,
        /// The limit in force.
        limit: f64,
    },
    /// The parameter box of the mpLP has too many corners.
    #[error(
        "nz = {nz} states (system.A[0]): the mpLP's region geometry starts from the 2^{nz} = {corners} \
         corners of the parameter box (about {gb:.1} GB), above the limit of {limit} corners; \
         reduce the state dimension, or raise the limit (build --max-box-corners, at most \
         16 GiB of corners)",
        gb = *bytes as f64 / 1e9
    )]
    TooManyBoxCorners {
        /// State dimension.
        nz: usize,
        /// 2^nz.
        corners: u64,
        /// Estimated bytes of the corner list.
        bytes: u64,
        /// The limit in force (the flag's, or the 16 GiB ceiling's when lower).
        limit: u64,
    },
}
