//! The approximate first stage (`[approximation]`): certified bound, budget, certificate that
//! can fail, and the table against the implicit LP at random points.

use mpc_compile::dp::{compile, CompileError, CompileOptions, Silent};
use mpc_compile::mplp::{certify_approximation, ApproximationOptions};
use mpc_compile::spec::{Problem, SpecErrorKind};
use mpc_compile::table::check::{check_table, CheckOptions};
use mpc_compile::table::{write_scheduled_table_tail, TailSections, WriteOptions};
use mpc_compile::verify::verify;
use mpc_runtime::Table;

use crate::common::spec_text;
use mpc_compile::tolerances::CERTIFY_ACCEPT;

fn approx(text: &str, table: &str) -> String {
    format!("{text}\n[approximation]\n{table}\n")
}

fn options(p: &Problem) -> ApproximationOptions {
    let a = p.approximation.as_ref().expect("approximation");
    ApproximationOptions {
        tolerance_abs: a.tolerance_abs,
        tolerance_rel: a.tolerance_rel,
        max_regions: a.max_regions,
        initial_points: Vec::new(),
    }
}

/// Compile `problem` and write its table with the approximation section.
fn build(problem: &Problem, options: &CompileOptions) -> (mpc_compile::dp::Compiled, Vec<u8>) {
    let compiled = compile(problem, options, &Silent).unwrap_or_else(|e| panic!("{e}"));
    let tail = TailSections {
        approximation: Some(&compiled.approximation),
        signer: None,
        ..TailSections::default()
    };
    let bytes =
        write_scheduled_table_tail(&compiled.controller, &WriteOptions::default(), &tail).unwrap();
    (compiled, bytes)
}

fn certified_build(text: &str) -> (Problem, mpc_compile::dp::Compiled, Vec<u8>) {
    let problem = Problem::from_toml_str(text, "a.toml").unwrap_or_else(|e| panic!("{e}"));
    let options = CompileOptions {
        certify: true,
        ..CompileOptions::default()
    };
    let (compiled, bytes) = build(&problem, &options);
    let cert = compiled.report.first_stage_certificate.as_ref().unwrap();
    assert!(cert.passed(CERTIFY_ACCEPT), "{cert:?}");
    (problem, compiled, bytes)
}

#[test]
fn the_approximate_table_is_feasible_and_within_its_certified_bound_at_random_points() {
    let base = spec_text("besselmann_lpv.toml");
    for table in [
        "tolerance_rel = 0.01\ntolerance_abs = 1e-3",
        "tolerance_abs = 0.05",
    ] {
        let (problem, compiled, bytes) = certified_build(&approx(&base, table));
        let t = Table::parse(&bytes).unwrap();
        let bound = t.approximation(0).expect("approximation section");
        let a = problem.approximation.as_ref().unwrap();
        assert_eq!(
            (bound.tolerance_abs, bound.tolerance_rel),
            (a.tolerance_abs, a.tolerance_rel)
        );
        assert!(bound.bound_abs <= a.tolerance_abs && bound.bound_rel <= a.tolerance_rel);
        let report = verify(&problem, &bytes, 1000, 3).unwrap();
        assert!(report.passed, "{table}: {report:?}");
        assert!(report.feasible > 500, "{report:?}");
        // It is an approximation: somewhere the cost is above the optimum, but within
        // max(bound_abs, bound_rel · J*) (what `passed` checks).
        assert!(report.max_suboptimality > 1e-6, "{report:?}");
        let a = &compiled.report.approximation[0];
        assert_eq!(compiled.controller.region_count(), a.report.regions);
        // Triangles were merged into polygons (fewer regions, some with more than 3 rows).
        assert!(a.report.regions < a.report.triangles, "{a:?}");
        // `check` passes: laws bounded, rows unit, values finite (not required convex).
        let checked = check_table(&t, &CheckOptions::default());
        assert!(checked.failures.is_empty(), "{:?}", checked.failures);
    }
}

/// A relative tolerance of 0.01 % makes the excess LP's epigraph rows t >= a and
/// t >= r·c'v nearly parallel: the simplex must not stop there with "singular basis at
/// optimum" (it solves such an LP a second time with stricter pivots).
#[test]
fn a_tiny_relative_tolerance_still_builds_and_certifies() {
    let base = spec_text("besselmann_lpv.toml");
    let (problem, _, bytes) = certified_build(&approx(
        &base,
        "tolerance_rel = 0.0001\ntolerance_abs = 1e-6\nmax_regions = 20000",
    ));
    let report = verify(&problem, &bytes, 1000, 5).unwrap();
    assert!(report.passed, "{report:?}");
}

