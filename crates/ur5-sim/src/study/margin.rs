//! `ur5-sim margin`: the disturbance margin of an explicit controller (docs/ur5.md,
//! "Disturbance margin").
//!
//! The disturbance ([`Disturbance`]) is an initial joint-1 torsion
//! ([`RunConfig::torsion_offset`]: the link of joint 1 starts at rest at q1 = q1,d(0) − offset,
//! so that the spring is wound by `offset` at t = 0) or an extra coupling disturbance
//! ([`RunConfig::coupling_disturbance`]: a constant torque on joint 1's link over the run). A
//! run *passes* when it finishes the scenario (no error, no divergence) with every slow- and
//! fast-table evaluation inside a region (0 fallbacks, 0 evaluation errors). For each sign the
//! largest passing magnitude is bisected on `0 ..= upper` in a fixed number of steps
//! (precision `upper / 2^steps`), then the passing value is checked at evenly spaced points
//! below it, since nothing proves that the set of passing values is an interval.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::control::lpv::{LpvDesign, LpvModel, FAST_STATE_BOUND};
use crate::error::SimError;
use crate::model::robot::Robot;
use crate::study::run::{
    run, spring_case, ControllerKind, RunConfig, TableBytes, COUPLING_DISTURBANCE_RANGE,
    TORSION_OFFSET_RANGE,
};

/// Bisection steps `ur5-sim margin` takes by default (precision upper / 65 536: 12 µrad in CASE 2).
pub const DEFAULT_STEPS: u32 = 16;
/// Points below the bisected value that are checked by default.
pub const DEFAULT_CHECK_POINTS: u32 = 8;
/// Largest number of bisection steps accepted (2^-30 of the bracket is below any physical
/// meaning; each step is one closed-loop run).
pub const MAX_STEPS: u32 = 30;
/// Largest number of check points accepted.
pub const MAX_CHECK_POINTS: u32 = 100;

/// The result of [`bisect`] on magnitudes `0 ..= upper`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Boundary {
    /// Largest magnitude seen to pass (`None` when 0 itself fails).
    pub passing: Option<f64>,
    /// Smallest magnitude seen to fail above `passing` (`None` when `upper` passes).
    pub failing: Option<f64>,
    /// `failing − passing` (0 when one of them is `None`).
    pub precision: f64,
    /// Predicate evaluations made.
    pub evaluations: usize,
}

/// Bisection for the largest `x` in `0 ..= upper` with `pred(x)`: `pred(0)` and
/// `pred(upper)` first (if 0 fails there is no margin, if `upper` passes the margin is at
/// least `upper`), then `steps` halvings of the bracket [passing, failing], so the bracket
/// ends `upper / 2^steps` wide after at most `steps + 2` evaluations. The answer is a
/// boundary (passing and failing values `precision` apart), the largest passing value only if
/// the passing set is an interval from 0.
pub fn bisect<E>(
    mut pred: impl FnMut(f64) -> Result<bool, E>,
    upper: f64,
    steps: u32,
) -> Result<Boundary, E> {
    let mut evaluations = 0;
    let mut eval = |x: f64| {
        evaluations += 1;
        pred(x)
    };
    if !eval(0.0)? {
        return Ok(Boundary {
            passing: None,
            failing: Some(0.0),
            precision: 0.0,
            evaluations,
        });
    }
    if eval(upper)? {
        return Ok(Boundary {
            passing: Some(upper),
            failing: None,
            precision: 0.0,
            evaluations,
        });
    }
    let (mut lo, mut hi) = (0.0, upper);
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        if eval(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Boundary {
        passing: Some(lo),
        failing: Some(hi),
        precision: hi - lo,
        evaluations,
    })
}

/// What `ur5-sim margin` bisects on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Disturbance {
    /// The initial joint-1 torsion [rad] ([`RunConfig::torsion_offset`]).
    Torsion,
    /// The extra coupling disturbance on joint 1 [N·m] ([`RunConfig::coupling_disturbance`]).
    Coupling,
}

