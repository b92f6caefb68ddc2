//! The flexible joint with its motor: the spring joint's motor side as a state
//! (docs/ur5.md §16).
//!
//! [`FlexiblePlant`] takes the motor side of the spring, q_j,ref, as its input: an ideal
//! position-controlled motor. [`MotorPlant`] wraps it and gives the motor side an inertia
//! J_m driven by a motor torque τ_m (both reflected to the joint's output through the gear):
//!
//!   J_m q̈_m = τ_m − K (q_m − q_j),
//!   M(q) q̈ + h(q, q̇) = τ with τ_j = K (q_m − q_j) − C q̇_j (+ the spring-joint disturbance).
//!
//! The link equation is the paper's, unchanged, with q_m in place of q_j,ref: the damper
//! acts on the link's own velocity q̇_j (as in the paper's τ1 = K(q1,ref − q1) − C q̇1), not on
//! the relative velocity, so the motor side carries no damping of its own and the spring's
//! reaction K (q_m − q_j) is all that loads the motor.
//!
//! The motor is driven in one of two ways ([`MotorCommand`]):
//! * [`MotorCommand::Position`]: a PD position servo in the drive, τ_m = K_p (r − q_m) − K_d q̇_m,
//!   evaluated at every substep (a drive's servo loop runs far faster than the 10 ms control
//!   period); this is what the two-state controllers, which command the spring reference r,
//!   run on;
//! * [`MotorCommand::Torque`]: τ_m itself, held over the call (the four-state law's input).
//!
//! Either way τ_m is limited to ±`torque_limit` (the joint's effort limit).
//!
//! Integration, one substep h with τ and the command held: semi-implicit Euler for the arm as
//! in [`FlexiblePlant`], with the spring, the damper, the motor and its servo all taken at the
//! new state (backward Euler for that linear part, L-stable for every h):
//!   J_m (v_m⁺ − v_m) = h [τ_m⁺ − K (q_m⁺ − q_j⁺)],  τ_m⁺ = a₀ − a₁ v_m⁺,
//!   M (v⁺ − v) = h [τ − h(q, v) + e_j (K (q_m⁺ − q_j⁺) − C v_j⁺ + d)],
//! with q⁺ = q + h v⁺, q_m⁺ = q_m + h v_m⁺; servo a₀ = K_p (r − q_m), a₁ = K_d + h K_p, torque
//! a₀ = τ_m, a₁ = 0. Eliminating v_m⁺ = (g + h² K v_j⁺)/D, D = J_m + h a₁ + h² K,
//! g = J_m v_m + h (a₀ − K (q_m − q_j)), leaves one symmetric positive definite system in v⁺:
//!   (M + (h C + h² K (J_m + h a₁)/D) e_j e_jᵀ) v⁺ = M v + h (τ − h(q, v)) + e_j (h (K (q_m − q_j) + d) + h² K g/D).
//! When the servo's τ_m⁺ exceeds the limit, the substep is solved again with τ_m held at the
//! limit (a₁ = 0).

use crate::error::SimError;
use crate::model::linalg::Cholesky;
use crate::model::robot::Robot;
use crate::simulation::plant::{substeps, FlexiblePlant, PlantState};

/// Gear ratio of the UR5 base joint assumed here (a harmonic drive of ratio 101; UR does not
/// publish its gear ratios, docs/ur5.md §16).
pub const UR5_BASE_GEAR_RATIO: f64 = 101.0;

/// Rotor inertia of the base joint's motor assumed here, motor side, including the wave
/// generator [kg·m²] (an assumption of the order of a frameless motor for a 150 N·m joint; not
/// a published figure, docs/ur5.md §16).
pub const UR5_BASE_ROTOR_INERTIA: f64 = 4.0e-5;

/// Bandwidth of the motor position servo under the two-state controllers [rad/s]: critically
/// damped, so a step of the reference settles (to 2 %) in about 5.8/ω = 0.12 s, the fast
/// table's period, and the spring (√(K/J_m) ≈ 4.7 rad/s in CASE 2) hardly loads it.
pub const SERVO_BANDWIDTH: f64 = 50.0;

/// The motor of the spring joint, reflected to the joint's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motor {
    /// Reflected inertia J_m [kg·m²].
    pub inertia: f64,
    /// Largest |τ_m| [N·m] (the joint's effort limit).
    pub torque_limit: f64,
    /// Proportional gain of the position servo [N·m/rad].
    pub kp: f64,
    /// Derivative gain of the position servo [N·m·s/rad].
    pub kd: f64,
}

