//! The explicit LPV-MPC controllers `aux16` / `aux16N`: an additive two-table law (slow
//! table on η, fast table on joint 1's spring reference) from stored tables, evaluated with `mpc-runtime` exactly as firmware would (tables parsed once from bytes,
//! no allocation in the runtime calls).
//!
//! Per control sample (docs/ur5.md §10):
//! * θ = [`Scheduler::theta`](crate::control::lpv::Scheduler::theta) of the measured configuration;
//! * slow law, per task-space axis i: z1 = (X̃_i, (Cu − V_b)_i)/scale_i → table → a_i, and
//!   η_i = (Cu̇ − ad_{V_b}Cu)_i − scale_i a_i (so that ë_i = a_i under V̇_b = η);
//! * fast law, every `fast_period`: z2 = (q1 − q1,d, q̇1 − q̇1,d)/δ_s → table → r, and the
//!   joint-1 spring reference q1,ref = q1,d + δ_s r (held until the next fast sample);
//! * computed torque (1) realises η with the joints (same as `aux02`).
//!
//! Step P5 (η* = η*_1 + η*_2): the fast law acts through joint 1's spring reference, the
//! actuator of the torsion subsystem, instead of being added to η.
//!
//! With a four-state fast table (`aux16n-flex4`, [`Aux16::new`] given its model; docs/ur5.md §16)
//! the fast law reads z = (q_m − q1,d, q̇_m − q̇1,d, q1 − q1,d, q̇1 − q̇1,d)/δ_s, the motor
//! state included, and commands the motor torque τ_m = τ_u u, held for the fast period; the
//! slow law is unchanged.
//!
//! [`SlowLaw::Additive`] (`aux16`, `aux16n`) is not the paper's law (16): (16) weights the
//! auxiliary law by Σ ρ_r⁻¹ and keeps the task-space PD; there the explicit laws act additively
//! and replace the PD's feedback on the task-space error. [`SlowLaw::Weighted`] (`aux16w`) is
//! this project's reading of (16) (docs/ur5.md §13 "Law (16)"; §13 also lists every departure
//! from the paper).

use mpc_runtime::{EvalError, Evaluation, Precision, Table};

use crate::control::aux02::{computed_torque, task_space_error, TaskSpaceError, PAPER_GAINS};
use crate::control::lpv::flex4::{Flex4Model, FLEX4_INPUT_DEGREE, FLEX4_STATE_BOUND};
use crate::control::lpv::{
    LpvDesign, LpvModel, Scheduler, FAST_INPUT_DEGREE, FAST_PIECES, FAST_STATE_BOUND, N_VERTICES,
    SLOW_INPUT_DEGREE, SLOW_STATE_BOUND,
};
use crate::control::table_check::{check_table, check_table4, Expected, ExpectedFour};
use crate::error::SimError;
use crate::model::robot::Robot;
use crate::model::se3::{Se3, Vec6};
use crate::simulation::motor::MotorState;
use crate::simulation::path::Reference;
use crate::simulation::plant::SpringDamper;

/// How the slow table's input enters η.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SlowLaw {
    /// `aux16` / `aux16n`: the slow input replaces the PD feedback of law (2),
    /// η_i = (Cu̇ − ad_{V_b}Cu)_i − scale_i a_i.
    Additive,
    /// `aux16w`, this project's reading of the paper's weighted law (16) (docs/ur5.md §13):
    /// law (2) with its PD kept plus the slow correction weighted by w = Σ_j θ_j Σ_r ρ̂_{r,j}⁻¹,
    /// η_i = (Cu̇ − ad_{V_b}Cu)_i + Kp X̃_i + Kd (Cu − V_b)_i − w scale_i a_i. ρ_{r,j}⁻¹ are the
    /// preload norms the fast table's vertex law u(e_j) commands (ρ2⁻¹ = abs(z2,τ),
    /// ρ1⁻¹ = abs(z2,F) = abs(z2,τ)/ℓ), each divided by its full-scale value (the preload of
    /// r = 1 with the link on its reference, K δ_s, and K δ_s/ℓ), so w = 2 Σ_j θ_j
    /// abs(z2,τ,j)/(K δ_s) with z2,τ,j = K(q1,d + δ_s r_j − q1) − C q̇1.
    Weighted(SpringDamper),
}

