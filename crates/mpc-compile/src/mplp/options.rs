//! Options of the exact mpLP solver.

use super::parts::PARALLEL_MIN_ROWS;
use crate::lp::simplex::SimplexOptions;
use crate::options::{at_least_one, non_negative, positive, OptionsError};
use crate::tolerances::MPLP_MIN_RADIUS;

/// Options of [`solve`](super::solve).
#[derive(Clone)]
pub struct MplpOptions {
    /// Pieces whose inscribed ball radius is below `min_radius × (parameter
    /// set diameter)` are dropped as lower-dimensional. (1e-10: with 1e-8, thin
    /// critical regions of width about 1e-6 were refused and left holes that the
    /// coverage check finds; `check_coverage_2d`.)
    pub min_radius: f64,
    /// Bounding box `|z_i| <= big` on the decision variables, a device of the simplex
    /// (a dual feasible start). Where a box row carries a multiplier at an optimum, the
    /// LP is reported unbounded if it has a ray, and otherwise explored again under a
    /// larger box.
    pub big: f64,
    /// Seed of the generic-point offsets (the output is a pure function of it).
    pub seed: u64,
    /// Exact simplex settings.
    pub simplex: SimplexOptions,
    /// Hard limit on processed pieces per part of the domain (protects against
    /// runaway fragmentation).
    pub max_pieces: usize,
    /// mpLPs with at least this many rows are explored in parts, in parallel
    /// (default [`PARALLEL_MIN_ROWS`]; `0` splits every problem, `usize::MAX` none).
    pub parallel_min_rows: usize,
    /// Progress lines and a final consistency check of the exploration on stderr (for
    /// diagnosing a slow or failing mpLP; `build --verbose`, `solve-mplp --verbose`).
    /// Changes nothing that is computed. Default `false`.
    pub verbose: bool,
}

impl MplpOptions {
    /// Checks every field: `min_radius` finite and >= 0, `big` finite and > 0, `max_pieces`
    /// at least 1, and the simplex options ([`SimplexOptions::validate`]).
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_compile::mplp::MplpOptions;
    ///
    /// assert!(MplpOptions::default().validate().is_ok());
    /// let mut bad = MplpOptions::default();
    /// bad.simplex.pivot_tol = 0.0;
    /// assert_eq!(
    ///     bad.validate().unwrap_err().to_string(),
    ///     "MplpOptions.simplex.pivot_tol = 0.0: a finite number > 0"
    /// );
    /// ```
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "MplpOptions";
        non_negative(S, "min_radius", self.min_radius)?;
        positive(S, "big", self.big)?;
        at_least_one(S, "max_pieces", self.max_pieces as u64)?;
        self.simplex.validate().map_err(|e| e.within(S, "simplex"))
    }
}

impl Default for MplpOptions {
    fn default() -> Self {
        Self {
            min_radius: MPLP_MIN_RADIUS,
            big: 1e7,
            seed: 0x5eed_cafe,
            simplex: SimplexOptions::default(),
            max_pieces: 2_000_000,
            parallel_min_rows: PARALLEL_MIN_ROWS,
            verbose: false,
        }
    }
}

// `verbose` is left out: the checkpoints' options hash is this text (dp/checkpoint.rs), and
// verbosity changes nothing a unit computes.
impl std::fmt::Debug for MplpOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MplpOptions")
            .field("min_radius", &self.min_radius)
            .field("big", &self.big)
            .field("seed", &self.seed)
            .field("max_pieces", &self.max_pieces)
            .field("parallel_min_rows", &self.parallel_min_rows)
            .finish()
    }
}
