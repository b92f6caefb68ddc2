//! A certified ε-suboptimal explicit solution of an mpLP in two parameters, by simplicial
//! interpolation of exact vertex solutions (after Bemporad & Filippi's approximate
//! multiparametric convex programming and Jones & Morari's polytopic approximation).
//!
//! 1. The feasible set X of the parameter is computed exactly as a polygon: the projection of
//!    the LP's feasible set by support LPs (an edge whose outward support exceeds it is split
//!    at the support point, until every edge is a facet).
//! 2. The LP is solved exactly at the polygon's vertices and an interior point; each sample i
//!    keeps one optimal decision v_i and its value J_i.
//! 3. The triangles are those of the lower convex envelope of the lifted samples
//!    (x_i, J_i) over X (a regular triangulation kept by Lawson flips). On a triangle the
//!    decision is the affine interpolation of its vertices' v_i: it is feasible at every point
//!    of the triangle (the LP's feasible set is convex jointly in (x, v)), and its cost is the
//!    envelope.
//! 4. Whether a triangle T with vertices x_1..x_3 is within tolerance is one LP:
//!    `max Σ λ_i J_i − c'v − max(a, r·c'v)` over λ in the unit simplex and v feasible at
//!    x = Σ λ_i x_i (a = `tolerance_abs`, r = `tolerance_rel`). Its objective is concave (linear
//!    minus a convex max), so an epigraph variable makes it an LP, and it tests the tolerance
//!    `max(a, r·J*)` exactly, point by point. T is accepted when the maximum is ≤ 0; otherwise
//!    its maximiser (with v optimal there) is the next sample. Samples are inserted until every
//!    triangle is accepted or the region budget is reached.
//! 5. The accepted triangles are merged into convex polygons with one affine law each
//!    ([`merge`]): a region's law extended to a neighbour, or a law fitted to the union by
//!    one LP in (F, g), is kept when it is feasible at the union's vertices and passes the
//!    excess LP on the union.
//!
//! Hand-written because no crate offers approximate explicit MPC; the LPs are the compiler's
//! own exact simplex (`lp::simplex`).

use std::collections::BTreeMap;
use std::ops::Range;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{CriticalRegion, Mplp, MplpSolution, MplpStats, RowScreening};
use crate::dense::dot_sequential as dot;
use crate::geometry::{convex_hull, cross, diameter, HPolytope};
use crate::lp::simplex::{solve_box_free, InequalityLp, SimplexOptions, SimplexOutcome};
use crate::options::{non_negative, OptionsError};
use crate::tolerances::{
    APPROXIMATE_BARYCENTRIC_INSIDE, APPROXIMATE_DUPLICATE_VERTEX, APPROXIMATE_FLIP_COPLANAR,
    APPROXIMATE_FLIP_MIN_SINE, APPROXIMATE_LAW_EXTENSION, APPROXIMATE_ON_EDGE,
    APPROXIMATE_PARALLEL_ROWS, APPROXIMATE_POLYGON_GROWTH, APPROXIMATE_ROW_START,
    APPROXIMATE_SOLVER_SLACK, APPROXIMATE_VERTEX_PULL, LP_BOX_BINDING,
};

mod merge;
pub(in crate::mplp) use merge::{FitVertex, FittedLaw};

/// Settings of [`approximate`].
#[derive(Clone, Debug, PartialEq)]
pub struct ApproximationOptions {
    /// Accept a triangle whose cost exceeds the optimum by at most this (absolute).
    pub tolerance_abs: f64,
    /// Accept a triangle whose cost is at most (1 + this) × the optimum everywhere on it.
    pub tolerance_rel: f64,
    /// Largest number of regions (triangles).
    pub max_regions: usize,
    /// Points sampled from the start besides the polygon's vertices and centroid (the
    /// reference point of the problem: where the optimum is smallest, the envelope should
    /// touch it); points outside the feasible set are skipped.
    pub initial_points: Vec<[f64; 2]>,
}

impl ApproximationOptions {
    /// Checks every field: both tolerances finite and >= 0, not both 0 (the first stage is
    /// then exact: no approximation), `max_regions` at least 2, the initial points finite
    /// (the rules of the spec's `[approximation]`, docs/spec.md).
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "ApproximationOptions";
        non_negative(S, "tolerance_abs", self.tolerance_abs)?;
        non_negative(S, "tolerance_rel", self.tolerance_rel)?;
        if self.tolerance_abs == 0.0 && self.tolerance_rel == 0.0 {
            return Err(OptionsError::new(
                S,
                "tolerance_abs",
                self.tolerance_abs,
                "> 0 when tolerance_rel is 0",
            ));
        }
        if self.max_regions < 2 {
            return Err(OptionsError::new(
                S,
                "max_regions",
                self.max_regions,
                "at least 2",
            ));
        }
        match self
            .initial_points
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            Some(i) => Err(OptionsError::new(
                S,
                &format!("initial_points[{i}]"),
                self.initial_points[i],
                "finite",
            )),
            None => Ok(()),
        }
    }
}

/// What the approximation reached.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ApproximationReport {
    /// Regions of the result: convex polygons, each a union of triangles with one law.
    pub regions: usize,
    /// Triangles of the final triangulation (before they are merged into the regions).
    #[serde(default)]
    pub triangles: usize,
    /// Samples (exact LP solutions at points of X).
    pub samples: usize,
    /// Vertices of the feasible polygon X.
    pub polygon_vertices: usize,
    /// Refinement rounds.
    pub rounds: usize,
    /// LPs solved (support, sample and bound LPs).
    pub lps: usize,
    /// Certified: the table's cost exceeds the optimum by at most
    /// `max(bound_abs, bound_rel · J*)` everywhere on X (`tolerance_abs` when within
    /// tolerance, else raised to [`Self::worst_failing_gap`]).
    pub bound_abs: f64,
    /// The relative part of the certified bound (`tolerance_rel`).
    pub bound_rel: f64,
    /// Largest plain gap `max E − J*` over the triangles not within tolerance (0 if none).
    pub worst_failing_gap: f64,
    /// Whether every triangle met a tolerance (false: the budget was reached first, or
    /// the refinement stalled).
    pub within_tolerance: bool,
    /// The refinement stopped before the budget because no failing triangle's worst point
    /// could be inserted: each lies on an existing sample, whose LP value is then not
    /// accurate to the tolerance.
    #[serde(default)]
    pub stalled: bool,
    /// Seconds, merging included.
    pub seconds: f64,
    /// Seconds of the merging step.
    #[serde(default)]
    pub merge_seconds: f64,
    /// LPs of the merging step that failed numerically; each only refused a merge.
    #[serde(default)]
    pub merge_lp_failures: usize,
}

