//! Exact dense dual simplex for inequality-form LPs `min c'y s.t. G y <= h`.
//!
//! Why hand-written: region exploration solves thousands of small LPs whose
//! right-hand side `h = w + S x` changes with the parameter `x` while `G` and `c`
//! stay fixed. The dual feasible set `{λ >= 0 : G'λ = -c}` does not depend on `x`,
//! so an optimal *basis* (a set of `n` active rows) found at one parameter stays
//! dual feasible everywhere and is the ideal warm start for the next parameter.
//! An interior-point solver (clarabel) has no basis; it is kept as the
//! independent check in [`super::reference`](mod@super::reference).
//!
//! Method: primal simplex on the standard-form dual `min h'λ, G'λ = -c, λ >= 0`,
//! which, seen from the primal, is the dual simplex on the active set:
//! * basis `A` (n row indices), vertex `y = G_A^{-1} h_A`, multipliers
//!   `λ_A = -G_A^{-T} c >= 0` (kept feasible throughout);
//! * the reduced cost of row `j` is its slack `h_j - G_j y`: the most violated
//!   row (scaled by `‖G_j‖`) enters, the ratio test on `λ` picks the leaving row;
//! * no candidate in the ratio test proves primal infeasibility, and the
//!   unbounded dual direction is returned as a Farkas certificate.
//!
//! Phase 1 is avoided by an explicit bounding box `|y_i| <= big` appended to the
//! rows (the caller decides `big`); its rows give a trivially dual feasible start
//! basis. A box row carrying a positive multiplier at the optimum means the box is
//! binding: then either the LP is unbounded below, which a ray certifies
//! ([`InequalityLp::recession_ray`]: `G d <= 0`, `c'd < 0`), or its optimum lies
//! outside the box, which is then enlarged ([`solve_box_free`], [`grown_box`]).
//!
//! Anti-cycling: after a run of degenerate pivots the entering/leaving rules
//! switch to Bland's smallest-index rule until the objective moves again.

use crate::dense::{dot, invert};
use crate::options::{at_least_one, positive, OptionsError};
use crate::tolerances::{
    LP_BASIS_RESIDUAL, LP_BOX_BINDING, LP_PIVOT, LP_PRIMAL, LP_RATIO_TIE, LP_RAY_DESCENT,
    LP_START_DUAL,
};

/// Options of the simplex: tolerances (absolute, on row-normalised data) and limits.
#[derive(Clone, Copy, Debug)]
pub struct SimplexOptions {
    /// A row is violated when its slack is below `-primal_tol`.
    pub primal_tol: f64,
    /// Pivot elements smaller than this are never used.
    pub pivot_tol: f64,
    /// Iteration limit (a safety net; Bland's rule guarantees termination).
    pub max_iter: usize,
    /// Refactorise the basis inverse every this many pivots.
    pub refactor_every: usize,
    /// Degenerate pivots in a row before switching to Bland's rule.
    pub bland_after: usize,
}

impl Default for SimplexOptions {
    fn default() -> Self {
        Self {
            primal_tol: LP_PRIMAL,
            pivot_tol: LP_PIVOT,
            max_iter: 50_000,
            refactor_every: 40,
            bland_after: 25,
        }
    }
}

impl SimplexOptions {
    /// Checks every field: the tolerances finite and > 0, the iteration limit and the
    /// refactorisation period at least 1 (`bland_after` may be 0: Bland's rule at once).
    ///
    /// The simplex's solve functions run millions of times per build and do not check their
    /// options: they are checked where they enter the library, within the options that hold
    /// them ([`MplpOptions::validate`](crate::mplp::MplpOptions::validate)).
    pub(crate) fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "SimplexOptions";
        positive(S, "primal_tol", self.primal_tol)?;
        positive(S, "pivot_tol", self.pivot_tol)?;
        at_least_one(S, "max_iter", self.max_iter as u64)?;
        at_least_one(S, "refactor_every", self.refactor_every as u64)
    }
}

/// The right-hand side `h` of [`InequalityLp`], read one row at a time: the simplex
/// only reads the rows it prices, so an mpLP passes `w + S x` without forming it.
pub(crate) trait RowRhs {
    /// `h_row`.
    fn at(&self, row: usize) -> f64;
}

impl RowRhs for [f64] {
    #[inline]
    fn at(&self, row: usize) -> f64 {
        self[row]
    }
}

/// A parametric right-hand side `h_j = w_j + S_j x` (`S` row-major, `x.len()` columns).
#[derive(Clone, Copy, Debug)]
pub(crate) struct AffineRhs<'a> {
    /// Constant part, one entry per row.
    pub w: &'a [f64],
    /// Parameter coefficients, row-major.
    pub s: &'a [f64],
    /// The parameter.
    pub x: &'a [f64],
}

impl RowRhs for AffineRhs<'_> {
    #[inline]
    fn at(&self, row: usize) -> f64 {
        let nx = self.x.len();
        self.w[row] + dot(&self.s[row * nx..(row + 1) * nx], self.x)
    }
}

