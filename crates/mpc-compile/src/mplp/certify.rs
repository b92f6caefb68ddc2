//! Certificate of the critical regions of an explicit mpLP solution: the law of
//! every region is optimal on the *whole* region, not only at sample points.
//!
//! For one region `{x : A x <= b}` with law `z(x) = K x + k`:
//! * **primal**: `G z(v) <= w + S v` and `Aeq z(v) = beq + Seq v` at every vertex
//!   `v` of the region. The residuals are affine in `x`, so by convexity the law is
//!   feasible on the whole region;
//! * **dual**: multipliers `λ >= 0` on the rows active along the law (residual zero
//!   at every vertex) and free `μ` with `c + G_A'λ + Aeq'μ = 0`. They do not depend
//!   on `x`, so with primal feasibility they prove the law optimal at every point
//!   of the region (LP duality);
//! * **value**: `value_a'x + value_b = c'z(x) + d'x` at the vertices.
//!
//! The vertices are enumerated by brute force (every `nx`-subset of the region's
//! rows, solved and kept if inside), independently of the double description the
//! exploration uses; regions with too many subsets fall back to the double
//! description. The multipliers come from clarabel, not from the simplex basis.
//! Coverage (no holes between regions) is checked for two parameters only (every
//! UR5 subsystem): no hole containing a disc of radius 2δ, δ = `COVERAGE_RESOLUTION` ×
//! diameter ([`check_coverage_2d`]). In other dimensions it stays with sampling
//! (`verify`, `tests/it/mplp_vs_lp.rs`).

use serde::{Deserialize, Serialize};

use super::coverage::{check_coverage_2d, CoverageCertificate};
use super::{CriticalRegion, Mplp, MplpSolution, RowScreening};
use crate::dense::{self, binomial, dot, PivotTies};
use crate::geometry::{next_subset, DoubleDescription};
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::tolerances::{
    CERTIFY_GROUP_SKIP, CERTIFY_ROW_ACTIVE, CERTIFY_VERTEX_MEMBERSHIP, CERTIFY_VERTEX_PIVOT,
    CERTIFY_VERTEX_TIGHT, COVERAGE_REGION_MEMBERSHIP, COVERAGE_RESOLUTION,
};

/// Largest number of row subsets enumerated per region before the double
/// description is used for its vertices.
const MAX_SUBSETS: u128 = 200_000;

/// Result of [`certify`]. Residuals are relative: divided by
/// `max(1, max |coefficient|)` of the row they belong to.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RegionCertificate {
    /// Regions checked.
    pub regions: usize,
    /// Vertices checked (over all regions; a degenerate vertex, on more than nx
    /// rows, is counted once per subset of rows that gives it).
    pub vertices: usize,
    /// Regions whose vertices came from the double description (too many subsets).
    pub vertices_by_double_description: usize,
    /// Largest primal violation at a vertex (inequality excess or equality residual).
    pub max_primal_violation: f64,
    /// Region of `max_primal_violation`.
    pub worst_primal_region: Option<usize>,
    /// Regions for which no dual certificate was found (ids, at most 20 listed).
    pub dual_failures: Vec<usize>,
    /// Number of regions without a dual certificate.
    pub dual_failure_count: usize,
    /// Largest `‖c + G_A'λ + Aeq'μ‖∞` of the multipliers found.
    pub max_dual_residual: f64,
    /// Largest `|value(v) − (c'z(v) + d'v)|` at a vertex, relative to `1 + |value|`.
    pub max_value_mismatch: f64,
    /// Regions without any vertex (empty or not bounded: a defect).
    pub regions_without_vertices: usize,
    /// Coverage of a two-parameter partition at resolution `COVERAGE_RESOLUTION`
    /// ([`check_coverage_2d`]); None in other dimensions.
    #[serde(default)]
    pub coverage: Option<CoverageCertificate>,
    /// Seconds taken by the certificate.
    pub seconds: f64,
}

impl RegionCertificate {
    /// A certificate of `regions` regions that has checked nothing yet.
    pub(crate) fn empty(regions: usize) -> Self {
        Self {
            regions,
            vertices: 0,
            vertices_by_double_description: 0,
            max_primal_violation: 0.0,
            worst_primal_region: None,
            dual_failures: Vec::new(),
            dual_failure_count: 0,
            max_dual_residual: 0.0,
            max_value_mismatch: 0.0,
            regions_without_vertices: 0,
            coverage: None,
            seconds: 0.0,
        }
    }

