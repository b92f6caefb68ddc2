//! `mpc-compile merge`: the table from the checkpoints of every part, byte for byte the
//! table `build` writes.

use std::path::PathBuf;
use std::process::ExitCode;

use mpc_compile::dp::{self, CheckpointMode};

use super::build::{open_work_dir, paths, write_built, write_options, Bars};
use super::files::load_spec;
use super::run_part::PartOptions;

/// Arguments of `merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Problem specification (see docs/spec.md).
    spec: PathBuf,
    /// Work directory holding a checkpoint of every part of `plan`.
    #[arg(long, value_name = "DIR")]
    work_dir: PathBuf,
    /// Output table (written atomically).
    #[arg(short, long)]
    output: PathBuf,
    /// Also write a JSON report (as `build --report`; the seconds are the parts' own).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Do not build the point-location tree (as `build --no-tree`).
    #[arg(long = "no-tree", action = clap::ArgAction::SetFalse)]
    tree: bool,
    /// Certify every first-stage region; a failing table is not written (as `build`).
    #[arg(long)]
    certify: bool,
    /// With `[approximation]`: write a table that reached its region budget (as `build`).
    #[arg(long)]
    accept_bound: bool,
    #[command(flatten)]
    options: PartOptions,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let problem = load_spec(&args.spec)?;
    paths(
        &args.spec,
        &problem,
        &args.output,
        args.report.as_deref(),
        None,
        Some(&args.work_dir),
    )
    .check()?;
    let mut options = args.options.compile_options();
    options.certify = args.certify;
    options.accept_bound = args.accept_bound;
    options.checkpoints = Some(open_work_dir(
        &args.work_dir,
        CheckpointMode::Require,
        &problem,
        &options,
    )?);
    let bars = Bars::new(problem.horizon, problem.scheduling.pieces.len());
    let built = dp::build_table(&problem, &options, &write_options(args.tree), &bars);
    bars.finish();
    write_built(
        &args.spec,
        built,
        &args.output,
        args.report.as_deref(),
        None,
    )
}
