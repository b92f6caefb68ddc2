//! Every region of the table checked at an interior point, so that a law, value or region
//! changed where no random sample falls is found too.
//!
//! For each region of each piece: its Chebyshev centre ẑ (the table's own rows say where
//! the region is; the truth at ẑ comes from the spec), the first-stage LP of the spec's
//! piece at ẑ, and the same LP with every `u_α` fixed to the region's law at ẑ. The LP must
//! be feasible (a region outside the feasible set is refused), the fixed law must be
//! feasible and reach the optimum (within the spec's allowance, as for the samples), and
//! a stored value must equal the optimum. The LPs are solved by the compiler's dual simplex
//! ([`PointLp`]), warm-started from region to region (clarabel, the sampled check's solver,
//! would take about 30 s for the 4 556 regions of a UR5 fast table; the simplex takes a
//! fraction of a second); the sampled check stays the independent one.

use mpc_runtime::Table;
use rayon::prelude::*;

use crate::dense::dot;
use crate::dp::{BackwardPass, CompileOptions};
use crate::geometry::HPolytope;
use crate::mplp::{AtPoint, PointLp};
use crate::tolerances::VERIFY_VALUE_GAP;

use super::rounded;

/// Failures listed by name (the rest are counted).
const LISTED_FAILURES: usize = 10;

/// What the region check found (part of [`super::VerifyReport`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct RegionCheck {
    /// Regions checked at their centre.
    pub checked: usize,
    /// Regions without an interior (no ball of positive radius): no point is evaluated in
    /// them, so nothing they hold is applied.
    pub empty: usize,
    /// Regions where the simplex gave no answer (not counted as checked).
    pub solver_failures: usize,
    /// Regions whose check failed.
    pub failure_count: usize,
    /// The first failures, each naming the piece, the region and what is wrong.
    pub failures: Vec<String>,
    /// An `f32` table: the largest distance of a region's rounded inputs to the feasible
    /// inputs of the LP at its centre ([`super::rounded`]).
    pub rounded_input: f64,
    /// An `f32` table: the largest cost of the law at a centre (at the nearest feasible
    /// inputs when its own are infeasible) beyond the optimum and the spec's allowance.
    pub rounded_cost_excess: f64,
    /// An `f32` table: the largest violation of U and of `successor ∈ X_1` by the rounded
    /// law at a centre, at each vertex of the piece and its barycentre.
    pub rounded_violation: f64,
}

/// The true constraints an `f32` table's laws are held to at the region centres.
pub(super) struct Constraints<'a> {
    pub problem: &'a crate::spec::Problem,
    /// `X_1`, where every disturbed successor must lie.
    pub x1: &'a HPolytope,
    /// Disturbance vertices (one zero vector without a disturbance).
    pub disturbances: &'a [Vec<f64>],
}

/// How the law's cost at a centre is judged.
pub(super) struct Allowance<'a> {
    /// `beyond(piece, found, optimum)`: the relative excess not covered by the piece's
    /// allowance (the spec's; zero for a piece whose table section claims bound 0).
    pub beyond: &'a (dyn Fn(usize, f64, f64) -> f64 + Sync),
    /// `allowed(piece, optimum)`: the piece's absolute allowance at an optimum.
    pub allowed: &'a (dyn Fn(usize, f64) -> f64 + Sync),
    /// The table is `f32`: its law's cost and feasibility are measured against the
    /// rounding certificate, not required exactly.
    pub rounded: bool,
    /// For an `f32` table: the constraints whose violation is measured.
    pub constraints: Option<Constraints<'a>>,
}