/// How the table evaluations of a run went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct EvalCounts {
    /// ẑ inside a region.
    pub ok: usize,
    /// ẑ outside every region: the least-violated region's law was used.
    pub fallback: usize,
    /// Evaluation refused (non-finite input): zero correction used.
    pub error: usize,
}

/// Wall-clock time of the table evaluations of a run (the runtime calls alone, measured
/// around each `evaluate` call with `std::time::Instant`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct EvalTiming {
    /// Slow-table evaluations timed.
    pub slow_evaluations: usize,
    /// Their total [s].
    pub slow_seconds: f64,
    /// The longest one [s].
    pub slow_max_seconds: f64,
    /// Fast-table evaluations timed.
    pub fast_evaluations: usize,
    /// Their total [s].
    pub fast_seconds: f64,
    /// The longest one [s].
    pub fast_max_seconds: f64,
}

impl EvalTiming {
    fn add_slow(&mut self, seconds: f64) {
        self.slow_evaluations += 1;
        self.slow_seconds += seconds;
        self.slow_max_seconds = self.slow_max_seconds.max(seconds);
    }

    fn add_fast(&mut self, seconds: f64) {
        self.fast_evaluations += 1;
        self.fast_seconds += seconds;
        self.fast_max_seconds = self.fast_max_seconds.max(seconds);
    }

    /// Mean time of one fast-table evaluation [s] (0 without any).
    pub fn fast_mean(&self) -> f64 {
        if self.fast_evaluations == 0 {
            0.0
        } else {
            self.fast_seconds / self.fast_evaluations as f64
        }
    }

    /// Mean time of one slow-table evaluation [s] (0 without any).
    pub fn slow_mean(&self) -> f64 {
        if self.slow_evaluations == 0 {
            0.0
        } else {
            self.slow_seconds / self.slow_evaluations as f64
        }
    }
}

impl EvalCounts {
    fn record(&mut self, r: &Result<mpc_runtime::Evaluation, EvalError>) {
        match r {
            Ok(e) if e.fallback => self.fallback += 1,
            Ok(_) => self.ok += 1,
            Err(_) => self.error += 1,
        }
    }
}

/// Output of one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Aux16Output {
    /// Commanded joint torques (entry 0 is ignored by the spring joint).
    pub tau: Vec<f64>,
    /// Spring reference q1,ref.
    pub spring_ref: f64,
    /// Configuration error X̃.
    pub error: Vec6,
    /// θ used.
    pub theta: [f64; N_VERTICES],
    /// Slow state of every task-space axis (normalised, as given to the slow table).
    pub z1: [[f64; 2]; 6],
    /// Slow-table input a_i of every axis (normalised).
    pub slow_input: [f64; 6],
    /// Fast-table input r held since the last fast sample (normalised, bound 1).
    pub fast_input: f64,
    /// Weight of the slow correction in η (1 for [`SlowLaw::Additive`]).
    pub slow_weight: f64,
    /// Slow inputs a_i hit their bound (|a_i| ≥ 99.9 % of the bound) on this sample.
    pub slow_saturated: usize,
    /// The fast input hit its bound on this sample.
    pub fast_saturated: bool,
    /// Four-state fast law: the motor torque τ_m in force [N·m] (held between fast samples);
    /// `None` for the two-state law, which commands `spring_ref`.
    pub motor_torque: Option<f64>,
}

/// The four-state fast law's units ([`Aux16::new`] with a four-state model).
#[derive(Clone, Copy, Debug, PartialEq)]
struct FourState {
    /// τ_u [N·m]: τ_m = τ_u u.
    torque_unit: f64,
    /// |u| ≤ bound.
    input_bound: f64,
}

