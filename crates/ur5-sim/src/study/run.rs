//! One closed-loop run of the paper's scenario and its metrics (docs/ur5.md §11).
//!
//! The plant is [`FlexiblePlant`] (joint 1 in spring–damper mode, CASE 1 or 2); the
//! controller runs every `control_period` with the input held in between; the path is the
//! paper's (3 s) followed by a hold at its end point.
//!
//! Metrics:
//! * position error ‖p_tool − p_d‖ against X_d (world frame): RMS over the run and final;
//! * kinematic-constraint violation: the flexible joint breaks the rigid model's constraint
//!   q1 = q1,d; its velocity-level violation |q̇1 − q̇1,d| [rad/s] is recorded every sample
//!   (the paper's A(q) is identically zero for a non-redundant arm, docs/formulation.md §8);
//! * spring torsion q1,ref − q1 [rad] (what the joint-1 spring is wound by; its torque is K
//!   times it minus the damping) and its rate, the difference quotient over one control
//!   period [rad/s];
//! * saturation counts, table evaluation statuses.

use std::fmt::Write as _;

use crate::control::aux02::{Aux02, DEFAULT_DLS_DAMPING, PAPER_GAINS};
use crate::control::aux16::{Aux16, EvalCounts};
use crate::control::lpv::{LpvDesign, LpvModel};
use crate::error::SimError;
use crate::model::robot::Robot;
use crate::simulation::motor::{Motor, MotorCommand, MotorPlant, MotorState};
use crate::simulation::path::JointPath;
use crate::simulation::plant::{FlexiblePlant, PlantInput, SpringDamper, CASE_1, CASE_2};

/// The four controllers of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    /// Computed torque + law (2), joint 1 commanded with the rigid assumption.
    Aux02,
    /// Additive explicit LPV-MPC law (slow + fast tables; not the paper's (16)), N = 2, Np = 2.
    Aux16,
    /// Additive explicit LPV-MPC law, N = 3, Np = 5.
    Aux16N,
    /// This project's reading of the paper's weighted law (16) on the aux16 tables (N = 2,
    /// Np = 2): law (2) with its PD plus the slow correction weighted by the fast table's
    /// vertex preloads ([`crate::control::aux16::SlowLaw::Weighted`]).
    Aux16W,
    /// aux16n on the `f32` deployment tables (approximate first stage at (1 %, 1e-3),
    /// evaluated in `f32` arithmetic as on the microcontroller; CASE 2 only).
    Aux16NF32,
    /// aux16n's slow table with the four-state fast table `ur5_flex4_case2` (motor and link,
    /// the motor torque as input) on the plant with the motor (docs/ur5.md §16; CASE 2 only).
    Aux16NFlex4,
}

impl ControllerKind {
    /// All four, in the comparison's order.
    pub const ALL: [ControllerKind; 4] = [Self::Aux02, Self::Aux16, Self::Aux16N, Self::Aux16W];

    /// Label used in files and tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Aux02 => "aux02",
            Self::Aux16 => "aux16",
            Self::Aux16N => "aux16n",
            Self::Aux16W => "aux16w",
            Self::Aux16NF32 => "aux16n-f32",
            Self::Aux16NFlex4 => "aux16n-flex4",
        }
    }

    /// Label of the stored tables the controller runs on (aux16w uses aux16's).
    pub fn table_label(self) -> &'static str {
        match self {
            Self::Aux16W => Self::Aux16.label(),
            Self::Aux16NF32 | Self::Aux16NFlex4 => Self::Aux16N.label(),
            other => other.label(),
        }
    }

    /// Suffix of the stored tables' file stems (`_f32` for the deployment tables).
    pub fn table_suffix(self) -> &'static str {
        match self {
            Self::Aux16NF32 => "_f32",
            _ => "",
        }
    }

    /// Parses a label (case-insensitive).
    pub fn parse(s: &str) -> Result<Self, SimError> {
        match s.to_ascii_lowercase().as_str() {
            "aux02" => Ok(Self::Aux02),
            "aux16" => Ok(Self::Aux16),
            "aux16n" => Ok(Self::Aux16N),
            "aux16w" => Ok(Self::Aux16W),
            "aux16n-f32" => Ok(Self::Aux16NF32),
            "aux16n-flex4" => Ok(Self::Aux16NFlex4),
            _ => Err(SimError::Parameter(format!(
                "unknown controller '{s}': use aux02, aux16, aux16n, aux16w, aux16n-f32 or aux16n-flex4"
            ))),
        }
    }
}

