//! A certified upper approximation of an mpLP's value function in any number of parameters:
//! the lower convex envelope of exact samples (the approximate dynamic program past two
//! states, docs/formulation.md §6).
//!
//! 1. The feasible parameter set X is approximated from inside by the convex hull of support
//!    points, X̃ ⊆ X ([`set`]); with the facet budget not reached, X̃ = X.
//! 2. The LP is solved at X̃'s vertices and its centroid; sample i keeps the optimal decision
//!    v_i and the value J_i.
//! 3. The simplices are the lower facets of the hull of the lifted samples (z_i, J_i)
//!    ([`ConvexHull`] in one dimension more, with one point far above to close it). On a
//!    simplex the interpolation of the vertices' decisions is feasible (the LP's feasible set
//!    is convex jointly in (z, v)) and costs at most the interpolated value, which is ≥ J
//!    (J is convex). So J̃ = the max of the simplices' affine interpolants is an upper bound
//!    of J on X̃, with one affine piece per simplex.
//! 4. A simplex is accepted when `max Σ λ_i J_i − J(Σ λ_i z_i) − max(a, r·J) ≤ 0` (one LP,
//!    [`lp::excess`]); otherwise its maximiser becomes a sample and the hull grows by it,
//!    until every simplex is accepted or the simplex budget is reached.
//! 5. The certified absolute bound on J̃ − J over X̃ is the largest over the simplices of
//!    `max(a, r·max_i J_i)` (accepted; J̃ ≤ J + max(a, r·J) there) or the plain gap (not
//!    accepted), plus how far any interpolant rises above a sample (round-off of the
//!    triangulation; J̃ is the max of all of them).
//!
//! For two parameters the first stage keeps its own method ([`super::approximate`]: the same
//! envelope in the plane, with merging into polygons); this module serves nz ≥ 3, where the
//! exact value functions of the intermediate stages have too many pieces.

mod certify;
mod cover;
mod laws;
mod lp;
mod merge;
mod progress;
mod set;

pub use certify::{certify_solution, certify_stage, StageCertificate};
pub use progress::{EnvelopeProgress, Progress};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{CriticalRegion, Mplp, MplpSolution, MplpStats, RowScreening};
use crate::dense::{dot, solve_square};
use crate::geometry::{ConvexHull, HPolytope, Insertion};
use crate::options::{non_negative, OptionsError};

/// Distance (relative to the lifted samples' scale) within which a lifted sample counts as
/// on the envelope: round-off of the hull's planes, far below any tolerance of the value.
const LIFT_ON_FACET: f64 = 1e-11;
/// A lower facet's unit normal has its value component below minus this, i.e. its value
/// gradient is below 1e9 (the others are the cone to the point above and the vertical facets
/// over X̃'s boundary; a sample on that boundary, below the lifted boundary, makes vertical
/// facets whose computed normal has a value component of round-off size).
const LOWER_NORMAL: f64 = 1e-6;
/// Each round inserts the worst points of the failing simplices whose excess is at least this
/// fraction of the worst (as the two-parameter method does).
const INSERT_FRACTION: f64 = 0.2;
/// With [`EnvelopeOptions::cover`], the refinement aims at this share of the tolerance and
/// leaves the rest to the cover's raised pieces: on a three- and four-state stage a half
/// gives about ten times fewer pieces than the envelope's own for 1.5 times the simplices.
const COVER_REFINE_SHARE: f64 = 0.5;
/// Affine pieces of J̃ whose coefficients round to the same multiple of this are one piece
/// (the interpolants of one affine part of J agree to round-off, ~1e-12 on the problems here).
const PIECE_GRID: f64 = 1e-9;
/// Samples closer than this (relative to X̃'s diameter) are one sample.
const MIN_SPACING: f64 = 1e-9;
/// Pivot floor of the interpolation systems (relative to the simplex's scale): below it the
/// simplex is degenerate and its affine law is not defined.
const INTERPOLATION_PIVOT: f64 = 1e-13;

/// An affine piece `(a, b)` of J̃: `a'z + b`.
type ValuePiece = (Vec<f64>, f64);
/// A sample's point (pulled inwards if needed), optimal decision and value.
type PlacedSample = (Vec<f64>, Vec<f64>, f64);

