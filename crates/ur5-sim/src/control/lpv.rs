//! The UR5's LPV model for the explicit controllers `aux16` / `aux16N` (docs/ur5.md §10).
//!
//! * Scheduling: θ ∈ Θ (nθ = 6) are the barycentric (hat-function) weights of the path
//!   phase s(q) over six knots s_j = j/5; s(q) is the projection of q on the straight
//!   joint segment q_start → q_end, clamped to [0, 1]. θ has at most two non-zero entries
//!   and always lies on the simplex. Vertex j is the configuration q(s_j).
//! * Slow subsystem (task-space error, one scalar axis, normalised): z1 = (e, ė)/scale with
//!   e a component of X̃ = log(X⁻¹X_d); under computed torque ë = a (the MPC input, added to
//!   the feed-forward of law (2)) plus the joint-1 deflection seen at the tool,
//!   −J_b[i,1](q) δ̈, modelled as a bounded disturbance |δ̈| ≤ δ̈_max with the lever
//!   c_j = max_i |J_b(q_j)[i,1]| / scale_i of vertex j (so E(θ) depends on θ).
//! * Fast subsystem (joint-1 torsion): z2 = (δ, δ̇)/δ_s, δ = q1 − q1,d, input the spring
//!   reference offset r = q1,ref − q1,d, disturbance the coupling torque τ_c on joint 1:
//!   m11(q) δ̈ = K (r − δ) − C δ̇ + τ_c, discretised exactly (zero-order hold) at every vertex
//!   with m11 = M(q_j)[1,1]; A_j and B_j depend on θ through m11.

use std::fmt::Write as _;

pub mod expm;
pub mod flex4;

use crate::error::SimError;
use crate::model::robot::Robot;
use crate::simulation::path::{JointPath, PAPER_Q_END, PAPER_Q_START};
use crate::simulation::plant::SpringDamper;

/// Number of vertices of the scheduling simplex (the paper's nθ = 6).
pub const N_VERTICES: usize = 6;

/// θ from the configuration: hat-function weights of the path phase.
#[derive(Clone, Debug, PartialEq)]
pub struct Scheduler {
    q_start: Vec<f64>,
    q_end: Vec<f64>,
}

impl Scheduler {
    /// The paper's segment q = 0 → [0, 0, −π/2, π/6, 0, 0].
    pub fn paper() -> Self {
        Self {
            q_start: PAPER_Q_START.to_vec(),
            q_end: PAPER_Q_END.to_vec(),
        }
    }

    /// Phase s ∈ [0, 1]: projection of q on the segment.
    pub fn phase(&self, q: &[f64]) -> f64 {
        let mut num = 0.0;
        let mut den = 0.0;
        for ((qi, s), e) in q.iter().zip(&self.q_start).zip(&self.q_end) {
            let d = e - s;
            num += (qi - s) * d;
            den += d * d;
        }
        if den <= 0.0 || !num.is_finite() {
            return 0.0;
        }
        (num / den).clamp(0.0, 1.0)
    }

    /// θ(q) on the simplex (non-negative, sums to 1, at most two non-zero entries).
    pub fn theta(&self, q: &[f64]) -> [f64; N_VERTICES] {
        let x = self.phase(q) * (N_VERTICES - 1) as f64;
        let j = (x.floor() as usize).min(N_VERTICES - 2);
        let w = (x - j as f64).clamp(0.0, 1.0);
        let mut th = [0.0; N_VERTICES];
        th[j] = 1.0 - w;
        th[j + 1] = w;
        th
    }

    /// The configuration of vertex j (phase j/5).
    pub fn vertex_configuration(&self, j: usize) -> Vec<f64> {
        let s = j as f64 / (N_VERTICES - 1) as f64;
        self.q_start
            .iter()
            .zip(&self.q_end)
            .map(|(a, b)| a + s * (b - a))
            .collect()
    }
}

/// A 2-state, 1-input, 1-disturbance vertex system.
#[derive(Clone, Debug, PartialEq)]
pub struct Vertex2 {
    /// State matrix.
    pub a: [[f64; 2]; 2],
    /// Input column.
    pub b: [f64; 2],
    /// Disturbance column.
    pub e: [f64; 2],
}

