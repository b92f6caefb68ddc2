//! The first-stage LP at a rounded law: an `f32` table's inputs may miss the feasible set by
//! their rounding (a region at a constraint's boundary has its exact input on that boundary),
//! so "the LP with the inputs fixed" can be infeasible where the law is right. What is
//! measured instead is how far the rounded inputs are from a feasible input of the LP, and
//! the least cost within that distance; `verify` holds both against the table's rounding
//! certificate.

use crate::dense::dot;
use crate::lp::simplex::{solve_boxed, SimplexOptions, SimplexOutcome};
use crate::mplp::Mplp;

/// Box of the two LPs (far beyond every decision of a first-stage LP).
const BOX: f64 = 1e9;

/// The rounded inputs' distance to the LP's inputs and the least cost there.
#[derive(Clone, Copy, Debug)]
pub(super) struct NearestInput {
    /// `min ‖u − û‖∞` over the inputs `u` of feasible decisions (the decisions at `fixed`).
    pub distance: f64,
    /// `min c'y + d'ẑ` over feasible decisions whose inputs are within `distance` of `û`.
    pub cost: f64,
}

/// For the LP of `mplp` at `zhat` with the entries `fixed` of its decision rounded to
/// `values`: the distance of `values` to the feasible inputs and the least cost at that
/// distance; `None` when the LP itself is infeasible or the simplex fails.
pub(super) fn nearest_input(
    mplp: &Mplp,
    zhat: &[f64],
    fixed: &[usize],
    values: &[f64],
) -> Option<NearestInput> {
    let c = &mplp.c;
    let n = c.len();
    let mut g: Vec<Vec<f64>> = mplp.g.clone();
    let mut h: Vec<f64> = mplp
        .w
        .iter()
        .zip(&mplp.s)
        .map(|(w, s)| w + dot(s, zhat))
        .collect();
    for ((row, b), s) in mplp.aeq.iter().zip(&mplp.beq).zip(&mplp.seq) {
        let v = b + dot(s, zhat);
        g.push(row.clone());
        h.push(v);
        g.push(row.iter().map(|x| -x).collect());
        h.push(-v);
    }
    let offset = if mplp.d.is_empty() {
        0.0
    } else {
        dot(&mplp.d, zhat)
    };
    let options = SimplexOptions::default();
    // min t over (y, t): G y ≤ h, ±(y_j − v_j) ≤ t.
    let mut rows: Vec<Vec<f64>> = g
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.push(0.0);
            r
        })
        .collect();
    let mut rhs = h.to_vec();
    for (&j, &v) in fixed.iter().zip(values) {
        for sign in [1.0, -1.0] {
            let mut r = vec![0.0; n + 1];
            r[j] = sign;
            r[n] = -1.0;
            rows.push(r);
            rhs.push(sign * v);
        }
    }
    let mut objective = vec![0.0; n + 1];
    objective[n] = 1.0;
    let distance = match solve_boxed(&objective, &rows, &rhs, BOX, &options) {
        (SimplexOutcome::Optimal(opt), false) => opt.value.max(0.0),
        _ => return None,
    };
    // min c'y with the inputs within the distance (and its round-off) of the values.
    let reach = distance * (1.0 + 1e-9) + 1e-12;
    let mut rows = g;
    let mut rhs = h;
    for (&j, &v) in fixed.iter().zip(values) {
        for sign in [1.0, -1.0] {
            let mut r = vec![0.0; n];
            r[j] = sign;
            rows.push(r);
            rhs.push(sign * v + reach);
        }
    }
    match solve_boxed(c, &rows, &rhs, BOX, &options) {
        (SimplexOutcome::Optimal(opt), false) => Some(NearestInput {
            distance,
            cost: opt.value + offset,
        }),
        _ => None,
    }
}
