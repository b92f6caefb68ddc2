//! Finite-horizon LP with a known scheduling sequence (the clairvoyant references).
//!
//! Given z_0 and θ_0 … θ_{H−1}, minimise
//! `Σ_{k<H} ‖Q(z_k − z_ref)‖ + ‖R(u_k − u_ref)‖ (+ ‖P(z_H − z_ref)‖ if asked)`
//! over u_0 … u_{H−1} subject to `z_{k+1} = A(θ_k) z_k + B(θ_k) u_k + f(θ_k)`,
//! `z_k ∈ Z` (1 <= k < H), `z_H ∈ Z_T`, `u_k ∈ U`: the same constraint structure as
//! the dynamic program of docs/formulation.md §2 (`X_N = Z_T`), but with θ known in advance, so
//! it is a plain LP. Norms are written in epigraph form.
//!
//! Decision vector: `[u_0 … u_{H−1} | z_1 … z_H | epigraph slacks]`. States are kept
//! as variables (equality rows) rather than eliminated: the rows stay well scaled
//! for long horizons.

use crate::lp::reference::{solve_lp, LpOutcome};
use crate::spec::{Norm, Problem};

use super::{affine_successor, dot, norm_of};

/// Result of [`solve_known_theta`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum KnownThetaOutcome {
    /// Optimal inputs `u_0 … u_{H−1}` and the optimal cost, including the constant
    /// term `‖Q(z_0 − z_ref)‖`.
    Optimal {
        /// One input vector per step.
        inputs: Vec<Vec<f64>>,
        /// Optimal value of the cost above.
        cost: f64,
    },
    /// No input sequence satisfies the constraints.
    Infeasible,
    /// The reference solver gave no verdict (or reported unboundedness, which the
    /// epigraph form with bounded U cannot have).
    Failed(String),
}

/// Dense LP under construction (shared with the θ-aware diagnostic controller).
pub(super) struct LpBuilder {
    pub(super) n: usize,
    pub(super) c: Vec<f64>,
    pub(super) a_ub: Vec<Vec<f64>>,
    pub(super) b_ub: Vec<f64>,
    pub(super) a_eq: Vec<Vec<f64>>,
    pub(super) b_eq: Vec<f64>,
}

impl LpBuilder {
    /// An LP in `n` variables with zero cost and no rows.
    pub(super) fn new(n: usize) -> LpBuilder {
        LpBuilder {
            n,
            c: vec![0.0; n],
            a_ub: Vec::new(),
            b_ub: Vec::new(),
            a_eq: Vec::new(),
            b_eq: Vec::new(),
        }
    }

    pub(super) fn row(&self) -> Vec<f64> {
        vec![0.0; self.n]
    }

    /// `‖M(x − x_ref)‖ <= slack(s)` for the variable block `x` at `offset`, with
    /// new slack variables (one for ∞-norm, one per row for 1-norm) of cost 1.
    pub(super) fn norm_term(
        &mut self,
        norm: Norm,
        m: &[Vec<f64>],
        offset: usize,
        x_ref: &[f64],
        next_slack: &mut usize,
    ) {
        let slacks: Vec<usize> = match norm {
            Norm::Inf => vec![*next_slack],
            Norm::One => (*next_slack..*next_slack + m.len()).collect(),
        };
        *next_slack += slacks.len();
        for &s in &slacks {
            self.c[s] = 1.0;
            // t >= 0 keeps the LP bounded even when M has only zero rows.
            let mut r = self.row();
            r[s] = -1.0;
            self.a_ub.push(r);
            self.b_ub.push(0.0);
        }
        for (i, mi) in m.iter().enumerate() {
            let s = match norm {
                Norm::Inf => slacks[0],
                Norm::One => slacks[i],
            };
            let shift = dot(mi, x_ref);
            for sign in [1.0, -1.0] {
                let mut r = self.row();
                for (j, v) in mi.iter().enumerate() {
                    r[offset + j] = sign * v;
                }
                r[s] = -1.0;
                self.a_ub.push(r);
                self.b_ub.push(sign * shift);
            }
        }
    }

