//! The flexible joint-1 plant and its integrator.

use crate::common::ur5;
use ur5_sim::simulation::integrate::rk4_step;
use ur5_sim::simulation::path::JointPath;
use ur5_sim::simulation::plant::{
    FlexiblePlant, PlantInput, PlantState, SpringDamper, CASE_1, CASE_2,
};

/// Joint-space computed torque for joints 2–6 tracking the paper path (Kp = 100, Kd = 20),
/// joint 1 held by its spring at the path's q1 (which stays 0).
fn control(plant: &FlexiblePlant, path: &JointPath, t: f64, s: &PlantState) -> PlantInput {
    let r = plant.robot();
    let d = path.at(r, t).unwrap_or_else(|e| panic!("{e}"));
    let a: Vec<f64> = (0..6)
        .map(|i| d.qdd[i] + 100.0 * (d.q[i] - s.q[i]) + 20.0 * (d.qd[i] - s.qd[i]))
        .collect();
    let m = r.mass_matrix(&s.q).unwrap_or_else(|e| panic!("{e}"));
    let h = r.bias(&s.q, &s.qd).unwrap_or_else(|e| panic!("{e}"));
    let tau = m.mul_vec(&a).iter().zip(&h).map(|(x, y)| x + y).collect();
    PlantInput {
        tau,
        spring_ref: d.q[0],
    }
}

/// Closed loop over `t_end` with control period `period`; returns the final state and the
/// largest |q1 − q1,ref| and joint 2–6 tracking error seen at the samples.
fn closed_loop(
    spring: SpringDamper,
    period: f64,
    max_step: f64,
    t_end: f64,
) -> (PlantState, f64, f64) {
    let plant = FlexiblePlant::new(ur5(), 0, spring, max_step).unwrap_or_else(|e| panic!("{e}"));
    let path = JointPath::paper(plant.robot(), 1.5).unwrap_or_else(|e| panic!("{e}"));
    let mut s = PlantState {
        q: vec![0.0; 6],
        qd: vec![0.0; 6],
    };
    let steps = (t_end / period).round() as usize;
    let (mut dev1, mut track) = (0.0f64, 0.0f64);
    for k in 0..steps {
        let t = k as f64 * period;
        let u = control(&plant, &path, t, &s);
        plant
            .advance(&mut s, &u, period)
            .unwrap_or_else(|e| panic!("period {period}: {e}"));
        let d = path
            .at(plant.robot(), t + period)
            .unwrap_or_else(|e| panic!("{e}"));
        dev1 = dev1.max((s.q[0] - d.q[0]).abs());
        for i in 1..6 {
            track = track.max((s.q[i] - d.q[i]).abs());
        }
    }
    (s, dev1, track)
}

/// CASE 1 with a single implicit substep per control period stays stable and rigid from
/// 0.1 ms up to 50 ms.
#[test]
fn case1_is_stable_at_any_control_period() {
    for period in [1e-4, 1e-3, 1e-2, 5e-2] {
        let (s, dev1, track) = closed_loop(CASE_1, period, f64::INFINITY, 2.0);
        eprintln!(
            "CASE 1, period {period:e} s: max |q1 − ref| = {dev1:e} rad, max tracking error joints 2–6 = {track:e} rad, final qd1 = {:e}",
            s.qd[0]
        );
        assert!(s.q.iter().chain(&s.qd).all(|x| x.is_finite()));
        assert!(dev1 < 1e-8, "joint 1 left its reference by {dev1}");
        // Sampled computed torque + one first-order substep: error ≈ 0.35 × period.
        assert!(track < 0.4 * period, "tracking error {track}");
    }
}

