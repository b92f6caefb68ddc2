//! `mpc-compile eval`: evaluates a table at one point or at every line of a JSONL file,
//! through `mpc_runtime::Table::evaluate` (or `evaluate_with_fallback`).

use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, bail, Context};
use mpc_runtime::{EvalError, Evaluation, Table, THETA_TOL};
use serde::{Deserialize, Serialize};

use mpc_compile::table::{parse_table, read_table_bytes};

/// Arguments of `eval`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Exit status: 0 ok (also with --fallback outside the regions); 3 the point is outside every \
region (without --fallback); 1 on an error (bad table, bad input). With --batch: 0 when no \
line gave an error, 1 otherwise (every line is still answered).

Batch format: one JSON object {\"z\":[...],\"theta\":[...]} per input line; one JSON object \
per output line, in input order, on stdout:
  {\"status\":\"ok\",\"region\":R,\"law\":L,\"u\":[...]}  (with --fallback also \"fallback\" and \"violation\"; \
for a table with scheduling pieces also \"piece\":P first, R and L then count within piece P)
  {\"status\":\"outside\",\"max_violation\":V}
  {\"status\":\"error\",\"line\":N,\"message\":\"...\"}")]
pub struct Args {
    /// Table written by `mpc-compile build`.
    table: PathBuf,
    /// State z: nz comma-separated numbers, e.g. --z=-1.5,2.
    #[arg(
        long,
        value_name = "Z1,Z2,...",
        allow_hyphen_values = true,
        required_unless_present = "batch",
        conflicts_with = "batch",
        requires = "theta"
    )]
    z: Option<String>,
    /// Scheduling parameter θ: nθ comma-separated numbers >= 0 summing to 1 (tolerance 1e-6).
    #[arg(
        long,
        value_name = "T1,T2,...",
        allow_hyphen_values = true,
        required_unless_present = "batch",
        conflicts_with = "batch",
        requires = "z"
    )]
    theta: Option<String>,
    /// Evaluate every line of FILE (JSONL, `-` for stdin) and print one JSON line per input line.
    #[arg(long, value_name = "FILE.jsonl")]
    batch: Option<PathBuf>,
    /// Print the single-point result as one JSON object (the batch line format).
    #[arg(long)]
    json: bool,
    /// Outside every region, apply the law of the least-violated region instead of failing
    /// (no constraint or stability guarantee; the violation says how far outside).
    #[arg(long)]
    fallback: bool,
}

/// One output line of the batch format.
#[derive(Debug, Serialize)]
#[serde(tag = "status", rename_all = "lowercase")]
enum Outcome {
    Ok {
        #[serde(skip_serializing_if = "Option::is_none")]
        piece: Option<usize>,
        region: usize,
        law: usize,
        u: Vec<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        fallback: Option<bool>,
        #[serde(skip_serializing_if = "Option::is_none")]
        violation: Option<f64>,
    },
    Outside {
        max_violation: f64,
    },
    Error {
        #[serde(skip_serializing_if = "Option::is_none")]
        line: Option<usize>,
        message: String,
    },
}

/// One input line of the batch format.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Point {
    z: Vec<f64>,
    theta: Vec<f64>,
}

