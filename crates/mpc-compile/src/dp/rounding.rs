//! The rounding certificate of an `f32` table (docs/table-format.md, "Rounding
//! certificate"): per piece, bounds over every region on what storing the controller in
//! `f32` and evaluating it in `f32` arithmetic (`mpc_runtime::Table::evaluate_f32`) can do
//! against the exact (`f64`) law at the exact ẑ.
//!
//! The bounds follow the standard model of floating-point arithmetic (every `f32` operation
//! is exact times `1 + δ`, `|δ| ≤ u = 2⁻²⁴`; a sum of n products errs by at most
//! `γ_n = n u / (1 − n u)` times the sum of magnitudes), with magnitudes bounded over each
//! region's enlarged box. The computed ẑ̃ is within `dz` of the true ẑ. The runtime accepts
//! ẑ̃ in region r when every rounded row satisfies `H_i ẑ̃ − k_i ≤ τ` in `f32`; the exact rows
//! then hold within the slop `τ + (u + γ_{nz+1})·|row magnitude|`, so the law of r is
//! applied on the region enlarged by that slop (its sharp vertices and ridges capped,
//! [`super::caps`]). Everything is convex in ẑ̃ on that polytope, so its vertices `v`, each
//! with its ∞-nearest point `p` of r and `d = v − p`, bound it:
//!
//! * input: `|u_f32 − u_r(ẑ, λ)|∞` from the law's storage and sums, λ's error, and `‖F‖ dz`;
//! * violation: per constraint row (input rows, successor rows of `X_1` over the vertex
//!   systems and disturbance vertices), the smaller of its increment from `p` (where the
//!   exact law is feasible for every λ) and its value at `v` over every convex combination
//!   ([`beyond_region`]), plus the law's evaluation error and the row's ẑ term times `dz`;
//! * cost: `V(p + d, u(p + d)) ≤ V(p, u(p)) + V∞(d, F d)` with `V∞` the recession function
//!   of the first-stage cost with the inputs fixed (LPs over its cost rows at the unit
//!   directions, combined by sublinearity), and `J(p) ≤ J(p + d) − a·d` with `a` the
//!   region's value gradient, plus `L_u` times the law's error and `(L_z + L_J)·dz`, with
//!   `L_J` the largest 1-norm of the stored value gradients (for an approximate table those
//!   of the stored upper bound J̃: an assumption, not proven).

use crate::controller::{AffineLaw, ControllerPiece, ScheduledController};
use crate::dense::dot;
use crate::geometry::{GeometryError, HPolytope};
use crate::lp::simplex::{solve_boxed, SimplexOptions, SimplexOutcome};
use crate::spec::Problem;
use crate::table::{left_inverse, LeftInverseError, RoundingRecord};
use crate::tolerances::DP_ROUNDING_MARGIN;

use super::backward::FirstStage;

/// Unit round-off of `f32`.
const U32: f64 = f32::EPSILON as f64 / 2.0;

/// Box of the recession and distance LPs (far beyond every ẑ and input of a table).
const LP_BOX: f64 = 1e7;

/// `γ_n = n u / (1 − n u)`.
fn gamma(n: usize) -> f64 {
    let nu = n as f64 * U32;
    nu / (1.0 - nu)
}

