//! The dynamic program end to end: compile a spec, then check the table against
//! the first-stage LP solved directly (clarabel) at random (z, θ).

use mpc_compile::dp::{compile, CompileError, CompileOptions, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::write_scheduled_table;
use mpc_compile::verify::verify;

use crate::common::spec_path;

/// Builds with the region certificate (every first-stage region), then samples.
fn build_and_verify(problem: &Problem, samples: usize) -> (usize, Vec<u8>) {
    let options = CompileOptions {
        certify: true,
        ..CompileOptions::default()
    };
    let compiled = compile(problem, &options, &Silent).expect("compile");
    let certificate = compiled.report.first_stage_certificate.as_ref().unwrap();
    assert!(
        certificate.passed(1e-7),
        "{}: {certificate:?}",
        problem.name
    );
    assert_eq!(certificate.regions, compiled.controller.region_count());
    let bytes = write_scheduled_table(&compiled.controller).expect("write table");
    let report = verify(problem, &bytes, samples, 7).expect("verify");
    eprintln!("{}: {:?}", problem.name, report);
    assert!(report.feasible > 0, "{}: no feasible sample", problem.name);
    assert!(report.passed, "{}: {report:?}", problem.name);
    (compiled.controller.region_count(), bytes)
}

/// A small two-vertex LPV system used for the variants below.
fn variant(
    extra_tables: &str,
    extra_cost: &str,
    norm: &str,
    d: usize,
    np: usize,
    n: usize,
) -> Problem {
    let text = format!(
        r#"
[problem]
name = "variant"
norm = "{norm}"
horizon = {n}
polya_degree = {np}
input_degree = {d}
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [ [[1.0, 0.1], [0.0, 0.9]], [[0.9, 0.2], [-0.1, 1.0]] ]
B = [ [[0.0], [0.1]], [[0.05], [0.12]] ]
{extra_tables}

[state]
lower = [-4.0, -4.0]
upper = [4.0, 4.0]

[input]
lower = [-1.0]
upper = [1.0]

[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[0.2]]
{extra_cost}
"#
    );
    Problem::from_toml_str(&text, "variant.toml").expect("variant spec")
}

#[test]
fn besselmann_lpv_table_equals_implicit_optimum() {
    let p = Problem::from_file(&spec_path("besselmann_lpv.toml")).unwrap();
    let (regions, bytes) = build_and_verify(&p, 600);
    assert!(regions > 10);
    // Deterministic: a second build (without the certificate) gives the same bytes.
    let again = compile(&p, &CompileOptions::default(), &Silent).unwrap();
    assert_eq!(write_scheduled_table(&again.controller).unwrap(), bytes);
}

#[test]
fn besselmann_robust_table_equals_implicit_optimum() {
    let p = Problem::from_file(&spec_path("besselmann_robust.toml")).unwrap();
    build_and_verify(&p, 600);
}

#[test]
fn one_norm_affine_input() {
    build_and_verify(&variant("", "", "1", 1, 1, 2), 300);
}

#[test]
fn quadratic_input_degree_two() {
    build_and_verify(&variant("", "", "inf", 2, 0, 2), 300);
}

#[test]
fn single_stage_horizon() {
    build_and_verify(&variant("", "", "inf", 1, 2, 1), 300);
}

#[test]
fn box_disturbance_and_affine_term() {
    let tables = r#"
E = [ [[0.05], [0.0]], [[0.0], [0.05]] ]
f = [ [0.01, 0.0], [0.0, -0.01] ]

[disturbance]
lower = [-1.0]
upper = [1.0]
"#;
    build_and_verify(&variant(tables, "", "inf", 1, 1, 2), 300);
}

#[test]
fn reference_tracking() {
    build_and_verify(
        &variant("", "z_ref = [1.0, 0.0]\nu_ref = [0.1]", "inf", 1, 1, 2),
        300,
    );
}

#[test]
fn lti_case_single_vertex() {
    let text = r#"
[problem]
name = "lti"
norm = "1"
horizon = 2
polya_degree = 0
input_degree = 0
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [ [[1.0, 1.0], [0.0, 1.0]] ]
B = [ [[0.0], [1.0]] ]

[state]
lower = [-5.0, -5.0]
upper = [5.0, 5.0]

[input]
lower = [-1.0]
upper = [1.0]

[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]
"#;
    let p = Problem::from_toml_str(text, "lti.toml").unwrap();
    build_and_verify(&p, 400);
}

#[test]
fn empty_feasible_set_is_reported() {
    // The terminal set cannot be reached from anywhere in Z with |u| <= 0.01.
    let text = r#"
[problem]
name = "empty"
norm = "inf"
horizon = 2
polya_degree = 0
input_degree = 0
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [ [[1.0, 0.0], [0.0, 1.0]] ]
B = [ [[1.0], [0.0]] ]
f = [ [3.0, 3.0] ]

[state]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]

[input]
lower = [-0.01]
upper = [0.01]

[terminal]
lower = [-0.1, -0.1]
upper = [0.1, 0.1]

[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]
"#;
    let p = Problem::from_toml_str(text, "empty.toml").unwrap();
    match compile(&p, &CompileOptions::default(), &Silent) {
        Err(CompileError::EmptyFeasibleSet { .. }) => {}
        Err(e) => panic!("expected an empty-feasible-set error, got {e}"),
        Ok(_) => panic!("expected an empty-feasible-set error, got a table"),
    }
}