/// A user-facing message for an evaluation error; `flag` tells whether the input came from
/// `--z/--theta` (then the flags are named) or from a batch line.
fn describe(e: &EvalError, t: &Table<'_>, flag: bool) -> String {
    let d = t.dims();
    let name = |what: &str| {
        if flag {
            format!("--{what}")
        } else {
            what.to_string()
        }
    };
    match *e {
        EvalError::Length {
            what,
            expected,
            found,
        } => {
            let dim = if what == "theta" { "ntheta" } else { "nz" };
            format!(
                "{} has {found} values, but the table has {dim} = {expected}: give {expected} numbers",
                name(what)
            )
        }
        EvalError::NonFiniteInput { what } => {
            format!("{} contains NaN or infinity: give finite numbers", name(what))
        }
        EvalError::ThetaOffSimplex { min, sum } => format!(
            "{} is off the unit simplex (smallest component {}, sum {}): give {} numbers >= 0 that sum to 1 (tolerance {THETA_TOL:e})",
            name("theta"),
            short(min),
            short(sum),
            d.ntheta
        ),
        EvalError::NonFiniteResult { what } => format!(
            "{what} overflowed to a non-finite value: the inputs are far too large for this table"
        ),
        EvalError::Outside { max_violation } => {
            format!("state outside every region (least violation {max_violation:e})")
        }
        EvalError::ThetaOffSchedulingSet { distance } => format!(
            "{} is off the table's scheduling set (distance {distance:e} from the nearest piece, tolerance {:e}): give θ in one of the pieces (`mpc-compile inspect` lists them)",
            name("theta"),
            t.scheduling_tolerance()
        ),
        EvalError::Corrupt => "internal table inconsistency (please report it)".into(),
        other => format!("{other}"),
    }
}

fn evaluate(
    t: &Table<'_>,
    z: &[f64],
    theta: &[f64],
    fallback: bool,
) -> Result<(Evaluation, Vec<f64>), EvalError> {
    let mut u = vec![0.0; t.dims().nu];
    let e = if fallback {
        t.evaluate_with_fallback(z, theta, &mut u)?
    } else {
        t.evaluate(z, theta, &mut u)?
    };
    Ok((e, u))
}

fn outcome(
    t: &Table<'_>,
    z: &[f64],
    theta: &[f64],
    fallback: bool,
    line: Option<usize>,
) -> Outcome {
    match evaluate(t, z, theta, fallback) {
        Ok((e, u)) => Outcome::Ok {
            piece: (t.format_version() != mpc_runtime::format::FORMAT_VERSION).then_some(e.piece),
            region: e.region,
            law: e.law,
            u,
            fallback: fallback.then_some(e.fallback),
            violation: fallback.then_some(e.violation),
        },
        Err(EvalError::Outside { max_violation }) => Outcome::Outside { max_violation },
        Err(e) => Outcome::Error {
            line,
            message: match line {
                Some(n) => format!("line {n}: {}", describe(&e, t, false)),
                None => describe(&e, t, true),
            },
        },
    }
}

/// Parses `--z`/`--theta` text: comma-separated numbers.
fn parse_list(flag: &str, text: &str) -> anyhow::Result<Vec<f64>> {
    if text.trim().is_empty() {
        bail!("--{flag} is empty: give comma-separated numbers, e.g. --{flag}=0.5,-1");
    }
    text.split(',')
        .enumerate()
        .map(|(i, s)| {
            s.trim().parse::<f64>().map_err(|_| {
                anyhow!(
                    "--{flag}: value {} '{}' is not a number: give comma-separated numbers, e.g. --{flag}=0.5,-1",
                    i + 1,
                    s.trim()
                )
            })
        })
        .collect()
}

