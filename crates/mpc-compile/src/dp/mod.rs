//! The backward dynamic program of explicit LPV-MPC (docs/formulation.md §2–3, paper eqs. 17–21).
//!
//! `J_N(z) = ‖P(z − z_ref)‖`, `X_N = Z_T`; stages `j = N−1 … 1` are mpLPs in `z`
//! with the worst case over the unknown θ (Pólya-relaxed), each returning the
//! distinct affine pieces of `J_j` and the feasible set `X_j`; the first stage is
//! the mpLP in the uncontrolled successor `ẑ` with the ε' vertex penalty, whose
//! partition and per-monomial laws form the explicit controller.

mod controller;
mod stage;

use std::time::Instant;

use serde::Serialize;

pub use controller::{controller_from_first_stage, REGION_TOLERANCE};
pub use stage::{CostToGo, PolyaRowStats, StageBuilder, StageLayout, StageLp};

use crate::geometry::HPolytope;
use crate::mplp::{self, Mplp, MplpError, MplpOptions, MplpSolution, RowScreening};
use crate::polya::PolyaError;
use crate::spec::{Norm, Problem};
use crate::table::ExplicitController;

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
    /// Terminal cost with too many 1-norm pieces.
    #[error("cost.P has {0} nonzero rows; the 1-norm terminal cost is limited to 12 rows (4096 affine pieces)")]
    TerminalTooLarge(usize),
    /// Exploration box could not be computed.
    #[error("could not compute the exploration box of ẑ: the state set is empty or unbounded")]
    ExplorationBox,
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
}

/// Default of [`CompileOptions::max_stage_rows`]: the nz = 2 target shape needs
/// 1.2 million rows and 1.1 GB; 10 million stays within a 24 GB machine.
pub const DEFAULT_MAX_STAGE_ROWS: usize = 10_000_000;

