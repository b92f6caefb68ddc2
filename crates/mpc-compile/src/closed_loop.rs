//! Closed-loop study (docs/formulation.md §9, reference problem): explicit tables, evaluated
//! through `mpc-runtime` exactly as firmware would, against controllers that know
//! the future scheduling sequence.
//!
//! For every initial state of a grid over the bounding box of Z and every seeded
//! scheduling sequence θ_0, θ_1, … (i.i.d. on the simplex), the plant
//! `z_{k+1} = A(θ_k) z_k + B(θ_k) u_k + f(θ_k)` of the spec is run for `steps`
//! steps under each controller, with cost `J = Σ_{k<T} ‖Q(z_k − z_ref)‖ + ‖R(u_k − u_ref)‖`.
//! References:
//! * the whole-run LP ([`solve_known_theta`] over all T steps, no terminal cost,
//!   `z_T ∈ Z_T`): the truly optimal cost with the sequence known; every
//!   constraint-satisfying closed loop costs at least this much, which the study checks;
//! * a clairvoyant receding-horizon MPC (horizon N of the spec, θ known over the
//!   horizon, terminal cost P and terminal set Z_T), run as one more controller;
//! * optionally, the θ-aware diagnostic controller of [`theta_aware_input`].
//!
//! Everything is deterministic: sequences are drawn in grid order from a seeded
//! ChaCha8 generator ([`draw_all_sequences`]), and the per-state work (parallel)
//! is collected in grid order.

mod horizon_lp;
mod report;
mod stats;
mod theta_aware;

use crate::dense::dot;
use std::collections::BTreeMap;

use mpc_runtime::{EvalError, Table};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::dp::{backward_pass, CompileError, CompileOptions, CostToGo, Silent};
use crate::geometry::sample_simplex;
use crate::options::{at_least_one, count_in, OptionsError};
use crate::spec::{Norm, Problem};
use crate::tolerances::VERIFY_VIOLATION;
use crate::tolerances::{CLOSED_LOOP_LOWER_BOUND, CLOSED_LOOP_ZERO_COST};

pub(crate) use horizon_lp::{solve_known_theta, KnownThetaOutcome};
pub use report::{ControllerSummary, DroppedState, RunOutcome, RunRecord, StudyReport};
pub(crate) use stats::ratio_of_means_percent;
pub use stats::GapStats;
pub(crate) use theta_aware::theta_aware_input;

/// Label of the clairvoyant receding-horizon MPC in reports (reserved: no table
/// may use it).
pub const CLAIRVOYANT_MPC_LABEL: &str = "clairvoyant-mpc";
/// Label of the θ-aware diagnostic controller (reserved).
pub const THETA_AWARE_LABEL: &str = "theta-aware-dp";
/// Largest number of grid points accepted.
pub const MAX_INITIAL_STATES: usize = 100_000;
/// Largest number of closed-loop steps accepted.
pub const MAX_STEPS: usize = 10_000;

/// Distribution of each θ_k (drawn independently over k).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ThetaDistribution {
    /// Uniform on the unit simplex.
    Simplex,
    /// A vertex e_j of the simplex, j uniform (switching between vertex systems).
    Vertices,
    /// On the spec's scheduling set: a piece uniformly, then θ uniformly in it (the same
    /// as `Simplex` without `[scheduling]`).
    Pieces,
}

/// Settings of a study.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyOptions {
    /// Points per coordinate of the initial-state grid (grid^nz points).
    pub grid: usize,
    /// Closed-loop steps T.
    pub steps: usize,
    /// Scheduling sequences per initial state.
    pub sequences: usize,
    /// Seed of the ChaCha8 stream of θ.
    pub seed: u64,
    /// Distribution of θ_k.
    pub theta: ThetaDistribution,
    /// Also run the θ-aware diagnostic controller (needs the backward pass of the
    /// plant's spec).
    pub theta_aware: bool,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            grid: 9,
            steps: 30,
            sequences: 5,
            seed: 1,
            theta: ThetaDistribution::Simplex,
            theta_aware: false,
        }
    }
}

impl StudyOptions {
    /// Checks the fields that need no problem: `grid` and `sequences` at least 1, `steps` in
    /// `1..=MAX_STEPS` (the number of initial states, grid^nz, is checked against the
    /// problem by [`run_study`]).
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "StudyOptions";
        at_least_one(S, "grid", self.grid as u64)?;
        at_least_one(S, "sequences", self.sequences as u64)?;
        count_in(S, "steps", self.steps, MAX_STEPS)
    }
}

