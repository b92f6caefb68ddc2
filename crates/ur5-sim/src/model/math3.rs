//! Fixed-size 3-vector and 3×3 matrix helpers.
//!
//! Hand-written on plain arrays: every rigid-body quantity here is 3- or 6-dimensional, the
//! operations are a handful of cross and matrix products, and plain arrays keep them
//! allocation-free and `Copy` without pulling a second linear-algebra crate next to faer.

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A 3×3 matrix, row-major (`m[row][col]`).
pub type Mat3 = [[f64; 3]; 3];

/// The 3×3 identity.
pub const IDENTITY3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// a + b.
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s·a.
pub fn scale(s: f64, a: Vec3) -> Vec3 {
    [s * a[0], s * a[1], s * a[2]]
}

/// a·b.
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b.
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean norm.
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// The skew matrix `[a]` with `[a]b = a × b`.
pub fn hat(a: Vec3) -> Mat3 {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

/// The vector of the skew part of m: vee((m − mᵀ)/2).
pub fn vee_skew(m: &Mat3) -> Vec3 {
    [
        0.5 * (m[2][1] - m[1][2]),
        0.5 * (m[0][2] - m[2][0]),
        0.5 * (m[1][0] - m[0][1]),
    ]
}

/// m·v.
pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// mᵀ·v.
pub fn mat_t_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// a·b.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, cij) in row.iter_mut().enumerate() {
            *cij = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

/// mᵀ.
pub fn transpose(m: &Mat3) -> Mat3 {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}

/// a + b.
pub fn mat_add(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = *a;
    for (ci, bi) in c.iter_mut().zip(b) {
        for (cij, bij) in ci.iter_mut().zip(bi) {
            *cij += bij;
        }
    }
    c
}

/// s·m.
pub fn mat_scale(s: f64, m: &Mat3) -> Mat3 {
    let mut c = *m;
    for row in c.iter_mut() {
        for x in row.iter_mut() {
            *x *= s;
        }
    }
    c
}

/// Rotation by angle `a` about x.
pub fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Rotation by angle `a` about y.
pub fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Rotation by angle `a` about z.
pub fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// URDF roll-pitch-yaw: R = Rz(yaw)·Ry(pitch)·Rx(roll) (fixed axes x, y, z).
pub fn rpy(roll: f64, pitch: f64, yaw: f64) -> Mat3 {
    mat_mul(&rot_z(yaw), &mat_mul(&rot_y(pitch), &rot_x(roll)))
}

/// Rotation by `angle` about the unit axis `axis` (Rodrigues).
pub fn axis_angle(axis: Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let k = hat(axis);
    let k2 = mat_mul(&k, &k);
    mat_add(
        &mat_add(&IDENTITY3, &mat_scale(s, &k)),
        &mat_scale(1.0 - c, &k2),
    )
}

/// Largest absolute entry of a − b.
pub fn mat_max_abs_diff(a: &Mat3, b: &Mat3) -> f64 {
    let mut d: f64 = 0.0;
    for (ai, bi) in a.iter().zip(b) {
        for (x, y) in ai.iter().zip(bi) {
            d = d.max((x - y).abs());
        }
    }
    d
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the matrix notation
mod tests {
    use super::*;

    #[test]
    fn hat_is_cross_product() {
        let a = [0.3, -1.2, 2.0];
        let b = [-0.7, 0.4, 1.1];
        let c1 = mat_vec(&hat(a), b);
        let c2 = cross(a, b);
        for k in 0..3 {
            assert!((c1[k] - c2[k]).abs() < 1e-15);
        }
        assert_eq!(vee_skew(&hat(a)), a);
    }

    #[test]
    fn axis_angle_matches_elementary_rotations() {
        for &a in &[0.0, 0.3, -1.7, 3.0] {
            assert!(mat_max_abs_diff(&axis_angle([1.0, 0.0, 0.0], a), &rot_x(a)) < 1e-15);
            assert!(mat_max_abs_diff(&axis_angle([0.0, 1.0, 0.0], a), &rot_y(a)) < 1e-15);
            assert!(mat_max_abs_diff(&axis_angle([0.0, 0.0, 1.0], a), &rot_z(a)) < 1e-15);
        }
    }

    #[test]
    fn rpy_order_is_z_y_x() {
        // Rotating x by pitch −π/2 about y gives +z; then yaw π/2 about z leaves z alone.
        let r = rpy(
            0.0,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
        );
        let v = mat_vec(&r, [1.0, 0.0, 0.0]);
        assert!((v[2] - 1.0).abs() < 1e-15 && v[0].abs() < 1e-15 && v[1].abs() < 1e-15);
        // Roll is applied first: y rotated by roll π/2 about x gives z, then pitch π/2 about y gives x.
        let r = rpy(
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
            0.0,
        );
        let v = mat_vec(&r, [0.0, 1.0, 0.0]);
        assert!((v[0] - 1.0).abs() < 1e-15, "{v:?}");
    }
}
