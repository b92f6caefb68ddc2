//! What a build reports: per-stage numbers, the Powers–Reznick diagnostic, the build report
//! and the observer that follows a build as it runs.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{PolyaRowStats, UnitKey};
use crate::mplp::{self, Mplp, MplpSolution};
use crate::spec::Problem;
use crate::tolerances::{DP_CENTRE_REGION_MEMBERSHIP, DP_POLYA_TIGHT};

/// Per-stage numbers of the build report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageReport {
    /// Stage index j (0 = first stage).
    pub stage: usize,
    /// Scheduling piece (table order; 0 for the whole simplex).
    pub piece: usize,
    /// Pólya rows before/after reduction.
    pub polya: PolyaRowStats,
    /// Decision variables of the stage LP.
    pub decision_variables: usize,
    /// Inequality rows of the stage mpLP.
    pub mplp_rows: usize,
    /// Critical regions.
    pub regions: usize,
    /// Distinct affine pieces of the stage value function.
    pub value_pieces: usize,
    /// Rows of the irredundant feasible set.
    pub feasible_set_rows: usize,
    /// mpLP statistics.
    pub mplp: mplp::MplpStats,
    /// Wall time of the stage (construction + mpLP) in seconds.
    pub seconds: f64,
    /// Powers–Reznick diagnostic at the optimum of the Chebyshev centre of the
    /// feasible set (None when it could not be evaluated).
    pub powers_reznick: Option<PowersReznickReport>,
    /// The envelope of an approximated intermediate stage (nz ≥ 3): its bound on J̃ − J,
    /// its inner feasible set; None for an exact stage.
    // Written always: the checkpoints' encoding (bincode) is not self-describing.
    #[serde(default)]
    pub approximation: Option<mplp::envelope::EnvelopeReport>,
}

/// Powers–Reznick diagnostic (paper Algorithm 1, step P3) of a stage: every robust
/// polynomial is evaluated at the stage optimum of one parameter (the Chebyshev
/// centre of the feasible set); for those strictly positive on Θ the bound
/// `Np > D(D−1)/2 · L/λ − D` is computed with λ estimated on a grid (an upper
/// estimate of the minimum, so the bound is a diagnostic, not a certificate).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PowersReznickReport {
    /// Parameter at which the polynomials were evaluated.
    pub parameter: Vec<f64>,
    /// Polynomials evaluated (at most 200, evenly spaced).
    pub polynomials_checked: usize,
    /// Polynomials with minimum ≈ 0 on Θ (active constraints: no finite bound).
    pub tight: usize,
    /// Largest bound over the strictly positive ones.
    pub max_bound: Option<f64>,
    /// Smallest Np exceeding that bound.
    pub max_required_np: Option<u32>,
    /// The Np used by the spec, for comparison.
    pub polya_degree: usize,
}

/// Report of a build (written by `mpc-compile build --report`).
#[derive(Clone, Debug, Serialize)]
pub struct BuildReport {
    /// Problem name.
    pub name: String,
    /// SHA-256 of the canonical spec (hex).
    pub spec_hash: String,
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of simplex vertices.
    pub ntheta: usize,
    /// Degree d of the parameter-dependent input.
    pub input_degree: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Pólya degree Np.
    pub polya_degree: usize,
    /// Norm ("1" or "inf").
    pub norm: String,
    /// The scheduling pieces (vertices in Θ), in table order.
    #[serde(skip_serializing_if = "is_single_piece")]
    pub scheduling_pieces: Vec<Vec<Vec<f64>>>,
    /// Box of ẑ explored at the first stage (of the first piece).
    pub exploration_box: (Vec<f64>, Vec<f64>),
    /// Stages in the order computed (N−1 … 0), one entry per (stage, piece).
    pub stages: Vec<StageReport>,
    /// Regions of the table.
    pub table_regions: usize,
    /// Distinct laws of the table.
    pub table_laws: usize,
    /// Total seconds.
    pub total_seconds: f64,
    /// Certificate of the first-stage regions, when requested (`--certify`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_stage_certificate: Option<mplp::RegionCertificate>,
    /// Certificates per piece (only with more than one piece; the combined one above).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub piece_certificates: Vec<mplp::RegionCertificate>,
    /// What the approximate first stage reached and which first stage the table holds, one
    /// per piece (empty when exact).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub approximation: Vec<PieceApproximation>,
}