/// A table under test and the label it is reported under.
#[derive(Clone, Copy, Debug)]
pub struct LabelledTable<'a> {
    /// Report label (unique, not [`CLAIRVOYANT_MPC_LABEL`]).
    pub label: &'a str,
    /// Table bytes as stored.
    pub bytes: &'a [u8],
}

/// Why a study could not be run.
#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    /// Options out of range or labels not unique.
    #[error("bad options: {0}")]
    Options(String),
    /// The problem is outside what the study simulates.
    #[error("unsupported problem: {0}")]
    Unsupported(String),
    /// A table does not parse or does not fit the plant's dimensions.
    #[error("table {label}: {message}")]
    Table {
        /// Label of the table.
        label: String,
        /// What is wrong.
        message: String,
    },
    /// The backward pass for the θ-aware controller failed.
    #[error("backward pass of the plant's spec: {0}")]
    Compile(#[from] CompileError),
    /// A table evaluation failed for a reason other than `Outside`.
    #[error("table {label}: evaluation failed at step {step}: {error}")]
    Evaluation {
        /// Label of the table.
        label: String,
        /// Closed-loop step.
        step: usize,
        /// The runtime's error.
        error: EvalError,
    },
}

/// `‖M(x − x_ref)‖` in the spec's norm.
pub(crate) fn norm_of(norm: Norm, m: &[Vec<f64>], x: &[f64], x_ref: &[f64]) -> f64 {
    let d: Vec<f64> = x.iter().zip(x_ref).map(|(a, b)| a - b).collect();
    let terms = m.iter().map(|row| dot(row, &d).abs());
    match norm {
        Norm::One => terms.sum(),
        Norm::Inf => terms.fold(0.0, f64::max),
    }
}

/// `Σ_j θ_j (A_j z + B_j u + E_j v + f_j)`: the spec's model (`v` empty: no disturbance).
pub(crate) fn successor(
    problem: &Problem,
    z: &[f64],
    u: &[f64],
    v: &[f64],
    theta: &[f64],
) -> Vec<f64> {
    let mut out = vec![0.0; problem.nz];
    for (j, &t) in theta.iter().enumerate() {
        for (i, o) in out.iter_mut().enumerate() {
            let e = if v.is_empty() {
                0.0
            } else {
                dot(&problem.e[j][i], v)
            };
            *o += t * (dot(&problem.a[j][i], z) + dot(&problem.b[j][i], u) + e + problem.f[j][i]);
        }
    }
    out
}

/// `Σ_j θ_j (A_j z + B_j u + f_j)`.
pub(crate) fn affine_successor(problem: &Problem, z: &[f64], u: &[f64], theta: &[f64]) -> Vec<f64> {
    successor(problem, z, u, &[], theta)
}

/// `max(0, max_i a_i·x − b_i)`.
pub(crate) fn violation(a: &[Vec<f64>], b: &[f64], x: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(r, bi)| dot(r, x) - bi)
        .fold(0.0, f64::max)
}

/// Closed-loop cost of a trajectory: `Σ_{k<T} ‖Q(z_k − z_ref)‖ + ‖R(u_k − u_ref)‖`
/// with `states[k] = z_k`, `inputs[k] = u_k`.
pub fn closed_loop_cost(problem: &Problem, states: &[Vec<f64>], inputs: &[Vec<f64>]) -> f64 {
    states
        .iter()
        .zip(inputs)
        .map(|(z, u)| {
            norm_of(problem.norm, &problem.q, z, &problem.z_ref)
                + norm_of(problem.norm, &problem.r, u, &problem.u_ref)
        })
        .sum()
}

/// Grid with `grid` points per coordinate from `lower` to `upper` (both included;
/// the midpoint for `grid = 1`), in row-major order (last coordinate fastest).
pub(crate) fn grid_points(lower: &[f64], upper: &[f64], grid: usize) -> Vec<Vec<f64>> {
    let coord = |i: usize, k: usize| {
        if grid == 1 {
            0.5 * (lower[i] + upper[i])
        } else {
            lower[i] + (upper[i] - lower[i]) * k as f64 / (grid - 1) as f64
        }
    };
    let n = lower.len();
    let total = grid.checked_pow(n as u32).unwrap_or(usize::MAX);
    (0..total)
        .map(|mut idx| {
            let mut p = vec![0.0; n];
            for i in (0..n).rev() {
                p[i] = coord(i, idx % grid);
                idx /= grid;
            }
            p
        })
        .collect()
}

