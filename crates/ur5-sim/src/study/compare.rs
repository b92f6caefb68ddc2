//! `ur5-sim run` / `ur5-sim compare`: runs, output files, figures 5 and 6, summary table.

use std::fmt::Write as _;
use std::path::Path;

use crate::control::dcsv::{norm1, Dcsv, PChoice, PhysicalLimits};
use crate::control::lpv::{LpvDesign, LpvModel};
use crate::error::SimError;
use crate::model::robot::Robot;
use crate::study::figures::{
    palette, write_figure_grid, Curve, Inset, Marker, Panel, Shape, Stroke,
};
use crate::study::run::{
    check_fallbacks, run, spring_case, table_paths, timeseries_csv, ControllerKind, RunConfig,
    Sample, Summary, TableBytes,
};

/// Samples slower than this tool speed [m/s, rad/s] are "at rest" for the DCSV.
const DCSV_MIN_SPEED: f64 = 1e-3;

/// Candidates of p in Lemma 1: 1 + 2^k, k = −12 … 6 (from p − 1 ≈ 2.4e-4 to p = 65), a log
/// grid because Ω's quadratic form depends on p through (p − 1)/p.
fn p_candidates() -> Vec<f64> {
    (-12..=6).map(|k| 1.0 + 2f64.powi(k)).collect()
}

/// The DCSV of the physical limits (`dcsv::PhysicalLimits::ur5` at the LPV vertex
/// configurations); p is set by [`choose_p`].
fn physical_dcsv() -> Result<(Dcsv, PhysicalLimits), SimError> {
    let robot = Robot::ur5()?;
    let sched = crate::control::lpv::Scheduler::paper();
    let configurations: Vec<Vec<f64>> = (0..crate::control::lpv::N_VERTICES)
        .map(|j| sched.vertex_configuration(j))
        .collect();
    let limits = PhysicalLimits::ur5(&robot, &configurations)?;
    Ok((Dcsv::from_limits(&limits, 2.0), limits))
}

/// ρ and σ_{k−1} of every sample of one run.
type RhoSigma = (Vec<[f64; 3]>, Vec<f64>);

fn rho_sigma(samples: &[Sample], case: u8, period: f64) -> Result<RhoSigma, SimError> {
    Ok((
        samples.iter().map(|s| s.rho).collect(),
        sigmas(samples, case, period)?,
    ))
}

/// p of Lemma 1 by [`Dcsv::search_p`]: the largest mean Ω membership over `runs` among the
/// p for which Ω is convex.
fn choose_p(dcsv: &Dcsv, runs: &[RhoSigma]) -> Result<(Dcsv, Vec<PChoice>), SimError> {
    let score = |d: &Dcsv| {
        runs.iter()
            .map(|(r, s)| d.membership(r, s, DCSV_MIN_SPEED).omega)
            .sum::<f64>()
            / runs.len().max(1) as f64
    };
    let (p, table) = dcsv
        .search_p(&p_candidates(), &score)
        .ok_or_else(|| SimError::Evaluation("DCSV: no candidate p > 1".into()))?;
    Ok((dcsv.with_p(p), table))
}

/// What `compare` writes to dcsv.json: the limits, the constants, the p search.
#[derive(serde::Serialize)]
struct DcsvReport<'a> {
    limits: PhysicalLimits,
    dcsv: Dcsv,
    p_search: &'a [PChoice],
    preload_bound_case1: f64,
    preload_bound_case2: f64,
}

/// σ_{k−1} of Lemma 1 for every sample, from the fast model of the run's case at the fast
/// table's period.
fn sigmas(samples: &[Sample], case: u8, period: f64) -> Result<Vec<f64>, SimError> {
    let robot = Robot::ur5()?;
    let design = LpvDesign::default();
    let spring = spring_case(case)?;
    let model = LpvModel::derive(&robot, spring, &design)?;
    let stride = (design.fast_period / period).round().max(1.0) as usize;
    let l1 = |z: &[f64; 2]| z[0].abs() + z[1].abs();
    Ok((0..samples.len())
        .map(|k| {
            if k < stride {
                return f64::INFINITY;
            }
            let prev = &samples[k - stride];
            let mut a2 = [[0.0; 2]; 2];
            for (th, v) in prev.theta.iter().zip(&model.fast) {
                for (row, vrow) in a2.iter_mut().zip(&v.a) {
                    for (x, vx) in row.iter_mut().zip(vrow) {
                        *x += th * vx;
                    }
                }
            }
            crate::control::dcsv::sigma(norm1(&a2), l1(&samples[k].z2), l1(&prev.z2))
        })
        .collect())
}

fn attach_dcsv(summary: &mut Summary, rho_sigma: &RhoSigma, dcsv: &Dcsv) {
    summary.dcsv = Some(dcsv.membership(&rho_sigma.0, &rho_sigma.1, DCSV_MIN_SPEED));
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    crate::study::output::write_atomically(path, bytes)
        .map_err(|e| SimError::Output(crate::study::output::write_error(path, &e)))
}

