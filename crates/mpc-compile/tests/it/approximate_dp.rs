//! The approximate dynamic program past two states (`[approximation]` with nz = 3): every
//! stage approximated, the table against the exact DP's at random states, `verify` and
//! `--certify`, budgets and spec rules.

use mpc_compile::dp::{compile, CompileError, CompileOptions, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::{write_scheduled_table_tail, TailSections, WriteOptions};
use mpc_compile::tolerances::CERTIFY_ACCEPT;
use mpc_compile::verify::verify;
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Three states, two vertices, N = 2, Np = 0: small enough that the exact DP runs in a test.
const THREE_STATES: &str = r#"
[problem]
name = "three_states"
norm = "inf"
horizon = 2
polya_degree = 0
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4
[system]
A = [[[0.9, 0.0, 0.0], [0.1, 0.85, 0.05], [0.0, 0.1, 0.8]],
     [[0.79, -0.14, 0.0], [0.24, 0.85, 0.05], [0.0, 0.15, 0.8]]]
B = [[[0.1], [1.0], [0.3]], [[0.2], [0.75], [0.5]]]
[state]
lower = [-5.0, -5.0, -5.0]
upper = [5.0, 5.0, 5.0]
[input]
lower = [-1.0]
upper = [1.0]
[cost]
Q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
R = [[0.1]]
"#;

fn problem(approximation: &str) -> Problem {
    let text = format!("{THREE_STATES}\n{approximation}\n");
    Problem::from_toml_str(&text, "three.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn bytes_of(compiled: &mpc_compile::dp::Compiled) -> Vec<u8> {
    let tail = TailSections {
        approximation: (!compiled.approximation.is_empty()).then_some(&compiled.approximation[..]),
        signer: None,
        ..TailSections::default()
    };
    write_scheduled_table_tail(&compiled.controller, &WriteOptions::default(), &tail).unwrap()
}

/// The table's stored first-stage value at (z, θ), None outside every region.
fn value(t: &Table<'_>, z: &[f64], theta: &[f64]) -> Option<f64> {
    let mut u = vec![0.0; t.dims().nu];
    let e = t.evaluate(z, theta, &mut u).ok()?;
    let mut zhat = vec![0.0; t.dims().nz];
    t.compute_zhat(z, theta, &mut zhat).ok()?;
    t.partition(e.piece)?.region(e.region)?.value_at(&zhat)
}

const APPROXIMATION: &str = "[approximation]\ntolerance_abs = 0.01\ntolerance_rel = 0.01";

#[test]
fn the_approximate_table_is_above_the_exact_value_and_within_the_summed_bound() {
    let exact_problem = problem("");
    let exact = compile(&exact_problem, &CompileOptions::default(), &Silent).unwrap();
    let approx_problem = problem(APPROXIMATION);
    let options = CompileOptions {
        certify: true,
        ..CompileOptions::default()
    };
    let approx = compile(&approx_problem, &options, &Silent).unwrap_or_else(|e| panic!("{e}"));
    // Stage 1 is approximated, its inner set is the feasible set, its certificate passes.
    let stage = approx
        .report
        .stages
        .iter()
        .find(|s| s.stage == 1)
        .expect("stage 1");
    let envelope = stage.approximation.as_ref().expect("stage 1 approximated");
    assert!(
        envelope.set_exact && envelope.within_tolerance,
        "{envelope:?}"
    );
    let cert = envelope.certificate.as_ref().expect("--certify ran");
    assert!(
        cert.passed() && cert.simplices == envelope.simplices,
        "{cert:?}"
    );
    let first = approx.report.first_stage_certificate.as_ref().unwrap();
    assert!(first.passed(CERTIFY_ACCEPT), "{first:?}");
    eprintln!(
        "regions: exact {}, approximate {}",
        exact.controller.region_count(),
        approx.controller.region_count()
    );

    let exact_bytes = bytes_of(&exact);
    let approx_bytes = bytes_of(&approx);
    let (te, ta) = (
        Table::parse(&exact_bytes).unwrap(),
        Table::parse(&approx_bytes).unwrap(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut held, mut worst) = (0, 0.0f64);
    for _ in 0..2000 {
        let z: Vec<f64> = (0..3).map(|_| rng.random_range(-5.0..5.0)).collect();
        let l: f64 = rng.random_range(0.0..1.0);
        let theta = [l, 1.0 - l];
        let (ve, va) = (value(&te, &z, &theta), value(&ta, &z, &theta));
        // X̃ is exact: the approximate table holds every state the exact one holds (and
        // nothing more, up to the tables' region tolerance at the boundary).
        let (Some(ve), Some(va)) = (ve, va) else {
            assert!(
                va.is_none() || ve.is_some(),
                "only the approximate table holds {z:?}"
            );
            continue;
        };
        held += 1;
        let gap = va - ve;
        // Above the exact DP's value (J̃ is an upper bound and the laws cost at most J̃) …
        assert!(gap >= -1e-7, "approximate {va} below exact {ve} at {z:?}");
        // … and within the first stage's tolerance plus stage 1's certified bound.
        let allowed = 0.01f64.max(0.01 * ve) + envelope.bound_abs + 1e-7;
        assert!(gap <= allowed, "gap {gap} above {allowed} at {z:?}");
        worst = worst.max(gap);
    }
    assert!(held > 500, "only {held} states held");
    assert!(
        worst > 1e-6,
        "an approximation somewhere above the optimum ({worst})"
    );
    // `verify` against the first-stage LP built from J̃_1 and X̃_1.
    let report = verify(&approx_problem, &approx_bytes, 500, 5).unwrap();
    assert!(report.passed, "{report:?}");
}

#[test]
fn the_approximate_build_is_deterministic() {
    let p = problem(APPROXIMATION);
    let a = bytes_of(&compile(&p, &CompileOptions::default(), &Silent).unwrap());
    let b = bytes_of(&compile(&p, &CompileOptions::default(), &Silent).unwrap());
    assert_eq!(a, b);
}

#[test]
fn a_stage_budget_reached_is_an_error_with_the_bound_or_a_table_under_accept_bound() {
    let p = problem(
        "[approximation]\ntolerance_abs = 1e-6\nmax_stage_pieces = 8\nmax_regions = 100000",
    );
    match compile(&p, &CompileOptions::default(), &Silent) {
        Err(e @ CompileError::StageApproximationBudget { stage: 1, .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("max_stage_pieces = 8"), "{msg}");
            assert!(msg.contains("--accept-bound"), "{msg}");
        }
        Err(e) => panic!("unexpected error: {e}"),
        Ok(_) => panic!("the budget was not enforced"),
    }
    let options = CompileOptions {
        accept_bound: true,
        ..CompileOptions::default()
    };
    let compiled = compile(&p, &options, &Silent).unwrap_or_else(|e| panic!("{e}"));
    let stage = compiled
        .report
        .stages
        .iter()
        .find(|s| s.stage == 1)
        .unwrap();
    let envelope = stage.approximation.as_ref().unwrap();
    assert!(
        !envelope.within_tolerance && envelope.bound_abs > 1e-6,
        "{envelope:?}"
    );
}

#[test]
fn stage_budgets_are_refused_for_two_states_and_below_four() {
    let two = mpc_compile::spec::Problem::from_toml_str(
        &format!(
            "{}\n[approximation]\ntolerance_abs = 0.01\nmax_stage_pieces = 100\n",
            crate::common::spec_text("besselmann_lpv.toml")
        ),
        "two.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(two.contains("apply to nz >= 3"), "{two}");
    let small = Problem::from_toml_str(
        &format!("{THREE_STATES}\n[approximation]\ntolerance_abs = 0.01\nmax_set_facets = 3\n"),
        "three.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        small.contains("max_set_facets") && small.contains(">= 4"),
        "{small}"
    );
}