/// Settings of [`envelope`].
#[derive(Clone, Debug, PartialEq)]
pub struct EnvelopeOptions {
    /// Accept a simplex whose cost exceeds the optimum by at most this (absolute).
    pub tolerance_abs: f64,
    /// Accept a simplex whose cost is at most (1 + this) × the optimum everywhere on it.
    pub tolerance_rel: f64,
    /// Largest number of simplices of the envelope.
    pub max_simplices: usize,
    /// Largest number of simplicial facets of the inner feasible set.
    pub max_set_facets: usize,
    /// Replace J̃'s pieces by a greedy cover of raised pieces ([`cover`]): fewer epigraph
    /// rows for the stage before, within what the simplices' gaps leave of the tolerance
    /// (intermediate stages; the first stage keeps one law per simplex).
    pub cover: bool,
    /// First stage: when a region's law extends to no neighbour, fit a law to the region and
    /// a neighbour ([`merge`]).
    pub fit_laws: bool,
    /// First stage: the region membership tolerance of the table the runtime reads (a
    /// distance in ẑ; f64 tables 1e-9, f32 tables 1e-5). A thin simplex narrower than half of
    /// it on which no neighbour's law holds gets no region: the neighbours' regions, extended
    /// by the tolerance, cover it ([`laws`]).
    pub membership_tolerance: f64,
}

impl EnvelopeOptions {
    /// Both tolerances finite and ≥ 0 and not both 0; budgets at least nz + 1 simplices and
    /// 2 facets.
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "EnvelopeOptions";
        non_negative(S, "tolerance_abs", self.tolerance_abs)?;
        non_negative(S, "tolerance_rel", self.tolerance_rel)?;
        if self.tolerance_abs == 0.0 && self.tolerance_rel == 0.0 {
            return Err(OptionsError::new(
                S,
                "tolerance_abs",
                self.tolerance_abs,
                "> 0 when tolerance_rel is 0",
            ));
        }
        if self.max_simplices < 1 {
            return Err(OptionsError::new(
                S,
                "max_simplices",
                self.max_simplices,
                "at least 1",
            ));
        }
        if !(self.membership_tolerance > 0.0 && self.membership_tolerance.is_finite()) {
            return Err(OptionsError::new(
                S,
                "membership_tolerance",
                self.membership_tolerance,
                "finite and > 0",
            ));
        }
        if self.max_set_facets < 2 {
            return Err(OptionsError::new(
                S,
                "max_set_facets",
                self.max_set_facets,
                "at least 2",
            ));
        }
        Ok(())
    }
}

/// What the envelope reached.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct EnvelopeReport {
    /// Simplices of the envelope (affine pieces of J̃ before duplicates are merged).
    pub simplices: usize,
    /// Distinct affine pieces of J̃.
    pub pieces: usize,
    /// Samples (exact LP solutions).
    pub samples: usize,
    /// Vertices of the inner feasible set.
    pub set_vertices: usize,
    /// Rows of the inner feasible set.
    pub set_rows: usize,
    /// Whether the inner feasible set is the feasible set (every facet supports it).
    pub set_exact: bool,
    /// Largest support gap of the inner set's facets (0 when exact).
    pub set_gap: f64,
    /// Refinement rounds.
    pub rounds: usize,
    /// Simplices accepted by the lower planes of J at their vertices, without their excess
    /// LP over the mpLP's rows.
    #[serde(default)]
    pub by_planes: usize,
    /// LPs solved.
    pub lps: usize,
    /// Whether every simplex met the tolerance (false: the budget was reached, or the
    /// refinement stalled).
    pub within_tolerance: bool,
    /// The refinement stopped because no failing simplex's worst point could be inserted.
    pub stalled: bool,
    /// Largest plain gap `max J̃ − J` over the simplices not within tolerance (0 if none).
    pub worst_failing_gap: f64,
    /// Certified: `0 <= J̃ − J <= bound_abs` on X̃.
    pub bound_abs: f64,
    /// Largest rise of any affine piece above a sample (round-off of the triangulation;
    /// part of `bound_abs`).
    pub interpolation_slack: f64,
    /// Seconds.
    pub seconds: f64,
    /// The independent check of every simplex (`build --certify`), when run.
    // Written always: the checkpoints' encoding (bincode) is not self-describing.
    #[serde(default)]
    pub certificate: Option<StageCertificate>,
}

