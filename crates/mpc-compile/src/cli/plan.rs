//! `mpc-compile plan`: the units of work of a build as JSON (docs/cluster.md).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use mpc_compile::dp::{self, CheckpointMode, CompileOptions};

use super::build::open_work_dir;
use super::files::load_spec;

/// Arguments of `plan`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Output: {\"name\", \"spec_hash\", \"compiler_version\", \"checkpoint_format\", \"horizon\", \
\"pieces\", \"stages\": [{\"stage\", \"after\", \"parts\": [{\"part\", \"piece\", \"cell\", \
\"checkpoint\"}]}]}; stages in the order they must run, each after every part of \"after\". \
A part of stage 0 (exact) is one cell of the fixed grid its piece's mpLP is explored in \
(\"cell\"; part = piece * cells + cell; an mpLP too small to be split has its work in \
cell 0, the other cells only write a marker); elsewhere \"cell\" is null (the whole mpLP). \
The cells are combined by `merge` (or by the next `build --resume`).")]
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
    let plan = dp::jobs::plan(&problem, &checkpoints)
        .with_context(|| format!("{}", args.spec.display()))?;
    outln!("{}", serde_json::to_string_pretty(&plan)?);
    Ok(ExitCode::SUCCESS)
}
