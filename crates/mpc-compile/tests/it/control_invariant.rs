//! `[terminal] method = "control_invariant"` with `P = "lyapunov"` (docs/formulation.md §11),
//! checked from the spec's mathematics rather than from the code that computed it:
//! * invariance: at every vertex of Z_T and in every scheduling piece, the stage LP's decision
//!   (solved by clarabel, not the crate's simplex) evaluated at dense θ and at every
//!   disturbance vertex keeps u in U and the successor A(θ)z + B(θ)u(θ) + E(θ)v + f(θ) in Z_T;
//! * decrease: for the model without disturbance, the stage value with terminal cost ‖P z‖∞
//!   is at most ‖P z‖∞ on Z_T, and half that weight fails at a vertex (so the check can fail);
//! * recursive feasibility: the stored UR5 tables, from many feasible starts, with θ switching
//!   between the scheduling pieces at every step and random disturbance vertices, never leave
//!   their partition (the LPV model; tested, not proven, when A varies with θ);
//! * bad input: budgets and impossible specs are errors naming the field.

use mpc_compile::dp::{piece_problems, terminal_cost_to_go, CostToGo, StageBuilder};
use mpc_compile::geometry::HPolytope;
use mpc_compile::lp::reference::{solve_lp, LpOutcome};
use mpc_compile::spec::Problem;
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{spec_text, table_path};

/// The stored specs that use the method, with the stored table built from each.
const UR5: [&str; 6] = [
    "ur5_aux16_slow",
    "ur5_aux16_fast_case1",
    "ur5_aux16_fast_case2",
    "ur5_aux16n_slow",
    "ur5_aux16n_fast_case1",
    "ur5_aux16n_fast_case2",
];

fn problem(stem: &str) -> Problem {
    let text = spec_text(&format!("{stem}.toml"));
    assert!(text.contains("method = \"control_invariant\""), "{stem}");
    Problem::from_toml_str(&text, stem).unwrap_or_else(|e| panic!("{e}"))
}

fn matvec(m: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    m.iter()
        .map(|r| r.iter().zip(x).map(|(a, b)| a * b).sum())
        .collect()
}

/// `Σ_j λ_j M_j`.
fn mix(ms: &[Vec<Vec<f64>>], lambda: &[f64]) -> Vec<Vec<f64>> {
    let (r, c) = (ms[0].len(), ms[0].first().map_or(0, Vec::len));
    (0..r)
        .map(|i| {
            (0..c)
                .map(|k| ms.iter().zip(lambda).map(|(m, l)| l * m[i][k]).sum())
                .collect()
        })
        .collect()
}

/// The optimum of a stage LP at `z` by clarabel: (decision, value).
fn solve_stage_at(piece: &Problem, next: &CostToGo, z: &[f64]) -> Option<(Vec<f64>, f64)> {
    let state = HPolytope::new(piece.state_set.a.clone(), piece.state_set.b.clone());
    let builder = StageBuilder::new(piece, 1, next).unwrap();
    let lp = builder.build(&state).unwrap().mplp;
    let b: Vec<f64> =
        lp.w.iter()
            .zip(&lp.s)
            .map(|(w, s)| w + s.iter().zip(z).map(|(a, b)| a * b).sum::<f64>())
            .collect();
    match solve_lp(&lp.c, &lp.g, &b, &[], &[]) {
        LpOutcome::Optimal { x, value, .. } => Some((x, value)),
        _ => None,
    }
}

