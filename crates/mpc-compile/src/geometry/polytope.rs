use crate::dense::dot;
use crate::dense::{binomial, solve_square};
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::lp::simplex::{
    solve_box_free, solve_boxed, solve_boxed_flat, InequalityLp, SimplexOptions, SimplexOutcome,
};
use crate::tolerances::{
    POLYTOPE_BOX_SLACK, POLYTOPE_RAY_HIT, POLYTOPE_ROW_ZERO, POLYTOPE_VERTEX_DUPLICATE,
    POLYTOPE_VERTEX_MEMBERSHIP, POLYTOPE_VERTEX_PIVOT,
};

/// Starting bounding box of the small geometric LPs (a device of the simplex; see
/// [`HPolytope::support`] for where it binds).
pub(crate) const GEOMETRY_BIG: f64 = 1e7;

/// An H-polytope `{x : a x <= b}` (rows dense, any number of them). The one polytope type
/// of the crate: the validated spec's sets are this type too (validation uses the
/// LP-based emptiness, extent and vertex enumeration below).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HPolytope {
    /// Row coefficients, each of length [`HPolytope::dim`].
    pub a: Vec<Vec<f64>>,
    /// Right-hand sides.
    pub b: Vec<f64>,
}

impl HPolytope {
    /// A polytope from rows and right-hand sides.
    pub fn new(a: Vec<Vec<f64>>, b: Vec<f64>) -> Self {
        assert_eq!(a.len(), b.len(), "row count and rhs length differ");
        Self { a, b }
    }

    /// The box `lower <= x <= upper`.
    pub fn from_box(lower: &[f64], upper: &[f64]) -> Self {
        let n = lower.len();
        let mut a = Vec::with_capacity(2 * n);
        let mut b = Vec::with_capacity(2 * n);
        for i in 0..n {
            let mut r = vec![0.0; n];
            r[i] = 1.0;
            a.push(r.clone());
            b.push(upper[i]);
            r[i] = -1.0;
            a.push(r);
            // No -0.0: the validated spec (and its canonical hash) uses this constructor.
            b.push(if lower[i] == 0.0 { 0.0 } else { -lower[i] });
        }
        Self { a, b }
    }

    /// Dimension of the ambient space (0 for a polytope without rows).
    pub(crate) fn dim(&self) -> usize {
        self.a.first().map_or(0, Vec::len)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.b.len()
    }

    /// True when the description has no rows (not a statement about the set).
    pub fn is_empty(&self) -> bool {
        self.b.is_empty()
    }

    /// Intersection (rows concatenated).
    pub(crate) fn intersect(&self, other: &HPolytope) -> HPolytope {
        let mut out = self.clone();
        out.a.extend(other.a.iter().cloned());
        out.b.extend(other.b.iter().copied());
        out
    }

    /// Whether `x` satisfies every row within `tol` (rows assumed normalised).
    pub fn contains(&self, x: &[f64], tol: f64) -> bool {
        self.max_violation(x) <= tol
    }

    /// Whether every row holds with slack above `margin` (`max_violation(x) < -margin`,
    /// stopping at the first row that fails).
    pub(crate) fn contains_strictly(&self, x: &[f64], margin: f64) -> bool {
        self.a
            .iter()
            .zip(&self.b)
            .all(|(r, &bi)| dot(r, x) - bi < -margin)
    }

