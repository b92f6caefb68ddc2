//! The space a plot's axes live in: ẑ, where the regions `H ẑ <= k` are stored, or the
//! state z itself at a fixed scheduling parameter θ (what MPT draws), through the map
//! ẑ = A(θ) z + f(θ) with A(θ) = Σ_j θ_j A_j and f(θ) = Σ_j θ_j f_j (the global vertices,
//! as the runtime computes ẑ).

use crate::table::{AffineLaw, ExplicitController, Region};

/// The axes of a plot.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Space {
    /// ẑ, the coordinates of the stored regions.
    #[default]
    Zhat,
    /// z at this θ (renormalised onto the simplex): the controller is the table's mapped by
    /// [`in_z_space`].
    Z {
        /// The scheduling parameter (nθ entries of the table, not the piece's λ).
        theta: Vec<f64>,
    },
}

impl Space {
    /// The axis symbol: `ẑ` or `z`.
    pub(crate) fn symbol(&self) -> &'static str {
        match self {
            Space::Zhat => "ẑ",
            Space::Z { .. } => "z",
        }
    }
}

/// `(A(θ), f(θ))`: `Σ_j θ_j A_j` (nz × nz row-major) and `Σ_j θ_j f_j`, summed in the
/// runtime's order (vertex by vertex).
pub fn zhat_map(
    a_vertices: &[Vec<f64>],
    f_vertices: &[Vec<f64>],
    theta: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let nz = f_vertices.first().map_or(0, Vec::len);
    let mut a = vec![0.0; nz * nz];
    let mut f = vec![0.0; nz];
    for ((aj, fj), t) in a_vertices.iter().zip(f_vertices).zip(theta) {
        a.iter_mut().zip(aj).for_each(|(x, y)| *x += t * y);
        f.iter_mut().zip(fj).for_each(|(x, y)| *x += t * y);
    }
    (a, f)
}

/// `m` (rows × nz, row-major) times `a` (nz × nz): the rows of `m` as functions of z.
fn times(m: &[f64], a: &[f64], nz: usize) -> Vec<f64> {
    m.chunks(nz)
        .flat_map(|row| (0..nz).map(move |j| (0..nz).map(|i| row[i] * a[i * nz + j]).sum::<f64>()))
        .collect()
}

/// `m` (rows × nz) times the vector `f`.
fn apply(m: &[f64], f: &[f64], nz: usize) -> Vec<f64> {
    m.chunks(nz)
        .map(|row| row.iter().zip(f).map(|(x, y)| x * y).sum())
        .collect()
}

/// The controller `c` over z at the ẑ map `(a, f)` of [`zhat_map`]: region rows `H A` and
/// offsets `k − H f` (so z is in region r exactly when A z + f is, with the same tolerance:
/// the rows are not renormalised, as the runtime tests `H ẑ − k <= tol`), laws `F A` and
/// `g + F f` per monomial, values `A′a` and `b + a′f`. The result maps z to itself
/// (identity vertices, zero offsets). The laws keep their monomials, so a law is still
/// evaluated at θ (or at the piece's λ).
pub fn in_z_space(c: &ExplicitController, a: &[f64], f: &[f64]) -> ExplicitController {
    let nz = c.nz;
    let regions = c
        .regions
        .iter()
        .map(|r| Region {
            h: times(&r.h, a, nz),
            k: r.k
                .iter()
                .zip(apply(&r.h, f, nz))
                .map(|(k, hf)| k - hf)
                .collect(),
            law: r.law,
            value: r.value.as_ref().map(|(va, vb)| {
                // a′ A as a row vector, and b + a′f.
                (times(va, a, nz), vb + apply(va, f, nz)[0])
            }),
        })
        .collect();
    let laws = c
        .laws
        .iter()
        .map(|l| AffineLaw {
            f: times(&l.f, a, nz),
            g: {
                let ff = apply(&l.f, f, nz);
                l.g.iter().zip(ff).map(|(g, x)| g + x).collect()
            },
        })
        .collect();
    let mut eye = vec![0.0; nz * nz];
    (0..nz).for_each(|i| eye[i * nz + i] = 1.0);
    ExplicitController {
        a_vertices: vec![eye; c.ntheta],
        f_vertices: vec![vec![0.0; nz]; c.ntheta],
        regions,
        laws,
        ..c.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_and_transform_agree_with_zhat() {
        // nz = 2, two vertices.
        let av = vec![vec![1.0, 0.5, 0.0, 2.0], vec![0.0, 1.0, -1.0, 0.0]];
        let fv = vec![vec![0.1, 0.0], vec![0.0, -0.3]];
        let theta = [0.25, 0.75];
        let (a, f) = zhat_map(&av, &fv, &theta);
        let near = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-15);
        assert!(near(&a, &[0.25, 0.875, -0.75, 0.5]), "{a:?}");
        assert!(near(&f, &[0.025, -0.225]), "{f:?}");
        let c = ExplicitController {
            nz: 2,
            nu: 1,
            ntheta: 2,
            degree: 0,
            monomials: vec![vec![0, 0]],
            a_vertices: av,
            f_vertices: fv,
            laws: vec![AffineLaw {
                f: vec![1.0, -2.0],
                g: vec![0.5],
            }],
            regions: vec![Region {
                h: vec![1.0, 0.0, 0.0, 1.0, -0.6, -0.8],
                k: vec![1.0, 2.0, 0.3],
                law: 0,
                value: Some((vec![3.0, 1.0], -1.0)),
            }],
            region_tolerance: 1e-9,
            spec_hash: [0; 32],
        };
        let z = c.clone();
        let cz = in_z_space(&z, &a, &f);
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
        for zz in [[0.3, -1.2], [2.0, 0.7], [-4.0, 1.0]] {
            let zh = [
                a[0] * zz[0] + a[1] * zz[1] + f[0],
                a[2] * zz[0] + a[3] * zz[1] + f[1],
            ];
            let (r, rz) = (&c.regions[0], &cz.regions[0]);
            for i in 0..3 {
                let lhs = dot(&r.h[2 * i..2 * i + 2], &zh) - r.k[i];
                let lhs_z = dot(&rz.h[2 * i..2 * i + 2], &zz) - rz.k[i];
                assert!((lhs - lhs_z).abs() < 1e-12, "{lhs} {lhs_z}");
            }
            let u = dot(&c.laws[0].f, &zh) + c.laws[0].g[0];
            let uz = dot(&cz.laws[0].f, &zz) + cz.laws[0].g[0];
            assert!((u - uz).abs() < 1e-12);
            let (va, vb) = r.value.clone().unwrap();
            let (wa, wb) = rz.value.clone().unwrap();
            assert!((dot(&va, &zh) + vb - dot(&wa, &zz) - wb).abs() < 1e-12);
        }
        assert_eq!(cz.a_vertices[1], vec![1.0, 0.0, 0.0, 1.0]);
        assert_eq!(Space::Z { theta: vec![] }.symbol(), "z");
    }
}