fn simulate(
    kind: ControllerKind,
    case: u8,
    tables: &Path,
) -> Result<(Vec<Sample>, Summary), SimError> {
    simulate_with_period(
        kind,
        case,
        RunConfig::new(kind, case).control_period,
        tables,
    )
}

fn simulate_with_period(
    kind: ControllerKind,
    case: u8,
    period: f64,
    tables: &Path,
) -> Result<(Vec<Sample>, Summary), SimError> {
    simulate_config(
        &RunConfig {
            control_period: period,
            ..RunConfig::new(kind, case)
        },
        tables,
    )
}

fn simulate_config(config: &RunConfig, tables: &Path) -> Result<(Vec<Sample>, Summary), SimError> {
    let (kind, case) = (config.controller, config.case);
    let robot = Robot::ur5()?;
    let bytes = match kind {
        ControllerKind::Aux02 => None,
        k => Some(TableBytes::load(tables, k, case)?),
    };
    run(&robot, config, bytes.as_ref())
}

fn write_run(out: &Path, samples: &[Sample], summary: &Summary) -> Result<(), SimError> {
    std::fs::create_dir_all(out).map_err(|e| {
        SimError::Output(format!(
            "cannot create {}: {e} (give --out a writable directory path)",
            out.display()
        ))
    })?;
    write_atomically(
        &out.join("timeseries.csv"),
        timeseries_csv(samples).as_bytes(),
    )?;
    let json =
        serde_json::to_string_pretty(summary).map_err(|e| SimError::Output(e.to_string()))?;
    write_atomically(&out.join("summary.json"), json.as_bytes())
}

/// One run written to `out` (timeseries.csv, summary.json); an error after writing when a
/// table fell back too often ([`check_fallbacks`]).
pub fn run_one(config: &RunConfig, tables: &Path, out: &Path) -> Result<Summary, SimError> {
    let (samples, mut summary) = simulate_config(config, tables)?;
    // One run: p is searched on this run alone (compare searches it over all eight).
    let rs = rho_sigma(&samples, summary.case, summary.control_period)?;
    let (dcsv, _) = choose_p(&physical_dcsv()?.0, std::slice::from_ref(&rs))?;
    attach_dcsv(&mut summary, &rs, &dcsv);
    write_run(out, &samples, &summary)?;
    check_written_run(&summary, tables, config.controller, out)?;
    Ok(summary)
}

/// [`check_fallbacks`] of a run whose files are in `out` (the message says where).
fn check_written_run(
    summary: &Summary,
    tables: &Path,
    kind: ControllerKind,
    out: &Path,
) -> Result<(), SimError> {
    check_fallbacks(summary, &table_paths(tables, kind, summary.case))
        .map_err(|e| SimError::Evaluation(format!("{e}; the run is written to {}", out.display())))
}

/// Legend entry of a controller: its label with N and Np of its tables.
fn controller_label(kind: ControllerKind) -> String {
    match crate::control::lpv::VARIANTS
        .iter()
        .find(|v| v.label == kind.table_label())
    {
        Some(v) => format!("{} (N {}, Np {})", kind.label(), v.horizon, v.polya_degree),
        None => kind.label().to_string(),
    }
}

/// Raises every y below `fraction` × the largest y of the curves to that floor, so that a log
/// axis shows the range that matters (near-zero first samples would stretch it to 1e-30).
fn clip_below(curves: &mut [Curve], fraction: f64) {
    let top = curves
        .iter()
        .flat_map(|c| c.xy.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max);
    let floor = top * fraction;
    for c in curves {
        for p in &mut c.xy {
            p.1 = p.1.max(floor);
        }
    }
}

/// A fixed-width table of the summaries.
pub fn summary_table(rows: &[Summary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<8} {:>4} {:>12} {:>12} {:>12} {:>14} {:>12} {:>12} {:>13} {:>6} {:>6} {:>6} {:>10}",
        "ctrl",
        "case",
        "rms err [m]",
        "final [m]",
        "max err [m]",
        "max |dq1| r/s",
        "max defl rad",
        "max tors rad",
        "tors rate r/s",
        "(12)",
        "(13)",
        "(14)",
        "fallbacks"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<8} {:>4} {:>12.3e} {:>12.3e} {:>12.3e} {:>14.3e} {:>12.3e} {:>12.3e} {:>13.3e} {:>6} {:>6} {:>6} {:>10}",
            r.controller,
            r.case,
            r.rms_position_error,
            r.final_position_error,
            r.max_position_error,
            r.max_violation,
            r.max_deflection,
            r.max_torsion,
            r.max_torsion_rate,
            r.dcsv.map_or("-".to_string(), |d| format!("{:.3}", d.cone)),
            r.dcsv
                .map_or("-".to_string(), |d| format!("{:.3}", d.first_integral)),
            r.dcsv
                .map_or("-".to_string(), |d| format!("{:.3}", d.omega)),
            r.slow_table.fallback + r.fast_table.fallback
        );
    }
    s
}

