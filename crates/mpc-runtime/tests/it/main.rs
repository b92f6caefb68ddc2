//! The integration tests of mpc-runtime, built as one test binary: each module is one test
//! file, and `common` holds the helpers they share. (One binary links the library and its
//! dependencies once instead of once per file; docs/benchmarks.md, "Test time".)

mod common;

mod alloc_free;
mod corruption;
mod corruption_v2;
mod evaluate;
mod firmware_qemu;
mod fuzz_mutation;
mod golden;
mod stage_bounds;
mod v2;
