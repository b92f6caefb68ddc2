//! Terminal ingredients computed by the compiler (`P = "lyapunov"`, `[terminal] method =
//! "robust_invariant"`; docs/formulation.md §11), end to end: the validated problem carries a
//! P that satisfies the ∞-norm Lyapunov decrease at every vertex system and a Z_T that is
//! robustly invariant (both checked here independently, by evaluation and LPs), the spec hash
//! covers the computed numbers, and the compiled table is recursively feasible in closed loop
//! on the LPV model with switching θ and disturbance.

use mpc_compile::dp::{compile, CompileOptions, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::write_scheduled_table;
use mpc_compile::terminal::{
    apply, closed_loops, lyapunov::worst_decrease, row_times, VertexSystems,
};
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A double integrator whose disturbance gain varies between two vertices (the shape of the
/// UR5 slow subsystem). A and B are the same at both: with d = 1 every robust row is affine in
/// θ, so the Pólya relaxation is exact (docs/formulation.md §4), and the uncontrolled successor
/// ẑ = A z of the first stage does not depend on θ_k; under these conditions the
/// recursive-feasibility argument of §11 applies.
const SPEC: &str = r#"
[problem]
name = "terminal_ingredients"
norm = "inf"
horizon = 2
polya_degree = 0
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [ [[1.0, 0.1], [0.0, 1.0]], [[1.0, 0.1], [0.0, 1.0]] ]
B = [ [[0.005], [0.1]], [[0.005], [0.1]] ]
E = [ [[0.0], [0.02]], [[0.0], [0.03]] ]

[state]
lower = [-5.0, -2.0]
upper = [5.0, 2.0]

[input]
lower = [-1.0]
upper = [1.0]

[disturbance]
lower = [-1.0]
upper = [1.0]

[cost]
Q = [[1.0, 0.0], [0.0, 0.1]]
R = [[0.1]]
P = "lyapunov"

[terminal]
method = "robust_invariant"
"#;

fn problem() -> Problem {
    Problem::from_toml_str(SPEC, "terminal.toml").expect("valid spec")
}

fn systems(p: &Problem) -> VertexSystems<'_> {
    VertexSystems {
        a: p.a.iter().collect(),
        b: p.b.iter().collect(),
        e: p.e.iter().collect(),
        f: p.f.iter().collect(),
        index: (0..p.ntheta).collect(),
        disturbance: &p.disturbance_vertices,
        state: &p.state_set,
        input: &p.input_set,
        q: &p.q,
        r: &p.r,
        z_ref: &p.z_ref,
        u_ref: &p.u_ref,
    }
}

#[test]
fn computed_weight_decreases_at_every_vertex_system() {
    let p = problem();
    let t = p
        .terminal_ingredients
        .as_ref()
        .and_then(|t| t.local_gain())
        .expect("computed");
    let w = t.lyapunov.as_ref().expect("P computed");
    assert_eq!(p.p, w.p, "the problem's P is the computed weight");
    let closed = closed_loops(&systems(&p), &t.gain);
    let vertices = w.polytope.polytope().vertices().unwrap();
    let worst = worst_decrease(&p.p, &vertices, &closed, &p.q, &p.r, &t.gain);
    assert!(worst <= 1e-9, "decrease violated by {worst}");
    // Random points too (the vertex argument is the proof; this checks it numerically).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let points: Vec<Vec<f64>> = (0..2000)
        .map(|_| vec![rng.random_range(-5.0..5.0), rng.random_range(-2.0..2.0)])
        .collect();
    assert!(worst_decrease(&p.p, &points, &closed, &p.q, &p.r, &t.gain) <= 1e-9);
    // The weight is not larger than it needs to be by much: a quarter of it fails.
    let quarter: Vec<Vec<f64>> =
        p.p.iter()
            .map(|r| r.iter().map(|v| 0.25 * v).collect())
            .collect();
    assert!(worst_decrease(&quarter, &vertices, &closed, &p.q, &p.r, &t.gain) > 1e-6);
}

#[test]
fn computed_terminal_set_is_robust_invariant_by_lps() {
    let p = problem();
    let t = p
        .terminal_ingredients
        .as_ref()
        .and_then(|t| t.local_gain())
        .expect("computed");
    let zt = &p.terminal_set;
    assert_ne!(zt, &p.state_set, "Z_T is computed, not the default Z");
    let closed = closed_loops(&systems(&p), &t.gain);
    for (j, acl) in closed.iter().enumerate() {
        for (h, &g) in zt.a.iter().zip(&zt.b) {
            let reach = zt.support(&row_times(h, acl)).unwrap();
            let he = row_times(h, &p.e[j]);
            let dist = p
                .disturbance_vertices
                .iter()
                .map(|v| he.iter().zip(v).map(|(a, b)| a * b).sum::<f64>())
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                reach + dist <= g + 1e-8,
                "vertex {j}, row {h:?}: {reach} + {dist} > {g}"
            );
        }
    }
    for x in zt.vertices().unwrap() {
        assert!(p.state_set.contains(&x, 1e-9), "{x:?} outside Z");
        assert!(
            p.input_set.contains(&apply(&t.gain, &x), 1e-9),
            "K {x:?} outside U"
        );
    }
}