    /// `max_i (a_i x − b_i)`, or `-inf` without rows.
    pub fn max_violation(&self, x: &[f64]) -> f64 {
        self.a
            .iter()
            .zip(&self.b)
            .map(|(r, &bi)| dot(r, x) - bi)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Rows scaled to unit 2-norm. Zero rows are dropped when `0 <= b` holds;
    /// a zero row with `b < 0` is kept as the canonical empty row `0 <= -1`.
    pub fn normalized(&self) -> HPolytope {
        let n = self.dim();
        let mut a = Vec::with_capacity(self.len());
        let mut b = Vec::with_capacity(self.len());
        for (r, &bi) in self.a.iter().zip(&self.b) {
            let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= POLYTOPE_ROW_ZERO {
                if bi < -POLYTOPE_ROW_ZERO {
                    a.push(vec![0.0; n]);
                    b.push(-1.0);
                }
                continue;
            }
            a.push(r.iter().map(|v| v / norm).collect());
            b.push(bi / norm);
        }
        HPolytope { a, b }
    }

    /// Largest inscribed ball `(centre, radius)`; `None` when the polytope is
    /// empty (radius < 0 at the optimum) or the LP fails. Rows must be normalised.
    pub fn chebyshev_ball(&self) -> Option<(Vec<f64>, f64)> {
        let n = self.dim();
        if n == 0 {
            return None;
        }
        // Variables (x, r): max r  s.t.  a_i x + ‖a_i‖ r <= b_i.
        let mut rows = Vec::with_capacity(self.len());
        for r in &self.a {
            let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
            let mut row = r.clone();
            row.push(norm);
            rows.push(row);
        }
        let mut c = vec![0.0; n + 1];
        c[n] = -1.0;
        let (out, _) = solve_boxed(&c, &rows, &self.b, GEOMETRY_BIG, &SimplexOptions::default());
        match out {
            SimplexOutcome::Optimal(opt) => {
                let radius = opt.y[n];
                if radius < 0.0 {
                    None
                } else {
                    Some((opt.y[..n].to_vec(), radius))
                }
            }
            _ => None,
        }
    }

    /// `max c'x` over the polytope (None if empty or failed; clipped by the
    /// geometry box if unbounded in direction `c`). Exact however large: where the
    /// box binds and no ray certifies unboundedness, the LP is solved again under a
    /// larger box ([`solve_box_free`]).
    pub fn support(&self, c: &[f64]) -> Option<f64> {
        let neg: Vec<f64> = c.iter().map(|v| -v).collect();
        let settings = SimplexOptions::default();
        let (mut out, binding) = solve_boxed(&neg, &self.a, &self.b, GEOMETRY_BIG, &settings);
        if binding
            && InequalityLp::new(&neg, &self.a)
                .recession_ray(self.len(), &settings)
                .is_none()
        {
            out = solve_box_free(&neg, &self.a, &self.b, GEOMETRY_BIG, &settings).ok()?;
        }
        match out {
            SimplexOutcome::Optimal(opt) => Some(-opt.value),
            _ => None,
        }
    }

    /// A direction `d != 0` (largest entry ±1) with `a d <= 0` for every row, along
    /// which the polytope is unbounded; None if it is bounded (or empty).
    pub fn recession_direction(&self) -> Option<Vec<f64>> {
        let settings = SimplexOptions::default();
        let n = self.dim();
        (0..2 * n).find_map(|k| {
            let mut c = vec![0.0; n];
            c[k / 2] = if k % 2 == 0 { -1.0 } else { 1.0 };
            InequalityLp::new(&c, &self.a).recession_ray(self.len(), &settings)
        })
    }

    /// Axis-aligned bounding box `(lower, upper)`, None when empty.
    pub fn bounding_box(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        let n = self.dim();
        let mut lo = vec![0.0; n];
        let mut hi = vec![0.0; n];
        for i in 0..n {
            let mut e = vec![0.0; n];
            e[i] = 1.0;
            hi[i] = self.support(&e)?;
            e[i] = -1.0;
            lo[i] = -self.support(&e)?;
        }
        Some((lo, hi))
    }

    /// Irredundant description of the same set (rows normalised, duplicates
    /// merged, rows implied by the others removed). Deterministic: rows keep
    /// their relative order. `tol` is the slack below which a row counts as implied.
    pub fn remove_redundant(&self, tol: f64) -> HPolytope {
        self.remove_redundant_in_box(tol, None)
    }

    /// [`Self::remove_redundant`] given a box `(lo, hi)` that contains the set (its
    /// bounding box when the caller already has it), saving the 2n LPs of computing it.
    pub(crate) fn remove_redundant_in_box(
        &self,
        tol: f64,
        known_box: Option<&(Vec<f64>, Vec<f64>)>,
    ) -> HPolytope {
        let p = self.normalized().dedup_rows();
        let m = p.len();
        if m == 0 {
            return p;
        }
        // Cheap filter first: a row strictly slack on the whole bounding box is
        // strictly inactive on the set, and a strictly inactive row of a convex
        // set is implied by the others.
        let Some((lo, hi)) = known_box.cloned().or_else(|| p.bounding_box()) else {
            return p; // empty set: leave the (contradictory) rows in place
        };
        let mut keep: Vec<bool> = (0..m)
            .map(|i| {
                let box_max: f64 = p.a[i]
                    .iter()
                    .enumerate()
                    .map(|(k, &v)| if v > 0.0 { v * hi[k] } else { v * lo[k] })
                    .sum();
                box_max >= p.b[i] - POLYTOPE_BOX_SLACK
            })
            .collect();
        if !p.clarkson(&mut keep, tol) {
            return p;
        }
        let a = (0..m)
            .filter(|&i| keep[i])
            .map(|i| p.a[i].clone())
            .collect();
        let b = (0..m).filter(|&i| keep[i]).map(|i| p.b[i]).collect();
        HPolytope { a, b }
    }

    /// Clarkson's redundancy removal on the rows marked in `keep` (cleared for
    /// implied rows). Returns false (mask untouched) without an interior point.
    fn clarkson(&self, keep: &mut [bool], tol: f64) -> bool {
        // LPs only over the rows already known to be facets;
        // Clarkson's method: LPs only over the rows already known to be facets;
        // a ray from an interior point finds the next facet when a test fails.
        let m = self.len();
        let p = self;
        let Some((centre, radius)) = p.chebyshev_ball() else {
            return false;
        };
        if radius <= 0.0 {
            return false; // flat set: keep the description as it is
        }
        let n = p.dim();
        let settings = SimplexOptions::default();
        let mut facets: Vec<usize> = Vec::new();
        let mut is_facet = vec![false; m];
        let mut flat: Vec<f64> = Vec::new();
        let mut rhs: Vec<f64> = Vec::new();
        for i in 0..m {
            if !keep[i] || is_facet[i] {
                continue;
            }
            loop {
                flat.clear();
                rhs.clear();
                for &j in &facets {
                    flat.extend_from_slice(&p.a[j]);
                    rhs.push(p.b[j]);
                }
                flat.extend_from_slice(&p.a[i]);
                rhs.push(p.b[i] + 1.0);
                let neg: Vec<f64> = p.a[i].iter().map(|v| -v).collect();
                let mut buf = Vec::with_capacity(flat.len() + 2 * n * n);
                buf.extend_from_slice(&flat);
                let (out, _) = solve_boxed_flat(&neg, buf, &rhs, GEOMETRY_BIG, &settings);
                let SimplexOutcome::Optimal(opt) = out else {
                    // Keep the row when the LP cannot decide.
                    facets.push(i);
                    is_facet[i] = true;
                    break;
                };
                if -opt.value <= p.b[i] + tol {
                    keep[i] = false; // implied by facets already found
                    break;
                }
                // Shoot from the centre towards the LP optimum; the first row hit
                // among the candidates is a facet of the set.
                let d: Vec<f64> = opt.y.iter().zip(&centre).map(|(x, c)| x - c).collect();
                let mut hit = i;
                let mut t_hit = f64::INFINITY;
                for j in 0..m {
                    if !keep[j] || is_facet[j] {
                        continue;
                    }
                    let ad = dot(&p.a[j], &d);
                    if ad > POLYTOPE_RAY_HIT {
                        let t = (p.b[j] - dot(&p.a[j], &centre)) / ad;
                        if t < t_hit {
                            t_hit = t;
                            hit = j;
                        }
                    }
                }
                facets.push(hit);
                is_facet[hit] = true;
                if hit == i {
                    break;
                }
            }
        }
        true
    }

    /// Merge rows with identical normalised coefficients, keeping the tightest.
    fn dedup_rows(&self) -> HPolytope {
        use std::collections::HashMap;
        let mut index: HashMap<Vec<i64>, usize> = HashMap::new();
        let mut a: Vec<Vec<f64>> = Vec::new();
        let mut b: Vec<f64> = Vec::new();
        for (r, &bi) in self.a.iter().zip(&self.b) {
            let key: Vec<i64> = r.iter().map(|v| (v * 1e10).round() as i64).collect();
            match index.get(&key) {
                Some(&k) => b[k] = b[k].min(bi),
                None => {
                    index.insert(key, a.len());
                    a.push(r.clone());
                    b.push(bi);
                }
            }
        }
        HPolytope { a, b }
    }
}

// ---- Emptiness, extent and vertices (the geometric tests of spec validation) ----------

/// Largest dimension for which vertices are enumerated by brute force.
pub(crate) const MAX_VERTEX_DIM: usize = 6;
/// Largest dimension of a box whose 2^n vertices are listed.
pub(crate) const MAX_BOX_VERTEX_DIM: usize = 12;
/// Largest number of row subsets tried by vertex enumeration.
pub(crate) const MAX_VERTEX_SUBSETS: u64 = 2_000_000;

/// Why a geometric test could not be completed.
#[derive(Debug, Clone, PartialEq)]
pub enum GeometryError {
    /// The reference LP solver gave no verdict.
    Lp(String),
    /// Vertex enumeration refused: dimension above [`MAX_VERTEX_DIM`]
    /// (H-form) or [`MAX_BOX_VERTEX_DIM`] (box).
    DimensionTooLarge(usize),
    /// Vertex enumeration refused: more than [`MAX_VERTEX_SUBSETS`] row subsets.
    TooManySubsets(u64),
}

/// Per-coordinate extent of a non-empty polytope; `None` where unbounded.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Extent {
    /// Minimum of each coordinate, `None` if unbounded below.
    pub lower: Vec<Option<f64>>,
    /// Maximum of each coordinate, `None` if unbounded above.
    pub upper: Vec<Option<f64>>,
}