/// Why no approximation was computed.
#[derive(Debug, thiserror::Error)]
pub enum ApproximationError {
    /// Only two parameters are supported.
    #[error("the approximate first stage supports 2 parameters (nz = 2); this problem has {0}")]
    Dimension(usize),
    /// The feasible set is empty or not full-dimensional.
    #[error("the feasible set of the first stage is empty or has no interior")]
    EmptyFeasibleSet,
    /// An LP failed.
    #[error("LP failure: {0}")]
    Lp(String),
    /// Equality rows or a parameter term in the cost (the DP's stages have neither).
    #[error("the approximate first stage supports mpLPs without equality rows and without a parameter term d'x in the cost")]
    Unsupported,
    /// The row screening does not match the mpLP.
    #[error("row screening: {0}")]
    Screening(#[from] super::screening::ScreeningError),
    /// An option outside its domain ([`ApproximationOptions::validate`]).
    #[error("options: {0}")]
    Options(#[from] OptionsError),
}

/// Starting bounding box of the LPs, enlarged where it binds without a ray
/// ([`solve_box_free`]).
const BIG: f64 = 1e7;
/// Each round inserts samples for the failing triangles whose excess is at least this
/// fraction of the worst (on the one-edge UR5 problem 0.2 needs 10 rounds for 206 triangles,
/// 0.5 17 rounds for 210, 1.0 105 rounds for 210: the order hardly changes the result).
const INSERT_FRACTION: f64 = 0.2;
/// The simplex settings of the second attempt at an LP whose first attempt failed
/// numerically (see [`Lp::solve`]).
const RETRY_PIVOT_TOL: f64 = 1e-7;
const RETRY_REFACTOR_EVERY: usize = 8;
/// Points closer than this (relative to the polygon's diameter) are not inserted twice.
const MIN_SPACING: f64 = 1e-9;

/// Rounds of row generation ([`Lp::solve_mapped`]) before the whole LP is solved instead.
const GENERATION_ROUNDS: usize = 60;
/// Rows added per round of row generation (the most violated).
const GENERATION_ROWS: usize = 32;

/// A row of the previous optimal basis in row generation.
#[derive(Clone, Copy)]
enum Basic {
    Row(usize),
    Extra(usize),
    Box(usize),
}

/// Optimum of a gap LP: value, λ, and the decision v (optimal at Σ λ_i x_i when r = 0).
type GapOptimum = (f64, Vec<f64>, Vec<f64>);

struct Lp<'a> {
    p: &'a Mplp,
    /// `p`'s rows, contiguous, with their scales.
    rows: &'a FlatRows,
    /// Row groups of `p`'s rows and their generators ([`RowScreening`]), if known.
    screen: Option<&'a GroupedRows>,
    settings: SimplexOptions,
    count: usize,
    /// LPs of the merging step that failed numerically (each counted as a refused merge).
    failures: usize,
}

/// The rows of `p.g` as maximal runs of one screening group, with every group's generator
/// rows: a group whose generators hold at a point (v, x) has every row holding there
/// ([`RowScreen`](crate::lp::simplex::RowScreen)), so the passes over all rows (the row
/// generation's check, the merging's feasibility tests) skip it.
struct GroupedRows {
    /// (rows of `p.g`, group) runs covering `0..p.g.len()` in order.
    runs: Vec<(Range<usize>, Option<usize>)>,
    /// Generators of each group: a range of the rows below.
    generators: Vec<Range<usize>>,
    /// The generator rows `g z <= w + s x`, contiguous (g row-major, nz columns; s, 2).
    gen_g: Vec<f64>,
    gen_w: Vec<f64>,
    gen_s: Vec<f64>,
}

impl GroupedRows {
    fn new(screening: &RowScreening) -> Self {
        let mut runs: Vec<(Range<usize>, Option<usize>)> = Vec::new();
        for (i, &group) in screening.row_group.iter().enumerate() {
            match runs.last_mut() {
                Some((r, g)) if *g == group => r.end = i + 1,
                _ => runs.push((i..i + 1, group)),
            }
        }
        let (mut gen_g, mut gen_w, mut gen_s) = (Vec::new(), Vec::new(), Vec::new());
        let generators = screening
            .groups
            .iter()
            .map(|gr| {
                let start = gen_w.len();
                for ((g, &w), s) in gr.g.iter().zip(&gr.w).zip(&gr.s) {
                    gen_g.extend_from_slice(g);
                    gen_w.push(w);
                    gen_s.extend_from_slice(s);
                }
                start..gen_w.len()
            })
            .collect();
        Self {
            runs,
            generators,
            gen_g,
            gen_w,
            gen_s,
        }
    }

    /// Whether every generator of group `k` holds at (v, x).
    fn holds(&self, k: usize, v: &[f64], x: &[f64]) -> bool {
        let (nz, nx) = (v.len(), x.len());
        self.generators[k].clone().all(|i| {
            dot(&self.gen_g[i * nz..(i + 1) * nz], v)
                - self.gen_w[i]
                - dot(&self.gen_s[nx * i..nx * (i + 1)], x)
                <= 0.0
        })
    }
}

/// The mpLP's rows `g v <= w + s x`, contiguous (g row-major; s, nx columns), and their
/// scales (largest coefficient, at least 1, as the certificate scales them).
struct FlatRows {
    nz: usize,
    nx: usize,
    g: Vec<f64>,
    w: Vec<f64>,
    s: Vec<f64>,
    scale: Vec<f64>,
}

impl FlatRows {
    fn new(p: &Mplp) -> Self {
        Self {
            nz: p.c.len(),
            nx: p.nx(),
            g: p.g.iter().flatten().copied().collect(),
            w: p.w.clone(),
            s: p.s.iter().flatten().copied().collect(),
            scale: row_scales(p),
        }
    }

    fn len(&self) -> usize {
        self.w.len()
    }

    fn g(&self, i: usize) -> &[f64] {
        &self.g[i * self.nz..(i + 1) * self.nz]
    }

    fn s(&self, i: usize) -> &[f64] {
        &self.s[self.nx * i..self.nx * (i + 1)]
    }

    /// `g v − w − s x` of row i (positive when violated).
    fn residual(&self, i: usize, v: &[f64], x: &[f64]) -> f64 {
        dot(self.g(i), v) - self.w[i] - dot(self.s(i), x)
    }
}

/// How one LP reads a row `g z <= w + s x` of the mpLP (or a generator): its row in the LP's
/// columns and its right-hand side.
trait RowMap {
    fn row(&self, g: &[f64], s: &[f64], out: &mut Vec<f64>);
    fn rhs(&self, w: f64, s: &[f64]) -> f64;
    /// The (v, x) at which the LP's point `y` reads the mpLP's rows: its row of `g v <= w + s
    /// x` holds at y exactly when `g v <= w + s x` holds at (v, x).
    fn point(&self, y: &[f64], nv: usize) -> (Vec<f64>, Vec<f64>);
}

/// `min c'v s.t. G v <= w + S x` at a fixed x.
struct AtPoint<'a>(&'a [f64]);
impl RowMap for AtPoint<'_> {
    fn row(&self, g: &[f64], _: &[f64], out: &mut Vec<f64>) {
        out.extend_from_slice(g);
    }
    fn rhs(&self, w: f64, s: &[f64]) -> f64 {
        w + dot(s, self.0)
    }
    fn point(&self, y: &[f64], nv: usize) -> (Vec<f64>, Vec<f64>) {
        (y[..nv].to_vec(), self.0.to_vec())
    }
}

/// Columns (v, x): `G v − S x <= w`.
struct Joint;
impl RowMap for Joint {
    fn row(&self, g: &[f64], s: &[f64], out: &mut Vec<f64>) {
        out.extend_from_slice(g);
        out.extend(s.iter().map(|v| -v));
    }
    fn rhs(&self, w: f64, _: &[f64]) -> f64 {
        w
    }
    fn point(&self, y: &[f64], nv: usize) -> (Vec<f64>, Vec<f64>) {
        (y[..nv].to_vec(), y[nv..].to_vec())
    }
}

/// Columns (λ_1..λ_k, v, t) of the excess LP on the polygon with vertices x_1..x_k:
/// `−Σ λ_i S x_i + G v <= w`.
struct OnPolygon<'a>(&'a [[f64; 2]]);
impl RowMap for OnPolygon<'_> {
    fn row(&self, g: &[f64], s: &[f64], out: &mut Vec<f64>) {
        out.extend(self.0.iter().map(|xi| -dot(s, xi)));
        out.extend_from_slice(g);
        out.push(0.0);
    }
    fn rhs(&self, w: f64, _: &[f64]) -> f64 {
        w
    }
    fn point(&self, y: &[f64], nv: usize) -> (Vec<f64>, Vec<f64>) {
        let k = self.0.len();
        let x = self.0.iter().zip(y).fold([0.0, 0.0], |a, (xi, l)| {
            [a[0] + l * xi[0], a[1] + l * xi[1]]
        });
        (y[k..k + nv].to_vec(), x.to_vec())
    }
}

/// Columns (λ_1..λ_k, v, t) of the excess LP on the simplex with vertices x_1..x_k in any
/// dimension: `−Σ λ_i S x_i + G v <= w` ([`OnPolygon`] past two parameters).
struct OnVertices<'a>(&'a [Vec<f64>]);
impl RowMap for OnVertices<'_> {
    fn row(&self, g: &[f64], s: &[f64], out: &mut Vec<f64>) {
        out.extend(self.0.iter().map(|xi| -dot(s, xi)));
        out.extend_from_slice(g);
        out.push(0.0);
    }
    fn rhs(&self, w: f64, _: &[f64]) -> f64 {
        w
    }
    fn point(&self, y: &[f64], nv: usize) -> (Vec<f64>, Vec<f64>) {
        let k = self.0.len();
        let mut x = vec![0.0; self.0[0].len()];
        for (xi, l) in self.0.iter().zip(y) {
            x.iter_mut().zip(xi).for_each(|(a, b)| *a += l * b);
        }
        (y[k..k + nv].to_vec(), x)
    }
}

