//! The closed-loop study: what the `ur5-sim` subcommands compute and write (uses every other
//! layer).
//!
//! * [`output`]: output files written whole or not at all (temporary file and rename).
//! * [`evaluate`]: `ur5-sim dynamics`, the model evaluated on JSON cases.
//! * [`run`]: one closed-loop run of the paper's scenario and its metrics (`ur5-sim run`).
//! * [`figures`]: line figures (PNG and SVG) for the comparison.
//! * [`compare`]: `ur5-sim run` / `ur5-sim compare` output files, figures 5 and 6, summary
//!   table.
//! * [`margin`]: `ur5-sim margin`, the largest initial joint-1 torsion an explicit controller
//!   finishes the path from with every table evaluation inside a region.
//! * [`sweep`]: `ur5-sim sweep`, the CASE 2 fast table over N × Np, compiled by the
//!   `mpc-compile` binary.

pub mod output;

pub mod evaluate;

pub mod run;

pub mod figures;

pub mod compare;

pub mod sweep;

pub mod margin;