/// Why no envelope was computed.
#[derive(Debug, thiserror::Error)]
pub enum EnvelopeError {
    /// The feasible set is empty.
    #[error("the feasible set is empty")]
    EmptySet,
    /// The feasible set has no interior.
    #[error("the feasible set spans {rank} dimensions only (no interior)")]
    FlatSet {
        /// Dimensions spanned by the support points.
        rank: usize,
    },
    /// An LP failed.
    #[error("LP failure: {0}")]
    Lp(String),
    /// Equality rows or a parameter term in the cost (the DP's stages have neither).
    #[error("the envelope method supports mpLPs without equality rows and without a parameter term d'x in the cost")]
    Unsupported,
    /// An option outside its domain.
    #[error("options: {0}")]
    Options(#[from] OptionsError),
}

/// The envelope: samples, simplices (sample indices, nz + 1 each), the inner feasible set
/// and the report.
#[derive(Clone, Debug)]
pub struct Envelope {
    /// Sample points z_i.
    pub points: Vec<Vec<f64>>,
    /// Optimal values J_i.
    pub values: Vec<f64>,
    /// Optimal decisions v_i.
    pub decisions: Vec<Vec<f64>>,
    /// Simplices of the envelope: nz + 1 sample indices each, ascending.
    pub simplices: Vec<Vec<usize>>,
    /// X̃, as rows.
    pub set: HPolytope,
    /// J̃'s affine pieces `(a, b)`: J̃(z) = max a'z + b.
    pub pieces: Vec<(Vec<f64>, f64)>,
    /// What was reached.
    pub report: EnvelopeReport,
    /// The rows near active at each sample (where its simplices' excess LPs start).
    active: Vec<Vec<usize>>,
    /// A lower plane of J at each sample, when its multipliers give one.
    planes: Vec<Option<lp::Plane>>,
}

/// A simplex's interpolation: barycentric coordinates as an affine map of z, and the value.
pub(super) struct Interpolation {
    /// `λ(z) = L [z; 1]`: (nz + 1) rows of nz + 1 entries.
    pub(super) lambda: Vec<Vec<f64>>,
    /// `J̃(z) = a'z + b` on the simplex.
    pub(super) value_a: Vec<f64>,
    pub(super) value_b: f64,
}

impl Envelope {
    /// What the first stage's approximation record says of this envelope used as an explicit
    /// solution: the cost of each region's law exceeds the optimum by at most
    /// `max(bound_abs, bound_rel · J*)`, with (a, r) when every simplex met the tolerance and
    /// the absolute part raised to the worst plain gap otherwise.
    pub fn first_stage_report(&self, options: &EnvelopeOptions) -> super::ApproximationReport {
        let r = &self.report;
        super::ApproximationReport {
            regions: r.simplices,
            triangles: r.simplices,
            samples: r.samples,
            polygon_vertices: r.set_vertices,
            rounds: r.rounds,
            lps: r.lps,
            bound_abs: options.tolerance_abs.max(r.worst_failing_gap),
            bound_rel: options.tolerance_rel,
            worst_failing_gap: r.worst_failing_gap,
            within_tolerance: r.within_tolerance,
            stalled: r.stalled,
            seconds: r.seconds,
            merge_seconds: 0.0,
            merge_lp_failures: 0,
        }
    }

    /// The sample at the centroid of X̃'s vertices: (point, optimal decision).
    pub fn centre_sample(&self) -> (Vec<f64>, Vec<f64>) {
        let c = self.report.set_vertices;
        (self.points[c].clone(), self.decisions[c].clone())
    }

