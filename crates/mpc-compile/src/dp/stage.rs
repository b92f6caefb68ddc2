//! One stage of the backward dynamic program as an mpLP (docs/formulation.md §2–3).
//!
//! Decision vector of a stage LP, in this order:
//! * `u_α` for every monomial α of degree d (nu each, canonical monomial order);
//! * `t_k(θ)` epigraph polynomials of `‖R(u(θ) − u_ref)‖` (degree d; one for the
//!   ∞-norm, one per row of R for the 1-norm), coefficients in monomial order;
//! * `w`, the worst-case bound of `‖R u‖ + J_{j+1}(successor)`;
//! * stage j >= 1: epigraph scalars of `‖Q(z − z_ref)‖`;
//!   stage 0: epigraph scalars of the vertex penalties `‖Q(ẑ + B_i u(e_i) − z_ref)‖`.
//!
//! The mpLP parameter is `z` (stage j >= 1, domain Z) or `ẑ` (stage 0, domain the
//! exploration box). Every "for all θ" row is a polynomial in θ with affine
//! coefficients in (decision, parameter), homogenised and Pólya-expanded.

use crate::geometry::HPolytope;
use crate::mplp::{GeneratorRows, Mplp, RowScreening};
use crate::polya::{
    monomials, reduce_rows_grouped, AffineForm, AffinePoly, HomogeneousPoly, PolyaError,
    PolyaOperator,
};
use crate::spec::{Norm, Problem};

/// What the next stage hands back: `J_{j+1}` as the max of affine pieces and the
/// feasible set `X_{j+1}`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CostToGo {
    /// Affine pieces `(gradient, constant)` of the cost-to-go.
    pub pieces: Vec<(Vec<f64>, f64)>,
    /// Feasible set in H-form.
    pub feasible: HPolytope,
}

/// Row counts of one stage's Pólya relaxation.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct PolyaRowStats {
    /// Robust scalar polynomial constraints ("for all θ" rows) before expansion.
    pub robust_constraints: usize,
    /// Pólya coefficient rows generated.
    pub rows_before_reduction: usize,
    /// Rows left after removing trivial and duplicate rows.
    pub rows_after_reduction: usize,
}

/// A stage mpLP with what it was built from.
pub struct StageLp {
    /// The mpLP (decision vector as in [`StageLayout`], parameter z or ẑ).
    pub mplp: Mplp,
    /// Row counts of the Pólya relaxation.
    pub polya: PolyaRowStats,
    /// The homogenised robust polynomials (coefficients affine in (decision, parameter)).
    pub robust_polys: Vec<HomogeneousPoly>,
    /// The Pólya rows of every expanded polynomial, grouped under its coefficients.
    pub screening: RowScreening,
}

/// Variable layout of a stage LP.
#[derive(Clone, Debug)]
pub struct StageLayout {
    /// Number of inputs.
    pub nu: usize,
    /// Monomials of degree d (law order).
    pub monomials: Vec<Vec<u32>>,
    /// Number of R-epigraph polynomials.
    pub n_tpoly: usize,
    /// Number of Q-epigraph scalars (stage ≥ 1) or vertex-penalty scalars (stage 0).
    pub n_q: usize,
    /// Stage index (0 = first stage).
    pub stage: usize,
}

impl StageLayout {
    fn new(problem: &Problem, stage: usize) -> Self {
        let monomials = monomials(problem.ntheta, problem.input_degree as u32);
        let r_rows = nonzero_rows(&problem.r);
        let q_rows = nonzero_rows(&problem.q);
        let per_norm = |rows: usize| match problem.norm {
            Norm::Inf => usize::from(rows > 0),
            Norm::One => rows,
        };
        let n_q = if stage == 0 {
            problem.ntheta * per_norm(q_rows)
        } else {
            per_norm(q_rows)
        };
        Self {
            nu: problem.nu,
            monomials,
            n_tpoly: per_norm(r_rows),
            n_q,
            stage,
        }
    }

    /// Index of input `i` of monomial `a`.
    pub fn u(&self, a: usize, i: usize) -> usize {
        a * self.nu + i
    }

    /// Number of monomials of degree d.
    pub fn n_mono(&self) -> usize {
        self.monomials.len()
    }

    /// Index of the coefficient of monomial `a` of epigraph polynomial `k`.
    pub fn t(&self, k: usize, a: usize) -> usize {
        self.nu * self.n_mono() + k * self.n_mono() + a
    }

