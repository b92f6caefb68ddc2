//! `ur5-sim dynamics`: evaluate the model on JSON cases.
//!
//! Input: a JSON array of `{"q":[n],"qd":[n],"qdd":[n]}`, read and answered case by case
//! ([`evaluate_stream`]). Output: a JSON array of
//! `{"M":n×n,"h":[n],"g":[n],"tau":[n],"T_base_tool":4×4,"J_body":6×n}` with
//! τ = M q̈ + h computed by RNEA, M by CRBA, J_body rows `[v; ω]`.

use std::io::Write as _;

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

/// Evaluates one case; a result that overflows (a non-finite entry) is an error naming the
/// entry, so that no `null` reaches the JSON output.
pub fn evaluate_case(robot: &Robot, case: &Case) -> Result<CaseResult, SimError> {
    let m = robot.mass_matrix(&case.q)?;
    let h = robot.bias(&case.q, &case.qd)?;
    let g = robot.gravity_torque(&case.q)?;
    let tau = robot.inverse_dynamics(&case.q, &case.qd, &case.qdd)?;
    let t = robot.forward_kinematics(&case.q)?;
    let j = robot.body_jacobian(&case.q)?;
    let result = CaseResult {
        mass_matrix: m.to_rows(),
        h,
        g,
        tau,
        t_base_tool: t.to_matrix(),
        j_body: j.to_rows(),
    };
    if let Some((entry, value)) = result.first_non_finite() {
        return Err(SimError::Evaluation(format!(
            "result {entry} = {value} is not finite (the input is too large for the model)"
        )));
    }
    Ok(result)
}

impl CaseResult {
    /// The first non-finite entry, as (`name[i][j]`, value).
    fn first_non_finite(&self) -> Option<(String, f64)> {
        let rows = |name: &str, m: &[Vec<f64>]| {
            m.iter().enumerate().find_map(|(i, r)| {
                let (j, x) = r.iter().enumerate().find(|(_, x)| !x.is_finite())?;
                Some((format!("{name}[{i}][{j}]"), *x))
            })
        };
        let vector = |name: &str, v: &[f64]| {
            let (i, x) = v.iter().enumerate().find(|(_, x)| !x.is_finite())?;
            Some((format!("{name}[{i}]"), *x))
        };
        let pose: Vec<Vec<f64>> = self.t_base_tool.iter().map(|r| r.to_vec()).collect();
        rows("M", &self.mass_matrix)
            .or_else(|| vector("h", &self.h))
            .or_else(|| vector("g", &self.g))
            .or_else(|| vector("tau", &self.tau))
            .or_else(|| rows("T_base_tool", &pose))
            .or_else(|| rows("J_body", &self.j_body))
    }
}

fn input_error(e: impl std::fmt::Display) -> SimError {
    SimError::Input(format!(
        "input must be a JSON array of {{\"q\",\"qd\",\"qdd\"}} cases: {e}"
    ))
}

fn write_error(e: std::io::Error) -> SimError {
    SimError::Output(format!("cannot write the output: {e}"))
}

/// Reads a JSON array of cases from `input` and writes the JSON array of results to `output`,
/// one case at a time: memory does not grow with the number of cases. Returns the number of
/// cases. On an error (one line naming the case) the cases before it have been written and the
/// array is left unclosed; every write and the final flush are checked.
pub fn evaluate_stream<R: std::io::Read, W: std::io::Write>(
    robot: &Robot,
    input: R,
    output: W,
) -> Result<usize, SimError> {
    use serde::de::Deserializer as _;
    let mut out = std::io::BufWriter::new(output);
    let mut failure = None;
    let mut de = serde_json::Deserializer::from_reader(std::io::BufReader::new(input));
    let visitor = CaseVisitor {
        robot,
        out: &mut out,
        failure: &mut failure,
    };
    let parsed = de.deserialize_seq(visitor);
    // The visitor stops the parse with a placeholder error when a case fails; report the case.
    if let Some(e) = failure {
        return Err(e);
    }
    let count = parsed.map_err(input_error)?;
    de.end().map_err(input_error)?;
    if count == 0 {
        out.write_all(b"[").map_err(write_error)?;
    }
    out.write_all(b"]\n").map_err(write_error)?;
    out.flush().map_err(write_error)?;
    Ok(count)
}

/// Evaluates and writes each element of the top-level array as it is parsed.
struct CaseVisitor<'a, W: std::io::Write> {
    robot: &'a Robot,
    out: &'a mut W,
    failure: &'a mut Option<SimError>,
}

impl<'de, W: std::io::Write> serde::de::Visitor<'de> for CaseVisitor<'_, W> {
    type Value = usize;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON array of cases")
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<usize, A::Error> {
        let mut count = 0usize;
        loop {
            let case: Case = match seq.next_element() {
                Ok(Some(c)) => c,
                Ok(None) => return Ok(count),
                Err(e) => {
                    *self.failure = Some(input_error(format_args!("case {count}: {e}")));
                    return Err(e);
                }
            };
            let step = evaluate_case(self.robot, &case)
                .map_err(|e| SimError::Input(format!("case {count}: {e}")))
                .and_then(|r| {
                    let sep: &[u8] = if count == 0 { b"[" } else { b"," };
                    self.out.write_all(sep).map_err(write_error)?;
                    serde_json::to_writer(&mut *self.out, &r)
                        .map_err(|e| SimError::Output(format!("cannot write the output: {e}")))?;
                    // A reader of the pipe gets each case when it is computed.
                    self.out.flush().map_err(write_error)
                });
            if let Err(e) = step {
                *self.failure = Some(e);
                return Err(serde::de::Error::custom("case failed"));
            }
            count += 1;
        }
    }
}
