//! The records and summaries of a closed-loop study (what `closed-loop --json` writes).

use std::collections::BTreeMap;

use serde::Serialize;

use super::{GapStats, StudyOptions};

/// Outcome of one closed-loop run of one controller.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum RunOutcome {
    /// All T steps were taken.
    Completed {
        /// Closed-loop cost J.
        cost: f64,
        /// Largest violation of `u_k ∈ U` (k < T) and `z_k ∈ Z` (1 <= k <= T), >= 0.
        max_violation: f64,
        /// Violation of `z_T ∈ Z_T`, >= 0 (the whole-run LP requires it).
        terminal_violation: f64,
        /// States z_0 … z_T (not in the JSON report; `closed-loop --trajectory-out`).
        #[serde(skip)]
        states: Vec<Vec<f64>>,
    },
    /// The table returned `Outside` at this step (no fallback is used).
    Outside {
        /// Step k.
        step: usize,
    },
    /// The LP of the clairvoyant MPC or θ-aware controller was infeasible at this step.
    Infeasible {
        /// Step k.
        step: usize,
    },
    /// The reference LP solver gave no verdict at this step.
    SolverFailed {
        /// Step k.
        step: usize,
        /// Solver message.
        message: String,
    },
}

impl RunOutcome {
    pub(crate) fn cost(&self) -> Option<f64> {
        match self {
            RunOutcome::Completed { cost, .. } => Some(*cost),
            _ => None,
        }
    }
}

/// One (initial state, sequence) pair of a kept initial state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunRecord {
    /// Index of the initial state in grid order.
    pub grid_index: usize,
    /// Initial state z_0.
    pub z0: Vec<f64>,
    /// Index of the sequence for this initial state.
    pub sequence: usize,
    /// Optimal cost of the whole-run LP.
    pub optimal_cost: f64,
    /// One outcome per controller, in the order of [`StudyReport::controllers`].
    pub outcomes: Vec<RunOutcome>,
}

/// A grid point that was not used, with every reason found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DroppedState {
    /// Index in grid order.
    pub grid_index: usize,
    /// The point.
    pub z0: Vec<f64>,
    /// Reasons (see [`StudyReport::drop_reasons`]).
    pub reasons: Vec<String>,
}

/// Per-controller summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ControllerSummary {
    /// Report label.
    pub label: String,
    /// `"table"`, `"clairvoyant receding-horizon MPC"` or `"θ-aware first stage (diagnostic)"`.
    pub kind: String,
    /// Degree d of the table's law in θ (tables only).
    pub input_degree: Option<usize>,
    /// Regions of the table (tables only).
    pub regions: Option<usize>,
    /// Whether the table was built from exactly the plant's spec (same canonical hash).
    pub spec_hash_matches_plant: Option<bool>,
    /// Whether the table's A_j and f_j equal the plant's (the table predicts ẑ with them).
    pub model_matches_plant: Option<bool>,
    /// Runs that took all T steps.
    pub completed_runs: usize,
    /// Runs stopped by `Outside` (failures; excluded from the statistics).
    pub outside_runs: usize,
    /// Runs stopped by an infeasible LP (LP-based controllers only).
    pub infeasible_runs: usize,
    /// Runs stopped by a solver failure (LP-based controllers only).
    pub solver_failed_runs: usize,
    /// Completed runs with `J_opt <= CLOSED_LOOP_ZERO_COST`, left out of the relative gaps.
    pub zero_cost_runs: usize,
    /// Mean closed-loop cost over completed runs.
    pub mean_cost: Option<f64>,
    /// `(J − J_opt) / J_opt · 100` over completed runs (headline statistic: its mean).
    pub gap_percent: GapStats,
    /// `(mean J / mean J_opt − 1) · 100` over completed runs.
    pub ratio_of_means_percent: Option<f64>,
    /// Gap to the whole-run LP over the runs every controller completed.
    pub gap_percent_common_runs: GapStats,
    /// `(J − J_mpc) / J_mpc · 100` over runs both completed (`None` for the
    /// clairvoyant MPC itself).
    pub gap_vs_clairvoyant_mpc_percent: Option<GapStats>,
    /// Completed runs with `max_violation > VERIFY_VIOLATION`.
    pub violation_runs: usize,
    /// Largest `max_violation` over completed runs.
    pub max_violation: f64,
    /// Completed runs with `terminal_violation > VERIFY_VIOLATION`.
    pub terminal_misses: usize,
    /// Completed runs cheaper than the whole-run LP beyond [`CLOSED_LOOP_LOWER_BOUND`](crate::tolerances::CLOSED_LOOP_LOWER_BOUND)
    /// (impossible for a constraint-satisfying run: a failed self-check).
    pub lower_bound_violations: usize,
}

impl ControllerSummary {
    /// What failed in this controller's runs, one phrase per kind (empty when nothing did).
    pub fn failures(&self) -> Vec<String> {
        let counts = [
            (self.outside_runs, "left the table (ẑ outside every region)"),
            (self.infeasible_runs, "lost feasibility"),
            (self.solver_failed_runs, "had a solver failure"),
            (self.violation_runs, "violated a constraint"),
            (self.terminal_misses, "ended outside the terminal set"),
            (
                self.lower_bound_violations,
                "cost less than the clairvoyant optimum (a check failure)",
            ),
        ];
        counts
            .iter()
            .filter(|(n, _)| *n > 0)
            .map(|(n, what)| format!("{n} run(s) {what}"))
            .collect()
    }
}

/// Result of [`run_study`](super::run_study) (the JSON of `mpc-compile closed-loop --json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyReport {
    /// Name of the plant's spec.
    pub spec: String,
    /// Settings used.
    pub options: StudyOptions,
    /// `"1"` or `"inf"`.
    pub norm: String,
    /// Horizon N of the spec (the clairvoyant MPC's horizon).
    pub horizon: usize,
    /// Bounding box of Z the grid spans, `(lower, upper)`.
    pub grid_box: (Vec<f64>, Vec<f64>),
    /// Grid points (grid^nz).
    pub grid_points: usize,
    /// Initial states used.
    pub kept_initial_states: usize,
    /// Count of dropped states per reason (a state may have several reasons).
    pub drop_reasons: BTreeMap<String, usize>,
    /// Dropped states.
    pub dropped: Vec<DroppedState>,
    /// Runs (kept states × sequences).
    pub runs: usize,
    /// Runs every controller completed.
    pub common_runs: usize,
    /// Mean whole-run LP cost over all runs.
    pub optimal_mean_cost: Option<f64>,
    /// Tables in the order given, then the clairvoyant MPC, then the θ-aware
    /// controller when asked for.
    pub controllers: Vec<ControllerSummary>,
    /// Every run of every controller completed ([`ControllerSummary::failures`] empty): none
    /// left the table, lost feasibility or failed its solver, and none violated a
    /// constraint, missed the terminal set or cost less than the clairvoyant optimum.
    pub passed: bool,
    /// Every run.
    pub run_records: Vec<RunRecord>,
}
