//! Complete explicit solution of the condensed double-integrator MPC LPs.

use criterion::{criterion_group, criterion_main, Criterion};
use mpc_compile::mplp::{solve, MplpOptions};

#[path = "../tests/it/common/mplp_examples.rs"]
mod mplp_examples;
use mplp_examples::double_integrator_mpc;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("mplp_double_integrator");
    group.sample_size(20);
    for (horizon, one_norm) in [(2, true), (2, false), (3, true), (5, true)] {
        let p = double_integrator_mpc(horizon, one_norm);
        let name = format!("N{horizon}_{}", if one_norm { "1norm" } else { "infnorm" });
        group.bench_function(name, |b| {
            b.iter(|| solve(&p, &MplpOptions::default()).expect("solve"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
