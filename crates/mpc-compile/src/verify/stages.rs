//! The stage bounds of an approximate dynamic program (nz ≥ 3 with `[approximation]`), held to
//! what the spec gives: every intermediate stage's J̃_j and X̃_j rebuilt from the spec (the
//! backward pass verification runs anyway, for J̃_1 and X̃_1), each simplex's plain gap bounded
//! again by lower planes read from their multipliers or, where they are not enough, solved
//! with clarabel ([`certify_stage`](crate::mplp::envelope::certify_stage)), and the
//! table's stored e_j and total compared with those certified excesses. The table's own numbers
//! are read, never believed: a table whose e_j is below the certified excess claims a bound
//! its stage does not meet.

use mpc_runtime::Table;
use serde::Serialize;

use crate::dp::{stage_bounds_of, BackwardPass};

/// One (stage, piece) of the check.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageBoundCheck {
    /// Stage j (1 ..= N − 1).
    pub stage: usize,
    /// Scheduling piece.
    pub piece: usize,
    /// e_j as the table stores it.
    pub stored: f64,
    /// The bound the spec's build certifies (the rebuilt stage's `bound_abs`).
    pub rebuilt: f64,
    /// The excess of the rebuilt J̃_j over the stage's value, by clarabel: the stored e_j must
    /// be at least this, up to `slack`.
    pub certified: f64,
    /// The solvers' round-off allowed.
    pub slack: f64,
    /// Simplices of the rebuilt envelope whose gap was bounded again.
    pub simplices: usize,
    /// Of these, the simplices the lower planes certified without an LP over all rows.
    pub by_planes: usize,
    /// Seconds of the independent check.
    pub seconds: f64,
}

/// Stored and certified stage bounds of an approximate table.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageBoundsCheck {
    /// Every stage of every piece, stage 1 first.
    pub stages: Vec<StageBoundCheck>,
    /// The table's total `Σ_j max_P e_{j,P}`.
    pub stored_total: f64,
    /// `Σ_j max_P` of the certified excesses.
    pub certified_total: f64,
    /// `Σ_j max_P` of the slacks.
    pub slack_total: f64,
    /// What fails, one line each (empty: every stored bound covers the certified excess).
    pub failures: Vec<String>,
}

impl StageBoundsCheck {
    /// Whether every stored bound, and the total, covers the certified excess.
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// Whether a stored bound covers a certified excess up to the solvers' slack (false for NaN).
fn covers(stored: f64, certified: f64, slack: f64) -> bool {
    stored >= certified - slack
}

/// Whether the spec's dynamic program approximates its intermediate stages (then the table
/// must carry their bounds): the rebuilt pass has an envelope report for every stage.
pub(crate) fn approximates_stages(pass: &BackwardPass, horizon: usize) -> bool {
    stage_bounds_of(horizon, pass.pieces.len(), &pass.stages).is_some()
}

/// The check of the table's stage bounds against the rebuilt pass (run with the stages'
/// certificates); `None` when the spec approximates no stage or the table stores no bounds
/// (the structure check reports that).
pub(crate) fn check_stage_bounds(
    pass: &BackwardPass,
    horizon: usize,
    table: &Table<'_>,
) -> Option<StageBoundsCheck> {
    if !approximates_stages(pass, horizon) {
        return None;
    }
    table.stage_bounds(0)?;
    let mut out = StageBoundsCheck {
        stored_total: table.stage_bounds(0).map_or(f64::NAN, |b| b.total()),
        ..StageBoundsCheck::default()
    };
    let pieces = pass.pieces.len();
    for j in 1..horizon {
        let (mut certified_max, mut slack_max) = (0.0f64, 0.0f64);
        for p in 0..pieces {
            let stored = table
                .stage_bounds(p)
                .and_then(|b| b.bound(j))
                .unwrap_or(f64::NAN);
            let envelope = pass
                .stages
                .iter()
                .find(|s| s.stage == j && s.piece == p)
                .and_then(|s| s.approximation.as_ref());
            let Some((envelope, cert)) =
                envelope.and_then(|e| e.certificate.as_ref().map(|c| (e, c)))
            else {
                out.failures.push(format!(
                    "stage {j}, piece {p}: the rebuilt stage has no certificate"
                ));
                continue;
            };
            let check = StageBoundCheck {
                stage: j,
                piece: p,
                stored,
                rebuilt: envelope.bound_abs,
                certified: cert.certified_bound,
                slack: cert.bound_slack,
                simplices: cert.simplices,
                by_planes: cert.by_planes,
                seconds: cert.seconds,
            };
            if !covers(stored, check.certified, check.slack) {
                out.failures.push(format!(
                    "stage {j}, piece {p}: the table's bound e_{j} = {stored:.6e} is below the \
                     excess {:.6e} its stage has when rebuilt from the spec and solved again \
                     (solvers' slack {:.1e})",
                    check.certified, check.slack
                ));
            }
            certified_max = certified_max.max(check.certified);
            slack_max = slack_max.max(check.slack);
            out.stages.push(check);
        }
        out.certified_total += certified_max;
        out.slack_total += slack_max;
    }
    if !covers(out.stored_total, out.certified_total, out.slack_total) {
        out.failures.push(format!(
            "the table's total of the stage bounds {:.6e} is below the certified total {:.6e} \
             (solvers' slack {:.1e})",
            out.stored_total, out.certified_total, out.slack_total
        ));
    }
    Some(out)
}
