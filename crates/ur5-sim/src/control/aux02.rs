//! The paper's baseline controller `aux02`: computed torque (1) with the auxiliary law (2).
//!
//! With E = X⁻¹X_d, C = Ad_E (the paper's C_{X⁻¹X_d}, written for `[v; ω]` twists) and
//! X̃ = log(E), law (2) is
//!   η = Ċu + Cu̇ + Kp X̃ + Ki ∫X̃ dt + Kd (Cu − V_b),   Ċu = −ad_{V_b}(Cu)
//! (d/dt Ad_E = Ad_E ad_u − ad_{V_b} Ad_E and ad_u u = 0), so that V̇_b = η gives the error
//! dynamics ë + Kd ė + Kp e ≈ 0. The joint acceleration realising V̇_b = η is
//! q̈ = J_b⁺(η − J̇_b q̇): the paper's (1) writes M S_b η with S_b = J_b⁻¹ and B_τ = I, which
//! drops the J̇_b q̇ term; it is kept here. τ = M q̈ + h.
//!
//! Singularity: along the paper's path q5 = 0, so joints 4 and 6 are parallel and J_b has
//! rank 5 everywhere on it (joints 2, 3, 4 and 6 are then all parallel: a one-dimensional
//! self-motion). J_b⁺ is therefore the damped least-squares inverse J_bᵀ(J_b J_bᵀ + λ²I)⁻¹,
//! and the joint motion the task does not see follows the reference posture: the term
//! (I − J_b⁺J_b)(Kp (q_d − q) + Kd (q̇_d − q̇)) is added to q̈; without it the arm drifts along the
//! self-motion to another posture with the same tool pose. The reference must carry q_d.

use crate::error::SimError;
use crate::model::linalg::{Cholesky, Matrix};
use crate::model::robot::Robot;
use crate::model::se3::{ad, log, Se3, Vec6};
use crate::simulation::path::Reference;

/// Scalar gains (times the 6×6 identity) of law (2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aux02Gains {
    /// Kp.
    pub kp: f64,
    /// Ki.
    pub ki: f64,
    /// Kd.
    pub kd: f64,
}

/// The paper's gains Kp = 10, Ki = 0, Kd = 18.
pub const PAPER_GAINS: Aux02Gains = Aux02Gains {
    kp: 10.0,
    ki: 0.0,
    kd: 18.0,
};

/// Default damping λ of the least-squares inverse (σ_min of J_b off the singularity ≈ 0.1).
pub const DEFAULT_DLS_DAMPING: f64 = 1e-2;

/// One evaluation of the controller.
#[derive(Clone, Debug, PartialEq)]
pub struct Aux02Output {
    /// Auxiliary input η (desired V̇_b).
    pub eta: Vec6,
    /// Configuration error X̃ = log(X⁻¹X_d).
    pub error: Vec6,
    /// Current body twist V_b.
    pub twist: Vec6,
    /// Commanded joint acceleration.
    pub qdd: Vec<f64>,
    /// Joint torques τ = M q̈ + h for the rigid model.
    pub tau: Vec<f64>,
}

/// The controller with its integral state.
#[derive(Clone, Debug, PartialEq)]
pub struct Aux02 {
    gains: Aux02Gains,
    dls_damping: f64,
    world_base: Se3,
    integral: Vec6,
}

impl Aux02 {
    /// A controller acting in the world frame given by `world_base` (the frame of X_d).
    pub fn new(gains: Aux02Gains, dls_damping: f64, world_base: Se3) -> Result<Self, SimError> {
        let g = [gains.kp, gains.ki, gains.kd, dls_damping];
        if g.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(SimError::Parameter(format!(
                "aux02 gains and damping must be finite and ≥ 0, got {gains:?}, λ = {dls_damping}"
            )));
        }
        Ok(Self {
            gains,
            dls_damping,
            world_base,
            integral: [0.0; 6],
        })
    }

    /// Clears ∫X̃.
    pub fn reset(&mut self) {
        self.integral = [0.0; 6];
    }

    /// Evaluates the law at state (q, q̇) against `reference`; `dt` advances ∫X̃
    /// (rectangle rule, after use).
    pub fn compute(
        &mut self,
        robot: &Robot,
        q: &[f64],
        qd: &[f64],
        reference: &Reference,
        dt: f64,
    ) -> Result<Aux02Output, SimError> {
        if !dt.is_finite() || dt < 0.0 {
            return Err(SimError::Parameter(format!(
                "dt must be finite and ≥ 0, got {dt}"
            )));
        }
        let TaskSpaceError {
            jac,
            vb,
            err,
            cu,
            cdu,
            ccu,
        } = task_space_error(robot, &self.world_base, q, qd, reference)?;
        let g = self.gains;
        let eta: Vec6 = std::array::from_fn(|k| {
            cdu[k] - ccu[k] + g.kp * err[k] + g.ki * self.integral[k] + g.kd * (cu[k] - vb[k])
        });
        let (qdd, tau) = computed_torque(
            robot,
            q,
            qd,
            &eta,
            &jac,
            reference,
            (g.kp, g.kd),
            self.dls_damping,
        )?;
        for (acc, e) in self.integral.iter_mut().zip(&err) {
            *acc += dt * e;
        }
        Ok(Aux02Output {
            eta,
            error: err,
            twist: vb,
            qdd,
            tau,
        })
    }
}