/// Columns (F_k1 … F_kn, g_k for each decision k) of a law `v = F x + g` read at the fixed
/// point x (any dimension): `G (F x + g) <= w + S x`.
struct LawAt<'a>(pub &'a [f64]);
impl RowMap for LawAt<'_> {
    fn row(&self, g: &[f64], _: &[f64], out: &mut Vec<f64>) {
        for &gi in g {
            out.extend(self.0.iter().map(|&xd| gi * xd));
            out.push(gi);
        }
    }
    fn rhs(&self, w: f64, s: &[f64]) -> f64 {
        w + dot(s, self.0)
    }
    fn point(&self, y: &[f64], nv: usize) -> (Vec<f64>, Vec<f64>) {
        let width = self.0.len() + 1;
        let v = (0..nv)
            .map(|i| {
                let law = &y[width * i..width * (i + 1)];
                dot(&law[..width - 1], self.0) + law[width - 1]
            })
            .collect();
        (v, self.0.to_vec())
    }
}

impl Lp<'_> {
    /// `min c'y` over the mpLP's rows read by `map`, then `extra` rows, by row generation:
    /// the simplex solves the LP of the `extra` rows, the mpLP rows of `hint` and a bounding
    /// box, the mpLP rows its optimum violates are added (the most violated first, by the
    /// simplex's own scaled test) and it is solved again from its optimal basis (still dual
    /// feasible), until no row is violated: that optimum is the LP's. The check of the
    /// rows skips a screening group whose generators hold ([`RowScreen`](crate::lp::simplex::RowScreen)), which changes no
    /// answer. Whenever this does not end at an optimum with the box slack, [`Self::solve`]
    /// solves the whole LP.
    fn solve_mapped(
        &mut self,
        c: &[f64],
        map: &dyn RowMap,
        extra: &[Vec<f64>],
        extra_h: &[f64],
        hint: &[usize],
    ) -> Result<Option<Vec<f64>>, ApproximationError> {
        let p = self.p;
        let n = c.len();
        let nv = p.c.len();
        let mut chosen: Vec<usize> = hint.to_vec();
        chosen.sort_unstable();
        chosen.dedup();
        // The previous optimal basis, by row: an mpLP row, an extra row or a box row.
        let mut basis: Option<Vec<Basic>> = None;
        let mut row = Vec::with_capacity(n);
        self.count += 1;
        for _ in 0..GENERATION_ROUNDS {
            let k = chosen.len();
            let first_box = k + extra.len();
            let mut flat = Vec::with_capacity((first_box + 2 * n) * n);
            let mut h = Vec::with_capacity(first_box + 2 * n);
            for &i in &chosen {
                map.row(self.rows.g(i), self.rows.s(i), &mut flat);
                h.push(map.rhs(self.rows.w[i], self.rows.s(i)));
            }
            for (r, &hi) in extra.iter().zip(extra_h) {
                flat.extend_from_slice(r);
                h.push(hi);
            }
            for i in 0..n {
                for sign in [1.0, -1.0] {
                    let start = flat.len();
                    flat.resize(start + n, 0.0);
                    flat[start + i] = sign;
                    h.push(BIG);
                }
            }
            let lp = InequalityLp::from_flat(c, flat);
            let start: Vec<usize> = match &basis {
                None => lp.box_start_basis(first_box),
                Some(b) => b
                    .iter()
                    .map(|r| match *r {
                        Basic::Row(i) => chosen.binary_search(&i).expect("kept"),
                        Basic::Extra(j) => k + j,
                        Basic::Box(j) => first_box + j,
                    })
                    .collect(),
            };
            let SimplexOutcome::Optimal(o) = lp.solve(&h, &start, &self.settings) else {
                // Infeasible on these rows is checked on every row (as is any other end).
                break;
            };
            let (v, x) = map.point(&o.y, nv);
            let mut violated: Vec<(f64, usize)> = Vec::new();
            self.rows_violated(&v, &x, |i, residual| {
                if chosen.binary_search(&i).is_err() {
                    // The simplex's test: the slack over the norm of the row in its columns.
                    row.clear();
                    map.row(self.rows.g(i), self.rows.s(i), &mut row);
                    let norm = row.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-300);
                    let scaled = residual / norm;
                    if scaled > self.settings.primal_tol {
                        violated.push((scaled, i));
                    }
                }
            });
            if violated.is_empty() {
                let binding = o
                    .basis
                    .iter()
                    .zip(&o.lambda)
                    .any(|(&r, &l)| r >= first_box && l > LP_BOX_BINDING);
                if binding {
                    break;
                }
                return Ok(Some(o.y));
            }
            basis = Some(
                o.basis
                    .iter()
                    .map(|&r| {
                        if r < k {
                            Basic::Row(chosen[r])
                        } else if r < first_box {
                            Basic::Extra(r - k)
                        } else {
                            Basic::Box(r - first_box)
                        }
                    })
                    .collect(),
            );
            if violated.len() > GENERATION_ROWS {
                let most = |a: &(f64, usize), b: &(f64, usize)| {
                    b.0.partial_cmp(&a.0).expect("finite").then(a.1.cmp(&b.1))
                };
                violated.select_nth_unstable_by(GENERATION_ROWS, most);
                violated.truncate(GENERATION_ROWS);
            }
            chosen.extend(violated.iter().map(|&(_, i)| i));
            chosen.sort_unstable();
        }
        self.count -= 1;
        let rows: Vec<Vec<f64>> =
            p.g.iter()
                .zip(&p.s)
                .map(|(g, s)| {
                    let mut row = Vec::with_capacity(n);
                    map.row(g, s, &mut row);
                    row
                })
                .chain(extra.iter().cloned())
                .collect();
        let h: Vec<f64> =
            p.w.iter()
                .zip(&p.s)
                .map(|(&w, s)| map.rhs(w, s))
                .chain(extra_h.iter().copied())
                .collect();
        self.solve(c, &rows, &h)
    }

    /// Calls `f(row, residual)` for every row of the mpLP with `g v − w − s x > 0` at
    /// (v, x), in order; the rows of a screening group whose generators all hold at (v, x)
    /// are skipped (each is a nonnegative combination of them with a looser constant).
    fn rows_violated(&self, v: &[f64], x: &[f64], mut f: impl FnMut(usize, f64)) {
        let flat = self.rows;
        let mut rows = |range: Range<usize>| {
            for i in range {
                let residual = flat.residual(i, v, x);
                if residual > 0.0 {
                    f(i, residual);
                }
            }
        };
        let Some(screen) = self.screen else {
            rows(0..flat.len());
            return;
        };
        for (range, group) in &screen.runs {
            if !group.is_some_and(|k| screen.holds(k, v, x)) {
                rows(range.clone());
            }
        }
    }

    fn solve(
        &mut self,
        c: &[f64],
        rows: &[Vec<f64>],
        h: &[f64],
    ) -> Result<Option<Vec<f64>>, ApproximationError> {
        self.count += 1;
        let mut outcome = solve_box_free(c, rows, h, BIG, &self.settings);
        if let Ok(SimplexOutcome::Failed(_) | SimplexOutcome::Infeasible { .. }) = outcome {
            // A tiny relative tolerance makes the epigraph rows t >= a and t >= r·c'v nearly
            // parallel, and a small pivot on them can leave a numerically singular basis:
            // solve once more refusing such pivots and refactorising more often. An
            // infeasible end is checked the same way: the excess LP of a triangle of
            // feasible samples is feasible, and ill-conditioned pivots have ended one as
            // infeasible.
            self.count += 1;
            outcome = solve_box_free(
                c,
                rows,
                h,
                BIG,
                &SimplexOptions {
                    pivot_tol: RETRY_PIVOT_TOL,
                    refactor_every: RETRY_REFACTOR_EVERY,
                    ..self.settings
                },
            );
        }
        match outcome {
            Ok(SimplexOutcome::Optimal(o)) => Ok(Some(o.y)),
            Ok(SimplexOutcome::Infeasible { .. }) => Ok(None),
            Ok(SimplexOutcome::BadStart) => Err(ApproximationError::Lp("bad start".into())),
            Ok(SimplexOutcome::Failed(m)) => Err(ApproximationError::Lp(m)),
            Err(ray) => Err(ApproximationError::Lp(format!(
                "unbounded below along the ray d = {ray:?} (G d <= 0, c'd < 0)"
            ))),
        }
    }

    /// The rows within [`APPROXIMATE_ROW_START`] of active at (v, x) (scaled residual).
    fn near_active(&self, v: &[f64], x: &[f64]) -> Vec<usize> {
        let rows = self.rows;
        (0..rows.len())
            .filter(|&i| rows.residual(i, v, x) / rows.scale[i] > -APPROXIMATE_ROW_START)
            .collect()
    }

    /// `min c'v s.t. G v <= w + S x`: (v, value), None when infeasible.
    fn at(&mut self, x: &[f64]) -> Result<Option<(Vec<f64>, f64)>, ApproximationError> {
        let p = self.p;
        Ok(self
            .solve_mapped(&p.c, &AtPoint(x), &[], &[], &[])?
            .map(|v| {
                let value = dot(&p.c, &v);
                (v, value)
            }))
    }

    /// The point of the feasible parameter set maximising `d'x` (with a feasible v).
    fn support(&mut self, d: &[f64]) -> Result<Option<Vec<f64>>, ApproximationError> {
        let p = self.p;
        let (n, nx) = (p.c.len(), d.len());
        let mut c = vec![0.0; n];
        c.extend(d.iter().map(|v| -v));
        let rows: Vec<Vec<f64>> = p
            .a_th
            .iter()
            .map(|a| {
                std::iter::repeat_n(0.0, n)
                    .chain(a.iter().copied())
                    .collect()
            })
            .collect();
        Ok(self
            .solve_mapped(&c, &Joint, &rows, &p.b_th, &[])?
            .map(|y| y[n..n + nx].to_vec()))
    }

    /// The excess of the envelope over the tolerance on the triangle `x`:
    /// `max Σ λ_i J_i − c'v − max(a, r·c'v)` over λ ∈ Δ³ and v feasible at Σ λ_i x_i,
    /// as (value, λ, v). The objective is concave in (λ, v) (linear minus the convex
    /// max), so this is one LP with an epigraph variable t ≥ a, t ≥ r·c'v. The objective
    /// decreases with c'v, so v is optimal at Σ λ_i x_i: the maximiser is an exact sample.
    /// With a = r = 0 it is the plain gap `max E − J*`.
    /// `hint`: rows likely active at the optimum (those near active at the vertices'
    /// samples), which start the row generation.
    fn excess(
        &mut self,
        x: &[[f64; 2]],
        j: &[f64],
        a: f64,
        r: f64,
        hint: &[usize],
    ) -> Result<Option<GapOptimum>, ApproximationError> {
        let p = self.p;
        let n = p.c.len();
        let (c, mut rows, mut h, sum) = excess_extra_rows(p, j, a, r);
        // Σ λ_i = 1 as two inequalities (the simplex takes inequalities only).
        rows.push(sum.iter().map(|v| -v).collect());
        h.push(-1.0);
        rows.push(sum);
        h.push(1.0);
        let k = x.len();
        let at_optimum = |lambda: Vec<f64>, v: Vec<f64>| {
            let cost = dot(&p.c, &v);
            let value =
                lambda.iter().zip(j).map(|(l, j)| l * j).sum::<f64>() - cost - a.max(r * cost);
            (value, lambda, v)
        };
        if let Some(y) = self.solve_mapped(&c, &OnPolygon(x), &rows, &h, hint)? {
            return Ok(Some(at_optimum(y[..k].to_vec(), y[k..k + n].to_vec())));
        }
        // The excess LP of a polygon whose vertices are feasible is feasible: a simplex
        // that ends infeasible here met ill-conditioned pivots. Clarabel solves it; the
        // simplex then solves the sample LP at clarabel's maximiser, so that the point to
        // insert has an exact optimal decision. The value is the larger of clarabel's optimum
        // and the excess at that point.
        use crate::lp::reference::{solve_lp, LpOutcome};
        let (c2, rows2, h2, sum2) = excess_lp(p, x, j, a, r, None);
        let LpOutcome::Optimal { x: y, value, .. } = solve_lp(&c2, &rows2, &h2, &[sum2], &[1.0])
        else {
            return Ok(None);
        };
        let lambda: Vec<f64> = y[..k].iter().map(|l| l.max(0.0)).collect();
        let total: f64 = lambda.iter().sum();
        let lambda: Vec<f64> = lambda.iter().map(|l| l / total).collect();
        let point = [
            lambda.iter().zip(x).map(|(l, q)| l * q[0]).sum::<f64>(),
            lambda.iter().zip(x).map(|(l, q)| l * q[1]).sum::<f64>(),
        ];
        let Some((v, _)) = self.at(&point)? else {
            return Ok(None);
        };
        let (at_point, lambda, v) = at_optimum(lambda, v);
        Ok(Some((at_point.max(-value), lambda, v)))
    }
}

