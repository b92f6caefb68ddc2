//! `mpc-compile check`: deep offline validation of a table (exit 0 pass, 1 fail).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::anyhow;
use mpc_compile::table::check::{check_table, CheckOptions};
use mpc_runtime::Table;

use mpc_compile::table::read_table_bytes;

/// Arguments of `check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Table to check.
    table: PathBuf,
    /// Points sampled per region (plus its Chebyshev centre).
    #[arg(long, default_value_t = 20)]
    samples_per_region: usize,
    /// Points sampled in each partition's bounding box (inside and outside regions).
    #[arg(long, default_value_t = 2000)]
    box_samples: usize,
    /// Largest |u_i| accepted from a law on its region.
    #[arg(long, default_value_t = 1e9)]
    max_input: f64,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Runs `check`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let bytes = read_table_bytes(&args.table)?;
    let t = Table::parse(&bytes)
        .map_err(|e| anyhow!("'{}' is not a valid table: {e}", args.table.display()))?;
    let opts = CheckOptions {
        samples_per_region: args.samples_per_region,
        box_samples: args.box_samples,
        max_input: args.max_input,
        seed: args.seed,
        ..CheckOptions::default()
    };
    let report = check_table(&t, &opts);
    let mut out = std::io::stdout().lock();
    for p in &report.pieces {
        writeln!(
            out,
            "piece {:>3}  {:>5} regions  {:>7} points{}  max |‖row‖−1| {:.1e}  max |u| {:.3e}  max value defect {:.1e}",
            p.piece,
            p.regions,
            p.points,
            if p.tree { " (tree = sequential)" } else { " (no tree)" },
            p.max_row_norm_error,
            p.max_abs_input,
            p.max_value_defect
        )?;
    }
    if report.failures.is_empty() {
        writeln!(out, "ok       {}", args.table.display())?;
        return Ok(ExitCode::SUCCESS);
    }
    for l in &report.failures {
        writeln!(out, "FAILED   {l}")?;
    }
    drop(out);
    eprintln!(
        "mpc-compile: error: '{}' fails {} check(s) (listed above)",
        args.table.display(),
        report.failures.len()
    );
    Ok(ExitCode::from(1))
}