/// `len` values of θ drawn from `dist`; `pieces` is the scheduling set (vertices of each
/// piece), used by [`ThetaDistribution::Pieces`].
pub fn draw_sequence(
    ntheta: usize,
    pieces: &[Vec<Vec<f64>>],
    len: usize,
    dist: ThetaDistribution,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    (0..len)
        .map(|_| match dist {
            ThetaDistribution::Simplex => sample_simplex(ntheta, rng),
            ThetaDistribution::Pieces => {
                let piece = &pieces[rng.random_range(0..pieces.len())];
                let lambda = sample_simplex(piece.len(), rng);
                crate::geometry::point_of(piece, &lambda)
            }
            ThetaDistribution::Vertices => {
                let mut e = vec![0.0; ntheta];
                e[rng.random_range(0..ntheta)] = 1.0;
                e
            }
        })
        .collect()
}

/// The scheduling sequences of a study: for each of `points` grid points (dropped
/// or not, so that a point's sequences do not depend on which others are kept),
/// `sequences` runs of `steps + N − 1` values. θ_0 … θ_{T−1} come from ChaCha8
/// stream 0 of the seed and the look-ahead tail θ_T … θ_{T+N−2} (seen only by the
/// clairvoyant MPC) from stream 1, so the closed-loop sequence does not depend on N.
pub(crate) fn draw_all_sequences(
    problem: &Problem,
    options: &StudyOptions,
    points: usize,
) -> Vec<Vec<Vec<Vec<f64>>>> {
    let mut main = ChaCha8Rng::seed_from_u64(options.seed);
    let mut tail = ChaCha8Rng::seed_from_u64(options.seed);
    tail.set_stream(1);
    let (nt, dist) = (problem.ntheta, options.theta);
    let pieces = &problem.scheduling.pieces;
    (0..points)
        .map(|_| {
            (0..options.sequences)
                .map(|_| {
                    let mut seq = draw_sequence(nt, pieces, options.steps, dist, &mut main);
                    seq.extend(draw_sequence(
                        nt,
                        pieces,
                        problem.horizon - 1,
                        dist,
                        &mut tail,
                    ));
                    seq
                })
                .collect()
        })
        .collect()
}

/// A controller of the study (a handful per study: variant sizes do not matter).
#[allow(clippy::large_enum_variant)]
enum Policy<'a> {
    Table { label: &'a str, table: Table<'a> },
    ClairvoyantMpc,
    ThetaAware(CostToGo),
}

/// Run one controller from `z0` for `steps` steps along `thetas` (which holds
/// at least `steps + N − 1` values: the clairvoyant MPC looks N steps ahead).
fn simulate(
    problem: &Problem,
    policy: &Policy<'_>,
    z0: &[f64],
    thetas: &[Vec<f64>],
    steps: usize,
) -> Result<RunOutcome, ClosedLoopError> {
    let mut z = z0.to_vec();
    let mut states = vec![z.clone()];
    let mut cost = 0.0;
    let mut max_violation: f64 = 0.0;
    for (k, theta) in thetas.iter().take(steps).enumerate() {
        let u = match policy {
            Policy::Table { label, table } => {
                let mut u = vec![0.0; problem.nu];
                match table.evaluate(&z, theta, &mut u) {
                    Ok(_) => u,
                    Err(EvalError::Outside { .. }) => return Ok(RunOutcome::Outside { step: k }),
                    Err(error) => {
                        return Err(ClosedLoopError::Evaluation {
                            label: label.to_string(),
                            step: k,
                            error,
                        })
                    }
                }
            }
            Policy::ClairvoyantMpc => {
                let window = &thetas[k..k + problem.horizon];
                match solve_known_theta(problem, &z, window, true) {
                    KnownThetaOutcome::Optimal { mut inputs, .. } => inputs.swap_remove(0),
                    KnownThetaOutcome::Infeasible => return Ok(RunOutcome::Infeasible { step: k }),
                    KnownThetaOutcome::Failed(message) => {
                        return Ok(RunOutcome::SolverFailed { step: k, message })
                    }
                }
            }
            Policy::ThetaAware(next) => match theta_aware_input(problem, next, &z, theta) {
                KnownThetaOutcome::Optimal { mut inputs, .. } => inputs.swap_remove(0),
                KnownThetaOutcome::Infeasible => return Ok(RunOutcome::Infeasible { step: k }),
                KnownThetaOutcome::Failed(message) => {
                    return Ok(RunOutcome::SolverFailed { step: k, message })
                }
            },
        };
        let input_set = &problem.input_set;
        max_violation = max_violation.max(violation(&input_set.a, &input_set.b, &u));
        cost += norm_of(problem.norm, &problem.q, &z, &problem.z_ref)
            + norm_of(problem.norm, &problem.r, &u, &problem.u_ref);
        z = affine_successor(problem, &z, &u, theta);
        states.push(z.clone());
        let state_set = &problem.state_set;
        max_violation = max_violation.max(violation(&state_set.a, &state_set.b, &z));
    }
    let terminal = &problem.terminal_set;
    Ok(RunOutcome::Completed {
        cost,
        max_violation,
        terminal_violation: violation(&terminal.a, &terminal.b, &z),
        states,
    })
}