/// The eight runs (four controllers, two cases), figures and summary in `out`; returns the
/// printed summary.
pub fn compare(tables: &Path, out: &Path) -> Result<String, SimError> {
    std::fs::create_dir_all(out).map_err(|e| {
        SimError::Output(format!(
            "cannot create {}: {e} (give --out a writable directory path)",
            out.display()
        ))
    })?;
    let mut summaries = Vec::new();
    let mut runs = Vec::new();
    let mut rho_sigmas = Vec::new();
    for case in [1u8, 2] {
        for kind in ControllerKind::ALL {
            let (samples, summary) = simulate(kind, case, tables)?;
            rho_sigmas.push(rho_sigma(&samples, case, summary.control_period)?);
            summaries.push(summary);
            runs.push((kind, case, samples));
        }
    }
    let (physical, limits) = physical_dcsv()?;
    let (dcsv, p_search) = choose_p(&physical, &rho_sigmas)?;
    for ((summary, rs), (kind, case, samples)) in summaries.iter_mut().zip(&rho_sigmas).zip(&runs) {
        attach_dcsv(summary, rs, &dcsv);
        let dir = out.join(format!("{}_case{case}", kind.label()));
        write_run(&dir, samples, summary)?;
        check_written_run(summary, tables, *kind, &dir)?;
    }
    let json =
        serde_json::to_string_pretty(&summaries).map_err(|e| SimError::Output(e.to_string()))?;
    write_atomically(&out.join("summary.json"), json.as_bytes())?;
    let robot = Robot::ur5()?;
    let design = LpvDesign::default();
    let bound = |spring| -> Result<f64, SimError> {
        let model = LpvModel::derive(&robot, spring, &design)?;
        Ok(crate::control::lpv::fast_preload(&robot, &model, spring)?.bound)
    };
    let report = DcsvReport {
        limits,
        dcsv,
        p_search: &p_search,
        preload_bound_case1: bound(crate::simulation::plant::CASE_1)?,
        preload_bound_case2: bound(crate::simulation::plant::CASE_2)?,
    };
    let json =
        serde_json::to_string_pretty(&report).map_err(|e| SimError::Output(e.to_string()))?;
    write_atomically(&out.join("dcsv.json"), json.as_bytes())?;

    let mut files = Vec::new();
    let figures = [
        ("fig5", fig5_paths(&runs)?, 3),
        ("fig5_time", fig5_time(&runs)?, 3),
        ("fig5_error", fig5_error(&runs)?, 2),
        ("fig6", fig6(&runs)?, 2),
        ("dcsv", dcsv_figure(&runs, &dcsv), 2),
    ];
    for (stem, panels, columns) in figures {
        files.extend(write_figure_grid(&out.join(stem), &panels, columns)?);
    }
    let mut text = summary_table(&summaries);
    let _ = writeln!(text, "\n{}", dcsv_text(&dcsv, &limits, &p_search));
    let _ = writeln!(text, "written: {}/summary.json", out.display());
    let _ = writeln!(text, "written: {}/dcsv.json", out.display());
    for f in files {
        let _ = writeln!(text, "written: {}", f.display());
    }
    Ok(text)
}

/// The printed DCSV constants and p search.
fn dcsv_text(dcsv: &Dcsv, limits: &PhysicalLimits, p_search: &[PChoice]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "DCSV from physical limits: tau1 {} N m, dq1 {} rad/s, P {:.1} W, resolution {} W, V* {:.4}; gamma = [{}, {}, {}, {}], a = b = {:.4e}, p = {}",
        limits.joint1_torque,
        limits.joint1_speed,
        limits.joint1_power(),
        limits.power_resolution,
        dcsv.v_star,
        dcsv.gamma[0],
        dcsv.gamma[1],
        dcsv.gamma[2],
        dcsv.gamma[3],
        dcsv.a,
        dcsv.p
    );
    let list: Vec<String> = p_search
        .iter()
        .map(|c| {
            format!(
                "{:.6}:{:.3}{}",
                c.p,
                c.score,
                if c.convex { "" } else { "*" }
            )
        })
        .collect();
    let _ = write!(
        s,
        "p search (p:mean (14) membership, * = Omega not convex): {}",
        list.join(" ")
    );
    s
}

/// The recorded runs of `compare`: (controller, case, samples).
type Runs = [(ControllerKind, u8, Vec<Sample>)];

/// "CASE c (K …, C …)" of a spring case.
fn case_tag(case: u8) -> Result<String, SimError> {
    let spring = spring_case(case)?;
    let short = |x: f64| {
        if x.abs() >= 1e4 {
            format!("{x:.0e}")
        } else {
            format!("{x}")
        }
    };
    Ok(format!(
        "CASE {case} (K {}, C {})",
        short(spring.stiffness),
        short(spring.damping)
    ))
}

