//! The mpLP in the form the exploration solves: inequality rows `G_i z <= w_i + S_i x`
//! (equalities split in two, rows scaled, parameter-only rows moved into the domain)
//! followed by the `2 nz` bounding-box rows, with the law, value and Farkas cut of a
//! basis read from it.

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;

use super::explore::Stop;
use super::screening::{RowScreening, Screen};
use super::{Mplp, MplpError};
use crate::dense::dot;
use crate::lp::simplex::{AffineRhs, InequalityLp, SimplexOptions, SimplexOutcome};
use crate::tolerances::{LP_BOX_BINDING, MPLP_ROW_ZERO};

/// The mpLP as inequality rows `G_i z <= w_i + S_i x` (equalities split in two,
/// rows scaled, parameter-only rows moved into the domain), followed by the
/// `2 nz` bounding-box rows.
pub(super) struct InternalForm {
    pub(super) nz: usize,
    pub(super) nx: usize,
    pub(super) lp: InequalityLp,
    pub(super) w: Vec<f64>,
    /// `S`, row-major (`nx` values per row).
    pub(super) s: Vec<f64>,
    pub(super) c: Vec<f64>,
    pub(super) d: Vec<f64>,
    /// Number of rows before the box rows.
    pub(super) m: usize,
    /// Row groups certified by generators (one unscreened segment without screening).
    pub(super) screen: Screen,
}

