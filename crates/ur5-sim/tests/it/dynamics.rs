//! Dynamics of the UR5: CRBA vs RNEA, mass matrix properties, gravity vs potential,
//! energy conservation.

use crate::common::{max_abs_diff, random_vectors, ur5};
use ur5_sim::model::linalg::Cholesky;
use ur5_sim::simulation::integrate::rk4_step;

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let r = ur5();
    let mut min_pivot = f64::INFINITY;
    for q in random_vectors(21, 200, 6, std::f64::consts::PI) {
        let m = r.mass_matrix(&q).unwrap_or_else(|e| panic!("{e}"));
        assert!(m.asymmetry() < 1e-15, "asymmetry {}", m.asymmetry());
        let c = Cholesky::new(&m).unwrap_or_else(|e| panic!("q = {q:?}: {e}"));
        min_pivot = min_pivot.min(c.min_pivot());
    }
    eprintln!("smallest Cholesky pivot of M over 200 configurations: {min_pivot:e}");
    assert!(min_pivot > 0.0);
}

#[test]
fn rnea_equals_crba_times_qdd_plus_bias() {
    let r = ur5();
    let qs = random_vectors(22, 100, 6, 3.0);
    let qds = random_vectors(23, 100, 6, 2.0);
    let qdds = random_vectors(24, 100, 6, 5.0);
    let mut worst: f64 = 0.0;
    for ((q, qd), qdd) in qs.iter().zip(&qds).zip(&qdds) {
        let tau = r
            .inverse_dynamics(q, qd, qdd)
            .unwrap_or_else(|e| panic!("{e}"));
        let m = r.mass_matrix(q).unwrap_or_else(|e| panic!("{e}"));
        let h = r.bias(q, qd).unwrap_or_else(|e| panic!("{e}"));
        let mq: Vec<f64> = m.mul_vec(qdd).iter().zip(&h).map(|(a, b)| a + b).collect();
        worst = worst.max(max_abs_diff(&tau, &mq));
        // Forward dynamics inverts it.
        let back = r
            .forward_dynamics(q, qd, &tau)
            .unwrap_or_else(|e| panic!("{e}"));
        worst = worst.max(max_abs_diff(&back, qdd) * 1e-3);
    }
    eprintln!("max |RNEA − (M q̈ + h)| = {worst:e} N·m");
    assert!(worst < 1e-12, "{worst:e}");
}

/// ½ q̇ᵀ M q̇ equals the sum of the link kinetic energies computed from link twists, an
/// independent check of the CRBA composite inertias.
#[test]
fn mass_matrix_gives_link_kinetic_energy() {
    let r = ur5();
    let qs = random_vectors(25, 50, 6, 3.0);
    let qds = random_vectors(26, 50, 6, 2.0);
    let mut worst: f64 = 0.0;
    for (q, qd) in qs.iter().zip(&qds) {
        let m = r.mass_matrix(q).unwrap_or_else(|e| panic!("{e}"));
        let quad: f64 = 0.5
            * m.mul_vec(qd)
                .iter()
                .zip(qd)
                .map(|(a, b)| a * b)
                .sum::<f64>();
        let ke = r.kinetic_energy(q, qd).unwrap_or_else(|e| panic!("{e}"));
        worst = worst.max((quad - ke).abs() / ke.max(1e-9));
    }
    assert!(worst < 1e-13, "relative {worst:e}");
}

#[test]
fn gravity_torque_is_gradient_of_potential() {
    let r = ur5();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for q in random_vectors(27, 50, 6, 3.0) {
        let g = r.gravity_torque(&q).unwrap_or_else(|e| panic!("{e}"));
        for i in 0..6 {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[i] += h;
            qm[i] -= h;
            let vp = r.potential_energy(&qp).unwrap_or_else(|e| panic!("{e}"));
            let vm = r.potential_energy(&qm).unwrap_or_else(|e| panic!("{e}"));
            worst = worst.max(((vp - vm) / (2.0 * h) - g[i]).abs());
        }
        // Gravity is along joint 1's axis, so it exerts no torque there.
        assert!(g[0].abs() < 1e-12, "g1 = {}", g[0]);
    }
    eprintln!("max |g − ∂V/∂q| = {worst:e} N·m");
    assert!(worst < 1e-7, "{worst:e}");
}

/// Max |E(t) − E(0)| and max kinetic energy over 5 s of zero-torque RK4 at step `dt`.
fn energy_drift(dt: f64) -> (f64, f64, f64) {
    let r = ur5();
    let q0 = [0.3, -1.0, 1.2, -0.5, 0.8, 0.2];
    let qd0 = [0.5, -0.4, 0.6, 1.0, -0.8, 1.5];
    let mut x: Vec<f64> = q0.iter().chain(&qd0).copied().collect();
    let energy = |x: &[f64]| -> (f64, f64) {
        let ke = r
            .kinetic_energy(&x[..6], &x[6..])
            .unwrap_or_else(|e| panic!("{e}"));
        let pe = r
            .potential_energy(&x[..6])
            .unwrap_or_else(|e| panic!("{e}"));
        (ke, pe)
    };
    let (k0, p0) = energy(&x);
    let e0 = k0 + p0;
    let zero = [0.0; 6];
    let steps = (5.0 / dt).round() as usize;
    let mut max_drift: f64 = 0.0;
    let mut max_ke: f64 = k0;
    for k in 0..steps {
        x = rk4_step(|_, s| r.state_derivative(s, &zero), k as f64 * dt, &x, dt)
            .unwrap_or_else(|e| panic!("{e}"));
        let (ke, pe) = energy(&x);
        max_ke = max_ke.max(ke);
        max_drift = max_drift.max((ke + pe - e0).abs());
    }
    (e0, max_ke, max_drift)
}

/// Zero torque, no damping, 5 s of RK4: the energy drift is small and shrinks at the
/// integrator's 4th order when the step is halved (a non-conservative model error would not).
#[test]
fn energy_is_conserved_without_torque() {
    let (e0, max_ke, drift_coarse) = energy_drift(1e-3);
    let (_, _, drift_fine) = energy_drift(5e-4);
    let rel = drift_fine / max_ke;
    let ratio = drift_coarse / drift_fine;
    eprintln!(
        "energy over 5 s: E0 = {e0:.6} J, max KE = {max_ke:.4} J; max |E − E0| = {drift_coarse:e} J at 1 ms, {drift_fine:e} J at 0.5 ms (relative to max KE {rel:e}, ratio {ratio:.1})"
    );
    // The arm swings through tens of joules; the drift must be orders below that.
    assert!(max_ke > 10.0);
    assert!(rel < 1e-7, "relative drift {rel:e}");
    assert!(
        ratio > 10.0,
        "drift does not converge at 4th order: ratio {ratio}"
    );
}
