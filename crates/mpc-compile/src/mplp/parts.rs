//! Parallel exploration: the domain of a large mpLP cut into a fixed grid of parts,
//! each explored on its own thread, and the parts merged back into one solution.
//!
//! The grid depends on the problem only (never on the thread count), so the solution
//! is the same on every machine.

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::form::InternalForm;
use super::region::domain_polygon;
use super::{CriticalRegion, MplpStats};
use crate::geometry::HPolytope;

/// Default of [`MplpOptions::parallel_min_rows`](super::MplpOptions::parallel_min_rows):
/// mpLPs with at least this many rows are explored in parts, in parallel. Below it one
/// part: splitting adds regions where a critical region crosses a part boundary under
/// degeneracy (measured: 55 → 75 regions on besselmann_lpv, +0.1 % on the 13 600-region
/// UR5 table), which small tables should not pay for.
pub(crate) const PARALLEL_MIN_ROWS: usize = 5_000;
/// Boxes per axis of the fixed domain decomposition (2-D: 4 × 4 parts).
pub(crate) const PARTS_PER_AXIS: usize = 4;
/// At most this many parts in all (higher dimensions split fewer axes).
const MAX_PARTS: usize = 16;

/// Progress shared by the parts: regions found in all, pieces pending per part, and the
/// region budget of the exploration when it has one.
pub(super) struct Progress<'a> {
    pub found: AtomicUsize,
    pub pending: Vec<AtomicUsize>,
    pub report: &'a (dyn Fn(usize, usize) + Sync),
    pub budget: Option<RegionBudget>,
}

impl Progress<'_> {
    /// Part `part` found a region and has `pending` pieces left.
    pub(crate) fn region_found(&self, part: usize, pending: usize) {
        let found = self.found.fetch_add(1, Ordering::Relaxed) + 1;
        self.pending[part].store(pending, Ordering::Relaxed);
        let pending = self.pending.iter().map(|p| p.load(Ordering::Relaxed)).sum();
        (self.report)(found, pending);
    }

    /// A region of the sorted basis `key` was found: false once the distinct bases found
    /// by all parts exceed the budget (always true without one).
    pub(super) fn within_budget_with(&self, key: &[usize]) -> bool {
        self.budget.as_ref().is_none_or(|b| b.add(key))
    }

    /// False once the budget was exceeded by any part (always true without one).
    pub(super) fn within_budget(&self) -> bool {
        self.budget.as_ref().is_none_or(|b| !b.exceeded())
    }
}

/// The most regions an exploration may find: the distinct sorted optimal bases found by all
/// parts together, which are the regions of the merged solution ([`merge_parts`] makes one
/// region per distinct basis). Once they exceed `limit` every part stops.
///
/// Whether the budget is exceeded does not depend on the threads: each part's exploration
/// is a deterministic sequence that stops only at its own end or when the budget is
/// exceeded, so the budget is exceeded exactly when the bases of the parts' complete
/// explorations together exceed it.
pub(super) struct RegionBudget {
    limit: usize,
    bases: Mutex<HashSet<Vec<usize>>>,
    over: AtomicBool,
}

impl RegionBudget {
    /// At most `limit` regions.
    pub(super) fn new(limit: usize) -> Self {
        Self {
            limit,
            bases: Mutex::new(HashSet::new()),
            over: AtomicBool::new(false),
        }
    }

    /// Record the sorted basis `key`; false once more than `limit` distinct ones are known.
    fn add(&self, key: &[usize]) -> bool {
        // (A poisoned lock only means another part panicked; the set is still valid.)
        let mut bases = self.bases.lock().unwrap_or_else(|e| e.into_inner());
        if !bases.contains(key) {
            bases.insert(key.to_vec());
        }
        if bases.len() > self.limit {
            self.over.store(true, Ordering::Relaxed);
        }
        !self.exceeded()
    }

    /// Whether more than `limit` distinct bases were found.
    pub(super) fn exceeded(&self) -> bool {
        self.over.load(Ordering::Relaxed)
    }

    /// The limit.
    pub(super) fn limit(&self) -> usize {
        self.limit
    }
}

