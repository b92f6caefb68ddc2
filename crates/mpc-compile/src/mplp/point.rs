//! The LP of an mpLP at one parameter at a time, for checks that probe a solution at many
//! points: every row read (no screening), each solve warm-started from the previous optimal
//! basis (dual feasible whatever the parameter, since only the right-hand side changes),
//! optionally with some decision variables fixed.
//!
//! Used by the checkpoint checks (`dp::checkpoint`) and by `verify`'s region check.

use crate::dense::dot;
use crate::lp::simplex::{InequalityLp, SimplexOutcome};
use crate::tolerances::LP_BOX_BINDING;

use super::{Mplp, MplpOptions};

/// What [`PointLp::at`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum AtPoint {
    /// The optimum `c'y + d'x`.
    Optimal(f64),
    /// No feasible `y`.
    Infeasible,
    /// The box bound at the optimum, or the simplex failed: no conclusion.
    Unknown,
}

/// `min c'y + d'x  s.t.  G y <= w + S x,  A_eq y = b_eq + S_eq x`, and `y_k = v_k` for the
/// fixed variables when values are given, in the bounding box `|y_i| <= big`.
pub(crate) struct PointLp<'a> {
    mplp: &'a Mplp,
    lp: InequalityLp,
    /// Decision variables that [`Self::at`] can fix, in the order of its values.
    fixed: Vec<usize>,
    /// Rows before the bounding box.
    m: usize,
    options: &'a MplpOptions,
    warm: Vec<usize>,
}

impl<'a> PointLp<'a> {
    /// The LP of `mplp`, with rows that can fix the variables `fixed` (inactive unless
    /// [`Self::at`] is given values); box bound and simplex settings from `options`.
    pub(crate) fn new(mplp: &'a Mplp, fixed: Vec<usize>, options: &'a MplpOptions) -> Self {
        let n = mplp.c.len();
        let m = mplp.g.len() + 2 * mplp.aeq.len() + 2 * fixed.len();
        let mut flat = Vec::with_capacity((m + 2 * n) * n);
        for r in &mplp.g {
            flat.extend_from_slice(r);
        }
        for r in &mplp.aeq {
            flat.extend_from_slice(r);
            flat.extend(r.iter().map(|v| -v));
        }
        let unit = |flat: &mut Vec<f64>, i: usize, sign: f64| {
            let start = flat.len();
            flat.resize(start + n, 0.0);
            flat[start + i] = sign;
        };
        for &k in &fixed {
            unit(&mut flat, k, 1.0);
            unit(&mut flat, k, -1.0);
        }
        for i in 0..n {
            unit(&mut flat, i, 1.0);
            unit(&mut flat, i, -1.0);
        }
        let lp = InequalityLp::from_flat(&mplp.c, flat);
        let warm = lp.box_start_basis(m);
        Self {
            mplp,
            lp,
            fixed,
            m,
            options,
            warm,
        }
    }

    /// The optimum at parameter `x`, with the fixed variables at `values` when given
    /// (`values[k]` for `fixed[k]`).
    pub(crate) fn at(&mut self, x: &[f64], values: Option<&[f64]>) -> AtPoint {
        let p = self.mplp;
        let n = p.c.len();
        let big = self.options.big;
        let mut h = Vec::with_capacity(self.m + 2 * n);
        h.extend(p.w.iter().zip(&p.s).map(|(w, s)| w + dot(s, x)));
        for (b, s) in p.beq.iter().zip(&p.seq) {
            let v = b + dot(s, x);
            h.push(v);
            h.push(-v);
        }
        for k in 0..self.fixed.len() {
            match values.and_then(|v| v.get(k)) {
                Some(&v) => {
                    h.push(v);
                    h.push(-v);
                }
                None => {
                    h.push(big);
                    h.push(big);
                }
            }
        }
        h.resize(self.m + 2 * n, big);
        let settings = &self.options.simplex;
        let mut out = self.lp.solve(&h, &self.warm, settings);
        if matches!(out, SimplexOutcome::BadStart | SimplexOutcome::Failed(_)) {
            out = self
                .lp
                .solve(&h, &self.lp.box_start_basis(self.m), settings);
        }
        match out {
            SimplexOutcome::Optimal(opt) => {
                let binding = opt
                    .basis
                    .iter()
                    .zip(&opt.lambda)
                    .any(|(&r, &l)| r >= self.m && l > LP_BOX_BINDING);
                self.warm = opt.basis;
                if binding {
                    return AtPoint::Unknown;
                }
                let d = if p.d.is_empty() { 0.0 } else { dot(&p.d, x) };
                AtPoint::Optimal(opt.value + d)
            }
            SimplexOutcome::Infeasible { .. } => AtPoint::Infeasible,
            _ => AtPoint::Unknown,
        }
    }
}
