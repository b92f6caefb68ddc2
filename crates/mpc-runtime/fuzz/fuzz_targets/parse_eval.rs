//! Fuzz target: any byte string must give a parse error or a table whose every
//! entry point returns without panicking, whatever z and θ are (the calls are in
//! `../exercise.rs`, shared with the stable mutation driver of `make fuzz`).
//!
//! Run (nightly toolchain and cargo-fuzz; `make fuzz` needs neither, see docs/runtime.md):
//!   cd crates/mpc-runtime/fuzz && cargo +nightly fuzz run parse_eval corpus/parse_eval -- -max_total_time=60
//! The corpus `corpus/parse_eval/` is kept in the repository.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../exercise.rs"]
mod exercise;

fuzz_target!(|data: &[u8]| exercise::exercise(data));