/// The regions one part of the domain contributed, with its cuts and statistics.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Partial {
    /// Critical regions found in the part, in the order found.
    pub regions: Vec<CriticalRegion>,
    /// Feasibility cuts found in the part.
    pub cuts: HPolytope,
    /// Statistics of the part's exploration (wall time not set).
    pub stats: MplpStats,
}

/// What the exploration of one grid cell under the first bounding box gave: a cell
/// explored as a unit of work of its own (`mpc-compile run-part`, docs/cluster.md).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) enum CellOutcome {
    /// The cell's partial.
    Explored(Partial),
    /// The box bound at an optimum: the whole mpLP is explored again under a larger one.
    BoxTooSmall,
    /// The mpLP has fewer parts than this cell's index (it is not split): nothing to do.
    Outside,
}

/// Cells of the grid of an mpLP with `nx` parameters when it is split (see
/// [`split_domain`]): the number of units of work a split first stage has per piece.
pub(crate) fn grid_cells(nx: usize) -> usize {
    PARTS_PER_AXIS.pow(grid_axes(nx) as u32)
}

/// Leading axes the grid splits: as many as [`MAX_PARTS`] allows.
fn grid_axes(nx: usize) -> usize {
    let mut axes = 0;
    while axes < nx && PARTS_PER_AXIS.pow(axes as u32 + 1) <= MAX_PARTS {
        axes += 1;
    }
    axes
}

/// The domain cut by a grid over its bounding box: [`PARTS_PER_AXIS`] boxes along
/// as many leading axes as [`MAX_PARTS`] allows, in row-major grid order.
pub(super) fn split_domain(domain: &HPolytope, lo: &[f64], hi: &[f64]) -> Vec<HPolytope> {
    let nx = lo.len();
    let axes = grid_axes(nx);
    let count = grid_cells(nx);
    (0..count)
        .map(|mut cell| {
            let mut part = domain.clone();
            for k in 0..axes {
                let i = cell % PARTS_PER_AXIS;
                cell /= PARTS_PER_AXIS;
                let step = (hi[k] - lo[k]) / PARTS_PER_AXIS as f64;
                let mut row = vec![0.0; nx];
                if i + 1 < PARTS_PER_AXIS {
                    row[k] = 1.0;
                    part.a.push(row.clone());
                    part.b.push(lo[k] + step * (i + 1) as f64);
                }
                if i > 0 {
                    row[k] = -1.0;
                    part.a.push(row);
                    part.b.push(-(lo[k] + step * i as f64));
                }
            }
            part
        })
        .collect()
}

/// Concatenate the parts' regions in part order. A basis found in several parts
/// gives one region, recomputed over the whole domain (its critical region is
/// convex; each part only saw its share of it).
pub(super) fn merge_parts(
    form: &InternalForm,
    partials: Vec<Partial>,
    domain: &HPolytope,
    lo: &[f64],
    hi: &[f64],
    min_r: f64,
) -> Vec<CriticalRegion> {
    let mut count: HashMap<Vec<usize>, usize> = HashMap::new();
    let key = |r: &CriticalRegion| {
        let mut k = r.basis.clone();
        k.sort_unstable();
        k
    };
    for p in &partials {
        for r in &p.regions {
            *count.entry(key(r)).or_default() += 1;
        }
    }
    let domain_box = (lo.to_vec(), hi.to_vec());
    let polygon = domain_polygon(domain, lo, hi);
    let mut seen: HashSet<Vec<usize>> = HashSet::new();
    let mut out = Vec::new();
    for p in partials {
        for r in p.regions {
            let k = key(&r);
            if !seen.insert(k.clone()) {
                continue;
            }
            if count[&k] == 1 {
                out.push(r);
                continue;
            }
            let centre = r.polytope().chebyshev_ball().map(|(c, _)| c);
            let whole = centre.and_then(|c| {
                form.region(&r.basis, &c, domain, &domain_box, polygon.as_ref())
                    .filter(
                        |w| matches!(w.polytope().chebyshev_ball(), Some((_, rad)) if rad >= min_r),
                    )
            });
            out.push(whole.unwrap_or(r));
        }
    }
    out
}
