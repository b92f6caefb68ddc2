//! The integration tests of mpc-compile, built as one test binary: each module is one test
//! file, and `common` holds the helpers they share. (One binary links the library and its
//! dependencies once instead of once per file; docs/benchmarks.md, "Test time".)

mod common;

mod approximate_dp;
mod approximation;
mod check_table;
mod checkpoints;
mod cli_tools;
mod closed_loop;
mod control_invariant;
mod dp_build;
mod error_experience;
mod export_c;
mod first_stage_choice;
mod hostile_io;
mod mplp_unbounded;
mod mplp_vs_lp;
mod mutation_campaign;
mod options;
mod plot;
mod scheduling;
mod screening;
mod signed_tables;
mod simulate;
mod spec_errors;
mod table_roundtrip;
mod terminal;
mod verify_forgery;
mod work_limits;
