//! The three LPs of the envelope method on an mpLP `min c'v s.t. G v <= w + S z,
//! A_th z <= b_th`, in any number of parameters: the optimum at a point, the support of the
//! feasible parameter set in a direction, and the excess of an interpolated simplex over the
//! optimum.
//!
//! Each is solved first by row generation over the mpLP's rows (screened by their Pólya
//! groups: [`RowGeneration`], the two-parameter method's LPs); when that does not end at an
//! optimum, the whole LP is solved by the compiler's simplex, again with stricter pivots, then
//! by clarabel (an LP whose data are feasible by construction can be ended infeasible by
//! ill-conditioned pivots).

use super::EnvelopeError;
use crate::dense::dot;
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::lp::simplex::{solve_box_free, solve_boxed, SimplexOptions, SimplexOutcome};
use crate::mplp::approximate::{excess_extra_rows, FitVertex, FittedLaw, RowGeneration};
use crate::mplp::{Mplp, RowScreening};

/// An optimal decision and its value.
pub(super) type Sample = (Vec<f64>, f64);
/// An excess over the tolerance and the barycentric coordinates of its maximiser.
pub(super) type Excess = (f64, Vec<f64>);

/// A lower bound of the value function everywhere, `J(z) >= g'z + c` (weak duality), with the
/// multipliers it is made of, from which a check recomputes it ([`plane_of`]).
#[derive(Clone, Debug)]
pub(super) struct Plane {
    pub g: Vec<f64>,
    pub c: f64,
    /// (row of the mpLP, multiplier ≥ 0).
    pub multipliers: Vec<(usize, f64)>,
}

/// The plane that multipliers `λ >= 0` on rows of `p` give by weak duality: for every z,
/// `J(z) >= −λ'(w + S z) − ‖c + G'λ‖₁ · BIG` with the decision in the excess LP's box
/// (|v| <= BIG): (g, c, the residual's charge). None for a negative or non-finite multiplier
/// or a row out of range.
pub(super) fn plane_of(p: &Mplp, multipliers: &[(usize, f64)]) -> Option<(Vec<f64>, f64, f64)> {
    let mut residual = p.c.clone();
    let mut g = vec![0.0; p.nx()];
    let mut c = 0.0;
    for &(i, l) in multipliers {
        if !(l >= 0.0 && l.is_finite()) || i >= p.g.len() {
            return None;
        }
        for (res, gi) in residual.iter_mut().zip(&p.g[i]) {
            *res += l * gi;
        }
        for (gk, sk) in g.iter_mut().zip(&p.s[i]) {
            *gk -= l * sk;
        }
        c -= l * p.w[i];
    }
    let charge = residual.iter().map(|v| v.abs()).sum::<f64>() * BIG;
    Some((g, c - charge, charge))
}

/// Largest `‖c + G_A'λ‖₁ · BIG` (the dual residual's worst effect on a plane, with the
/// decision inside the excess LP's own box) for which a plane is kept.
const PLANE_RESIDUAL: f64 = 1e-7;
/// Multipliers below minus this make a dual infeasible (smaller negative ones are round-off
/// and count as zero, their effect is in the residual).
const PLANE_NEGATIVE_MULTIPLIER: f64 = 1e-12;

/// Starting bounding box of the simplex (grown where it binds without a ray).
const BIG: f64 = 1e7;
/// Stricter pivots and more frequent refactorisation for the second attempt.
const RETRY_PIVOT_TOL: f64 = 1e-7;
const RETRY_REFACTOR_EVERY: usize = 8;

