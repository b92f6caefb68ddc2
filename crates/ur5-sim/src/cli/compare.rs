//! `ur5-sim run` / `ur5-sim compare`: runs, output files, figures 5 and 6, summary table.

use std::fmt::Write as _;
use std::path::Path;

use crate::cli::figures::{write_figure, Curve, Panel};
use crate::cli::run::{
    check_fallbacks, run, spring_case, table_paths, timeseries_csv, ControllerKind, RunConfig,
    Sample, Summary, TableBytes,
};
use crate::control::dcsv::{norm1, Dcsv};
use crate::control::lpv::{LpvDesign, LpvModel};
use crate::error::SimError;
use crate::model::robot::Robot;

/// Samples slower than this tool speed [m/s, rad/s] are "at rest" for the DCSV.
const DCSV_MIN_SPEED: f64 = 1e-3;
/// p of Lemma 1.
const DCSV_P: f64 = 2.0;

/// The DCSV calibrated on the aux02 CASE 1 run (the practically rigid arm).
fn reference_dcsv(tables: &Path) -> Result<Dcsv, SimError> {
    let (samples, _) = simulate(ControllerKind::Aux02, 1, tables)?;
    let rho: Vec<[f64; 3]> = samples.iter().map(|s| s.rho).collect();
    Dcsv::calibrate(&rho, DCSV_MIN_SPEED, DCSV_P).ok_or_else(|| {
        SimError::Evaluation("DCSV calibration: the reference run never moves".into())
    })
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

fn attach_dcsv(summary: &mut Summary, samples: &[Sample], dcsv: &Dcsv) -> Result<(), SimError> {
    let rho: Vec<[f64; 3]> = samples.iter().map(|s| s.rho).collect();
    let sig = sigmas(samples, summary.case, summary.control_period)?;
    summary.dcsv = Some(dcsv.membership(&rho, &sig, DCSV_MIN_SPEED));
    Ok(())
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    crate::cli::output::write_atomically(path, bytes)
        .map_err(|e| SimError::Output(crate::cli::output::write_error(path, &e)))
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
    attach_dcsv(&mut summary, &samples, &reference_dcsv(tables)?)?;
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
        .find(|v| v.label == kind.label())
    {
        Some(v) => format!("{} (N {}, Np {})", v.label, v.horizon, v.polya_degree),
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
        "{:<8} {:>4} {:>12} {:>12} {:>12} {:>14} {:>12} {:>12} {:>13} {:>6} {:>6} {:>10}",
        "ctrl",
        "case",
        "rms err [m]",
        "final [m]",
        "max err [m]",
        "max |dq1| r/s",
        "max defl rad",
        "max tors rad",
        "tors rate r/s",
        "DCSV",
        "Omega",
        "fallbacks"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<8} {:>4} {:>12.3e} {:>12.3e} {:>12.3e} {:>14.3e} {:>12.3e} {:>12.3e} {:>13.3e} {:>6} {:>6} {:>10}",
            r.controller,
            r.case,
            r.rms_position_error,
            r.final_position_error,
            r.max_position_error,
            r.max_violation,
            r.max_deflection,
            r.max_torsion,
            r.max_torsion_rate,
            r.dcsv.map_or("-".to_string(), |d| format!("{:.3}", d.dcsv)),
            r.dcsv
                .map_or("-".to_string(), |d| format!("{:.3}", d.omega)),
            r.slow_table.fallback + r.fast_table.fallback
        );
    }
    s
}

