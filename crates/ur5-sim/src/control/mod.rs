//! The controllers compared on the plant (uses [`crate::model`], [`crate::simulation`]).
//!
//! * [`aux02`]: the paper's computed-torque + auxiliary-law (2) controller.
//! * [`lpv`]: θ from the configuration, the LPV vertex models of `aux16`/`aux16N` and
//!   the specs `tables/specs/ur5_*.toml` derived from them.
//! * [`spec_hashes`]: the pinned spec hashes of the stored UR5 tables.
//! * [`table_check`]: a stored table against the role it is loaded for (shape, vertex
//!   matrices of the model, tree against sequential search).
//! * [`aux16`]: the explicit LPV-MPC controllers, evaluated through `mpc-runtime`.
//! * [`dcsv`]: DCSV coordinates, membership of (12)–(14), polyhedral inner approximations.

pub mod aux02;

pub mod lpv;

pub mod spec_hashes;

pub mod table_check;

pub mod aux16;

pub mod dcsv;
