//! UR5 (CB3) rigid-body model read from URDF.
//!
//! * [`model`]: a fixed-base serial arm built from URDF text with `urdf-rs`
//!   ([`Robot::ur5`] loads the shipped `data/ur5.urdf`).
//! * [`kinematics`]: T_base_tool, body Jacobian (`[v; ω]` rows), tool twist derivative.
//! * [`dynamics`]: M(q) by CRBA, h(q, q̇) and τ by RNEA, forward dynamics, energies.
//! * [`se3`]: SE(3) exp/log, adjoint, twist brackets.
//! * [`path`]: the paper's world frame and the quintic joint path with X_d, u, u̇.
//! * [`plant`]: the arm with joint 1 in spring–damper mode and its L-stable integrator.
//! * [`aux02`]: the paper's computed-torque + auxiliary-law (2) controller.
//! * [`lpv`]: θ from the configuration and the LPV vertex models of `aux16`/`aux16N`.
//! * [`aux16`]: the explicit LPV-MPC controllers through `mpc-runtime`.
//! * [`run`]: one closed-loop run of the paper's scenario and its metrics.
//! * [`dcsv`]: DCSV coordinates, membership of (12)–(14), polyhedral inner approximations.
//! * [`cli`]: the `ur5-sim dynamics` JSON evaluation.
//!
//! Frames and parameter sources: docs/ur5.md.

pub mod aux02;
pub mod aux16;
pub mod cli;
pub mod compare;
pub mod dcsv;
pub mod dynamics;
pub mod error;
pub mod figures;
pub mod inertia;
pub mod integrate;
pub mod kinematics;
pub mod linalg;
pub mod lpv;
pub mod math3;
pub mod model;
pub mod path;
pub mod plant;
pub mod run;
pub mod se3;

pub use error::SimError;
pub use model::Robot;