impl HPolytope {
    /// Whether no point satisfies all rows (decided by an LP feasibility problem with the
    /// reference solver; `HPolytope::is_empty` only says whether there are no rows).
    pub(crate) fn is_empty_set(&self) -> Result<bool, GeometryError> {
        let c = vec![0.0; self.dim()];
        match solve_lp(&c, &self.a, &self.b, &[], &[]) {
            LpOutcome::Optimal { .. } => Ok(false),
            LpOutcome::Infeasible => Ok(true),
            LpOutcome::Unbounded => Err(GeometryError::Lp(
                "feasibility LP with zero objective reported unbounded".into(),
            )),
            LpOutcome::Failed(m) => Err(GeometryError::Lp(m)),
        }
    }

    /// Minimum and maximum of every coordinate (2·dim LPs). Call only on a
    /// non-empty polytope; an infeasible LP is reported as an error.
    pub(crate) fn extent(&self) -> Result<Extent, GeometryError> {
        let n = self.dim();
        let mut lower = Vec::with_capacity(n);
        let mut upper = Vec::with_capacity(n);
        for i in 0..n {
            for sign in [1.0, -1.0] {
                let mut c = vec![0.0; n];
                c[i] = sign;
                let bound = match solve_lp(&c, &self.a, &self.b, &[], &[]) {
                    LpOutcome::Optimal { value, .. } => Some(sign * value),
                    LpOutcome::Unbounded => None,
                    LpOutcome::Infeasible => {
                        return Err(GeometryError::Lp(
                            "extent LP infeasible on a set checked non-empty".into(),
                        ))
                    }
                    LpOutcome::Failed(m) => return Err(GeometryError::Lp(m)),
                };
                if sign > 0.0 {
                    lower.push(bound);
                } else {
                    upper.push(bound);
                }
            }
        }
        Ok(Extent { lower, upper })
    }

