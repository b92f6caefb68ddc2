//! `mpc-compile export-c`: self-contained C99 source evaluating a table.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::anyhow;
use mpc_compile::export::{export_c, ExportCError};

use super::files::{create_output_dir, write_output, Paths};
use mpc_compile::table::{parse_table, read_table_bytes};

/// Arguments of `export-c`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Writes DIR/PREFIX.h and DIR/PREFIX.c: the table as static const arrays and
  int PREFIX_evaluate(const double *z, const double *theta, double *u, int *region);
with the runtime's semantics. Status codes: 0 ok, 1 outside every region, 2 theta off the \
simplex, 3 NaN/infinity in z or theta, 4 zhat or u overflowed, 5 NULL argument; u is written \
only on 0. Compile with any C99 compiler, without -ffast-math (and with -ffp-contract=off on \
FMA targets for results equal to the Rust runtime's bit for bit); of math.h only the isfinite and isnan macros are used.
The output depends only on the table and PREFIX (same table, same bytes).")]
pub struct Args {
    /// Table written by `mpc-compile build`.
    table: PathBuf,
    /// Output directory (created if missing).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,
    /// Prefix of the file names, the function and the macros (a C identifier).
    #[arg(long, value_name = "PREFIX", default_value = "mpc_table")]
    name: String,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let h = args.output.join(format!("{}.h", args.name));
    let c = args.output.join(format!("{}.c", args.name));
    Paths::new()
        .input("TABLE", &args.table)
        .output("-o", &h)
        .output("-o", &c)
        .check()?;
    let bytes = read_table_bytes(&args.table)?;
    let table = parse_table(&args.table, &bytes)?;
    if table.signature().is_some() {
        // The C source has the laws, regions and trees, not the signed bytes: nothing on
        // the C side can check the signature, so say so rather than drop it silently.
        eprintln!(
            "mpc-compile: warning: '{}' is signed; the C source does not carry the signature \
             (the C evaluator cannot check it: verify the table with `verify-signature` before \
             exporting, and protect the firmware image instead)",
            args.table.display()
        );
    }
    let src = export_c(&bytes, &args.name).map_err(|e| match e {
        ExportCError::BadPrefix(_) => anyhow!("--name: {e}"),
        _ => anyhow!("'{}': {e}", args.table.display()),
    })?;
    create_output_dir(&args.output, "-o")?;
    write_output(src.header.as_bytes(), &h)?;
    write_output(src.source.as_bytes(), &c)?;
    eprintln!("wrote {} and {}", h.display(), c.display());
    Ok(ExitCode::SUCCESS)
}
