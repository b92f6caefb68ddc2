//! The explicit mpLP solution against the LP solved directly (clarabel) at
//! random parameters: no holes, equal values, feasible laws.

use crate::common::mplp_examples::double_integrator_mpc;
use mpc_compile::lp::reference::{solve_lp, LpOutcome};
use mpc_compile::mplp::{certify, solve, Mplp, MplpOptions, RegionCertificate};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Default)]
struct Tally {
    feasible: usize,
    infeasible: usize,
    holes: usize,
    wrong_value: usize,
    infeasible_law: usize,
    inside_but_infeasible: usize,
    max_gap: f64,
    #[allow(dead_code)] // printed via Debug
    regions: usize,
    /// Pieces cut by an earlier Farkas cut instead of an LP.
    cuts_reused: usize,
    /// Every region's law checked at the region's vertices and by LP duality.
    certificate: RegionCertificate,
}

fn check(p: &Mplp, samples: usize, seed: u64) -> Tally {
    check_with(p, samples, seed, &MplpOptions::default())
}

fn check_with(p: &Mplp, samples: usize, seed: u64, options: &MplpOptions) -> Tally {
    let sol = solve(p, options).expect("mpLP solve");
    let (lo, hi) = p.parameter_set().bounding_box().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut t = Tally {
        regions: sol.regions.len(),
        cuts_reused: sol.stats.cuts_reused,
        certificate: certify(p, &sol),
        ..Tally::default()
    };
    for _ in 0..samples {
        let x: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| rng.random_range(*l..*h))
            .collect();
        if p.parameter_set().max_violation(&x) > 0.0 {
            continue;
        }
        let h: Vec<f64> =
            p.w.iter()
                .zip(&p.s)
                .map(|(w, s)| w + s.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>())
                .collect();
        let d_x: f64 = p.d.iter().zip(&x).map(|(a, b)| a * b).sum();
        let region = sol.locate(&x, 1e-7);
        match solve_lp(&p.c, &p.g, &h, &[], &[]) {
            LpOutcome::Optimal { value, .. } => {
                t.feasible += 1;
                let value = value + d_x;
                let Some(r) = region else {
                    t.holes += 1;
                    continue;
                };
                let reg = &sol.regions[r];
                let gap = (reg.value(&x) - value).abs() / (1.0 + value.abs());
                t.max_gap = t.max_gap.max(gap);
                if gap > 1e-7 {
                    t.wrong_value += 1;
                }
                let z = reg.optimiser(&x);
                let viol =
                    p.g.iter()
                        .zip(&h)
                        .map(|(g, hi)| g.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>() - hi)
                        .fold(f64::NEG_INFINITY, f64::max);
                let cost: f64 = p.c.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>() + d_x;
                if viol > 1e-6 || (cost - value).abs() > 1e-7 * (1.0 + value.abs()) {
                    t.infeasible_law += 1;
                }
            }
            LpOutcome::Infeasible => {
                t.infeasible += 1;
                if region.is_some() {
                    t.inside_but_infeasible += 1;
                }
            }
            other => panic!("reference LP failed at {x:?}: {other:?}"),
        }
    }
    t
}

fn assert_clean(name: &str, t: &Tally) {
    eprintln!("{name}: {t:?}");
    assert!(t.feasible > 0, "{name}: no feasible sample");
    assert_eq!(t.holes, 0, "{name}: holes {t:?}");
    assert_eq!(t.wrong_value, 0, "{name}: wrong values {t:?}");
    assert_eq!(t.infeasible_law, 0, "{name}: infeasible laws {t:?}");
    assert_eq!(t.inside_but_infeasible, 0, "{name}: {t:?}");
    assert!(
        t.certificate.passed(1e-7),
        "{name}: region certificate {t:?}"
    );
    assert_eq!(t.certificate.regions, t.regions);
}

