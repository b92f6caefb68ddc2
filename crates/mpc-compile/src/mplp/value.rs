//! The value function and feasible set of an mpLP, without its partition.
//!
//! The intermediate stages of the dynamic program hand the next stage only
//! `J_j = max of affine pieces` and `X_j`; their critical regions are not needed.
//! Under dual degeneracy (the ∞-norm stage LPs with d = 1 have plenty) one value
//! piece owns many critical regions — 10 to 25 per piece on lpv6 — and exploring
//! them all was most of the compile time. Here the parameter set is explored in
//! *value cells* instead:
//!
//! * an LP at a point x0 gives an optimal basis; its value `p(x) = a'x + b` is a lower
//!   bound of J at every parameter (the basis's multipliers are dual feasible
//!   everywhere), and exact at x0;
//! * the cell of p is `C = {x in the part, within the feasibility cuts so far :
//!   p(x) >= q(x) for every piece q found so far}`; at every vertex v of C (moved by
//!   the smallest kept radius towards the centre) the LP is solved: an infeasible v
//!   gives a Farkas cut of X, a value J(v) > p(v) gives a new piece q (dual at v)
//!   with q(v) > p(v); both shrink C, and C is recomputed;
//! * when every vertex passes, J = p on C: J >= p everywhere, and J is convex, so
//!   `J <= p` at the vertices gives `J <= p` on their hull. C is stored and the rest
//!   of the unexplored piece is split along C's facets (complement splitting, as for
//!   critical regions), so the cells cover the feasible set without holes.
//!
//! The pieces returned are those that own a cell; J is their maximum on X.

use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::explore::{covers_part_of, generic_point, prepare, InternalForm, Prepared};
use super::explore::{REDUNDANCY_TOL, ZERO_ROW};
use super::found::RegionIndex;
use super::parts::Progress;
use super::screening::RowScreening;
use super::{Mplp, MplpError, MplpOptions, MplpStats};
use crate::dense::dot;
use crate::geometry::{HPolytope, Polygon};
use crate::lp::simplex::SimplexOutcome;

/// The value function of an mpLP as the max of affine pieces on its feasible set.
#[derive(Clone, Debug)]
pub struct ValueFunction {
    /// Affine pieces `(a, b)`, value `a'x + b`; J is their maximum on the feasible set.
    pub pieces: Vec<(Vec<f64>, f64)>,
    /// Feasible parameter set (H-form, no redundant rows).
    pub feasible_set: HPolytope,
    /// Value cells explored (one or more per piece; the analogue of regions).
    pub cells: usize,
    /// The Chebyshev centre of the feasible set and an optimiser there (for
    /// diagnostics), if the LP solves there.
    pub centre_optimiser: Option<(Vec<f64>, Vec<f64>)>,
    /// Counters (`lps_solved` includes the vertex checks).
    pub stats: MplpStats,
}

/// Relative tolerance of "J(v) exceeds p(v)" and of equal pieces.
const VALUE_TOL: f64 = 1e-9;
/// Safety net on the refinements of one cell.
const MAX_CELL_ROUNDS: usize = 10_000;

