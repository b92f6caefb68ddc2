//! Helpers shared by the integration tests (each test file includes this module with
//! `mod common;`; not every file uses every helper).
#![allow(dead_code)]

pub mod bytes;

use std::path::{Path, PathBuf};

/// `tables/specs/NAME` of the repository.
pub fn spec_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tables/specs")
        .join(name)
}

/// The text of `tables/specs/NAME`.
pub fn spec_text(name: &str) -> String {
    std::fs::read_to_string(spec_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// `tables/NAME` (a stored table) of the repository.
pub fn table_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tables")
        .join(name)
}

/// All exponent vectors of degree `d` in `n` variables, in the compiler's order
/// (lexicographically descending), written independently of the library.
pub fn monomials(n: usize, d: usize) -> Vec<Vec<u32>> {
    if n == 1 {
        return vec![vec![d as u32]];
    }
    let mut out = Vec::new();
    for e in (0..=d).rev() {
        for mut rest in monomials(n - 1, d - e) {
            rest.insert(0, e as u32);
            out.push(rest);
        }
    }
    out
}

pub mod pieces;