/// The controller: two parsed tables and the held fast input.
pub struct Aux16<'a> {
    slow: Table<'a>,
    fast: Table<'a>,
    design: LpvDesign,
    deflection_unit: f64,
    world_base: Se3,
    dls_damping: f64,
    scheduler: Scheduler,
    fast_every: usize,
    samples: usize,
    held_r: f64,
    held_input: f64,
    law: SlowLaw,
    /// Fast vertex inputs u(e_j) at the last fast sample (normalised), for [`SlowLaw::Weighted`].
    held_vertex_r: [f64; N_VERTICES],
    fast_bound: f64,
    slow_bound: f64,
    four_state: Option<FourState>,
    held_torque: f64,
    /// Time of the table evaluations.
    pub timing: EvalTiming,
    /// Evaluation statuses of the slow table.
    pub slow_counts: EvalCounts,
    /// Evaluation statuses of the fast table.
    pub fast_counts: EvalCounts,
}

impl<'a> Aux16<'a> {
    /// The fast spec's input bound abs(r/δ_s) ≤ `bound` (default 1; the preload bound of the
    /// fast specs lowers it in CASE 1, `lpv::fast_preload`), used to count saturations.
    pub fn with_fast_input_bound(mut self, bound: f64) -> Self {
        self.fast_bound = bound;
        self
    }

    /// Parses the slow and fast tables (bytes as stored in `tables/`) and checks each against
    /// its role in `model` (shape, vertex matrices, pieces, monomials, tree, and the spec
    /// hashes `[slow, fast]` when given: [`check_table`]).
    ///
    /// With `four`, the fast table is a four-state one (motor and link, `four`'s model),
    /// checked by [`check_table4`]; the fast law then commands the motor torque
    /// ([`Aux16Output::motor_torque`]) and [`Aux16::compute_with_motor`] must be given the
    /// motor state.
    #[allow(clippy::too_many_arguments)] // the controller's inputs, each used once
    pub fn new(
        slow: &'a [u8],
        fast: &'a [u8],
        expected_hashes: Option<[[u8; 32]; 2]>,
        design: LpvDesign,
        model: &LpvModel,
        four: Option<&Flex4Model>,
        control_period: f64,
        world_base: Se3,
        dls_damping: f64,
    ) -> Result<Self, SimError> {
        let slow =
            Table::parse(slow).map_err(|e| SimError::Input(format!("slow table refused: {e}")))?;
        let fast =
            Table::parse(fast).map_err(|e| SimError::Input(format!("fast table refused: {e}")))?;
        let slow_role = Expected {
            role: "slow",
            vertices: &model.slow,
            other_role: ("fast", &model.fast),
            pieces: &[],
            degree: SLOW_INPUT_DEGREE,
            spec_hash: expected_hashes.map(|h| h[0]),
            state_bound: SLOW_STATE_BOUND,
        };
        check_table(&slow, &slow_role)?;
        let four_state = match four {
            None => {
                let fast_role = Expected {
                    role: "fast",
                    vertices: &model.fast,
                    other_role: ("slow", &model.slow),
                    pieces: &FAST_PIECES,
                    degree: FAST_INPUT_DEGREE,
                    spec_hash: expected_hashes.map(|h| h[1]),
                    state_bound: FAST_STATE_BOUND,
                };
                check_table(&fast, &fast_role)?;
                None
            }
            Some(four) => {
                let vertices: Vec<[[f64; 4]; 4]> = four.vertices.iter().map(|v| v.a).collect();
                let fast_role = ExpectedFour {
                    role: "fast",
                    vertices: &vertices,
                    pieces: &FAST_PIECES,
                    degree: FLEX4_INPUT_DEGREE,
                    spec_hash: expected_hashes.map(|h| h[1]),
                    state_bound: FLEX4_STATE_BOUND,
                };
                check_table4(&fast, &fast_role)?;
                Some(FourState {
                    torque_unit: four.torque_unit,
                    input_bound: four.input_bound,
                })
            }
        };
        let deflection_unit = model.deflection_unit;
        if (control_period - design.slow_period).abs() > 1e-12 {
            return Err(SimError::Parameter(format!(
                "the slow table is discretised at {} s; run aux16/aux16n with that control period, not {control_period} s",
                design.slow_period
            )));
        }
        let ratio = design.fast_period / control_period;
        let fast_every = ratio.round() as usize;
        if fast_every == 0 || (ratio - fast_every as f64).abs() > 1e-9 {
            return Err(SimError::Parameter(format!(
                "the fast period {} s must be a multiple of the control period {control_period} s",
                design.fast_period
            )));
        }
        let slow_bound = design.slow_input_bound;
        Ok(Self {
            slow,
            fast,
            design,
            deflection_unit,
            world_base,
            dls_damping,
            scheduler: Scheduler::paper(),
            fast_every,
            samples: 0,
            held_r: 0.0,
            held_input: 0.0,
            law: SlowLaw::Additive,
            held_vertex_r: [0.0; N_VERTICES],
            fast_bound: four_state.map_or(1.0, |f| f.input_bound),
            slow_bound,
            four_state,
            held_torque: 0.0,
            timing: EvalTiming::default(),
            slow_counts: EvalCounts::default(),
            fast_counts: EvalCounts::default(),
        })
    }