/// Explore the value function of `problem` (see the module docs). Deterministic;
/// parts as in [`super::solve_screened`], independent of the thread count.
pub fn solve_value_function(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ValueFunction, MplpError> {
    let started = Instant::now();
    let Prepared {
        form,
        domain,
        min_r,
        parts,
        ..
    } = prepare(problem, screening, options)?;
    let progress = Progress {
        found: AtomicUsize::new(0),
        pending: parts.iter().map(|_| AtomicUsize::new(0)).collect(),
        report: progress,
    };
    let explore_part = |(k, part): (usize, &HPolytope)| {
        let seed = options.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let mut explorer = CellExplorer::new(&form, options, min_r, &progress, k);
        explorer.run(part, seed)?;
        Ok(explorer)
    };
    let explored: Vec<Result<CellExplorer, MplpError>> = if parts.len() == 1 {
        vec![explore_part((0, &parts[0]))]
    } else {
        parts.par_iter().enumerate().map(explore_part).collect()
    };
    let mut stats = MplpStats::default();
    let mut cuts = HPolytope::new(Vec::new(), Vec::new());
    let mut pieces: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut cells = 0;
    for result in explored {
        let part = result?;
        stats.add(&part.stats);
        cells += part.cells.len();
        cuts.a.extend(part.cuts.a.iter().cloned());
        cuts.b.extend(part.cuts.b.iter().copied());
        for &(pi, _) in &part.cells {
            let (a, b) = &part.known[pi];
            if find_piece(&pieces, a, *b).is_none() {
                pieces.push((a.clone(), *b));
            }
        }
    }
    if cells == 0 {
        return Err(MplpError::Infeasible);
    }
    let feasible_set = domain.intersect(&cuts).remove_redundant(REDUNDANCY_TOL);
    let centre_optimiser = feasible_set.chebyshev_ball().and_then(|(c, _)| {
        match form.solve_at(&c, &form.start_basis(), &options.simplex) {
            SimplexOutcome::Optimal(opt) => Some((c, opt.y)),
            _ => None,
        }
    });
    stats.seconds = started.elapsed().as_secs_f64();
    Ok(ValueFunction {
        pieces,
        feasible_set,
        cells,
        centre_optimiser,
        stats,
    })
}

/// Index of a piece equal to `(a, b)` within [`VALUE_TOL`].
fn find_piece(pieces: &[(Vec<f64>, f64)], a: &[f64], b: f64) -> Option<usize> {
    let scale = 1.0 + b.abs() + a.iter().map(|v| v.abs()).sum::<f64>();
    pieces.iter().position(|(pa, pb)| {
        (pb - b).abs() <= VALUE_TOL * scale
            && pa
                .iter()
                .zip(a)
                .all(|(p, q)| (p - q).abs() <= VALUE_TOL * scale)
    })
}

/// The exploration of one part of the domain.
struct CellExplorer<'a> {
    form: &'a InternalForm,
    options: &'a MplpOptions,
    min_r: f64,
    progress: &'a Progress<'a>,
    part_id: usize,
    /// Lower-bound pieces found (dual feasible bases), in discovery order.
    known: Vec<(Vec<f64>, f64)>,
    /// Confirmed cells: (piece index, polytope with normalised rows).
    cells: Vec<(usize, HPolytope)>,
    index: Option<RegionIndex>,
    /// Feasibility cuts found (normalised).
    cuts: HPolytope,
    warm: Vec<usize>,
    stats: MplpStats,
}

/// Result of the LP at one point.
enum PointLp {
    /// Value J(x) and the value piece of the optimal basis.
    Optimal(f64, (Vec<f64>, f64)),
    /// A normalised cut `a x <= b` of the feasible set violated at the point, or
    /// `None` if the LP is infeasible for every parameter.
    Infeasible(Option<(Vec<f64>, f64)>),
}

impl<'a> CellExplorer<'a> {
    fn new(
        form: &'a InternalForm,
        options: &'a MplpOptions,
        min_r: f64,
        progress: &'a Progress<'a>,
        part_id: usize,
    ) -> Self {
        Self {
            form,
            options,
            min_r,
            progress,
            part_id,
            known: Vec::new(),
            cells: Vec::new(),
            index: None,
            cuts: HPolytope::new(Vec::new(), Vec::new()),
            warm: form.start_basis(),
            stats: MplpStats::default(),
        }
    }

    /// The LP at `x` (warm-started from the previous basis).
    fn solve_point(&mut self, x: &[f64]) -> Result<PointLp, MplpError> {
        for _ in 0..2 {
            self.stats.lps_solved += 1;
            match self.form.solve_at(x, &self.warm, &self.options.simplex) {
                SimplexOutcome::Optimal(opt) => {
                    self.stats.pivots += opt.pivots;
                    if self.form.box_binding(&opt.basis, &opt.lambda) {
                        return Err(MplpError::Unbounded {
                            x: x.to_vec(),
                            big: self.options.big,
                        });
                    }
                    let Some(piece) = self.form.value_piece(&opt.basis) else {
                        return Err(MplpError::Numerical("singular optimal basis".into()));
                    };
                    self.warm = opt.basis;
                    let value = dot(&piece.0, x) + piece.1;
                    return Ok(PointLp::Optimal(value, piece));
                }
                SimplexOutcome::Infeasible { ray } => {
                    let (a, b) = self.form.farkas_cut(&ray);
                    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
                    if norm <= ZERO_ROW {
                        return Ok(PointLp::Infeasible(None));
                    }
                    self.stats.feasibility_cuts += 1;
                    return Ok(PointLp::Infeasible(Some((
                        a.iter().map(|v| v / norm).collect(),
                        b / norm,
                    ))));
                }
                SimplexOutcome::BadStart => self.warm = self.form.start_basis(),
                SimplexOutcome::Failed(msg) => return Err(MplpError::Numerical(msg)),
            }
        }
        Err(MplpError::Numerical("no dual feasible start basis".into()))
    }

    /// Index of `piece` among the known pieces, adding it if new.
    fn add_piece(&mut self, piece: (Vec<f64>, f64)) -> usize {
        match find_piece(&self.known, &piece.0, piece.1) {
            Some(i) => i,
            None => {
                self.known.push(piece);
                self.known.len() - 1
            }
        }
    }