/// e^{A t} of a 2×2 matrix in closed form (real or complex eigenvalues), written so that
/// the CASE 1 modes (eigenvalues ≈ −1e3 and −3e7 s⁻¹) neither overflow nor cancel.
/// Hand-written: a general expm (scaling and squaring) loses accuracy on this stiff,
/// strongly non-normal matrix, and a 2×2 closed form is exact.
pub fn expm2(a: [[f64; 2]; 2], t: f64) -> [[f64; 2]; 2] {
    let tr = a[0][0] + a[1][1];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let mu = tr / 2.0;
    let disc = mu * mu - det;
    let id = [[1.0, 0.0], [0.0, 1.0]];
    let comb = |p: f64, q: f64, m: [[f64; 2]; 2]| -> [[f64; 2]; 2] {
        // p·I + q·m
        [
            [p * id[0][0] + q * m[0][0], p * id[0][1] + q * m[0][1]],
            [p * id[1][0] + q * m[1][0], p * id[1][1] + q * m[1][1]],
        ]
    };
    let am = [[a[0][0] - mu, a[0][1]], [a[1][0], a[1][1] - mu]];
    if disc > 1e-12 * mu * mu.max(1.0) {
        // Real distinct eigenvalues l1 (small magnitude) and l2; l1 = det / l2 avoids
        // cancellation. e^{At} = (e^{l1 t}(A − l2 I) − e^{l2 t}(A − l1 I)) / (l1 − l2).
        let nu = disc.sqrt();
        let l2 = if mu < 0.0 { mu - nu } else { mu + nu };
        let l1 = det / l2;
        let (e1, e2) = ((l1 * t).exp(), (l2 * t).exp());
        let a_l2 = comb(-l2, 1.0, a);
        let a_l1 = comb(-l1, 1.0, a);
        let s = 1.0 / (l1 - l2);
        [
            [
                s * (e1 * a_l2[0][0] - e2 * a_l1[0][0]),
                s * (e1 * a_l2[0][1] - e2 * a_l1[0][1]),
            ],
            [
                s * (e1 * a_l2[1][0] - e2 * a_l1[1][0]),
                s * (e1 * a_l2[1][1] - e2 * a_l1[1][1]),
            ],
        ]
    } else if disc < -1e-12 * mu * mu.max(1.0) {
        let w = (-disc).sqrt();
        let g = (mu * t).exp();
        comb(g * (w * t).cos(), g * (w * t).sin() / w, am)
    } else {
        // Repeated eigenvalue: e^{μt}(I + t(A − μI)).
        let g = (mu * t).exp();
        comb(g, g * t, am)
    }
}

/// Exact zero-order-hold discretisation of ẋ = A x + [b e] w (A invertible).
fn zoh2(a: [[f64; 2]; 2], cols: [[f64; 2]; 2], t: f64) -> Result<Vertex2, SimError> {
    let ad = expm2(a, t);
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det == 0.0 || !det.is_finite() {
        return Err(SimError::Parameter(
            "singular joint-1 model (K = 0?)".into(),
        ));
    }
    let inv = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    // Γ = A⁻¹ (e^{AT} − I)
    let m = [[ad[0][0] - 1.0, ad[0][1]], [ad[1][0], ad[1][1] - 1.0]];
    let gam = [
        [
            inv[0][0] * m[0][0] + inv[0][1] * m[1][0],
            inv[0][0] * m[0][1] + inv[0][1] * m[1][1],
        ],
        [
            inv[1][0] * m[0][0] + inv[1][1] * m[1][0],
            inv[1][0] * m[0][1] + inv[1][1] * m[1][1],
        ],
    ];
    let apply = |c: [f64; 2]| -> [f64; 2] {
        [
            gam[0][0] * c[0] + gam[0][1] * c[1],
            gam[1][0] * c[0] + gam[1][1] * c[1],
        ]
    };
    Ok(Vertex2 {
        a: ad,
        b: apply(cols[0]),
        e: apply(cols[1]),
    })
}

/// Design choices of the explicit controllers' models (all documented in docs/ur5.md §10).
#[derive(Clone, Debug, PartialEq)]
pub struct LpvDesign {
    /// Sample time of the slow (task-space) table [s].
    pub slow_period: f64,
    /// Sample time of the fast (joint-1) table [s].
    pub fast_period: f64,
    /// Normalisation of translational / rotational error components [m], [rad].
    pub slow_scale: [f64; 2],
    /// Bound of the joint-1 deflection acceleration seen by the slow subsystem [rad/s²].
    pub deflection_accel_bound: f64,
    /// Bound of the slow input a (normalised error acceleration) [1/s²].
    pub slow_input_bound: f64,
    /// Bound of the spring-reference offset |r| [rad] (capped by `joint1_torque_bound` / K).
    pub fast_input_bound: f64,
    /// Largest spring torque the joint-1 actuator may be asked for [N·m].
    pub joint1_torque_bound: f64,
    /// Path duration used to bound the coupling torque [s].
    pub path_duration: f64,
    /// Safety factor on the coupling-torque bound measured along the path.
    pub coupling_margin: f64,
}

impl Default for LpvDesign {
    fn default() -> Self {
        Self {
            slow_period: 0.01,
            fast_period: 0.1,
            slow_scale: [0.01, 0.02],
            deflection_accel_bound: 0.05,
            slow_input_bound: 400.0,
            fast_input_bound: 0.2,
            joint1_torque_bound: 150.0,
            path_duration: 3.0,
            coupling_margin: 1.5,
        }
    }
}

/// Vertex data of both subsystems.
#[derive(Clone, Debug, PartialEq)]
pub struct LpvModel {
    /// Slow subsystem vertices (normalised units).
    pub slow: Vec<Vertex2>,
    /// Fast subsystem vertices (normalised units δ/δ_s, δ̇/δ_s; input r/δ_s; disturbance
    /// τ_c / τ_c,max).
    pub fast: Vec<Vertex2>,
    /// m11(q_j) of every vertex [kg·m²].
    pub m11: Vec<f64>,
    /// Lever c_j of the slow disturbance [1/rad · normalised].
    pub lever: Vec<f64>,
    /// Tool lever ℓ_j = ‖J_b,v(q_j)[:, 1]‖ of joint 1 [m] (tool speed per unit joint-1 rate;
    /// the force preload at the tool is the torque preload over ℓ, docs/ur5.md §12).
    pub tool_lever: Vec<f64>,
    /// δ_s: unit of the fast states and input [rad].
    pub deflection_unit: f64,
    /// Coupling-torque bound τ_c,max [N·m].
    pub coupling_bound: f64,
}

