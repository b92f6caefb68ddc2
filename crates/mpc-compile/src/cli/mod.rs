//! Subcommands of `mpc-compile`.

/// `println!` that never panics: a write error on stdout (closed pipe, full disk) ends the
/// process with one line on stderr and exit code 1 ([`stdout_failed`]).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($arg)*) {
            $crate::cli::stdout_failed(e)
        }
    }};
}

/// `print!` counterpart of `outln!`.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout().lock(), $($arg)*) {
            $crate::cli::stdout_failed(e)
        }
    }};
}

mod build;
mod check;
mod closed_loop;
mod diff_tables;
mod eval;
mod export_c;
mod export_json;
mod files;
mod inspect;
mod merge;
mod plan;
mod plot;
mod run_part;
mod sign;
mod simulate;
mod solve_mplp;
mod verify;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Offline compiler of explicit LPV-MPC problems into lookup tables of
/// piecewise-affine control laws, and tools around those tables.
#[derive(Debug, Parser)]
#[command(name = "mpc-compile", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// `verify --reference`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ReferenceArg {
    Clarabel,
    Simplex,
}

impl From<ReferenceArg> for mpc_compile::verify::Reference {
    fn from(r: ReferenceArg) -> Self {
        match r {
            ReferenceArg::Clarabel => Self::Clarabel,
            ReferenceArg::Simplex => Self::Simplex,
        }
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Compile a problem spec (TOML) into a runtime table.
    Build(build::Args),
    /// Print the units of work of a build as JSON: stages in order, the parts of each
    /// (docs/cluster.md).
    Plan(plan::Args),
    /// Run one part of a build (`plan`'s stage and part) and write its checkpoint.
    RunPart(run_part::Args),
    /// Write the table from the checkpoints of every part (the bytes `build` writes).
    Merge(merge::Args),
    /// Closed-loop comparison of explicit tables with the clairvoyant optimal controller.
    ClosedLoop(closed_loop::Args),
    /// Simulate one closed-loop run of a table on its spec's plant: CSV of states, inputs,
    /// θ, disturbance, stage cost and status per step, and a time plot (exit 3 when the run
    /// leaves the table).
    Simulate(simulate::Args),
    /// Check a table against the first-stage LP solved directly at random (z, θ).
    Verify {
        /// Problem specification the table was built from.
        spec: PathBuf,
        /// Table to check.
        table: PathBuf,
        /// Number of random samples.
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        /// Seed of the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Solver of the implicit LPs: clarabel (independent) or the exact simplex
        /// (reads every row, no screening; for tables whose LPs have 10⁵–10⁶ rows).
        #[arg(long, value_enum, default_value_t = ReferenceArg::Clarabel)]
        reference: ReferenceArg,
        /// Also compile the spec (deterministic) and require the table's pieces, regions,
        /// laws, values and approximation bound to be the compiled ones, bit for bit (the
        /// checks without it accept any table that meets the spec; costs one build).
        #[arg(long)]
        rebuild: bool,
    },
    /// Solve an mpLP given as JSON (MPT convention) and write its regions as JSON.
    SolveMplp {
        /// Input JSON: c, d?, G, w, S, Aeq?, beq?, Seq?, A_th, b_th.
        input: PathBuf,
        /// Output JSON with the regions (A, b, K, k, value_a, value_b) and statistics.
        #[arg(short, long)]
        output: PathBuf,
        /// Also certify every region: its law feasible at the region's vertices and
        /// optimal by LP duality (key "certificate"; exit 1 if it fails).
        #[arg(long)]
        certify: bool,
        /// Print the solver's progress and a final consistency check of the exploration on
        /// stderr (diagnostics; the solution is the same).
        #[arg(long)]
        verbose: bool,
    },
    /// Show a table's dimensions, region and law counts, tree figures, sizes and spec hash.
    Inspect(inspect::Args),
    /// Evaluate a table at one (z, θ) or at every line of a JSONL file.
    Eval(eval::Args),
    /// Write a table's regions and laws as JSON (solve-mplp region schema plus laws).
    ExportJson(export_json::Args),
    /// Generate self-contained C99 source (PREFIX.h, PREFIX.c) that evaluates a table.
    ExportC(export_c::Args),
    /// Compare two tables for regression checks (exit 0 identical, 1 different, 2 error).
    DiffTables(diff_tables::Args),
    /// Draw a table's partition in ẑ space as PNG or SVG (by law, value or input).
    Plot(plot::Args),
    /// Deep offline validation of a table (tree vs sequential search, unit rows, laws
    /// bounded on their regions, convex values; exit 0 pass, 1 fail).
    Check(check::Args),
    /// Create an Ed25519 key pair for signing tables: KEY (secret, mode 0600) and KEY.pub.
    Keygen(sign::KeygenArgs),
    /// Sign a table: re-encode it as format version 3 with an Ed25519 signature section.
    Sign(sign::SignArgs),
    /// Check a table's signature against a public key (exit 0 valid, 1 otherwise).
    VerifySignature(sign::VerifyArgs),
}

/// Standard output cannot be written (a closed pipe, a full disk): one line, exit code 1.
/// Output files are written atomically, so nothing half-written is left behind.
/// `diff-tables` sets it to 2 (its exit code 1 means "different").
pub fn stdout_failed(e: std::io::Error) -> ! {
    eprintln!("mpc-compile: error: cannot write to standard output: {e}");
    std::process::exit(i32::from(
        STDOUT_FAILURE_CODE.load(std::sync::atomic::Ordering::Relaxed),
    ))
}

/// Exit code of [`stdout_failed`].
pub static STDOUT_FAILURE_CODE: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(1);

/// `--max-memory`: a finite number of gigabytes > 0.
fn parse_gigabytes(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1e9 => Ok(v),
        _ => Err(format!(
            "expected a number of gigabytes > 0 (e.g. 8 or 0.5), found '{s}'"
        )),
    }
}