    /// The confirmed cell of piece `pi` inside `part`, or None if it has no
    /// full-dimensional part left (or the refinement does not settle).
    fn confirm_cell(
        &mut self,
        pi: usize,
        part: &HPolytope,
    ) -> Result<Option<HPolytope>, MplpError> {
        let nx = self.form.nx();
        for _ in 0..MAX_CELL_ROUNDS {
            let cell = self.cell_polytope(pi, part);
            let Some((centre, radius)) = cell.chebyshev_ball() else {
                return Ok(None);
            };
            if radius < self.min_r {
                return Ok(None);
            }
            let vertices = vertices(&cell, nx);
            if vertices.is_empty() {
                return Ok(None);
            }
            let (pa, pb) = self.known[pi].clone();
            let mut changed = false;
            for v in vertices {
                // The vertex moved by min_r towards the centre: strictly inside, so
                // that round-off on the boundary of X gives no spurious cut.
                let dist = v
                    .iter()
                    .zip(&centre)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                let t = if dist > 0.0 {
                    (self.min_r / dist).min(1.0)
                } else {
                    0.0
                };
                let x: Vec<f64> = v
                    .iter()
                    .zip(&centre)
                    .map(|(a, c)| a + t * (c - a))
                    .collect();
                match self.solve_point(&x)? {
                    PointLp::Optimal(value, piece) => {
                        let mine = dot(&pa, &x) + pb;
                        if value > mine + VALUE_TOL * (1.0 + value.abs()) {
                            let before = self.known.len();
                            self.add_piece(piece);
                            // A piece already known would already bound the cell.
                            changed |= self.known.len() > before;
                        }
                    }
                    PointLp::Infeasible(Some((a, b))) => {
                        self.cuts.a.push(a);
                        self.cuts.b.push(b);
                        changed = true;
                    }
                    PointLp::Infeasible(None) => return Ok(None),
                }
            }
            if !changed {
                return Ok(Some(cell));
            }
        }
        Ok(None)
    }

    /// `{x in part, within the cuts : p_pi(x) >= q(x) for every known q}`, without
    /// redundant rows.
    fn cell_polytope(&self, pi: usize, part: &HPolytope) -> HPolytope {
        let (pa, pb) = &self.known[pi];
        let mut cell = part.intersect(&self.cuts);
        for (qi, (qa, qb)) in self.known.iter().enumerate() {
            if qi == pi {
                continue;
            }
            // q(x) <= p(x)  ⇔  (a_q − a_p) x <= b_p − b_q
            let a: Vec<f64> = qa.iter().zip(pa).map(|(q, p)| q - p).collect();
            let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= ZERO_ROW {
                continue; // parallel pieces: the known one is not above p here
            }
            cell.a.push(a.iter().map(|v| v / norm).collect());
            cell.b.push((pb - qb) / norm);
        }
        cell.remove_redundant(REDUNDANCY_TOL)
    }

    /// First confirmed cell containing `x` with margin `min_r`.
    fn cell_containing(&self, x: &[f64]) -> Option<usize> {
        let index = self.index.as_ref()?;
        index
            .candidates(x)
            .iter()
            .map(|&i| i as usize)
            .find(|&i| self.cells[i].1.contains_strictly(x, self.min_r))
    }

    fn store_cell(&mut self, pi: usize, cell: HPolytope, lo: &[f64], hi: &[f64]) -> usize {
        let index = self.index.get_or_insert_with(|| RegionIndex::new(lo, hi));
        let (clo, chi) = cell
            .bounding_box()
            .unwrap_or_else(|| (lo.to_vec(), hi.to_vec()));
        let pad = |v: &[f64], d: f64| -> Vec<f64> { v.iter().map(|x| x + d).collect() };
        let id = self.cells.len();
        index.insert(id as u32, &pad(&clo, -self.min_r), &pad(&chi, self.min_r));
        self.cells.push((pi, cell));
        self.progress.region_found(self.part_id, 0);
        id
    }

