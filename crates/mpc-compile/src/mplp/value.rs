//! The value function and feasible set of an mpLP, without its partition.
//!
//! The intermediate stages of the dynamic program hand the next stage only
//! `J_j = max of affine pieces` and `X_j`; their critical regions are not needed.
//! Under dual degeneracy (the ∞-norm stage LPs with d = 1 have plenty) one value
//! piece owns many critical regions — 10 to 25 per piece on lpv6 — so exploring
//! regions is wasted work. Here the epigraph `{(x, t) : x in X, t >= J(x)}` is
//! found by outer approximation (Benson's algorithm for a convex polyhedral
//! function given by an LP oracle):
//!
//! * the approximation is a polyhedron in (x, t), kept as its vertices and the ray
//!   `+t` by an incremental double description ([`DoubleDescription`]); it starts as
//!   the domain box above one value piece;
//! * the LP is solved at each vertex `(v, t_v)` not yet checked: an infeasible `v`
//!   gives a Farkas cut `a x <= b` of X; otherwise the optimal basis gives a value
//!   piece `q` (a lower bound of J everywhere, exact at v), and `q(v) > t_v` makes
//!   `t >= q(x)` a cut; either cut removes the vertex;
//! * a vertex whose LP gives no cut is final: every later cut is valid, so it stays.
//!   When all vertices are final, the approximation is exact: J is convex and equals
//!   the max of the pieces at every vertex, hence on every facet (the hull of its
//!   vertices); X is the projection, whose vertices are all feasible.
//!
//! An LP costs one vertex check or gives one cut from a basic (finitely many) dual
//! solution, so the work is bounded by the vertices and facets of the epigraph —
//! no complement splitting, no pieces left uncovered. The LPs of a batch of vertices
//! run in parallel; the batches and the cut order are fixed, so the result does
//! not depend on the thread count.

use std::collections::VecDeque;
use std::time::Instant;

use rayon::prelude::*;

use super::explore::{under_sufficient_box, Prepared, Stop};
use super::form::InternalForm;
use super::screening::RowScreening;
use super::{Mplp, MplpError, MplpOptions, MplpStats};
use crate::dense::dot;
use crate::geometry::{affine_rank, Cut, DoubleDescription, HPolytope};
use crate::lp::simplex::SimplexOutcome;
use crate::tolerances::{MPLP_ROW_ZERO, REGION_REDUNDANCY};
use crate::tolerances::{VALUE_PIECE_EQUAL, VALUE_VERTEX_TIGHT};

/// The value function of an mpLP as the max of affine pieces on its feasible set.
#[derive(Clone, Debug)]
pub struct ValueFunction {
    /// Affine pieces `(a, b)`, value `a'x + b`; J is their maximum on the feasible
    /// set. Each is a facet of the epigraph (full-dimensional where it is the max).
    pub pieces: Vec<(Vec<f64>, f64)>,
    /// Feasible parameter set (H-form, no redundant rows).
    pub feasible_set: HPolytope,
    /// Vertices of the epigraph, each checked by an LP (the analogue of regions).
    pub vertices: usize,
    /// The Chebyshev centre of the feasible set and an optimiser there (for
    /// diagnostics), if the LP solves there.
    pub centre_optimiser: Option<(Vec<f64>, Vec<f64>)>,
    /// Counters (`lps_solved` includes the vertex checks; `pieces` counts the cuts
    /// added; `pieces_unresolved` the vertices on the boundary of X whose LP stayed
    /// infeasible within round-off, accepted as feasible).
    pub stats: MplpStats,
}

/// Vertices whose LPs are solved together (fixed: the result must not depend on
/// the number of threads).
const BATCH: usize = 32;
/// Attempts at a feasible starting point before giving up.
const MAX_START_CUTS: usize = 1000;

