//! One simulated closed-loop run of a table on the plant of its own spec
//! (`mpc-compile simulate`, docs/simulate.md).
//!
//! From `z_0`, at every step k the table is evaluated through `mpc-runtime` at
//! (z_k, θ_k), exactly as firmware would, and the plant of the spec is stepped:
//!
//! ```text
//! z_{k+1} = A(θ_k) z_k + B(θ_k) u_k + E(θ_k) v_k + f(θ_k)
//! ```
//!
//! with the stage cost `‖Q(z_k − z_ref)‖ + ‖R(u_k − u_ref)‖` in the spec's norm. Each step
//! has a [`StepStatus`]: the table's answer, and whether z_k satisfies the state constraints.
//! θ comes from a given sequence, a constant, or a seeded generator; the disturbance v_k is
//! zero, a constant, seeded random within the spec's set V, or its worst vertex for the
//! next state ([`Disturbance::WorstVertex`]).

use mpc_runtime::{EvalError, Table, THETA_TOL};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub(crate) use crate::closed_loop::successor;
use crate::closed_loop::{draw_sequence, norm_of, violation, ThetaDistribution};
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::options::{all_finite, count_in, OptionsError};
use crate::spec::Problem;
use crate::tolerances::VERIFY_VIOLATION;

/// Largest number of simulated steps.
pub const MAX_SIMULATION_STEPS: usize = 100_000;

/// Where θ_k comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum ThetaSource {
    /// The same θ at every step.
    Constant(Vec<f64>),
    /// θ_0, θ_1, … as given (at least `steps` values).
    Sequence(Vec<Vec<f64>>),
    /// Drawn independently per step from a ChaCha8 generator seeded with
    /// [`SimulationOptions::seed`] (stream 0), as `closed-loop` draws them.
    Random(ThetaDistribution),
}

/// The disturbance v_k of the plant.
#[derive(Clone, Debug, PartialEq)]
pub enum Disturbance {
    /// v_k = 0.
    None,
    /// The same v at every step (must lie in V).
    Constant(Vec<f64>),
    /// Drawn per step from a ChaCha8 generator seeded with [`SimulationOptions::seed`]
    /// (stream 1): uniform on V when V is a box (its vertices are the corners of their
    /// bounding box), otherwise a convex combination of V's vertices with weights uniform on
    /// the simplex (a point of V, not uniform over V).
    Random,
    /// The vertex of V that maximises the next stage's state cost
    /// `‖Q(z_{k+1} − z_ref)‖` for the input just applied (first vertex in
    /// `Problem::disturbance_vertices` order on ties): a greedy one-step worst case.
    WorstVertex,
}

/// Settings of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationOptions {
    /// Initial state (nz values).
    pub z0: Vec<f64>,
    /// Steps T (states z_0 … z_T).
    pub steps: usize,
    /// θ_k.
    pub theta: ThetaSource,
    /// v_k.
    pub disturbance: Disturbance,
    /// Seed of the random θ and disturbance.
    pub seed: u64,
    /// Outside every region, apply the least-violated region's law, projected onto the input
    /// set U, instead of ending the run.
    pub fallback: bool,
}

impl SimulationOptions {
    /// Checks the fields that need no problem or table: `z0` finite, `steps` in
    /// `1..=MAX_SIMULATION_STEPS`, a constant θ or disturbance finite (their lengths, θ on the
    /// scheduling set and the disturbance in V are checked against the spec by [`simulate`]).
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "SimulationOptions";
        all_finite(S, "z0", &self.z0)?;
        count_in(S, "steps", self.steps, MAX_SIMULATION_STEPS)?;
        if let ThetaSource::Constant(t) = &self.theta {
            all_finite(S, "theta", t)?;
        }
        if let Disturbance::Constant(v) = &self.disturbance {
            all_finite(S, "disturbance", v)?;
        }
        Ok(())
    }
}