    /// Vertices of a non-empty bounded polytope by brute force: every subset of `dim`
    /// rows whose normals are independent (Gaussian elimination,
    /// [`crate::dense::solve_square`], pivot floor [`POLYTOPE_VERTEX_PIVOT`]) gives a
    /// candidate point; points satisfying
    /// all rows (tolerance [`POLYTOPE_VERTEX_MEMBERSHIP`]·(1+|x|∞)) are kept, near-duplicates
    /// ([`POLYTOPE_VERTEX_DUPLICATE`]·(1+|x|∞))
    /// merged, and the result sorted lexicographically.
    pub fn vertices(&self) -> Result<Vec<Vec<f64>>, GeometryError> {
        let n = self.dim();
        let m = self.a.len();
        if n > MAX_VERTEX_DIM {
            return Err(GeometryError::DimensionTooLarge(n));
        }
        let subsets =
            binomial(m as u64, n as u64).map_or(u64::MAX, |c| u64::try_from(c).unwrap_or(u64::MAX));
        if subsets > MAX_VERTEX_SUBSETS {
            return Err(GeometryError::TooManySubsets(subsets));
        }
        let mut found: Vec<Vec<f64>> = Vec::new();
        let mut idx: Vec<usize> = (0..n).collect();
        if n == 0 || n > m {
            return Ok(found);
        }
        loop {
            let rows: Vec<f64> = idx
                .iter()
                .flat_map(|&i| self.a[i].iter().copied())
                .collect();
            let rhs: Vec<f64> = idx.iter().map(|&i| self.b[i]).collect();
            if let Some(x) = solve_square(rows, rhs, n, POLYTOPE_VERTEX_PIVOT) {
                let scale = 1.0 + x.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                let duplicate = found
                    .iter()
                    .any(|y| max_diff(y, &x) <= POLYTOPE_VERTEX_DUPLICATE * scale);
                if !duplicate && self.contains(&x, POLYTOPE_VERTEX_MEMBERSHIP * scale) {
                    found.push(x);
                }
            }
            if !next_subset(&mut idx, m) {
                break;
            }
        }
        found.sort_by(|p, q| lex_cmp(p, q));
        Ok(found)
    }
}

