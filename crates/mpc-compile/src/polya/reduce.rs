//! Cheap row reduction of Pólya rows `lin · ξ + constant ≥ 0` (no LP): drop trivially true
//! rows, flag trivially infeasible ones, normalise, merge positive multiples.

use std::collections::HashMap;
use std::hash::{DefaultHasher, Hash, Hasher};

use super::poly::AffineForm;
use super::PolyaError;
use crate::options::{non_negative, positive, OptionsError};
use crate::tolerances::{POLYA_HASH_GRID, POLYA_ROW_MERGE, POLYA_ROW_ZERO};

/// Tolerances of [`reduce_rows_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReduceOptions {
    /// `lin` counts as zero when ‖lin‖∞ ≤ `zero_tol` · max(1, |constant|); a zero-`lin` row
    /// counts as trivially true when constant ≥ −`zero_tol` · max(1, |constant|) (round-off of
    /// an exact zero), trivially infeasible otherwise.
    pub zero_tol: f64,
    /// Two normalised rows are duplicates when their `lin` differ by at most `merge_tol` in
    /// every entry.
    pub merge_tol: f64,
    /// Grid of the quantisation used to hash normalised rows (≫ `merge_tol`, so that rows within
    /// `merge_tol` nearly always share a bucket).
    pub hash_grid: f64,
}

impl ReduceOptions {
    /// Checks every field: `zero_tol` and `merge_tol` finite and >= 0, `hash_grid` finite and
    /// > 0.
    pub(crate) fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "ReduceOptions";
        non_negative(S, "zero_tol", self.zero_tol)?;
        non_negative(S, "merge_tol", self.merge_tol)?;
        positive(S, "hash_grid", self.hash_grid)
    }
}

impl Default for ReduceOptions {
    fn default() -> Self {
        Self {
            zero_tol: POLYA_ROW_ZERO,
            merge_tol: POLYA_ROW_MERGE,
            hash_grid: POLYA_HASH_GRID,
        }
    }
}

/// Counters of one reduction.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReductionStats {
    /// Rows given.
    pub rows_in: usize,
    /// Rows returned.
    pub rows_out: usize,
    /// Rows with zero `lin` and non-negative constant, dropped.
    pub dropped_trivially_true: usize,
    /// Rows merged into an earlier row with the same normalised `lin`.
    pub merged_duplicates: usize,
    /// Rows with zero `lin` and negative constant (the constraint set is empty).
    pub trivially_infeasible: usize,
    /// Input indices of the trivially infeasible rows, increasing.
    pub infeasible_rows: Vec<usize>,
}

impl ReductionStats {
    /// True if some row was trivially infeasible.
    #[cfg(test)]
    pub(crate) fn is_infeasible(&self) -> bool {
        self.trivially_infeasible > 0
    }
}

/// [`reduce_rows_with`] with the default tolerances.
#[cfg(test)]
pub(crate) fn reduce_rows(
    rows: Vec<AffineForm>,
) -> Result<(Vec<AffineForm>, ReductionStats), PolyaError> {
    reduce_rows_with(rows, &ReduceOptions::default())
}

/// Reduces rows meaning `lin · ξ + constant ≥ 0`.
///
/// * zero-`lin` rows (see [`ReduceOptions::zero_tol`]) with constant ≥ 0 are dropped;
/// * zero-`lin` rows with constant < 0 are reported in the stats **and kept** as a single row
///   `0 · ξ + c_min ≥ 0` (c_min the most negative constant, not normalised) at the position of
///   the first one, so a caller that ignores the stats still gets an infeasible system;
/// * every other row is divided by ‖lin‖∞ (so the largest |entry| of `lin` is 1);
/// * rows whose normalised `lin` agree within [`ReduceOptions::merge_tol`] are merged into the
///   first occurrence, keeping the smallest normalised constant (the tightest bound
///   lin · ξ ≥ −constant). Only positive multiples merge.
///
/// Output order: first-occurrence order of the input. Duplicates are found through a hash of
/// the quantised normalised row (expected O(rows · nvar)).
///
/// Errors: non-finite entries or rows of different lengths.
pub fn reduce_rows_with(
    rows: Vec<AffineForm>,
    opts: &ReduceOptions,
) -> Result<(Vec<AffineForm>, ReductionStats), PolyaError> {
    let reduced = reduce_tracked(rows, None, opts)?;
    Ok((reduced.rows, reduced.stats))
}