/// Explore the value function of `problem` (see the module docs). Deterministic
/// and independent of the thread count.
pub fn solve_value_function(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<ValueFunction, MplpError> {
    let started = Instant::now();
    under_sufficient_box(problem, screening, options, |prepared| {
        explore_value(prepared, options, progress, started)
    })
}

/// The value-function exploration of a prepared mpLP.
fn explore_value(
    prepared: Prepared,
    options: &MplpOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    started: Instant,
) -> Result<ValueFunction, Stop> {
    let Prepared {
        form,
        domain,
        lo,
        hi,
        min_r,
        ..
    } = prepared;
    let mut oracle = Oracle {
        form: &form,
        options,
        stats: MplpStats::default(),
    };
    let (x_start, first, start_cuts) = oracle.feasible_start(&domain)?;
    let mut epi = Epigraph::new(&lo, &hi, &first.piece, first.basis, x_start.clone());
    for (a, b) in domain
        .a
        .iter()
        .zip(&domain.b)
        .chain(start_cuts.iter().map(|(a, b)| (a, b)))
    {
        epi.add_vertical(a, *b);
    }
    let parallel = form.m_rows() >= options.parallel_min_rows;
    let debug = options.verbose;
    let mut batches = 0usize;
    loop {
        batches += 1;
        if debug && batches % 200 == 0 {
            eprintln!(
                "[value] {:.1} s: {} generators alive, {} queued, {} rows, {} LPs",
                started.elapsed().as_secs_f64(),
                epi.dd.alive().count(),
                epi.queue.len(),
                epi.dd.rows(),
                oracle.stats.lps_solved
            );
        }
        let batch = epi.next_batch();
        if batch.is_empty() {
            break;
        }
        let points: Vec<(Vec<f64>, Vec<usize>)> = batch
            .iter()
            .map(|&g| (epi.x_of(g).to_vec(), epi.warm_of(g).to_vec()))
            .collect();
        let answer =
            |(x, warm): &(Vec<f64>, Vec<usize>)| oracle.evaluate(x, warm, &epi.interior, min_r);
        let answers: Vec<(Result<Answer, Stop>, MplpStats)> = if parallel {
            points.par_iter().map(answer).collect()
        } else {
            points.iter().map(answer).collect()
        };
        for (&g, (answer, stats)) in batch.iter().zip(answers) {
            oracle.stats.add(&stats);
            match answer? {
                Answer::Piece(piece, basis) => {
                    epi.add_piece(&piece, basis);
                }
                Answer::Cut(a, b, basis) => {
                    epi.keep_warm(basis);
                    epi.add_vertical(&a, b);
                    if epi.dd.is_alive(g) {
                        // Infeasible only within round-off at the vertex.
                        oracle.stats.pieces_unresolved += 1;
                    }
                }
            }
            epi.checked(g);
        }
        progress(epi.final_vertices, epi.queue.len());
    }
    if options.verbose {
        debug_check(&epi, &oracle);
    }
    let (pieces, feasible_set) = epi.result();
    if pieces.is_empty() {
        return Err(Stop::from(MplpError::Infeasible));
    }
    let centre_optimiser = feasible_set.chebyshev_ball().and_then(|(c, _)| {
        match form.solve_at(&c, &form.start_basis(), &options.simplex) {
            SimplexOutcome::Optimal(opt) => Some((c, opt.y)),
            _ => None,
        }
    });
    let mut stats = oracle.stats;
    stats.pieces = epi.cuts_added;
    stats.seconds = started.elapsed().as_secs_f64();
    Ok(ValueFunction {
        pieces,
        feasible_set,
        vertices: epi.final_vertices,
        centre_optimiser,
        stats,
    })
}

/// Index of a piece equal to `(a, b)` within [`VALUE_PIECE_EQUAL`].
fn find_piece(pieces: &[(Vec<f64>, f64)], a: &[f64], b: f64) -> Option<usize> {
    let scale = 1.0 + b.abs() + a.iter().map(|v| v.abs()).sum::<f64>();
    pieces.iter().position(|(pa, pb)| {
        (pb - b).abs() <= VALUE_PIECE_EQUAL * scale
            && pa
                .iter()
                .zip(a)
                .all(|(p, q)| (p - q).abs() <= VALUE_PIECE_EQUAL * scale)
    })
}

/// A value piece `(a, b)` with the basis it came from.
struct Piece {
    piece: (Vec<f64>, f64),
    basis: Vec<usize>,
}

/// What the LP at a vertex says.
enum Answer {
    /// The value piece of an optimal basis at the vertex (or just inside X).
    Piece((Vec<f64>, f64), Vec<usize>),
    /// A normalised Farkas cut `a x <= b` of X violated at the vertex, and the last
    /// basis (warm start for the vertices it creates).
    Cut(Vec<f64>, f64, Vec<usize>),
}

/// The LP at a parameter, with counters.
struct Oracle<'a> {
    form: &'a InternalForm,
    options: &'a MplpOptions,
    stats: MplpStats,
}

