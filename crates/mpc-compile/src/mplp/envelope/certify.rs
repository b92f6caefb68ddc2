//! Independent checks of the envelope method's results (`build --certify`), by clarabel rather
//! than the construction's simplex, from the stored numbers only:
//! - an explicit solution (the first stage past two states): at every vertex of every region
//!   (read from its rows) the law is feasible and its cost is the stored value, and the excess
//!   LP over the region's vertices shows the cost within `max(a, r·J*)`;
//! - an intermediate stage: every sample's decision is feasible with its value as cost (so
//!   `J_i >= W(z_i)`, and the interpolants lie above W); every simplex is within the
//!   tolerance, and its plain gap, with how far J̃'s affine pieces rise above the samples,
//!   gives the stage's certified excess `max (J̃ − W)` (the number its stored bound e_j must
//!   reach). Both come first from the lower planes of W at the samples: each is recomputed
//!   here from its multipliers and the mpLP's rows (weak duality, the dual residual charged),
//!   and a small LP over the planes around a simplex bounds its excess from above. Only where
//!   that bound is not enough is the simplex's excess LP over all the mpLP's rows solved.

use serde::{Deserialize, Serialize};

use super::lp::{excess_lp, plane_of, planes_lp, Lps};
use super::{Envelope, EnvelopeOptions};
use crate::dense::dot;
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::mplp::{ApproximationOptions, Mplp, MplpSolution, RegionCertificate};
use crate::tolerances::APPROXIMATE_SOLVER_SLACK;

/// `max Σ λ_i J_i − c'v − max(a, r·c'v)` on the simplex or polytope with vertices `z`, by
/// clarabel; None when it does not solve.
fn excess_by_reference(p: &Mplp, z: &[Vec<f64>], j: &[f64], a: f64, r: f64) -> Option<f64> {
    let (c, rows, h, sum) = excess_lp(p, z, j, a, r);
    match solve_lp(&c, &rows, &h, &[sum], &[1.0]) {
        LpOutcome::Optimal { value, .. } => Some(-value),
        _ => None,
    }
}

/// `max Σ λ_i J_i − t − max(a, r·t)`, `t >= L_k(Σ λ_i z_i)` for the planes `L_k` (≤ W), on the
/// simplex with vertices `z`, by clarabel: an upper bound of the excess and its maximiser λ;
/// None when it does not solve.
fn excess_over_planes(
    z: &[Vec<f64>],
    j: &[f64],
    planes: &[(Vec<f64>, f64)],
    a: f64,
    r: f64,
) -> Option<(f64, Vec<f64>)> {
    let read: Vec<(&[f64], f64)> = planes.iter().map(|(g, c)| (g.as_slice(), *c)).collect();
    let (c, rows, h, sum) = planes_lp(z, j, &read, a, r);
    match solve_lp(&c, &rows, &h, &[sum], &[1.0]) {
        LpOutcome::Optimal { x, value, .. } => Some((-value, x[..z.len()].to_vec())),
        _ => None,
    }
}

/// Planes added at most per simplex and check where the planes around it do not give a bound
/// that is enough.
const PLANE_ROUNDS: usize = 6;

/// The excess over `planes` ([`excess_over_planes`]) made tighter where it is not `enough`:
/// at the small LP's maximiser the stage LP is solved and the plane of its multipliers added
/// (read again from them: whatever found them, weak duality makes it a lower plane), at most
/// [`PLANE_ROUNDS`] times (a cutting-plane method). The last bound, None when no plane is
/// found or the small LP does not solve.
fn excess_by_plane_cuts(
    p: &Mplp,
    lps: &Lps<'_>,
    z: &[Vec<f64>],
    j: &[f64],
    planes: &mut Vec<(Vec<f64>, f64)>,
    (a, r): (f64, f64),
    enough: impl Fn(f64) -> bool,
) -> Option<f64> {
    let n = z[0].len();
    let add_at = |lambda: &[f64], planes: &mut Vec<(Vec<f64>, f64)>| -> Option<()> {
        let at: Vec<f64> = (0..n)
            .map(|k| lambda.iter().zip(z).map(|(l, zi)| l * zi[k]).sum())
            .collect();
        let (v, _) = lps.at(&at).ok()??;
        let plane = lps.plane(&at, &lps.near_active(&v, &at))?;
        let (g, c, _) = plane_of(p, &plane.multipliers)?;
        planes.push((g, c));
        Some(())
    };
    if planes.is_empty() {
        let centre = vec![1.0 / z.len() as f64; z.len()];
        add_at(&centre, planes)?;
    }
    for round in 0..=PLANE_ROUNDS {
        let (e, lambda) = excess_over_planes(z, j, planes, a, r)?;
        if enough(e) || round == PLANE_ROUNDS || add_at(&lambda, planes).is_none() {
            return Some(e);
        }
    }
    unreachable!("the last round returns")
}

