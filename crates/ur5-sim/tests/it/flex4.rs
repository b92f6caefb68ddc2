//! The four-state example (docs/ur5.md §16): `aux16n-flex4` on the CASE 2 path with the motor
//! plant, on a four-state table kept as a test fixture (`tests/fixtures/ur5_flex4_case2.bin`,
//! built from `tests/fixtures/ur5_flex4_case2.toml` with `--accept-bound` in 195 s, so not
//! rebuilt by `make check-tables`). The fixture spec is the generated one with
//! `max_stage_pieces = 50000`; its vertex systems are checked against the generated model.

use ur5_sim::control::lpv::flex4::flex4_spec;
use ur5_sim::control::lpv::LpvDesign;
use ur5_sim::simulation::motor::Motor;
use ur5_sim::study::run::{run, ControllerKind, RunConfig, TableBytes};

fn fixture() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ur5_flex4_case2.bin")
}

fn tables() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tables")
}

#[test]
fn aux16n_flex4_runs_the_case_2_path_on_the_motor_plant() {
    let robot = crate::common::ur5();
    let fast = std::fs::read(fixture()).unwrap_or_else(|e| panic!("{e}"));
    // The fixture table is its spec's, and that spec is the generated model (A_j, B_j, E_j
    // to 1e-9 relative; the run below also checks A_j against the model).
    let spec_path = fixture().with_extension("toml");
    let fixture_text = std::fs::read_to_string(&spec_path).unwrap_or_else(|e| panic!("{e}"));
    let problem = mpc_compile::spec::Problem::from_toml_str(&fixture_text, "ur5_flex4_case2")
        .unwrap_or_else(|e| panic!("{e}"));
    let table = mpc_runtime::Table::parse(&fast).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(table.spec_hash(), problem.canonical_hash());
    let motor = Motor::ur5_base(&robot, 0).unwrap_or_else(|e| panic!("{e}"));
    let (stem, text) =
        flex4_spec(&robot, &LpvDesign::default(), motor, 2).unwrap_or_else(|e| panic!("{e}"));
    let generated =
        mpc_compile::spec::Problem::from_toml_str(&text, &stem).unwrap_or_else(|e| panic!("{e}"));
    let numbers = |p: &mpc_compile::spec::Problem| -> Vec<f64> {
        [&p.a, &p.b, &p.e]
            .into_iter()
            .flatten()
            .flatten()
            .flatten()
            .copied()
            .collect()
    };
    let (x, y) = (numbers(&problem), numbers(&generated));
    assert!(x.len() >= 6 * 24, "{}", x.len());
    assert_eq!(x.len(), y.len());
    for (a, b) in x.iter().zip(&y) {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    }
    let slow =
        std::fs::read(tables().join("ur5_aux16n_slow.bin")).unwrap_or_else(|e| panic!("{e}"));
    let bytes = TableBytes {
        slow,
        fast,
        paths: ["ur5_aux16n_slow.bin".into(), "ur5_flex4_case2.bin".into()],
    };
    let config = RunConfig::new(ControllerKind::Aux16NFlex4, 2);
    let (samples, s) = run(&robot, &config, Some(&bytes)).unwrap_or_else(|e| panic!("{e}"));
    // Finished the path and the hold: 501 samples, every evaluation counted.
    assert_eq!(samples.len(), 501);
    assert_eq!(
        s.slow_table.ok + s.slow_table.fallback + s.slow_table.error,
        6 * 501
    );
    assert_eq!(
        s.fast_table.ok + s.fast_table.fallback + s.fast_table.error,
        51
    );
    assert_eq!(
        s.fast_table.fallback + s.fast_table.error,
        0,
        "{:?}",
        s.fast_table
    );
    assert!(
        (s.slow_table.fallback as f64) < 0.01 * 3006.0,
        "{:?}",
        s.slow_table
    );
    let m = s
        .motor
        .clone()
        .unwrap_or_else(|| panic!("no motor summary"));
    assert_eq!(m.command, "torque");
    assert!(m.max_torque > 0.0 && m.max_torque < 150.0, "{m:?}");
    // Bounds from the measured run (docs/ur5.md §16: RMS 2.56e-2 m, torsion 0.297 rad, 8.9 N·m)
    // with a factor 1.5: the loop stays bounded and the motor far from its limit; and it is
    // not better than the two-state law with the servo on the same plant (2.33e-4 m), which
    // the table's N = 1 and loose bound explain.
    assert!(s.rms_position_error < 0.04, "RMS {}", s.rms_position_error);
    assert!(s.max_torsion < 0.45, "torsion {}", s.max_torsion);
    assert!(m.max_torque < 15.0, "{m:?}");
    let two = RunConfig {
        motor: true,
        ..RunConfig::new(ControllerKind::Aux16N, 2)
    };
    let two_tables =
        TableBytes::load(&tables(), ControllerKind::Aux16N, 2).unwrap_or_else(|e| panic!("{e}"));
    let (_, t) = run(&robot, &two, Some(&two_tables)).unwrap_or_else(|e| panic!("{e}"));
    assert!(t.rms_position_error < 2.5e-4, "{}", t.rms_position_error);
    assert!(s.rms_position_error > t.rms_position_error);
    // CASE 1 is refused with the motor.
    let e = run(
        &robot,
        &RunConfig::new(ControllerKind::Aux16NFlex4, 1),
        Some(&bytes),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("CASE 2 only"), "{e}");
}
