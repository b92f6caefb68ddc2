//! `mpc-compile simulate`: one closed-loop run of a table on the plant of its spec, as CSV
//! and a time plot (see `mpc_compile::simulation` and docs/simulate.md).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, bail};
use mpc_compile::closed_loop::ThetaDistribution;
use mpc_compile::encoding::hex;
use mpc_compile::plot::time_plot::{render_time_plot, time_plot};
use mpc_compile::plot::Format;
use mpc_compile::simulation::{
    check_theta, simulate, to_csv, Disturbance, Simulation, SimulationError, SimulationOptions,
    StepStatus, ThetaSource, MAX_SIMULATION_STEPS,
};
use mpc_compile::table::{parse_table, read_table_bytes};

use super::files::{load_spec, read_text, write_output, Paths};

/// Largest θ file read (bytes).
const MAX_THETA_FILE: u64 = 256 << 20;

/// Distribution of a random θ_k.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum RandomTheta {
    /// Uniform on the unit simplex.
    Simplex,
    /// A uniformly chosen simplex vertex (switching between vertex systems).
    Vertices,
    /// On the spec's `[scheduling]` set: a piece uniformly, then θ uniformly in it.
    Pieces,
}

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
The plant is the spec's: z(k+1) = A(θk) z(k) + B(θk) u(k) + E(θk) v(k) + f(θk); u(k) is the \
table's answer at (z(k), θk), evaluated through mpc-runtime. The table must have been built \
from SPEC (same spec hash).

Status of a step: inside (ẑ in a region, its law applied), fallback (ẑ outside every region, \
--fallback: the least-violated region's law, projected onto the input set, applied), outside \
(ẑ outside every region, no --fallback: the run ends there), infeasible (z(k) violates the \
state constraints by more than 1e-6; the input is still applied); the last row is the final \
state (status end, or infeasible).

Disturbance (--disturbance): none (v = 0), V1,V2,... (a constant point of V), random (seeded: \
uniform on V when V is a box, else a random convex combination of its vertices), worst-vertex \
(at every step the vertex of V that maximises the next state's cost ||Q(z(k+1) - z_ref)||).

CSV (-o): k,z1..,u1..,theta1..,v1..,stage_cost,status,state_violation,region_violation, one \
row per step and one for the final state; numbers read back exactly. --theta-file reads CSV \
with one θ per line (nθ numbers, optional header, # comments), or the theta1.. columns of a \
file with such a header (a CSV this command wrote).

Exit status: 0 every step inside the table and every state in Z; 3 the run left the table \
(an outside or fallback step) or a state violated Z; 1 on an error (bad spec, table, flag or \
file; nothing is written).")]
pub struct Args {
    /// Problem spec the table was built from (its plant is simulated).
    spec: PathBuf,
    /// Table written by `mpc-compile build` from SPEC.
    table: PathBuf,
    /// Initial state z0: nz comma-separated numbers, e.g. --z0=-1.5,2.
    #[arg(long, value_name = "Z1,Z2,...", allow_hyphen_values = true)]
    z0: String,
    /// The same θ at every step: nθ numbers >= 0 summing to 1.
    #[arg(long, value_name = "T1,T2,...", allow_hyphen_values = true,
          required_unless_present_any = ["theta_file", "theta_random"],
          conflicts_with_all = ["theta_file", "theta_random"])]
    theta_const: Option<String>,
    /// θ per step from a CSV file (one θ per line; see below).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "theta_random")]
    theta_file: Option<PathBuf>,
    /// θ drawn at random per step (seeded by --seed).
    #[arg(long, value_enum, value_name = "DIST")]
    theta_random: Option<RandomTheta>,
    /// Steps (default with --theta-file: one per θ row; required otherwise).
    #[arg(long)]
    steps: Option<usize>,
    /// Disturbance v: none, random, worst-vertex, or a constant V1,V2,... (see below).
    #[arg(
        long,
        value_name = "KIND",
        default_value = "none",
        allow_hyphen_values = true
    )]
    disturbance: String,
    /// Seed of the random θ and of the random disturbance.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Outside every region, apply the least-violated region's law projected onto the input
    /// set (status fallback) instead of ending the run.
    #[arg(long)]
    fallback: bool,
    /// Write the run as CSV (written atomically).
    #[arg(short, long, value_name = "RUN.csv")]
    output: Option<PathBuf>,
    /// Write the time plot (states, inputs, θ, disturbance against the step), .png or .svg.
    #[arg(long, value_name = "RUN.png|RUN.svg")]
    plot: Option<PathBuf>,
}