impl LpvModel {
    /// Derives the vertex systems from the robot model for one joint-1 spring case.
    pub fn derive(
        robot: &Robot,
        spring: SpringDamper,
        design: &LpvDesign,
    ) -> Result<Self, SimError> {
        let sched = Scheduler::paper();
        let t = design.slow_period;
        let mut slow = Vec::new();
        let mut fast = Vec::new();
        let mut m11 = Vec::new();
        let mut lever = Vec::new();
        let mut tool_lever = Vec::new();
        let coupling = coupling_torque_bound(robot, design.path_duration)? * design.coupling_margin;
        let k = spring.stiffness;
        let c = spring.damping;
        let unit = design.fast_input_bound.min(design.joint1_torque_bound / k);
        for j in 0..N_VERTICES {
            let q = sched.vertex_configuration(j);
            let m = robot.mass_matrix(&q)?.get(0, 0);
            let jac = robot.body_jacobian(&q)?;
            let cj = (0..6)
                .map(|i| jac.get(i, 0).abs() / design.slow_scale[usize::from(i >= 3)])
                .fold(0.0, f64::max);
            // Slow: double integrator, disturbance −c_j δ̈ with |δ̈| ≤ bound (scaled to ±1).
            let w = cj * design.deflection_accel_bound;
            slow.push(Vertex2 {
                a: [[1.0, t], [0.0, 1.0]],
                b: [t * t / 2.0, t],
                e: [w * t * t / 2.0, w * t],
            });
            // Fast: m δ̈ = K(r − δ) − C δ̇ + τ_c in units δ_s (input r/δ_s, τ_c/τ_c,max).
            let ac = [[0.0, 1.0], [-k / m, -c / m]];
            let cols = [[0.0, k / m], [0.0, coupling / (m * unit)]];
            fast.push(zoh2(ac, cols, design.fast_period)?);
            m11.push(m);
            lever.push(cj);
            tool_lever.push((0..3).map(|i| jac.get(i, 0).powi(2)).sum::<f64>().sqrt());
        }
        Ok(Self {
            slow,
            fast,
            m11,
            lever,
            tool_lever,
            deflection_unit: unit,
            coupling_bound: coupling,
        })
    }
}

/// LPV approximation error along the path, sampled at `points` phases: the largest relative
/// error of Σ θ_j m11(q_j) against m11(q(s)), and of the interpolated fast model
/// (A(θ), B(θ)) against the model discretised at q(s) (max-abs entry error over the max-abs
/// entry). Returns (m11 error, fast model error).
pub fn interpolation_error(
    robot: &Robot,
    spring: SpringDamper,
    design: &LpvDesign,
    points: usize,
) -> Result<(f64, f64), SimError> {
    let sched = Scheduler::paper();
    let model = LpvModel::derive(robot, spring, design)?;
    let (k, c) = (spring.stiffness, spring.damping);
    let unit = model.deflection_unit;
    let (mut e_m, mut e_model) = (0.0f64, 0.0f64);
    for i in 0..=points {
        let s = i as f64 / points as f64;
        let q: Vec<f64> = sched
            .q_start
            .iter()
            .zip(&sched.q_end)
            .map(|(a, b)| a + s * (b - a))
            .collect();
        let th = sched.theta(&q);
        let m = robot.mass_matrix(&q)?.get(0, 0);
        let m_interp: f64 = th.iter().zip(&model.m11).map(|(t, mj)| t * mj).sum();
        e_m = e_m.max((m_interp - m).abs() / m);
        let exact = zoh2(
            [[0.0, 1.0], [-k / m, -c / m]],
            [[0.0, k / m], [0.0, model.coupling_bound / (m * unit)]],
            design.fast_period,
        )?;
        let mut num = 0.0f64;
        let mut den = 0.0f64;
        for r in 0..2 {
            let b_i: f64 = th.iter().zip(&model.fast).map(|(t, v)| t * v.b[r]).sum();
            num = num.max((b_i - exact.b[r]).abs());
            den = den.max(exact.b[r].abs());
            for col in 0..2 {
                let a_i: f64 = th
                    .iter()
                    .zip(&model.fast)
                    .map(|(t, v)| t * v.a[r][col])
                    .sum();
                num = num.max((a_i - exact.a[r][col]).abs());
                den = den.max(exact.a[r][col].abs());
            }
        }
        e_model = e_model.max(num / den);
    }
    Ok((e_m, e_model))
}

