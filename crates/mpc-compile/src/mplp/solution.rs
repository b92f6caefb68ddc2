//! Output of the mpLP solver: critical regions, laws, value function.

use serde::{Deserialize, Serialize};

use crate::geometry::HPolytope;

/// One critical region `{x : A x <= b}` with optimiser `z = K x + k` and value
/// `value_a'x + value_b`. Rows of `A` have unit 2-norm.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CriticalRegion {
    /// Region rows (irredundant).
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Region right-hand side.
    pub b: Vec<f64>,
    /// Optimiser gain (nz × nx).
    #[serde(rename = "K")]
    pub gain: Vec<Vec<f64>>,
    /// Optimiser offset (nz).
    #[serde(rename = "k")]
    pub offset: Vec<f64>,
    /// Value gradient (nx).
    pub value_a: Vec<f64>,
    /// Value constant.
    pub value_b: f64,
    /// The optimal basis (active constraint rows of the internal inequality form).
    pub basis: Vec<usize>,
}

impl CriticalRegion {
    /// Region polytope.
    pub fn polytope(&self) -> HPolytope {
        HPolytope::new(self.a.clone(), self.b.clone())
    }

    /// Optimiser at `x`.
    pub fn optimiser(&self, x: &[f64]) -> Vec<f64> {
        self.gain
            .iter()
            .zip(&self.offset)
            .map(|(row, k)| row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + k)
            .collect()
    }

    /// Value at `x`.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.value_a.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + self.value_b
    }

    /// `max_i (A_i x − b_i)`.
    pub fn violation(&self, x: &[f64]) -> f64 {
        self.a
            .iter()
            .zip(&self.b)
            .map(|(r, bi)| r.iter().zip(x).map(|(a, v)| a * v).sum::<f64>() - bi)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Run statistics.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct MplpStats {
    /// LPs solved by the exact simplex at exploration points.
    pub lps_solved: usize,
    /// Simplex pivots in those LPs.
    pub pivots: usize,
    /// Unexplored pieces processed.
    pub pieces: usize,
    /// Pieces dropped as lower-dimensional.
    pub pieces_dropped: usize,
    /// Pieces left uncovered because every basis found covers them only within
    /// the simplex tolerance (numerical slivers); should be 0 or tiny.
    pub pieces_unresolved: usize,
    /// Largest inscribed-ball radius of such a piece.
    pub max_unresolved_radius: f64,
    /// Farkas cuts of the feasible set.
    pub feasibility_cuts: usize,
    /// Pieces cut by a Farkas cut found earlier instead of by an LP.
    #[serde(default)]
    pub cuts_reused: usize,
    /// Wall time of the solve in seconds.
    pub seconds: f64,
}

impl MplpStats {
    /// Accumulate the counts of another run (the wall time is not added).
    pub(crate) fn add(&mut self, other: &MplpStats) {
        self.lps_solved += other.lps_solved;
        self.pivots += other.pivots;
        self.pieces += other.pieces;
        self.pieces_dropped += other.pieces_dropped;
        self.pieces_unresolved += other.pieces_unresolved;
        self.max_unresolved_radius = self.max_unresolved_radius.max(other.max_unresolved_radius);
        self.feasibility_cuts += other.feasibility_cuts;
        self.cuts_reused += other.cuts_reused;
    }
}

/// Complete explicit solution of an mpLP.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MplpSolution {
    /// Critical regions in output order (the tie rule: first containing region wins).
    pub regions: Vec<CriticalRegion>,
    /// Feasible parameter set (irredundant H-form, inside the parameter set).
    pub feasible_set: HPolytope,
    /// Distinct affine pieces of the value function, `(gradient, constant)`;
    /// the value is their maximum on the feasible set.
    pub value_pieces: Vec<(Vec<f64>, f64)>,
    /// Run statistics.
    pub stats: MplpStats,
}

impl MplpSolution {
    /// Index of the first region containing `x` within `tol`.
    pub fn locate(&self, x: &[f64], tol: f64) -> Option<usize> {
        self.regions.iter().position(|r| r.violation(x) <= tol)
    }
}
