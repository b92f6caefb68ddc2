//! `mpc-runtime`: allocation-free evaluation of explicit LPV-MPC tables.
//!
//! A table (format in `docs/table-format.md`) is validated once by [`Table::parse`] straight
//! from a `&[u8]` (flash, `include_bytes!`): nothing is copied, numbers are decoded on access
//! with `from_le_bytes`, so the slice needs no alignment. Evaluation then locates the
//! scheduling piece P of θ and θ's barycentric coordinates λ in it, computes
//! ẑ = A(θ)z + f(θ), locates the region of ẑ in P's partition and applies
//! u = Σ_α λ^α (F_{P,α} ẑ + g_{P,α}). Format versions 1 (one piece, the whole simplex,
//! λ = θ), 2 (pieces, optional approximation and signature sections) and 3 (version 2 with
//! `f32` numbers, the rounding certificate and the stage bounds as options) are read.
//!
//! # Contents
//!
//! Validation and evaluation:
//! - [`Table`]: a validated table; [`Table::parse`], [`Table::evaluate`],
//!   [`Table::evaluate_with_fallback`], [`Table::locate_piece`], [`Table::partition`].
//! - [`Partition`]: one scheduling piece (vertices, left inverse, monomials, regions, laws,
//!   tree) and location in it.
//! - [`Evaluation`], [`PieceLocation`]: results of evaluation and of piece location.
//! - [`Dims`], [`TreeStats`], [`ApproximationBound`], [`RoundingBound`], [`StageBounds`],
//!   [`SignatureView`]: read-only figures (the certificate section: [`Table::approximation`],
//!   [`Table::rounding`], [`Table::stage_bounds`]).
//! - [`TableError`], [`EvalError`]: why parsing or evaluation failed.
//!
//! Views into the table bytes: [`RegionView`], [`LawView`], [`F64View`], [`U32View`],
//! [`TreeNode`].
//!
//! Constants: [`THETA_TOL`], [`MAX_NZ`], [`MAX_NU`], [`MAX_NTHETA`], [`MAX_DEGREE`],
//! [`MAX_MONOMIALS`], [`MAX_TREE_DEPTH`], [`MAX_PIECES`]; the byte layout shared with the
//! writer is in [`format`] (version 1: [`format::off`], [`format::Section`]; versions 2 and 3:
//! [`format::off2`], [`format::sec2`], [`format::piece_record`], the flags and
//! [`format::stage_bounds_len`]).
//!
//! Signed tables (cargo feature `signature`, off by default): `Table::verify_signature` and
//! `Table::parse_signed` check an Ed25519 signature against a public key compiled into the
//! firmware; errors are `SignatureError`.
//!
//! Without that feature the crate has no dependencies (on purpose: it can be audited and built
//! for any target, including `thumbv7em-none-eabihf`; with it, only `ed25519-dalek` without
//! default features), uses no allocator and no `unsafe`, and has no panic
//! path on any input: all slice access goes through `get`/`split_at_checked`, integer arithmetic
//! is checked, and the lints below keep it so. Float arithmetic is allowed (it cannot panic;
//! non-finite results are detected and reported).
//!
//! # Examples
//!
//! Validate a table once at start-up, then evaluate it at every sample. The table here is
//! the stored Besselmann–Löfberg LPV controller (nz = 2, nu = 1, nθ = 2, d = 1); on a
//! microcontroller the same `include_bytes!` puts it in flash.
//!
//! ```
//! use mpc_runtime::{EvalError, Table};
//!
//! static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
//!
//! # fn main() -> Result<(), Box<dyn core::error::Error>> {
//! let table = Table::parse(TABLE)?; // once: checks every byte, copies nothing
//! let d = table.dims();
//! assert_eq!((d.nz, d.nu, d.ntheta, d.degree), (2, 1, 2, 1));
//!
//! // Every sample: state z, measured scheduling parameter θ (on the unit simplex).
//! let z = [1.0, -2.0];
//! let theta = [0.3, 0.7];
//! let mut u = [0.0; 1]; // caller-owned output buffer: no allocation inside
//! let e = table.evaluate(&z, &theta, &mut u)?;
//! assert!(e.region < table.region_count() && !e.fallback);
//! assert!((-0.5..=1.0).contains(&u[0])); // the input set of the spec is U = [-0.5, 1]
//!
//! // Every bad input is an `Err` (never a panic) and leaves `u` unchanged.
//! let before = u;
//! assert!(matches!(
//!     table.evaluate(&z, &[0.5, 0.6], &mut u),
//!     Err(EvalError::ThetaOffSimplex { .. })
//! ));
//! assert_eq!(u, before);
//! # Ok(())
//! # }
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(
    missing_docs,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::arithmetic_side_effects,
    clippy::unreachable,
    clippy::todo,
    clippy::unimplemented
)]

mod error;
mod eval;
pub mod format;
mod partition;
mod real;
#[cfg(feature = "signature")]
mod signature;
mod table;
mod tree;
mod view;

pub use error::{EvalError, TableError};
pub use eval::{Evaluation, PieceLocation, THETA_TOL};
pub use format::MAX_PIECES;
pub use partition::Partition;
pub use real::Precision;
#[cfg(feature = "signature")]
pub use signature::SignatureError;
pub use table::{
    ApproximationBound, Dims, RoundingBound, SignatureView, StageBounds, Table, TreeStats,
    MAX_DEGREE, MAX_MONOMIALS, MAX_NTHETA, MAX_NU, MAX_NZ, MAX_TREE_DEPTH,
};
pub use tree::TreeNode;
pub use view::{F64View, LawView, RegionView, U32View};