/// max |τ_1| of the rigid inverse dynamics along the paper path (the torque the arm's motion
/// exerts on joint 1), sampled at 1 ms.
pub fn coupling_torque_bound(robot: &Robot, duration: f64) -> Result<f64, SimError> {
    let path = JointPath::paper(robot, duration)?;
    let steps = (duration / 1e-3).ceil() as usize;
    let mut max = 0.0f64;
    for i in 0..=steps {
        let r = path.at(robot, i as f64 * duration / steps as f64)?;
        let tau = robot.inverse_dynamics(&r.q, &r.qd, &r.qdd)?;
        // Gravity on joint 1 is zero (vertical axis); what remains is inertial coupling.
        max = max.max(tau[0].abs());
    }
    Ok(max)
}

/// Half-widths of the slow spec's state box |z1| ≤ (5, 10) (normalised error and rate).
pub const SLOW_STATE_BOUND: [f64; 2] = [5.0, 10.0];

/// Half-widths of the fast spec's state box |z2| ≤ (4, 40) (in units δ_s).
pub const FAST_STATE_BOUND: [f64; 2] = [4.0, 40.0];

/// Degree d of the slow law u(θ) (vertex-affine).
pub const SLOW_INPUT_DEGREE: u32 = 1;

/// Degree d of the fast law: 1 (u(θ) affine in the future θ, as in the paper). Its robust rows
/// contain B(θ)·u(θ), so they are of degree 2 in θ and the Pólya degree Np matters. Over the
/// whole simplex (nθ = 6) the aux16N table (N = 3, Np = 5) is out of reach (docs/ur5.md §10);
/// the fast specs therefore declare the five edges of [`FAST_PIECES`] as scheduling pieces,
/// which is where the hat-function θ of [`Scheduler::theta`] lies.
pub const FAST_INPUT_DEGREE: u32 = 1;

/// Scheduling pieces of the fast specs: the edges [j, j + 1] of Θ, the only faces the
/// hat-function θ (at most two adjacent non-zero entries) visits.
pub const FAST_PIECES: [[usize; 2]; N_VERTICES - 1] = [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]];

/// Horizon and Pólya degree of one explicit controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    /// Label (`aux16`, `aux16n`).
    pub label: &'static str,
    /// Horizon N.
    pub horizon: usize,
    /// Pólya degree Np.
    pub polya_degree: u32,
}

/// The paper's two explicit controllers.
pub const VARIANTS: [Variant; 2] = [
    Variant {
        label: "aux16",
        horizon: 2,
        polya_degree: 2,
    },
    Variant {
        label: "aux16n",
        horizon: 3,
        polya_degree: 5,
    },
];

fn fmt_matrix_list<F: Fn(&Vertex2) -> String>(v: &[Vertex2], f: F) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("  {},", f(x))).collect();
    format!("[\n{}\n]", items.join("\n"))
}

fn num(x: f64) -> String {
    // Round-trip exact: the spec is the compiler's input, so no digits are dropped.
    format!("{x:e}")
}

/// Common TOML text of both subsystems.
#[allow(clippy::too_many_arguments)]
fn spec_text(
    name: &str,
    comment: &str,
    variant: Variant,
    input_degree: u32,
    vertices: &[Vertex2],
    state_bound: [f64; 2],
    extra_state_rows: &[([f64; 2], f64)],
    input_bound: f64,
    q: [f64; 2],
    r: f64,
    pieces: Option<&[[usize; 2]]>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Generated by `ur5-sim lpv-specs` from the robot model: do not edit."
    );
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let _ = writeln!(
        s,
        "[problem]\nname = \"{name}\"\nnorm = \"inf\"\nhorizon = {}\npolya_degree = {}\ninput_degree = {input_degree}\nvertex_penalty = 0.001\ncost_bound = 1e4\n",
        variant.horizon, variant.polya_degree
    );
    let _ = writeln!(
        s,
        "[system]\nA = {}\nB = {}\nE = {}\n",
        fmt_matrix_list(vertices, |v| format!(
            "[[{}, {}], [{}, {}]]",
            num(v.a[0][0]),
            num(v.a[0][1]),
            num(v.a[1][0]),
            num(v.a[1][1])
        )),
        fmt_matrix_list(vertices, |v| format!(
            "[[{}], [{}]]",
            num(v.b[0]),
            num(v.b[1])
        )),
        fmt_matrix_list(vertices, |v| format!(
            "[[{}], [{}]]",
            num(v.e[0]),
            num(v.e[1])
        )),
    );
    if extra_state_rows.is_empty() {
        let _ = writeln!(
            s,
            "[state]\nlower = [{}, {}]\nupper = [{}, {}]\n",
            num(-state_bound[0]),
            num(-state_bound[1]),
            num(state_bound[0]),
            num(state_bound[1])
        );
    } else {
        let _ = writeln!(s, "{}", state_h_form(&state_bound, extra_state_rows));
    }
    let _ = writeln!(
        s,
        "[input]\nlower = [{}]\nupper = [{}]\n",
        num(-input_bound),
        num(input_bound)
    );
    let _ = writeln!(s, "[disturbance]\nlower = [-1.0]\nupper = [1.0]\n");
    if let Some(pieces) = pieces {
        let list: Vec<String> = pieces
            .iter()
            .map(|e| format!("[{},{}]", e[0], e[1]))
            .collect();
        let _ = writeln!(s, "[scheduling]\npieces = [{}]\n", list.join(","));
    }
    let _ = writeln!(
        s,
        "[cost]\nQ = [[{}, 0.0], [0.0, {}]]\nR = [[{}]]",
        num(q[0]),
        num(q[1]),
        num(r),
    );
    s.push_str(&terminal_ingredients_toml());
    s
}