/// The joint-1 spring case (1 or 2).
pub fn spring_case(case: u8) -> Result<SpringDamper, SimError> {
    match case {
        1 => Ok(CASE_1),
        2 => Ok(CASE_2),
        _ => Err(SimError::Parameter(format!(
            "unknown case {case}: use 1 or 2"
        ))),
    }
}

/// Settings of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// Controller.
    pub controller: ControllerKind,
    /// Spring case (1 or 2).
    pub case: u8,
    /// Control period [s] (must divide the fast table's period).
    pub control_period: f64,
    /// Largest plant integration substep [s].
    pub plant_step: f64,
    /// Path duration [s].
    pub path_duration: f64,
    /// Hold at the end point after the path [s].
    pub hold: f64,
    /// aux16/aux16n/aux16w only: apply the fast (joint-1) law. `false` commands q1,ref = q1,d as
    /// aux02 does (an ablation that isolates what the slow law alone achieves).
    pub joint1_law: bool,
    /// Check aux16/aux16n tables against the pinned hashes of the stored specs (when the design
    /// is the stored one). `false` for tables compiled from other specs on purpose, as the
    /// sweep's fast tables over N × Np; their shape, model, pieces and tree are still checked.
    pub pinned_specs: bool,
    /// Initial joint-1 torsion [rad]: at t = 0 the link of joint 1 starts at
    /// q1 = q1,d(0) − offset, at rest, so that the spring is wound by q1,ref − q1 = offset for
    /// the path's spring reference q1,ref = q1,d(0) (`FlexiblePlant::state_with_torsion`).
    /// 0 (the default) is the paper's start on the path.
    pub torsion_offset: f64,
    /// Extra coupling disturbance [N·m]: a constant torque on joint 1's link over the whole
    /// run, besides the spring–damper and the arm's own coupling
    /// (`FlexiblePlant::with_spring_joint_disturbance`). 0 (the default): none.
    pub coupling_disturbance: f64,
    /// The plant with the motor of joint 1 as a state ([`MotorPlant`], docs/ur5.md §16;
    /// CASE 2 only): the two-state controllers' spring reference becomes the reference of the
    /// motor's position servo. `false` (the default) is the ideal position-controlled motor of
    /// the paper. `aux16n-flex4` always runs on the motor plant.
    pub motor: bool,
}

/// Control periods a run accepts [s] (docs/ur5.md §11): from 0.1 ms (50 001 samples of the
/// 5 s scenario) to the fast table's 0.1 s (30 samples along the 3 s path). Outside it a run
/// either allocates without bound or samples the scenario too coarsely to measure anything (a
/// period longer than the run gives one sample and zero error).
pub const CONTROL_PERIOD_RANGE: (f64, f64) = (1e-4, 0.1);
/// Plant integration substeps a run accepts [s].
pub const PLANT_STEP_RANGE: (f64, f64) = (1e-5, 1e-3);
/// Path durations a run accepts [s] (shorter paths demand accelerations the arm cannot give).
pub const PATH_DURATION_RANGE: (f64, f64) = (0.5, 60.0);
/// Holds at the end point a run accepts [s].
pub const HOLD_RANGE: (f64, f64) = (0.0, 60.0);
/// Initial joint-1 torsions a run accepts [rad]: beyond the CASE 2 fast table's state box
/// (abs(q1 − q1,d) ≤ 4 δ_s = 0.8 rad) with some room; larger offsets only leave the tables.
pub const TORSION_OFFSET_RANGE: (f64, f64) = (-1.0, 1.0);
/// Extra coupling disturbances a run accepts [N·m] (the CASE 1 fast input reaches
/// K δ_s = 150 N·m, CASE 2 0.2 K = 1.805 N·m; a margin study brackets 5 K δ_s).
pub const COUPLING_DISTURBANCE_RANGE: (f64, f64) = (-200.0, 200.0);
/// Largest number of control samples of one run (each recorded sample is about 0.5 kB).
pub const MAX_SAMPLES: usize = 100_001;

/// A value outside its accepted range ([`check_range`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "{what} {} {unit} is outside the accepted range {} ..= {} {unit} (docs/ur5.md §11)",
    show_number(*.value),
    show_number(.range.0),
    show_number(.range.1)
)]
pub struct RangeError {
    /// What the value is (a setting or an option).
    pub what: String,
    /// The value.
    pub value: f64,
    /// The accepted range, both ends included.
    pub range: (f64, f64),
    /// Its unit.
    pub unit: String,
}

