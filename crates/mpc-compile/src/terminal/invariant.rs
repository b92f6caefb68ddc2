//! Step 3: the maximal robust positively invariant set of u = K x inside Z and U.
//!
//! In deviation coordinates x = z − z_ref: Ω_0 = {x : x + z_ref ∈ Z, K x + u_ref ∈ U}, and
//! Ω_{k+1} = Ω_k ∩ ⋂_j {x : h (A_cl,j x) ≤ g − max_{v ∈ vert V} h E_j v − h d_j for every row
//! h x ≤ g of Ω_k}, with d_j = A_j z_ref + B_j u_ref + f_j − z_ref (constraint tightening over
//! the disturbance vertices; a nonzero d_j, i.e. (z_ref, u_ref) not an equilibrium of vertex
//! j, enters as a constant disturbance). It stops when every new row is implied by Ω_k: then
//! Ω_k is robust positively invariant and, being the limit of the recursion, the largest such
//! set inside Ω_0 (up to the slack [`TERMINAL_ROW_IMPLIED`]).

use super::{apply, row_times, Mat, TerminalError, VertexSystems, MAX_ITERATIONS, MAX_ROWS};
use crate::dense::dot;
use crate::geometry::HPolytope;
use crate::tolerances::{REGION_REDUNDANCY, TERMINAL_ROW_IMPLIED};

/// The terminal set and how it was reached.
#[derive(Debug, Clone, PartialEq)]
pub struct InvariantSet {
    /// Z_T in the state coordinates z (rows normalised, irredundant).
    pub set: HPolytope,
    /// Iterations until no row was added.
    pub iterations: usize,
    /// Radius of the largest ball inside Z_T.
    pub inradius: f64,
}

/// Worst-case shift of row h by the disturbance and the offset at vertex j:
/// max_v h E_j v + h d_j.
fn row_shift(h: &[f64], e: &Mat, disturbance: &[Vec<f64>], d: &[f64]) -> f64 {
    let he = row_times(h, e);
    let worst = disturbance
        .iter()
        .map(|v| dot(&he, v))
        .fold(f64::NEG_INFINITY, f64::max);
    (if worst.is_finite() { worst } else { 0.0 }) + dot(h, d)
}

/// The offsets d_j = A_j z_ref + B_j u_ref + f_j − z_ref.
pub(crate) fn offsets(sys: &VertexSystems<'_>) -> Vec<Vec<f64>> {
    (0..sys.a.len())
        .map(|j| {
            let az = apply(sys.a[j], sys.z_ref);
            let bu = apply(sys.b[j], sys.u_ref);
            (0..sys.z_ref.len())
                .map(|i| az[i] + bu[i] + sys.f[j][i] - sys.z_ref[i])
                .collect()
        })
        .collect()
}

/// Ω_0 in deviation coordinates.
fn admissible_set(sys: &VertexSystems<'_>, k: &Mat) -> HPolytope {
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (h, g) in sys.state.a.iter().zip(&sys.state.b) {
        a.push(h.clone());
        b.push(g - dot(h, sys.z_ref));
    }
    for (h, g) in sys.input.a.iter().zip(&sys.input.b) {
        a.push(row_times(h, k));
        b.push(g - dot(h, sys.u_ref));
    }
    HPolytope::new(a, b).normalized()
}

