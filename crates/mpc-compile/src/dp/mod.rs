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
//!
//! Files by role: `error` (why a build stops), `limits` (sizes refused before a stage is
//! built), `options`, `report` (reports and the build observer), `stage` (one stage's robust
//! mpLP), `backward` (the backward pass), `units` (units of work through their checkpoints),
//! `controller` (the first stage's solution as a controller), `build` ([`build_table`]: compile,
//! certificate, table bytes); [`compile`] is here.

mod backward;
mod build;
pub mod caps;
pub mod checkpoint;
mod controller;
mod error;
pub mod jobs;
mod limits;
mod options;
mod preset;
mod report;
pub mod rounding;
mod stage;
mod units;

use std::time::Instant;

pub(crate) use backward::exploration_box;
pub use backward::{
    backward_pass, piece_problems, terminal_cost_to_go, BackwardPass, FirstStage, StageMplp,
};
pub use build::{build_table, encode_certified, BuildError, BuiltTable, CertificateFailure};
pub(crate) use checkpoint::CheckpointError;
pub use checkpoint::{CheckpointMode, Checkpoints, UnitKey};
pub(crate) use controller::controller_from_first_stage;
pub use error::CompileError;
pub use limits::{
    DEFAULT_MAX_BOX_CORNERS, DEFAULT_MAX_MEMORY, DEFAULT_MAX_STAGE_ROWS, DEFAULT_MAX_WORK,
};
pub use options::CompileOptions;
pub(crate) use preset::OneStep;
pub use report::{
    BuildObserver, BuildReport, FirstStageChoice, FirstStageKind, PieceApproximation,
    PowersReznickReport, Silent, StageReport,
};
pub use stage::{CostToGo, PolyaRowStats, StageBuilder, StageLayout, StageLp};
pub(crate) use units::first_stage_cells;

use crate::controller::{ControllerPiece, ScheduledController, SCHEDULING_TOLERANCE};
use crate::mplp::{self, MplpSolution};
use crate::spec::{Norm, Problem};
use crate::table::{ApproximationRecord, StageBoundsRecord};
use crate::tolerances::TABLE_REGION_MEMBERSHIP;
use options::approximation_options;
use units::first_stage_unit;

/// One piece's first stage as solved: its explicit solution, its stage report and, for an
/// approximate spec, the approximation with the choice between it and the exact one.
type SolvedPiece = (MplpSolution, StageReport, Option<PieceApproximation>);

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
    /// The rounding certificate, one record per piece, of an `f32` table (empty for `f64`).
    pub rounding: Vec<crate::table::RoundingRecord>,
    /// The certified bounds of the intermediate stages of an approximate dynamic program
    /// (nz ≥ 3 with `[approximation]`, horizon ≥ 2): every piece's e_j of stages 1 … N − 1,
    /// from the stage reports (the table's stage bounds).
    pub stage_bounds: Option<StageBoundsRecord>,
}

/// The explicit solution of one piece's first stage.
impl Compiled {
    /// The table's precision and certificate sections (no signature): what `build` writes
    /// with [`crate::table::write_scheduled_table_tail`].
    pub fn tail(&self) -> crate::table::TailSections<'_> {
        crate::table::TailSections {
            approximation: (!self.approximation.is_empty())
                .then_some(self.approximation.as_slice()),
            signer: None,
            precision: if self.rounding.is_empty() {
                mpc_runtime::Precision::F64
            } else {
                mpc_runtime::Precision::F32
            },
            rounding: (!self.rounding.is_empty()).then_some(self.rounding.as_slice()),
            stage_bounds: self.stage_bounds.as_ref(),
        }
    }
}