/// Consecutive rows priced together, optionally under generator rows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct ScreenSegment {
    /// The rows of the segment.
    pub rows: std::ops::Range<usize>,
    /// Generator rows certifying the segment (empty: the rows are always priced).
    pub generators: std::ops::Range<usize>,
}

/// Row screening for pricing: every row of a segment with generators is a
/// nonnegative combination of those generator rows (right-hand sides included), so
/// when every generator holds at `y`, so does every row of the segment, and pricing
/// skips it. The choice of entering row is unchanged: a skipped row is never
/// violated beyond round-off, so neither the most violated row nor Bland's smallest
/// violated index can be among them.
///
/// Why: the Pólya rows of one robust constraint (hundreds) are such combinations of
/// its few monomial coefficients; far from where the constraint binds the
/// coefficients hold and its rows need not be read.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RowScreen<'a> {
    /// Generator rows, row-major with the LP's `n` columns.
    pub gen_rows: &'a [f64],
    /// Right-hand sides of the generator rows.
    pub gen_h: &'a [f64],
    /// Segments covering the rows `0..m` in order.
    pub segments: &'a [ScreenSegment],
}

impl RowScreen<'_> {
    /// True if every generator of `gens` holds at `y` (slack >= 0).
    #[inline]
    pub(crate) fn holds(&self, gens: std::ops::Range<usize>, y: &[f64]) -> bool {
        let n = y.len();
        gens.into_iter()
            .all(|g| self.gen_h[g] - dot(&self.gen_rows[g * n..(g + 1) * n], y) >= 0.0)
    }

    /// Whether the segments cover `0..m` in order and name existing generators.
    fn is_valid(&self, m: usize, n: usize) -> bool {
        let n_gen = self.gen_h.len();
        let mut next = 0;
        for seg in self.segments {
            if seg.rows.start != next || seg.rows.end < seg.rows.start {
                return false;
            }
            if seg.generators.end > n_gen || seg.generators.end < seg.generators.start {
                return false;
            }
            next = seg.rows.end;
        }
        next == m && self.gen_rows.len() == n_gen * n
    }
}

/// An inequality-form LP `min c'y s.t. G y <= h` with `G` stored row-major.
///
/// `G` and `c` are fixed; `h` is supplied per solve so that one problem serves
/// every parameter value of an mpLP.
#[derive(Clone, Debug)]
pub(crate) struct InequalityLp {
    n: usize,
    rows: Vec<f64>,
    c: Vec<f64>,
    /// Euclidean norm of every row (≥ 1e-300), computed once: the pricing scales slacks by
    /// it, and an mpLP solves the same LP thousands of times.
    row_norms: Vec<f64>,
}

fn row_norms(rows: &[f64], n: usize) -> Vec<f64> {
    if n == 0 {
        return Vec::new();
    }
    rows.chunks(n)
        // Guard, not a tolerance: 1e-300 only keeps a zero row's norm from being a divisor.
        // Guard, not a tolerance: 1e-300 only keeps a zero row's norm from being a divisor.
        .map(|r| r.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300))
        .collect()
}

/// Result of one solve.
#[derive(Clone, Debug)]
pub(crate) enum SimplexOutcome {
    /// Optimal vertex with its basis.
    Optimal(OptimalBasis),
    /// No `y` satisfies `G y <= h`; `ray >= 0` (length m) has `G'ray = 0`, `h'ray < 0`.
    Infeasible { ray: Vec<f64> },
    /// The start basis given was not dual feasible or was singular.
    BadStart,
    /// Iteration limit or numerical breakdown.
    Failed(String),
}

/// An optimal basis of [`InequalityLp`].
#[derive(Clone, Debug)]
pub(crate) struct OptimalBasis {
    /// Active rows, in basis order (`basis[i]` is the i-th row of `G_A`).
    pub basis: Vec<usize>,
    /// Primal vertex `y = G_A^{-1} h_A`.
    pub y: Vec<f64>,
    /// Multipliers of the active rows (`lambda[i]` belongs to `basis[i]`).
    pub lambda: Vec<f64>,
    /// Objective value `c'y`.
    pub value: f64,
    /// Number of pivots performed.
    pub pivots: usize,
}

impl InequalityLp {
    /// Build from dense rows (each of length `c.len()`).
    pub(crate) fn new(c: &[f64], rows: &[Vec<f64>]) -> Self {
        let n = c.len();
        let mut flat = Vec::with_capacity(rows.len() * n);
        for r in rows {
            debug_assert_eq!(r.len(), n);
            flat.extend_from_slice(r);
        }
        Self {
            n,
            row_norms: row_norms(&flat, n),
            rows: flat,
            c: c.to_vec(),
        }
    }

    /// Build from a flat row-major matrix with `c.len()` columns.
    pub(crate) fn from_flat(c: &[f64], rows: Vec<f64>) -> Self {
        debug_assert_eq!(rows.len() % c.len().max(1), 0);
        Self {
            n: c.len(),
            row_norms: row_norms(&rows, c.len()),
            rows,
            c: c.to_vec(),
        }
    }

