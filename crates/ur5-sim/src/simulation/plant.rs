//! The paper's plant: the rigid arm with one joint in spring–damper mode.
//!
//! Joint j (joint 1 in the paper) is not torque driven: its torque is
//! τ_j = K (q_j,ref − q_j) − C q̇_j, the other joints take commanded torques.
//! [`CASE_1`] (K, C) = (1e11, 1e8) is practically rigid and extremely stiff: its fast mode
//! is about −C/M_jj ≈ −1e8 s⁻¹, so any explicit integrator at a control rate diverges.
//!
//! Integration (one substep of length h, inputs held): semi-implicit Euler for the arm with
//! the spring–damper taken at the new state,
//!   M(q) (v⁺ − v)/h = τ − h(q, v) + e_j [K (r − q_j⁺) − C v_j⁺],   q⁺ = q + h v⁺,
//! i.e. (M + h(C + hK) e_j e_jᵀ) v⁺ = M v + h (τ − h(q, v) + e_j K (r − q_j)).
//! For the linear spring–damper this is backward Euler, which is L-stable: stable for every
//! K, C ≥ 0 and every step, with the stiff mode damped instead of ringing. The method is
//! first-order accurate; `max_step` bounds the substep for accuracy, not for stability.

use crate::error::SimError;
use crate::model::linalg::Cholesky;
use crate::model::robot::Robot;

/// A call of `duration` seconds (finite and ≥ 0, else an error) split into n equal substeps
/// of at most `max_step` seconds, at least one (at most 10⁹): (n, the substep's length); no
/// substep, (0, 0), for 0 s.
pub(crate) fn substeps(duration: f64, max_step: f64) -> Result<(usize, f64), SimError> {
    if !duration.is_finite() || duration < 0.0 {
        return Err(SimError::Parameter(format!(
            "step duration must be finite and ≥ 0, got {duration}"
        )));
    }
    if duration == 0.0 {
        return Ok((0, 0.0));
    }
    let substeps = (duration / max_step).ceil().max(1.0);
    if substeps > 1e9 {
        return Err(SimError::Parameter(format!(
            "{duration} s in substeps of {max_step} s is too many"
        )));
    }
    let n_sub = substeps as usize;
    Ok((n_sub, duration / n_sub as f64))
}

/// Spring–damper parameters: K in N·m/rad, C in N·m·s/rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringDamper {
    /// Stiffness K.
    pub stiffness: f64,
    /// Damping C.
    pub damping: f64,
}

/// Paper CASE 1: practically rigid.
pub const CASE_1: SpringDamper = SpringDamper {
    stiffness: 1e11,
    damping: 1e8,
};

/// Paper CASE 2: very soft.
pub const CASE_2: SpringDamper = SpringDamper {
    stiffness: 9.025,
    damping: 6.650,
};

/// Arm state.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantState {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
}

/// Inputs held over one control period.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantInput {
    /// Commanded joint torques; the entry of the spring joint is ignored.
    pub tau: Vec<f64>,
    /// Spring reference q_j,ref of the spring joint.
    pub spring_ref: f64,
}

/// The arm with one spring–damper joint.
#[derive(Clone, Debug)]
pub struct FlexiblePlant {
    robot: Robot,
    joint: usize,
    spring: SpringDamper,
    max_step: f64,
    disturbance: f64,
}

impl FlexiblePlant {
    /// `joint` (0-based) runs in spring–damper mode; substeps are at most `max_step` seconds
    /// (use `f64::INFINITY` for one substep per call).
    pub fn new(
        robot: Robot,
        joint: usize,
        spring: SpringDamper,
        max_step: f64,
    ) -> Result<Self, SimError> {
        if joint >= robot.dof() {
            return Err(SimError::Parameter(format!(
                "spring joint {joint} out of range for {} joints",
                robot.dof()
            )));
        }
        let k = spring.stiffness;
        let c = spring.damping;
        if !(k.is_finite() && c.is_finite() && k >= 0.0 && c >= 0.0) {
            return Err(SimError::Parameter(format!(
                "spring stiffness and damping must be finite and ≥ 0, got K = {k}, C = {c}"
            )));
        }
        if max_step.is_nan() || max_step <= 0.0 {
            return Err(SimError::Parameter(format!(
                "max_step must be positive, got {max_step}"
            )));
        }
        Ok(Self {
            robot,
            joint,
            spring,
            max_step,
            disturbance: 0.0,
        })
    }

