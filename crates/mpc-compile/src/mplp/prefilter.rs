//! Cheap removal of rows that cannot shape a critical region.
//!
//! A critical region of a stage mpLP is cut out by one row per non-basic LP row:
//! tens of thousands of rows for the Pólya-expanded UR5 problems, of which a
//! handful are facets. Exact (LP-based) redundancy removal over all of them
//! dominated the compile time. Here the rows nearest a point `x0` of the region
//! are taken first; the bounding box of the polytope they cut out (with the
//! domain) contains the region, so every row slack on the whole box is implied
//! by the rows taken and is dropped without an LP. The box is refined with the
//! rows it does not exclude until none is left; the few rows taken then go to
//! the exact removal.

use crate::geometry::HPolytope;

/// Bounding box `(lo, hi)` of a polytope.
pub type BoundingBox = (Vec<f64>, Vec<f64>);

/// Slack margin (on normalised rows) below which a row is not treated as
/// strictly slack on a box; such rows are left to the exact removal.
const BOX_MARGIN: f64 = 1e-7;

/// Indices (increasing) of the rows of `{x : a_i x <= b_i} ∩ domain` that are
/// not implied by the others according to box tests: the set cut out by the
/// returned rows and `domain` equals the one cut out by all rows.
///
/// `a` holds normalised rows (`nx` values each), `x0` a point of (or near) the
/// set, used only to order the rows; every choice of `x0` gives a correct result.
///
/// Also returns the bounding box of the set the returned rows cut out of `domain`
/// when it was computed on the way (None: too few rows to need one, or the set is
/// empty), so that callers need not compute it again.
pub fn shaping_rows_and_box(
    a: &[f64],
    b: &[f64],
    nx: usize,
    x0: &[f64],
    domain: &HPolytope,
) -> (Vec<usize>, Option<BoundingBox>) {
    let m = b.len();
    let batch = 4 * (nx + 1);
    if m <= batch {
        return ((0..m).collect(), None);
    }
    let row = |i: usize| &a[i * nx..(i + 1) * nx];
    let distance: Vec<f64> = (0..m)
        .map(|i| b[i] - row(i).iter().zip(x0).map(|(p, q)| p * q).sum::<f64>())
        .collect();
    // Nearest first; ties by index so that the result is a pure function of the input.
    let nearer = |i: &usize, j: &usize| distance[*i].total_cmp(&distance[*j]).then(i.cmp(j));
    let mut order: Vec<usize> = (0..m).collect();
    order.select_nth_unstable_by(batch - 1, nearer);
    let mut chosen: Vec<usize> = order[..batch].to_vec();
    // Rows neither taken nor yet shown slack on a box (boxes only shrink as rows are
    // taken, so a row once dropped stays implied).
    let mut candidates: Vec<usize> = order[batch..].to_vec();
    // Rows added per round double, so that near-duplicates of facets (which always
    // reach into the box) cost O(log m) rounds, not O(m).
    let mut take = batch;
    loop {
        chosen.sort_unstable();
        let mut outer = HPolytope::new(
            chosen.iter().map(|&i| row(i).to_vec()).collect(),
            chosen.iter().map(|&i| b[i]).collect(),
        )
        .intersect(domain);
        outer = outer.normalized();
        let Some((lo, hi)) = outer.bounding_box() else {
            // The rows taken already cut out the empty set: so do all rows.
            return (chosen, None);
        };
        // Rows not taken that reach into the box, nearest first.
        candidates.retain(|&i| {
            let box_max: f64 = row(i)
                .iter()
                .enumerate()
                .map(|(k, &v)| if v > 0.0 { v * hi[k] } else { v * lo[k] })
                .sum();
            box_max >= b[i] - BOX_MARGIN
        });
        if candidates.is_empty() {
            return (chosen, Some((lo, hi)));
        }
        if candidates.len() > take {
            candidates.select_nth_unstable_by(take - 1, nearer);
            chosen.extend(candidates.drain(..take));
        } else {
            chosen.append(&mut candidates);
        }
        take *= 2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random tangent lines of the unit circle plus far-away rows: the kept rows
    /// must describe the same set as all rows (checked at random points), and the
    /// far rows must be gone.
    #[test]
    fn keeps_the_set_and_drops_far_rows() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // Wide enough that the far rows cross it: only the refined box drops them.
        let domain = HPolytope::from_box(&[-100.0, -100.0], &[100.0, 100.0]);
        for _ in 0..20 {
            let mut a = Vec::new();
            let mut b = Vec::new();
            for _ in 0..300 {
                let t: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let far = rng.random_bool(0.7);
                a.extend_from_slice(&[t.cos(), t.sin()]);
                b.push(if far {
                    rng.random_range(30.0..50.0)
                } else {
                    rng.random_range(1.0..1.5)
                });
            }
            let kept = shaping_rows_and_box(&a, &b, 2, &[0.1, -0.05], &domain).0;
            assert!(kept.windows(2).all(|w| w[0] < w[1]));
            assert!(kept.iter().all(|&i| b[i] < 2.0), "a far row survived");
            let inside = |x: &[f64], rows: &[usize]| {
                domain.contains(x, 0.0)
                    && rows
                        .iter()
                        .all(|&i| a[2 * i] * x[0] + a[2 * i + 1] * x[1] <= b[i])
            };
            for _ in 0..2000 {
                let x = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
                assert_eq!(
                    inside(&x, &(0..b.len()).collect::<Vec<_>>()),
                    inside(&x, &kept),
                    "sets differ at {x:?}"
                );
            }
        }
    }

    #[test]
    fn empty_set_is_reported_by_rows_that_cut_it_out() {
        // x <= -1 and -x <= -1 (x >= 1) among many slack rows.
        let mut a = vec![1.0, 0.0, -1.0, 0.0];
        let mut b = vec![-1.0, -1.0];
        for k in 0..40 {
            a.extend_from_slice(&[0.0, 1.0]);
            b.push(5.0 + k as f64);
        }
        let domain = HPolytope::from_box(&[-10.0, -10.0], &[10.0, 10.0]);
        let kept = shaping_rows_and_box(&a, &b, 2, &[0.0, 0.0], &domain).0;
        let p = HPolytope::new(
            kept.iter().map(|&i| a[2 * i..2 * i + 2].to_vec()).collect(),
            kept.iter().map(|&i| b[i]).collect(),
        )
        .intersect(&domain);
        assert!(p.chebyshev_ball().is_none());
    }
}