/// The approximation's LPs skip the row groups whose generators hold; the table is the one
/// built without screening, byte for byte.
#[test]
fn row_screening_does_not_change_the_approximate_table() {
    let text = approx(
        &spec_text("besselmann_lpv.toml"),
        "tolerance_rel = 0.01\ntolerance_abs = 1e-3",
    );
    let problem = Problem::from_toml_str(&text, "a.toml").unwrap();
    let bytes = |row_screening: bool| {
        let options = CompileOptions {
            row_screening,
            ..CompileOptions::default()
        };
        let (compiled, bytes) = build(&problem, &options);
        (bytes, compiled.report.approximation[0].report.lps)
    };
    assert_eq!(bytes(false), bytes(true));
}

#[test]
fn the_ur5_fast_table_on_its_large_feasible_set_builds_and_verifies() {
    // The UR5 fast CASE 2 spec (control-invariant terminal set: a feasible polygon reaching
    // (−4, 20), values from 2 to 450): two support directions meet one polygon vertex up to
    // round-off, and worst points fall 1e-13 beyond boundary edges. Kept twice, the vertex made
    // a zero-area triangle, and a worst point outside every triangle was not inserted: both
    // stalled the refinement at a gap of 9.6 whatever the tolerance.
    let text = approx(
        &spec_text("ur5_aux16_fast_case2.toml"),
        "tolerance_rel = 0.01\ntolerance_abs = 0.01",
    );
    let (problem, compiled, bytes) = certified_build(&text);
    for a in &compiled.approximation {
        assert!(
            a.bound_abs <= a.tolerance_abs && a.bound_rel <= a.tolerance_rel,
            "{a:?}"
        );
    }
    let report = verify(&problem, &bytes, 300, 4).unwrap();
    assert!(report.passed, "{report:?}");
}

#[test]
fn pieces_are_approximated_one_by_one() {
    let base = spec_text("besselmann_lpv.toml");
    let text = approx(
        &format!("{base}\n[scheduling]\npieces = [[0, 1]]\nsplit = 2\n"),
        "tolerance_rel = 0.02\ntolerance_abs = 1e-3",
    );
    let (problem, compiled, bytes) = certified_build(&text);
    assert_eq!(compiled.approximation.len(), 2);
    let t = Table::parse(&bytes).unwrap();
    assert!(t.approximation(1).is_some());
    let report = verify(&problem, &bytes, 1000, 4).unwrap();
    assert!(report.passed, "{report:?}");
}

#[test]
fn the_certificate_catches_a_perturbed_vertex_solution_and_a_too_large_simplex() {
    let text = approx(
        &spec_text("besselmann_lpv.toml"),
        "tolerance_rel = 0.05\ntolerance_abs = 1e-3",
    );
    let (problem, compiled, _) = certified_build(&text);
    let piece = &compiled.pieces[0];
    let opts = options(&problem);
    let mplp = &piece.first_stage.mplp;
    // Unchanged: passes.
    assert!(certify_approximation(mplp, &piece.solution, &opts).passed(CERTIFY_ACCEPT));
    // A perturbed law (the input moved by 0.3 on one region): infeasible or mispriced.
    let mut bad = piece.solution.clone();
    let u = piece.first_stage.layout.u(0, 0);
    let r = bad.regions.len() / 2;
    bad.regions[r].offset[u] += 0.3;
    let cert = certify_approximation(mplp, &bad, &opts);
    assert!(!cert.passed(CERTIFY_ACCEPT), "{cert:?}");
    // The same triangles judged against a 1e-6 tolerance: too large, the bound LPs fail.
    let strict = ApproximationOptions {
        tolerance_abs: 1e-6,
        tolerance_rel: 0.0,
        ..opts.clone()
    };
    let cert = certify_approximation(mplp, &piece.solution, &strict);
    assert!(cert.dual_failure_count > 0, "{cert:?}");
    assert!(!cert.passed(CERTIFY_ACCEPT));
    // A merged region (more than 3 rows) with one edge pushed out by the feasible set's
    // extent: its law must hold at vertices outside X, where nothing is feasible.
    let mut grown = piece.solution.clone();
    let r = grown
        .regions
        .iter()
        .position(|g| g.a.len() > 3)
        .expect("a merged region");
    grown.regions[r].b[0] += 10.0;
    let cert = certify_approximation(mplp, &grown, &opts);
    assert!(!cert.passed(CERTIFY_ACCEPT), "{cert:?}");
    assert!(cert.max_primal_violation > 1e-3, "{cert:?}");
}

