//! Complement-based exploration of the parameter set (see the module docs): the
//! public entry points, the preparation shared with the value-function exploration,
//! and the loop that splits a part of the domain into pieces until every piece is
//! covered by a critical region or cut away as infeasible.

use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::form::InternalForm;
use super::found::FoundRegions;
use super::parts::{merge_parts, split_domain, CellOutcome, Partial, Progress, RegionBudget};
use super::region::domain_polygon;
use super::screening::RowScreening;
use super::{CriticalRegion, Mplp, MplpError, MplpOptions, MplpSolution, MplpStats};
use crate::dense::dot;
use crate::geometry::{EdgeSource, HPolytope, Polygon};
use crate::lp::simplex::{grown_box, SimplexOptions, SimplexOutcome, MAX_BOX_GROWTHS};
use crate::tolerances::{
    MPLP_BOX_WIDENING, MPLP_CUT_VIOLATION, MPLP_RETRY_PRIMAL, MPLP_ROW_ZERO, REGION_REDUNDANCY,
    VALUE_PIECE_EQUAL,
};

/// Solve an mpLP completely. Deterministic for given `options.seed`.
pub fn solve(problem: &Mplp, options: &MplpOptions) -> Result<MplpSolution, MplpError> {
    solve_with_progress(problem, options, &|_, _| {})
}

/// [`solve`] with a progress callback `(regions found, pieces still to explore)`,
/// called from the worker threads whenever a region is found.
///
/// An mpLP with at least [`MplpOptions::parallel_min_rows`] rows has its domain cut
/// into a fixed grid of [`PARTS_PER_AXIS`](super::PARTS_PER_AXIS) boxes per axis, each explored on its own
/// (own seed, warm start and region list); the parts are concatenated in grid order
/// and a basis found in several parts becomes one region over the whole domain. The
/// grid does not depend on the number of threads, so the solution does not either.
pub(crate) fn solve_with_progress(
    problem: &Mplp,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<MplpSolution, MplpError> {
    solve_screened(problem, None, options, progress)
}

/// An mpLP ready for exploration: internal form, domain (parameter set with the
/// parameter-only rows), its bounding box, the smallest radius kept, and the parts.
pub(super) struct Prepared {
    pub form: InternalForm,
    pub domain: HPolytope,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub min_r: f64,
    pub parts: Vec<HPolytope>,
}

/// Validate and prepare `problem` under the box `|z_i| <= big` (shared by
/// [`solve_screened`] and the value-function exploration).
pub(super) fn prepare(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    big: f64,
) -> Result<Prepared, MplpError> {
    options.validate()?;
    problem.validate()?;
    if let Some(sc) = screening {
        sc.check_dimensions(problem.g.len(), problem.nz(), problem.nx())?;
    }
    let (form, param_rows) = InternalForm::new(problem, screening, big);

    let mut domain = problem.parameter_set();
    for (a, b) in param_rows {
        domain.a.push(a);
        domain.b.push(b);
    }
    let domain = domain.normalized();
    if problem
        .parameter_set()
        .normalized()
        .bounding_box()
        .is_none()
    {
        return Err(MplpError::BadParameterSet("empty".into()));
    }
    // Rows of G without decision variables are constraints on x alone; if they
    // exclude the whole parameter set, the problem is infeasible everywhere.
    let Some((lo, hi)) = domain.bounding_box() else {
        return Err(MplpError::Infeasible);
    };
    let diameter = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| (h - l) * (h - l))
        .sum::<f64>()
        .sqrt();
    // A set reaching half the geometry box is refused: unbounded if it has a
    // recession direction, otherwise too large for the box `|z_i| <= big` (an optimum
    // there lies outside it, and the box would cut parameters away as infeasible).
    let reach = lo.iter().chain(&hi).fold(0.0f64, |r, v| r.max(v.abs()));
    if reach >= 0.5 * crate::geometry::GEOMETRY_BIG {
        return Err(MplpError::BadParameterSet(
            match domain.recession_direction() {
                Some(d) => format!("unbounded along the direction {d:?}"),
                None => format!(
                    "it reaches |x| = {reach:e}; parameter sets must lie within |x_k| < {:e}",
                    0.5 * crate::geometry::GEOMETRY_BIG
                ),
            },
        ));
    }
    let domain = domain.remove_redundant(REGION_REDUNDANCY);
    let min_r = options.min_radius * diameter.max(1e-300); // guard: a zero diameter

    let parts = if form.m >= options.parallel_min_rows {
        split_domain(&domain, &lo, &hi)
    } else {
        vec![domain.clone()]
    };
    Ok(Prepared {
        form,
        domain,
        lo,
        hi,
        min_r,
        parts,
    })
}