fn norm_inf(p: &[Vec<f64>], x: &[f64]) -> f64 {
    matvec(p, x).iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[test]
fn terminal_sets_are_invariant_at_dense_theta_by_the_decisions_of_an_independent_solver() {
    for stem in ["ur5_aux16_fast_case2", "ur5_aux16_slow"] {
        let p = problem(stem);
        let zt = &p.terminal_set;
        assert_ne!(zt, &p.state_set, "{stem}: Z_T is computed");
        let next = CostToGo {
            pieces: vec![(vec![0.0; p.nz], 0.0)],
            feasible: zt.clone(),
        };
        let vertices = zt.vertices().unwrap();
        assert!(vertices.len() >= 3);
        let mut worst_state = f64::NEG_INFINITY;
        let mut worst_input = f64::NEG_INFINITY;
        for piece in piece_problems(&p) {
            let layout = StageBuilder::new(&piece, 1, &next)
                .unwrap()
                .layout()
                .clone();
            for z in &vertices {
                let (y, _) = solve_stage_at(&piece, &next, z)
                    .unwrap_or_else(|| panic!("{stem}: no decision at the vertex {z:?}"));
                // θ: 101 points along an edge piece; the vertices and 200 random points of a
                // larger simplex.
                let mut rng = ChaCha8Rng::seed_from_u64(17);
                let n = piece.ntheta;
                let samples: Vec<Vec<f64>> = if n <= 2 {
                    (0..=100)
                        .map(|k| {
                            let s = f64::from(k) / 100.0;
                            if n == 1 {
                                vec![1.0]
                            } else {
                                vec![1.0 - s, s]
                            }
                        })
                        .collect()
                } else {
                    let mut out: Vec<Vec<f64>> = (0..n)
                        .map(|j| (0..n).map(|i| f64::from(u8::from(i == j))).collect())
                        .collect();
                    for _ in 0..200 {
                        let w: Vec<f64> = (0..n)
                            .map(|_| -rng.random_range(1e-12..1.0f64).ln())
                            .collect();
                        let total: f64 = w.iter().sum();
                        out.push(w.iter().map(|x| x / total).collect());
                    }
                    out
                };
                for lambda in samples {
                    let u: Vec<f64> = (0..p.nu)
                        .map(|i| {
                            layout
                                .monomials
                                .iter()
                                .enumerate()
                                .map(|(a, alpha)| {
                                    let m: f64 = alpha
                                        .iter()
                                        .zip(&lambda)
                                        .map(|(&e, l)| l.powi(e as i32))
                                        .product();
                                    m * y[layout.u(a, i)]
                                })
                                .sum()
                        })
                        .collect();
                    worst_input = worst_input.max(p.input_set.max_violation(&u));
                    let a = mix(&piece.a, &lambda);
                    let b = mix(&piece.b, &lambda);
                    let e = mix(&piece.e, &lambda);
                    let f: Vec<f64> = (0..p.nz)
                        .map(|i| piece.f.iter().zip(&lambda).map(|(f, l)| l * f[i]).sum())
                        .collect();
                    for v in &p.disturbance_vertices {
                        let (az, bu, ev) = (matvec(&a, z), matvec(&b, &u), matvec(&e, v));
                        let next_z: Vec<f64> =
                            (0..p.nz).map(|i| az[i] + bu[i] + ev[i] + f[i]).collect();
                        worst_state = worst_state.max(zt.max_violation(&next_z));
                    }
                }
            }
        }
        eprintln!(
            "{stem}: {} vertices, worst successor violation {worst_state:.2e}, input {worst_input:.2e}",
            vertices.len()
        );
        assert!(
            worst_state <= 1e-6,
            "{stem}: a successor leaves Z_T by {worst_state}"
        );
        assert!(
            worst_input <= 1e-6,
            "{stem}: an input leaves U by {worst_input}"
        );
    }
}

#[test]
fn terminal_cost_decreases_on_the_terminal_set_without_disturbance() {
    let p = problem("ur5_aux16_fast_case2");
    let zt = p.terminal_set.clone();
    let mut nominal = p.clone();
    nominal.disturbance_vertices.clear();
    let (lo, hi) = zt.bounding_box().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut points = zt.vertices().unwrap();
    while points.len() < 120 {
        let z: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| rng.random_range(*l..*h))
            .collect();
        if zt.contains(&z, 0.0) {
            points.push(z);
        }
    }
    // Largest J_{N−1}(z) − V_f(z) over the points and pieces, for a weight `p_weight`.
    let worst_gap = |p_weight: &[Vec<f64>]| {
        let mut q = nominal.clone();
        q.p = p_weight.to_vec();
        let next = terminal_cost_to_go(&q).unwrap();
        let mut worst = f64::NEG_INFINITY;
        for piece in piece_problems(&q) {
            for z in &points {
                let (_, value) = solve_stage_at(&piece, &next, z).expect("feasible on Z_T");
                let dz: Vec<f64> = z.iter().zip(&q.z_ref).map(|(a, b)| a - b).collect();
                let vf = norm_inf(p_weight, &dz);
                worst = worst.max((value - vf) / (1.0 + vf));
            }
        }
        worst
    };
    let gap = worst_gap(&p.p);
    let half: Vec<Vec<f64>> =
        p.p.iter()
            .map(|r| r.iter().map(|v| 0.5 * v).collect())
            .collect();
    let gap_half = worst_gap(&half);
    eprintln!("J_(N-1) - V_f, relative: weight {gap:.2e}, half the weight {gap_half:.2e}");
    assert!(gap <= 1e-7, "the terminal cost does not decrease: {gap}");
    assert!(
        gap_half > 1e-4,
        "half the weight also decreases ({gap_half}): the check cannot fail"
    );
}