/// The 2^n vertices of a box: vertex k takes `upper[i]` where bit i of k is set,
/// `lower[i]` otherwise. Exact duplicates (coordinates with `lower == upper`) are
/// dropped, keeping the first occurrence. Refused above [`MAX_BOX_VERTEX_DIM`].
pub(crate) fn box_vertices(lower: &[f64], upper: &[f64]) -> Result<Vec<Vec<f64>>, GeometryError> {
    let n = lower.len().min(upper.len());
    if n > MAX_BOX_VERTEX_DIM {
        return Err(GeometryError::DimensionTooLarge(n));
    }
    let mut out: Vec<Vec<f64>> = Vec::new();
    for k in 0..(1usize << n) {
        let v: Vec<f64> = (0..n)
            .map(|i| {
                if (k >> i) & 1 == 1 {
                    upper[i]
                } else {
                    lower[i]
                }
            })
            .collect();
        if !out.contains(&v) {
            out.push(v);
        }
    }
    Ok(out)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s.max((x - y).abs()))
}

fn lex_cmp(a: &[f64], b: &[f64]) -> std::cmp::Ordering {
    for (x, y) in a.iter().zip(b) {
        match x.total_cmp(y) {
            std::cmp::Ordering::Equal => continue,
            other => return other,
        }
    }
    a.len().cmp(&b.len())
}