/// Plain digits for ordinary magnitudes, an exponent for the others (1e-9, 1e300).
fn show_number(x: f64) -> String {
    if x == 0.0 || (1e-4..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// `Err` naming `what` and the range unless `lo <= value <= hi` (NaN is outside).
pub fn check_range(
    what: &str,
    value: f64,
    range: (f64, f64),
    unit: &str,
) -> Result<(), RangeError> {
    if value >= range.0 && value <= range.1 {
        Ok(())
    } else {
        Err(RangeError {
            what: what.to_string(),
            value,
            range,
            unit: unit.to_string(),
        })
    }
}

impl RunConfig {
    /// Checks every setting against its documented range before any work: the case, the
    /// periods, the durations and the resulting number of samples.
    pub fn validate(&self) -> Result<(), SimError> {
        spring_case(self.case)?;
        let checks = [
            ("control period", self.control_period, CONTROL_PERIOD_RANGE),
            ("plant step", self.plant_step, PLANT_STEP_RANGE),
            ("path duration", self.path_duration, PATH_DURATION_RANGE),
            ("hold", self.hold, HOLD_RANGE),
        ];
        for (what, value, range) in checks {
            check_range(what, value, range, "s").map_err(SimError::ParameterRange)?;
        }
        check_range(
            "torsion offset",
            self.torsion_offset,
            TORSION_OFFSET_RANGE,
            "rad",
        )
        .map_err(SimError::ParameterRange)?;
        check_range(
            "coupling disturbance",
            self.coupling_disturbance,
            COUPLING_DISTURBANCE_RANGE,
            "N·m",
        )
        .map_err(SimError::ParameterRange)?;
        if self.has_motor() && self.case != 2 {
            return Err(SimError::Parameter(format!(
                "the plant with the joint-1 motor (--motor, aux16n-flex4) is modelled for CASE 2 only, not CASE {}: with CASE 1's spring (K = 1e11) motor and link move as one rigid body, the four-state table exists for CASE 2 only (docs/ur5.md §16)",
                self.case
            )));
        }
        let samples = self.samples();
        if samples > MAX_SAMPLES {
            return Err(SimError::Parameter(format!(
                "{samples} control samples ((path duration {} s + hold {} s) / period {} s) exceed the limit of {MAX_SAMPLES}",
                self.path_duration, self.hold, self.control_period
            )));
        }
        Ok(())
    }

    /// Whether the run's plant has the joint-1 motor ([`RunConfig::motor`], or `aux16n-flex4`).
    pub fn has_motor(&self) -> bool {
        self.motor || self.controller == ControllerKind::Aux16NFlex4
    }

    /// Control samples of the run (the first at t = 0 and one per period after it).
    pub fn samples(&self) -> usize {
        // Saturating float-to-int cast: an out-of-range setting gives usize::MAX, not UB.
        ((self.path_duration + self.hold) / self.control_period).round() as usize + 1
    }

    /// The documented defaults: 10 ms control, 1 ms plant substeps, 3 s path, 2 s hold.
    pub fn new(controller: ControllerKind, case: u8) -> Self {
        Self {
            controller,
            case,
            control_period: 0.01,
            plant_step: 1e-3,
            path_duration: 3.0,
            hold: 2.0,
            joint1_law: true,
            pinned_specs: true,
            torsion_offset: 0.0,
            coupling_disturbance: 0.0,
            motor: false,
        }
    }
}

/// One recorded sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// Tool position (world) [m].
    pub p: [f64; 3],
    /// Desired tool position (world) [m].
    pub p_d: [f64; 3],
    /// ‖p − p_d‖ [m].
    pub position_error: f64,
    /// |q̇1 − q̇1,d| [rad/s].
    pub violation: f64,
    /// q1 − q1,d [rad].
    pub deflection: f64,
    /// q1,ref − q1,d [rad].
    pub spring_offset: f64,
    /// Spring torsion q1,ref − q1 [rad].
    pub torsion: f64,
    /// Joint positions q [rad].
    pub q: Vec<f64>,
    /// Joint velocities q̇ [rad/s].
    pub qd: Vec<f64>,
    /// Slow state of every task-space axis i, z1 = (X̃_i, (Cu − V_b)_i)/scale_i (aux16/aux16n;
    /// NaN for aux02).
    pub z1: [[f64; 2]; 6],
    /// Slow-table inputs a_i (normalised; NaN for aux02).
    pub slow_input: [f64; 6],
    /// Fast-table input r in force (normalised, held between fast samples; NaN for aux02).
    pub fast_input: f64,
    /// Joint-1 spring reference q1,ref [rad].
    pub spring_ref: f64,
    /// Weight of the slow correction in η (1 for aux16/aux16n, w of law (16) for aux16w,
    /// NaN for aux02).
    pub slow_weight: f64,
    /// Commanded joint torques τ (entry 0 is ignored by the spring joint) [N·m].
    pub tau: Vec<f64>,
    /// Path phase of θ (Σ_j θ_j j/5).
    pub phase: f64,
    /// θ of the sample (scheduler of `lpv`, computed for every controller).
    pub theta: [f64; crate::control::lpv::N_VERTICES],
    /// DCSV coordinates (ρ1, ρ2, ρ3), `dcsv` module.
    pub rho: [f64; 3],
    /// Fast state z2 = (q1 − q1,d, q̇1 − q̇1,d)/δ_s (normalised as the fast table).
    pub z2: [f64; 2],
    /// Motor plant only: (q_m, q̇_m, τ_m) at the sample (τ_m of the last substep before it)
    /// [rad, rad/s, N·m].
    pub motor: Option<[f64; 3]>,
}

/// Summary of a run (the `summary.json` object).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Controller label.
    pub controller: String,
    /// Spring case.
    pub case: u8,
    /// Initial joint-1 torsion of the run [rad] ([`RunConfig::torsion_offset`]; written to
    /// `summary.json` only when it is not 0, so the default run's file is unchanged).
    #[serde(skip_serializing_if = "is_zero")]
    pub torsion_offset: f64,
    /// Extra coupling disturbance of the run [N·m] ([`RunConfig::coupling_disturbance`];
    /// written only when it is not 0).
    #[serde(skip_serializing_if = "is_zero")]
    pub coupling_disturbance: f64,
    /// RMS of ‖p − p_d‖ over all samples [m].
    pub rms_position_error: f64,
    /// ‖p − p_d‖ at the end [m].
    pub final_position_error: f64,
    /// Largest ‖p − p_d‖ [m].
    pub max_position_error: f64,
    /// Largest |q̇1 − q̇1,d| [rad/s].
    pub max_violation: f64,
    /// RMS of |q̇1 − q̇1,d| [rad/s].
    pub rms_violation: f64,
    /// Largest |q1 − q1,d| [rad].
    pub max_deflection: f64,
    /// Largest spring torsion |q1,ref − q1| [rad].
    pub max_torsion: f64,
    /// Largest torsion rate |Δ(q1,ref − q1)| / T_s between consecutive samples [rad/s].
    pub max_torsion_rate: f64,
    /// Samples where a slow-table input was at its bound (counted per axis).
    pub slow_saturations: usize,
    /// Fast-table evaluations with the input at its bound.
    pub fast_saturations: usize,
    /// Slow-table evaluation statuses (empty for aux02).
    pub slow_table: EvalCounts,
    /// Fast-table evaluation statuses (empty for aux02).
    pub fast_table: EvalCounts,
    /// Control samples.
    pub samples: usize,
    /// Control period [s].
    pub control_period: f64,
    /// DCSV membership of the moving samples (set by `compare` and `run`, with the DCSV of
    /// the physical limits, docs/ur5.md §12).
    pub dcsv: Option<crate::control::dcsv::Membership>,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
    /// The motor plant's figures (runs with the joint-1 motor only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor: Option<MotorSummary>,
    /// Time of the runtime's table evaluations (explicit controllers only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_timing: Option<crate::control::aux16::EvalTiming>,
}

