//! A build as separate units of work: the plan of stages and parts, one part run on its
//! own (a cluster job), the table merged from the parts' checkpoints (docs/cluster.md).
//!
//! A part of stage `j ≥ 1` is the mpLP of one (stage, scheduling piece); a part of the
//! exact first stage is one cell of the fixed grid its mpLP's domain is explored in
//! ([`crate::mplp::grid_cells`]), part `piece · cells + cell`. The parts of a stage are
//! independent, stage `j` needs every part of stage `j + 1`. Each part reads what it needs
//! from the work directory and writes its own checkpoint; the cells of a first-stage piece
//! are combined where the table is written, by the code `build` combines them with, so the
//! merged table is the one `build` writes, byte for byte ([`super::compile`] with
//! [`CheckpointMode::Require`]).

use serde::Serialize;

use super::backward::{combine_pieces, first_stage, piece_problems, terminal_cost_to_go};
use super::checkpoint::{
    check_cell, check_first_stage_unit, check_stage_unit, FirstStageCheck, FirstStageUnit,
    StageCheck, StageUnit,
};
use super::options::approximation_options;
use super::units::{cell_key, first_stage_unit, required_or_resumed, stage_unit, unit_key};
use super::{
    BuildObserver, CheckpointMode, Checkpoints, CompileError, CompileOptions, CostToGo,
    StageReport, UnitKey,
};
use crate::geometry::HPolytope;
use crate::mplp::{explore_cell, CellOutcome};
use crate::spec::Problem;
use crate::tolerances::DP_STATE_SET_REDUNDANCY;

/// The units of a build, in the order they must run (`mpc-compile plan`).
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    /// Problem name.
    pub name: String,
    /// SHA-256 of the canonical spec (hex): the checkpoints' key.
    pub spec_hash: String,
    /// Version of the compiler that writes the checkpoints.
    pub compiler_version: String,
    /// Checkpoint layout version.
    pub checkpoint_format: u32,
    /// Horizon N.
    pub horizon: usize,
    /// Scheduling pieces.
    pub pieces: usize,
    /// Stages N−1 … 0; each needs every part of the one before it in this list.
    pub stages: Vec<PlannedStage>,
}

/// One stage of a [`Plan`].
#[derive(Clone, Debug, Serialize)]
pub struct PlannedStage {
    /// Stage j (0 = first stage, whose regions form the table).
    pub stage: usize,
    /// The stage whose parts must all be done first (None for N − 1).
    pub after: Option<usize>,
    /// Its parts, `--part 0 … parts.len() − 1`.
    pub parts: Vec<PlannedPart>,
}

/// One part of a stage.
#[derive(Clone, Debug, Serialize)]
pub struct PlannedPart {
    /// Index given to `run-part --part`.
    pub part: usize,
    /// Scheduling piece whose mpLP it solves.
    pub piece: usize,
    /// Grid cell of the piece's first-stage mpLP it explores (None: the whole mpLP).
    pub cell: Option<usize>,
    /// Checkpoint file it writes, relative to the work directory.
    pub checkpoint: String,
}

/// The plan of `problem` (`checkpoints` names the files).
pub fn plan(problem: &Problem, checkpoints: &Checkpoints) -> Result<Plan, CompileError> {
    let pieces = piece_problems_count(problem);
    let units = Units::of(problem)?;
    let stages = (0..problem.horizon)
        .rev()
        .map(|stage| PlannedStage {
            stage,
            after: (stage + 1 < problem.horizon).then_some(stage + 1),
            parts: (0..units.parts(stage))
                .map(|part| {
                    let (piece, cell) = units.of_part(stage, part);
                    PlannedPart {
                        part,
                        piece,
                        cell,
                        checkpoint: checkpoints
                            .path(units.key(stage, part))
                            .file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                    }
                })
                .collect(),
        })
        .collect();
    Ok(Plan {
        name: problem.name.clone(),
        spec_hash: crate::encoding::hex(&problem.canonical_hash()),
        compiler_version: env!("CARGO_PKG_VERSION").to_string(),
        checkpoint_format: super::checkpoint::CHECKPOINT_FORMAT,
        horizon: problem.horizon,
        pieces,
        stages,
    })
}

