//! The joint-1 motor plant (`simulation::motor`): its integrator against RK4, the position
//! servo, the torque limit and the refused parameters.

use crate::common::ur5;
use ur5_sim::simulation::integrate::rk4_step;
use ur5_sim::simulation::motor::{Motor, MotorCommand, MotorPlant, MotorState};
use ur5_sim::simulation::plant::{FlexiblePlant, PlantState, CASE_2};

fn plant(max_step: f64) -> MotorPlant {
    let robot = ur5();
    let motor = Motor::ur5_base(&robot, 0).unwrap_or_else(|e| panic!("{e}"));
    let arm = FlexiblePlant::new(robot, 0, CASE_2, max_step).unwrap_or_else(|e| panic!("{e}"));
    MotorPlant::new(arm, motor, max_step).unwrap_or_else(|e| panic!("{e}"))
}

/// Gravity compensation of joints 2–6 at the state (joint 1 carries no gravity).
fn gravity(p: &MotorPlant, s: &PlantState) -> Vec<f64> {
    p.arm()
        .robot()
        .bias(&s.q, &[0.0; 6])
        .unwrap_or_else(|e| panic!("{e}"))
}

fn start() -> (PlantState, MotorState) {
    (
        PlantState {
            q: vec![0.02, -0.4, 0.6, 0.1, 0.2, 0.0],
            qd: vec![0.3, 0.0, 0.0, 0.0, 0.0, 0.0],
        },
        MotorState { q: 0.1, qd: -0.5 },
    )
}

/// CASE 2 under a constant motor torque, 0.5 s: the backward-Euler plant converges to an RK4
/// integration of the continuous model at first order (error halves with the substep).
#[test]
fn the_implicit_motor_plant_converges_to_rk4_at_first_order() {
    let t_end: f64 = 0.5;
    let period: f64 = 0.01;
    let torque = 0.8;
    // Reference: RK4 at 0.1 ms (0.5 s), torques held per period as the plant does.
    let reference = {
        let p = plant(1e-4);
        let (s, m) = start();
        let mut x: Vec<f64> = s.q.iter().chain(&s.qd).copied().collect();
        x.push(m.q);
        x.push(m.qd);
        for _ in 0..(t_end / period).round() as usize {
            let st = PlantState {
                q: x[..6].to_vec(),
                qd: vec![0.0; 6],
            };
            let tau = gravity(&p, &st);
            for _ in 0..100 {
                x = rk4_step(
                    |_t, y| p.state_derivative(y, &tau, torque),
                    0.0,
                    &x,
                    period / 100.0,
                )
                .unwrap_or_else(|e| panic!("{e}"));
            }
        }
        x
    };
    let mut errors = Vec::new();
    for h in [1e-3, 5e-4, 2.5e-4] {
        let p = plant(h);
        let (mut s, mut m) = start();
        for _ in 0..(t_end / period).round() as usize {
            let tau = gravity(&p, &s);
            let step = p
                .advance(&mut s, &mut m, &tau, MotorCommand::Torque(torque), period)
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(step.max_torque, torque);
            assert_eq!(step.saturated_substeps, 0);
        }
        let x: Vec<f64> =
            s.q.iter()
                .chain(&s.qd)
                .copied()
                .chain([m.q, m.qd])
                .collect();
        let e = x
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        errors.push(e);
    }
    println!("motor plant errors against RK4: {errors:?}");
    assert!(errors[0] < 5e-3, "{errors:?}");
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((1.7..2.3).contains(&ratio), "{errors:?}");
    }
}

/// The position servo brings the motor to its reference and the soft spring pulls the link
/// after it (CASE 2, 3 s); a reference far away saturates the torque at the effort limit.
#[test]
fn the_servo_tracks_and_the_torque_is_limited() {
    let p = plant(1e-3);
    let limit = p.motor().torque_limit;
    assert_eq!(limit, 150.0);
    let mut s = PlantState {
        q: vec![0.0; 6],
        qd: vec![0.0; 6],
    };
    let mut m = MotorState { q: 0.0, qd: 0.0 };
    let r = 0.05;
    let mut max_torque = 0.0f64;
    for _ in 0..300 {
        let tau = gravity(&p, &s);
        let step = p
            .advance(&mut s, &mut m, &tau, MotorCommand::Position(r), 0.01)
            .unwrap_or_else(|e| panic!("{e}"));
        max_torque = max_torque.max(step.max_torque);
    }
    // K_p r = 51 N·m at the first substep, below the limit.
    assert!(
        max_torque > 40.0 && max_torque < limit,
        "largest servo torque {max_torque}"
    );
    // The motor sits at r up to the spring's load K (q_m − q1)/K_p; the link has followed it
    // (spring–damper on m11 = 3.475: ω = 1.61 rad/s, ζ = C/(2√(K m11)) = 0.59, overshoot 10 %,
    // within 15 % of r after 3 s).
    assert!((m.q - r).abs() < 1e-3, "motor at {}", m.q);
    assert!((s.q[0] - r).abs() < 0.15 * r, "link at {}", s.q[0]);
    // 10 rad away: the servo asks far more than the limit.
    let step = p
        .advance(
            &mut s,
            &mut m,
            &[0.0; 6],
            MotorCommand::Position(10.0),
            0.01,
        )
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(step.max_torque, limit);
    assert_eq!(step.saturated_substeps, 10);
    // A commanded torque beyond the limit is held at it.
    let step = p
        .advance(&mut s, &mut m, &[0.0; 6], MotorCommand::Torque(-1e4), 0.01)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(step.last_torque, -limit);
}

#[test]
fn bad_motor_parameters_and_inputs_are_refused() {
    let robot = ur5();
    let good = Motor::ur5_base(&robot, 0).unwrap_or_else(|e| panic!("{e}"));
    assert!((good.inertia - 101.0 * 101.0 * 4e-5).abs() < 1e-12);
    assert!(Motor::ur5_base(&robot, 6).is_err());
    let arm = || FlexiblePlant::new(ur5(), 0, CASE_2, 1e-3).unwrap_or_else(|e| panic!("{e}"));
    for (bad, what) in [
        (
            Motor {
                inertia: 0.0,
                ..good
            },
            "inertia",
        ),
        (
            Motor {
                inertia: f64::NAN,
                ..good
            },
            "inertia",
        ),
        (
            Motor {
                torque_limit: -1.0,
                ..good
            },
            "torque limit",
        ),
        (Motor { kp: -1.0, ..good }, "gains"),
        (
            Motor {
                kd: f64::INFINITY,
                ..good
            },
            "gains",
        ),
    ] {
        let e = MotorPlant::new(arm(), bad, 1e-3)
            .err()
            .unwrap_or_else(|| panic!("{bad:?} accepted"))
            .to_string();
        assert!(e.contains(what), "{e}");
    }
    let p = MotorPlant::new(arm(), good, 1e-3).unwrap_or_else(|e| panic!("{e}"));
    let (mut s, mut m) = start();
    let e = p
        .advance(
            &mut s,
            &mut m,
            &[0.0; 6],
            MotorCommand::Torque(f64::NAN),
            0.01,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-finite"), "{e}");
}
