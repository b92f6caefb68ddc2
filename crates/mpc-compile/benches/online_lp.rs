//! The first-stage LP of the Besselmann LPV problem solved on line with clarabel (through
//! `lp::reference::solve_lp`) at the ẑ of random (z, θ), for comparison with the explicit
//! table (`crates/mpc-runtime/benches/eval.rs`).
//!
//! The LP is `min c'y  s.t.  G y <= w + S ẑ,  Aeq y = beq + Seq ẑ` from
//! `dp::backward_pass(..).mplp`; one iteration builds the right-hand sides and solves.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use mpc_compile::dp::{backward_pass, Silent};
use mpc_compile::geometry::HPolytope;
use mpc_compile::lp::reference::{solve_lp, LpOutcome};
use mpc_compile::mplp::Mplp;
use mpc_compile::spec::Problem;
use rand::{Rng, SeedableRng};

/// Feasible points the benchmark cycles through.
const POINTS: usize = 64;

fn rhs(m: &Mplp, zhat: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let affine = |c: &[f64], s: &[Vec<f64>]| -> Vec<f64> {
        c.iter()
            .zip(s)
            .map(|(c, row)| c + row.iter().zip(zhat).map(|(a, b)| a * b).sum::<f64>())
            .collect()
    };
    (affine(&m.w, &m.s), affine(&m.beq, &m.seq))
}

fn solve(m: &Mplp, zhat: &[f64]) -> LpOutcome {
    let (b_ub, b_eq) = rhs(m, zhat);
    solve_lp(&m.c, &m.g, &b_ub, &m.aeq, &b_eq)
}

fn bench(c: &mut Criterion) {
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tables/specs");
    let mut group = c.benchmark_group("online_first_stage_lp");
    group.sample_size(20);
    for name in ["besselmann_lpv", "besselmann_robust"] {
        let problem = Problem::from_file(&spec.join(format!("{name}.toml"))).expect("spec");
        let mplp = backward_pass(&problem, &Default::default(), &Silent)
            .expect("backward pass")
            .pieces
            .remove(0)
            .mplp;
        // z uniform in the bounding box of Z, θ uniform on the simplex; keep feasible ẑ.
        let z_set = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone());
        let (lo, hi) = z_set.bounding_box().expect("bounded state set");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut points = Vec::new();
        while points.len() < POINTS {
            let z: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .map(|(l, h)| rng.random_range(*l..*h))
                .collect();
            let e: Vec<f64> = (0..problem.ntheta)
                .map(|_| -(1.0 - rng.random::<f64>()).ln())
                .collect();
            let s: f64 = e.iter().sum();
            let mut zhat = vec![0.0; problem.nz];
            for (j, ej) in e.iter().enumerate() {
                for (i, zi) in zhat.iter_mut().enumerate() {
                    let az: f64 = problem.a[j][i].iter().zip(&z).map(|(a, b)| a * b).sum();
                    *zi += ej / s * (az + problem.f[j][i]);
                }
            }
            if matches!(solve(&mplp, &zhat), LpOutcome::Optimal { .. }) {
                points.push(zhat);
            }
        }
        eprintln!(
            "{name}: first-stage LP with {} variables, {} inequality and {} equality rows",
            mplp.c.len(),
            mplp.g.len(),
            mplp.aeq.len()
        );
        let mut i = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let out = solve(&mplp, black_box(&points[i % POINTS]));
                i += 1;
                black_box(out)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
