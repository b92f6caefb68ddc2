//! `mpc-compile diff-tables`: regression check of two tables ([`mpc_compile::table::diff`]
//! compares them; this prints the comparison).

use std::path::PathBuf;
use std::process::ExitCode;

use mpc_compile::table::diff::{diff_tables, SamplingSkipped, TableDiff};
use mpc_compile::table::{parse_table, read_table_bytes};
use serde::Serialize;

/// Arguments of `diff-tables`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Exit status: 0 the tables are byte-identical; 1 they differ; 2 a table cannot be read or is \
invalid.
Sampling: ẑ uniform in the bounding box of the union of both tables' regions (enlarged by 5% \
per side), θ uniform on the simplex, z = A(θ)⁻¹(ẑ − f(θ)) with table A's A(θ), f(θ) (z = ẑ \
where A(θ) is singular); both tables are evaluated at (z, θ) with the runtime's evaluate().
Tables with scheduling pieces are compared piece by piece (vertices, then each piece's \
sections); θ is then drawn uniformly in a piece, alternately one of A's and one of B's, and θ \
in no piece of a table is counted as off its scheduling set.")]
pub struct Args {
    /// Reference table.
    a: PathBuf,
    /// Table to compare with A.
    b: PathBuf,
    /// Number of random (z, θ) points.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// The JSON report: the two paths, then the comparison.
#[derive(Debug, Serialize)]
struct Report {
    a: String,
    b: String,
    #[serde(flatten)]
    diff: TableDiff,
    /// Why sampling was not done, if it was not.
    sampling_skipped: Option<String>,
}

fn fmt_vec(v: &[f64]) -> String {
    // Shortest round-trip form, so that a reported point can be re-evaluated exactly.
    let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", s.join(", "))
}

fn print_text(report: &Report) {
    let r = &report.diff;
    outln!("A {} ({} bytes)", report.a, r.bytes_a);
    outln!("B {} ({} bytes)", report.b, r.bytes_b);
    if r.identical {
        outln!("identical: the tables are byte-identical");
        return;
    }
    outln!("different");
    if r.header.is_empty() {
        outln!("header: no differing field");
    }
    for f in &r.header {
        outln!("header  {:<18} A {}  B {}", f.field, f.a, f.b);
    }
    outln!(
        "sections differing: {}",
        if r.sections.is_empty() {
            "none".into()
        } else {
            r.sections.join(", ")
        }
    );
    if let Some(why) = &report.sampling_skipped {
        outln!("no sampling: {why}");
    }
    if let Some(s) = &r.sampling {
        outln!(
            "sampled {} points (seed {}, ẑ box {} .. {}{}): both inside {}, only A inside {}, only B inside {}, both outside {}{}, other errors {}",
            s.samples,
            s.seed,
            fmt_vec(&s.zhat_box.0),
            fmt_vec(&s.zhat_box.1),
            if s.z_equals_zhat > 0 { format!(", z = ẑ at {} singular A(θ)", s.z_equals_zhat) } else { String::new() },
            s.both_inside,
            s.only_a_inside,
            s.only_b_inside,
            s.both_outside,
            if s.off_scheduling_set_a + s.off_scheduling_set_b > 0 {
                format!(
                    ", θ off A's scheduling set {}, off B's {}",
                    s.off_scheduling_set_a, s.off_scheduling_set_b
                )
            } else {
                String::new()
            },
            s.errors
        );
        match &s.max_u_diff_at {
            Some(p) => outln!(
                "largest |u_A - u_B| = {:e} at z {} theta {} (u_A {}, u_B {})",
                s.max_u_diff,
                fmt_vec(&p.z),
                fmt_vec(&p.theta),
                fmt_vec(p.u_a.as_deref().unwrap_or(&[])),
                fmt_vec(p.u_b.as_deref().unwrap_or(&[]))
            ),
            None => outln!("largest |u_A - u_B|: no point inside both tables"),
        }
        for p in &s.one_sided {
            let which = if p.u_a.is_some() { "only A" } else { "only B" };
            outln!(
                "{which} inside at z {} theta {}",
                fmt_vec(&p.z),
                fmt_vec(&p.theta)
            );
        }
    }
}

fn run_inner(args: &Args) -> anyhow::Result<ExitCode> {
    let bytes_a = read_table_bytes(&args.a)?;
    let bytes_b = read_table_bytes(&args.b)?;
    let a = parse_table(&args.a, &bytes_a)?;
    let b = parse_table(&args.b, &bytes_b)?;
    let diff = diff_tables(&a, &b, args.samples, args.seed);
    let report = Report {
        a: args.a.display().to_string(),
        b: args.b.display().to_string(),
        sampling_skipped: diff.sampling_skipped.map(|why| {
            match why {
                SamplingSkipped::DimensionsDiffer => {
                    "nz, nu or ntheta differ: the laws are not comparable"
                }
                SamplingSkipped::NoSamples => "--samples 0",
            }
            .to_string()
        }),
        diff,
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
    }
    Ok(if report.diff.identical {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Exit status 1 means "different", so input errors get 2 instead of main's 1.
    super::STDOUT_FAILURE_CODE.store(2, std::sync::atomic::Ordering::Relaxed);
    match run_inner(&args) {
        Ok(code) => Ok(code),
        Err(e) => {
            eprintln!("mpc-compile: error: {e:#}");
            Ok(ExitCode::from(2))
        }
    }
}
