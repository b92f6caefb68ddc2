//! `ur5-sim sweep`: the CASE 2 fast table over horizons N ∈ {2, 3} × Pólya degrees
//! Np ∈ {0, 1, 2, 5} (docs/ur5.md §13).
//!
//! For every (N, Np) the fast spec of `lpv::fast_spec` (d = 1, the five edges as scheduling
//! pieces) is written, compiled by running the `mpc-compile` binary (ur5-sim depends on the
//! runtime only, like an embedded user; the compiler is a tool it calls), and the table is
//! used in the aux16 closed loop of CASE 2 with the stored slow table of the same horizon
//! (`ur5_aux16_slow.bin` for N = 2, `ur5_aux16n_slow.bin` for N = 3; the slow rows are linear
//! in θ, so the slow table does not depend on Np). Recorded per point: compile seconds,
//! regions, bytes, the fast table's value at a few (z, θ), RMS tracking error, max torsion,
//! max |q̇1 − q̇1,d|.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use mpc_runtime::Table;

use crate::control::lpv::{fast_spec, LpvDesign, Variant};
use crate::error::SimError;
use crate::model::robot::Robot;
use crate::study::figures::{palette, write_figure_grid, Curve, Panel, Stroke};
use crate::study::run::{run, ControllerKind, RunConfig, TableBytes};

/// The grid, in order: (N, Np) with a label per point (spec and table file stems).
pub const GRID: [Variant; 8] = [
    Variant {
        label: "n2_np0",
        horizon: 2,
        polya_degree: 0,
    },
    Variant {
        label: "n2_np1",
        horizon: 2,
        polya_degree: 1,
    },
    Variant {
        label: "n2_np2",
        horizon: 2,
        polya_degree: 2,
    },
    Variant {
        label: "n2_np5",
        horizon: 2,
        polya_degree: 5,
    },
    Variant {
        label: "n3_np0",
        horizon: 3,
        polya_degree: 0,
    },
    Variant {
        label: "n3_np1",
        horizon: 3,
        polya_degree: 1,
    },
    Variant {
        label: "n3_np2",
        horizon: 3,
        polya_degree: 2,
    },
    Variant {
        label: "n3_np5",
        horizon: 3,
        polya_degree: 5,
    },
];

/// Normalised fast states z2 = (δ, δ̇)/δ_s at which the value is reported (all θ at the middle
/// of edge [2, 3] and at vertex 0).
pub const VALUE_STATES: [[f64; 2]; 3] = [[0.5, 0.0], [0.0, 5.0], [1.0, -5.0]];

/// θ at which the value is reported: the middle of edge [2, 3], and vertex 0.
pub const VALUE_THETAS: [[f64; 6]; 2] = [
    [0.0, 0.0, 0.5, 0.5, 0.0, 0.0],
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];

/// θ of the state-grid measure (the middle of edge [4, 5], where m11 and so B(θ) vary most).
pub const GRID_THETA: [f64; 6] = [0.0, 0.0, 0.0, 0.0, 0.5, 0.5];

/// Points per axis of the state grid over the fast state box |z2| ≤ (4, 40).
pub const GRID_POINTS: usize = 41;

/// Fraction of the state grid (at `GRID_THETA`) where the table has a law, and the mean value
/// over those points: the feasible set grows and the value falls when the relaxation is less
/// conservative.
pub fn grid_measure(table: &Table<'_>) -> (f64, f64) {
    let (mut feasible, mut sum) = (0usize, 0.0);
    let m = GRID_POINTS - 1;
    for i in 0..=m {
        for j in 0..=m {
            let z = [
                -4.0 + 8.0 * i as f64 / m as f64,
                -40.0 + 80.0 * j as f64 / m as f64,
            ];
            if let Some(v) = table_value(table, &z, &GRID_THETA) {
                feasible += 1;
                sum += v;
            }
        }
    }
    let total = (GRID_POINTS * GRID_POINTS) as f64;
    let mean = if feasible == 0 {
        f64::NAN
    } else {
        sum / feasible as f64
    };
    (feasible as f64 / total, mean)
}

/// One grid point.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SweepPoint {
    /// Horizon N.
    pub horizon: usize,
    /// Pólya degree Np.
    pub polya_degree: u32,
    /// Wall-clock seconds of `mpc-compile build` (without the certificate).
    pub compile_seconds: f64,
    /// Regions over all pieces.
    pub regions: usize,
    /// Table size [bytes].
    pub bytes: usize,
    /// The table's value at `VALUE_STATES` × `VALUE_THETAS` (state-major); `None` where
    /// the state is outside the table's feasible set or the table stores no values.
    pub values: Vec<Option<f64>>,
    /// Fraction of the state grid with a law (`grid_measure`).
    pub grid_feasible: f64,
    /// Mean value over the feasible grid points (`grid_measure`).
    pub grid_mean_value: f64,
    /// RMS ‖p − p_d‖ of the CASE 2 run [m].
    pub rms_position_error: f64,
    /// Largest |q1,ref − q1| [rad].
    pub max_torsion: f64,
    /// Largest |q̇1 − q̇1,d| [rad/s].
    pub max_violation: f64,
    /// Fast-table evaluations that fell back to the least-violated region.
    pub fast_fallbacks: usize,
}