/// Check every region of `table` against the spec's first-stage LPs in `pass`;
/// `beyond(piece, found, optimum)` is the relative excess not covered by the allowance.
pub(super) fn check_regions(
    pass: &BackwardPass,
    table: &Table<'_>,
    nu: usize,
    allowance: &Allowance<'_>,
) -> RegionCheck {
    let options = CompileOptions::default();
    let per_piece: Vec<RegionCheck> = (0..pass.pieces.len())
        .into_par_iter()
        .map(|p| check_piece(pass, table, p, nu, allowance, &options))
        .collect();
    let mut all = RegionCheck::default();
    for c in per_piece {
        all.checked += c.checked;
        all.empty += c.empty;
        all.solver_failures += c.solver_failures;
        all.failure_count += c.failure_count;
        all.rounded_input = all.rounded_input.max(c.rounded_input);
        all.rounded_cost_excess = all.rounded_cost_excess.max(c.rounded_cost_excess);
        all.rounded_violation = all.rounded_violation.max(c.rounded_violation);
        for f in c.failures {
            if all.failures.len() < LISTED_FAILURES {
                all.failures.push(f);
            }
        }
    }
    all
}

fn check_piece(
    pass: &BackwardPass,
    table: &Table<'_>,
    p: usize,
    nu: usize,
    allowance: &Allowance<'_>,
    options: &CompileOptions,
) -> RegionCheck {
    let beyond = allowance.beyond;
    let mut rounded_input: f64 = 0.0;
    let mut rounded_cost_excess: f64 = 0.0;
    let mut rounded_violation: f64 = 0.0;
    let mut failure_count = 0;
    let mut failures = Vec::new();
    let mut fail = |what: String| {
        failure_count += 1;
        if failures.len() < LISTED_FAILURES {
            failures.push(what);
        }
    };
    let piece = &pass.pieces[p];
    let (mplp, layout) = (&piece.mplp, &piece.layout);
    let Some(partition) = table.partition(p) else {
        fail(format!("piece {p}: missing from the table"));
        return RegionCheck {
            failure_count,
            failures,
            ..RegionCheck::default()
        };
    };
    let nz = mplp.nx();
    let fixed: Vec<usize> = (0..layout.n_mono())
        .flat_map(|a| (0..nu).map(move |i| (a, i)))
        .map(|(a, i)| layout.u(a, i))
        .collect();
    let mut lp = PointLp::new(mplp, fixed.clone(), &options.mplp);
    let mut empty = 0;
    let mut solver_failures = 0;
    let mut checked = 0;
    for r in 0..partition.region_count() {
        let Some(region) = partition.region(r) else {
            fail(format!("piece {p} region {r}: not readable"));
            continue;
        };
        let rows = region.rows();
        let h: Vec<f64> = region.h().iter().collect();
        let a: Vec<Vec<f64>> = (0..rows)
            .map(|i| h[i * nz..(i + 1) * nz].to_vec())
            .collect();
        let b: Vec<f64> = region.k().iter().collect();
        let Some((centre, _)) = HPolytope::new(a, b)
            .normalized()
            .chebyshev_ball()
            .filter(|(c, r)| *r > 0.0 && c.iter().all(|x| x.is_finite()))
        else {
            empty += 1;
            continue;
        };
        let name = || format!("piece {p} region {r} (centre ẑ = {centre:?})");
        let optimum = match lp.at(&centre, None) {
            AtPoint::Optimal(v) => v,
            AtPoint::Infeasible => {
                fail(format!(
                    "{}: the first-stage LP is infeasible there: the region lies outside the \
                     feasible set",
                    name()
                ));
                continue;
            }
            AtPoint::Unknown => {
                solver_failures += 1;
                continue;
            }
        };
        let Some(law) = partition.law(region.law()) else {
            fail(format!(
                "{}: its law {} is not in the table",
                name(),
                region.law()
            ));
            continue;
        };
        let mut values = Vec::with_capacity(layout.n_mono() * nu);
        let mut complete = true;
        for a in 0..layout.n_mono() {
            let (Some(f), Some(g)) = (law.f(a), law.g(a)) else {
                complete = false;
                break;
            };
            let f: Vec<f64> = f.iter().collect();
            for i in 0..nu {
                match (f.get(i * nz..(i + 1) * nz), g.get(i)) {
                    (Some(row), Some(gi)) => values.push(dot(row, &centre) + gi),
                    _ => complete = false,
                }
            }
        }
        if !complete {
            fail(format!("{}: its law has missing blocks", name()));
            continue;
        }
        if let Some(c) = &allowance.constraints {
            rounded_violation = rounded_violation.max(violation_at_centre(
                c,
                &piece.vertices,
                &layout.monomials,
                &values,
                &centre,
                nu,
            ));
        }
        match lp.at(&centre, Some(&values)) {
            AtPoint::Optimal(v) if allowance.rounded => {
                let over = v - optimum - (allowance.allowed)(p, optimum);
                rounded_cost_excess =
                    rounded_cost_excess.max(if over.is_nan() { f64::INFINITY } else { over });
            }
            AtPoint::Infeasible if allowance.rounded => {
                match rounded::nearest_input(mplp, &centre, &fixed, &values) {
                    Some(near) => {
                        rounded_input = rounded_input.max(near.distance);
                        let over = near.cost - optimum - (allowance.allowed)(p, optimum);
                        rounded_cost_excess = rounded_cost_excess.max(over);
                    }
                    None => {
                        solver_failures += 1;
                        continue;
                    }
                }
            }
            AtPoint::Optimal(v) => {
                let gap = beyond(p, v, optimum);
                // (NaN fails.)
                let within = gap <= VERIFY_VALUE_GAP;
                if !within {
                    fail(format!(
                        "{}: the law costs {v:e} there, the optimum is {optimum:e} (beyond the \
                         allowance by {gap:e} relative)",
                        name()
                    ));
                    continue;
                }
            }
            AtPoint::Infeasible => {
                fail(format!(
                    "{}: the law's input is infeasible there (the LP with it fixed has no \
                     solution)",
                    name()
                ));
                continue;
            }
            AtPoint::Unknown => {
                solver_failures += 1;
                continue;
            }
        }
        if let (Some(va), Some(vb)) = (region.value_a(), region.value_b()) {
            let va: Vec<f64> = va.iter().collect();
            let stored = dot(&va, &centre) + vb;
            let gap = beyond(p, stored, optimum);
            let within = gap <= VERIFY_VALUE_GAP;
            if !within {
                fail(format!(
                    "{}: the stored value is {stored:e}, the optimum {optimum:e}",
                    name()
                ));
                continue;
            }
        }
        checked += 1;
    }
    RegionCheck {
        checked,
        empty,
        solver_failures,
        failure_count,
        failures,
        rounded_input,
        rounded_cost_excess,
        rounded_violation,
    }
}

