//! Unboundedness of an mpLP is decided by a ray, not by the simplex's bounding box: a
//! bounded mpLP whose optimum lies on its own bounds `|z_i| <= 1e7` (where the box of the
//! same size binds too) solves and agrees with the reference LP; a truly unbounded one is
//! refused with the ray. The bounding box alone would refuse the first as "unbounded below
//! ... reached the 1e7 bounding box".

use mpc_compile::lp::reference::{solve_lp, LpOutcome};
use mpc_compile::mplp::{
    approximate, solve, solve_value_function, ApproximationOptions, Mplp, MplpError, MplpOptions,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The rows `z_i <= bound`, `−z_i <= bound` of `nz` variables over `nx` parameters.
fn bound_rows(p: &mut Mplp, bound: f64) {
    let (nz, nx) = (p.c.len(), p.a_th[0].len());
    for i in 0..nz {
        for sign in [1.0, -1.0] {
            let mut row = vec![0.0; nz];
            row[i] = sign;
            p.g.push(row);
            p.w.push(bound);
            p.s.push(vec![0.0; nx]);
        }
    }
}

/// The box `[−1, 1]^nx` as the parameter set.
fn unit_box(nx: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut a = Vec::new();
    for k in 0..nx {
        for sign in [1.0, -1.0] {
            let mut row = vec![0.0; nx];
            row[k] = sign;
            a.push(row);
        }
    }
    (a, vec![1.0; 2 * nx])
}

/// `min −z1 − 2 z2  s.t.  z1 + z2 <= 1e7 + 1e6 x1 (+ 5e5 x2)`, `|z_i| <= 1e7`: the optimum
/// is z2 = 1e7 on its bound, z1 = 1e6 x1 (+ 5e5 x2).
fn large_bounds(nx: usize) -> Mplp {
    let (a_th, b_th) = unit_box(nx);
    let mut s = vec![1e6];
    if nx == 2 {
        s.push(5e5);
    }
    let mut p = Mplp {
        c: vec![-1.0, -2.0],
        d: vec![],
        g: vec![vec![1.0, 1.0]],
        w: vec![1e7],
        s: vec![s],
        aeq: vec![],
        beq: vec![],
        seq: vec![],
        a_th,
        b_th,
    };
    bound_rows(&mut p, 1e7);
    p
}

/// The value of the LP at `x` by the reference solver (clarabel).
fn reference_value(p: &Mplp, x: &[f64]) -> f64 {
    let h: Vec<f64> =
        p.w.iter()
            .zip(&p.s)
            .map(|(w, s)| w + s.iter().zip(x).map(|(a, b)| a * b).sum::<f64>())
            .collect();
    match solve_lp(&p.c, &p.g, &h, &[], &[]) {
        LpOutcome::Optimal { value, .. } => value,
        other => panic!("reference LP at {x:?}: {other:?}"),
    }
}

fn assert_close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-7 * (1.0 + want.abs()),
        "{what}: {got} vs the reference {want}"
    );
}

#[test]
fn bounded_mplp_with_its_optimum_on_large_bounds_solves() {
    let p = large_bounds(1);
    let sol = solve(&p, &MplpOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sol.regions.len(), 1);
    for x in [-1.0, -0.3, 0.0, 0.6, 1.0] {
        let r = &sol.regions[sol.locate(&[x], 1e-9).expect("feasible")];
        let z = r.optimiser(&[x]);
        assert!(
            (z[1] - 1e7).abs() < 1e-6 && (z[0] - 1e6 * x).abs() < 1e-6,
            "{z:?}"
        );
        assert_close(r.value(&[x]), reference_value(&p, &[x]), "value");
    }
    // The value-function exploration decides the box the same way.
    let vf = solve_value_function(&p, None, &MplpOptions::default(), &|_, _| {})
        .unwrap_or_else(|e| panic!("{e}"));
    for x in [-0.8, 0.4] {
        let v = vf
            .pieces
            .iter()
            .map(|(a, b)| a[0] * x + b)
            .fold(f64::MIN, f64::max);
        assert_close(v, reference_value(&p, &[x]), "value function");
    }
}

#[test]
fn approximation_of_a_bounded_mplp_with_large_bounds_solves() {
    let p = large_bounds(2);
    let options = ApproximationOptions {
        tolerance_abs: 1e-3,
        tolerance_rel: 1e-9,
        max_regions: 100,
        initial_points: Vec::new(),
    };
    let (sol, _) = approximate(&p, &options).unwrap_or_else(|e| panic!("{e}"));
    let x = [0.25, -0.5];
    let r = &sol.regions[sol.locate(&x, 1e-9).expect("feasible")];
    assert_close(r.value(&x), reference_value(&p, &x), "approximate value");
}