impl Motor {
    /// The assumed UR5 base-joint motor: J_m = ratio² · rotor inertia
    /// (101² · 4e-5 = 0.40804 kg·m²), the effort limit of the arm's joint `joint` as torque
    /// limit, and a critically damped servo of bandwidth [`SERVO_BANDWIDTH`]
    /// (K_p = J_m ω², K_d = 2 J_m ω).
    pub fn ur5_base(robot: &Robot, joint: usize) -> Result<Self, SimError> {
        let j = robot.joints.get(joint).ok_or_else(|| {
            SimError::Parameter(format!(
                "motor joint {joint} out of range for {} joints",
                robot.dof()
            ))
        })?;
        let inertia = UR5_BASE_GEAR_RATIO * UR5_BASE_GEAR_RATIO * UR5_BASE_ROTOR_INERTIA;
        let w = SERVO_BANDWIDTH;
        Ok(Self {
            inertia,
            torque_limit: j.effort,
            kp: inertia * w * w,
            kd: 2.0 * inertia * w,
        })
    }
}

/// Motor-side state: position q_m and velocity q̇_m (joint-output units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorState {
    /// q_m [rad].
    pub q: f64,
    /// q̇_m [rad/s].
    pub qd: f64,
}

/// How the motor is driven over one call of [`MotorPlant::advance`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotorCommand {
    /// The position servo tracks this reference [rad].
    Position(f64),
    /// This motor torque [N·m] is applied (limited to the torque limit).
    Torque(f64),
}

/// What one [`MotorPlant::advance`] did with the motor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorStep {
    /// Largest |τ_m| over the substeps [N·m].
    pub max_torque: f64,
    /// τ_m of the last substep [N·m].
    pub last_torque: f64,
    /// Substeps whose motor torque was at the limit.
    pub saturated_substeps: usize,
}

/// The arm with its spring joint driven through a motor inertia.
#[derive(Clone, Debug)]
pub struct MotorPlant {
    arm: FlexiblePlant,
    motor: Motor,
    max_step: f64,
}

impl MotorPlant {
    /// `arm`'s spring joint gets `motor`; substeps are at most `max_step` seconds.
    pub fn new(arm: FlexiblePlant, motor: Motor, max_step: f64) -> Result<Self, SimError> {
        let Motor {
            inertia,
            torque_limit,
            kp,
            kd,
        } = motor;
        if !(inertia.is_finite() && inertia > 0.0) {
            return Err(SimError::Parameter(format!(
                "motor inertia must be finite and > 0, got {inertia}"
            )));
        }
        if !(torque_limit.is_finite() && torque_limit > 0.0) {
            return Err(SimError::Parameter(format!(
                "motor torque limit must be finite and > 0, got {torque_limit}"
            )));
        }
        if !(kp.is_finite() && kd.is_finite() && kp >= 0.0 && kd >= 0.0) {
            return Err(SimError::Parameter(format!(
                "motor servo gains must be finite and ≥ 0, got K_p = {kp}, K_d = {kd}"
            )));
        }
        if !(max_step.is_finite() && max_step > 0.0) {
            return Err(SimError::Parameter(format!(
                "max_step must be finite and positive, got {max_step}"
            )));
        }
        Ok(Self {
            arm,
            motor,
            max_step,
        })
    }

    /// The arm (its robot, spring and spring-joint disturbance).
    pub fn arm(&self) -> &FlexiblePlant {
        &self.arm
    }

    /// The motor.
    pub fn motor(&self) -> Motor {
        self.motor
    }

    /// The arm at rest at `q` with the spring joint's link turned back by `torsion` from the
    /// motor, which rests at `motor_position`: q_j = motor_position − torsion
    /// (as [`FlexiblePlant::state_with_torsion`]).
    pub fn state_with_torsion(
        &self,
        q: &[f64],
        motor_position: f64,
        torsion: f64,
    ) -> Result<(PlantState, MotorState), SimError> {
        let arm = self.arm.state_with_torsion(q, motor_position, torsion)?;
        Ok((
            arm,
            MotorState {
                q: motor_position,
                qd: 0.0,
            },
        ))
    }

    /// Torque the spring–damper exerts on the link: K (q_m − q_j) − C q̇_j.
    pub fn spring_torque(&self, state: &PlantState, motor: &MotorState) -> f64 {
        self.arm.spring_torque(state, motor.q)
    }

