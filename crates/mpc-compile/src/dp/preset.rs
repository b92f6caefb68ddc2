//! The stage j ≥ 1 of the dynamic program as an operator on sets: `Pre(S)`, the states of Z
//! from which every scheduling piece's stage LP keeps the successor in S for every θ and every
//! disturbance vertex, and the stage cost of reaching S from one state. This is the pre-set
//! operator of the control-invariant terminal set ([`crate::terminal::control_invariant`]):
//! built by the same [`StageBuilder`] as every stage, so a set invariant under it is invariant
//! for exactly the decisions the DP can take.

use super::backward::piece_problems;
use super::{CompileError, CostToGo, StageBuilder, StageLp};
use crate::geometry::HPolytope;
use crate::mplp::{self, AtPoint, MplpError, MplpOptions, PointLp};
use crate::spec::Problem;
use crate::tolerances::REGION_REDUNDANCY;

/// A stage with cost-to-go 0 and a successor set given per call.
pub(crate) struct OneStep {
    pieces: Vec<Problem>,
    state_set: HPolytope,
    options: MplpOptions,
}

/// The stage index the operator builds: any j ≥ 1 (the stage LP does not depend on j).
const STAGE: usize = 1;

impl OneStep {
    /// The operator of `problem` (its pieces, its state set Z).
    pub(crate) fn new(problem: &Problem) -> Self {
        Self {
            pieces: piece_problems(problem),
            state_set: HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
                .remove_redundant(REGION_REDUNDANCY),
            options: MplpOptions::default(),
        }
    }

    fn stage(&self, piece: &Problem, target: &HPolytope) -> Result<StageLp, CompileError> {
        let next = CostToGo {
            pieces: vec![(vec![0.0; piece.nz], 0.0)],
            feasible: target.clone(),
        };
        StageBuilder::new(piece, STAGE, &next)
            .and_then(|b| b.build(&self.state_set))
            .map_err(|source| CompileError::Polya {
                stage: STAGE,
                source,
            })
    }

    /// `Pre(target) ∩ Z` (the intersection over the pieces of their stages' feasible sets),
    /// `None` when it is empty.
    pub(crate) fn pre(&self, target: &HPolytope) -> Result<Option<HPolytope>, CompileError> {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for piece in &self.pieces {
            let lp = self.stage(piece, target)?;
            match mplp::solve_value_function(
                &lp.mplp,
                Some(&lp.screening),
                &self.options,
                &|_, _| {},
            ) {
                Ok(v) => {
                    a.extend(v.feasible_set.a);
                    b.extend(v.feasible_set.b);
                }
                Err(MplpError::Infeasible) => return Ok(None),
                Err(source) => {
                    return Err(CompileError::Mplp {
                        stage: STAGE,
                        source,
                    })
                }
            }
        }
        let set = HPolytope::new(a, b).remove_redundant(REGION_REDUNDANCY);
        Ok(set
            .chebyshev_ball()
            .is_some_and(|(_, r)| r > 0.0)
            .then_some(set))
    }

    /// The largest over the pieces of the least stage cost ‖Q(z − z_ref)‖ + max_θ ‖R(u(θ) −
    /// u_ref)‖ with every successor in `target`, by the exact simplex reading every row of the
    /// stage LP at `z`; `None` when some piece has no such decision (or its LP gave no answer).
    pub(crate) fn stage_cost_at(
        &self,
        z: &[f64],
        target: &HPolytope,
    ) -> Result<Option<f64>, CompileError> {
        let mut worst = f64::NEG_INFINITY;
        for piece in &self.pieces {
            let lp = self.stage(piece, target)?.mplp;
            match PointLp::new(&lp, Vec::new(), &self.options).at(z, None) {
                AtPoint::Optimal(v) => worst = worst.max(v),
                AtPoint::Infeasible | AtPoint::Unknown => return Ok(None),
            }
        }
        Ok(Some(worst))
    }
}