/// The certificate is not vacuous: a region moved beyond its facet, a law
/// exchanged with a neighbour's and a wrong value are each caught.
#[test]
fn region_certificate_catches_wrong_regions_laws_and_values() {
    let p = double_integrator_mpc(3, true);
    let sol = solve(&p, &MplpOptions::default()).expect("mpLP solve");
    let clean = certify(&p, &sol);
    assert!(clean.passed(1e-7), "{clean:?}");
    assert!(clean.vertices >= 3 * sol.regions.len());

    // A facet moved outward by 0.5 (into the neighbours' regions).
    let mut grown = sol.clone();
    let region = (0..grown.regions.len())
        .find(|&r| {
            let mut probe = sol.clone();
            probe.regions[r].b.iter_mut().for_each(|b| *b += 0.5);
            certify(&p, &probe).max_primal_violation > 1e-3
        })
        .expect("some region cannot grow without losing feasibility");
    grown.regions[region].b.iter_mut().for_each(|b| *b += 0.5);
    let c = certify(&p, &grown);
    assert!(
        !c.passed(1e-7) && c.worst_primal_region == Some(region),
        "{c:?}"
    );

    // The law of a region with another value: caught by the value check and
    // (unless the other law happens to be optimal there) by primal or dual.
    let other = (1..sol.regions.len())
        .find(|&r| (sol.regions[r].value_b - sol.regions[0].value_b).abs() > 1e-3)
        .expect("two regions with different values");
    let mut swapped = sol.clone();
    swapped.regions[0].gain = sol.regions[other].gain.clone();
    swapped.regions[0].offset = sol.regions[other].offset.clone();
    let c = certify(&p, &swapped);
    assert!(!c.passed(1e-7), "{c:?}");

    // A region removed: its neighbours' shifted edges cross the hole it leaves,
    // at a point inside the removed region.
    let coverage = clean
        .coverage
        .as_ref()
        .expect("two parameters: coverage checked");
    assert!(
        coverage.passed() && coverage.uncovered_edges == 0,
        "{coverage:?}"
    );
    let interior = (0..sol.regions.len())
        .find(|&r| {
            let (centre, _) = sol.regions[r].polytope().chebyshev_ball().unwrap();
            sol.feasible_set.max_violation(&centre) < -0.5
        })
        .expect("a region inside the feasible set");
    let mut holed = sol.clone();
    let removed = holed.regions.remove(interior);
    let c = certify(&p, &holed);
    let coverage = c.coverage.as_ref().unwrap();
    assert!(!coverage.passed() && !c.passed(1e-7), "{coverage:?}");
    let gap = coverage.gap_point.as_ref().unwrap();
    assert!(
        removed.violation(gap) <= 1e-9,
        "gap {gap:?} not in the removed region"
    );

    let mut wrong_value = sol.clone();
    wrong_value.regions[0].value_b += 1e-3;
    let c = certify(&p, &wrong_value);
    assert!(c.max_value_mismatch > 1e-5 && !c.passed(1e-7), "{c:?}");
}

#[test]
fn double_integrator_epigraph_lps_both_norms() {
    let mut cuts_reused = 0;
    for horizon in 2..=5 {
        for one_norm in [true, false] {
            let p = double_integrator_mpc(horizon, one_norm);
            let name = format!(
                "double integrator N={horizon} {}-norm",
                if one_norm { "1" } else { "inf" }
            );
            let t = check(&p, 1000, horizon as u64);
            assert_clean(&name, &t);
            cuts_reused += t.cuts_reused;
        }
    }
    // The feasible sets are smaller than the box: pieces outside them are cut
    // by Farkas cuts found earlier, and the checks above cover that path.
    assert!(cuts_reused > 0, "no Farkas cut was reused");
}

fn random_mplp(rng: &mut ChaCha8Rng, nz: usize, nx: usize, m: usize, integer: bool) -> Mplp {
    let draw = |rng: &mut ChaCha8Rng| {
        if integer {
            rng.random_range(-2i32..=2) as f64
        } else {
            rng.random_range(-1.0..1.0)
        }
    };
    let mut g: Vec<Vec<f64>> = (0..m)
        .map(|_| (0..nz).map(|_| draw(rng)).collect())
        .collect();
    let mut s: Vec<Vec<f64>> = (0..m)
        .map(|_| (0..nx).map(|_| draw(rng)).collect())
        .collect();
    let mut w: Vec<f64> = (0..m)
        .map(|_| {
            if integer {
                rng.random_range(0i32..=2) as f64
            } else {
                rng.random_range(0.2..1.5)
            }
        })
        .collect();
    for i in 0..nz {
        for sign in [1.0, -1.0] {
            let mut r = vec![0.0; nz];
            r[i] = sign;
            g.push(r);
            s.push(vec![0.0; nx]);
            w.push(3.0);
        }
    }
    let c = (0..nz).map(|_| draw(rng)).collect();
    let mut a_th = Vec::new();
    for i in 0..nx {
        for sign in [1.0, -1.0] {
            let mut r = vec![0.0; nx];
            r[i] = sign;
            a_th.push(r);
        }
    }
    Mplp {
        c,
        d: Vec::new(),
        g,
        w,
        s,
        aeq: Vec::new(),
        beq: Vec::new(),
        seq: Vec::new(),
        b_th: vec![1.0; a_th.len()],
        a_th,
    }
}

#[test]
fn random_mplps_including_degenerate_integer_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for trial in 0..24 {
        let nz = 2 + trial % 4;
        let nx = 1 + trial % 3;
        let m = 6 + trial % 9;
        let integer = trial % 2 == 1; // integer data: ties and degeneracy everywhere
        let p = random_mplp(&mut rng, nz, nx, m, integer);
        let t = check(&p, 1000, trial as u64);
        assert_clean(
            &format!("random mpLP #{trial} (nz={nz}, nx={nx}, m={m}, integer={integer})"),
            &t,
        );
    }
}