/// [`reduce_rows`] for rows tagged with the group they come from (`groups[i]` for
/// row i, `None` for untagged rows); also returns the group of every output row.
///
/// An output row keeps a group only if it *is* one of that group's input rows: every
/// row merged into it has the same group and a bit-identical normalised `lin` (the
/// constant kept is then one of theirs). A merge across groups, or of rows equal only
/// within `merge_tol`, leaves the output row untagged, so that a tagged output row is
/// a positive multiple of an input row of its group.
pub(crate) fn reduce_rows_grouped(
    rows: Vec<AffineForm>,
    groups: &[Option<usize>],
) -> Result<GroupedRows, PolyaError> {
    if groups.len() != rows.len() {
        return Err(PolyaError::LengthMismatch {
            expected: rows.len(),
            got: groups.len(),
        });
    }
    reduce_tracked(rows, Some(groups), &ReduceOptions::default())
}

/// Output of [`reduce_rows_grouped`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GroupedRows {
    /// The reduced rows.
    pub rows: Vec<AffineForm>,
    /// Counters.
    pub stats: ReductionStats,
    /// Group of every reduced row.
    pub groups: Vec<Option<usize>>,
}

fn reduce_tracked(
    rows: Vec<AffineForm>,
    groups: Option<&[Option<usize>]>,
    opts: &ReduceOptions,
) -> Result<GroupedRows, PolyaError> {
    opts.validate()?;
    let group = |i: usize| groups.and_then(|g| g[i]);
    let mut owner: Vec<Option<usize>> = Vec::new();
    let mut stats = ReductionStats {
        rows_in: rows.len(),
        ..ReductionStats::default()
    };
    let nvar = rows.first().map_or(0, AffineForm::nvar);
    let mut out: Vec<AffineForm> = Vec::new();
    let mut buckets: HashMap<u64, Vec<usize>> = HashMap::new();
    let mut infeasible_pos: Option<usize> = None;
    let mut quant: Vec<i64> = Vec::with_capacity(nvar);

    for (i, mut row) in rows.into_iter().enumerate() {
        if row.nvar() != nvar {
            return Err(PolyaError::LengthMismatch {
                expected: nvar,
                got: row.nvar(),
            });
        }
        if !row.is_finite() {
            return Err(PolyaError::NonFinite { row: i });
        }
        let norm = row.lin.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = 1.0f64.max(row.constant.abs());
        if norm <= opts.zero_tol * scale {
            if row.constant >= -opts.zero_tol * scale {
                stats.dropped_trivially_true += 1;
            } else {
                stats.trivially_infeasible += 1;
                stats.infeasible_rows.push(i);
                match infeasible_pos {
                    Some(p) => out[p].constant = out[p].constant.min(row.constant),
                    None => {
                        infeasible_pos = Some(out.len());
                        out.push(AffineForm::constant(nvar, row.constant));
                        owner.push(None);
                    }
                }
            }
            continue;
        }
        for v in &mut row.lin {
            *v /= norm;
        }
        row.constant /= norm;

        quant.clear();
        quant.extend(row.lin.iter().map(|v| (v / opts.hash_grid).round() as i64));
        let mut h = DefaultHasher::new();
        quant.hash(&mut h);
        let bucket = buckets.entry(h.finish()).or_default();
        let twin = bucket.iter().copied().find(|&k| {
            out[k]
                .lin
                .iter()
                .zip(&row.lin)
                .all(|(a, b)| (a - b).abs() <= opts.merge_tol)
        });
        match twin {
            Some(k) => {
                stats.merged_duplicates += 1;
                if owner[k] != group(i) || out[k].lin != row.lin {
                    owner[k] = None;
                }
                out[k].constant = out[k].constant.min(row.constant);
            }
            None => {
                bucket.push(out.len());
                out.push(row);
                owner.push(group(i));
            }
        }
    }
    stats.rows_out = out.len();
    Ok(GroupedRows {
        rows: out,
        stats,
        groups: owner,
    })
}
