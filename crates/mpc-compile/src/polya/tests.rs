//! Tests of the Pólya module against independent computations.

use std::collections::BTreeMap;

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::bound::{
    estimate_simplex_min, min_np_from_bound, powers_reznick_bound, powers_reznick_l,
};
use super::monomials::monomial_index;
use super::reduce::reduce_rows;
use super::*;

// ---------- independent reference helpers ----------

/// Sparse polynomial keyed by exponent vector (no use of the canonical rank).
type MapPoly = BTreeMap<Vec<u32>, f64>;

fn to_map(ntheta: usize, degree: u32, c: &[f64]) -> MapPoly {
    monomials(ntheta, degree)
        .into_iter()
        .zip(c.iter().copied())
        .collect()
}

/// p · (θ_1 + … + θ_n), symbolically.
fn times_sum(p: &MapPoly, n: usize) -> MapPoly {
    let mut q = MapPoly::new();
    for (a, &c) in p {
        for i in 0..n {
            let mut b = a.clone();
            b[i] += 1;
            *q.entry(b).or_insert(0.0) += c;
        }
    }
    q
}

fn brute_expand(ntheta: usize, degree: u32, np: u32, c: &[f64]) -> MapPoly {
    let mut p = to_map(ntheta, degree, c);
    for _ in 0..np {
        p = times_sum(&p, ntheta);
    }
    p
}

fn eval_map(p: &MapPoly, theta: &[f64]) -> f64 {
    p.iter()
        .map(|(a, &c)| {
            c * a
                .iter()
                .zip(theta)
                .map(|(&k, &t)| t.powi(k as i32))
                .product::<f64>()
        })
        .sum()
}

/// Uniform point of the simplex: normalised standard exponentials.
fn simplex_point(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let e: Vec<f64> = (0..n).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
    let s: f64 = e.iter().sum();
    e.into_iter().map(|v| v / s).collect()
}

fn scalar_coeffs(n: usize, d: u32) -> usize {
    monomial_count(n, d).unwrap()
}

// ---------- (a) expansion equals brute force ----------

#[test]
fn expansion_matches_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let cases = [
        (1usize, 0u32, 0u32),
        (1, 2, 7),
        (2, 2, 3),
        (3, 3, 4),
        (4, 1, 8),
        (6, 2, 5),
        (5, 3, 6),
        (8, 3, 2),
    ];
    for &(n, d, np) in &cases {
        let op = PolyaOperator::new(n, d, np).unwrap();
        let n_out = scalar_coeffs(n, d + np);
        assert_eq!(op.n_outputs(), n_out);
        assert_eq!(op.n_inputs(), scalar_coeffs(n, d));
        assert!(op.weights_exact());
        let outs = op.output_monomials();
        for trial in 0..3 {
            // Trial 0: small positive integers (both sides exact, every output present);
            // others: real coefficients of both signs.
            let c: Vec<f64> = (0..op.n_inputs())
                .map(|_| {
                    if trial == 0 {
                        f64::from(rng.random_range(1..=5u32))
                    } else {
                        rng.random_range(-1.0..1.0)
                    }
                })
                .collect();
            let got = op.apply_scalar(&c).unwrap();
            let want = brute_expand(n, d, np, &c);
            assert_eq!(got.len(), n_out);
            if trial == 0 {
                assert_eq!(want.len(), n_out, "brute force output count");
            }
            for (g, a) in got.iter().zip(&outs) {
                let w = want.get(a).copied().unwrap_or(0.0);
                if trial == 0 {
                    assert_eq!(*g, w, "n={n} d={d} np={np} a={a:?}");
                } else {
                    assert!((g - w).abs() <= 1e-12 * w.abs().max(1.0), "{g} vs {w}");
                }
            }
        }
    }
    assert_eq!(PolyaOperator::new(6, 2, 5).unwrap().n_outputs(), 792);
}

