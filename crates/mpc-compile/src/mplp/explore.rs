//! Complement-based exploration of the parameter set (see the module docs).

use crate::dense::dot;
use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::found::FoundRegions;
use super::parts::{merge_parts, split_domain, Partial, Progress, PARALLEL_MIN_ROWS};
use super::screening::{forms_hold_at, RowScreening, Screen};
use super::{CriticalRegion, Mplp, MplpError, MplpSolution, MplpStats};
use crate::geometry::{DoubleDescription, EdgeSource, HPolytope, Polygon};
use crate::lp::simplex::{AffineRhs, InequalityLp, SimplexOutcome, SimplexSettings};

/// Options of [`solve`].
#[derive(Clone)]
pub struct MplpOptions {
    /// Pieces whose inscribed ball radius is below `min_radius × (parameter
    /// set diameter)` are dropped as lower-dimensional. (1e-10: with 1e-8, thin
    /// critical regions of width about 1e-6 were refused and left holes that the
    /// coverage check finds; `check_coverage_2d`.)
    pub min_radius: f64,
    /// Bounding box `|z_i| <= big` on the decision variables; a box row that
    /// carries a multiplier at an optimum is reported as unboundedness.
    pub big: f64,
    /// Seed of the generic-point offsets (the output is a pure function of it).
    pub seed: u64,
    /// Exact simplex settings.
    pub simplex: SimplexSettings,
    /// Hard limit on processed pieces per part of the domain (protects against
    /// runaway fragmentation).
    pub max_pieces: usize,
    /// mpLPs with at least this many rows are explored in parts, in parallel
    /// (default [`PARALLEL_MIN_ROWS`]; `0` splits every problem, `usize::MAX` none).
    pub parallel_min_rows: usize,
}

impl Default for MplpOptions {
    fn default() -> Self {
        Self {
            min_radius: 1e-10,
            big: 1e7,
            seed: 0x5eed_cafe,
            simplex: SimplexSettings::default(),
            max_pieces: 2_000_000,
            parallel_min_rows: PARALLEL_MIN_ROWS,
        }
    }
}

impl std::fmt::Debug for MplpOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MplpOptions")
            .field("min_radius", &self.min_radius)
            .field("big", &self.big)
            .field("seed", &self.seed)
            .field("max_pieces", &self.max_pieces)
            .field("parallel_min_rows", &self.parallel_min_rows)
            .finish()
    }
}

/// Tolerance under which an affine row of a region counts as identically zero.
pub(super) const ZERO_ROW: f64 = 1e-10;
/// Bounding box `(lo, hi)` of a polytope.
pub type BoundingBox = (Vec<f64>, Vec<f64>);

/// Redundancy tolerance for region descriptions.
pub(super) const REDUNDANCY_TOL: f64 = 1e-9;
/// Relative tolerance of "tight" in the n-D region construction (rows cutting
/// less than this off the region are redundant).
const REGION_DD_TOL: f64 = 1e-10;

/// The mpLP as inequality rows `G_i z <= w_i + S_i x` (equalities split in two,
/// rows scaled, parameter-only rows moved into the domain), followed by the
/// `2 nz` bounding-box rows.
pub(super) struct InternalForm {
    nz: usize,
    nx: usize,
    lp: InequalityLp,
    w: Vec<f64>,
    /// `S`, row-major (`nx` values per row).
    s: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    /// Number of rows before the box rows.
    m: usize,
    /// Row groups certified by generators (one unscreened segment without screening).
    screen: Screen,
}

