//! The backward dynamic program of explicit LPV-MPC (docs/formulation.md §2–3, paper eqs. 17–21).
//!
//! `J_N(z) = ‖P(z − z_ref)‖`, `X_N = Z_T`; stages `j = N−1 … 1` are mpLPs in `z`
//! with the worst case over the unknown θ (Pólya-relaxed), each returning the
//! distinct affine pieces of `J_j` and the feasible set `X_j`; the first stage is
//! the mpLP in the uncontrolled successor `ẑ` with the ε' vertex penalty, whose
//! partition and per-monomial laws form the explicit controller.
//!
//! Each (stage, scheduling piece) mpLP, and each grid cell of a split first-stage mpLP, is a
//! unit that can be checkpointed ([`checkpoint`], `build --work-dir`, `--resume`) and run as
//! a job of its own ([`jobs`]); docs/cluster.md.

pub mod checkpoint;
mod controller;
pub mod jobs;
mod stage;

use std::time::Instant;

use serde::{Deserialize, Serialize};

pub use checkpoint::{CheckpointError, CheckpointMode, Checkpoints, UnitKey};
pub use controller::controller_from_first_stage;
pub use stage::{CostToGo, PolyaRowStats, StageBuilder, StageLayout, StageLp};

use crate::geometry::HPolytope;
use crate::mplp::{self, Mplp, MplpError, MplpOptions, MplpSolution, RowScreening};
use crate::polya::PolyaError;
use crate::spec::{Norm, Problem};
use crate::table::{
    ApproximationRecord, ControllerPiece, ScheduledController, SCHEDULING_TOLERANCE,
};
use crate::tolerances::TABLE_REGION_MEMBERSHIP;

/// Errors of the dynamic program.
#[derive(Debug, thiserror::Error)]
pub enum CompileError {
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

/// Default of [`CompileOptions::max_stage_rows`]: the nz = 2 target shape needs
/// 1.2 million rows and 1.1 GB; 10 million stays within a 24 GB machine.
pub const DEFAULT_MAX_STAGE_ROWS: usize = 10_000_000;

/// Default of [`CompileOptions::max_memory`]: 8 GB, a third of a 24 GB machine; the
/// nz = 2 target shape estimates 1.03 GB (measured 1.07 GB).
pub const DEFAULT_MAX_MEMORY: u64 = 8_000_000_000;

/// Default of [`CompileOptions::max_work`]: 10¹⁰, 17 times the largest stage of the
/// nz = 2 target shape (1.19 M rows × 22², 5.8·10⁸, 31 s in all).
pub const DEFAULT_MAX_WORK: f64 = 1e10;

/// Default of [`CompileOptions::max_box_corners`]: 2^20, nz ≤ 20 (the stored specs
/// have nz ≤ 4, 16 corners).
pub const DEFAULT_MAX_BOX_CORNERS: u64 = 1 << 20;

/// Bytes of one corner of the box double description ([`crate::geometry::DoubleDescription`]):
/// the point and its packed copy (8·nz each), its tight rows and their incidence lists
/// (4·nz each), and about 128 bytes of vector headers and scratch.
fn corner_bytes(nz: usize) -> u64 {
    24 * nz as u64 + 128
}

/// Most bytes the corner list of the box may take whatever `--max-box-corners` says: 16 GiB
/// of the machines' 24 (a larger limit, up to 2^64 − 1, would otherwise abort in the
/// allocator instead of being refused).
pub const MAX_BOX_CORNER_BYTES: u64 = 16 << 30;

/// Refuse a problem whose mpLP parameter box has more than `limit` corners, or whose corner
/// list would exceed [`MAX_BOX_CORNER_BYTES`], before any stage is built: the region
/// geometry of nz ≥ 3 lists every corner (2^nz).
pub fn check_box_corners(problem: &Problem, limit: u64) -> Result<(), CompileError> {
    let nz = problem.nz;
    let corners = 1u64.checked_shl(nz as u32).unwrap_or(u64::MAX);
    let bytes = corners.saturating_mul(corner_bytes(nz));
    // The largest number of corners within the byte ceiling.
    let ceiling = MAX_BOX_CORNER_BYTES / corner_bytes(nz);
    if corners <= limit && corners <= ceiling {
        return Ok(());
    }
    Err(CompileError::TooManyBoxCorners {
        nz,
        corners,
        bytes,
        limit: limit.min(ceiling),
    })
}

/// Refuse a stage whose Pólya rows would exceed `limits.max_stage_rows`, whose rows would
/// take more than `limits.max_memory` or whose LPs more than `limits.max_work`, before any
/// row is generated.
fn check_stage_size(
    builder: &StageBuilder,
    problem: &Problem,
    next: &CostToGo,
    stage: usize,
    limits: &CompileOptions,
) -> Result<(), CompileError> {
    let rows = builder.rows_before_reduction();
    let limit = limits.max_stage_rows;
    let bytes = builder.memory_estimate();
    if rows <= limit && bytes > limits.max_memory {
        return Err(CompileError::TooMuchMemory {
            stage,
            rows,
            columns: builder.row_columns(),
            bytes,
            limit: limits.max_memory,
        });
    }
    let work = builder.lp_work_estimate();
    if rows <= limit && work > limits.max_work {
        return Err(CompileError::TooMuchWork {
            stage,
            rows,
            columns: builder.row_columns(),
            work,
            limit: limits.max_work,
        });
    }
    if rows <= limit {
        return Ok(());
    }
    Err(CompileError::TooManyRows {
        stage,
        rows,
        polys: problem.disturbance_vertices.len().max(1)
            * (next.pieces.len() + next.feasible.a.len()),
        pieces: next.pieces.len(),
        limit,
    })
}

/// Per-stage numbers of the build report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageReport {
    /// Stage index j (0 = first stage).
    pub stage: usize,
    /// Scheduling piece (table order; 0 for the whole simplex).
    pub piece: usize,
    /// Pólya rows before/after reduction.
    pub polya: PolyaRowStats,
    /// Decision variables of the stage LP.
    pub decision_variables: usize,
    /// Inequality rows of the stage mpLP.
    pub mplp_rows: usize,
    /// Critical regions.
    pub regions: usize,
    /// Distinct affine pieces of the stage value function.
    pub value_pieces: usize,
    /// Rows of the irredundant feasible set.
    pub feasible_set_rows: usize,
    /// mpLP statistics.
    pub mplp: mplp::MplpStats,
    /// Wall time of the stage (construction + mpLP) in seconds.
    pub seconds: f64,
    /// Powers–Reznick diagnostic at the optimum of the Chebyshev centre of the
    /// feasible set (None when it could not be evaluated).
    pub powers_reznick: Option<PowersReznickReport>,
}

