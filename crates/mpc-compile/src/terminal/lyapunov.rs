//! Step 2 (continued): the ∞-norm control Lyapunov weight on the contractive polytope.
//!
//! With C = {‖P0 x‖∞ ≤ 1} λ*-contractive for every A_cl,j and
//! c = max_{x ∈ C} (‖Q x‖∞ + ‖R K x‖∞), the weight P = c/(1 − λ*)·P0 satisfies, for every x
//! and every vertex j,
//!
//!   ‖P A_cl,j x‖∞ + ‖Q x‖∞ + ‖R K x‖∞ ≤ ‖P x‖∞,
//!
//! because ‖P A_cl,j x‖∞ ≤ λ* ‖P x‖∞ and ‖Qx‖∞ + ‖RKx‖∞ ≤ c ‖P0 x‖∞ = (1 − λ*) ‖P x‖∞ (both
//! sides are positively homogeneous, so C's boundary is enough). For the ∞-norm,
//! ‖Qx‖∞ + ‖RKx‖∞ = max over rows and signs of (±q_i ± (RK)_k) x, so c is one support LP
//! per row pair (q_i, (RK)_k) and sign (C is symmetric, so the overall sign is free).

use super::contractive::ContractivePolytope;
use super::{inf_norm, Mat, TerminalError};

/// The weight and the numbers it was built from.
#[derive(Debug, Clone, PartialEq)]
pub struct LyapunovWeight {
    /// P = c/(1 − λ*)·P0, rows of P0 scaled.
    pub p: Mat,
    /// The contractive polytope (P0, λ, λ*).
    pub polytope: ContractivePolytope,
    /// c = max over C of ‖Qx‖∞ + ‖RKx‖∞.
    pub c: f64,
}

/// Builds P from the contractive polytope.
pub(crate) fn lyapunov_weight(
    set: &ContractivePolytope,
    q: &Mat,
    r: &Mat,
    k: &Mat,
) -> Result<LyapunovWeight, TerminalError> {
    let poly = set.polytope();
    let rk: Mat = r
        .iter()
        .map(|row| {
            let nz = k.first().map_or(0, Vec::len);
            (0..nz)
                .map(|c| row.iter().zip(k).map(|(ri, krow)| ri * krow[c]).sum())
                .collect()
        })
        .collect();
    let mut c = 0.0f64;
    for qi in q {
        for rk_k in &rk {
            for sign in [1.0, -1.0] {
                let dir: Vec<f64> = qi.iter().zip(rk_k).map(|(a, b)| a + sign * b).collect();
                if inf_norm(&dir) == 0.0 {
                    continue;
                }
                let v = poly.support(&dir).ok_or_else(|| {
                    TerminalError::Contractive(
                        "a support LP for the Lyapunov constant failed".into(),
                    )
                })?;
                c = c.max(v);
            }
        }
    }
    if set.achieved >= 1.0 {
        return Err(TerminalError::Contractive(format!(
            "the contraction factor λ* = {} is not below 1",
            set.achieved
        )));
    }
    let mu = c / (1.0 - set.achieved);
    let p = set
        .p0
        .iter()
        .map(|row| row.iter().map(|v| canonical(mu * v)).collect())
        .collect();
    Ok(LyapunovWeight {
        p,
        polytope: set.clone(),
        c,
    })
}

fn canonical(x: f64) -> f64 {
    // -0.0 and 0.0 are the same datum of the spec hash.
    if x == 0.0 {
        0.0
    } else {
        x
    }
}

/// max_j over the vertices of C of ‖P A_cl,j x‖∞ + ‖Qx‖∞ + ‖RKx‖∞ − ‖Px‖∞ (≤ 0 when the
/// decrease holds; exact on C because the left part is convex and ‖Px‖∞ is constant on C's
/// boundary, which holds the vertices). For tests and reports.
pub fn worst_decrease(
    p: &Mat,
    vertices: &[Vec<f64>],
    closed: &[Mat],
    q: &Mat,
    r: &Mat,
    k: &Mat,
) -> f64 {
    use super::apply;
    let mut worst = f64::NEG_INFINITY;
    for x in vertices {
        let stage = inf_norm(&apply(q, x)) + inf_norm(&apply(r, &apply(k, x)));
        let now = inf_norm(&apply(p, x));
        for acl in closed {
            let next = inf_norm(&apply(p, &apply(acl, x)));
            worst = worst.max(next + stage - now);
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::super::contractive::contractive_polytope;
    use super::super::gain::local_gain;
    use super::super::{closed_loops, VertexSystems};
    use super::*;
    use crate::geometry::HPolytope;

    /// A two-vertex double integrator (the input gain varies by ±30 %): the decrease holds on
    /// every vertex of C for both vertex systems, and fails once P is scaled down by 10 %.
    #[test]
    fn decrease_holds_on_the_vertices_and_fails_for_a_smaller_weight() {
        let a = vec![vec![1.0, 0.1], vec![0.0, 1.0]];
        let b1 = vec![vec![0.0035], vec![0.07]];
        let b2 = vec![vec![0.0065], vec![0.13]];
        let e = vec![Vec::new(), Vec::new()];
        let f = vec![0.0, 0.0];
        let state = HPolytope::from_box(&[-5.0, -5.0], &[5.0, 5.0]);
        let input = HPolytope::from_box(&[-1.0], &[1.0]);
        let q = vec![vec![1.0, 0.0], vec![0.0, 0.1]];
        let r = vec![vec![0.1]];
        let sys = VertexSystems {
            a: vec![&a, &a],
            b: vec![&b1, &b2],
            e: vec![&e, &e],
            f: vec![&f, &f],
            index: vec![0, 1],
            disturbance: &[],
            state: &state,
            input: &input,
            q: &q,
            r: &r,
            z_ref: &[0.0, 0.0],
            u_ref: &[0.0],
        };
        let gain = local_gain(&sys).unwrap();
        let closed = closed_loops(&sys, &gain.k);
        let set = contractive_polytope(&closed, &[5.0, 5.0], 0.98).unwrap();
        assert!(set.achieved <= 0.98 + 1e-9 && set.achieved > gain.spectral_radius - 1e-9);
        let w = lyapunov_weight(&set, &q, &r, &gain.k).unwrap();
        let vertices = set.polytope().vertices().unwrap();
        assert!(vertices.len() >= 4);
        let worst = worst_decrease(&w.p, &vertices, &closed, &q, &r, &gain.k);
        assert!(worst <= 1e-9, "decrease violated by {worst}");
        // Tight: some vertex is within round-off of equality at some vertex system, so a
        // 10 % smaller weight violates the decrease there.
        let smaller: Mat =
            w.p.iter()
                .map(|row| row.iter().map(|v| 0.9 * v).collect())
                .collect();
        let worst_small = worst_decrease(&smaller, &vertices, &closed, &q, &r, &gain.k);
        assert!(
            worst_small > 1e-6,
            "a smaller P still decreases: {worst_small}"
        );
    }
}