    /// Number of rows.
    pub(crate) fn num_rows(&self) -> usize {
        self.rows.len().checked_div(self.n).unwrap_or(0)
    }

    /// Row `i` of `G`.
    pub(crate) fn row(&self, i: usize) -> &[f64] {
        &self.rows[i * self.n..(i + 1) * self.n]
    }

    /// The rows `m..m+2n` that a bounding box `|y_i| <= big` would occupy when
    /// appended with [`Self::with_bounding_box`]; returns the start basis that is
    /// dual feasible for any `h`.
    pub(crate) fn box_start_basis(&self, first_box_row: usize) -> Vec<usize> {
        // Row first_box_row + 2i is  y_i <= big, +2i+1 is -y_i <= big.
        (0..self.n)
            .map(|i| {
                if self.c[i] < 0.0 {
                    first_box_row + 2 * i
                } else {
                    first_box_row + 2 * i + 1
                }
            })
            .collect()
    }

    /// Copy of the LP with the `2n` bounding-box rows `±y_i <= ·` appended
    /// (their right-hand side is part of `h`).
    pub(crate) fn with_bounding_box(&self) -> Self {
        let mut rows = self.rows.clone();
        for i in 0..self.n {
            for sign in [1.0, -1.0] {
                let start = rows.len();
                rows.resize(start + self.n, 0.0);
                rows[start + i] = sign;
            }
        }
        Self {
            n: self.n,
            row_norms: row_norms(&rows, self.n),
            rows,
            c: self.c.clone(),
        }
    }

    /// A ray of `min c'y s.t. G_i y <= h_i` over the first `rows` rows: a direction `d`
    /// (largest entry ±1) with `G_i d <= 0` for every row and `c'd < 0`, along which
    /// the LP is unbounded below wherever it is feasible, whatever `h`; None when there
    /// is none (the LP is then bounded below wherever it is feasible). Found by the LP
    /// `min c'd s.t. G_i d / ‖G_i‖ <= 0, |d_j| <= 1`, and verified row by row.
    pub(crate) fn recession_ray(&self, rows: usize, settings: &SimplexOptions) -> Option<Vec<f64>> {
        let n = self.n;
        let mut flat = Vec::with_capacity((rows + 2 * n) * n);
        for i in 0..rows {
            flat.extend(self.row(i).iter().map(|v| v / self.row_norms[i]));
        }
        let (out, _) = solve_boxed_flat(&self.c, flat, &vec![0.0; rows], 1.0, settings);
        let SimplexOutcome::Optimal(opt) = out else {
            return None;
        };
        let largest = opt.y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if largest == 0.0 {
            return None;
        }
        let d: Vec<f64> = opt.y.iter().map(|v| v / largest).collect();
        let c_norm: f64 = self.c.iter().map(|v| v.abs()).sum();
        let descends = dot(&self.c, &d) < -LP_RAY_DESCENT * c_norm;
        let recedes =
            (0..rows).all(|i| dot(self.row(i), &d) <= settings.primal_tol * self.row_norms[i]);
        (descends && recedes).then_some(d)
    }

    /// How far from the origin the hyperplanes `G_i y = h_i` of the first `rows` rows
    /// lie at most (`max |h_i| / ‖G_i‖`): the scale of the problem's own data, which a
    /// bounding box must exceed.
    pub(crate) fn reach<H: RowRhs + ?Sized>(&self, rows: usize, h: &H) -> f64 {
        (0..rows).fold(0.0f64, |r, i| r.max(h.at(i).abs() / self.row_norms[i]))
    }

    /// Slack `h_j - G_j y` of every row.
    #[cfg(test)]
    pub(crate) fn slacks(&self, h: &[f64], y: &[f64]) -> Vec<f64> {
        (0..self.num_rows())
            .map(|j| h[j] - dot(self.row(j), y))
            .collect()
    }

    /// Solve for right-hand side `h`, starting from a dual feasible `start` basis.
    pub(crate) fn solve(
        &self,
        h: &[f64],
        start: &[usize],
        settings: &SimplexOptions,
    ) -> SimplexOutcome {
        let all = [ScreenSegment {
            rows: 0..self.num_rows(),
            generators: 0..0,
        }];
        let screen = RowScreen {
            gen_rows: &[],
            gen_h: &[],
            segments: &all,
        };
        Solver::new(self, h, screen, settings).run(start)
    }

    /// [`Self::solve`] with a right-hand side read row by row and pricing screened by
    /// `screen` (see [`RowScreen`]); the pivots are the same as without the screen.
    pub(crate) fn solve_screened<H: RowRhs + ?Sized>(
        &self,
        h: &H,
        screen: RowScreen<'_>,
        start: &[usize],
        settings: &SimplexOptions,
    ) -> SimplexOutcome {
        if !screen.is_valid(self.num_rows(), self.n) {
            return SimplexOutcome::Failed("row screen does not match the LP".into());
        }
        Solver::new(self, h, screen, settings).run(start)
    }
}