/// The recursion.
pub(crate) fn robust_invariant_set(
    sys: &VertexSystems<'_>,
    k: &Mat,
    closed: &[Mat],
) -> Result<InvariantSet, TerminalError> {
    let d = offsets(sys);
    let empty = || {
        TerminalError::Invariant(
            "the robust invariant set of u = K z is empty: the disturbance (and offsets) move \
             the state out of Z or the input out of U faster than K brings it back; give the \
             terminal set explicitly or shrink the disturbance"
                .into(),
        )
    };
    let mut omega = admissible_set(sys, k).remove_redundant(REGION_REDUNDANCY);
    if omega.chebyshev_ball().is_none() {
        return Err(empty());
    }
    for iteration in 1..=MAX_ITERATIONS {
        let mut new_a = Vec::new();
        let mut new_b = Vec::new();
        for (j, acl) in closed.iter().enumerate() {
            for (h, &g) in omega.a.iter().zip(&omega.b) {
                let row = row_times(h, acl);
                let rhs = g - row_shift(h, sys.e[j], sys.disturbance, &d[j]);
                let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm <= crate::tolerances::POLYTOPE_ROW_ZERO {
                    if rhs < -TERMINAL_ROW_IMPLIED * (1.0 + g.abs()) {
                        return Err(empty());
                    }
                    continue;
                }
                let sup = omega.support(&row).ok_or_else(|| {
                    TerminalError::Invariant("a support LP over the invariant set failed".into())
                })?;
                if sup > rhs + TERMINAL_ROW_IMPLIED * (1.0 + rhs.abs()) {
                    new_a.push(row);
                    new_b.push(rhs);
                }
            }
        }
        if new_a.is_empty() {
            let (_, inradius) = omega.chebyshev_ball().ok_or_else(empty)?;
            // Back to z = x + z_ref.
            let b = omega
                .a
                .iter()
                .zip(&omega.b)
                .map(|(h, g)| g + dot(h, sys.z_ref))
                .collect();
            return Ok(InvariantSet {
                set: HPolytope::new(omega.a, b),
                iterations: iteration - 1,
                inradius,
            });
        }
        let grown = omega.intersect(&HPolytope::new(new_a, new_b)).normalized();
        match grown.chebyshev_ball() {
            Some((_, r)) if r > 0.0 => {}
            _ => return Err(empty()),
        }
        omega = grown.remove_redundant(REGION_REDUNDANCY);
        if omega.len() > MAX_ROWS {
            return Err(TerminalError::Invariant(format!(
                "the robust invariant set needs more than {MAX_ROWS} rows after {iteration} \
                 iterations; give the terminal set explicitly"
            )));
        }
    }
    Err(TerminalError::Invariant(format!(
        "the robust invariant set recursion did not converge in {MAX_ITERATIONS} iterations \
         ({} rows); give the terminal set explicitly",
        omega.len()
    )))
}

#[cfg(test)]
mod tests {
    use super::super::closed_loops;
    use super::*;