/// The joint-1 motor of a run on the motor plant ([`Summary::motor`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MotorSummary {
    /// Reflected inertia J_m [kg·m²].
    pub inertia: f64,
    /// Servo gains (K_p [N·m/rad], K_d [N·m·s/rad]); used by the two-state controllers only.
    pub servo_gains: [f64; 2],
    /// `"servo"` (the spring reference is the servo's reference) or `"torque"` (the fast law
    /// commands τ_m).
    pub command: String,
    /// Largest |τ_m| over every substep [N·m].
    pub max_torque: f64,
    /// RMS of τ_m over the samples [N·m].
    pub rms_torque: f64,
    /// Plant substeps with τ_m at the torque limit.
    pub saturated_substeps: usize,
    /// Largest |q_m − q1| [rad] (the spring torsion of the motor plant).
    pub max_torsion: f64,
}

/// `true` for ±0 (serde's skip test of [`Summary::torsion_offset`]).
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Stored tables of an explicit controller: (slow, fast) bytes.
pub struct TableBytes {
    /// Slow (task-space) table.
    pub slow: Vec<u8>,
    /// Fast (joint-1) table of the run's case.
    pub fast: Vec<u8>,
    /// Where they came from (for error messages).
    pub paths: [String; 2],
}

/// `DIR/ur5_<label>_slow<suffix>.bin` and `DIR/ur5_<label>_fast_case<c><suffix>.bin`
/// (`aux16n-flex4`: `DIR/ur5_aux16n_slow.bin` and the four-state `DIR/ur5_flex4_case<c>.bin`).
pub fn table_paths(
    dir: &std::path::Path,
    kind: ControllerKind,
    case: u8,
) -> [std::path::PathBuf; 2] {
    if kind == ControllerKind::Aux16NFlex4 {
        return [
            dir.join(format!("ur5_{}_slow.bin", kind.table_label())),
            dir.join(format!(
                "ur5_{}_case{case}.bin",
                crate::control::lpv::flex4::FLEX4_VARIANT.label
            )),
        ];
    }
    [
        dir.join(format!(
            "ur5_{}_slow{}.bin",
            kind.table_label(),
            kind.table_suffix()
        )),
        dir.join(format!(
            "ur5_{}_fast_case{case}{}.bin",
            kind.table_label(),
            kind.table_suffix()
        )),
    ]
}