#[test]
fn operator_rejects_bad_input() {
    assert_eq!(PolyaOperator::new(0, 2, 1), Err(PolyaError::NoTheta));
    assert_eq!(PolyaOperator::new(40, 3, 40), Err(PolyaError::TooLarge));
    let op = PolyaOperator::new(3, 2, 2).unwrap();
    assert!(op.apply_scalar(&[1.0; 5]).is_err());
    let p = HomogeneousPoly::zero(3, 3, 2).unwrap();
    assert!(matches!(
        op.apply(&p),
        Err(PolyaError::DegreeMismatch { .. })
    ));
    let p = HomogeneousPoly::zero(2, 2, 2).unwrap();
    assert!(matches!(
        op.apply(&p),
        Err(PolyaError::LengthMismatch { .. })
    ));
}

// ---------- (b) soundness ----------

#[test]
fn certified_polynomials_are_nonnegative_on_simplex() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let mut certified_with_negative = 0;
    for &(n, d) in &[(2usize, 2u32), (3, 2), (3, 3), (6, 2)] {
        let ops: Vec<PolyaOperator> = (0..=8)
            .map(|np| PolyaOperator::new(n, d, np).unwrap())
            .collect();
        let monos = monomials(n, d);
        let mut found = 0;
        let mut attempts = 0;
        while found < 3 && attempts < 2000 {
            attempts += 1;
            let c: Vec<f64> = (0..monos.len())
                .map(|_| rng.random_range(-0.4..1.0))
                .collect();
            if c.iter().all(|&v| v >= 0.0) {
                continue; // trivial case, certified at Np = 0
            }
            let Some((op, expanded)) = ops.iter().find_map(|op| {
                let e = op.apply_scalar(&c).unwrap();
                e.iter().all(|&v| v >= 0.0).then_some((op, e))
            }) else {
                continue;
            };
            assert!(certified(&c, n, d, op.np()).unwrap());
            found += 1;
            certified_with_negative += 1;
            let p = to_map(n, d, &c);
            let e = to_map(n, d + op.np(), &expanded);
            for i in 0..10_000 {
                let t = simplex_point(&mut rng, n);
                let v = eval_map(&p, &t);
                assert!(v >= -1e-12, "certified but p({t:?}) = {v}");
                // On Σθ = 1 the expansion is p itself (checked on a subsample: it is costly).
                if i % 10 == 0 {
                    assert!((eval_map(&e, &t) - v).abs() <= 1e-12);
                }
            }
        }
        assert_eq!(
            found, 3,
            "n={n} d={d}: too few non-trivial certified samples"
        );
    }
    assert_eq!(certified_with_negative, 12);
}

#[test]
fn polynomials_negative_somewhere_are_never_certified() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    // Negative only at a vertex (first / last canonical coefficient).
    let vertex_neg: [&[f64]; 2] = [&[-0.1, 1.0, 1.0], &[1.0, 1.0, -0.1]];
    let mut cases: Vec<(usize, u32, Vec<f64>)> =
        vertex_neg.iter().map(|c| (2, 2, c.to_vec())).collect();
    for &(n, d) in &[(2usize, 3u32), (3, 2), (6, 2)] {
        let monos = monomials(n, d);
        while cases.iter().filter(|c| c.0 == n && c.1 == d).count() < 5 {
            let c: Vec<f64> = (0..monos.len())
                .map(|_| rng.random_range(-0.3..1.0))
                .collect();
            let p = to_map(n, d, &c);
            if (0..200).any(|_| eval_map(&p, &simplex_point(&mut rng, n)) < 0.0) {
                cases.push((n, d, c));
            }
        }
    }
    for (n, d, c) in &cases {
        for np in 0..=10 {
            assert!(
                !certified(c, *n, *d, np).unwrap(),
                "n={n} d={d} np={np} {c:?}"
            );
        }
    }
}

// ---------- (c) + (d) known polynomials, first certifying Np and Powers–Reznick ----------

