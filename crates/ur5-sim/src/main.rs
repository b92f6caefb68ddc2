//! `ur5-sim`: command-line access to the UR5 model.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use ur5_sim::control::lpv;
use ur5_sim::study::{compare, evaluate};
use ur5_sim::{Robot, SimError};

#[derive(Parser)]
#[command(
    name = "ur5-sim",
    about = "UR5 with a flexible joint 1: model, explicit LPV-MPC closed loop (aux02 / aux16 / aux16N), LPV specs"
)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read a JSON array of {"q","qd","qdd"} cases on stdin, print M, h, g, tau,
    /// T_base_tool and J_body for each.
    Dynamics {
        /// URDF file of the arm (default: the shipped UR5).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Tool link (default: the URDF's single leaf link).
        #[arg(long)]
        tool: Option<String>,
    },
    /// One closed-loop run of the paper's scenario: writes DIR/timeseries.csv and
    /// DIR/summary.json.
    Run {
        /// Controller: aux02, aux16, aux16n or aux16w.
        #[arg(long)]
        controller: String,
        /// Joint-1 spring case: 1 (K = 1e11, C = 1e8) or 2 (K = 9.025, C = 6.650).
        #[arg(long)]
        case: u8,
        /// Output directory (created).
        #[arg(long)]
        out: PathBuf,
        /// Directory of the stored tables ur5_<controller>_{slow,fast_case<c>}.bin.
        #[arg(long, default_value = "tables")]
        tables: PathBuf,
        /// Control period [s]; aux16/aux16n need the period their tables were built for
        /// (0.01).
        #[arg(long, default_value_t = 0.01)]
        period: f64,
        /// aux16/aux16n: leave joint 1 at q1,ref = q1,d (no fast law), an ablation.
        #[arg(long)]
        no_joint1_law: bool,
    },
    /// The six runs (3 controllers × 2 cases): DIR/summary.json, fig5 and fig6 (.png,
    /// .svg), per-run time series, and a summary table on stdout.
    Compare {
        /// Output directory (created).
        #[arg(long)]
        out: PathBuf,
        /// Directory of the stored tables.
        #[arg(long, default_value = "tables")]
        tables: PathBuf,
    },
    /// CASE 2 fast table over N ∈ {2, 3} × Np ∈ {0, 1, 2, 5}: compiles each spec with
    /// mpc-compile, runs the aux16 loop with it; DIR/sweep.json, DIR/sweep.png/.svg and a
    /// table on stdout (about a minute).
    Sweep {
        /// Output directory (created).
        #[arg(long)]
        out: PathBuf,
        /// Directory of the stored slow tables.
        #[arg(long, default_value = "tables")]
        tables: PathBuf,
        /// The mpc-compile binary (default: next to ur5-sim, else on PATH).
        #[arg(long)]
        compiler: Option<PathBuf>,
    },
    /// Derive the LPV vertex models from the robot and write the aux16/aux16N specs
    /// (tables/specs/ur5_*.toml).
    LpvSpecs {
        /// Output directory.
        #[arg(long, default_value = "tables/specs")]
        out: PathBuf,
    },
}

/// `run`'s numeric options against their documented ranges, before any work (usage errors:
/// exit 2, naming the option and the valid values).
fn check_run_options(case: u8, period: f64) -> Result<(), SimError> {
    if ur5_sim::study::run::spring_case(case).is_err() {
        return Err(SimError::Usage(format!(
            "--case {case}: unknown spring case, the valid values are 1 and 2"
        )));
    }
    ur5_sim::study::run::check_range(
        "--period",
        period,
        ur5_sim::study::run::CONTROL_PERIOD_RANGE,
        "s",
    )
    .map_err(SimError::Usage)
}

/// Runs the subcommand; `Some(text)` is printed on stdout, `None` when the subcommand wrote its
/// own output.
fn run(args: Args) -> Result<Option<String>, SimError> {
    match args.command {
        Command::Dynamics { urdf, tool } => {
            let robot = match urdf {
                Some(p) => Robot::from_urdf_file(&p, tool.as_deref()),
                None => match tool {
                    Some(t) => Robot::from_urdf_str(ur5_sim::model::UR5_URDF, Some(&t)),
                    None => Robot::ur5(),
                },
            }?;
            // Streamed: each case is written as it is computed, so memory does not grow with
            // the number of cases.
            evaluate::evaluate_stream(&robot, std::io::stdin().lock(), std::io::stdout().lock())?;
            Ok(None)
        }
        Command::Run {
            controller,
            case,
            out,
            tables,
            period,
            no_joint1_law,
        } => {
            let kind = ur5_sim::study::run::ControllerKind::parse(&controller)?;
            check_run_options(case, period)?;
            let config = ur5_sim::study::run::RunConfig {
                control_period: period,
                joint1_law: !no_joint1_law,
                ..ur5_sim::study::run::RunConfig::new(kind, case)
            };
            let summary = compare::run_one(&config, &tables, &out)?;
            Ok(Some(compare::summary_table(std::slice::from_ref(&summary))))
        }
        Command::Compare { out, tables } => compare::compare(&tables, &out).map(Some),
        Command::Sweep {
            out,
            tables,
            compiler,
        } => ur5_sim::study::sweep::sweep(
            &compiler.unwrap_or_else(ur5_sim::study::sweep::default_compiler),
            &tables,
            &out,
        )
        .map(Some),
        Command::LpvSpecs { out } => {
            let robot = Robot::ur5()?;
            let design = lpv::LpvDesign::default();
            std::fs::create_dir_all(&out).map_err(|e| {
                SimError::Output(format!(
                    "cannot create {}: {e} (give --out a writable directory path)",
                    out.display()
                ))
            })?;
            let mut written = Vec::new();
            for variant in lpv::VARIANTS {
                for (stem, text) in lpv::specs(&robot, &design, variant)? {
                    let path = out.join(format!("{stem}.toml"));
                    // Whole or not at all; a symbolic link or special file is refused.
                    ur5_sim::study::output::write_atomically(&path, text.as_bytes()).map_err(
                        |e| SimError::Output(ur5_sim::study::output::write_error(&path, &e)),
                    )?;
                    written.push(path.display().to_string());
                }
            }
            Ok(Some(written.join("\n")))
        }
    }
}

fn main() -> ExitCode {
    let result = run(Args::parse()).and_then(|out| match out {
        Some(text) => writeln!(std::io::stdout().lock(), "{text}")
            .map_err(|e| SimError::Output(format!("cannot write the output: {e}"))),
        None => Ok(()),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: serde and URDF messages may carry newlines.
            eprintln!("ur5-sim: error: {}", e.to_string().replace('\n', " "));
            // 2 for usage errors (as clap's), 1 for run-time errors.
            ExitCode::from(e.exit_code())
        }
    }
}