#[test]
fn random_mplps_with_bounds_at_1e7_agree_with_the_reference() {
    // Random rows through a feasible point, every variable bounded by |z_i| <= 1e7 and a
    // random cost: the optimum lies on those bounds at most parameters.
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for case in 0..6 {
        let (nz, nx, m) = (3, 2, 6);
        let (a_th, b_th) = unit_box(nx);
        let mut p = Mplp {
            c: (0..nz).map(|_| rng.random_range(-1.0..1.0)).collect(),
            d: vec![],
            g: (0..m)
                .map(|_| (0..nz).map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect(),
            w: (0..m).map(|_| rng.random_range(1e6..5e6)).collect(),
            s: (0..m)
                .map(|_| (0..nx).map(|_| rng.random_range(-1e5..1e5)).collect())
                .collect(),
            aeq: vec![],
            beq: vec![],
            seq: vec![],
            a_th,
            b_th,
        };
        bound_rows(&mut p, 1e7);
        let sol = solve(&p, &MplpOptions::default()).unwrap_or_else(|e| panic!("case {case}: {e}"));
        for _ in 0..10 {
            let x: Vec<f64> = (0..nx).map(|_| rng.random_range(-1.0..1.0)).collect();
            let r = &sol.regions[sol.locate(&x, 1e-9).expect("feasible (w > 0 at z = 0)")];
            assert_close(
                r.value(&x),
                reference_value(&p, &x),
                &format!("case {case}"),
            );
        }
    }
}

#[test]
fn unbounded_mplp_is_refused_with_its_ray() {
    // min −z1 s.t. z1 >= x, z2 = x (no bound above on z1): the ray d = (1, 0).
    let (a_th, b_th) = unit_box(1);
    let p = Mplp {
        c: vec![-1.0, 0.0],
        d: vec![],
        g: vec![vec![-1.0, 0.0]],
        w: vec![0.0],
        s: vec![vec![-1.0]],
        aeq: vec![vec![0.0, 1.0]],
        beq: vec![0.0],
        seq: vec![vec![1.0]],
        a_th,
        b_th,
    };
    match solve(&p, &MplpOptions::default()) {
        Err(e @ MplpError::Unbounded { .. }) => {
            let MplpError::Unbounded { ray, .. } = &e else {
                unreachable!()
            };
            assert_eq!(ray, &vec![1.0, 0.0]);
            let msg = e.to_string();
            assert!(msg.contains("ray d = [1.0, "), "{msg}");
        }
        other => panic!(
            "expected Unbounded, got {:?}",
            other.map(|s| s.regions.len())
        ),
    }
    match solve_value_function(&p, None, &MplpOptions::default(), &|_, _| {}) {
        Err(MplpError::Unbounded { ray, .. }) => assert_eq!(ray, vec![1.0, 0.0]),
        other => panic!(
            "expected Unbounded, got {:?}",
            other.map(|v| v.pieces.len())
        ),
    }
    // The approximate first stage states the ray too: min −z s.t. z >= x1.
    let (a_th, b_th) = unit_box(2);
    let p2 = Mplp {
        c: vec![-1.0],
        d: vec![],
        g: vec![vec![-1.0]],
        w: vec![0.0],
        s: vec![vec![-1.0, 0.0]],
        aeq: vec![],
        beq: vec![],
        seq: vec![],
        a_th,
        b_th,
    };
    let options = ApproximationOptions {
        tolerance_abs: 1e-3,
        tolerance_rel: 1e-9,
        max_regions: 100,
        initial_points: Vec::new(),
    };
    let msg = approximate(&p2, &options).unwrap_err().to_string();
    assert!(msg.contains("ray d = [1.0]"), "{msg}");
}

#[test]
fn large_bounded_parameter_sets_are_told_from_unbounded_ones() {
    use mpc_compile::geometry::HPolytope;
    // |x| <= 2e7 is bounded: its support is exact (not clipped at the 1e7 box) and it has
    // no recession direction; x <= 1 alone has one.
    let big = HPolytope::new(vec![vec![1.0], vec![-1.0]], vec![2e7, 2e7]);
    assert_eq!(big.support(&[1.0]), Some(2e7));
    assert_eq!(big.bounding_box(), Some((vec![-2e7], vec![2e7])));
    assert_eq!(big.recession_direction(), None);
    let half_line = HPolytope::new(vec![vec![1.0]], vec![1.0]);
    assert_eq!(half_line.recession_direction(), Some(vec![-1.0]));

    // An mpLP over it is refused naming the reach, not called "unbounded".
    let p = Mplp {
        c: vec![1.0],
        d: vec![],
        g: vec![vec![-1.0], vec![-1.0]],
        w: vec![0.0, 0.0],
        s: vec![vec![-1.0], vec![1.0]],
        aeq: vec![],
        beq: vec![],
        seq: vec![],
        a_th: big.a.clone(),
        b_th: big.b.clone(),
    };
    let msg = solve(&p, &MplpOptions::default()).unwrap_err().to_string();
    assert!(msg.contains("it reaches |x| = 2e7"), "{msg}");
}