/// `--max-work`: a finite number > 0 (e.g. 1e11).
fn parse_work(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("expected a number > 0 (e.g. 1e11), found '{s}'")),
    }
}

/// The one-line form of an error and its causes, `outer: cause: cause`, each cause once.
/// Several error types print their cause inside their own message *and* return it as
/// `source()` (e.g. `stage 0: mpLP: {source}`), so anyhow's `{:#}` gave
/// "parameter set: unbounded: parameter set: unbounded"; a cause whose text already ends
/// the line is skipped.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !line.ends_with(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

/// Run one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Build(args) => build::run(args),
        Command::Plan(args) => plan::run(args),
        Command::RunPart(args) => run_part::run(args),
        Command::Merge(args) => merge::run(args),
        Command::ClosedLoop(args) => closed_loop::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::SolveMplp {
            input,
            output,
            certify,
            verbose,
        } => solve_mplp::run(&input, &output, certify, verbose),
        Command::Verify {
            spec,
            table,
            samples,
            seed,
            json,
            reference,
            rebuild,
        } => verify::run(
            &spec,
            &table,
            samples,
            seed,
            json,
            reference.into(),
            rebuild,
        ),
        Command::Inspect(args) => inspect::run(args),
        Command::Eval(args) => eval::run(args),
        Command::ExportJson(args) => export_json::run(args),
        Command::ExportC(args) => export_c::run(args),
        Command::DiffTables(args) => diff_tables::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Check(args) => check::run(args),
        Command::Keygen(args) => sign::keygen(args),
        Command::Sign(args) => sign::sign(args),
        Command::VerifySignature(args) => sign::verify(args),
    }
}

#[cfg(test)]
mod tests {
    use mpc_compile::dp::CompileError;
    use mpc_compile::mplp::MplpError;

    #[test]
    fn error_line_names_each_cause_once() {
        let compile = CompileError::Mplp {
            stage: 0,
            source: MplpError::BadParameterSet("unbounded".into()),
        };
        let e = anyhow::Error::new(compile).context("p.toml");
        assert_eq!(
            super::error_line(&e),
            "p.toml: stage 0: mpLP: parameter set: unbounded"
        );
        // A context that does not repeat its cause keeps it.
        let e = anyhow::anyhow!("disk full").context("writing t.bin");
        assert_eq!(super::error_line(&e), "writing t.bin: disk full");
    }
}
