//! The spec hashes of the stored UR5 tables, pinned here because ur5-sim, like firmware,
//! depends on the runtime only and cannot recompute the compiler's canonical hash. A table
//! that passes every other check but was compiled from another spec (another variant's table
//! under this one's file name, a spec edited by hand) is refused by its hash.
//!
//! The pins are the hashes of the specs `ur5-sim lpv-specs` writes (= `tables/specs/ur5_*.toml`,
//! `make check-specs`): the test `pinned_spec_hashes_are_the_generated_specs'` recomputes them
//! with the compiler, so a change to the specs fails it with the new values to paste here.

/// `(file stem, spec hash in hex)` of every stored UR5 spec.
pub const STORED_SPEC_HASHES: [(&str, &str); 6] = [
    (
        "ur5_aux16_slow",
        "4caca9896a15c240f24c1e4d4299e704da291e8f0ad3456a7959c7e8690cc31e",
    ),
    (
        "ur5_aux16_fast_case1",
        "bdce9c0e59be0cc1bfaa939eeb045efc9c2a0b341d5440f8f441eb3966bfe72b",
    ),
    (
        "ur5_aux16_fast_case2",
        "f81ebfbdcc54cf11517fb87014d4181b3f94f8104a4adb02258472e96b8cbfc5",
    ),
    (
        "ur5_aux16n_slow",
        "f3945ca30be2bd44e3d55de60e450ced410250d1a5771baa2b5d5f959d786d5d",
    ),
    (
        "ur5_aux16n_fast_case1",
        "8737cf9bc6ee13760d1be6cbe1634d84856772d056b7fe22c6b065652f5f1d6d",
    ),
    (
        "ur5_aux16n_fast_case2",
        "02814db5e802dfaf30957fc5c15cd417b1090d484096ccd5c9d2f833f03d61fc",
    ),
];

/// The pinned hash of the stored spec `stem` (e.g. `ur5_aux16_slow`), `None` when it is not
/// one of the stored specs.
pub fn stored_spec_hash(stem: &str) -> Option<[u8; 32]> {
    let (_, hex) = STORED_SPEC_HASHES.iter().find(|(s, _)| *s == stem)?;
    let mut out = [0u8; 32];
    for (o, pair) in out.iter_mut().zip(hex.as_bytes().chunks(2)) {
        *o = u8::from_str_radix(std::str::from_utf8(pair).ok()?, 16).ok()?;
    }
    Some(out)
}