/// Powers–Reznick diagnostic (paper Algorithm 1, step P3) of a stage: every robust
/// polynomial is evaluated at the stage optimum of one parameter (the Chebyshev
/// centre of the feasible set); for those strictly positive on Θ the bound
/// `Np > D(D−1)/2 · L/λ − D` is computed with λ estimated on a grid (an upper
/// estimate of the minimum, so the bound is a diagnostic, not a certificate).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PowersReznickReport {
    /// Parameter at which the polynomials were evaluated.
    pub parameter: Vec<f64>,
    /// Polynomials evaluated (at most 200, evenly spaced).
    pub polynomials_checked: usize,
    /// Polynomials with minimum ≈ 0 on Θ (active constraints: no finite bound).
    pub tight: usize,
    /// Largest bound over the strictly positive ones.
    pub max_bound: Option<f64>,
    /// Smallest Np exceeding that bound.
    pub max_required_np: Option<u32>,
    /// The Np used by the spec, for comparison.
    pub polya_degree: usize,
}

/// Report of a build (written by `mpc-compile build --report`).
#[derive(Clone, Debug, Serialize)]
pub struct BuildReport {
    /// Problem name.
    pub name: String,
    /// SHA-256 of the canonical spec (hex).
    pub spec_hash: String,
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of simplex vertices.
    pub ntheta: usize,
    /// Degree d of the parameter-dependent input.
    pub input_degree: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Pólya degree Np.
    pub polya_degree: usize,
    /// Norm ("1" or "inf").
    pub norm: String,
    /// The scheduling pieces (vertices in Θ), in table order.
    #[serde(skip_serializing_if = "is_single_piece")]
    pub scheduling_pieces: Vec<Vec<Vec<f64>>>,
    /// Box of ẑ explored at the first stage (of the first piece).
    pub exploration_box: (Vec<f64>, Vec<f64>),
    /// Stages in the order computed (N−1 … 0), one entry per (stage, piece).
    pub stages: Vec<StageReport>,
    /// Regions of the table.
    pub table_regions: usize,
    /// Distinct laws of the table.
    pub table_laws: usize,
    /// Total seconds.
    pub total_seconds: f64,
    /// Certificate of the first-stage regions, when requested (`--certify`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_stage_certificate: Option<mplp::RegionCertificate>,
    /// Certificates per piece (only with more than one piece; the combined one above).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub piece_certificates: Vec<mplp::RegionCertificate>,
    /// What the approximate first stage reached, one per piece (empty when exact).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub approximation: Vec<mplp::ApproximationReport>,
}

fn is_single_piece(pieces: &[Vec<Vec<f64>>]) -> bool {
    pieces.len() <= 1
}

/// Observer of a build (progress display); all methods default to no-ops.
pub trait BuildObserver: Sync {
    /// A stage starts.
    fn stage_started(&self, _stage: usize, _horizon: usize) {}
    /// A region was found in the current stage.
    fn region_found(&self, _regions: usize, _pending: usize) {}
    /// A stage finished.
    fn stage_finished(&self, _report: &StageReport) {}
    /// A unit was read from its checkpoint instead of computed.
    fn unit_resumed(&self, _unit: UnitKey, _path: &std::path::Path) {}
    /// Something the user should know that does not stop the build (a checkpoint that
    /// is not trusted).
    fn warning(&self, _message: &str) {}
}

/// Observer that does nothing.
pub struct Silent;
impl BuildObserver for Silent {}

