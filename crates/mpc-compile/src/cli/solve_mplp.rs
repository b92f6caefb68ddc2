//! `mpc-compile solve-mplp`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use mpc_compile::mplp::{self, Mplp, MplpOptions};

use super::inspect::{read_text, write_output};

pub fn run(input: &Path, output: &Path) -> anyhow::Result<ExitCode> {
    let text = read_text(input, "mpLP input")?;
    let problem: Mplp = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a valid mpLP JSON object", input.display()))?;
    let solution = mplp::solve(&problem, &MplpOptions::default())
        .with_context(|| format!("{}", input.display()))?;
    let json = serde_json::to_vec_pretty(&solution)?;
    write_output(&json, output)?;
    eprintln!(
        "{} regions, {} value pieces, feasible set with {} rows, {:.3} s",
        solution.regions.len(),
        solution.value_pieces.len(),
        solution.feasible_set.len(),
        solution.stats.seconds
    );
    Ok(ExitCode::SUCCESS)
}
