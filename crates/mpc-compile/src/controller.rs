//! What a compiled controller is: the partition and affine laws of one simplex
//! ([`ExplicitController`]) and the list of them over the pieces of a scheduling set
//! ([`ScheduledController`]). The dynamic program produces it, the table writes and reads it.
//!
//! A piece `P ⊆ Θ` is a simplex given by its vertices `v_{P,k}` (points of Θ). For θ ∈ P with
//! barycentric coordinates λ in P, the vertex systems of P are `A(v_{P,k})`, `f(v_{P,k})`, and
//! `Σ_k λ_k A(v_{P,k}) = A(θ)`: so a piece's partition and laws are exactly an
//! [`ExplicitController`] over P's own simplex, with λ in place of θ. A
//! [`ScheduledController`] is the list of these per-piece controllers plus the global vertex
//! systems (which the runtime uses for ẑ).

use crate::geometry::unit_index;
use crate::tolerances::{TABLE_REGION_MEMBERSHIP_F32, TABLE_SCHEDULING_F32};

/// The first-stage explicit controller: everything the on-line law needs.
///
/// On line, with state z and measured θ on the unit simplex:
/// ẑ = Σ_j θ_j (A_j z + f_j); r = the first region (in `regions` order) with
/// `H_r ẑ − k_r <= region_tolerance` row-wise; u = Σ_α θ^α (F_{law(r),α} ẑ + g_{law(r),α}).
#[derive(Clone, Debug, PartialEq)]
pub struct ExplicitController {
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of scheduling parameters (simplex vertices).
    pub ntheta: usize,
    /// Degree d of the law in θ (0: robust law, 1: affine in θ).
    pub degree: usize,
    /// Exponent vectors α (length `ntheta`, sum `degree`), in the order of the law blocks;
    /// all `C(d + nθ − 1, d)` of them, distinct.
    pub monomials: Vec<Vec<u32>>,
    /// `ntheta` vertex matrices A_j, each nz × nz row-major.
    pub a_vertices: Vec<Vec<f64>>,
    /// `ntheta` vertex offsets f_j, each of length nz.
    pub f_vertices: Vec<Vec<f64>>,
    /// Distinct affine laws.
    pub laws: Vec<AffineLaw>,
    /// Regions in table order; the tie rule is: the FIRST region containing ẑ wins.
    pub regions: Vec<Region>,
    /// Membership tolerance: ẑ ∈ r iff `H_r ẑ <= k_r + tol` (the compiler normalises the
    /// rows of H to unit 2-norm, so this is a distance).
    pub region_tolerance: f64,
    /// Hash of the problem specification the controller was compiled from.
    pub spec_hash: [u8; 32],
}

/// One affine law in θ-monomial form.
#[derive(Clone, Debug, PartialEq)]
pub struct AffineLaw {
    /// `monomials × nu × nz`, monomial-major, each block nu × nz row-major.
    pub f: Vec<f64>,
    /// `monomials × nu`, monomial-major.
    pub g: Vec<f64>,
}

/// One critical region `{ẑ : H ẑ <= k}` with its law and optional value.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    /// `rows × nz`, row-major.
    pub h: Vec<f64>,
    /// `rows`.
    pub k: Vec<f64>,
    /// Index into [`ExplicitController::laws`].
    pub law: usize,
    /// Value `a'ẑ + b` on the region, as `(a, b)`; either every region has one or none does.
    pub value: Option<(Vec<f64>, f64)>,
}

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

/// [`vertex_system`] of `m` at every vertex of a piece.
pub(crate) fn vertex_systems(m: &[Vec<f64>], vertices: &[Vec<f64>]) -> Vec<Vec<f64>> {
    vertices.iter().map(|v| vertex_system(m, v)).collect()
}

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

    /// The controller an `f32` table stores: every number that is stored (vertex systems,
    /// piece vertices, laws, region rows and offsets, values) rounded to the nearest `f32`,
    /// the region and scheduling tolerances raised to the `f32` ones
    /// ([`TABLE_REGION_MEMBERSHIP_F32`], [`TABLE_SCHEDULING_F32`]). The per-piece vertex
    /// systems are recomputed from the rounded data (they are not stored).
    pub fn rounded_to_f32(&self) -> ScheduledController {
        let r = |v: &[f64]| -> Vec<f64> { v.iter().map(|&x| f64::from(x as f32)).collect() };
        let a_vertices: Vec<Vec<f64>> = self.a_vertices.iter().map(|a| r(a)).collect();
        let f_vertices: Vec<Vec<f64>> = self.f_vertices.iter().map(|f| r(f)).collect();
        let region_tolerance = self.region_tolerance.max(TABLE_REGION_MEMBERSHIP_F32);
        let pieces = self
            .pieces
            .iter()
            .map(|p| {
                let vertices: Vec<Vec<f64>> = p.vertices.iter().map(|v| r(v)).collect();
                let c = &p.controller;
                let controller = ExplicitController {
                    a_vertices: vertex_systems(&a_vertices, &vertices),
                    f_vertices: vertex_systems(&f_vertices, &vertices),
                    laws: c
                        .laws
                        .iter()
                        .map(|l| AffineLaw {
                            f: r(&l.f),
                            g: r(&l.g),
                        })
                        .collect(),
                    regions: c
                        .regions
                        .iter()
                        .map(|g| Region {
                            h: r(&g.h),
                            k: r(&g.k),
                            law: g.law,
                            value: g.value.as_ref().map(|(a, b)| (r(a), r(&[*b])[0])),
                        })
                        .collect(),
                    region_tolerance,
                    ..c.clone()
                };
                ControllerPiece {
                    vertices,
                    controller,
                }
            })
            .collect();
        ScheduledController {
            a_vertices,
            f_vertices,
            pieces,
            region_tolerance,
            scheduling_tolerance: self.scheduling_tolerance.max(TABLE_SCHEDULING_F32),
            ..self.clone()
        }
    }

    /// True when every stored number is an `f32` value (see [`Self::rounded_to_f32`]).
    pub(crate) fn is_f32(&self) -> bool {
        let f32_values = |v: &[f64]| v.iter().all(|&x| f64::from(x as f32) == x);
        self.a_vertices.iter().all(|a| f32_values(a))
            && self.f_vertices.iter().all(|f| f32_values(f))
            && self.pieces.iter().all(|p| {
                p.vertices.iter().all(|v| f32_values(v))
                    && p.controller
                        .laws
                        .iter()
                        .all(|l| f32_values(&l.f) && f32_values(&l.g))
                    && p.controller.regions.iter().all(|g| {
                        f32_values(&g.h)
                            && f32_values(&g.k)
                            && g.value
                                .as_ref()
                                .is_none_or(|(a, b)| f32_values(a) && f32_values(&[*b]))
                    })
            })
    }

    /// True when the controller is one piece whose vertices are e_0 … e_{nθ−1} in order (what
    /// a version-1 table holds).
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
    pub(crate) fn law_count(&self) -> usize {
        self.pieces.iter().map(|p| p.controller.laws.len()).sum()
    }
}