/// The largest violation of `p`'s rows at (v, z), each scaled by its largest coefficient (at
/// least 1); 0 when every row holds.
fn worst_row(p: &Mplp, v: &[f64], z: &[f64]) -> f64 {
    p.g.iter()
        .zip(&p.w)
        .zip(&p.s)
        .map(|((g, w), s)| {
            let scale = 1.0f64.max(g.iter().chain(s).fold(0.0f64, |a, b| a.max(b.abs())));
            (dot(g, v) - w - dot(s, z)) / scale
        })
        .fold(0.0f64, f64::max)
}

/// A slack for the two solvers' round-off (both report optima to about 1e-9).
fn slack(j: &[f64]) -> f64 {
    APPROXIMATE_SOLVER_SLACK * (1.0 + j.iter().fold(0.0f64, |a, b| a.max(b.abs())))
}

/// The check of an explicit solution in any number of parameters (see the module docs), as a
/// [`RegionCertificate`]; the coverage check is the two-parameter one's and is absent here
/// (the regions are unions of the lower facets of one hull: they tile X̃ by construction).
pub fn certify_solution(
    p: &Mplp,
    solution: &MplpSolution,
    options: &ApproximationOptions,
) -> RegionCertificate {
    let started = std::time::Instant::now();
    let mut cert = RegionCertificate::empty(solution.regions.len());
    for (k, region) in solution.regions.iter().enumerate() {
        let Ok(vertices) = region.polytope().vertices() else {
            cert.regions_without_vertices += 1;
            continue;
        };
        if vertices.is_empty() {
            cert.regions_without_vertices += 1;
            continue;
        }
        let mut j = Vec::with_capacity(vertices.len());
        for z in &vertices {
            cert.vertices += 1;
            let v = region.optimiser(z);
            let violation = worst_row(p, &v, z);
            if violation > cert.max_primal_violation {
                cert.max_primal_violation = violation;
                cert.worst_primal_region = Some(k);
            }
            let value = dot(&region.value_a, z) + region.value_b;
            let mismatch = (dot(&p.c, &v) - value).abs() / (1.0 + value.abs());
            cert.max_value_mismatch = cert.max_value_mismatch.max(mismatch);
            j.push(value);
        }
        let within = excess_by_reference(
            p,
            &vertices,
            &j,
            options.tolerance_abs,
            options.tolerance_rel,
        )
        .is_some_and(|e| e <= slack(&j));
        if !within {
            if let Some(gap) = excess_by_reference(p, &vertices, &j, 0.0, 0.0) {
                cert.max_dual_residual = cert.max_dual_residual.max(gap);
            }
            cert.dual_failure_count += 1;
            if cert.dual_failures.len() < 20 {
                cert.dual_failures.push(k);
            }
        }
    }
    cert.seconds = started.elapsed().as_secs_f64();
    cert
}

