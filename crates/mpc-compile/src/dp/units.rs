//! The units of a build and their checkpoints: each (stage, piece) mpLP and each grid cell of
//! an exact first stage has a key, is read from the work directory when a valid checkpoint is
//! there, and is written to it when computed. [`super::jobs`] runs the same units one by one.

use std::time::Instant;

use serde::Serialize;

use super::backward::{piece_stage, solve_stage_cells, FirstStage, PieceStage};
use super::checkpoint;
use super::report::{centre_optimiser, powers_reznick_report, stage_report};
use super::{
    exploration_box, BuildObserver, CheckpointMode, Checkpoints, CompileError, CompileOptions,
    CostToGo, FirstStageChoice, FirstStageKind, UnitKey,
};
use crate::geometry::HPolytope;
use crate::mplp;
use crate::spec::Problem;

/// The key of the whole mpLP of (stage, piece).
pub(super) fn unit_key(stage: usize, piece: usize) -> UnitKey {
    UnitKey {
        stage: stage as u32,
        piece: piece as u32,
        part: None,
    }
}

/// The key of grid cell `cell` of the first-stage mpLP of `piece`.
pub(super) fn cell_key(piece: usize, cell: usize) -> UnitKey {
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
pub(super) fn known_cells(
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
pub(super) fn resumed<T: serde::de::DeserializeOwned>(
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
pub(super) fn required_or_resumed<T: serde::de::DeserializeOwned>(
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
pub(super) fn store_checkpoint<T: Serialize>(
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
pub(super) fn stage_unit(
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
    store_checkpoint(options, key, &unit)?;
    Ok(computed)
}

/// Solve the first stage of piece `p` explicitly (exact, or approximate when `approximation`
/// is given, then replaced by the exact one when that has no more regions:
/// [`no_larger_than_exact`]), through the work directory.
pub(super) fn first_stage_unit(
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
    let screening = options.row_screening.then_some(&first.screening);
    let (solution, approximation, choice) = match approximation {
        None => {
            let cells = mplp::grid_cells(first.mplp.nx());
            let cell_check = checkpoint::FirstStageCheck::new(p, &first.mplp, None, cells, options);
            let known = known_cells(cells, p, &cell_check, options, observer)?;
            // Each cell explored here is checkpointed as it finishes (a resumed build
            // explores only the cells it lacks).
            let write_error = std::sync::Mutex::new(None);
            let explored = |cell: usize, outcome: &mplp::CellOutcome| {
                if let Err(e) = store_checkpoint(options, cell_key(p, cell), outcome) {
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
            (solved?, None, None)
        }
        Some(a) => {
            let (approximate, mut report) = if first.mplp.nx() == 2 {
                mplp::approximate_screened(&first.mplp, screening, a)
                    .map_err(|source| CompileError::Approximation { piece: p, source })?
            } else {
                // Past two states: the envelope in n dimensions, its simplices merged into regions.
                let options = super::options::first_stage_envelope_options(&first.problem, a);
                let progress = |event| observer.envelope_progress(0, &event);
                let envelope = mplp::envelope::envelope_with_progress(
                    &first.mplp,
                    screening,
                    &options,
                    &progress,
                )
                .map_err(|source| CompileError::Envelope {
                    stage: 0,
                    piece: p,
                    source,
                })?;
                let merge_started = Instant::now();
                let solution = envelope
                    .solution_with_progress(&first.mplp, screening, &options, &progress)
                    .map_err(|source| CompileError::Envelope {
                        stage: 0,
                        piece: p,
                        source,
                    })?;
                let mut report = envelope.first_stage_report(&options);
                report.merge_seconds = merge_started.elapsed().as_secs_f64();
                (solution, report)
            };
            let (solution, choice) =
                no_larger_than_exact(first, p, approximate, &mut report, options, observer);
            (solution, Some(report), Some(choice))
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
        choice,
    };
    store_checkpoint(options, key, &unit)?;
    Ok(unit)
}

/// Pieces of the domain the exact first stage's exploration may process per region of the
/// approximation it is compared with ([`no_larger_than_exact`]).
const EXACT_PIECES_PER_REGION: usize = 500;

/// The first stage of piece `p` that the table holds, given its approximation: the exact
/// mpLP's partition when it has no more regions than `approximate` (a tie goes to the exact
/// one: its cost is the optimum), else `approximate`. The exact mpLP is explored with a
/// budget of `approximate`'s region count and stopped as soon as it passes it
/// ([`mplp::solve_screened_within`]), so the extra work is that of at most as many regions
/// as the approximation has. When the exact one is kept, `report` says so the table's way:
/// its regions, bound 0 and 0. An exact exploration that fails keeps the approximation,
/// with a warning and the error in the choice.
fn no_larger_than_exact(
    first: &FirstStage,
    p: usize,
    approximate: mplp::MplpSolution,
    report: &mut mplp::ApproximationReport,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> (mplp::MplpSolution, FirstStageChoice) {
    let budget = approximate.regions.len();
    // (The envelope's report counts simplices; a flat one has no region.)
    report.regions = budget;
    let t0 = Instant::now();
    let progress = |regions: usize, pending: usize| observer.region_found(regions, pending);
    let screening = options.row_screening.then_some(&first.screening);
    // One part: the grid of parts of a large mpLP explores a region that crosses part
    // boundaries once in each part it meets, work a budgeted exploration need not do; the
    // pieces are solved in parallel anyway.
    // At most EXACT_PIECES_PER_REGION pieces per region of the budget: an exploration that
    // fragments past that (degenerate LPs split the domain into many pieces per region) is
    // taken as past the budget instead of running to the general piece limit.
    let attempt_pieces = exact_attempt_pieces(options.mplp.max_pieces, budget);
    let mplp_options = mplp::MplpOptions {
        parallel_min_rows: usize::MAX,
        max_pieces: attempt_pieces,
        ..options.mplp.clone()
    };
    let exact =
        mplp::solve_screened_within(&first.mplp, screening, &mplp_options, &progress, budget);
    let mut choice = FirstStageChoice {
        first_stage: FirstStageKind::Approximate,
        approximate_regions: budget,
        exact_regions: None,
        exact_seconds: t0.elapsed().as_secs_f64(),
        exact_error: None,
    };
    match classify_exact_attempt(exact, options.mplp.max_pieces) {
        ExactAttempt::Kept(exact) => {
            choice.first_stage = FirstStageKind::Exact;
            choice.exact_regions = Some(exact.regions.len());
            report.regions = exact.regions.len();
            report.bound_abs = 0.0;
            report.bound_rel = 0.0;
            (exact, choice)
        }
        ExactAttempt::Larger(why) => {
            choice.exact_error = why;
            (approximate, choice)
        }
        ExactAttempt::Failed(e) => {
            observer.warning(&format!(
                "piece {p}: the exact first stage, explored to compare its size with the \
                 approximation's {budget} regions, failed ({e}); the approximation is kept"
            ));
            choice.exact_error = Some(e.to_string());
            (approximate, choice)
        }
    }
}

/// The piece limit of the exact attempt: the general one, or EXACT_PIECES_PER_REGION per
/// region of the approximation's `budget`, whichever is smaller.
fn exact_attempt_pieces(max_pieces: usize, budget: usize) -> usize {
    max_pieces.min(EXACT_PIECES_PER_REGION.saturating_mul(budget.max(1)))
}

/// What the exact attempt of [`no_larger_than_exact`] ended with.
#[derive(Debug)]
enum ExactAttempt {
    /// It finished within the budget: the table holds it.
    Kept(mplp::MplpSolution),
    /// It passed the region budget, or the attempt's own piece cap (with why): larger.
    Larger(Option<String>),
    /// It failed otherwise (the general piece limit included): the approximation is kept,
    /// with a warning.
    Failed(mplp::MplpError),
}

/// Classify the exact attempt's outcome; `max_pieces` is the general piece limit, which a
/// [`mplp::MplpError::PieceLimit`] below it shows to be the attempt's own cap.
fn classify_exact_attempt(
    exact: Result<mplp::MplpSolution, mplp::MplpError>,
    max_pieces: usize,
) -> ExactAttempt {
    match exact {
        Ok(exact) => ExactAttempt::Kept(exact),
        Err(mplp::MplpError::RegionBudget { .. }) => ExactAttempt::Larger(None),
        Err(mplp::MplpError::PieceLimit { limit }) if limit < max_pieces => {
            ExactAttempt::Larger(Some(format!(
                "stopped after {limit} pieces ({EXACT_PIECES_PER_REGION} per region of the \
                 approximation) without finishing: taken as larger"
            )))
        }
        Err(e) => ExactAttempt::Failed(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exact_attempt_is_capped_per_region_of_the_budget() {
        assert_eq!(
            exact_attempt_pieces(2_000_000, 10),
            10 * EXACT_PIECES_PER_REGION
        );
        assert_eq!(exact_attempt_pieces(2_000_000, 0), EXACT_PIECES_PER_REGION);
        assert_eq!(exact_attempt_pieces(1_000, 10), 1_000);
        assert_eq!(exact_attempt_pieces(usize::MAX, usize::MAX), usize::MAX);
    }

    #[test]
    fn the_attempt_cap_means_larger_and_the_general_limit_a_failure() {
        let general = 2_000_000;
        let capped = exact_attempt_pieces(general, 4);
        match classify_exact_attempt(Err(mplp::MplpError::PieceLimit { limit: capped }), general) {
            ExactAttempt::Larger(Some(why)) => {
                assert!(why.contains(&format!("{capped} pieces")), "{why}");
                assert!(why.contains("taken as larger"), "{why}");
            }
            other => panic!("the attempt's own cap is not a failure: {other:?}"),
        }
        assert!(matches!(
            classify_exact_attempt(Err(mplp::MplpError::PieceLimit { limit: general }), general),
            ExactAttempt::Failed(mplp::MplpError::PieceLimit { .. })
        ));
        assert!(matches!(
            classify_exact_attempt(Err(mplp::MplpError::RegionBudget { limit: 4 }), general),
            ExactAttempt::Larger(None)
        ));
    }
}