/// One curve per controller of `case`: `f` of every sample against time.
fn per_controller(runs: &Runs, case: u8, f: &dyn Fn(&Sample) -> f64) -> Vec<Curve> {
    runs.iter()
        .filter(|r| r.1 == case)
        .map(|(kind, _, s)| Curve {
            label: controller_label(*kind),
            xy: s.iter().map(|v| (v.t, f(v))).collect(),
            stroke: Stroke::Solid,
            colour: Some(palette::controller(*kind)),
        })
        .collect()
}

/// The desired curve of `case` (dashed), drawn first.
fn desired(runs: &Runs, case: u8, f: &dyn Fn(&Sample) -> (f64, f64)) -> Vec<Curve> {
    runs.iter()
        .find(|r| r.1 == case)
        .map(|(_, _, s)| Curve {
            label: "desired".into(),
            xy: s.iter().map(f).collect(),
            stroke: Stroke::Dashed,
            colour: Some(palette::DESIRED),
        })
        .into_iter()
        .collect()
}

/// Seconds at the end of a run whose tool positions set the end-point zoom window.
const ZOOM_TAIL: f64 = 0.5;
/// Smallest half-width of the zoom window [mm].
const ZOOM_MIN_HALF: f64 = 0.2;

/// Fig. 5: the tool path in world x–y, x–z and y–z for each case, in mm relative to the
/// desired end point (the CASE 2 error is mostly along world x, which the desired path does
/// not use), desired dashed, start and end of the desired path marked, and an inset zoomed on
/// the end point: the window holds every controller's position over the last 0.5 s and the
/// end point, padded by 20 % (at least 0.2 mm each side). The axes share their unit
/// ([`Panel::same_unit`]): in CASE 1 the x spread (3e-5 mm) is drawn at the scale of the
/// other axis instead of filling the panel.
fn fig5_paths(runs: &Runs) -> Result<Vec<Panel>, SimError> {
    let mut panels = Vec::new();
    let names = ["x", "y", "z"];
    for case in [1u8, 2] {
        let tag = case_tag(case)?;
        let Some((_, _, first_run)) = runs.iter().find(|r| r.1 == case) else {
            continue;
        };
        let (Some(start), Some(end)) = (first_run.first(), first_run.last()) else {
            continue;
        };
        let (start, end) = (start.p_d, end.p_d);
        for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let mm = |p: &[f64; 3]| ((p[a] - end[a]) * 1e3, (p[b] - end[b]) * 1e3);
            let mut curves = desired(runs, case, &|v| mm(&v.p_d));
            let mut zoom = vec![(0.0, 0.0)];
            for (kind, _, s) in runs.iter().filter(|r| r.1 == case) {
                let t_end = s.last().map_or(0.0, |v| v.t);
                zoom.extend(
                    s.iter()
                        .filter(|v| v.t >= t_end - ZOOM_TAIL)
                        .map(|v| mm(&v.p)),
                );
                curves.push(Curve {
                    label: controller_label(*kind),
                    xy: s.iter().map(|v| mm(&v.p)).collect(),
                    stroke: Stroke::Solid,
                    colour: Some(palette::controller(*kind)),
                });
            }
            let window = |coord: &dyn Fn(&(f64, f64)) -> f64| {
                let (lo, hi) = zoom
                    .iter()
                    .map(coord)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    });
                let pad = (0.2 * (hi - lo)).max(ZOOM_MIN_HALF - 0.5 * (hi - lo));
                (lo - pad)..(hi + pad)
            };
            panels.push(Panel {
                title: format!("{tag}: tool world {}-{}", names[a], names[b]),
                x_label: format!("{} - {}_end [mm]", names[a], names[a]),
                y_label: format!("{} - {}_end [mm]", names[b], names[b]),
                curves,
                markers: vec![
                    Marker {
                        label: "start".into(),
                        at: mm(&start),
                        shape: Shape::Circle,
                    },
                    Marker {
                        label: "end".into(),
                        at: (0.0, 0.0),
                        shape: Shape::Square,
                    },
                ],
                inset: Some(Inset {
                    x: window(&|p| p.0),
                    y: window(&|p| p.1),
                }),
                // Both axes in mm: an axis whose spread is invisible at the other's scale is
                // drawn at that scale, a stretched one says by how much.
                same_unit: true,
                ..Panel::default()
            });
        }
    }
    Ok(panels)
}

/// Tool position along world x, y and z against time, in mm relative to the desired end
/// point (so that a 40 nm excursion reads as such), desired dashed.
fn fig5_time(runs: &Runs) -> Result<Vec<Panel>, SimError> {
    let mut panels = Vec::new();
    for case in [1u8, 2] {
        let tag = case_tag(case)?;
        let Some(end) = runs
            .iter()
            .find(|r| r.1 == case)
            .and_then(|r| r.2.last())
            .map(|v| v.p_d)
        else {
            continue;
        };
        for (axis, name) in ["x", "y", "z"].iter().enumerate() {
            let mm = |p: &[f64; 3]| (p[axis] - end[axis]) * 1e3;
            let mut curves = desired(runs, case, &|v| (v.t, mm(&v.p_d)));
            curves.extend(per_controller(runs, case, &|v| mm(&v.p)));
            panels.push(Panel {
                title: format!("{tag}: tool world {name}"),
                x_label: "t [s]".into(),
                y_label: format!("{name} - {name}_end [mm]"),
                curves,
                ..Panel::default()
            });
        }
    }
    Ok(panels)
}