    /// The same controller with another slow law (default [`SlowLaw::Additive`]).
    pub fn with_slow_law(mut self, law: SlowLaw) -> Self {
        self.law = law;
        self
    }

    /// The weight w of [`SlowLaw::Weighted`] at (θ, q1, q̇1, q1,d) from the held vertex inputs.
    fn slow_weight(
        &self,
        spring: SpringDamper,
        theta: &[f64; N_VERTICES],
        q1: f64,
        qd1: f64,
        q1d: f64,
    ) -> f64 {
        let du = self.deflection_unit;
        let full = spring.stiffness * du;
        theta
            .iter()
            .zip(&self.held_vertex_r)
            .map(|(th, r)| {
                let preload = spring.stiffness * (q1d + du * r - q1) - spring.damping * qd1;
                th * 2.0 * preload.abs() / full
            })
            .sum()
    }

    /// One control sample at state (q, q̇) against `reference` (two-state fast table).
    pub fn compute(
        &mut self,
        robot: &Robot,
        q: &[f64],
        qd: &[f64],
        reference: &Reference,
    ) -> Result<Aux16Output, SimError> {
        self.compute_with_motor(robot, q, qd, None, reference)
    }

    /// One control sample; `motor` is the motor-side state, which the four-state fast table
    /// reads (required with it, ignored by the two-state one).
    pub fn compute_with_motor(
        &mut self,
        robot: &Robot,
        q: &[f64],
        qd: &[f64],
        motor: Option<&MotorState>,
        reference: &Reference,
    ) -> Result<Aux16Output, SimError> {
        let theta = self.scheduler.theta(q);
        let TaskSpaceError {
            jac,
            vb,
            err,
            cu,
            cdu,
            ccu,
        } = task_space_error(robot, &self.world_base, q, qd, reference)?;
        let mut fast_saturated = false;
        if self.samples % self.fast_every == 0 {
            let du = self.deflection_unit;
            // The link's offset and rate: the two-state z, and the four-state z's last two.
            let link = [(q[0] - reference.q[0]) / du, (qd[0] - reference.qd[0]) / du];
            let four_state_z;
            let z: &[f64] = match self.four_state {
                None => &link,
                Some(_) => {
                    let m = motor.ok_or_else(|| {
                        SimError::Parameter(
                            "the four-state fast law needs the motor state (compute_with_motor)"
                                .into(),
                        )
                    })?;
                    four_state_z = [
                        (m.q - reference.q[0]) / du,
                        (m.qd - reference.qd[0]) / du,
                        link[0],
                        link[1],
                    ];
                    &four_state_z
                }
            };
            let mut r = [0.0];
            let started = std::time::Instant::now();
            let res = evaluate(&self.fast, z, &theta, &mut r);
            self.timing.add_fast(started.elapsed().as_secs_f64());
            self.fast_counts.record(&res);
            if res.is_err() {
                r[0] = 0.0;
            }
            fast_saturated = r[0].abs() >= 0.999 * self.fast_bound;
            match self.four_state {
                None => self.held_r = du * r[0],
                Some(f) => self.held_torque = f.torque_unit * r[0],
            }
            self.held_input = r[0];
            if let SlowLaw::Weighted(_) = self.law {
                // The vertex laws u(e_j): the table evaluated at each vertex of Θ (the
                // runtime finds the edge of e_j itself).
                for j in 0..N_VERTICES {
                    let mut e = [0.0; N_VERTICES];
                    e[j] = 1.0;
                    let mut rj = [0.0];
                    let res = evaluate(&self.fast, &link, &e, &mut rj);
                    self.fast_counts.record(&res);
                    self.held_vertex_r[j] = if res.is_err() { 0.0 } else { rj[0] };
                }
            }
        }
        let slow_weight = match self.law {
            SlowLaw::Additive => 1.0,
            SlowLaw::Weighted(spring) => {
                self.slow_weight(spring, &theta, q[0], qd[0], reference.q[0])
            }
        };
        let mut eta = [0.0; 6];
        let mut slow_saturated = 0;
        let mut z1 = [[0.0; 2]; 6];
        let mut slow_input = [0.0; 6];
        for i in 0..6 {
            let s = self.design.slow_scale[usize::from(i >= 3)];
            let z = [err[i] / s, (cu[i] - vb[i]) / s];
            z1[i] = z;
            let mut a = [0.0];
            let started = std::time::Instant::now();
            let r = evaluate(&self.slow, &z, &theta, &mut a);
            self.timing.add_slow(started.elapsed().as_secs_f64());
            self.slow_counts.record(&r);
            if r.is_err() {
                a[0] = 0.0;
            }
            slow_input[i] = a[0];
            if a[0].abs() >= 0.999 * self.slow_bound {
                slow_saturated += 1;
            }
            let pd = match self.law {
                SlowLaw::Additive => 0.0,
                SlowLaw::Weighted(_) => PAPER_GAINS.kp * err[i] + PAPER_GAINS.kd * (cu[i] - vb[i]),
            };
            eta[i] = cdu[i] - ccu[i] + pd - slow_weight * s * a[0];
        }
        self.samples += 1;
        let (_, tau) = computed_torque(
            robot,
            q,
            qd,
            &eta,
            &jac,
            reference,
            (PAPER_GAINS.kp, PAPER_GAINS.kd),
            self.dls_damping,
        )?;
        Ok(Aux16Output {
            tau,
            spring_ref: reference.q[0] + self.held_r,
            error: err,
            theta,
            z1,
            slow_input,
            fast_input: self.held_input,
            slow_weight,
            slow_saturated,
            fast_saturated,
            motor_torque: self.four_state.map(|_| self.held_torque),
        })
    }
}

