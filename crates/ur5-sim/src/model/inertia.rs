//! Rigid-body inertia (mass, centre of mass, rotational inertia about the centre of mass).

use crate::model::math3::{
    add, cross, dot, mat_add, mat_mul, mat_scale, mat_vec, scale, sub, transpose, Mat3, Vec3,
    IDENTITY3,
};
use crate::model::se3::{ang, join, lin, Mat6, Se3, Vec6};

/// Inertia of a rigid body, expressed in some body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidInertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vec3,
    /// Rotational inertia about the centre of mass, body-frame axes (kg·m²).
    pub inertia_com: Mat3,
}

impl RigidInertia {
    /// A massless body.
    pub const ZERO: RigidInertia = RigidInertia {
        mass: 0.0,
        com: [0.0; 3],
        inertia_com: [[0.0; 3]; 3],
    };

    /// The spatial inertia G applied to a twist (v; ω): the momentum wrench (f; n) about the
    /// frame origin, f = m(v + ω × c), n = I_c ω + c × f.
    pub fn apply(&self, twist: &Vec6) -> Vec6 {
        let v = lin(twist);
        let w = ang(twist);
        let f = scale(self.mass, add(v, cross(w, self.com)));
        let n = add(mat_vec(&self.inertia_com, w), cross(self.com, f));
        join(f, n)
    }

    /// The 6×6 spatial inertia `[[m·I, −m[c]], [m[c], I_c − m[c][c]]]`.
    pub fn matrix(&self) -> Mat6 {
        let mut g = [[0.0; 6]; 6];
        for (j, e) in IDENTITY3.iter().enumerate() {
            let col = self.apply(&join(*e, [0.0; 3]));
            let col_w = self.apply(&join([0.0; 3], *e));
            for i in 0..6 {
                g[i][j] = col[i];
                g[i][j + 3] = col_w[i];
            }
        }
        g
    }

    /// The same body seen from a frame in which the body frame sits at pose `t`.
    pub fn transformed(&self, t: &Se3) -> RigidInertia {
        RigidInertia {
            mass: self.mass,
            com: t.act_point(self.com),
            inertia_com: mat_mul(&mat_mul(&t.rot, &self.inertia_com), &transpose(&t.rot)),
        }
    }

    /// Two bodies rigidly joined, both expressed in the same frame (parallel-axis theorem).
    pub fn merged(&self, other: &RigidInertia) -> RigidInertia {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return RigidInertia {
                mass: 0.0,
                com: [0.0; 3],
                inertia_com: mat_add(&self.inertia_com, &other.inertia_com),
            };
        }
        let c = scale(
            1.0 / m,
            add(scale(self.mass, self.com), scale(other.mass, other.com)),
        );
        let shifted = |b: &RigidInertia| {
            let d = sub(b.com, c);
            let dd = [
                [d[0] * d[0], d[0] * d[1], d[0] * d[2]],
                [d[1] * d[0], d[1] * d[1], d[1] * d[2]],
                [d[2] * d[0], d[2] * d[1], d[2] * d[2]],
            ];
            let par = mat_add(
                &mat_scale(b.mass * dot(d, d), &IDENTITY3),
                &mat_scale(-b.mass, &dd),
            );
            mat_add(&b.inertia_com, &par)
        };
        RigidInertia {
            mass: m,
            com: c,
            inertia_com: mat_add(&shifted(self), &shifted(other)),
        }
    }

    /// Kinetic energy ½ Vᵀ G V of the body moving with twist V (in this body frame).
    pub fn kinetic_energy(&self, twist: &Vec6) -> f64 {
        let g = self.apply(twist);
        0.5 * twist.iter().zip(&g).map(|(a, b)| a * b).sum::<f64>()
    }
}

/// Inertia of a solid cylinder about its centre, axis along z: (Ixx = Iyy, Izz).
pub fn solid_cylinder(mass: f64, radius: f64, length: f64) -> (f64, f64) {
    let ixx = mass * (3.0 * radius * radius + length * length) / 12.0;
    let izz = mass * radius * radius / 2.0;
    (ixx, izz)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the matrix notation
mod tests {
    use super::*;
    use crate::model::math3::axis_angle;

    fn body() -> RigidInertia {
        RigidInertia {
            mass: 2.5,
            com: [0.1, -0.2, 0.05],
            inertia_com: [
                [0.02, 0.001, -0.002],
                [0.001, 0.03, 0.0],
                [-0.002, 0.0, 0.01],
            ],
        }
    }

    #[test]
    fn matrix_is_symmetric_and_matches_apply() {
        let b = body();
        let g = b.matrix();
        for i in 0..6 {
            for j in 0..6 {
                assert!((g[i][j] - g[j][i]).abs() < 1e-15);
            }
        }
        let v = [0.3, 0.1, -0.2, 0.5, -0.4, 0.9];
        let gv = b.apply(&v);
        for i in 0..6 {
            let r: f64 = (0..6).map(|j| g[i][j] * v[j]).sum();
            assert!((r - gv[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn transformed_inertia_is_congruence_by_adjoint() {
        // G_parent = Ad_{T⁻¹}ᵀ G_child Ad_{T⁻¹}: compare on a twist.
        let b = body();
        let t = Se3::new(axis_angle([0.0, 0.6, 0.8], 0.9), [0.4, 0.1, -0.3]);
        let v_parent = [0.3, 0.1, -0.2, 0.5, -0.4, 0.9];
        let v_child = t.inverse_adjoint_twist(&v_parent);
        let expected = t.transform_wrench(&b.apply(&v_child));
        let got = b.transformed(&t).apply(&v_parent);
        for k in 0..6 {
            assert!((expected[k] - got[k]).abs() < 1e-14);
        }
    }

    #[test]
    fn merged_inertia_adds_momenta() {
        let a = body();
        let b = RigidInertia {
            mass: 0.7,
            com: [-0.3, 0.4, 0.2],
            inertia_com: [
                [0.004, 0.0, 0.0],
                [0.0, 0.002, 0.0005],
                [0.0, 0.0005, 0.003],
            ],
        };
        let v = [0.3, 0.1, -0.2, 0.5, -0.4, 0.9];
        let m = a.merged(&b).apply(&v);
        let s: Vec<f64> = a
            .apply(&v)
            .iter()
            .zip(&b.apply(&v))
            .map(|(x, y)| x + y)
            .collect();
        for k in 0..6 {
            assert!((m[k] - s[k]).abs() < 1e-14);
        }
    }
}