/// [`solve_with_progress`] with rows grouped under generator rows (see
/// [`RowScreening`]): the same solution, found without reading the rows of groups
/// whose generators hold.
pub fn solve_screened(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<MplpSolution, MplpError> {
    solve_screened_cells(
        problem,
        screening,
        options,
        progress,
        Vec::new(),
        &|_, _| {},
    )
}

/// [`solve_screened`] where some grid cells were explored elsewhere: `known[k]` is the
/// outcome of cell `k` under the first box (`options.big`) when known; the other cells
/// are explored here and handed to `explored` as they finish (under that box only, the
/// one a checkpoint of a cell is for). The combination of the cells is the one
/// [`solve_screened`] makes, so the solution is the same bit for bit.
pub(crate) fn solve_screened_cells(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    known: Vec<Option<CellOutcome>>,
    explored: &(dyn Fn(usize, &CellOutcome) + Sync),
) -> Result<MplpSolution, MplpError> {
    let started = Instant::now();
    // The known cells are for the first box only; under a grown box every cell is explored.
    let mut first_box = Some(known);
    under_sufficient_box(problem, screening, options, |prepared| {
        let cells = first_box.take().map(|known| (known, explored));
        explore_all(prepared, options, progress, started, cells, None)
    })
}

/// [`solve_screened`] with a region budget: the same solution when it has at most
/// `max_regions` regions, else [`MplpError::RegionBudget`], returned as soon as the regions
/// found (the distinct optimal bases of all parts, the regions of the merged solution) are
/// more than `max_regions`, so the work is that of about `max_regions` regions. Whether the
/// budget is exceeded does not depend on the thread count. The budget takes precedence over
/// the errors of parts explored at the same time (the outcome is then the same whichever
/// part stops first), including a box too small: an exploration past the budget under one
/// bounding box is not repeated under a larger one.
pub(crate) fn solve_screened_within(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    max_regions: usize,
) -> Result<MplpSolution, MplpError> {
    let started = Instant::now();
    under_sufficient_box(problem, screening, options, |prepared| {
        explore_all(
            prepared,
            options,
            progress,
            started,
            None,
            Some(max_regions),
        )
    })
}

/// Explore grid cell `cell` of `problem` alone under the first box (`options.big`), as
/// [`solve_screened`] explores it: one unit of work of a split mpLP. A cell beyond the
/// mpLP's parts (an mpLP too small to be split has one) is [`CellOutcome::Outside`].
pub(crate) fn explore_cell(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    cell: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<CellOutcome, MplpError> {
    let prepared = prepare(problem, screening, options, options.big)?;
    let Some(part) = prepared.parts.get(cell) else {
        return Ok(CellOutcome::Outside);
    };
    let progress = Progress {
        found: AtomicUsize::new(0),
        pending: prepared.parts.iter().map(|_| AtomicUsize::new(0)).collect(),
        report: progress,
        budget: None,
    };
    let explored = explore(
        &prepared.form,
        part,
        options,
        prepared.min_r,
        part_seed(options, cell),
        &progress,
        cell,
    );
    cell_outcome(explored)
}

/// The seed of the exploration of part `k`.
fn part_seed(options: &MplpOptions, k: usize) -> u64 {
    options.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// A cell's exploration as a checkpointable outcome (errors stay errors).
fn cell_outcome(explored: Result<Partial, Stop>) -> Result<CellOutcome, MplpError> {
    match explored {
        Ok(partial) => Ok(CellOutcome::Explored(partial)),
        Err(Stop::BoxTooSmall) => Ok(CellOutcome::BoxTooSmall),
        Err(Stop::Error(e)) => Err(e),
    }
}

/// Why an exploration under one bounding box stopped early.
pub(super) enum Stop {
    /// An error of the mpLP.
    Error(MplpError),
    /// The box bound at an optimum of an LP without a ray (its optimum lies outside
    /// the box): explore again under a larger one.
    BoxTooSmall,
}

impl From<MplpError> for Stop {
    fn from(e: MplpError) -> Self {
        Stop::Error(e)
    }
}

/// Prepares `problem` under the box `|z_i| <= options.big` and runs `explore_under` on
/// it; again under a larger box ([`grown_box`], scaled by the reach of the rows over
/// the domain) while that stops at a box binding without a ray, at most
/// [`MAX_BOX_GROWTHS`] times. Where the box never binds (every stored table) this is
/// one exploration under `options.big`.
pub(super) fn under_sufficient_box<T>(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    mut explore_under: impl FnMut(Prepared) -> Result<T, Stop>,
) -> Result<T, MplpError> {
    let mut big = options.big;
    for _ in 0..=MAX_BOX_GROWTHS {
        let prepared = prepare(problem, screening, options, big)?;
        let reach = prepared.form.reach(&prepared.lo, &prepared.hi);
        match explore_under(prepared) {
            Ok(done) => return Ok(done),
            Err(Stop::Error(e)) => return Err(e),
            Err(Stop::BoxTooSmall) => big = grown_box(big, reach),
        }
    }
    Err(MplpError::Numerical(format!(
        "the bounding box |z| <= {big:e} still binds at an optimum although the LP has no ray"
    )))
}

/// Outcomes of cells explored elsewhere (by index) and where to hand those explored here.
type Cells<'a> = (
    Vec<Option<CellOutcome>>,
    &'a (dyn Fn(usize, &CellOutcome) + Sync),
);

/// The exploration of every part of a prepared mpLP (the known ones of `cells` taken as
/// given), merged; with `max_regions`, stopped as soon as the parts have found more.
fn explore_all(
    prepared: Prepared,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    started: Instant,
    cells: Option<Cells>,
    max_regions: Option<usize>,
) -> Result<MplpSolution, Stop> {
    let Prepared {
        form,
        domain,
        lo,
        hi,
        min_r,
        parts,
    } = prepared;
    let progress = Progress {
        found: AtomicUsize::new(0),
        pending: parts.iter().map(|_| AtomicUsize::new(0)).collect(),
        report: progress,
        budget: max_regions.map(RegionBudget::new),
    };
    let (mut known, explored_here) = match cells {
        Some((known, explored)) => (known, Some(explored)),
        None => (Vec::new(), None),
    };
    known.resize_with(parts.len(), || None);
    let explore_part = |(k, (part, known)): (usize, (&HPolytope, Option<CellOutcome>))| {
        match known {
            Some(CellOutcome::Explored(partial)) => return Ok(partial),
            Some(CellOutcome::BoxTooSmall) => return Err(Stop::BoxTooSmall),
            // (Outside is never recorded for a cell of the grid: explored here.)
            Some(CellOutcome::Outside) | None => {}
        }
        let explored = explore(
            &form,
            part,
            options,
            min_r,
            part_seed(options, k),
            &progress,
            k,
        );
        match (explored_here, explored) {
            (Some(hand), Ok(partial)) => {
                let outcome = CellOutcome::Explored(partial);
                hand(k, &outcome);
                let CellOutcome::Explored(partial) = outcome else {
                    unreachable!()
                };
                Ok(partial)
            }
            (Some(hand), Err(Stop::BoxTooSmall)) => {
                hand(k, &CellOutcome::BoxTooSmall);
                Err(Stop::BoxTooSmall)
            }
            (_, explored) => explored,
        }
    };
    let explored: Vec<Result<Partial, Stop>> = if parts.len() == 1 {
        vec![explore_part((0, (&parts[0], known.pop().flatten())))]
    } else {
        parts
            .par_iter()
            .zip(known.into_par_iter())
            .enumerate()
            .map(explore_part)
            .collect()
    };

    // An exceeded budget decides before any part's error (see [`RegionBudget`]).
    if let Some(budget) = progress.budget.as_ref().filter(|b| b.exceeded()) {
        return Err(Stop::Error(MplpError::RegionBudget {
            limit: budget.limit(),
        }));
    }
    let mut stats = MplpStats::default();
    let mut cuts = HPolytope::new(Vec::new(), Vec::new());
    let mut partials = Vec::with_capacity(explored.len());
    for result in explored {
        let partial = result?;
        stats.add(&partial.stats);
        cuts.a.extend(partial.cuts.a.iter().cloned());
        cuts.b.extend(partial.cuts.b.iter().copied());
        partials.push(partial);
    }
    let regions = merge_parts(&form, partials, &domain, &lo, &hi, min_r);
    if regions.is_empty() {
        return Err(MplpError::Infeasible.into());
    }
    let feasible_set = domain.intersect(&cuts).remove_redundant(REGION_REDUNDANCY);
    let value_pieces = distinct_pieces(&regions);
    stats.seconds = started.elapsed().as_secs_f64();
    Ok(MplpSolution {
        regions,
        feasible_set,
        value_pieces,
        stats,
    })
}

/// Complement-based exploration of one part of the domain.
fn explore(
    form: &InternalForm,
    part: &HPolytope,
    options: &MplpOptions,
    min_r: f64,
    seed: u64,
    progress: &Progress,
    part_id: usize,
) -> Result<Partial, Stop> {
    let nx = form.nx;
    let mut stats = MplpStats::default();
    let empty = |stats| Partial {
        regions: Vec::new(),
        cuts: HPolytope::new(Vec::new(), Vec::new()),
        stats,
    };
    let part = &part.remove_redundant(REGION_REDUNDANCY);
    let Some((lo, hi)) = part.bounding_box() else {
        return Ok(empty(stats));
    };
    let polygon = domain_polygon(part, &lo, &hi);
    // In two dimensions every piece also carries its polygon (edge sources: the
    // piece's rows), so slivers are dropped and rows pruned without LPs.
    let pieces_2d = PiecePolygons::new(part, &lo, &hi, min_r);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut found = FoundRegions::new(&lo, &hi, min_r);
    let domain_box = (lo, hi);
    let mut cuts = HPolytope::new(Vec::new(), Vec::new());
    let mut warm = form.start_basis();
    let start_polygon = pieces_2d.as_ref().map(|pp| pp.of(part));
    let mut stack = vec![(part.clone(), domain_box.clone(), start_polygon)];
    let prune_at = 2 * (nx + 1) + 10;
    let debug = options.verbose;
    let mut next_debug_report = 5000;
    let tight = SimplexOptions {
        primal_tol: MPLP_RETRY_PRIMAL,
        ..options.simplex
    };

    let over_budget = || {
        Stop::Error(MplpError::RegionBudget {
            limit: progress.budget.as_ref().map_or(0, RegionBudget::limit),
        })
    };
    while let Some((mut piece, piece_box, mut piece_polygon)) = stack.pop() {
        if !progress.within_budget() {
            return Err(over_budget());
        }
        stats.pieces += 1;
        if stats.pieces > options.max_pieces {
            return Err(Stop::from(MplpError::PieceLimit {
                limit: options.max_pieces,
            }));
        }
        if debug && stats.pieces >= next_debug_report {
            next_debug_report += 5000;
            eprintln!(
                "[mplp] part {part_id} pieces {} regions {} stack {} piece rows {} lps {} dropped {}",
                stats.pieces,
                found.regions.len(),
                stack.len(),
                piece.len(),
                stats.lps_solved,
                stats.pieces_dropped
            );
        }
        if let (Some(pp), Some(pg)) = (&pieces_2d, &mut piece_polygon) {
            // 2·area/perimeter bounds the inradius: below min_r the Chebyshev
            // LP would drop the piece too.
            if pg.inradius_bound() < min_r {
                stats.pieces_dropped += 1;
                continue;
            }
            if piece.len() > pg.vertices().len() {
                piece = pp.facets(&piece, pg);
                *pg = pp.of(&piece);
            }
        } else if piece.len() > prune_at {
            piece = piece.remove_redundant(REGION_REDUNDANCY);
        }
        let Some((centre, radius)) = piece.chebyshev_ball() else {
            stats.pieces_dropped += 1;
            continue;
        };
        if radius < min_r {
            stats.pieces_dropped += 1;
            continue;
        }
        let mut rid = None;
        let mut cut = None;
        let mut cut_reused = false;
        // A few generic points; normally the first one succeeds.
        for attempt in 0..8 {
            let x0 = generic_point(&centre, radius, attempt, &mut rng);
            if let Some(i) = found.containing(&x0) {
                rid = Some(i);
                break;
            }
            // A feasibility cut found earlier that x0 violates excludes x0 as well
            // as the LP's would: outside the feasible set the pieces would
            // otherwise cost one LP per cut they need.
            if let Some(k) = most_violated(&cuts, &x0) {
                stats.cuts_reused += 1;
                cut = Some((cuts.a[k].clone(), cuts.b[k]));
                cut_reused = true;
                break;
            }
            // First the normal tolerance; if the basis found does not cover a
            // full-dimensional part of the piece (the simplex tolerance in z-space
            // can be a visible distance in x-space when a region row is nearly
            // flat in x), once more with a much tighter primal tolerance.
            for settings in [options.simplex, tight] {
                stats.lps_solved += 1;
                match form.solve_at(&x0, &warm, &settings) {
                    SimplexOutcome::Optimal(opt) => {
                        stats.pivots += opt.pivots;
                        if form.box_binding(&opt.basis, &opt.lambda) {
                            return Err(form.binding_box(x0, &options.simplex));
                        }
                        warm = opt.basis.clone();
                        let mut key = opt.basis.clone();
                        key.sort_unstable();
                        let candidate = match found.by_basis.get(&key) {
                            Some(&i) => Some(i),
                            None => form
                                .region_and_box(
                                    &opt.basis,
                                    &x0,
                                    part,
                                    &domain_box,
                                    polygon.as_ref(),
                                )
                                .and_then(|(region, region_box)| {
                                    let basis = progress.budget.is_some().then(|| key.clone());
                                    let id = found.add(key, region, region_box, &domain_box)?;
                                    progress.region_found(part_id, stack.len());
                                    Some((id, basis))
                                })
                                .map(|(id, basis)| match basis {
                                    Some(b) if !progress.within_budget_with(&b) => {
                                        Err(over_budget())
                                    }
                                    _ => Ok(id),
                                })
                                .transpose()?,
                        };
                        let Some(i) = candidate else { continue };
                        if covers_part_of(&found.polys[i], &piece, &x0, min_r) {
                            rid = Some(i);
                            break;
                        }
                    }
                    SimplexOutcome::Infeasible { ray } => {
                        cut = Some(form.farkas_cut(&ray));
                        break;
                    }
                    SimplexOutcome::BadStart => {
                        warm = form.start_basis();
                    }
                    SimplexOutcome::Failed(msg) => {
                        return Err(Stop::from(MplpError::Numerical(msg)))
                    }
                }
            }
            if rid.is_some() || cut.is_some() {
                break;
            }
        }
        if let Some((a, b)) = cut {
            let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= MPLP_ROW_ZERO {
                // Infeasible for every x: nothing of this piece survives.
                stats.feasibility_cuts += 1;
                stats.pieces_dropped += 1;
                continue;
            }
            let a: Vec<f64> = a.iter().map(|v| v / norm).collect();
            let b = b / norm;
            if !cut_reused {
                stats.feasibility_cuts += 1;
                cuts.a.push(a.clone());
                cuts.b.push(b);
            }
            let mut cut_box = piece_box;
            let mut nonempty = tighten_box(&mut cut_box, &a, b);
            if let Some(pg) = &mut piece_polygon {
                pg.clip([a[0], a[1]], b, EdgeSource::Row(piece.len()));
                nonempty &= !pg.is_empty();
            }
            piece.a.push(a);
            piece.b.push(b);
            if nonempty {
                stack.push((piece, cut_box, piece_polygon));
            } else {
                stats.pieces += 1;
                stats.pieces_dropped += 1;
            }
            continue;
        }
        let Some(rid) = rid else {
            // Numerically unresolvable sliver: every optimal basis found covers it
            // only within the simplex tolerance. Dropped and reported.
            stats.pieces_unresolved += 1;
            stats.max_unresolved_radius = stats.max_unresolved_radius.max(radius);
            continue;
        };
        // Split the rest of the piece along the region's facets. An outside piece
        // whose bounding box (propagated through the rows added on the way) holds
        // less than 2·min_r beyond the facet has no inscribed ball of radius min_r:
        // it is a sliver the loop would drop, and it is counted as dropped without
        // its LPs. (Most facets of a region lie far from the piece; in 3-D about
        // 85 % of the split pieces are empty or thin, but the box catches only a
        // tenth of them: the rest cost a Chebyshev LP.)
        let reg = &found.polys[rid];
        let mut acc = piece;
        let mut acc_box = piece_box;
        let mut acc_polygon = piece_polygon;
        for (a, &b) in reg.a.iter().zip(&reg.b) {
            let neg: Vec<f64> = a.iter().map(|v| -v).collect();
            let mut outside_box = acc_box.clone();
            let mut keep =
                box_max(&acc_box, a) > b + 2.0 * min_r && tighten_box(&mut outside_box, &neg, -b);
            let mut outside_polygon = None;
            if let (true, Some(pg)) = (keep, &acc_polygon) {
                let mut outside = pg.clone();
                outside.clip([neg[0], neg[1]], -b, EdgeSource::Row(acc.len()));
                keep = outside.inradius_bound() >= min_r;
                outside_polygon = Some(outside);
            }
            if keep {
                let mut outside = acc.clone();
                outside.a.push(neg);
                outside.b.push(-b);
                stack.push((outside, outside_box, outside_polygon));
            } else {
                stats.pieces += 1;
                stats.pieces_dropped += 1;
            }
            if let Some(pg) = &mut acc_polygon {
                pg.clip([a[0], a[1]], b, EdgeSource::Row(acc.len()));
            }
            acc.a.push(a.clone());
            acc.b.push(b);
            // (False only under round-off: acc contains the region's part of the
            // piece. The box is then left as it was, still an outer bound.)
            let _ = tighten_box(&mut acc_box, a, b);
        }
    }

    Ok(Partial {
        regions: found.regions,
        cuts,
        stats,
    })
}

/// Polygons of the pieces of a two-dimensional exploration.
struct PiecePolygons {
    enclosure: f64,
    tol: f64,
}

impl PiecePolygons {
    /// None unless the parameter is two-dimensional.
    fn new(part: &HPolytope, lo: &[f64], hi: &[f64], min_r: f64) -> Option<Self> {
        (part.dim() == 2).then(|| Self {
            enclosure: 2.0 * lo.iter().chain(hi).fold(1.0f64, |r, v| r.max(v.abs())),
            // Below min_r, so that the clipping never drops a piece the inscribed
            // ball test would keep.
            tol: REGION_REDUNDANCY.min(0.1 * min_r),
        })
    }

    /// The polygon of `piece`; edge sources name its rows (`Domain(k)`: row k).
    fn of(&self, piece: &HPolytope) -> Polygon {
        Polygon::from_polytope(piece, self.enclosure, self.tol)
    }

    /// The rows of `piece` that are edges of its polygon `pg`.
    fn facets(&self, piece: &HPolytope, pg: &Polygon) -> HPolytope {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for source in pg.facets() {
            if let EdgeSource::Row(k) | EdgeSource::Domain(k) = source {
                a.push(piece.a[k].clone());
                b.push(piece.b[k]);
            }
        }
        HPolytope::new(a, b)
    }
}

/// The cut (normalised rows) most violated at `x`, if any is violated beyond round-off.
fn most_violated(cuts: &HPolytope, x: &[f64]) -> Option<usize> {
    let mut best = None;
    let mut worst = MPLP_CUT_VIOLATION;
    for (k, (a, &b)) in cuts.a.iter().zip(&cuts.b).enumerate() {
        let violation = dot(a, x) - b;
        if violation > worst {
            worst = violation;
            best = Some(k);
        }
    }
    best
}

/// `max a'x` over the box.
fn box_max((lo, hi): &(Vec<f64>, Vec<f64>), a: &[f64]) -> f64 {
    a.iter()
        .zip(lo.iter().zip(hi))
        .map(|(&ak, (&l, &h))| if ak > 0.0 { ak * h } else { ak * l })
        .sum()
}

/// Shrink the box to the part where `a'x <= b` can hold (interval propagation,
/// widened by a relative [`MPLP_BOX_WIDENING`] so that round-off never cuts a point of the
/// piece).
/// False if no point of the box satisfies the row.
fn tighten_box(bx: &mut (Vec<f64>, Vec<f64>), a: &[f64], b: f64) -> bool {
    let mins: Vec<f64> = a
        .iter()
        .zip(bx.0.iter().zip(&bx.1))
        .map(|(&ak, (&l, &h))| if ak > 0.0 { ak * l } else { ak * h })
        .collect();
    let total: f64 = mins.iter().sum();
    let scale = 1.0 + b.abs() + mins.iter().map(|v| v.abs()).sum::<f64>();
    if total > b + MPLP_BOX_WIDENING * scale {
        return false;
    }
    for (k, &ak) in a.iter().enumerate() {
        if ak.abs() <= MPLP_ROW_ZERO {
            continue;
        }
        let bound = (b - (total - mins[k]) + MPLP_BOX_WIDENING * scale) / ak;
        if ak > 0.0 {
            bx.1[k] = bx.1[k].min(bound);
        } else {
            bx.0[k] = bx.0[k].max(bound);
        }
    }
    true
}

/// Whether region `r` covers a full-dimensional part of `piece` (so that
/// splitting the piece by it makes progress).
pub(super) fn covers_part_of(r: &HPolytope, piece: &HPolytope, x0: &[f64], min_r: f64) -> bool {
    if r.max_violation(x0) < -min_r {
        return true;
    }
    matches!(piece.intersect(r).chebyshev_ball(), Some((_, rad)) if rad >= min_r)
}

/// The Chebyshev centre moved by a quarter radius in a seeded random direction
/// (growing with the attempt), so that it lies on no region facet by accident.
pub(super) fn generic_point(
    centre: &[f64],
    radius: f64,
    attempt: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let dir: Vec<f64> = (0..centre.len())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300); // guard: zero draw
    let step = radius * (0.25 + 0.08 * attempt as f64);
    centre
        .iter()
        .zip(&dir)
        .map(|(c, d)| c + step * d / norm)
        .collect()
}

/// Distinct affine value pieces (relative tolerance [`VALUE_PIECE_EQUAL`]).
fn distinct_pieces(regions: &[CriticalRegion]) -> Vec<(Vec<f64>, f64)> {
    let mut out: Vec<(Vec<f64>, f64)> = Vec::new();
    for r in regions {
        let scale = 1.0 + r.value_b.abs() + r.value_a.iter().map(|v| v.abs()).sum::<f64>();
        let dup = out.iter().any(|(a, b)| {
            (b - r.value_b).abs() <= VALUE_PIECE_EQUAL * scale
                && a.iter()
                    .zip(&r.value_a)
                    .all(|(p, q)| (p - q).abs() <= VALUE_PIECE_EQUAL * scale)
        });
        if !dup {
            out.push((r.value_a.clone(), r.value_b));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `min z s.t. z >= a'x` for every row `a` of `rows`, over the box `[−1, 1]^nx`.
    fn max_of_forms(rows: &[Vec<f64>]) -> Mplp {
        let nx = rows[0].len();
        let mut a_th = Vec::new();
        for k in 0..nx {
            for sign in [1.0, -1.0] {
                let mut row = vec![0.0; nx];
                row[k] = sign;
                a_th.push(row);
            }
        }
        Mplp {
            c: vec![1.0],
            d: vec![],
            g: vec![vec![-1.0]; rows.len()],
            w: vec![0.0; rows.len()],
            s: rows
                .iter()
                .map(|a| a.iter().map(|v| -v).collect())
                .collect(),
            aeq: vec![],
            beq: vec![],
            seq: vec![],
            b_th: vec![1.0; 2 * nx],
            a_th,
        }
    }

    /// Every region's law is the value `max_k a_k'x` on sample points of the region.
    fn check_max(sol: &MplpSolution, rows: &[Vec<f64>], points: &[Vec<f64>]) {
        for x in points {
            let want = rows.iter().map(|a| dot(a, x)).fold(f64::MIN, f64::max);
            let r = &sol.regions[sol.locate(x, 1e-9).expect("x is feasible")];
            assert!((r.value(x) - want).abs() < 1e-12, "{x:?}");
            assert!((r.optimiser(x)[0] - want).abs() < 1e-12, "{x:?}");
        }
    }

    #[test]
    fn one_parameter_absolute_value_has_two_regions() {
        let rows = vec![vec![1.0], vec![-1.0]];
        let sol = solve(&max_of_forms(&rows), &MplpOptions::default()).unwrap();
        assert_eq!(sol.regions.len(), 2);
        assert_eq!(sol.value_pieces.len(), 2);
        let points: Vec<Vec<f64>> = [-1.0, -0.4, 0.1, 0.9].iter().map(|&x| vec![x]).collect();
        check_max(&sol, &rows, &points);
    }

    #[test]
    fn two_parameter_one_norm_has_four_regions() {
        // |x1| + |x2| = max over the four sign patterns: one region per quadrant.
        let rows = vec![
            vec![1.0, 1.0],
            vec![1.0, -1.0],
            vec![-1.0, 1.0],
            vec![-1.0, -1.0],
        ];
        let sol = solve(&max_of_forms(&rows), &MplpOptions::default()).unwrap();
        assert_eq!(sol.regions.len(), 4);
        let points = vec![
            vec![0.5, 0.25],
            vec![-0.75, 0.5],
            vec![-0.1, -0.9],
            vec![0.3, -0.6],
        ];
        check_max(&sol, &rows, &points);
        // The same split into parts (the parallel path) gives the same regions.
        let split = MplpOptions {
            parallel_min_rows: 0,
            ..MplpOptions::default()
        };
        assert_eq!(
            solve(&max_of_forms(&rows), &split).unwrap().regions.len(),
            4
        );
    }

    #[test]
    fn cells_explored_one_by_one_combine_to_the_same_solution() {
        let rows = vec![
            vec![1.0, 0.3],
            vec![-0.7, 1.0],
            vec![-1.0, -0.2],
            vec![0.4, -1.0],
        ];
        let problem = max_of_forms(&rows);
        let split = MplpOptions {
            parallel_min_rows: 0,
            ..MplpOptions::default()
        };
        let whole = solve(&problem, &split).unwrap();
        let cells = super::super::grid_cells(2);
        assert_eq!(cells, 16);
        let known: Vec<Option<CellOutcome>> = (0..cells)
            .map(|k| Some(explore_cell(&problem, None, &split, k, &|_, _| {}).unwrap()))
            .collect();
        assert!(known
            .iter()
            .all(|c| matches!(c, Some(CellOutcome::Explored(_)))));
        let explored_here = std::sync::atomic::AtomicUsize::new(0);
        let count = |_: usize, _: &CellOutcome| {
            explored_here.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        };
        let combined =
            solve_screened_cells(&problem, None, &split, &|_, _| {}, known, &count).unwrap();
        assert_eq!(explored_here.into_inner(), 0);
        let bits = |s: &MplpSolution| -> Vec<u64> {
            s.regions
                .iter()
                .flat_map(|r| r.value_a.iter().chain([&r.value_b]).copied())
                .chain(s.feasible_set.a.iter().flatten().copied())
                .chain(s.feasible_set.b.iter().copied())
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(combined.regions.len(), whole.regions.len());
        assert_eq!(bits(&combined), bits(&whole));
        // Unsplit, the mpLP is all in cell 0; the other cells are outside its grid.
        let one = explore_cell(&problem, None, &MplpOptions::default(), 1, &|_, _| {});
        assert!(matches!(one, Ok(CellOutcome::Outside)));
    }

    #[test]
    fn a_region_budget_gives_the_solution_within_it_and_stops_past_it() {
        // max of 12 forms around the circle: 12 regions, split into the 4 × 4 grid of parts
        // or not (a basis found in several parts is one region when merged, and counts once).
        let rows: Vec<Vec<f64>> = (0..12)
            .map(|k| {
                let t = 0.5 + k as f64 * std::f64::consts::TAU / 12.0;
                vec![t.cos(), t.sin()]
            })
            .collect();
        let problem = max_of_forms(&rows);
        let split = MplpOptions {
            parallel_min_rows: 0,
            ..MplpOptions::default()
        };
        let values = |s: &MplpSolution| -> Vec<u64> {
            s.regions
                .iter()
                .flat_map(|r| r.a.iter().flatten().chain(&r.b).chain(&r.value_a))
                .map(|v| v.to_bits())
                .collect()
        };
        for options in [MplpOptions::default(), split] {
            let whole = solve(&problem, &options).unwrap();
            let n = whole.regions.len();
            assert_eq!(n, 12);
            for limit in [n, n + 5] {
                let within =
                    solve_screened_within(&problem, None, &options, &|_, _| {}, limit).unwrap();
                assert_eq!(values(&within), values(&whole));
            }
            for limit in [1, n / 2, n - 1] {
                match solve_screened_within(&problem, None, &options, &|_, _| {}, limit) {
                    Err(MplpError::RegionBudget { limit: l }) => assert_eq!(l, limit),
                    other => panic!("limit {limit}: {:?}", other.map(|s| s.regions.len())),
                }
            }
            // The same outcome on one thread.
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let capped = one.install(|| {
                solve_screened_within(&problem, None, &options, &|_, _| {}, n - 1).is_err()
            });
            assert!(capped);
        }
    }

    #[test]
    fn three_parameter_maximum_has_three_regions() {
        let rows = vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ];
        let sol = solve(&max_of_forms(&rows), &MplpOptions::default()).unwrap();
        assert_eq!(sol.regions.len(), 3);
        let points = vec![
            vec![0.5, 0.1, -0.2],
            vec![-0.5, 0.2, 0.1],
            vec![0.0, -0.3, 0.6],
        ];
        check_max(&sol, &rows, &points);
    }

    #[test]
    fn infeasible_parameters_are_cut_away() {
        // z >= x and z <= 0.5: feasible for x <= 0.5 only.
        let mut p = max_of_forms(&[vec![1.0]]);
        p.g.push(vec![1.0]);
        p.w.push(0.5);
        p.s.push(vec![0.0]);
        let sol = solve(&p, &MplpOptions::default()).unwrap();
        assert_eq!(sol.regions.len(), 1);
        assert!(sol.feasible_set.contains(&[0.5], 1e-9));
        assert!(!sol.feasible_set.contains(&[0.6], 1e-9));
        assert!(sol.stats.feasibility_cuts >= 1);
    }

    #[test]
    fn box_helpers() {
        let bx = (vec![-1.0, 0.0], vec![1.0, 2.0]);
        assert_eq!(box_max(&bx, &[1.0, -1.0]), 1.0);
        // x1 + x2 <= 0.5 leaves x1 <= 0.5, x2 <= 1.5 (widened by round-off only).
        let mut t = bx.clone();
        assert!(tighten_box(&mut t, &[1.0, 1.0], 0.5));
        assert!((t.1[0] - 0.5).abs() < 1e-8 && (t.1[1] - 1.5).abs() < 1e-8);
        assert_eq!(t.0, bx.0);
        // x1 + x2 <= −2 misses the box.
        assert!(!tighten_box(&mut bx.clone(), &[1.0, 1.0], -2.0));
        let cuts = HPolytope::new(vec![vec![1.0, 0.0], vec![0.0, 1.0]], vec![0.0, 0.0]);
        assert_eq!(most_violated(&cuts, &[0.5, 2.0]), Some(1));
        assert_eq!(most_violated(&cuts, &[-0.5, -2.0]), None);
    }
}