impl InternalForm {
    fn new(p: &Mplp, screening: Option<&RowScreening>, big: f64) -> (Self, Vec<(Vec<f64>, f64)>) {
        let nz = p.nz();
        let nx = p.nx();
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut w = Vec::new();
        let mut s = Vec::new();
        let mut group_of: Vec<Option<usize>> = Vec::new();
        let mut param_rows = Vec::new();
        let mut push = |g: Vec<f64>, wi: f64, si: Vec<f64>, group: Option<usize>| {
            let gn = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let scale = gn
                .max(si.iter().fold(0.0f64, |a, v| a.max(v.abs())))
                .max(wi.abs());
            if scale == 0.0 {
                return; // 0 <= 0
            }
            if gn <= ZERO_ROW * scale {
                // Pure parameter row: w + S x >= 0  ⇔  −S x <= w.
                param_rows.push((si.iter().map(|v| -v).collect(), wi));
                return;
            }
            rows.push(g.iter().map(|v| v / scale).collect());
            w.push(wi / scale);
            s.push(si.iter().map(|v| v / scale).collect());
            group_of.push(group);
        };
        for i in 0..p.g.len() {
            let group = screening.and_then(|sc| sc.row_group[i]);
            push(p.g[i].clone(), p.w[i], p.s[i].clone(), group);
        }
        for i in 0..p.aeq.len() {
            push(p.aeq[i].clone(), p.beq[i], p.seq[i].clone(), None);
            push(
                p.aeq[i].iter().map(|v| -v).collect(),
                -p.beq[i],
                p.seq[i].iter().map(|v| -v).collect(),
                None,
            );
        }
        let m = rows.len();
        group_of.resize(m + 2 * nz, None);
        let screen = Screen::new(screening, &group_of, nz, nx);
        let lp = InequalityLp::new(&p.c, &rows).with_bounding_box();
        w.resize(m + 2 * nz, big);
        s.resize(m + 2 * nz, vec![0.0; nx]);
        let s: Vec<f64> = s.concat();
        let d = if p.d.is_empty() {
            vec![0.0; nx]
        } else {
            p.d.clone()
        };
        (
            Self {
                nz,
                nx,
                lp,
                w,
                s,
                c: p.c.clone(),
                d,
                m,
                screen,
            },
            param_rows,
        )
    }

    fn s_row(&self, row: usize) -> &[f64] {
        &self.s[row * self.nx..(row + 1) * self.nx]
    }

    /// Solve the LP at parameter `x` (right-hand side read lazily, pricing screened).
    pub(super) fn solve_at(
        &self,
        x: &[f64],
        warm: &[usize],
        settings: &SimplexSettings,
    ) -> SimplexOutcome {
        let gen_h = self.screen.generator_rhs(x);
        let rhs = AffineRhs {
            w: &self.w,
            s: &self.s,
            x,
        };
        self.lp
            .solve_screened(&rhs, self.screen.for_simplex(&gen_h), warm, settings)
    }

    /// Number of rows before the box rows.
    pub(super) fn m_rows(&self) -> usize {
        self.m
    }

    /// The dual feasible start basis of the bounding box.
    pub(super) fn start_basis(&self) -> Vec<usize> {
        self.lp.box_start_basis(self.m)
    }

    /// Whether an optimal basis has a box row with a positive multiplier (the LP is
    /// unbounded at that parameter).
    pub(super) fn box_binding(&self, basis: &[usize], lambda: &[f64]) -> bool {
        basis
            .iter()
            .zip(lambda)
            .any(|(&r, &l)| r >= self.m && l > 1e-9)
    }

    /// The valid inequality `a x <= b` of the feasible set given by a Farkas ray
    /// (`ray'(w + S x) >= 0` on the feasible set), not normalised.
    pub(super) fn farkas_cut(&self, ray: &[f64]) -> (Vec<f64>, f64) {
        let a: Vec<f64> = (0..self.nx)
            .map(|col| {
                -ray.iter()
                    .enumerate()
                    .map(|(row, r)| r * self.s_row(row)[col])
                    .sum::<f64>()
            })
            .collect();
        let b: f64 = ray.iter().zip(&self.w).map(|(r, w)| r * w).sum();
        (a, b)
    }

    /// The value `a'x + b` of an optimal basis: a lower bound of the optimal value at
    /// every parameter (its multipliers are dual feasible everywhere), exact on the
    /// basis's critical region.
    pub(super) fn value_piece(&self, basis: &[usize]) -> Option<(Vec<f64>, f64)> {
        let (gain, offset) = self.law(basis)?;
        let a = (0..self.nx)
            .map(|col| {
                self.c
                    .iter()
                    .zip(&gain)
                    .map(|(cv, krow)| cv * krow[col])
                    .sum::<f64>()
                    + self.d[col]
            })
            .collect();
        Some((a, dot(&self.c, &offset)))
    }