struct Known {
    n: usize,
    d: u32,
    c: Vec<f64>,
    /// Exact min over Θ (attained at the barycentre, derived by hand).
    lambda: f64,
    /// First certifying Np (computed independently in exact rational arithmetic).
    first_np: u32,
}

fn known_cases() -> Vec<Known> {
    vec![
        // θ1² − 1.8 θ1θ2 + θ2²: min (2 − 1.8)/4 at (1/2, 1/2).
        Known {
            n: 2,
            d: 2,
            c: vec![1.0, -1.8, 1.0],
            lambda: 0.05,
            first_np: 17,
        },
        // θ1² − 1.9 θ1θ2 + θ2²: min (2 − 1.9)/4.
        Known {
            n: 2,
            d: 2,
            c: vec![1.0, -1.9, 1.0],
            lambda: 0.025,
            first_np: 37,
        },
        // Σθi² − 0.8 Σ_{i<j} θiθj (positive definite, barycentre is the KKT point):
        // min (1 − 0.8)/3.
        Known {
            n: 3,
            d: 2,
            c: vec![1.0, -0.8, -0.8, 1.0, -0.8, 1.0],
            lambda: 0.2 / 3.0,
            first_np: 12,
        },
        // Σθi³ − 2 θ1θ2θ3: min (3 − 2)/27 at the barycentre.
        Known {
            n: 3,
            d: 3,
            c: {
                let mut c = vec![0.0; 10];
                c[monomial_index(&[3, 0, 0]).unwrap()] = 1.0;
                c[monomial_index(&[0, 3, 0]).unwrap()] = 1.0;
                c[monomial_index(&[0, 0, 3]).unwrap()] = 1.0;
                c[monomial_index(&[1, 1, 1]).unwrap()] = -2.0;
                c
            },
            lambda: 1.0 / 27.0,
            first_np: 22,
        },
    ]
}

#[test]
fn positive_polynomials_certified_from_first_np_on() {
    for k in known_cases() {
        assert!(k.c.iter().any(|&v| v < 0.0));
        let upto = 30.max(k.first_np + 8);
        let flags: Vec<bool> = (0..=upto)
            .map(|np| certified(&k.c, k.n, k.d, np).unwrap())
            .collect();
        let first = flags.iter().position(|&f| f).unwrap() as u32;
        assert_eq!(first, k.first_np, "case {:?}", k.c);
        assert!(first > 0);
        assert!(flags[first as usize..].iter().all(|&f| f), "not monotone");
    }
}

#[test]
fn powers_reznick_bound_holds() {
    for k in known_cases() {
        let bound = powers_reznick_bound(&k.c, k.n, k.d, k.lambda).unwrap();
        assert!(bound.is_finite());
        let min_np = min_np_from_bound(bound).unwrap();
        assert!(k.first_np <= min_np, "first {} > bound {bound}", k.first_np);
        assert!(certified(&k.c, k.n, k.d, min_np).unwrap());
        // The grid contains the barycentre when n divides the resolution.
        let m = 12 * k.n as u32;
        let est = estimate_simplex_min(&k.c, k.n, k.d, m).unwrap();
        assert!(est >= k.lambda - 1e-15 && est <= k.lambda + 1e-15, "{est}");
        let diag = powers_reznick_diagnostic(&k.c, k.n, k.d).unwrap();
        assert!(diag.lambda_estimate >= k.lambda - 1e-15);
        assert!(diag.bound.is_some());
    }
    // Hand values: L = 1 for the binary quadratic, bound 2·1/2·1/0.05 − 2 = 18.
    let b = powers_reznick_bound(&[1.0, -1.8, 1.0], 2, 2, 0.05).unwrap();
    assert!((b - 18.0).abs() < 1e-12);
    assert_eq!(min_np_from_bound(b), Some(19));
    // L uses the scaled coefficients: 4θ1θ2 has a = 4 · 1!1!/2! = 2.
    assert_eq!(powers_reznick_l(&[0.5, 4.0, 0.5], 2, 2).unwrap(), 2.0);
    // Degree 1: no Pólya exponent needed.
    assert_eq!(powers_reznick_bound(&[1.0, 2.0], 2, 1, 1.0).unwrap(), -1.0);
    // Not positive: no bound.
    let neg = [1.0, -3.0, 1.0];
    assert!(powers_reznick_bound(&neg, 2, 2, -0.25).is_err());
    let diag = powers_reznick_diagnostic(&neg, 2, 2).unwrap();
    assert!(diag.lambda_estimate < 0.0 && diag.bound.is_none());
    assert!((0..=30).all(|np| !certified(&neg, 2, 2, np).unwrap()));
}