/// Result of one LP.
enum PointLp {
    Optimal(Piece),
    /// A normalised cut `a x <= b` violated at the point, or `None` if the LP is
    /// infeasible for every parameter.
    Infeasible(Option<(Vec<f64>, f64)>),
}

impl Oracle<'_> {
    /// The LP at `x`, warm-started from `warm`.
    fn solve(&self, x: &[f64], warm: &[usize], stats: &mut MplpStats) -> Result<PointLp, Stop> {
        let mut start = warm.to_vec();
        for _ in 0..2 {
            stats.lps_solved += 1;
            match self.form.solve_at(x, &start, &self.options.simplex) {
                SimplexOutcome::Optimal(opt) => {
                    stats.pivots += opt.pivots;
                    if self.form.box_binding(&opt.basis, &opt.lambda) {
                        return Err(self.form.binding_box(x.to_vec(), &self.options.simplex));
                    }
                    let Some(piece) = self.form.value_piece(&opt.basis) else {
                        return Err(Stop::from(MplpError::Numerical(
                            "singular optimal basis".into(),
                        )));
                    };
                    return Ok(PointLp::Optimal(Piece {
                        piece,
                        basis: opt.basis,
                    }));
                }
                SimplexOutcome::Infeasible { ray } => {
                    let (a, b) = self.form.farkas_cut(&ray);
                    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
                    if norm <= MPLP_ROW_ZERO {
                        return Ok(PointLp::Infeasible(None));
                    }
                    stats.feasibility_cuts += 1;
                    return Ok(PointLp::Infeasible(Some((
                        a.iter().map(|v| v / norm).collect(),
                        b / norm,
                    ))));
                }
                SimplexOutcome::BadStart => start = self.form.start_basis(),
                SimplexOutcome::Failed(msg) => return Err(Stop::from(MplpError::Numerical(msg))),
            }
        }
        Err(Stop::from(MplpError::Numerical(
            "no dual feasible start basis".into(),
        )))
    }

    /// A feasible parameter (the Chebyshev centre of the domain within the Farkas
    /// cuts found on the way), its piece, and those cuts.
    #[allow(clippy::type_complexity)]
    fn feasible_start(
        &mut self,
        domain: &HPolytope,
    ) -> Result<(Vec<f64>, Piece, Vec<(Vec<f64>, f64)>), Stop> {
        let mut region = domain.clone();
        let mut cuts = Vec::new();
        let mut stats = MplpStats::default();
        for _ in 0..MAX_START_CUTS {
            let Some((centre, _)) = region.chebyshev_ball() else {
                return Err(Stop::from(MplpError::Infeasible));
            };
            match self.solve(&centre, &self.form.start_basis(), &mut stats)? {
                PointLp::Optimal(piece) => {
                    self.stats.add(&stats);
                    return Ok((centre, piece, cuts));
                }
                PointLp::Infeasible(None) => return Err(Stop::from(MplpError::Infeasible)),
                PointLp::Infeasible(Some((a, b))) => {
                    region.a.push(a.clone());
                    region.b.push(b);
                    cuts.push((a, b));
                }
            }
        }
        Err(Stop::from(MplpError::Numerical(
            "no feasible parameter found".into(),
        )))
    }

    /// The LP at vertex `x`; if it is infeasible only by round-off (the cut misses
    /// `x` by less than the tolerance), the LP just inside, `min_r` towards
    /// `interior`.
    fn evaluate(
        &self,
        x: &[f64],
        warm: &[usize],
        interior: &[f64],
        min_r: f64,
    ) -> (Result<Answer, Stop>, MplpStats) {
        let mut stats = MplpStats::default();
        let answer = (|| {
            let (a, b) = match self.solve(x, warm, &mut stats)? {
                PointLp::Optimal(p) => return Ok(Answer::Piece(p.piece, p.basis)),
                PointLp::Infeasible(None) => return Err(Stop::from(MplpError::Infeasible)),
                PointLp::Infeasible(Some(cut)) => cut,
            };
            let scale = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            if dot(&a, x) - b > VALUE_PIECE_EQUAL * scale {
                return Ok(Answer::Cut(a, b, warm.to_vec()));
            }
            let dist = x
                .iter()
                .zip(interior)
                .map(|(p, q)| (p - q) * (p - q))
                .sum::<f64>()
                .sqrt();
            let s = if dist > 0.0 {
                (min_r / dist).min(1.0)
            } else {
                0.0
            };
            let inside: Vec<f64> = x
                .iter()
                .zip(interior)
                .map(|(p, q)| p + s * (q - p))
                .collect();
            match self.solve(&inside, warm, &mut stats)? {
                PointLp::Optimal(p) => Ok(Answer::Piece(p.piece, p.basis)),
                PointLp::Infeasible(None) => Err(Stop::from(MplpError::Infeasible)),
                PointLp::Infeasible(Some(_)) => Ok(Answer::Cut(a, b, warm.to_vec())),
            }
        })();
        (answer, stats)
    }
}