/// The check of an intermediate stage's envelope.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct StageCertificate {
    /// Simplices checked.
    pub simplices: usize,
    /// Samples whose decision is infeasible (beyond the solvers' round-off) or costs more than
    /// their value: J̃ would not be above W there.
    #[serde(default)]
    pub infeasible_samples: usize,
    /// Simplices that the lower planes certified, without an LP over the mpLP's rows.
    #[serde(default)]
    pub by_planes: usize,
    /// Simplices whose excess over the tolerance, solved again, exceeds the solvers' slack
    /// (or that did not solve).
    pub failures: usize,
    /// Largest excess found over the tolerance, or over the bound for a simplex not within
    /// the tolerance (≤ the solvers' slack when every simplex passes).
    pub max_excess: f64,
    /// The certified excess of J̃ over the stage's value W on X̃: the largest over the
    /// simplices of the plain gap `max Σ λ_i J_i − W(Σ λ_i z_i)`, by clarabel, plus J̃'s rise
    /// above the samples at the simplex's vertices (infinite when a gap LP did not solve).
    /// The stage's bound e_j must be at least this, up to `bound_slack`.
    #[serde(default)]
    pub certified_bound: f64,
    /// How far any affine piece of J̃ rises above a sample, recomputed from the pieces and
    /// the samples (J̃ is their maximum; on a simplex it exceeds the simplex's interpolant by
    /// at most this).
    #[serde(default)]
    pub interpolation_slack: f64,
    /// The two solvers' round-off allowed between a bound and `certified_bound`:
    /// [`APPROXIMATE_SOLVER_SLACK`] · (1 + the largest |J_i|).
    #[serde(default)]
    pub bound_slack: f64,
    /// Seconds.
    pub seconds: f64,
}

impl StageCertificate {
    /// Whether every sample holds and every accepted simplex is within the tolerance.
    pub fn passed(&self) -> bool {
        self.failures == 0 && self.infeasible_samples == 0
    }

    /// Whether `bound` is at least the certified excess, up to the solvers' slack.
    pub fn bound_holds(&self, bound: f64) -> bool {
        self.certified_bound <= bound + self.bound_slack
    }
}

/// One simplex's check: the excess over the tolerance (or over the bound) and the slack it
/// is held to, its plain gap (`None` for an LP that did not solve), and whether the planes
/// decided both without an LP over the mpLP's rows.
type SimplexCheck = (Option<(f64, f64)>, Option<f64>, bool);