/// Working state of one solve.
struct Solver<'a, H: RowRhs + ?Sized> {
    lp: &'a InequalityLp,
    h: &'a H,
    screen: RowScreen<'a>,
    settings: &'a SimplexOptions,
    row_norms: &'a [f64],
    /// Active rows; membership is tested on this short list (n entries) rather than
    /// an m-entry flag vector, which would cost an allocation per solve.
    basis: Vec<usize>,
    /// `W = G_A^{-1}` (n × n, column-major: entry (i, k) at `i + k n`).
    inv: Vec<f64>,
    /// Scratch for the basis matrix `G_A` (row-major) during refactorisation.
    basis_matrix: Vec<f64>,
    y: Vec<f64>,
    lambda: Vec<f64>,
}

impl<'a, H: RowRhs + ?Sized> Solver<'a, H> {
    fn new(
        lp: &'a InequalityLp,
        h: &'a H,
        screen: RowScreen<'a>,
        settings: &'a SimplexOptions,
    ) -> Self {
        Self {
            lp,
            h,
            screen,
            settings,
            row_norms: &lp.row_norms,
            basis: Vec::new(),
            inv: vec![0.0; lp.n * lp.n],
            basis_matrix: vec![0.0; lp.n * lp.n],
            y: vec![0.0; lp.n],
            lambda: vec![0.0; lp.n],
        }
    }

    /// Recompute `W`, `y`, `λ` from the current basis. Returns false if singular.
    fn refactor(&mut self) -> bool {
        let n = self.lp.n;
        for (i, &row) in self.basis.iter().enumerate() {
            self.basis_matrix[i * n..(i + 1) * n].copy_from_slice(self.lp.row(row));
        }
        let g = &self.basis_matrix;
        if !invert(g, n, &mut self.inv) {
            return false;
        }
        let inv = &self.inv;
        // Residual check ‖G W − I‖∞ guards against a numerically singular basis.
        let mut worst = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let mut s = 0.0;
                for k in 0..n {
                    s += g[i * n + k] * inv[k + j * n];
                }
                let target = if i == j { 1.0 } else { 0.0 };
                worst = worst.max((s - target).abs());
            }
        }
        if worst > LP_BASIS_RESIDUAL {
            return false;
        }
        self.recompute_primal_dual();
        true
    }

    fn recompute_primal_dual(&mut self) {
        let n = self.lp.n;
        // y = W h_A ; λ = -Wᵀ c
        for i in 0..n {
            let mut s = 0.0;
            for (k, &row) in self.basis.iter().enumerate() {
                s += self.inv[i + k * n] * self.h.at(row);
            }
            self.y[i] = s;
        }
        for k in 0..n {
            let mut s = 0.0;
            for i in 0..n {
                s += self.inv[i + k * n] * self.lp.c[i];
            }
            self.lambda[k] = -s;
        }
    }

    fn run(mut self, start: &[usize]) -> SimplexOutcome {
        let n = self.lp.n;
        let m = self.lp.num_rows();
        if start.len() != n || start.iter().any(|&r| r >= m) {
            return SimplexOutcome::BadStart;
        }
        self.basis = start.to_vec();
        for (i, r) in self.basis.iter().enumerate() {
            if self.basis[..i].contains(r) {
                return SimplexOutcome::BadStart;
            }
        }
        if !self.refactor() {
            return SimplexOutcome::BadStart;
        }
        let lam_scale = self.lp.c.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        if self.lambda.iter().any(|&l| l < -LP_START_DUAL * lam_scale) {
            return SimplexOutcome::BadStart;
        }

        let mut pivots = 0usize;
        let mut degenerate_run = 0usize;
        let mut since_refactor = 0usize;
        let mut d = vec![0.0; n];
        loop {
            if pivots >= self.settings.max_iter {
                return SimplexOutcome::Failed(format!(
                    "simplex iteration limit ({}) reached",
                    self.settings.max_iter
                ));
            }
            let bland = degenerate_run >= self.settings.bland_after;
            // Entering row: most violated scaled slack (or smallest violated index under Bland).
            let mut enter = None;
            let mut best = -self.settings.primal_tol;
            'pricing: for seg in self.screen.segments {
                if !seg.generators.is_empty() && self.screen.holds(seg.generators.clone(), &self.y)
                {
                    continue;
                }
                let rows = self.lp.rows[seg.rows.start * n..seg.rows.end * n]
                    .chunks_exact(n.max(1))
                    .zip(&self.row_norms[seg.rows.clone()]);
                for (j, (row, &norm)) in seg.rows.clone().zip(rows) {
                    let slack = (self.h.at(j) - dot(row, &self.y)) / norm;
                    if slack < best && !self.basis.contains(&j) {
                        enter = Some(j);
                        if bland {
                            break 'pricing;
                        }
                        best = slack;
                    }
                }
            }
            let Some(j) = enter else {
                // Final clean refactorisation so the returned data is accurate.
                if since_refactor > 0 && !self.refactor() {
                    return SimplexOutcome::Failed("singular basis at optimum".into());
                }
                let value = dot(&self.lp.c, &self.y);
                return SimplexOutcome::Optimal(OptimalBasis {
                    basis: self.basis,
                    y: self.y,
                    lambda: self.lambda,
                    value,
                    pivots,
                });
            };
            // d = Wᵀ g_j : expresses row j in the basis rows (g_j = Σ d_k g_{A_k}).
            let gj = self.lp.row(j);
            for (k, dk) in d.iter_mut().enumerate() {
                let mut s = 0.0;
                for (i, &gv) in gj.iter().enumerate() {
                    s += self.inv[i + k * n] * gv;
                }
                *dk = s;
            }
            // Ratio test: moving λ along e_j − d keeps λ_A − t d >= 0.
            let mut leave: Option<usize> = None;
            let mut best_ratio = f64::INFINITY;
            for k in 0..n {
                if d[k] > self.settings.pivot_tol {
                    let ratio = self.lambda[k].max(0.0) / d[k];
                    let better = match leave {
                        None => true,
                        Some(l) => {
                            if ratio < best_ratio - LP_RATIO_TIE {
                                true
                            } else if ratio <= best_ratio + LP_RATIO_TIE {
                                // Ties: Bland picks the smallest row index; otherwise the largest pivot.
                                if bland {
                                    self.basis[k] < self.basis[l]
                                } else {
                                    d[k] > d[l]
                                }
                            } else {
                                false
                            }
                        }
                    };
                    if better {
                        leave = Some(k);
                        best_ratio = best_ratio.min(ratio);
                    }
                }
            }
            let Some(p) = leave else {
                // Dual unbounded ⇒ primal infeasible. Ray: r_j = 1, r_A = −d.
                let mut ray = vec![0.0; m];
                ray[j] = 1.0;
                for k in 0..n {
                    ray[self.basis[k]] = (-d[k]).max(0.0);
                }
                return SimplexOutcome::Infeasible { ray };
            };
            if best_ratio <= LP_RATIO_TIE {
                degenerate_run += 1;
            } else {
                degenerate_run = 0;
            }
            // Basis change: row basis[p] leaves, j enters.
            self.basis[p] = j;
            pivots += 1;
            since_refactor += 1;
            if since_refactor >= self.settings.refactor_every {
                if !self.refactor() {
                    return SimplexOutcome::Failed("basis became singular".into());
                }
                since_refactor = 0;
            } else {
                self.rank_one_update(p, &d);
            }
        }
    }

    /// Replace row `p` of `G_A` by the entering row: `W ← W − W[:,p] (dᵀ − e_pᵀ) / d_p`.
    fn rank_one_update(&mut self, p: usize, d: &[f64]) {
        let n = self.lp.n;
        let dp = d[p];
        let col_p: Vec<f64> = (0..n).map(|i| self.inv[i + p * n] / dp).collect();
        for (k, &dk) in d.iter().enumerate().take(n) {
            let coef = if k == p { dk - 1.0 } else { dk };
            if coef == 0.0 {
                continue;
            }
            for (i, &cp) in col_p.iter().enumerate() {
                self.inv[i + k * n] -= cp * coef;
            }
        }
        self.recompute_primal_dual();
    }
}