/// Advances `idx` to the next increasing k-subset of 0..m; false after the last.
pub(crate) fn next_subset(idx: &mut [usize], m: usize) -> bool {
    let k = idx.len();
    let mut i = k;
    while i > 0 {
        i -= 1;
        if idx[i] < m - k + i {
            idx[i] += 1;
            for j in i + 1..k {
                idx[j] = idx[j - 1] + 1;
            }
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chebyshev_of_box() {
        let p = HPolytope::from_box(&[-1.0, 0.0], &[1.0, 4.0]).normalized();
        let (c, r) = p.chebyshev_ball().unwrap();
        assert!((r - 1.0).abs() < 1e-9);
        assert!(c[0].abs() < 1e-9);
        assert!(p.contains(&c, 0.0));
    }

    #[test]
    fn empty_polytope_has_no_ball() {
        let p = HPolytope::new(vec![vec![1.0], vec![-1.0]], vec![0.0, -1.0]);
        assert!(p.chebyshev_ball().is_none());
    }

    #[test]
    fn redundancy_removal_keeps_the_facets_only() {
        let mut p = HPolytope::from_box(&[-1.0, -1.0], &[1.0, 1.0]);
        p.a.push(vec![1.0, 1.0]);
        p.b.push(5.0); // implied
        p.a.push(vec![2.0, 0.0]);
        p.b.push(2.0); // duplicate of x <= 1
        p.a.push(vec![1.0, 1.0]);
        p.b.push(1.5); // a real facet cutting the corner
        let q = p.remove_redundant(1e-9);
        assert_eq!(q.len(), 5);
        assert!(q.contains(&[0.7, 0.7], 1e-12));
        assert!(!q.contains(&[0.9, 0.9], 1e-12));
    }

    fn approx(a: &[Vec<f64>], b: &[Vec<f64>]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| max_diff(x, y) < 1e-9)
    }

    #[test]
    fn box_rows_and_vertices() {
        let p = HPolytope::from_box(&[-1.0, 0.0], &[2.0, 3.0]);
        assert_eq!(p.b, vec![2.0, 1.0, 3.0, 0.0]);
        assert_eq!(p.a[1], vec![-1.0, 0.0]);
        let v = box_vertices(&[-1.0, 0.0], &[2.0, 3.0]).unwrap();
        assert_eq!(
            v,
            vec![
                vec![-1.0, 0.0],
                vec![2.0, 0.0],
                vec![-1.0, 3.0],
                vec![2.0, 3.0]
            ]
        );
        assert_eq!(box_vertices(&[1.0, 0.0], &[1.0, 3.0]).unwrap().len(), 2);
        assert_eq!(
            box_vertices(&[0.0; 13], &[1.0; 13]),
            Err(GeometryError::DimensionTooLarge(13))
        );
        assert_eq!(box_vertices(&[0.0; 12], &[1.0; 12]).unwrap().len(), 4096);
        // brute force agrees with the box formula (after sorting)
        let mut bv = v.clone();
        bv.sort_by(|p, q| lex_cmp(p, q));
        assert!(approx(&p.vertices().unwrap(), &bv));
    }

    #[test]
    fn triangle_with_redundant_row() {
        // x >= 0, y >= 0, x + y <= 1, plus redundant x <= 5 and a duplicate of x+y<=1
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let p = HPolytope {
            a: vec![
                vec![-1.0, 0.0],
                vec![0.0, -1.0],
                vec![s, s],
                vec![1.0, 0.0],
                vec![s, s],
            ],
            b: vec![0.0, 0.0, s, 5.0, s],
        };
        assert!(!p.is_empty_set().unwrap());
        let ext = p.extent().unwrap();
        assert!((ext.upper[0].unwrap() - 1.0).abs() < 1e-8);
        assert!(ext.lower[1].unwrap().abs() < 1e-8);
        let v = p.vertices().unwrap();
        assert!(
            approx(&v, &[vec![0.0, 0.0], vec![0.0, 1.0], vec![1.0, 0.0]]),
            "{v:?}"
        );
    }

    #[test]
    fn empty_and_unbounded() {
        let empty = HPolytope {
            a: vec![vec![1.0], vec![-1.0]],
            b: vec![0.0, -1.0],
        };
        assert!(empty.is_empty_set().unwrap());
        // a half-strip: x >= 0, 0 <= y <= 1
        let strip = HPolytope {
            a: vec![vec![-1.0, 0.0], vec![0.0, 1.0], vec![0.0, -1.0]],
            b: vec![0.0, 1.0, 0.0],
        };
        assert!(!strip.is_empty_set().unwrap());
        let ext = strip.extent().unwrap();
        assert_eq!(ext.upper[0], None);
        assert!(ext.lower[0].is_some() && ext.upper[1].is_some());
    }

    #[test]
    fn enumeration_limits() {
        let p = HPolytope::from_box(&[0.0; 7], &[1.0; 7]);
        assert_eq!(p.vertices(), Err(GeometryError::DimensionTooLarge(7)));
        let mut idx = vec![0, 1];
        let mut all = vec![idx.clone()];
        while next_subset(&mut idx, 4) {
            all.push(idx.clone());
        }
        assert_eq!(all.len(), 6);
        assert_eq!(all[5], vec![2, 3]);
    }

    #[test]
    fn cross_polytope_3d() {
        // |x|+|y|+|z| <= 1 : 8 rows, 6 vertices
        let s = 1.0 / 3f64.sqrt();
        let mut a = Vec::new();
        for k in 0..8 {
            a.push(
                (0..3)
                    .map(|i| if (k >> i) & 1 == 1 { s } else { -s })
                    .collect(),
            );
        }
        let p = HPolytope { a, b: vec![s; 8] };
        let v = p.vertices().unwrap();
        assert_eq!(v.len(), 6, "{v:?}");
        assert!((v[0][0] + 1.0).abs() < 1e-9);
    }
}
