//! Rigid-body dynamics M(q) q̈ + h(q, q̇) = τ: RNEA, CRBA, forward dynamics, energy.
//!
//! All spatial quantities live in body frames, twists `[v; ω]`, wrenches `(f; n)`.
//! Gravity enters RNEA as a fictitious upward acceleration of the base.

use crate::error::SimError;
use crate::model::inertia::RigidInertia;
use crate::model::kinematics::propagate_motion;
use crate::model::linalg::{Cholesky, Matrix};
use crate::model::math3::{dot, scale};
use crate::model::robot::Robot;
use crate::model::se3::{ad_dual, dot6, join, Se3, Vec6};

impl Robot {
    /// Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q) (recursive Newton–Euler).
    pub fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Result<Vec<f64>, SimError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        self.check("qdd", qdd)?;
        Ok(self.rnea(q, qd, qdd, true))
    }

    /// Bias h(q, q̇) = C(q, q̇) q̇ + g(q).
    pub fn bias(&self, q: &[f64], qd: &[f64]) -> Result<Vec<f64>, SimError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        Ok(self.rnea(q, qd, &vec![0.0; self.dof()], true))
    }

    /// Gravity torque g(q).
    pub fn gravity_torque(&self, q: &[f64]) -> Result<Vec<f64>, SimError> {
        self.check("q", q)?;
        let z = vec![0.0; self.dof()];
        Ok(self.rnea(q, &z, &z, true))
    }

    /// Mass matrix M(q) by the composite-rigid-body algorithm.
    pub fn mass_matrix(&self, q: &[f64]) -> Result<Matrix, SimError> {
        self.check("q", q)?;
        let n = self.dof();
        let xs: Vec<Se3> = self
            .joints
            .iter()
            .zip(q)
            .map(|(j, &qi)| j.transform(qi))
            .collect();
        // Composite inertia of the subtree (here: the rest of the chain) of each body.
        let mut comp: Vec<RigidInertia> = self.bodies.clone();
        for i in (1..n).rev() {
            let moved = comp[i].transformed(&xs[i]);
            comp[i - 1] = comp[i - 1].merged(&moved);
        }
        let mut m = Matrix::zeros(n, n);
        for (i, (joint, body)) in self.joints.iter().zip(&comp).enumerate() {
            let si = joint.motion_axis();
            let mut f = body.apply(&si);
            m.set(i, i, dot6(&si, &f));
            for j in (0..i).rev() {
                f = xs[j + 1].transform_wrench(&f);
                let mij = dot6(&self.joints[j].motion_axis(), &f);
                m.set(i, j, mij);
                m.set(j, i, mij);
            }
        }
        Ok(m)
    }

    /// Forward dynamics q̈ = M(q)⁻¹ (τ − h(q, q̇)).
    pub fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
    ) -> Result<Vec<f64>, SimError> {
        self.check("tau", tau)?;
        let h = self.bias(q, qd)?;
        let m = self.mass_matrix(q)?;
        let rhs: Vec<f64> = tau.iter().zip(&h).map(|(t, b)| t - b).collect();
        Ok(Cholesky::new(&m)?.solve(&rhs))
    }

    /// Kinetic energy ½ q̇ᵀ M q̇, summed body by body from the link twists.
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> Result<f64, SimError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        let mut v = [0.0; 6];
        let mut e = 0.0;
        for (i, joint) in self.joints.iter().enumerate() {
            let x = joint.transform(q[i]);
            let vp = x.inverse_adjoint_twist(&v);
            let s = joint.motion_axis();
            for k in 0..6 {
                v[k] = vp[k] + s[k] * qd[i];
            }
            e += self.bodies[i].kinetic_energy(&v);
        }
        Ok(e)
    }

    /// Potential energy −Σ m_i g·c_i (zero at the base origin).
    pub fn potential_energy(&self, q: &[f64]) -> Result<f64, SimError> {
        let poses = self.link_poses(q)?;
        Ok(poses
            .iter()
            .zip(&self.bodies)
            .map(|(t, b)| -b.mass * dot(self.gravity, t.act_point(b.com)))
            .sum())
    }

    /// RNEA on checked inputs.
    pub(crate) fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], gravity: bool) -> Vec<f64> {
        let n = self.dof();
        let mut xs: Vec<Se3> = Vec::with_capacity(n);
        let mut forces: Vec<Vec6> = Vec::with_capacity(n);
        let mut v = [0.0; 6];
        let mut a = if gravity {
            join(scale(-1.0, self.gravity), [0.0; 3])
        } else {
            [0.0; 6]
        };
        for (i, joint) in self.joints.iter().enumerate() {
            let x = propagate_motion(joint, q[i], qd[i], qdd[i], &mut v, &mut a);
            let body = &self.bodies[i];
            let ga = body.apply(&a);
            let gyro = ad_dual(&v, &body.apply(&v));
            let mut f = [0.0; 6];
            for k in 0..6 {
                f[k] = ga[k] + gyro[k];
            }
            xs.push(x);
            forces.push(f);
        }
        let mut tau = vec![0.0; n];
        for i in (0..n).rev() {
            tau[i] = dot6(&self.joints[i].motion_axis(), &forces[i]);
            if i > 0 {
                let up = xs[i].transform_wrench(&forces[i]);
                for k in 0..6 {
                    forces[i - 1][k] += up[k];
                }
            }
        }
        tau
    }
}