    /// The same plant with a constant extra torque `torque` [N·m] acting on the spring
    /// joint's link besides the spring–damper (an extra coupling disturbance: the model of
    /// the explicit controllers bounds the coupling torque the moving arm exerts on joint 1,
    /// docs/ur5.md §10). 0 (the default of [`FlexiblePlant::new`]) is the plant without it.
    pub fn with_spring_joint_disturbance(mut self, torque: f64) -> Result<Self, SimError> {
        if !torque.is_finite() {
            return Err(SimError::Parameter(format!(
                "spring-joint disturbance must be finite, got {torque}"
            )));
        }
        self.disturbance = torque;
        Ok(self)
    }

    /// The constant extra torque on the spring joint [N·m].
    pub fn spring_joint_disturbance(&self) -> f64 {
        self.disturbance
    }

    /// The rigid-body model.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Index of the spring joint.
    pub fn spring_joint(&self) -> usize {
        self.joint
    }

    /// Spring–damper parameters.
    pub fn spring(&self) -> SpringDamper {
        self.spring
    }

    /// The arm at rest (q̇ = 0) at configuration `q`, except that the spring joint's link is
    /// turned back by `torsion` from its motor side `spring_ref`: q_j = spring_ref − torsion,
    /// so that the spring is wound by q_j,ref − q_j = `torsion` at t = 0 (for the spring
    /// reference `spring_ref`; its torque is K·torsion, positive `torsion` pulls the link
    /// forward). `torsion` = 0 gives `q` with q_j = `spring_ref`.
    pub fn state_with_torsion(
        &self,
        q: &[f64],
        spring_ref: f64,
        torsion: f64,
    ) -> Result<PlantState, SimError> {
        self.robot.check("q", q)?;
        if !spring_ref.is_finite() {
            return Err(SimError::NonFinite { what: "spring_ref" });
        }
        if !torsion.is_finite() {
            return Err(SimError::Parameter(format!(
                "initial torsion must be finite, got {torsion}"
            )));
        }
        let mut q = q.to_vec();
        q[self.joint] = spring_ref - torsion;
        Ok(PlantState {
            qd: vec![0.0; q.len()],
            q,
        })
    }

    /// Torque the spring–damper exerts at the state.
    pub fn spring_torque(&self, state: &PlantState, spring_ref: f64) -> f64 {
        let j = self.joint;
        self.spring.stiffness * (spring_ref - state.q[j]) - self.spring.damping * state.qd[j]
    }

    /// The spring reference that makes the spring–damper exert `tau` at the current state:
    /// r = q_j + (τ + C q̇_j)/K (the torque is matched at the sample instant only).
    pub fn spring_ref_for_torque(&self, state: &PlantState, tau: f64) -> Result<f64, SimError> {
        let j = self.joint;
        let k = self.spring.stiffness;
        if k <= 0.0 {
            return Err(SimError::Parameter("spring stiffness is 0".into()));
        }
        Ok(state.q[j] + (tau + self.spring.damping * state.qd[j]) / k)
    }

    /// Joint torques acting on the arm: commanded torques with the spring joint's entry
    /// replaced by the spring–damper torque plus the spring-joint disturbance.
    pub fn applied_torques(&self, state: &PlantState, input: &PlantInput) -> Vec<f64> {
        let mut tau = input.tau.clone();
        tau[self.joint] = self.spring_torque(state, input.spring_ref) + self.disturbance;
        tau
    }

