//! Coverage check of a two-dimensional partition: no hole containing a disc of
//! radius 2δ between the regions, without sampling.
//!
//! A hole is an open part of the feasible set in no region. Its boundary is made of
//! region edges (or of the feasible set's boundary), so some region edge has the
//! hole on its outer side. Every edge of every region is therefore pushed outward
//! by `δ`, and the shifted segment must lie, at every point, in some region or
//! outside the feasible set. Each region (and each row of the feasible set) covers
//! an interval of the segment's parameter, so this is a union of intervals, exact
//! up to round-off. A hole containing a disc of radius 2δ leaves a gap of at least
//! 2√3·δ on some shifted edge. Thin slivers that cross a shifted edge leave shorter
//! gaps, which are counted; slivers thinner than the membership tolerance are
//! invisible, as they are to the runtime.

use serde::{Deserialize, Serialize};

use super::MplpSolution;
use crate::tolerances::{
    COVERAGE_CORNER_TIGHT, COVERAGE_EDGE_LENGTH, COVERAGE_GAP_ROUND_OFF, COVERAGE_PARALLEL_ROWS,
};

/// Result of [`check_coverage_2d`].
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CoverageCertificate {
    /// Resolution `δ` (absolute, in parameter units).
    pub delta: f64,
    /// Region edges checked.
    pub edges: usize,
    /// Edges whose shifted segment lies outside the feasible set throughout.
    pub boundary_edges: usize,
    /// Edges with an uncovered gap (longer than 1e-3·δ) on their shifted segment.
    pub uncovered_edges: usize,
    /// Longest uncovered gap (absolute length along an edge).
    pub max_gap: f64,
    /// A point of the longest gap (inside the feasible set, in no region).
    pub gap_point: Option<Vec<f64>>,
    /// Seconds taken.
    pub seconds: f64,
}

impl CoverageCertificate {
    /// Whether no hole contains a disc of radius 2δ: such a disc, moved until it
    /// touches a region edge, cuts the edge's shifted segment in a chord of at
    /// least 2√3·δ. Shorter gaps (thin slivers crossing a shifted segment) are
    /// counted in `uncovered_edges` but pass.
    pub fn passed(&self) -> bool {
        self.max_gap < 2.0 * 3f64.sqrt() * self.delta
    }
}

/// Check the partition of a two-parameter solution at resolution
/// `delta_rel × (diameter of the feasible set's box)`, a point being in a region
/// when it violates no row by more than `region_tol` (rows have unit norm: a
/// distance; use the table's membership tolerance); None unless nx = 2 and the
/// feasible set is bounded.
pub(crate) fn check_coverage_2d(
    solution: &MplpSolution,
    delta_rel: f64,
    region_tol: f64,
) -> Option<CoverageCertificate> {
    let started = std::time::Instant::now();
    let feasible = &solution.feasible_set;
    if feasible.dim() != 2 {
        return None;
    }
    let (lo, hi) = feasible.bounding_box()?;
    let diameter = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt();
    let delta = delta_rel * diameter;
    let index = GridIndex::new(solution, &lo, &hi);
    let mut cert = CoverageCertificate {
        delta,
        ..CoverageCertificate::default()
    };
    for (id, region) in solution.regions.iter().enumerate() {
        let corners = polygon_corners(&region.a, &region.b);
        for (a, &b) in region.a.iter().zip(&region.b) {
            let Some((p0, p1)) = edge_of(&corners, a, b) else {
                continue; // not an edge (redundant row)
            };
            cert.edges += 1;
            let start = [p0[0] + delta * a[0], p0[1] + delta * a[1]];
            let dir = [p1[0] - p0[0], p1[1] - p0[1]];
            let length = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt();
            let mut covered: Vec<(f64, f64)> = Vec::new();
            // Outside the feasible set: some row of it violated.
            for (f, &g) in feasible.a.iter().zip(&feasible.b) {
                if let Some(iv) = violated_interval(f, g, &start, &dir) {
                    covered.push(iv);
                }
            }
            if covered.iter().any(|&(s, e)| s <= 0.0 && e >= 1.0) {
                cert.boundary_edges += 1;
                continue;
            }
            let seg_lo = [
                start[0].min(start[0] + dir[0]),
                start[1].min(start[1] + dir[1]),
            ];
            let seg_hi = [
                start[0].max(start[0] + dir[0]),
                start[1].max(start[1] + dir[1]),
            ];
            for q in index.candidates(&seg_lo, &seg_hi) {
                if q == id {
                    continue;
                }
                let other = &solution.regions[q];
                if let Some(iv) = inside_interval(&other.a, &other.b, region_tol, &start, &dir) {
                    covered.push(iv);
                }
            }
            if let Some((gap, t)) = longest_gap(&mut covered) {
                let gap = gap * length;
                if gap > COVERAGE_GAP_ROUND_OFF * delta {
                    cert.uncovered_edges += 1;
                    if gap > cert.max_gap {
                        cert.max_gap = gap;
                        cert.gap_point = Some(vec![start[0] + t * dir[0], start[1] + t * dir[1]]);
                    }
                }
            }
        }
    }
    cert.seconds = started.elapsed().as_secs_f64();
    Some(cert)
}