/// The tool's configuration error against a reference and the twists of law (2), with
/// E = X⁻¹X_d and C = Ad_E ([`task_space_error`]).
pub(crate) struct TaskSpaceError {
    /// Body Jacobian J_b(q).
    pub jac: Matrix,
    /// Body twist V_b = J_b q̇.
    pub vb: Vec6,
    /// Configuration error X̃ = log(E).
    pub err: Vec6,
    /// Cu: the reference twist in the tool frame.
    pub cu: Vec6,
    /// Cu̇: the reference twist's derivative in the tool frame.
    pub cdu: Vec6,
    /// ad_{V_b}(Cu), so that Ċu = −ad_{V_b}(Cu).
    pub ccu: Vec6,
}

/// [`TaskSpaceError`] at state (q, q̇) against `reference`, for a tool pose
/// X = `world_base` T_base_tool(q) in the reference's world frame.
pub(crate) fn task_space_error(
    robot: &Robot,
    world_base: &Se3,
    q: &[f64],
    qd: &[f64],
    reference: &Reference,
) -> Result<TaskSpaceError, SimError> {
    let x = world_base.mul(&robot.forward_kinematics(q)?);
    let jac = robot.body_jacobian(q)?;
    let vb: Vec<f64> = jac.mul_vec(qd);
    let vb: Vec6 = std::array::from_fn(|k| vb[k]);
    let e = x.inverse().mul(&reference.x_d);
    let err = log(&e);
    let cu = e.adjoint_twist(&reference.twist);
    let cdu = e.adjoint_twist(&reference.twist_dot);
    let ccu = ad(&vb, &cu);
    Ok(TaskSpaceError {
        jac,
        vb,
        err,
        cu,
        cdu,
        ccu,
    })
}

/// Computed torque (1): the joint acceleration realising V̇_b = η,
/// q̈ = J_b⁺(η − J̇_b q̇) + (I − J_b⁺J_b)(kp (q_d − q) + kd (q̇_d − q̇)), and τ = M q̈ + h.
/// `posture_gains` = (kp, kd) of the self-motion term. Returns (q̈, τ).
#[allow(clippy::too_many_arguments)]
pub fn computed_torque(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    eta: &Vec6,
    jac: &Matrix,
    reference: &Reference,
    posture_gains: (f64, f64),
    dls_damping: f64,
) -> Result<(Vec<f64>, Vec<f64>), SimError> {
    let n = robot.dof();
    let (_, jdot_qd) = robot.tool_twist_and_derivative(q, qd, &vec![0.0; n])?;
    let b: Vec<f64> = (0..6).map(|k| eta[k] - jdot_qd[k]).collect();
    let pinv = DampedInverse::new(jac, dls_damping)?;
    let mut qdd = pinv.apply(&b);
    // Joint motion the task does not see (near-null space of J_b) follows the reference
    // posture.
    let (kp, kd) = posture_gains;
    let w: Vec<f64> = (0..n)
        .map(|i| kp * (reference.q[i] - q[i]) + kd * (reference.qd[i] - qd[i]))
        .collect();
    let seen = pinv.apply(&jac.mul_vec(&w));
    for i in 0..n {
        qdd[i] += w[i] - seen[i];
    }
    let m = robot.mass_matrix(q)?;
    let h = robot.bias(q, qd)?;
    let tau = m.mul_vec(&qdd).iter().zip(&h).map(|(a, b)| a + b).collect();
    Ok((qdd, tau))
}

/// x = Jᵀ(JJᵀ + λ²I)⁻¹ b for a 6×n Jacobian.
struct DampedInverse<'a> {
    jac: &'a Matrix,
    chol: Cholesky,
}

impl<'a> DampedInverse<'a> {
    fn new(jac: &'a Matrix, lambda: f64) -> Result<Self, SimError> {
        let rows = jac.rows();
        let mut a = Matrix::zeros(rows, rows);
        for i in 0..rows {
            for j in 0..rows {
                let s: f64 = jac.row(i).iter().zip(jac.row(j)).map(|(x, y)| x * y).sum();
                a.set(i, j, s + if i == j { lambda * lambda } else { 0.0 });
            }
        }
        let chol = Cholesky::new(&a).map_err(|_| {
            SimError::Parameter("Jacobian is singular and the DLS damping is 0".into())
        })?;
        Ok(Self { jac, chol })
    }

    fn apply(&self, b: &[f64]) -> Vec<f64> {
        let y = self.chol.solve(b);
        (0..self.jac.cols())
            .map(|c| {
                (0..self.jac.rows())
                    .map(|r| self.jac.get(r, c) * y[r])
                    .sum()
            })
            .collect()
    }
}
