//! The four-state joint-1 model: motor and link (docs/ur5.md §16).
//!
//! With the motor of [`crate::simulation::motor`] the torsion subsystem has four states,
//! z = (q_m − q1,d, q̇_m − q̇1,d, q1 − q1,d, q̇1 − q̇1,d)/δ_s, the motor torque as input,
//! u = τ_m/τ_u with τ_u = 1 % of the joint's effort limit τ_max and |u| ≤ τ_max/τ_u = 100
//! (the effort limit), and the coupling torque of §10 as disturbance, w = τ_c/τ_c,max:
//!
//!   J_m q̈_m = τ_m − K (q_m − q1),   m11(q) q̈1 = K (q_m − q1) − C q̇1 + τ_c
//!
//! (q1,d is constant on the paper path, so the offsets obey the same equations). Vertex j
//! takes m11(q_j) and is discretised by exact zero-order hold at the fast period
//! ([`super::expm::zoh4`]: the state matrix is singular, the motor and the link turning
//! together being a free mode). A_j, B_j and E_j all depend on θ through m11.

use std::fmt::Write as _;

use super::{
    coupling_torque_bound, num, state_h_form, LpvDesign, Scheduler, Variant, FAST_PIECES,
    N_VERTICES,
};
use crate::error::SimError;
use crate::model::robot::Robot;
use crate::simulation::motor::Motor;
use crate::simulation::plant::SpringDamper;

/// A 4-state, 1-input, 1-disturbance vertex system.
#[derive(Clone, Debug, PartialEq)]
pub struct Vertex4 {
    /// State matrix.
    pub a: [[f64; 4]; 4],
    /// Input column.
    pub b: [f64; 4],
    /// Disturbance column.
    pub e: [f64; 4],
}

/// Half-widths of the four-state spec's state box (units δ_s): motor offset, motor rate,
/// link deflection, link rate. The offsets are the two-state spec's 4 δ_s; the rates are
/// 16 δ_s = 3.2 rad/s, the joint's speed limit (3.15 rad/s) rounded up, instead of the
/// two-state spec's 40 δ_s (with 40 the approximate DP's first stage needs about 50 000
/// simplices per piece at N = 1, docs/ur5.md §16).
pub const FLEX4_STATE_BOUND: [f64; 4] = [4.0, 16.0, 4.0, 16.0];

/// Stage weights of the four-state spec: Q = diag(…) on z, R on u (∞-norm). The link's
/// deflection and rate carry the two-state spec's (1, 0.1); the motor offset carries the
/// two-state input's weight 0.05 (it is what the two-state spring reference offset r was),
/// its rate a tenth of it.
pub const FLEX4_Q: [f64; 4] = [0.05, 0.005, 1.0, 0.1];

/// Input weight R of the four-state spec: u = 1 is τ_u = 1.5 N·m, about the spring torque
/// of the full two-state input (K δ_s = 1.8 N·m), and costs 0.01.
pub const FLEX4_R: f64 = 0.01;

/// The input unit τ_u as a fraction of the effort limit: u = τ_m/τ_u, |u| ≤ 1/fraction. A
/// unit of the order of the torques the loop needs keeps the stage LPs well scaled (with
/// u = τ_m/τ_max the input column of the motor rate is 177 per unit u and the
/// control-invariant set's LPs fail numerically).
pub const FLEX4_TORQUE_UNIT: f64 = 0.01;

/// Label, horizon and Pólya degree of the four-state table, chosen by compile time
/// (docs/ur5.md §16 has the measurements): N = 2 did not finish in minutes at any terminal
/// set tried, so the table is N = 1 (the first stage alone), Np = 0.
pub const FLEX4_VARIANT: Variant = Variant {
    label: "flex4",
    horizon: 1,
    polya_degree: 0,
};

/// Terminal weight of the four-state spec, P = 10 Q (∞-norm). The computed ingredients of the
/// two-state specs do not carry over: the control-invariant set needs more than 200 rows and is
/// not symmetric to the tolerance the gauge weight needs, and the local-gain weight has 122
/// rows, each an epigraph row of the last stage (docs/ur5.md §16). No terminal set is given
/// (Z_T = Z).
pub const FLEX4_P_FACTOR: f64 = 10.0;