    /// Optimiser law `z = K x + k` of a basis, or None if singular.
    fn law(&self, basis: &[usize]) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
        let n = self.nz;
        let g = Mat::from_fn(n, n, |i, j| self.lp.row(basis[i])[j]);
        let inv = g.partial_piv_lu().inverse();
        let mut gain = vec![vec![0.0; self.nx]; n];
        let mut offset = vec![0.0; n];
        for i in 0..n {
            for (k, &row) in basis.iter().enumerate() {
                let wik = inv[(i, k)];
                if !wik.is_finite() {
                    return None;
                }
                offset[i] += wik * self.w[row];
                for (gv, sv) in gain[i].iter_mut().zip(self.s_row(row)) {
                    *gv += wik * sv;
                }
            }
        }
        Some((gain, offset))
    }

    /// Critical region of a basis inside `domain`, with its law.
    pub(super) fn region(
        &self,
        basis: &[usize],
        x0: &[f64],
        domain: &HPolytope,
        domain_box: &(Vec<f64>, Vec<f64>),
        domain_polygon: Option<&Polygon>,
    ) -> Option<CriticalRegion> {
        self.region_and_box(basis, x0, domain, domain_box, domain_polygon)
            .map(|(region, _)| region)
    }

    /// [`Self::region`] with the region's bounding box when its construction
    /// computed it (in more than two dimensions), so that it is not computed again.
    pub(super) fn region_and_box(
        &self,
        basis: &[usize],
        x0: &[f64],
        domain: &HPolytope,
        domain_box: &(Vec<f64>, Vec<f64>),
        domain_polygon: Option<&Polygon>,
    ) -> Option<(CriticalRegion, Option<BoundingBox>)> {
        let (gain, offset) = self.law(basis)?;
        // Column `col` of K, contiguous: the row loop is the hot spot.
        let gain_columns: Vec<Vec<f64>> = (0..self.nx)
            .map(|col| gain.iter().map(|krow| krow[col]).collect())
            .collect();
        let mut cut = RegionRows::default();
        // Screened groups whose generators hold at x0 wait: once the rows of the
        // others have cut out a smaller set, most are seen to hold on all of it.
        let mut waiting: Vec<(usize, Vec<f64>, Vec<f64>)> = Vec::new();
        for (si, seg) in self.screen.segments().iter().enumerate() {
            if !seg.generators.is_empty() {
                let (coeff, rhs) =
                    self.screen
                        .forms_along_law(seg.generators.clone(), &gain_columns, &offset);
                if forms_hold_at(&coeff, &rhs, &[x0]) {
                    waiting.push((si, coeff, rhs));
                    continue;
                }
            }
            self.push_region_rows(
                seg.rows.clone(),
                basis,
                &gain_columns,
                &offset,
                domain_box,
                &mut cut,
            )?;
        }
        let nx = self.nx;
        // Bounding box of the region when the n-D construction computed it.
        let mut region_box: Option<BoundingBox> = None;
        let poly = match domain_polygon {
            Some(start) => {
                // Two parameters: clip the domain polygon by every row; its edges are the facets.
                let mut polygon = start.clone();
                cut.clip(&mut polygon, 0);
                for (si, coeff, rhs) in &waiting {
                    if polygon.is_empty() {
                        break;
                    }
                    let vertices: Vec<&[f64]> = polygon.vertices().iter().map(|v| &v[..]).collect();
                    if forms_hold_at(coeff, rhs, &vertices) {
                        continue;
                    }
                    let first = cut.len();
                    let rows = self.screen.segments()[*si].rows.clone();
                    self.push_region_rows(
                        rows,
                        basis,
                        &gain_columns,
                        &offset,
                        domain_box,
                        &mut cut,
                    )?;
                    cut.clip(&mut polygon, first);
                }
                if polygon.is_empty() {
                    return None;
                }
                let mut rows = Vec::new();
                let mut rhs = Vec::new();
                for source in polygon.facets() {
                    match source {
                        EdgeSource::Row(i) => {
                            rows.push(cut.a[2 * i..2 * i + 2].to_vec());
                            rhs.push(cut.b[i]);
                        }
                        EdgeSource::Domain(k) => {
                            rows.push(domain.a[k].clone());
                            rhs.push(domain.b[k]);
                        }
                        EdgeSource::Enclosure => return None, // not reached: the domain is bounded
                    }
                }
                HPolytope::new(rows, rhs)
            }
            None => {
                // Other dimensions: cut the domain's box by the domain rows and then
                // by every row, nearest to x0 first, in an incremental double
                // description; a row that no vertex violates costs one pass over the
                // vertices and no LP. A waiting group is read only when its
                // generators fail at some vertex. Facets: rows whose tight vertices
                // span nx − 1 dimensions.
                let (lo, hi) = domain_box;
                let mut dd = DoubleDescription::from_box(lo, hi, REGION_DD_TOL);
                for (a, &b) in domain.a.iter().zip(&domain.b) {
                    dd.add(a.clone(), b);
                }
                let add_nearest_first = |dd: &mut DoubleDescription, cut: &RegionRows, from| {
                    let slack = |i: usize| cut.b[i] - dot(&cut.a[i * nx..(i + 1) * nx], x0);
                    // Slacks computed once (not in the comparator); (slack, index) is
                    // a total order, so the unstable sort gives the same order.
                    let mut order: Vec<(f64, usize)> =
                        (from..cut.len()).map(|i| (slack(i), i)).collect();
                    order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    for (_, i) in order {
                        dd.add(cut.a[i * nx..(i + 1) * nx].to_vec(), cut.b[i]);
                    }
                };
                add_nearest_first(&mut dd, &cut, 0);
                for (si, coeff, rhs) in &waiting {
                    let vertices: Vec<&[f64]> =
                        dd.alive().map(|g| &dd.generator(g).point[..]).collect();
                    if vertices.is_empty() {
                        return None;
                    }
                    if forms_hold_at(coeff, rhs, &vertices) {
                        continue;
                    }
                    let first = cut.len();
                    let rows = self.screen.segments()[*si].rows.clone();
                    self.push_region_rows(
                        rows,
                        basis,
                        &gain_columns,
                        &offset,
                        domain_box,
                        &mut cut,
                    )?;
                    add_nearest_first(&mut dd, &cut, first);
                }
                region_box = Some(dd.vertex_box()?);
                let (mut rows, mut rhs) = (Vec::new(), Vec::new());
                for id in (0..dd.rows() as u32).filter(|&id| dd.is_facet(id)) {
                    let (a, b) = dd.row(id);
                    rows.push(a.clone());
                    rhs.push(*b);
                }
                HPolytope::new(rows, rhs)
            }
        };
        let value_a: Vec<f64> = (0..self.nx)
            .map(|col| {
                self.c
                    .iter()
                    .zip(&gain)
                    .map(|(cv, krow)| cv * krow[col])
                    .sum::<f64>()
                    + self.d[col]
            })
            .collect();
        let value_b = dot(&self.c, &offset);
        let region = CriticalRegion {
            a: poly.a,
            b: poly.b,
            gain,
            offset,
            value_a,
            value_b,
            basis: basis.to_vec(),
        };
        Some((region, region_box))
    }
}

