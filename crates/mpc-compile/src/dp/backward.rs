//! The backward pass: the terminal cost-to-go, then stages `N−1 … 1` (each a robust mpLP per
//! scheduling piece, through [`super::units`] so a unit can come from its checkpoint), then
//! the first-stage mpLP of every piece, built but not solved.

use std::time::Instant;

use super::limits::{check_box_corners, check_stage_size};
use super::report::{centre_optimiser, powers_reznick_report, stage_report};
use super::units::stage_unit;
use super::{
    BuildObserver, CompileError, CompileOptions, CostToGo, PolyaRowStats, StageBuilder,
    StageLayout, StageReport,
};
use crate::geometry::HPolytope;
use crate::mplp::{self, Mplp, MplpError, MplpOptions, MplpSolution, RowScreening};
use crate::spec::{Norm, Problem};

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
/// solved explicitly (by [`compile`](super::compile)) or pointwise (by verification).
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
pub(super) struct PieceStage {
    pub(super) report: StageReport,
    pub(super) cost_to_go: CostToGo,
    pub(super) mplp: Option<Mplp>,
}

/// One piece of stage `stage ≥ 1`: build the robust mpLP of the restricted problem given
/// `J_{j+1}`, `X_{j+1}` and solve its value function.
pub(super) fn piece_stage(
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
    let screening = options.row_screening.then_some(&stage_lp.screening);
    let (mut report, cost_to_go) = if let Some(envelope_options) =
        super::options::stage_envelope_options(sub)
    {
        let parts = StageParts {
            mplp: &mplp_problem,
            screening: &stage_lp.screening,
            polya: stage_lp.polya,
            robust_polys: &stage_lp.robust_polys,
            started: t0,
        };
        approximate_stage(
            sub,
            piece,
            stage,
            parts,
            &envelope_options,
            options,
            observer,
        )?
    } else if options.intermediate_partitions {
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

            approximation: None,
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

/// What [`approximate_stage`] reads of a stage LP.
struct StageParts<'a> {
    mplp: &'a Mplp,
    screening: &'a mplp::RowScreening,
    polya: PolyaRowStats,
    robust_polys: &'a [crate::polya::HomogeneousPoly],
    /// When the stage's work started (its report's seconds count from here).
    started: Instant,
}

/// Past two states: J̃_j and X̃_j of one piece's stage mpLP by the envelope method
/// ([`mplp::envelope`]), refused when the budget is reached before the tolerance (unless the
/// bound is accepted).
fn approximate_stage(
    sub: &Problem,
    piece: usize,
    stage: usize,
    stage_lp: StageParts<'_>,
    envelope_options: &mplp::envelope::EnvelopeOptions,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<(StageReport, CostToGo), CompileError> {
    let mplp_problem = stage_lp.mplp;
    let envelope = mplp::envelope::envelope_with_progress(
        mplp_problem,
        options.row_screening.then_some(stage_lp.screening),
        envelope_options,
        &|event| observer.envelope_progress(stage, &event),
    )
    .map_err(|source| match source {
        mplp::envelope::EnvelopeError::EmptySet => CompileError::EmptyFeasibleSet { stage },
        source => CompileError::Envelope {
            stage,
            piece,
            source,
        },
    })?;
    let r = &envelope.report;
    if !r.within_tolerance && !options.accept_bound {
        return Err(CompileError::StageApproximationBudget {
            stage,
            piece,
            max_pieces: envelope_options.max_simplices,
            simplices: r.simplices,
            stalled: if r.stalled { " (stalled)" } else { "" },
            bound_abs: r.bound_abs,
            tolerance_abs: envelope_options.tolerance_abs,
            tolerance_rel: envelope_options.tolerance_rel,
        });
    }
    let mut r = r.clone();
    if options.certify {
        let cert = mplp::envelope::certify_stage(mplp_problem, &envelope, envelope_options);
        if !cert.passed() {
            return Err(CompileError::StageCertificate {
                stage,
                piece,
                failures: cert.failures,
                simplices: cert.simplices,
                max_excess: cert.max_excess,
            });
        }
        // The bound the table stores must be at least the certified excess: a table is
        // refused rather than stored with a larger bound, so its bytes do not depend on
        // `--certify`.
        if !cert.bound_holds(r.bound_abs) {
            return Err(CompileError::StageBoundNotCertified {
                stage,
                piece,
                bound: r.bound_abs,
                certified: cert.certified_bound,
                slack: cert.bound_slack,
            });
        }
        r.certificate = Some(cert);
    }
    let pieces = envelope.value_pieces();
    let report = StageReport {
        stage,
        piece,
        polya: stage_lp.polya,
        decision_variables: mplp_problem.nz(),
        mplp_rows: mplp_problem.g.len(),
        regions: r.simplices,
        value_pieces: pieces.len(),
        feasible_set_rows: envelope.set.len(),
        mplp: mplp::MplpStats::default(),
        seconds: stage_lp.started.elapsed().as_secs_f64(),
        powers_reznick: powers_reznick_report(
            sub,
            stage_lp.robust_polys,
            Some(&envelope.centre_sample()),
        ),
        approximation: Some(r),
    };
    Ok((
        report,
        CostToGo {
            pieces,
            feasible: envelope.set,
        },
    ))
}

/// `J_j = max_P J_{j,P}` and `X_j = ∩_P X_{j,P}`: the pieces' affine pieces side by side
/// (exact duplicates once, first occurrence kept) and their rows intersected.
pub(super) fn combine_pieces(stage: usize, parts: &[CostToGo]) -> Result<CostToGo, CompileError> {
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
    options.validate()?;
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
pub(super) fn first_stage(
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

pub(super) fn solve_stage(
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
pub(super) fn solve_stage_cells(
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