// ---------- (e) affine-form coefficients ----------

fn random_affine_poly(rng: &mut ChaCha8Rng, n: usize, d: u32, nvar: usize) -> HomogeneousPoly {
    let forms: Vec<AffineForm> = (0..scalar_coeffs(n, d))
        .map(|_| AffineForm {
            lin: (0..nvar).map(|_| rng.random_range(-1.0..1.0)).collect(),
            constant: rng.random_range(-1.0..1.0),
        })
        .collect();
    HomogeneousPoly::from_forms(n, d, nvar, &forms).unwrap()
}

#[test]
fn affine_rows_match_scalar_expansion() {
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    for &(n, d, np, nvar) in &[(1usize, 1u32, 3u32, 4usize), (3, 2, 3, 5), (6, 2, 5, 7)] {
        let op = PolyaOperator::new(n, d, np).unwrap();
        for _ in 0..3 {
            let p = random_affine_poly(&mut rng, n, d, nvar);
            let rows = op.apply(&p).unwrap();
            assert_eq!(rows.len(), op.n_outputs());
            let mut flat = Vec::new();
            op.apply_flat_into(&p, &mut flat).unwrap();
            for (r, f) in rows.iter().zip(flat.chunks_exact(nvar + 1)) {
                assert_eq!(r.lin.as_slice(), &f[..nvar]);
                assert_eq!(r.constant, f[nvar]);
            }
            for _ in 0..5 {
                let xi: Vec<f64> = (0..nvar).map(|_| rng.random_range(-2.0..2.0)).collect();
                let want = op.apply_scalar(&p.substitute(&xi).unwrap()).unwrap();
                for (r, w) in rows.iter().zip(&want) {
                    let g = r.eval(&xi).unwrap();
                    assert!((g - w).abs() <= 1e-12 * w.abs().max(1.0), "{g} vs {w}");
                }
            }
        }
    }
}

#[test]
fn builders_by_exponent_and_index() {
    // p = 2 ξ0 θ1θ2 + 3 θ2² − ξ1 θ1², n = 2, nvar = 2.
    let mut p = HomogeneousPoly::zero(2, 2, 2).unwrap();
    p.add_lin(&[1, 1], 0, 2.0).unwrap();
    p.add_constant(&[0, 2], 3.0).unwrap();
    p.add_term(
        &[2, 0],
        &AffineForm {
            lin: vec![0.0, -1.0],
            constant: 0.0,
        },
        1.0,
    )
    .unwrap();
    assert_eq!(p.as_flat(), &[0.0, -1.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 3.0]);
    let v = p.evaluate(&[0.25, 0.75], &[1.0, 4.0]).unwrap();
    assert!((v - (2.0 * 0.1875 + 3.0 * 0.5625 - 4.0 * 0.0625)).abs() < 1e-15);
    assert!(p.add_lin(&[1, 0], 0, 1.0).is_err()); // wrong degree
    assert!(p.add_lin(&[1, 1], 2, 1.0).is_err()); // variable out of range
    assert!(p.add_constant_at(3, 1.0).is_err());
    assert!(HomogeneousPoly::zero(0, 1, 1).is_err());

    // Constant w homogenised to degree 2 in two variables: w(θ1 + θ2)² = w[1, 2, 1].
    let mut a = AffinePoly::new(2, 1, 2).unwrap();
    a.add_lin(&[0, 0], 0, 1.0).unwrap();
    let h = a.homogenize(2).unwrap();
    assert_eq!(h.as_flat(), &[1.0, 0.0, 2.0, 0.0, 1.0, 0.0]);
    // A degree-2 term cannot be homogenised to degree 1.
    a.add_constant(&[1, 1], 1.0).unwrap();
    assert_eq!(a.degree(), Some(2));
    assert!(matches!(
        a.homogenize(1),
        Err(PolyaError::DegreeAboveTarget { .. })
    ));
    assert!(a.add_constant(&[2, 1], 1.0).is_err()); // above max degree
}