impl InternalForm {
    /// Appends to `cut` the region rows of LP rows `rows` (basis rows excluded) under
    /// the law `z = K x + k`: slack_j(x) = w_j + S_j x − G_j (K x + k) >= 0, i.e.
    /// (G_j K − S_j) x <= w_j − G_j k, normalised. Rows strictly slack on the whole
    /// domain box are left out. None if a row is violated for every x.
    fn push_region_rows(
        &self,
        rows: std::ops::Range<usize>,
        basis: &[usize],
        gain_columns: &[Vec<f64>],
        offset: &[f64],
        domain_box: &(Vec<f64>, Vec<f64>),
        cut: &mut RegionRows,
    ) -> Option<()> {
        let (lo, hi) = domain_box;
        let mut coeff = vec![0.0; self.nx];
        for j in rows {
            if basis.contains(&j) {
                continue;
            }
            let gj = self.lp.row(j);
            for ((cv, column), sv) in coeff.iter_mut().zip(gain_columns).zip(self.s_row(j)) {
                *cv = dot(gj, column) - sv;
            }
            let rhs = self.w[j] - dot(gj, offset);
            let norm = coeff.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= ZERO_ROW {
                if rhs < -1e-7 {
                    return None; // basis infeasible everywhere
                }
                continue; // identically satisfied (structural degeneracy)
            }
            // Rows strictly slack on the whole domain box cannot shape the
            // region (which lies in the domain); skip them before allocating.
            let box_max: f64 = coeff
                .iter()
                .enumerate()
                .map(|(k, &v)| if v > 0.0 { v * hi[k] } else { v * lo[k] })
                .sum();
            if box_max < rhs - 1e-7 * norm {
                continue;
            }
            cut.a.extend(coeff.iter().map(|v| v / norm));
            cut.b.push(rhs / norm);
        }
        Some(())
    }
}