/// The `[state]` section of a spec in H-form `A z ≤ b`: the box |z_i| ≤ `bound`_i as rows in
/// the compiler's own box order (+e_i, −e_i), then `extra_rows` (row, right-hand side).
fn state_h_form<const N: usize>(bound: &[f64; N], extra_rows: &[([f64; N], f64)]) -> String {
    let mut rows: Vec<([f64; N], f64)> = Vec::new();
    for (i, b) in bound.iter().enumerate() {
        let mut e = [0.0; N];
        e[i] = 1.0;
        rows.push((e, *b));
        // + 0.0 writes −0 as 0 (the hash treats them alike; the text should too).
        rows.push((e.map(|x| -x + 0.0), *b));
    }
    rows.extend_from_slice(extra_rows);
    let a: Vec<String> = rows
        .iter()
        .map(|(r, _)| {
            let e: Vec<String> = r.iter().map(|x| num(*x)).collect();
            format!("[{}]", e.join(", "))
        })
        .collect();
    let b: Vec<String> = rows.iter().map(|(_, k)| num(*k)).collect();
    format!("[state]\nA = [{}]\nb = [{}]\n", a.join(", "), b.join(", "))
}

/// The terminal weight and set of every UR5 spec: computed by the compiler from the spec's
/// own data (docs/formulation.md §11): Z_T a robust control-invariant set of the DP's own stage
/// LP (the λ-contractive fixed point, λ searched from 0.99 down), P the gauge of Z_T scaled so
/// that the terminal cost decreases on it. Written as the method, not as numbers, so that the
/// spec stays readable and the computation is rebuilt and compared by `make check-tables`.
fn terminal_ingredients_toml() -> String {
    "P = \"lyapunov\"\n\n[terminal]\nmethod = \"control_invariant\"\n".to_string()
}

/// The TOML specs of one variant: `(file stem, text)` for the slow table and the fast
/// tables of CASE 1 and CASE 2.
pub fn specs(
    robot: &Robot,
    design: &LpvDesign,
    variant: Variant,
) -> Result<Vec<(String, String)>, SimError> {
    let mut out = Vec::new();
    let m1 = LpvModel::derive(robot, crate::simulation::plant::CASE_1, design)?;
    let slow_name = format!("ur5_{}_slow", variant.label);
    let lever: Vec<String> = m1.lever.iter().map(|c| format!("{c:.4}")).collect();
    out.push((
        slow_name.clone(),
        spec_text(
            &slow_name,
            &format!(
                "UR5 slow subsystem (one task-space error axis, normalised by {} m / {} rad),\n\
                 T = {} s, disturbance lever c_j = [{}], |δ̈| ≤ {} rad/s². See docs/ur5.md §10.",
                design.slow_scale[0],
                design.slow_scale[1],
                design.slow_period,
                lever.join(", "),
                design.deflection_accel_bound
            ),
            variant,
            SLOW_INPUT_DEGREE,
            &m1.slow,
            SLOW_STATE_BOUND,
            &[],
            design.slow_input_bound,
            [1.0, 0.05],
            1e-4,
            None,
        ),
    ));
    for case in [1, 2] {
        out.push(fast_spec(robot, design, variant, case)?);
    }
    Ok(out)
}

/// The paper's controller as shipped to a single-precision microcontroller (docs/ur5.md,
/// "Deployment"): the aux16N slow and CASE 2 fast specs with an approximate first stage at
/// (1 %, 1e-3) and `f32` tables, stems `ur5_aux16n_slow_f32` and `ur5_aux16n_fast_case2_f32`.
/// The slow table's certified rounding violation, 0.13 in the units of u (|u| ≤ 400), is the
/// membership slop of the f32 test times gains of 1e4 in its thin saturation bands, so its
/// spec allows 0.25 (0.06 % of the bound); the fast one keeps the default 1e-2.
pub fn deployment_specs(
    robot: &Robot,
    design: &LpvDesign,
) -> Result<Vec<(String, String)>, SimError> {
    let aux16n = VARIANTS[1];
    let stored = specs(robot, design, aux16n)?;
    let mut out = Vec::new();
    for (stem, limit) in [
        ("ur5_aux16n_slow", Some(0.25)),
        ("ur5_aux16n_fast_case2", None),
    ] {
        let (_, text) = stored
            .iter()
            .find(|(s, _)| s == stem)
            .ok_or_else(|| SimError::Parameter(format!("no spec {stem}")))?;
        let name = format!("{stem}_f32");
        let mut text = text.replacen(
            &format!("name = \"{stem}\""),
            &format!("name = \"{name}\""),
            1,
        );
        text.push_str(
            "\n[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.001\nmax_regions = 20000\n\n[table]\nprecision = \"f32\"\n",
        );
        if let Some(limit) = limit {
            let _ = writeln!(text, "max_rounding_violation = {limit}");
        }
        out.push((name, text));
    }
    Ok(out)
}

