//! Evaluation of hand-made tables against the reference formulas.
use crate::common::{encode, reference, reference_zhat, sample_controller};
use mpc_runtime::{EvalError, Table, TreeNode, THETA_TOL};
use proptest::prelude::*;

fn theta_from(w: &[f64]) -> Vec<f64> {
    let s: f64 = w.iter().sum();
    w.iter().map(|x| x / s).collect()
}

#[test]
fn accessors_report_the_encoded_controller() {
    let c = sample_controller(true);
    let bytes = encode(&c);
    let t = Table::parse(&bytes).unwrap();
    let d = t.dims();
    assert_eq!((d.nz, d.nu, d.ntheta, d.degree), (2, 2, 3, 2));
    assert_eq!((d.monomials, d.regions, d.laws, d.rows), (6, 5, 3, 20));
    assert_eq!(t.region_count(), 5);
    assert_eq!(t.law_count(), 3);
    assert_eq!(t.format_version(), 1);
    assert_eq!(t.spec_hash(), [7u8; 32]);
    assert_eq!(t.region_tolerance(), 1e-9);
    assert!(t.has_values());
    let r4 = t.region(4).unwrap();
    assert_eq!(r4.rows(), 4);
    assert_eq!(r4.law(), 1);
    assert_eq!(
        r4.h_row(1).unwrap().iter().collect::<Vec<_>>(),
        &c.regions[4].h[2..4]
    );
    assert_eq!(r4.value_b(), Some(4.0));
    assert_eq!(r4.value_at(&[1.0, 2.0]), Some(0.5 * 4.0 - 0.5 + 4.0));
    assert!(t.region(5).is_none());
    assert!(t.law(3).is_none());
    assert_eq!(
        t.monomial(0).unwrap().iter().collect::<Vec<_>>(),
        vec![2, 0, 0]
    );
    assert_eq!(t.a_vertex(2).unwrap().iter().collect::<Vec<_>>(), c.a[2]);
    assert_eq!(t.f_vertex(1).unwrap().iter().collect::<Vec<_>>(), c.f[1]);
    let law2 = t.law(2).unwrap();
    assert_eq!(
        law2.f(5).unwrap().iter().collect::<Vec<_>>(),
        &c.laws[2].0[20..24]
    );
    assert_eq!(
        law2.g(5).unwrap().iter().collect::<Vec<_>>(),
        &c.laws[2].1[10..12]
    );
    let s = t.tree_stats().unwrap();
    assert_eq!((s.nodes, s.internal_nodes, s.leaves, s.depth), (7, 3, 4, 2));
    assert_eq!(s.leaf_entries, 2 + 3 + 5 + 3);
    assert_eq!(s.bytes, 7 * 16 + 3 * 3 * 8 + 13 * 4);
    assert_eq!(
        t.tree_node(0),
        Some(TreeNode::Internal {
            plane: 0,
            left: 1,
            right: 4
        })
    );
    assert_eq!(t.tree_node(2), Some(TreeNode::Leaf { first: 0, count: 2 }));
    assert_eq!(
        t.tree_plane(2).map(|(a, b)| (a.get(0), b)),
        Some((Some(1.0), 1.0))
    );
    assert!(t.tree_node(7).is_none());

    let plain = encode(&sample_controller(false));
    let t = Table::parse(&plain).unwrap();
    assert!(t.tree_stats().is_none());
}

#[test]
fn first_region_wins_on_shared_facets() {
    let bytes = encode(&sample_controller(true));
    let t = Table::parse(&bytes).unwrap();
    // The origin is in all four boxes and the diamond: region 0 is first.
    assert_eq!(t.locate_sequential(&[0.0, 0.0]), Ok(0));
    assert_eq!(t.locate(&[0.0, 0.0]), Ok(0));
    // On the facet z2 = 0 with z1 > 0: boxes 1 and 3; 1 comes first.
    assert_eq!(t.locate(&[1.5, 0.0]), Ok(1));
    // Within the tolerance outside box 1 (z2 = 1e-10 > 0): still box 1.
    assert_eq!(t.locate(&[1.5, 1e-10]), Ok(1));
    // Beyond the tolerance: box 3.
    assert_eq!(t.locate(&[1.5, 1e-8]), Ok(3));
    // Outside the boxes but inside the diamond (|z| sums to 2.4, z1 = 2.2 > 2).
    assert_eq!(t.locate(&[2.2, 0.2]), Ok(4));
}