/// ‖p − p_d‖ against time, log scale.
fn fig5_error(runs: &Runs) -> Result<Vec<Panel>, SimError> {
    [1u8, 2]
        .into_iter()
        .map(|case| {
            Ok(Panel {
                title: format!("{}: position error |p - p_d|", case_tag(case)?),
                x_label: "t [s]".into(),
                y_label: "position error [m]".into(),
                log_y: true,
                curves: per_controller(runs, case, &|v| v.position_error),
                ..Panel::default()
            })
        })
        .collect()
}

/// Floor of fig. 6's log axes as a fraction of the panel's largest value.
const FIG6_FLOOR: f64 = 1e-4;

/// Numerical zero of fig. 6, relative to the scale of the arm's motion in the case (the
/// largest speed of any joint for the violation, the largest travel of any joint for the
/// torsion): a billionth of the motion has no effect at the figure's precision (CASE 1's
/// spring, K = 1e11, keeps the violation at 1e-11 … 1e-15 rad/s against joint speeds near
/// 1 rad/s).
const NUMERICAL_ZERO: f64 = 1e-9;

/// One fig. 6 panel: `curves` clipped below at [`FIG6_FLOOR`] of their largest value and at
/// the numerical floor `zero` (a dashed reference line, `zero_label` naming it). A curve
/// entirely below `zero` is labelled numerically zero; when every curve is, a note in the
/// panel says so.
fn fig6_panel(
    title: String,
    y_label: &str,
    mut curves: Vec<Curve>,
    zero: f64,
    zero_label: &str,
) -> Panel {
    let largest = |c: &Curve| {
        c.xy.iter()
            .map(|p| p.1)
            .filter(|y| y.is_finite())
            .fold(0.0, f64::max)
    };
    let top = curves.iter().map(largest).fold(0.0, f64::max);
    let mut panel = Panel {
        title,
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        log_y: true,
        ..Panel::default()
    };
    if top <= zero {
        panel.note = vec![
            format!("every run stays below the dashed floor {zero:.0e}"),
            format!("({zero_label}): numerically zero,"),
            "not dynamics".into(),
        ];
    }
    for c in &mut curves {
        if largest(c) <= zero {
            c.label.push_str(": numerically zero");
        }
    }
    // Values under the floor are drawn at it (unless everything is under it).
    let below = if top > zero { zero / top } else { 0.0 };
    clip_below(&mut curves, FIG6_FLOOR.max(below));
    // The floor line only where it is inside the drawn range.
    if zero >= FIG6_FLOOR * top {
        if let Some((t0, t1)) = curves
            .iter()
            .flat_map(|c| c.xy.iter().map(|p| p.0))
            .fold(None, |acc: Option<(f64, f64)>, t| {
                Some(acc.map_or((t, t), |(a, b)| (a.min(t), b.max(t))))
            })
        {
            curves.push(Curve {
                label: format!("numerical floor {zero:.0e} ({zero_label})"),
                xy: vec![(t0, zero), (t1, zero)],
                stroke: Stroke::Dashed,
                colour: Some(palette::REFERENCE),
            });
        }
    }
    panel.curves = curves;
    panel
}

/// Fig. 6: the kinematic-constraint violation |q̇1 − q̇1,d| (top row) and the spring torsion
/// |q1,ref − q1| (bottom row) against time, log scale, clipped below at [`FIG6_FLOOR`] of the
/// panel's largest value so that near-zero first samples do not stretch the axis, and at the
/// numerical floor [`NUMERICAL_ZERO`] of the case's largest joint speed (violation) or travel
/// (torsion), drawn as a dashed line when it is in range; a panel whose runs all stay under
/// it (CASE 1) says so in a note.
fn fig6(runs: &Runs) -> Result<Vec<Panel>, SimError> {
    let mut top = Vec::new();
    let mut bottom = Vec::new();
    for case in [1u8, 2] {
        let tag = case_tag(case)?;
        let of_case = || runs.iter().filter(|r| r.1 == case).flat_map(|r| r.2.iter());
        let speed = of_case()
            .flat_map(|v| v.qd.iter().map(|x| x.abs()))
            .fold(0.0, f64::max);
        let start = runs
            .iter()
            .find(|r| r.1 == case)
            .and_then(|r| r.2.first())
            .map(|v| v.q.clone())
            .unwrap_or_default();
        let travel = of_case()
            .flat_map(|v| v.q.iter().zip(&start).map(|(x, x0)| (x - x0).abs()))
            .fold(0.0, f64::max);
        top.push(fig6_panel(
            format!("{tag}: violation |dq1 - dq1,d|"),
            "violation [rad/s]",
            per_controller(runs, case, &|v| v.violation),
            NUMERICAL_ZERO * speed,
            "1e-9 of the largest joint speed",
        ));
        bottom.push(fig6_panel(
            format!("{tag}: torsion |q1,ref - q1|"),
            "torsion [rad]",
            per_controller(runs, case, &|v| v.torsion.abs()),
            NUMERICAL_ZERO * travel,
            "1e-9 of the largest joint travel",
        ));
    }
    top.extend(bottom);
    Ok(top)
}