/// The fast (joint-1 torsion) spec of one variant and spring case (1 or 2): `(file stem,
/// text)`, the stem `ur5_{label}_fast_case{case}`. `ur5-sim sweep` uses it for horizons and
/// Pólya degrees other than the two stored variants.
pub fn fast_spec(
    robot: &Robot,
    design: &LpvDesign,
    variant: Variant,
    case: u32,
) -> Result<(String, String), SimError> {
    let spring = match case {
        1 => crate::simulation::plant::CASE_1,
        2 => crate::simulation::plant::CASE_2,
        _ => {
            return Err(SimError::Parameter(format!(
                "no spring case {case} (1 or 2)"
            )))
        }
    };
    let m = LpvModel::derive(robot, spring, design)?;
    let preload = fast_preload(robot, &m, spring)?;
    let name = format!("ur5_{}_fast_case{case}", variant.label);
    let m11: Vec<String> = m.m11.iter().map(|c| format!("{c:.4}")).collect();
    let text = spec_text(
        &name,
        &format!(
            "UR5 fast subsystem (joint-1 torsion), CASE {case}: K = {}, C = {}, T = {} s,\n\
             m11(q_j) = [{}] kg m², unit δ_s = {:e} rad, |τ_c| ≤ {:.4} N m. See docs/ur5.md §10.\n\
             {}",
            spring.stiffness,
            spring.damping,
            design.fast_period,
            m11.join(", "),
            m.deflection_unit,
            m.coupling_bound,
            preload.comment()
        ),
        variant,
        FAST_INPUT_DEGREE,
        &m.fast,
        FAST_STATE_BOUND,
        &preload.state_rows,
        preload.input_bound,
        [1.0, 0.1],
        0.05,
        Some(&FAST_PIECES),
    );
    Ok((name, text))
}

/// The DCSV's preload bound in the fast specs (docs/ur5.md §12, "The preload bound").
///
/// The upper plane of (12), required at every admissible speed ρ3 ≤ V*, bounds the torque
/// preload by β(θ) = Σ_j θ_j β_j, β_j = min(τ1,max, (γ21 ℓ_j + γ22)/V*) with γ, V* from physical
/// limits ([`Dcsv::from_limits`](crate::control::dcsv::Dcsv::from_limits)) and ℓ interpolated
/// over the vertices like m11. The fast state set holds one β for every stage: future θ are
/// unknown, so the robust reading is β = min_j β_j (valid for every θ of Θ, hence of every
/// piece). The preload z2,τ = K(q1,ref − q1) − C q̇1 = δ_s (K (r − z2,0) − C z2,1) on the paper
/// path (q̇1,d = 0) contains the input r, and a spec has state and input sets only, so the
/// budget is split: abs(r) ≤ r_max = min(1, β / (2 K δ_s)) (the input's share, at most half)
/// and abs(δ_s (K z2,0 + C z2,1)) ≤ β − K δ_s r_max (the state's); then abs(z2,τ) ≤ β at every
/// fast sample, whichever admissible r is in force before or after it.
#[derive(Clone, Debug, PartialEq)]
pub struct FastPreload {
    /// β_j of every vertex [N·m].
    pub vertex_bounds: Vec<f64>,
    /// β = min_j β_j [N·m].
    pub bound: f64,
    /// Input bound abs(r/δ_s) ≤ r_max of the fast spec (normalised).
    pub input_bound: f64,
    /// The two state rows ±δ_s (K, C) · z2 ≤ β − K δ_s r_max [N·m].
    pub state_rows: Vec<([f64; 2], f64)>,
}

impl FastPreload {
    /// Comment line of the generated spec.
    fn comment(&self) -> String {
        let b: Vec<String> = self
            .vertex_bounds
            .iter()
            .map(|x| format!("{x:.2}"))
            .collect();
        format!(
            "DCSV preload bound |z2,τ| ≤ min_j β_j = {:.2} N m, β_j = [{}] N m (docs/ur5.md §12).",
            self.bound,
            b.join(", ")
        )
    }
}

