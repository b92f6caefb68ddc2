//! `verify --rebuild`: the table compared with the one the spec compiles to.
//!
//! The compiler is deterministic (the same spec gives the same bytes whatever the thread
//! count), so the spec alone fixes every piece, region, law and value, and the approximation
//! bound. The sampled and per-region checks of [`super::verify`] accept any table that meets
//! the spec; for an approximate spec that includes laws other than the compiled ones within
//! the tolerance. This check accepts only the compiled table: it costs one build.

use mpc_runtime::Table;

use super::VerifyError;
use crate::dp::{compile, CompileOptions};
use crate::spec::Problem;
use crate::table::{
    read_back_scheduled, write_scheduled_table_tail, ScheduledController, StageBoundsRecord,
    WriteOptions,
};

/// Differences listed by name (the rest are counted in the last line).
const LISTED: usize = 10;

/// How the table differs from the one `problem` compiles to (empty: the same pieces,
/// regions, laws and values bit for bit, and the same approximation bound, rounding
/// certificate and stage bounds). The tree and a
/// signature are not compared (a tree only speeds up the search that every region already
/// fixes; a signature is not part of what the spec defines).
pub fn rebuild_mismatches(
    problem: &Problem,
    table_bytes: &[u8],
) -> Result<Vec<String>, VerifyError> {
    let table = Table::parse(table_bytes).map_err(|e| VerifyError::Table(format!("{e:?}")))?;
    // `accept_bound` only decides whether a budget reached is an error; the table it gives
    // is the one built without it, so a table built either way is compared.
    let options = CompileOptions {
        accept_bound: true,
        ..CompileOptions::default()
    };
    let compiled = compile(problem, &options, &super::Quiet)?;
    let tail = compiled.tail();
    let rebuilt_bytes =
        write_scheduled_table_tail(&compiled.controller, &WriteOptions::default(), &tail)
            .map_err(|e| VerifyError::Table(e.to_string()))?;
    let rebuilt =
        read_back_scheduled(&rebuilt_bytes).map_err(|e| VerifyError::Table(format!("{e:?}")))?;
    let given =
        read_back_scheduled(table_bytes).map_err(|e| VerifyError::Table(format!("{e:?}")))?;
    let mut out = controller_differences(&given, &rebuilt);
    let rebuilt_table =
        Table::parse(&rebuilt_bytes).map_err(|e| VerifyError::Table(format!("{e:?}")))?;
    for p in 0..rebuilt.pieces.len() {
        let (a, b) = (table.approximation(p), rebuilt_table.approximation(p));
        if a != b {
            out.push(format!(
                "piece {p}: approximation section {a:?}, the spec compiles to {b:?}"
            ));
        }
        // An f32 table's rounding certificate: the build's, computed against the law before
        // rounding, which only a rebuild knows (`verify` alone recomputes a looser one).
        let (a, b) = (table.rounding(p), rebuilt_table.rounding(p));
        if a != b {
            out.push(format!(
                "piece {p}: rounding section {a:?}, the spec compiles to {b:?}"
            ));
        }
    }
    let (given_bounds, rebuilt_bounds) = (
        StageBoundsRecord::of_table(&table),
        StageBoundsRecord::of_table(&rebuilt_table),
    );
    if given_bounds != rebuilt_bounds {
        out.push(format!(
            "stage bounds {:?} (total {:?}), the spec compiles to {:?} (total {:?})",
            given_bounds.as_ref().map(|b| &b.bounds),
            given_bounds.as_ref().map(StageBoundsRecord::total),
            rebuilt_bounds.as_ref().map(|b| &b.bounds),
            rebuilt_bounds.as_ref().map(StageBoundsRecord::total),
        ));
    }
    if out.len() > LISTED {
        let more = out.len() - LISTED;
        out.truncate(LISTED);
        out.push(format!("... and {more} more"));
    }
    Ok(out)
}

/// The first differences between two decoded tables, piece by piece.
fn controller_differences(
    given: &ScheduledController,
    rebuilt: &ScheduledController,
) -> Vec<String> {
    let mut out = Vec::new();
    if given.pieces.len() != rebuilt.pieces.len() {
        out.push(format!(
            "{} pieces, the spec compiles to {}",
            given.pieces.len(),
            rebuilt.pieces.len()
        ));
        return out;
    }
    if (given.nz, given.nu, given.ntheta, given.degree)
        != (rebuilt.nz, rebuilt.nu, rebuilt.ntheta, rebuilt.degree)
        || given.a_vertices != rebuilt.a_vertices
        || given.f_vertices != rebuilt.f_vertices
        || given.region_tolerance.to_bits() != rebuilt.region_tolerance.to_bits()
        || given.scheduling_tolerance.to_bits() != rebuilt.scheduling_tolerance.to_bits()
        || given.spec_hash != rebuilt.spec_hash
    {
        out.push("the header (dimensions, vertex systems, tolerances or spec hash) differs".into());
    }
    for (p, (g, r)) in given.pieces.iter().zip(&rebuilt.pieces).enumerate() {
        if g.vertices != r.vertices {
            out.push(format!("piece {p}: other vertices"));
        }
        let (g, r) = (&g.controller, &r.controller);
        if g.monomials != r.monomials {
            out.push(format!("piece {p}: other monomials"));
        }
        if g.regions.len() != r.regions.len() || g.laws.len() != r.laws.len() {
            out.push(format!(
                "piece {p}: {} regions and {} laws, the spec compiles to {} and {}",
                g.regions.len(),
                g.laws.len(),
                r.regions.len(),
                r.laws.len()
            ));
            continue;
        }
        for (i, (a, b)) in g.regions.iter().zip(&r.regions).enumerate() {
            if a != b {
                out.push(format!("piece {p} region {i}: rows, law or value differ"));
            }
        }
        for (i, (a, b)) in g.laws.iter().zip(&r.laws).enumerate() {
            if a != b {
                out.push(format!("piece {p} law {i}: F or g differs"));
            }
        }
    }
    out
}
