//! The matrix exponential of a small dense matrix and the exact zero-order-hold
//! discretisation built on it (docs/ur5.md §16).
//!
//! Hand-written, as the rest of the crate's linear algebra: the four-state joint-1 model
//! needs e^{M T} of one 6×6 augmented matrix per vertex, once per spec, and no
//! linear-algebra crate is in the tree. Its state matrix is singular (the motor and the link
//! turning together is a free rigid-body mode), so the 2×2 route of [`super::expm2`],
//! Γ = A⁻¹(e^{AT} − I) B, does not apply; the input and disturbance columns come instead
//! from the exponential of the augmented matrix [[A, [B E]], [0, 0]] (Van Loan), which needs
//! no inverse of A.
//!
//! Method: scaling and squaring with the diagonal Padé approximant of degree 13 (Higham,
//! "The scaling and squaring method for the matrix exponential revisited", SIAM J. Matrix
//! Anal. Appl. 26(4), 2005: θ13 = 5.371920351148152 and the coefficients b_0 … b_13 of its
//! Table 2.3 and eq. (2.7)). ‖A/2^s‖₁ ≤ θ13 keeps the backward error of r13 below the unit
//! roundoff; the squarings are then done in floating point. The CASE 2 models have
//! ‖A T‖₁ < 1, so no squaring is needed at all there.

/// θ13 of Higham (2005): the largest ‖A‖₁ for which r13(A) is accurate to the unit roundoff.
const THETA_13: f64 = 5.371920351148152;

/// Padé(13) coefficients b_0 … b_13 (Higham 2005, eq. (2.7)).
const PADE_13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

type Mat<const N: usize> = [[f64; N]; N];

fn identity<const N: usize>() -> Mat<N> {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

/// Σ_k w_k M_k.
fn combine<const N: usize>(terms: &[(f64, &Mat<N>)]) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for (w, m) in terms {
        for i in 0..N {
            for j in 0..N {
                c[i][j] += w * m[i][j];
            }
        }
    }
    c
}