impl TableBytes {
    /// Reads the two tables of [`table_paths`].
    pub fn load(dir: &std::path::Path, kind: ControllerKind, case: u8) -> Result<Self, SimError> {
        // An unknown case is a bad argument, not a missing file.
        spring_case(case)?;
        if kind == ControllerKind::Aux16NF32 && case != 2 {
            return Err(SimError::Parameter(format!(
                "aux16n-f32 runs on the f32 deployment tables, which exist for CASE 2 only \
                 (tables/ur5_aux16n_slow_f32.bin, ur5_aux16n_fast_case2_f32.bin): use --case 2, \
                 or aux16n for case {case}"
            )));
        }
        if kind == ControllerKind::Aux16NFlex4 && case != 2 {
            return Err(SimError::Parameter(format!(
                "aux16n-flex4 runs on the four-state table tables/ur5_flex4_case2.bin, which exists for CASE 2 only: use --case 2, or aux16n for case {case}"
            )));
        }
        // A regular file of at most MAX_TABLE_BYTES (a FIFO, /dev/zero or a huge file is
        // refused before it is read).
        let read = |p: &std::path::Path| {
            crate::input::read_bounded(p, crate::input::MAX_TABLE_BYTES).map_err(|e| {
                SimError::Input(format!(
                    "cannot read table {}: {e} (build it with `make tables`, or give --tables DIR)",
                    p.display()
                ))
            })
        };
        let [slow, fast] = table_paths(dir, kind, case);
        Ok(Self {
            slow: read(&slow)?,
            fast: read(&fast)?,
            paths: [slow.display().to_string(), fast.display().to_string()],
        })
    }
}

/// Largest fraction of one table's evaluations in a run that may fall back to the
/// least-violated region before `ur5-sim run` / `compare` call the run an error (the stored
/// tables give none along the scenario; a table that does not cover the visited states, or
/// whose regions are corrupt, gives many).
pub const MAX_FALLBACK_FRACTION: f64 = 0.01;

/// `Err` naming the run, the table and the count when a table's fallbacks exceed
/// [`MAX_FALLBACK_FRACTION`] of its evaluations.
pub fn check_fallbacks(summary: &Summary, paths: &[std::path::PathBuf; 2]) -> Result<(), SimError> {
    let tables = [
        ("slow", &summary.slow_table, &paths[0]),
        ("fast", &summary.fast_table, &paths[1]),
    ];
    for (role, counts, path) in tables {
        let total = counts.ok + counts.fallback + counts.error;
        if total > 0 && counts.fallback as f64 > MAX_FALLBACK_FRACTION * total as f64 {
            return Err(SimError::Evaluation(format!(
                "{} CASE {}: {} of {total} {role}-table evaluations ({:.1} %) fell back to the least-violated region, more than the {} % accepted: {} does not cover the states the loop visits or is corrupt (`mpc-compile check` checks it)",
                summary.controller,
                summary.case,
                counts.fallback,
                100.0 * counts.fallback as f64 / total as f64,
                100.0 * MAX_FALLBACK_FRACTION,
                path.display()
            )));
        }
    }
    Ok(())
}

