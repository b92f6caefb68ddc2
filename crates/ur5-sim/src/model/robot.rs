//! Serial-arm model read from URDF.
//!
//! The chain from the URDF root to the tool link becomes the joint list; links attached by
//! fixed joints (on or off that chain) are merged into the moving body they hang on, and
//! links before the first moving joint are part of the fixed base. Body i is the link moved
//! by joint i, its frame is the joint frame, so joint i moves body i by Rot(axis, q_i)
//! (revolute) or Trans(axis·q_i) (prismatic) after the fixed `origin` from its parent.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::error::SimError;
use crate::model::inertia::RigidInertia;
use crate::model::math3::{axis_angle, mat_add, mat_mul, norm, rpy, scale, transpose, Vec3};
use crate::model::se3::{join, Se3, Vec6};

/// The UR5 URDF shipped with the crate (`data/ur5.urdf`).
pub const UR5_URDF: &str = include_str!("../../data/ur5.urdf");

/// Standard gravity along −z of the base frame (m/s²).
pub const GRAVITY: Vec3 = [0.0, 0.0, -9.81];

/// How a joint moves its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` or `continuous`).
    Revolute,
    /// Translation along the axis (URDF `prismatic`).
    Prismatic,
}

/// One moving joint of the chain.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Name of the URDF link the joint moves.
    pub child_link: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Pose of the joint frame at q = 0 in the parent body frame (or the base frame).
    pub origin: Se3,
    /// Unit joint axis in the joint frame.
    pub axis: Vec3,
    /// URDF position limits (lower, upper); ±∞ if absent or continuous.
    pub limits: (f64, f64),
    /// URDF effort limit (0 if absent).
    pub effort: f64,
    /// URDF velocity limit (0 if absent).
    pub velocity: f64,
}

impl Joint {
    /// The joint's motion subspace S in body coordinates, `[v; ω]` order.
    pub fn motion_axis(&self) -> Vec6 {
        match self.kind {
            JointKind::Revolute => join([0.0; 3], self.axis),
            JointKind::Prismatic => join(self.axis, [0.0; 3]),
        }
    }

    /// Pose of the body frame in the parent frame at joint value `q`.
    pub fn transform(&self, q: f64) -> Se3 {
        let motion = match self.kind {
            JointKind::Revolute => Se3::rotation(axis_angle(self.axis, q)),
            JointKind::Prismatic => Se3::translation(scale(q, self.axis)),
        };
        self.origin.mul(&motion)
    }
}

/// A fixed-base serial arm.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// URDF robot name.
    pub name: String,
    /// Name of the root (base) link.
    pub base_link: String,
    /// Name of the tool link.
    pub tool_link: String,
    /// Moving joints from base to tool.
    pub joints: Vec<Joint>,
    /// Inertia of body i in its own frame (fixed children merged in).
    pub bodies: Vec<RigidInertia>,
    /// Pose of the tool frame in the last body frame.
    pub tool: Se3,
    /// Gravity in the base frame (m/s²).
    pub gravity: Vec3,
}

impl Robot {
    /// The UR5 from the shipped URDF, tool frame = flange.
    pub fn ur5() -> Result<Robot, SimError> {
        Self::from_urdf_str(UR5_URDF, None)
    }

    /// Reads a URDF file; `tool_link` defaults to the single leaf link.
    /// The file is at most [`MAX_URDF_BYTES`](crate::model::urdf_limits::MAX_URDF_BYTES).
    pub fn from_urdf_file(path: &Path, tool_link: Option<&str>) -> Result<Robot, SimError> {
        let named = |e: String| format!("{}: {e}", path.display());
        let text = crate::model::urdf_limits::read_urdf_file(path)
            .map_err(|e| SimError::UrdfParse(named(e.to_string())))?;
        Self::from_urdf_str(&text, tool_link).map_err(|e| match e {
            SimError::UrdfParse(m) => SimError::UrdfParse(named(m)),
            SimError::Model(m) => SimError::Model(named(m)),
            other => other,
        })
    }