/// The DCSV figure, CASE 2, 2 × 2 panels with one curve (or scatter) per controller, over
/// the moving samples only (ρ3 = ‖V_b‖ > `DCSV_MIN_SPEED`; the others are at rest and left
/// out). Top left: ρ3 over the lower plane g11 ρ1 + g12 ρ2 of (12), which needs ≥ 1. Top
/// right: ρ3 over the smaller of the upper plane g21 ρ1 + g22 ρ2 and V*, which needs ≤ 1.
/// Bottom left: (ρ1, ρ2) against the boundary a ρ1² + b ρ2² = V* of (13) (inside is
/// below-left). Bottom right: ρ3 against time with the at-rest threshold. Legends and titles
/// carry the counts ([`Dcsv::in_cone`], [`Dcsv::in_first_integral`]), so the figure states
/// whether (12) and (13) are ever met.
fn dcsv_figure(runs: &Runs, dcsv: &Dcsv) -> Vec<Panel> {
    let [g11, g12, g21, g22] = dcsv.gamma;
    let moving = |v: &Sample| v.rho[2] > DCSV_MIN_SPEED && v.rho.iter().all(|x| x.is_finite());
    let case2: Vec<_> = runs.iter().filter(|r| r.1 == 2).collect();
    let (mut n_all, mut cone_all, mut fi_all) = (0usize, 0usize, 0usize);
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    let mut scatter = Vec::new();
    let mut speed = Vec::new();
    for (kind, _, s) in &case2 {
        let m: Vec<&Sample> = s.iter().filter(|v| moving(v)).collect();
        let cone = m.iter().filter(|v| dcsv.in_cone(&v.rho)).count();
        let fi = m.iter().filter(|v| dcsv.in_first_integral(&v.rho)).count();
        (n_all, cone_all, fi_all) = (n_all + m.len(), cone_all + cone, fi_all + fi);
        let name = controller_label(*kind);
        let colour = Some(palette::controller(*kind));
        let line = |label: String, xy: Vec<(f64, f64)>| Curve {
            label,
            xy,
            stroke: Stroke::Solid,
            colour,
        };
        // Samples at rest break the line (NaN), so the time axis holds moving samples only.
        let over_time = |f: &dyn Fn(&Sample) -> f64| {
            s.iter()
                .map(|v| (v.t, if moving(v) { f(v) } else { f64::NAN }))
                .collect::<Vec<_>>()
        };
        lower.push(line(
            format!("{name}: {cone} of {} in (12)", m.len()),
            over_time(&|v| v.rho[2] / (g11 * v.rho[0] + g12 * v.rho[1])),
        ));
        upper.push(line(
            name.clone(),
            over_time(&|v| v.rho[2] / (g21 * v.rho[0] + g22 * v.rho[1]).min(dcsv.v_star)),
        ));
        scatter.push(Curve {
            label: format!("{name}: {fi} of {} in (13)", m.len()),
            xy: m.iter().map(|v| (v.rho[0], v.rho[1])).collect(),
            stroke: Stroke::Dots,
            colour,
        });
        speed.push(line(name, s.iter().map(|v| (v.t, v.rho[2])).collect()));
    }
    let span = |curves: &[Curve]| {
        curves
            .iter()
            .flat_map(|c| c.xy.iter().map(|p| p.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                (a.min(t), b.max(t))
            })
    };
    let reference = |label: &str, y: f64, curves: &[Curve]| {
        let (t0, t1) = span(curves);
        Curve {
            label: label.into(),
            xy: vec![(t0, y), (t1, y)],
            stroke: Stroke::Dashed,
            colour: Some(palette::REFERENCE),
        }
    };
    // The first sample is at rest (ρ3 = 0 or 1e-17): kept off the log axis's range.
    clip_below(&mut speed, 1e-5);
    lower.push(reference("(12) needs >= 1", 1.0, &lower));
    upper.push(reference("(12) needs <= 1", 1.0, &upper));
    speed.push(reference(
        &format!("at rest below {DCSV_MIN_SPEED:.0e} (left out of the other panels)"),
        DCSV_MIN_SPEED,
        &speed,
    ));
    // The quarter ellipse, its ends kept off the axes (the panel is log–log).
    scatter.push(Curve {
        label: "(13) boundary a rho1^2 + b rho2^2 = V*".into(),
        xy: (1..200)
            .map(|i| {
                let phi = std::f64::consts::FRAC_PI_2 * i as f64 / 200.0;
                (
                    (dcsv.v_star / dcsv.a).sqrt() * phi.cos(),
                    (dcsv.v_star / dcsv.b).sqrt() * phi.sin(),
                )
            })
            .collect(),
        stroke: Stroke::Dashed,
        colour: Some(palette::REFERENCE),
    });
    let verdict = |k: usize, what: &str| {
        if k == 0 {
            format!("{what} never met")
        } else {
            format!("{what} met by {k} of {n_all}")
        }
    };
    let moving_only = format!("moving samples only (rho3 > {DCSV_MIN_SPEED:.0e})");
    vec![
        Panel {
            title: format!(
                "CASE 2, {}: rho3 over the lower plane",
                verdict(cone_all, "(12)")
            ),
            x_label: format!("t [s], {moving_only}"),
            y_label: "rho3 / (g11 rho1 + g12 rho2)".into(),
            log_y: true,
            curves: lower,
            ..Panel::default()
        },
        Panel {
            title: "CASE 2, (12): rho3 over min(upper plane, V*)".into(),
            x_label: format!("t [s], {moving_only}"),
            y_label: "rho3 / min(g21 rho1 + g22 rho2, V*)".into(),
            log_y: true,
            curves: upper,
            ..Panel::default()
        },
        Panel {
            title: format!("CASE 2, {}: (rho1, rho2)", verdict(fi_all, "(13)")),
            x_label: "rho1 = 1/|z2,F| [1/N]".into(),
            y_label: "rho2 = 1/|z2,tau| [1/(N m)]".into(),
            log_x: true,
            log_y: true,
            curves: scatter,
            ..Panel::default()
        },
        Panel {
            title: "CASE 2: tool speed rho3 = |V_b|, every sample".into(),
            x_label: "t [s]".into(),
            y_label: "rho3 [m/s, rad/s]".into(),
            log_y: true,
            curves: speed,
            ..Panel::default()
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic sample at time `t`: the tool moves along y (0.3 m over the run), joint
    /// speeds near 1 rad/s; violation and torsion `small` (CASE 1-like) or 1e-3 (CASE 2-like).
    fn sample(t: f64, small: bool) -> Sample {
        let tiny = if small { 1e-12 } else { 1e-3 };
        Sample {
            t,
            p: [tiny * t, 0.3 * t / 5.0, 0.1],
            p_d: [0.0, 0.3 * t / 5.0, 0.1],
            position_error: tiny * (1.0 + t),
            violation: tiny * (1.0 + t.sin().abs()),
            deflection: tiny,
            spring_offset: tiny,
            torsion: tiny * (1.0 + t),
            q: vec![0.1 * t; 6],
            qd: vec![0.9; 6],
            z1: [[0.0; 2]; 6],
            slow_input: [0.0; 6],
            fast_input: 0.0,
            spring_ref: 0.0,
            slow_weight: 1.0,
            tau: vec![0.0; 6],
            phase: t / 5.0,
            theta: [1.0 / crate::control::lpv::N_VERTICES as f64; crate::control::lpv::N_VERTICES],
            // Moving from the second sample on, far outside the DCSV.
            rho: [10.0, 20.0, if t > 0.0 { 0.1 } else { 0.0 }],
            z2: [0.0; 2],
            motor: None,
        }
    }

    fn runs() -> Vec<(ControllerKind, u8, Vec<Sample>)> {
        let mut out = Vec::new();
        for case in [1u8, 2] {
            for kind in ControllerKind::ALL {
                let s = (0..=50)
                    .map(|k| sample(0.1 * k as f64, case == 1))
                    .collect();
                out.push((kind, case, s));
            }
        }
        out
    }

    /// Every curve of every figure that names a controller is drawn in that controller's
    /// colour, and the desired path in its own.
    #[test]
    fn one_colour_per_controller_in_every_figure() {
        let runs = runs();
        let dcsv = Dcsv::from_limits(
            &PhysicalLimits {
                joint1_torque: 150.0,
                joint1_speed: 3.15,
                power_resolution: 1.0,
                twist_limit: 1.0,
            },
            2.0,
        );
        let figures = [
            ("fig5", fig5_paths(&runs).unwrap()),
            ("fig5_time", fig5_time(&runs).unwrap()),
            ("fig5_error", fig5_error(&runs).unwrap()),
            ("fig6", fig6(&runs).unwrap()),
            ("dcsv", dcsv_figure(&runs, &dcsv)),
        ];
        for (name, panels) in &figures {
            let mut seen = 0;
            for panel in panels {
                for curve in &panel.curves {
                    if curve.label == "desired" {
                        assert_eq!(curve.colour, Some(palette::DESIRED), "{name}");
                        continue;
                    }
                    for kind in ControllerKind::ALL {
                        if curve.label.starts_with(&format!("{} ", kind.label()))
                            || curve.label.starts_with(&format!("{}:", kind.label()))
                            || curve.label == kind.label()
                        {
                            assert_eq!(
                                curve.colour,
                                Some(palette::controller(kind)),
                                "{name}: {}",
                                curve.label
                            );
                            seen += 1;
                        }
                    }
                }
            }
            assert!(
                seen >= ControllerKind::ALL.len(),
                "{name}: {seen} controller curves"
            );
        }
        let colours: Vec<_> = ControllerKind::ALL
            .iter()
            .map(|k| palette::controller(*k))
            .collect();
        for (i, a) in colours.iter().enumerate() {
            assert!(colours[i + 1..].iter().all(|b| b != a), "distinct colours");
            assert_ne!(*a, palette::DESIRED);
            assert_ne!(*a, palette::REFERENCE);
        }
    }

    /// fig6: CASE 1's values (1e-12 against joint speeds of 0.9 rad/s) are under the
    /// numerical floor: a dashed floor line, a note, every controller labelled numerically
    /// zero. CASE 2's are far above it: no note, no floor line in range.
    #[test]
    fn fig6_marks_the_numerical_floor() {
        let panels = fig6(&runs()).unwrap();
        assert_eq!(panels.len(), 4);
        for (i, p) in panels.iter().enumerate() {
            let case1 = i % 2 == 0;
            let floor = p
                .curves
                .iter()
                .find(|c| c.label.starts_with("numerical floor"));
            if case1 {
                assert!(
                    !p.note.is_empty() && p.note[0].contains("below the dashed floor"),
                    "{:?}",
                    p.note
                );
                let f = floor.expect("floor line");
                assert_eq!(f.stroke, Stroke::Dashed);
                // 1e-9 of 0.9 rad/s, or of the largest joint travel 0.5 rad.
                let want = if i < 2 { 0.9e-9 } else { 0.5e-9 };
                assert!((f.xy[0].1 - want).abs() < 1e-15, "{}", f.xy[0].1);
                let zero = p
                    .curves
                    .iter()
                    .filter(|c| c.label.ends_with("numerically zero"));
                assert_eq!(zero.count(), ControllerKind::ALL.len());
            } else {
                assert!(p.note.is_empty() && floor.is_none(), "{}", p.title);
                assert!(p
                    .curves
                    .iter()
                    .all(|c| !c.label.contains("numerically zero")));
            }
        }
    }

    /// dcsv: four panels (2 × 2), the verdicts computed from the samples ("never met" here,
    /// the synthetic ρ lies far outside (12) and (13)), moving samples only on the time axes.
    #[test]
    fn dcsv_figure_states_what_it_shows() {
        let dcsv = Dcsv::from_limits(
            &PhysicalLimits {
                joint1_torque: 150.0,
                joint1_speed: 3.15,
                power_resolution: 1.0,
                twist_limit: 1.0,
            },
            2.0,
        );
        let runs = runs();
        let panels = dcsv_figure(&runs, &dcsv);
        assert_eq!(panels.len(), 4);
        assert!(
            panels[0].title.contains("(12) never met"),
            "{}",
            panels[0].title
        );
        assert!(
            panels[2].title.contains("(13) never met"),
            "{}",
            panels[2].title
        );
        assert!(panels[0].x_label.contains("moving samples only"));
        // 50 of the 51 samples move; the first, at rest, is a gap (NaN) on the time axes.
        assert!(
            panels[0].curves[0].label.ends_with("0 of 50 in (12)"),
            "{}",
            panels[0].curves[0].label
        );
        assert!(panels[0].curves[0].xy[0].1.is_nan());
        assert_eq!(panels[2].curves[0].xy.len(), 50);
        // A sample inside both sets turns the verdict into a count.
        let mut inside = runs.clone();
        let v = &mut inside[4].2[10];
        let (a, b) = ((dcsv.v_star / dcsv.a).sqrt(), (dcsv.v_star / dcsv.b).sqrt());
        v.rho = [0.1 * a, 0.1 * b, 0.0];
        let [g11, g12, g21, g22] = dcsv.gamma;
        let lo = g11 * v.rho[0] + g12 * v.rho[1];
        let hi = (g21 * v.rho[0] + g22 * v.rho[1]).min(dcsv.v_star);
        v.rho[2] = 0.5 * (lo + hi);
        assert!(
            dcsv.in_cone(&v.rho) && dcsv.in_first_integral(&v.rho),
            "{:?}",
            v.rho
        );
        assert!(v.rho[2] > DCSV_MIN_SPEED);
        let panels = dcsv_figure(&inside, &dcsv);
        assert!(
            panels[0].title.contains("(12) met by 1 of 200"),
            "{}",
            panels[0].title
        );
        assert!(
            panels[2].title.contains("(13) met by 1 of 200"),
            "{}",
            panels[2].title
        );
    }
}