/// The six runs, figures and summary in `out`; returns the printed summary.
pub fn compare(tables: &Path, out: &Path) -> Result<String, SimError> {
    std::fs::create_dir_all(out).map_err(|e| {
        SimError::Output(format!(
            "cannot create {}: {e} (give --out a writable directory path)",
            out.display()
        ))
    })?;
    let mut summaries = Vec::new();
    let mut runs = Vec::new();
    let dcsv = reference_dcsv(tables)?;
    for case in [1u8, 2] {
        for kind in ControllerKind::ALL {
            let (samples, mut summary) = simulate(kind, case, tables)?;
            attach_dcsv(&mut summary, &samples, &dcsv)?;
            let dir = out.join(format!("{}_case{case}", kind.label()));
            write_run(&dir, &samples, &summary)?;
            check_written_run(&summary, tables, kind, &dir)?;
            summaries.push(summary);
            runs.push((kind, case, samples));
        }
    }
    let json =
        serde_json::to_string_pretty(&summaries).map_err(|e| SimError::Output(e.to_string()))?;
    write_atomically(&out.join("summary.json"), json.as_bytes())?;

    // Fig. 5: tool position along world x, y and z against time, desired dashed (the CASE 2
    // error is mostly along x, which the path itself does not use).
    let mut fig5 = Vec::new();
    let mut fig5_error = Vec::new();
    let mut fig6 = Vec::new();
    let axes = ["x", "y", "z"];
    for case in [1u8, 2] {
        let spring = spring_case(case)?;
        let short = |x: f64| {
            if x.abs() >= 1e4 {
                format!("{x:.0e}")
            } else {
                format!("{x}")
            }
        };
        let tag = format!(
            "CASE {case} (K {}, C {})",
            short(spring.stiffness),
            short(spring.damping)
        );
        let mut viol_curves = Vec::new();
        let mut err_curves = Vec::new();
        for (axis, name) in axes.iter().enumerate() {
            let mut curves = Vec::new();
            if let Some((_, _, s)) = runs.iter().find(|r| r.1 == case) {
                curves.push(Curve {
                    label: "desired".into(),
                    xy: s.iter().map(|v| (v.t, v.p_d[axis])).collect(),
                    dashed: true,
                });
            }
            for (kind, _, s) in runs.iter().filter(|r| r.1 == case) {
                curves.push(Curve {
                    label: controller_label(*kind),
                    xy: s.iter().map(|v| (v.t, v.p[axis])).collect(),
                    dashed: false,
                });
            }
            fig5.push(Panel {
                title: format!("{tag}: tool world {name}"),
                x_label: "t [s]".into(),
                y_label: format!("{name} [m]"),
                log_y: false,
                curves,
            });
        }
        for (kind, _, s) in runs.iter().filter(|r| r.1 == case) {
            err_curves.push(Curve {
                label: controller_label(*kind),
                xy: s.iter().map(|v| (v.t, v.position_error)).collect(),
                dashed: false,
            });
            viol_curves.push(Curve {
                label: controller_label(*kind),
                xy: s.iter().map(|v| (v.t, v.violation)).collect(),
                dashed: false,
            });
        }
        clip_below(&mut viol_curves, 1e-6);
        fig5_error.push(Panel {
            title: format!("{tag}: |p - p_d|"),
            x_label: "t [s]".into(),
            y_label: "position error [m]".into(),
            log_y: true,
            curves: err_curves,
        });
        fig6.push(Panel {
            title: format!("{tag}: violation |dq1 - dq1,d| (floor 1e-6 of max)"),
            x_label: "t [s]".into(),
            y_label: "violation [rad/s]".into(),
            log_y: true,
            curves: viol_curves,
        });
    }
    // DCSV: per controller (CASE 2), ρ3 = ‖V_b‖ against the two planes of (12) evaluated at
    // the sample's (ρ1, ρ2) and against V*; a moving sample is in (12) when ρ3 lies between
    // the planes and below V*. Samples at rest (ρ3 ≤ DCSV_MIN_SPEED) are left out.
    let mut fig_dcsv = Vec::new();
    let [g11, g12, g21, g22] = dcsv.gamma;
    for (kind, _, s) in runs.iter().filter(|r| r.1 == 2) {
        let moving = |v: &Sample, y: f64| {
            if v.rho[2] > DCSV_MIN_SPEED {
                y
            } else {
                f64::NAN
            }
        };
        let series = |label: &str, dashed: bool, f: &dyn Fn(&Sample) -> f64| Curve {
            label: label.into(),
            xy: s.iter().map(|v| (v.t, moving(v, f(v)))).collect(),
            dashed,
        };
        fig_dcsv.push(Panel {
            title: format!(
                "CASE 2, {}: rho3 against the DCSV (12)",
                controller_label(*kind)
            ),
            x_label: "t [s]".into(),
            y_label: "rho3 = |V_b|, plane values".into(),
            log_y: true,
            curves: vec![
                series("rho3", false, &|v| v.rho[2]),
                series("lower plane g11 rho1 + g12 rho2", true, &|v| {
                    g11 * v.rho[0] + g12 * v.rho[1]
                }),
                series("upper plane g21 rho1 + g22 rho2", true, &|v| {
                    g21 * v.rho[0] + g22 * v.rho[1]
                }),
                series("V*", true, &|_| dcsv.v_star),
            ],
        });
    }
    let mut files = write_figure(&out.join("fig5"), &fig5)?;
    files.extend(write_figure(&out.join("dcsv"), &fig_dcsv)?);
    files.extend(write_figure(&out.join("fig5_error"), &fig5_error)?);
    files.extend(write_figure(&out.join("fig6"), &fig6)?);
    let mut text = summary_table(&summaries);
    let _ = writeln!(text, "\nwritten: {}/summary.json", out.display());
    for f in files {
        let _ = writeln!(text, "written: {}", f.display());
    }
    Ok(text)
}
