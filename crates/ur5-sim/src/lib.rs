//! UR5 (CB3) with a flexible joint 1: model, plant, controllers and the closed-loop
//! comparison of the paper (docs/ur5.md).
//!
//! Layers, in dependency order (each uses only the ones above it):
//! * [`error`]: [`SimError`], the error of every fallible public function, and the
//!   [`FigureError`](error::FigureError) it wraps.
//! * [`input`]: bounded reading of input files (tables, URDF).
//! * [`model`]: the arm read from URDF.
//!   [`math3`](model::math3), [`se3`](model::se3), [`linalg`](model::linalg),
//!   [`inertia`](model::inertia), [`robot`](model::robot) ([`Robot`]),
//!   [`kinematics`](model::kinematics), [`dynamics`](model::dynamics).
//! * [`simulation`]: the plant and the scenario.
//!   [`integrate`](simulation::integrate), [`plant`](simulation::plant) (joint 1 in
//!   spring–damper mode), [`path`](simulation::path) (world frame, reference path).
//! * [`control`]: the controllers.
//!   [`aux02`](control::aux02) (computed torque + auxiliary law (2)),
//!   [`lpv`](control::lpv) (θ, LPV vertex models, specs), [`aux16`](control::aux16)
//!   (explicit LPV-MPC through `mpc-runtime`), [`dcsv`](control::dcsv).
//! * [`study`]: the closed-loop study the subcommands run and the files they write.
//!   [`evaluate`](study::evaluate) (`ur5-sim dynamics`), [`run`](study::run) (one
//!   closed-loop run and its metrics), [`figures`](study::figures),
//!   [`compare`](study::compare) (`ur5-sim run` / `compare` outputs),
//!   [`sweep`](study::sweep) (`ur5-sim sweep`).
//!
//! Frames and parameter sources: docs/ur5.md.

pub mod error;

pub mod input;

pub mod model;

pub mod simulation;

pub mod control;

pub mod study;

pub use error::SimError;
pub use model::Robot;
