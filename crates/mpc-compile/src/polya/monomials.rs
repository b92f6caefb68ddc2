//! Exponent vectors of homogeneous monomials in θ and their canonical order.
//!
//! # Canonical order (stable contract)
//!
//! The monomials θ^α with |α| = d in nθ variables are listed in **lexicographically
//! descending** order of the exponent vector α = (α_1, …, α_nθ): larger α_1 first, ties
//! broken by larger α_2, and so on. Examples:
//!
//! * nθ = 2, d = 1: `[1,0], [0,1]`
//! * nθ = 2, d = 2: `[2,0], [1,1], [0,2]`
//! * nθ = 3, d = 2: `[2,0,0], [1,1,0], [1,0,1], [0,2,0], [0,1,1], [0,0,2]`
//!
//! For d = 1 this is the vertex order e_1, …, e_nθ. The same order indexes the coefficient
//! vectors of [`super::HomogeneousPoly`], the rows produced by [`super::PolyaOperator`] and the
//! per-monomial control laws u_α stored in the table, so it must never change.

pub(crate) use crate::dense::binomial;

/// Number of monomials of degree `degree` in `ntheta` variables, C(degree + nθ − 1, nθ − 1).
///
/// Returns `Some(0)` for `ntheta == 0` and `degree > 0`, `Some(1)` for `ntheta == 0` and
/// `degree == 0` (the empty monomial), and `None` if the count does not fit in `usize`.
pub fn monomial_count(ntheta: usize, degree: u32) -> Option<usize> {
    if ntheta == 0 {
        return Some(usize::from(degree == 0));
    }
    let n = u64::try_from(ntheta).ok()?;
    let c = binomial(u64::from(degree) + n - 1, n - 1)?;
    usize::try_from(c).ok()
}

/// All exponent vectors α with |α| = `degree` in `ntheta` variables, in the canonical
/// (lexicographically descending) order described in the module documentation.
///
/// `ntheta == 0` gives `[[]]` for degree 0 and no monomial otherwise.
pub fn monomials(ntheta: usize, degree: u32) -> Vec<Vec<u32>> {
    let mut out = Vec::with_capacity(monomial_count(ntheta, degree).unwrap_or(0));
    if ntheta == 0 {
        if degree == 0 {
            out.push(Vec::new());
        }
        return out;
    }
    let mut alpha = vec![0u32; ntheta];
    fill(&mut alpha, 0, degree, &mut out);
    out
}

/// Recursive enumeration: position `pos` takes every value from `remaining` down to 0.
fn fill(alpha: &mut [u32], pos: usize, remaining: u32, out: &mut Vec<Vec<u32>>) {
    if pos + 1 == alpha.len() {
        alpha[pos] = remaining;
        out.push(alpha.to_vec());
        return;
    }
    for v in (0..=remaining).rev() {
        alpha[pos] = v;
        fill(alpha, pos + 1, remaining - v, out);
    }
    alpha[pos] = 0;
}

/// Position of α in the canonical order of the monomials with nθ = `alpha.len()` and
/// degree |α|; `None` only if the position does not fit in `usize`.
///
/// Closed form: the number of monomials that precede α is
/// Σ_{i=0}^{nθ−2} C(r_{i+1} + nθ − i − 2, nθ − i − 1), where r_{i+1} = α_{i+1} + … + α_{nθ−1}
/// (0-based) is the degree left after position i (hockey-stick identity on the
/// lexicographic count). Cost O(nθ²) integer operations, no allocation.
pub(crate) fn monomial_index(alpha: &[u32]) -> Option<usize> {
    let n = alpha.len();
    if n <= 1 {
        return Some(0);
    }
    let mut rest: u64 = alpha.iter().map(|&a| u64::from(a)).sum();
    let mut rank: u128 = 0;
    for (i, &a) in alpha.iter().enumerate().take(n - 1) {
        rest -= u64::from(a);
        let k = (n - i - 1) as u64;
        rank = rank.checked_add(binomial(rest + k - 1, k)?)?;
    }
    usize::try_from(rank).ok()
}

/// θ^α = Π_i θ_i^{α_i}. Returns `None` if `alpha` and `theta` differ in length.
pub(crate) fn evaluate_monomial(alpha: &[u32], theta: &[f64]) -> Option<f64> {
    if alpha.len() != theta.len() {
        return None;
    }
    Some(
        alpha
            .iter()
            .zip(theta)
            .map(|(&a, &t)| pow_u32(t, a))
            .product(),
    )
}

/// t^a by repeated squaring (exact for the small integers the tests use, no `powi` overflow
/// of the exponent type).
pub(crate) fn pow_u32(t: f64, mut a: u32) -> f64 {
    let mut base = t;
    let mut acc = 1.0;
    while a > 0 {
        if a & 1 == 1 {
            acc *= base;
        }
        base *= base;
        a >>= 1;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn documented_examples() {
        assert_eq!(monomials(2, 1), vec![vec![1, 0], vec![0, 1]]);
        assert_eq!(monomials(2, 2), vec![vec![2, 0], vec![1, 1], vec![0, 2]]);
        assert_eq!(
            monomials(3, 2),
            vec![
                vec![2, 0, 0],
                vec![1, 1, 0],
                vec![1, 0, 1],
                vec![0, 2, 0],
                vec![0, 1, 1],
                vec![0, 0, 2]
            ]
        );
        assert_eq!(monomials(1, 4), vec![vec![4]]);
        assert_eq!(monomials(0, 0), vec![Vec::<u32>::new()]);
        assert!(monomials(0, 2).is_empty());
        assert_eq!(monomials(3, 0), vec![vec![0, 0, 0]]);
    }

    #[test]
    fn order_count_and_index_agree() {
        for n in 1..=8usize {
            for d in 0..=6u32 {
                let ms = monomials(n, d);
                assert_eq!(Some(ms.len()), monomial_count(n, d), "n={n} d={d}");
                for (i, m) in ms.iter().enumerate() {
                    assert_eq!(m.iter().sum::<u32>(), d);
                    assert_eq!(monomial_index(m), Some(i), "n={n} d={d} m={m:?}");
                    if i > 0 {
                        assert!(ms[i - 1] > *m, "not strictly descending at {i}");
                    }
                }
            }
        }
        assert_eq!(monomial_count(6, 7), Some(792));
        assert_eq!(monomial_count(6, 2), Some(21));
    }

    #[test]
    fn monomial_evaluation() {
        let v = evaluate_monomial(&[2, 0, 3], &[0.5, 0.7, 2.0]).unwrap();
        assert_eq!(v, 0.25 * 8.0);
        assert_eq!(evaluate_monomial(&[1, 2], &[0.5]), None);
        assert_eq!(pow_u32(3.0, 5), 243.0);
        assert_eq!(pow_u32(0.0, 0), 1.0);
        assert_eq!(binomial(30, 15), Some(155_117_520));
        assert_eq!(binomial(3, 5), Some(0));
    }
}