/// One piece of an approximate first stage in the build report: which first stage the table
/// holds, then the approximation computed (one JSON object).
#[derive(Clone, Debug, Serialize)]
pub struct PieceApproximation {
    /// The choice between the exact and the approximate first stage.
    #[serde(flatten)]
    pub choice: FirstStageChoice,
    /// The approximation computed. Its `regions`, `bound_abs` and `bound_rel` are those of
    /// the piece of the table: the exact partition's count and 0, 0 when the exact first
    /// stage is kept.
    #[serde(flatten)]
    pub report: mplp::ApproximationReport,
}

/// Which first stage a scheduling piece of an approximate build holds. An approximate first
/// stage is never larger than the exact one: the exact mpLP is explored with a budget of the
/// approximation's region count, and kept when it finishes within it (a tie goes to the
/// exact one, whose bound is zero); docs/formulation.md, "Never larger than the exact first
/// stage".
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FirstStageChoice {
    /// The first stage the table holds for the piece.
    pub first_stage: FirstStageKind,
    /// Regions of the approximate first stage.
    pub approximate_regions: usize,
    /// Regions of the exact first stage when its exploration finished within the budget
    /// (then at most `approximate_regions`, and it is kept); None when it passed the budget
    /// and was stopped, or failed (`exact_error`).
    pub exact_regions: Option<usize>,
    /// Seconds of the exact exploration.
    pub exact_seconds: f64,
    /// Why the exact exploration failed or stopped short of its budget, when it did (the
    /// approximation is kept).
    pub exact_error: Option<String>,
}

/// The first stage a piece of the table holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FirstStageKind {
    /// The exact mpLP's partition (cost = the optimum, bound 0).
    Exact,
    /// The approximation (cost within its certified bound).
    Approximate,
}

impl BuildReport {
    /// One sentence when a stage's Powers–Reznick diagnostic asks for a higher Pólya degree
    /// than the spec's Np (`max_required_np > polya_degree`), naming every such stage with
    /// its largest required Np over the pieces; `None` when no stage does.
    pub fn polya_degree_note(&self) -> Option<String> {
        let required: Vec<(usize, Option<u32>)> = self
            .stages
            .iter()
            .map(|s| {
                (
                    s.stage,
                    s.powers_reznick.as_ref().and_then(|p| p.max_required_np),
                )
            })
            .collect();
        polya_degree_note(&required, self.polya_degree)
    }
}

/// [`BuildReport::polya_degree_note`] over (stage, required Np) pairs, one per stage and piece.
fn polya_degree_note(required: &[(usize, Option<u32>)], polya_degree: usize) -> Option<String> {
    let mut short: std::collections::BTreeMap<usize, u32> = Default::default();
    for &(stage, np) in required {
        if let Some(np) = np.filter(|&np| np as usize > polya_degree) {
            let e = short.entry(stage).or_insert(np);
            *e = (*e).max(np);
        }
    }
    if short.is_empty() {
        return None;
    }
    let list: Vec<String> = short
        .iter()
        .map(|(stage, np)| format!("stage {stage} asks for Np >= {np}"))
        .collect();
    Some(format!(
        "Pólya degree: the spec's Np = {polya_degree} (problem.polya_degree) is below what the \
         Powers–Reznick bound asks for at the stage optimum of the feasible set's centre: {}. \
         The bound is sufficient, not necessary, and estimated at one point, so the table is \
         still correct; but below it the relaxation may refuse inputs that work for every θ, \
         making the table more conservative (a smaller feasible set or a higher cost) than \
         the robust problem. Build again with a higher polya_degree to see whether the table \
         changes (the report's stages[].powers_reznick has the numbers).",
        list.join(", ")
    ))
}

fn is_single_piece(pieces: &[Vec<Vec<f64>>]) -> bool {
    pieces.len() <= 1
}

/// Observer of a build (progress display); all methods default to no-ops.
pub trait BuildObserver: Sync {
    /// A stage starts.
    fn stage_started(&self, _stage: usize, _horizon: usize) {}
    /// A region was found in the current stage.
    fn region_found(&self, _regions: usize, _pending: usize) {}
    /// A stage computed by the envelope method (past two states) made progress: a
    /// refinement round, or a merged first-stage region.
    fn envelope_progress(&self, _stage: usize, _event: &mplp::envelope::EnvelopeProgress) {}
    /// A stage finished.
    fn stage_finished(&self, _report: &StageReport) {}
    /// A unit was read from its checkpoint instead of computed.
    fn unit_resumed(&self, _unit: UnitKey, _path: &std::path::Path) {}
    /// Something the user should know that does not stop the build (a checkpoint that
    /// is not trusted).
    fn warning(&self, _message: &str) {}
}

