//! The plane a plot shows: two axes of ẑ and fixed values of the other coordinates.
//!
//! Syntax of `--slice` (1-based coordinates, as in the axis labels ẑ1, ẑ2, ...):
//! `I,J` or `I,J:V,V,...` draws ẑI horizontally and ẑJ vertically; the values after `:`
//! fix the remaining coordinates in increasing index order (all of them, or none for all
//! zero). Example for nz = 4: `1,3:0.5,-1` shows ẑ1 × ẑ3 at ẑ2 = 0.5, ẑ4 = −1.

use super::clip::HalfPlane;
use super::PlotError;

/// A 2-D affine slice of ẑ space (or the line itself for nz = 1).
#[derive(Clone, Debug, PartialEq)]
pub struct Slice {
    /// State dimension.
    pub nz: usize,
    /// 0-based horizontal axis.
    pub x: usize,
    /// 0-based vertical axis; `None` for nz = 1 (the plot's vertical axis is a dummy band).
    pub y: Option<usize>,
    /// A point of the plane: the fixed coordinates, zero on the axes (length nz).
    pub point: Vec<f64>,
}

impl Slice {
    /// The default plane: ẑ1 × ẑ2 with every other coordinate 0 (ẑ1 alone for nz = 1).
    pub fn default_for(nz: usize) -> Result<Slice, PlotError> {
        match nz {
            0 => Err(PlotError::Slice("the table has nz = 0".into())),
            1 => Ok(Slice {
                nz,
                x: 0,
                y: None,
                point: vec![0.0],
            }),
            _ => Ok(Slice {
                nz,
                x: 0,
                y: Some(1),
                point: vec![0.0; nz],
            }),
        }
    }

    /// Parses `I,J[:V,...]` for a table of dimension `nz` (see the module docs).
    pub fn parse(text: &str, nz: usize) -> Result<Slice, PlotError> {
        let bad = |why: String| PlotError::Slice(format!("--slice {text:?}: {why}"));
        if nz < 2 {
            return Err(bad(format!(
                "the table has nz = {nz}; a slice needs nz >= 2"
            )));
        }
        let (axes, values) = match text.split_once(':') {
            Some((a, v)) => (a, Some(v)),
            None => (text, None),
        };
        let idx: Vec<&str> = axes.split(',').map(str::trim).collect();
        if idx.len() != 2 {
            return Err(bad("expected two axis indices I,J before ':'".into()));
        }
        let mut ax = [0usize; 2];
        for (k, s) in idx.iter().enumerate() {
            let i: usize = s
                .parse()
                .map_err(|_| bad(format!("axis index {s:?} is not a positive integer")))?;
            if i == 0 || i > nz {
                return Err(bad(format!("axis index {i} outside 1..={nz}")));
            }
            ax[k] = i - 1;
        }
        if ax[0] == ax[1] {
            return Err(bad("the two axes must differ".into()));
        }
        let others: Vec<usize> = (0..nz).filter(|i| !ax.contains(i)).collect();
        let mut point = vec![0.0; nz];
        if let Some(v) = values.filter(|v| !v.trim().is_empty()) {
            let vals: Vec<&str> = v.split(',').map(str::trim).collect();
            if vals.len() != others.len() {
                return Err(bad(format!(
                    "{} fixed values given, the other coordinates are {} (ẑ{})",
                    vals.len(),
                    others.len(),
                    others
                        .iter()
                        .map(|i| (i + 1).to_string())
                        .collect::<Vec<_>>()
                        .join(", ẑ")
                )));
            }
            for (&i, s) in others.iter().zip(&vals) {
                let x: f64 = s
                    .parse()
                    .map_err(|_| bad(format!("value {s:?} is not a number")))?;
                if !x.is_finite() {
                    return Err(bad(format!("value {s:?} is not finite")));
                }
                point[i] = x;
            }
        }
        Ok(Slice {
            nz,
            x: ax[0],
            y: Some(ax[1]),
            point,
        })
    }

