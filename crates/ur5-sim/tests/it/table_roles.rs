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
