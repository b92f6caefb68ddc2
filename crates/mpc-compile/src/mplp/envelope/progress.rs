//! What a running envelope reports to its caller (a build's progress display): one event per
//! refinement round, and one per merged region of a first stage.

/// One progress event of [`envelope_with_progress`](super::envelope_with_progress) or
/// [`Envelope::solution_with_progress`](super::Envelope::solution_with_progress).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EnvelopeProgress {
    /// A refinement round has evaluated every simplex of the current envelope.
    Round {
        /// Round number, from 1.
        round: usize,
        /// Simplices of the envelope (affine pieces of J̃).
        simplices: usize,
        /// Simplices whose excess over the tolerance is still positive.
        failing: usize,
        /// The largest such excess (0 when none fails).
        worst_excess: f64,
        /// Samples (exact LP solutions) so far.
        samples: usize,
        /// Seconds since the envelope started.
        seconds: f64,
    },
    /// A first-stage region is merged.
    Merged {
        /// Simplices in a region so far.
        placed: usize,
        /// Simplices with a law (the ones to place).
        simplices: usize,
        /// Regions so far.
        regions: usize,
    },
}

/// The receiver of [`EnvelopeProgress`] events (called from the thread that runs the
/// envelope, between its parallel steps).
pub type Progress<'a> = &'a (dyn Fn(EnvelopeProgress) + Sync);

/// One line: "round 3, 350 simplices, 290 above the tolerance (worst excess 1.108e0), 82
/// samples, 2.2 s" or "merged 117/2412 simplices into 100 regions".
impl std::fmt::Display for EnvelopeProgress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            EnvelopeProgress::Round {
                round,
                simplices,
                failing,
                worst_excess,
                samples,
                seconds,
            } => write!(
                f,
                "round {round}, {simplices} simplices, {failing} above the tolerance (worst \
                 excess {worst_excess:.3e}), {samples} samples, {seconds:.1} s"
            ),
            EnvelopeProgress::Merged {
                placed,
                simplices,
                regions,
            } => write!(
                f,
                "merged {placed}/{simplices} simplices into {regions} regions"
            ),
        }
    }
}