/// The excess LP of a polygon `x` with vertex values `j` in (λ_1..λ_k, v, t): minimise
/// `c'v + t − Σ λ_i J_i` subject to `G v − Σ λ_i S x_i ≤ w`, `λ ≥ 0`, `t ≥ a`, `t ≥ r·c'v`;
/// returned as (objective, inequality rows, right-hand sides, the row of Σ λ_i = 1), for
/// the construction's simplex and the certificate's clarabel alike.
fn excess_lp(
    p: &Mplp,
    x: &[[f64; 2]],
    j: &[f64],
    a: f64,
    r: f64,
    only: Option<&[usize]>,
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let map = OnPolygon(x);
    let all: Vec<usize>;
    let chosen = match only {
        Some(rows) => rows,
        None => {
            all = (0..p.g.len()).collect();
            &all
        }
    };
    let mut rows: Vec<Vec<f64>> = chosen
        .iter()
        .map(|&i| {
            let mut row = Vec::with_capacity(x.len() + p.c.len() + 1);
            map.row(&p.g[i], &p.s[i], &mut row);
            row
        })
        .collect();
    let mut h: Vec<f64> = chosen.iter().map(|&i| p.w[i]).collect();
    let (c, extra, extra_h, sum) = excess_extra_rows(p, j, a, r);
    rows.extend(extra);
    h.extend(extra_h);
    (c, rows, h, sum)
}

/// [`excess_lp`] without the mpLP's rows: the objective, the rows `λ ≥ 0`, `t ≥ a`,
/// `t ≥ r·c'v` with their right-hand sides, and the row of Σ λ_i (also the envelope's, in
/// any dimension: the columns are λ over the vertices, whatever their number).
pub(in crate::mplp) fn excess_extra_rows(
    p: &Mplp,
    j: &[f64],
    a: f64,
    r: f64,
) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let corners = j.len();
    let width = corners + p.c.len() + 1;
    let mut c: Vec<f64> = j.iter().map(|v| -v).collect();
    c.extend_from_slice(&p.c);
    c.push(1.0);
    let mut rows = Vec::with_capacity(corners + 2);
    let mut h = Vec::with_capacity(corners + 2);
    for i in 0..corners {
        let mut row = vec![0.0; width];
        row[i] = -1.0;
        rows.push(row);
        h.push(0.0);
    }
    let mut t_floor = vec![0.0; width];
    t_floor[width - 1] = -1.0;
    rows.push(t_floor);
    h.push(-a);
    let mut t_rel = vec![0.0; width];
    for (k, ck) in p.c.iter().enumerate() {
        t_rel[corners + k] = r * ck;
    }
    t_rel[width - 1] = -1.0;
    rows.push(t_rel);
    h.push(0.0);
    let mut sum = vec![0.0; width];
    sum[..corners].fill(1.0);
    (c, rows, h, sum)
}

/// The feasible polygon, counter-clockwise, by support LPs.
fn feasible_polygon(lp: &mut Lp<'_>) -> Result<Vec<[f64; 2]>, ApproximationError> {
    let mut pts: Vec<[f64; 2]> = Vec::new();
    for d in [
        [1.0, 0.0],
        [0.0, 1.0],
        [-1.0, 0.0],
        [0.0, -1.0],
        [1.0, 1.0],
        [-1.0, 1.0],
    ] {
        let Some(x) = lp.support(&d)? else {
            return Err(ApproximationError::EmptyFeasibleSet);
        };
        pts.push([x[0], x[1]]);
    }
    let hull = convex_hull(&pts);
    let scale = diameter(&hull).max(1e-12); // guard: a point-like set still has a scale
                                            // Two support directions often meet the same vertex, up to round-off: kept twice, the
                                            // pair would make a triangle of zero area in the triangulation, whose excess no sample
                                            // can remove.
    let mut poly = without_near_duplicates(hull, APPROXIMATE_DUPLICATE_VERTEX * scale);
    if poly.len() < 3 {
        return Err(ApproximationError::EmptyFeasibleSet);
    }
    // Edge (p, q) of a CCW polygon has outward normal (q_y − p_y, p_x − q_x).
    let mut i = 0;
    while i < poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        let n = [(q[1] - p[1]) / len, (p[0] - q[0]) / len];
        let x = lp
            .support(&n)?
            .ok_or(ApproximationError::EmptyFeasibleSet)?;
        let beyond = n[0] * x[0] + n[1] * x[1] - (n[0] * p[0] + n[1] * p[1]);
        let new_vertex = [x[0], x[1]];
        let apart = |a: [f64; 2]| {
            (a[0] - new_vertex[0]).hypot(a[1] - new_vertex[1])
                > APPROXIMATE_DUPLICATE_VERTEX * scale
        };
        if beyond > APPROXIMATE_POLYGON_GROWTH * scale
            && apart(p)
            && apart(q)
            && poly.len() < 10_000
        {
            poly.insert(i + 1, [x[0], x[1]]);
        } else {
            i += 1;
        }
    }
    Ok(poly)
}

