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
        /// Controller: aux02, aux16, aux16n, aux16w, aux16n-f32 (the f32 deployment tables,
        /// CASE 2), or aux16n-flex4 (the four-state fast table on the motor plant, CASE 2).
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
        /// Initial joint-1 torsion [rad], -1 ..= 1: the link of joint 1 starts at rest at
        /// q1 = q1,d(0) - RAD, so the spring is wound by RAD at t = 0 (0: the path's start).
        #[arg(
            long,
            default_value_t = 0.0,
            value_name = "RAD",
            allow_negative_numbers = true
        )]
        torsion_offset: f64,
        /// Extra coupling disturbance [N·m], -200 ..= 200: a constant torque on joint 1's link
        /// over the whole run (0: none).
        #[arg(
            long,
            default_value_t = 0.0,
            value_name = "NM",
            allow_negative_numbers = true
        )]
        coupling_disturbance: f64,
        /// Joint 1 with its motor as a state (reflected inertia, position servo under the
        /// spring reference; CASE 2 only; docs/ur5.md §16). aux16n-flex4 always runs on it.
        #[arg(long)]
        motor: bool,
    },
    /// Disturbance margin: bisection on the initial joint-1 torsion (both signs) for the
    /// largest one from which the controller finishes the path with 0 fallbacks;
    /// DIR/margin.json and a table on stdout.
    Margin {
        /// Controller: aux16, aux16n or aux16w.
        #[arg(long)]
        controller: String,
        /// Joint-1 spring case: 1 or 2.
        #[arg(long)]
        case: u8,
        /// What to bisect on: torsion (initial joint-1 torsion, rad) or coupling (extra
        /// constant torque on joint 1, N·m).
        #[arg(long, default_value = "torsion")]
        disturbance: String,
        /// Output directory (created).
        #[arg(long)]
        out: PathBuf,
        /// Directory of the stored tables ur5_<controller>_{slow,fast_case<c>}.bin.
        #[arg(long, default_value = "tables")]
        tables: PathBuf,
        /// Bisection steps per sign (precision: the bracket, 4 δ_s or 5 K δ_s, over 2^STEPS),
        /// 1 ..= 30.
        #[arg(long, default_value_t = ur5_sim::study::margin::DEFAULT_STEPS)]
        steps: u32,
        /// Offsets checked, evenly spaced, below each bisected value, 0 ..= 100.
        #[arg(long, default_value_t = ur5_sim::study::margin::DEFAULT_CHECK_POINTS)]
        check_points: u32,
    },
    /// The eight runs (aux02, aux16, aux16n, aux16w × 2 cases): DIR/summary.json, fig5 and
    /// fig6 (.png, .svg), per-run time series, and a summary table on stdout.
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
    /// table on stdout (about 50 s).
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
        /// Also write the four-state joint-1 spec ur5_flex4_case2.toml (motor and link;
        /// docs/ur5.md §16). Not a stored table: it is built with --accept-bound.
        #[arg(long)]
        four_state: bool,
    },
}

/// `run`'s numeric options against their documented ranges, before any work (usage errors:
/// exit 2, naming the option and the valid values).
fn check_run_options(
    case: u8,
    period: f64,
    torsion_offset: f64,
    coupling_disturbance: f64,
) -> Result<(), SimError> {
    check_case(case)?;
    ur5_sim::study::run::check_range(
        "--period",
        period,
        ur5_sim::study::run::CONTROL_PERIOD_RANGE,
        "s",
    )
    .map_err(SimError::UsageRange)?;
    ur5_sim::study::run::check_range(
        "--torsion-offset",
        torsion_offset,
        ur5_sim::study::run::TORSION_OFFSET_RANGE,
        "rad",
    )
    .map_err(SimError::UsageRange)?;
    ur5_sim::study::run::check_range(
        "--coupling-disturbance",
        coupling_disturbance,
        ur5_sim::study::run::COUPLING_DISTURBANCE_RANGE,
        "N·m",
    )
    .map_err(SimError::UsageRange)
}

fn check_case(case: u8) -> Result<(), SimError> {
    if ur5_sim::study::run::spring_case(case).is_err() {
        return Err(SimError::Usage(format!(
            "--case {case}: unknown spring case, the valid values are 1 and 2"
        )));
    }
    Ok(())
}

/// `margin`'s options against their ranges (usage errors, exit 2).
fn check_margin_options(case: u8, steps: u32, check_points: u32) -> Result<(), SimError> {
    use ur5_sim::study::margin::{MAX_CHECK_POINTS, MAX_STEPS};
    check_case(case)?;
    if !(1..=MAX_STEPS).contains(&steps) {
        return Err(SimError::Usage(format!(
            "--steps {steps}: the accepted range is 1 ..= {MAX_STEPS} (one closed-loop run per step)"
        )));
    }
    if check_points > MAX_CHECK_POINTS {
        return Err(SimError::Usage(format!(
            "--check-points {check_points}: the accepted range is 0 ..= {MAX_CHECK_POINTS} (one closed-loop run per point)"
        )));
    }
    Ok(())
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
            torsion_offset,
            coupling_disturbance,
            motor,
        } => {
            let kind = ur5_sim::study::run::ControllerKind::parse(&controller)?;
            check_run_options(case, period, torsion_offset, coupling_disturbance)?;
            let config = ur5_sim::study::run::RunConfig {
                control_period: period,
                joint1_law: !no_joint1_law,
                torsion_offset,
                coupling_disturbance,
                motor,
                ..ur5_sim::study::run::RunConfig::new(kind, case)
            };
            let summary = compare::run_one(&config, &tables, &out)?;
            Ok(Some(compare::summary_table(std::slice::from_ref(&summary))))
        }
        Command::Margin {
            controller,
            case,
            disturbance,
            out,
            tables,
            steps,
            check_points,
        } => {
            let controller = ur5_sim::study::run::ControllerKind::parse(&controller)?;
            check_margin_options(case, steps, check_points)?;
            let disturbance = ur5_sim::study::margin::Disturbance::parse(&disturbance)?;
            let config = ur5_sim::study::margin::MarginConfig {
                controller,
                case,
                disturbance,
                steps,
                check_points,
            };
            ur5_sim::study::margin::margin_command(&config, &tables, &out).map(Some)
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
        Command::LpvSpecs { out, four_state } => {
            let robot = Robot::ur5()?;
            let design = lpv::LpvDesign::default();
            std::fs::create_dir_all(&out).map_err(|e| {
                SimError::Output(format!(
                    "cannot create {}: {e} (give --out a writable directory path)",
                    out.display()
                ))
            })?;
            let mut written = Vec::new();
            let mut all = Vec::new();
            for variant in lpv::VARIANTS {
                all.extend(lpv::specs(&robot, &design, variant)?);
            }
            all.extend(lpv::deployment_specs(&robot, &design)?);
            if four_state {
                let motor = ur5_sim::simulation::motor::Motor::ur5_base(&robot, 0)?;
                all.push(lpv::flex4::flex4_spec(&robot, &design, motor, 2)?);
            }
            for (stem, text) in all {
                let path = out.join(format!("{stem}.toml"));
                // Whole or not at all; a symbolic link or special file is refused.
                ur5_sim::study::output::write_atomically(&path, text.as_bytes()).map_err(|e| {
                    SimError::Output(ur5_sim::study::output::write_error(&path, &e))
                })?;
                written.push(path.display().to_string());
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
