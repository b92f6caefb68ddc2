//! The paper's world frame and reference path (docs/formulation.md §8).
//!
//! The robot base sits at [`PAPER_BASE_POSITION`] rotated −90° about z (world x = base y,
//! world y = −base x). The reference moves the joints from [`PAPER_Q_START`] to
//! [`PAPER_Q_END`] along a straight joint-space line with quintic time scaling
//! s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T (zero velocity and acceleration at both ends); the
//! desired end-effector pose is X_d(t) = T_world_base·T_base_tool(q_d(t)), the target twist u
//! is its body twist (X_d⁻¹Ẋ_d) and u̇ its derivative.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};

use crate::error::SimError;
use crate::model::math3::{rot_z, Vec3};
use crate::model::robot::Robot;
use crate::model::se3::{Se3, Vec6};

/// Base position in the paper's world frame (m).
pub const PAPER_BASE_POSITION: Vec3 = [-0.29575, -0.25005, 0.15419];

/// Start configuration of the paper's path.
pub const PAPER_Q_START: [f64; 6] = [0.0; 6];

/// End configuration of the paper's path.
pub const PAPER_Q_END: [f64; 6] = [0.0, 0.0, -FRAC_PI_2, FRAC_PI_6, 0.0, 0.0];

/// Paper's reported end-effector start position (world) (m).
pub const PAPER_EE_START: Vec3 = [-0.4872, 0.5672, 0.1487];

/// Paper's reported end-effector end position (world) (m).
pub const PAPER_EE_END: Vec3 = [-0.4872, 0.256, 0.589];

/// T_world_base of the paper's scene.
pub fn paper_world_base() -> Se3 {
    Se3::new(rot_z(-FRAC_PI_2), PAPER_BASE_POSITION)
}

/// Quintic time scaling over `[0, duration]`, constant outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuinticScaling {
    duration: f64,
}

impl QuinticScaling {
    /// A scaling of the given duration in seconds (finite, > 0).
    pub fn new(duration: f64) -> Result<Self, SimError> {
        if !duration.is_finite() || duration <= 0.0 {
            return Err(SimError::Parameter(format!(
                "path duration must be finite and positive, got {duration}"
            )));
        }
        Ok(Self { duration })
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// (s, ṡ, s̈) at time t; s = 0 before the start and 1 after the end.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let d = self.duration;
        if t.is_nan() || t <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if t >= d {
            return (1.0, 0.0, 0.0);
        }
        let r = t / d;
        let r2 = r * r;
        let r3 = r2 * r;
        let s = r3 * (10.0 - 15.0 * r + 6.0 * r2);
        let sd = 30.0 * r2 * (1.0 - 2.0 * r + r2) / d;
        let sdd = 60.0 * r * (1.0 - 3.0 * r + 2.0 * r2) / (d * d);
        (s, sd, sdd)
    }
}

/// The reference at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// Time (s).
    pub t: f64,
    /// Desired joint position.
    pub q: Vec<f64>,
    /// Desired joint velocity.
    pub qd: Vec<f64>,
    /// Desired joint acceleration.
    pub qdd: Vec<f64>,
    /// X_d: desired tool pose in the world frame.
    pub x_d: Se3,
    /// u: body twist of X_d, `[v; ω]` in the desired tool frame.
    pub twist: Vec6,
    /// u̇: time derivative of u.
    pub twist_dot: Vec6,
}

/// A straight joint-space path with quintic timing, seen in a world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPath {
    q_start: Vec<f64>,
    q_end: Vec<f64>,
    scaling: QuinticScaling,
    world_base: Se3,
}

impl JointPath {
    /// A path between two configurations of `robot` over `duration` seconds.
    pub fn new(
        robot: &Robot,
        q_start: &[f64],
        q_end: &[f64],
        duration: f64,
        world_base: Se3,
    ) -> Result<Self, SimError> {
        robot.check("q_start", q_start)?;
        robot.check("q_end", q_end)?;
        Ok(Self {
            q_start: q_start.to_vec(),
            q_end: q_end.to_vec(),
            scaling: QuinticScaling::new(duration)?,
            world_base,
        })
    }

    /// The paper's path (q = 0 to `[0, 0, −π/2, π/6, 0, 0]`, paper world frame).
    pub fn paper(robot: &Robot, duration: f64) -> Result<Self, SimError> {
        Self::new(
            robot,
            &PAPER_Q_START,
            &PAPER_Q_END,
            duration,
            paper_world_base(),
        )
    }

    /// T_world_base used by this path.
    pub fn world_base(&self) -> Se3 {
        self.world_base
    }

    /// The time scaling.
    pub fn scaling(&self) -> QuinticScaling {
        self.scaling
    }

    /// The reference at time t.
    pub fn at(&self, robot: &Robot, t: f64) -> Result<Reference, SimError> {
        let (s, sd, sdd) = self.scaling.eval(t);
        let delta: Vec<f64> = self
            .q_end
            .iter()
            .zip(&self.q_start)
            .map(|(e, b)| e - b)
            .collect();
        let q: Vec<f64> = self
            .q_start
            .iter()
            .zip(&delta)
            .map(|(b, d)| b + s * d)
            .collect();
        let qd: Vec<f64> = delta.iter().map(|d| sd * d).collect();
        let qdd: Vec<f64> = delta.iter().map(|d| sdd * d).collect();
        let x_d = self.world_base.mul(&robot.forward_kinematics(&q)?);
        let (twist, twist_dot) = robot.tool_twist_and_derivative(&q, &qd, &qdd)?;
        Ok(Reference {
            t,
            q,
            qd,
            qdd,
            x_d,
            twist,
            twist_dot,
        })
    }
}