/// Options of [`compile`].
#[derive(Clone, Debug)]
pub struct CompileOptions {
    /// mpLP options used for every stage.
    pub mplp: MplpOptions,
    /// Keep each stage's mpLP in the result (for `--export-mplp`).
    pub keep_stage_mplps: bool,
    /// Read every Pólya row in every LP (no [`RowScreening`]); the solution is the
    /// same, found more slowly. For cross-checks and benchmarks.
    pub no_row_screening: bool,
    /// Explore the critical regions of the intermediate stages (N−1 … 1) instead of
    /// their value functions ([`mplp::solve_value_function`]); the cost-to-go is
    /// the same function. For cross-checks.
    pub intermediate_partitions: bool,
    /// Largest number of Pólya rows (before reduction) a stage may generate; a
    /// larger stage is refused with [`CompileError::TooManyRows`] before any memory
    /// is committed to it.
    pub max_stage_rows: usize,
    /// Largest estimated memory (bytes) of one stage LP ([`StageBuilder::memory_estimate`]);
    /// a larger stage is refused with [`CompileError::TooMuchMemory`] before any row is made.
    pub max_memory: u64,
    /// Largest work of one LP solve of a stage ([`StageBuilder::lp_work_estimate`]); more is
    /// refused with [`CompileError::TooMuchWork`] before any row is made.
    pub max_work: f64,
    /// Largest number of corners of the mpLP parameter box (2^nz); more is refused with
    /// [`CompileError::TooManyBoxCorners`] before the first stage.
    pub max_box_corners: u64,
    /// Certify every first-stage region ([`mplp::certify_screened`], or
    /// [`mplp::certify_approximation`] for an approximate first stage) and put the
    /// certificate in the report.
    pub certify: bool,
    /// Write an approximate table whose region budget was reached before the tolerance,
    /// with the bound it reached, instead of failing.
    pub accept_bound: bool,
    /// Work directory of checkpoints (one file per finished (stage, piece) unit), or none.
    pub checkpoints: Option<Checkpoints>,
}

impl Default for CompileOptions {
    fn default() -> Self {
        Self {
            mplp: MplpOptions::default(),
            keep_stage_mplps: false,
            no_row_screening: false,
            intermediate_partitions: false,
            max_stage_rows: DEFAULT_MAX_STAGE_ROWS,
            max_memory: DEFAULT_MAX_MEMORY,
            max_work: DEFAULT_MAX_WORK,
            max_box_corners: DEFAULT_MAX_BOX_CORNERS,
            certify: false,
            accept_bound: false,
            checkpoints: None,
        }
    }
}

/// Result of [`compile`].
pub struct Compiled {
    /// The table content: one explicit controller per scheduling piece.
    pub controller: ScheduledController,
    /// Build report.
    pub report: BuildReport,
    /// Every piece's first stage and its explicit solution, in table order.
    pub pieces: Vec<CompiledPiece>,
    /// Stage mpLPs when requested.
    pub stage_mplps: Vec<StageMplp>,
    /// The certified bounds of an approximate first stage, one per piece (the table's
    /// approximation section); empty for an exact table.
    pub approximation: Vec<ApproximationRecord>,
}

/// Terminal cost `‖P(z − z_ref)‖` as the max of affine pieces, and `X_N = Z_T`.
pub fn terminal_cost_to_go(problem: &Problem) -> Result<CostToGo, CompileError> {
    let rows: Vec<&Vec<f64>> = problem
        .p
        .iter()
        .filter(|r| r.iter().any(|v| *v != 0.0))
        .collect();
    let mut pieces = Vec::new();
    let piece = |grad: Vec<f64>| {
        let c = -grad
            .iter()
            .zip(&problem.z_ref)
            .map(|(a, b)| a * b)
            .sum::<f64>();
        (grad, c)
    };
    match problem.norm {
        Norm::Inf => {
            for r in &rows {
                pieces.push(piece(r.to_vec()));
                pieces.push(piece(r.iter().map(|v| -v).collect()));
            }
        }
        Norm::One => {
            if rows.len() > 12 {
                return Err(CompileError::TerminalTooLarge(rows.len()));
            }
            for signs in 0u32..(1u32 << rows.len()) {
                let mut grad = vec![0.0; problem.nz];
                for (k, r) in rows.iter().enumerate() {
                    let s = if signs & (1 << k) == 0 { 1.0 } else { -1.0 };
                    for (g, v) in grad.iter_mut().zip(r.iter()) {
                        *g += s * v;
                    }
                }
                pieces.push(piece(grad));
            }
        }
    }
    if pieces.is_empty() {
        pieces.push((vec![0.0; problem.nz], 0.0));
    }
    Ok(CostToGo {
        pieces,
        feasible: HPolytope::new(
            problem.terminal_set.a.clone(),
            problem.terminal_set.b.clone(),
        )
        .remove_redundant(1e-9),
    })
}

/// Box containing every `ẑ = A(θ) z + f(θ)` with `z ∈ Z`, `θ ∈ Θ` (the spec's
/// exploration box when given).
pub fn exploration_box(problem: &Problem) -> Result<(Vec<f64>, Vec<f64>), CompileError> {
    if let Some(b) = &problem.exploration_box {
        return Ok(b.clone());
    }
    let z = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone()).normalized();
    let nz = problem.nz;
    let mut lo = vec![f64::INFINITY; nz];
    let mut hi = vec![f64::NEG_INFINITY; nz];
    for j in 0..problem.ntheta {
        for i in 0..nz {
            let row = &problem.a[j][i];
            let up = z.support(row).ok_or(CompileError::ExplorationBox)?;
            let neg: Vec<f64> = row.iter().map(|v| -v).collect();
            let down = -z.support(&neg).ok_or(CompileError::ExplorationBox)?;
            hi[i] = hi[i].max(up + problem.f[j][i]);
            lo[i] = lo[i].min(down + problem.f[j][i]);
        }
    }
    // A degenerate coordinate (e.g. A_j row zero) still needs a full-dimensional box.
    for i in 0..nz {
        if hi[i] - lo[i] < 1e-9 {
            hi[i] += 1e-3;
            lo[i] -= 1e-3;
        }
    }
    Ok((lo, hi))
}