    fn interpolation(&self, s: &[usize]) -> Option<Interpolation> {
        let n = self.points[0].len();
        let k = n + 1;
        // M = [z_0 … z_n; 1 … 1] (k × k), λ = M⁻¹ [z; 1]: solve M X = I column by column.
        let mut m = vec![0.0; k * k];
        for (col, &i) in s.iter().enumerate() {
            for row in 0..n {
                m[row * k + col] = self.points[i][row];
            }
            m[n * k + col] = 1.0;
        }
        let scale = m.iter().fold(1.0f64, |a, b| a.max(b.abs()));
        let mut inverse = vec![vec![0.0; k]; k];
        for e in 0..k {
            let mut rhs = vec![0.0; k];
            rhs[e] = 1.0;
            let x = solve_square(m.clone(), rhs, k, INTERPOLATION_PIVOT * scale)?;
            for (i, xi) in x.into_iter().enumerate() {
                inverse[i][e] = xi;
            }
        }
        let mut value_a = vec![0.0; n];
        let mut value_b = 0.0;
        for (row, &i) in inverse.iter().zip(s) {
            for (a, l) in value_a.iter_mut().zip(row) {
                *a += self.values[i] * l;
            }
            value_b += self.values[i] * row[n];
        }
        Some(Interpolation {
            lambda: inverse,
            value_a,
            value_b,
        })
    }

    /// For each sample, the samples on a simplex with it (itself included), ascending: whose
    /// lower planes bound J around it.
    fn samples_around(&self) -> Vec<Vec<usize>> {
        let mut next: Vec<Vec<usize>> = vec![Vec::new(); self.points.len()];
        for s in &self.simplices {
            for &i in s {
                next[i].extend(s.iter().copied());
            }
        }
        for n in &mut next {
            n.sort_unstable();
            n.dedup();
        }
        next
    }

    /// J̃'s affine pieces `(a, b)`.
    pub fn value_pieces(&self) -> Vec<(Vec<f64>, f64)> {
        self.pieces.clone()
    }

    /// The simplices' interpolants, exact duplicates once, and for each simplex the index of
    /// its interpolant (None for a degenerate simplex, which has no interior).
    fn interpolants(&self) -> (Vec<ValuePiece>, Vec<Option<usize>>) {
        // Where J is affine the envelope cuts it into many simplices with one affine function
        // up to round-off: their pieces are one, with the largest constant (so J̃ stays an
        // upper bound; the rise over the samples is measured after this, in the bound).
        let mut by_gradient: std::collections::BTreeMap<Vec<i64>, usize> = Default::default();
        let mut pieces: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut piece_of = Vec::with_capacity(self.simplices.len());
        for s in &self.simplices {
            let Some(i) = self.interpolation(s) else {
                piece_of.push(None);
                continue;
            };
            let key: Vec<i64> = i
                .value_a
                .iter()
                .chain([&i.value_b])
                .map(|v| (v / PIECE_GRID).round() as i64)
                .collect();
            match by_gradient.get(&key) {
                Some(&k) => {
                    pieces[k].1 = pieces[k].1.max(i.value_b);
                    piece_of.push(Some(k));
                }
                None => {
                    by_gradient.insert(key, pieces.len());
                    piece_of.push(Some(pieces.len()));
                    pieces.push((i.value_a, i.value_b));
                }
            }
        }
        (pieces, piece_of)
    }

    /// The explicit solution: the simplices with their laws ([`laws`]: the interpolated
    /// decision, or a neighbour's law on a thin simplex), merged into convex regions that
    /// share one law ([`merge`]); X̃ as the feasible set. `screening`: `p`'s Pólya row groups,
    /// as for [`envelope`].
    pub fn solution(
        &self,
        p: &Mplp,
        screening: Option<&RowScreening>,
        options: &EnvelopeOptions,
    ) -> Result<MplpSolution, EnvelopeError> {
        self.solution_with_progress(p, screening, options, &|_| {})
    }

