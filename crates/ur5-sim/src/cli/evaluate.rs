//! `ur5-sim dynamics`: evaluate the model on JSON cases.
//!
//! Input: a JSON array of `{"q":[n],"qd":[n],"qdd":[n]}`. Output: a JSON array of
//! `{"M":n×n,"h":[n],"g":[n],"tau":[n],"T_base_tool":4×4,"J_body":6×n}` with
//! τ = M q̈ + h computed by RNEA, M by CRBA, J_body rows `[v; ω]`.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::model::robot::Robot;

/// One input case.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Joint accelerations.
    pub qdd: Vec<f64>,
}

/// The model evaluated at one case.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    /// Mass matrix (rows).
    #[serde(rename = "M")]
    pub mass_matrix: Vec<Vec<f64>>,
    /// Bias C(q, q̇) q̇ + g(q).
    pub h: Vec<f64>,
    /// Gravity torque.
    pub g: Vec<f64>,
    /// Inverse dynamics torque for (q, q̇, q̈).
    pub tau: Vec<f64>,
    /// Tool pose in the base frame (homogeneous, rows).
    #[serde(rename = "T_base_tool")]
    pub t_base_tool: [[f64; 4]; 4],
    /// Body Jacobian (rows `[v; ω]`).
    #[serde(rename = "J_body")]
    pub j_body: Vec<Vec<f64>>,
}

/// Evaluates one case.
pub fn evaluate_case(robot: &Robot, case: &Case) -> Result<CaseResult, SimError> {
    let m = robot.mass_matrix(&case.q)?;
    let h = robot.bias(&case.q, &case.qd)?;
    let g = robot.gravity_torque(&case.q)?;
    let tau = robot.inverse_dynamics(&case.q, &case.qd, &case.qdd)?;
    let t = robot.forward_kinematics(&case.q)?;
    let j = robot.body_jacobian(&case.q)?;
    Ok(CaseResult {
        mass_matrix: m.to_rows(),
        h,
        g,
        tau,
        t_base_tool: t.to_matrix(),
        j_body: j.to_rows(),
    })
}

/// Parses a JSON array of cases and returns the JSON array of results (one line of errors
/// naming the case on bad input).
pub fn evaluate_json(robot: &Robot, input: &str) -> Result<String, SimError> {
    let cases: Vec<Case> = serde_json::from_str(input).map_err(|e| {
        SimError::Input(format!(
            "input must be a JSON array of {{\"q\",\"qd\",\"qdd\"}} cases: {e}"
        ))
    })?;
    let mut out = Vec::with_capacity(cases.len());
    for (i, c) in cases.iter().enumerate() {
        out.push(evaluate_case(robot, c).map_err(|e| SimError::Input(format!("case {i}: {e}")))?);
    }
    serde_json::to_string(&out).map_err(|e| SimError::Output(format!("cannot encode output: {e}")))
}
