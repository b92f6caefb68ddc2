//! The aux02 controller: exact feedforward on the reference, closed-loop tracking.

use crate::common::{max_abs_diff, ur5};
use ur5_sim::control::aux02::{Aux02, DEFAULT_DLS_DAMPING, PAPER_GAINS};
use ur5_sim::model::math3::norm;
use ur5_sim::model::se3::{ang, lin};
use ur5_sim::simulation::path::{paper_world_base, JointPath, PAPER_EE_END, PAPER_Q_END};
use ur5_sim::simulation::plant::{FlexiblePlant, PlantInput, PlantState, CASE_1};

/// On the reference (q = q_d, q̇ = q̇_d) away from singularities, with λ = 0, the law
/// commands exactly the reference acceleration and zero error.
#[test]
fn on_reference_the_law_commands_the_reference_acceleration() {
    let r = ur5();
    let path = JointPath::new(
        &r,
        &[0.2, -1.0, 1.2, -0.8, 0.9, 0.3],
        &[0.6, -1.4, 0.7, -0.2, 1.3, -0.5],
        2.0,
        paper_world_base(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut c = Aux02::new(PAPER_GAINS, 0.0, paper_world_base()).unwrap_or_else(|e| panic!("{e}"));
    let mut worst: f64 = 0.0;
    for k in 0..=20 {
        let d = path
            .at(&r, 0.1 * k as f64)
            .unwrap_or_else(|e| panic!("{e}"));
        let out = c
            .compute(&r, &d.q, &d.qd, &d, 1e-3)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(out.error.iter().all(|x| x.abs() < 1e-12), "{:?}", out.error);
        worst = worst.max(max_abs_diff(&out.qdd, &d.qdd));
        let tau = r
            .inverse_dynamics(&d.q, &d.qd, &d.qdd)
            .unwrap_or_else(|e| panic!("{e}"));
        worst = worst.max(max_abs_diff(&out.tau, &tau) * 1e-2);
    }
    eprintln!("on-reference |q̈_cmd − q̈_d| ≤ {worst:e}");
    assert!(worst < 1e-9, "{worst:e}");
}

/// The paper's run: CASE 1 plant (joint 1's spring reference matches the commanded torque),
/// 1 ms control period, paper gains, 3 s path then 3 s hold. The path lies on the wrist
/// singularity (q5 = 0), handled by the damped least-squares inverse. After the path ends
/// the error decays at the slow root of s² + Kd s + Kp ((−18 + √284)/2 = −0.57385 s⁻¹).
#[test]
fn paper_path_is_tracked_on_the_stiff_plant() {
    let r = ur5();
    let path = JointPath::paper(&r, 3.0).unwrap_or_else(|e| panic!("{e}"));
    let plant = FlexiblePlant::new(r, 0, CASE_1, f64::INFINITY).unwrap_or_else(|e| panic!("{e}"));
    let robot = plant.robot().clone();
    let mut c = Aux02::new(PAPER_GAINS, DEFAULT_DLS_DAMPING, paper_world_base())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut s = PlantState {
        q: vec![0.0; 6],
        qd: vec![0.0; 6],
    };
    let dt = 1e-3;
    let (mut max_pos, mut max_rot) = (0.0f64, 0.0f64);
    let mut err_at = Vec::new();
    for k in 0..=6000 {
        let d = path
            .at(&robot, k as f64 * dt)
            .unwrap_or_else(|e| panic!("{e}"));
        let out = c
            .compute(&robot, &s.q, &s.qd, &d, dt)
            .unwrap_or_else(|e| panic!("{e}"));
        let e = out.error.iter().map(|x| x * x).sum::<f64>().sqrt();
        if k % 1000 == 0 {
            err_at.push(e);
        }
        max_pos = max_pos.max(norm(lin(&out.error)));
        max_rot = max_rot.max(norm(ang(&out.error)));
        let spring_ref = plant
            .spring_ref_for_torque(&s, out.tau[0])
            .unwrap_or_else(|e| panic!("{e}"));
        let u = PlantInput {
            tau: out.tau,
            spring_ref,
        };
        plant
            .advance(&mut s, &u, dt)
            .unwrap_or_else(|e| panic!("{e}"));
    }
    let x = paper_world_base().mul(
        &robot
            .forward_kinematics(&s.q)
            .unwrap_or_else(|e| panic!("{e}")),
    );
    let to_paper = norm(ur5_sim::model::math3::sub(x.trans, PAPER_EE_END));
    let decay: Vec<f64> = err_at.windows(2).skip(4).map(|w| w[1] / w[0]).collect();
    eprintln!(
        "aux02 CASE 1: max |X̃_v| = {max_pos:e} m, max |X̃_ω| = {max_rot:e} rad; |X̃| at t = 0..6 s: {err_at:?}; decay per second after the path {decay:?} (e^-0.57385 = 0.5633); final tool {:.3} mm from the paper's end point; final q = {:?} (path end {PAPER_Q_END:?})",
        to_paper * 1e3,
        s.q
    );
    assert!(max_pos < 5e-4 && max_rot < 5e-4);
    for r in &decay {
        assert!((r - (-0.57385f64).exp()).abs() < 5e-3, "decay ratio {r}");
    }
    assert!(
        max_abs_diff(&s.q, &PAPER_Q_END) < 1e-2,
        "posture drifted: {:?}",
        s.q
    );
}
