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
//!
//! γ, V*, a, b come from physical limits ([`PhysicalLimits`], [`Dcsv::from_limits`]), not
//! from a run; p is searched ([`Dcsv::search_p`]). The upper plane of (12), required at every
//! admissible speed, is a bound on the torque preload linear in the lever ℓ
//! ([`Dcsv::preload_bound`]); that bound is what the fast specs impose (`lpv::fast_preload`).

use crate::error::SimError;
use crate::model::robot::Robot;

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

/// The physical limits the DCSV is calibrated from (docs/ur5.md §12 names the sources).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PhysicalLimits {
    /// Joint-1 torque limit τ1,max [N·m] (URDF effort of joint 1).
    pub joint1_torque: f64,
    /// Joint-1 speed limit q̇1,max [rad/s] (URDF velocity of joint 1).
    pub joint1_speed: f64,
    /// Largest tool twist norm ‖V_b‖ the joint speed limits allow at the vertex
    /// configurations [m/s, rad/s] ([`twist_limit`]).
    pub twist_limit: f64,
    /// Smallest power the UR5's safety system resolves [W] (its power-limit trueness).
    pub power_resolution: f64,
}

/// Trueness of the UR5 (CB3) safety system's power limit [W]: a power below it is not
/// told apart from zero (UR5/CB3 user manual, "Limiting safety-related functions").
pub const UR5_POWER_RESOLUTION: f64 = 10.0;

impl PhysicalLimits {
    /// The UR5's limits: joint 1's effort and velocity from the URDF, the twist limit over
    /// `configurations` (the LPV vertex configurations), the safety system's power trueness.
    pub fn ur5(robot: &Robot, configurations: &[Vec<f64>]) -> Result<Self, SimError> {
        let joint1 = robot
            .joints
            .first()
            .ok_or_else(|| SimError::Model("the robot has no joint".into()))?;
        if !(joint1.effort > 0.0 && joint1.velocity > 0.0) {
            return Err(SimError::Model(format!(
                "joint `{}` has no effort or velocity limit in the URDF; the DCSV is calibrated from them",
                joint1.name
            )));
        }
        Ok(Self {
            joint1_torque: joint1.effort,
            joint1_speed: joint1.velocity,
            twist_limit: twist_limit(robot, configurations)?,
            power_resolution: UR5_POWER_RESOLUTION,
        })
    }

    /// Rated mechanical power of joint 1, τ1,max · q̇1,max [W].
    pub fn joint1_power(&self) -> f64 {
        self.joint1_torque * self.joint1_speed
    }
}

/// max over `configurations` and over |q̇_i| ≤ q̇_i,max (URDF velocity limits) of ‖J_b(q) q̇‖.
/// A norm is convex, so its maximum over the box of joint speeds is at one of its 2^n corners.
pub fn twist_limit(robot: &Robot, configurations: &[Vec<f64>]) -> Result<f64, SimError> {
    let n = robot.dof();
    if n > 16
        || robot
            .joints
            .iter()
            .any(|j| j.velocity.is_nan() || j.velocity <= 0.0)
    {
        return Err(SimError::Model(
            "the twist limit needs a velocity limit on every joint (and at most 16 joints)".into(),
        ));
    }
    let mut best = 0.0f64;
    for q in configurations {
        let jac = robot.body_jacobian(q)?;
        for corner in 0..(1usize << n) {
            let qd: Vec<f64> = robot
                .joints
                .iter()
                .enumerate()
                .map(|(i, j)| {
                    if corner >> i & 1 == 1 {
                        j.velocity
                    } else {
                        -j.velocity
                    }
                })
                .collect();
            let v = jac.mul_vec(&qd);
            best = best.max(v.iter().map(|x| x * x).sum::<f64>().sqrt());
        }
    }
    Ok(best)
}

impl Dcsv {
    /// The DCSV from physical limits (docs/ur5.md §12):
    ///
    /// * upper plane γ21 = γ22 = P = τ1,max q̇1,max: when the power the spring transmits, as
    ///   force times linear tool speed and as torque times angular speed, stays below P,
    ///   ‖V_b‖ ≤ ‖v‖ + ‖ω‖ ≤ P ρ1 + P ρ2;
    /// * lower plane γ11 = γ12 = the power the safety system resolves: the moving arm's
    ///   spring transmits a power that can be told from zero;
    /// * V* = the twist limit of the joint speed limits;
    /// * a = γ11² / V*, b = γ12² / V*: the ellipse (13) through the intercepts of the lower
    ///   plane at ρ3 = V*, so every point of (12) is inside (13).
    pub fn from_limits(limits: &PhysicalLimits, p: f64) -> Self {
        let (lo, hi, v_star) = (
            limits.power_resolution,
            limits.joint1_power(),
            limits.twist_limit,
        );
        Self {
            gamma: [lo, lo, hi, hi],
            v_star,
            a: lo * lo / v_star,
            b: lo * lo / v_star,
            p,
        }
    }