    /// Parses URDF text; `tool_link` defaults to the single leaf link. Elements may nest at
    /// most [`MAX_XML_DEPTH`](crate::model::urdf_limits::MAX_XML_DEPTH) deep.
    pub fn from_urdf_str(text: &str, tool_link: Option<&str>) -> Result<Robot, SimError> {
        crate::model::urdf_limits::check_xml_depth(text)
            .map_err(|e| SimError::UrdfParse(e.to_string()))?;
        let urdf =
            urdf_rs::read_from_string(text).map_err(|e| SimError::UrdfParse(e.to_string()))?;
        build(&urdf, tool_link)
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Checks a joint-space argument: right length, finite entries.
    pub fn check(&self, what: &'static str, v: &[f64]) -> Result<(), SimError> {
        if v.len() != self.dof() {
            return Err(SimError::Dimension {
                what,
                got: v.len(),
                expected: self.dof(),
            });
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFinite { what });
        }
        Ok(())
    }
}

fn model_err(msg: impl Into<String>) -> SimError {
    SimError::Model(msg.into())
}

fn pose_of(p: &urdf_rs::Pose) -> Se3 {
    Se3::new(rpy(p.rpy[0], p.rpy[1], p.rpy[2]), p.xyz.0)
}

fn finite_all(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The inertia of a URDF link in its own frame, validated field by field: finite values, a
/// non-negative mass, a positive mass wherever the tensor is not zero (a link without mass is
/// a bare frame), non-negative moments and a positive-semidefinite tensor.
fn link_inertia(link: &urdf_rs::Link) -> Result<RigidInertia, SimError> {
    let inl = &link.inertial;
    let m = inl.mass.value;
    let i = &inl.inertia;
    let bad = |what: String| model_err(format!("link `{}`: {what}", link.name));
    let [ox, oy, oz] = inl.origin.xyz.0;
    let [or, op, oyaw] = inl.origin.rpy.0;
    let fields = [
        ("inertial mass", m),
        ("inertia ixx", i.ixx),
        ("inertia ixy", i.ixy),
        ("inertia ixz", i.ixz),
        ("inertia iyy", i.iyy),
        ("inertia iyz", i.iyz),
        ("inertia izz", i.izz),
        ("inertial origin x", ox),
        ("inertial origin y", oy),
        ("inertial origin z", oz),
        ("inertial origin roll", or),
        ("inertial origin pitch", op),
        ("inertial origin yaw", oyaw),
    ];
    for (field, v) in fields {
        if !v.is_finite() {
            return Err(bad(format!("{field} = {v} is not finite")));
        }
    }
    if m < 0.0 {
        return Err(bad(format!("inertial mass = {m} is negative")));
    }
    for (field, v) in [("ixx", i.ixx), ("iyy", i.iyy), ("izz", i.izz)] {
        if v < 0.0 {
            return Err(bad(format!("inertia {field} = {v} is negative")));
        }
    }
    let tensor = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    if m == 0.0 {
        if let Some((field, v)) = ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
            .into_iter()
            .zip(tensor)
            .find(|(_, v)| *v != 0.0)
        {
            return Err(bad(format!(
                "inertial mass = 0 but inertia {field} = {v}: a body with inertia needs a positive mass"
            )));
        }
    }
    let local = [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ];
    // Principal moments must be ≥ 0: the 2×2/3×3 minors (positive semidefinite) catch sign
    // and typing errors in the products of inertia.
    let det2 = |a: f64, b: f64, c: f64| a * b - c * c;
    let det3 = local[0][0] * det2(local[1][1], local[2][2], local[1][2])
        - local[0][1] * (local[0][1] * local[2][2] - local[1][2] * local[0][2])
        + local[0][2] * (local[0][1] * local[1][2] - local[1][1] * local[0][2]);
    let scale_i = i.ixx.abs() + i.iyy.abs() + i.izz.abs();
    let tol = 1e-12 * scale_i.max(1e-300);
    if det2(i.ixx, i.iyy, i.ixy) < -tol * scale_i
        || det2(i.ixx, i.izz, i.ixz) < -tol * scale_i
        || det2(i.iyy, i.izz, i.iyz) < -tol * scale_i
        || det3 < -tol * scale_i * scale_i
    {
        return Err(bad(
            "inertia tensor (ixx .. izz) is not positive semidefinite".to_string(),
        ));
    }
    let frame = pose_of(&inl.origin);
    let rotated = mat_mul(&mat_mul(&frame.rot, &local), &transpose(&frame.rot));
    // Symmetrise against rounding in the rotation.
    let sym = mat_add(&rotated, &transpose(&rotated));
    let inertia_com = sym.map(|row| row.map(|x| 0.5 * x));
    Ok(RigidInertia {
        mass: m,
        com: frame.trans,
        inertia_com,
    })
}

fn build(urdf: &urdf_rs::Robot, tool_link: Option<&str>) -> Result<Robot, SimError> {
    let mut links: BTreeMap<&str, &urdf_rs::Link> = BTreeMap::new();
    for l in &urdf.links {
        if links.insert(l.name.as_str(), l).is_some() {
            return Err(model_err(format!("duplicate link `{}`", l.name)));
        }
    }
    let mut parent_joint: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    let mut children: BTreeMap<&str, Vec<&urdf_rs::Joint>> = BTreeMap::new();
    let mut joint_names = BTreeSet::new();
    for j in &urdf.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(model_err(format!("duplicate joint `{}`", j.name)));
        }
        for l in [&j.parent.link, &j.child.link] {
            if !links.contains_key(l.as_str()) {
                return Err(model_err(format!(
                    "joint `{}` names unknown link `{l}`",
                    j.name
                )));
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(model_err(format!(
                "link `{}` has two parent joints",
                j.child.link
            )));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = links
        .keys()
        .copied()
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(model_err("no root link (the joints form a cycle)")),
        many => {
            return Err(model_err(format!(
                "several root links: {}",
                many.join(", ")
            )))
        }
    };
    let tool = match tool_link {
        Some(t) => {
            if !links.contains_key(t) {
                return Err(model_err(format!("tool link `{t}` is not in the URDF")));
            }
            t
        }
        None => {
            let leaves: Vec<&str> = links
                .keys()
                .copied()
                .filter(|l| !children.contains_key(l))
                .collect();
            match leaves.as_slice() {
                [l] => *l,
                many => {
                    return Err(model_err(format!(
                        "several leaf links ({}); name the tool link",
                        many.join(", ")
                    )))
                }
            }
        }
    };

    // Joints on the root→tool path, in order; a cycle check bounds the walk.
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    let mut cur = tool;
    while let Some(j) = parent_joint.get(cur) {
        if path.len() > urdf.joints.len() {
            return Err(model_err("the joints form a cycle"));
        }
        path.push(j);
        cur = j.parent.link.as_str();
    }
    if cur != root {
        return Err(model_err(format!(
            "tool link `{tool}` is not connected to root `{root}`"
        )));
    }
    path.reverse();
    let on_path: BTreeSet<&str> = path.iter().map(|j| j.name.as_str()).collect();

    let mut joints: Vec<Joint> = Vec::new();
    let mut bodies: Vec<RigidInertia> = Vec::new();
    let mut tool_pose: Option<(Option<usize>, Se3)> = None;
    // Depth-first walk from the root carrying (moving body, pose of the link in that body).
    let mut stack: Vec<(&str, Option<usize>, Se3)> = vec![(root, None, Se3::IDENTITY)];
    let mut visited = 0usize;
    while let Some((name, body, pose)) = stack.pop() {
        visited += 1;
        if visited > links.len() {
            return Err(model_err("the joints form a cycle"));
        }
        let link = links[name];
        if let Some(b) = body {
            let inertia = link_inertia(link)?.transformed(&pose);
            bodies[b] = bodies[b].merged(&inertia);
        }
        if name == tool {
            tool_pose = Some((body, pose));
        }
        for j in children.get(name).map(Vec::as_slice).unwrap_or(&[]) {
            let origin = pose_of(&j.origin);
            if !finite_all(&j.origin.xyz.0) || !finite_all(&j.origin.rpy.0) {
                return Err(model_err(format!(
                    "joint `{}` has a non-finite origin",
                    j.name
                )));
            }
            let child = j.child.link.as_str();
            let kind = match j.joint_type {
                urdf_rs::JointType::Fixed => {
                    stack.push((child, body, pose.mul(&origin)));
                    continue;
                }
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    JointKind::Revolute
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(model_err(format!(
                        "joint `{}` has unsupported type {other:?}",
                        j.name
                    )))
                }
            };
            if !on_path.contains(j.name.as_str()) {
                return Err(model_err(format!(
                    "moving joint `{}` is not on the chain from `{root}` to `{tool}` (branched arms are not supported)",
                    j.name
                )));
            }
            let a = j.axis.xyz.0;
            let n = norm(a);
            if !n.is_finite() || n < 1e-9 {
                return Err(model_err(format!(
                    "joint `{}` has a zero or non-finite axis",
                    j.name
                )));
            }
            let limits = if j.joint_type == urdf_rs::JointType::Continuous {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (j.limit.lower, j.limit.upper)
            };
            let index = path
                .iter()
                .filter(|p| p.joint_type != urdf_rs::JointType::Fixed)
                .position(|p| p.name == j.name)
                .ok_or_else(|| model_err("internal: path joint not indexed"))?;
            if index != joints.len() || body.map_or(0, |b| b + 1) != index {
                return Err(model_err("internal: chain walked out of order"));
            }
            joints.push(Joint {
                name: j.name.clone(),
                child_link: child.to_string(),
                kind,
                origin: pose.mul(&origin),
                axis: scale(1.0 / n, a),
                limits,
                effort: j.limit.effort,
                velocity: j.limit.velocity,
            });
            bodies.push(RigidInertia::ZERO);
            stack.push((child, Some(index), Se3::IDENTITY));
        }
    }
    if joints.is_empty() {
        return Err(model_err(format!(
            "no moving joint between `{root}` and `{tool}`"
        )));
    }
    let (tool_body, tool_frame) =
        tool_pose.ok_or_else(|| model_err("internal: tool link not reached"))?;
    if tool_body != Some(joints.len() - 1) {
        return Err(model_err("internal: tool link is not on the last body"));
    }
    let robot = Robot {
        name: urdf.name.clone(),
        base_link: root.to_string(),
        tool_link: tool.to_string(),
        joints,
        bodies,
        tool: tool_frame,
        gravity: GRAVITY,
    };
    check_mass_matrix(&robot)?;
    Ok(robot)
}