// ---------- (f) row reduction ----------

fn form(lin: &[f64], constant: f64) -> AffineForm {
    AffineForm {
        lin: lin.to_vec(),
        constant,
    }
}

#[test]
fn reduce_rows_merges_drops_and_reports() {
    let rows = vec![
        form(&[1.0, 2.0, 0.0], 3.0),    // 0: kept, normalised c = 1.5
        form(&[0.0, 0.0, 0.0], 1.0),    // 1: trivially true
        form(&[2.0, 4.0, 0.0], 2.0),    // 2: duplicate of 0, c = 0.5 (tighter)
        form(&[-1.0, -2.0, 0.0], 0.0),  // 3: negative multiple, kept
        form(&[0.0, 0.0, 0.0], -2.0),   // 4: infeasible
        form(&[0.0, 0.0, 1e-16], 0.5),  // 5: lin ≈ 0, trivially true
        form(&[0.5, 1.0, 1e-14], 7.0),  // 6: duplicate of 0 within 1e-12, looser
        form(&[3.0, 0.0, 0.0], 1.0),    // 7: kept
        form(&[0.0, 0.0, 0.0], -5.0),   // 8: infeasible, more negative
        form(&[0.0, 0.0, 0.0], -1e-16), // 9: round-off of 0 ≥ 0, trivially true
    ];
    let (out, stats) = reduce_rows(rows.clone()).unwrap();
    let expect = [
        form(&[0.5, 1.0, 0.0], 0.5),
        form(&[-0.5, -1.0, 0.0], 0.0),
        form(&[0.0, 0.0, 0.0], -5.0),
        form(&[1.0, 0.0, 0.0], 1.0 / 3.0),
    ];
    assert_eq!(out, expect);
    assert_eq!(
        stats,
        ReductionStats {
            rows_in: 10,
            rows_out: 4,
            dropped_trivially_true: 3,
            merged_duplicates: 2,
            trivially_infeasible: 2,
            infeasible_rows: vec![4, 8],
        }
    );
    assert!(stats.is_infeasible());
    // Deterministic.
    assert_eq!(reduce_rows(rows.clone()).unwrap(), (out, stats));
    // Order follows first occurrence: reversed input gives the reversed representatives.
    let mut rev = rows;
    rev.reverse();
    let (out_rev, _) = reduce_rows(rev).unwrap();
    let lead: Vec<f64> = out_rev.iter().map(|r| r.lin[0]).collect();
    assert_eq!(lead, vec![0.0, 1.0, 0.5, -0.5]);
    assert_eq!(out_rev[2].constant, 0.5);
    assert_eq!(out_rev[2].lin[2], 1e-14); // representative is the first occurrence (row 6)
}