/// What happened at a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StepStatus {
    /// ẑ_k lies in a region of the table; its law was applied; z_k satisfies Z.
    Inside,
    /// ẑ_k lies outside every region; the least-violated region's law, projected onto U,
    /// was applied (only with [`SimulationOptions::fallback`]).
    Fallback,
    /// ẑ_k lies outside every region and no input was applied: the run ends here.
    Outside,
    /// z_k violates the state constraints Z by more than 1e-6 (whatever the table did: the
    /// input of the table or of the fallback was still applied).
    Infeasible,
    /// The state after the last step (nothing applied); `Infeasible` instead when it
    /// violates Z.
    End,
}

impl StepStatus {
    /// The CSV / JSON word.
    pub fn as_str(self) -> &'static str {
        match self {
            StepStatus::Inside => "inside",
            StepStatus::Fallback => "fallback",
            StepStatus::Outside => "outside",
            StepStatus::Infeasible => "infeasible",
            StepStatus::End => "end",
        }
    }
}

/// One row of a run: the state z_k and what was applied at it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Step {
    /// Step index k.
    pub k: usize,
    /// State z_k.
    pub z: Vec<f64>,
    /// Input u_k applied (`None` for `Outside` and for the final state).
    pub u: Option<Vec<f64>>,
    /// θ_k (`None` for the final state).
    pub theta: Option<Vec<f64>>,
    /// Disturbance v_k (`None` for the final state and the `Outside` step; empty when nv = 0).
    pub v: Option<Vec<f64>>,
    /// Stage cost ‖Q(z_k − z_ref)‖ + ‖R(u_k − u_ref)‖ (`None` without an input).
    pub stage_cost: Option<f64>,
    /// Status (see [`StepStatus`]).
    pub status: StepStatus,
    /// Whether the table's answer was a fallback (also when `status` is `Infeasible`).
    pub fallback: bool,
    /// `max(0, max_i (P_z z_k − b_z)_i)`: how far z_k is outside Z (rows of unit length).
    pub state_violation: f64,
    /// The region's `max_i (H_i ẑ − k_i)` of the table's answer (above the region tolerance
    /// for a fallback; the least violation for `Outside`; `None` for the final state).
    pub region_violation: Option<f64>,
}

/// A finished run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Simulation {
    /// Rows k = 0 … T (the last is the final state), or fewer when the run left the table.
    pub steps: Vec<Step>,
    /// Σ of the stage costs of the applied inputs.
    pub total_cost: f64,
    /// Steps with each status (the final state counts under `End` or `Infeasible`).
    pub inside: usize,
    /// See [`Simulation::inside`].
    pub fallback: usize,
    /// See [`Simulation::inside`].
    pub outside: usize,
    /// See [`Simulation::inside`].
    pub infeasible: usize,
    /// Steps whose input came from the fallback (status `Fallback`, or `Infeasible` with a
    /// fallback answer).
    pub fallback_used: usize,
    /// `max(0, max_i (P_T z − b_T)_i)` of the last state reached, against the terminal set.
    pub terminal_violation: f64,
}

impl Simulation {
    /// True when every step was inside the table and every state satisfied Z.
    pub fn clean(&self) -> bool {
        self.fallback_used == 0 && self.outside == 0 && self.infeasible == 0
    }
}

/// Why a run could not be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimulationError {
    /// Options inconsistent with the spec or the table.
    #[error("{0}")]
    Options(String),
    /// θ at a step is unusable (index of the step).
    #[error("θ at step {step}: {error}")]
    Theta {
        /// Step k.
        step: usize,
        /// What is wrong.
        #[source]
        error: ThetaError,
    },
    /// The runtime failed for a reason other than `Outside` (a bug or a damaged table).
    #[error("evaluation failed at step {step}: {error}")]
    Evaluation {
        /// Step k.
        step: usize,
        /// The runtime's error.
        error: EvalError,
    },
    /// Projecting a fallback input onto U failed.
    #[error("step {step}: {error}")]
    Projection {
        /// Step k.
        step: usize,
        /// What failed.
        #[source]
        error: ProjectionError,
    },
}

/// Why [`project_onto_input_set`] gave no point.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProjectionError {
    /// The LP of the nearest point of a non-box U did not end optimal.
    #[error("projecting the fallback input onto the input set failed ({outcome:?})")]
    Lp {
        /// What the LP gave.
        outcome: LpOutcome,
    },
}