fn single(t: &Table<'_>, args: &Args, z: &str, theta: &str) -> anyhow::Result<ExitCode> {
    let z = parse_list("z", z)?;
    let theta = parse_list("theta", theta)?;
    let out = outcome(t, &z, &theta, args.fallback, None);
    if args.json {
        outln!("{}", serde_json::to_string(&out)?);
    }
    match out {
        Outcome::Ok {
            piece,
            region,
            law,
            u,
            fallback,
            violation,
        } => {
            if !args.json {
                let u: Vec<String> = u.iter().map(|v| format!("{v:?}")).collect();
                let piece = piece.map_or(String::new(), |p| format!("piece {p}  "));
                outln!("{piece}region {region}  law {law}  u [{}]", u.join(", "));
                if fallback == Some(true) {
                    outln!(
                        "fallback: state outside every region by {:e}; the least-violated region's law was applied (no guarantee)",
                        violation.unwrap_or(f64::NAN)
                    );
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Outcome::Outside { max_violation } => {
            if !args.json {
                outln!("outside: the state is outside every region (least violation {max_violation:e}); use --fallback to apply the nearest region's law");
            }
            Ok(ExitCode::from(3))
        }
        Outcome::Error { message, .. } => Err(anyhow!(message)),
    }
}

/// Strips serde_json's " at line L column C" (always line 1 here) and names the column.
fn json_message(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let msg = text
        .rfind(" at line ")
        .map_or(text.as_str(), |i| &text[..i]);
    format!(
        "invalid point: {msg} (column {}); expected {{\"z\":[...],\"theta\":[...]}}",
        e.column()
    )
}

/// A number for a message: plain for moderate magnitudes, exponent form otherwise (never a
/// 309-digit 1e308).
fn short(x: f64) -> String {
    let a = x.abs();
    // A display range, not a tolerance.
    if a == 0.0 || (1e-4..1e6).contains(&a) || !a.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Longest accepted batch line in bytes (a point of the largest table is a few KB).
const MAX_BATCH_LINE: usize = 1 << 20;

fn batch(t: &Table<'_>, args: &Args, path: &Path) -> anyhow::Result<ExitCode> {
    let mut input: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        // Not the bounded whole-file reader: a batch is a stream, read line by line with
        // every line bounded (MAX_BATCH_LINE), so memory stays bounded whatever the file is.
        // A FIFO (a shell's `<(generator)`) or `-` is a deliberate input and is read as it
        // comes; `/dev/zero` ends at the first line's bound; a directory fails on read.
        let f = std::fs::File::open(path).map_err(|e| {
            anyhow!(
                "cannot read batch file '{}': {e} (check the path)",
                path.display()
            )
        })?;
        Box::new(std::io::BufReader::new(f))
    };
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let (mut lines, mut errors, mut first_error) = (0usize, 0usize, None);
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let n = std::io::Read::take(&mut input, MAX_BATCH_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .with_context(|| {
                format!(
                    "cannot read batch file '{}' (give a JSONL file, or - for stdin)",
                    path.display()
                )
            })?;
        if n == 0 {
            break;
        }
        lines += 1;
        if buf.len() > MAX_BATCH_LINE {
            out.flush().ok();
            anyhow::bail!(
                "batch file '{}' line {lines}: longer than {MAX_BATCH_LINE} bytes (give one JSON object per line)",
                path.display()
            );
        }
        while buf.last().is_some_and(|b| *b == b'\n' || *b == b'\r') {
            buf.pop();
        }
        let line = Some(lines);
        let result = match std::str::from_utf8(&buf) {
            Err(_) => Outcome::Error {
                line,
                message: format!("line {lines}: not UTF-8 text"),
            },
            Ok(text) if text.trim().is_empty() => Outcome::Error {
                line,
                message: format!(
                    "line {lines}: empty line; expected {{\"z\":[...],\"theta\":[...]}}"
                ),
            },
            Ok(text) => match serde_json::from_str::<Point>(text) {
                Ok(p) => outcome(t, &p.z, &p.theta, args.fallback, line),
                Err(e) => Outcome::Error {
                    line,
                    message: format!("line {lines}: {}", json_message(&e)),
                },
            },
        };
        if matches!(result, Outcome::Error { .. }) {
            errors += 1;
            first_error.get_or_insert(lines);
        }
        serde_json::to_writer(&mut out, &result)?;
        out.write_all(b"\n").context("writing to stdout")?;
    }
    out.flush().context("writing to stdout")?;
    if let Some(first) = first_error {
        eprintln!("mpc-compile: {errors} of {lines} lines gave an error (first: line {first})");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let bytes = read_table_bytes(&args.table)?;
    let table = parse_table(&args.table, &bytes)?;
    match (&args.batch, &args.z, &args.theta) {
        (Some(path), _, _) => batch(&table, &args, path),
        (None, Some(z), Some(theta)) => single(&table, &args, z, theta),
        _ => bail!("give --z and --theta, or --batch FILE.jsonl"),
    }
}