    fn check(&self, state: &PlantState, input: &PlantInput) -> Result<(), SimError> {
        self.robot.check("q", &state.q)?;
        self.robot.check("qd", &state.qd)?;
        self.robot.check("tau", &input.tau)?;
        if !input.spring_ref.is_finite() {
            return Err(SimError::NonFinite { what: "spring_ref" });
        }
        Ok(())
    }

    /// Advances the state by `duration` seconds with the input held (zero-order hold).
    pub fn advance(
        &self,
        state: &mut PlantState,
        input: &PlantInput,
        duration: f64,
    ) -> Result<(), SimError> {
        self.check(state, input)?;
        let (n_sub, h) = substeps(duration, self.max_step)?;
        for _ in 0..n_sub {
            self.substep(state, input, h)?;
        }
        Ok(())
    }

    fn substep(&self, state: &mut PlantState, input: &PlantInput, h: f64) -> Result<(), SimError> {
        let j = self.joint;
        let (k, c) = (self.spring.stiffness, self.spring.damping);
        let mut m = self.robot.mass_matrix(&state.q)?;
        let bias = self.robot.bias(&state.q, &state.qd)?;
        let mv = m.mul_vec(&state.qd);
        let mut rhs: Vec<f64> = (0..self.robot.dof())
            .map(|i| {
                let tau = if i == j {
                    self.disturbance
                } else {
                    input.tau[i]
                };
                mv[i] + h * (tau - bias[i])
            })
            .collect();
        rhs[j] += h * k * (input.spring_ref - state.q[j]);
        m.set(j, j, m.get(j, j) + h * (c + h * k));
        let v = Cholesky::new(&m)?.solve(&rhs);
        if v.iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFinite {
                what: "plant state",
            });
        }
        for (qi, vi) in state.q.iter_mut().zip(&v) {
            *qi += h * vi;
        }
        state.qd = v;
        Ok(())
    }

    /// ẋ of the continuous plant (for reference integrators): x = (q, q̇).
    pub fn state_derivative(&self, x: &[f64], input: &PlantInput) -> Result<Vec<f64>, SimError> {
        let n = self.robot.dof();
        if x.len() != 2 * n {
            return Err(SimError::Dimension {
                what: "state (q, qd)",
                got: x.len(),
                expected: 2 * n,
            });
        }
        let state = PlantState {
            q: x[..n].to_vec(),
            qd: x[n..].to_vec(),
        };
        self.check(&state, input)?;
        let tau = self.applied_torques(&state, input);
        self.robot.state_derivative(x, &tau)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The split of a call into substeps: equal substeps no longer than `max_step`, one for
    /// an infinite `max_step`, none for 0 s, and errors for a bad duration or too many.
    #[test]
    fn substeps_split_a_call_into_equal_steps_no_longer_than_max_step() {
        for (duration, max_step, n) in [
            (0.01, 0.001, 10),
            (0.0105, 0.001, 11),
            (0.01, 0.02, 1),
            (3.0, f64::INFINITY, 1),
        ] {
            let (found, h) = substeps(duration, max_step).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(found, n, "{duration} s in steps of {max_step} s");
            assert_eq!(h, duration / n as f64);
            assert!(h <= max_step * (1.0 + 1e-15));
        }
        assert_eq!(substeps(0.0, 0.001).ok(), Some((0, 0.0)));
        for duration in [-1.0, f64::NAN, f64::INFINITY] {
            let e = substeps(duration, 0.001).err().map(|e| e.to_string());
            assert!(
                e.as_deref()
                    .is_some_and(|e| e.contains("step duration must be finite and ≥ 0")),
                "{e:?}"
            );
        }
        let e = substeps(1.0, 1e-10).err().map(|e| e.to_string());
        assert!(
            e.as_deref().is_some_and(|e| e.contains("is too many")),
            "{e:?}"
        );
    }
}