/// The value V(z, θ) = a'ẑ + b of the region the table's law uses at (z, θ).
pub fn table_value(table: &Table<'_>, z: &[f64], theta: &[f64]) -> Option<f64> {
    let mut u = vec![0.0; table.dims().nu];
    let e = table.evaluate(z, theta, &mut u).ok()?;
    let mut zhat = vec![0.0; z.len()];
    table.compute_zhat(z, theta, &mut zhat).ok()?;
    table.partition(e.piece)?.region(e.region)?.value_at(&zhat)
}

fn io(path: &Path, e: std::io::Error) -> SimError {
    SimError::Output(format!("cannot write {}: {e}", path.display()))
}

/// The default compiler: `mpc-compile` next to the running executable (the same cargo
/// target directory), else `mpc-compile` on PATH.
pub fn default_compiler() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("mpc-compile")))
        .filter(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("mpc-compile"))
}

/// Runs the grid; writes DIR/<label>/{fast_case2.toml, fast_case2.bin}, DIR/sweep.json,
/// DIR/sweep.png/.svg; returns the printed table.
pub fn sweep(compiler: &Path, tables: &Path, out: &Path) -> Result<String, SimError> {
    let robot = Robot::ur5()?;
    let design = LpvDesign::default();
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let mut points = Vec::new();
    for variant in GRID {
        let dir = out.join(variant.label);
        std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        let (_, text) = fast_spec(&robot, &design, variant, 2)?;
        let spec = dir.join("fast_case2.toml");
        crate::study::output::write_atomically(&spec, text.as_bytes()).map_err(|e| io(&spec, e))?;
        let bin = dir.join("fast_case2.bin");
        let started = Instant::now();
        let status = std::process::Command::new(compiler)
            .arg("build")
            .arg(&spec)
            .arg("-o")
            .arg(&bin)
            .output()
            .map_err(|e| {
                SimError::Input(format!(
                    "cannot run {}: {e} (build it with `cargo build --release -p mpc-compile`, or give --compiler PATH)",
                    compiler.display()
                ))
            })?;
        let compile_seconds = started.elapsed().as_secs_f64();
        if !status.status.success() {
            return Err(SimError::Evaluation(format!(
                "{} build {} failed: {}",
                compiler.display(),
                spec.display(),
                String::from_utf8_lossy(&status.stderr).trim()
            )));
        }
        let fast = crate::input::read_bounded(&bin, crate::input::MAX_TABLE_BYTES)
            .map_err(|e| SimError::Input(format!("cannot read {}: {e}", bin.display())))?;
        let table =
            Table::parse(&fast).map_err(|e| SimError::Input(format!("{}: {e}", bin.display())))?;
        let mut values = Vec::new();
        for z in VALUE_STATES {
            for th in VALUE_THETAS {
                values.push(table_value(&table, &z, &th));
            }
        }
        let (grid_feasible, grid_mean_value) = grid_measure(&table);
        // Regions over all pieces (`Table::region_count` counts the first piece only).
        let (regions, bytes) = (table.dims().regions, fast.len());
        let slow_kind = if variant.horizon == 2 {
            ControllerKind::Aux16
        } else {
            ControllerKind::Aux16N
        };
        let slow = TableBytes::load(tables, slow_kind, 2)?.slow;
        let pair = TableBytes {
            slow,
            fast,
            paths: [tables.display().to_string(), bin.display().to_string()],
        };
        // The swept fast table is not a stored spec's: no pinned hash to check it against.
        let config = RunConfig {
            pinned_specs: false,
            ..RunConfig::new(ControllerKind::Aux16, 2)
        };
        let (_, summary) = run(&robot, &config, Some(&pair))?;
        points.push(SweepPoint {
            horizon: variant.horizon,
            polya_degree: variant.polya_degree,
            compile_seconds,
            regions,
            bytes,
            values,
            grid_feasible,
            grid_mean_value,
            rms_position_error: summary.rms_position_error,
            max_torsion: summary.max_torsion,
            max_violation: summary.max_violation,
            fast_fallbacks: summary.fast_table.fallback,
        });
    }
    let json =
        serde_json::to_string_pretty(&points).map_err(|e| SimError::Output(e.to_string()))?;
    let path = out.join("sweep.json");
    crate::study::output::write_atomically(&path, json.as_bytes()).map_err(|e| io(&path, e))?;
    let files = write_figure_grid(&out.join("sweep"), &grid_panels(&points), SWEEP_COLUMNS)?;
    let mut text = sweep_table(&points);
    let _ = writeln!(text, "\nwritten: {}", path.display());
    for f in files {
        let _ = writeln!(text, "written: {}", f.display());
    }
    Ok(text)
}