    /// The same constants with another p of Lemma 1.
    pub fn with_p(&self, p: f64) -> Self {
        Self { p, ..*self }
    }

    /// The torque-preload bound the upper plane of (12) implies for every admissible speed:
    /// with ρ1 = ℓ ρ2 (z2,F = z2,τ / ℓ), ρ3 ≤ (γ21 ℓ + γ22) ρ2 holds for every ρ3 ≤ V* iff
    /// abs(z2,τ) ≤ (γ21 ℓ + γ22) / V* [N·m]. Linear in the lever ℓ [m].
    pub fn preload_bound(&self, lever: f64) -> f64 {
        (self.gamma[2] * lever + self.gamma[3]) / self.v_star
    }

    /// Ω (14) is convex (its quadratic form positive definite) for this p: only then is the
    /// polygon of [`inner_polygon`] inside it, i.e. only then can Ω be imposed in an LP.
    pub fn omega_is_convex(&self) -> bool {
        let (m, _) = self.omega_form(0.0);
        m[0][0] > 0.0 && m[0][0] * m[1][1] - m[0][1] * m[1][0] > 0.0
    }

    /// Searches p of Lemma 1 over `candidates` (each > 1): the p with the largest `score`
    /// among those for which Ω is convex (ties: the smaller p), or, when Ω is convex for none,
    /// the p with the largest score. Returns the chosen p and every (p, score, convex).
    pub fn search_p(
        &self,
        candidates: &[f64],
        score: &dyn Fn(&Dcsv) -> f64,
    ) -> Option<(f64, Vec<PChoice>)> {
        let table: Vec<PChoice> = candidates
            .iter()
            .filter(|p| **p > 1.0 && p.is_finite())
            .map(|&p| {
                let d = self.with_p(p);
                PChoice {
                    p,
                    score: score(&d),
                    convex: d.omega_is_convex(),
                }
            })
            .collect();
        let best = |convex_only: bool| {
            table
                .iter()
                .filter(|c| c.convex || !convex_only)
                .fold(None::<&PChoice>, |b, c| match b {
                    Some(b) if b.score >= c.score => Some(b),
                    _ => Some(c),
                })
                .map(|c| c.p)
        };
        let p = best(true).or_else(|| best(false))?;
        Some((p, table))
    }
}

impl Dcsv {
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

/// One candidate of [`Dcsv::search_p`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PChoice {
    /// p of Lemma 1.
    pub p: f64,
    /// The search's score (in `compare`: mean Ω membership over the runs).
    pub score: f64,
    /// Ω is convex for this p ([`Dcsv::omega_is_convex`]).
    pub convex: bool,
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
    /// Largest torque preload abs(z2,τ) = 1/ρ2 of the moving samples [N·m] (compare it with the
    /// fast specs' preload bound).
    pub max_torque_preload: f64,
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
            m.max_torque_preload = m.max_torque_preload.max(1.0 / r[1]);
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

    fn limits() -> PhysicalLimits {
        PhysicalLimits {
            joint1_torque: 150.0,
            joint1_speed: 3.15,
            twist_limit: 12.0,
            power_resolution: 10.0,
        }
    }

