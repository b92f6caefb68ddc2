//! Rigid transforms SE(3), twists in `[v; ω]` order, exponential, logarithm and adjoint.
//!
//! A twist ξ = (v, ω) ∈ R⁶ stands for the se(3) element `[ξ] = [[ω], v; 0, 0]`; a body twist
//! of a moving frame X(t) is the vector of X⁻¹Ẋ. Wrenches are dual, ordered (f; n).

use crate::model::math3::{
    add, cross, dot, hat, mat_add, mat_mul, mat_scale, mat_t_vec, mat_vec, norm, scale, sub,
    transpose, vee_skew, Mat3, Vec3, IDENTITY3,
};

/// A 6-vector: twist (v; ω) or wrench (f; n).
pub type Vec6 = [f64; 6];
/// A 6×6 matrix, row-major.
pub type Mat6 = [[f64; 6]; 6];

/// Linear part (first three entries) of a 6-vector.
pub fn lin(x: &Vec6) -> Vec3 {
    [x[0], x[1], x[2]]
}

/// Angular part (last three entries) of a 6-vector.
pub fn ang(x: &Vec6) -> Vec3 {
    [x[3], x[4], x[5]]
}

/// Joins a linear and an angular part.
pub fn join(l: Vec3, a: Vec3) -> Vec6 {
    [l[0], l[1], l[2], a[0], a[1], a[2]]
}

/// A rigid transform: x ↦ rot·x + trans.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation matrix.
    pub rot: Mat3,
    /// Translation.
    pub trans: Vec3,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Se3 {
    /// The identity transform.
    pub const IDENTITY: Se3 = Se3 {
        rot: IDENTITY3,
        trans: [0.0; 3],
    };

    /// Builds a transform from its parts.
    pub fn new(rot: Mat3, trans: Vec3) -> Self {
        Self { rot, trans }
    }

    /// A pure translation.
    pub fn translation(trans: Vec3) -> Self {
        Self {
            rot: IDENTITY3,
            trans,
        }
    }

    /// A pure rotation.
    pub fn rotation(rot: Mat3) -> Self {
        Self {
            rot,
            trans: [0.0; 3],
        }
    }

    /// self·other.
    pub fn mul(&self, other: &Se3) -> Se3 {
        Se3 {
            rot: mat_mul(&self.rot, &other.rot),
            trans: add(mat_vec(&self.rot, other.trans), self.trans),
        }
    }

    /// self⁻¹.
    pub fn inverse(&self) -> Se3 {
        let rt = transpose(&self.rot);
        Se3 {
            rot: rt,
            trans: scale(-1.0, mat_vec(&rt, self.trans)),
        }
    }

    /// Applies the transform to a point.
    pub fn act_point(&self, p: Vec3) -> Vec3 {
        add(mat_vec(&self.rot, p), self.trans)
    }

    /// The homogeneous 4×4 matrix.
    pub fn to_matrix(&self) -> [[f64; 4]; 4] {
        let r = &self.rot;
        let p = &self.trans;
        [
            [r[0][0], r[0][1], r[0][2], p[0]],
            [r[1][0], r[1][1], r[1][2], p[1]],
            [r[2][0], r[2][1], r[2][2], p[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// Ad_T·ξ: a twist given in the frame moved by T, expressed in the reference frame.
    pub fn adjoint_twist(&self, xi: &Vec6) -> Vec6 {
        let w = mat_vec(&self.rot, ang(xi));
        let v = add(mat_vec(&self.rot, lin(xi)), cross(self.trans, w));
        join(v, w)
    }

    /// Ad_{T⁻¹}·ξ, without forming T⁻¹.
    pub fn inverse_adjoint_twist(&self, xi: &Vec6) -> Vec6 {
        let w = ang(xi);
        let v = sub(lin(xi), cross(self.trans, w));
        join(mat_t_vec(&self.rot, v), mat_t_vec(&self.rot, w))
    }

    /// (Ad_{T⁻¹})ᵀ·F: a wrench given in the frame moved by T, expressed in the reference frame.
    pub fn transform_wrench(&self, f: &Vec6) -> Vec6 {
        let force = mat_vec(&self.rot, lin(f));
        let torque = add(mat_vec(&self.rot, ang(f)), cross(self.trans, force));
        join(force, torque)
    }

    /// The 6×6 adjoint matrix `[[R, [p]R], [0, R]]` for `[v; ω]` twists.
    pub fn adjoint(&self) -> Mat6 {
        let r = &self.rot;
        let pr = mat_mul(&hat(self.trans), r);
        let mut a = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] = r[i][j];
                a[i][j + 3] = pr[i][j];
                a[i + 3][j + 3] = r[i][j];
            }
        }
        a
    }

    /// Largest absolute entry difference of the homogeneous matrices.
    pub fn max_abs_diff(&self, other: &Se3) -> f64 {
        let a = self.to_matrix();
        let b = other.to_matrix();
        let mut d: f64 = 0.0;
        for (ai, bi) in a.iter().zip(&b) {
            for (x, y) in ai.iter().zip(bi) {
                d = d.max((x - y).abs());
            }
        }
        d
    }
}

/// The Lie bracket ad_V·X = `[V, X]` of two twists.
pub fn ad(v: &Vec6, x: &Vec6) -> Vec6 {
    let (vl, va) = (lin(v), ang(v));
    let (xl, xa) = (lin(x), ang(x));
    join(add(cross(va, xl), cross(vl, xa)), cross(va, xa))
}

/// −ad_Vᵀ·F, the force cross product V ×* F used in Newton–Euler.
pub fn ad_dual(v: &Vec6, f: &Vec6) -> Vec6 {
    let (vl, va) = (lin(v), ang(v));
    let (fl, fa) = (lin(f), ang(f));
    join(cross(va, fl), add(cross(vl, fl), cross(va, fa)))
}

/// 6-vector dot product (twist·wrench is power).
pub fn dot6(a: &Vec6, b: &Vec6) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Below this rotation angle the closed forms switch to Taylor series.
const SMALL_ANGLE: f64 = 1e-4;

/// (sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³) with series near θ = 0.
fn exp_coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let (s, c) = theta.sin_cos();
        (
            s / theta,
            (1.0 - c) / (theta * theta),
            (theta - s) / (theta * theta * theta),
        )
    }
}

