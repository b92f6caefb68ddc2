//! H-polytopes of the problem spec and the few geometric tests validation needs:
//! emptiness and boundedness (through the reference LP solver) and brute-force
//! vertex enumeration for small dimensions.

use crate::lp::reference::{solve_lp, LpOutcome};

/// The crate's polytope type. In a validated [`Problem`](super::Problem) every set has at
/// least one row, all rows have the same length (the dimension), and rows have unit
/// Euclidean norm: box sets give rows `+e_i` and `-e_i`; H-form input rows `(a_i, b_i)` are
/// divided by `|a_i|₂`. Rows are kept in input order and are not checked for redundancy.
pub use crate::geometry::HPolytope;

/// Largest dimension for which vertices are enumerated by brute force.
pub const MAX_VERTEX_DIM: usize = 6;
/// Largest dimension of a box whose 2^n vertices are listed.
pub const MAX_BOX_VERTEX_DIM: usize = 12;
/// Largest number of row subsets tried by vertex enumeration.
pub const MAX_VERTEX_SUBSETS: u64 = 2_000_000;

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
pub struct Extent {
    /// Minimum of each coordinate, `None` if unbounded below.
    pub lower: Vec<Option<f64>>,
    /// Maximum of each coordinate, `None` if unbounded above.
    pub upper: Vec<Option<f64>>,
}

impl HPolytope {
    /// Whether no point satisfies all rows (decided by an LP feasibility problem with the
    /// reference solver; `HPolytope::is_empty` only says whether there are no rows).
    pub fn is_empty_set(&self) -> Result<bool, GeometryError> {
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
    pub fn extent(&self) -> Result<Extent, GeometryError> {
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
    /// rows whose normals are independent gives a candidate point; points satisfying
    /// all rows (tolerance 1e-9·(1+|x|∞)) are kept, near-duplicates (1e-8·(1+|x|∞))
    /// merged, and the result sorted lexicographically.
    pub fn vertices(&self) -> Result<Vec<Vec<f64>>, GeometryError> {
        let n = self.dim();
        let m = self.a.len();
        if n > MAX_VERTEX_DIM {
            return Err(GeometryError::DimensionTooLarge(n));
        }
        let subsets = binomial(m as u64, n as u64);
        if subsets > MAX_VERTEX_SUBSETS {
            return Err(GeometryError::TooManySubsets(subsets));
        }
        let mut found: Vec<Vec<f64>> = Vec::new();
        let mut idx: Vec<usize> = (0..n).collect();
        if n == 0 || n > m {
            return Ok(found);
        }
        loop {
            let rows: Vec<&[f64]> = idx.iter().map(|&i| self.a[i].as_slice()).collect();
            let rhs: Vec<f64> = idx.iter().map(|&i| self.b[i]).collect();
            if let Some(x) = solve_square(&rows, &rhs) {
                let scale = 1.0 + x.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                let duplicate = found.iter().any(|y| max_diff(y, &x) <= 1e-8 * scale);
                if !duplicate && self.contains(&x, 1e-9 * scale) {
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
pub fn box_vertices(lower: &[f64], upper: &[f64]) -> Result<Vec<Vec<f64>>, GeometryError> {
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

fn binomial(n: u64, k: u64) -> u64 {
    if k > n {
        return 0;
    }
    let k = k.min(n - k);
    let mut r: u64 = 1;
    for i in 0..k {
        // r * (n - i) / (i + 1) stays integral; saturate instead of overflowing.
        r = r.saturating_mul(n - i) / (i + 1);
    }
    r
}

/// Advances `idx` to the next increasing k-subset of 0..m; false after the last.
fn next_subset(idx: &mut [usize], m: usize) -> bool {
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

/// Solves a square system by Gaussian elimination with partial pivoting; `None`
/// when a pivot falls below 1e-10 (rows are unit-norm, so this is scale-free).
fn solve_square(rows: &[&[f64]], rhs: &[f64]) -> Option<Vec<f64>> {
    let n = rhs.len();
    let mut m: Vec<Vec<f64>> = rows
        .iter()
        .zip(rhs)
        .map(|(r, &b)| {
            let mut v = r.to_vec();
            v.push(b);
            v
        })
        .collect();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[piv][col].abs() < 1e-10 {
            return None;
        }
        m.swap(col, piv);
        let (top, rest) = m.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for row in rest.iter_mut() {
            let f = row[col] / pivot_row[col];
            if f != 0.0 {
                for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| m[r][c] * x[c]).sum();
        x[r] = (m[r][n] - s) / m[r][r];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(binomial(10, 3), 120);
        assert_eq!(binomial(3, 5), 0);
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
