//! Helpers shared by the integration tests (each test file includes this module with
//! `mod common;`; not every file uses every helper).
#![allow(dead_code)]

pub mod bytes;
pub mod mplp_examples;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `mpc-compile` binary of this build.
pub const BIN: &str = env!("CARGO_BIN_EXE_mpc-compile");

/// Three states, two vertices, N = 2, Np = 0: small enough that the exact DP runs in a test
/// (append an `[approximation]` table for the approximate DP past two states).
pub const THREE_STATES: &str = r#"
[problem]
name = "three_states"
norm = "inf"
horizon = 2
polya_degree = 0
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4
[system]
A = [[[0.9, 0.0, 0.0], [0.1, 0.85, 0.05], [0.0, 0.1, 0.8]],
     [[0.79, -0.14, 0.0], [0.24, 0.85, 0.05], [0.0, 0.15, 0.8]]]
B = [[[0.1], [1.0], [0.3]], [[0.2], [0.75], [0.5]]]
[state]
lower = [-5.0, -5.0, -5.0]
upper = [5.0, 5.0, 5.0]
[input]
lower = [-1.0]
upper = [1.0]
[cost]
Q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
R = [[0.1]]
"#;

/// Runs `mpc-compile ARGS` to completion and returns its exit status and output.
/// `RUST_BACKTRACE=1` is set so that a panic cannot hide behind a short message: the tests
/// that check stderr then see the backtrace too.
pub fn run<S: AsRef<OsStr>>(args: &[S]) -> Output {
    Command::new(BIN)
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap_or_else(|e| panic!("run {BIN}: {e}"))
}

/// A fresh, empty scratch directory `NAME` (a relative path) under the target's temporary
/// directory; whatever a previous run left there is removed.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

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

/// The least violation `max_i (H_r,i ẑ − k_r,i)` over the candidates of ẑ's point-location
/// tree leaf in `part` (over every region when the partition has no tree or the leaf lists
/// none), NaN violations skipped, ∞ when there is none: the figure that `Partition::locate`
/// reports in `Outside` and the set the runtime's fallback chooses from.
pub fn leaf_least_violation(part: &mpc_runtime::Partition<'_>, zhat: &[f64]) -> f64 {
    let candidates: Vec<usize> = match part.leaf_candidates(zhat) {
        Some(list) if !list.is_empty() => list.iter().map(|r| r as usize).collect(),
        _ => (0..part.region_count()).collect(),
    };
    candidates
        .into_iter()
        .map(|r| part.region(r).expect("candidate region").violation(zhat))
        .filter(|v| !v.is_nan())
        .fold(f64::INFINITY, f64::min)
}

/// What `Partition::locate` (through the tree) must return at ẑ: the region of the
/// sequential search when ẑ is in one (the tree's leaves list every region that can contain
/// a point of their cell); outside every region, `Outside` with [`leaf_least_violation`],
/// which is never below the least violation over all regions that the sequential search
/// reports.
pub fn expected_tree_locate(
    part: &mpc_runtime::Partition<'_>,
    zhat: &[f64],
) -> Result<usize, mpc_runtime::EvalError> {
    match part.locate_sequential(zhat) {
        Ok(r) => Ok(r),
        Err(mpc_runtime::EvalError::Outside { max_violation }) => {
            let leaf = leaf_least_violation(part, zhat);
            assert!(
                leaf >= max_violation,
                "leaf violation {leaf:e} below the least over all regions {max_violation:e}"
            );
            Err(mpc_runtime::EvalError::Outside {
                max_violation: leaf,
            })
        }
        Err(e) => Err(e),
    }
}