/// Columns of the sweep figure (six panels: three rows of two, 1280 × 1440 pixels).
pub const SWEEP_COLUMNS: usize = 2;

/// A metric whose values change by less than this fraction of their magnitude along Np (for
/// every N) is "flat in Np": its panel says so and is drawn on a range of ±[`FLAT_VIEW`] of
/// the magnitude (log panels: a factor 1 ± that), so that rounding-level differences are
/// not magnified to fill the panel.
pub const FLAT: f64 = 1e-2;
/// See [`FLAT`].
pub const FLAT_VIEW: f64 = 0.25;

/// Largest relative change along Np over the horizons: max over N of (max − min) / max |v|.
fn spread_in_np(points: &[SweepPoint], f: fn(&SweepPoint) -> f64) -> f64 {
    [2usize, 3]
        .iter()
        .map(|n| {
            let v: Vec<f64> = points
                .iter()
                .filter(|p| p.horizon == *n)
                .map(f)
                .filter(|x| x.is_finite())
                .collect();
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                });
            let mag = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            if v.len() < 2 || mag == 0.0 {
                0.0
            } else {
                (hi - lo) / mag
            }
        })
        .fold(0.0, f64::max)
}

/// Panels of the grid figure: each metric against Np, one curve per N (N = 2 in aux16's
/// colour, N = 3 in aux16n's: the controllers of those horizons); a metric flat in Np
/// ([`FLAT`]) says so in its title and keeps a range that shows it flat.
pub fn grid_panels(points: &[SweepPoint]) -> Vec<Panel> {
    type Metric = (&'static str, &'static str, bool, fn(&SweepPoint) -> f64);
    let metrics: [Metric; 6] = [
        // Linear axes: the values span one decade, where a log axis labels one tick.
        ("compile time", "seconds", false, |p| p.compile_seconds),
        ("regions (all pieces)", "regions", false, |p| {
            p.regions as f64
        }),
        (
            "mean fast value, state grid, mid edge [4,5]",
            "V",
            false,
            |p| p.grid_mean_value,
        ),
        ("CASE 2: RMS |p - p_d|", "m", false, |p| {
            p.rms_position_error
        }),
        ("CASE 2: max torsion |q1,ref - q1|", "rad", false, |p| {
            p.max_torsion
        }),
        ("CASE 2: max |dq1 - dq1,d|", "rad/s", false, |p| {
            p.max_violation
        }),
    ];
    metrics
        .iter()
        .map(|(title, unit, log_y, f)| {
            let spread = spread_in_np(points, *f);
            let values: Vec<f64> = points.iter().map(f).filter(|x| x.is_finite()).collect();
            let (lo, hi) = values
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                });
            let flat = spread < FLAT && lo <= hi;
            let y_range = flat.then(|| {
                let mag = lo.abs().max(hi.abs());
                if *log_y {
                    lo / (1.0 + FLAT_VIEW)..hi * (1.0 + FLAT_VIEW)
                } else {
                    lo - FLAT_VIEW * mag..hi + FLAT_VIEW * mag
                }
            });
            let title = if flat {
                format!("{title}: flat in Np ({:.2} %)", 100.0 * spread)
            } else {
                (*title).to_string()
            };
            Panel {
                title,
                x_label: "Polya degree Np".into(),
                y_label: (*unit).into(),
                log_y: *log_y,
                y_range,
                curves: [(2usize, ControllerKind::Aux16), (3, ControllerKind::Aux16N)]
                    .iter()
                    .map(|(n, kind)| Curve {
                        label: format!("N = {n}"),
                        xy: points
                            .iter()
                            .filter(|p| p.horizon == *n)
                            .map(|p| (f64::from(p.polya_degree), f(p)))
                            .collect(),
                        stroke: Stroke::Solid,
                        colour: Some(palette::controller(*kind)),
                    })
                    .collect(),
                ..Panel::default()
            }
        })
        .collect()
}