#[test]
fn exported_stage_mplps_resolve_to_the_same_partition() {
    let p = Problem::from_file(&spec_path("besselmann_lpv.toml")).unwrap();
    let options = CompileOptions {
        keep_stage_mplps: true,
        ..CompileOptions::default()
    };
    let compiled = compile(&p, &options, &Silent).unwrap();
    let stages: Vec<usize> = compiled.stage_mplps.iter().map(|s| s.stage).collect();
    assert_eq!(stages, vec![2, 1, 0]);
    let first = &compiled.stage_mplps.last().unwrap().mplp;
    // Round trip through the JSON interchange format.
    let json = serde_json::to_string(first).unwrap();
    let back: mpc_compile::mplp::Mplp = serde_json::from_str(&json).unwrap();
    let sol = mpc_compile::mplp::solve(&back, &Default::default()).unwrap();
    assert_eq!(sol.regions.len(), compiled.pieces[0].solution.regions.len());
}

/// The simplex reference of `verify` classifies the same samples as clarabel and
/// passes the same table; both catch a table compiled for other bounds.
#[test]
fn verify_with_the_simplex_reference_agrees_with_clarabel() {
    use mpc_compile::verify::{verify_with, Reference};
    let problem = Problem::from_file(&spec_path("besselmann_lpv.toml")).expect("spec");
    let compiled = compile(&problem, &CompileOptions::default(), &Silent).expect("compile");
    let bytes = write_scheduled_table(&compiled.controller).expect("write table");
    let by_clarabel = verify_with(&problem, &bytes, 300, 11, Reference::Clarabel).unwrap();
    let by_simplex = verify_with(&problem, &bytes, 300, 11, Reference::Simplex).unwrap();
    assert!(
        by_clarabel.passed && by_simplex.passed,
        "{by_clarabel:?} {by_simplex:?}"
    );
    assert_eq!(by_clarabel.feasible, by_simplex.feasible);
    assert!(by_simplex.feasible > 100);
    // A table whose input bound is looser than the spec's gives laws that are not
    // optimal (or not feasible) for the spec: the simplex reference sees it too.
    let loose_text = std::fs::read_to_string(spec_path("besselmann_lpv.toml"))
        .unwrap()
        .replace("upper = [1.0]", "upper = [1.5]");
    let loose = Problem::from_toml_str(&loose_text, "loose.toml").unwrap();
    let mut wrong = compile(&loose, &CompileOptions::default(), &Silent)
        .expect("compile")
        .controller;
    wrong.spec_hash = problem.canonical_hash();
    for piece in &mut wrong.pieces {
        piece.controller.spec_hash = wrong.spec_hash;
    }
    let wrong_bytes = write_scheduled_table(&wrong).expect("write table");
    let report = verify_with(&problem, &wrong_bytes, 300, 11, Reference::Simplex).unwrap();
    assert!(!report.passed, "{report:?}");
}

/// The coverage check counts a point as covered when the runtime would find its
/// region: the same membership tolerance as the tables.
#[test]
fn coverage_uses_the_table_region_tolerance() {
    assert_eq!(
        mpc_compile::tolerances::COVERAGE_REGION_MEMBERSHIP,
        mpc_compile::tolerances::TABLE_REGION_MEMBERSHIP
    );
}