/// Observer that does nothing.
pub struct Silent;
impl BuildObserver for Silent {}

pub(super) fn stage_report(
    stage: usize,
    polya: PolyaRowStats,
    problem: &Mplp,
    solution: &MplpSolution,
    t0: Instant,
) -> StageReport {
    StageReport {
        stage,
        piece: 0,
        polya,
        decision_variables: problem.nz(),
        mplp_rows: problem.g.len(),
        regions: solution.regions.len(),
        value_pieces: solution.value_pieces.len(),
        feasible_set_rows: solution.feasible_set.len(),
        mplp: solution.stats.clone(),
        seconds: t0.elapsed().as_secs_f64(),
        powers_reznick: None,
        approximation: None,
    }
}

/// The Chebyshev centre of the feasible set of an explicit solution and the
/// optimiser of the region containing it.
pub(super) fn centre_optimiser(solution: &MplpSolution) -> Option<(Vec<f64>, Vec<f64>)> {
    let (centre, _) = solution.feasible_set.chebyshev_ball()?;
    let region = &solution.regions[solution.locate(&centre, DP_CENTRE_REGION_MEMBERSHIP)?];
    let z = region.optimiser(&centre);
    Some((centre, z))
}

/// Powers–Reznick diagnostic of a stage (Algorithm 1, P3), see [`PowersReznickReport`].
pub(super) fn powers_reznick_report(
    problem: &Problem,
    polys: &[crate::polya::HomogeneousPoly],
    centre_optimiser: Option<&(Vec<f64>, Vec<f64>)>,
) -> Option<PowersReznickReport> {
    let (centre, z) = centre_optimiser?;
    let centre = centre.clone();
    let mut xi = z.clone();
    xi.extend_from_slice(&centre);
    // At most 200 polynomials, evenly spaced, to bound the grid work.
    let step = polys.len().div_ceil(200).max(1);
    let mut rep = PowersReznickReport {
        parameter: centre.clone(),
        polynomials_checked: 0,
        tight: 0,
        max_bound: None,
        max_required_np: None,
        polya_degree: problem.polya_degree,
    };
    for p in polys.iter().step_by(step) {
        let coeffs = p.substitute(&xi).ok()?;
        let scale = 1.0 + coeffs.iter().fold(0.0f64, |a, c| a.max(c.abs()));
        let diag = crate::polya::powers_reznick_diagnostic(&coeffs, p.ntheta(), p.degree()).ok()?;
        rep.polynomials_checked += 1;
        if diag.lambda_estimate <= DP_POLYA_TIGHT * scale {
            rep.tight += 1;
            continue;
        }
        if let Some(b) = diag.bound {
            rep.max_bound = Some(rep.max_bound.map_or(b, |m: f64| m.max(b)));
        }
        if let Some(np) = diag.min_np {
            rep.max_required_np = Some(rep.max_required_np.map_or(np, |m: u32| m.max(np)));
        }
    }
    Some(rep)
}

#[cfg(test)]
mod tests {
    use super::polya_degree_note;

    #[test]
    fn polya_note_names_each_short_stage_once_with_its_largest_need() {
        assert_eq!(polya_degree_note(&[], 1), None);
        // Equal to Np, below it or unknown: nothing to say.
        assert_eq!(
            polya_degree_note(&[(2, Some(1)), (1, Some(0)), (0, None)], 1),
            None
        );
        let note = polya_degree_note(
            &[
                (2, Some(1)),
                (1, Some(3)),
                (1, Some(5)),
                (0, Some(2)),
                (0, None),
            ],
            1,
        )
        .expect("stages 0 and 1 ask for more");
        assert!(note.contains("Np = 1"), "{note}");
        assert!(
            note.contains("stage 0 asks for Np >= 2, stage 1 asks for Np >= 5."),
            "{note}"
        );
        assert!(!note.contains("stage 2"), "{note}");
        assert_eq!(note.matches("stage 1").count(), 1, "{note}");
    }
}
