//! The explicit controller of a scheduling set made of several pieces (format version 2).
//!
//! A piece `P ⊆ Θ` is a simplex given by its vertices `v_{P,k}` (points of Θ). For θ ∈ P with
//! barycentric coordinates λ in P, the vertex systems of P are `A(v_{P,k})`, `f(v_{P,k})`, and
//! `Σ_k λ_k A(v_{P,k}) = A(θ)`: so a piece's partition and laws are exactly an
//! [`ExplicitController`] over P's own simplex, with λ in place of θ. A
//! [`ScheduledController`] is the list of these per-piece controllers plus the global vertex
//! systems (which the runtime uses for ẑ).

use super::{ExplicitController, TableWriteError};

/// Explicit controllers on the pieces of a scheduling set.
///
/// On line, with state z and measured θ: the piece is the first `P` (in `pieces` order) whose
/// barycentric coordinates λ of θ are all ≥ −tol and reproduce θ; ẑ = Σ_j θ_j (A_j z + f_j);
/// then `pieces[P].controller` is evaluated at (ẑ, λ).
#[derive(Clone, Debug, PartialEq)]
pub struct ScheduledController {
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of vertices of Θ.
    pub ntheta: usize,
    /// Degree d of the law in λ.
    pub degree: usize,
    /// `ntheta` vertex matrices A_j of Θ, each nz × nz row-major.
    pub a_vertices: Vec<Vec<f64>>,
    /// `ntheta` vertex offsets f_j of Θ.
    pub f_vertices: Vec<Vec<f64>>,
    /// Pieces in table order (the first piece containing θ wins).
    pub pieces: Vec<ControllerPiece>,
    /// Region membership tolerance (every piece uses it).
    pub region_tolerance: f64,
    /// Tolerance of the piece test on λ (see `docs/table-format.md`).
    pub scheduling_tolerance: f64,
    /// Hash of the problem specification.
    pub spec_hash: [u8; 32],
}

/// One piece: its vertices in Θ and the explicit controller over it (in λ coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerPiece {
    /// Vertices `v_{P,k}` (each of length nθ, on the unit simplex).
    pub vertices: Vec<Vec<f64>>,
    /// The controller over the piece: `ntheta` = number of vertices of the piece,
    /// `a_vertices`/`f_vertices` = [`vertex_system`] at the piece's vertices.
    pub controller: ExplicitController,
}

/// Tolerance of the piece test written by the compiler (equal to the runtime's θ tolerance).
pub const SCHEDULING_TOLERANCE: f64 = mpc_runtime::THETA_TOL;

/// `Σ_j v_j M_j` for vertex data `m` (one flat vector per vertex of Θ). A unit vector `v = e_j`
/// returns `m[j]` bit for bit (so a piece with vertices of Θ reproduces the spec's data exactly).
pub fn vertex_system(m: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
    if let Some(j) = unit_index(v) {
        return m[j].clone();
    }
    let mut out = vec![0.0; m.first().map_or(0, Vec::len)];
    for (mj, &vj) in m.iter().zip(v) {
        if vj != 0.0 {
            for (o, x) in out.iter_mut().zip(mj) {
                *o += vj * x;
            }
        }
    }
    out
}

/// `Some(j)` when `v` is the unit vector e_j.
pub fn unit_index(v: &[f64]) -> Option<usize> {
    let j = v.iter().position(|&x| x == 1.0)?;
    v.iter()
        .enumerate()
        .all(|(i, &x)| i == j || x == 0.0)
        .then_some(j)
}

impl ScheduledController {
    /// A scheduled controller with the single piece Θ (what a version-1 table holds).
    pub fn whole_simplex(controller: ExplicitController) -> Self {
        let n = controller.ntheta;
        let vertices = (0..n)
            .map(|j| (0..n).map(|i| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        ScheduledController {
            nz: controller.nz,
            nu: controller.nu,
            ntheta: n,
            degree: controller.degree,
            a_vertices: controller.a_vertices.clone(),
            f_vertices: controller.f_vertices.clone(),
            region_tolerance: controller.region_tolerance,
            scheduling_tolerance: SCHEDULING_TOLERANCE,
            spec_hash: controller.spec_hash,
            pieces: vec![ControllerPiece {
                vertices,
                controller,
            }],
        }
    }

    /// True when the controller is one piece whose vertices are e_0 … e_{nθ−1} in order: it is
    /// then written in format version 1.
    pub fn is_whole_simplex(&self) -> bool {
        self.pieces.len() == 1
            && self.pieces[0].vertices.len() == self.ntheta
            && self.pieces[0]
                .vertices
                .iter()
                .enumerate()
                .all(|(j, v)| unit_index(v) == Some(j))
    }

    /// Total regions over all pieces.
    pub fn region_count(&self) -> usize {
        self.pieces.iter().map(|p| p.controller.regions.len()).sum()
    }

    /// Total distinct laws over all pieces (laws are per piece).
    pub fn law_count(&self) -> usize {
        self.pieces.iter().map(|p| p.controller.laws.len()).sum()
    }

    /// Checks the piece geometry and every piece's controller against the global data.
    pub fn validate(&self) -> Result<(), TableWriteError> {
        let dim = |m: String| TableWriteError::Dimension(m);
        if self.pieces.is_empty() {
            return Err(dim("a scheduled controller needs at least one piece".into()));
        }
        if self.a_vertices.len() != self.ntheta || self.f_vertices.len() != self.ntheta {
            return Err(dim(format!(
                "{} A and {} f vertices for nθ = {}",
                self.a_vertices.len(),
                self.f_vertices.len(),
                self.ntheta
            )));
        }
        if !(self.scheduling_tolerance.is_finite()
            && (0.0..=1e-3).contains(&self.scheduling_tolerance))
        {
            return Err(dim(format!(
                "scheduling_tolerance = {} must be in 0..=1e-3",
                self.scheduling_tolerance
            )));
        }
        for (p, piece) in self.pieces.iter().enumerate() {
            let c = &piece.controller;
            if piece.vertices.is_empty() || piece.vertices.len() > self.ntheta {
                return Err(dim(format!(
                    "piece {p} has {} vertices (1..={} allowed)",
                    piece.vertices.len(),
                    self.ntheta
                )));
            }
            for (k, v) in piece.vertices.iter().enumerate() {
                let on_simplex = v.len() == self.ntheta
                    && v.iter().all(|x| x.is_finite() && *x >= -1e-12)
                    && (v.iter().sum::<f64>() - 1.0).abs() <= 1e-9;
                if !on_simplex {
                    return Err(dim(format!(
                        "piece {p} vertex {k} {v:?} is not a point of Θ"
                    )));
                }
            }
            let same = c.nz == self.nz
                && c.nu == self.nu
                && c.degree == self.degree
                && c.ntheta == piece.vertices.len()
                && c.region_tolerance == self.region_tolerance
                && c.spec_hash == self.spec_hash;
            if !same {
                return Err(dim(format!(
                    "piece {p}: its controller's dimensions, tolerance or hash differ from the table's"
                )));
            }
            super::validate(c)?;
            for (k, v) in piece.vertices.iter().enumerate() {
                if c.a_vertices[k] != vertex_system(&self.a_vertices, v)
                    || c.f_vertices[k] != vertex_system(&self.f_vertices, v)
                {
                    return Err(dim(format!(
                        "piece {p} vertex {k}: its A/f are not the vertex systems at the vertex"
                    )));
                }
            }
        }
        Ok(())
    }
}