/// Work and result for one grid point.
enum PointResult {
    Kept(Vec<RunRecord>),
    Dropped(DroppedState),
}

fn process_point(
    problem: &Problem,
    policies: &[Policy<'_>],
    options: &StudyOptions,
    grid_index: usize,
    z0: &[f64],
    sequences: &[Vec<Vec<f64>>],
) -> Result<PointResult, ClosedLoopError> {
    let mut reasons = Vec::new();
    let state_set = &problem.state_set;
    if violation(&state_set.a, &state_set.b, z0) > VERIFY_VIOLATION {
        reasons.push("outside Z".to_string());
    } else {
        for policy in policies {
            if let Policy::Table { label, table } = policy {
                let mut u = vec![0.0; problem.nu];
                for seq in sequences {
                    match table.evaluate(z0, &seq[0], &mut u) {
                        Ok(_) => {}
                        Err(EvalError::Outside { .. }) => {
                            reasons.push(format!("table {label}: outside at k=0"));
                            break;
                        }
                        Err(error) => {
                            return Err(ClosedLoopError::Evaluation {
                                label: label.to_string(),
                                step: 0,
                                error,
                            })
                        }
                    }
                }
            }
        }
    }
    let mut optimal = Vec::with_capacity(sequences.len());
    if reasons.is_empty() {
        for seq in sequences {
            match solve_known_theta(problem, z0, &seq[..options.steps], false) {
                KnownThetaOutcome::Optimal { cost, .. } => optimal.push(cost),
                KnownThetaOutcome::Infeasible => {
                    reasons.push("whole-run LP infeasible".into());
                    break;
                }
                KnownThetaOutcome::Failed(_) => {
                    reasons.push("whole-run LP solver failure".into());
                    break;
                }
            }
        }
    }
    if !reasons.is_empty() {
        return Ok(PointResult::Dropped(DroppedState {
            grid_index,
            z0: z0.to_vec(),
            reasons,
        }));
    }
    let mut records = Vec::with_capacity(sequences.len());
    for (s, (seq, optimal_cost)) in sequences.iter().zip(optimal).enumerate() {
        let outcomes = policies
            .iter()
            .map(|p| simulate(problem, p, z0, seq, options.steps))
            .collect::<Result<Vec<_>, _>>()?;
        records.push(RunRecord {
            grid_index,
            z0: z0.to_vec(),
            sequence: s,
            optimal_cost,
            outcomes,
        });
    }
    Ok(PointResult::Kept(records))
}

fn check_options(
    problem: &Problem,
    tables: &[LabelledTable<'_>],
    options: &StudyOptions,
) -> Result<(), ClosedLoopError> {
    let bad = |m: String| Err(ClosedLoopError::Options(m));
    options
        .validate()
        .map_err(|e| ClosedLoopError::Options(e.to_string()))?;
    let points = u32::try_from(problem.nz)
        .ok()
        .and_then(|nz| options.grid.checked_pow(nz));
    if points.is_none_or(|p| p > MAX_INITIAL_STATES) {
        return bad(format!(
            "grid^nz = {}^{} exceeds {MAX_INITIAL_STATES} initial states",
            options.grid, problem.nz
        ));
    }
    let mut seen = std::collections::BTreeSet::new();
    for t in tables {
        let reserved = [CLAIRVOYANT_MPC_LABEL, THETA_AWARE_LABEL].contains(&t.label);
        if t.label.is_empty() || reserved || !seen.insert(t.label) {
            return bad(format!(
                "table label {:?} is empty, reserved or repeated",
                t.label
            ));
        }
    }
    if problem.nv > 0 {
        return Err(ClosedLoopError::Unsupported(
            "the closed-loop study simulates problems without disturbance (nv = 0)".into(),
        ));
    }
    Ok(())
}

/// Parse a table and compare it with the plant.
fn table_policy<'a>(
    problem: &Problem,
    t: &LabelledTable<'a>,
) -> Result<(Policy<'a>, ControllerSummary), ClosedLoopError> {
    let err = |message: String| ClosedLoopError::Table {
        label: t.label.to_string(),
        message,
    };
    let table = Table::parse(t.bytes).map_err(|e| err(e.to_string()))?;
    let d = table.dims();
    if (d.nz, d.nu, d.ntheta) != (problem.nz, problem.nu, problem.ntheta) {
        return Err(err(format!(
            "dimensions (nz, nu, nθ) = ({}, {}, {}) differ from the plant's ({}, {}, {})",
            d.nz, d.nu, d.ntheta, problem.nz, problem.nu, problem.ntheta
        )));
    }
    let same = |view: Option<mpc_runtime::F64View<'_>>, want: Vec<f64>| {
        view.is_some_and(|v| v.iter().eq(want.iter().copied()))
    };
    let model_matches = (0..problem.ntheta).all(|j| {
        same(table.a_vertex(j), problem.a[j].concat())
            && same(table.f_vertex(j), problem.f[j].clone())
    });
    let mut summary = empty_summary(t.label, "table");
    summary.input_degree = Some(d.degree);
    summary.regions = Some(d.regions);
    summary.spec_hash_matches_plant = Some(table.spec_hash() == problem.canonical_hash());
    summary.model_matches_plant = Some(model_matches);
    Ok((
        Policy::Table {
            label: t.label,
            table,
        },
        summary,
    ))
}