/// The polygon without the vertices that lie within `tol` of the previous kept one (and of the
/// first, for the last).
fn without_near_duplicates(poly: Vec<[f64; 2]>, tol: f64) -> Vec<[f64; 2]> {
    let near = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) <= tol;
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(poly.len());
    for q in poly {
        if out.last().is_none_or(|&last| !near(last, q)) {
            out.push(q);
        }
    }
    while out.len() > 1 && near(out[0], out[out.len() - 1]) {
        out.pop();
    }
    out
}

/// A triangulation of the samples (CCW triangles) with its directed-edge index.
struct Triangulation {
    x: Vec<[f64; 2]>,
    j: Vec<f64>,
    v: Vec<Vec<f64>>,
    /// The rows near active at each sample's decision ([`Lp::near_active`]).
    active: Vec<Vec<usize>>,
    tris: Vec<Option<[usize; 3]>>,
    /// Directed edge (a, b) → triangle whose CCW boundary contains it.
    edge: BTreeMap<(usize, usize), usize>,
}

impl Triangulation {
    fn add_tri(&mut self, t: [usize; 3]) -> usize {
        let id = self.tris.len();
        for k in 0..3 {
            self.edge.insert((t[k], t[(k + 1) % 3]), id);
        }
        self.tris.push(Some(t));
        id
    }

    fn remove_tri(&mut self, id: usize) -> [usize; 3] {
        let t = self.tris[id].take().expect("live triangle");
        for k in 0..3 {
            self.edge.remove(&(t[k], t[(k + 1) % 3]));
        }
        t
    }

    /// Lifted height of the plane through triangle `t` at point `p`.
    fn plane_at(&self, t: [usize; 3], p: [f64; 2]) -> f64 {
        let (a, b, c) = (self.x[t[0]], self.x[t[1]], self.x[t[2]]);
        let area = cross(a, b, c);
        let l0 = cross(p, b, c) / area;
        let l1 = cross(a, p, c) / area;
        let l2 = 1.0 - l0 - l1;
        l0 * self.j[t[0]] + l1 * self.j[t[1]] + l2 * self.j[t[2]]
    }

    /// Flip edges until the lifted surface is locally convex (the lower envelope).
    fn legalize(&mut self, mut stack: Vec<(usize, usize)>) {
        let mut guard = 0usize;
        while let Some((a, b)) = stack.pop() {
            guard += 1;
            if guard > 10_000_000 {
                break; // cannot happen for a regular triangulation; a hard stop, not a loop
            }
            let (Some(&t1), Some(&t2)) = (self.edge.get(&(a, b)), self.edge.get(&(b, a))) else {
                continue;
            };
            let tri1 = self.tris[t1].expect("live");
            let tri2 = self.tris[t2].expect("live");
            let c = *tri1
                .iter()
                .find(|&&k| k != a && k != b)
                .expect("third vertex");
            let d = *tri2
                .iter()
                .find(|&&k| k != a && k != b)
                .expect("third vertex");
            let (pa, pb, pc, pd) = (self.x[a], self.x[b], self.x[c], self.x[d]);
            // The flip to (c, d) is possible only if the quad a, d, b, c is strictly convex,
            // by more than round-off (else a new triangle has zero area).
            let convex = |o: [f64; 2], p: [f64; 2], q: [f64; 2]| {
                let len = |u: [f64; 2]| (u[0] - o[0]).hypot(u[1] - o[1]);
                cross(o, p, q) > APPROXIMATE_FLIP_MIN_SINE * len(p) * len(q)
            };
            if !convex(pc, pd, pa) || !convex(pd, pc, pb) {
                continue;
            }
            let plane = self.plane_at(tri1, pd);
            let scale = 1.0
                + self.j[a]
                    .abs()
                    .max(self.j[b].abs())
                    .max(self.j[c].abs())
                    .max(self.j[d].abs());
            if self.j[d] >= plane - APPROXIMATE_FLIP_COPLANAR * scale {
                continue;
            }
            self.remove_tri(t1);
            self.remove_tri(t2);
            self.add_tri([a, d, c]);
            self.add_tri([d, b, c]);
            stack.extend([(a, d), (d, b), (b, c), (c, a)]);
        }
    }

    /// Inserts sample `k` (already pushed) into the triangle containing it.
    fn insert(&mut self, k: usize, scale: f64) -> bool {
        let p = self.x[k];
        // The triangle that contains p most clearly (largest smallest barycentric coordinate).
        // A worst point on a boundary edge can lie outside by round-off (1e-13 beyond the
        // edge, more than APPROXIMATE_BARYCENTRIC_INSIDE in a long thin triangle): within
        // APPROXIMATE_ON_EDGE it is inserted on that edge.
        let mut best: Option<(usize, [usize; 3], [f64; 3], f64)> = None;
        for (id, t) in self.tris.iter().enumerate() {
            let Some(t) = *t else { continue };
            let (a, b, c) = (self.x[t[0]], self.x[t[1]], self.x[t[2]]);
            let area = cross(a, b, c);
            let l = [
                cross(p, b, c) / area,
                cross(a, p, c) / area,
                cross(a, b, p) / area,
            ];
            let worst = l.iter().copied().fold(f64::INFINITY, f64::min);
            if worst >= -APPROXIMATE_BARYCENTRIC_INSIDE {
                best = Some((id, t, l, worst));
                break;
            }
            if worst >= -APPROXIMATE_ON_EDGE && best.is_none_or(|b| worst > b.3) {
                best = Some((id, t, l, worst));
            }
        }
        let Some((id, t, bary, _)) = best else {
            return false;
        };
        let too_close = t.iter().any(|&v| {
            let q = self.x[v];
            ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() < MIN_SPACING * scale
        });
        if too_close {
            return false;
        }
        let on_edge = (0..3).find(|&i| bary[i].abs() < APPROXIMATE_ON_EDGE);
        match on_edge {
            None => {
                self.remove_tri(id);
                let [a, b, c] = t;
                self.add_tri([a, b, k]);
                self.add_tri([b, c, k]);
                self.add_tri([c, a, k]);
                self.legalize(vec![(a, b), (b, c), (c, a)]);
            }
            Some(i) => {
                // On the edge opposite vertex i: split this triangle and its neighbour.
                let (a, b) = (t[(i + 1) % 3], t[(i + 2) % 3]);
                let c = t[i];
                let other = self.edge.get(&(b, a)).copied();
                self.remove_tri(id);
                self.add_tri([a, k, c]);
                self.add_tri([k, b, c]);
                let mut stack = vec![(b, c), (c, a)];
                if let Some(o) = other {
                    let ot = self.remove_tri(o);
                    let d = *ot
                        .iter()
                        .find(|&&v| v != a && v != b)
                        .expect("third vertex");
                    self.add_tri([b, k, d]);
                    self.add_tri([k, a, d]);
                    stack.extend([(a, d), (d, b)]);
                }
                self.legalize(stack);
            }
        }
        true
    }

    /// The rows near active at the samples `ks` (sorted, once each): where an LP over
    /// their hull starts its row generation.
    fn hint(&self, ks: &[usize]) -> Vec<usize> {
        let mut rows: Vec<usize> = ks
            .iter()
            .flat_map(|&k| self.active[k].iter().copied())
            .collect();
        rows.sort_unstable();
        rows.dedup();
        rows
    }

    fn live(&self) -> Vec<[usize; 3]> {
        self.tris.iter().flatten().copied().collect()
    }
}

/// An affine law on the plane: the decision `v(x) = F x + g` and its cost
/// `ℓ(x) = q'x + q0` (equal to `c'v(x)`).
#[derive(Clone)]
struct AffineLaw {
    /// F, one row (∂v_k/∂x) per decision.
    gain: Vec<Vec<f64>>,
    offset: Vec<f64>,
    value_a: Vec<f64>,
    value_b: f64,
}

