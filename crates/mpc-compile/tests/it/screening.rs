//! Row screening of Pólya rows (mplp/screening.rs): the stage mpLPs solved with their
//! row groups are checked against the LP solved directly (clarabel) at random
//! parameters, in two parameter dimensions (polygon clipping) and in three
//! (prefilter + exact redundancy removal); the groups themselves are checked to be
//! nonnegative combinations of their generators.

use mpc_compile::dp::{backward_pass, CompileOptions, FirstStage, Silent};
use mpc_compile::lp::reference::{solve_lp, LpOutcome};
use mpc_compile::mplp::{
    certify, certify_screened, solve_screened, Mplp, MplpOptions, MplpSolution, RowScreening,
};
use mpc_compile::spec::Problem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BESSELMANN: &str = include_str!("../../../../tables/specs/besselmann_lpv.toml");

/// Three states, three vertices, d = 1, Np = 2: the first-stage parameter is 3-D.
const LPV3: &str = r#"
[problem]
name = "lpv3"
norm = "inf"
horizon = 2
polya_degree = 2
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4
[system]
A = [[[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.85]],
     [[0.9, 0.1, 0.0], [0.0, 0.8, 0.2], [0.05, 0.0, 0.85]],
     [[0.9, 0.1, 0.0], [0.0, 0.8, 0.3], [0.1, 0.0, 0.85]]]
B = [[[0.1], [0.5], [1.0]], [[0.1], [0.7], [0.8]], [[0.1], [0.9], [0.6]]]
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

fn first_stage(spec: &str) -> FirstStage {
    let problem = Problem::from_toml_str(spec, "test.toml").expect("spec");
    backward_pass(&problem, &CompileOptions::default(), &Silent)
        .expect("backward pass")
        .pieces
        .remove(0)
}

fn rhs_at(p: &Mplp, x: &[f64]) -> Vec<f64> {
    p.w.iter()
        .zip(&p.s)
        .map(|(w, s)| w + s.iter().zip(x).map(|(a, b)| a * b).sum::<f64>())
        .collect()
}

/// Holes, wrong values and infeasible laws of `sol` against clarabel at `samples`
/// random parameters; returns (feasible samples, failures).
fn compare_with_lp(
    p: &Mplp,
    sol: &MplpSolution,
    samples: usize,
    seed: u64,
) -> (usize, Vec<String>) {
    let (lo, hi) = p.parameter_set().bounding_box().expect("bounded");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut feasible, mut failures) = (0, Vec::new());
    for _ in 0..samples {
        let x: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| rng.random_range(*l..*h))
            .collect();
        let h = rhs_at(p, &x);
        let region = sol.locate(&x, 1e-7);
        match solve_lp(&p.c, &p.g, &h, &[], &[]) {
            LpOutcome::Optimal { value, .. } => {
                feasible += 1;
                let Some(r) = region else {
                    failures.push(format!("hole at {x:?}"));
                    continue;
                };
                let reg = &sol.regions[r];
                if (reg.value(&x) - value).abs() > 1e-7 * (1.0 + value.abs()) {
                    failures.push(format!("value {} vs LP {value} at {x:?}", reg.value(&x)));
                }
                let z = reg.optimiser(&x);
                let violation =
                    p.g.iter()
                        .zip(&h)
                        .map(|(g, hi)| g.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>() - hi)
                        .fold(f64::NEG_INFINITY, f64::max);
                if violation > 1e-6 {
                    failures.push(format!("law violates a row by {violation:e} at {x:?}"));
                }
            }
            LpOutcome::Infeasible => {
                if region.is_some() {
                    failures.push(format!("region at infeasible {x:?}"));
                }
            }
            other => panic!("reference LP failed at {x:?}: {other:?}"),
        }
    }
    (feasible, failures)
}