/// The preload rows of the fast spec of one spring case ([`FastPreload`]).
pub fn fast_preload(
    robot: &Robot,
    model: &LpvModel,
    spring: SpringDamper,
) -> Result<FastPreload, SimError> {
    use crate::control::dcsv::{Dcsv, PhysicalLimits};
    let sched = Scheduler::paper();
    let configurations: Vec<Vec<f64>> = (0..N_VERTICES)
        .map(|j| sched.vertex_configuration(j))
        .collect();
    let limits = PhysicalLimits::ur5(robot, &configurations)?;
    // p does not enter the planes of (12).
    let dcsv = Dcsv::from_limits(&limits, 2.0);
    let vertex_bounds: Vec<f64> = model
        .tool_lever
        .iter()
        .map(|l| dcsv.preload_bound(*l).min(limits.joint1_torque))
        .collect();
    let bound = vertex_bounds.iter().copied().fold(f64::INFINITY, f64::min);
    let (k, c, unit) = (spring.stiffness, spring.damping, model.deflection_unit);
    let full_scale = k * unit;
    let input_bound = (bound / (2.0 * full_scale)).min(1.0);
    let state_budget = bound - full_scale * input_bound;
    if !(state_budget > 0.0 && input_bound > 0.0) {
        return Err(SimError::Parameter(format!(
            "the DCSV preload bound {bound} N m leaves no room for the fast state"
        )));
    }
    let row = [k * unit, c * unit];
    Ok(FastPreload {
        vertex_bounds,
        bound,
        input_bound,
        state_rows: vec![(row, state_budget), ([-row[0], -row[1]], state_budget)],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_is_on_the_simplex_and_interpolates_the_vertices() {
        let s = Scheduler::paper();
        for j in 0..N_VERTICES {
            let th = s.theta(&s.vertex_configuration(j));
            for (i, t) in th.iter().enumerate() {
                assert!((t - f64::from(u8::from(i == j))).abs() < 1e-12, "{th:?}");
            }
        }
        for k in 0..=100 {
            let q = s.vertex_configuration(0);
            let mut q = q.clone();
            q[2] = -std::f64::consts::FRAC_PI_2 * k as f64 / 100.0 + 0.01;
            let th = s.theta(&q);
            assert!(th.iter().all(|t| *t >= 0.0));
            assert!((th.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    /// ZOH against a fine RK4 integration (CASE 2) and the CASE 1 limit.
    #[test]
    fn zoh_matches_integration() {
        let (k, c, m) = (9.025, 6.65, 3.4);
        let a = [[0.0, 1.0], [-k / m, -c / m]];
        let v = zoh2(a, [[0.0, k / m], [0.0, 1.0 / m]], 0.1).unwrap();
        let f = |x: [f64; 2], u: f64| [x[1], -k / m * x[0] - c / m * x[1] + k / m * u];
        let mut x = [0.3, -0.2];
        let h = 1e-5;
        for _ in 0..10_000 {
            let k1 = f(x, 0.7);
            let k2 = f([x[0] + h / 2.0 * k1[0], x[1] + h / 2.0 * k1[1]], 0.7);
            let k3 = f([x[0] + h / 2.0 * k2[0], x[1] + h / 2.0 * k2[1]], 0.7);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]], 0.7);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        for (i, xi) in x.iter().enumerate() {
            let pred = v.a[i][0] * 0.3 + v.a[i][1] * -0.2 + v.b[i] * 0.7;
            assert!((pred - xi).abs() < 1e-10, "{pred} vs {xi}");
        }
        // CASE 1: after 0.1 s the joint sits at the spring reference (δ⁺ = r).
        let (k, c) = (1e11, 1e8);
        let a = [[0.0, 1.0], [-k / m, -c / m]];
        let v = zoh2(a, [[0.0, k / m], [0.0, 1.0 / m]], 0.1).unwrap();
        assert!(v.a.iter().flatten().all(|x| x.abs() < 1e-12), "{v:?}");
        assert!(
            (v.b[0] - 1.0).abs() < 1e-12 && v.b[1].abs() < 1e-12,
            "{v:?}"
        );
    }

    #[test]
    fn derived_model_is_finite_and_depends_on_theta() {
        let robot = Robot::ur5().unwrap();
        let m = LpvModel::derive(
            &robot,
            crate::simulation::plant::CASE_2,
            &LpvDesign::default(),
        )
        .unwrap();
        assert_eq!(m.fast.len(), N_VERTICES);
        assert!(
            m.m11.windows(2).any(|w| (w[0] - w[1]).abs() > 1e-3),
            "{:?}",
            m.m11
        );
        assert!(m.coupling_bound > 0.0 && m.coupling_bound.is_finite());
        let specs = specs(&robot, &LpvDesign::default(), VARIANTS[0]).unwrap();
        assert_eq!(specs.len(), 3);
        // The slow spec is over the whole simplex; the fast ones over the five edges at d = 1.
        assert!(!specs[0].1.contains("[scheduling]"));
        for (stem, text) in &specs[1..] {
            assert!(stem.contains("_fast_case"), "{stem}");
            assert!(text.contains("input_degree = 1\n"), "{text}");
            assert!(
                text.contains("[scheduling]\npieces = [[0,1],[1,2],[2,3],[3,4],[4,5]]\n"),
                "{text}"
            );
        }
        assert!(fast_spec(&robot, &LpvDesign::default(), VARIANTS[1], 3).is_err());
    }

    /// The fast specs carry the DCSV preload bound, its numbers recomputed here from the
    /// URDF limits (τ1,max = 150 N m, q̇1,max = 3.15 rad/s), the twist limit and the levers;
    /// and the bound is sound: at every corner of the state set and the input set the preload
    /// stays within β, while the plain box would exceed it.
    #[test]
    fn fast_specs_impose_the_preload_bound_from_physical_limits() {
        use crate::control::dcsv::twist_limit;
        let robot = Robot::ur5().unwrap();
        let design = LpvDesign::default();
        assert_eq!(
            (robot.joints[0].effort, robot.joints[0].velocity),
            (150.0, 3.15)
        );
        let sched = Scheduler::paper();
        let configs: Vec<Vec<f64>> = (0..N_VERTICES)
            .map(|j| sched.vertex_configuration(j))
            .collect();
        let v_star = twist_limit(&robot, &configs).unwrap();
        let power = 150.0 * 3.15;
        let beta = configs
            .iter()
            .map(|q| {
                let jac = robot.body_jacobian(q).unwrap();
                let lever = (0..3).map(|i| jac.get(i, 0).powi(2)).sum::<f64>().sqrt();
                (power * lever + power) / v_star
            })
            .fold(150.0, f64::min);
        assert!(beta > 10.0 && beta < 150.0, "{beta}");
        // β uses the levers at the vertices; along the path (501 phases) the lever never falls
        // below the smallest vertex lever, so β also holds for the true ℓ(q(s)).
        let lever_at = |q: &[f64]| {
            let jac = robot.body_jacobian(q).unwrap();
            (0..3).map(|i| jac.get(i, 0).powi(2)).sum::<f64>().sqrt()
        };
        let min_vertex_lever = configs
            .iter()
            .map(|q| lever_at(q))
            .fold(f64::INFINITY, f64::min);
        for i in 0..=500 {
            let s = i as f64 / 500.0;
            let q: Vec<f64> = PAPER_Q_START
                .iter()
                .zip(&PAPER_Q_END)
                .map(|(a, b)| a + s * (b - a))
                .collect();
            assert!(
                lever_at(&q) >= min_vertex_lever * (1.0 - 1e-12),
                "phase {s}"
            );
        }
        // The spring reference at the vertices is on the paper path's constant q1,d.
        assert_eq!(PAPER_Q_START[0], PAPER_Q_END[0]);
        for (case, spring) in [
            (1, crate::simulation::plant::CASE_1),
            (2, crate::simulation::plant::CASE_2),
        ] {
            let (_, text) = fast_spec(&robot, &design, VARIANTS[0], case).unwrap();
            let model = LpvModel::derive(&robot, spring, &design).unwrap();
            let (k, c, unit) = (spring.stiffness, spring.damping, model.deflection_unit);
            let r_max = (beta / (2.0 * k * unit)).min(1.0);
            let budget = beta - k * unit * r_max;
            let rows = format!(
                "[{}, {}], [{}, {}]]\nb = [4e0, 4e0, 4e1, 4e1, {}, {}]\n",
                num(k * unit),
                num(c * unit),
                num(-k * unit),
                num(-c * unit),
                num(budget),
                num(budget)
            );
            assert!(text.contains(&rows), "CASE {case}: {rows} not in\n{text}");
            let input = format!(
                "[input]\nlower = [{}]\nupper = [{}]\n",
                num(-r_max),
                num(r_max)
            );
            assert!(text.contains(&input), "CASE {case}: {input} not in\n{text}");
            // Soundness on a grid of the state set (box ∩ preload rows) and both input bounds.
            let preload = |z: [f64; 2], r: f64| unit * (k * (r - z[0]) - c * z[1]);
            let mut cut = false;
            for i in 0..=200 {
                for j in 0..=200 {
                    let z = [-4.0 + 0.04 * i as f64, -40.0 + 0.4 * j as f64];
                    let inside = (unit * (k * z[0] + c * z[1])).abs() <= budget;
                    for r in [-r_max, r_max] {
                        if inside {
                            assert!(preload(z, r).abs() <= beta * (1.0 + 1e-12), "{z:?} {r}");
                        } else if preload(z, r).abs() > beta {
                            cut = true;
                        }
                    }
                }
            }
            assert!(cut, "CASE {case}: the bound cuts nothing off the box");
        }
        // CASE 2 keeps the input bound 1; CASE 1 (full scale K δ_s = 150 N m) gives half of
        // β to the input.
        let m1 = LpvModel::derive(&robot, crate::simulation::plant::CASE_1, &design).unwrap();
        let p1 = fast_preload(&robot, &m1, crate::simulation::plant::CASE_1).unwrap();
        assert!((p1.input_bound - beta / 300.0).abs() < 1e-12, "{p1:?}");
        let m2 = LpvModel::derive(&robot, crate::simulation::plant::CASE_2, &design).unwrap();
        let p2 = fast_preload(&robot, &m2, crate::simulation::plant::CASE_2).unwrap();
        assert_eq!(p2.input_bound, 1.0);
        assert_eq!(p2.bound, beta);
    }

    /// The LPV interpolation error along the path (recorded in docs/ur5.md §10).
    #[test]
    fn interpolation_error_along_the_path_is_small() {
        let robot = Robot::ur5().unwrap();
        let d = LpvDesign::default();
        let (em, ea) =
            interpolation_error(&robot, crate::simulation::plant::CASE_2, &d, 500).unwrap();
        println!("CASE 2: m11 interpolation error {em:.3e}, fast model error {ea:.3e}");
        assert!(em > 0.0 && em < 0.02, "{em}");
        assert!(ea < 0.02, "{ea}");
        // At the knots the interpolation is exact.
        let (e0, _) = interpolation_error(&robot, crate::simulation::plant::CASE_2, &d, 5).unwrap();
        assert!(e0 < 1e-12, "{e0}");
    }
}