impl Disturbance {
    /// Label (`--disturbance`, `margin.json`).
    pub fn label(self) -> &'static str {
        match self {
            Self::Torsion => "torsion",
            Self::Coupling => "coupling",
        }
    }

    /// Unit of its values.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Torsion => "rad",
            Self::Coupling => "N·m",
        }
    }

    /// Parses a label.
    pub fn parse(s: &str) -> Result<Self, SimError> {
        match s {
            "torsion" => Ok(Self::Torsion),
            "coupling" => Ok(Self::Coupling),
            _ => Err(SimError::Usage(format!(
                "--disturbance {s}: the valid values are torsion and coupling"
            ))),
        }
    }

    /// The run's settings with this disturbance at `value`.
    fn apply(self, config: RunConfig, value: f64) -> RunConfig {
        match self {
            Self::Torsion => RunConfig {
                torsion_offset: value,
                ..config
            },
            Self::Coupling => RunConfig {
                coupling_disturbance: value,
                ..config
            },
        }
    }
}

/// Settings of `ur5-sim margin`.
#[derive(Clone, Debug, PartialEq)]
pub struct MarginConfig {
    /// Controller (aux16, aux16n or aux16w: the ones with tables).
    pub controller: ControllerKind,
    /// Spring case (1 or 2).
    pub case: u8,
    /// What is bisected on.
    pub disturbance: Disturbance,
    /// Bisection steps per sign.
    pub steps: u32,
    /// Points checked below each bisected value.
    pub check_points: u32,
}

/// One closed-loop run of the study.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Probe {
    /// Value of the disturbance (torsion [rad] or torque [N·m]).
    pub value: f64,
    /// Finished with 0 fallbacks and 0 evaluation errors.
    pub passes: bool,
    /// The run finished the scenario (no error, no divergence).
    pub finished: bool,
    /// Slow-table fallbacks (over all six axes).
    pub slow_fallbacks: usize,
    /// Fast-table fallbacks.
    pub fast_fallbacks: usize,
    /// Table evaluation errors (slow + fast).
    pub errors: usize,
    /// RMS ‖p − p_d‖ [m] (NaN when not finished).
    pub rms_position_error: f64,
    /// Final ‖p − p_d‖ [m] (NaN when not finished).
    pub final_position_error: f64,
    /// Why the run did not finish (empty when it did).
    pub error: String,
}

/// The margin of one sign of the offset.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SignMargin {
    /// +1 or −1.
    pub sign: f64,
    /// The bisection on magnitudes.
    pub bisection: Boundary,
    /// Magnitudes checked below the bisected passing value (evenly spaced, excluding 0 and
    /// the value itself) and whether each passed.
    pub checks: Vec<(f64, bool)>,
    /// The margin (magnitude, in the disturbance's unit): the bisected passing value when every check passed, else
    /// the largest passing check point below the smallest failing one (or 0).
    pub margin: f64,
    /// `true` when a check point below the bisected value failed (the passing set is not an
    /// interval at this resolution).
    pub not_an_interval: bool,
}

/// `DIR/margin.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MarginReport {
    /// Controller label.
    pub controller: String,
    /// Spring case.
    pub case: u8,
    /// `torsion` or `coupling`.
    pub disturbance: String,
    /// `rad` or `N·m`.
    pub unit: String,
    /// Directory of the tables.
    pub tables: String,
    /// Upper end of the bracket ([`bracket`]).
    pub upper: f64,
    /// Bisection steps per sign.
    pub steps: u32,
    /// Check points per sign.
    pub check_points: u32,
    /// Bisection precision upper / 2^steps.
    pub precision: f64,
    /// Positive then negative values.
    pub signs: Vec<SignMargin>,
    /// Closed-loop runs made (distinct values; 0 is run once for both signs).
    pub runs: usize,
    /// Every run, in the order made.
    pub probes: Vec<Probe>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

fn aux02_refused() -> SimError {
    SimError::Usage(
        "--controller aux02: it runs on no table, so it has no fallbacks to count; use aux16, aux16n or aux16w".into(),
    )
}