/// The same stiffness integrated explicitly (RK4) at a 1 ms step blows up within a few steps,
/// which is why the spring–damper is taken implicitly.
#[test]
fn explicit_rk4_diverges_on_case1() {
    let plant =
        FlexiblePlant::new(ur5(), 0, CASE_1, f64::INFINITY).unwrap_or_else(|e| panic!("{e}"));
    let input = PlantInput {
        tau: plant
            .robot()
            .gravity_torque(&[0.0; 6])
            .unwrap_or_else(|e| panic!("{e}")),
        spring_ref: 0.0,
    };
    let mut x = vec![0.0; 12];
    x[0] = 1e-9;
    let mut blew_up = false;
    for k in 0..10 {
        match rk4_step(
            |_, s| plant.state_derivative(s, &input),
            k as f64 * 1e-3,
            &x,
            1e-3,
        ) {
            Ok(next) if next.iter().all(|v| v.is_finite() && v.abs() < 1e6) => x = next,
            _ => {
                blew_up = true;
                break;
            }
        }
    }
    assert!(blew_up, "explicit RK4 unexpectedly stayed bounded: {x:?}");
    // The implicit plant over the same 10 ms: joint 1 relaxes towards its reference.
    let mut s = PlantState {
        q: {
            let mut q = vec![0.0; 6];
            q[0] = 1e-9;
            q
        },
        qd: vec![0.0; 6],
    };
    for _ in 0..10 {
        plant
            .advance(&mut s, &input, 1e-3)
            .unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(s.q[0].abs() < 1e-9 && s.q.iter().all(|v| v.is_finite()));
}

/// CASE 2 (not stiff) against a fine explicit RK4 reference: first-order convergence.
#[test]
fn case2_converges_to_rk4_reference() {
    let period: f64 = 1e-3;
    let t_end: f64 = 1.0;
    let plant =
        FlexiblePlant::new(ur5(), 0, CASE_2, f64::INFINITY).unwrap_or_else(|e| panic!("{e}"));
    let path = JointPath::paper(plant.robot(), 1.5).unwrap_or_else(|e| panic!("{e}"));
    let steps = (t_end / period).round() as usize;
    // Reference: RK4 with 10 substeps per control period, same sampled controller.
    let mut x = vec![0.0; 12];
    for k in 0..steps {
        let s = PlantState {
            q: x[..6].to_vec(),
            qd: x[6..].to_vec(),
        };
        let u = control(&plant, &path, k as f64 * period, &s);
        for m in 0..10 {
            let t = k as f64 * period + m as f64 * period / 10.0;
            x = rk4_step(|_, s| plant.state_derivative(s, &u), t, &x, period / 10.0)
                .unwrap_or_else(|e| panic!("{e}"));
        }
    }
    let mut errs = Vec::new();
    for max_step in [1e-3, 5e-4, 2.5e-4] {
        let (s, _, _) = closed_loop(CASE_2, period, max_step, t_end);
        let err =
            s.q.iter()
                .chain(&s.qd)
                .zip(&x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        errs.push(err);
    }
    eprintln!(
        "CASE 2 vs RK4 after 1 s: max state error {:e} / {:e} / {:e} at substeps 1 / 0.5 / 0.25 ms; q1 moved to {:e} rad",
        errs[0], errs[1], errs[2], x[0]
    );
    // The soft joint really moves (coupling from the other joints).
    assert!(x[0].abs() > 1e-4);
    assert!(errs[2] < 1e-3);
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!((1.6..2.6).contains(&ratio), "convergence ratio {ratio}");
    }
}

#[test]
fn bad_plant_parameters_are_errors() {
    let r = ur5();
    assert!(FlexiblePlant::new(r.clone(), 6, CASE_1, 1e-3).is_err());
    assert!(FlexiblePlant::new(
        r.clone(),
        0,
        SpringDamper {
            stiffness: -1.0,
            damping: 0.0
        },
        1e-3
    )
    .is_err());
    assert!(FlexiblePlant::new(r.clone(), 0, CASE_2, 0.0).is_err());
    let p = FlexiblePlant::new(r, 0, CASE_2, 1e-3).unwrap_or_else(|e| panic!("{e}"));
    let mut s = PlantState {
        q: vec![0.0; 6],
        qd: vec![0.0; 6],
    };
    let u = PlantInput {
        tau: vec![0.0; 5],
        spring_ref: 0.0,
    };
    assert!(p.advance(&mut s, &u, 1e-3).is_err());
    let u = PlantInput {
        tau: vec![0.0; 6],
        spring_ref: f64::NAN,
    };
    assert!(p.advance(&mut s, &u, 1e-3).is_err());
    let u = PlantInput {
        tau: vec![0.0; 6],
        spring_ref: 0.0,
    };
    assert!(p.advance(&mut s, &u, -1.0).is_err());
}