/// Corners of the polygon `{x : a x <= b}`: intersections of row pairs that hold
/// every row (within round-off).
fn polygon_corners(a: &[Vec<f64>], b: &[f64]) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for i in 0..a.len() {
        for j in i + 1..a.len() {
            let det = a[i][0] * a[j][1] - a[i][1] * a[j][0];
            if det.abs() < COVERAGE_PARALLEL_ROWS {
                continue;
            }
            let x = [
                (b[i] * a[j][1] - a[i][1] * b[j]) / det,
                (a[i][0] * b[j] - b[i] * a[j][0]) / det,
            ];
            let scale = 1.0 + x[0].abs().max(x[1].abs());
            if a.iter()
                .zip(b)
                .all(|(r, &c)| r[0] * x[0] + r[1] * x[1] - c <= COVERAGE_CORNER_TIGHT * scale)
            {
                out.push(x);
            }
        }
    }
    out
}

/// The segment of the polygon on row `(a, b)`: the extreme corners tight on it
/// along the row's direction, or None if fewer than two distinct ones.
fn edge_of(corners: &[[f64; 2]], a: &[f64], b: f64) -> Option<([f64; 2], [f64; 2])> {
    let along = [-a[1], a[0]];
    let tight = corners.iter().filter(|c| {
        let scale = 1.0 + c[0].abs().max(c[1].abs());
        (a[0] * c[0] + a[1] * c[1] - b).abs() <= COVERAGE_CORNER_TIGHT * scale
    });
    let key = |c: &[f64; 2]| along[0] * c[0] + along[1] * c[1];
    let (mut first, mut last) = (None::<[f64; 2]>, None::<[f64; 2]>);
    for c in tight {
        if first.is_none_or(|f| key(c) < key(&f)) {
            first = Some(*c);
        }
        if last.is_none_or(|l| key(c) > key(&l)) {
            last = Some(*c);
        }
    }
    let (p0, p1) = (first?, last?);
    let scale = 1.0 + p0[0].abs().max(p0[1].abs());
    (key(&p1) - key(&p0) > COVERAGE_EDGE_LENGTH * scale).then_some((p0, p1))
}