#[test]
fn hash_covers_the_computed_numbers() {
    let p = problem();
    // The same spec with the default λ written out hashes the same; another λ changes P and
    // the hash.
    let explicit = SPEC.replace("P = \"lyapunov\"", "P = \"lyapunov\"\ncontraction = 0.9");
    let q = Problem::from_toml_str(&explicit, "t.toml").unwrap();
    assert_eq!(p.canonical_hash(), q.canonical_hash());
    let other = SPEC.replace("P = \"lyapunov\"", "P = \"lyapunov\"\ncontraction = 0.95");
    let r = Problem::from_toml_str(&other, "t.toml").unwrap();
    assert_ne!(p.p, r.p);
    assert_ne!(p.canonical_hash(), r.canonical_hash());
    assert_eq!(p.terminal_set, r.terminal_set, "Z_T does not depend on λ");
}

/// Start at feasible states, apply the table's law to the LPV model with θ switching
/// between the vertices at random and the disturbance at random in V: the table never
/// leaves its partition (recursive feasibility, §11). The same problem with the default
/// terminal ingredients (P = Q, Z_T = Z) loses feasibility on the same runs, so the test
/// can fail.
#[test]
fn closed_loop_stays_feasible_with_switching_theta_and_disturbance() {
    fn run(spec: &str) -> (usize, usize) {
        let p = Problem::from_toml_str(spec, "t.toml").unwrap();
        let compiled = compile(&p, &CompileOptions::default(), &Silent).unwrap();
        let bytes = write_scheduled_table(&compiled.controller).unwrap();
        let table = Table::parse(&bytes).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut starts, mut lost) = (0, 0);
        for _ in 0..4000 {
            let mut z = vec![rng.random_range(-5.0..5.0), rng.random_range(-2.0..2.0)];
            let mut u = [0.0];
            for step in 0..40 {
                let j = rng.random_range(0..2);
                let theta = if j == 0 { [1.0, 0.0] } else { [0.0, 1.0] };
                if table.evaluate(&z, &theta, &mut u).is_err() {
                    if step > 0 {
                        lost += 1;
                    }
                    break;
                }
                if step == 0 {
                    starts += 1;
                }
                let v = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let next = apply(&p.a[j], &z);
                z = (0..2)
                    .map(|i| next[i] + p.b[j][i][0] * u[0] + p.e[j][i][0] * v)
                    .collect();
            }
        }
        (starts, lost)
    }
    let (starts, lost) = run(SPEC);
    assert!(starts > 20, "only {starts} feasible starts");
    assert_eq!(lost, 0, "{lost} of {starts} runs left the feasible set");
    let ad_hoc = SPEC
        .replace("P = \"lyapunov\"", "")
        .replace("[terminal]\nmethod = \"robust_invariant\"", "");
    let (starts_ad_hoc, lost_ad_hoc) = run(&ad_hoc);
    eprintln!("terminal ingredients: {lost} of {starts} runs lost; P = Q, Z_T = Z: {lost_ad_hoc} of {starts_ad_hoc}");
    assert!(
        lost_ad_hoc > 0,
        "without terminal ingredients no run was lost ({starts_ad_hoc} starts): the check \
         cannot tell"
    );
}
