//! Step 2: a λ-contractive polytope C = {x : ‖P0 x‖∞ ≤ 1} of the closed loops A_cl,j:
//! A_cl,j C ⊆ λ C for every vertex j, i.e. ‖P0 A_cl,j x‖∞ ≤ λ ‖P0 x‖∞.
//!
//! Recursion C_0 = a box, C_{k+1} = C_k ∩ ⋂_j {x : A_cl,j x ∈ λ C_k}; it stops when every new
//! row is implied by C_k (then C_k is λ-contractive). The sets are symmetric (linear maps of
//! a symmetric box), so they are kept as row pairs ±p ≤ 1: the rows of P0. Implied rows are
//! found by support LPs (`HPolytope::support`, the crate's exact simplex).

use super::{inf_norm, row_times, Mat, TerminalError, MAX_ITERATIONS, MAX_ROWS};
use crate::geometry::HPolytope;
use crate::tolerances::TERMINAL_ROW_IMPLIED;

/// A symmetric polytope {x : |p_i x| ≤ 1 for every row p_i of `p0`}.
#[derive(Debug, Clone, PartialEq)]
pub struct ContractivePolytope {
    /// Rows of P0 (one per ± pair), irredundant.
    pub p0: Mat,
    /// Target λ of the recursion.
    pub target: f64,
    /// Achieved contraction λ* = max_j max_{x ∈ C} ‖P0 A_cl,j x‖∞ ≤ target.
    pub achieved: f64,
    /// Iterations until no new row was needed.
    pub iterations: usize,
}

impl ContractivePolytope {
    /// The polytope in H-form (rows +p, −p for each p, in that order).
    pub fn polytope(&self) -> HPolytope {
        pairs_polytope(&self.p0)
    }
}

/// H-form of {|p_i x| ≤ 1}, rows normalised.
fn pairs_polytope(p0: &Mat) -> HPolytope {
    let mut a = Vec::with_capacity(2 * p0.len());
    let mut b = Vec::with_capacity(2 * p0.len());
    for p in p0 {
        let n = p.iter().map(|v| v * v).sum::<f64>().sqrt();
        a.push(p.iter().map(|v| v / n).collect());
        b.push(1.0 / n);
        a.push(p.iter().map(|v| -v / n).collect());
        b.push(1.0 / n);
    }
    HPolytope::new(a, b)
}

/// max_{x ∈ set} p x (= max |p x| on a symmetric set).
fn support(set: &HPolytope, p: &[f64]) -> Result<f64, TerminalError> {
    set.support(p).ok_or_else(|| {
        TerminalError::Contractive("a support LP over the contractive polytope failed".into())
    })
}

/// Half-widths of the start box: the distance from z_ref to the bounds of Z's bounding box
/// (the smaller side; the whole half-width when z_ref lies on a bound), so that the polytope
/// has the units of the state set.
pub(crate) fn start_box(state: &HPolytope, z_ref: &[f64]) -> Result<Vec<f64>, TerminalError> {
    let (lo, hi) = state
        .bounding_box()
        .ok_or(TerminalError::StateBoundingBox)?;
    Ok((0..lo.len())
        .map(|i| {
            let s = (z_ref[i] - lo[i]).min(hi[i] - z_ref[i]);
            if s > 0.0 {
                s
            } else {
                0.5 * (hi[i] - lo[i]).max(f64::MIN_POSITIVE)
            }
        })
        .collect())
}

/// Removes, in order, every pair implied by the others.
fn remove_redundant_pairs(p0: &mut Mat) -> Result<(), TerminalError> {
    let mut i = 0;
    while i < p0.len() {
        let others: Mat = p0
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != i)
            .map(|(_, p)| p.clone())
            .collect();
        // Without the pair, the rest may be unbounded: support() clips at a large box, so an
        // unbounded direction reads as "not implied", which is right.
        let implied = !others.is_empty()
            && support(&pairs_polytope(&others), &p0[i])? <= 1.0 + TERMINAL_ROW_IMPLIED;
        if implied {
            p0.remove(i);
        } else {
            i += 1;
        }
    }
    Ok(())
}