    /// `rows · x <= rhs` for the block at `offset`.
    pub(super) fn polytope(&mut self, a: &[Vec<f64>], b: &[f64], offset: usize) {
        for (ai, &bi) in a.iter().zip(b) {
            let mut r = self.row();
            for (j, v) in ai.iter().enumerate() {
                r[offset + j] = *v;
            }
            self.a_ub.push(r);
            self.b_ub.push(bi);
        }
    }
}

pub(super) fn slack_count(norm: Norm, rows: usize) -> usize {
    match norm {
        Norm::Inf => 1,
        Norm::One => rows,
    }
}

/// Solve the known-θ LP over `thetas.len()` steps from `z0`; with `terminal_cost`
/// the cost includes `‖P(z_H − z_ref)‖`.
pub(crate) fn solve_known_theta(
    problem: &Problem,
    z0: &[f64],
    thetas: &[Vec<f64>],
    terminal_cost: bool,
) -> KnownThetaOutcome {
    let (nz, nu, h) = (problem.nz, problem.nu, thetas.len());
    if h == 0 {
        return KnownThetaOutcome::Failed("empty horizon".into());
    }
    let u_off = |k: usize| k * nu;
    // z_k for k >= 1.
    let z_off = |k: usize| h * nu + (k - 1) * nz;
    let norm = problem.norm;
    let n_slack = h * slack_count(norm, problem.r.len())
        + (h - 1) * slack_count(norm, problem.q.len())
        + if terminal_cost {
            slack_count(norm, problem.p.len())
        } else {
            0
        };
    let n = h * nu + h * nz + n_slack;
    let mut lp = LpBuilder::new(n);
    let mut next_slack = h * nu + h * nz;
    for (k, theta) in thetas.iter().enumerate() {
        // z_{k+1} − A(θ_k) z_k − B(θ_k) u_k = f(θ_k) (+ A(θ_k) z_0 when k = 0).
        let zero_u = vec![0.0; nu];
        let known = if k == 0 {
            affine_successor(problem, z0, &zero_u, theta)
        } else {
            affine_successor(problem, &vec![0.0; nz], &zero_u, theta)
        };
        for (i, &rhs) in known.iter().enumerate() {
            let mut r = lp.row();
            r[z_off(k + 1) + i] = 1.0;
            for (j, &t) in theta.iter().enumerate() {
                if k > 0 {
                    for (l, v) in problem.a[j][i].iter().enumerate() {
                        r[z_off(k) + l] -= t * v;
                    }
                }
                for (l, v) in problem.b[j][i].iter().enumerate() {
                    r[u_off(k) + l] -= t * v;
                }
            }
            lp.a_eq.push(r);
            lp.b_eq.push(rhs);
        }
        lp.polytope(&problem.input_set.a, &problem.input_set.b, u_off(k));
        lp.norm_term(norm, &problem.r, u_off(k), &problem.u_ref, &mut next_slack);
        if k + 1 < h {
            lp.polytope(&problem.state_set.a, &problem.state_set.b, z_off(k + 1));
            lp.norm_term(
                norm,
                &problem.q,
                z_off(k + 1),
                &problem.z_ref,
                &mut next_slack,
            );
        }
    }
    lp.polytope(&problem.terminal_set.a, &problem.terminal_set.b, z_off(h));
    if terminal_cost {
        lp.norm_term(norm, &problem.p, z_off(h), &problem.z_ref, &mut next_slack);
    }
    debug_assert_eq!(next_slack, n);
    let constant = norm_of(norm, &problem.q, z0, &problem.z_ref);
    match solve_lp(&lp.c, &lp.a_ub, &lp.b_ub, &lp.a_eq, &lp.b_eq) {
        LpOutcome::Optimal { x, value, .. } => KnownThetaOutcome::Optimal {
            inputs: (0..h)
                .map(|k| x[u_off(k)..u_off(k) + nu].to_vec())
                .collect(),
            cost: value + constant,
        },
        LpOutcome::Infeasible => KnownThetaOutcome::Infeasible,
        LpOutcome::Unbounded => KnownThetaOutcome::Failed("LP reported unbounded".into()),
        LpOutcome::Failed(msg) => KnownThetaOutcome::Failed(msg),
    }
}