enum Controller<'a> {
    Aux02(Aux02),
    Aux16(Box<Aux16<'a>>),
}

/// Runs the scenario; `tables` is required for aux16 / aux16n.
pub fn run(
    robot: &Robot,
    config: &RunConfig,
    tables: Option<&TableBytes>,
) -> Result<(Vec<Sample>, Summary), SimError> {
    let started = std::time::Instant::now();
    config.validate()?;
    let spring = spring_case(config.case)?;
    let plant = FlexiblePlant::new(robot.clone(), 0, spring, config.plant_step)?
        .with_spring_joint_disturbance(config.coupling_disturbance)?;
    let motor_plant = if config.has_motor() {
        Some(MotorPlant::new(
            plant.clone(),
            Motor::ur5_base(robot, 0)?,
            config.plant_step,
        )?)
    } else {
        None
    };
    let path = JointPath::paper(robot, config.path_duration)?;
    let world = path.world_base();
    let design = LpvDesign {
        path_duration: config.path_duration,
        ..LpvDesign::default()
    };
    let mut controller = match config.controller {
        ControllerKind::Aux02 => {
            Controller::Aux02(Aux02::new(PAPER_GAINS, DEFAULT_DLS_DAMPING, world)?)
        }
        kind => {
            let t = tables.ok_or_else(|| {
                SimError::Parameter(format!("{} needs its stored tables", kind.label()))
            })?;
            let model = LpvModel::derive(robot, spring, &design)?;
            let fast_input_bound =
                crate::control::lpv::fast_preload(robot, &model, spring)?.input_bound;
            // The stored tables' specs are known (pinned): checked unless the design differs.
            let stems = table_paths(std::path::Path::new(""), kind, config.case)
                .map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()));
            let expected = match (
                &stems,
                design == LpvDesign::default() && config.pinned_specs,
            ) {
                ([Some(slow), Some(fast)], true) => {
                    crate::control::spec_hashes::stored_spec_hash(slow)
                        .zip(crate::control::spec_hashes::stored_spec_hash(fast))
                        .map(|(s, f)| [s, f])
                }
                _ => None,
            };
            let four = match &motor_plant {
                Some(mp) if kind == ControllerKind::Aux16NFlex4 => {
                    Some(crate::control::lpv::flex4::Flex4Model::derive(
                        robot,
                        spring,
                        mp.motor(),
                        &design,
                    )?)
                }
                _ => None,
            };
            let built = Aux16::new(
                &t.slow,
                &t.fast,
                expected,
                design.clone(),
                &model,
                four.as_ref(),
                config.control_period,
                world,
                DEFAULT_DLS_DAMPING,
            );
            let aux16 = built.map_err(|e| {
                let e = e.to_string();
                let which = if e.starts_with("fast") {
                    &t.paths[1]
                } else {
                    &t.paths[0]
                };
                SimError::Input(format!(
                    "{which}: {e} (rebuild the UR5 tables with `make tables`; `mpc-compile check TABLE` checks one in depth)"
                ))
            })?;
            let aux16 = if kind == ControllerKind::Aux16NFlex4 {
                aux16
            } else {
                aux16.with_fast_input_bound(fast_input_bound)
            };
            let aux16 = if kind == ControllerKind::Aux16W {
                aux16.with_slow_law(crate::control::aux16::SlowLaw::Weighted(spring))
            } else {
                aux16
            };
            Controller::Aux16(Box::new(aux16))
        }
    };
    let dt = config.control_period;
    let steps = config.samples() - 1;
    // At rest on the path's start, joint 1's link turned back by the offset from the path's
    // spring reference q1,d(0) (offset 0: exactly the path's start).
    let start = path.at(robot, 0.0)?.q;
    let mut state = plant.state_with_torsion(&start, start[0], config.torsion_offset)?;
    // The motor at rest on the path's spring reference q1,d(0) (the link turned back from it
    // by the offset, as without the motor).
    let mut motor_state = MotorState {
        q: start[0],
        qd: 0.0,
    };
    let (mut motor_max, mut motor_saturated, mut last_motor_torque) = (0.0f64, 0usize, 0.0f64);
    let mut motor_command = "servo";
    let mut samples = Vec::with_capacity(steps + 1);
    let (mut slow_sat, mut fast_sat) = (0, 0);
    let scheduler = crate::control::lpv::Scheduler::paper();
    let unit = LpvModel::derive(robot, spring, &design)?.deflection_unit;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let reference = path.at(robot, t)?;
        let x = world.mul(&robot.forward_kinematics(&state.q)?);
        let err: Vec<f64> = (0..3)
            .map(|i| x.trans[i] - reference.x_d.trans[i])
            .collect();
        let mut commanded_torque = None;
        let (tau, spring_ref, phase, z1, slow_input, fast_input, slow_weight) =
            match &mut controller {
                Controller::Aux02(c) => {
                    let out = c.compute(robot, &state.q, &state.qd, &reference, dt)?;
                    (
                        out.tau,
                        reference.q[0],
                        f64::NAN,
                        [[f64::NAN; 2]; 6],
                        [f64::NAN; 6],
                        f64::NAN,
                        f64::NAN,
                    )
                }
                Controller::Aux16(c) => {
                    let motor = motor_plant.as_ref().map(|_| &motor_state);
                    let out =
                        c.compute_with_motor(robot, &state.q, &state.qd, motor, &reference)?;
                    commanded_torque = out.motor_torque;
                    slow_sat += out.slow_saturated;
                    fast_sat += usize::from(out.fast_saturated);
                    let phase = out
                        .theta
                        .iter()
                        .enumerate()
                        .map(|(j, th)| th * j as f64 / 5.0)
                        .sum();
                    let spring_ref = if config.joint1_law {
                        out.spring_ref
                    } else {
                        reference.q[0]
                    };
                    let fast_input = if config.joint1_law {
                        out.fast_input
                    } else {
                        0.0
                    };
                    (
                        out.tau,
                        spring_ref,
                        phase,
                        out.z1,
                        out.slow_input,
                        fast_input,
                        out.slow_weight,
                    )
                }
            };
        let jac = robot.body_jacobian(&state.q)?;
        let lever = (0..3).map(|i| jac.get(i, 0).powi(2)).sum::<f64>().sqrt();
        let twist = jac.mul_vec(&state.qd);
        // On the motor plant the spring's motor side is the motor's position, whatever was
        // commanded (the servo's reference, or a torque).
        let spring_side = if motor_plant.is_some() {
            motor_state.q
        } else {
            spring_ref
        };
        let torque_preload = plant.spring_torque(&state, spring_side);
        let rho = crate::control::dcsv::rho(
            torque_preload / lever,
            torque_preload,
            twist.iter().map(|v| v * v).sum::<f64>().sqrt(),
        );
        samples.push(Sample {
            theta: scheduler.theta(&state.q),
            rho,
            z2: [
                (state.q[0] - reference.q[0]) / unit,
                (state.qd[0] - reference.qd[0]) / unit,
            ],
            t,
            p: x.trans,
            p_d: reference.x_d.trans,
            position_error: err.iter().map(|e| e * e).sum::<f64>().sqrt(),
            violation: (state.qd[0] - reference.qd[0]).abs(),
            deflection: state.q[0] - reference.q[0],
            spring_offset: spring_side - reference.q[0],
            torsion: spring_side - state.q[0],
            q: state.q.clone(),
            qd: state.qd.clone(),
            z1,
            slow_input,
            fast_input,
            spring_ref: spring_side,
            slow_weight,
            tau: tau.clone(),
            phase,
            motor: motor_plant
                .as_ref()
                .map(|_| [motor_state.q, motor_state.qd, last_motor_torque]),
        });
        if k == steps {
            break;
        }
        match &motor_plant {
            None => plant.advance(&mut state, &PlantInput { tau, spring_ref }, dt)?,
            Some(mp) => {
                let command = match commanded_torque {
                    Some(t) => {
                        motor_command = "torque";
                        MotorCommand::Torque(t)
                    }
                    None => MotorCommand::Position(spring_ref),
                };
                let step = mp.advance(&mut state, &mut motor_state, &tau, command, dt)?;
                motor_max = motor_max.max(step.max_torque);
                motor_saturated += step.saturated_substeps;
                last_motor_torque = step.last_torque;
            }
        }
        if state.q.iter().chain(&state.qd).any(|v| !v.is_finite()) {
            return Err(SimError::Parameter(format!(
                "{} CASE {} diverged at t = {t} s",
                config.controller.label(),
                config.case
            )));
        }
    }
    let (slow_table, fast_table, eval_timing) = match &controller {
        Controller::Aux02(_) => (EvalCounts::default(), EvalCounts::default(), None),
        Controller::Aux16(c) => (c.slow_counts, c.fast_counts, Some(c.timing)),
    };
    let m = samples.len() as f64;
    let rms =
        |f: &dyn Fn(&Sample) -> f64| (samples.iter().map(|s| f(s).powi(2)).sum::<f64>() / m).sqrt();
    let max = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(f).fold(0.0, f64::max);
    let summary = Summary {
        controller: config.controller.label().to_string(),
        case: config.case,
        torsion_offset: config.torsion_offset,
        coupling_disturbance: config.coupling_disturbance,
        rms_position_error: rms(&|s| s.position_error),
        final_position_error: samples.last().map_or(f64::NAN, |s| s.position_error),
        max_position_error: max(&|s| s.position_error),
        max_violation: max(&|s| s.violation),
        rms_violation: rms(&|s| s.violation),
        max_deflection: max(&|s| s.deflection.abs()),
        max_torsion: max(&|s| s.torsion.abs()),
        max_torsion_rate: samples
            .windows(2)
            .map(|w| (w[1].torsion - w[0].torsion).abs() / dt)
            .fold(0.0, f64::max),
        slow_saturations: slow_sat,
        fast_saturations: fast_sat,
        slow_table,
        fast_table,
        samples: samples.len(),
        control_period: dt,
        dcsv: None,
        seconds: started.elapsed().as_secs_f64(),
        motor: motor_plant.as_ref().map(|mp| {
            let m = mp.motor();
            MotorSummary {
                inertia: m.inertia,
                servo_gains: [m.kp, m.kd],
                command: motor_command.to_string(),
                max_torque: motor_max,
                rms_torque: rms(&|s| s.motor.map_or(0.0, |x| x[2])),
                saturated_substeps: motor_saturated,
                max_torsion: max(&|s| s.torsion.abs()),
            }
        }),
        eval_timing,
    };
    Ok((samples, summary))
}

