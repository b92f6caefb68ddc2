//! Kinematics of the UR5 against an independent DH product and finite differences.

use crate::common::{max_abs_diff, random_vectors, ur5};
use std::f64::consts::FRAC_PI_2;
use ur5_sim::model::se3::{log, Se3};

/// UR5 CB3 standard DH table: (d, a, alpha).
const DH: [(f64, f64, f64); 6] = [
    (0.089159, 0.0, FRAC_PI_2),
    (0.0, -0.425, 0.0),
    (0.0, -0.39225, 0.0),
    (0.10915, 0.0, FRAC_PI_2),
    (0.09465, 0.0, -FRAC_PI_2),
    (0.0823, 0.0, 0.0),
];

type M4 = [[f64; 4]; 4];

fn mul4(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// A_i = Rz(θ) Tz(d) Tx(a) Rx(α), written out as the textbook matrix.
fn dh_matrix(theta: f64, d: f64, a: f64, alpha: f64) -> M4 {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    [
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

fn dh_fk(q: &[f64]) -> M4 {
    let mut t = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for (i, &(d, a, alpha)) in DH.iter().enumerate() {
        t = mul4(&t, &dh_matrix(q[i], d, a, alpha));
    }
    t
}

fn max_diff4(a: &M4, b: &M4) -> f64 {
    let mut m: f64 = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            m = m.max((a[i][j] - b[i][j]).abs());
        }
    }
    m
}

#[test]
fn flange_at_zero_configuration() {
    let r = ur5();
    let t = r
        .forward_kinematics(&[0.0; 6])
        .unwrap_or_else(|e| panic!("{e}"));
    let p = t.trans;
    // Exact DH values: (a2 + a3, −(d4 + d6), d1 − d5).
    let exact = [-0.81725, -0.19145, 0.089159 - 0.09465];
    assert!(max_abs_diff(&p, &exact) < 1e-14, "{p:?}");
    // The rounded value quoted in docs/formulation.md §8.
    assert!(
        max_abs_diff(&p, &[-0.81725, -0.19145, -0.00549]) < 2e-6,
        "{p:?}"
    );
}

#[test]
fn forward_kinematics_equals_dh_product() {
    let r = ur5();
    let mut qs = random_vectors(11, 50, 6, std::f64::consts::PI);
    qs.push(vec![
        0.0,
        0.0,
        -FRAC_PI_2,
        std::f64::consts::FRAC_PI_6,
        0.0,
        0.0,
    ]);
    qs.push(vec![1.0, -2.0, 3.0, -1.0, 0.5, 2.5]);
    let mut worst: f64 = 0.0;
    for q in &qs {
        let t = r.forward_kinematics(q).unwrap_or_else(|e| panic!("{e}"));
        worst = worst.max(max_diff4(&t.to_matrix(), &dh_fk(q)));
    }
    eprintln!("FK vs DH product: max entry error {worst:e}");
    assert!(worst < 1e-14, "max |T − T_DH| = {worst:e}");
}

#[test]
fn body_jacobian_matches_log_finite_differences() {
    let r = ur5();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for q in random_vectors(12, 30, 6, 3.0) {
        let t = r.forward_kinematics(&q).unwrap_or_else(|e| panic!("{e}"));
        let j = r.body_jacobian(&q).unwrap_or_else(|e| panic!("{e}"));
        for i in 0..6 {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[i] += h;
            qm[i] -= h;
            let tp = r.forward_kinematics(&qp).unwrap_or_else(|e| panic!("{e}"));
            let tm = r.forward_kinematics(&qm).unwrap_or_else(|e| panic!("{e}"));
            let xp = log(&t.inverse().mul(&tp));
            let xm = log(&t.inverse().mul(&tm));
            for k in 0..6 {
                let fd = (xp[k] - xm[k]) / (2.0 * h);
                worst = worst.max((fd - j.get(k, i)).abs());
            }
        }
    }
    eprintln!("J_b vs log finite differences: max error {worst:e}");
    assert!(worst < 1e-8, "max |J_b − FD| = {worst:e}");
}

#[test]
fn exp_log_round_trip_on_arm_poses() {
    let r = ur5();
    let mut worst: f64 = 0.0;
    for q in random_vectors(13, 200, 6, std::f64::consts::PI) {
        let t = r.forward_kinematics(&q).unwrap_or_else(|e| panic!("{e}"));
        let back = ur5_sim::model::se3::exp(&log(&t));
        worst = worst.max(back.max_abs_diff(&t));
        // Relative poses near the identity and near a half turn.
        let near = r.forward_kinematics(&q.iter().map(|x| x + 1e-7).collect::<Vec<_>>());
        let near = near.unwrap_or_else(|e| panic!("{e}"));
        let rel = t.inverse().mul(&near);
        worst = worst.max(ur5_sim::model::se3::exp(&log(&rel)).max_abs_diff(&rel));
    }
    let half = Se3::new(
        ur5_sim::model::math3::rot_z(std::f64::consts::PI),
        [0.1, 0.2, 0.3],
    );
    worst = worst.max(ur5_sim::model::se3::exp(&log(&half)).max_abs_diff(&half));
    eprintln!("exp(log T) vs T: max entry error {worst:e}");
    assert!(worst < 1e-12, "max |exp(log T) − T| = {worst:e}");
}

#[test]
fn tool_twist_derivative_matches_finite_differences() {
    let r = ur5();
    let h = 1e-5;
    let mut worst_v: f64 = 0.0;
    let mut worst_a: f64 = 0.0;
    let qs = random_vectors(14, 10, 6, 3.0);
    let qds = random_vectors(15, 10, 6, 1.5);
    let qdds = random_vectors(16, 10, 6, 2.0);
    for ((q0, qd0), qdd) in qs.iter().zip(&qds).zip(&qdds) {
        // q(t) = q0 + qd0 t + ½ qdd t², V(t) = J_b(q(t)) q̇(t).
        let at = |t: f64| -> (Vec<f64>, Vec<f64>) {
            let q = (0..6)
                .map(|i| q0[i] + qd0[i] * t + 0.5 * qdd[i] * t * t)
                .collect();
            let qd = (0..6).map(|i| qd0[i] + qdd[i] * t).collect();
            (q, qd)
        };
        let twist = |t: f64| -> Vec<f64> {
            let (q, qd) = at(t);
            let j = r.body_jacobian(&q).unwrap_or_else(|e| panic!("{e}"));
            j.mul_vec(&qd)
        };
        let (v, a) = r
            .tool_twist_and_derivative(q0, qd0, qdd)
            .unwrap_or_else(|e| panic!("{e}"));
        let v_ref = twist(0.0);
        worst_v = worst_v.max(max_abs_diff(&v, &v_ref));
        let (vp, vm) = (twist(h), twist(-h));
        let fd: Vec<f64> = (0..6).map(|k| (vp[k] - vm[k]) / (2.0 * h)).collect();
        worst_a = worst_a.max(max_abs_diff(&a, &fd));
    }
    eprintln!("tool twist vs J_b q̇ {worst_v:e}, derivative vs FD {worst_a:e}");
    assert!(worst_v < 1e-13, "twist {worst_v:e}");
    assert!(worst_a < 1e-7, "twist derivative {worst_a:e}");
}

#[test]
fn wrong_length_or_non_finite_input_is_an_error() {
    let r = ur5();
    assert!(r.forward_kinematics(&[0.0; 5]).is_err());
    assert!(r
        .body_jacobian(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
        .is_err());
    assert!(r
        .tool_twist_and_derivative(&[0.0; 6], &[0.0; 7], &[0.0; 6])
        .is_err());
}