/// The first-stage mpLP of one scheduling piece, built by the backward pass: ready to be
/// solved explicitly (by [`compile`]) or pointwise (by verification).
pub struct FirstStage {
    /// Vertices of the piece in Θ (the unit vectors for the whole simplex).
    pub vertices: Vec<Vec<f64>>,
    /// The problem restricted to the piece ([`Problem::restricted_to`]): its "θ" is the
    /// barycentric coordinate λ of θ in the piece.
    pub problem: Problem,
    /// The first-stage mpLP in the parameter ẑ.
    pub mplp: Mplp,
    /// Its Pólya row groups (mpLP screening).
    pub screening: RowScreening,
    /// Its decision-vector layout.
    pub layout: StageLayout,
    /// Its Pólya row statistics.
    pub polya: PolyaRowStats,
    /// Its homogenised robust polynomials.
    pub robust_polys: Vec<crate::polya::HomogeneousPoly>,
    /// Box of ẑ explored (over Z and θ in the piece).
    pub exploration_box: (Vec<f64>, Vec<f64>),
}

/// One stage mpLP kept for `--export-mplp`.
pub struct StageMplp {
    /// Stage index j.
    pub stage: usize,
    /// Scheduling piece (table order).
    pub piece: usize,
    /// The mpLP.
    pub mplp: Mplp,
}

/// Result of the backward pass over stages `N−1 … 1`: one first-stage mpLP per piece.
pub struct BackwardPass {
    /// First stages, one per scheduling piece, in table order.
    pub pieces: Vec<FirstStage>,
    /// `J_1` and `X_1` (over all pieces: the max of the pieces' values, the intersection
    /// of their feasible sets).
    pub next: CostToGo,
    /// Reports of stages `N−1 … 1`, one per (stage, piece).
    pub stages: Vec<StageReport>,
    /// Stage mpLPs when requested (stage 0 included).
    pub stage_mplps: Vec<StageMplp>,
}

/// The problem restricted to every scheduling piece, in table order.
pub fn piece_problems(problem: &Problem) -> Vec<Problem> {
    if problem.scheduling.is_whole(problem.ntheta) {
        return vec![problem.clone()];
    }
    problem
        .scheduling
        .pieces
        .iter()
        .map(|v| problem.restricted_to(v))
        .collect()
}

/// `J_j` and `X_j` of one piece's stage mpLP, with its report.
struct PieceStage {
    report: StageReport,
    cost_to_go: CostToGo,
    mplp: Option<Mplp>,
}