/// The recursion from the box with half-widths `half_widths`.
pub(crate) fn contractive_polytope(
    closed: &[Mat],
    half_widths: &[f64],
    lambda: f64,
) -> Result<ContractivePolytope, TerminalError> {
    let n = half_widths.len();
    let mut p0: Mat = (0..n)
        .map(|i| {
            let mut r = vec![0.0; n];
            r[i] = 1.0 / half_widths[i];
            r
        })
        .collect();
    for iteration in 1..=MAX_ITERATIONS {
        let set = pairs_polytope(&p0);
        let mut added: Mat = Vec::new();
        for acl in closed {
            for p in &p0 {
                let q: Vec<f64> = row_times(p, acl).iter().map(|v| v / lambda).collect();
                if inf_norm(&q) == 0.0 {
                    continue;
                }
                if support(&set, &q)? > 1.0 + TERMINAL_ROW_IMPLIED {
                    added.push(q);
                }
            }
        }
        if added.is_empty() {
            let achieved = contraction_factor(&p0, closed)?;
            return Ok(ContractivePolytope {
                p0,
                target: lambda,
                achieved,
                iterations: iteration - 1,
            });
        }
        p0.extend(added);
        remove_redundant_pairs(&mut p0)?;
        if p0.len() > MAX_ROWS {
            return Err(TerminalError::Contractive(format!(
                "the λ-contractive polytope (λ = {lambda}) needs more than {MAX_ROWS} row pairs \
                 after {iteration} iterations; raise cost.contraction towards 1"
            )));
        }
    }
    Err(TerminalError::Contractive(format!(
        "no λ-contractive polytope with λ = {lambda} after {MAX_ITERATIONS} iterations ({} row \
         pairs): the closed loops A_j + B_j K have no common contraction factor {lambda}; raise \
         cost.contraction towards 1",
        p0.len()
    )))
}

/// λ* = max_j max_{x ∈ C} ‖P0 A_cl,j x‖∞, by one support LP per row of P0 and vertex j.
pub(crate) fn contraction_factor(p0: &Mat, closed: &[Mat]) -> Result<f64, TerminalError> {
    let set = pairs_polytope(p0);
    let mut out = 0.0f64;
    for acl in closed {
        for p in p0 {
            let q = row_times(p, acl);
            if inf_norm(&q) > 0.0 {
                out = out.max(support(&set, &q)?);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1-D: the interval is contractive with factor |a_cl|, whatever the target above it.
    #[test]
    fn scalar_contraction_factor_is_the_closed_loop_modulus() {
        let set = contractive_polytope(&[vec![vec![-0.6]], vec![vec![0.3]]], &[2.0], 0.9).unwrap();
        assert_eq!(set.p0.len(), 1);
        assert!((set.p0[0][0] - 0.5).abs() < 1e-15);
        assert!((set.achieved - 0.6).abs() < 1e-12, "{}", set.achieved);
        assert_eq!(set.iterations, 0);
        // A target below the modulus cannot be met: the recursion shrinks the interval forever
        // (every step maps it 0.6/0.5 times further out), so it must fail, not loop.
        let err = contractive_polytope(&[vec![vec![-0.6]]], &[2.0], 0.5).unwrap_err();
        assert!(
            err.to_string().contains("no common contraction factor"),
            "{err}"
        );
    }

    /// 2-D rotation by 45° scaled by 0.8: the box is not contractive with λ = 0.85 (the row
    /// x ≤ 1 maps to 0.8(x − y)/√2, whose maximum on the box is 0.8·√2 > 0.85), so one
    /// iteration adds the two diagonal pairs |x ∓ y| ≤ 0.85·√2/0.8 (an octagon); they are tight,
    /// so λ* = 0.85, and the diagonals map inside the box (0.8·0.85·√2/0.8·… < 1): done.
    #[test]
    fn rotation_gives_an_octagon() {
        let (c, s) = (
            0.8 * std::f64::consts::FRAC_1_SQRT_2,
            0.8 * std::f64::consts::FRAC_1_SQRT_2,
        );
        let acl = vec![vec![c, -s], vec![s, c]];
        let set = contractive_polytope(std::slice::from_ref(&acl), &[1.0, 1.0], 0.85).unwrap();
        assert!(set.achieved <= 0.85 + 1e-9, "{set:?}");
        assert!((set.achieved - 0.85).abs() < 1e-9, "{set:?}");
        assert_eq!(set.iterations, 1);
        // Invariance by LPs: every row of A_cl C is within λ* of C.
        let poly = set.polytope();
        for p in &set.p0 {
            let q = row_times(p, &acl);
            assert!(poly.support(&q).unwrap() <= set.achieved + 1e-12);
        }
        assert_eq!(set.p0.len(), 4, "{set:?}");
    }
}