    /// Complement-based exploration of `part` in value cells.
    fn run(&mut self, part: &HPolytope, seed: u64) -> Result<(), MplpError> {
        let nx = self.form.nx();
        let part = part.remove_redundant(REDUNDANCY_TOL);
        let Some((lo, hi)) = part.bounding_box() else {
            return Ok(());
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut stack = vec![part.clone()];
        let prune_at = 2 * (nx + 1) + 10;
        let debug = std::env::var_os("MPC_DEBUG_MPLP").is_some();
        while let Some(mut piece) = stack.pop() {
            self.stats.pieces += 1;
            if debug && self.stats.pieces % 5000 == 0 {
                eprintln!(
                    "[value] part {} pieces {} cells {} known pieces {} stack {} lps {} dropped {}",
                    self.part_id,
                    self.stats.pieces,
                    self.cells.len(),
                    self.known.len(),
                    stack.len(),
                    self.stats.lps_solved,
                    self.stats.pieces_dropped
                );
            }
            if self.stats.pieces > self.options.max_pieces {
                return Err(MplpError::Numerical(format!(
                    "exploration exceeded {} pieces",
                    self.options.max_pieces
                )));
            }
            if piece.len() > prune_at {
                piece = piece.remove_redundant(REDUNDANCY_TOL);
            }
            let Some((centre, radius)) = piece.chebyshev_ball() else {
                self.stats.pieces_dropped += 1;
                continue;
            };
            if radius < self.min_r {
                self.stats.pieces_dropped += 1;
                continue;
            }
            let mut found = None;
            let mut cut = None;
            for attempt in 0..8 {
                let x0 = generic_point(&centre, radius, attempt, &mut rng);
                if let Some(i) = self.cell_containing(&x0) {
                    found = Some(i);
                    break;
                }
                match self.solve_point(&x0)? {
                    PointLp::Infeasible(c) => {
                        cut = Some(c);
                        break;
                    }
                    PointLp::Optimal(_, piece_at_x0) => {
                        let pi = self.add_piece(piece_at_x0);
                        let Some(cell) = self.confirm_cell(pi, &part)? else {
                            continue;
                        };
                        if covers_part_of(&cell, &piece, &x0, self.min_r) {
                            found = Some(self.store_cell(pi, cell, &lo, &hi));
                            break;
                        }
                    }
                }
            }
            if let Some(c) = cut {
                let Some((a, b)) = c else {
                    self.stats.pieces_dropped += 1;
                    continue;
                };
                self.cuts.a.push(a.clone());
                self.cuts.b.push(b);
                piece.a.push(a);
                piece.b.push(b);
                stack.push(piece);
                continue;
            }
            let Some(ci) = found else {
                self.stats.pieces_unresolved += 1;
                self.stats.max_unresolved_radius = self.stats.max_unresolved_radius.max(radius);
                continue;
            };
            let cell = &self.cells[ci].1;
            let mut acc = piece;
            for (a, &b) in cell.a.iter().zip(&cell.b) {
                let mut outside = acc.clone();
                outside.a.push(a.iter().map(|v| -v).collect());
                outside.b.push(-b);
                stack.push(outside);
                acc.a.push(a.clone());
                acc.b.push(b);
            }
        }
        Ok(())
    }
}

/// Vertices of a bounded polytope with normalised, irredundant rows.
fn vertices(p: &HPolytope, nx: usize) -> Vec<Vec<f64>> {
    if nx == 2 {
        let reach = p.bounding_box().map_or(1.0, |(lo, hi)| {
            lo.iter().chain(&hi).fold(1.0f64, |r, v| r.max(v.abs()))
        });
        let polygon = Polygon::from_polytope(p, 2.0 * reach, REDUNDANCY_TOL);
        return polygon.vertices().iter().map(|v| v.to_vec()).collect();
    }
    // Other dimensions: every choice of nx rows whose intersection point satisfies
    // all rows (the cells have few facets; this is cheaper than a general method).
    let m = p.len();
    let mut out: Vec<Vec<f64>> = Vec::new();
    let mut choice: Vec<usize> = (0..nx).collect();
    if m < nx {
        return out;
    }
    loop {
        if let Some(x) = solve_square(p, &choice, nx) {
            if p.max_violation(&x) <= 1e-9
                && !out
                    .iter()
                    .any(|y| y.iter().zip(&x).all(|(a, b)| (a - b).abs() <= 1e-9))
            {
                out.push(x);
            }
        }
        // Next combination in lexicographic order.
        let mut k = nx;
        while k > 0 && choice[k - 1] == m - nx + k - 1 {
            k -= 1;
        }
        if k == 0 {
            return out;
        }
        choice[k - 1] += 1;
        for j in k..nx {
            choice[j] = choice[j - 1] + 1;
        }
    }
}

/// Intersection point of rows `rows` (as equalities), or None if singular.
fn solve_square(p: &HPolytope, rows: &[usize], n: usize) -> Option<Vec<f64>> {
    let mut m: Vec<Vec<f64>> = rows
        .iter()
        .map(|&r| {
            let mut row = p.a[r].clone();
            row.push(p.b[r]);
            row
        })
        .collect();
    for col in 0..n {
        let piv = (col..n).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[piv][col].abs() < 1e-12 {
            return None;
        }
        m.swap(col, piv);
        let pivot_row = m[col].clone();
        for (r, row) in m.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot_row[col];
                if f != 0.0 {
                    for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                        *x -= f * p;
                    }
                }
            }
        }
    }
    Some((0..n).map(|i| m[i][n] / m[i][i]).collect())
}