impl AffineLaw {
    /// The interpolation of triangle `t`'s vertex decisions and values.
    fn interpolate(tri: &Triangulation, t: [usize; 3]) -> Self {
        let x = [tri.x[t[0]], tri.x[t[1]], tri.x[t[2]]];
        // [x_i' 1] · [F_k; g_k] = v_i[k], solved by Cramer's rule (the triangle has
        // positive area).
        let interp = |vals: [f64; 3]| -> (Vec<f64>, f64) {
            let det = cross(x[0], x[1], x[2]);
            let (a, b, c) = (x[0], x[1], x[2]);
            let gx =
                (vals[0] * (b[1] - c[1]) + vals[1] * (c[1] - a[1]) + vals[2] * (a[1] - b[1])) / det;
            let gy =
                (vals[0] * (c[0] - b[0]) + vals[1] * (a[0] - c[0]) + vals[2] * (b[0] - a[0])) / det;
            let k = vals[0] - gx * a[0] - gy * a[1];
            (vec![gx, gy], k)
        };
        let n = tri.v[t[0]].len();
        let (gain, offset) = (0..n)
            .map(|k| interp([tri.v[t[0]][k], tri.v[t[1]][k], tri.v[t[2]][k]]))
            .unzip();
        let (value_a, value_b) = interp([tri.j[t[0]], tri.j[t[1]], tri.j[t[2]]]);
        Self {
            gain,
            offset,
            value_a,
            value_b,
        }
    }

    fn decision(&self, x: [f64; 2]) -> Vec<f64> {
        self.gain
            .iter()
            .zip(&self.offset)
            .map(|(g, o)| g[0] * x[0] + g[1] * x[1] + o)
            .collect()
    }

    fn value(&self, x: [f64; 2]) -> f64 {
        self.value_a[0] * x[0] + self.value_a[1] * x[1] + self.value_b
    }
}

/// Per-triangle result of the bound LP.
#[derive(Clone)]
struct Bound {
    /// `max E − J* − max(a, r·J*)` on the triangle: accepted when ≤ 0.
    excess: f64,
    /// The maximiser: point, optimal decision there, and its value.
    worst: ([f64; 2], Vec<f64>, f64),
}

/// This module's LPs by row generation, for the envelope method past two parameters
/// ([`super::envelope`]): the mpLP's rows flattened once, with their screening groups.
pub(in crate::mplp) struct RowGeneration<'a> {
    p: &'a Mplp,
    rows: FlatRows,
    screen: Option<GroupedRows>,
}

impl<'a> RowGeneration<'a> {
    /// The LPs of `p`, screened by `screening` when given (checked against `p`).
    pub(in crate::mplp) fn new(
        p: &'a Mplp,
        screening: Option<&RowScreening>,
    ) -> Result<Self, ApproximationError> {
        let screen = match screening {
            Some(sc) => {
                sc.check_dimensions(p.g.len(), p.nz(), p.nx())?;
                Some(GroupedRows::new(sc))
            }
            None => None,
        };
        Ok(Self {
            p,
            rows: FlatRows::new(p),
            screen,
        })
    }

    fn lp(&self) -> Lp<'_> {
        Lp {
            p: self.p,
            rows: &self.rows,
            screen: self.screen.as_ref(),
            settings: SimplexOptions::default(),
            count: 0,
            failures: 0,
        }
    }

    /// `min c'v s.t. G v <= w + S z`: (v, value), None when infeasible.
    pub(in crate::mplp) fn at(
        &self,
        z: &[f64],
    ) -> Result<Option<(Vec<f64>, f64)>, ApproximationError> {
        self.lp().at(z)
    }

    /// The point of the feasible parameter set maximising `d'z`.
    pub(in crate::mplp) fn support(
        &self,
        d: &[f64],
    ) -> Result<Option<Vec<f64>>, ApproximationError> {
        self.lp().support(d)
    }

    /// The rows near active at (v, z) (the hint of the excess LPs of the simplices at z).
    pub(in crate::mplp) fn near_active(&self, v: &[f64], z: &[f64]) -> Vec<usize> {
        self.lp().near_active(v, z)
    }

    /// Whether every row holds at (v, z) within `tolerance`, each scaled by its largest
    /// coefficient (at least 1); the rows of a screening group whose generators hold are not
    /// read.
    pub(in crate::mplp) fn feasible(&self, v: &[f64], z: &[f64], tolerance: f64) -> bool {
        let mut holds = true;
        self.lp().rows_violated(v, z, |i, residual| {
            if residual / self.rows.scale[i] > tolerance {
                holds = false;
            }
        });
        holds
    }

    /// An affine law feasible at every vertex, within its cost bound there, at the least
    /// total cost ([`merge::fit_law_at`], the two-parameter merge's fit in any dimension).
    pub(in crate::mplp) fn fit_law(
        &self,
        vertices: &[FitVertex<'_>],
    ) -> Result<Option<FittedLaw>, ApproximationError> {
        let scaled = merge::ScaledRows::new(&self.rows, self.screen.as_ref());
        merge::fit_law_at(&mut self.lp(), &scaled, vertices)
    }

    /// `max Σ λ_i J_i − c'v − max(a, r·c'v)` over λ in the unit simplex and v feasible at
    /// `Σ λ_i z_i` (vertices `z` in any dimension), by row generation from the rows `hint`:
    /// (value, λ); None when the simplex ends it infeasible (the caller then solves the
    /// whole LP another way).
    pub(in crate::mplp) fn excess(
        &self,
        z: &[Vec<f64>],
        j: &[f64],
        a: f64,
        r: f64,
        hint: &[usize],
    ) -> Result<Option<(f64, Vec<f64>)>, ApproximationError> {
        let p = self.p;
        let n = p.c.len();
        let (c, mut rows, mut h, sum) = excess_extra_rows(p, j, a, r);
        rows.push(sum.iter().map(|v| -v).collect());
        h.push(-1.0);
        rows.push(sum);
        h.push(1.0);
        let k = z.len();
        let Some(y) = self
            .lp()
            .solve_mapped(&c, &OnVertices(z), &rows, &h, hint)?
        else {
            return Ok(None);
        };
        let lambda = y[..k].to_vec();
        let cost = dot(&p.c, &y[k..k + n]);
        let value = lambda.iter().zip(j).map(|(l, j)| l * j).sum::<f64>() - cost - a.max(r * cost);
        Ok(Some((value, lambda)))
    }
}

/// The approximate explicit solution of `p` (two parameters) and what it reached.
pub fn approximate(
    p: &Mplp,
    options: &ApproximationOptions,
) -> Result<(MplpSolution, ApproximationReport), ApproximationError> {
    approximate_screened(p, None, options)
}