/// The largest violation of the true constraints by the inputs `Σ_α λ^α u_α` (`values`: the
/// monomials' inputs at `zhat`) at each vertex of the piece and at its barycentre (NaN:
/// infinite).
fn violation_at_centre(
    c: &Constraints<'_>,
    vertices: &[Vec<f64>],
    monomials: &[Vec<u32>],
    values: &[f64],
    zhat: &[f64],
    nu: usize,
) -> f64 {
    let n = vertices.len();
    let mut lambdas: Vec<Vec<f64>> = (0..n)
        .map(|k| (0..n).map(|j| f64::from(u8::from(j == k))).collect())
        .collect();
    lambdas.push(vec![1.0 / n as f64; n]);
    let mut worst: f64 = 0.0;
    for lambda in &lambdas {
        let mut u = vec![0.0; nu];
        for (a, alpha) in monomials.iter().enumerate() {
            let w = super::monomial_weight(alpha, lambda);
            for (i, ui) in u.iter_mut().enumerate() {
                *ui += w * values[a * nu + i];
            }
        }
        let theta = crate::geometry::point_of(vertices, lambda);
        let v = super::constraint_violation(c.problem, c.x1, c.disturbances, zhat, &theta, &u);
        worst = worst.max(if v.is_nan() { f64::INFINITY } else { v });
    }
    worst
}