/// Upper end of the bisection bracket for a case. Torsion [rad]: the fast table's state bound
/// on abs(q1 − q1,d), 4 δ_s (0.8 rad in CASE 2), clipped to the accepted offsets; an initial
/// offset beyond it puts the first fast state outside the table's state box. Coupling [N·m]:
/// 5 K δ_s (9.025 N·m in CASE 2), clipped to the accepted torques: a constant torque d is held
/// at rest by the spring with q1,ref − q1 = −d/K, and with the fast input at most r_max δ_s
/// (r_max ≤ 1) the deflection abs(q1 − q1,d) then settles at or above (d/K − δ_s), beyond the
/// fast table's state bound 4 δ_s when d > 5 K δ_s.
pub fn bracket(robot: &Robot, case: u8, disturbance: Disturbance) -> Result<f64, SimError> {
    let spring = spring_case(case)?;
    let model = LpvModel::derive(robot, spring, &LpvDesign::default())?;
    Ok(match disturbance {
        Disturbance::Torsion => {
            (FAST_STATE_BOUND[0] * model.deflection_unit).min(TORSION_OFFSET_RANGE.1)
        }
        Disturbance::Coupling => {
            ((FAST_STATE_BOUND[0] + 1.0) * spring.stiffness * model.deflection_unit)
                .min(COUPLING_DISTURBANCE_RANGE.1)
        }
    })
}

/// One closed-loop run at `value` as a [`Probe`]; a run that fails (divergence, a
/// non-finite state) is a probe that did not finish, any other error is returned.
fn probe(
    robot: &Robot,
    config: &MarginConfig,
    tables: &TableBytes,
    value: f64,
) -> Result<Probe, SimError> {
    let run_config = config
        .disturbance
        .apply(RunConfig::new(config.controller, config.case), value);
    match run(robot, &run_config, Some(tables)) {
        Ok((_, s)) => {
            let errors = s.slow_table.error + s.fast_table.error;
            let (slow_fallbacks, fast_fallbacks) = (s.slow_table.fallback, s.fast_table.fallback);
            Ok(Probe {
                value,
                passes: slow_fallbacks + fast_fallbacks + errors == 0,
                finished: true,
                slow_fallbacks,
                fast_fallbacks,
                errors,
                rms_position_error: s.rms_position_error,
                final_position_error: s.final_position_error,
                error: String::new(),
            })
        }
        // The loop left the arm's or the model's domain: the path was not finished.
        Err(
            e @ (SimError::Parameter(_)
            | SimError::ParameterRange(_)
            | SimError::NonFinite { .. }
            | SimError::NotPositiveDefinite
            | SimError::Evaluation(_)),
        ) if value != 0.0 => Ok(Probe {
            value,
            passes: false,
            finished: false,
            slow_fallbacks: 0,
            fast_fallbacks: 0,
            errors: 0,
            rms_position_error: f64::NAN,
            final_position_error: f64::NAN,
            error: e.to_string(),
        }),
        Err(e) => Err(e),
    }
}