    // One argument per field of the data: the tests read as the problem they state.
    #[allow(clippy::too_many_arguments)]
    fn sys<'a>(
        a: &'a [Mat],
        b: &'a [Mat],
        e: &'a [Mat],
        f: &'a [Vec<f64>],
        disturbance: &'a [Vec<f64>],
        state: &'a HPolytope,
        input: &'a HPolytope,
        q: &'a Mat,
        r: &'a Mat,
    ) -> VertexSystems<'a> {
        VertexSystems {
            a: a.iter().collect(),
            b: b.iter().collect(),
            e: e.iter().collect(),
            f: f.iter().collect(),
            index: (0..a.len()).collect(),
            disturbance,
            state,
            input,
            q,
            r,
            z_ref: &[0.0, 0.0][..state.dim()],
            u_ref: &[0.0],
        }
    }

    /// Every row h z ≤ g of the set, every vertex j and disturbance vertex v:
    /// max_{z ∈ set} h (A_cl,j z + E_j v + f_j) ≤ g (LPs).
    fn assert_invariant(s: &VertexSystems<'_>, k: &Mat, set: &HPolytope) {
        let closed = closed_loops(s, k);
        for (j, acl) in closed.iter().enumerate() {
            for (h, &g) in set.a.iter().zip(&set.b) {
                let sup = set.support(&row_times(h, acl)).unwrap();
                let shift = row_shift(h, s.e[j], s.disturbance, s.f[j]);
                assert!(sup + shift <= g + 1e-8, "row {h:?}: {sup} + {shift} > {g}");
            }
        }
        // Inside Z and K z ∈ U: every vertex of the set.
        for x in set.vertices().unwrap() {
            assert!(s.state.contains(&x, 1e-9));
            assert!(s.input.contains(&apply(k, &x), 1e-9));
        }
    }

    /// 1-D: x⁺ = 0.5 x + u + v, |v| ≤ 0.2, u = K x with K = −0.25, |x| ≤ 1, |u| ≤ 0.1. The
    /// input bound gives |x| ≤ 0.4; the closed loop 0.25 x + v stays within 0.25·0.4 + 0.2 =
    /// 0.3 ≤ 0.4, so Ω = [−0.4, 0.4] after one check.
    #[test]
    fn scalar_set_is_the_input_bound() {
        let (a, b, e) = (
            vec![vec![vec![0.5]]],
            vec![vec![vec![1.0]]],
            vec![vec![vec![1.0]]],
        );
        let f = vec![vec![0.0]];
        let dist = vec![vec![-0.2], vec![0.2]];
        let state = HPolytope::from_box(&[-1.0], &[1.0]);
        let input = HPolytope::from_box(&[-0.1], &[0.1]);
        let (q, r) = (vec![vec![1.0]], vec![vec![1.0]]);
        let s = sys(&a, &b, &e, &f, &dist, &state, &input, &q, &r);
        let k = vec![vec![-0.25]];
        let out = robust_invariant_set(&s, &k, &closed_loops(&s, &k)).unwrap();
        let (lo, hi) = out.set.bounding_box().unwrap();
        assert!(
            (hi[0] - 0.4).abs() < 1e-12 && (lo[0] + 0.4).abs() < 1e-12,
            "{out:?}"
        );
        assert_eq!(out.iterations, 0);
        assert_invariant(&s, &k, &out.set);
        // A disturbance of 0.35 > 0.4 − 0.1 cannot be held inside [−0.4, 0.4]: the recursion
        // shrinks the set to nothing.
        let dist = vec![vec![-0.35], vec![0.35]];
        let s = sys(&a, &b, &e, &f, &dist, &state, &input, &q, &r);
        let err = robust_invariant_set(&s, &k, &closed_loops(&s, &k)).unwrap_err();
        assert!(err.to_string().contains("empty"), "{err}");
    }

    /// 2-D, two vertex systems and a disturbance: the set is strictly smaller than Ω_0,
    /// contains the origin, and is robustly invariant (checked by LPs, independently).
    #[test]
    fn two_vertex_set_is_invariant_by_lps() {
        let a = vec![
            vec![vec![1.0, 0.1], vec![0.0, 1.0]],
            vec![vec![1.0, 0.1], vec![0.0, 1.0]],
        ];
        let b = vec![vec![vec![0.005], vec![0.1]], vec![vec![0.004], vec![0.08]]];
        let e = vec![vec![vec![0.0], vec![0.05]], vec![vec![0.0], vec![0.04]]];
        let f = vec![vec![0.0, 0.0]; 2];
        let dist = vec![vec![-1.0], vec![1.0]];
        let state = HPolytope::from_box(&[-2.0, -2.0], &[2.0, 2.0]);
        let input = HPolytope::from_box(&[-1.0], &[1.0]);
        let (q, r) = (vec![vec![1.0, 0.0], vec![0.0, 0.1]], vec![vec![0.1]]);
        let s = sys(&a, &b, &e, &f, &dist, &state, &input, &q, &r);
        let k = super::super::gain::local_gain(&s).unwrap().k;
        let out = robust_invariant_set(&s, &k, &closed_loops(&s, &k)).unwrap();
        assert!(out.iterations >= 1, "{out:?}");
        assert!(out.set.contains(&[0.0, 0.0], -1e-3));
        assert_invariant(&s, &k, &out.set);
        // Ω_0 itself is not invariant: some row of Z ∩ {Kz ∈ U} is violated one step later.
        let omega0 = admissible_set(&s, &k);
        let closed = closed_loops(&s, &k);
        let violated = omega0.a.iter().zip(&omega0.b).any(|(h, &g)| {
            closed.iter().enumerate().any(|(j, acl)| {
                omega0.support(&row_times(h, acl)).unwrap()
                    + row_shift(h, s.e[j], s.disturbance, s.f[j])
                    > g + 1e-6
            })
        });
        assert!(violated);
    }
}