    /// The certificate of several partitions (scheduling pieces) side by side: counts add up,
    /// maxima are maxima, region ids are numbered across the pieces in order (`regions[p]`
    /// regions in piece `p`), and the coverage is the worst piece's (the first failing one,
    /// else the one with the longest gap). A single certificate is returned unchanged.
    pub(crate) fn combine(each: &[RegionCertificate], regions: &[usize]) -> RegionCertificate {
        if let [one] = each {
            return one.clone();
        }
        let mut out = RegionCertificate::empty(0);
        let mut offset = 0;
        for (c, &n) in each.iter().zip(regions) {
            out.regions += c.regions;
            out.vertices += c.vertices;
            out.vertices_by_double_description += c.vertices_by_double_description;
            if c.worst_primal_region.is_some()
                && (out.worst_primal_region.is_none()
                    || c.max_primal_violation > out.max_primal_violation)
            {
                out.worst_primal_region = c.worst_primal_region.map(|r| r + offset);
            }
            out.max_primal_violation = out.max_primal_violation.max(c.max_primal_violation);
            for &r in &c.dual_failures {
                if out.dual_failures.len() < 20 {
                    out.dual_failures.push(r + offset);
                }
            }
            out.dual_failure_count += c.dual_failure_count;
            out.max_dual_residual = out.max_dual_residual.max(c.max_dual_residual);
            out.max_value_mismatch = out.max_value_mismatch.max(c.max_value_mismatch);
            out.regions_without_vertices += c.regions_without_vertices;
            if let Some(cov) = &c.coverage {
                let worse = match &out.coverage {
                    None => true,
                    Some(cur) => {
                        (cur.passed() && !cov.passed())
                            || (cur.passed() == cov.passed() && cov.max_gap > cur.max_gap)
                    }
                };
                if worse {
                    out.coverage = Some(cov.clone());
                }
            }
            out.seconds += c.seconds;
            offset += n;
        }
        out
    }

    /// One line for the command line.
    pub fn summary(&self) -> String {
        let coverage = match &self.coverage {
            Some(c) => format!(
                "; coverage at δ = {:.1e}: {} edges, {} crossed by a sliver (longest gap \
                 {:.1e}, {})",
                c.delta,
                c.edges,
                c.uncovered_edges,
                c.max_gap,
                if c.passed() {
                    "no hole with a disc of radius 2δ"
                } else {
                    "FAILED: a gap longer than 2√3·δ"
                }
            ),
            None => "; coverage not checked (nx != 2)".into(),
        };
        format!(
            "certificate: {} regions, {} vertices; max primal violation {:.1e}, max dual \
             residual {:.1e} ({} regions without multipliers), max value mismatch {:.1e}, \
             {} regions without vertices{coverage}, {:.2} s",
            self.regions,
            self.vertices,
            self.max_primal_violation,
            self.max_dual_residual,
            self.dual_failure_count,
            self.max_value_mismatch,
            self.regions_without_vertices,
            self.seconds
        )
    }

    /// Whether every region is certified within `tol`.
    pub fn passed(&self, tol: f64) -> bool {
        self.max_primal_violation <= tol
            && self.dual_failure_count == 0
            && self.max_dual_residual <= tol
            && self.max_value_mismatch <= tol
            && self.regions_without_vertices == 0
            && self
                .coverage
                .as_ref()
                .is_none_or(CoverageCertificate::passed)
    }
}

/// Certify every region of `solution` against `problem` (see the module docs).
pub fn certify(problem: &Mplp, solution: &MplpSolution) -> RegionCertificate {
    certify_screened(problem, None, solution)
}