/// The margin study: for each sign, [`bisect`] on the magnitude with the closed-loop runs as
/// predicate, then the check points. `tables` is read once.
pub fn margin(
    robot: &Robot,
    config: &MarginConfig,
    tables: &TableBytes,
    tables_dir: &Path,
) -> Result<MarginReport, SimError> {
    let started = std::time::Instant::now();
    if config.controller == ControllerKind::Aux02 {
        return Err(aux02_refused());
    }
    let upper = bracket(robot, config.case, config.disturbance)?;
    // Runs by value (bit pattern): 0 is shared by both signs.
    let mut seen: HashMap<u64, bool> = HashMap::new();
    let mut probes = Vec::new();
    let mut eval = |value: f64| -> Result<bool, SimError> {
        let value = if value == 0.0 { 0.0 } else { value };
        if let Some(&p) = seen.get(&value.to_bits()) {
            return Ok(p);
        }
        let p = probe(robot, config, tables, value)?;
        seen.insert(value.to_bits(), p.passes);
        let passes = p.passes;
        probes.push(p);
        Ok(passes)
    };
    let mut signs = Vec::new();
    for sign in [1.0, -1.0] {
        let bisection = bisect(|x| eval(sign * x), upper, config.steps)?;
        let mut checks = Vec::new();
        let mut margin = bisection.passing.unwrap_or(0.0);
        let mut not_an_interval = false;
        if let Some(passing) = bisection.passing.filter(|&x| x > 0.0) {
            let k = config.check_points;
            for i in 1..=k {
                let x = passing * f64::from(i) / f64::from(k + 1);
                checks.push((x, eval(sign * x)?));
            }
            if let Some(first_fail) = checks.iter().position(|c| !c.1) {
                not_an_interval = true;
                margin = if first_fail == 0 {
                    0.0
                } else {
                    checks[first_fail - 1].0
                };
            }
        }
        signs.push(SignMargin {
            sign,
            bisection,
            checks,
            margin,
            not_an_interval,
        });
    }
    Ok(MarginReport {
        controller: config.controller.label().to_string(),
        case: config.case,
        disturbance: config.disturbance.label().to_string(),
        unit: config.disturbance.unit().to_string(),
        tables: tables_dir.display().to_string(),
        upper,
        steps: config.steps,
        check_points: config.check_points,
        precision: upper / 2f64.powi(config.steps as i32),
        signs,
        runs: probes.len(),
        probes,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// What went wrong in a failing run, in a few words.
fn describe_failure(p: &Probe) -> String {
    if !p.finished {
        format!("not finished: {}", p.error)
    } else {
        format!(
            "fallbacks slow {}, fast {}; errors {}",
            p.slow_fallbacks, p.fast_fallbacks, p.errors
        )
    }
}

/// The printed table of a report.
pub fn margin_table(r: &MarginReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} CASE {}, tables {}: largest {} with 0 fallbacks and the path finished",
        r.controller,
        r.case,
        r.tables,
        if r.disturbance == "torsion" {
            "initial joint-1 torsion"
        } else {
            "extra coupling disturbance on joint 1"
        }
    );
    let _ = writeln!(
        s,
        "bisection on 0 ..= {} {u} in {} steps (precision {:.3e} {u}), {} check points below; {} runs in {:.1} s",
        r.upper,
        r.steps,
        r.precision,
        r.check_points,
        r.runs,
        r.seconds,
        u = r.unit
    );
    let _ = writeln!(
        s,
        "{:<5} {:>14} {:>14} {:>14} {:>8}  the run that fails",
        "sign",
        format!("margin [{}]", r.unit),
        format!("passes [{}]", r.unit),
        format!("fails [{}]", r.unit),
        "checks"
    );
    let show = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.6e}"));
    for m in &r.signs {
        let passed = m.checks.iter().filter(|c| c.1).count();
        let failure = m
            .bisection
            .failing
            .and_then(|x| r.probes.iter().find(|p| p.value == m.sign * x))
            .map_or("-".to_string(), describe_failure);
        let _ = writeln!(
            s,
            "{:<5} {:>14.6e} {:>14} {:>14} {:>8}  {failure}",
            if m.sign > 0.0 { "+" } else { "-" },
            m.margin,
            show(m.bisection.passing),
            show(m.bisection.failing),
            format!("{passed}/{}", m.checks.len())
        );
    }
    if r.signs.iter().any(|m| m.bisection.failing.is_none()) {
        let _ = writeln!(
            s,
            "(fails \"-\": the bracket's end {} {} passes, the margin is at least that)",
            r.upper, r.unit
        );
    }
    s.pop();
    s
}

/// `ur5-sim margin`: loads the tables, runs the study, writes `out/margin.json` and returns
/// the printed table.
pub fn margin_command(
    config: &MarginConfig,
    tables: &Path,
    out: &Path,
) -> Result<String, SimError> {
    if config.controller == ControllerKind::Aux02 {
        return Err(aux02_refused());
    }
    let robot = Robot::ur5()?;
    let bytes = TableBytes::load(tables, config.controller, config.case)?;
    let report = margin(&robot, config, &bytes, tables)?;
    std::fs::create_dir_all(out).map_err(|e| {
        SimError::Output(format!(
            "cannot create {}: {e} (give --out a writable directory path)",
            out.display()
        ))
    })?;
    let path = out.join("margin.json");
    let json =
        serde_json::to_string_pretty(&report).map_err(|e| SimError::Output(e.to_string()))?;
    crate::study::output::write_atomically(&path, json.as_bytes())
        .map_err(|e| SimError::Output(crate::study::output::write_error(&path, &e)))?;
    Ok(margin_table(&report))
}