/// `min c'y s.t. rows·y <= h` (and `eq·y = 1` when given, as two rows for the simplex):
/// the optimal y, or None when infeasible.
fn solve(
    c: &[f64],
    rows: &[Vec<f64>],
    h: &[f64],
    eq: Option<&[f64]>,
) -> Result<Option<Vec<f64>>, EnvelopeError> {
    let mut all = rows.to_vec();
    let mut rhs = h.to_vec();
    if let Some(e) = eq {
        all.push(e.to_vec());
        rhs.push(1.0);
        all.push(e.iter().map(|v| -v).collect());
        rhs.push(-1.0);
    }
    let first = solve_box_free(c, &all, &rhs, BIG, &SimplexOptions::default());
    if let Ok(SimplexOutcome::Optimal(o)) = first {
        return Ok(Some(o.y));
    }
    let retry = SimplexOptions {
        pivot_tol: RETRY_PIVOT_TOL,
        refactor_every: RETRY_REFACTOR_EVERY,
        ..SimplexOptions::default()
    };
    if let Ok(SimplexOutcome::Optimal(o)) = solve_box_free(c, &all, &rhs, BIG, &retry) {
        return Ok(Some(o.y));
    }
    let (a_eq, b_eq): (Vec<Vec<f64>>, Vec<f64>) = match eq {
        Some(e) => (vec![e.to_vec()], vec![1.0]),
        None => (Vec::new(), Vec::new()),
    };
    match solve_lp(c, rows, h, &a_eq, &b_eq) {
        LpOutcome::Optimal { x, .. } => Ok(Some(x)),
        LpOutcome::Infeasible => Ok(None),
        other => Err(EnvelopeError::Lp(format!("{other:?}"))),
    }
}

/// The LPs of one mpLP.
pub(super) struct Lps<'a> {
    p: &'a Mplp,
    generation: RowGeneration<'a>,
}

impl<'a> Lps<'a> {
    pub(super) fn new(
        p: &'a Mplp,
        screening: Option<&RowScreening>,
    ) -> Result<Self, EnvelopeError> {
        let generation =
            RowGeneration::new(p, screening).map_err(|e| EnvelopeError::Lp(e.to_string()))?;
        Ok(Self { p, generation })
    }

    /// The optimum at `z` ([`at_point`]).
    pub(super) fn at(&self, z: &[f64]) -> Result<Option<Sample>, EnvelopeError> {
        match self.generation.at(z) {
            Ok(Some(found)) => Ok(Some(found)),
            _ => at_point(self.p, z),
        }
    }

    /// The support point in direction `d` ([`support`]).
    pub(super) fn support(&self, d: &[f64]) -> Result<Option<Vec<f64>>, EnvelopeError> {
        match self.generation.support(d) {
            Ok(Some(found)) => Ok(Some(found)),
            _ => support(self.p, d),
        }
    }

    /// The rows near active at the sample (v, z): where row generation starts.
    pub(super) fn near_active(&self, v: &[f64], z: &[f64]) -> Vec<usize> {
        self.generation.near_active(v, z)
    }

    /// Whether every row holds at (v, z) within `tolerance`, each scaled by its largest
    /// coefficient (at least 1).
    pub(super) fn feasible(&self, v: &[f64], z: &[f64], tolerance: f64) -> bool {
        self.generation.feasible(v, z, tolerance)
    }

    /// A lower plane of J that touches it at the sample (v, z): the multipliers of the LP
    /// restricted to the rows `active` (those near active at v), which are dual feasible
    /// for the whole LP, so that `J(y) >= −λ'(w_A + S_A y)` at every y by weak duality;
    /// the residual of `c + G_A'λ = 0` is charged with the decision bounded by the
    /// excess LP's box. None when the restricted LP does not end at an optimum with the box
    /// slack, or the residual is too large.
    pub(super) fn plane(&self, z: &[f64], active: &[usize]) -> Option<Plane> {
        let p = self.p;
        let rows: Vec<Vec<f64>> = active.iter().map(|&i| p.g[i].clone()).collect();
        let h: Vec<f64> = active.iter().map(|&i| p.w[i] + dot(&p.s[i], z)).collect();
        let (SimplexOutcome::Optimal(o), false) =
            solve_boxed(&p.c, &rows, &h, BIG, &SimplexOptions::default())
        else {
            return None;
        };
        let mut multipliers = Vec::new();
        for (&r, &l) in o.basis.iter().zip(&o.lambda) {
            if r >= active.len() {
                continue;
            }
            if l < -PLANE_NEGATIVE_MULTIPLIER {
                return None;
            }
            multipliers.push((active[r], l.max(0.0)));
        }
        let (g, c, charge) = plane_of(p, &multipliers)?;
        (charge <= PLANE_RESIDUAL).then_some(Plane { g, c, multipliers })
    }

