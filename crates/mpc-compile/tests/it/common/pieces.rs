//! Hand-made controllers with scheduling pieces (shared by the table, export and CLI tests).
#![allow(dead_code)]

use mpc_compile::table::{
    vertex_system, AffineLaw, ControllerPiece, ExplicitController, Region, ScheduledController,
    SCHEDULING_TOLERANCE,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use super::monomials;

/// Unit vector e_j of length n.
pub fn e(j: usize, n: usize) -> Vec<f64> {
    (0..n).map(|i| if i == j { 1.0 } else { 0.0 }).collect()
}

/// Voronoi cells of `n` random seeds clipped to the box [-1.5, 1.5]^nz, as `(H, k)` with unit
/// rows (oblique facets, neighbours share facets).
fn cells(rng: &mut ChaCha8Rng, nz: usize, n: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let seeds: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..nz).map(|_| rng.random_range(-1.5..1.5)).collect())
        .collect();
    let sq = |p: &[f64]| p.iter().map(|x| x * x).sum::<f64>();
    (0..n)
        .map(|i| {
            let (mut h, mut k) = (Vec::new(), Vec::new());
            for d in 0..nz {
                for sign in [1.0, -1.0] {
                    let mut row = vec![0.0; nz];
                    row[d] = sign;
                    h.extend(row);
                    k.push(1.5);
                }
            }
            for j in (0..n).filter(|&j| j != i) {
                let d: Vec<f64> = (0..nz).map(|t| seeds[j][t] - seeds[i][t]).collect();
                let s = sq(&d).sqrt();
                h.extend(d.iter().map(|x| x / s));
                k.push((sq(&seeds[j]) - sq(&seeds[i])) / (2.0 * s));
            }
            (h, k)
        })
        .collect()
}

/// Global data of a hand-made scheduled controller.
pub struct Global {
    pub nz: usize,
    pub nu: usize,
    pub ntheta: usize,
    pub degree: usize,
    pub a_vertices: Vec<Vec<f64>>,
    pub f_vertices: Vec<Vec<f64>>,
}

impl Global {
    pub fn random(seed: u64, nz: usize, nu: usize, ntheta: usize, degree: usize) -> Global {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Global {
            nz,
            nu,
            ntheta,
            degree,
            a_vertices: (0..ntheta)
                .map(|_| (0..nz * nz).map(|_| rng.random_range(-0.9..0.9)).collect())
                .collect(),
            f_vertices: (0..ntheta)
                .map(|_| (0..nz).map(|_| rng.random_range(-0.1..0.1)).collect())
                .collect(),
        }
    }

    /// A piece with the given vertices and `regions` random Voronoi regions and laws.
    pub fn piece(
        &self,
        seed: u64,
        vertices: Vec<Vec<f64>>,
        regions: usize,
        values: bool,
    ) -> ControllerPiece {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (nz, nu) = (self.nz, self.nu);
        let n = vertices.len();
        let mons = monomials(n, self.degree);
        let m = mons.len();
        let nlaws = regions.div_ceil(2).max(1);
        let laws = (0..nlaws)
            .map(|_| AffineLaw {
                f: (0..m * nu * nz)
                    .map(|_| rng.random_range(-2.0..2.0))
                    .collect(),
                g: (0..m * nu).map(|_| rng.random_range(-1.0..1.0)).collect(),
            })
            .collect();
        let regions = cells(&mut rng, nz, regions)
            .into_iter()
            .enumerate()
            .map(|(i, (h, k))| Region {
                h,
                k,
                law: i % nlaws,
                value: values.then(|| {
                    (
                        (0..nz).map(|_| rng.random_range(-1.0..1.0)).collect(),
                        rng.random_range(0.0..5.0),
                    )
                }),
            })
            .collect();
        let controller = ExplicitController {
            nz,
            nu,
            ntheta: n,
            degree: self.degree,
            monomials: mons,
            a_vertices: vertices
                .iter()
                .map(|v| vertex_system(&self.a_vertices, v))
                .collect(),
            f_vertices: vertices
                .iter()
                .map(|v| vertex_system(&self.f_vertices, v))
                .collect(),
            laws,
            regions,
            region_tolerance: 1e-9,
            spec_hash: std::array::from_fn(|i| (i * 7 + 1) as u8),
        };
        ControllerPiece {
            vertices,
            controller,
        }
    }

    pub fn scheduled(&self, pieces: Vec<ControllerPiece>) -> ScheduledController {
        ScheduledController {
            nz: self.nz,
            nu: self.nu,
            ntheta: self.ntheta,
            degree: self.degree,
            a_vertices: self.a_vertices.clone(),
            f_vertices: self.f_vertices.clone(),
            pieces,
            region_tolerance: 1e-9,
            scheduling_tolerance: SCHEDULING_TOLERANCE,
            spec_hash: std::array::from_fn(|i| (i * 7 + 1) as u8),
        }
    }
}

/// The standard multi-piece test controller: nθ = 4, nz = 2, nu = 1, degree 1, with pieces
/// [e0, e1], [e2, e1] (reversed vertex order), the vertex [e3] (a switching mode), and a
/// triangle with fractional vertices (0.5, 0, 0.5, 0), (0, 0, 0.5, 0.5), (¼, ¼, ¼, ¼).
pub fn four_pieces(seed: u64, values: bool) -> ScheduledController {
    let g = Global::random(seed, 2, 1, 4, 1);
    let n = 4;
    let pieces = vec![
        g.piece(seed + 1, vec![e(0, n), e(1, n)], 7, values),
        g.piece(seed + 2, vec![e(2, n), e(1, n)], 5, values),
        g.piece(seed + 3, vec![e(3, n)], 3, values),
        g.piece(
            seed + 4,
            vec![
                vec![0.5, 0.0, 0.5, 0.0],
                vec![0.0, 0.0, 0.5, 0.5],
                vec![0.25, 0.25, 0.25, 0.25],
            ],
            9,
            values,
        ),
    ];
    g.scheduled(pieces)
}

/// The brief's small example: nθ = 3, pieces [e0, e1] and [e1, e2].
pub fn two_edges(seed: u64, nz: usize, nu: usize, degree: usize) -> ScheduledController {
    let g = Global::random(seed, nz, nu, 3, degree);
    let pieces = vec![
        g.piece(seed + 1, vec![e(0, 3), e(1, 3)], 6, true),
        g.piece(seed + 2, vec![e(1, 3), e(2, 3)], 8, true),
    ];
    g.scheduled(pieces)
}

/// A uniform point of the simplex with `n` vertices.
pub fn simplex_point(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let e: Vec<f64> = (0..n).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|x| x / s).collect()
}

/// θ = Σ_k λ_k v_k.
pub fn theta_of(vertices: &[Vec<f64>], lambda: &[f64]) -> Vec<f64> {
    let nt = vertices[0].len();
    (0..nt)
        .map(|i| vertices.iter().zip(lambda).map(|(v, l)| l * v[i]).sum())
        .collect()
}