/// Why [`check_theta`] refuses a θ.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ThetaError {
    /// Not nθ values.
    #[error("{found} values, the table has nθ = {ntheta}: give {ntheta} numbers")]
    Length {
        /// How many were given.
        found: usize,
        /// The table's nθ.
        ntheta: usize,
    },
    /// A NaN or an infinity.
    #[error("not a finite number")]
    NotFinite,
    /// A negative component or a sum other than 1, beyond the runtime's [`THETA_TOL`].
    #[error(
        "off the unit simplex (smallest component {min}, sum {sum}): give {ntheta} numbers >= 0 that sum to 1 (tolerance {tol:e})",
        tol = THETA_TOL
    )]
    OffSimplex {
        /// The smallest component.
        min: f64,
        /// The sum of the components.
        sum: f64,
        /// The table's nθ.
        ntheta: usize,
    },
    /// On the simplex but in none of the table's scheduling pieces.
    #[error(
        "off the table's scheduling set (distance {distance:e} from the nearest piece): give θ in one of the pieces (`mpc-compile inspect` lists them)"
    )]
    OffSchedulingSet {
        /// The distance to the nearest piece.
        distance: f64,
    },
    /// The runtime refused θ for another reason.
    #[error(transparent)]
    Runtime(EvalError),
}

/// `u` projected onto the input set U of `problem`: for a box U (every row ±e_i) each entry
/// clamped to its bounds (the Euclidean projection); otherwise the point of U nearest to `u`
/// in the ∞-norm (one LP). A `u` in U is returned unchanged.
pub fn project_onto_input_set(problem: &Problem, u: &[f64]) -> Result<Vec<f64>, ProjectionError> {
    let set = &problem.input_set;
    if violation(&set.a, &set.b, u) == 0.0 {
        return Ok(u.to_vec());
    }
    let nu = u.len();
    let mut lower = vec![f64::NEG_INFINITY; nu];
    let mut upper = vec![f64::INFINITY; nu];
    let mut is_box = true;
    for (row, &b) in set.a.iter().zip(&set.b) {
        let nonzero: Vec<usize> = (0..nu).filter(|&i| row[i] != 0.0).collect();
        match nonzero.as_slice() {
            [i] if row[*i] > 0.0 => upper[*i] = upper[*i].min(b / row[*i]),
            [i] => lower[*i] = lower[*i].max(b / row[*i]),
            _ => is_box = false,
        }
    }
    if is_box {
        return Ok(u
            .iter()
            .enumerate()
            .map(|(i, &x)| x.clamp(lower[i], upper[i]))
            .collect());
    }
    // min t  s.t.  w − t ≤ u,  −w − t ≤ −u,  P_u w ≤ b_u   over (w, t).
    let mut c = vec![0.0; nu + 1];
    c[nu] = 1.0;
    let (mut a_ub, mut b_ub) = (Vec::new(), Vec::new());
    for i in 0..nu {
        for sign in [1.0, -1.0] {
            let mut row = vec![0.0; nu + 1];
            row[i] = sign;
            row[nu] = -1.0;
            a_ub.push(row);
            b_ub.push(sign * u[i]);
        }
    }
    for (row, &b) in set.a.iter().zip(&set.b) {
        let mut r = row.clone();
        r.push(0.0);
        a_ub.push(r);
        b_ub.push(b);
    }
    match solve_lp(&c, &a_ub, &b_ub, &[], &[]) {
        LpOutcome::Optimal { mut x, .. } => {
            x.truncate(nu);
            Ok(x)
        }
        outcome => Err(ProjectionError::Lp { outcome }),
    }
}