fn norm1<const N: usize>(a: &Mat<N>) -> f64 {
    (0..N)
        .map(|j| (0..N).map(|i| a[i][j].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// X = D⁻¹ N by Gaussian elimination with partial pivoting; `None` when D is singular
/// (it is not for ‖A‖₁ ≤ θ13: D = q13(A) is then well conditioned, Higham 2005 §2).
#[allow(clippy::needless_range_loop)] // row operations on D and N side by side, by index
fn solve<const N: usize>(mut d: Mat<N>, mut n: Mat<N>) -> Option<Mat<N>> {
    for col in 0..N {
        let pivot = (col..N).max_by(|&a, &b| d[a][col].abs().total_cmp(&d[b][col].abs()))?;
        if d[pivot][col] == 0.0 || !d[pivot][col].is_finite() {
            return None;
        }
        d.swap(col, pivot);
        n.swap(col, pivot);
        for row in col + 1..N {
            let f = d[row][col] / d[col][col];
            if f != 0.0 {
                for k in col..N {
                    d[row][k] -= f * d[col][k];
                }
                for k in 0..N {
                    n[row][k] -= f * n[col][k];
                }
            }
        }
    }
    for col in (0..N).rev() {
        for k in 0..N {
            let mut s = n[col][k];
            for j in col + 1..N {
                s -= d[col][j] * n[j][k];
            }
            n[col][k] = s / d[col][col];
        }
    }
    Some(n)
}

/// e^A of a square matrix (scaling and squaring, Padé 13). `None` when an entry of A is
/// not finite or the result overflows.
pub fn expm<const N: usize>(a: &Mat<N>) -> Option<Mat<N>> {
    if a.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    let norm = norm1(a);
    // s = max(0, ⌈log2(‖A‖₁/θ13)⌉): ‖A/2^s‖₁ ≤ θ13.
    let mut s = 0u32;
    while norm / f64::from(2u32).powi(s as i32) > THETA_13 {
        s += 1;
        if s > 1000 {
            return None;
        }
    }
    let scale = 0.5f64.powi(s as i32);
    let a = combine(&[(scale, a)]);
    let id = identity::<N>();
    let a2 = mul(&a, &a);
    let a4 = mul(&a2, &a2);
    let a6 = mul(&a4, &a2);
    let b = &PADE_13;
    // U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I]
    // V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I
    let u_inner = mul(&a6, &combine(&[(b[13], &a6), (b[11], &a4), (b[9], &a2)]));
    let u_inner = combine(&[
        (1.0, &u_inner),
        (b[7], &a6),
        (b[5], &a4),
        (b[3], &a2),
        (b[1], &id),
    ]);
    let u = mul(&a, &u_inner);
    let v_inner = mul(&a6, &combine(&[(b[12], &a6), (b[10], &a4), (b[8], &a2)]));
    let v = combine(&[
        (1.0, &v_inner),
        (b[6], &a6),
        (b[4], &a4),
        (b[2], &a2),
        (b[0], &id),
    ]);
    // r13 = (V − U)⁻¹ (V + U)
    let mut r = solve(
        combine(&[(1.0, &v), (-1.0, &u)]),
        combine(&[(1.0, &v), (1.0, &u)]),
    )?;
    for _ in 0..s {
        r = mul(&r, &r);
    }
    if r.iter().flatten().all(|x| x.is_finite()) {
        Some(r)
    } else {
        None
    }
}

/// (A_d, B_d) of [`zoh4`].
pub type Zoh4 = ([[f64; 4]; 4], [[f64; 2]; 4]);

/// Exact zero-order-hold discretisation of ẋ = A x + B w over `t` seconds, x ∈ ℝ⁴, w ∈ ℝ²
/// held: (A_d, B_d) with A_d = e^{At}, B_d = ∫₀ᵗ e^{Aτ} dτ B, both read off e^{M t} of the
/// augmented M = [[A, B], [0, 0]] (no inverse of A: it may be singular).
pub fn zoh4(a: &[[f64; 4]; 4], b: &[[f64; 2]; 4], t: f64) -> Option<Zoh4> {
    let mut m = [[0.0; 6]; 6];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = a[i][j] * t;
        }
        for j in 0..2 {
            m[i][4 + j] = b[i][j] * t;
        }
    }
    let e = expm(&m)?;
    let mut ad = [[0.0; 4]; 4];
    let mut bd = [[0.0; 2]; 4];
    for i in 0..4 {
        ad[i].copy_from_slice(&e[i][..4]);
        bd[i].copy_from_slice(&e[i][4..]);
    }
    Some((ad, bd))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_diff<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> f64 {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    /// Block-diagonal 4×4 of two 2×2 blocks: e^A is the block diagonal of the closed forms
    /// of `expm2` (real distinct, complex and repeated eigenvalues; a norm that needs squaring).
    #[test]
    fn block_diagonal_matches_the_two_by_two_closed_form() {
        type Block = [[f64; 2]; 2];
        let blocks: [(Block, Block); 4] = [
            ([[0.0, 1.0], [-2.65, -1.95]], [[0.0, 1.0], [-22.1, -0.4]]),
            ([[-1.0, 3.0], [0.0, -1.0]], [[0.3, -0.7], [1.1, 0.2]]),
            // CASE 2 joint-1 models at T = 0.1 s and 1 s (norm 40: squarings).
            ([[0.0, 0.1], [-0.26, -0.19]], [[0.0, 1.0], [-5.35, -3.94]]),
            ([[0.0, 10.0], [-26.0, -19.0]], [[2.0, 0.0], [0.0, -3.0]]),
        ];
        for (p, q) in blocks {
            let mut a = [[0.0; 4]; 4];
            for i in 0..2 {
                for j in 0..2 {
                    a[i][j] = p[i][j];
                    a[2 + i][2 + j] = q[i][j];
                }
            }
            let e = expm(&a).unwrap();
            let (ep, eq) = (super::super::expm2(p, 1.0), super::super::expm2(q, 1.0));
            let mut want = [[0.0; 4]; 4];
            for i in 0..2 {
                for j in 0..2 {
                    want[i][j] = ep[i][j];
                    want[2 + i][2 + j] = eq[i][j];
                }
            }
            let scale = want.iter().flatten().fold(1.0f64, |m, x| m.max(x.abs()));
            let d = max_diff(&e, &want);
            assert!(d <= 1e-13 * scale, "{d:e} for {p:?} {q:?}");
        }
    }

    /// A nilpotent matrix: e^N = I + N + N²/2 + N³/6 exactly.
    #[test]
    fn nilpotent_is_its_finite_series() {
        let n = [
            [0.0, 2.0, -1.0, 0.5],
            [0.0, 0.0, 3.0, 1.0],
            [0.0, 0.0, 0.0, -4.0],
            [0.0, 0.0, 0.0, 0.0],
        ];
        let n2 = mul(&n, &n);
        let n3 = mul(&n2, &n);
        let want = combine(&[
            (1.0, &identity::<4>()),
            (1.0, &n),
            (0.5, &n2),
            (1.0 / 6.0, &n3),
        ]);
        assert!(max_diff(&expm(&n).unwrap(), &want) < 1e-14);
    }

    /// ZOH of a double integrator (and a second one driven by the disturbance column):
    /// A_d = [[1, T], [0, 1]], B_d = [T²/2, T], with A singular.
    #[test]
    fn zoh_of_a_double_integrator() {
        let t = 0.1;
        let a = [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0, 0.0],
        ];
        let b = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 2.0]];
        let (ad, bd) = zoh4(&a, &b, t).unwrap();
        let want_a = [
            [1.0, t, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, t],
            [0.0, 0.0, 0.0, 1.0],
        ];
        assert!(max_diff(&ad, &want_a) < 1e-15, "{ad:?}");
        let want_b = [[t * t / 2.0, 0.0], [t, 0.0], [0.0, t * t], [0.0, 2.0 * t]];
        for (r, w) in bd.iter().zip(&want_b) {
            for (x, y) in r.iter().zip(w) {
                assert!((x - y).abs() < 1e-16, "{bd:?}");
            }
        }
    }

    #[test]
    fn refuses_non_finite_input() {
        let mut a = [[0.0; 2]; 2];
        a[0][1] = f64::NAN;
        assert!(expm(&a).is_none());
        assert!(expm(&[[1e300, 0.0], [0.0, 0.0]]).is_none());
    }
}