#[test]
fn a_budget_reached_before_the_tolerance_fails_unless_the_bound_is_accepted() {
    let text = approx(
        &spec_text("besselmann_lpv.toml"),
        "tolerance_abs = 1e-6\nmax_regions = 20",
    );
    let problem = Problem::from_toml_str(&text, "a.toml").unwrap();
    match compile(&problem, &CompileOptions::default(), &Silent) {
        Err(e @ CompileError::ApproximationBudget { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("max_regions = 20") && msg.contains("--accept-bound"),
                "{msg}"
            );
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("the budget should have been reached"),
    }
    let accepted = compile(
        &problem,
        &CompileOptions {
            accept_bound: true,
            ..CompileOptions::default()
        },
        &Silent,
    )
    .unwrap();
    let rec = &accepted.approximation[0];
    assert!(rec.bound_abs > 1e-6, "{rec:?}");
    // --accept-bound --certify certifies the bound the table carries, not the spec's
    // tolerance the build did not reach.
    let certified = compile(
        &problem,
        &CompileOptions {
            accept_bound: true,
            certify: true,
            ..CompileOptions::default()
        },
        &Silent,
    )
    .unwrap();
    let cert = certified.report.first_stage_certificate.as_ref().unwrap();
    assert!(
        cert.passed(mpc_compile::tolerances::CERTIFY_ACCEPT),
        "{}",
        cert.summary()
    );
    assert!(accepted.controller.region_count() <= 20);
    let tail = TailSections {
        approximation: Some(&accepted.approximation),
        signer: None,
        ..TailSections::default()
    };
    let bytes =
        write_scheduled_table_tail(&accepted.controller, &WriteOptions::default(), &tail).unwrap();
    // verify takes its allowance from the spec, not from the bound the table carries: a
    // table whose bound exceeds the spec's tolerance does not meet its spec.
    let report = verify(&problem, &bytes, 300, 5).unwrap();
    assert!(!report.passed, "{report:?}");
    assert!(
        report
            .structure
            .iter()
            .any(|s| s.contains("exceeds the spec's tolerance") && s.contains("--accept-bound")),
        "{report:?}"
    );
}

#[test]
fn bad_approximation_tables_are_refused_with_their_field() {
    let base = spec_text("besselmann_lpv.toml");
    let cases = [
        (
            "tolerance_abs = -1.0",
            "approximation.tolerance_abs",
            ">= 0",
        ),
        (
            "max_regions = 10",
            "approximation",
            "tolerance_abs > 0 or tolerance_rel > 0",
        ),
        (
            "tolerance_rel = 0.01\nmax_regions = 1",
            "approximation.max_regions",
            ">= 2",
        ),
        (
            "tolerance_rel = 0.01\ntolerance = 2",
            "approximation.tolerance",
            "unknown key",
        ),
        // A tolerance every law meets (the bound LP was reported infeasible), and one below
        // the LPs' accuracy (the refinement stalled with a certified gap of 0).
        (
            "tolerance_abs = 1e10",
            "approximation.tolerance_abs",
            "not below problem.cost_bound",
        ),
        (
            "tolerance_rel = 1e-12",
            "approximation.tolerance_rel",
            "relative accuracy of the LP",
        ),
    ];
    for (table, path, fragment) in cases {
        let err = Problem::from_toml_str(&approx(&base, table), "bad.toml").expect_err(table);
        assert_eq!(err.path, path, "{table}: {err}");
        assert!(err.to_string().contains(fragment), "{table}: {err}");
        assert!(matches!(
            err.kind,
            SpecErrorKind::Value | SpecErrorKind::Schema
        ));
    }
    // Only two states are supported, said at the table.
    let three = approx(&spec_text("lpv6_np0.toml"), "tolerance_rel = 0.01");
    assert!(
        Problem::from_toml_str(&three, "ok.toml").is_ok(),
        "nz = 2 is accepted"
    );
}
