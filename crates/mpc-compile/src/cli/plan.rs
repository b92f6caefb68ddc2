//! `mpc-compile plan`: the units of work of a build as JSON (docs/cluster.md).

use std::path::PathBuf;
use std::process::ExitCode;

use mpc_compile::dp::{self, CheckpointMode, CompileOptions};

use super::build::open_work_dir;
use super::files::load_spec;

/// Arguments of `plan`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Output: {\"name\", \"spec_hash\", \"compiler_version\", \"checkpoint_format\", \"horizon\", \
\"pieces\", \"stages\": [{\"stage\", \"after\", \"parts\": [{\"part\", \"piece\", \"checkpoint\"}]}]}; \
stages in the order they must run, each after every part of \"after\".")]
pub struct Args {
    /// Problem specification (see docs/spec.md).
    spec: PathBuf,
    /// Work directory of the parts' checkpoints (created).
    #[arg(long, value_name = "DIR")]
    work_dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let problem = load_spec(&args.spec)?;
    let checkpoints = open_work_dir(
        &args.work_dir,
        CheckpointMode::Write,
        &problem,
        &CompileOptions::default(),
    )?;
    let plan = dp::jobs::plan(&problem, &checkpoints);
    outln!("{}", serde_json::to_string_pretty(&plan)?);
    Ok(ExitCode::SUCCESS)
}