/// Normalised rows `a_i x <= b_i` cutting out a critical region (flat `a`).
#[derive(Default)]
struct RegionRows {
    a: Vec<f64>,
    b: Vec<f64>,
}

impl RegionRows {
    fn len(&self) -> usize {
        self.b.len()
    }

    /// Clip a two-dimensional polygon by rows `first..`.
    fn clip(&self, polygon: &mut Polygon, first: usize) {
        for i in first..self.b.len() {
            polygon.clip(
                [self.a[2 * i], self.a[2 * i + 1]],
                self.b[i],
                EdgeSource::Row(i),
            );
        }
    }
}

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
pub fn solve_with_progress(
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

/// Validate and prepare `problem` (shared by [`solve_screened`] and the value-function
/// exploration).
pub(super) fn prepare(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    options: &MplpOptions,
) -> Result<Prepared, MplpError> {
    problem.validate()?;
    if let Some(sc) = screening {
        sc.validate(problem.g.len(), problem.nz(), problem.nx())
            .map_err(|msg| MplpError::Invalid {
                field: "screening".into(),
                msg,
            })?;
    }
    let (form, param_rows) = InternalForm::new(problem, screening, options.big);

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
    if lo
        .iter()
        .chain(&hi)
        .any(|v| v.abs() >= 0.5 * crate::geometry::GEOMETRY_BIG)
    {
        return Err(MplpError::BadParameterSet("unbounded".into()));
    }
    let domain = domain.remove_redundant(REDUNDANCY_TOL);
    let min_r = options.min_radius * diameter.max(1e-300);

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
    let started = Instant::now();
    let Prepared {
        form,
        domain,
        lo,
        hi,
        min_r,
        parts,
    } = prepare(problem, screening, options)?;
    let progress = Progress {
        found: AtomicUsize::new(0),
        pending: parts.iter().map(|_| AtomicUsize::new(0)).collect(),
        report: progress,
    };
    let explore_part = |(k, part): (usize, &HPolytope)| {
        let seed = options.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        explore(&form, part, options, min_r, seed, &progress, k)
    };
    let explored: Vec<Result<Partial, MplpError>> = if parts.len() == 1 {
        vec![explore_part((0, &parts[0]))]
    } else {
        parts.par_iter().enumerate().map(explore_part).collect()
    };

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
        return Err(MplpError::Infeasible);
    }
    let feasible_set = domain.intersect(&cuts).remove_redundant(REDUNDANCY_TOL);
    let value_pieces = distinct_pieces(&regions);
    stats.seconds = started.elapsed().as_secs_f64();
    Ok(MplpSolution {
        regions,
        feasible_set,
        value_pieces,
        stats,
    })
}