/// Whether `vertices` are exactly the corners of their bounding box (a box V); the box.
fn as_box(vertices: &[Vec<f64>]) -> Option<(Vec<f64>, Vec<f64>)> {
    let nv = vertices.first()?.len();
    let lo: Vec<f64> = (0..nv)
        .map(|i| vertices.iter().map(|v| v[i]).fold(f64::INFINITY, f64::min))
        .collect();
    let hi: Vec<f64> = (0..nv)
        .map(|i| {
            vertices
                .iter()
                .map(|v| v[i])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let free = (0..nv).filter(|&i| hi[i] > lo[i]).count();
    let corners = vertices
        .iter()
        .all(|v| (0..nv).all(|i| v[i] == lo[i] || v[i] == hi[i]));
    let distinct = {
        let mut s: Vec<&Vec<f64>> = vertices.iter().collect();
        s.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        s.dedup();
        s.len()
    };
    (corners && free < 32 && distinct == 1usize << free).then_some((lo, hi))
}

/// How far `v` is outside V, by the LP `min ‖v − Σ λ_j w_j‖∞` over the simplex of weights
/// λ (0 when v is a convex combination of the vertices w_j); the LP's outcome when it is not
/// optimal.
fn distance_to_hull(vertices: &[Vec<f64>], v: &[f64]) -> Result<f64, LpOutcome> {
    let (m, nv) = (vertices.len(), v.len());
    // variables (λ_1 … λ_m, t): min t s.t. ±(Σ λ_j w_j − v) ≤ t, λ ≥ 0, Σ λ = 1.
    let mut c = vec![0.0; m + 1];
    c[m] = 1.0;
    let (mut a_ub, mut b_ub) = (Vec::new(), Vec::new());
    for i in 0..nv {
        for sign in [1.0, -1.0] {
            let mut row: Vec<f64> = vertices.iter().map(|w| sign * w[i]).collect();
            row.push(-1.0);
            a_ub.push(row);
            b_ub.push(sign * v[i]);
        }
    }
    for j in 0..m {
        let mut row = vec![0.0; m + 1];
        row[j] = -1.0;
        a_ub.push(row);
        b_ub.push(0.0);
    }
    let mut eq = vec![1.0; m + 1];
    eq[m] = 0.0;
    match solve_lp(&c, &a_ub, &b_ub, &[eq], &[1.0]) {
        LpOutcome::Optimal { value, .. } => Ok(value.max(0.0)),
        other => Err(other),
    }
}

/// The θ sequence of a run (checked: lengths, finite, on the simplex within the runtime's
/// [`THETA_TOL`], in the table's scheduling set).
fn theta_sequence(
    problem: &Problem,
    table: &Table<'_>,
    opts: &SimulationOptions,
) -> Result<Vec<Vec<f64>>, SimulationError> {
    let seq = match &opts.theta {
        ThetaSource::Constant(t) => vec![t.clone(); opts.steps],
        ThetaSource::Sequence(s) => {
            if s.len() < opts.steps {
                return Err(SimulationError::Options(format!(
                    "{} θ values given for {} steps: give one θ per step",
                    s.len(),
                    opts.steps
                )));
            }
            s[..opts.steps].to_vec()
        }
        ThetaSource::Random(dist) => {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            let pieces = &problem.scheduling.pieces;
            draw_sequence(problem.ntheta, pieces, opts.steps, *dist, &mut rng)
        }
    };
    for (k, theta) in seq.iter().enumerate() {
        check_theta(table, theta).map_err(|error| SimulationError::Theta { step: k, error })?;
    }
    Ok(seq)
}

/// Why `theta` cannot be evaluated by `table` (`Ok` when it can).
pub fn check_theta(table: &Table<'_>, theta: &[f64]) -> Result<(), ThetaError> {
    let ntheta = table.dims().ntheta;
    if theta.len() != ntheta {
        return Err(ThetaError::Length {
            found: theta.len(),
            ntheta,
        });
    }
    if theta.iter().any(|t| !t.is_finite()) {
        return Err(ThetaError::NotFinite);
    }
    let min = theta.iter().copied().fold(f64::INFINITY, f64::min);
    let sum: f64 = theta.iter().sum();
    if min < -THETA_TOL || (sum - 1.0).abs() > THETA_TOL {
        return Err(ThetaError::OffSimplex { min, sum, ntheta });
    }
    match table.locate_piece(theta) {
        Ok(_) => Ok(()),
        Err(EvalError::ThetaOffSchedulingSet { distance }) => {
            Err(ThetaError::OffSchedulingSet { distance })
        }
        Err(e) => Err(ThetaError::Runtime(e)),
    }
}

fn check_options(
    problem: &Problem,
    table: &Table<'_>,
    opts: &SimulationOptions,
) -> Result<(), SimulationError> {
    let bad = |m: String| Err(SimulationError::Options(m));
    opts.validate()
        .map_err(|e| SimulationError::Options(e.to_string()))?;
    let d = table.dims();
    if (d.nz, d.nu, d.ntheta) != (problem.nz, problem.nu, problem.ntheta) {
        return bad(format!(
            "the table's dimensions (nz, nu, nθ) = ({}, {}, {}) differ from the spec's ({}, {}, {})",
            d.nz, d.nu, d.ntheta, problem.nz, problem.nu, problem.ntheta
        ));
    }
    if opts.z0.len() != problem.nz {
        return bad(format!(
            "z0 has {} values, the spec has nz = {}: give {} numbers",
            opts.z0.len(),
            problem.nz,
            problem.nz
        ));
    }
    if opts.z0.iter().any(|v| !v.is_finite()) {
        return bad("z0 contains NaN or infinity: give finite numbers".into());
    }
    if opts.steps == 0 || opts.steps > MAX_SIMULATION_STEPS {
        return bad(format!(
            "steps must be in 1..={MAX_SIMULATION_STEPS}, found {}",
            opts.steps
        ));
    }
    match &opts.disturbance {
        Disturbance::None => {}
        _ if problem.nv == 0 => return bad(
            "the spec has no disturbance (no system.E, nv = 0): a disturbance cannot be applied"
                .into(),
        ),
        Disturbance::Constant(v) => {
            if v.len() != problem.nv {
                return bad(format!(
                    "the disturbance has {} values, the spec has nv = {}: give {} numbers",
                    v.len(),
                    problem.nv,
                    problem.nv
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return bad("the disturbance contains NaN or infinity".into());
            }
            let dist = distance_to_hull(&problem.disturbance_vertices, v).map_err(|e| {
                SimulationError::Options(format!("checking the disturbance against V: {e:?}"))
            })?;
            if dist > VERIFY_VIOLATION {
                return bad(format!(
                    "the disturbance {v:?} is outside the spec's disturbance set V (∞-distance {dist:e}); give a point of V"
                ));
            }
        }
        Disturbance::Random | Disturbance::WorstVertex => {}
    }
    Ok(())
}

/// Draws or picks v_k.
fn disturbance(
    problem: &Problem,
    opts: &SimulationOptions,
    rng: &mut ChaCha8Rng,
    v_box: &Option<(Vec<f64>, Vec<f64>)>,
    z: &[f64],
    u: &[f64],
    theta: &[f64],
) -> Vec<f64> {
    let vertices = &problem.disturbance_vertices;
    match &opts.disturbance {
        Disturbance::None => vec![0.0; problem.nv],
        Disturbance::Constant(v) => v.clone(),
        Disturbance::Random => match v_box {
            Some((lo, hi)) => lo
                .iter()
                .zip(hi)
                .map(|(&l, &h)| if h > l { rng.random_range(l..=h) } else { l })
                .collect(),
            None => {
                let w = crate::geometry::sample_simplex(vertices.len(), rng);
                crate::geometry::point_of(vertices, &w)
            }
        },
        Disturbance::WorstVertex => {
            let mut best: Option<(f64, &Vec<f64>)> = None;
            for v in vertices {
                let next = successor(problem, z, u, v, theta);
                let cost = norm_of(problem.norm, &problem.q, &next, &problem.z_ref);
                if best.is_none_or(|(c, _)| cost > c) {
                    best = Some((cost, v));
                }
            }
            best.map_or_else(|| vec![0.0; problem.nv], |(_, v)| v.clone())
        }
    }
}

/// Runs the table `table` on the plant of `problem` (the spec the table was built from; the
/// caller checks the spec hash) under `opts`.
pub fn simulate(
    problem: &Problem,
    table: &Table<'_>,
    opts: &SimulationOptions,
) -> Result<Simulation, SimulationError> {
    check_options(problem, table, opts)?;
    let thetas = theta_sequence(problem, table, opts)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    rng.set_stream(1);
    let v_box = as_box(&problem.disturbance_vertices);
    let state = &problem.state_set;
    let mut z = opts.z0.clone();
    let mut steps = Vec::with_capacity(opts.steps + 1);
    let mut total_cost = 0.0;
    let mut ended = false;
    for (k, theta) in thetas.iter().enumerate() {
        let state_violation = violation(&state.a, &state.b, &z);
        let mut u = vec![0.0; problem.nu];
        let answer = if opts.fallback {
            table.evaluate_with_fallback(&z, theta, &mut u)
        } else {
            table.evaluate(&z, theta, &mut u)
        };
        let (fallback, region_violation) = match answer {
            Ok(e) => (e.fallback, e.violation),
            Err(EvalError::Outside { max_violation }) => {
                steps.push(Step {
                    k,
                    z: z.clone(),
                    u: None,
                    theta: Some(theta.clone()),
                    v: None,
                    stage_cost: None,
                    status: StepStatus::Outside,
                    fallback: false,
                    state_violation,
                    region_violation: Some(max_violation),
                });
                ended = true;
                break;
            }
            Err(error) => return Err(SimulationError::Evaluation { step: k, error }),
        };
        if fallback {
            u = project_onto_input_set(problem, &u)
                .map_err(|error| SimulationError::Projection { step: k, error })?;
        }
        let v = disturbance(problem, opts, &mut rng, &v_box, &z, &u, theta);
        let stage_cost = norm_of(problem.norm, &problem.q, &z, &problem.z_ref)
            + norm_of(problem.norm, &problem.r, &u, &problem.u_ref);
        total_cost += stage_cost;
        let status = if state_violation > VERIFY_VIOLATION {
            StepStatus::Infeasible
        } else if fallback {
            StepStatus::Fallback
        } else {
            StepStatus::Inside
        };
        let next = successor(problem, &z, &u, &v, theta);
        steps.push(Step {
            k,
            z: std::mem::replace(&mut z, next),
            u: Some(u),
            theta: Some(theta.clone()),
            v: Some(v),
            stage_cost: Some(stage_cost),
            status,
            fallback,
            state_violation,
            region_violation: Some(region_violation),
        });
        if z.iter().any(|x| !x.is_finite()) {
            return Err(SimulationError::Options(format!(
                "the state overflowed to a non-finite value at step {}",
                k + 1
            )));
        }
    }
    if !ended {
        let state_violation = violation(&state.a, &state.b, &z);
        steps.push(Step {
            k: thetas.len(),
            z: z.clone(),
            u: None,
            theta: None,
            v: None,
            stage_cost: None,
            status: if state_violation > VERIFY_VIOLATION {
                StepStatus::Infeasible
            } else {
                StepStatus::End
            },
            fallback: false,
            state_violation,
            region_violation: None,
        });
    }
    let count = |s: StepStatus| steps.iter().filter(|r| r.status == s).count();
    let terminal = &problem.terminal_set;
    let last = &steps.last().expect("at least one row").z;
    Ok(Simulation {
        total_cost,
        inside: count(StepStatus::Inside),
        fallback: count(StepStatus::Fallback),
        outside: count(StepStatus::Outside),
        infeasible: count(StepStatus::Infeasible),
        fallback_used: steps.iter().filter(|r| r.fallback).count(),
        terminal_violation: violation(&terminal.a, &terminal.b, last),
        steps,
    })
}

/// The CSV of a run: header `k,z1..,u1..,theta1..,v1..,stage_cost,status,state_violation,
/// region_violation` (no `v` columns when nv = 0), one row per [`Step`], numbers in Rust's
/// shortest round-trip form (they read back exactly), empty fields where a row has no value.
pub fn to_csv(problem: &Problem, run: &Simulation) -> String {
    let names = |p: &str, n: usize| -> Vec<String> { (1..=n).map(|i| format!("{p}{i}")).collect() };
    let mut header: Vec<String> = vec!["k".into()];
    header.extend(names("z", problem.nz));
    header.extend(names("u", problem.nu));
    header.extend(names("theta", problem.ntheta));
    header.extend(names("v", problem.nv));
    header.extend(
        [
            "stage_cost",
            "status",
            "state_violation",
            "region_violation",
        ]
        .map(String::from),
    );
    let mut out = header.join(",");
    out.push('\n');
    let nums = |x: &Option<Vec<f64>>, n: usize| -> Vec<String> {
        match x {
            Some(v) => v.iter().map(|a| format!("{a:?}")).collect(),
            None => vec![String::new(); n],
        }
    };
    for s in &run.steps {
        let mut row = vec![s.k.to_string()];
        row.extend(s.z.iter().map(|a| format!("{a:?}")));
        row.extend(nums(&s.u, problem.nu));
        row.extend(nums(&s.theta, problem.ntheta));
        row.extend(nums(&s.v, problem.nv));
        row.push(s.stage_cost.map_or(String::new(), |c| format!("{c:?}")));
        row.push(s.status.as_str().into());
        row.push(format!("{:?}", s.state_violation));
        row.push(
            s.region_violation
                .map_or(String::new(), |c| format!("{c:?}")),
        );
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(extra: &str, input: &str) -> Problem {
        let text = format!(
            r#"
[problem]
name = "p"
norm = "inf"
horizon = 2
polya_degree = 0
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [[[1.0, 1.0], [0.0, 1.0]], [[1.0, 1.0], [0.0, 1.0]]]
B = [[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.5, 0.0]]]
{extra}

[state]
lower = [-10.0, -10.0]
upper = [10.0, 10.0]

[input]
{input}

[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[0.1, 0.0], [0.0, 0.1]]
"#
        );
        Problem::from_toml_str(&text, "p.toml").unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn box_inputs_are_clamped_and_others_projected() {
        let p = problem("", "lower = [-1.0, -2.0]\nupper = [1.0, 2.0]");
        assert_eq!(
            project_onto_input_set(&p, &[-5.44, 0.5]).unwrap(),
            vec![-1.0, 0.5]
        );
        assert_eq!(
            project_onto_input_set(&p, &[3.0, -3.0]).unwrap(),
            vec![1.0, -2.0]
        );
        // Inside: unchanged, bit for bit.
        assert_eq!(
            project_onto_input_set(&p, &[0.1, 0.2]).unwrap(),
            vec![0.1, 0.2]
        );
        // |u1| + |u2| <= 1 (a diamond): the nearest point in the ∞-norm of (2, 0) is (1, 0).
        let d = problem(
            "",
            "A = [[1, 1], [1, -1], [-1, 1], [-1, -1]]\nb = [1.0, 1.0, 1.0, 1.0]",
        );
        let w = project_onto_input_set(&d, &[2.0, 0.0]).unwrap();
        assert!((w[0] - 1.0).abs() < 1e-7 && w[1].abs() < 1e-7, "{w:?}");
        assert!(d.input_set.max_violation(&w) <= 1e-7);
    }

    #[test]
    fn boxes_of_vertices_are_recognised() {
        let corners = vec![
            vec![-1.0, 0.0],
            vec![1.0, 0.0],
            vec![-1.0, 2.0],
            vec![1.0, 2.0],
        ];
        assert_eq!(as_box(&corners), Some((vec![-1.0, 0.0], vec![1.0, 2.0])));
        let triangle = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![0.0, 1.0]];
        assert_eq!(as_box(&triangle), None);
        // A flat box (one coordinate fixed) is a box of 2 corners.
        assert_eq!(
            as_box(&[vec![-1.0, 3.0], vec![1.0, 3.0]]),
            Some((vec![-1.0, 3.0], vec![1.0, 3.0]))
        );
    }

    #[test]
    fn hull_distance() {
        let tri = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![0.0, 1.0]];
        assert!(distance_to_hull(&tri, &[0.25, 0.25]).unwrap() < 1e-8);
        let d = distance_to_hull(&tri, &[1.0, 1.0]).unwrap();
        assert!((d - 0.5).abs() < 1e-7, "{d}");
    }
}
