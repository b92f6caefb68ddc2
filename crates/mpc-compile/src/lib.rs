//! `mpc-compile`: the offline half of the explicit LPV-MPC toolchain.
//!
//! Pipeline (one subsystem): [`spec`] (TOML problem → validated [`spec::Problem`]) →
//! [`dp`] (backward dynamic program; every stage is an mpLP whose "for all θ" rows come
//! from the [`polya`] relaxation) → [`mplp`] (exact multiparametric LP by region
//! exploration on top of the [`lp`] simplex) → [`table`] (binary table read by
//! `mpc-runtime`) of the [`controller`] the dynamic program built. [`geometry`] holds the
//! polyhedral helpers shared by these stages.
//!
//! # Examples
//!
//! The whole offline path for a tiny scalar LPV system (nz = nu = 1, nθ = 2, N = 1,
//! u(θ) affine in θ): spec text → [`spec::Problem`] → [`dp::compile`] → table bytes
//! ([`table::write_scheduled_table`]) → evaluation with `mpc_runtime`, then a check of the table
//! against the first-stage LP solved directly ([`verify::verify`]). [`dp::build_table`] is the
//! compile and the encoding in one call, with `build`'s rule that a table whose certificate
//! fails (with [`dp::CompileOptions::certify`]) is not given.
//!
//! ```
//! use mpc_compile::dp::{compile, CompileOptions, Silent};
//! use mpc_compile::spec::Problem;
//! use mpc_compile::table::write_scheduled_table;
//! use mpc_runtime::Table;
//!
//! const SPEC: &str = r#"
//! [problem]
//! name = "scalar_lpv"
//! norm = "inf"
//! horizon = 1
//! polya_degree = 1
//! input_degree = 1
//! vertex_penalty = 0.001
//! cost_bound = 1e3
//!
//! [system]                     # z+ = θ1 (0.9 z + u) + θ2 (1.2 z + 0.5 u)
//! A = [[[0.9]], [[1.2]]]
//! B = [[[1.0]], [[0.5]]]
//!
//! [state]
//! lower = [-5.0]
//! upper = [5.0]
//!
//! [input]
//! lower = [-1.0]
//! upper = [1.0]
//!
//! [cost]
//! Q = [[1.0]]
//! R = [[0.1]]
//! "#;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let problem = Problem::from_toml_str(SPEC, "scalar_lpv.toml")?;
//! assert_eq!((problem.nz, problem.nu, problem.ntheta), (1, 1, 2));
//!
//! let compiled = compile(&problem, &CompileOptions::default(), &Silent)?;
//! assert!(compiled.report.table_regions >= 1);
//! let bytes: Vec<u8> = write_scheduled_table(&compiled.controller)?; // what `build -o` writes
//!
//! // On line (this part is all a controller embeds).
//! let table = Table::parse(&bytes)?;
//! assert_eq!(table.spec_hash(), problem.canonical_hash());
//! let mut u = [0.0];
//! let e = table.evaluate(&[2.0], &[0.25, 0.75], &mut u)?;
//! assert!(!e.fallback && (-1.0..=1.0).contains(&u[0]));
//!
//! // The explicit law reproduces the implicit first-stage LP at random (z, θ).
//! let report = mpc_compile::verify::verify(&problem, &bytes, 50, 7)?;
//! assert!(report.passed, "{report:?}");
//! # Ok(())
//! # }
//! ```
//!
//! A spec error names the file, line:column and the field:
//!
//! ```
//! use mpc_compile::spec::{Problem, SpecErrorKind};
//!
//! let err = Problem::from_toml_str("[problem]\nname = 3\n", "bad.toml").unwrap_err();
//! assert_eq!(err.kind, SpecErrorKind::Schema);
//! assert_eq!(err.file, "bad.toml");
//! assert!(err.to_string().starts_with("bad.toml:"), "{err}");
//! ```

// The docs explain the internals and link to crate-private items as well:
// `cargo doc --document-private-items` renders every link.
#![allow(rustdoc::private_intra_doc_links)]

// Modules by layer, in dependency order (each uses only the modules above it); blank
// lines keep rustfmt from sorting them.

// Foundations.
pub(crate) mod dense; // dense kernels: dot, Gaussian elimination, binomial

pub mod encoding; // bytes printed for people (hex)

pub mod input; // bounded reading of every input file

pub mod tolerances; // every tolerance, documented

pub mod options; // the error of every options struct's validate()

pub mod lp; // exact dual simplex, clarabel reference

pub mod geometry; // polyhedra, double description, polygons

pub mod terminal; // terminal ingredients: local gain, contractive set, Lyapunov weight, RPI set

// The pipeline: spec → Pólya relaxation → mpLP → dynamic program → table. The table format
// sits below the dynamic program: it knows only the controller, and the program uses its
// atomic file writer (checkpoints), file size limit and approximation record.
pub mod spec;

pub mod polya;

pub mod mplp;

pub(crate) mod controller; // what a compiled controller is: regions, laws, scheduling pieces

pub mod table;

pub mod dp;

pub(crate) mod ingredients; // the terminal step that completes a read spec (uses the DP's stage LP)

// Tools on tables.
pub mod verify; // table against the implicit first-stage LP

pub mod closed_loop; // closed-loop studies against the clairvoyant optimum

pub mod simulation; // one simulated run of a table on its spec's plant

pub mod export; // JSON and C

pub mod plot;