/// Every problem explored in parts (the parallel path large stage mpLPs take),
/// against the LP at random points.
#[test]
fn exploration_in_parts_has_no_holes_and_optimal_values() {
    let parts = MplpOptions {
        parallel_min_rows: 0,
        ..MplpOptions::default()
    };
    for horizon in [2, 4] {
        for one_norm in [true, false] {
            let p = double_integrator_mpc(horizon, one_norm);
            let t = check_with(&p, 1000, 10 + horizon as u64, &parts);
            assert_clean(&format!("in parts: double integrator N={horizon}"), &t);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for trial in 0..12 {
        let (nz, nx, m) = (2 + trial % 4, 1 + trial % 3, 6 + trial % 9);
        let p = random_mplp(&mut rng, nz, nx, m, trial % 2 == 1);
        let t = check_with(&p, 1000, trial as u64, &parts);
        assert_clean(&format!("in parts: random mpLP #{trial}"), &t);
    }
}

/// The solution in parts does not depend on the number of threads.
#[test]
fn exploration_in_parts_is_independent_of_the_thread_count() {
    let parts = MplpOptions {
        parallel_min_rows: 0,
        ..MplpOptions::default()
    };
    let p = double_integrator_mpc(4, false);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        let sol = pool.install(|| solve(&p, &parts)).expect("mpLP solve");
        serde_json::to_string(&sol.regions).expect("serialise")
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

/// Value function without the partition (`solve_value_function`) against clarabel:
/// max of the pieces equals the optimum, and the feasible set is right.
fn check_value_function(name: &str, p: &Mplp, samples: usize, seed: u64) {
    let vf = mpc_compile::mplp::solve_value_function(p, None, &MplpOptions::default(), &|_, _| {})
        .expect("value function");
    let (lo, hi) = p.parameter_set().bounding_box().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut feasible, mut failures) = (0, Vec::new());
    for _ in 0..samples {
        let x: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| rng.random_range(*l..*h))
            .collect();
        if p.parameter_set().max_violation(&x) > 0.0 {
            continue;
        }
        let h: Vec<f64> =
            p.w.iter()
                .zip(&p.s)
                .map(|(w, s)| w + s.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>())
                .collect();
        let d_x: f64 = p.d.iter().zip(&x).map(|(a, b)| a * b).sum();
        let inside = vf.feasible_set.max_violation(&x);
        match solve_lp(&p.c, &p.g, &h, &[], &[]) {
            LpOutcome::Optimal { value, .. } => {
                feasible += 1;
                let value = value + d_x;
                let max = vf
                    .pieces
                    .iter()
                    .map(|(a, b)| a.iter().zip(&x).map(|(u, v)| u * v).sum::<f64>() + b)
                    .fold(f64::NEG_INFINITY, f64::max);
                if (max - value).abs() > 1e-7 * (1.0 + value.abs()) {
                    failures.push(format!("max of pieces {max} vs LP {value} at {x:?}"));
                }
                if inside > 1e-7 {
                    failures.push(format!("feasible {x:?} outside the feasible set"));
                }
            }
            LpOutcome::Infeasible => {
                if inside < -1e-7 {
                    failures.push(format!("infeasible {x:?} inside the feasible set"));
                }
            }
            other => panic!("reference LP failed at {x:?}: {other:?}"),
        }
    }
    eprintln!(
        "{name}: {} pieces, {} epigraph vertices, {feasible} feasible samples",
        vf.pieces.len(),
        vf.vertices
    );
    assert!(feasible > 0, "{name}: no feasible sample");
    assert!(
        failures.is_empty(),
        "{name}: {} failures, e.g. {:?}",
        failures.len(),
        &failures[..failures.len().min(3)]
    );
}

#[test]
fn value_function_without_partition_equals_the_lp_optimum() {
    for horizon in [2, 3, 5] {
        for one_norm in [true, false] {
            let p = double_integrator_mpc(horizon, one_norm);
            check_value_function(&format!("double integrator N={horizon}"), &p, 1000, 3);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for trial in 0..16 {
        let (nz, nx, m) = (2 + trial % 4, 1 + trial % 4, 6 + trial % 9);
        let p = random_mplp(&mut rng, nz, nx, m, trial % 2 == 1);
        check_value_function(
            &format!("random mpLP #{trial} (nx {nx})"),
            &p,
            1000,
            trial as u64,
        );
    }
}

/// The value function does not depend on the number of threads (its vertex LPs
/// run in parallel batches).
#[test]
fn value_function_is_independent_of_the_thread_count() {
    let parallel = MplpOptions {
        parallel_min_rows: 0,
        ..MplpOptions::default()
    };
    for one_norm in [true, false] {
        let p = double_integrator_mpc(4, one_norm);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let vf = pool
                .install(|| {
                    mpc_compile::mplp::solve_value_function(&p, None, &parallel, &|_, _| {})
                })
                .expect("value function");
            format!("{:?} {:?} {}", vf.pieces, vf.feasible_set, vf.vertices)
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }
}