fn empty_summary(label: &str, kind: &str) -> ControllerSummary {
    ControllerSummary {
        label: label.to_string(),
        kind: kind.to_string(),
        input_degree: None,
        regions: None,
        spec_hash_matches_plant: None,
        model_matches_plant: None,
        completed_runs: 0,
        outside_runs: 0,
        infeasible_runs: 0,
        solver_failed_runs: 0,
        zero_cost_runs: 0,
        mean_cost: None,
        gap_percent: GapStats::default(),
        ratio_of_means_percent: None,
        gap_percent_common_runs: GapStats::default(),
        gap_vs_clairvoyant_mpc_percent: None,
        violation_runs: 0,
        max_violation: 0.0,
        terminal_misses: 0,
        lower_bound_violations: 0,
    }
}

fn gap_percent(cost: f64, reference: f64) -> Option<f64> {
    (reference > CLOSED_LOOP_ZERO_COST).then(|| (cost - reference) / reference * 100.0)
}

/// Fill the statistics of controller `c` from the runs.
fn summarise(summary: &mut ControllerSummary, c: usize, mpc: usize, runs: &[RunRecord]) {
    let (mut costs, mut opt_costs, mut gaps, mut common, mut vs_mpc) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for run in runs {
        let j_opt = run.optimal_cost;
        match &run.outcomes[c] {
            RunOutcome::Completed {
                cost,
                max_violation,
                terminal_violation,
                ..
            } => {
                summary.completed_runs += 1;
                costs.push(*cost);
                opt_costs.push(j_opt);
                match gap_percent(*cost, j_opt) {
                    Some(g) => gaps.push(g),
                    None => summary.zero_cost_runs += 1,
                }
                if run.outcomes.iter().all(|o| o.cost().is_some()) {
                    common.extend(gap_percent(*cost, j_opt));
                }
                if c != mpc {
                    if let Some(j_mpc) = run.outcomes[mpc].cost() {
                        vs_mpc.extend(gap_percent(*cost, j_mpc));
                    }
                }
                if *max_violation > VERIFY_VIOLATION {
                    summary.violation_runs += 1;
                }
                summary.max_violation = summary.max_violation.max(*max_violation);
                if *terminal_violation > VERIFY_VIOLATION {
                    summary.terminal_misses += 1;
                }
                if *cost < j_opt - CLOSED_LOOP_LOWER_BOUND * (1.0 + j_opt) {
                    summary.lower_bound_violations += 1;
                }
            }
            RunOutcome::Outside { .. } => summary.outside_runs += 1,
            RunOutcome::Infeasible { .. } => summary.infeasible_runs += 1,
            RunOutcome::SolverFailed { .. } => summary.solver_failed_runs += 1,
        }
    }
    if !costs.is_empty() {
        summary.mean_cost = Some(costs.iter().sum::<f64>() / costs.len() as f64);
    }
    summary.gap_percent = GapStats::of(&gaps);
    summary.ratio_of_means_percent = ratio_of_means_percent(&costs, &opt_costs);
    summary.gap_percent_common_runs = GapStats::of(&common);
    if c != mpc {
        summary.gap_vs_clairvoyant_mpc_percent = Some(GapStats::of(&vs_mpc));
    }
}