/// `{t ∈ R : f'(s + t d) > g}` as an interval (one side of a line), or None.
fn violated_interval(f: &[f64], g: f64, s: &[f64; 2], d: &[f64; 2]) -> Option<(f64, f64)> {
    let at0 = f[0] * s[0] + f[1] * s[1] - g;
    let slope = f[0] * d[0] + f[1] * d[1];
    // Guard, not a tolerance: only a zero slope has no root.
    if slope.abs() < 1e-300 {
        return (at0 > 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let root = -at0 / slope;
    Some(if slope > 0.0 {
        (root, f64::INFINITY)
    } else {
        (f64::NEG_INFINITY, root)
    })
}

/// `{t : a (s + t d) <= b + tol}`, or None if empty.
fn inside_interval(
    a: &[Vec<f64>],
    b: &[f64],
    tol: f64,
    s: &[f64; 2],
    d: &[f64; 2],
) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for (r, &c) in a.iter().zip(b) {
        let at0 = r[0] * s[0] + r[1] * s[1] - c - tol;
        let slope = r[0] * d[0] + r[1] * d[1];
        // Guard, not a tolerance: only a zero slope has no root.
        if slope.abs() < 1e-300 {
            if at0 > 0.0 {
                return None;
            }
            continue;
        }
        let root = -at0 / slope;
        if slope > 0.0 {
            t1 = t1.min(root);
        } else {
            t0 = t0.max(root);
        }
        if t0 > t1 {
            return None;
        }
    }
    Some((t0, t1))
}

/// The longest part of [0, 1] covered by no interval, as (length, midpoint).
fn longest_gap(intervals: &mut [(f64, f64)]) -> Option<(f64, f64)> {
    intervals.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut reached = 0.0f64;
    let mut best: Option<(f64, f64)> = None;
    for &(s, e) in intervals.iter() {
        if s > reached {
            let end = s.min(1.0);
            if end > reached && best.is_none_or(|(g, _)| end - reached > g) {
                best = Some((end - reached, 0.5 * (reached + end)));
            }
        }
        reached = reached.max(e);
        if reached >= 1.0 {
            break;
        }
    }
    if reached < 1.0 && best.is_none_or(|(g, _)| 1.0 - reached > g) {
        best = Some((1.0 - reached, 0.5 * (reached + 1.0)));
    }
    best
}

/// Regions by grid cell of their bounding boxes.
struct GridIndex {
    lo: [f64; 2],
    cell: [f64; 2],
    /// Cells per axis.
    n: usize,
    cells: Vec<Vec<usize>>,
}

impl GridIndex {
    fn new(solution: &MplpSolution, lo: &[f64], hi: &[f64]) -> Self {
        // About four cells per region: the regions crowd where the laws change.
        let n = ((4 * solution.regions.len()) as f64).sqrt().ceil() as usize;
        let n = n.clamp(8, 1024);
        // Guard, not a tolerance: a flat box still has positive cells.
        let cell = [
            ((hi[0] - lo[0]) / n as f64).max(1e-300),
            ((hi[1] - lo[1]) / n as f64).max(1e-300),
        ];
        let mut index = Self {
            lo: [lo[0], lo[1]],
            cell,
            n,
            cells: vec![Vec::new(); n * n],
        };
        for (id, region) in solution.regions.iter().enumerate() {
            let corners = polygon_corners(&region.a, &region.b);
            let Some(first) = corners.first() else {
                continue;
            };
            let (mut blo, mut bhi) = (*first, *first);
            for c in &corners {
                for k in 0..2 {
                    blo[k] = blo[k].min(c[k]);
                    bhi[k] = bhi[k].max(c[k]);
                }
            }
            let (i0, j0) = index.cell_of(&blo);
            let (i1, j1) = index.cell_of(&bhi);
            for i in i0..=i1 {
                for j in j0..=j1 {
                    index.cells[i * n + j].push(id);
                }
            }
        }
        index
    }

    /// Cell of a point, clamped to the grid.
    fn cell_of(&self, p: &[f64; 2]) -> (usize, usize) {
        let at = |k: usize| {
            let f = ((p[k] - self.lo[k]) / self.cell[k]).floor();
            f.clamp(0.0, (self.n - 1) as f64) as usize
        };
        (at(0), at(1))
    }

    /// Regions whose box may meet the box `[lo, hi]` (one cell wider on each side,
    /// for round-off), ascending, without repeats.
    fn candidates(&self, lo: &[f64; 2], hi: &[f64; 2]) -> Vec<usize> {
        let (i0, j0) = self.cell_of(lo);
        let (i1, j1) = self.cell_of(hi);
        let mut out = Vec::new();
        for i in i0.saturating_sub(1)..=(i1 + 1).min(self.n - 1) {
            for j in j0.saturating_sub(1)..=(j1 + 1).min(self.n - 1) {
                out.extend_from_slice(&self.cells[i * self.n + j]);
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_of_interval_unions() {
        assert_eq!(longest_gap(&mut [(-1.0, 2.0)]), None);
        let (g, t) = longest_gap(&mut [(-1.0, 0.3), (0.5, 2.0)]).unwrap();
        assert!((g - 0.2).abs() < 1e-12 && (t - 0.4).abs() < 1e-12);
        let (g, _) = longest_gap(&mut [(0.1, 0.2), (0.15, 0.9)]).unwrap();
        assert!((g - 0.1).abs() < 1e-12);
        let (g, t) = longest_gap(&mut []).unwrap();
        assert!((g - 1.0).abs() < 1e-12 && (t - 0.5).abs() < 1e-12);
    }
}
