//! Small dense kernels shared by the LP, geometry, exploration and table code: inner
//! products, the three Gaussian eliminations and the binomial coefficient.
//!
//! Hand-written rather than taken from faer: the systems are 2–30 rows, solved millions of
//! times (simplex bases) or once per candidate vertex, and faer's general LU allocates and
//! dispatches per call (a quarter of the geometric LPs' compile time, measured with perf).
//! The eliminations are kept as three variants, not one: each caller's pivot order, pivot
//! floor and operation order shape its round-off, and the simplex's and the spec vertices'
//! round-off reach the stored tables, which must not change by a bit.

/// Inner product `a · b` over the common length, in four interleaved partial sums:
/// the rows here have 2–30 entries and a single running sum is bound by the
/// latency of each addition (the simplex pricing and the region rows are the
/// hottest loops of a compile).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Inner product `a · b` over the common length as one running sum, left to right.
///
/// The summation order of the table writer's left inverse ([`crate::table::v2`]) and of the
/// approximate first stage, whose results are stored in tables: [`dot`]'s four partial sums
/// round differently, so those callers keep this order.
#[inline]
pub(crate) fn dot_sequential(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Which row wins when several candidates of a column have the same largest magnitude.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum PivotTies {
    /// The last such row (what `Iterator::max_by` gives).
    Last,
    /// The first such row.
    First,
}

/// Row of `col..n` whose entry `entry(row)` has the largest magnitude (partial pivoting).
#[inline]
fn pivot_row(col: usize, n: usize, ties: PivotTies, entry: impl Fn(usize) -> f64) -> usize {
    (col..n)
        .max_by(|&a, &b| {
            let by_size = entry(a).abs().total_cmp(&entry(b).abs());
            match ties {
                PivotTies::Last => by_size,
                PivotTies::First => by_size.then(b.cmp(&a)),
            }
        })
        .unwrap_or(col)
}

/// Solves the square system `m x = rhs` (`n × n`, row-major) by Gaussian elimination with
/// partial pivoting (ties: the last row) and back substitution. `None` when a pivot's
/// magnitude is at most `floor` (or not a number), or when `x` is not finite.
///
/// Used for the intersection points of the spec sets' brute-force vertex enumeration
/// ([`crate::geometry::HPolytope::vertices`], floor
/// [`crate::tolerances::POLYTOPE_VERTEX_PIVOT`]) and for `diff-tables`' pull-back (floor
/// relative to the largest entry).
pub(crate) fn solve_square(
    mut m: Vec<f64>,
    mut rhs: Vec<f64>,
    n: usize,
    floor: f64,
) -> Option<Vec<f64>> {
    for col in 0..n {
        let piv = pivot_row(col, n, PivotTies::Last, |r| m[r * n + col]);
        let size = m[piv * n + col].abs();
        if size.is_nan() || size <= floor {
            return None;
        }
        if piv != col {
            for j in 0..n {
                m.swap(col * n + j, piv * n + j);
            }
            rhs.swap(col, piv);
        }
        for r in col + 1..n {
            let f = m[r * n + col] / m[col * n + col];
            if f != 0.0 {
                for j in col..n {
                    m[r * n + j] -= f * m[col * n + j];
                }
                rhs[r] -= f * rhs[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|j| m[r * n + j] * x[j]).sum();
        x[r] = (rhs[r] - s) / m[r * n + r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Solves `A X = B` for the augmented rows `aug[i] = [A_i | B_i]` (`A` is `n × n`) by
/// Gauss–Jordan elimination with partial pivoting, without scaling the pivot rows: every
/// row is eliminated in every column, then divided by its diagonal entry. Returns the rows
/// of `X`; `None` when a pivot's magnitude is at most `floor` (or not a number).
///
/// Used for the vertices of the region certificate ([`crate::mplp::certify`], floor
/// [`crate::tolerances::CERTIFY_VERTEX_PIVOT`], ties: the last row) and for the table
/// writer's left inverse ([`crate::table::v2::left_inverse`], floor
/// [`crate::tolerances::TABLE_GRAM_PIVOT`], ties: the first row).
pub(crate) fn solve_gauss_jordan(
    mut aug: Vec<Vec<f64>>,
    n: usize,
    floor: f64,
    ties: PivotTies,
) -> Option<Vec<Vec<f64>>> {
    for col in 0..n {
        let pivot = pivot_row(col, n, ties, |r| aug[r][col]);
        let size = aug[pivot][col].abs();
        if size.is_nan() || size <= floor {
            return None;
        }
        aug.swap(col, pivot);
        let pivot_row = aug[col].clone();
        let p = pivot_row[col];
        for (r, row) in aug.iter_mut().enumerate() {
            let f = row[col] / p;
            if r != col && f != 0.0 {
                for (x, v) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * v;
                }
            }
        }
    }
    Some(
        (0..n)
            .map(|k| aug[k][n..].iter().map(|x| x / aug[k][k]).collect())
            .collect(),
    )
}

/// Inverse of the row-major `n × n` matrix `g` into `inv` (column-major), by
/// Gauss–Jordan elimination with partial pivoting (ties: the last row) and pivot rows
/// scaled to a unit pivot. False when a pivot is zero or not finite, or an entry of the
/// inverse is not finite. The simplex's basis inverse
/// ([`crate::lp::simplex`]), which checks the residual `‖G W − I‖` itself.
pub(crate) fn invert(g: &[f64], n: usize, inv: &mut [f64]) -> bool {
    // Augmented [G | I] kept row-major in a small local buffer.
    let w = 2 * n;
    let mut aug = vec![0.0; n * w];
    for i in 0..n {
        aug[i * w..i * w + n].copy_from_slice(&g[i * n..(i + 1) * n]);
        aug[i * w + n + i] = 1.0;
    }
    for col in 0..n {
        let row = pivot_row(col, n, PivotTies::Last, |r| aug[r * w + col]);
        let pivot = aug[row * w + col];
        if pivot == 0.0 || !pivot.is_finite() {
            return false;
        }
        if row != col {
            for k in 0..w {
                aug.swap(col * w + k, row * w + k);
            }
        }
        let scale = 1.0 / pivot;
        for k in 0..w {
            aug[col * w + k] *= scale;
        }
        for r in 0..n {
            if r == col {
                continue;
            }
            let f = aug[r * w + col];
            if f == 0.0 {
                continue;
            }
            for k in 0..w {
                aug[r * w + k] -= f * aug[col * w + k];
            }
        }
    }
    for i in 0..n {
        for k in 0..n {
            let v = aug[i * w + n + k];
            if !v.is_finite() {
                return false;
            }
            inv[i + k * n] = v;
        }
    }
    true
}

/// Binomial coefficient C(n, k) computed exactly; `None` on overflow of `u128`.
pub(crate) fn binomial(n: u64, k: u64) -> Option<u128> {
    if k > n {
        return Some(0);
    }
    let k = k.min(n - k);
    let mut acc: u128 = 1;
    for i in 0..k {
        // acc * (n - i) / (i + 1) is exact at every step (it is C(n, i + 1)).
        acc = acc.checked_mul(u128::from(n - i))? / u128::from(i + 1);
    }
    Some(acc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_eliminations_solve_the_same_system() {
        // [[2, 1, 0], [1, 3, 1], [0, 1, 4]] x = [3, 5, 5] has x = [1, 1, 1].
        let a = [2.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 4.0];
        let b = [3.0, 5.0, 5.0];
        let x = solve_square(a.to_vec(), b.to_vec(), 3, 1e-12).unwrap();
        let aug: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                let mut r = a[i * 3..i * 3 + 3].to_vec();
                r.push(b[i]);
                r
            })
            .collect();
        let y = solve_gauss_jordan(aug, 3, 1e-12, PivotTies::First).unwrap();
        let mut inv = vec![0.0; 9];
        assert!(invert(&a, 3, &mut inv));
        for i in 0..3 {
            let z: f64 = (0..3).map(|k| inv[i + k * 3] * b[k]).sum();
            assert!((x[i] - 1.0).abs() < 1e-14 && (y[i][0] - 1.0).abs() < 1e-14);
            assert!((z - 1.0).abs() < 1e-14);
        }
        // Singular: the pivot floor refuses it.
        let s = [1.0, 2.0, 2.0, 4.0];
        assert!(solve_square(s.to_vec(), vec![1.0, 2.0], 2, 1e-12).is_none());
        let aug = vec![vec![1.0, 2.0, 1.0], vec![2.0, 4.0, 2.0]];
        assert!(solve_gauss_jordan(aug, 2, 1e-12, PivotTies::Last).is_none());
        assert!(!invert(&[0.0; 4], 2, &mut [0.0; 4]));
    }

    #[test]
    fn solve_square_pivots_and_detects_singular() {
        // Needs a row swap: the (0, 0) entry is zero.
        let x = solve_square(vec![0.0, 2.0, 3.0, 1.0], vec![4.0, 5.0], 2, 3e-12).expect("regular");
        assert!(
            (x[0] - 1.0).abs() < 1e-15 && (x[1] - 2.0).abs() < 1e-15,
            "{x:?}"
        );
        assert!(solve_square(vec![1.0, 2.0, 2.0, 4.0], vec![1.0, 2.0], 2, 4e-12).is_none());
        assert!(solve_square(vec![0.0; 4], vec![1.0, 2.0], 2, 0.0).is_none());
    }

    #[test]
    fn pivot_ties() {
        let col = [1.0, -2.0, 2.0, 0.5];
        assert_eq!(pivot_row(0, 4, PivotTies::Last, |r| col[r]), 2);
        assert_eq!(pivot_row(0, 4, PivotTies::First, |r| col[r]), 1);
    }

    #[test]
    fn binomial_coefficients() {
        assert_eq!(binomial(30, 15), Some(155_117_520));
        assert_eq!(binomial(3, 5), Some(0));
        assert_eq!(binomial(7, 0), Some(1));
        assert_eq!(binomial(200, 100), None);
    }

    #[test]
    fn dot_matches_the_plain_sum() {
        for n in 0..23 {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos() - 0.2).collect();
            let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!(
                (dot(&a, &b) - plain).abs() <= 1e-14 * (1.0 + plain.abs()),
                "n = {n}"
            );
        }
        // Unequal lengths: the common prefix.
        assert_eq!(dot(&[1.0, 2.0, 3.0], &[4.0, 5.0]), 14.0);
    }
}