    /// Index of `w`.
    pub fn w(&self) -> usize {
        self.nu * self.n_mono() + self.n_tpoly * self.n_mono()
    }

    /// Index of the `k`-th Q / vertex-penalty epigraph scalar.
    pub fn q(&self, k: usize) -> usize {
        self.w() + 1 + k
    }

    /// Number of decision variables.
    pub fn n_dec(&self) -> usize {
        self.w() + 1 + self.n_q
    }
}

fn nonzero_rows(m: &[Vec<f64>]) -> usize {
    m.iter().filter(|r| r.iter().any(|v| *v != 0.0)).count()
}

fn nonzero_row_list(m: &[Vec<f64>]) -> Vec<&Vec<f64>> {
    m.iter().filter(|r| r.iter().any(|v| *v != 0.0)).collect()
}

fn add_exp(a: &[u32], b: &[u32]) -> Vec<u32> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

fn unit(ntheta: usize, j: usize) -> Vec<u32> {
    let mut e = vec![0; ntheta];
    e[j] = 1;
    e
}

/// Builder of one stage mpLP.
pub struct StageBuilder<'a> {
    problem: &'a Problem,
    layout: StageLayout,
    next: &'a CostToGo,
    nvar: usize,
    rows: Vec<AffineForm>,
    /// Screening group of every row of `rows`.
    row_group: Vec<Option<usize>>,
    /// Generators ("coefficient ≥ 0" forms) of every screening group.
    generators: Vec<Vec<AffineForm>>,
    robust_constraints: usize,
    /// Every robust polynomial after homogenisation (kept for the Powers–Reznick diagnostic).
    robust_polys: Vec<HomogeneousPoly>,
    op_successor: PolyaOperator,
    op_input: PolyaOperator,
    /// Homogeneous degree of the successor polynomials.
    successor_degree: u32,
    /// False when every vertex has the same B: then B(θ)u(θ) = B u(θ) has degree d.
    input_matrix_varies: bool,
}

/// Adds the generators `more` to a group. Generators with the same linear part
/// (a constraint at another disturbance vertex differs only in its constants) are
/// one generator with the smaller constant: `lin·ξ + c₁ ≥ 0` and `lin·ξ + c₂ ≥ 0`
/// hold together exactly when `lin·ξ + min(c₁, c₂) ≥ 0` does. Otherwise they are
/// appended.
fn merge_generators(group: &mut Vec<AffineForm>, more: Vec<AffineForm>) {
    let aligned = group.len() == more.len() && group.iter().zip(&more).all(|(g, m)| g.lin == m.lin);
    if aligned {
        for (g, m) in group.iter_mut().zip(more) {
            g.constant = g.constant.min(m.constant);
        }
    } else {
        group.extend(more);
    }
}

/// Pólya operator for polynomials of intrinsic degree `degree`.
///
/// For degree ≤ 1 the relaxation is exact at Np = 0: every coefficient of
/// p·(Σθ)^Np of a linear form p = Σ c_i θ_i is a positive combination of the vertex
/// values c_i, and c_i itself is the coefficient of θ_i^(Np+1). So the Np rows are
/// equivalent to the nθ vertex rows, and only those are generated.
fn polya_operator(ntheta: usize, degree: u32, np: u32) -> Result<PolyaOperator, PolyaError> {
    let np = if degree <= 1 { 0 } else { np };
    PolyaOperator::new(ntheta, degree, np)
}

impl<'a> StageBuilder<'a> {
    /// Prepare stage `stage` given the next stage's cost-to-go.
    pub fn new(problem: &'a Problem, stage: usize, next: &'a CostToGo) -> Result<Self, PolyaError> {
        let layout = StageLayout::new(problem, stage);
        let nvar = layout.n_dec() + problem.nz;
        let d = problem.input_degree as u32;
        let np = problem.polya_degree as u32;
        let input_matrix_varies = problem.b.iter().any(|bj| *bj != problem.b[0]);
        // Intrinsic degree: A(θ)z, f(θ), E(θ)v are linear; B(θ)u(θ) is d + 1 (or d
        // when B is constant). Degree-≤1 rows are exact at Np = 0 (see polya_operator);
        // otherwise keep the representation degree d + 1 of docs/formulation.md §4.
        let successor_degree = if d + u32::from(input_matrix_varies) <= 1 {
            1
        } else {
            d + 1
        };
        Ok(Self {
            problem,
            nvar,
            rows: Vec::new(),
            row_group: Vec::new(),
            generators: Vec::new(),
            robust_constraints: 0,
            robust_polys: Vec::new(),
            op_successor: polya_operator(problem.ntheta, successor_degree, np)?,
            op_input: polya_operator(problem.ntheta, d, np)?,
            successor_degree,
            input_matrix_varies,
            layout,
            next,
        })
    }