/// Solve again, by clarabel, the excess LP of every simplex of `envelope`: within the
/// tolerance, or (a simplex the construction did not accept) with a plain gap within the
/// stage's certified bound; and the plain gap of every simplex, for the stage's certified
/// excess ([`StageCertificate::certified_bound`]).
pub fn certify_stage(p: &Mplp, envelope: &Envelope, options: &EnvelopeOptions) -> StageCertificate {
    use rayon::prelude::*;
    let started = std::time::Instant::now();
    // Each sample's decision feasible, its cost its value: W(z_i) <= J_i.
    let infeasible_samples = envelope
        .points
        .par_iter()
        .zip(&envelope.decisions)
        .zip(&envelope.values)
        .filter(|((z, v), j)| {
            let violation = worst_row(p, v, z);
            violation > APPROXIMATE_SOLVER_SLACK || dot(&p.c, v) > **j + slack(&[**j])
        })
        .count();
    // The planes, read again from their multipliers.
    let planes: Vec<Option<(Vec<f64>, f64)>> = envelope
        .planes
        .par_iter()
        .map(|plane| {
            let plane = plane.as_ref()?;
            let (g, c, _) = plane_of(p, &plane.multipliers)?;
            Some((g, c))
        })
        .collect();
    let next = envelope.samples_around();
    let bound = envelope.report.bound_abs;
    // The stage LP, for the planes the check adds (no screening: the planes' validity does
    // not depend on how their multipliers were found).
    let lps = Lps::new(p, None).ok();
    let results: Vec<SimplexCheck> = envelope
        .simplices
        .par_iter()
        .map(|s| {
            let z: Vec<Vec<f64>> = s.iter().map(|&i| envelope.points[i].clone()).collect();
            let j: Vec<f64> = s.iter().map(|&i| envelope.values[i]).collect();
            // The plain gap plus how far J̃ rises above the samples at the simplex's vertices:
            // `J̃ − p_s` is convex on the simplex, so that bounds `J̃ − J` on it.
            let rise = z
                .iter()
                .zip(&j)
                .map(|(zi, jv)| {
                    envelope
                        .pieces
                        .iter()
                        .map(|(a, b)| dot(a, zi) + b)
                        .fold(f64::NEG_INFINITY, f64::max)
                        - jv
                })
                .fold(0.0f64, f64::max);
            let mut around: Vec<usize> = s.iter().flat_map(|&i| next[i].iter().copied()).collect();
            around.sort_unstable();
            around.dedup();
            let mut near: Vec<(Vec<f64>, f64)> =
                around.iter().filter_map(|&i| planes[i].clone()).collect();
            let mut by_cuts = |tolerance: (f64, f64), enough: &dyn Fn(f64) -> bool| {
                let lps = lps.as_ref()?;
                excess_by_plane_cuts(p, lps, &z, &j, &mut near, tolerance, enough)
            };
            // The gap from the planes when it keeps the simplex within the stage's bound,
            // else from the excess LP (the smaller: both bound it from above).
            let planes_gap = by_cuts((0.0, 0.0), &|g: f64| g.max(0.0) + rise <= bound)
                .map(|g| g.max(0.0) + rise);
            let mut by_planes = true;
            let gap = match planes_gap {
                Some(g) if g <= bound => Some(g),
                _ => {
                    by_planes = false;
                    let exact = excess_by_reference(p, &z, &j, 0.0, 0.0).map(|g| g.max(0.0) + rise);
                    match (exact, planes_gap) {
                        (Some(e), Some(g)) => Some(e.min(g)),
                        (e, g) => e.or(g),
                    }
                }
            };
            // Some stored piece is ≥ J_v at every vertex, hence ≥ the interpolant ≥ J on the
            // simplex (with the cover, the pieces are raised pieces, not the interpolants).
            let dominated = envelope.pieces.iter().any(|(a, b)| {
                z.iter()
                    .zip(&j)
                    .all(|(zi, jv)| dot(a, zi) + b >= jv - slack(&j))
            });
            if !dominated {
                return (None, gap, false);
            }
            let (a, r) = (options.tolerance_abs, options.tolerance_rel);
            let within = |e: f64| e <= slack(&j);
            if let Some(e) = by_cuts((a, r), &within).filter(|&e| within(e)) {
                return (Some((e, slack(&j))), gap, by_planes);
            }
            let Some(e) = excess_by_reference(p, &z, &j, a, r) else {
                return (None, gap, false);
            };
            if e <= slack(&j) {
                return (Some((e, slack(&j))), gap, false);
            }
            // Not within the tolerance (a build under --accept-bound): its plain gap and rise
            // must be within the stage's bound.
            (
                gap.map(|g| (g - envelope.report.bound_abs, slack(&j))),
                gap,
                false,
            )
        })
        .collect();
    let mut cert = StageCertificate {
        simplices: results.len(),
        infeasible_samples,
        max_excess: f64::NEG_INFINITY,
        certified_bound: f64::NEG_INFINITY,
        ..Default::default()
    };
    for (check, gap, by_planes) in results {
        cert.by_planes += usize::from(by_planes);
        match check {
            Some((e, slack)) => {
                cert.max_excess = cert.max_excess.max(e);
                if e > slack {
                    cert.failures += 1;
                }
            }
            None => cert.failures += 1,
        }
        cert.certified_bound = cert.certified_bound.max(gap.unwrap_or(f64::INFINITY));
    }
    // J̃ is the maximum of its affine pieces: how far any rises above a sample (reported;
    // the certified bound has each simplex's own rise).
    let pieces = envelope.value_pieces();
    cert.interpolation_slack = pieces
        .par_iter()
        .map(|(a, b)| {
            envelope
                .points
                .iter()
                .zip(&envelope.values)
                .map(|(z, j)| dot(a, z) + b - j)
                .fold(0.0f64, f64::max)
        })
        .reduce(|| 0.0, f64::max);
    cert.certified_bound = cert.certified_bound.max(0.0);
    cert.bound_slack = slack(&envelope.values);
    cert.seconds = started.elapsed().as_secs_f64();
    cert
}
