//! A build as separate units of work: the plan of stages and parts, one part run on its
//! own (a cluster job), the table merged from the parts' checkpoints (docs/cluster.md).
//!
//! A part is the mpLP of one (stage, scheduling piece); the parts of a stage are
//! independent, stage `j` needs every part of stage `j + 1`. Each part reads what it needs
//! from the work directory and writes its own checkpoint, so the merged table is the one
//! `build` writes, byte for byte ([`super::compile`] with [`CheckpointMode::Require`]).

use serde::Serialize;

use super::checkpoint::{FirstStageUnit, StageUnit};
use super::{
    approximation_options, combine_pieces, first_stage, first_stage_unit, piece_problems,
    required_or_resumed, stage_unit, terminal_cost_to_go, unit_key, BuildObserver, CheckpointMode,
    Checkpoints, CompileError, CompileOptions, CostToGo, StageReport,
};
use crate::geometry::HPolytope;
use crate::spec::Problem;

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
    /// Checkpoint file it writes, relative to the work directory.
    pub checkpoint: String,
}

/// The plan of `problem` (`checkpoints` names the files).
pub fn plan(problem: &Problem, checkpoints: &Checkpoints) -> Plan {
    let pieces = piece_problems_count(problem);
    let stages = (0..problem.horizon)
        .rev()
        .map(|stage| PlannedStage {
            stage,
            after: (stage + 1 < problem.horizon).then_some(stage + 1),
            parts: (0..pieces)
                .map(|piece| PlannedPart {
                    part: piece,
                    piece,
                    checkpoint: checkpoints
                        .path(unit_key(stage, piece))
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                })
                .collect(),
        })
        .collect();
    Plan {
        name: problem.name.clone(),
        spec_hash: crate::spec::hex(&problem.canonical_hash()),
        compiler_version: env!("CARGO_PKG_VERSION").to_string(),
        checkpoint_format: super::checkpoint::CHECKPOINT_FORMAT,
        horizon: problem.horizon,
        pieces,
        stages,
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
    let pieces = piece_problems_count(problem);
    if stage >= problem.horizon || part >= pieces {
        return Err(CompileError::NoSuchUnit {
            stage,
            part,
            horizon: problem.horizon,
            last_stage: problem.horizon - 1,
            pieces,
            last_part: pieces - 1,
        });
    }
    let key = unit_key(stage, part);
    let done = if stage == 0 {
        checkpoints.load::<FirstStageUnit>(key).map(|u| u.is_some())
    } else {
        checkpoints.load::<StageUnit>(key).map(|u| u.is_some())
    };
    match done {
        Ok(true) => return Ok(PartOutcome::AlreadyDone),
        Ok(false) => {}
        Err(e) => observer.warning(&format!("{e}; ignored, the part is computed again")),
    }
    let next = next_stage(problem, stage, checkpoints, observer)?;
    let options = CompileOptions {
        checkpoints: Some(checkpoints.with_mode(CheckpointMode::Write)),
        keep_stage_mplps: false,
        ..options.clone()
    };
    let sub = piece_problems(problem).swap_remove(part);
    let report = if stage == 0 {
        let first = first_stage(problem, part, sub, &next, &options)?;
        let approximation = approximation_options(problem);
        first_stage_unit(&first, part, approximation.as_ref(), &options, observer)?.report
    } else {
        let state_set = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
            .remove_redundant(1e-9);
        stage_unit(&sub, part, stage, &next, &state_set, &options, observer)?.report
    };
    Ok(PartOutcome::Computed(Box::new(report)))
}

/// `J_{j+1}`, `X_{j+1}` for stage `stage`: the terminal cost at `N − 1`, else the
/// combination of every part of stage `j + 1` read from its checkpoint (all required).
fn next_stage(
    problem: &Problem,
    stage: usize,
    checkpoints: &Checkpoints,
    observer: &dyn BuildObserver,
) -> Result<CostToGo, CompileError> {
    if stage + 1 == problem.horizon {
        return terminal_cost_to_go(problem);
    }
    let required = checkpoints.with_mode(CheckpointMode::Require);
    let parts = (0..piece_problems_count(problem))
        .map(|piece| {
            let unit = unit_key(stage + 1, piece);
            match required_or_resumed::<StageUnit>(&required, unit, observer)? {
                Some(u) => Ok(u.cost_to_go),
                // (Require mode reports a missing file as an error; kept total anyway.)
                None => Err(CompileError::MissingUnit {
                    stage: stage + 1,
                    piece,
                    reason: "missing".into(),
                }),
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    combine_pieces(stage + 1, &parts)
}