    /// Advances arm and motor by `duration` seconds with `tau` (the spring joint's entry is
    /// ignored) and `command` held.
    pub fn advance(
        &self,
        state: &mut PlantState,
        motor: &mut MotorState,
        tau: &[f64],
        command: MotorCommand,
        duration: f64,
    ) -> Result<MotorStep, SimError> {
        let robot = self.arm.robot();
        robot.check("q", &state.q)?;
        robot.check("qd", &state.qd)?;
        robot.check("tau", tau)?;
        let value = match command {
            MotorCommand::Position(r) | MotorCommand::Torque(r) => r,
        };
        if !(value.is_finite() && motor.q.is_finite() && motor.qd.is_finite()) {
            return Err(SimError::NonFinite {
                what: "motor command or state",
            });
        }
        let (n_sub, h) = substeps(duration, self.max_step)?;
        let mut step = MotorStep::default();
        for _ in 0..n_sub {
            let (torque, saturated) = self.substep(state, motor, tau, command, h)?;
            step.max_torque = step.max_torque.max(torque.abs());
            step.last_torque = torque;
            step.saturated_substeps += usize::from(saturated);
        }
        Ok(step)
    }

    /// One substep; returns τ_m and whether it was at the limit.
    fn substep(
        &self,
        state: &mut PlantState,
        motor: &mut MotorState,
        tau: &[f64],
        command: MotorCommand,
        h: f64,
    ) -> Result<(f64, bool), SimError> {
        let robot = self.arm.robot();
        let j = self.arm.spring_joint();
        let spring = self.arm.spring();
        let (k, c) = (spring.stiffness, spring.damping);
        let Motor {
            inertia: jm,
            torque_limit: limit,
            kp,
            kd,
        } = self.motor;
        let m = robot.mass_matrix(&state.q)?;
        let bias = robot.bias(&state.q, &state.qd)?;
        let mv = m.mul_vec(&state.qd);
        let stretch = motor.q - state.q[j];
        // One solve for τ_m⁺ = a0 − a1 v_m⁺.
        let solve = |a0: f64, a1: f64| -> Result<(Vec<f64>, f64), SimError> {
            let d = jm + h * a1 + h * h * k;
            let g = jm * motor.qd + h * (a0 - k * stretch);
            let mut rhs: Vec<f64> = (0..robot.dof())
                .map(|i| {
                    let t = if i == j {
                        self.arm.spring_joint_disturbance()
                    } else {
                        tau[i]
                    };
                    mv[i] + h * (t - bias[i])
                })
                .collect();
            rhs[j] += h * k * stretch + h * h * k * g / d;
            let mut a = m.clone();
            a.set(j, j, a.get(j, j) + h * c + h * h * k * (jm + h * a1) / d);
            let v = Cholesky::new(&a)?.solve(&rhs);
            let vm = (g + h * h * k * v[j]) / d;
            Ok((v, vm))
        };
        let (mut v, mut vm, mut torque, mut saturated) = match command {
            MotorCommand::Torque(t) => {
                let t = t.clamp(-limit, limit);
                let (v, vm) = solve(t, 0.0)?;
                (v, vm, t, t.abs() >= limit)
            }
            MotorCommand::Position(r) => {
                let a0 = kp * (r - motor.q);
                let a1 = kd + h * kp;
                let (v, vm) = solve(a0, a1)?;
                (v, vm, a0 - a1 * vm, false)
            }
        };
        if torque.abs() > limit {
            torque = limit.copysign(torque);
            (v, vm) = solve(torque, 0.0)?;
            saturated = true;
        }
        if v.iter().any(|x| !x.is_finite()) || !vm.is_finite() {
            return Err(SimError::NonFinite {
                what: "plant state",
            });
        }
        for (qi, vi) in state.q.iter_mut().zip(&v) {
            *qi += h * vi;
        }
        state.qd = v;
        motor.q += h * vm;
        motor.qd = vm;
        Ok((torque, saturated))
    }

    /// ẋ of the continuous plant for reference integrators, x = (q, q̇, q_m, q̇_m), under a
    /// motor torque `motor_torque` (not limited here).
    pub fn state_derivative(
        &self,
        x: &[f64],
        tau: &[f64],
        motor_torque: f64,
    ) -> Result<Vec<f64>, SimError> {
        let robot = self.arm.robot();
        let n = robot.dof();
        if x.len() != 2 * n + 2 {
            return Err(SimError::Dimension {
                what: "state (q, qd, q_m, qd_m)",
                got: x.len(),
                expected: 2 * n + 2,
            });
        }
        let j = self.arm.spring_joint();
        let state = PlantState {
            q: x[..n].to_vec(),
            qd: x[n..2 * n].to_vec(),
        };
        let (qm, vm) = (x[2 * n], x[2 * n + 1]);
        let mut t = tau.to_vec();
        t[j] = self.arm.spring_torque(&state, qm) + self.arm.spring_joint_disturbance();
        let mut dx = robot.state_derivative(&x[..2 * n], &t)?;
        let k = self.arm.spring().stiffness;
        dx.push(vm);
        dx.push((motor_torque - k * (qm - state.q[j])) / self.motor.inertia);
        Ok(dx)
    }
}
