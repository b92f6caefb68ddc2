//! Exports of a table for other tools: C99 source ([`c`]) and JSON ([`json`]).
//!
//! Both read the table through `mpc-runtime`'s parser, so they accept exactly the tables the
//! runtime accepts, and both are deterministic (same table, same output bytes).

pub mod c;
mod c_pieces;
pub mod cfmt;
pub mod json;

pub use c::{export_c, ExportCError};
pub use json::{JsonExport, PieceJson, ScheduledTableJson, TableJson};