/// [`approximate`] with the rows of `p` grouped under generators ([`RowScreening`]): the same
/// solution, bit for bit, with LPs that skip the groups whose generators hold.
pub fn approximate_screened(
    p: &Mplp,
    screening: Option<&RowScreening>,
    options: &ApproximationOptions,
) -> Result<(MplpSolution, ApproximationReport), ApproximationError> {
    let started = std::time::Instant::now();
    options.validate()?;
    if p.nx() != 2 {
        return Err(ApproximationError::Dimension(p.nx()));
    }
    if !p.aeq.is_empty() || p.d.iter().any(|&v| v != 0.0) {
        return Err(ApproximationError::Unsupported);
    }
    let grouped = match screening {
        Some(sc) => {
            sc.check_dimensions(p.g.len(), p.nz(), p.nx())?;
            Some(GroupedRows::new(sc))
        }
        None => None,
    };
    let flat = FlatRows::new(p);
    let mut lp = Lp {
        p,
        rows: &flat,
        screen: grouped.as_ref(),
        settings: SimplexOptions::default(),
        count: 0,
        failures: 0,
    };
    let polygon = feasible_polygon(&mut lp)?;
    let scale = diameter(&polygon);
    let centroid = [
        polygon.iter().map(|q| q[0]).sum::<f64>() / polygon.len() as f64,
        polygon.iter().map(|q| q[1]).sum::<f64>() / polygon.len() as f64,
    ];
    let mut tri = Triangulation {
        x: Vec::new(),
        j: Vec::new(),
        v: Vec::new(),
        active: Vec::new(),
        tris: Vec::new(),
        edge: BTreeMap::new(),
    };
    for q in polygon.iter().chain([&centroid]) {
        // A polygon vertex is feasible up to round-off: pull it inwards if needed.
        let mut x = *q;
        let mut sol = lp.at(&x)?;
        if sol.is_none() {
            x = [
                x[0] + APPROXIMATE_VERTEX_PULL * (centroid[0] - x[0]),
                x[1] + APPROXIMATE_VERTEX_PULL * (centroid[1] - x[1]),
            ];
            sol = lp.at(&x)?;
        }
        let (v, j) = sol.ok_or(ApproximationError::EmptyFeasibleSet)?;
        tri.active.push(lp.near_active(&v, &x));
        tri.x.push(x);
        tri.j.push(j);
        tri.v.push(v);
    }
    let m = polygon.len();
    for i in 0..m {
        tri.add_tri([i, (i + 1) % m, m]);
    }
    let edges: Vec<(usize, usize)> = (0..m).map(|i| (i, (i + 1) % m)).collect();
    tri.legalize(edges);
    for x in &options.initial_points {
        if let Some((v, j)) = lp.at(x)? {
            tri.active.push(lp.near_active(&v, x));
            tri.x.push(*x);
            tri.j.push(j);
            tri.v.push(v);
            if !tri.insert(tri.x.len() - 1, scale) {
                tri.x.pop();
                tri.j.pop();
                tri.v.pop();
                tri.active.pop();
            }
        }
    }

    let mut cache: BTreeMap<[usize; 3], Bound> = BTreeMap::new();
    let mut rounds = 0;
    loop {
        rounds += 1;
        let live = tri.live();
        // The new triangles' excess LPs are independent: solved in parallel, collected in
        // the order of `live` (so the result does not depend on the thread count).
        let new: Vec<([usize; 3], [usize; 3])> = live
            .iter()
            .filter_map(|t| {
                let mut key = *t;
                key.sort_unstable();
                (!cache.contains_key(&key)).then_some((*t, key))
            })
            .collect();
        let solved: Vec<(Result<Bound, ApproximationError>, usize)> = new
            .par_iter()
            .map(|(t, _)| {
                let mut own = Lp {
                    p,
                    rows: lp.rows,
                    screen: lp.screen,
                    settings: lp.settings,
                    count: 0,
                    failures: 0,
                };
                (bound_of(&mut own, &tri, *t, options), own.count)
            })
            .collect();
        for ((_, key), (bound, count)) in new.iter().zip(solved) {
            lp.count += count;
            cache.insert(*key, bound?);
        }
        let mut failing: Vec<(f64, [usize; 3])> = Vec::new();
        for t in &live {
            let mut key = *t;
            key.sort_unstable();
            let b = &cache[&key];
            if b.excess > 0.0 {
                failing.push((b.excess, key));
            }
        }
        if failing.is_empty() || live.len() >= options.max_regions {
            return finish(&mut lp, &tri, &cache, &polygon, options, rounds, started);
        }
        // Worst first, and only the triangles whose excess is at least half the worst: a sample
        // inserted for the worst triangle often lowers its neighbours' gaps too.
        failing.sort_by(|a, b| b.0.partial_cmp(&a.0).expect("finite").then(a.1.cmp(&b.1)));
        let worst = failing[0].0;
        let mut inserted = 0;
        let mut budget = false;
        for (excess, key) in failing {
            // The smaller excesses are tried only while nothing could be inserted (a worst
            // point on an existing sample is not inserted twice).
            if excess < INSERT_FRACTION * worst && inserted > 0 {
                break;
            }
            if tri.live().len() + 2 > options.max_regions {
                budget = true;
                break;
            }
            let (x, v, j) = cache[&key].worst.clone();
            tri.active.push(lp.near_active(&v, &x));
            tri.x.push(x);
            tri.j.push(j);
            tri.v.push(v);
            let k = tri.x.len() - 1;
            if tri.insert(k, scale) {
                inserted += 1;
            } else {
                tri.x.pop();
                tri.j.pop();
                tri.v.pop();
                tri.active.pop();
            }
        }
        if inserted == 0 {
            let mut done = finish(&mut lp, &tri, &cache, &polygon, options, rounds, started)?;
            done.1.stalled = !budget;
            return Ok(done);
        }
    }
}

fn bound_of(
    lp: &mut Lp<'_>,
    tri: &Triangulation,
    t: [usize; 3],
    options: &ApproximationOptions,
) -> Result<Bound, ApproximationError> {
    let x = [tri.x[t[0]], tri.x[t[1]], tri.x[t[2]]];
    let j = [tri.j[t[0]], tri.j[t[1]], tri.j[t[2]]];
    let hint = tri.hint(&t);
    let (excess, lambda, v) = lp
        .excess(&x, &j, options.tolerance_abs, options.tolerance_rel, &hint)?
        .ok_or_else(|| ApproximationError::Lp("bound LP infeasible on a triangle of X".into()))?;
    let point = [
        lambda.iter().zip(&x).map(|(l, q)| l * q[0]).sum(),
        lambda.iter().zip(&x).map(|(l, q)| l * q[1]).sum(),
    ];
    let value = dot(&lp.p.c, &v);
    Ok(Bound {
        excess,
        worst: (point, v, value),
    })
}