/// One piece of stage `stage ≥ 1`: build the robust mpLP of the restricted problem given
/// `J_{j+1}`, `X_{j+1}` and solve its value function.
fn piece_stage(
    sub: &Problem,
    piece: usize,
    stage: usize,
    next: &CostToGo,
    state_set: &HPolytope,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<PieceStage, CompileError> {
    let t0 = Instant::now();
    let builder = StageBuilder::new(sub, stage, next)
        .map_err(|source| CompileError::Polya { stage, source })?;
    check_stage_size(&builder, sub, next, stage, options)?;
    let stage_lp = builder
        .build(state_set)
        .map_err(|source| CompileError::Polya { stage, source })?;
    let mplp_problem = stage_lp.mplp;
    let progress = |regions: usize, pending: usize| observer.region_found(regions, pending);
    let screening = (!options.no_row_screening).then_some(&stage_lp.screening);
    let (mut report, cost_to_go) = if options.intermediate_partitions {
        let solution = solve_stage(stage, &mplp_problem, screening, &options.mplp, &progress)?;
        let mut report = stage_report(stage, stage_lp.polya, &mplp_problem, &solution, t0);
        report.powers_reznick = powers_reznick_report(
            sub,
            &stage_lp.robust_polys,
            centre_optimiser(&solution).as_ref(),
        );
        let next = CostToGo {
            pieces: solution.value_pieces,
            feasible: solution.feasible_set,
        };
        (report, next)
    } else {
        // Only J_j and X_j go to the next stage: find the epigraph of J_j, not regions.
        let value =
            match mplp::solve_value_function(&mplp_problem, screening, &options.mplp, &progress) {
                Ok(v) => v,
                Err(MplpError::Infeasible) => return Err(CompileError::EmptyFeasibleSet { stage }),
                Err(source) => return Err(CompileError::Mplp { stage, source }),
            };
        let report = StageReport {
            stage,
            piece: 0,
            polya: stage_lp.polya,
            decision_variables: mplp_problem.nz(),
            mplp_rows: mplp_problem.g.len(),
            regions: value.pieces.len(),
            value_pieces: value.pieces.len(),
            feasible_set_rows: value.feasible_set.len(),
            mplp: value.stats.clone(),
            seconds: t0.elapsed().as_secs_f64(),
            powers_reznick: powers_reznick_report(
                sub,
                &stage_lp.robust_polys,
                value.centre_optimiser.as_ref(),
            ),
        };
        let next = CostToGo {
            pieces: value.pieces,
            feasible: value.feasible_set,
        };
        (report, next)
    };
    report.piece = piece;
    Ok(PieceStage {
        report,
        cost_to_go,
        mplp: options.keep_stage_mplps.then_some(mplp_problem),
    })
}

/// `J_j = max_P J_{j,P}` and `X_j = ∩_P X_{j,P}`: the pieces' affine pieces side by side
/// (exact duplicates once, first occurrence kept) and their rows intersected.
fn combine_pieces(stage: usize, parts: &[CostToGo]) -> Result<CostToGo, CompileError> {
    if let [one] = parts {
        return Ok(one.clone());
    }
    let mut pieces: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for part in parts {
        for (grad, c) in &part.pieces {
            let key: Vec<u64> = grad
                .iter()
                .chain([c])
                .map(|v| (v + 0.0).to_bits())
                .collect();
            if seen.insert(key) {
                pieces.push((grad.clone(), *c));
            }
        }
        a.extend(part.feasible.a.iter().cloned());
        b.extend(part.feasible.b.iter().copied());
    }
    let feasible = HPolytope::new(a, b).remove_redundant(1e-9);
    if feasible.chebyshev_ball().is_none_or(|(_, r)| r <= 0.0) {
        return Err(CompileError::EmptyFeasibleSet { stage });
    }
    Ok(CostToGo { pieces, feasible })
}

/// Run stages `N−1 … 1` and build (not solve) the first-stage mpLP of every piece. The
/// pieces of a stage are solved in parallel; their results are combined in piece order, so
/// the outcome does not depend on the thread count.
pub fn backward_pass(
    problem: &Problem,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<BackwardPass, CompileError> {
    use rayon::prelude::*;
    check_box_corners(problem, options.max_box_corners)?;
    let subs = piece_problems(problem);
    let mut next = terminal_cost_to_go(problem)?;
    let mut stages = Vec::new();
    let mut stage_mplps = Vec::new();
    let state_set = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
        .remove_redundant(1e-9);
    for stage in (1..problem.horizon).rev() {
        observer.stage_started(stage, problem.horizon);
        let results: Vec<PieceStage> = subs
            .par_iter()
            .enumerate()
            .map(|(p, sub)| stage_unit(sub, p, stage, &next, &state_set, options, observer))
            .collect::<Result<_, _>>()?;
        let parts: Vec<CostToGo> = results.iter().map(|r| r.cost_to_go.clone()).collect();
        next = combine_pieces(stage, &parts)?;
        for r in results {
            observer.stage_finished(&r.report);
            if let Some(mplp) = r.mplp {
                stage_mplps.push(StageMplp {
                    stage,
                    piece: r.report.piece,
                    mplp,
                });
            }
            stages.push(r.report);
        }
    }
    let mut pieces = Vec::with_capacity(subs.len());
    for (p, sub) in subs.into_iter().enumerate() {
        let first = first_stage(problem, p, sub, &next, options)?;
        if options.keep_stage_mplps {
            stage_mplps.push(StageMplp {
                stage: 0,
                piece: p,
                mplp: first.mplp.clone(),
            });
        }
        pieces.push(first);
    }
    Ok(BackwardPass {
        pieces,
        next,
        stages,
        stage_mplps,
    })
}

/// Build (not solve) the first-stage mpLP of piece `p` (restricted problem `sub`) given
/// `J_1`, `X_1`.
fn first_stage(
    problem: &Problem,
    p: usize,
    sub: Problem,
    next: &CostToGo,
    options: &CompileOptions,
) -> Result<FirstStage, CompileError> {
    let (box_lo, box_hi) = exploration_box(&sub)?;
    let domain = HPolytope::from_box(&box_lo, &box_hi);
    let builder = StageBuilder::new(&sub, 0, next)
        .map_err(|source| CompileError::Polya { stage: 0, source })?;
    check_stage_size(&builder, &sub, next, 0, options)?;
    let layout = builder.layout().clone();
    let stage_lp = builder
        .build(&domain)
        .map_err(|source| CompileError::Polya { stage: 0, source })?;
    Ok(FirstStage {
        vertices: problem.scheduling.pieces[p].clone(),
        robust_polys: stage_lp.robust_polys,
        mplp: stage_lp.mplp,
        screening: stage_lp.screening,
        layout,
        polya: stage_lp.polya,
        exploration_box: (box_lo, box_hi),
        problem: sub,
    })
}

/// The key of the whole mpLP of (stage, piece).
fn unit_key(stage: usize, piece: usize) -> UnitKey {
    UnitKey {
        stage: stage as u32,
        piece: piece as u32,
        part: None,
    }
}

/// The key of grid cell `cell` of the first-stage mpLP of `piece`.
fn cell_key(piece: usize, cell: usize) -> UnitKey {
    UnitKey {
        stage: 0,
        piece: piece as u32,
        part: Some(cell as u32),
    }
}

/// Units of work of one piece's first stage: the cells of its mpLP's domain grid when it
/// is exact ([`mplp::grid_cells`]; an mpLP below `parallel_min_rows` rows is not split
/// and has its work in cell 0), one (the whole) when it is approximate.
pub fn first_stage_cells(problem: &Problem) -> Result<usize, CompileError> {
    if problem.approximation.is_some() {
        return Ok(1);
    }
    Ok(mplp::grid_cells(exploration_box(problem)?.0.len()))
}

/// The cell checkpoints of piece `p`'s exact first stage that can be used: every one
/// when checkpoints are required (a missing or invalid one is an error), the valid ones
/// on resume, none otherwise.
fn known_cells(
    cells: usize,
    p: usize,
    check: &checkpoint::FirstStageCheck,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<Vec<Option<mplp::CellOutcome>>, CompileError> {
    let check = |c: &mplp::CellOutcome| checkpoint::check_cell(c, check);
    (0..cells)
        .map(|cell| {
            resumed(options, cell_key(p, cell), observer, &check).map_err(|e| match e {
                CompileError::MissingUnit { reason, .. } => CompileError::MissingUnit {
                    stage: 0,
                    piece: p,
                    part: p * cells + cell,
                    reason,
                },
                e => e,
            })
        })
        .collect()
}

/// The checkpoint of `unit` when the options say to read one and it is valid (its envelope,
/// and its payload by `check`). An invalid one is a warning (and the unit is computed
/// again), except where checkpoints are required ([`CheckpointMode::Require`]): there a
/// missing or invalid unit is an error.
fn resumed<T: serde::de::DeserializeOwned>(
    options: &CompileOptions,
    unit: UnitKey,
    observer: &dyn BuildObserver,
    check: &dyn Fn(&T) -> Result<(), String>,
) -> Result<Option<T>, CompileError> {
    let Some(checkpoints) = &options.checkpoints else {
        return Ok(None);
    };
    if checkpoints.mode() == CheckpointMode::Write {
        return Ok(None);
    }
    required_or_resumed(checkpoints, unit, observer, check)
}

/// [`resumed`] for a given work directory, whatever its mode.
fn required_or_resumed<T: serde::de::DeserializeOwned>(
    checkpoints: &Checkpoints,
    unit: UnitKey,
    observer: &dyn BuildObserver,
    check: &dyn Fn(&T) -> Result<(), String>,
) -> Result<Option<T>, CompileError> {
    let required = checkpoints.mode() == CheckpointMode::Require;
    let missing = |reason: String| CompileError::MissingUnit {
        stage: unit.stage as usize,
        piece: unit.piece as usize,
        part: unit.part.unwrap_or(unit.piece) as usize,
        reason,
    };
    match checkpoints.load_checked(unit, check) {
        Ok(Some(value)) => {
            observer.unit_resumed(unit, &checkpoints.path(unit));
            Ok(Some(value))
        }
        Ok(None) if required => Err(missing(format!(
            "{} does not exist",
            checkpoints.path(unit).display()
        ))),
        Ok(None) => Ok(None),
        Err(e) if required => Err(missing(e.to_string())),
        Err(e) => {
            observer.warning(&format!("{e}; ignored, the unit is computed again"));
            Ok(None)
        }
    }
}

/// Write the checkpoint of `unit` when the build has a work directory.
fn checkpoint<T: Serialize>(
    options: &CompileOptions,
    unit: UnitKey,
    value: &T,
) -> Result<(), CompileError> {
    match &options.checkpoints {
        // (`merge` only reads the work directory.)
        Some(c) if c.mode() != CheckpointMode::Require => {
            c.store(unit, value).map_err(CompileError::Checkpoint)
        }
        _ => Ok(()),
    }
}

/// [`piece_stage`] through the work directory: read from a valid checkpoint, or computed
/// and checkpointed.
fn stage_unit(
    sub: &Problem,
    piece: usize,
    stage: usize,
    next: &CostToGo,
    state_set: &HPolytope,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<PieceStage, CompileError> {
    let key = unit_key(stage, piece);
    let check = checkpoint::StageCheck {
        problem: sub,
        stage,
        piece,
        next,
        state_set,
        options,
    };
    let check = |u: &checkpoint::StageUnit| checkpoint::check_stage_unit(u, &check);
    if let Some(unit) = resumed::<checkpoint::StageUnit>(options, key, observer, &check)? {
        return Ok(PieceStage {
            report: unit.report,
            cost_to_go: unit.cost_to_go,
            mplp: None,
        });
    }
    let computed = piece_stage(sub, piece, stage, next, state_set, options, observer)?;
    let unit = checkpoint::StageUnit {
        report: computed.report.clone(),
        cost_to_go: computed.cost_to_go.clone(),
    };
    checkpoint(options, key, &unit)?;
    Ok(computed)
}

/// The approximate first stage's options of `problem`, when it has one.
fn approximation_options(problem: &Problem) -> Option<mplp::ApproximationOptions> {
    problem
        .approximation
        .as_ref()
        .map(|a| mplp::ApproximationOptions {
            tolerance_abs: a.tolerance_abs,
            tolerance_rel: a.tolerance_rel,
            max_regions: a.max_regions,
            initial_points: match problem.z_ref.as_slice() {
                [x, y] => vec![[*x, *y]],
                _ => Vec::new(),
            },
        })
}

/// Solve the first stage of piece `p` explicitly (exact, or approximate when `approximation`
/// is given), through the work directory.
fn first_stage_unit(
    first: &FirstStage,
    p: usize,
    approximation: Option<&mplp::ApproximationOptions>,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<checkpoint::FirstStageUnit, CompileError> {
    let key = unit_key(0, p);
    let whole_check = checkpoint::FirstStageCheck::new(p, &first.mplp, approximation, 1, options);
    let check =
        |u: &checkpoint::FirstStageUnit| checkpoint::check_first_stage_unit(u, &whole_check);
    // An exact first stage is made of its cells: `merge` needs them, not the whole.
    let whole = match (&options.checkpoints, approximation) {
        (Some(c), None) if c.mode() == CheckpointMode::Require => {
            required_or_resumed(&c.with_mode(CheckpointMode::Resume), key, observer, &check)?
        }
        _ => resumed(options, key, observer, &check)?,
    };
    if let Some(unit) = whole {
        return Ok(unit);
    }
    let t0 = Instant::now();
    let progress = |regions: usize, pending: usize| observer.region_found(regions, pending);
    let screening = (!options.no_row_screening).then_some(&first.screening);
    let (solution, approximation) = match approximation {
        None => {
            let cells = mplp::grid_cells(first.mplp.nx());
            let cell_check = checkpoint::FirstStageCheck::new(p, &first.mplp, None, cells, options);
            let known = known_cells(cells, p, &cell_check, options, observer)?;
            // Each cell explored here is checkpointed as it finishes (a resumed build
            // explores only the cells it lacks).
            let write_error = std::sync::Mutex::new(None);
            let explored = |cell: usize, outcome: &mplp::CellOutcome| {
                if let Err(e) = checkpoint(options, cell_key(p, cell), outcome) {
                    write_error.lock().unwrap().get_or_insert(e);
                }
            };
            let solved = solve_stage_cells(
                0,
                &first.mplp,
                screening,
                &options.mplp,
                &progress,
                known,
                &explored,
            );
            if let Some(e) = write_error.into_inner().unwrap() {
                return Err(e);
            }
            (solved?, None)
        }
        Some(a) => {
            let (solution, report) = mplp::approximate_screened(&first.mplp, screening, a)
                .map_err(|source| CompileError::Approximation { piece: p, source })?;
            (solution, Some(report))
        }
    };
    let mut report = stage_report(0, first.polya, &first.mplp, &solution, t0);
    report.piece = p;
    report.powers_reznick = powers_reznick_report(
        &first.problem,
        &first.robust_polys,
        centre_optimiser(&solution).as_ref(),
    );
    let unit = checkpoint::FirstStageUnit {
        solution,
        report,
        approximation,
    };
    checkpoint(options, key, &unit)?;
    Ok(unit)
}

fn solve_stage(
    stage: usize,
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<MplpSolution, CompileError> {
    solve_stage_cells(
        stage,
        problem,
        screening,
        options,
        progress,
        Vec::new(),
        &|_, _| {},
    )
}

/// [`solve_stage`] with cells explored elsewhere ([`mplp::solve_screened_cells`]).
fn solve_stage_cells(
    stage: usize,
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    known: Vec<Option<mplp::CellOutcome>>,
    explored: &(dyn Fn(usize, &mplp::CellOutcome) + Sync),
) -> Result<MplpSolution, CompileError> {
    match mplp::solve_screened_cells(problem, screening, options, progress, known, explored) {
        Ok(s) => Ok(s),
        Err(MplpError::Infeasible) => Err(CompileError::EmptyFeasibleSet { stage }),
        Err(source) => Err(CompileError::Mplp { stage, source }),
    }
}

fn stage_report(
    stage: usize,
    polya: PolyaRowStats,
    problem: &Mplp,
    solution: &MplpSolution,
    t0: Instant,
) -> StageReport {
    StageReport {
        stage,
        piece: 0,
        polya,
        decision_variables: problem.nz(),
        mplp_rows: problem.g.len(),
        regions: solution.regions.len(),
        value_pieces: solution.value_pieces.len(),
        feasible_set_rows: solution.feasible_set.len(),
        mplp: solution.stats.clone(),
        seconds: t0.elapsed().as_secs_f64(),
        powers_reznick: None,
    }
}

/// The Chebyshev centre of the feasible set of an explicit solution and the
/// optimiser of the region containing it.
fn centre_optimiser(solution: &MplpSolution) -> Option<(Vec<f64>, Vec<f64>)> {
    let (centre, _) = solution.feasible_set.chebyshev_ball()?;
    let region = &solution.regions[solution.locate(&centre, 1e-7)?];
    let z = region.optimiser(&centre);
    Some((centre, z))
}

/// Powers–Reznick diagnostic of a stage (Algorithm 1, P3), see [`PowersReznickReport`].
fn powers_reznick_report(
    problem: &Problem,
    polys: &[crate::polya::HomogeneousPoly],
    centre_optimiser: Option<&(Vec<f64>, Vec<f64>)>,
) -> Option<PowersReznickReport> {
    let (centre, z) = centre_optimiser?;
    let centre = centre.clone();
    let mut xi = z.clone();
    xi.extend_from_slice(&centre);
    // At most 200 polynomials, evenly spaced, to bound the grid work.
    let step = polys.len().div_ceil(200).max(1);
    let mut rep = PowersReznickReport {
        parameter: centre.clone(),
        polynomials_checked: 0,
        tight: 0,
        max_bound: None,
        max_required_np: None,
        polya_degree: problem.polya_degree,
    };
    for p in polys.iter().step_by(step) {
        let coeffs = p.substitute(&xi).ok()?;
        let scale = 1.0 + coeffs.iter().fold(0.0f64, |a, c| a.max(c.abs()));
        let diag = crate::polya::powers_reznick_diagnostic(&coeffs, p.ntheta(), p.degree()).ok()?;
        rep.polynomials_checked += 1;
        if diag.lambda_estimate <= 1e-9 * scale {
            rep.tight += 1;
            continue;
        }
        if let Some(b) = diag.bound {
            rep.max_bound = Some(rep.max_bound.map_or(b, |m: f64| m.max(b)));
        }
        if let Some(np) = diag.min_np {
            rep.max_required_np = Some(rep.max_required_np.map_or(np, |m: u32| m.max(np)));
        }
    }
    Some(rep)
}

/// The explicit solution of one piece's first stage.
pub struct CompiledPiece {
    /// First-stage explicit solution (parameter ẑ, decision as in `layout`).
    pub solution: MplpSolution,
    /// The piece's first stage (mpLP, layout, restricted problem, vertices).
    pub first_stage: FirstStage,
    /// Certificate of its regions, when requested.
    pub certificate: Option<mplp::RegionCertificate>,
}

/// Run the dynamic program and build the explicit controller.
pub fn compile(
    problem: &Problem,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<Compiled, CompileError> {
    use rayon::prelude::*;
    let started = Instant::now();
    let pass = backward_pass(problem, options, observer)?;
    observer.stage_started(0, problem.horizon);
    let approximation = approximation_options(problem);
    let solved: Vec<(MplpSolution, StageReport, Option<mplp::ApproximationReport>)> = pass
        .pieces
        .par_iter()
        .enumerate()
        .map(|(p, first)| {
            let unit = first_stage_unit(first, p, approximation.as_ref(), options, observer)?;
            if let (Some(a), Some(report)) = (&approximation, &unit.approximation) {
                if !report.within_tolerance && !options.accept_bound {
                    if report.stalled {
                        return Err(CompileError::ApproximationStalled {
                            piece: p,
                            triangles: report.triangles,
                            bound_abs: report.bound_abs,
                            tolerance_abs: a.tolerance_abs,
                            tolerance_rel: a.tolerance_rel,
                        });
                    }
                    return Err(CompileError::ApproximationBudget {
                        piece: p,
                        max_regions: a.max_regions,
                        regions: report.regions,
                        bound_abs: report.bound_abs,
                        tolerance_abs: a.tolerance_abs,
                        tolerance_rel: a.tolerance_rel,
                    });
                }
            }
            Ok((unit.solution, unit.report, unit.approximation))
        })
        .collect::<Result<_, CompileError>>()?;
    let mut stages = pass.stages;
    let spec_hash = problem.canonical_hash();
    let mut controller_pieces = Vec::with_capacity(solved.len());
    for ((solution, report, _), first) in solved.iter().zip(&pass.pieces) {
        observer.stage_finished(report);
        stages.push(report.clone());
        let mut controller = controller_from_first_stage(&first.problem, &first.layout, solution);
        controller.spec_hash = spec_hash;
        controller_pieces.push(ControllerPiece {
            vertices: first.vertices.clone(),
            controller,
        });
    }
    let controller = ScheduledController {
        nz: problem.nz,
        nu: problem.nu,
        ntheta: problem.ntheta,
        degree: problem.input_degree,
        a_vertices: problem
            .a
            .iter()
            .map(|m| m.iter().flatten().copied().collect())
            .collect(),
        f_vertices: problem.f.clone(),
        pieces: controller_pieces,
        region_tolerance: TABLE_REGION_MEMBERSHIP,
        scheduling_tolerance: SCHEDULING_TOLERANCE,
        spec_hash,
    };
    // (Before the certificate, which is not part of the compile time.)
    let total_seconds = started.elapsed().as_secs_f64();
    let certificates: Vec<Option<mplp::RegionCertificate>> = solved
        .par_iter()
        .zip(&pass.pieces)
        .map(|((solution, _, reached), first)| {
            options.certify.then(|| match &approximation {
                None => mplp::certify_screened(&first.mplp, Some(&first.screening), solution),
                // Against the bound the table will carry: the spec's tolerance, or the
                // larger bound a build under `--accept-bound` reached.
                Some(a) => {
                    let claimed = reached.as_ref().map_or_else(
                        || a.clone(),
                        |r| mplp::ApproximationOptions {
                            tolerance_abs: a.tolerance_abs.max(r.bound_abs),
                            tolerance_rel: a.tolerance_rel.max(r.bound_rel),
                            ..a.clone()
                        },
                    );
                    mplp::certify_approximation(&first.mplp, solution, &claimed)
                }
            })
        })
        .collect();
    let region_counts: Vec<usize> = solved.iter().map(|(s, _, _)| s.regions.len()).collect();
    let approximation_reports: Vec<mplp::ApproximationReport> =
        solved.iter().filter_map(|(_, _, a)| a.clone()).collect();
    let records: Vec<ApproximationRecord> = match &problem.approximation {
        None => Vec::new(),
        Some(a) => approximation_reports
            .iter()
            .map(|r| ApproximationRecord {
                tolerance_abs: a.tolerance_abs,
                tolerance_rel: a.tolerance_rel,
                bound_abs: r.bound_abs,
                bound_rel: r.bound_rel,
            })
            .collect(),
    };
    let first_stage_certificate = options.certify.then(|| {
        let each: Vec<mplp::RegionCertificate> = certificates.iter().flatten().cloned().collect();
        mplp::RegionCertificate::combine(&each, &region_counts)
    });
    let piece_certificates = if pass.pieces.len() > 1 {
        certificates.iter().flatten().cloned().collect()
    } else {
        Vec::new()
    };
    let report = BuildReport {
        name: problem.name.clone(),
        spec_hash: crate::spec::hex(&spec_hash),
        nz: problem.nz,
        nu: problem.nu,
        ntheta: problem.ntheta,
        input_degree: problem.input_degree,
        horizon: problem.horizon,
        polya_degree: problem.polya_degree,
        norm: match problem.norm {
            Norm::One => "1".into(),
            Norm::Inf => "inf".into(),
        },
        scheduling_pieces: problem.scheduling.pieces.clone(),
        exploration_box: pass.pieces[0].exploration_box.clone(),
        stages,
        table_regions: controller.region_count(),
        table_laws: controller.law_count(),
        total_seconds,
        first_stage_certificate,
        piece_certificates,
        approximation: approximation_reports,
    };
    let pieces = solved
        .into_iter()
        .zip(pass.pieces)
        .zip(certificates)
        .map(
            |(((solution, _, _), first_stage), certificate)| CompiledPiece {
                solution,
                first_stage,
                certificate,
            },
        )
        .collect();
    Ok(Compiled {
        controller,
        report,
        pieces,
        stage_mplps: pass.stage_mplps,
        approximation: records,
    })
}
