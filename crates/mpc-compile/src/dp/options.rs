//! Options of a build, and the approximate first stage's options read from the spec.

use super::limits::{
    DEFAULT_MAX_BOX_CORNERS, DEFAULT_MAX_MEMORY, DEFAULT_MAX_STAGE_ROWS, DEFAULT_MAX_WORK,
};
use super::Checkpoints;
use crate::mplp::{self, MplpOptions};
use crate::options::{at_least_one, positive, OptionsError};
use crate::spec::Problem;

/// Options of [`compile`](super::compile).
#[derive(Clone, Debug)]
pub struct CompileOptions {
    /// mpLP options used for every stage.
    pub mplp: MplpOptions,
    /// Keep each stage's mpLP in the result (for `--export-mplp`).
    pub keep_stage_mplps: bool,
    /// Screen the Pólya row groups by their coefficients ([`RowScreening`](mplp::RowScreening));
    /// `false` reads every row in every LP: the solution is the same, found more slowly (for
    /// cross-checks and benchmarks; `build --no-row-screening`). Default `true`.
    pub row_screening: bool,
    /// Explore the critical regions of the intermediate stages (N−1 … 1) instead of
    /// their value functions ([`mplp::solve_value_function`]); the cost-to-go is
    /// the same function. For cross-checks.
    pub intermediate_partitions: bool,
    /// Largest number of Pólya rows (before reduction) a stage may generate; a
    /// larger stage is refused with
    /// [`CompileError::TooManyRows`](super::CompileError::TooManyRows) before any memory is
    /// committed to it.
    pub max_stage_rows: usize,
    /// Largest estimated memory (bytes) of one stage LP
    /// ([`StageBuilder::memory_estimate`](super::StageBuilder::memory_estimate)); a larger
    /// stage is refused with [`CompileError::TooMuchMemory`](super::CompileError::TooMuchMemory)
    /// before any row is made.
    pub max_memory: u64,
    /// Largest work of one LP solve of a stage
    /// ([`StageBuilder::lp_work_estimate`](super::StageBuilder::lp_work_estimate)); more is
    /// refused with [`CompileError::TooMuchWork`](super::CompileError::TooMuchWork) before any
    /// row is made.
    pub max_work: f64,
    /// Largest number of corners of the mpLP parameter box (2^nz); more is refused with
    /// [`CompileError::TooManyBoxCorners`](super::CompileError::TooManyBoxCorners) before the
    /// first stage.
    pub max_box_corners: u64,
    /// Certify every first-stage region ([`mplp::certify_screened`], or
    /// [`mplp::certify_approximation`] for an approximate first stage) and put the
    /// certificate in the report.
    pub certify: bool,
    /// Write an approximate table whose region budget was reached before the tolerance,
    /// with the bound it reached, instead of failing.
    pub accept_bound: bool,
    /// Work directory of checkpoints (one file per finished (stage, piece) unit), or none.
    pub checkpoints: Option<Checkpoints>,
}

impl Default for CompileOptions {
    fn default() -> Self {
        Self {
            mplp: MplpOptions::default(),
            keep_stage_mplps: false,
            row_screening: true,
            intermediate_partitions: false,
            max_stage_rows: DEFAULT_MAX_STAGE_ROWS,
            max_memory: DEFAULT_MAX_MEMORY,
            max_work: DEFAULT_MAX_WORK,
            max_box_corners: DEFAULT_MAX_BOX_CORNERS,
            certify: false,
            accept_bound: false,
            checkpoints: None,
        }
    }
}

impl CompileOptions {
    /// Checks every field: the mpLP options ([`MplpOptions::validate`]), the limits
    /// `max_stage_rows`, `max_memory` and `max_box_corners` at least 1 and `max_work` finite
    /// and > 0. Called first by [`compile`](super::compile) (through
    /// [`backward_pass`](super::backward_pass)) and [`run_part`](super::jobs::run_part).
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_compile::dp::CompileOptions;
    ///
    /// assert!(CompileOptions::default().validate().is_ok());
    /// let bad = CompileOptions { max_work: f64::NAN, ..CompileOptions::default() };
    /// assert_eq!(
    ///     bad.validate().unwrap_err().to_string(),
    ///     "CompileOptions.max_work = NaN: a finite number > 0"
    /// );
    /// ```
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "CompileOptions";
        self.mplp.validate().map_err(|e| e.within(S, "mplp"))?;
        at_least_one(S, "max_stage_rows", self.max_stage_rows as u64)?;
        at_least_one(S, "max_memory", self.max_memory)?;
        positive(S, "max_work", self.max_work)?;
        at_least_one(S, "max_box_corners", self.max_box_corners)
    }
}

/// The approximate first stage's options of `problem`, when it has one.
pub(super) fn approximation_options(problem: &Problem) -> Option<mplp::ApproximationOptions> {
    problem
        .approximation
        .as_ref()
        .map(|a| mplp::ApproximationOptions {
            tolerance_abs: a.tolerance_abs,
            tolerance_rel: a.tolerance_rel,
            max_regions: a.max_regions,
            initial_points: match problem.z_ref.as_slice() {
                [x, y] => vec![[*x, *y]],
                _ => Vec::new(),
            },
        })
}

/// The first stage's envelope settings past two states: the spec's tolerances, `max_regions`
/// simplices, `max_set_facets` facets of its inner feasible set.
pub(super) fn first_stage_envelope_options(
    problem: &Problem,
    first: &mplp::ApproximationOptions,
) -> mplp::envelope::EnvelopeOptions {
    mplp::envelope::EnvelopeOptions {
        tolerance_abs: first.tolerance_abs,
        tolerance_rel: first.tolerance_rel,
        max_simplices: first.max_regions,
        max_set_facets: problem
            .approximation
            .as_ref()
            .map_or(crate::spec::DEFAULT_MAX_SET_FACETS, |a| a.max_set_facets),
        cover: false,
        fit_laws: problem
            .approximation
            .as_ref()
            .is_some_and(|a| a.merge == crate::spec::FirstStageMerge::Fit),
        membership_tolerance: match problem.precision {
            mpc_runtime::Precision::F64 => crate::tolerances::TABLE_REGION_MEMBERSHIP,
            mpc_runtime::Precision::F32 => crate::tolerances::TABLE_REGION_MEMBERSHIP_F32,
        },
    }
}

/// The envelope settings of an intermediate stage, when the spec approximates them (nz ≥ 3).
pub(super) fn stage_envelope_options(problem: &Problem) -> Option<mplp::envelope::EnvelopeOptions> {
    let a = problem.approximation.as_ref()?;
    crate::spec::Approximation::approximates_stages(problem.nz).then_some(
        mplp::envelope::EnvelopeOptions {
            tolerance_abs: a.tolerance_abs,
            tolerance_rel: a.tolerance_rel,
            max_simplices: a.max_stage_pieces,
            max_set_facets: a.max_set_facets,
            cover: true,
            fit_laws: false,
            // (Intermediate stages have no regions.)
            membership_tolerance: crate::tolerances::TABLE_REGION_MEMBERSHIP,
        },
    )
}
