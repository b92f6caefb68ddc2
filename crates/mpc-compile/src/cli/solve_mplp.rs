//! `mpc-compile solve-mplp`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use mpc_compile::mplp::{self, Mplp, MplpOptions};

use super::files::{read_text, write_output, Paths};
use mpc_compile::tolerances::CERTIFY_ACCEPT;

/// Largest mpLP input file read (bytes): the largest stage mpLP of the stored specs has a
/// few MB.
pub const MAX_MPLP_FILE: u64 = 256 << 20;

pub fn run(input: &Path, output: &Path, certify: bool, verbose: bool) -> anyhow::Result<ExitCode> {
    Paths::new()
        .input("INPUT", input)
        .output("-o", output)
        .check()?;
    let text = read_text(input, "mpLP input", MAX_MPLP_FILE)?;
    let problem: Mplp = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a valid mpLP JSON object", input.display()))?;
    check_cost_length(&problem).with_context(|| format!("{}", input.display()))?;
    let options = MplpOptions {
        verbose,
        ..MplpOptions::default()
    };
    let solution =
        mplp::solve(&problem, &options).with_context(|| format!("{}", input.display()))?;
    let mut json = serde_json::to_value(&solution)?;
    let certificate = certify.then(|| mplp::certify(&problem, &solution));
    if let (Some(c), Some(object)) = (&certificate, json.as_object_mut()) {
        object.insert("certificate".into(), serde_json::to_value(c)?);
    }
    write_output(&serde_json::to_vec_pretty(&json)?, output)?;
    eprintln!(
        "{} regions, {} value pieces, feasible set with {} rows, {:.3} s",
        solution.regions.len(),
        solution.value_pieces.len(),
        solution.feasible_set.len(),
        solution.stats.seconds
    );
    if let Some(c) = certificate {
        eprintln!("{}", c.summary());
        if !c.passed(CERTIFY_ACCEPT) {
            eprintln!("certificate FAILED (tolerance {CERTIFY_ACCEPT:e})");
            return Ok(ExitCode::from(1));
        }
        eprintln!("certificate PASSED (tolerance {CERTIFY_ACCEPT:e})");
    }
    Ok(ExitCode::SUCCESS)
}

/// `c` fixes the number of decision variables, so the mpLP's own validation reports every
/// row of `G` as wrong when `c` is the short one. When all rows of `G` agree with each
/// other and not with `c`, `c` is the field to name.
fn check_cost_length(problem: &Mplp) -> anyhow::Result<()> {
    let Some(first) = problem.g.first() else {
        return Ok(());
    };
    let columns = first.len();
    if columns != problem.c.len() && problem.g.iter().all(|row| row.len() == columns) {
        anyhow::bail!(
            "c: expected {columns} entries (one per column of G), found {}",
            problem.c.len()
        );
    }
    Ok(())
}