fn check_screened_first_stage(name: &str, spec: &str, samples: usize) {
    let first = first_stage(spec);
    let groups = first.screening.row_group.iter().flatten().count();
    assert!(
        groups > first.mplp.g.len() / 2,
        "{name}: most rows should be screened ({groups} of {})",
        first.mplp.g.len()
    );
    let sol = solve_screened(
        &first.mplp,
        Some(&first.screening),
        &MplpOptions::default(),
        &|_, _| {},
    )
    .expect("screened solve");
    let (feasible, failures) = compare_with_lp(&first.mplp, &sol, samples, 3);
    eprintln!(
        "{name}: {} regions, {feasible} feasible samples, {} failures",
        sol.regions.len(),
        failures.len()
    );
    assert!(feasible > samples / 10, "{name}: too few feasible samples");
    assert!(
        failures.is_empty(),
        "{name}: {:?}",
        &failures[..failures.len().min(5)]
    );
    // Every region certified, and reading only the unscreened rows changes nothing:
    // a skipped group is clearly slack at the vertices, so neither violated nor
    // active.
    let full = certify(&first.mplp, &sol);
    let screened = certify_screened(&first.mplp, Some(&first.screening), &sol);
    eprintln!("{name}: {full:?}");
    assert!(full.passed(1e-7), "{name}: {full:?}");
    assert!(screened.passed(1e-7), "{name}: screened {screened:?}");
    assert_eq!(full.vertices, screened.vertices);
    assert_eq!(full.max_primal_violation, screened.max_primal_violation);
}

#[test]
fn screened_first_stage_matches_the_lp_in_two_dimensions() {
    let spec = BESSELMANN.replace("polya_degree = 1", "polya_degree = 3");
    check_screened_first_stage("besselmann Np=3", &spec, 1000);
}

/// Besselmann's example at Np = 3 with an additive disturbance |v| <= 0.2 entering
/// through a θ-dependent E: every robust constraint appears once per disturbance
/// vertex, with the same rows up to their constants.
fn disturbed_besselmann() -> String {
    BESSELMANN.replace("polya_degree = 1", "polya_degree = 3").replace(
        "[state]",
        "E = [[[0.3], [0.1]], [[0.2], [0.4]]]\n\n[disturbance]\nlower = [-0.2]\nupper = [0.2]\n\n[state]",
    )
}

/// The rows of one constraint at the two disturbance vertices merge in the
/// reduction; they stay screened (their group holds the generators of both), and
/// the screened solve still matches the LP.
#[test]
fn rows_merged_across_disturbance_vertices_stay_screened() {
    let spec = disturbed_besselmann();
    check_screened_first_stage("besselmann Np=3, disturbance", &spec, 1000);
    let first = first_stage(&spec);
    let checked = check_contract(&first.screening, &first.mplp, 4);
    assert!(checked > 40, "only {checked} rows checked");
    // The vertex copies of a generator are merged, not appended: no group has
    // more generators than without the disturbance.
    let most = |f: &FirstStage| f.screening.groups.iter().map(|g| g.w.len()).max();
    let undisturbed = first_stage(&BESSELMANN.replace("polya_degree = 1", "polya_degree = 3"));
    assert_eq!(most(&first), most(&undisturbed));
}

#[test]
fn screened_first_stage_matches_the_lp_in_three_dimensions() {
    check_screened_first_stage("lpv3", LPV3, 1000);
}

/// The screen is really consulted: generators that claim to hold everywhere make
/// the solver skip rows it needs, and the comparison with the LP then fails.
#[test]
fn a_false_screening_is_caught_by_the_comparison() {
    let first = first_stage(&BESSELMANN.replace("polya_degree = 1", "polya_degree = 3"));
    let mut lying = first.screening.clone();
    for group in &mut lying.groups {
        for w in &mut group.w {
            *w = 1e9;
        }
    }
    let sol = solve_screened(
        &first.mplp,
        Some(&lying),
        &MplpOptions::default(),
        &|_, _| {},
    )
    .expect("solve");
    let (_, failures) = compare_with_lp(&first.mplp, &sol, 300, 3);
    assert!(!failures.is_empty(), "a false screening went unnoticed");
    // The certificate reading every row catches the skipped rows at the vertices.
    let c = certify(&first.mplp, &sol);
    assert!(!c.passed(1e-7), "{c:?}");
}