/// The time series as CSV (header + one line per sample): time, tool and desired position,
/// the metrics, phase, θ (six), the fast state z2, the slow state z1 of every task-space axis,
/// the DCSV coordinates ρ, the inputs (slow a_i, fast r, spring reference q1,ref, weight of the
/// slow correction), and q, q̇,
/// τ (one column per joint). docs/ur5.md §11 lists the columns.
pub fn timeseries_csv(samples: &[Sample]) -> String {
    let n = samples.first().map_or(0, |s| s.q.len());
    let mut s = String::from(
        "t,x,y,z,x_d,y_d,z_d,position_error,violation,deflection,spring_offset,torsion,phase",
    );
    for j in 0..crate::control::lpv::N_VERTICES {
        let _ = write!(s, ",theta{j}");
    }
    s.push_str(",z2_0,z2_1");
    for i in 1..=6 {
        let _ = write!(s, ",z1_{i}_0,z1_{i}_1");
    }
    s.push_str(",rho1,rho2,rho3");
    for i in 1..=6 {
        let _ = write!(s, ",u_slow{i}");
    }
    s.push_str(",u_fast,q1_ref,w_slow");
    for name in ["q", "qd", "tau"] {
        for j in 1..=n {
            let _ = write!(s, ",{name}{j}");
        }
    }
    let motor = samples.first().is_some_and(|s| s.motor.is_some());
    if motor {
        s.push_str(",q_m,qd_m,tau_m");
    }
    s.push('\n');
    for v in samples {
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            v.t,
            v.p[0],
            v.p[1],
            v.p[2],
            v.p_d[0],
            v.p_d[1],
            v.p_d[2],
            v.position_error,
            v.violation,
            v.deflection,
            v.spring_offset,
            v.torsion,
            v.phase
        );
        for x in v
            .theta
            .iter()
            .chain(&v.z2)
            .chain(v.z1.iter().flatten())
            .chain(&v.rho)
            .chain(&v.slow_input)
            .chain([&v.fast_input, &v.spring_ref, &v.slow_weight])
            .chain(&v.q)
            .chain(&v.qd)
            .chain(&v.tau)
        {
            let _ = write!(s, ",{x}");
        }
        if motor {
            for x in v.motor.unwrap_or([f64::NAN; 3]) {
                let _ = write!(s, ",{x}");
            }
        }
        s.push('\n');
    }
    s
}