/// Simplices per scheduling piece of the four-state first stage (`max_regions`): the
/// tolerance (1 %, 0.01) is not reached within any budget measured, so the table is built with
/// `--accept-bound` and records the bound it certifies.
pub const FLEX4_MAX_REGIONS: usize = 2000;

/// Degree d of the four-state law in the future θ.
pub const FLEX4_INPUT_DEGREE: u32 = 1;

/// The four-state vertex systems of one spring case.
#[derive(Clone, Debug, PartialEq)]
pub struct Flex4Model {
    /// Vertex systems (normalised units).
    pub vertices: Vec<Vertex4>,
    /// m11(q_j) [kg·m²].
    pub m11: Vec<f64>,
    /// δ_s [rad] (the two-state model's unit).
    pub deflection_unit: f64,
    /// τ_c,max [N·m] (the two-state model's bound).
    pub coupling_bound: f64,
    /// τ_u [N·m]: u = τ_m / τ_u.
    pub torque_unit: f64,
    /// Input bound |u| ≤ τ_max/τ_u.
    pub input_bound: f64,
    /// The motor.
    pub motor: Motor,
}

impl Flex4Model {
    /// Derives the vertex systems from the robot model (δ_s and τ_c,max as the two-state
    /// model of [`super::LpvModel::derive`] with the same design).
    pub fn derive(
        robot: &Robot,
        spring: SpringDamper,
        motor: Motor,
        design: &LpvDesign,
    ) -> Result<Self, SimError> {
        let sched = Scheduler::paper();
        let coupling = coupling_torque_bound(robot, design.path_duration)? * design.coupling_margin;
        let (k, c) = (spring.stiffness, spring.damping);
        let unit = design.fast_input_bound.min(design.joint1_torque_bound / k);
        let jm = motor.inertia;
        let tmax = motor.torque_limit * FLEX4_TORQUE_UNIT;
        let mut vertices = Vec::with_capacity(N_VERTICES);
        let mut m11 = Vec::with_capacity(N_VERTICES);
        for j in 0..N_VERTICES {
            let m = robot.mass_matrix(&sched.vertex_configuration(j))?.get(0, 0);
            let a = [
                [0.0, 1.0, 0.0, 0.0],
                [-k / jm, 0.0, k / jm, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [k / m, 0.0, -k / m, -c / m],
            ];
            let b = [
                [0.0, 0.0],
                [tmax / (jm * unit), 0.0],
                [0.0, 0.0],
                [0.0, coupling / (m * unit)],
            ];
            let (ad, bd) = super::expm::zoh4(&a, &b, design.fast_period).ok_or_else(|| {
                SimError::Parameter(format!(
                    "the four-state model of vertex {j} has no finite discretisation"
                ))
            })?;
            vertices.push(Vertex4 {
                a: ad,
                b: bd.map(|r| r[0]),
                e: bd.map(|r| r[1]),
            });
            m11.push(m);
        }
        Ok(Self {
            vertices,
            m11,
            deflection_unit: unit,
            coupling_bound: coupling,
            torque_unit: tmax,
            input_bound: motor.torque_limit / tmax,
            motor,
        })
    }

    /// The preload rows ±δ_s (K (z0 − z2) − C z3) ≤ β of the four-state state set: the spring
    /// torque K (q_m − q1) − C q̇1 within the DCSV bound β of §12 (the same β as the two-state
    /// specs; here the preload is a function of the state alone, so β needs no split with the
    /// input).
    fn preload_rows(&self, spring: SpringDamper, beta: f64) -> Vec<([f64; 4], f64)> {
        let (k, c, du) = (spring.stiffness, spring.damping, self.deflection_unit);
        let row = [k * du, 0.0, -k * du, -c * du];
        vec![(row, beta), (row.map(|x| -x + 0.0), beta)]
    }
}

/// The four-state spec of spring case 2: `(file stem, text)`, stem `ur5_flex4_case2`. CASE 1
/// is refused: its spring (K = 1e11) makes motor and link one rigid body (δ_s = 1.5e-9 rad,
/// a motor–link mode at √(K/J_m) ≈ 5e5 rad/s), which a 0.1 s model cannot resolve.
pub fn flex4_spec(
    robot: &Robot,
    design: &LpvDesign,
    motor: Motor,
    case: u32,
) -> Result<(String, String), SimError> {
    if case != 2 {
        return Err(SimError::Parameter(format!(
            "the four-state joint-1 model exists for CASE 2 only, not CASE {case}: in CASE 1 \
             (K = 1e11) motor and link move as one rigid body"
        )));
    }
    let spring = crate::simulation::plant::CASE_2;
    let model = Flex4Model::derive(robot, spring, motor, design)?;
    // The same DCSV bound β as the two-state spec of the case.
    let two_state = super::LpvModel::derive(robot, spring, design)?;
    let beta = super::fast_preload(robot, &two_state, spring)?.bound;
    let variant = FLEX4_VARIANT;
    let name = format!("ur5_{}_case{case}", variant.label);
    let mut s = String::new();
    let m11: Vec<String> = model.m11.iter().map(|c| format!("{c:.4}")).collect();
    let _ = writeln!(
        s,
        "# Generated by `ur5-sim lpv-specs` from the robot model: do not edit.\n\
         # UR5 four-state joint-1 subsystem (motor and link), CASE {case}: K = {}, C = {}, T = {} s,\n\
         # J_m = {} kg m² (assumed, docs/ur5.md §16), m11(q_j) = [{}] kg m²,\n\
         # z = (q_m − q1,d, q̇_m, q1 − q1,d, q̇1)/δ_s, δ_s = {:e} rad, u = τ_m/{} N m, |u| ≤ {}, |τ_c| ≤ {:.4} N m.\n\
         # DCSV preload bound |K(q_m − q1) − C q̇1| ≤ {:.2} N m (docs/ur5.md §12).",
        spring.stiffness,
        spring.damping,
        design.fast_period,
        motor.inertia,
        m11.join(", "),
        model.deflection_unit,
        model.torque_unit,
        model.input_bound,
        model.coupling_bound,
        beta
    );
    let _ = writeln!(
        s,
        "[problem]\nname = \"{name}\"\nnorm = \"inf\"\nhorizon = {}\npolya_degree = {}\ninput_degree = {FLEX4_INPUT_DEGREE}\nvertex_penalty = 0.001\ncost_bound = 1e4\n",
        variant.horizon, variant.polya_degree
    );
    let mat = |a: &[[f64; 4]; 4]| -> String {
        let rows: Vec<String> = a
            .iter()
            .map(|r| {
                let e: Vec<String> = r.iter().map(|x| num(*x)).collect();
                format!("[{}]", e.join(", "))
            })
            .collect();
        format!("[{}]", rows.join(", "))
    };
    let col = |b: &[f64; 4]| -> String {
        let e: Vec<String> = b.iter().map(|x| format!("[{}]", num(*x))).collect();
        format!("[{}]", e.join(", "))
    };
    let list = |f: &dyn Fn(&Vertex4) -> String| -> String {
        let items: Vec<String> = model
            .vertices
            .iter()
            .map(|v| format!("  {},", f(v)))
            .collect();
        format!("[\n{}\n]", items.join("\n"))
    };
    let _ = writeln!(
        s,
        "[system]\nA = {}\nB = {}\nE = {}\n",
        list(&|v| mat(&v.a)),
        list(&|v| col(&v.b)),
        list(&|v| col(&v.e))
    );
    // H-form: the box rows, then the preload rows.
    let _ = writeln!(
        s,
        "{}",
        state_h_form(&FLEX4_STATE_BOUND, &model.preload_rows(spring, beta))
    );
    let _ = writeln!(
        s,
        "[input]\nlower = [{}]\nupper = [{}]\n",
        num(-model.input_bound),
        num(model.input_bound)
    );
    let _ = writeln!(s, "[disturbance]\nlower = [-1.0]\nupper = [1.0]\n");
    let pieces: Vec<String> = FAST_PIECES
        .iter()
        .map(|e| format!("[{},{}]", e[0], e[1]))
        .collect();
    let _ = writeln!(s, "[scheduling]\npieces = [{}]\n", pieces.join(","));
    let q: Vec<String> = (0..4)
        .map(|i| {
            let e: Vec<String> = (0..4)
                .map(|j| {
                    if i == j {
                        num(FLEX4_Q[i])
                    } else {
                        "0.0".to_string()
                    }
                })
                .collect();
            format!("[{}]", e.join(", "))
        })
        .collect();
    let p: Vec<String> = (0..4)
        .map(|i| {
            let e: Vec<String> = (0..4)
                .map(|j| {
                    if i == j {
                        num(FLEX4_P_FACTOR * FLEX4_Q[i])
                    } else {
                        "0.0".to_string()
                    }
                })
                .collect();
            format!("[{}]", e.join(", "))
        })
        .collect();
    let _ = writeln!(
        s,
        "[cost]\nQ = [{}]\nR = [[{}]]\nP = [{}]",
        q.join(", "),
        num(FLEX4_R),
        p.join(", ")
    );
    let _ = writeln!(
        s,
        "\n[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.01\nmax_regions = {FLEX4_MAX_REGIONS}"
    );
    Ok((name, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The discretised four-state model against a fine RK4 integration of the continuous one
    /// at every vertex (input and disturbance held), and the rigid mode: a state with motor
    /// and link at the same offset and at rest stays there.
    #[test]
    fn zoh_matches_integration_at_every_vertex() {
        let robot = Robot::ur5().unwrap();
        let motor = Motor::ur5_base(&robot, 0).unwrap();
        let design = LpvDesign::default();
        let spring = crate::simulation::plant::CASE_2;
        let model = Flex4Model::derive(&robot, spring, motor, &design).unwrap();
        let (k, c, du) = (spring.stiffness, spring.damping, model.deflection_unit);
        let (jm, tmax, tc) = (motor.inertia, model.torque_unit, model.coupling_bound);
        for (v, m) in model.vertices.iter().zip(&model.m11) {
            let (u, w) = (0.003, -0.6);
            let f = |z: [f64; 4]| {
                [
                    z[1],
                    (-k * z[0] + k * z[2]) / jm + tmax * u / (jm * du),
                    z[3],
                    (k * z[0] - k * z[2] - c * z[3]) / m + tc * w / (m * du),
                ]
            };
            let z0 = [0.4, -1.5, -0.3, 2.0];
            let mut z = z0;
            let steps = 20_000;
            let h = design.fast_period / steps as f64;
            for _ in 0..steps {
                let k1 = f(z);
                let k2 = f(std::array::from_fn(|i| z[i] + h / 2.0 * k1[i]));
                let k3 = f(std::array::from_fn(|i| z[i] + h / 2.0 * k2[i]));
                let k4 = f(std::array::from_fn(|i| z[i] + h * k3[i]));
                for i in 0..4 {
                    z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
            for (i, zi) in z.iter().enumerate() {
                let pred: f64 =
                    (0..4).map(|l| v.a[i][l] * z0[l]).sum::<f64>() + v.b[i] * u + v.e[i] * w;
                assert!((pred - zi).abs() < 1e-10, "{i}: {pred} vs {zi}");
            }
            // Rigid mode: (1, 0, 1, 0) is a fixed point.
            for i in 0..4 {
                let x = v.a[i][0] + v.a[i][2];
                let want = if i % 2 == 0 { 1.0 } else { 0.0 };
                assert!((x - want).abs() < 1e-12, "{i}: {x}");
            }
        }
        // m11 and hence the model depend on θ.
        assert!((model.m11[0] - model.m11[5]).abs() > 1.0);
        assert!((model.vertices[0].a[3][2] - model.vertices[5].a[3][2]).abs() > 1e-3);
    }

    #[test]
    fn the_spec_is_case_2_only_and_names_its_shape() {
        let robot = Robot::ur5().unwrap();
        let motor = Motor::ur5_base(&robot, 0).unwrap();
        let design = LpvDesign::default();
        let err = flex4_spec(&robot, &design, motor, 1)
            .unwrap_err()
            .to_string();
        assert!(err.contains("CASE 2 only"), "{err}");
        let (stem, text) = flex4_spec(&robot, &design, motor, 2).unwrap();
        assert_eq!(stem, "ur5_flex4_case2");
        for want in [
            "name = \"ur5_flex4_case2\"",
            "[scheduling]\npieces = [[0,1],[1,2],[2,3],[3,4],[4,5]]\n",
            "[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.01\nmax_regions = 2000\n",
            "[input]\nlower = [-1e2]\nupper = [1e2]\n",
            "P = [[5e-1, 0.0, 0.0, 0.0], [0.0, 5e-2, 0.0, 0.0], [0.0, 0.0, 1e1, 0.0], [0.0, 0.0, 0.0, 1e0]]",
        ] {
            assert!(text.contains(want), "{want} not in\n{text}");
        }
    }
}