    /// Test-only: generate every Pólya row as docs/formulation.md §4 writes it (degree d + 1 and
    /// Np for the successor, d and Np for the inputs), without the degree-≤1 reduction,
    /// so that a test can show the two LPs have the same optimum.
    #[cfg(test)]
    fn without_low_degree_reduction(mut self) -> Result<Self, PolyaError> {
        let pr = self.problem;
        let (d, np) = (pr.input_degree as u32, pr.polya_degree as u32);
        self.successor_degree = d + 1;
        self.input_matrix_varies = true;
        self.op_successor = PolyaOperator::new(pr.ntheta, d + 1, np)?;
        self.op_input = PolyaOperator::new(pr.ntheta, d, np)?;
        Ok(self)
    }

    /// Number of Pólya rows [`build`](Self::build) will generate before reduction
    /// (known before any is generated, so that an oversized stage can be refused).
    pub fn rows_before_reduction(&self) -> usize {
        let pr = self.problem;
        let vertices = pr.disturbance_vertices.len().max(1);
        let successor_polys = vertices * (self.next.pieces.len() + self.next.feasible.a.len());
        let input_polys = pr.input_set.a.len() + 2 * nonzero_row_list(&pr.r).len();
        successor_polys.saturating_mul(self.op_successor.output_len())
            + input_polys * self.op_input.output_len()
    }

    /// Columns of every Pólya row: the decision variables, the parameters and the constant.
    pub fn row_columns(&self) -> usize {
        self.nvar + 1
    }

    /// Bytes the stage's rows will take, known before any is generated: every row is a
    /// dense [`AffineForm`] of [`row_columns`](Self::row_columns) reals, and the stage
    /// mpLP built from them holds a second dense copy (`G`, `S`, `w`); about 512 bytes
    /// per row go to allocation headers, screening groups and the reduction's hashing.
    /// Calibrated on two builds: the nz = 2 target shape (1.19 M rows of 22 columns,
    /// estimate 1.03 GB, measured 1.07 GB) and nθ = 32, d = 2 (233 k rows of 1 091
    /// columns, estimate 4.2 GB, measured above 4 GB).
    pub fn memory_estimate(&self) -> u64 {
        let per_row = 16 * self.row_columns() as u64 + 512;
        (self.rows_before_reduction() as u64).saturating_mul(per_row)
    }

    /// Work of one LP solve of the stage, rows × columns² (a dense simplex makes about
    /// `columns` pivots, each reading every row): it grows with nθ and the degrees much
    /// faster than the row count alone.
    pub fn lp_work_estimate(&self) -> f64 {
        let columns = self.row_columns() as f64;
        self.rows_before_reduction() as f64 * columns * columns
    }

    /// The layout of the stage's decision vector.
    pub fn layout(&self) -> &StageLayout {
        &self.layout
    }

    fn param(&self, i: usize) -> usize {
        self.layout.n_dec() + i
    }

