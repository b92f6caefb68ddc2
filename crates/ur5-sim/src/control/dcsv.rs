//! The dynamic confined space of velocities (DCSV, paper eqs. 12–14, Lemma 1) and its
//! polyhedral inner approximations (docs/ur5.md §12).
//!
//! ρ1 = ‖z2,F‖⁻¹, ρ2 = ‖z2,τ‖⁻¹, ρ3 = ‖V_b‖. For the flexible joint 1 the fast variables are
//! its torque preload z2,τ = K(q1,ref − q1) − C q̇1 [N·m] (what the spring–damper transmits)
//! and the force preload z2,F = z2,τ / ℓ(q) [N] that torque exerts at the tool, with ℓ the
//! lever ‖J_b,v[:, 1]‖ (tool speed per unit joint-1 rate).
//!
//! * (12): γ11ρ1 + γ12ρ2 ≤ ρ3 ≤ γ21ρ1 + γ22ρ2 and ρ3 ≤ V*;
//! * (13): ρᵀCρ ≤ V*, C = diag(a, b);
//! * (14), Lemma 1: Ω = {ρ : (c/p) σ ⟨[1 1], ρ⟩ + ρᵀ[[a, c(1−p)/(2p)], [·, b]]ρ ≤ V*},
//!   c = γ12 − γ22, p > 1, σ_k = ‖A2(θ_k)‖₁ / (‖z2,k+1‖₁ − ‖A2(θ_k)‖₁‖z2,k‖₁).
//!
//! The sets of (13) and (14) are quadratic, not polytopes; [`inner_polygon`] gives a
//! polygon inside them (boundary points on rays of the first quadrant plus the origin:
//! chords of a convex set stay inside it), which is the sound way to use them in an LP.

/// DCSV constants.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Dcsv {
    /// γ11, γ12 (lower plane), γ21, γ22 (upper plane).
    pub gamma: [f64; 4],
    /// V*.
    pub v_star: f64,
    /// C = diag(a, b) of the first integral.
    pub a: f64,
    /// See `a`.
    pub b: f64,
    /// p > 1 of Lemma 1.
    pub p: f64,
}

/// ρ = (ρ1, ρ2, ρ3) from the fast variables and the tool twist norm.
pub fn rho(force_preload: f64, torque_preload: f64, twist_norm: f64) -> [f64; 3] {
    [
        1.0 / force_preload.abs(),
        1.0 / torque_preload.abs(),
        twist_norm,
    ]
}

/// σ_k of Lemma 1 (∞ when the denominator is not positive).
pub fn sigma(a2_norm1: f64, z2_next_norm1: f64, z2_norm1: f64) -> f64 {
    let den = z2_next_norm1 - a2_norm1 * z2_norm1;
    if den > 0.0 {
        a2_norm1 / den
    } else {
        f64::INFINITY
    }
}

impl Dcsv {
    /// Constants that put every sample of a reference run inside (12) and (13) with a margin
    /// (documented calibration: lower planes at half the smallest ratio ρ3/(ρ1+ρ2), upper
    /// planes at twice the largest, V* = 1.2 max ρ3, a and b so that each coordinate alone
    /// uses at most half of V*). Samples with ρ3 below `min_speed` (arm at rest) are
    /// ignored. None when no sample qualifies.
    pub fn calibrate(samples: &[[f64; 3]], min_speed: f64, p: f64) -> Option<Self> {
        let moving: Vec<&[f64; 3]> = samples
            .iter()
            .filter(|r| r[2] > min_speed && r.iter().all(|v| v.is_finite()))
            .collect();
        if moving.is_empty() {
            return None;
        }
        let ratio = |r: &[f64; 3]| r[2] / (r[0] + r[1]);
        let lo = moving
            .iter()
            .map(|r| ratio(r))
            .fold(f64::INFINITY, f64::min);
        let hi = moving.iter().map(|r| ratio(r)).fold(0.0, f64::max);
        let v_star = 1.2 * moving.iter().map(|r| r[2]).fold(0.0, f64::max);
        let m1 = moving.iter().map(|r| r[0] * r[0]).fold(0.0, f64::max);
        let m2 = moving.iter().map(|r| r[1] * r[1]).fold(0.0, f64::max);
        Some(Self {
            gamma: [0.5 * lo, 0.5 * lo, 2.0 * hi, 2.0 * hi],
            v_star,
            a: 0.5 * v_star / m1,
            b: 0.5 * v_star / m2,
            p,
        })
    }