/// Why the rounding certificate could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RoundingError {
    /// The controller and the first stages disagree in the number of pieces.
    #[error("{controller} pieces in the controller, {first_stages} first stages")]
    PieceCount {
        /// Pieces of the rounded controller.
        controller: usize,
        /// First-stage LPs given.
        first_stages: usize,
    },
    /// The state set has no bounding box.
    #[error("the state set is unbounded")]
    UnboundedStateSet,
    /// A piece's vertices have no left inverse.
    #[error(transparent)]
    LeftInverse(#[from] LeftInverseError),
    /// A region carries no value.
    #[error("piece {piece} region {region}: no stored value (the cost bound needs its gradient)")]
    NoStoredValue {
        /// The piece.
        piece: usize,
        /// The region.
        region: usize,
    },
    /// A bound came out infinite or NaN.
    #[error("piece {piece} region {region}: the rounding bounds are not finite (rows {rows})")]
    NotFinite {
        /// The piece.
        piece: usize,
        /// The region.
        region: usize,
        /// Its rows.
        rows: usize,
    },
    /// A region, enlarged by its membership slop, has no bounding box.
    #[error("a region is unbounded")]
    UnboundedRegion,
    /// The vertices of an enlarged region could not be enumerated.
    #[error("{0:?}")]
    Vertices(GeometryError),
    /// The LP of the nearest point of a region did not end optimal within its box.
    #[error("the distance LP of a region failed")]
    DistanceLp,
    /// The first-stage LP has equality rows (its recession function is not computed for them).
    #[error("the first-stage LP has equality rows")]
    EqualityRows,
    /// A recession LP reached its box.
    #[error("a recession LP of the first-stage cost is unbounded (value {value:e} on the box)")]
    RecessionUnbounded {
        /// Its value on the box.
        value: f64,
    },
    /// A recession LP ended without an optimum.
    #[error("a recession LP of the first-stage cost failed: {reason}")]
    RecessionFailed {
        /// "infeasible", the simplex's message, or "no start".
        reason: String,
    },
    /// Too many inputs or states for the enumeration of sign vectors.
    #[error(
        "{inputs} inputs and {states} states: the recession constants enumerate 2^n sign vectors"
    )]
    TooManySigns {
        /// Inputs of every monomial.
        inputs: usize,
        /// States.
        states: usize,
    },
}

/// What the certificate knows of the law before rounding.
#[derive(Clone, Copy, Debug)]
pub(crate) enum ExactLaw<'a> {
    /// The controller before [`ScheduledController::rounded_to_f32`] (the build).
    Known(&'a ScheduledController),
    /// Only that each stored number is the nearest `f32` to the exact one, so within
    /// `u/(1 − u)` of it relatively (`verify`, which has the stored table and the spec).
    RoundedToNearest,
}