/// Run the closed-loop study of `tables` on the plant of `problem`.
pub fn run_study(
    problem: &Problem,
    tables: &[LabelledTable<'_>],
    options: &StudyOptions,
) -> Result<StudyReport, ClosedLoopError> {
    check_options(problem, tables, options)?;
    let mut policies = Vec::with_capacity(tables.len() + 1);
    let mut summaries = Vec::with_capacity(tables.len() + 1);
    for t in tables {
        let (p, s) = table_policy(problem, t)?;
        policies.push(p);
        summaries.push(s);
    }
    policies.push(Policy::ClairvoyantMpc);
    summaries.push(empty_summary(
        CLAIRVOYANT_MPC_LABEL,
        "clairvoyant receding-horizon MPC",
    ));
    if options.theta_aware {
        let first = backward_pass(problem, &CompileOptions::default(), &Silent)?;
        policies.push(Policy::ThetaAware(first.next));
        summaries.push(empty_summary(
            THETA_AWARE_LABEL,
            "θ-aware first stage (diagnostic)",
        ));
    }
    let z =
        crate::geometry::HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone());
    let (lower, upper) = z
        .normalized()
        .bounding_box()
        .ok_or_else(|| ClosedLoopError::Unsupported("no bounding box of the state set Z".into()))?;
    let points = grid_points(&lower, &upper, options.grid);
    let sequences = draw_all_sequences(problem, options, points.len());
    let results = points
        .par_iter()
        .zip(sequences.par_iter())
        .enumerate()
        .map(|(i, (z0, seqs))| process_point(problem, &policies, options, i, z0, seqs))
        .collect::<Result<Vec<_>, _>>()?;
    let mut run_records = Vec::new();
    let mut dropped = Vec::new();
    let mut kept = 0;
    for r in results {
        match r {
            PointResult::Kept(records) => {
                kept += 1;
                run_records.extend(records);
            }
            PointResult::Dropped(d) => dropped.push(d),
        }
    }
    let mut drop_reasons = BTreeMap::new();
    for d in &dropped {
        for reason in &d.reasons {
            *drop_reasons.entry(reason.clone()).or_insert(0) += 1;
        }
    }
    let mpc = tables.len();
    for (c, s) in summaries.iter_mut().enumerate() {
        summarise(s, c, mpc, &run_records);
    }
    // A run that leaves the table, loses feasibility or whose solver fails is a failure as
    // much as a violated constraint.
    let passed = summaries.iter().all(|s| s.failures().is_empty());
    let common_runs = run_records
        .iter()
        .filter(|r| r.outcomes.iter().all(|o| o.cost().is_some()))
        .count();
    let optimal_mean_cost = (!run_records.is_empty()).then(|| {
        run_records.iter().map(|r| r.optimal_cost).sum::<f64>() / run_records.len() as f64
    });
    Ok(StudyReport {
        spec: problem.name.clone(),
        options: options.clone(),
        norm: match problem.norm {
            Norm::One => "1".into(),
            Norm::Inf => "inf".into(),
        },
        horizon: problem.horizon,
        grid_box: (lower, upper),
        grid_points: points.len(),
        kept_initial_states: kept,
        drop_reasons,
        dropped,
        runs: run_records.len(),
        common_runs,
        optimal_mean_cost,
        controllers: summaries,
        passed,
        run_records,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scalar integrator z⁺ = z + u, |u| <= 1, |z| <= 10, Q = 1, R = 0.01 (∞-norm),
    /// or a two-vertex version whose B depends on θ.
    fn problem(b2: f64, norm: &str) -> Problem {
        let text = format!(
            r#"
[problem]
name = "integrator"
norm = "{norm}"
horizon = 2
polya_degree = 0
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [[[1.0]], [[1.0]]]
B = [[[1.0]], [[{b2}]]]

[state]
lower = [-10.0]
upper = [10.0]

[input]
lower = [-1.0]
upper = [1.0]

[cost]
Q = [[1.0]]
R = [[0.01]]
"#
        );
        Problem::from_toml_str(&text, "integrator.toml").unwrap_or_else(|e| panic!("{e}"))
    }

    fn optimal(p: &Problem, z0: f64, thetas: &[Vec<f64>], terminal: bool) -> (Vec<f64>, f64) {
        match solve_known_theta(p, &[z0], thetas, terminal) {
            KnownThetaOutcome::Optimal { inputs, cost } => {
                (inputs.into_iter().map(|u| u[0]).collect(), cost)
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn whole_run_lp_matches_hand_solution() {
        // From z0 = 3 with |u| <= 1 the state cost 3 + 2 + 1 + 0 + 0 is unavoidable,
        // and u = −1, −1, −1, 0, 0 reaches it with input cost 0.03.
        for norm in ["inf", "1"] {
            let p = problem(1.0, norm);
            let thetas = vec![vec![0.5, 0.5]; 5];
            let (u, cost) = optimal(&p, 3.0, &thetas, false);
            assert!((cost - 6.03).abs() < 1e-7, "{norm}: {cost}");
            let expect = [-1.0, -1.0, -1.0, 0.0, 0.0];
            for (a, b) in u.iter().zip(expect) {
                assert!((a - b).abs() < 1e-6, "{u:?}");
            }
        }
    }

    #[test]
    fn known_theta_is_used_and_cost_recomputes() {
        // B(θ) = θ1·1 + θ2·0.5: the LP must use the known θ_k of each step.
        let p = problem(0.5, "inf");
        let thetas = vec![
            vec![0.0, 1.0],
            vec![1.0, 0.0],
            vec![0.25, 0.75],
            vec![1.0, 0.0],
        ];
        let (u, cost) = optimal(&p, 2.0, &thetas, false);
        let mut z = vec![2.0];
        let (mut states, mut inputs) = (Vec::new(), Vec::new());
        for (uk, th) in u.iter().zip(&thetas) {
            states.push(z.clone());
            inputs.push(vec![*uk]);
            z = affine_successor(&p, &z, &[*uk], th);
        }
        assert!((closed_loop_cost(&p, &states, &inputs) - cost).abs() < 1e-7);
        // b_k = 0.5, 1, 0.625, 1: z = 2 → 1.5 → 0.5 → 0 (u_2 = −0.8) → 0, so the state
        // cost is 2 + 1.5 + 0.5 + 0 and the inputs are −1, −1, −0.8, 0.
        assert!((cost - (4.0 + 0.028)).abs() < 1e-7, "{cost} {u:?}");
    }

    #[test]
    fn infeasible_run_reported() {
        // From z0 = 12 (outside Z) one step of |u| <= 1 leaves z_1 >= 11 outside Z_T = Z.
        let p = problem(1.0, "inf");
        let out = solve_known_theta(&p, &[12.0], &[vec![1.0, 0.0]], false);
        assert_eq!(out, KnownThetaOutcome::Infeasible);
    }

    #[test]
    fn terminal_cost_enters_the_clairvoyant_lp() {
        let p = problem(1.0, "1");
        let thetas = vec![vec![1.0, 0.0]; 2];
        // Without P only z_0, z_1 are charged: u = (−1, 0), cost 3 + 2 + 0.01.
        // With P = Q = 1, |z_2| is charged too: u = (−1, −1), cost 3 + 2 + 1 + 0.02.
        let (_, without) = optimal(&p, 3.0, &thetas, false);
        let (_, with) = optimal(&p, 3.0, &thetas, true);
        assert!((without - (3.0 + 2.0 + 0.01)).abs() < 1e-7, "{without}");
        assert!((with - (3.0 + 2.0 + 1.0 + 0.02)).abs() < 1e-7, "{with}");
    }

    #[test]
    fn grid_order_and_endpoints() {
        let g = grid_points(&[-1.0, 0.0], &[1.0, 4.0], 3);
        assert_eq!(g.len(), 9);
        assert_eq!(g[0], vec![-1.0, 0.0]);
        assert_eq!(g[1], vec![-1.0, 2.0]);
        assert_eq!(g[8], vec![1.0, 4.0]);
        assert_eq!(grid_points(&[0.0], &[2.0], 1), vec![vec![1.0]]);
    }

    #[test]
    fn sequences_are_seeded_and_on_the_simplex() {
        let draw = |dist| {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            draw_sequence(3, &[], 50, dist, &mut rng)
        };
        assert_eq!(
            draw(ThetaDistribution::Simplex),
            draw(ThetaDistribution::Simplex)
        );
        for dist in [ThetaDistribution::Simplex, ThetaDistribution::Vertices] {
            for th in draw(dist) {
                assert!(th.iter().all(|&t| t >= 0.0));
                assert!((th.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                if dist == ThetaDistribution::Vertices {
                    assert_eq!(th.iter().filter(|&&t| t == 1.0).count(), 1);
                }
            }
        }
    }

    #[test]
    fn closed_loop_sequence_does_not_depend_on_the_horizon() {
        let p = problem(1.0, "inf");
        let mut longer = p.clone();
        longer.horizon = 5;
        let o = StudyOptions {
            steps: 6,
            sequences: 3,
            ..StudyOptions::default()
        };
        let a = draw_all_sequences(&p, &o, 4);
        let b = draw_all_sequences(&longer, &o, 4);
        for (pa, pb) in a.iter().zip(&b) {
            for (sa, sb) in pa.iter().zip(pb) {
                assert_eq!((sa.len(), sb.len()), (6 + 1, 6 + 4));
                assert_eq!(sa[..6], sb[..6]);
            }
        }
        assert_ne!(a[0][0], a[0][1]);
    }

    #[test]
    fn bad_options_are_errors() {
        let p = problem(1.0, "inf");
        let opts = |grid, steps, sequences| StudyOptions {
            grid,
            steps,
            sequences,
            ..StudyOptions::default()
        };
        for o in [
            opts(0, 5, 1),
            opts(3, 0, 1),
            opts(3, 5, 0),
            opts(3, MAX_STEPS + 1, 1),
        ] {
            assert!(matches!(
                run_study(&p, &[], &o),
                Err(ClosedLoopError::Options(_))
            ));
        }
        let t = LabelledTable {
            label: CLAIRVOYANT_MPC_LABEL,
            bytes: &[],
        };
        assert!(matches!(
            run_study(&p, &[t], &opts(3, 5, 1)),
            Err(ClosedLoopError::Options(_))
        ));
        let garbage = LabelledTable {
            label: "x",
            bytes: &[1, 2, 3],
        };
        assert!(matches!(
            run_study(&p, &[garbage], &opts(3, 5, 1)),
            Err(ClosedLoopError::Table { .. })
        ));
    }

    #[test]
    fn clairvoyant_mpc_alone_respects_the_lower_bound() {
        let p = problem(0.5, "inf");
        let o = StudyOptions {
            grid: 5,
            steps: 8,
            sequences: 2,
            ..StudyOptions::default()
        };
        let rep = run_study(&p, &[], &o).unwrap();
        assert_eq!(
            (rep.grid_points, rep.kept_initial_states, rep.runs),
            (5, 5, 10)
        );
        let mpc = &rep.controllers[0];
        assert_eq!(mpc.completed_runs, 10);
        assert!(rep.passed, "{mpc:?}");
        assert!(mpc.failures().is_empty());
        // A run that left the table is a failure, named first by the report.
        let mut left = mpc.clone();
        left.outside_runs = 3;
        assert_eq!(
            left.failures(),
            ["3 run(s) left the table (ẑ outside every region)"]
        );
        // z0 = 0 is a grid point: its optimal cost is 0 and it is left out of gaps.
        assert_eq!(mpc.zero_cost_runs, 2);
        assert!(mpc.gap_percent.min.unwrap() >= -1e-4);
    }
}
