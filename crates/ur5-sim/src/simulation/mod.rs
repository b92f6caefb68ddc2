//! The simulated plant and the paper's scenario (uses [`crate::model`]).
//!
//! * [`integrate`]: fixed-step integrators (RK4).
//! * [`plant`]: the arm with joint 1 in spring–damper mode (CASE 1, CASE 2) and its
//!   L-stable integrator.
//! * [`motor`]: the spring joint with its motor side as a state (inertia, torque, servo).
//! * [`path`]: the paper's world frame and the quintic joint path with X_d, u, u̇.

pub mod integrate;

pub mod plant;

pub mod motor;

pub mod path;
