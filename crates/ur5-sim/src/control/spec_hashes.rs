//! The spec hashes of the stored UR5 tables, pinned here because ur5-sim, like firmware,
//! depends on the runtime only and cannot recompute the compiler's canonical hash. A table
//! that passes every other check but was compiled from another spec (another variant's table
//! under this one's file name, a spec edited by hand) is refused by its hash.
//!
//! The pins are the hashes of the specs `ur5-sim lpv-specs` writes (= `tables/specs/ur5_*.toml`,
//! `make check-specs`): the test `pinned_spec_hashes_are_the_generated_specs'` recomputes them
//! with the compiler, so a change to the specs fails it with the new values to paste here.

/// `(file stem, spec hash in hex)` of every stored UR5 spec.
pub const STORED_SPEC_HASHES: [(&str, &str); 8] = [
    (
        "ur5_aux16_slow",
        "299649849241324713ed983e29454862e0b4adbc26ec7cacfed0f3df9a1c3846",
    ),
    (
        "ur5_aux16_fast_case1",
        "041e7bc92cf5c463d754640fbf49585cc2c5fe27912f0bf6ca52e66cdaf861f5",
    ),
    (
        "ur5_aux16_fast_case2",
        "ec695906ea1d4f32d467f4e1c440932a3187c7e381489926be88e68edb573362",
    ),
    (
        "ur5_aux16n_slow",
        "cb9e3da8fea0d0a17a4dabdfb849e8fb0dce809978390c7d8e6d46c3ccf15da9",
    ),
    (
        "ur5_aux16n_fast_case1",
        "d7fd23d182d549164e3d100dceb36a06149fb87145519a427269c0af7bfd280f",
    ),
    (
        "ur5_aux16n_fast_case2",
        "94b4e693f8066ce41b018ee286aaa5dfb96f9b9d4c77a3102bf1ac618aa70e8d",
    ),
    (
        "ur5_aux16n_slow_f32",
        "33b6bcb7d52aa9d9cfc0272bb8afe19f1c86ed5ad08a1d7dfd95f026edbbca0d",
    ),
    (
        "ur5_aux16n_fast_case2_f32",
        "0768dec331dad1416a7e697e37278a3ccd6c2612872017b7545e4341ba29d793",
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