/// The rounding record of every piece of `rounded`, an `f32` controller whose first-stage
/// LPs are `firsts`.
pub(crate) fn rounding_certificate(
    problem: &Problem,
    x1: &HPolytope,
    firsts: &[FirstStage],
    exact: ExactLaw<'_>,
    rounded: &ScheduledController,
) -> Result<Vec<RoundingRecord>, RoundingError> {
    let known = matches!(exact, ExactLaw::Known(_));
    let exact = match exact {
        ExactLaw::Known(c) => c,
        ExactLaw::RoundedToNearest => rounded,
    };
    if exact.pieces.len() != firsts.len() || rounded.pieces.len() != firsts.len() {
        return Err(RoundingError::PieceCount {
            controller: rounded.pieces.len(),
            first_stages: firsts.len(),
        });
    }
    let state = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone());
    let (lo, hi) = state
        .normalized()
        .bounding_box()
        .ok_or(RoundingError::UnboundedStateSet)?;
    let z_max: f64 = lo.iter().chain(&hi).fold(0.0, |m, x| m.max(x.abs()));
    let (nz, nt) = (problem.nz, problem.ntheta);
    // ẑ = Σ_j θ_j (A_j z + f_j): storage of A, f (u), the sums (nz + 1 then nθ terms) and
    // the normalisation of θ (a sum and a division), on magnitudes S_i.
    let s_max = (0..nt)
        .flat_map(|j| {
            (0..nz).map(move |i| {
                let row: f64 = problem.a[j][i].iter().map(|x| x.abs()).sum();
                row * z_max + problem.f[j][i].abs()
            })
        })
        .fold(0.0, f64::max);
    let dz = (U32 + gamma(nz + nt + 2) + gamma(nt + 2)) * s_max;
    // Constants of the constraint rows: input rows G u ≤ h, successor rows
    // H1 (ẑ + B(θ) u + E(θ) v) ≤ k1 over the vertex systems.
    let c_u_input = problem
        .input_set
        .a
        .iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut c_u_succ: f64 = 0.0;
    let mut c_z: f64 = 0.0;
    for row in &x1.a {
        c_z = c_z.max(row.iter().map(|x| x.abs()).sum());
        for b in &problem.b {
            let hb: f64 = (0..problem.nu)
                .map(|k| (0..nz).map(|i| row[i] * b[i][k]).sum::<f64>().abs())
                .sum();
            c_u_succ = c_u_succ.max(hb);
        }
    }
    let c_u = c_u_input.max(c_u_succ);
    let rows = ConstraintRows::new(problem, x1);
    let mut records = Vec::with_capacity(firsts.len());
    for (p, first) in firsts.iter().enumerate() {
        let (ex, ro) = (&exact.pieces[p], &rounded.pieces[p]);
        let l = left_inverse(&ro.vertices)?;
        let l_max = l
            .iter()
            .map(|r| r.iter().map(|x| x.abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let d = problem.input_degree;
        let dl = gamma(2 * nt + 4) * l_max.max(1.0) * 2.0;
        let recession = Recession::of(first)?;
        // The Lipschitz constant of the value on the piece (∞-norm steps): the largest
        // 1-norm of a stored value gradient (of J̃ for an approximate table).
        let l_j = ex
            .controller
            .regions
            .iter()
            .filter_map(|r| r.value.as_ref())
            .map(|(a, _)| a.iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let model = Model {
            tau: rounded.region_tolerance,
            dz,
            zhat_abs: s_max + dz,
            dl,
            degree: d,
            known,
        };
        let mut rec = RoundingRecord {
            zhat: dz,
            ..RoundingRecord::default()
        };
        for (r, region) in ex.controller.regions.iter().enumerate() {
            let bound = region_bound(ex, ro, r, &model)?;
            // Against the exact law at the exact ẑ (what the record reports), and at the
            // computed ẑ (what the regions and the law are evaluated at).
            let input =
                (bound.delta_law + bound.f_norm * dz) * DP_ROUNDING_MARGIN + bound.weighting;
            let input_at_computed = bound.delta_law * DP_ROUNDING_MARGIN + bound.weighting;
            let law = &ex.controller.laws[region.law];
            let Some((value_gradient, _)) = region.value.as_ref() else {
                return Err(RoundingError::NoStoredValue {
                    piece: p,
                    region: r,
                });
            };
            let mut violation: f64 = 0.0;
            let mut cost: f64 = 0.0;
            for (vertex, dir) in &bound.directions {
                let (v, c) = beyond_region(vertex, dir, law, &rows, &recession, value_gradient);
                violation = violation.max(v);
                cost = cost.max(c);
            }
            // The true ẑ is within dz of the computed one: the successor moves with it, the
            // cost by its recession function and the value by its Lipschitz constant.
            let violation = violation + c_u * input_at_computed + c_z * dz;
            let cost = cost + recession.l_u * bound.delta_law + (recession.l_z + l_j) * dz;
            if !(violation.is_finite() && cost.is_finite()) {
                return Err(RoundingError::NotFinite {
                    piece: p,
                    region: r,
                    rows: region.k.len(),
                });
            }
            rec.input = rec.input.max(input);
            rec.violation = rec.violation.max(violation);
            rec.cost_excess = rec.cost_excess.max(cost);
        }
        records.push(rec);
    }
    Ok(records)
}

/// The constraint rows of the first step: the input rows `G u ≤ h` and the successor rows
/// `H1 (ẑ + B(θ) u + E(θ) w) ≤ k1` of `X_1`, with `H1 B_j` per vertex system and the
/// largest disturbance term `max_{j, w} H1 E_j w` over the vertex systems and the
/// disturbance vertices.
struct ConstraintRows {
    input: Vec<(Vec<f64>, f64)>,
    successor: Vec<SuccessorRow>,
}

struct SuccessorRow {
    h: Vec<f64>,
    k: f64,
    hb: Vec<Vec<f64>>,
    disturbance: f64,
}

impl ConstraintRows {
    fn new(problem: &Problem, x1: &HPolytope) -> ConstraintRows {
        let (nz, nu) = (problem.nz, problem.nu);
        let input = problem
            .input_set
            .a
            .iter()
            .cloned()
            .zip(problem.input_set.b.iter().copied())
            .collect();
        let successor =
            x1.a.iter()
                .zip(&x1.b)
                .map(|(h, &k)| {
                    let hb = problem
                        .b
                        .iter()
                        .map(|b| {
                            (0..nu)
                                .map(|c| (0..nz).map(|i| h[i] * b[i][c]).sum())
                                .collect()
                        })
                        .collect();
                    let disturbance = if problem.nv == 0 {
                        0.0
                    } else {
                        problem
                            .e
                            .iter()
                            .flat_map(|e| {
                                problem.disturbance_vertices.iter().map(move |w| {
                                    (0..nz).map(|i| h[i] * dot(&e[i], w)).sum::<f64>()
                                })
                            })
                            .fold(f64::NEG_INFINITY, f64::max)
                            .max(0.0)
                    };
                    SuccessorRow {
                        h: h.clone(),
                        k,
                        hb,
                        disturbance,
                    }
                })
                .collect();
        ConstraintRows { input, successor }
    }
}

/// What applying the exact law of a region at `vertex = p + dir` (`p` a point of the
/// region) can do: the largest violation of a constraint row, and the first-stage cost
/// beyond the region's value.
///
/// Each row is bounded twice, and the smaller bound is taken:
/// * by its increment from `p`, where the law is feasible for every λ: `H d + H B Δu` with
///   `|Δu_k| = |Σ_α λ^α (F_α d)_k| ≤ max_α |(F_α d)_k|` (the weights λ^α are nonnegative
///   with sum at most one);
/// * by its value at the vertex over every convex combination: `G u − h ≤ max(−h, max_α
///   G u_α − h)`, `H B(θ) u ≤ max(0, max_{j, α} H B_j u_α)` (θ_j λ^α are such weights too).
///
/// The cost: `V(p + d, u(p + d)) − V(p, u(p)) ≤ V∞(d, F d)` and `J(p) − J(p + d) ≤ −a·d`
/// for the value gradient `a` of the region, a subgradient of the convex J at its points.
fn beyond_region(
    vertex: &[f64],
    dir: &[f64],
    law: &AffineLaw,
    rows: &ConstraintRows,
    recession: &Recession,
    value_gradient: &[f64],
) -> (f64, f64) {
    let nz = dir.len();
    let n_u = law.g.len();
    let nu = rows.input.first().map_or(1, |(g, _)| g.len()).max(1);
    let m = n_u / nu;
    let f_row = |j: usize| &law.f[j * nz..(j + 1) * nz];
    let du: Vec<f64> = (0..n_u).map(|j| dot(f_row(j), dir)).collect();
    let u_alpha: Vec<Vec<f64>> = (0..m)
        .map(|a| {
            (0..nu)
                .map(|c| dot(f_row(a * nu + c), vertex) + law.g[a * nu + c])
                .collect()
        })
        .collect();
    let worst: Vec<f64> = (0..nu)
        .map(|c| (0..m).fold(0.0, |w: f64, a| w.max(du[a * nu + c].abs())))
        .collect();
    let spread = |g: &[f64]| -> f64 { g.iter().zip(&worst).map(|(x, w)| x.abs() * w).sum() };
    let input = rows.input.iter().map(|(g, h)| {
        let at_vertex = u_alpha.iter().fold(-h, |v, u| v.max(dot(g, u) - h));
        spread(g).min(at_vertex)
    });
    let successor = rows.successor.iter().map(|row| {
        let increment = dot(&row.h, dir) + row.hb.iter().map(|g| spread(g)).fold(0.0, f64::max);
        let pushed = row
            .hb
            .iter()
            .flat_map(|g| u_alpha.iter().map(move |u| dot(g, u)))
            .fold(0.0, f64::max);
        let at_vertex = dot(&row.h, vertex) + pushed + row.disturbance - row.k;
        increment.min(at_vertex)
    });
    let violation = input.chain(successor).fold(0.0, f64::max);
    let cost = recession.along(dir, &du) - dot(value_gradient, dir);
    (violation, cost.max(0.0))
}

/// The rounding model of a piece.
#[derive(Clone, Copy)]
struct Model {
    /// Region tolerance of the table.
    tau: f64,
    /// Bound on the error of ẑ.
    dz: f64,
    /// Bound on every |ẑ̃_i| of a state in the state set (`S + dz`, S the largest
    /// `|A_j z + f_j|_i` over the state box).
    zhat_abs: f64,
    /// Bound on the error of λ.
    dl: f64,
    /// Input degree.
    degree: usize,
    /// The law before rounding is known ([`ExactLaw::Known`]).
    known: bool,
}

/// What one region contributes.
struct RegionBound {
    /// Every vertex `v` of the region enlarged by the membership slop, with `v − p` for `p`
    /// its ∞-nearest point of the region: the runtime applies the region's law within the
    /// hull of these vertices.
    directions: Vec<(Vec<f64>, Vec<f64>)>,
    /// Largest `max_α ‖F_α‖∞` (row sums).
    f_norm: f64,
    /// Largest error of one monomial's input `F_α ẑ + g_α` at the computed ẑ (storage of
    /// the law, its sums).
    delta_law: f64,
    /// Error of the weighting `Σ_α λ^α (·)`: λ's error and the sum.
    weighting: f64,
}

fn region_bound(
    exact: &ControllerPiece,
    rounded: &ControllerPiece,
    r: usize,
    model: &Model,
) -> Result<RegionBound, RoundingError> {
    let Model {
        tau,
        dz,
        zhat_abs,
        dl,
        degree,
        known,
    } = *model;
    let c = &exact.controller;
    let region = &c.regions[r];
    let nz = c.nz;
    let rows: Vec<Vec<f64>> = region.h.chunks(nz).map(<[f64]>::to_vec).collect();
    // The f32 membership test at the computed ẑ errs by the rounding of the row
    // (u |h||ẑ| + u |k|) and by its sum (γ_{nz+1} on the same magnitudes), with |ẑ| bounded
    // on the enlarged region itself: enlarge by a guess, and again until the slop fits it.
    // |ẑ| is also at most `zhat_abs` (the ẑ of any state): without that cap, a sliver whose
    // facets are nearly parallel grows a larger box with each enlargement, and the slop with
    // it, without end.
    let slop = |offset: f64| -> Result<Vec<f64>, RoundingError> {
        let probe = HPolytope::new(rows.clone(), region.k.iter().map(|k| k + offset).collect());
        let (plo, phi) = probe.bounding_box().ok_or(RoundingError::UnboundedRegion)?;
        let zabs: Vec<f64> = plo
            .iter()
            .zip(&phi)
            .map(|(a, b)| a.abs().max(b.abs()).min(zhat_abs))
            .collect();
        Ok(rows
            .iter()
            .zip(&region.k)
            .map(|(h, k)| {
                let mag: f64 = h.iter().zip(&zabs).map(|(a, z)| a.abs() * z).sum::<f64>() + k.abs();
                tau + (U32 + gamma(nz + 1)) * mag
            })
            .collect())
    };
    let mut offset = 2.0 * tau;
    let mut slack = slop(offset)?;
    while slack.iter().any(|&s| s > offset) {
        offset = 2.0 * slack.iter().fold(offset, |m, &s| m.max(s));
        slack = slop(offset)?;
    }
    let enlarged = HPolytope::new(
        rows.clone(),
        region.k.iter().zip(&slack).map(|(k, s)| k + s).collect(),
    );
    let vertices = enlarged.vertices().map_err(RoundingError::Vertices)?;
    let directions = vertices
        .iter()
        .map(|v| {
            let nearest = nearest_point(&rows, &region.k, v)?;
            Ok((
                v.clone(),
                v.iter().zip(&nearest).map(|(a, b)| a - b).collect(),
            ))
        })
        .collect::<Result<Vec<_>, RoundingError>>()?;
    let (elo, ehi) = enlarged
        .bounding_box()
        .ok_or(RoundingError::UnboundedRegion)?;
    let zabs: Vec<f64> = elo
        .iter()
        .zip(&ehi)
        .map(|(a, b)| a.abs().max(b.abs()) + dz)
        .collect();
    let law = &c.laws[region.law];
    let law32 = &rounded.controller.laws[rounded.controller.regions[r].law];
    let (nu, m) = (c.nu, c.monomials.len());
    let mut f_norm: f64 = 0.0;
    let mut magnitude: f64 = 0.0;
    let mut storage: f64 = 0.0;
    for a in 0..m {
        for i in 0..nu {
            let f = &law.f[(a * nu + i) * nz..(a * nu + i + 1) * nz];
            let f32r = &law32.f[(a * nu + i) * nz..(a * nu + i + 1) * nz];
            let g = law.g[a * nu + i];
            let g32 = law32.g[a * nu + i];
            f_norm = f_norm.max(f.iter().map(|x| x.abs()).sum());
            let mag: f64 = f.iter().zip(&zabs).map(|(x, z)| x.abs() * z).sum::<f64>() + g.abs();
            magnitude = magnitude.max(mag);
            let error = |x: f64, y: f64| {
                if known {
                    (x - y).abs()
                } else {
                    gamma(1) * y.abs()
                }
            };
            let stored: f64 = f
                .iter()
                .zip(f32r)
                .zip(&zabs)
                .map(|((&x, &y), z)| error(x, y) * z)
                .sum::<f64>()
                + error(g, g32);
            storage = storage.max(stored);
        }
    }
    let delta_law = storage + gamma(nz + 1) * magnitude * (1.0 + U32);
    let delta_alpha = delta_law + f_norm * dz;
    // Σ_α λ^α ≤ 1; |λ̃^α − λ^α| ≤ d δ_λ (λ in [0, 1]); the products and the sum over m
    // monomials add γ_{d + m + 1}.
    let weighting =
        (degree as f64 * dl * m as f64 + gamma(degree + m + 2)) * (magnitude + delta_alpha);
    Ok(RegionBound {
        directions,
        f_norm,
        delta_law,
        weighting,
    })
}

/// An ∞-nearest point to `v` of `{p : H p ≤ k}`, by an LP in (p, t).
pub(super) fn nearest_point(
    rows: &[Vec<f64>],
    k: &[f64],
    v: &[f64],
) -> Result<Vec<f64>, RoundingError> {
    let n = v.len();
    let mut g = Vec::with_capacity(rows.len() + 2 * n);
    let mut h = Vec::with_capacity(rows.len() + 2 * n);
    for (row, &kk) in rows.iter().zip(k) {
        let mut r = row.clone();
        r.push(0.0);
        g.push(r);
        h.push(kk);
    }
    for i in 0..n {
        for sign in [1.0, -1.0] {
            let mut r = vec![0.0; n + 1];
            r[i] = sign;
            r[n] = -1.0;
            g.push(r);
            h.push(sign * v[i]);
        }
    }
    let mut c = vec![0.0; n + 1];
    c[n] = 1.0;
    match solve_boxed(&c, &g, &h, LP_BOX, &SimplexOptions::default()) {
        (SimplexOutcome::Optimal(opt), false) => Ok(opt.y[..n].to_vec()),
        _ => Err(RoundingError::DistanceLp),
    }
}

/// The recession function `V∞` of the first-stage cost with the inputs fixed, over its cost
/// rows (the lower bounds on its epigraph variables), at the unit directions: with the
/// sublinearity of `V∞`, `V∞(Δz, Δu) ≤ Σ_i |Δz_i| V∞(±e_i, 0) + Σ_j |Δu_j| V∞(0, ±e_j)`.
struct Recession {
    /// `V∞(e_i, 0)` and `V∞(−e_i, 0)`.
    z: Vec<(f64, f64)>,
    /// `V∞(0, e_j)` and `V∞(0, −e_j)` over the inputs of every monomial.
    u: Vec<(f64, f64)>,
    /// `L_u = max_{s ∈ {±1}^{n_u}} V∞(0, s)`: the cost of input errors of at most one.
    l_u: f64,
    /// `L_z = Σ_i max(V∞(e_i, 0), V∞(−e_i, 0), 0)`: the cost of ẑ errors of at most one.
    l_z: f64,
}

impl Recession {
    fn along(&self, dz: &[f64], du: &[f64]) -> f64 {
        let part = |pairs: &[(f64, f64)], d: &[f64]| -> f64 {
            pairs
                .iter()
                .zip(d)
                .map(|(&(pos, neg), &x)| if x >= 0.0 { x * pos } else { -x * neg })
                .sum()
        };
        part(&self.z, dz) + part(&self.u, du)
    }

    fn of(first: &FirstStage) -> Result<Recession, RoundingError> {
        let lp = &first.mplp;
        if !lp.aeq.is_empty() {
            return Err(RoundingError::EqualityRows);
        }
        let layout = &first.layout;
        let n_u = layout.nu * layout.monomials.len();
        let n_dec = lp.c.len();
        let nz = lp.s.first().map_or(0, Vec::len);
        // Lower bounds on epigraph variables (a negative coefficient, none positive); the upper
        // bound `w ≤ cost_bound` is a limit of the table, not part of the cost.
        let cost_rows: Vec<usize> = (0..lp.g.len())
            .filter(|&i| {
                let e = &lp.g[i][n_u..];
                e.iter().any(|x| *x < 0.0) && e.iter().all(|x| *x <= 0.0)
            })
            .collect();
        let c_e: Vec<f64> = lp.c[n_u..].to_vec();
        let g_e: Vec<Vec<f64>> = cost_rows.iter().map(|&i| lp.g[i][n_u..].to_vec()).collect();
        // V∞(Δz, Δu) = c_u'Δu + d'Δz + min c_e'y s.t. G_e y ≤ S Δz − G_u Δu.
        let recession = |dz: &[f64], du: &[f64]| -> Result<f64, RoundingError> {
            let h: Vec<f64> = cost_rows
                .iter()
                .map(|&i| {
                    let s: f64 = lp.s[i].iter().zip(dz).map(|(a, b)| a * b).sum();
                    let g: f64 = lp.g[i][..n_u].iter().zip(du).map(|(a, b)| a * b).sum();
                    s - g
                })
                .collect();
            let linear: f64 = lp.c[..n_u].iter().zip(du).map(|(a, b)| a * b).sum::<f64>()
                + lp.d.iter().zip(dz).map(|(a, b)| a * b).sum::<f64>();
            match solve_boxed(&c_e, &g_e, &h, LP_BOX, &SimplexOptions::default()) {
                (SimplexOutcome::Optimal(opt), false) => Ok(linear + opt.value),
                (SimplexOutcome::Optimal(opt), true) => {
                    Err(RoundingError::RecessionUnbounded { value: opt.value })
                }
                (other, _) => Err(RoundingError::RecessionFailed {
                    reason: match other {
                        SimplexOutcome::Infeasible { .. } => "infeasible".to_string(),
                        SimplexOutcome::Failed(m) => m,
                        _ => "no start".to_string(),
                    },
                }),
            }
        };
        let signs = |n: usize| -> Vec<Vec<f64>> {
            (0..1usize << n)
                .map(|mask| {
                    (0..n)
                        .map(|i| if mask >> i & 1 == 1 { 1.0 } else { -1.0 })
                        .collect()
                })
                .collect()
        };
        if n_u > 12 || nz > 12 || n_dec < n_u {
            return Err(RoundingError::TooManySigns {
                inputs: n_u,
                states: nz,
            });
        }
        let unit = |n: usize, i: usize, sign: f64| -> Vec<f64> {
            let mut e = vec![0.0; n];
            e[i] = sign;
            e
        };
        let z = (0..nz)
            .map(|i| {
                Ok((
                    recession(&unit(nz, i, 1.0), &vec![0.0; n_u])?,
                    recession(&unit(nz, i, -1.0), &vec![0.0; n_u])?,
                ))
            })
            .collect::<Result<Vec<_>, RoundingError>>()?;
        let u = (0..n_u)
            .map(|j| {
                Ok((
                    recession(&vec![0.0; nz], &unit(n_u, j, 1.0))?,
                    recession(&vec![0.0; nz], &unit(n_u, j, -1.0))?,
                ))
            })
            .collect::<Result<Vec<_>, RoundingError>>()?;
        let mut l_u: f64 = 0.0;
        for s in signs(n_u) {
            l_u = l_u.max(recession(&vec![0.0; nz], &s)?);
        }
        let l_z = z.iter().map(|&(pos, neg)| pos.max(neg).max(0.0)).sum();
        Ok(Recession { z, u, l_u, l_z })
    }
}