/// Every screened row is a nonnegative combination of its group's generators with
/// a looser constant: `μ >= 0` with `Σ μ_j (g_j, s_j) = (G_i, S_i)` and
/// `Σ μ_j w_j <= w_i` is feasible (clarabel).
fn check_contract(screening: &RowScreening, p: &Mplp, rows_per_group: usize) -> usize {
    let mut checked = 0;
    let mut seen = vec![0usize; screening.groups.len()];
    for (i, group) in screening.row_group.iter().enumerate() {
        let Some(k) = *group else { continue };
        if seen[k] >= rows_per_group {
            continue;
        }
        seen[k] += 1;
        let gens = &screening.groups[k];
        let n_gen = gens.w.len();
        // Columns of the equality system: one per generator, entries (g, s).
        let column = |j: usize| -> Vec<f64> {
            gens.g[j]
                .iter()
                .copied()
                .chain(gens.s[j].iter().copied())
                .collect()
        };
        let target: Vec<f64> = p.g[i]
            .iter()
            .copied()
            .chain(p.s[i].iter().copied())
            .collect();
        let columns: Vec<Vec<f64>> = (0..n_gen).map(column).collect();
        let a_eq: Vec<Vec<f64>> = (0..target.len())
            .map(|r| columns.iter().map(|c| c[r]).collect())
            .collect();
        // μ >= 0 and Σ μ_j w_j <= w_i.
        let mut a_ub: Vec<Vec<f64>> = (0..n_gen)
            .map(|j| {
                let mut row = vec![0.0; n_gen];
                row[j] = -1.0;
                row
            })
            .collect();
        a_ub.push(gens.w.clone());
        let mut b_ub = vec![0.0; n_gen];
        b_ub.push(p.w[i]);
        match solve_lp(&vec![0.0; n_gen], &a_ub, &b_ub, &a_eq, &target) {
            LpOutcome::Optimal { .. } => checked += 1,
            other => {
                panic!("row {i} (group {k}) is not a combination of its generators: {other:?}")
            }
        }
    }
    checked
}

#[test]
fn screened_rows_are_combinations_of_their_generators() {
    let first = first_stage(LPV3);
    let checked = check_contract(&first.screening, &first.mplp, 4);
    assert!(checked > 40, "only {checked} rows checked");
    // A corrupted row is detected: flip the sign of a screened row's constant.
    let mut bad = first.mplp.clone();
    let i = first
        .screening
        .row_group
        .iter()
        .position(|g| g.is_some())
        .expect("a screened row");
    bad.w[i] = -bad.w[i] - 1.0;
    let caught = std::panic::catch_unwind(|| check_contract(&first.screening, &bad, 1));
    assert!(caught.is_err(), "a corrupted row passed the contract check");
}

/// The last stage's mpLP (parameter z, Pólya rows screened) explored for its value
/// function only: the max of the pieces equals the LP optimum, and the feasible set
/// is right (clarabel at random points).
fn check_value_stage(name: &str, spec: &str, samples: usize) {
    use mpc_compile::dp::{terminal_cost_to_go, StageBuilder};
    use mpc_compile::geometry::HPolytope;
    use mpc_compile::mplp::solve_value_function;
    let problem = Problem::from_toml_str(spec, "test.toml").expect("spec");
    let terminal = terminal_cost_to_go(&problem).expect("terminal");
    let state = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone());
    let stage = StageBuilder::new(&problem, problem.horizon - 1, &terminal)
        .unwrap()
        .build(&state)
        .unwrap();
    let p = &stage.mplp;
    let vf = solve_value_function(
        p,
        Some(&stage.screening),
        &MplpOptions::default(),
        &|_, _| {},
    )
    .expect("value function");
    let (lo, hi) = p.parameter_set().bounding_box().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut feasible, mut failures) = (0, Vec::new());
    for _ in 0..samples {
        let x: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| rng.random_range(*l..*h))
            .collect();
        let inside = vf.feasible_set.max_violation(&x);
        match solve_lp(&p.c, &p.g, &rhs_at(p, &x), &[], &[]) {
            LpOutcome::Optimal { value, .. } => {
                feasible += 1;
                let max = vf
                    .pieces
                    .iter()
                    .map(|(a, b)| a.iter().zip(&x).map(|(u, v)| u * v).sum::<f64>() + b)
                    .fold(f64::NEG_INFINITY, f64::max);
                if (max - value).abs() > 1e-7 * (1.0 + value.abs()) || inside > 1e-7 {
                    failures.push(format!("{x:?}: pieces {max}, LP {value}, outside {inside}"));
                }
            }
            LpOutcome::Infeasible => {
                if inside < -1e-7 {
                    failures.push(format!("infeasible {x:?} inside the feasible set"));
                }
            }
            other => panic!("reference LP failed at {x:?}: {other:?}"),
        }
    }
    eprintln!(
        "{name}: {} pieces in {} cells, {feasible} feasible samples",
        vf.pieces.len(),
        vf.vertices
    );
    assert!(feasible > samples / 10, "{name}: too few feasible samples");
    assert!(
        failures.is_empty(),
        "{name}: {:?}",
        &failures[..failures.len().min(5)]
    );
}

#[test]
fn screened_value_function_of_the_last_stage_matches_the_lp() {
    check_value_stage(
        "besselmann Np=3",
        &BESSELMANN.replace("polya_degree = 1", "polya_degree = 3"),
        1000,
    );
    check_value_stage("lpv3", LPV3, 1000);
}