    /// (12): between the two planes and below V*.
    pub fn in_cone(&self, r: &[f64; 3]) -> bool {
        let [g11, g12, g21, g22] = self.gamma;
        g11 * r[0] + g12 * r[1] <= r[2] && r[2] <= g21 * r[0] + g22 * r[1] && r[2] <= self.v_star
    }

    /// (13): ρᵀCρ ≤ V*.
    pub fn in_first_integral(&self, r: &[f64; 3]) -> bool {
        self.a * r[0] * r[0] + self.b * r[1] * r[1] <= self.v_star
    }

    /// Quadratic form and linear term of Ω (14) for a given σ.
    pub fn omega_form(&self, sigma: f64) -> ([[f64; 2]; 2], [f64; 2]) {
        let c = self.gamma[1] - self.gamma[3];
        let off = c * (1.0 - self.p) / (2.0 * self.p);
        let lin = c / self.p * sigma;
        ([[self.a, off], [off, self.b]], [lin, lin])
    }

    /// ρ ∈ Ω (14) for the given σ.
    pub fn in_omega(&self, r: &[f64; 3], sigma: f64) -> bool {
        let (m, l) = self.omega_form(sigma);
        quad(&m, &l, [r[0], r[1]]) <= self.v_star
    }
}

/// Share of the moving samples (ρ3 > `min_speed`) inside each DCSV set.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Membership {
    /// Samples considered (arm moving).
    pub samples: usize,
    /// Fraction inside (12).
    pub cone: f64,
    /// Fraction inside (13).
    pub first_integral: f64,
    /// Fraction inside Ω (14) with σ of the previous fast sample.
    pub omega: f64,
    /// Fraction inside (12) and (13), the DCSV proper.
    pub dcsv: f64,
    /// Fraction inside all three.
    pub all: f64,
}

impl Dcsv {
    /// Membership of a run: `rho[k]` and `sigma[k]` (σ_{k−1} for sample k) per sample.
    pub fn membership(&self, rho: &[[f64; 3]], sigma: &[f64], min_speed: f64) -> Membership {
        let mut m = Membership::default();
        let (mut cone, mut fi, mut om, mut both, mut all) =
            (0usize, 0usize, 0usize, 0usize, 0usize);
        for (r, s) in rho.iter().zip(sigma) {
            if r[2] <= min_speed || r.iter().any(|v| !v.is_finite()) {
                continue;
            }
            m.samples += 1;
            let (c, f, o) = (
                self.in_cone(r),
                self.in_first_integral(r),
                s.is_finite() && self.in_omega(r, *s),
            );
            cone += usize::from(c);
            fi += usize::from(f);
            om += usize::from(o);
            both += usize::from(c && f);
            all += usize::from(c && f && o);
        }
        let n = m.samples.max(1) as f64;
        m.cone = cone as f64 / n;
        m.first_integral = fi as f64 / n;
        m.omega = om as f64 / n;
        m.dcsv = both as f64 / n;
        m.all = all as f64 / n;
        m
    }
}

/// ‖A‖₁ (largest column sum of absolute values) of a 2×2 matrix.
pub fn norm1(a: &[[f64; 2]; 2]) -> f64 {
    (a[0][0].abs() + a[1][0].abs()).max(a[0][1].abs() + a[1][1].abs())
}

fn quad(m: &[[f64; 2]; 2], l: &[f64; 2], x: [f64; 2]) -> f64 {
    l[0] * x[0]
        + l[1] * x[1]
        + m[0][0] * x[0] * x[0]
        + 2.0 * m[0][1] * x[0] * x[1]
        + m[1][1] * x[1] * x[1]
}