/// [`certify`] reading only the rows that can matter: a group of `screening` whose
/// generators are all clearly slack at a region's vertices (along its law; by
/// more than `CERTIFY_GROUP_SKIP`, relative) has every row slack there by about as much
/// (the screening contract: a row is a nonnegative combination of the generators
/// with a looser constant), hence violated nowhere on the region and active
/// nowhere; its rows are skipped. (Merely "slack < 0" is not enough: a generator
/// tight up to round-off leaves rows active along the law, which the multipliers
/// need.)
pub fn certify_screened(
    problem: &Mplp,
    screening: Option<&RowScreening>,
    solution: &MplpSolution,
) -> RegionCertificate {
    let started = std::time::Instant::now();
    let mut cert = RegionCertificate::default();
    let (lo, hi) = problem
        .parameter_set()
        .bounding_box()
        .unwrap_or((vec![-1e6; problem.nx()], vec![1e6; problem.nx()]));
    let rows = RowSets::new(problem, screening);
    for (id, region) in solution.regions.iter().enumerate() {
        cert.regions += 1;
        let (vertices, by_dd) = region_vertices(region, &lo, &hi);
        cert.vertices_by_double_description += usize::from(by_dd);
        if vertices.is_empty() {
            cert.regions_without_vertices += 1;
            continue;
        }
        cert.vertices += vertices.len();
        let laws: Vec<Vec<f64>> = vertices.iter().map(|v| region.optimiser(v)).collect();
        for (v, z) in vertices.iter().zip(&laws) {
            let value = dot(&problem.c, z) + dot_or_zero(&problem.d, v);
            let mismatch = (region.value(v) - value).abs() / (1.0 + value.abs());
            cert.max_value_mismatch = cert.max_value_mismatch.max(mismatch);
        }
        // Residuals of the examined rows at every vertex: the largest is the primal
        // violation; rows zero at every vertex are active along the law.
        let mut active = Vec::new();
        let mut region_violation = 0.0f64;
        for i in rows.examined(screening, &vertices, &laws) {
            let (g, s, w) = (&problem.g[i], &problem.s[i], problem.w[i]);
            let scale = row_scale(g, s, w);
            let mut largest = 0.0f64;
            for (v, z) in vertices.iter().zip(&laws) {
                let residual = (dot(g, z) - w - dot(s, v)) / scale;
                region_violation = region_violation.max(residual);
                largest = largest.max(residual.abs());
            }
            if largest <= CERTIFY_ROW_ACTIVE {
                active.push(i);
            }
        }
        for ((g, s), &w) in problem.aeq.iter().zip(&problem.seq).zip(&problem.beq) {
            let scale = row_scale(g, s, w);
            for (v, z) in vertices.iter().zip(&laws) {
                region_violation = region_violation.max((dot(g, z) - w - dot(s, v)).abs() / scale);
            }
        }
        if region_violation > cert.max_primal_violation {
            cert.max_primal_violation = region_violation;
            cert.worst_primal_region = Some(id);
        }
        match dual_residual(problem, &active) {
            Some(residual) => cert.max_dual_residual = cert.max_dual_residual.max(residual),
            None => {
                cert.dual_failure_count += 1;
                if cert.dual_failures.len() < 20 {
                    cert.dual_failures.push(id);
                }
            }
        }
    }
    cert.coverage = check_coverage_2d(solution, COVERAGE_RESOLUTION, COVERAGE_REGION_MEMBERSHIP);
    cert.seconds = started.elapsed().as_secs_f64();
    cert
}

/// The inequality rows by screening group.
struct RowSets {
    /// Rows of no group: always examined.
    ungrouped: Vec<usize>,
    /// Rows of every group.
    groups: Vec<Vec<usize>>,
}

impl RowSets {
    fn new(problem: &Mplp, screening: Option<&RowScreening>) -> Self {
        let m = problem.g.len();
        let Some(screening) = screening else {
            return Self {
                ungrouped: (0..m).collect(),
                groups: Vec::new(),
            };
        };
        let mut groups = vec![Vec::new(); screening.groups.len()];
        let mut ungrouped = Vec::new();
        for i in 0..m {
            match screening.row_group.get(i).copied().flatten() {
                Some(k) if k < groups.len() => groups[k].push(i),
                _ => ungrouped.push(i),
            }
        }
        Self { ungrouped, groups }
    }

    /// Rows to examine for a region with these vertices and laws at them: the
    /// ungrouped rows and every group whose generators are not all clearly slack at
    /// every vertex.
    fn examined<'a>(
        &'a self,
        screening: Option<&RowScreening>,
        vertices: &[Vec<f64>],
        laws: &[Vec<f64>],
    ) -> impl Iterator<Item = usize> + 'a {
        let open: Vec<bool> = match screening {
            None => Vec::new(),
            Some(screening) => screening
                .groups
                .iter()
                .map(|gen| {
                    !vertices.iter().zip(laws).all(|(v, z)| {
                        gen.g.iter().zip(&gen.s).zip(&gen.w).all(|((g, s), &w)| {
                            dot(g, z) - w - dot(s, v) < -CERTIFY_GROUP_SKIP * row_scale(g, s, w)
                        })
                    })
                })
                .collect(),
        };
        self.ungrouped.iter().copied().chain(
            self.groups
                .iter()
                .zip(open)
                .filter(|(_, open)| *open)
                .flat_map(|(rows, _)| rows.iter().copied()),
        )
    }
}

fn dot_or_zero(d: &[f64], x: &[f64]) -> f64 {
    if d.is_empty() {
        0.0
    } else {
        dot(d, x)
    }
}

