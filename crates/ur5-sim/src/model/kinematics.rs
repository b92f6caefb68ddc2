//! Forward kinematics, body Jacobian and tool twist/acceleration.

use crate::error::SimError;
use crate::model::linalg::Matrix;
use crate::model::robot::{Joint, Robot};
use crate::model::se3::{ad, Se3, Vec6};

impl Robot {
    /// Poses of all bodies in the base frame.
    pub fn link_poses(&self, q: &[f64]) -> Result<Vec<Se3>, SimError> {
        self.check("q", q)?;
        let mut poses = Vec::with_capacity(self.dof());
        let mut t = Se3::IDENTITY;
        for (j, &qi) in self.joints.iter().zip(q) {
            t = t.mul(&j.transform(qi));
            poses.push(t);
        }
        Ok(poses)
    }

    /// T_base_tool(q): pose of the tool frame in the base frame.
    pub fn forward_kinematics(&self, q: &[f64]) -> Result<Se3, SimError> {
        let poses = self.link_poses(q)?;
        let last = poses.last().copied().unwrap_or(Se3::IDENTITY);
        Ok(last.mul(&self.tool))
    }

    /// Body Jacobian J_b(q) (6×n, rows `[v; ω]` in the tool frame): V_tool = J_b q̇.
    pub fn body_jacobian(&self, q: &[f64]) -> Result<Matrix, SimError> {
        let poses = self.link_poses(q)?;
        let last = poses.last().copied().unwrap_or(Se3::IDENTITY);
        let tool_inv = last.mul(&self.tool).inverse();
        let mut jac = Matrix::zeros(6, self.dof());
        for (i, (joint, pose)) in self.joints.iter().zip(&poses).enumerate() {
            // Column i: joint i's unit twist moved from body i into the tool frame.
            let col = tool_inv.mul(pose).adjoint_twist(&joint.motion_axis());
            for (r, c) in col.iter().enumerate() {
                jac.set(r, i, *c);
            }
        }
        Ok(jac)
    }

    /// Tool body twist V = J_b q̇ and its time derivative V̇ = J_b q̈ + J̇_b q̇, by the
    /// Newton–Euler forward recursion (no gravity).
    pub fn tool_twist_and_derivative(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Result<(Vec6, Vec6), SimError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        self.check("qdd", qdd)?;
        let mut v = [0.0; 6];
        let mut a = [0.0; 6];
        for (i, joint) in self.joints.iter().enumerate() {
            propagate_motion(joint, q[i], qd[i], qdd[i], &mut v, &mut a);
        }
        Ok((
            self.tool.inverse_adjoint_twist(&v),
            self.tool.inverse_adjoint_twist(&a),
        ))
    }
}

/// One step of the Newton–Euler forward recursion: the twist `v` and acceleration `a` of the
/// parent body (in its frame) become those of `joint`'s body (in its own frame) for the joint
/// at position `q`, rate `qd` and acceleration `qdd`, with X = `joint.transform(q)` and S its
/// motion axis: v ← Ad_{X⁻¹} v + S q̇, a ← Ad_{X⁻¹} a + S q̈ + ad_v(S q̇). Returns X.
pub(crate) fn propagate_motion(
    joint: &Joint,
    q: f64,
    qd: f64,
    qdd: f64,
    v: &mut Vec6,
    a: &mut Vec6,
) -> Se3 {
    let x = joint.transform(q);
    let s = joint.motion_axis();
    let sqd = s.map(|c| c * qd);
    let vp = x.inverse_adjoint_twist(v);
    let ap = x.inverse_adjoint_twist(a);
    for k in 0..6 {
        v[k] = vp[k] + sqd[k];
    }
    let bracket = ad(v, &sqd);
    for k in 0..6 {
        a[k] = ap[k] + s[k] * qdd + bracket[k];
    }
    x
}
