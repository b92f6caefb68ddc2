//! Size limits checked before a stage is built, so that a problem too large for the machine
//! is refused with a message instead of exhausting memory or time.

use super::{CompileError, CompileOptions, CostToGo, StageBuilder};
use crate::spec::Problem;

/// Default of [`CompileOptions::max_stage_rows`]: the nz = 2 target shape needs
/// 1.2 million rows and 1.1 GB; 10 million stays within a 24 GB machine.
pub const DEFAULT_MAX_STAGE_ROWS: usize = 10_000_000;

/// Default of [`CompileOptions::max_memory`]: 8 GB, a third of a 24 GB machine; the
/// nz = 2 target shape estimates 1.03 GB (measured 1.07 GB).
pub const DEFAULT_MAX_MEMORY: u64 = 8_000_000_000;

/// Default of [`CompileOptions::max_work`]: 10¹⁰, 17 times the largest stage of the
/// nz = 2 target shape (1.19 M rows × 22², 5.8·10⁸, 31 s in all).
pub const DEFAULT_MAX_WORK: f64 = 1e10;

/// Default of [`CompileOptions::max_box_corners`]: 2^20, nz ≤ 20 (the stored specs
/// have nz ≤ 4, 16 corners).
pub const DEFAULT_MAX_BOX_CORNERS: u64 = 1 << 20;

/// Bytes of one corner of the box double description ([`crate::geometry::DoubleDescription`]):
/// the point and its packed copy (8·nz each), its tight rows and their incidence lists
/// (4·nz each), and about 128 bytes of vector headers and scratch.
fn corner_bytes(nz: usize) -> u64 {
    24 * nz as u64 + 128
}

/// Most bytes the corner list of the box may take whatever `--max-box-corners` says: 16 GiB
/// of the machines' 24 (a larger limit, up to 2^64 − 1, would otherwise abort in the
/// allocator instead of being refused).
pub(crate) const MAX_BOX_CORNER_BYTES: u64 = 16 << 30;

/// Refuse a problem whose mpLP parameter box has more than `limit` corners, or whose corner
/// list would exceed [`MAX_BOX_CORNER_BYTES`], before any stage is built: the region
/// geometry of nz ≥ 3 lists every corner (2^nz).
pub(crate) fn check_box_corners(problem: &Problem, limit: u64) -> Result<(), CompileError> {
    let nz = problem.nz;
    let corners = 1u64.checked_shl(nz as u32).unwrap_or(u64::MAX);
    let bytes = corners.saturating_mul(corner_bytes(nz));
    // The largest number of corners within the byte ceiling.
    let ceiling = MAX_BOX_CORNER_BYTES / corner_bytes(nz);
    if corners <= limit && corners <= ceiling {
        return Ok(());
    }
    Err(CompileError::TooManyBoxCorners {
        nz,
        corners,
        bytes,
        limit: limit.min(ceiling),
    })
}

/// Refuse a stage whose Pólya rows would exceed `limits.max_stage_rows`, whose rows would
/// take more than `limits.max_memory` or whose LPs more than `limits.max_work`, before any
/// row is generated.
pub(super) fn check_stage_size(
    builder: &StageBuilder,
    problem: &Problem,
    next: &CostToGo,
    stage: usize,
    limits: &CompileOptions,
) -> Result<(), CompileError> {
    let rows = builder.rows_before_reduction();
    let limit = limits.max_stage_rows;
    let bytes = builder.memory_estimate();
    if rows <= limit && bytes > limits.max_memory {
        return Err(CompileError::TooMuchMemory {
            stage,
            rows,
            columns: builder.row_columns(),
            bytes,
            limit: limits.max_memory,
        });
    }
    let work = builder.lp_work_estimate();
    if rows <= limit && work > limits.max_work {
        return Err(CompileError::TooMuchWork {
            stage,
            rows,
            columns: builder.row_columns(),
            work,
            limit: limits.max_work,
        });
    }
    if rows <= limit {
        return Ok(());
    }
    Err(CompileError::TooManyRows {
        stage,
        rows,
        polys: problem.disturbance_vertices.len().max(1)
            * (next.pieces.len() + next.feasible.a.len()),
        pieces: next.pieces.len(),
        limit,
    })
}