    /// [`Envelope::solution`], reporting each merged region to `progress`.
    pub fn solution_with_progress(
        &self,
        p: &Mplp,
        screening: Option<&RowScreening>,
        options: &EnvelopeOptions,
        progress: Progress<'_>,
    ) -> Result<MplpSolution, EnvelopeError> {
        let interpolations: Vec<Option<Interpolation>> = self
            .simplices
            .iter()
            .map(|s| self.interpolation(s))
            .collect();
        let test = laws::LawTest::new(self, p, screening, options)?;
        let chosen = laws::choose(self, &interpolations, &test, options);
        let scale = self
            .points
            .iter()
            .flatten()
            .fold(1.0f64, |m, v| m.max(v.abs()));
        let merged = merge::merge(
            self,
            &interpolations,
            &chosen,
            &test,
            scale,
            options.fit_laws,
            progress,
        );
        let mut regions = Vec::with_capacity(merged.len());
        let mut value_pieces = Vec::with_capacity(merged.len());
        for region in merged {
            let law = region.law;
            value_pieces.push((law.value_a.clone(), law.value_b));
            regions.push(CriticalRegion {
                a: region.a,
                b: region.b,
                gain: law.gain,
                offset: law.offset,
                value_a: law.value_a,
                value_b: law.value_b,
                basis: Vec::new(),
            });
        }
        Ok(MplpSolution {
            regions,
            feasible_set: self.set.clone(),
            value_pieces,
            stats: MplpStats::default(),
        })
    }
}

/// The certified envelope of `p`'s value function ([module docs](self)).
/// `screening`: the Pólya row groups of `p` (the LPs then skip the groups whose generators
/// hold; the same answers).
pub fn envelope(
    p: &Mplp,
    screening: Option<&RowScreening>,
    options: &EnvelopeOptions,
) -> Result<Envelope, EnvelopeError> {
    envelope_with_progress(p, screening, options, &|_| {})
}

/// [`envelope`], reporting each refinement round to `progress`.
pub fn envelope_with_progress(
    p: &Mplp,
    screening: Option<&RowScreening>,
    options: &EnvelopeOptions,
    progress: Progress<'_>,
) -> Result<Envelope, EnvelopeError> {
    let started = std::time::Instant::now();
    options.validate()?;
    let n = p.nx();
    if !p.aeq.is_empty() || p.d.iter().any(|&v| v != 0.0) {
        return Err(EnvelopeError::Unsupported);
    }
    let lps = lp::Lps::new(p, screening)?;
    let inner = set::inner_set(&lps, n, options.max_set_facets)?;
    let mut lp_count = inner.lps;
    let mut vertices: Vec<usize> = inner
        .hull
        .facet_ids()
        .flat_map(|f| inner.hull.facet(f).vertices.clone())
        .collect();
    vertices.sort_unstable();
    vertices.dedup();
    let corners: Vec<Vec<f64>> = vertices
        .iter()
        .map(|&i| inner.hull.points()[i].clone())
        .collect();
    let centroid: Vec<f64> = (0..n)
        .map(|k| corners.iter().map(|c| c[k]).sum::<f64>() / corners.len() as f64)
        .collect();
    // The LP at every vertex and at the centroid; a vertex is feasible up to round-off, so
    // pull it inwards when its LP says otherwise.
    let solved: Vec<Result<PlacedSample, EnvelopeError>> = corners
        .par_iter()
        .chain([&centroid])
        .map(|z| {
            if let Some((v, j)) = lps.at(z)? {
                return Ok((z.clone(), v, j));
            }
            let pulled: Vec<f64> = z
                .iter()
                .zip(&centroid)
                .map(|(a, c)| a + 1e-9 * (c - a))
                .collect();
            let (v, j) = lps.at(&pulled)?.ok_or(EnvelopeError::EmptySet)?;
            Ok((pulled, v, j))
        })
        .collect();
    lp_count += solved.len();
    let mut env = Envelope {
        points: Vec::new(),
        values: Vec::new(),
        decisions: Vec::new(),
        simplices: Vec::new(),
        set: inner.polytope.clone(),
        pieces: Vec::new(),
        active: Vec::new(),
        planes: Vec::new(),
        report: EnvelopeReport {
            set_vertices: corners.len(),
            set_rows: inner.polytope.len(),
            set_exact: inner.exact,
            set_gap: inner.gap,
            ..Default::default()
        },
    };
    // The rows near active at each sample: where the excess LPs of its simplices start.
    let mut active: Vec<Vec<usize>> = Vec::new();
    for s in solved {
        let (z, v, j) = s?;
        active.push(lps.near_active(&v, &z));
        env.points.push(z);
        env.decisions.push(v);
        env.values.push(j);
    }
    // A lower plane of J at each sample: a simplex whose excess over these planes is within
    // the tolerance is accepted without its excess LP over the mpLP's rows.
    let mut planes: Vec<Option<lp::Plane>> = env
        .points
        .par_iter()
        .zip(&active)
        .map(|(z, rows)| lps.plane(z, rows))
        .collect();
    // The lifted hull: samples (z_i, J_i) and one point far above the centroid, so that the
    // hull is the lower envelope plus a cone to that point.
    let (lo, hi) = env
        .values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let lift_scale = inner.scale.max(hi - lo).max(1.0);
    let mut lifted: Vec<Vec<f64>> = env
        .points
        .iter()
        .zip(&env.values)
        .map(|(z, j)| z.iter().copied().chain([*j]).collect())
        .collect();
    let apex = env.points.len();
    lifted.push(
        centroid
            .iter()
            .copied()
            .chain([hi + 10.0 * lift_scale])
            .collect(),
    );
    let mut hull = ConvexHull::new(n + 1, &lifted, LIFT_ON_FACET * lift_scale)
        .map_err(|e| EnvelopeError::Lp(format!("lifted hull: {e}")))?;
    // The lower facets, as sample indices (the hull's indices past the apex are one more).
    let lower = |hull: &ConvexHull| -> Vec<Vec<usize>> {
        hull.facet_ids()
            .filter(|&f| {
                let facet = hull.facet(f);
                !facet.vertices.contains(&apex) && facet.normal[n] < -LOWER_NORMAL
            })
            .map(|f| {
                hull.facet(f)
                    .vertices
                    .iter()
                    .map(|&h| if h < apex { h } else { h - 1 })
                    .collect()
            })
            .collect()
    };
    // The union of the vertices' near-active rows.
    let hint_of = |active: &[Vec<usize>], s: &[usize]| -> Vec<usize> {
        let mut rows: Vec<usize> = s.iter().flat_map(|&i| active[i].iter().copied()).collect();
        rows.sort_unstable();
        rows.dedup();
        rows
    };
    // Excess of each simplex evaluated so far, by its vertex set.
    let mut excess: std::collections::BTreeMap<Vec<usize>, (f64, Vec<f64>)> = Default::default();
    let share = if options.cover {
        COVER_REFINE_SHARE
    } else {
        1.0
    };
    let (a, r) = (options.tolerance_abs * share, options.tolerance_rel * share);
    let (full_a, full_r) = (options.tolerance_abs, options.tolerance_rel);
    loop {
        env.report.rounds += 1;
        let live = lower(&hull);
        let new: Vec<&Vec<usize>> = live.iter().filter(|s| !excess.contains_key(*s)).collect();
        // The samples next to each sample (on a common simplex): their planes bound J on
        // the simplices around it.
        let mut next: Vec<Vec<usize>> = vec![Vec::new(); env.points.len()];
        for s in &live {
            for &i in s {
                next[i].extend(s.iter().copied());
            }
        }
        for n in &mut next {
            n.sort_unstable();
            n.dedup();
        }
        type Found = Result<((f64, Vec<f64>), bool), EnvelopeError>;
        let solved: Vec<Found> = new
            .par_iter()
            .map(|s| {
                let z: Vec<Vec<f64>> = s.iter().map(|&i| env.points[i].clone()).collect();
                let j: Vec<f64> = s.iter().map(|&i| env.values[i]).collect();
                let mut around: Vec<usize> =
                    s.iter().flat_map(|&i| next[i].iter().copied()).collect();
                around.sort_unstable();
                around.dedup();
                let near: Vec<&lp::Plane> =
                    around.iter().filter_map(|&i| planes[i].as_ref()).collect();
                if let Some(e) = lp::excess_by_planes(&z, &j, &near, a, r) {
                    if e.0 <= 0.0 {
                        return Ok((e, true));
                    }
                }
                let e = exact_excess(&lps, &env, &active, s, a, r)?;
                Ok((e, false))
            })
            .collect();
        let new: Vec<Vec<usize>> = new.into_iter().cloned().collect();
        for (s, e) in new.into_iter().zip(solved) {
            let (e, by_planes) = e?;
            if by_planes {
                env.report.by_planes += 1;
            } else {
                lp_count += 1;
            }
            excess.insert(s, e);
        }
        let mut failing: Vec<(f64, Vec<usize>)> = live
            .iter()
            .filter_map(|s| {
                let e = excess[s].0;
                (e > 0.0).then(|| (e, s.clone()))
            })
            .collect();
        progress(EnvelopeProgress::Round {
            round: env.report.rounds,
            simplices: live.len(),
            failing: failing.len(),
            worst_excess: failing.iter().fold(0.0, |m: f64, (e, _)| m.max(*e)),
            samples: env.points.len(),
            seconds: started.elapsed().as_secs_f64(),
        });
        if failing.is_empty() || live.len() >= options.max_simplices {
            env.report.within_tolerance = failing.is_empty();
            break;
        }
        failing.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
        let worst = failing[0].0;
        // The worst points: solved in parallel, inserted in order.
        let chosen: Vec<&(f64, Vec<usize>)> = failing
            .iter()
            .take_while(|(e, _)| *e >= INSERT_FRACTION * worst)
            .collect();
        let points: Vec<Vec<f64>> = chosen
            .iter()
            .map(|(_, s)| {
                let lambda = &excess[s].1;
                (0..n)
                    .map(|k| {
                        s.iter()
                            .zip(lambda)
                            .map(|(&i, l)| l * env.points[i][k])
                            .sum()
                    })
                    .collect()
            })
            .collect();
        // Centroids of the chosen simplices: when no worst point can be inserted (each on a
        // face or an edge where round-off refuses it), the points halfway from each worst
        // point to its simplex's centroid are tried, inside the simplex.
        let centroids: Vec<Vec<f64>> = chosen
            .iter()
            .map(|(_, s)| {
                (0..n)
                    .map(|k| s.iter().map(|&i| env.points[i][k]).sum::<f64>() / s.len() as f64)
                    .collect()
            })
            .collect();
        let mut inserted = 0;
        for attempt in 0..2 {
            let tried: Vec<Vec<f64>> = if attempt == 0 {
                points.clone()
            } else {
                points
                    .iter()
                    .zip(&centroids)
                    .map(|(z, c)| z.iter().zip(c).map(|(a, b)| 0.5 * (a + b)).collect())
                    .collect()
            };
            let samples: Vec<Result<Option<lp::Sample>, EnvelopeError>> =
                tried.par_iter().map(|z| lps.at(z)).collect();
            lp_count += samples.len();
            for (z, sample) in tried.into_iter().zip(samples) {
                let Some((v, j)) = sample? else {
                    continue;
                };
                if lower(&hull).len() + n > options.max_simplices {
                    break;
                }
                // A point on an existing sample (up to round-off) is not a new sample.
                let near = env.points.iter().any(|q| {
                    q.iter()
                        .zip(&z)
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f64>()
                        .sqrt()
                        <= MIN_SPACING * inner.scale
                });
                if near {
                    continue;
                }
                let lifted: Vec<f64> = z.iter().copied().chain([j]).collect();
                if let Insertion::Added { .. } = hull.insert(lifted) {
                    inserted += 1;
                }
                // The hull keeps every point it is given: the samples keep its indices.
                active.push(lps.near_active(&v, &z));
                planes.push(lps.plane(&z, active.last().expect("pushed")));
                env.points.push(z);
                env.values.push(j);
                env.decisions.push(v);
            }
            if inserted > 0 {
                break;
            }
        }
        if inserted == 0 {
            env.report.within_tolerance = false;
            env.report.stalled = lower(&hull).len() + n <= options.max_simplices;
            break;
        }
    }
    env.simplices = lower(&hull);
    // Per simplex, the certified `max (p_s − J)`: from the excess over the tolerance when
    // accepted (p_s − J <= max(a, r·J) + excess <= max(a, r·max J_i) + excess), its plain gap
    // when not; and the bound it may reach, max(a, r·max J_i).
    let target: Vec<f64> = env
        .simplices
        .iter()
        .map(|s| {
            let top = s
                .iter()
                .map(|&i| env.values[i])
                .fold(f64::NEG_INFINITY, f64::max);
            full_a.max(full_r * top)
        })
        .collect();
    let failing: Vec<usize> = (0..env.simplices.len())
        .filter(|&k| excess[&env.simplices[k]].0 > 0.0)
        .collect();
    let gaps: Vec<Result<Option<lp::Excess>, EnvelopeError>> = failing
        .par_iter()
        .map(|&k| {
            let s = &env.simplices[k];
            let z: Vec<Vec<f64>> = s.iter().map(|&i| env.points[i].clone()).collect();
            let j: Vec<f64> = s.iter().map(|&i| env.values[i]).collect();
            lps.excess(&z, &j, 0.0, 0.0, &hint_of(&active, s))
        })
        .collect();
    lp_count += gaps.len();
    let mut gap: Vec<f64> = env
        .simplices
        .iter()
        .zip(&target)
        .map(|(s, t)| share * t + excess[s].0)
        .collect();
    for (&k, g) in failing.iter().zip(gaps) {
        let (plain, _) = g?.ok_or_else(|| {
            EnvelopeError::Lp("excess LP infeasible on a simplex of samples".into())
        })?;
        gap[k] = plain;
        env.report.worst_failing_gap = env.report.worst_failing_gap.max(plain);
    }
    let (candidates, piece_of) = env.interpolants();
    if options.cover {
        let kept: Vec<usize> = (0..env.simplices.len())
            .filter(|&k| piece_of[k].is_some())
            .collect();
        let simplices: Vec<Vec<usize>> = kept.iter().map(|&k| env.simplices[k].clone()).collect();
        let covered = cover::cover(&cover::Envelope {
            points: &env.points,
            values: &env.values,
            simplices: &simplices,
            pieces: &candidates,
            piece_of: &kept.iter().filter_map(|&k| piece_of[k]).collect::<Vec<_>>(),
            gap: &kept.iter().map(|&k| gap[k]).collect::<Vec<_>>(),
            target: &kept.iter().map(|&k| target[k]).collect::<Vec<_>>(),
        });
        env.report.bound_abs = covered.bound;
        env.pieces = covered.pieces;
    } else {
        // The bound: per simplex max(a, r·max J_i) when accepted, its plain gap when not.
        let bound = env
            .simplices
            .iter()
            .zip(target.iter().zip(&gap))
            .map(|(s, (t, g))| if excess[s].0 > 0.0 { *g } else { *t })
            .fold(0.0f64, f64::max);
        // J̃ is the max of every simplex's interpolant: how far any rises above a sample.
        let slack: f64 = candidates
            .par_iter()
            .map(|(ga, gb)| {
                env.points
                    .iter()
                    .zip(&env.values)
                    .map(|(z, j)| dot(ga, z) + gb - j)
                    .fold(0.0f64, f64::max)
            })
            .reduce(|| 0.0, f64::max);
        env.report.interpolation_slack = slack;
        env.report.bound_abs = bound + slack;
        env.pieces = candidates;
    }
    env.report.simplices = env.simplices.len();
    env.report.pieces = env.pieces.len();
    env.report.samples = env.points.len();
    env.report.lps = lp_count;
    env.report.seconds = started.elapsed().as_secs_f64();
    env.active = active;
    env.planes = planes;
    Ok(env)
}

/// The excess LP of the simplex `s` of samples, started from its vertices' near-active rows.
fn exact_excess(
    lps: &lp::Lps<'_>,
    env: &Envelope,
    active: &[Vec<usize>],
    s: &[usize],
    a: f64,
    r: f64,
) -> Result<lp::Excess, EnvelopeError> {
    let z: Vec<Vec<f64>> = s.iter().map(|&i| env.points[i].clone()).collect();
    let j: Vec<f64> = s.iter().map(|&i| env.values[i]).collect();
    let mut hint: Vec<usize> = s.iter().flat_map(|&i| active[i].iter().copied()).collect();
    hint.sort_unstable();
    hint.dedup();
    lps.excess(&z, &j, a, r, &hint)?
        .ok_or_else(|| EnvelopeError::Lp("excess LP infeasible on a simplex of samples".into()))
}

#[cfg(test)]
mod tests;
