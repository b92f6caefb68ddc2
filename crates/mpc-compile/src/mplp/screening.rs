//! Row screening: groups of mpLP rows certified by a few generator rows.
//!
//! A Pólya-expanded robust constraint gives hundreds of rows (792 for nθ = 6, degree
//! 2, Np = 5), each a nonnegative combination of the constraint's few monomial
//! coefficients (21 there). Wherever those coefficients hold, every row of the group
//! holds, so the simplex pricing and the critical-region construction can skip the
//! group after checking its generators. Away from where a constraint binds that is
//! the common case, and it turns passes over 10⁶ rows into passes over 10⁴.
//!
//! Screening never changes a result: the simplex takes the same pivots (a skipped
//! row is never violated), and a region is cut by exactly the rows that can cut it
//! (a group is skipped only when its generators hold on a set containing the region).

use std::ops::Range;

use crate::dense::dot;
use crate::lp::simplex::{RowScreen, ScreenSegment};

/// Generator rows of one group, in the mpLP's form `g z <= w + s x`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeneratorRows {
    /// Decision coefficients, one row per generator (nz each).
    pub g: Vec<Vec<f64>>,
    /// Right-hand side constants.
    pub w: Vec<f64>,
    /// Right-hand side parameter coefficients (nx each).
    pub s: Vec<Vec<f64>>,
}

/// Which inequality rows of an mpLP are certified by which generators.
///
/// Contract (the caller's): every row `i` with `row_group[i] == Some(k)` is a
/// nonnegative combination of the rows of `groups[k]` with a looser constant, i.e.
/// `(G_i, S_i) = Σ_j μ_j (g_j, s_j)` and `w_i >= Σ_j μ_j w_j` with `μ >= 0`, so that
/// for every `(z, x)` the row holds whenever all generators of `k` hold. (The
/// looser constant arises when the rows of one constraint at several disturbance
/// vertices are merged: the tightest constant is kept for the row and for each
/// generator, and a minimum of sums is at least the sum of minima.) A screening that breaks the contract gives
/// wrong regions; [`RowScreening::check_dimensions`] checks only dimensions.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RowScreening {
    /// Generator rows of every group.
    pub groups: Vec<GeneratorRows>,
    /// Group of every inequality row (`None`: always examined).
    pub row_group: Vec<Option<usize>>,
}

/// Why a [`RowScreening`] does not fit an mpLP ([`RowScreening::check_dimensions`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScreeningError {
    /// `row_group` does not have one entry per inequality row.
    #[error("row_group has {found} entries for {rows} rows")]
    RowGroupLength {
        /// Entries of `row_group`.
        found: usize,
        /// Inequality rows of the mpLP.
        rows: usize,
    },
    /// A row names a group past the end of `groups`.
    #[error("row group {0} does not exist")]
    MissingGroup(usize),
    /// A group's `g`, `w` and `s` disagree in rows, or a row has the wrong length.
    #[error("generator group {0} has inconsistent dimensions")]
    Dimensions(usize),
    /// A group has a NaN or an infinity.
    #[error("generator group {0} has a non-finite entry")]
    NotFinite(usize),
}

impl RowScreening {
    /// Check the dimensions against an mpLP with `m` inequality rows, `nz` decision
    /// variables and `nx` parameters.
    pub(crate) fn check_dimensions(
        &self,
        m: usize,
        nz: usize,
        nx: usize,
    ) -> Result<(), ScreeningError> {
        if self.row_group.len() != m {
            return Err(ScreeningError::RowGroupLength {
                found: self.row_group.len(),
                rows: m,
            });
        }
        if let Some(&k) = self
            .row_group
            .iter()
            .flatten()
            .find(|&&k| k >= self.groups.len())
        {
            return Err(ScreeningError::MissingGroup(k));
        }
        for (k, gr) in self.groups.iter().enumerate() {
            let rows = gr.g.len();
            if gr.w.len() != rows
                || gr.s.len() != rows
                || gr.g.iter().any(|r| r.len() != nz)
                || gr.s.iter().any(|r| r.len() != nx)
            {
                return Err(ScreeningError::Dimensions(k));
            }
            let finite = gr.g.iter().chain(&gr.s).flatten().chain(&gr.w);
            if finite.into_iter().any(|v| !v.is_finite()) {
                return Err(ScreeningError::NotFinite(k));
            }
        }
        Ok(())
    }
}