/// Parses comma-separated numbers of flag `--flag`.
fn parse_list(flag: &str, text: &str) -> anyhow::Result<Vec<f64>> {
    if text.trim().is_empty() {
        bail!("--{flag} is empty: give comma-separated numbers, e.g. --{flag}=0.5,-1");
    }
    text.split(',')
        .enumerate()
        .map(|(i, s)| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    anyhow!(
                        "--{flag}: value {} '{}' is not a finite number: give comma-separated numbers, e.g. --{flag}=0.5,-1",
                        i + 1,
                        s.trim()
                    )
                })
        })
        .collect()
}

fn parse_disturbance(text: &str) -> anyhow::Result<Disturbance> {
    Ok(match text.trim() {
        "none" => Disturbance::None,
        "random" => Disturbance::Random,
        "worst-vertex" => Disturbance::WorstVertex,
        other if other.starts_with(|c: char| c.is_ascii_digit() || "+-.".contains(c)) => {
            Disturbance::Constant(parse_list("disturbance", other)?)
        }
        other => bail!(
            "--disturbance '{other}': give none, random, worst-vertex or a constant V1,V2,..."
        ),
    })
}

/// The θ rows of a θ file with the line number of each (see the help text).
fn read_theta_file(path: &Path, ntheta: usize) -> anyhow::Result<Vec<(usize, Vec<f64>)>> {
    let text = read_text(path, "θ file", MAX_THETA_FILE)?;
    let name = path.display();
    let mut columns: Option<Vec<usize>> = None;
    let mut rows = Vec::new();
    let mut first = true;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let n = i + 1;
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if first {
            first = false;
            if fields
                .iter()
                .any(|f| f.parse::<f64>().is_err() && !f.is_empty())
            {
                // A header: take its theta1.. columns when it has them, else every column.
                let pick: Vec<usize> = (1..=ntheta)
                    .map(|j| fields.iter().position(|f| *f == format!("theta{j}")))
                    .collect::<Option<Vec<_>>>()
                    .unwrap_or_default();
                if pick.is_empty() && fields.iter().any(|f| f.starts_with("theta")) {
                    bail!(
                        "{name}:{n}: the header has theta columns but not theta1..theta{ntheta} (the table has nθ = {ntheta})"
                    );
                }
                columns = (!pick.is_empty()).then_some(pick);
                continue;
            }
        }
        let picked: Vec<(usize, &str)> = match &columns {
            Some(c) => c
                .iter()
                .map(|&j| (j, fields.get(j).copied().unwrap_or("")))
                .collect(),
            None => {
                if fields.len() != ntheta {
                    bail!(
                        "{name}:{n}: expected {ntheta} numbers (nθ = {ntheta}), found {}",
                        fields.len()
                    );
                }
                fields.iter().copied().enumerate().collect()
            }
        };
        // A row of a written run without θ (its final state) is skipped.
        if columns.is_some() && picked.iter().all(|(_, f)| f.is_empty()) {
            continue;
        }
        let theta = picked
            .iter()
            .map(|(j, f)| {
                f.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        anyhow!("{name}:{n}: column {} '{f}' is not a finite number", j + 1)
                    })
            })
            .collect::<anyhow::Result<Vec<f64>>>()?;
        rows.push((n, theta));
    }
    if rows.is_empty() {
        bail!("{name}: no θ row (give one line of {ntheta} numbers per step)");
    }
    Ok(rows)
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| super::eval::for_people(*x))
        .collect::<Vec<_>>()
        .join(", ")
}