#[test]
fn outside_reports_the_least_violation_and_fallback_uses_that_region() {
    let c = sample_controller(true);
    let bytes = encode(&c);
    let t = Table::parse(&bytes).unwrap();
    let zhat = [2.5, 0.5];
    let err = t.locate(&zhat).unwrap_err();
    // Box 1 and 3 violate by 0.5 (z1 <= 2), the diamond by (3 − 2.5)/√2 ≈ 0.354.
    let expect = (3.0 - 2.5) / 2f64.sqrt();
    match err {
        EvalError::Outside { max_violation } => assert!((max_violation - expect).abs() < 1e-12),
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(t.locate_sequential(&zhat), Err(err));
    assert_eq!(t.least_violated(&zhat).map(|x| x.0), Some(4));

    // Find z with ẑ far outside: A(θ) at θ = e_1 is [0.9 0.1; -0.2 0.8].
    let theta = [1.0, 0.0, 0.0];
    let z = [3.0, 0.0];
    let zh = reference_zhat(&c, &z, &theta);
    let mut u = [f64::NAN; 2];
    assert!(matches!(
        t.evaluate(&z, &theta, &mut u),
        Err(EvalError::Outside { .. })
    ));
    assert!(u.iter().all(|v| v.is_nan()), "u must be unchanged on error");
    let e = t.evaluate_with_fallback(&z, &theta, &mut u).unwrap();
    assert!(e.fallback);
    let (r, v) = t.least_violated(&zh).unwrap();
    assert_eq!(e.region, r);
    assert_eq!(e.violation, v);
    assert!(v > c.tol);
    // The fallback output is that region's law evaluated at ẑ.
    let mut forced = c.clone();
    forced.regions = vec![crate::common::Region {
        h: vec![],
        k: vec![],
        law: c.regions[r].law,
        value: None,
    }];
    let (_, u_ref) = reference(&forced, &z, &theta).unwrap();
    for (a, b) in u.iter().zip(&u_ref) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()));
    }
}

#[test]
fn input_errors_leave_the_output_unchanged() {
    let bytes = encode(&sample_controller(false));
    let t = Table::parse(&bytes).unwrap();
    let mut u = [42.0; 2];
    let th = [0.2, 0.3, 0.5];
    let cases: Vec<(Vec<f64>, Vec<f64>, usize)> = vec![
        (vec![0.1], th.to_vec(), 2),
        (vec![0.1, 0.2], vec![0.5, 0.5], 2),
        (vec![0.1, 0.2], th.to_vec(), 3),
        (vec![f64::NAN, 0.2], th.to_vec(), 2),
        (vec![0.1, f64::INFINITY], th.to_vec(), 2),
        (vec![0.1, 0.2], vec![0.2, f64::NAN, 0.8], 2),
        (vec![0.1, 0.2], vec![0.2, 0.3, 0.6], 2),
        (vec![0.1, 0.2], vec![-0.1, 0.5, 0.6], 2),
        (vec![1.7e308, 1.7e308], th.to_vec(), 2),
    ];
    for (z, theta, nu) in cases {
        let mut out = vec![42.0; nu];
        assert!(t.evaluate(&z, &theta, &mut out).is_err(), "{z:?} {theta:?}");
        assert!(t.evaluate_with_fallback(&z, &theta, &mut out).is_err());
        assert!(out.iter().all(|&v| v == 42.0));
    }
    assert_eq!(
        t.evaluate(&[0.1, 0.2], &[0.2, 0.3, 0.6], &mut u),
        Err(EvalError::ThetaOffSimplex {
            min: 0.2,
            sum: 0.2 + 0.3 + 0.6
        })
    );
    assert!(matches!(
        t.evaluate(&[1.7e308, 1.7e308], &th, &mut u),
        Err(EvalError::NonFiniteResult { what: "zhat" })
    ));
    assert!(matches!(
        t.locate(&[0.0]),
        Err(EvalError::Length { what: "zhat", .. })
    ));
    assert!(matches!(
        t.locate(&[0.0, f64::NAN]),
        Err(EvalError::NonFiniteInput { what: "zhat" })
    ));
}

