//! `mpc-compile run-part`: one unit of a build (one job of a cluster job array).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use mpc_compile::dp::jobs::{run_part, PartOutcome};
use mpc_compile::dp::{CheckpointMode, CompileOptions};

use super::build::{open_work_dir, Bars};
use super::files::load_spec;

/// Options that change what the parts compute: `run-part` and `merge` must be given the
/// same ones (a checkpoint written under others is not trusted).
#[derive(Debug, clap::Args)]
pub(super) struct PartOptions {
    /// Read every Pólya row in every LP (as `build --no-row-screening`).
    #[arg(long = "no-row-screening", action = clap::ArgAction::SetFalse)]
    row_screening: bool,
    /// Refuse a stage whose LP would have more Pólya rows than this (as `build`).
    #[arg(long, default_value_t = mpc_compile::dp::DEFAULT_MAX_STAGE_ROWS)]
    max_stage_rows: usize,
}

impl PartOptions {
    pub(super) fn compile_options(&self) -> CompileOptions {
        CompileOptions {
            row_screening: self.row_screening,
            max_stage_rows: self.max_stage_rows,
            ..CompileOptions::default()
        }
    }
}

/// Arguments of `run-part`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Problem specification (see docs/spec.md).
    spec: PathBuf,
    /// Work directory: the previous stage's checkpoints are read there, this part's written.
    #[arg(long, value_name = "DIR")]
    work_dir: PathBuf,
    /// Stage j (`plan`'s "stage"; N − 1 first, 0 last).
    #[arg(long)]
    stage: usize,
    /// Part of the stage (`plan`'s "part"; a job array's task id).
    #[arg(long)]
    part: usize,
    #[command(flatten)]
    options: PartOptions,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let problem = load_spec(&args.spec)?;
    let options = args.options.compile_options();
    let checkpoints = open_work_dir(&args.work_dir, CheckpointMode::Resume, &problem, &options)?;
    let bars = Bars::new(1, 1);
    let outcome = run_part(
        &problem,
        &options,
        &checkpoints,
        args.stage,
        args.part,
        &bars,
    )
    .with_context(|| format!("{}", args.spec.display()))?;
    bars.finish();
    match outcome {
        PartOutcome::AlreadyDone => eprintln!(
            "stage {} part {}: already done (valid checkpoint in {})",
            args.stage,
            args.part,
            args.work_dir.display()
        ),
        PartOutcome::CellExplored { regions, seconds } => eprintln!(
            "stage {} part {}: grid cell explored, {regions} regions, {seconds:.2} s -> {}",
            args.stage,
            args.part,
            args.work_dir.display()
        ),
        PartOutcome::CellEmpty => eprintln!(
            "stage {} part {}: nothing to explore in this cell (its mpLP is not split this \
             far, or the combination explores it under a larger box) -> {}",
            args.stage,
            args.part,
            args.work_dir.display()
        ),
        PartOutcome::Computed(r) => eprintln!(
            "stage {} part {}: {} regions, {} value pieces, {:.2} s -> {}",
            args.stage,
            args.part,
            r.regions,
            r.value_pieces,
            r.seconds,
            args.work_dir.display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}