    /// The fixed coordinates with their values, for titles (empty for a full plane).
    pub(crate) fn fixed(&self) -> Vec<(usize, f64)> {
        (0..self.nz)
            .filter(|&i| i != self.x && Some(i) != self.y)
            .map(|i| (i, self.point[i]))
            .collect()
    }

    /// The full ẑ of plane point `(x, y)`.
    pub(crate) fn lift(&self, p: [f64; 2]) -> Vec<f64> {
        let mut z = self.point.clone();
        z[self.x] = p[0];
        if let Some(y) = self.y {
            z[y] = p[1];
        }
        z
    }

    /// The plane coordinates of a full ẑ (its projection onto the two axes).
    pub(crate) fn project(&self, z: &[f64]) -> [f64; 2] {
        [z[self.x], self.y.map_or(0.5, |y| z[y])]
    }

    /// The half-planes of the region `{ẑ : h ẑ <= k}` (`h` row-major, nz columns) within
    /// the plane, or `None` when a row without component in the plane excludes the plane
    /// entirely (beyond `tol`). Such rows that hold are dropped.
    pub fn restrict(&self, h: &[f64], k: &[f64], tol: f64) -> Option<Vec<HalfPlane>> {
        let mut out = Vec::with_capacity(k.len());
        for (row, &kr) in h.chunks(self.nz).zip(k) {
            let fixed: f64 = self.point.iter().zip(row).map(|(p, a)| p * a).sum();
            let a = [row[self.x], self.y.map_or(0.0, |y| row[y])];
            let b = kr - fixed;
            if a[0] == 0.0 && a[1] == 0.0 {
                if b < -tol {
                    return None;
                }
                continue;
            }
            out.push(HalfPlane { a, b });
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_axes_and_values() {
        let s = Slice::parse("1,3:0.5,-1", 4).unwrap();
        assert_eq!((s.x, s.y), (0, Some(2)));
        assert_eq!(s.point, vec![0.0, 0.5, 0.0, -1.0]);
        assert_eq!(s.fixed(), vec![(1, 0.5), (3, -1.0)]);
        let s = Slice::parse("2,1", 3).unwrap();
        assert_eq!((s.x, s.y, s.point.clone()), (1, Some(0), vec![0.0; 3]));
        assert_eq!(s.lift([4.0, 5.0]), vec![5.0, 4.0, 0.0]);
        assert_eq!(s.project(&[5.0, 4.0, 9.0]), [4.0, 5.0]);
    }

    #[test]
    fn rejects_bad_slices() {
        for (text, nz) in [
            ("1,1", 3),
            ("0,2", 3),
            ("1,4", 3),
            ("1", 3),
            ("1,2,3", 3),
            ("1,2:1", 4),
            ("1,2:1,x", 4),
            ("1,2:1,inf", 4),
            ("a,b", 3),
            ("1,2", 1),
        ] {
            assert!(Slice::parse(text, nz).is_err(), "{text} nz={nz}");
        }
    }

    #[test]
    fn restriction_moves_fixed_terms_to_the_right() {
        // Row: z1 + 2 z2 + 3 z3 <= 10 at z2 = 1, axes z1 × z3: z1 + 3 z3 <= 8.
        let s = Slice::parse("1,3:1", 3).unwrap();
        let hp = s.restrict(&[1.0, 2.0, 3.0], &[10.0], 0.0).unwrap();
        assert_eq!(
            hp,
            vec![HalfPlane {
                a: [1.0, 3.0],
                b: 8.0
            }]
        );
        // A row only in z2: 1 <= 0.5 fails, the region misses the plane.
        assert!(s.restrict(&[0.0, 1.0, 0.0], &[0.5], 1e-9).is_none());
        // ... and 1 <= 2 holds and is dropped.
        assert_eq!(s.restrict(&[0.0, 1.0, 0.0], &[2.0], 1e-9).unwrap(), vec![]);
    }
}