    /// Adds `scale · a'y(θ)` with `y(θ)` the successor for disturbance vertex `v`.
    fn add_successor(
        &self,
        p: &mut AffinePoly,
        a: &[f64],
        scale: f64,
        v: Option<&[f64]>,
    ) -> Result<(), PolyaError> {
        let pr = self.problem;
        let nth = pr.ntheta;
        for j in 0..nth {
            let ej = unit(nth, j);
            if self.layout.stage > 0 {
                // θ_j a'A_j z  and  θ_j a'f_j
                for col in 0..pr.nz {
                    let coef: f64 = (0..pr.nz).map(|r| a[r] * pr.a[j][r][col]).sum();
                    if coef != 0.0 {
                        p.add_lin(&ej, self.param(col), scale * coef)?;
                    }
                }
                let af: f64 = (0..pr.nz).map(|r| a[r] * pr.f[j][r]).sum();
                if af != 0.0 {
                    p.add_constant(&ej, scale * af)?;
                }
            }
            // θ_j θ^α a'B_j u_α, or θ^α a'B u_α once when B is constant
            if self.input_matrix_varies || j == 0 {
                for (ai, alpha) in self.layout.monomials.iter().enumerate() {
                    let ex = if self.input_matrix_varies {
                        add_exp(&ej, alpha)
                    } else {
                        alpha.clone()
                    };
                    for i in 0..pr.nu {
                        let coef: f64 = (0..pr.nz).map(|r| a[r] * pr.b[j][r][i]).sum();
                        if coef != 0.0 {
                            p.add_lin(&ex, self.layout.u(ai, i), scale * coef)?;
                        }
                    }
                }
            }
            if let Some(v) = v {
                let aev: f64 = (0..pr.nz)
                    .map(|r| a[r] * pr.e[j][r].iter().zip(v).map(|(x, y)| x * y).sum::<f64>())
                    .sum();
                if aev != 0.0 {
                    p.add_constant(&ej, scale * aev)?;
                }
            }
        }
        if self.layout.stage == 0 {
            // a'ẑ, degree 0
            let zero = vec![0; nth];
            for (col, &ac) in a.iter().enumerate() {
                if ac != 0.0 {
                    p.add_lin(&zero, self.param(col), scale * ac)?;
                }
            }
        }
        Ok(())
    }

    /// Adds `scale · Σ_k t_k(θ)` (the R-norm epigraph).
    fn add_rnorm(&self, p: &mut AffinePoly, scale: f64) -> Result<(), PolyaError> {
        for k in 0..self.layout.n_tpoly {
            for (ai, alpha) in self.layout.monomials.iter().enumerate() {
                p.add_lin(alpha, self.layout.t(k, ai), scale)?;
            }
        }
        Ok(())
    }

    /// Pushes the Pólya rows of a successor polynomial. `join` names the screening
    /// group of the same constraint at an earlier disturbance vertex: the rows of the
    /// two differ only in their constants, so the reduction merges them, and the
    /// merged row (the tighter of the two) is certified by the generators of both,
    /// merged the same way. Returns the group used (None without screening).
    fn push_successor_poly(
        &mut self,
        p: AffinePoly,
        join: Option<usize>,
    ) -> Result<Option<usize>, PolyaError> {
        let h = p.homogenize(self.successor_degree)?;
        let rows = self.op_successor.apply(&h)?;
        Ok(self.push_expanded(h, rows, self.op_successor.np() > 0, join))
    }

    fn push_input_poly(&mut self, p: AffinePoly) -> Result<(), PolyaError> {
        let d = self.problem.input_degree as u32;
        let h = p.homogenize(d)?;
        let rows = self.op_input.apply(&h)?;
        self.push_expanded(h, rows, self.op_input.np() > 0, None);
        Ok(())
    }

    /// Records the Pólya rows of `h`. When Np > 0 they are grouped under the
    /// coefficients of `h`: every row is a positive combination of them (multinomial
    /// weights), so "every coefficient ≥ 0" implies every row (mpLP screening).
    /// With `join`, the coefficients are added to that existing group instead of a
    /// new one (see [`merge_generators`]): every row of either polynomial then holds
    /// where the group's generators hold.
    fn push_expanded(
        &mut self,
        h: HomogeneousPoly,
        rows: Vec<AffineForm>,
        screened: bool,
        join: Option<usize>,
    ) -> Option<usize> {
        self.robust_constraints += 1;
        let group = screened.then(|| {
            let nvar = h.nvar();
            let coefficients = h
                .as_flat()
                .chunks_exact(h.stride())
                .filter(|c| c.iter().any(|&v| v != 0.0))
                .map(|c| AffineForm {
                    lin: c[..nvar].to_vec(),
                    constant: c[nvar],
                });
            match join {
                Some(k) => {
                    merge_generators(&mut self.generators[k], coefficients.collect());
                    k
                }
                None => {
                    self.generators.push(coefficients.collect());
                    self.generators.len() - 1
                }
            }
        });
        self.row_group
            .extend(std::iter::repeat_n(group, rows.len()));
        self.rows.extend(rows);
        self.robust_polys.push(h);
        group
    }