/// A polygon {x : H x ≤ k} inside the convex set {x ≥ 0 : xᵀMx + lᵀx ≤ v} (M positive
/// definite, v > 0): its vertices are the origin and the boundary points on `rays` rays
/// evenly spaced over the first quadrant. Returns (H rows, k) with unit-norm rows, or None
/// when M is not positive definite (the set is then not convex and no chord argument holds).
pub fn inner_polygon(
    m: &[[f64; 2]; 2],
    l: &[f64; 2],
    v: f64,
    rays: usize,
) -> Option<(Vec<[f64; 2]>, Vec<f64>)> {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if !(m[0][0] > 0.0 && det > 0.0 && v > 0.0 && rays >= 2) {
        return None;
    }
    let mut pts = Vec::with_capacity(rays);
    for i in 0..rays {
        let phi = std::f64::consts::FRAC_PI_2 * i as f64 / (rays - 1) as f64;
        let d = [phi.cos(), phi.sin()];
        // t² dᵀMd + t lᵀd − v = 0, positive root (written to avoid cancellation).
        let qa = quad(m, &[0.0, 0.0], d);
        let qb = l[0] * d[0] + l[1] * d[1];
        let t = 2.0 * v / (qb + (qb * qb + 4.0 * qa * v).sqrt());
        pts.push([t * d[0], t * d[1]]);
    }
    let mut h = vec![[-1.0, 0.0], [0.0, -1.0]];
    let mut k = vec![0.0, 0.0];
    for w in pts.windows(2) {
        // Outward normal of the chord from w[0] to w[1] (counter-clockwise order).
        let e = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
        let n = [e[1], -e[0]];
        let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
        if len == 0.0 {
            continue;
        }
        let n = [n[0] / len, n[1] / len];
        h.push(n);
        k.push(n[0] * w[0][0] + n[1] * w[0][1]);
    }
    Some((h, k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn inner_polygon_is_inside_and_converges() {
        let m = [[2.0, -0.3], [-0.3, 1.0]];
        let l = [0.2, 0.1];
        let v = 3.0;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut last_fraction = 0.0;
        for rays in [3, 8, 32, 128] {
            let (h, k) = inner_polygon(&m, &l, v, rays).unwrap();
            let (mut in_set, mut in_poly) = (0, 0);
            for _ in 0..20_000 {
                let x = [rng.random_range(0.0..2.0), rng.random_range(0.0..2.0)];
                let inside_poly = h
                    .iter()
                    .zip(&k)
                    .all(|(r, b)| r[0] * x[0] + r[1] * x[1] <= *b + 1e-12);
                let inside_set = quad(&m, &l, x) <= v;
                assert!(
                    !inside_poly || inside_set,
                    "polygon point {x:?} outside the set"
                );
                in_set += usize::from(inside_set);
                in_poly += usize::from(inside_poly);
            }
            let fraction = in_poly as f64 / in_set as f64;
            assert!(fraction >= last_fraction, "{fraction} < {last_fraction}");
            last_fraction = fraction;
        }
        assert!(last_fraction > 0.99, "{last_fraction}");
        assert!(inner_polygon(&[[1.0, 2.0], [2.0, 1.0]], &l, v, 8).is_none());
    }

    #[test]
    fn calibration_contains_its_samples() {
        let samples: Vec<[f64; 3]> = (1..50)
            .map(|i| {
                let s = i as f64;
                [1.0 / (0.5 + s), 1.0 / (0.2 + 0.1 * s), 0.01 * s]
            })
            .collect();
        let d = Dcsv::calibrate(&samples, 1e-3, 2.0).unwrap();
        for r in &samples {
            assert!(d.in_cone(r) && d.in_first_integral(r), "{r:?} {d:?}");
        }
        assert!(!d.in_cone(&[1.0, 1.0, 10.0 * d.v_star]));
        assert!(Dcsv::calibrate(&[[1.0, 1.0, 0.0]], 1e-3, 2.0).is_none());
        assert_eq!(sigma(0.5, 1.0, 4.0), f64::INFINITY);
        assert!((sigma(0.5, 3.0, 4.0) - 0.5).abs() < 1e-15);
    }
}
