//! Diagnostic controller: the first stage solved on line for the measured θ_k only.
//!
//! It uses the same cost-to-go `J_1` and feasible set `X_1` as the compiled table
//! (from the backward pass of the plant's spec), but instead of one law `u(θ)` whose
//! worst case over Θ bounds a single epigraph `w`, it minimises
//! `‖R(u − u_ref)‖ + J_1(ẑ + B(θ_k) u)` subject to `ẑ + B(θ_k) u ∈ X_1`, `u ∈ U`
//! at the θ_k actually measured (ẑ = A(θ_k) z + f(θ_k)). The difference between
//! this controller and the table isolates what the first stage's worst-case
//! epigraph (with only the ε' vertex penalty to choose among tied laws) costs in
//! closed loop; the difference between it and the whole-run LP is the price of the
//! robust cost-to-go and the horizon.

use crate::dp::CostToGo;
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::spec::Problem;

use super::horizon_lp::{slack_count, LpBuilder};
use super::{affine_successor, dot, KnownThetaOutcome};

/// Input of the θ-aware one-step LP at state `z` and measured `theta`; the
/// outcome's cost is the LP value `‖R(u − u_ref)‖ + J_1(successor)`.
pub(crate) fn theta_aware_input(
    problem: &Problem,
    next: &CostToGo,
    z: &[f64],
    theta: &[f64],
) -> KnownThetaOutcome {
    let (nz, nu) = (problem.nz, problem.nu);
    if next.pieces.is_empty() {
        return KnownThetaOutcome::Failed("J_1 has no affine pieces".into());
    }
    let zhat = affine_successor(problem, z, &vec![0.0; nu], theta);
    // B(θ) column by column: the successor's response to each unit input.
    let cols: Vec<Vec<f64>> = (0..nu)
        .map(|l| {
            let mut e = vec![0.0; nu];
            e[l] = 1.0;
            let with = affine_successor(problem, &vec![0.0; nz], &e, theta);
            let without = affine_successor(problem, &vec![0.0; nz], &vec![0.0; nu], theta);
            with.iter().zip(&without).map(|(a, b)| a - b).collect()
        })
        .collect();
    // Row r·(ẑ + B u) <= rhs as a row in u.
    let in_u = |r: &[f64]| -> Vec<f64> { cols.iter().map(|c| dot(r, c)).collect() };
    let t = nu;
    let n = nu + 1 + slack_count(problem.norm, problem.r.len());
    let mut lp = LpBuilder::new(n);
    lp.c[t] = 1.0;
    for (grad, c0) in &next.pieces {
        let mut row = lp.row();
        row[..nu].copy_from_slice(&in_u(grad));
        row[t] = -1.0;
        lp.a_ub.push(row);
        lp.b_ub.push(-dot(grad, &zhat) - c0);
    }
    for (a, b) in next.feasible.a.iter().zip(&next.feasible.b) {
        let mut row = lp.row();
        row[..nu].copy_from_slice(&in_u(a));
        lp.a_ub.push(row);
        lp.b_ub.push(b - dot(a, &zhat));
    }
    lp.polytope(&problem.input_set.a, &problem.input_set.b, 0);
    let mut next_slack = nu + 1;
    lp.norm_term(problem.norm, &problem.r, 0, &problem.u_ref, &mut next_slack);
    match solve_lp(&lp.c, &lp.a_ub, &lp.b_ub, &lp.a_eq, &lp.b_eq) {
        LpOutcome::Optimal { x, value, .. } => KnownThetaOutcome::Optimal {
            inputs: vec![x[..nu].to_vec()],
            cost: value,
        },
        LpOutcome::Infeasible => KnownThetaOutcome::Infeasible,
        LpOutcome::Unbounded => KnownThetaOutcome::Failed("LP reported unbounded".into()),
        LpOutcome::Failed(msg) => KnownThetaOutcome::Failed(msg),
    }
}
