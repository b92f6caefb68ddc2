//! Independent checks of the envelope method's results (`build --certify`), by clarabel rather
//! than the construction's simplex, from the stored numbers only:
//! - an explicit solution (the first stage past two states): at every vertex of every region
//!   (read from its rows) the law is feasible and its cost is the stored value, and the excess
//!   LP over the region's vertices shows the cost within `max(a, r·J*)`;
//! - an intermediate stage: on every simplex some stored piece of J̃ dominates the samples,
//!   and the plain gap, solved again, plus J̃'s rise over the samples is within the bound.

use serde::{Deserialize, Serialize};

use super::{lp::excess_lp, Envelope, EnvelopeOptions};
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

/// A slack for the two solvers' round-off (both report optima to about 1e-9).
fn slack(j: &[f64]) -> f64 {
    APPROXIMATE_SOLVER_SLACK * (1.0 + j.iter().fold(0.0f64, |a, b| a.max(b.abs())))
}

/// The check of an explicit solution in any number of parameters (see the module docs), as a
/// [`RegionCertificate`]; the coverage check is the two-parameter one's and is absent here
/// (the simplices are the lower facets of one hull: they tile X̃ by construction).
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
            let violation = p
                .g
                .iter()
                .zip(&p.w)
                .zip(&p.s)
                .map(|((g, w), s)| {
                    let scale = 1.0f64.max(g.iter().chain(s).fold(0.0f64, |a, b| a.max(b.abs())));
                    (dot(g, &v) - w - dot(s, z)) / scale
                })
                .fold(0.0f64, f64::max);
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
    /// Simplices whose gap and rise exceed the bound by more than the solvers' slack, that
    /// no stored piece dominates, or that did not solve.
    pub failures: usize,
    /// Largest `gap + rise − bound_abs` over the simplices (≤ the solvers' slack when every
    /// simplex passes).
    pub max_excess: f64,
    /// Seconds.
    pub seconds: f64,
}

impl StageCertificate {
    /// Whether every simplex passes.
    pub fn passed(&self) -> bool {
        self.failures == 0
    }
}

/// Check, by clarabel, that J̃ (the envelope's stored pieces) bounds J from above within the
/// stage's certified bound on every simplex of `envelope`:
/// - some piece is at least J_v at every vertex of the simplex (so it is ≥ the interpolant,
///   hence ≥ J, on the simplex);
/// - the plain gap `max (p_s − J)` of the simplex's interpolant p_s, solved again by clarabel,
///   plus the largest `J̃(z_v) − J_v` at its vertices (`J̃ − p_s` is convex on the simplex,
///   so that is its largest value there) is within the stage's `bound_abs`.
pub fn certify_stage(
    p: &Mplp,
    envelope: &Envelope,
    _options: &EnvelopeOptions,
) -> StageCertificate {
    use rayon::prelude::*;
    let started = std::time::Instant::now();
    let pieces = &envelope.pieces;
    let bound = envelope.report.bound_abs;
    let results: Vec<Option<(f64, f64)>> = envelope
        .simplices
        .par_iter()
        .map(|s| {
            let z: Vec<Vec<f64>> = s.iter().map(|&i| envelope.points[i].clone()).collect();
            let j: Vec<f64> = s.iter().map(|&i| envelope.values[i]).collect();
            let slack = slack(&j);
            let at: Vec<Vec<f64>> = pieces
                .iter()
                .map(|(a, b)| z.iter().map(|zi| dot(a, zi) + b).collect())
                .collect();
            let dominated = at
                .iter()
                .any(|row| row.iter().zip(&j).all(|(p, jv)| *p >= jv - slack));
            if !dominated {
                return None;
            }
            let rise = (0..z.len())
                .map(|v| {
                    at.iter()
                        .map(|row| row[v])
                        .fold(f64::NEG_INFINITY, f64::max)
                        - j[v]
                })
                .fold(0.0f64, f64::max);
            let gap = excess_by_reference(p, &z, &j, 0.0, 0.0)?;
            Some((gap + rise - bound, slack))
        })
        .collect();
    let mut cert = StageCertificate {
        simplices: results.len(),
        max_excess: f64::NEG_INFINITY,
        ..Default::default()
    };
    for r in results {
        match r {
            Some((e, slack)) => {
                cert.max_excess = cert.max_excess.max(e);
                if e > slack {
                    cert.failures += 1;
                }
            }
            None => cert.failures += 1,
        }
    }
    cert.seconds = started.elapsed().as_secs_f64();
    cert
}