/// Refuse a stage whose Pólya rows would exceed `limit`.
fn check_stage_size(
    builder: &StageBuilder,
    problem: &Problem,
    next: &CostToGo,
    stage: usize,
    limit: usize,
) -> Result<(), CompileError> {
    let rows = builder.rows_before_reduction();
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
#[derive(Clone, Debug, Serialize)]
pub struct StageReport {
    /// Stage index j (0 = first stage).
    pub stage: usize,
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
#[derive(Clone, Debug, Serialize)]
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
    /// Box of ẑ explored at the first stage.
    pub exploration_box: (Vec<f64>, Vec<f64>),
    /// Stages in the order computed (N−1 … 0).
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
}

/// Observer of a build (progress display); all methods default to no-ops.
pub trait BuildObserver: Sync {
    /// A stage starts.
    fn stage_started(&self, _stage: usize, _horizon: usize) {}
    /// A region was found in the current stage.
    fn region_found(&self, _regions: usize, _pending: usize) {}
    /// A stage finished.
    fn stage_finished(&self, _report: &StageReport) {}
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
    /// Certify every first-stage region ([`mplp::certify_screened`]) and put the
    /// certificate in the report.
    pub certify: bool,
}

impl Default for CompileOptions {
    fn default() -> Self {
        Self {
            mplp: MplpOptions::default(),
            keep_stage_mplps: false,
            no_row_screening: false,
            intermediate_partitions: false,
            max_stage_rows: DEFAULT_MAX_STAGE_ROWS,
            certify: false,
        }
    }
}

/// Result of [`compile`].
pub struct Compiled {
    /// The table content.
    pub controller: ExplicitController,
    /// Build report.
    pub report: BuildReport,
    /// First-stage explicit solution.
    pub first_stage: MplpSolution,
    /// The first-stage mpLP (parameter ẑ).
    pub first_stage_mplp: Mplp,
    /// Layout of the first-stage decision vector.
    pub first_stage_layout: StageLayout,
    /// Stage mpLPs `(j, mpLP)` when requested.
    pub stage_mplps: Vec<(usize, Mplp)>,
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

/// Result of the backward pass over stages `N−1 … 1`: the first-stage mpLP, ready
/// to be solved explicitly (by [`compile`]) or pointwise (by verification).
pub struct FirstStage {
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
    /// `J_1` and `X_1`.
    pub next: CostToGo,
    /// Box of ẑ explored.
    pub exploration_box: (Vec<f64>, Vec<f64>),
    /// Reports of stages `N−1 … 1`.
    pub stages: Vec<StageReport>,
    /// Stage mpLPs `(j, mpLP)` when requested (stage 0 included).
    pub stage_mplps: Vec<(usize, Mplp)>,
}

/// Run stages `N−1 … 1` and build (not solve) the first-stage mpLP.
pub fn backward_pass(
    problem: &Problem,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<FirstStage, CompileError> {
    let mut next = terminal_cost_to_go(problem)?;
    let mut stages = Vec::new();
    let mut stage_mplps = Vec::new();
    let state_set = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
        .remove_redundant(1e-9);
    for stage in (1..problem.horizon).rev() {
        observer.stage_started(stage, problem.horizon);
        let t0 = Instant::now();
        let builder = StageBuilder::new(problem, stage, &next)
            .map_err(|source| CompileError::Polya { stage, source })?;
        check_stage_size(&builder, problem, &next, stage, options.max_stage_rows)?;
        let stage_lp = builder
            .build(&state_set)
            .map_err(|source| CompileError::Polya { stage, source })?;
        let mplp_problem = stage_lp.mplp;
        let progress = |regions: usize, pending: usize| observer.region_found(regions, pending);
        let screening = (!options.no_row_screening).then_some(&stage_lp.screening);
        let (report, cost_to_go) = if options.intermediate_partitions {
            let solution = solve_stage(stage, &mplp_problem, screening, &options.mplp, &progress)?;
            let mut report = stage_report(stage, stage_lp.polya, &mplp_problem, &solution, t0);
            report.powers_reznick = powers_reznick_report(
                problem,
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
            let value = match mplp::solve_value_function(
                &mplp_problem,
                screening,
                &options.mplp,
                &progress,
            ) {
                Ok(v) => v,
                Err(MplpError::Infeasible) => return Err(CompileError::EmptyFeasibleSet { stage }),
                Err(source) => return Err(CompileError::Mplp { stage, source }),
            };
            let report = StageReport {
                stage,
                polya: stage_lp.polya,
                decision_variables: mplp_problem.nz(),
                mplp_rows: mplp_problem.g.len(),
                regions: value.pieces.len(),
                value_pieces: value.pieces.len(),
                feasible_set_rows: value.feasible_set.len(),
                mplp: value.stats.clone(),
                seconds: t0.elapsed().as_secs_f64(),
                powers_reznick: powers_reznick_report(
                    problem,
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
        observer.stage_finished(&report);
        stages.push(report);
        if options.keep_stage_mplps {
            stage_mplps.push((stage, mplp_problem));
        }
        next = cost_to_go;
    }
    let (box_lo, box_hi) = exploration_box(problem)?;
    let domain = HPolytope::from_box(&box_lo, &box_hi);
    let builder = StageBuilder::new(problem, 0, &next)
        .map_err(|source| CompileError::Polya { stage: 0, source })?;
    check_stage_size(&builder, problem, &next, 0, options.max_stage_rows)?;
    let layout = builder.layout().clone();
    let stage_lp = builder
        .build(&domain)
        .map_err(|source| CompileError::Polya { stage: 0, source })?;
    let (mplp, polya, screening) = (stage_lp.mplp, stage_lp.polya, stage_lp.screening);
    if options.keep_stage_mplps {
        stage_mplps.push((0, mplp.clone()));
    }
    Ok(FirstStage {
        robust_polys: stage_lp.robust_polys,
        mplp,
        screening,
        layout,
        polya,
        next,
        exploration_box: (box_lo, box_hi),
        stages,
        stage_mplps,
    })
}

fn solve_stage(
    stage: usize,
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<MplpSolution, CompileError> {
    match mplp::solve_screened(problem, screening, options, progress) {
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

/// Run the dynamic program and build the explicit controller.
pub fn compile(
    problem: &Problem,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<Compiled, CompileError> {
    let started = Instant::now();
    let first = backward_pass(problem, options, observer)?;
    observer.stage_started(0, problem.horizon);
    let t0 = Instant::now();
    let progress = |regions: usize, pending: usize| observer.region_found(regions, pending);
    let screening = (!options.no_row_screening).then_some(&first.screening);
    let solution = solve_stage(0, &first.mplp, screening, &options.mplp, &progress)?;
    let mut report0 = stage_report(0, first.polya, &first.mplp, &solution, t0);
    report0.powers_reznick = powers_reznick_report(
        problem,
        &first.robust_polys,
        centre_optimiser(&solution).as_ref(),
    );
    observer.stage_finished(&report0);
    let mut stages = first.stages;
    stages.push(report0);
    let controller = controller_from_first_stage(problem, &first.layout, &solution);
    // (Before the certificate, which is not part of the compile time.)
    let total_seconds = started.elapsed().as_secs_f64();
    let first_stage_certificate = options
        .certify
        .then(|| mplp::certify_screened(&first.mplp, Some(&first.screening), &solution));
    let report = BuildReport {
        name: problem.name.clone(),
        spec_hash: hex(&problem.canonical_hash()),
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
        exploration_box: first.exploration_box,
        stages,
        table_regions: controller.regions.len(),
        table_laws: controller.laws.len(),
        total_seconds,
        first_stage_certificate,
    };
    Ok(Compiled {
        controller,
        report,
        first_stage: solution,
        first_stage_mplp: first.mplp,
        first_stage_layout: first.layout,
        stage_mplps: first.stage_mplps,
    })
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