/// `max(1, |w|, max |coefficient|)` of a row.
fn row_scale(g: &[f64], s: &[f64], w: f64) -> f64 {
    g.iter()
        .chain(s)
        .fold(w.abs().max(1.0), |m, c| m.max(c.abs()))
}

/// `‖c + G_A'λ + Aeq'μ‖∞` (relative to `max(1, |c|)`) for multipliers found by
/// clarabel on the `active` rows, or None if there are none.
fn dual_residual(problem: &Mplp, active: &[usize]) -> Option<f64> {
    let nz = problem.nz();
    let me = problem.aeq.len();
    // Variables (λ_A, μ): λ >= 0, G_A'λ + Aeq'μ = −c.
    let nvar = active.len() + me;
    let a_eq: Vec<Vec<f64>> = (0..nz)
        .map(|col| {
            active
                .iter()
                .map(|&i| problem.g[i][col])
                .chain(problem.aeq.iter().map(|row| row[col]))
                .collect()
        })
        .collect();
    let b_eq: Vec<f64> = problem.c.iter().map(|v| -v).collect();
    let a_ub: Vec<Vec<f64>> = (0..active.len())
        .map(|j| {
            let mut row = vec![0.0; nvar];
            row[j] = -1.0;
            row
        })
        .collect();
    let b_ub = vec![0.0; active.len()];
    let multipliers = if nvar == 0 {
        Vec::new()
    } else {
        match solve_lp(&vec![0.0; nvar], &a_ub, &b_ub, &a_eq, &b_eq) {
            LpOutcome::Optimal { x, .. } => x,
            _ => return None,
        }
    };
    // Clarabel's λ can be slightly negative: clip, then measure the residual.
    let residual = (0..nz)
        .map(|col| {
            let mut r = problem.c[col];
            for (j, &i) in active.iter().enumerate() {
                r += problem.g[i][col] * multipliers[j].max(0.0);
            }
            for (j, row) in problem.aeq.iter().enumerate() {
                r += row[col] * multipliers[active.len() + j];
            }
            r.abs()
        })
        .fold(0.0f64, f64::max);
    Some(residual / problem.c.iter().fold(1.0f64, |m, v| m.max(v.abs())))
}

/// The region's vertices and whether the double description gave them.
fn region_vertices(region: &CriticalRegion, lo: &[f64], hi: &[f64]) -> (Vec<Vec<f64>>, bool) {
    let nx = lo.len();
    let m = region.a.len();
    if binomial(m as u64, nx as u64).is_some_and(|c| c <= MAX_SUBSETS) {
        return (brute_force_vertices(region, nx), false);
    }
    let mut dd = DoubleDescription::from_box(lo, hi, CERTIFY_VERTEX_TIGHT);
    for (a, &b) in region.a.iter().zip(&region.b) {
        dd.add(a.clone(), b);
    }
    let vertices = dd
        .alive()
        .filter(|&g| !dd.generator(g).is_ray)
        .map(|g| dd.generator(g).point.clone())
        .collect();
    (vertices, true)
}

/// Every `nx`-subset of rows with a unique intersection point inside the region
/// (within [`CERTIFY_VERTEX_MEMBERSHIP`] of every row). Duplicates (degenerate vertices) are kept: they
/// only repeat checks.
fn brute_force_vertices(region: &CriticalRegion, nx: usize) -> Vec<Vec<f64>> {
    let m = region.a.len();
    let mut out = Vec::new();
    if nx == 0 || m < nx {
        return out;
    }
    let mut idx: Vec<usize> = (0..nx).collect();
    loop {
        if let Some(x) = intersection(region, &idx) {
            let scale = x.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            if region.violation(&x) <= CERTIFY_VERTEX_MEMBERSHIP * scale {
                out.push(x);
            }
        }
        if !next_subset(&mut idx, m) {
            break;
        }
    }
    out
}

/// Solve `A_idx x = b_idx` (Gauss–Jordan, [`dense::solve_gauss_jordan`]); None if the
/// rows are (nearly) dependent.
fn intersection(region: &CriticalRegion, idx: &[usize]) -> Option<Vec<f64>> {
    let aug: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| {
            let mut row = region.a[i].clone();
            row.push(region.b[i]);
            row
        })
        .collect();
    let x = dense::solve_gauss_jordan(aug, idx.len(), CERTIFY_VERTEX_PIVOT, PivotTies::Last)?;
    Some(x.into_iter().map(|row| row[0]).collect())
}