#[test]
fn grouped_reduction_keeps_a_group_only_for_its_own_rows() {
    let rows = vec![
        form(&[1.0, 2.0], 3.0),   // 0 (group 0): kept
        form(&[2.0, 4.0], 2.0),   // 1 (group 0): exact duplicate of 0, same group
        form(&[0.0, 1.0], 1.0),   // 2 (group 1): kept
        form(&[0.0, 3.0], 0.5),   // 3 (group 0): duplicate of 2 from another group
        form(&[1.0, 0.0], 1.0),   // 4 (group 1): kept
        form(&[1.0, 1e-14], 0.0), // 5 (group 1): duplicate of 4 within merge_tol only
        form(&[5.0, 5.0], 1.0),   // 6 (untagged)
        form(&[0.0, 0.0], 1.0),   // 7 (group 1): trivially true, dropped
    ];
    let groups = [
        Some(0),
        Some(0),
        Some(1),
        Some(0),
        Some(1),
        Some(1),
        None,
        Some(1),
    ];
    let reduced = reduce_rows_grouped(rows.clone(), &groups).unwrap();
    let (plain, stats) = reduce_rows(rows.clone()).unwrap();
    assert_eq!(reduced.rows, plain);
    assert_eq!(reduced.stats, stats);
    assert_eq!(reduced.groups, vec![Some(0), None, None, None]);
    assert!(reduce_rows_grouped(rows, &groups[..3]).is_err());
}

#[test]
fn reduce_rows_many_scaled_copies() {
    let mut rng = ChaCha8Rng::seed_from_u64(44);
    let nvar = 20;
    let base: Vec<AffineForm> = (0..300)
        .map(|_| AffineForm {
            lin: (0..nvar).map(|_| rng.random_range(-1.0..1.0)).collect(),
            constant: rng.random_range(-1.0..1.0),
        })
        .collect();
    let mut rows = Vec::new();
    let mut tightest = vec![f64::INFINITY; base.len()];
    for _ in 0..8 {
        for (k, b) in base.iter().enumerate() {
            let s = rng.random_range(0.1..10.0);
            let shift = rng.random_range(0.0..1.0);
            let r = AffineForm {
                lin: b.lin.iter().map(|v| v * s).collect(),
                constant: (b.constant + shift) * s,
            };
            let norm = r.lin.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            tightest[k] = tightest[k].min(r.constant / norm);
            rows.push(r);
        }
    }
    let (out, stats) = reduce_rows(rows).unwrap();
    assert_eq!(stats.rows_out, 300);
    assert_eq!(stats.merged_duplicates, 7 * 300);
    for (o, t) in out.iter().zip(&tightest) {
        assert!((o.constant - t).abs() <= 1e-12 * t.abs().max(1.0));
        assert!((o.lin.iter().fold(0.0f64, |m, v| m.max(v.abs())) - 1.0).abs() < 1e-15);
    }
}

#[test]
fn reduce_rows_rejects_bad_rows() {
    assert!(matches!(
        reduce_rows(vec![form(&[1.0], 0.0), form(&[f64::NAN], 0.0)]),
        Err(PolyaError::NonFinite { row: 1 })
    ));
    assert!(matches!(
        reduce_rows(vec![form(&[1.0], 0.0), form(&[1.0, 2.0], 0.0)]),
        Err(PolyaError::LengthMismatch { .. })
    ));
    assert_eq!(reduce_rows(Vec::new()).unwrap().1.rows_out, 0);
}

// ---------- homogenisation ----------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    #[test]
    fn homogenize_agrees_on_simplex(
        seed in any::<u64>(),
        n in 1usize..=4,
        maxd in 0u32..=3,
        extra in 0u32..=2,
        w in prop::collection::vec(0.001f64..1.0, 4),
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let nvar = 2;
        let mut p = AffinePoly::new(n, nvar, maxd).unwrap();
        for d in 0..=maxd {
            for a in monomials(n, d) {
                let f = AffineForm {
                    lin: (0..nvar).map(|_| rng.random_range(-1.0..1.0)).collect(),
                    constant: rng.random_range(-1.0..1.0),
                };
                p.add_term(&a, &f, 1.0).unwrap();
            }
        }
        let h = p.homogenize(maxd + extra).unwrap();
        prop_assert_eq!(h.degree(), maxd + extra);
        let s: f64 = w[..n].iter().sum();
        let theta: Vec<f64> = w[..n].iter().map(|v| v / s).collect();
        let xi = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
        let a = p.evaluate(&theta, &xi).unwrap();
        let b = h.evaluate(&theta, &xi).unwrap();
        prop_assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{} vs {}", a, b);
    }
}
