use super::*;
use crate::tolerances::TABLE_REGION_MEMBERSHIP;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `min Σ t_k + 0.5 Σ |z_k − v_k| …`: the mpLP `min Σ_k t_k  s.t.  t_k >= w_k·z` for a few
/// gradients w_k per coordinate (so J(z) = Σ_k max_q w_kq z_k, convex with many pieces), on
/// the box |z| <= 1 cut by `Σ z <= cut`.
fn separable(n: usize, cut: f64) -> (Mplp, impl Fn(&[f64]) -> f64) {
    let lines = [-2.0, -0.5, 0.0, 0.7, 1.5].map(|q| (q, 0.0));
    separable_with(n, cut, lines.to_vec())
}

/// [`separable`] with the lines `q z − o` given as (q, o), per coordinate.
fn separable_with(n: usize, cut: f64, lines: Vec<(f64, f64)>) -> (Mplp, impl Fn(&[f64]) -> f64) {
    let mut p = Mplp {
        c: vec![1.0; n],
        d: Vec::new(),
        g: Vec::new(),
        w: Vec::new(),
        s: Vec::new(),
        aeq: Vec::new(),
        beq: Vec::new(),
        seq: Vec::new(),
        a_th: Vec::new(),
        b_th: Vec::new(),
    };
    for k in 0..n {
        for &(q, o) in &lines {
            // −t_k <= o − q z_k
            let mut g = vec![0.0; n];
            g[k] = -1.0;
            let mut s = vec![0.0; n];
            s[k] = -q;
            p.g.push(g);
            p.w.push(o);
            p.s.push(s);
        }
    }
    // 0 <= cut − Σ z (a row without decision: shapes the feasible set).
    p.g.push(vec![0.0; n]);
    p.w.push(cut);
    p.s.push(vec![-1.0; n]);
    for k in 0..n {
        for sign in [1.0, -1.0] {
            let mut a = vec![0.0; n];
            a[k] = sign;
            p.a_th.push(a);
            p.b_th.push(1.0);
        }
    }
    let exact = move |z: &[f64]| {
        z.iter()
            .map(|zk| {
                lines
                    .iter()
                    .map(|(q, o)| q * zk - o)
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .sum()
    };
    (p, exact)
}

/// J̃(z): the largest of the affine pieces at z.
fn max_of(pieces: &[(Vec<f64>, f64)], z: &[f64]) -> f64 {
    pieces
        .iter()
        .map(|(a, b)| dot(a, z) + b)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn options(a: f64, r: f64) -> EnvelopeOptions {
    EnvelopeOptions {
        tolerance_abs: a,
        tolerance_rel: r,
        max_simplices: 20_000,
        max_set_facets: 2_000,
        cover: false,
        fit_laws: false,
        membership_tolerance: TABLE_REGION_MEMBERSHIP,
    }
}

fn random_in(set: &HPolytope, n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    loop {
        let z: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        if set.contains(&z, 0.0) {
            return z;
        }
    }
}

#[test]
fn the_envelope_bounds_the_value_from_above_within_its_certified_bound() {
    for n in [3, 4] {
        let (p, exact) = separable(n, 1.5);
        let env = envelope(&p, None, &options(1e-2, 0.0)).unwrap();
        let r = &env.report;
        assert!(r.within_tolerance && r.set_exact, "{r:?}");
        assert!(r.bound_abs <= 1e-2 + 1e-9, "{r:?}");
        let pieces = env.value_pieces();
        let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
        let mut worst = 0.0f64;
        for _ in 0..500 {
            let z = random_in(&env.set, n, &mut rng);
            let jt = pieces
                .iter()
                .map(|(a, b)| dot(a, &z) + b)
                .fold(f64::NEG_INFINITY, f64::max);
            let j = exact(&z);
            assert!(jt >= j - 1e-9, "J̃ {jt} below J {j} at {z:?}");
            worst = worst.max(jt - j);
        }
        assert!(
            worst <= r.bound_abs + 1e-9,
            "measured {worst} > {}",
            r.bound_abs
        );
    }
}

#[test]
fn the_progress_reports_every_round_and_every_merged_region_as_computed() {
    let (p, _) = separable(3, 1.5);
    let o = options(5e-3, 1e-2);
    let events = std::sync::Mutex::new(Vec::new());
    let record = |e: EnvelopeProgress| events.lock().unwrap().push(e);
    let env = envelope_with_progress(&p, None, &o, &record).unwrap();
    let sol = env.solution_with_progress(&p, None, &o, &record).unwrap();
    let events = events.into_inner().unwrap();
    let rounds: Vec<_> = events
        .iter()
        .filter_map(|e| match *e {
            EnvelopeProgress::Round {
                round,
                simplices,
                failing,
                ..
            } => Some((round, simplices, failing)),
            EnvelopeProgress::Merged { .. } => None,
        })
        .collect();
    assert_eq!(rounds.len(), env.report.rounds, "{events:?}");
    assert!(rounds.iter().enumerate().all(|(i, r)| r.0 == i + 1));
    let last = rounds.last().unwrap();
    assert_eq!((last.1, last.2), (env.report.simplices, 0), "{events:?}");
    let merged: Vec<_> = events
        .iter()
        .filter_map(|e| match *e {
            EnvelopeProgress::Merged {
                placed,
                simplices,
                regions,
            } => Some((placed, simplices, regions)),
            EnvelopeProgress::Round { .. } => None,
        })
        .collect();
    assert_eq!(merged.len(), sol.regions.len());
    assert!(merged.iter().enumerate().all(|(i, m)| m.2 == i + 1));
    let (placed, simplices, _) = *merged.last().unwrap();
    assert_eq!(placed, simplices, "every simplex with a law is in a region");
}

#[test]
fn the_inner_set_is_the_feasible_set() {
    let (p, _) = separable(3, 1.5);
    let env = envelope(&p, None, &options(1e-2, 0.0)).unwrap();
    // The box cut by Σ z <= 1.5: its 7 planes, and the cube's corner (1, 1, 1) is cut off.
    assert_eq!(env.set.len(), 7, "{:?}", env.set);
    assert!(!env.set.contains(&[0.9, 0.9, 0.9], 1e-12));
    assert!(env.set.contains(&[1.0, 0.5, -1.0], 1e-9));
}

#[test]
fn the_interpolated_laws_are_feasible_and_within_the_bound() {
    let n = 3;
    let (p, exact) = separable(n, 1.5);
    let o = options(5e-3, 1e-2);
    let env = envelope(&p, None, &o).unwrap();
    let sol = env.solution(&p, None, &o).unwrap();
    // J is affine on large parts of the set: the merge joins their simplices.
    assert!(
        sol.regions.len() < env.report.simplices,
        "{} regions, {} simplices",
        sol.regions.len(),
        env.report.simplices
    );
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut hits = 0;
    for _ in 0..300 {
        let z = random_in(&env.set, n, &mut rng);
        // The regions tile X̃: one contains z, and no two overlap (interiors).
        let inside = sol
            .regions
            .iter()
            .filter(|r| r.polytope().contains(&z, -1e-9))
            .count();
        assert!(inside <= 1, "{inside} regions overlap at {z:?}");
        let Some(region) = sol.regions.iter().find(|r| r.polytope().contains(&z, 1e-9)) else {
            panic!("no region contains {z:?}");
        };
        hits += 1;
        let v = region.optimiser(&z);
        for ((g, w), s) in p.g.iter().zip(&p.w).zip(&p.s) {
            assert!(
                dot(g, &v) <= w + dot(s, &z) + 1e-8,
                "law infeasible at {z:?}"
            );
        }
        let cost = dot(&p.c, &v);
        let j = exact(&z);
        assert!(
            cost <= j + env.report.bound_abs + 1e-8,
            "cost {cost} vs J {j}"
        );
        assert!(cost >= j - 1e-8);
    }
    assert_eq!(hits, 300);
}

#[test]
fn a_facet_budget_gives_a_smaller_inner_set_and_says_so() {
    let (p, exact) = separable(3, 1.5);
    let mut o = options(1e-2, 0.0);
    o.max_set_facets = 4;
    let env = envelope(&p, None, &o).unwrap();
    let r = &env.report;
    assert!(!r.set_exact && r.set_gap > 0.0, "{r:?}");
    // Still an upper bound on the (smaller) set.
    let pieces = env.value_pieces();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let z = random_in(&env.set, 3, &mut rng);
        let jt = max_of(&pieces, &z);
        assert!(jt >= exact(&z) - 1e-9 && jt <= exact(&z) + r.bound_abs + 1e-9);
    }
}

#[test]
fn a_simplex_budget_stops_with_the_plain_gap_as_the_bound() {
    let (p, exact) = separable(3, 1.5);
    let mut o = options(1e-6, 0.0);
    o.max_simplices = 30;
    let env = envelope(&p, None, &o).unwrap();
    let r = &env.report;
    assert!(!r.within_tolerance, "{r:?}");
    assert!(r.bound_abs > 1e-6);
    let pieces = env.value_pieces();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..200 {
        let z = random_in(&env.set, 3, &mut rng);
        let jt = max_of(&pieces, &z);
        assert!(jt - exact(&z) <= r.bound_abs + 1e-9);
    }
}

#[test]
fn the_cover_keeps_an_upper_bound_within_its_bound_with_fewer_pieces() {
    for n in [2, 3] {
        // Tangents of z² at nine slopes: J is close to |z|², with many kinks.
        let lines: Vec<(f64, f64)> = (0..=8)
            .map(|k| -2.0 + 0.5 * k as f64)
            .map(|q| (q, q * q / 4.0))
            .collect();
        let (p, exact) = separable_with(n, 1.5, lines);
        let plain = envelope(&p, None, &options(5e-2, 0.0)).unwrap();
        let mut o = options(5e-2, 0.0);
        o.cover = true;
        let env = envelope(&p, None, &o).unwrap();
        let r = &env.report;
        assert!(r.within_tolerance && r.set_exact, "{r:?}");
        assert!(r.bound_abs <= 5e-2 + 1e-9, "{r:?}");
        assert!(
            env.pieces.len() < plain.pieces.len(),
            "{} pieces with the cover, {} without",
            env.pieces.len(),
            plain.pieces.len()
        );
        let mut rng = ChaCha8Rng::seed_from_u64(20 + n as u64);
        let mut worst = 0.0f64;
        for _ in 0..1000 {
            let z = random_in(&env.set, n, &mut rng);
            let jt = max_of(&env.pieces, &z);
            let j = exact(&z);
            assert!(jt >= j - 1e-9, "J̃ {jt} below J {j} at {z:?}");
            worst = worst.max(jt - j);
        }
        assert!(
            worst <= r.bound_abs + 1e-9,
            "measured {worst} > {}",
            r.bound_abs
        );
        let cert = certify_stage(&p, &env, &o);
        assert!(cert.passed(), "{cert:?}");
        assert!(
            cert.by_planes > 0,
            "the planes decide some simplices: {cert:?}"
        );
        // The planes are read from their multipliers: planes that claim more than those
        // give change nothing.
        let mut forged = env.clone();
        for plane in forged.planes.iter_mut().flatten() {
            plane.c += 1e3;
        }
        assert_eq!(
            certify_stage(&p, &forged, &o).certified_bound,
            cert.certified_bound
        );
        // A sample value below what its decision costs is caught (J̃ would not be above J).
        let mut low = env.clone();
        low.values[0] -= 0.1;
        assert!(certify_stage(&p, &low, &o).infeasible_samples > 0);
        // A bound below the true excess is caught.
        let mut lying = env.clone();
        lying.report.bound_abs = 0.5 * worst;
        let cert = certify_stage(&p, &lying, &o);
        assert!(!cert.bound_holds(lying.report.bound_abs), "{cert:?}");
        // Pieces that no longer cover every simplex are caught.
        let mut short = env.clone();
        short.pieces.truncate(short.pieces.len() / 2);
        assert!(!certify_stage(&p, &short, &o).passed());
    }
}

/// The inradius that decides which slivers get no region: 1 / Σ‖∇λ_k‖, here for the corner
/// tetrahedron (1/(3 + √3)) and a sliver of height 1e-8 (below the threshold, the corner far
/// above it).
#[test]
fn the_inradius_of_a_simplex_is_read_from_its_barycentric_rows() {
    let corner = vec![
        vec![0.0, 0.0, 0.0],
        vec![1.0, 0.0, 0.0],
        vec![0.0, 1.0, 0.0],
        vec![0.0, 0.0, 1.0],
    ];
    let sliver = vec![
        vec![0.0, 0.0, 0.0],
        vec![1.0, 0.0, 0.0],
        vec![0.0, 1.0, 0.0],
        vec![0.3, 0.3, 1e-8],
    ];
    for (points, expected) in [(corner, 1.0 / (3.0 + 3f64.sqrt())), (sliver, f64::NAN)] {
        let env = Envelope {
            values: vec![0.0; 4],
            decisions: vec![vec![0.0]; 4],
            simplices: vec![vec![0, 1, 2, 3]],
            set: HPolytope::from_box(&[0.0; 3], &[1.0; 3]),
            pieces: Vec::new(),
            report: Default::default(),
            active: Vec::new(),
            planes: Vec::new(),
            points,
        };
        let i = env.interpolation(&[0, 1, 2, 3]).expect("a proper simplex");
        let r = laws::inradius(&i, 3);
        if expected.is_nan() {
            assert!(
                r < laws::SLIVER_INRADIUS * TABLE_REGION_MEMBERSHIP && r > 0.0,
                "{r}"
            );
        } else {
            assert!((r - expected).abs() < 1e-12, "{r} vs {expected}");
            assert!(r > laws::SLIVER_INRADIUS * TABLE_REGION_MEMBERSHIP);
        }
    }
}

/// A thin simplex far from the origin whose vertices all have the decision 1 (an input on its
/// bound): its interpolated law is 1 at its barycentre and its vertices to round-off, not
/// 1 + ε·|ẑ|/height.
#[test]
fn a_thin_simplex_on_a_bound_interpolates_the_bound() {
    let base = [4.5, -4.8, 4.7];
    let offsets = [
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 2.0, 0.0],
        [0.7, 0.6, 1e-8],
    ];
    let points: Vec<Vec<f64>> = offsets
        .iter()
        .map(|o| base.iter().zip(o).map(|(b, d)| b + d).collect())
        .collect();
    let env = Envelope {
        values: vec![1.0; 4],
        decisions: vec![vec![1.0]; 4],
        simplices: vec![vec![0, 1, 2, 3]],
        set: HPolytope::from_box(&[0.0; 3], &[1.0; 3]),
        pieces: Vec::new(),
        report: Default::default(),
        active: Vec::new(),
        planes: Vec::new(),
        points,
    };
    let i = env.interpolation(&[0, 1, 2, 3]).expect("a proper simplex");
    let law = laws::interpolated(&env, &[0, 1, 2, 3], &i);
    let centre: Vec<f64> = (0..3)
        .map(|k| env.points.iter().map(|p| p[k]).sum::<f64>() / 4.0)
        .collect();
    for z in env.points.iter().chain([&centre]) {
        let u = law.decision(z)[0];
        assert!((u - 1.0).abs() < 1e-13, "u = 1 {:+e} at {z:?}", u - 1.0);
    }
}
