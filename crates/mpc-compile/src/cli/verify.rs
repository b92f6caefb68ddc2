//! `mpc-compile verify`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context};
use mpc_compile::encoding::hex;
use mpc_compile::verify::{rebuild_mismatches, verify_with, Reference};

use super::files::load_spec;
use mpc_compile::table::{parse_table, read_table_bytes};
use mpc_compile::tolerances::{VERIFY_INPUT_MISMATCH, VERIFY_VALUE_GAP, VERIFY_VIOLATION};

pub fn run(
    spec: &Path,
    table: &Path,
    samples: usize,
    seed: u64,
    json: bool,
    reference: Reference,
    rebuild: bool,
) -> anyhow::Result<ExitCode> {
    if samples == 0 {
        bail!("--samples must be at least 1 (a check of zero points proves nothing)");
    }
    let problem = load_spec(spec)?;
    let bytes = read_table_bytes(table)?;
    let stored = parse_table(table, &bytes)?.spec_hash();
    if stored != problem.canonical_hash() {
        bail!(
            "'{}' was built from a different spec than '{}' (spec hash {} in the table, {} for the spec): give the spec the table was built from, or rebuild the table",
            table.display(),
            spec.display(),
            hex(&stored),
            hex(&problem.canonical_hash())
        );
    }
    let mut report = verify_with(&problem, &bytes, samples, seed, reference)
        .with_context(|| format!("{}", table.display()))?;
    let rebuilt = if rebuild && report.structure.is_empty() {
        let differences = rebuild_mismatches(&problem, &bytes)
            .with_context(|| format!("{}: --rebuild", table.display()))?;
        report.passed &= differences.is_empty();
        Some(differences)
    } else {
        None
    };
    if json {
        let mut value = serde_json::to_value(&report)?;
        if let Some(d) = &rebuilt {
            value["rebuild_differences"] = serde_json::to_value(d)?;
        }
        outln!("{}", serde_json::to_string_pretty(&value)?);
    } else if !report.structure.is_empty() {
        outln!(
            "'{}' is not the table '{}' defines ({} difference{}; no sample drawn):",
            table.display(),
            spec.display(),
            report.structure.len(),
            if report.structure.len() == 1 { "" } else { "s" }
        );
        for line in &report.structure {
            outln!("  {line}");
        }
        outln!("FAILED");
    } else {
        outln!(
            "samples {}  feasible {}  outside_but_feasible {}  inside_but_infeasible {}  max_value_gap {:.3e} (tol {:.0e})  max_constraint_violation {:.3e} (tol {:.0e})  solver_failures {}",
            report.samples,
            report.feasible,
            report.outside_but_feasible,
            report.inside_but_infeasible,
            report.max_value_gap,
            VERIFY_VALUE_GAP,
            report.max_constraint_violation,
            VERIFY_VIOLATION,
            report.solver_failures
        );
        outln!(
            "applied input against the law at the spec's λ and monomials: {:.3e} (tol {:.0e})",
            report.max_input_mismatch,
            VERIFY_INPUT_MISMATCH
        );
        if let Some(r) = &report.rounding {
            outln!(
                "f32 rounding, measured (certified): |u − u_law| {:.3e} (2 × {:.3e}), constraint violation {:.3e} ({:.3e}), cost excess beyond the allowance {:.3e} ({:.3e})",
                r.measured_input,
                r.certified.input,
                r.measured_violation,
                r.certified.violation,
                r.measured_cost_excess,
                r.certified.cost_excess
            );
            outln!(
                "f32 rounding, certified from the spec and the stored numbers (the table's own section says): violation {:.3e} ({:.3e}, limit {:.1e}), cost excess {:.3e} ({:.3e}), input {:.3e} ({:.3e})",
                r.certified.violation,
                r.claimed.violation,
                r.limit,
                r.certified.cost_excess,
                r.claimed.cost_excess,
                r.certified.input,
                r.claimed.input
            );
            if r.certified.violation > r.limit && r.claimed.violation <= r.limit && !rebuild {
                // verify cannot know the law before rounding, so its own bound is the looser
                // one; the build's, which the table claims, is checked by a rebuild only.
                outln!(
                    "note: this bound on the violation is above the spec's limit; the table's claim is within it, which `verify --rebuild` confirms or refutes (the build knows the law before rounding)"
                );
            }
        }
        if let Some(b) = &report.stage_bounds {
            outln!(
                "stage bounds, stored in the table (certified again from the spec: lower planes from their multipliers, else the reference solver):"
            );
            for s in &b.stages {
                outln!(
                    "  stage {} piece {}: e_{} {:.6e} ({:.6e}; the spec's build bound {:.6e}; {} simplices, {} by lower planes, {:.2} s)",
                    s.stage,
                    s.piece,
                    s.stage,
                    s.stored,
                    s.certified,
                    s.rebuilt,
                    s.simplices,
                    s.by_planes,
                    s.seconds
                );
            }
            outln!(
                "  total Σ_j max_P e_j {:.6e} ({:.6e})",
                b.stored_total,
                b.certified_total
            );
            for line in &b.failures {
                outln!("  {line}");
            }
        }
        outln!(
            "cost of the applied law above the optimum: at most {:.3e} (absolute), {:.3e} (relative, where J* > 0)",
            report.max_suboptimality, report.max_relative_suboptimality
        );
        outln!(
            "regions checked at their centre: {} ({} without interior skipped), {} failed",
            report.regions_checked,
            report.regions_empty,
            report.region_failure_count
        );
        for line in &report.region_failures {
            outln!("  {line}");
        }
        if report.region_failure_count > report.region_failures.len() {
            outln!(
                "  ... and {} more",
                report.region_failure_count - report.region_failures.len()
            );
        }
        match &rebuilt {
            Some(d) if d.is_empty() => {
                outln!("rebuilt from the spec: the same pieces, regions, laws, values and bounds (approximation, stage bounds, f32 rounding)")
            }
            Some(d) => {
                outln!("rebuilt from the spec: not the table the spec compiles to:");
                for line in d {
                    outln!("  {line}");
                }
            }
            None => {}
        }
        outln!("{}", if report.passed { "PASSED" } else { "FAILED" });
    }
    Ok(if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