fn print_summary(args: &Args, problem_name: &str, theta: &str, run: &Simulation) {
    let applied = run.steps.iter().filter(|s| s.u.is_some()).count();
    outln!(
        "{} on {problem_name}: {applied} step{} from z0 = ({}), θ {theta}, disturbance {}",
        args.table.display(),
        if applied == 1 { "" } else { "s" },
        list(&run.steps[0].z),
        args.disturbance.trim()
    );
    outln!(
        "steps: {} inside, {} fallback, {} outside, {} infeasible",
        run.inside,
        run.fallback,
        run.outside,
        run.infeasible
    );
    let infeasible: Vec<_> = run
        .steps
        .iter()
        .filter(|s| s.status == StepStatus::Infeasible)
        .collect();
    if let Some(first) = infeasible.first() {
        let worst = infeasible
            .iter()
            .fold(0.0f64, |m, s| m.max(s.state_violation));
        outln!(
            "STATE CONSTRAINT VIOLATED: {} state{} outside Z (first z{}, by {:.3e}; at most {:.3e})",
            infeasible.len(),
            if infeasible.len() == 1 { "" } else { "s" },
            first.k,
            first.state_violation,
            worst
        );
    }
    if run.fallback_used > 0 {
        let first = run.steps.iter().find(|s| s.fallback).map_or(0, |s| s.k);
        outln!(
            "LEFT THE TABLE: {} step{} used the fallback (first at step {first}): the least-violated region's law, projected onto the input set, was applied (no guarantee)",
            run.fallback_used,
            if run.fallback_used == 1 { "" } else { "s" }
        );
    }
    if let Some(s) = run.steps.iter().find(|s| s.status == StepStatus::Outside) {
        outln!(
            "LEFT THE TABLE at step {}: ẑ outside every region (least violation {:.3e}); the run ends there (--fallback continues with the nearest region's law)",
            s.k,
            s.region_violation.unwrap_or(f64::NAN)
        );
    }
    let last = run.steps.last().expect("a run has a row");
    let terminal = if run.outside > 0 {
        String::new()
    } else if run.terminal_violation > 1e-6 {
        format!("; terminal set missed by {:.3e}", run.terminal_violation)
    } else {
        "; in the terminal set".into()
    };
    outln!(
        "total stage cost {}; last state z{} = ({}){terminal}",
        super::eval::for_people(run.total_cost),
        last.k,
        list(&last.z),
    );
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut paths = Paths::new()
        .input("SPEC", &args.spec)
        .input("TABLE", &args.table);
    if let Some(f) = &args.theta_file {
        paths = paths.input("--theta-file", f);
    }
    paths
        .output_opt("-o", args.output.as_deref())
        .output_opt("--plot", args.plot.as_deref())
        .check()?;
    let plot_format = args.plot.as_deref().map(Format::from_path).transpose()?;
    let problem = load_spec(&args.spec)?;
    let bytes = read_table_bytes(&args.table)?;
    let table = parse_table(&args.table, &bytes)?;
    if table.spec_hash() != problem.canonical_hash() {
        bail!(
            "'{}' was built from a different spec than '{}' (spec hash {} in the table, {} for the spec): give the spec the table was built from, or rebuild the table",
            args.table.display(),
            args.spec.display(),
            hex(&table.spec_hash()),
            hex(&problem.canonical_hash())
        );
    }
    let z0 = parse_list("z0", &args.z0)?;
    if z0.len() != problem.nz {
        bail!(
            "--z0 has {} values, but the spec has nz = {}: give {} numbers",
            z0.len(),
            problem.nz,
            problem.nz
        );
    }
    let disturbance = parse_disturbance(&args.disturbance)?;
    let mut file_lines = Vec::new();
    let (theta, steps, theta_text) = match (&args.theta_const, &args.theta_file, args.theta_random)
    {
        (Some(t), _, _) => {
            let theta = parse_list("theta-const", t)?;
            check_theta(&table, &theta).map_err(|m| anyhow!("--theta-const {t}: {m}"))?;
            let steps = args
                .steps
                .ok_or_else(|| anyhow!("give --steps N with --theta-const"))?;
            (
                ThetaSource::Constant(theta.clone()),
                steps,
                format!("constant ({})", list(&theta)),
            )
        }
        (None, Some(f), _) => {
            let rows = read_theta_file(f, problem.ntheta)?;
            for (line, theta) in &rows {
                check_theta(&table, theta).map_err(|m| anyhow!("{}:{line}: θ {m}", f.display()))?;
            }
            let steps = args.steps.unwrap_or(rows.len());
            if steps > rows.len() {
                bail!(
                    "--steps {steps}, but '{}' has {} θ row{}: give at most {} steps or more rows",
                    f.display(),
                    rows.len(),
                    if rows.len() == 1 { "" } else { "s" },
                    rows.len()
                );
            }
            file_lines = rows.iter().map(|(l, _)| *l).collect();
            (
                ThetaSource::Sequence(rows.into_iter().map(|(_, t)| t).collect()),
                steps,
                format!("from {}", f.display()),
            )
        }
        (None, None, Some(dist)) => {
            let steps = args
                .steps
                .ok_or_else(|| anyhow!("give --steps N with --theta-random"))?;
            let (d, name) = match dist {
                RandomTheta::Simplex => (ThetaDistribution::Simplex, "simplex"),
                RandomTheta::Vertices => (ThetaDistribution::Vertices, "vertices"),
                RandomTheta::Pieces => (ThetaDistribution::Pieces, "pieces"),
            };
            (
                ThetaSource::Random(d),
                steps,
                format!("random ({name}, seed {})", args.seed),
            )
        }
        (None, None, None) => bail!("give --theta-const, --theta-file or --theta-random"),
    };
    if steps == 0 || steps > MAX_SIMULATION_STEPS {
        bail!("--steps must be in 1..={MAX_SIMULATION_STEPS}, got {steps}");
    }
    let opts = SimulationOptions {
        z0,
        steps,
        theta,
        disturbance,
        seed: args.seed,
        fallback: args.fallback,
    };
    let run = simulate(&problem, &table, &opts).map_err(|e| match e {
        SimulationError::Options(m) if m.starts_with("the disturbance") => {
            anyhow!("--disturbance: {m}")
        }
        SimulationError::Options(m) => anyhow!("{m}"),
        SimulationError::Theta { step, error } => match file_lines.get(step) {
            Some(line) => anyhow!(
                "{}:{line}: θ {error}",
                args.theta_file.as_deref().unwrap_or(Path::new("")).display()
            ),
            None => anyhow!(
                "θ drawn at step {step}: {error} (with [scheduling] pieces use --theta-random pieces)"
            ),
        },
        other => anyhow!("{}: {other}", args.table.display()),
    })?;
    // Everything is computed before anything is written.
    let csv = to_csv(&problem, &run);
    let image = match plot_format {
        Some(format) => {
            let name = args
                .table
                .file_name()
                .map_or_else(|| "table".into(), |s| s.to_string_lossy().into_owned());
            Some(render_time_plot(&time_plot(&problem, &run, &name), format)?)
        }
        None => None,
    };
    print_summary(&args, &problem.name, &theta_text, &run);
    if let Some(path) = &args.output {
        write_output(csv.as_bytes(), path)?;
        outln!("run -> {} ({} rows)", path.display(), run.steps.len());
    }
    if let (Some(path), Some(image)) = (&args.plot, image) {
        write_output(&image, path)?;
        outln!("time plot -> {}", path.display());
    }
    Ok(if run.clean() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
