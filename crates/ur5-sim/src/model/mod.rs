//! The arm: UR5 (CB3) rigid-body model read from URDF, its kinematics and dynamics.
//!
//! In dependency order:
//! * [`math3`]: fixed-size 3-vector and 3×3 matrix helpers.
//! * [`se3`]: SE(3) exp/log, adjoint, twist brackets (`[v; ω]` order).
//! * [`linalg`]: small dense joint-space matrices (mass matrix, Jacobian).
//! * [`inertia`]: rigid-body inertia (mass, centre of mass, rotational inertia).
//! * [`urdf_limits`]: nesting depth and size of URDF input, checked before parsing.
//! * [`robot`]: a fixed-base serial arm built from URDF text with `urdf-rs`
//!   ([`Robot::ur5`] loads the shipped `data/ur5.urdf`).
//! * [`kinematics`]: T_base_tool, body Jacobian (`[v; ω]` rows), tool twist derivative.
//! * [`dynamics`]: M(q) by CRBA, h(q, q̇) and τ by RNEA, forward dynamics, energies.

// In dependency order (blank lines keep rustfmt from sorting them).

pub mod math3;

pub mod se3;

pub mod linalg;

pub mod inertia;

pub mod urdf_limits;

pub mod robot;

pub mod kinematics;

pub mod dynamics;

pub use robot::{Robot, GRAVITY, UR5_URDF};