/// The solution on the final triangulation, and its certified bound: (tolerance_abs,
/// tolerance_rel) when every triangle is within tolerance; otherwise the absolute bound is
/// raised to the largest plain gap of a failing triangle (one more LP each), since
/// `E − J* ≤ max(a, r·J*)` on the others.
fn finish(
    lp: &mut Lp<'_>,
    tri: &Triangulation,
    cache: &BTreeMap<[usize; 3], Bound>,
    polygon: &[[f64; 2]],
    options: &ApproximationOptions,
    rounds: usize,
    started: std::time::Instant,
) -> Result<(MplpSolution, ApproximationReport), ApproximationError> {
    let mut report = ApproximationReport {
        polygon_vertices: polygon.len(),
        samples: tri.x.len(),
        rounds,
        within_tolerance: true,
        bound_abs: options.tolerance_abs,
        bound_rel: options.tolerance_rel,
        ..Default::default()
    };
    for t in tri.live() {
        let mut key = t;
        key.sort_unstable();
        if cache[&key].excess > 0.0 {
            report.within_tolerance = false;
            let x = [tri.x[t[0]], tri.x[t[1]], tri.x[t[2]]];
            let j = [tri.j[t[0]], tri.j[t[1]], tri.j[t[2]]];
            let (gap, _, _) = lp.excess(&x, &j, 0.0, 0.0, &tri.hint(&t))?.ok_or_else(|| {
                ApproximationError::Lp("bound LP infeasible on a triangle of X".into())
            })?;
            report.worst_failing_gap = report.worst_failing_gap.max(gap);
            report.bound_abs = report.bound_abs.max(gap);
        }
    }
    report.triangles = tri.live().len();
    let mut value_pieces: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut regions = Vec::new();
    let merge_started = std::time::Instant::now();
    let merged_regions = merge::merge_triangles(lp, tri, cache, options).map_err(|e| match e {
        ApproximationError::Lp(m) => ApproximationError::Lp(format!("{m} (merging the triangles)")),
        e => e,
    })?;
    report.merge_seconds = merge_started.elapsed().as_secs_f64();
    report.merge_lp_failures = lp.failures;
    for merged in merged_regions {
        let ring = &merged.ring;
        // Edge (p, q) of a CCW polygon: outward unit normal (q_y − p_y, p_x − q_x)/|pq|.
        let (a, rhs): (Vec<Vec<f64>>, Vec<f64>) = (0..ring.len())
            .map(|i| {
                let (pp, q) = (ring[i], ring[(i + 1) % ring.len()]);
                let len = ((q[0] - pp[0]).powi(2) + (q[1] - pp[1]).powi(2)).sqrt();
                let nrm = [(q[1] - pp[1]) / len, (pp[0] - q[0]) / len];
                (nrm.to_vec(), nrm[0] * pp[0] + nrm[1] * pp[1])
            })
            .unzip();
        let law = merged.law;
        value_pieces.push((law.value_a.clone(), law.value_b));
        regions.push(CriticalRegion {
            a,
            b: rhs,
            gain: law.gain,
            offset: law.offset,
            value_a: law.value_a,
            value_b: law.value_b,
            basis: Vec::new(),
        });
    }
    report.regions = regions.len();
    report.lps = lp.count;
    report.seconds = started.elapsed().as_secs_f64();
    let (fa, fb): (Vec<Vec<f64>>, Vec<f64>) = (0..polygon.len())
        .map(|i| {
            let (pp, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let len = ((q[0] - pp[0]).powi(2) + (q[1] - pp[1]).powi(2)).sqrt();
            let nrm = vec![(q[1] - pp[1]) / len, (pp[0] - q[0]) / len];
            let b = nrm[0] * pp[0] + nrm[1] * pp[1];
            (nrm, b)
        })
        .unzip();
    let solution = MplpSolution {
        regions,
        feasible_set: HPolytope::new(fa, fb),
        value_pieces,
        stats: MplpStats::default(),
    };
    Ok((solution, report))
}

/// Independent check of an approximate solution of `p` (nx = 2), as a
/// [`RegionCertificate`](super::RegionCertificate): at every vertex of every region (a
/// convex polygon, vertices read from its rows) the region's law is feasible
/// (`max_primal_violation`) and its cost equals the stored value (`max_value_mismatch`); on
/// every region the excess LP over its vertices, solved again by clarabel (not the
/// construction's simplex) from the stored values, shows the cost within
/// `max(tolerance_abs, tolerance_rel · J*)`: first on a subset of the mpLP's rows, whose
/// maximum bounds the true one from above ([`relaxed_excess`]; the simplex only picks the
/// rows), then on all rows when that does not decide (`dual_failures` lists the regions that are not;
/// `max_dual_residual` holds the largest plain gap of such a region, 0 if none). The
/// coverage check applies as for exact solutions.
pub fn certify_approximation(
    p: &Mplp,
    solution: &MplpSolution,
    options: &ApproximationOptions,
) -> super::RegionCertificate {
    use crate::lp::reference::{solve_lp, LpOutcome};
    let started = std::time::Instant::now();
    let flat = FlatRows::new(p);
    let mut cert = super::RegionCertificate::empty(solution.regions.len());
    for (r, region) in solution.regions.iter().enumerate() {
        let Some(x) = polygon_vertices(region) else {
            cert.regions_without_vertices += 1;
            continue;
        };
        let mut j = vec![0.0; x.len()];
        for (i, xi) in x.iter().enumerate() {
            cert.vertices += 1;
            let v = region.optimiser(xi);
            let viol = p
                .g
                .iter()
                .zip(&p.w)
                .zip(&p.s)
                .map(|((g, w), s)| {
                    let scale = 1.0f64.max(g.iter().chain(s).fold(0.0f64, |a, b| a.max(b.abs())));
                    (dot(g, &v) - w - dot(s, xi)) / scale
                })
                .fold(0.0f64, f64::max);
            if viol > cert.max_primal_violation {
                cert.max_primal_violation = viol;
                cert.worst_primal_region = Some(r);
            }
            j[i] = dot(&region.value_a, xi) + region.value_b;
            let mismatch = (dot(&p.c, &v) - j[i]).abs() / (1.0 + j[i].abs());
            cert.max_value_mismatch = cert.max_value_mismatch.max(mismatch);
        }
        // A small slack for the two solvers' round-off (both report optima to ~1e-9).
        let slack = APPROXIMATE_SOLVER_SLACK * (1.0 + j.iter().fold(0.0f64, |a, b| a.max(b.abs())));
        // The excess LP in (λ, v, t) by clarabel: max Σ λ_i J_i − c'v − t, t ≥ a, t ≥ r·c'v;
        // on some of the mpLP's rows first (`relaxed_excess`), on all of them when that
        // decides nothing.
        let excess = |a: f64, rel: f64| -> Option<f64> {
            relaxed_excess(p, &flat, region, &x, &j, a, rel, slack).or_else(|| {
                let (c, rows, h, sum) = excess_lp(p, &x, &j, a, rel, None);
                match solve_lp(&c, &rows, &h, &[sum], &[1.0]) {
                    LpOutcome::Optimal { value, .. } => Some(-value),
                    _ => None,
                }
            })
        };
        let within =
            excess(options.tolerance_abs, options.tolerance_rel).is_some_and(|e| e <= slack);
        if !within {
            if let Some(g) = excess(0.0, 0.0) {
                cert.max_dual_residual = cert.max_dual_residual.max(g);
            }
            cert.dual_failure_count += 1;
            if cert.dual_failures.len() < 20 {
                cert.dual_failures.push(r);
            }
        }
    }
    cert.coverage = super::check_coverage_2d(
        solution,
        crate::tolerances::COVERAGE_RESOLUTION,
        crate::tolerances::COVERAGE_REGION_MEMBERSHIP,
    );
    cert.seconds = started.elapsed().as_secs_f64();
    cert
}

/// Scale of each row of `p`: its largest coefficient, at least 1.
fn row_scales(p: &Mplp) -> Vec<f64> {
    p.g.iter()
        .zip(&p.s)
        .map(|(g, s)| 1.0f64.max(g.iter().chain(s).fold(0.0f64, |a, b| a.max(b.abs()))))
        .collect()
}

/// Rounds of the certificate's row generation before the whole excess LP is solved.
const CERTIFY_ROUNDS: usize = 30;
/// Rows added per round of the certificate's row generation (the most violated).
const CERTIFY_ROWS: usize = 64;

/// The certificate's excess LP on the region with vertices `x` and values `j` (see
/// [`certify_approximation`]) solved by clarabel on a subset of the mpLP's rows: fewer rows
/// leave v freer, so the maximum over them is at least the true one and a value ≤ `enough`
/// proves the region within tolerance. The rows start as those near active at the optimum
/// of the construction's simplex and at the region's law; the rows clarabel's maximiser
/// violates are added (the most violated first) until it violates none (its value is then
/// the true maximum) or the value is ≤ `enough`. None when this decides nothing (clarabel
/// fails on the subset, or the rounds run out): the caller solves the whole LP.
#[allow(clippy::too_many_arguments)]
fn relaxed_excess(
    p: &Mplp,
    flat: &FlatRows,
    region: &CriticalRegion,
    x: &[[f64; 2]],
    j: &[f64],
    a: f64,
    rel: f64,
    enough: f64,
) -> Option<f64> {
    use crate::lp::reference::{solve_lp, LpOutcome};
    let (k, nv) = (x.len(), p.c.len());
    let mut lp = Lp {
        p,
        rows: flat,
        screen: None,
        settings: SimplexOptions::default(),
        count: 0,
        failures: 0,
    };
    let mut chosen: Vec<usize> = x
        .iter()
        .flat_map(|xi| lp.near_active(&region.optimiser(xi), xi))
        .collect();
    chosen.sort_unstable();
    chosen.dedup();
    if let Ok(Some((_, lambda, v))) = lp.excess(x, j, a, rel, &chosen) {
        let point = x.iter().zip(&lambda).fold([0.0, 0.0], |s, (xi, l)| {
            [s[0] + l * xi[0], s[1] + l * xi[1]]
        });
        chosen.extend(lp.near_active(&v, &point));
        chosen.sort_unstable();
        chosen.dedup();
    }
    for _ in 0..CERTIFY_ROUNDS {
        let (c, rows, h, sum) = excess_lp(p, x, j, a, rel, Some(&chosen));
        let LpOutcome::Optimal { x: y, value, .. } = solve_lp(&c, &rows, &h, &[sum], &[1.0]) else {
            return None;
        };
        let value = -value;
        if value <= enough {
            return Some(value);
        }
        let point = x.iter().zip(&y).fold([0.0, 0.0], |s, (xi, l)| {
            [s[0] + l * xi[0], s[1] + l * xi[1]]
        });
        let v = &y[k..k + nv];
        let mut violated: Vec<(f64, usize)> = (0..p.g.len())
            .filter(|i| chosen.binary_search(i).is_err())
            .map(|i| (flat.residual(i, v, &point) / flat.scale[i], i))
            .filter(|&(r, _)| r > APPROXIMATE_LAW_EXTENSION)
            .collect();
        if violated.is_empty() {
            return Some(value);
        }
        if violated.len() > CERTIFY_ROWS {
            let most = |a: &(f64, usize), b: &(f64, usize)| {
                b.0.partial_cmp(&a.0).expect("finite").then(a.1.cmp(&b.1))
            };
            violated.select_nth_unstable_by(CERTIFY_ROWS, most);
            violated.truncate(CERTIFY_ROWS);
        }
        chosen.extend(violated.iter().map(|&(_, i)| i));
        chosen.sort_unstable();
    }
    None
}

/// The vertices of a region written by [`finish`]: a convex polygon whose rows are its edges
/// in counter-clockwise order, so vertex i is where rows i − 1 and i meet.
fn polygon_vertices(region: &CriticalRegion) -> Option<Vec<[f64; 2]>> {
    let m = region.a.len();
    if m < 3 || region.a.iter().any(|a| a.len() != 2) {
        return None;
    }
    let meet = |i: usize, k: usize| -> Option<[f64; 2]> {
        let (a, b) = (&region.a[i], &region.a[k]);
        let det = a[0] * b[1] - a[1] * b[0];
        (det.abs() > APPROXIMATE_PARALLEL_ROWS).then(|| {
            [
                (region.b[i] * b[1] - a[1] * region.b[k]) / det,
                (a[0] * region.b[k] - region.b[i] * b[0]) / det,
            ]
        })
    };
    (0..m).map(|i| meet((i + m - 1) % m, i)).collect()
}