/// The printed grid.
pub fn sweep_table(points: &[SweepPoint]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>2} {:>3} {:>9} {:>8} {:>10} {:>22} {:>6} {:>9} {:>10} {:>11} {:>12} {:>4}",
        "N",
        "Np",
        "compile s",
        "regions",
        "bytes",
        "V(z_a, z_b, z_c) [2,3]",
        "feas",
        "mean V",
        "rms [m]",
        "torsion rad",
        "|dq1| rad/s",
        "fb"
    );
    for p in points {
        let v: Vec<String> = p
            .values
            .iter()
            .step_by(VALUE_THETAS.len())
            .map(|v| v.map_or("-".into(), |x| format!("{x:.4}")))
            .collect();
        let _ = writeln!(
            s,
            "{:>2} {:>3} {:>9.2} {:>8} {:>10} {:>22} {:>6.3} {:>9.5} {:>10.3e} {:>11.3e} {:>12.3e} {:>4}",
            p.horizon,
            p.polya_degree,
            p.compile_seconds,
            p.regions,
            p.bytes,
            v.join(" "),
            p.grid_feasible,
            p.grid_mean_value,
            p.rms_position_error,
            p.max_torsion,
            p.max_violation,
            p.fast_fallbacks
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stored(name: &str) -> Vec<u8> {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tables")
            .join(name);
        std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    /// The value of the stored aux16 CASE 2 fast table: defined at the reported states,
    /// non-negative, growing with the state; the grid measure sees a feasible set strictly
    /// inside the state box.
    #[test]
    fn value_and_grid_measure_of_the_stored_fast_table() {
        let bytes = stored("ur5_aux16_fast_case2.bin");
        let t = Table::parse(&bytes).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t.piece_count(), 5);
        for th in VALUE_THETAS {
            let v0 = table_value(&t, &[0.0, 0.0], &th).unwrap_or(f64::NAN);
            // Inside the feasible set (docs/ur5.md §10: the control-invariant terminal set
            // reaches z1 = 1 and beyond along this axis).
            let small = table_value(&t, &[0.05, 0.0], &th).unwrap_or(f64::NAN);
            let large = table_value(&t, &[0.2, 0.0], &th).unwrap_or(f64::NAN);
            assert!(
                v0 >= 0.0 && small > v0 && large > small,
                "{v0} {small} {large}"
            );
        }
        // Outside the state box there is no law.
        assert!(table_value(&t, &[5.0, 0.0], &GRID_THETA).is_none());
        let (feasible, mean) = grid_measure(&t);
        // About a third of the box with the control-invariant terminal set, which is about
        // as much as any recursively feasible controller reaches (C∞ covers 33 % of the box;
        // 64 % with Z_T = Z, which is not recursively feasible; docs/ur5.md §13).
        assert!(feasible > 0.25 && feasible < 0.45, "{feasible}");
        assert!(mean > 0.0 && mean.is_finite(), "{mean}");
    }

    #[test]
    fn a_missing_compiler_is_an_error_naming_it() {
        let out = std::env::temp_dir().join(format!("ur5-sweep-{}", std::process::id()));
        let err = sweep(
            Path::new("/nonexistent/mpc-compile"),
            Path::new("tables"),
            &out,
        )
        .map(|_| ())
        .unwrap_err()
        .to_string();
        assert!(err.contains("/nonexistent/mpc-compile"), "{err}");
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn table_and_panels_list_every_point() {
        let p = |n, np| SweepPoint {
            horizon: n,
            polya_degree: np,
            compile_seconds: 1.0,
            regions: 10,
            bytes: 100,
            values: vec![Some(1.0); VALUE_STATES.len() * VALUE_THETAS.len()],
            grid_feasible: 0.5,
            grid_mean_value: 2.0,
            rms_position_error: 1e-4,
            max_torsion: 1e-2,
            max_violation: 1e-3,
            fast_fallbacks: 0,
        };
        let points = [p(2, 0), p(2, 5), p(3, 0)];
        assert_eq!(sweep_table(&points).lines().count(), 4);
        let panels = grid_panels(&points);
        assert_eq!(panels.len(), 6);
        assert!(panels
            .iter()
            .all(|q| q.curves[0].xy.len() == 2 && q.curves[1].xy.len() == 1));
        // Every metric is the same at every point: each panel says it is flat and keeps a
        // range of ±25 % around it; the curves take aux16's and aux16n's colours.
        for q in &panels {
            assert!(q.title.ends_with("flat in Np (0.00 %)"), "{}", q.title);
            let r = q.y_range.clone().unwrap();
            let v = q.curves[0].xy[0].1;
            assert!(
                r.start < v && r.end > v && (r.end - r.start) > 0.3 * v,
                "{r:?} {v}"
            );
            assert_eq!(
                q.curves[0].colour,
                Some(palette::controller(ControllerKind::Aux16))
            );
            assert_eq!(
                q.curves[1].colour,
                Some(palette::controller(ControllerKind::Aux16N))
            );
        }
        // A metric changing by 10 % along Np is not flat.
        let mut moved = p(2, 5);
        moved.rms_position_error = 1.1e-4;
        let panels = grid_panels(&[p(2, 0), moved, p(3, 0)]);
        let rms = panels.iter().find(|q| q.title.contains("RMS")).unwrap();
        assert!(
            !rms.title.contains("flat") && rms.y_range.is_none(),
            "{}",
            rms.title
        );
    }
}
