//! `mpc-compile eval`: evaluates a table at one point or at every line of a JSONL file,
//! through `mpc_runtime::Table::evaluate` (or `evaluate_with_fallback`).

use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, bail, Context};
use mpc_runtime::{EvalError, Evaluation, Table, THETA_TOL};
use serde::{Deserialize, Serialize};

use mpc_compile::encoding::hex;
use mpc_compile::simulation::project_onto_input_set;
use mpc_compile::spec::Problem;
use mpc_compile::table::{parse_table, read_table_bytes};

use super::files::{load_spec, Paths};

/// Arguments of `eval`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
The text form rounds for people (6 significant digits; entries below 1e-12 of the largest of \
their vector print as 0); the JSON keeps every digit. ẑ = A(θ) z + f(θ) is the point the table \
partitions; value is the stored first-stage optimal cost at ẑ.

Fallback inputs: the table stores no input bounds, so the least-violated region's law can give \
an input outside U. With --spec (the spec the table was built from; its hash is checked) that \
input is projected onto the spec's input set (box: clamped); without it the output says that \
it is not clipped.

Exit status: 0 ok (also with --fallback outside the regions); 3 the point is outside every \
region (without --fallback); 1 on an error (bad table, bad input). With --batch: 0 when no \
line gave an error, 1 otherwise (every line is still answered).