/// `exp([ω])` ∈ SO(3).
pub fn so3_exp(w: Vec3) -> Mat3 {
    let (a, b, _) = exp_coefficients(norm(w));
    let k = hat(w);
    mat_add(
        &mat_add(&IDENTITY3, &mat_scale(a, &k)),
        &mat_scale(b, &mat_mul(&k, &k)),
    )
}

/// log(R) ∈ so(3) as a vector ω with |ω| ∈ [0, π].
pub fn so3_log(r: &Mat3) -> Vec3 {
    let cos_t = ((r[0][0] + r[1][1] + r[2][2] - 1.0) * 0.5).clamp(-1.0, 1.0);
    let s = vee_skew(r); // = sin θ · axis
                         // atan2 keeps full precision near 0 and π, where acos of the trace loses half the digits.
    let theta = norm(s).atan2(cos_t);
    if theta < SMALL_ANGLE {
        // θ/sin θ ≈ 1 + θ²/6.
        return scale(1.0 + theta * theta / 6.0, s);
    }
    if theta < 2.0 {
        return scale(theta / theta.sin(), s);
    }
    // Near π, sin θ loses the axis; (R + Rᵀ)/2 − cos θ·I = (1 − cos θ)·a·aᵀ keeps it.
    let b = |i: usize, j: usize| 0.5 * (r[i][j] + r[j][i]) - if i == j { cos_t } else { 0.0 };
    let k = (0..3)
        .max_by(|&i, &j| b(i, i).total_cmp(&b(j, j)))
        .unwrap_or(0);
    let mut axis = [b(0, k), b(1, k), b(2, k)];
    let n = norm(axis);
    axis = scale(1.0 / n, axis);
    // Keep the sign consistent with the skew part (exact sign is free only at θ = π).
    if dot(axis, s) < 0.0 {
        axis = scale(-1.0, axis);
    }
    scale(theta, axis)
}

/// `exp([ξ])` ∈ SE(3) for a twist ξ = (v, ω).
pub fn exp(xi: &Vec6) -> Se3 {
    let w = ang(xi);
    let v = lin(xi);
    let theta = norm(w);
    let (_, b, c) = exp_coefficients(theta);
    let k = hat(w);
    let k2 = mat_mul(&k, &k);
    // p = (I + b[ω] + c[ω]²)·v
    let p = add(add(v, scale(b, mat_vec(&k, v))), scale(c, mat_vec(&k2, v)));
    Se3 {
        rot: so3_exp(w),
        trans: p,
    }
}

/// log(T) as a twist ξ = (v, ω) with |ω| ∈ [0, π] and `exp([ξ]) = T`.
pub fn log(t: &Se3) -> Vec6 {
    let w = so3_log(&t.rot);
    let theta = norm(w);
    // V⁻¹ = I − ½[ω] + d·[ω]², d = (1 − θ sin θ / (2(1 − cos θ)))/θ².
    let d = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let (s, c) = theta.sin_cos();
        (1.0 - theta * s / (2.0 * (1.0 - c))) / (theta * theta)
    };
    let k = hat(w);
    let p = t.trans;
    let kp = mat_vec(&k, p);
    let v = add(sub(p, scale(0.5, kp)), scale(d, mat_vec(&k, kp)));
    join(v, w)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the matrix notation
mod tests {
    use super::*;
    use crate::model::math3::{axis_angle, mat_max_abs_diff};