/// How the stages of a problem are cut into parts.
struct Units {
    pieces: usize,
    /// Cells per piece of the first stage (1 when approximate: the whole mpLP).
    first_stage_cells: usize,
    exact_first_stage: bool,
}

impl Units {
    fn of(problem: &Problem) -> Result<Self, CompileError> {
        Ok(Self {
            pieces: piece_problems_count(problem),
            first_stage_cells: super::first_stage_cells(problem)?,
            exact_first_stage: problem.approximation.is_none(),
        })
    }

    /// Parts of `stage`.
    fn parts(&self, stage: usize) -> usize {
        if stage == 0 {
            self.pieces * self.first_stage_cells
        } else {
            self.pieces
        }
    }

    /// (piece, cell) of part `part` of `stage`.
    fn of_part(&self, stage: usize, part: usize) -> (usize, Option<usize>) {
        if stage == 0 && self.exact_first_stage {
            (
                part / self.first_stage_cells,
                Some(part % self.first_stage_cells),
            )
        } else {
            (part, None)
        }
    }

    /// The checkpoint key of part `part` of `stage`.
    fn key(&self, stage: usize, part: usize) -> UnitKey {
        match self.of_part(stage, part) {
            (piece, Some(cell)) => cell_key(piece, cell),
            (piece, None) => unit_key(stage, piece),
        }
    }
}

/// Scheduling pieces of `problem` (one for the whole simplex), as [`piece_problems`].
fn piece_problems_count(problem: &Problem) -> usize {
    problem.scheduling.pieces.len()
}

/// What [`run_part`] did.
#[derive(Debug)]
pub enum PartOutcome {
    /// The part was computed and its checkpoint written.
    Computed(Box<StageReport>),
    /// A grid cell of a first-stage mpLP was explored and its partial written.
    CellExplored {
        /// Critical regions found in the cell (before the combination).
        regions: usize,
        /// Wall time in seconds.
        seconds: f64,
    },
    /// The cell is not part of its mpLP's grid (the mpLP is too small to be split, or
    /// the cell's exploration must be repeated under a larger box by the combination);
    /// its marker was written.
    CellEmpty,
    /// A valid checkpoint was there already; nothing was computed.
    AlreadyDone,
}

