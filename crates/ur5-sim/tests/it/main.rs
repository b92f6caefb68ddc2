//! The integration tests of ur5-sim, built as one test binary: each module is one test
//! file, and `common` holds the helpers they share. (One binary links the library and its
//! dependencies once instead of once per file; docs/benchmarks.md, "Test time".)

mod common;

mod aux02;
mod cli;
mod dynamics;
mod explicit_loop;
mod flex4;
mod hostile_inputs;
mod kinematics;
mod margin;
mod motor;
mod path;
mod plant;
mod refusals;
mod table_roles;
