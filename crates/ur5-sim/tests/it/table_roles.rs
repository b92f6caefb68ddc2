//! The stored UR5 tables are checked against the role they are loaded for: the pinned spec
//! hashes are the generated specs' (recomputed by the compiler), a table of the other variant
//! under this one's name is refused, and so is a table whose pieces were swapped.

use ur5_sim::control::lpv::{deployment_specs, specs, LpvDesign, VARIANTS};
use ur5_sim::control::spec_hashes::{stored_spec_hash, STORED_SPEC_HASHES};

#[test]
fn pinned_spec_hashes_are_the_generated_specs() {
    let robot = crate::common::ur5();
    let design = LpvDesign::default();
    let mut seen = 0;
    let mut all = Vec::new();
    for variant in VARIANTS {
        all.extend(specs(&robot, &design, variant).unwrap());
    }
    all.extend(deployment_specs(&robot, &design).unwrap());
    for (stem, text) in all {
        let problem = mpc_compile::spec::Problem::from_toml_str(&text, &stem).unwrap();
        let hash = problem.canonical_hash();
        let hex: String = hash.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            stored_spec_hash(&stem),
            Some(hash),
            "the spec {stem} changed: pin (\"{stem}\", \"{hex}\") in crates/ur5-sim/src/control/spec_hashes.rs"
        );
        seen += 1;
    }
    assert_eq!(seen, STORED_SPEC_HASHES.len());
}

/// A table of the other state count is refused by its shape, naming what it has: the
/// four-state fixture as a two-state role, a two-state table as the four-state role.
#[test]
fn a_table_of_the_other_state_count_is_refused_by_its_shape() {
    use ur5_sim::control::lpv::{LpvModel, FAST_PIECES, N_VERTICES};
    use ur5_sim::control::table_check::{
        check_table, check_table4, Expected, ExpectedFour, TableCheckError,
    };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let read = |p: std::path::PathBuf| std::fs::read(&p).unwrap_or_else(|e| panic!("{e}"));
    let four = read(dir.join("tests/fixtures/ur5_flex4_case2.bin"));
    let two = read(dir.join("../../tables/ur5_aux16n_fast_case2.bin"));
    let four = mpc_runtime::Table::parse(&four).unwrap_or_else(|e| panic!("{e}"));
    let two = mpc_runtime::Table::parse(&two).unwrap_or_else(|e| panic!("{e}"));
    let robot = crate::common::ur5();
    let model = LpvModel::derive(
        &robot,
        ur5_sim::simulation::plant::CASE_2,
        &LpvDesign::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let as_two = Expected {
        role: "fast",
        vertices: &model.fast,
        other_role: ("slow", &model.slow),
        pieces: &FAST_PIECES,
        degree: 1,
        spec_hash: None,
        state_bound: [4.0, 40.0],
    };
    assert_eq!(
        check_table(&four, &as_two),
        Err(TableCheckError::Shape {
            role: "fast",
            nz: 4,
            nu: 1,
            ntheta: N_VERTICES,
        })
    );
    let as_four = ExpectedFour {
        role: "fast",
        vertices: &[],
        pieces: &FAST_PIECES,
        degree: 1,
        spec_hash: None,
        state_bound: [4.0, 16.0, 4.0, 16.0],
    };
    let refused = check_table4(&two, &as_four);
    assert_eq!(
        refused,
        Err(TableCheckError::ShapeFour {
            role: "fast",
            nz: 2,
            nu: 1,
            ntheta: N_VERTICES,
        })
    );
    let message = refused.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(
        message.starts_with("fast table must have nz = 4"),
        "{message}"
    );
}
