//! `mpc-compile export-json`: the first-stage regions and laws of a table as JSON
//! (schema: docs/table-format.md, "JSON export").

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use mpc_compile::export::JsonExport;

use super::files::{write_output, Paths};
use mpc_compile::table::{parse_table, read_table_bytes};

/// Arguments of `export-json`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Output: {\"schema_version\", \"format_version\", \"nz\", \"nu\", \"ntheta\", \"degree\", \
\"regions\": [{\"A\", \"b\", \"value_a\", \"value_b\", \"law\"}], \"laws\": [[{\"monomial\", \"F\", \"g\"} \
per monomial] per law], \"monomials\", \"A_vertices\", \"f_vertices\", \"region_tolerance\", \
\"spec_hash\"}; numbers are printed so that they read back exactly.
A table with scheduling pieces gives schema_version 2: {\"schema_version\", \"format_version\", \"nz\", \"nu\", \"ntheta\", \"degree\", \"A_vertices\", \"f_vertices\", \"region_tolerance\", \"scheduling_tolerance\", \"spec_hash\", \"pieces\": [{\"vertices\", \"regions\", \"laws\", \"monomials\"} per piece]}, the laws of a piece in its barycentric coordinates λ.")]
pub struct Args {
    /// Table written by `mpc-compile build`.
    table: PathBuf,
    /// Output file (written atomically); stdout when absent.
    #[arg(short, long, value_name = "FILE.json")]
    output: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    Paths::new()
        .input("TABLE", &args.table)
        .output_opt("-o", args.output.as_deref())
        .check()?;
    let bytes = read_table_bytes(&args.table)?;
    parse_table(&args.table, &bytes)?;
    let json = JsonExport::from_table(&bytes)
        .with_context(|| format!("decoding '{}'", args.table.display()))?;
    let (pieces, regions, laws) = json.counts();
    let mut text = serde_json::to_vec_pretty(&json)?;
    text.push(b'\n');
    match &args.output {
        Some(path) => {
            write_output(&text, path)?;
            let pieces = if matches!(json, JsonExport::Pieces(_)) {
                format!("{pieces} pieces, ")
            } else {
                String::new()
            };
            eprintln!(
                "{pieces}{regions} regions, {laws} laws -> {}",
                path.display()
            );
        }
        None => {
            let mut out = std::io::stdout().lock();
            out.write_all(&text).context("writing to stdout")?;
            out.flush().context("writing to stdout")?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