impl InternalForm {
    /// The internal form of `p` with box `|z_i| <= big`, and the parameter-only rows
    /// `a x <= b` it moved out (for the domain).
    pub(super) fn new(
        p: &Mplp,
        screening: Option<&RowScreening>,
        big: f64,
    ) -> (Self, Vec<(Vec<f64>, f64)>) {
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
            if gn <= MPLP_ROW_ZERO * scale {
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

    /// Row `row` of `S`.
    pub(super) fn s_row(&self, row: usize) -> &[f64] {
        &self.s[row * self.nx..(row + 1) * self.nx]
    }

    /// Solve the LP at parameter `x` (right-hand side read lazily, pricing screened).
    pub(super) fn solve_at(
        &self,
        x: &[f64],
        warm: &[usize],
        settings: &SimplexOptions,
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
            .any(|(&r, &l)| r >= self.m && l > LP_BOX_BINDING)
    }

    /// What a binding box at an optimum at `x` means: the LP is unbounded below,
    /// certified by a ray `d` (`G d <= 0`, `c'd < 0`; the error states it), or its
    /// optimum lies outside the box, which must grow.
    pub(super) fn binding_box(&self, x: Vec<f64>, settings: &SimplexOptions) -> Stop {
        match self.lp.recession_ray(self.m, settings) {
            Some(ray) => Stop::Error(MplpError::Unbounded { x, ray }),
            None => Stop::BoxTooSmall,
        }
    }

    /// The reach of the rows over the parameter box `[lo, hi]`: the largest
    /// `(|w_i| + Σ_j |S_ij| max(|lo_j|, |hi_j|)) / ‖G_i‖`, how far from the origin a
    /// row's boundary can lie (the scale a larger box must exceed).
    pub(super) fn reach(&self, lo: &[f64], hi: &[f64]) -> f64 {
        let extent: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| l.abs().max(h.abs()))
            .collect();
        (0..self.m).fold(0.0f64, |r, i| {
            let g = self.lp.row(i);
            let norm = dot(g, g).sqrt().max(1e-300); // guard: a zero row is no divisor
            let h = self.w[i].abs()
                + self
                    .s_row(i)
                    .iter()
                    .zip(&extent)
                    .map(|(s, e)| s.abs() * e)
                    .sum::<f64>();
            r.max(h / norm)
        })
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
        Some(self.value_of_law(&gain, &offset))
    }

    /// The value `a'x + b = c'(K x + k) + d'x` of the law `z = K x + k`.
    pub(super) fn value_of_law(&self, gain: &[Vec<f64>], offset: &[f64]) -> (Vec<f64>, f64) {
        let a = (0..self.nx)
            .map(|col| {
                self.c
                    .iter()
                    .zip(gain)
                    .map(|(cv, krow)| cv * krow[col])
                    .sum::<f64>()
                    + self.d[col]
            })
            .collect();
        (a, dot(&self.c, offset))
    }

    /// Optimiser law `z = K x + k` of a basis, or None if singular.
    pub(super) fn law(&self, basis: &[usize]) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `min z1 + 2 z2 + x/2` s.t. `2 z1 <= 4 + 2x`, `0 z <= 3 + x` (a parameter-only
    /// row), `4 z2 <= 8`, `z1 + z2 = 1`, over `x ∈ [−1, 1]`.
    fn tiny() -> Mplp {
        Mplp {
            c: vec![1.0, 2.0],
            d: vec![0.5],
            g: vec![vec![2.0, 0.0], vec![0.0, 0.0], vec![0.0, 4.0]],
            w: vec![4.0, 3.0, 8.0],
            s: vec![vec![2.0], vec![1.0], vec![0.0]],
            aeq: vec![vec![1.0, 1.0]],
            beq: vec![1.0],
            seq: vec![vec![0.0]],
            a_th: vec![vec![1.0], vec![-1.0]],
            b_th: vec![1.0, 1.0],
        }
    }

    #[test]
    fn rows_are_scaled_split_and_boxed() {
        let (form, param_rows) = InternalForm::new(&tiny(), None, 1e7);
        // The parameter-only row moves to the domain as −x <= 3.
        assert_eq!(param_rows, vec![(vec![-1.0], 3.0)]);
        // Rows 0 and 2 scaled by their largest entry (4 and 8), the equality split in
        // two, then the 2·nz box rows.
        assert_eq!((form.nz, form.nx, form.m), (2, 1, 4));
        assert_eq!(form.lp.num_rows(), 4 + 4);
        assert_eq!(form.lp.row(0), &[0.5, 0.0]);
        assert_eq!(form.lp.row(1), &[0.0, 0.5]);
        assert_eq!(form.lp.row(2), &[1.0, 1.0]);
        assert_eq!(form.lp.row(3), &[-1.0, -1.0]);
        assert_eq!(form.lp.row(4), &[1.0, 0.0]);
        assert_eq!(form.w, vec![1.0, 1.0, 1.0, -1.0, 1e7, 1e7, 1e7, 1e7]);
        assert_eq!(form.s_row(0), &[0.5]);
        assert_eq!(form.s_row(5), &[0.0]);
    }

    #[test]
    fn law_value_and_farkas_cut_of_a_basis() {
        let (form, _) = InternalForm::new(&tiny(), None, 1e7);
        // Rows 0 and 1 active: z1 = 2 + x, z2 = 2.
        let (gain, offset) = form.law(&[0, 1]).unwrap();
        assert_eq!(gain, vec![vec![1.0], vec![0.0]]);
        assert_eq!(offset, vec![2.0, 2.0]);
        // Value c'(K x + k) + d'x = 1.5 x + 6.
        assert_eq!(form.value_piece(&[0, 1]), Some((vec![1.5], 6.0)));
        // A singular basis has no law.
        assert!(form.law(&[2, 3]).is_none());
        // A ray's cut is −ray'S x <= ray'w: rows 0 and 3 give −0.5 x <= 1 − 1.
        assert_eq!(form.farkas_cut(&[1.0, 0.0, 0.0, 1.0]), (vec![-0.5], 0.0));
    }

    #[test]
    fn solves_at_a_parameter_from_the_box_start() {
        let (form, _) = InternalForm::new(&tiny(), None, 1e7);
        // At x = 0: z1 <= 2 binds, z2 = 1 − z1 = −1, value 0.
        let SimplexOutcome::Optimal(opt) =
            form.solve_at(&[0.0], &form.start_basis(), &SimplexOptions::default())
        else {
            panic!("expected an optimum");
        };
        assert!((opt.y[0] - 2.0).abs() < 1e-12 && (opt.y[1] + 1.0).abs() < 1e-12);
        assert!(!form.box_binding(&opt.basis, &opt.lambda));
    }
}