/// The outer approximation of the epigraph in `(x, t)`, with per-vertex state.
struct Epigraph {
    nx: usize,
    dd: DoubleDescription,
    /// A feasible parameter (the start point), the target of "just inside".
    interior: Vec<f64>,
    /// Warm-start bases; `warm[g]` indexes it for generator g.
    bases: Vec<Vec<usize>>,
    warm: Vec<u32>,
    /// Whether generator g's LP has been solved.
    done: Vec<bool>,
    /// Vertices to check, in creation order.
    queue: VecDeque<u32>,
    /// Whether row k is a piece row (`t >= q(x)`), with its piece.
    piece_rows: Vec<Option<(Vec<f64>, f64)>>,
    /// Basis id given to the generators the next cut creates.
    current_basis: u32,
    final_vertices: usize,
    cuts_added: usize,
}

impl Epigraph {
    /// The box `lo <= x <= hi` above the piece `first`.
    fn new(
        lo: &[f64],
        hi: &[f64],
        first: &(Vec<f64>, f64),
        basis: Vec<usize>,
        interior: Vec<f64>,
    ) -> Self {
        let nx = lo.len();
        let mut rows = Vec::new();
        for (sign, bound) in [(1.0, hi), (-1.0, lo)] {
            for (i, &v) in bound.iter().enumerate() {
                let mut a = vec![0.0; nx + 1];
                a[i] = sign;
                rows.push((a, sign * v));
            }
        }
        let (row, rhs) = piece_row(first);
        rows.push((row, rhs));
        let mut gens: Vec<(Vec<f64>, bool)> = (0..1usize << nx)
            .map(|mask| {
                let mut p: Vec<f64> = (0..nx)
                    .map(|i| if mask >> i & 1 == 1 { hi[i] } else { lo[i] })
                    .collect();
                p.push(dot(&first.0, &p) + first.1);
                (p, false)
            })
            .collect();
        let mut up = vec![0.0; nx + 1];
        up[nx] = 1.0;
        gens.push((up, true));
        let dd = DoubleDescription::new(nx + 1, rows, gens, VALUE_VERTEX_TIGHT);
        let mut piece_rows = vec![None; 2 * nx];
        piece_rows.push(Some(first.clone()));
        let mut epi = Self {
            nx,
            dd,
            interior,
            bases: vec![basis],
            warm: Vec::new(),
            done: Vec::new(),
            queue: VecDeque::new(),
            piece_rows,
            current_basis: 0,
            final_vertices: 0,
            cuts_added: 0,
        };
        epi.register_new(0);
        epi
    }

    fn x_of(&self, g: u32) -> &[f64] {
        &self.dd.generator(g).point[..self.nx]
    }

    fn warm_of(&self, g: u32) -> &[usize] {
        &self.bases[self.warm[g as usize] as usize]
    }

    /// Give the generators from id `from` on their state and queue the vertices.
    fn register_new(&mut self, from: usize) {
        for g in from..self.dd.generators_created() {
            self.warm.push(self.current_basis);
            let is_vertex = !self.dd.generator(g as u32).is_ray;
            self.done.push(!is_vertex);
            if is_vertex {
                self.queue.push_back(g as u32);
            }
        }
    }

    /// Use `basis` as the warm start of the generators created next.
    fn keep_warm(&mut self, basis: Vec<usize>) {
        if self.bases[self.current_basis as usize] != basis {
            self.bases.push(basis);
            self.current_basis = (self.bases.len() - 1) as u32;
        }
    }