    /// γ, V*, a, b follow the limits by the documented rules, and the sets mean what the docs
    /// say: power products under P put ρ under the upper plane, the lower plane's intercepts at
    /// V* lie on the ellipse (13), and the preload bound is the upper plane at ρ3 = V*.
    #[test]
    fn physical_calibration_follows_the_limits() {
        let l = limits();
        let d = Dcsv::from_limits(&l, 2.0);
        let power = 150.0 * 3.15;
        assert_eq!(d.gamma, [10.0, 10.0, power, power]);
        assert_eq!(d.v_star, 12.0);
        assert!((d.a - 100.0 / 12.0).abs() < 1e-15 && d.a == d.b, "{d:?}");
        // Intercept of the lower plane at ρ3 = V*: on the boundary of (13).
        let x = d.v_star / d.gamma[0];
        assert!((d.a * x * x - d.v_star).abs() < 1e-9 * d.v_star);
        // Samples whose force × linear speed and torque × angular speed stay under P, and
        // whose twist is under V*, satisfy the upper plane and ρ3 ≤ V*.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..10_000 {
            let (f, t) = (rng.random_range(0.1..500.0), rng.random_range(0.1..150.0));
            let v: f64 = rng.random_range(0.0..(power / f).min(8.0));
            let w: f64 = rng.random_range(0.0..(power / t).min(8.0));
            let r = rho(f, t, (v * v + w * w).sqrt());
            assert!(r[2] <= d.gamma[2] * r[0] + d.gamma[3] * r[1], "{r:?}");
        }
        // The preload bound: at ρ3 = V* and abs(z2,τ) = bound (z2,F = z2,τ/ℓ) the sample is on
        // the upper plane; 1 % more preload leaves it.
        for lever in [0.3, 0.8] {
            let b = d.preload_bound(lever);
            assert!((b - power * (lever + 1.0) / 12.0).abs() < 1e-12, "{b}");
            let upper = |tau: f64| {
                let r = rho(tau / lever, tau, d.v_star);
                d.gamma[2] * r[0] + d.gamma[3] * r[1] - r[2]
            };
            assert!(upper(b).abs() < 1e-9, "{}", upper(b));
            assert!(upper(1.01 * b) < 0.0);
            assert!(upper(0.99 * b) > 0.0);
        }
        // A sample far from the limits' corner is outside: small preload at low speed breaks
        // the lower plane (its power is under the resolution).
        assert!(!d.in_cone(&rho(1.0, 1.0, 0.5)));
        assert!(d.in_cone(&rho(100.0, 80.0, 1.0)));
        assert!(!d.in_cone(&rho(100.0, 80.0, 13.0)), "above V*");
    }

    /// The twist limit of the UR5 bounds the twist of every joint speed within the URDF limits
    /// and is reached (at a corner of the speed box).
    #[test]
    fn twist_limit_bounds_every_admissible_joint_speed() {
        let robot = Robot::ur5().unwrap();
        let q: Vec<Vec<f64>> = vec![vec![0.0, -0.5, -1.0, 0.3, 0.2, 0.0]];
        let v_star = twist_limit(&robot, &q).unwrap();
        let jac = robot.body_jacobian(&q[0]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut best = 0.0f64;
        for _ in 0..20_000 {
            let qd: Vec<f64> = robot
                .joints
                .iter()
                .map(|j| rng.random_range(-j.velocity..=j.velocity))
                .collect();
            let v = jac.mul_vec(&qd);
            best = best.max(v.iter().map(|x| x * x).sum::<f64>().sqrt());
        }
        assert!(best <= v_star * (1.0 + 1e-12), "{best} > {v_star}");
        assert!(best > 0.8 * v_star, "{best} vs {v_star}");
        let l = PhysicalLimits::ur5(&robot, &q).unwrap();
        assert_eq!((l.joint1_torque, l.joint1_speed), (150.0, 3.15));
        assert_eq!(l.twist_limit, v_star);
    }

    /// The p search takes the best score among the p where Ω is convex, not the best overall;
    /// with no convex candidate it takes the best overall; ties go to the smaller p.
    #[test]
    fn p_search_prefers_convex_omega() {
        let d = Dcsv::from_limits(&limits(), 2.0);
        // c = 10 − 472.5; Ω convex iff abs(c)(p − 1)/(2p) < a = 100/12, i.e. p < 1.0374.
        let c = (d.gamma[1] - d.gamma[3]).abs();
        let p_max = 1.0 / (1.0 - 2.0 * d.a / c);
        assert!(d.with_p(0.999 * p_max).omega_is_convex());
        assert!(!d.with_p(1.001 * p_max).omega_is_convex());
        assert!(d.with_p(1.01).omega_is_convex() && !d.with_p(2.0).omega_is_convex());
        let (m, l) = d.with_p(1.01).omega_form(0.3);
        assert!(inner_polygon(&m, &l, d.v_star, 8).is_some());
        let (m, l) = d.with_p(2.0).omega_form(0.3);
        assert!(inner_polygon(&m, &l, d.v_star, 8).is_none());
        // Score grows with p: the search must stop at the largest convex candidate.
        let candidates = [1.001, 1.01, 1.02, 1.5, 2.0, 4.0];
        let (p, table) = d.search_p(&candidates, &|x: &Dcsv| x.p).unwrap();
        assert_eq!(p, 1.02);
        assert_eq!(table.len(), 6);
        assert_eq!(
            table.iter().map(|c| c.convex).collect::<Vec<_>>(),
            [true, true, true, false, false, false]
        );
        // Constant score: the smallest p.
        assert_eq!(d.search_p(&candidates, &|_: &Dcsv| 0.5).unwrap().0, 1.001);
        // No convex candidate: the best overall.
        assert_eq!(
            d.search_p(&[1.5, 3.0, 2.0], &|x: &Dcsv| -x.p).unwrap().0,
            1.5
        );
        // p ≤ 1 is not a candidate.
        assert!(d.search_p(&[0.5, 1.0], &|_: &Dcsv| 1.0).is_none());
        assert_eq!(sigma(0.5, 1.0, 4.0), f64::INFINITY);
        assert!((sigma(0.5, 3.0, 4.0) - 0.5).abs() < 1e-15);
    }
}
