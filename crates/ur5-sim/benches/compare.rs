//! The six-run UR5 comparison (3 controllers × 2 cases, 501 samples each) without file
//! output: what `ur5-sim compare` spends in simulation. Tables are read once.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use ur5_sim::study::run::{run, ControllerKind, RunConfig, TableBytes};
use ur5_sim::Robot;

fn six_runs(c: &mut Criterion) {
    let robot = Robot::ur5().expect("robot");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tables");
    let mut cases = Vec::new();
    for case in [1u8, 2] {
        for kind in ControllerKind::ALL {
            let tables = match kind {
                ControllerKind::Aux02 => None,
                k => Some(TableBytes::load(&dir, k, case).expect("tables")),
            };
            cases.push((RunConfig::new(kind, case), tables));
        }
    }
    let mut group = c.benchmark_group("ur5");
    group.sample_size(10);
    group.bench_function("compare_six_runs", |b| {
        b.iter(|| {
            for (config, tables) in &cases {
                let (_, s) = run(&robot, config, tables.as_ref()).expect("run");
                std::hint::black_box(s.rms_position_error);
            }
        })
    });
    for (config, tables) in cases.iter().filter(|(c, _)| c.case == 2) {
        group.bench_function(format!("run_{}_case2", config.controller.label()), |b| {
            b.iter(|| {
                run(&robot, config, tables.as_ref())
                    .expect("run")
                    .1
                    .rms_position_error
            })
        });
    }
    group.finish();
}

criterion_group!(benches, six_runs);
criterion_main!(benches);