#[test]
fn stored_ur5_tables_stay_feasible_with_switching_theta_and_disturbance() {
    for stem in UR5 {
        let p = problem(stem);
        let bytes = std::fs::read(table_path(&format!("{stem}.bin"))).unwrap();
        let table = Table::parse(&bytes).unwrap();
        let (lo, hi) = p.state_set.bounding_box().unwrap();
        let pieces = p.scheduling.pieces.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let (mut starts, mut lost, mut steps) = (0usize, 0usize, 0usize);
        let mut u = vec![0.0; p.nu];
        while starts < 150 {
            let mut z: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .map(|(l, h)| rng.random_range(*l..*h))
                .collect();
            for step in 0..40 {
                // θ anywhere on a random piece, a new piece every step.
                let piece = &pieces[rng.random_range(0..pieces.len())];
                let mut theta = vec![0.0; p.ntheta];
                let s: f64 = rng.random_range(0.0..1.0);
                let weights: Vec<f64> = if piece.len() == 2 {
                    vec![1.0 - s, s]
                } else {
                    vec![1.0 / piece.len() as f64; piece.len()]
                };
                for (vertex, w) in piece.iter().zip(&weights) {
                    for (t, x) in theta.iter_mut().zip(vertex) {
                        *t += w * x;
                    }
                }
                if table.evaluate(&z, &theta, &mut u).is_err() {
                    if step > 0 {
                        lost += 1;
                    }
                    break;
                }
                if step == 0 {
                    starts += 1;
                }
                steps += 1;
                let a = mix(&p.a, &theta);
                let b = mix(&p.b, &theta);
                let e = mix(&p.e, &theta);
                let v = if p.disturbance_vertices.is_empty() {
                    vec![0.0; p.nv]
                } else {
                    p.disturbance_vertices[rng.random_range(0..p.disturbance_vertices.len())]
                        .clone()
                };
                let (az, bu, ev) = (matvec(&a, &z), matvec(&b, &u), matvec(&e, &v));
                z = (0..p.nz)
                    .map(|i| {
                        let f: f64 = p.f.iter().zip(&theta).map(|(f, t)| t * f[i]).sum();
                        az[i] + bu[i] + ev[i] + f
                    })
                    .collect();
            }
        }
        eprintln!("{stem}: {lost} of {starts} runs lost feasibility ({steps} steps)");
        assert_eq!(lost, 0, "{stem}: {lost} of {starts} runs left the table");
    }
}

const SMALL: &str = r#"
[problem]
name = "ci"
norm = "inf"
horizon = 2
polya_degree = 0
input_degree = 0
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [[[1.2, 0.1], [0.0, 1.1]]]
B = [[[0.0], [0.1]]]
E = [[[0.0], [0.1]]]

[state]
lower = [-5.0, -5.0]
upper = [5.0, 5.0]

[input]
lower = [-1.0]
upper = [1.0]

[disturbance]
lower = [-0.1]
upper = [0.1]

[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[0.1]]
P = "lyapunov"

[terminal]
method = "control_invariant"
"#;

#[test]
fn an_unstable_system_gets_a_set_and_bad_options_name_their_field() {
    let p = Problem::from_toml_str(SMALL, "ci.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_ne!(p.terminal_set, p.state_set);
    let summary = p.terminal_ingredients.as_ref().unwrap().summary();
    assert!(summary.contains("robust control invariant"), "{summary}");

    let err = |text: &str| {
        Problem::from_toml_str(text, "ci.toml")
            .unwrap_err()
            .to_string()
    };
    let budget = err(&SMALL.replace(
        "method = \"control_invariant\"",
        "method = \"control_invariant\"\ncontraction = 0.999\nmax_iterations = 1",
    ));
    assert!(
        budget.contains("terminal.method") && budget.contains("max_iterations = 1"),
        "{budget}"
    );
    // A disturbance that the input cannot reject: no invariant set at all.
    let hopeless = err(&SMALL
        .replace("lower = [-0.1]", "lower = [-20.0]")
        .replace("upper = [0.1]", "upper = [20.0]"));
    assert!(
        hopeless.contains("no robust control-invariant set") && hopeless.contains("[disturbance]"),
        "{hopeless}"
    );
    let stray = err(&SMALL.replace(
        "method = \"control_invariant\"",
        "method = \"robust_invariant\"\nmax_rows = 30",
    ));
    assert!(
        stray.contains("terminal.max_rows") && stray.contains("only used with method"),
        "{stray}"
    );
    let cost_contraction =
        err(&SMALL.replace("P = \"lyapunov\"", "P = \"lyapunov\"\ncontraction = 0.9"));
    assert!(
        cost_contraction.contains("cost.contraction"),
        "{cost_contraction}"
    );
    let lambda = err(&SMALL.replace(
        "method = \"control_invariant\"",
        "method = \"control_invariant\"\ncontraction = 1.0",
    ));
    assert!(
        lambda.contains("terminal.contraction") && lambda.contains("(0, 1)"),
        "{lambda}"
    );
}
