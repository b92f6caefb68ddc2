//! Small dense matrices for joint-space quantities (n×n mass matrix, 6×n Jacobian).
//!
//! n is the number of joints (6 for the UR5); a hand-written Cholesky on a row-major `Vec`
//! is exact enough, allocation-light and keeps the dependency surface small.

use crate::error::SimError;

/// A dense row-major matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Matrix {
    /// A zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Entry (i, j). Panics only on an out-of-range index (a caller bug).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    /// Sets entry (i, j).
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.data[i * self.cols + j] = v;
    }

    /// Row i as a slice.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Rows as nested vectors (for JSON output).
    pub fn to_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows).map(|i| self.row(i).to_vec()).collect()
    }

    /// self·x. `x` must have `cols` entries.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        (0..self.rows)
            .map(|i| self.row(i).iter().zip(x).map(|(a, b)| a * b).sum())
            .collect()
    }

    /// Largest |a_ij − a_ji|.
    pub fn asymmetry(&self) -> f64 {
        let mut d: f64 = 0.0;
        for i in 0..self.rows {
            for j in 0..self.cols.min(self.rows) {
                d = d.max((self.get(i, j) - self.get(j, i)).abs());
            }
        }
        d
    }
}

/// Lower Cholesky factor L of a symmetric positive-definite matrix (A = L Lᵀ).
#[derive(Clone, Debug)]
pub struct Cholesky {
    l: Matrix,
}

impl Cholesky {
    /// Factors `a`; only its lower triangle is read.
    pub fn new(a: &Matrix) -> Result<Self, SimError> {
        let n = a.rows();
        if a.cols() != n {
            return Err(SimError::NotPositiveDefinite);
        }
        let mut l = Matrix::zeros(n, n);
        for j in 0..n {
            let mut d = a.get(j, j);
            for k in 0..j {
                d -= l.get(j, k) * l.get(j, k);
            }
            if !d.is_finite() || d <= 0.0 {
                return Err(SimError::NotPositiveDefinite);
            }
            let djj = d.sqrt();
            l.set(j, j, djj);
            for i in j + 1..n {
                let mut s = a.get(i, j);
                for k in 0..j {
                    s -= l.get(i, k) * l.get(j, k);
                }
                l.set(i, j, s / djj);
            }
        }
        Ok(Self { l })
    }

    /// Solves A x = b.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let n = self.l.rows();
        let mut y = b.to_vec();
        // Forward substitution L y = b, then back substitution Lᵀ x = y.
        for i in 0..n {
            let s: f64 = (0..i).map(|k| self.l.get(i, k) * y[k]).sum();
            y[i] = (y[i] - s) / self.l.get(i, i);
        }
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| self.l.get(k, i) * y[k]).sum();
            y[i] = (y[i] - s) / self.l.get(i, i);
        }
        y
    }

    /// The smallest diagonal entry of L (its square bounds the smallest eigenvalue from above).
    pub fn min_pivot(&self) -> f64 {
        (0..self.l.rows())
            .map(|i| self.l.get(i, i))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the matrix notation
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_spd_system() {
        let mut a = Matrix::zeros(3, 3);
        let vals = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.2], [0.5, -0.2, 2.0]];
        for i in 0..3 {
            for j in 0..3 {
                a.set(i, j, vals[i][j]);
            }
        }
        let x = [0.3, -1.0, 2.0];
        let b = a.mul_vec(&x);
        let c = Cholesky::new(&a).unwrap_or_else(|e| panic!("{e}"));
        let y = c.solve(&b);
        for k in 0..3 {
            assert!((y[k] - x[k]).abs() < 1e-14);
        }
    }

    #[test]
    fn cholesky_rejects_indefinite() {
        let mut a = Matrix::zeros(2, 2);
        a.set(0, 0, 1.0);
        a.set(1, 1, -1.0);
        assert!(Cholesky::new(&a).is_err());
        a.set(1, 1, f64::NAN);
        assert!(Cholesky::new(&a).is_err());
    }
}