    fn add_row(&mut self, row: Vec<f64>, rhs: f64, piece: Option<(Vec<f64>, f64)>) {
        let from = self.dd.generators_created();
        if let Cut::Added { .. } = self.dd.add(row, rhs) {
            self.piece_rows.push(piece);
            self.cuts_added += 1;
            self.register_new(from);
        }
    }

    fn add_vertical(&mut self, a: &[f64], b: f64) {
        let mut row = a.to_vec();
        row.push(0.0);
        self.add_row(row, b, None);
    }

    fn add_piece(&mut self, piece: &(Vec<f64>, f64), basis: Vec<usize>) {
        self.keep_warm(basis);
        let (row, rhs) = piece_row(piece);
        self.add_row(row, rhs, Some(piece.clone()));
    }

    /// Mark vertex g's LP as solved; it is final if it is still there.
    fn checked(&mut self, g: u32) {
        self.done[g as usize] = true;
    }

    /// Up to [`BATCH`] vertices still to check, oldest first.
    fn next_batch(&mut self) -> Vec<u32> {
        let mut batch = Vec::new();
        while batch.len() < BATCH {
            let Some(g) = self.queue.pop_front() else {
                break;
            };
            if self.dd.is_alive(g) && !self.done[g as usize] {
                batch.push(g);
            }
        }
        if batch.is_empty() {
            self.final_vertices = self
                .dd
                .alive()
                .filter(|&g| !self.dd.generator(g).is_ray)
                .count();
        }
        batch
    }

    /// The facet pieces and the feasible set.
    fn result(&self) -> (Vec<(Vec<f64>, f64)>, HPolytope) {
        let mut pieces: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut feasible = HPolytope::new(Vec::new(), Vec::new());
        for (k, piece) in self.piece_rows.iter().enumerate() {
            let (row, rhs) = self.dd.row(k as u32);
            match piece {
                None => {
                    feasible.a.push(row[..self.nx].to_vec());
                    feasible.b.push(*rhs);
                }
                Some(p) => {
                    let points: Vec<&[f64]> = self
                        .dd
                        .tight_on(k as u32)
                        .filter(|&g| !self.dd.generator(g).is_ray)
                        .map(|g| self.x_of(g))
                        .collect();
                    if affine_rank(&points, &[]) == self.nx
                        && find_piece(&pieces, &p.0, p.1).is_none()
                    {
                        pieces.push(p.clone());
                    }
                }
            }
        }
        (pieces, feasible.remove_redundant(REGION_REDUNDANCY))
    }
}

/// `t >= a x + b` as the normalised row `(a, −1) (x, t) <= −b`.
fn piece_row((a, b): &(Vec<f64>, f64)) -> (Vec<f64>, f64) {
    let norm = (1.0 + a.iter().map(|v| v * v).sum::<f64>()).sqrt();
    let mut row: Vec<f64> = a.iter().map(|v| v / norm).collect();
    row.push(-1.0 / norm);
    (row, -b / norm)
}

/// Diagnostics: re-solve the LP at every final vertex and measure the rows there.
fn debug_check(epi: &Epigraph, oracle: &Oracle) {
    let mut stats = MplpStats::default();
    let (mut bad_value, mut worst_value, mut worst_row) = (0, 0.0f64, 0.0f64);
    for g in epi.dd.alive().filter(|&g| !epi.dd.generator(g).is_ray) {
        let y = &epi.dd.generator(g).point;
        for k in 0..epi.dd.rows() as u32 {
            let (a, b) = epi.dd.row(k);
            worst_row = worst_row.max(dot(a, y) - b);
        }
        if let Ok(PointLp::Optimal(p)) = oracle.solve(epi.x_of(g), epi.warm_of(g), &mut stats) {
            let gap = dot(&p.piece.0, epi.x_of(g)) + p.piece.1 - y[epi.nx];
            if gap > VALUE_PIECE_EQUAL * (1.0 + y[epi.nx].abs()) {
                bad_value += 1;
            }
            worst_value = worst_value.max(gap);
        }
    }
    eprintln!(
        "[value] {} vertices, {} rows; vertices below J: {bad_value} (worst {worst_value:e}); worst row violation {worst_row:e}",
        epi.final_vertices,
        epi.dd.rows()
    );
}