/// The screening in the solver's internal row order: flat generator rows (scaled by
/// their largest entry; a positive scaling keeps the sign tests) and segments over
/// every internal row, box rows included.
pub(super) struct Screen {
    nz: usize,
    nx: usize,
    gen_g: Vec<f64>,
    gen_w: Vec<f64>,
    gen_s: Vec<f64>,
    segments: Vec<ScreenSegment>,
}

impl Screen {
    /// `group_of[r]` is the group of internal row `r` (`None`: examined always).
    pub(super) fn new(
        screening: Option<&RowScreening>,
        group_of: &[Option<usize>],
        nz: usize,
        nx: usize,
    ) -> Self {
        let mut screen = Self {
            nz,
            nx,
            gen_g: Vec::new(),
            gen_w: Vec::new(),
            gen_s: Vec::new(),
            segments: Vec::new(),
        };
        // Generators of every group, flat, in group order.
        let mut gen_range: Vec<Range<usize>> = Vec::new();
        for gr in screening.map_or(&[][..], |s| &s.groups[..]) {
            let start = screen.gen_w.len();
            for ((g, &w), s) in gr.g.iter().zip(&gr.w).zip(&gr.s) {
                let scale = g
                    .iter()
                    .chain(s)
                    .fold(w.abs(), |a, v| a.max(v.abs()))
                    .max(f64::MIN_POSITIVE);
                screen.gen_g.extend(g.iter().map(|v| v / scale));
                screen.gen_w.push(w / scale);
                screen.gen_s.extend(s.iter().map(|v| v / scale));
            }
            gen_range.push(start..screen.gen_w.len());
        }
        // Maximal runs of rows with the same group.
        let mut start = 0;
        for r in 1..=group_of.len() {
            if r == group_of.len() || group_of[r] != group_of[start] {
                screen.segments.push(ScreenSegment {
                    rows: start..r,
                    generators: group_of[start].map_or(0..0, |k| gen_range[k].clone()),
                });
                start = r;
            }
        }
        screen
    }

    /// Segments over the internal rows, in order.
    pub(super) fn segments(&self) -> &[ScreenSegment] {
        &self.segments
    }

    /// Right-hand sides `w + S x` of every generator at `x`.
    pub(super) fn generator_rhs(&self, x: &[f64]) -> Vec<f64> {
        self.gen_w
            .iter()
            .zip(self.gen_s.chunks_exact(self.nx.max(1)))
            .map(|(w, s)| w + dot(s, x))
            .collect()
    }

    /// The simplex view of the screen for generator right-hand sides `gen_h`.
    pub(super) fn for_simplex<'a>(&'a self, gen_h: &'a [f64]) -> RowScreen<'a> {
        RowScreen {
            gen_rows: &self.gen_g,
            gen_h,
            segments: &self.segments,
        }
    }

    /// Slack forms of generators `gens` along the law `z = K x + k` (`gain_columns[c]`
    /// is column c of K): generator j holds at x iff `rhs[j] − coeff_j · x >= 0`.
    /// Returns `(coeff` flat, nx each`, rhs)`.
    pub(super) fn forms_along_law(
        &self,
        gens: Range<usize>,
        gain_columns: &[Vec<f64>],
        offset: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let (nz, nx) = (self.nz, self.nx);
        let mut coeff = Vec::with_capacity(gens.len() * nx);
        let mut rhs = Vec::with_capacity(gens.len());
        for j in gens {
            let g = &self.gen_g[j * nz..(j + 1) * nz];
            let s = &self.gen_s[j * nx..(j + 1) * nx];
            coeff.extend(gain_columns.iter().zip(s).map(|(col, sv)| dot(g, col) - sv));
            rhs.push(self.gen_w[j] - dot(g, offset));
        }
        (coeff, rhs)
    }
}

/// True if every slack form `rhs_j − coeff_j · x` is `>= 0` at every point.
pub(super) fn forms_hold_at(coeff: &[f64], rhs: &[f64], points: &[&[f64]]) -> bool {
    let nx = coeff.len().checked_div(rhs.len()).unwrap_or(0);
    rhs.iter().enumerate().all(|(j, &r)| {
        let c = &coeff[j * nx..(j + 1) * nx];
        points.iter().all(|x| r - dot(c, x) >= 0.0)
    })
}