/// The starting polygon of the 2-D region construction (None in other dimensions).
pub(super) fn domain_polygon(domain: &HPolytope, lo: &[f64], hi: &[f64]) -> Option<Polygon> {
    (lo.len() == 2).then(|| {
        let reach = lo.iter().chain(hi).fold(1.0f64, |r, v| r.max(v.abs()));
        Polygon::from_polytope(domain, 2.0 * reach, REDUNDANCY_TOL)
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
) -> Result<Partial, MplpError> {
    let nx = form.nx;
    let mut stats = MplpStats::default();
    let empty = |stats| Partial {
        regions: Vec::new(),
        cuts: HPolytope::new(Vec::new(), Vec::new()),
        stats,
    };
    let part = &part.remove_redundant(REDUNDANCY_TOL);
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
    let mut warm = form.lp.box_start_basis(form.m);
    let start_polygon = pieces_2d.as_ref().map(|pp| pp.of(part));
    let mut stack = vec![(part.clone(), domain_box.clone(), start_polygon)];
    let prune_at = 2 * (nx + 1) + 10;
    let debug = std::env::var_os("MPC_DEBUG_MPLP").is_some();
    let mut next_debug_report = 5000;
    let tight = SimplexSettings {
        primal_tol: 1e-13,
        ..options.simplex
    };

    while let Some((mut piece, piece_box, mut piece_polygon)) = stack.pop() {
        stats.pieces += 1;
        if stats.pieces > options.max_pieces {
            return Err(MplpError::Numerical(format!(
                "exploration exceeded {} pieces",
                options.max_pieces
            )));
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
            piece = piece.remove_redundant(REDUNDANCY_TOL);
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
                        let box_binding = opt
                            .basis
                            .iter()
                            .zip(&opt.lambda)
                            .any(|(&r, &l)| r >= form.m && l > 1e-9);
                        if box_binding {
                            return Err(MplpError::Unbounded {
                                x: x0,
                                big: options.big,
                            });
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
                                    let id = found.add(key, region, region_box, &domain_box)?;
                                    progress.region_found(part_id, stack.len());
                                    Some(id)
                                }),
                        };
                        let Some(i) = candidate else { continue };
                        if covers_part_of(&found.polys[i], &piece, &x0, min_r) {
                            rid = Some(i);
                            break;
                        }
                    }
                    SimplexOutcome::Infeasible { ray } => {
                        // ray'(w + S x) >= 0 holds on the feasible set.
                        let a: Vec<f64> = (0..nx)
                            .map(|col| {
                                -ray.iter()
                                    .enumerate()
                                    .map(|(row, r)| r * form.s_row(row)[col])
                                    .sum::<f64>()
                            })
                            .collect();
                        let b: f64 = ray.iter().zip(&form.w).map(|(r, w)| r * w).sum();
                        cut = Some((a, b));
                        break;
                    }
                    SimplexOutcome::BadStart => {
                        warm = form.lp.box_start_basis(form.m);
                    }
                    SimplexOutcome::Failed(msg) => return Err(MplpError::Numerical(msg)),
                }
            }
            if rid.is_some() || cut.is_some() {
                break;
            }
        }
        if let Some((a, b)) = cut {
            let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= ZERO_ROW {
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
            tol: REDUNDANCY_TOL.min(0.1 * min_r),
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
    let mut worst = 1e-9;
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
/// widened by a relative 1e-9 so that round-off never cuts a point of the piece).
/// False if no point of the box satisfies the row.
fn tighten_box(bx: &mut (Vec<f64>, Vec<f64>), a: &[f64], b: f64) -> bool {
    let mins: Vec<f64> = a
        .iter()
        .zip(bx.0.iter().zip(&bx.1))
        .map(|(&ak, (&l, &h))| if ak > 0.0 { ak * l } else { ak * h })
        .collect();
    let total: f64 = mins.iter().sum();
    let scale = 1.0 + b.abs() + mins.iter().map(|v| v.abs()).sum::<f64>();
    if total > b + 1e-9 * scale {
        return false;
    }
    for (k, &ak) in a.iter().enumerate() {
        if ak.abs() <= ZERO_ROW {
            continue;
        }
        let bound = (b - (total - mins[k]) + 1e-9 * scale) / ak;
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
    let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
    let step = radius * (0.25 + 0.08 * attempt as f64);
    centre
        .iter()
        .zip(&dir)
        .map(|(c, d)| c + step * d / norm)
        .collect()
}

/// Distinct affine value pieces (relative tolerance 1e-9).
fn distinct_pieces(regions: &[CriticalRegion]) -> Vec<(Vec<f64>, f64)> {
    let mut out: Vec<(Vec<f64>, f64)> = Vec::new();
    for r in regions {
        let scale = 1.0 + r.value_b.abs() + r.value_a.iter().map(|v| v.abs()).sum::<f64>();
        let dup = out.iter().any(|(a, b)| {
            (b - r.value_b).abs() <= 1e-9 * scale
                && a.iter()
                    .zip(&r.value_a)
                    .all(|(p, q)| (p - q).abs() <= 1e-9 * scale)
        });
        if !dup {
            out.push((r.value_a.clone(), r.value_b));
        }
    }
    out
}