    fn sample_transforms() -> Vec<Se3> {
        let mut out = Vec::new();
        let axes = [
            [1.0, 0.0, 0.0],
            [0.0, 0.6, 0.8],
            [-0.48, 0.6, 0.64],
            [0.0, 0.0, 1.0],
        ];
        let angles = [
            0.0,
            1e-9,
            3e-5,
            0.2,
            1.0,
            1.99,
            2.01,
            3.0,
            std::f64::consts::PI - 1e-7,
        ];
        for a in axes {
            for &t in &angles {
                out.push(Se3::new(axis_angle(a, t), [0.3, -0.2, 0.9]));
            }
        }
        out
    }

    #[test]
    fn exp_of_log_is_identity_map() {
        for t in sample_transforms() {
            let back = exp(&log(&t));
            assert!(back.max_abs_diff(&t) < 1e-12, "{t:?} -> {back:?}");
        }
    }

    #[test]
    fn log_of_exp_recovers_twist_with_angle_below_pi() {
        let xis = [
            [0.1, -0.2, 0.3, 0.0, 0.0, 0.0],
            [0.1, -0.2, 0.3, 1e-6, -2e-6, 0.0],
            [1.0, 0.5, -0.3, 0.4, -1.1, 0.9],
            [0.0, 0.0, 0.0, 0.0, 2.5, 1.0],
        ];
        for xi in xis {
            let back = log(&exp(&xi));
            for k in 0..6 {
                assert!((back[k] - xi[k]).abs() < 1e-12, "{xi:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn exp_of_pure_rotation_about_offset_axis() {
        // A pure rotation of π/2 about the z axis through q = (1, 0, 0): v = −ω × q.
        let q = [1.0, 0.0, 0.0];
        let w = [0.0, 0.0, std::f64::consts::FRAC_PI_2];
        let v = scale(-1.0, cross(w, q));
        let t = exp(&join(v, w));
        // The origin rotates about (1,0,0) by 90°: ends at (1, −1, 0).
        let p = t.trans;
        assert!((p[0] - 1.0).abs() < 1e-15 && (p[1] + 1.0).abs() < 1e-15 && p[2].abs() < 1e-15);
    }

    #[test]
    fn adjoint_forms_agree() {
        let t = Se3::new(axis_angle([0.0, 0.6, 0.8], 0.7), [0.3, -0.2, 0.9]);
        let xi = [0.5, -1.0, 0.25, 0.3, 0.2, -0.7];
        let a = t.adjoint();
        let mut ax = [0.0; 6];
        for i in 0..6 {
            ax[i] = (0..6).map(|j| a[i][j] * xi[j]).sum();
        }
        let ax2 = t.adjoint_twist(&xi);
        let back = t.inverse_adjoint_twist(&ax2);
        let inv = t.inverse().adjoint_twist(&ax2);
        for k in 0..6 {
            assert!((ax[k] - ax2[k]).abs() < 1e-15);
            assert!((back[k] - xi[k]).abs() < 1e-15);
            assert!((inv[k] - xi[k]).abs() < 1e-15);
        }
        // T·exp(ξ)·T⁻¹ = exp(Ad_T ξ).
        let lhs = t.mul(&exp(&xi)).mul(&t.inverse());
        assert!(lhs.max_abs_diff(&exp(&ax2)) < 1e-14);
        // Power is frame invariant: (Ad_T ξ)·(Ad_{T⁻¹}ᵀ F) = ξ·F.
        let f = [1.0, 2.0, -0.5, 0.1, -0.3, 0.2];
        assert!((dot6(&ax2, &t.transform_wrench(&f)) - dot6(&xi, &f)).abs() < 1e-14);
    }

    #[test]
    fn ad_is_derivative_of_adjoint() {
        // d/ds Ad_{exp(sV)} X at s=0 equals ad_V X.
        let v = [0.2, -0.4, 0.1, 0.5, 0.3, -0.2];
        let x = [0.7, 0.1, -0.3, -0.2, 0.9, 0.4];
        let h = 1e-6;
        let xp = exp(&v.map(|c| c * h)).adjoint_twist(&x);
        let xm = exp(&v.map(|c| -c * h)).adjoint_twist(&x);
        let a = ad(&v, &x);
        for k in 0..6 {
            assert!(((xp[k] - xm[k]) / (2.0 * h) - a[k]).abs() < 1e-9);
        }
        // ad_dual is −ad_Vᵀ: ⟨ad_V X, F⟩ = −⟨X, ad_dual(V, F)⟩.
        let f = [1.0, 2.0, -0.5, 0.1, -0.3, 0.2];
        assert!((dot6(&a, &f) + dot6(&x, &ad_dual(&v, &f))).abs() < 1e-14);
    }

    #[test]
    fn so3_log_near_pi_keeps_axis() {
        let a = [-0.48, 0.6, 0.64];
        let r = axis_angle(a, std::f64::consts::PI);
        let w = so3_log(&r);
        assert!(mat_max_abs_diff(&so3_exp(w), &r) < 1e-12);
        assert!((norm(w) - std::f64::consts::PI).abs() < 1e-12);
    }
}