/// The stage bounds of an approximate dynamic program from its stage reports: per piece, the
/// certified `bound_abs` of stages 1 … N − 1 (`None` when no stage was approximated).
pub(crate) fn stage_bounds_of(
    horizon: usize,
    pieces: usize,
    stages: &[StageReport],
) -> Option<StageBoundsRecord> {
    if horizon < 2 {
        return None;
    }
    let bounds = (0..pieces)
        .map(|p| {
            (1..horizon)
                .map(|j| {
                    stages
                        .iter()
                        .find(|s| s.stage == j && s.piece == p)
                        .and_then(|s| s.approximation.as_ref())
                        .map(|a| a.bound_abs)
                })
                .collect::<Option<Vec<f64>>>()
        })
        .collect::<Option<Vec<Vec<f64>>>>()?;
    Some(StageBoundsRecord { bounds })
}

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
    let solved: Vec<SolvedPiece> = pass
        .pieces
        .par_iter()
        .enumerate()
        .map(|(p, first)| {
            let unit = first_stage_unit(first, p, approximation.as_ref(), options, observer)?;
            // (An exact first stage kept in place of the approximation meets any tolerance.)
            let approximate_kept = unit
                .choice
                .as_ref()
                .is_some_and(|c| c.first_stage == FirstStageKind::Approximate);
            if let (Some(a), Some(report), true) =
                (&approximation, &unit.approximation, approximate_kept)
            {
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
            let approximation = unit
                .approximation
                .zip(unit.choice)
                .map(|(report, choice)| PieceApproximation { choice, report });
            Ok((unit.solution, unit.report, approximation))
        })
        .collect::<Result<_, CompileError>>()?;
    let stage_bounds = stage_bounds_of(problem.horizon, pass.pieces.len(), &pass.stages);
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
    // An f32 table stores the controller rounded to f32, with its rounding certificate.
    let (controller, rounding) = match problem.precision {
        mpc_runtime::Precision::F64 => (controller, Vec::new()),
        mpc_runtime::Precision::F32 => {
            let controller = caps::with_vertex_caps(&controller).map_err(CompileError::Caps)?;
            let rounded = controller.rounded_to_f32();
            let records = rounding::rounding_certificate(
                problem,
                &pass.next.feasible,
                &pass.pieces,
                rounding::ExactLaw::Known(&controller),
                &rounded,
            )
            .map_err(CompileError::Rounding)?;
            let limit = problem.max_rounding_violation;
            if let Some((piece, r)) = records
                .iter()
                .enumerate()
                .find(|(_, r)| r.violation > limit)
            {
                return Err(CompileError::RoundingViolation {
                    piece,
                    violation: r.violation,
                    limit,
                });
            }
            (rounded, records)
        }
    };
    let total_seconds = started.elapsed().as_secs_f64();
    let certificates: Vec<Option<mplp::RegionCertificate>> = solved
        .par_iter()
        .zip(&pass.pieces)
        .map(|((solution, _, reached), first)| {
            let exact_kept = reached
                .as_ref()
                .is_some_and(|r| r.choice.first_stage == FirstStageKind::Exact);
            options.certify.then(|| match &approximation {
                // An exact first stage, or one kept in place of the approximation.
                None => mplp::certify_screened(&first.mplp, Some(&first.screening), solution),
                Some(_) if exact_kept => {
                    mplp::certify_screened(&first.mplp, Some(&first.screening), solution)
                }
                // Against the bound the table will carry: the spec's tolerance, or the
                // larger bound a build under `--accept-bound` reached.
                Some(a) => {
                    let claimed = reached.as_ref().map_or_else(
                        || a.clone(),
                        |r| mplp::ApproximationOptions {
                            tolerance_abs: a.tolerance_abs.max(r.report.bound_abs),
                            tolerance_rel: a.tolerance_rel.max(r.report.bound_rel),
                            ..a.clone()
                        },
                    );
                    if first.mplp.nx() == 2 {
                        mplp::certify_approximation(&first.mplp, solution, &claimed)
                    } else {
                        mplp::envelope::certify_solution(&first.mplp, solution, &claimed)
                    }
                }
            })
        })
        .collect();
    let region_counts: Vec<usize> = solved.iter().map(|(s, _, _)| s.regions.len()).collect();
    let approximation_reports: Vec<PieceApproximation> =
        solved.iter().filter_map(|(_, _, a)| a.clone()).collect();
    // The spec's tolerances and the piece's bound: the approximation's certified one, or 0
    // and 0 where the exact first stage is kept (the report's bound says so already).
    let records: Vec<ApproximationRecord> = match &problem.approximation {
        None => Vec::new(),
        Some(a) => approximation_reports
            .iter()
            .map(|r| ApproximationRecord {
                tolerance_abs: a.tolerance_abs,
                tolerance_rel: a.tolerance_rel,
                bound_abs: r.report.bound_abs,
                bound_rel: r.report.bound_rel,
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
        spec_hash: crate::encoding::hex(&spec_hash),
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
        rounding,
        stage_bounds,
    })
}