    /// An affine law feasible at every vertex and within its cost bound there, at the least
    /// total cost at the vertices (the two-parameter merge's fit); None when the fit finds
    /// none (or fails numerically).
    pub(super) fn fit_law(&self, vertices: &[FitVertex<'_>]) -> Option<FittedLaw> {
        self.generation.fit_law(vertices).ok().flatten()
    }

    /// The excess of a simplex ([`excess`]), from the rows `hint`.
    pub(super) fn excess(
        &self,
        z: &[Vec<f64>],
        j: &[f64],
        a: f64,
        r: f64,
        hint: &[usize],
    ) -> Result<Option<Excess>, EnvelopeError> {
        match self.generation.excess(z, j, a, r, hint) {
            Ok(Some((value, lambda))) => {
                let lambda: Vec<f64> = lambda.iter().map(|l| l.max(0.0)).collect();
                let total: f64 = lambda.iter().sum();
                Ok(Some((value, lambda.iter().map(|l| l / total).collect())))
            }
            _ => excess(self.p, z, j, a, r),
        }
    }
}

/// `min c'v s.t. G v <= w + S z` at the point `z`: (v, c'v), None when infeasible.
pub(super) fn at_point(p: &Mplp, z: &[f64]) -> Result<Option<Sample>, EnvelopeError> {
    let h: Vec<f64> = p.w.iter().zip(&p.s).map(|(w, s)| w + dot(s, z)).collect();
    Ok(solve(&p.c, &p.g, &h, None)?.map(|v| {
        let value = dot(&p.c, &v);
        (v, value)
    }))
}

/// The point `z` of the feasible parameter set (`∃ v: G v <= w + S z`, `A_th z <= b_th`)
/// that maximises `d'z`; None when the set is empty.
pub(super) fn support(p: &Mplp, d: &[f64]) -> Result<Option<Vec<f64>>, EnvelopeError> {
    let (nv, nz) = (p.c.len(), d.len());
    let mut c = vec![0.0; nv];
    c.extend(d.iter().map(|v| -v));
    let mut rows: Vec<Vec<f64>> =
        p.g.iter()
            .zip(&p.s)
            .map(|(g, s)| g.iter().copied().chain(s.iter().map(|v| -v)).collect())
            .collect();
    let mut h = p.w.clone();
    for (a, b) in p.a_th.iter().zip(&p.b_th) {
        rows.push(
            std::iter::repeat_n(0.0, nv)
                .chain(a.iter().copied())
                .collect(),
        );
        h.push(*b);
    }
    Ok(solve(&c, &rows, &h, None)?.map(|y| y[nv..nv + nz].to_vec()))
}

/// The LP of [`excess_by_planes`] in (λ_0 … λ_n, t, w): minimise `−Σ λ_i J_i + t + w` subject
/// to `λ >= 0`, `t >= L_k(Σ λ_i z_i)` for each plane, `w >= a`, `w >= r·t`, `Σ λ_i = 1`:
/// (objective, rows, right-hand sides, the row of Σ λ_i), for the construction's simplex and
/// the certificate's clarabel alike.
pub(super) fn planes_lp(
    z: &[Vec<f64>],
    j: &[f64],
    planes: &[(&[f64], f64)],
    a: f64,
    r: f64,
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let k = z.len();
    let mut c: Vec<f64> = j.iter().map(|v| -v).collect();
    c.extend([1.0, 1.0]);
    let mut rows = Vec::with_capacity(k + planes.len() + 2);
    let mut h = Vec::with_capacity(rows.capacity());
    for i in 0..k {
        let mut row = vec![0.0; k + 2];
        row[i] = -1.0;
        rows.push(row);
        h.push(0.0);
    }
    for (g, off) in planes {
        // Σ λ_i (g'z_i + c) − t <= 0 (with Σ λ_i = 1).
        let mut row: Vec<f64> = z.iter().map(|zi| dot(g, zi) + off).collect();
        row.extend([-1.0, 0.0]);
        rows.push(row);
        h.push(0.0);
    }
    let mut row = vec![0.0; k + 2];
    row[k + 1] = -1.0;
    rows.push(row);
    h.push(-a);
    let mut row = vec![0.0; k + 2];
    row[k] = r;
    row[k + 1] = -1.0;
    rows.push(row);
    h.push(0.0);
    let mut sum = vec![1.0; k];
    sum.extend([0.0, 0.0]);
    (c, rows, h, sum)
}

/// An upper bound of the simplex's excess ([`excess`]) from lower planes of J: `max Σ λ_i J_i
/// − t − max(a, r·t)` with `t >= max_k L_k(Σ λ_i z_i)` (≤ J), over λ in the unit simplex;
/// the expression decreases in t, so with t below J it is at least the excess. A small LP
/// (nz + 3 columns, [`planes_lp`]); None when it does not solve.
pub(super) fn excess_by_planes(
    z: &[Vec<f64>],
    j: &[f64],
    planes: &[&Plane],
    a: f64,
    r: f64,
) -> Option<Excess> {
    let k = z.len();
    let read: Vec<(&[f64], f64)> = planes.iter().map(|p| (p.g.as_slice(), p.c)).collect();
    let (c, rows, h, sum) = planes_lp(z, j, &read, a, r);
    let y = solve(&c, &rows, &h, Some(&sum)).ok()??;
    let value = -dot(&c, &y);
    let lambda: Vec<f64> = y[..k].iter().map(|l| l.max(0.0)).collect();
    let total: f64 = lambda.iter().sum();
    Some((value, lambda.iter().map(|l| l / total).collect()))
}

/// The excess LP of the simplex with vertices `z` and values `j` in (λ, v, t): minimise
/// `c'v + t − Σ λ_i J_i` subject to `G v − Σ λ_i S z_i <= w`, `λ >= 0`, `t >= a`,
/// `t >= r·c'v`, `Σ λ_i = 1`: (objective, rows, right-hand sides, the row of Σ λ_i), for the
/// construction's simplex and the certificate's clarabel alike.
pub(super) fn excess_lp(
    p: &Mplp,
    z: &[Vec<f64>],
    j: &[f64],
    a: f64,
    r: f64,
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let (c, extra, extra_h, sum) = excess_extra_rows(p, j, a, r);
    let mut rows = Vec::with_capacity(p.g.len() + extra.len());
    let mut h = Vec::with_capacity(p.g.len() + extra.len());
    for ((g, s), w) in p.g.iter().zip(&p.s).zip(&p.w) {
        let mut row: Vec<f64> = z.iter().map(|zi| -dot(s, zi)).collect();
        row.extend_from_slice(g);
        row.push(0.0);
        rows.push(row);
        h.push(*w);
    }
    rows.extend(extra);
    h.extend(extra_h);
    (c, rows, h, sum)
}

/// The largest excess over the tolerance of the interpolation on the simplex with vertices
/// `z` and values `j`: `max Σ λ_i J_i − c'v − max(a, r·c'v)` over λ in the unit simplex and
/// v feasible at `Σ λ_i z_i` ([`excess_lp`]). The objective is concave in (λ, v), so with an
/// epigraph variable it is one LP; it decreases with c'v, so v is optimal at the maximiser.
/// Returns (excess, λ); None if infeasible (the vertices are feasible samples, so only
/// round-off gives that).
pub(super) fn excess(
    p: &Mplp,
    z: &[Vec<f64>],
    j: &[f64],
    a: f64,
    r: f64,
) -> Result<Option<Excess>, EnvelopeError> {
    let (k, nv) = (z.len(), p.c.len());
    let (c, rows, h, sum) = excess_lp(p, z, j, a, r);
    let Some(y) = solve(&c, &rows, &h, Some(&sum))? else {
        return Ok(None);
    };
    let lambda: Vec<f64> = y[..k].iter().map(|l| l.max(0.0)).collect();
    let total: f64 = lambda.iter().sum();
    let lambda: Vec<f64> = lambda.iter().map(|l| l / total).collect();
    let cost = dot(&p.c, &y[k..k + nv]);
    let value = lambda.iter().zip(j).map(|(l, j)| l * j).sum::<f64>() - cost - a.max(r * cost);
    Ok(Some((value, lambda)))
}