/// One evaluation with the least-violated fallback, in the table's own precision: an `f32`
/// table is evaluated in `f32` arithmetic, as the microcontroller it is built for does (z
/// and θ rounded to `f32`, u widened back).
fn evaluate(
    table: &Table<'_>,
    z: &[f64],
    theta: &[f64],
    u: &mut [f64; 1],
) -> Result<Evaluation, EvalError> {
    if table.precision() != Precision::F32 {
        return table.evaluate_with_fallback(z, theta, u);
    }
    let mut z32 = [0.0f32; 4];
    let z32 = z32.get_mut(..z.len()).ok_or(EvalError::Length {
        what: "z",
        expected: 4,
        found: z.len(),
    })?;
    for (t, &x) in z32.iter_mut().zip(z) {
        *t = x as f32;
    }
    let mut theta32 = [0.0f32; N_VERTICES];
    let theta32 = theta32.get_mut(..theta.len()).ok_or(EvalError::Length {
        what: "theta",
        expected: N_VERTICES,
        found: theta.len(),
    })?;
    for (t, &x) in theta32.iter_mut().zip(theta) {
        *t = x as f32;
    }
    let mut u32s = [0.0f32];
    let e = table.evaluate_f32_with_fallback(z32, theta32, &mut u32s)?;
    u[0] = f64::from(u32s[0]);
    Ok(Evaluation::from_f32(&e))
}