#[test]
fn theta_within_tolerance_is_renormalised() {
    let c = sample_controller(false);
    let bytes = encode(&c);
    let t = Table::parse(&bytes).unwrap();
    let th = [
        0.5 + 0.9 * THETA_TOL,
        -0.5 * THETA_TOL,
        0.5 - 0.1 * THETA_TOL,
    ];
    let n = t.normalise_theta(&th).unwrap();
    assert_eq!(n[1], 0.0);
    assert!((n[0] + n[1] + n[2] - 1.0).abs() < 1e-15);
    let mut u = [0.0; 2];
    let z = [0.3, -0.4];
    t.evaluate(&z, &th, &mut u).unwrap();
    let (_, u_ref) = reference(&c, &z, &th).unwrap();
    assert_eq!(u.to_vec(), u_ref);
    let mut zh = [0.0; 2];
    t.compute_zhat(&z, &th, &mut zh).unwrap();
    assert_eq!(zh.to_vec(), reference_zhat(&c, &z, &th));
}

fn point_and_theta() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-3.2f64..3.2, 2),
        prop::collection::vec(0.0f64..1.0, 3),
    )
        .prop_filter("theta weights not all ~0", |(_, w)| {
            w.iter().sum::<f64>() > 1e-3
        })
        .prop_map(|(z, w)| (z, theta_from(&w)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn evaluate_matches_reference((z, theta) in point_and_theta()) {
        for with_tree in [false, true] {
            let c = sample_controller(with_tree);
            let bytes = encode(&c);
            let t = Table::parse(&bytes).unwrap();
            let mut u = [0.0; 2];
            match (t.evaluate(&z, &theta, &mut u), reference(&c, &z, &theta)) {
                (Ok(e), Some((r, u_ref))) => {
                    prop_assert_eq!(e.region, r);
                    prop_assert_eq!(e.law, c.regions[r].law);
                    prop_assert!(!e.fallback);
                    prop_assert!(e.violation <= c.tol);
                    for (a, b) in u.iter().zip(&u_ref) {
                        prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{} vs {}", a, b);
                    }
                }
                (Err(EvalError::Outside { max_violation }), None) => {
                    prop_assert!(max_violation > c.tol);
                }
                (got, want) => prop_assert!(false, "runtime {:?} vs reference {:?}", got, want),
            }
        }
    }

    /// Tree and sequential search agree, including points on and within 1e-9 of the facets
    /// and of the split planes.
    #[test]
    fn tree_equals_sequential(
        base in prop::collection::vec(-3.0f64..3.0, 2),
        snap in prop::collection::vec(0usize..8, 2),
        eps in prop::collection::vec(-2e-9f64..2e-9, 2),
    ) {
        let bytes = encode(&sample_controller(true));
        let t = Table::parse(&bytes).unwrap();
        let anchors = [-2.0, -1.0, 0.0, 1.0, 2.0, 1.25, -1.25];
        let zhat: Vec<f64> = (0..2)
            .map(|i| match anchors.get(snap[i]) {
                Some(a) => a + eps[i],
                None => base[i],
            })
            .collect();
        prop_assert_eq!(t.locate(&zhat), t.locate_sequential(&zhat));
    }
}