/// Convenience: solve `min c'y s.t. G y <= h` from scratch with a bounding box
/// `|y_i| <= big`. Returns the outcome on the boxed problem together with a flag
/// telling whether the box carries a positive multiplier (⇒ treat as unbounded).
pub(crate) fn solve_boxed(
    c: &[f64],
    rows: &[Vec<f64>],
    h: &[f64],
    big: f64,
    settings: &SimplexOptions,
) -> (SimplexOutcome, bool) {
    let mut flat = Vec::with_capacity((rows.len() + 2 * c.len()) * c.len());
    for r in rows {
        flat.extend_from_slice(r);
    }
    solve_boxed_flat(c, flat, h, big, settings)
}

/// [`solve_boxed`] with the rows given as one row-major buffer (no per-row
/// allocation; the buffer is reused for the box rows).
pub(crate) fn solve_boxed_flat(
    c: &[f64],
    mut flat: Vec<f64>,
    h: &[f64],
    big: f64,
    settings: &SimplexOptions,
) -> (SimplexOutcome, bool) {
    let n = c.len();
    let m = flat.len().checked_div(n).unwrap_or(0);
    for i in 0..n {
        for sign in [1.0, -1.0] {
            let start = flat.len();
            flat.resize(start + n, 0.0);
            flat[start + i] = sign;
        }
    }
    let lp = InequalityLp::from_flat(c, flat);
    let mut hh = Vec::with_capacity(m + 2 * n);
    hh.extend_from_slice(&h[..m]);
    hh.resize(m + 2 * n, big);
    let start = lp.box_start_basis(m);
    let out = lp.solve(&hh, &start, settings);
    let box_binding = match &out {
        SimplexOutcome::Optimal(b) => b
            .basis
            .iter()
            .zip(&b.lambda)
            .any(|(&r, &l)| r >= m && l > LP_BOX_BINDING),
        _ => false,
    };
    (out, box_binding)
}