Batch format: one JSON object {\"z\":[...],\"theta\":[...]} per input line; one JSON object \
per output line, in input order, on stdout:
  {\"status\":\"ok\",\"region\":R,\"law\":L,\"zhat\":[...],\"u\":[...],\"value\":J}  (\"value\" only when \
the table stores values; with --fallback also \"fallback\", \"violation\", and for a fallback \"projected\" (whether \
--spec projected u onto the input set) and \"u_law\", the law's own input, when that changed u; for a table with scheduling pieces also \"piece\":P first, R and L \
then count within piece P)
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
    /// The spec the table was built from: with --fallback, fallback inputs are projected onto
    /// its input set (the table stores no input bounds).
    #[arg(long, value_name = "SPEC.toml")]
    spec: Option<PathBuf>,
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
        zhat: Vec<f64>,
        u: Vec<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        value: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        fallback: Option<bool>,
        #[serde(skip_serializing_if = "Option::is_none")]
        violation: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        projected: Option<bool>,
        #[serde(skip_serializing_if = "Option::is_none")]
        u_law: Option<Vec<f64>>,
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

/// The runtime's answer, ẑ, u and the region's value at ẑ (when stored).
type Answer = (Evaluation, Vec<f64>, Vec<f64>, Option<f64>);

fn evaluate(t: &Table<'_>, z: &[f64], theta: &[f64], fallback: bool) -> Result<Answer, EvalError> {
    let mut u = vec![0.0; t.dims().nu];
    let e = if fallback {
        t.evaluate_with_fallback(z, theta, &mut u)?
    } else {
        t.evaluate(z, theta, &mut u)?
    };
    let mut zhat = vec![0.0; t.dims().nz];
    t.compute_zhat(z, theta, &mut zhat)?;
    let value = t
        .partition(e.piece)
        .and_then(|p| p.region(e.region))
        .and_then(|r| r.value_at(&zhat));
    Ok((e, zhat, u, value))
}

/// What the evaluation of one point gives; `spec` (checked against the table) clips fallback
/// inputs.
fn outcome(
    t: &Table<'_>,
    z: &[f64],
    theta: &[f64],
    fallback: bool,
    spec: Option<&Problem>,
    line: Option<usize>,
) -> Outcome {
    match evaluate(t, z, theta, fallback) {
        Ok((e, zhat, u, value)) => {
            let projected = match (e.fallback, spec) {
                (true, Some(p)) => match project_onto_input_set(p, &u) {
                    Ok(w) => Some(w),
                    Err(error) => {
                        let message = match line {
                            Some(n) => format!("line {n}: {error}"),
                            None => error.to_string(),
                        };
                        return Outcome::Error { line, message };
                    }
                },
                _ => None,
            };
            let was_projected = projected.is_some();
            let (u, u_law) = match projected {
                Some(w) if w != u => (w, Some(u)),
                _ => (u, None),
            };
            Outcome::Ok {
                piece: (t.format_version() != mpc_runtime::format::FORMAT_VERSION)
                    .then_some(e.piece),
                region: e.region,
                law: e.law,
                zhat,
                u,
                value,
                fallback: fallback.then_some(e.fallback),
                violation: fallback.then_some(e.violation),
                projected: (fallback && e.fallback).then_some(was_projected),
                u_law,
            }
        }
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

/// A number for people: 6 significant digits, trailing zeros dropped, exponent form below
/// 1e-4 and from 1e6 on.
pub(super) fn for_people(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        return format!("{}", if x == 0.0 { 0.0 } else { x });
    }
    // Display ranges, not tolerances.
    if (1e-4..1e6).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
        let text = format!("{x:.decimals$}");
        let text = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        };
        if text == "-0" {
            "0".into()
        } else {
            text
        }
    } else {
        let text = format!("{x:.5e}");
        match text.split_once('e') {
            Some((m, e)) => {
                let m = if m.contains('.') {
                    m.trim_end_matches('0').trim_end_matches('.')
                } else {
                    m
                };
                format!("{m}e{e}")
            }
            None => text,
        }
    }
}

/// A vector for people: `[a, b]` with [`for_people`] entries, an entry below 1e-12 of the
/// vector's largest magnitude (at least 1) printed as 0; the flag tells whether one was.
pub(super) fn vector_for_people(v: &[f64]) -> (String, bool) {
    let scale = v.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let mut zeroed = false;
    let items: Vec<String> = v
        .iter()
        .map(|&x| {
            // A display threshold (round-off of an exact zero), not a tolerance.
            if x != 0.0 && x.abs() < 1e-12 * scale {
                zeroed = true;
                "0".to_string()
            } else {
                for_people(x)
            }
        })
        .collect();
    (format!("[{}]", items.join(", ")), zeroed)
}

fn single(
    t: &Table<'_>,
    args: &Args,
    spec: Option<&Problem>,
    z: &str,
    theta: &str,
) -> anyhow::Result<ExitCode> {
    let z = parse_list("z", z)?;
    let theta = parse_list("theta", theta)?;
    let out = outcome(t, &z, &theta, args.fallback, spec, None);
    if args.json {
        outln!("{}", serde_json::to_string(&out)?);
    }
    match out {
        Outcome::Ok {
            piece,
            region,
            law,
            zhat,
            u,
            value,
            fallback,
            violation,
            projected,
            u_law,
        } => {
            if !args.json {
                let piece = piece.map_or(String::new(), |p| format!("piece {p}  "));
                outln!("{piece}region {region}  law {law}");
                let is_fallback = fallback == Some(true);
                if is_fallback {
                    outln!(
                        "FALLBACK: ẑ is outside every region (by {}); the least-violated region's law was applied (no guarantee)",
                        for_people(violation.unwrap_or(f64::NAN))
                    );
                }
                let (zh, z0) = vector_for_people(&zhat);
                outln!("zhat   {zh}   (A(θ) z + f(θ))");
                let (us, u0) = vector_for_people(&u);
                match (projected, &u_law) {
                    (Some(true), Some(law_u)) => outln!(
                        "u      {us}   (clipped: projected onto the input set of the spec; the law gives {})",
                        vector_for_people(law_u).0
                    ),
                    (Some(true), None) => {
                        outln!("u      {us}   (the law's input lies in the input set of the spec)")
                    }
                    (Some(false), _) => outln!(
                        "u      {us}   NOT CLIPPED: may be outside the input bounds (the table stores none; give --spec to clip)"
                    ),
                    _ => outln!("u      {us}"),
                }
                match value {
                    Some(v) if is_fallback => outln!(
                        "value  {}   (region {region}'s affine value extrapolated outside it)",
                        for_people(v)
                    ),
                    Some(v) => outln!("value  {}   (first-stage optimal cost at ẑ)", for_people(v)),
                    None => outln!("value  -   (the table stores no values)"),
                }
                if z0 || u0 {
                    outln!("(entries below 1e-12 of their vector's largest printed as 0; --json gives every digit)");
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

fn batch(
    t: &Table<'_>,
    args: &Args,
    spec: Option<&Problem>,
    path: &Path,
) -> anyhow::Result<ExitCode> {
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
                Ok(p) => outcome(t, &p.z, &p.theta, args.fallback, spec, line),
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
    let spec = match &args.spec {
        Some(path) => {
            Paths::new()
                .input("TABLE", &args.table)
                .input("--spec", path)
                .check()?;
            let problem = load_spec(path)?;
            if table.spec_hash() != problem.canonical_hash() {
                bail!(
                    "'{}' was built from a different spec than '{}' (spec hash {} in the table, {} for the spec): give the spec the table was built from",
                    args.table.display(),
                    path.display(),
                    hex(&table.spec_hash()),
                    hex(&problem.canonical_hash())
                );
            }
            Some(problem)
        }
        None => None,
    };
    let spec = spec.as_ref();
    match (&args.batch, &args.z, &args.theta) {
        (Some(path), _, _) => batch(&table, &args, spec, path),
        (None, Some(z), Some(theta)) => single(&table, &args, spec, z, theta),
        _ => bail!("give --z and --theta, or --batch FILE.jsonl"),
    }
}