    /// Build the stage mpLP and its Pólya statistics.
    pub fn build(mut self, domain: &HPolytope) -> Result<StageLp, PolyaError> {
        let pr = self.problem;
        let nth = pr.ntheta;
        let d = pr.input_degree as u32;
        let vertices: Vec<Option<Vec<f64>>> = if pr.disturbance_vertices.is_empty() {
            vec![None]
        } else {
            pr.disturbance_vertices.iter().cloned().map(Some).collect()
        };
        let zero = vec![0u32; nth];
        let w_idx = self.layout.w();

        // Screening group of the k-th successor constraint at the first vertex,
        // joined by the same constraint at the other vertices.
        let mut successor_groups: Vec<Option<usize>> = Vec::new();
        for (vi, v) in vertices.iter().enumerate() {
            let mut k = 0;
            let mut push = |builder: &mut Self, p: AffinePoly| -> Result<(), PolyaError> {
                let join = if vi == 0 { None } else { successor_groups[k] };
                let group = builder.push_successor_poly(p, join)?;
                if vi == 0 {
                    successor_groups.push(group);
                }
                k += 1;
                Ok(())
            };
            // Cost: w − Σ t_k(θ) − g'y(θ) − b ≥ 0 for every piece (g, b) of J_{j+1}.
            for (g, b) in &self.next.pieces {
                let mut p = AffinePoly::new(nth, self.nvar, self.successor_degree)?;
                p.add_lin(&zero, w_idx, 1.0)?;
                p.add_constant(&zero, -b)?;
                self.add_rnorm(&mut p, -1.0)?;
                self.add_successor(&mut p, g, -1.0, v.as_deref())?;
                push(&mut self, p)?;
            }
            // Successor feasibility: h_i − H_i y(θ) ≥ 0.
            let feas = self.next.feasible.clone();
            for (row, &rhs) in feas.a.iter().zip(&feas.b) {
                let mut p = AffinePoly::new(nth, self.nvar, self.successor_degree)?;
                p.add_constant(&zero, rhs)?;
                self.add_successor(&mut p, row, -1.0, v.as_deref())?;
                push(&mut self, p)?;
            }
        }
        // Inputs: b_i − P_i u(θ) ≥ 0.
        for (row, &rhs) in pr.input_set.a.iter().zip(&pr.input_set.b) {
            let mut p = AffinePoly::new(nth, self.nvar, d)?;
            p.add_constant(&zero, rhs)?;
            for (ai, alpha) in self.layout.monomials.iter().enumerate() {
                for (i, &coef) in row.iter().enumerate() {
                    if coef != 0.0 {
                        p.add_lin(alpha, self.layout.u(ai, i), -coef)?;
                    }
                }
            }
            self.push_input_poly(p)?;
        }
        // R-norm epigraph: t_k(θ) − σ R_r (u(θ) − u_ref) ≥ 0.
        let r_rows: Vec<Vec<f64>> = nonzero_row_list(&pr.r).into_iter().cloned().collect();
        for (ri, rrow) in r_rows.iter().enumerate() {
            let k = match pr.norm {
                Norm::Inf => 0,
                Norm::One => ri,
            };
            let r_uref: f64 = rrow.iter().zip(&pr.u_ref).map(|(a, b)| a * b).sum();
            for sigma in [1.0, -1.0] {
                let mut p = AffinePoly::new(nth, self.nvar, d)?;
                for (ai, alpha) in self.layout.monomials.iter().enumerate() {
                    p.add_lin(alpha, self.layout.t(k, ai), 1.0)?;
                    for (i, &coef) in rrow.iter().enumerate() {
                        if coef != 0.0 {
                            p.add_lin(alpha, self.layout.u(ai, i), -sigma * coef)?;
                        }
                    }
                }
                p.add_constant(&zero, sigma * r_uref)?;
                self.push_input_poly(p)?;
            }
        }

        let rows_before = self.rows.len();
        let reduced = reduce_rows_grouped(std::mem::take(&mut self.rows), &self.row_group)?;
        let (rows, row_group) = (reduced.rows, reduced.groups);
        let stats = PolyaRowStats {
            robust_constraints: self.robust_constraints,
            rows_before_reduction: rows_before,
            rows_after_reduction: rows.len(),
        };

        let n_dec = self.layout.n_dec();
        let nz = pr.nz;
        let mut g = Vec::with_capacity(rows.len() + 8);
        let mut w = Vec::with_capacity(rows.len() + 8);
        let mut s = Vec::with_capacity(rows.len() + 8);
        // form ≥ 0  ⇔  −lin_dec·dec <= const + lin_par·x
        for f in &rows {
            g.push(f.lin[..n_dec].iter().map(|v| -v).collect::<Vec<f64>>());
            w.push(f.constant);
            s.push(f.lin[n_dec..].to_vec());
        }
        // 0 <= w <= cost_bound.
        let mut row = vec![0.0; n_dec];
        row[w_idx] = 1.0;
        g.push(row.clone());
        w.push(pr.cost_bound);
        s.push(vec![0.0; nz]);
        row[w_idx] = -1.0;
        g.push(row);
        w.push(0.0);
        s.push(vec![0.0; nz]);

        // Epigraph rows of the θ-independent Q terms.
        let q_rows: Vec<Vec<f64>> = nonzero_row_list(&pr.q).into_iter().cloned().collect();
        let mut c = vec![0.0; n_dec];
        c[w_idx] = 1.0;
        let per_vertex = self.layout.n_q.checked_div(nth).unwrap_or(0);
        let n_blocks = if self.layout.stage == 0 { nth } else { 1 };
        for block in 0..n_blocks {
            for (ri, qrow) in q_rows.iter().enumerate() {
                let k = match pr.norm {
                    Norm::Inf => 0,
                    Norm::One => ri,
                };
                let var = if self.layout.stage == 0 {
                    self.layout.q(block * per_vertex + k)
                } else {
                    self.layout.q(k)
                };
                let q_zref: f64 = qrow.iter().zip(&pr.z_ref).map(|(a, b)| a * b).sum();
                for sigma in [1.0, -1.0] {
                    // σ Q_r (x + [B_i u(e_i)] − z_ref) <= s  ⇔
                    // σ Q_r B_i u(e_i) − s <= σ Q_r z_ref − σ Q_r x
                    let mut grow = vec![0.0; n_dec];
                    grow[var] = -1.0;
                    if self.layout.stage == 0 {
                        // u(e_i) is the coefficient of the monomial d·e_i.
                        let mut vertex_exp = vec![0u32; nth];
                        vertex_exp[block] = d;
                        let ai = self
                            .layout
                            .monomials
                            .iter()
                            .position(|m| *m == vertex_exp)
                            .ok_or(PolyaError::TooLarge)?;
                        for i in 0..pr.nu {
                            let qb: f64 = (0..nz).map(|r| qrow[r] * pr.b[block][r][i]).sum();
                            grow[self.layout.u(ai, i)] += sigma * qb;
                        }
                    }
                    g.push(grow);
                    w.push(sigma * q_zref);
                    s.push(qrow.iter().map(|v| -sigma * v).collect());
                }
            }
        }
        let q_weight = if self.layout.stage == 0 {
            pr.vertex_penalty
        } else {
            1.0
        };
        for k in 0..self.layout.n_q {
            c[self.layout.q(k)] = q_weight;
        }

        // Generators in the mpLP's form, like the rows above.
        let groups = self
            .generators
            .iter()
            .map(|forms| GeneratorRows {
                g: forms
                    .iter()
                    .map(|f| f.lin[..n_dec].iter().map(|v| -v).collect())
                    .collect(),
                w: forms.iter().map(|f| f.constant).collect(),
                s: forms.iter().map(|f| f.lin[n_dec..].to_vec()).collect(),
            })
            .collect();
        let mut row_group = row_group;
        row_group.resize(g.len(), None);
        let screening = RowScreening { groups, row_group };
        let mplp = Mplp {
            c,
            d: Vec::new(),
            g,
            w,
            s,
            aeq: Vec::new(),
            beq: Vec::new(),
            seq: Vec::new(),
            a_th: domain.a.clone(),
            b_th: domain.b.clone(),
        };
        Ok(StageLp {
            mplp,
            polya: stats,
            robust_polys: self.robust_polys,
            screening,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dp::{exploration_box, terminal_cost_to_go};
    use crate::lp::reference::{solve_lp, LpOutcome};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const BESSELMANN: &str = include_str!("../../../../tables/specs/besselmann_lpv.toml");

    fn value_at(lp: &Mplp, x: &[f64]) -> Option<f64> {
        let rhs: Vec<f64> =
            lp.w.iter()
                .zip(&lp.s)
                .map(|(w, s)| w + s.iter().zip(x).map(|(a, b)| a * b).sum::<f64>())
                .collect();
        match solve_lp(&lp.c, &lp.g, &rhs, &[], &[]) {
            LpOutcome::Optimal { value, .. } => Some(value),
            LpOutcome::Infeasible => None,
            other => panic!("reference LP did not solve: {other:?}"),
        }
    }

    /// The degree-≤1 rows generated at Np = 0 give the same LP optimum as the full
    /// Pólya expansion, at random parameters of the first stage and the last stage.
    fn check_equivalent(spec: &str) {
        let problem = Problem::from_toml_str(spec, "test.toml").expect("spec");
        let terminal = terminal_cost_to_go(&problem).expect("terminal");
        let (lo, hi) = exploration_box(&problem).expect("box");
        let domain = HPolytope::from_box(&lo, &hi);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for stage in [0, problem.horizon - 1] {
            let reduced = StageBuilder::new(&problem, stage, &terminal)
                .unwrap()
                .build(&domain)
                .unwrap();
            let full = StageBuilder::new(&problem, stage, &terminal)
                .unwrap()
                .without_low_degree_reduction()
                .unwrap()
                .build(&domain)
                .unwrap();
            assert!(
                reduced.mplp.g.len() < full.mplp.g.len(),
                "no rows were saved"
            );
            let (mut both_feasible, mut both_infeasible) = (0, 0);
            for _ in 0..200 {
                let x: Vec<f64> = lo
                    .iter()
                    .zip(&hi)
                    .map(|(l, h)| rng.random_range(*l..*h))
                    .collect();
                match (value_at(&reduced.mplp, &x), value_at(&full.mplp, &x)) {
                    (Some(a), Some(b)) => {
                        both_feasible += 1;
                        assert!(
                            (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                            "{a} vs {b} at {x:?}"
                        );
                    }
                    (None, None) => both_infeasible += 1,
                    (a, b) => panic!("feasibility differs at {x:?}: {a:?} vs {b:?}"),
                }
            }
            assert!(
                both_feasible > 20,
                "too few feasible samples: {both_feasible}"
            );
            let _ = both_infeasible;
        }
    }

    /// The row count announced before building (used to refuse oversized stages)
    /// is the count the build generates, for every degree, norm and disturbance.
    #[test]
    fn announced_row_count_is_the_generated_count() {
        let variants = [
            BESSELMANN.to_string(),
            BESSELMANN.replace("input_degree = 1", "input_degree = 2"),
            BESSELMANN.replace("polya_degree = 1", "polya_degree = 4"),
            BESSELMANN.replace("norm = \"inf\"", "norm = \"1\""),
            BESSELMANN.replace("input_degree = 1", "input_degree = 0"),
            BESSELMANN.replace(
                "\nA = [",
                "\nE = [ [[0.05], [0.0]], [[0.0], [0.05]] ]\nA = [",
            ) + "\n[disturbance]\nlower = [-1.0]\nupper = [1.0]\n",
        ];
        for spec in &variants {
            let problem = Problem::from_toml_str(spec, "test.toml").expect("spec");
            let terminal = terminal_cost_to_go(&problem).expect("terminal");
            let (lo, hi) = exploration_box(&problem).expect("box");
            let domain = HPolytope::from_box(&lo, &hi);
            assert!(spec.contains("[disturbance]") == (problem.disturbance_vertices.len() == 2));
            for stage in [0, problem.horizon - 1] {
                let builder = StageBuilder::new(&problem, stage, &terminal).unwrap();
                let announced = builder.rows_before_reduction();
                let built = builder.build(&domain).unwrap();
                assert_eq!(announced, built.polya.rows_before_reduction, "{spec}");
            }
        }
    }

    #[test]
    fn low_degree_reduction_is_exact_lpv() {
        // d = 1, B varies: the input and R-epigraph rows (degree 1) are reduced.
        check_equivalent(BESSELMANN);
    }

    #[test]
    fn low_degree_reduction_is_exact_robust_and_constant_b() {
        // d = 0: every row has degree ≤ 1.
        check_equivalent(&BESSELMANN.replace("input_degree = 1", "input_degree = 0"));
        // d = 1 with one B for both vertices and Np = 3: the successor rows have degree 1.
        let constant_b = BESSELMANN
            .replace("[[1.0], [1.0]]", "[[1.0], [-1.0]]")
            .replace("polya_degree = 1", "polya_degree = 3");
        let p = Problem::from_toml_str(&constant_b, "t.toml").unwrap();
        assert!(
            p.b.iter().all(|b| *b == p.b[0]),
            "test spec must have a constant B"
        );
        check_equivalent(&constant_b);
    }
}