/// Run one part: stage `stage`, part `part` (its scheduling piece), reading `J_{j+1}`,
/// `X_{j+1}` from the checkpoints of every part of stage `j + 1` and writing its own.
/// A part whose valid checkpoint exists is not computed again (a requeued job is harmless).
pub fn run_part(
    problem: &Problem,
    options: &CompileOptions,
    checkpoints: &Checkpoints,
    stage: usize,
    part: usize,
    observer: &dyn BuildObserver,
) -> Result<PartOutcome, CompileError> {
    options.validate()?;
    let pieces = piece_problems_count(problem);
    let units = Units::of(problem)?;
    if stage >= problem.horizon || part >= units.parts(stage) {
        return Err(CompileError::NoSuchUnit {
            stage,
            part,
            horizon: problem.horizon,
            last_stage: problem.horizon - 1,
            pieces,
            last_part: units.parts(stage.min(problem.horizon - 1)) - 1,
        });
    }
    let key = units.key(stage, part);
    let (piece, cell) = units.of_part(stage, part);
    // What the part's own checkpoint is checked against comes first: a part is done only
    // when its checkpoint is valid, payload included (one that is not would be refused by
    // the next stage's parts and by merge, and its job would never compute it again).
    let next = next_stage(problem, stage, checkpoints, options, observer)?;
    let options = CompileOptions {
        checkpoints: Some(checkpoints.with_mode(CheckpointMode::Write)),
        keep_stage_mplps: false,
        ..options.clone()
    };
    let sub = piece_problems(problem).swap_remove(piece);
    let already_done = |done: Result<bool, super::CheckpointError>| match done {
        Ok(done) => done,
        Err(e) => {
            observer.warning(&format!("{e}; ignored, the part is computed again"));
            false
        }
    };
    if stage == 0 {
        let first = first_stage(problem, piece, sub, &next, &options)?;
        let approximation = approximation_options(problem);
        if let Some(cell) = cell {
            let cells = units.first_stage_cells;
            let check = FirstStageCheck::new(piece, &first.mplp, None, cells, &options);
            let done = checkpoints.load_checked::<CellOutcome>(key, |c| check_cell(c, &check));
            if already_done(done.map(|u| u.is_some())) {
                return Ok(PartOutcome::AlreadyDone);
            }
            let t0 = std::time::Instant::now();
            let screening = options.row_screening.then_some(&first.screening);
            let progress = |regions: usize, pending: usize| observer.region_found(regions, pending);
            let outcome = explore_cell(&first.mplp, screening, &options.mplp, cell, &progress)
                .map_err(|source| CompileError::Mplp { stage: 0, source })?;
            checkpoints
                .store(key, &outcome)
                .map_err(CompileError::Checkpoint)?;
            return Ok(match outcome {
                CellOutcome::Explored(partial) => PartOutcome::CellExplored {
                    regions: partial.regions.len(),
                    seconds: t0.elapsed().as_secs_f64(),
                },
                CellOutcome::BoxTooSmall | CellOutcome::Outside => PartOutcome::CellEmpty,
            });
        }
        let check = FirstStageCheck::new(piece, &first.mplp, approximation.as_ref(), 1, &options);
        let done =
            checkpoints.load_checked::<FirstStageUnit>(key, |u| check_first_stage_unit(u, &check));
        if already_done(done.map(|u| u.is_some())) {
            return Ok(PartOutcome::AlreadyDone);
        }
        let report =
            first_stage_unit(&first, piece, approximation.as_ref(), &options, observer)?.report;
        return Ok(PartOutcome::Computed(Box::new(report)));
    }
    let state_set = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
        .remove_redundant(DP_STATE_SET_REDUNDANCY);
    let check = StageCheck {
        problem: &sub,
        stage,
        piece,
        next: &next,
        state_set: &state_set,
        options: &options,
    };
    let done = checkpoints.load_checked::<StageUnit>(key, |u| check_stage_unit(u, &check));
    if already_done(done.map(|u| u.is_some())) {
        return Ok(PartOutcome::AlreadyDone);
    }
    let report = stage_unit(&sub, piece, stage, &next, &state_set, &options, observer)?.report;
    Ok(PartOutcome::Computed(Box::new(report)))
}

/// `J_{j+1}`, `X_{j+1}` for stage `stage`: the terminal cost at `N − 1`, else the
/// combination of every part of stage `j + 1` read from its checkpoint (all required), each
/// checked against the stage after it ([`check_stage_unit`]), so stages `N − 1 … j + 1` are
/// read in turn from the terminal cost on.
fn next_stage(
    problem: &Problem,
    stage: usize,
    checkpoints: &Checkpoints,
    options: &CompileOptions,
    observer: &dyn BuildObserver,
) -> Result<CostToGo, CompileError> {
    use rayon::prelude::*;
    let mut next = terminal_cost_to_go(problem)?;
    if stage + 1 >= problem.horizon {
        return Ok(next);
    }
    let required = checkpoints.with_mode(CheckpointMode::Require);
    let subs = piece_problems(problem);
    let state_set = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
        .remove_redundant(DP_STATE_SET_REDUNDANCY);
    for later in (stage + 1..problem.horizon).rev() {
        let parts = subs
            .par_iter()
            .enumerate()
            .map(|(piece, sub)| {
                let check = StageCheck {
                    problem: sub,
                    stage: later,
                    piece,
                    next: &next,
                    state_set: &state_set,
                    options,
                };
                let check = |u: &StageUnit| check_stage_unit(u, &check);
                let unit = unit_key(later, piece);
                match required_or_resumed::<StageUnit>(&required, unit, observer, &check)? {
                    Some(u) => Ok(u.cost_to_go),
                    // (Require mode reports a missing file as an error; kept total anyway.)
                    None => Err(CompileError::MissingUnit {
                        stage: later,
                        piece,
                        part: piece,
                        reason: "missing".into(),
                    }),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        next = combine_pieces(later, &parts)?;
    }
    Ok(next)
}
