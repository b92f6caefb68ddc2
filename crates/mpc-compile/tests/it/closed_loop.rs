//! Closed-loop study on Besselmann & Löfberg's LPV example (docs/formulation.md §9): both tables
//! are compiled here from the stored specs, written to bytes and run through
//! `mpc-runtime` against the clairvoyant references.

use std::path::PathBuf;

use mpc_compile::closed_loop::{
    run_study, LabelledTable, RunOutcome, StudyOptions, StudyReport, ThetaDistribution,
    CLAIRVOYANT_MPC_LABEL, THETA_AWARE_LABEL,
};
use mpc_compile::dp::{compile, CompileOptions, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::write_scheduled_table;

fn spec(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tables/specs")
        .join(name);
    Problem::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn table_bytes(problem: &Problem) -> Vec<u8> {
    let compiled = compile(problem, &CompileOptions::default(), &Silent)
        .unwrap_or_else(|e| panic!("{}: {e}", problem.name));
    write_scheduled_table(&compiled.controller).unwrap_or_else(|e| panic!("{e}"))
}

fn small(grid: usize, steps: usize, sequences: usize) -> StudyOptions {
    StudyOptions {
        grid,
        steps,
        sequences,
        seed: 3,
        theta: ThetaDistribution::Simplex,
        theta_aware: true,
    }
}

fn mean_gap(report: &StudyReport, label: &str) -> f64 {
    let c = report
        .controllers
        .iter()
        .find(|c| c.label == label)
        .unwrap_or_else(|| panic!("no controller {label}"));
    c.gap_percent
        .mean
        .expect("completed runs with positive cost")
}

#[test]
fn besselmann_closed_loop_against_clairvoyant_lp() {
    let plant = spec("besselmann_lpv.toml");
    let lpv = table_bytes(&plant);
    let robust = table_bytes(&spec("besselmann_robust.toml"));
    let tables = [
        LabelledTable {
            label: "lpv",
            bytes: &lpv,
        },
        LabelledTable {
            label: "robust",
            bytes: &robust,
        },
    ];
    let report = run_study(&plant, &tables, &small(4, 20, 2)).unwrap();
    assert_eq!(report.grid_points, 16);
    assert!(
        report.kept_initial_states >= 12,
        "{:?}",
        report.drop_reasons
    );
    assert_eq!(report.runs, report.kept_initial_states * 2);
    assert_eq!(report.run_records.len(), report.runs);
    let labels: Vec<&str> = report
        .controllers
        .iter()
        .map(|c| c.label.as_str())
        .collect();
    assert_eq!(
        labels,
        ["lpv", "robust", CLAIRVOYANT_MPC_LABEL, THETA_AWARE_LABEL]
    );

    // Closed-loop constraints hold and the whole-run LP is a lower bound on every
    // completed run of every controller (raw numbers, not the summary counters).
    let mut completed = vec![0usize; labels.len()];
    for run in &report.run_records {
        let j_opt = run.optimal_cost;
        assert!(j_opt.is_finite() && j_opt >= 0.0);
        for (c, outcome) in run.outcomes.iter().enumerate() {
            if let RunOutcome::Completed {
                cost,
                max_violation,
                terminal_violation,
                states,
            } = outcome
            {
                completed[c] += 1;
                assert_eq!(states.len(), 21, "z_0 … z_T recorded (T = 20)");
                assert_eq!(states[0], run.z0);
                assert!(
                    *max_violation <= 1e-6 && *terminal_violation <= 1e-6,
                    "{}: violation {max_violation} / {terminal_violation} from {:?}",
                    labels[c],
                    run.z0
                );
                assert!(
                    *cost >= j_opt - 1e-6 * (1.0 + j_opt),
                    "{}: J = {cost} below the clairvoyant optimum {j_opt} from {:?}",
                    labels[c],
                    run.z0
                );
            }
        }
    }
    // The kept states are those the tables accept at k = 0; the study must get
    // through most runs (a table failing often would make the comparison moot).
    for (c, n) in completed.iter().enumerate() {
        assert!(
            *n * 10 >= report.runs * 9,
            "{}: {n}/{}",
            labels[c],
            report.runs
        );
    }
    assert!(report.passed);
    for c in &report.controllers[..2] {
        assert_eq!(c.model_matches_plant, Some(true));
    }
    assert_eq!(report.controllers[0].spec_hash_matches_plant, Some(true));
    assert_eq!(report.controllers[1].spec_hash_matches_plant, Some(false));

    // The parameter-dependent law beats the robust one, and the clairvoyant MPC
    // (same horizon, θ known) beats both.
    let (g_lpv, g_robust) = (mean_gap(&report, "lpv"), mean_gap(&report, "robust"));
    let g_mpc = mean_gap(&report, CLAIRVOYANT_MPC_LABEL);
    assert!(g_lpv < g_robust, "lpv {g_lpv} % vs robust {g_robust} %");
    assert!(g_mpc < g_lpv, "clairvoyant MPC {g_mpc} % vs lpv {g_lpv} %");
}

#[test]
fn study_is_deterministic_and_sequences_do_not_depend_on_the_tables() {
    let plant = spec("besselmann_lpv.toml");
    let lpv = table_bytes(&plant);
    let one = [LabelledTable {
        label: "lpv",
        bytes: &lpv,
    }];
    let two = [
        one[0],
        LabelledTable {
            label: "again",
            bytes: &lpv,
        },
    ];
    let mut options = small(3, 8, 2);
    options.theta_aware = false;
    let a = run_study(&plant, &one, &options).unwrap();
    let b = run_study(&plant, &one, &options).unwrap();
    assert_eq!(a, b);
    let c = run_study(&plant, &two, &options).unwrap();
    assert_eq!(a.runs, c.runs);
    for (ra, rc) in a.run_records.iter().zip(&c.run_records) {
        assert_eq!((ra.grid_index, ra.sequence), (rc.grid_index, rc.sequence));
        assert_eq!(ra.optimal_cost, rc.optimal_cost);
        // The same table under two labels gives the same closed loop.
        assert_eq!(ra.outcomes[0], rc.outcomes[0]);
        assert_eq!(rc.outcomes[0], rc.outcomes[1]);
    }
    // Another seed gives other sequences.
    options.seed += 1;
    let d = run_study(&plant, &one, &options).unwrap();
    assert_ne!(a.optimal_mean_cost, d.optimal_mean_cost);
}