/// Times a binding box without a ray is enlarged before [`solve_box_free`] (and the
/// mpLP exploration) give up.
pub(crate) const MAX_BOX_GROWTHS: usize = 4;

/// The box after `big` was found binding at an optimum of an LP without a ray (so
/// its optimum lies outside): ten times the larger of `big` and the reach of the
/// problem's rows ([`InequalityLp::reach`]).
pub(crate) fn grown_box(big: f64, reach: f64) -> f64 {
    10.0 * big.max(reach)
}

/// `min c'y s.t. G y <= h` with the bounding box only a device of the method: where
/// the box `|y_i| <= big` binds at the optimum, `Err(ray)` if the LP is unbounded
/// below (see [`InequalityLp::recession_ray`]), otherwise the box is enlarged
/// ([`grown_box`]) and the LP solved again, at most [`MAX_BOX_GROWTHS`] times. An
/// outcome that is `Optimal` has the box slack.
pub(crate) fn solve_box_free(
    c: &[f64],
    rows: &[Vec<f64>],
    h: &[f64],
    big: f64,
    settings: &SimplexOptions,
) -> Result<SimplexOutcome, Vec<f64>> {
    let mut big = big;
    for _ in 0..=MAX_BOX_GROWTHS {
        let (out, binding) = solve_boxed(c, rows, h, big, settings);
        if !binding {
            return Ok(out);
        }
        let lp = InequalityLp::new(c, rows);
        if let Some(ray) = lp.recession_ray(rows.len(), settings) {
            return Err(ray);
        }
        big = grown_box(big, lp.reach(rows.len(), h));
    }
    Ok(SimplexOutcome::Failed(format!(
        "the bounding box |y| <= {big:e} still binds although the LP has no ray"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lp::reference::{solve_lp, LpOutcome};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_lp(rng: &mut ChaCha8Rng, n: usize, m: usize) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>) {
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let rows: Vec<Vec<f64>> = (0..m)
            .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        // Feasible by construction: a random point with positive slack.
        let y0: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let h = rows
            .iter()
            .map(|r| dot(r, &y0) + rng.random_range(0.0..1.0))
            .collect();
        (c, rows, h)
    }

    #[test]
    fn matches_clarabel_on_random_bounded_lps() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let settings = SimplexOptions::default();
        let mut compared = 0;
        for trial in 0..200 {
            let n = 2 + trial % 6;
            let m = n + 3 + trial % 17;
            let (c, mut rows, mut h) = random_lp(&mut rng, n, m);
            // Box so both solvers see a bounded problem.
            for i in 0..n {
                for s in [1.0, -1.0] {
                    let mut r = vec![0.0; n];
                    r[i] = s;
                    rows.push(r);
                    h.push(3.0);
                }
            }
            let (out, binding) = solve_boxed(&c, &rows, &h, 1e6, &settings);
            assert!(!binding);
            let SimplexOutcome::Optimal(opt) = out else {
                panic!("trial {trial}: {out:?}")
            };
            let LpOutcome::Optimal { value, .. } = solve_lp(&c, &rows, &h, &[], &[]) else {
                panic!("reference failed on trial {trial}")
            };
            assert!(
                (opt.value - value).abs() <= 1e-7 * (1.0 + value.abs()),
                "trial {trial}: simplex {} vs clarabel {}",
                opt.value,
                value
            );
            let lp = InequalityLp::new(&c, &rows);
            assert!(lp.slacks(&h, &opt.y).iter().all(|&s| s >= -1e-8));
            compared += 1;
        }
        assert_eq!(compared, 200);
    }

    #[test]
    fn detects_infeasibility_with_valid_farkas_ray() {
        // y1 + y2 <= -1, -y1 <= 0, -y2 <= 0 : infeasible.
        let rows = vec![vec![1.0, 1.0], vec![-1.0, 0.0], vec![0.0, -1.0]];
        let h = vec![-1.0, 0.0, 0.0];
        let (out, _) = solve_boxed(&[1.0, 1.0], &rows, &h, 1e6, &SimplexOptions::default());
        let SimplexOutcome::Infeasible { ray } = out else {
            panic!("expected infeasible, got {out:?}")
        };
        // Ray over the boxed rows: G'r = 0, h'r < 0, r >= 0.
        let lp = InequalityLp::new(&[1.0, 1.0], &rows).with_bounding_box();
        let mut hh = h.clone();
        hh.resize(7, 1e6);
        assert!(ray.iter().all(|&r| r >= 0.0));
        for col in 0..2 {
            let s: f64 = (0..lp.num_rows()).map(|j| ray[j] * lp.row(j)[col]).sum();
            assert!(s.abs() < 1e-12);
        }
        assert!(dot(&ray, &hh) < 0.0);
    }

    #[test]
    fn reports_binding_box_for_unbounded_lp() {
        // min -y1 s.t. y2 <= 1 : unbounded in y1.
        let rows = vec![vec![0.0, 1.0]];
        let (out, binding) =
            solve_boxed(&[-1.0, 0.0], &rows, &[1.0], 1e6, &SimplexOptions::default());
        assert!(matches!(out, SimplexOutcome::Optimal(_)));
        assert!(binding);
    }

    #[test]
    fn survives_highly_degenerate_lp() {
        // Many identical / parallel rows through the optimum (primal degeneracy)
        // and a cost parallel to a face (dual degeneracy).
        let mut rows = Vec::new();
        let mut h = Vec::new();
        for k in 0..30 {
            let t = k as f64 / 29.0;
            rows.push(vec![t, 1.0 - t, 0.0]);
            h.push(1.0);
            rows.push(vec![1.0, 1.0, 0.0]);
            h.push(1.0);
        }
        rows.push(vec![0.0, 0.0, 1.0]);
        h.push(0.0);
        rows.push(vec![0.0, 0.0, -1.0]);
        h.push(0.0);
        let c = [-1.0, -1.0, 0.0];
        let (out, binding) = solve_boxed(&c, &rows, &h, 1e6, &SimplexOptions::default());
        let SimplexOutcome::Optimal(opt) = out else {
            panic!("{out:?}")
        };
        assert!(!binding);
        assert!((opt.value + 1.0).abs() < 1e-9);
    }

    #[test]
    fn warm_start_from_previous_basis() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (c, mut rows, h) = random_lp(&mut rng, 4, 20);
        for i in 0..4 {
            for s in [1.0, -1.0] {
                let mut r = vec![0.0; 4];
                r[i] = s;
                rows.push(r);
            }
        }
        let mut h = h;
        h.resize(28, 3.0);
        let lp = InequalityLp::new(&c, &rows).with_bounding_box();
        let mut hh = h.clone();
        hh.resize(36, 1e6);
        let start = lp.box_start_basis(28);
        let SimplexOutcome::Optimal(a) = lp.solve(&hh, &start, &SimplexOptions::default()) else {
            panic!()
        };
        // Perturb h slightly: the old basis is a valid warm start and needs few pivots.
        for v in hh.iter_mut().take(20) {
            *v += 0.01;
        }
        let SimplexOutcome::Optimal(b) = lp.solve(&hh, &a.basis, &SimplexOptions::default()) else {
            panic!()
        };
        let SimplexOutcome::Optimal(cold) = lp.solve(&hh, &start, &SimplexOptions::default())
        else {
            panic!()
        };
        assert!((b.value - cold.value).abs() < 1e-9);
        assert!(b.pivots <= cold.pivots);
    }

    /// `(c, rows, h, generator rows, generator h, segments)`.
    type ScreenedLp = (
        Vec<f64>,
        Vec<Vec<f64>>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        Vec<ScreenSegment>,
    );

    /// Random LP whose rows come in groups, each row a nonnegative combination of its
    /// group's generator rows (right-hand side included), plus the bounding box rows.
    fn screened_lp(rng: &mut ChaCha8Rng, n: usize) -> ScreenedLp {
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let y0: Vec<f64> = (0..n).map(|_| rng.random_range(-0.5..0.5)).collect();
        let (mut rows, mut h, mut gen_rows, mut gen_h, mut segments) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for group in 0..12 {
            let n_gen = 2 + group % 3;
            let g0 = gen_h.len();
            let mut gens = Vec::new();
            for _ in 0..n_gen {
                let r: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let hv = dot(&r, &y0) + rng.random_range(0.05..1.5);
                gen_rows.extend_from_slice(&r);
                gen_h.push(hv);
                gens.push((r, hv));
            }
            let r0 = rows.len();
            for _ in 0..25 {
                let mu: Vec<f64> = (0..n_gen).map(|_| rng.random_range(0.0..1.0)).collect();
                let row: Vec<f64> = (0..n)
                    .map(|i| gens.iter().zip(&mu).map(|((r, _), m)| m * r[i]).sum())
                    .collect();
                h.push(gens.iter().zip(&mu).map(|((_, hv), m)| m * hv).sum());
                rows.push(row);
            }
            segments.push(ScreenSegment {
                rows: r0..rows.len(),
                generators: g0..gen_h.len(),
            });
        }
        let r0 = rows.len();
        for i in 0..n {
            for s in [1.0, -1.0] {
                let mut r = vec![0.0; n];
                r[i] = s;
                rows.push(r);
                h.push(2.0);
            }
        }
        // The bounding box rows are loose (always priced).
        segments.push(ScreenSegment {
            rows: r0..rows.len() + 2 * n,
            generators: 0..0,
        });
        (c, rows, h, gen_rows, gen_h, segments)
    }

    #[test]
    fn screened_pricing_takes_the_same_pivots() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let settings = SimplexOptions::default();
        for trial in 0..100 {
            let n = 2 + trial % 5;
            let (c, rows, mut h, gen_rows, gen_h, segments) = screened_lp(&mut rng, n);
            let lp = InequalityLp::new(&c, &rows).with_bounding_box();
            let m = rows.len();
            h.resize(m + 2 * n, 1e6);
            let start = lp.box_start_basis(m);
            let screen = RowScreen {
                gen_rows: &gen_rows,
                gen_h: &gen_h,
                segments: &segments,
            };
            let plain = lp.solve(&h, &start, &settings);
            let screened = lp.solve_screened(&h[..], screen, &start, &settings);
            match (plain, screened) {
                (SimplexOutcome::Optimal(a), SimplexOutcome::Optimal(b)) => {
                    assert_eq!(a.basis, b.basis, "trial {trial}");
                    assert_eq!(a.pivots, b.pivots, "trial {trial}");
                    assert_eq!(a.y, b.y, "trial {trial}");
                }
                (a, b) => panic!("trial {trial}: {a:?} vs {b:?}"),
            }
        }
    }

    #[test]
    fn screen_is_really_used_and_checked() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 3;
        let (c, rows, mut h, gen_rows, gen_h, segments) = screened_lp(&mut rng, n);
        let lp = InequalityLp::new(&c, &rows).with_bounding_box();
        let m = rows.len();
        h.resize(m + 2 * n, 1e6);
        let start = lp.box_start_basis(m);
        let settings = SimplexOptions::default();
        let SimplexOutcome::Optimal(truth) = lp.solve(&h, &start, &settings) else {
            panic!()
        };
        // Generators that always hold (h = +inf) skip every group: the screened solve then
        // ignores the rows the optimum depends on and ends at another vertex.
        let lying = vec![f64::INFINITY; gen_h.len()];
        let screen = RowScreen {
            gen_rows: &gen_rows,
            gen_h: &lying,
            segments: &segments,
        };
        let SimplexOutcome::Optimal(wrong) = lp.solve_screened(&h[..], screen, &start, &settings)
        else {
            panic!()
        };
        assert!(wrong.value < truth.value - 1e-6);
        // Segments that do not cover the rows are refused.
        let short = &segments[..segments.len() - 1];
        let screen = RowScreen {
            gen_rows: &gen_rows,
            gen_h: &gen_h,
            segments: short,
        };
        assert!(matches!(
            lp.solve_screened(&h[..], screen, &start, &settings),
            SimplexOutcome::Failed(_)
        ));
    }

    #[test]
    fn affine_rhs_matches_formed_rhs() {
        let w = [1.0, -2.0, 0.5];
        let s = [1.0, 2.0, -1.0, 0.0, 0.25, 4.0];
        let x = [0.5, -1.0];
        let rhs = AffineRhs {
            w: &w,
            s: &s,
            x: &x,
        };
        let formed: Vec<f64> = (0..3)
            .map(|j| w[j] + s[2 * j] * x[0] + s[2 * j + 1] * x[1])
            .collect();
        for (j, f) in formed.iter().enumerate() {
            assert_eq!(rhs.at(j), *f);
        }
    }

    #[test]
    fn a_ray_is_found_only_where_the_lp_is_unbounded() {
        let settings = SimplexOptions::default();
        // min −y1 s.t. −y1 <= 0, y2 <= 1, −y2 <= 1: unbounded along (1, 0).
        let rows = vec![vec![-1.0, 0.0], vec![0.0, 1.0], vec![0.0, -1.0]];
        let lp = InequalityLp::new(&[-1.0, 0.0], &rows);
        assert_eq!(lp.recession_ray(3, &settings), Some(vec![1.0, 0.0]));
        // With y1 + y2 <= 5 it is bounded: no ray, and the box grows until it is slack.
        let mut bounded = rows.clone();
        bounded.push(vec![1.0, 1.0]);
        let lp = InequalityLp::new(&[-1.0, 0.0], &bounded);
        assert_eq!(lp.recession_ray(4, &settings), None);
        let h = [0.0, 1.0, 1.0, 5e7];
        let (_, binding) = solve_boxed(&[-1.0, 0.0], &bounded, &h, 1e7, &settings);
        assert!(binding, "the optimum y1 = 5e7 + 1 lies outside the 1e7 box");
        match solve_box_free(&[-1.0, 0.0], &bounded, &h, 1e7, &settings) {
            Ok(SimplexOutcome::Optimal(opt)) => {
                assert!((opt.y[0] - (5e7 + 1.0)).abs() < 1e-6, "{:?}", opt.y)
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            solve_box_free(&[-1.0, 0.0], &rows, &h[..3], 1e7, &settings).unwrap_err(),
            vec![1.0, 0.0]
        );
        // The reach is the farthest row boundary from the origin.
        assert_eq!(lp.reach(4, &h[..]), 5e7 / 2f64.sqrt());
    }
}