/// The joint-space mass matrix at q = 0 must be positive definite: every joint moves some
/// mass or inertia about its axis (massless links alone leave a joint without inertia, and
/// the dynamics would divide by zero).
fn check_mass_matrix(robot: &Robot) -> Result<(), SimError> {
    let m = robot.mass_matrix(&vec![0.0; robot.dof()])?;
    for (k, j) in robot.joints.iter().enumerate() {
        let mkk = m.get(k, k);
        if !(mkk > 0.0 && mkk.is_finite()) {
            return Err(model_err(format!(
                "joint `{}`: the links it moves (from `{}` on) have no mass or inertia about its axis (mass matrix entry M[{k}][{k}] = {mkk} at q = 0); give them a positive inertial mass",
                j.name, j.child_link
            )));
        }
    }
    crate::model::linalg::Cholesky::new(&m)
        .map(|_| ())
        .map_err(|_| {
            model_err("the mass matrix at q = 0 is not positive definite (check the inertias)")
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::inertia::solid_cylinder;

    #[test]
    fn ur5_loads_with_six_revolute_joints_and_stated_masses() {
        let r = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.dof(), 6);
        assert_eq!(r.base_link, "base");
        assert_eq!(r.tool_link, "flange");
        assert!(r.joints.iter().all(|j| j.kind == JointKind::Revolute));
        let masses: Vec<f64> = r.bodies.iter().map(|b| b.mass).collect();
        assert_eq!(masses, vec![3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]);
    }

    /// The URDF tensors are the documented solid cylinders, and no wrist link carries the
    /// radius-0.6 inertia of the common URDFs.
    #[test]
    fn ur5_inertias_are_the_documented_cylinders() {
        let urdf = urdf_rs::read_from_string(UR5_URDF).unwrap_or_else(|e| panic!("{e}"));
        let dims = [
            ("shoulder_link", 0.075, 0.178),
            ("upper_arm_link", 0.06, 0.425),
            ("forearm_link", 0.06, 0.39225),
            ("wrist_1_link", 0.06, 0.095),
            ("wrist_2_link", 0.06, 0.085),
            ("wrist_3_link", 0.0375, 0.0305),
        ];
        for (name, r, h) in dims {
            let l = urdf
                .links
                .iter()
                .find(|l| l.name == name)
                .unwrap_or_else(|| panic!("{name}"));
            let i = &l.inertial.inertia;
            let (ixx, izz) = solid_cylinder(l.inertial.mass.value, r, h);
            assert!((i.ixx - ixx).abs() <= 1e-15 * ixx.max(1.0), "{name} ixx");
            assert!((i.iyy - ixx).abs() <= 1e-15 * ixx.max(1.0), "{name} iyy");
            assert!((i.izz - izz).abs() <= 1e-15 * izz.max(1.0), "{name} izz");
            assert_eq!((i.ixy, i.ixz, i.iyz), (0.0, 0.0, 0.0));
        }
        let r = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
        for b in &r.bodies[3..] {
            let trace = b.inertia_com[0][0] + b.inertia_com[1][1] + b.inertia_com[2][2];
            assert!(trace < 0.01, "wrist inertia trace {trace}");
        }
    }

    #[test]
    fn fixed_children_are_merged_and_errors_are_reported() {
        let base = r#"<robot name="t">
          <link name="a"/>
          <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 2"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
          <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
          <joint name="f" type="fixed"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/></joint>
          <link name="c"><inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
        </robot>"#;
        let r = Robot::from_urdf_str(base, None).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.dof(), 1);
        assert_eq!(r.joints[0].axis, [0.0, 0.0, 1.0]);
        assert_eq!(r.bodies[0].mass, 2.0);
        assert_eq!(r.bodies[0].com, [0.5, 0.0, 0.0]);
        assert_eq!(r.tool.trans, [1.0, 0.0, 0.0]);

        let bad_axis = base.replace("0 0 2", "0 0 0");
        assert!(matches!(
            Robot::from_urdf_str(&bad_axis, None),
            Err(SimError::Model(_))
        ));
        let bad_mass = base.replacen("mass value=\"1\"", "mass value=\"-1\"", 1);
        assert!(matches!(
            Robot::from_urdf_str(&bad_mass, None),
            Err(SimError::Model(_))
        ));
        let bad_inertia = base.replacen("ixx=\"1\" ixy=\"0\"", "ixx=\"1\" ixy=\"5\"", 1);
        assert!(matches!(
            Robot::from_urdf_str(&bad_inertia, None),
            Err(SimError::Model(_))
        ));
        let floating = base.replace("type=\"revolute\"", "type=\"floating\"");
        assert!(matches!(
            Robot::from_urdf_str(&floating, None),
            Err(SimError::Model(_))
        ));
        assert!(matches!(
            Robot::from_urdf_str(base, Some("zz")),
            Err(SimError::Model(_))
        ));
        assert!(matches!(
            Robot::from_urdf_str("<robot", None),
            Err(SimError::UrdfParse(_))
        ));
        let no_joint = r#"<robot name="t"><link name="a"/></robot>"#;
        assert!(matches!(
            Robot::from_urdf_str(no_joint, None),
            Err(SimError::Model(_))
        ));
    }
}
