//! Closed loop with the stored explicit tables (tables/ur5_*.bin) through mpc-runtime.

use std::path::PathBuf;

use ur5_sim::study::run::{run, ControllerKind, RunConfig, TableBytes};
use ur5_sim::Robot;

fn tables_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tables")
}

#[test]
fn explicit_controllers_track_the_path_with_every_table_evaluation_inside() {
    let robot = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
    for kind in [ControllerKind::Aux16, ControllerKind::Aux16N] {
        for case in [1, 2] {
            let tables =
                TableBytes::load(&tables_dir(), kind, case).unwrap_or_else(|e| panic!("{e}"));
            let config = RunConfig::new(kind, case);
            let (samples, s) =
                run(&robot, &config, Some(&tables)).unwrap_or_else(|e| panic!("{e}"));
            let label = format!("{} CASE {case}", kind.label());
            assert_eq!(samples.len(), 501, "{label}");
            assert_eq!(s.slow_table.error + s.fast_table.error, 0, "{label}: {s:?}");
            assert_eq!(
                s.slow_table.fallback + s.fast_table.fallback,
                0,
                "{label}: {s:?}"
            );
            assert_eq!(s.slow_table.ok, 6 * 501, "{label}");
            assert!(s.final_position_error < 1e-4, "{label}: {s:?}");
            assert!(s.max_position_error < 5e-3, "{label}: {s:?}");
            // θ stays on the simplex along the run.
            for v in &samples {
                assert!(v.theta.iter().all(|t| *t >= 0.0), "{label}");
                assert!((v.theta.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{label}");
            }
            // Deterministic: the same run twice gives the same numbers.
            let (again, _) = run(&robot, &config, Some(&tables)).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(samples, again, "{label}");
        }
    }
}

/// The f32 deployment controller on CASE 2: every evaluation inside, no fallback, and the
/// tracking of the exact aux16n tables within 10 % (measured: +7.7 %, from the (1 %, 1e-3)
/// approximation; docs/ur5.md "Deployment"). CASE 1 has no such tables: a clear refusal.
#[test]
fn aux16n_f32_tracks_case2_on_the_deployment_tables() {
    let robot = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
    let f32_tables = TableBytes::load(&tables_dir(), ControllerKind::Aux16NF32, 2)
        .unwrap_or_else(|e| panic!("{e}"));
    let (_, s) = run(
        &robot,
        &RunConfig::new(ControllerKind::Aux16NF32, 2),
        Some(&f32_tables),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.slow_table.error + s.fast_table.error, 0, "{s:?}");
    assert_eq!(s.slow_table.fallback + s.fast_table.fallback, 0, "{s:?}");
    let exact = TableBytes::load(&tables_dir(), ControllerKind::Aux16N, 2)
        .unwrap_or_else(|e| panic!("{e}"));
    let (_, e) = run(
        &robot,
        &RunConfig::new(ControllerKind::Aux16N, 2),
        Some(&exact),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let ratio = s.rms_position_error / e.rms_position_error;
    assert!(
        (0.9..1.1).contains(&ratio),
        "RMS {ratio} of the exact tables'"
    );
    let refused = TableBytes::load(&tables_dir(), ControllerKind::Aux16NF32, 1)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(refused.contains("CASE 2 only"), "{refused}");
}

#[test]
fn aux02_case2_shows_the_flexibility_and_aux16_reduces_it() {
    let robot = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
    let (_, rigid) = run(&robot, &RunConfig::new(ControllerKind::Aux02, 1), None)
        .unwrap_or_else(|e| panic!("{e}"));
    let (_, soft) = run(&robot, &RunConfig::new(ControllerKind::Aux02, 2), None)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(rigid.max_deflection < 1e-9, "{rigid:?}");
    assert!(soft.max_deflection > 1e-3, "{soft:?}");
    let tables =
        TableBytes::load(&tables_dir(), ControllerKind::Aux16, 2).unwrap_or_else(|e| panic!("{e}"));
    let (_, mpc) = run(
        &robot,
        &RunConfig::new(ControllerKind::Aux16, 2),
        Some(&tables),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        mpc.max_deflection < soft.max_deflection,
        "{mpc:?} vs {soft:?}"
    );
}

#[test]
fn aux16w_keeps_the_pd_and_weights_the_slow_correction_by_the_vertex_preloads() {
    let robot = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
    for case in [1, 2] {
        let tables = TableBytes::load(&tables_dir(), ControllerKind::Aux16W, case)
            .unwrap_or_else(|e| panic!("{e}"));
        let (samples, s) = run(
            &robot,
            &RunConfig::new(ControllerKind::Aux16W, case),
            Some(&tables),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        // One fast evaluation at θ and one at each of the six vertices per fast sample.
        assert_eq!(s.fast_table.ok, 7 * 51, "CASE {case}: {s:?}");
        assert_eq!(s.slow_table.fallback + s.fast_table.fallback, 0, "{s:?}");
        assert!(samples
            .iter()
            .all(|v| v.slow_weight.is_finite() && v.slow_weight >= 0.0));
        let (_, aux02) = run(&robot, &RunConfig::new(ControllerKind::Aux02, case), None)
            .unwrap_or_else(|e| panic!("{e}"));
        if case == 1 {
            // The rigid spring carries no preload: w ≈ 0 and aux16w keeps law (2)'s PD. It is
            // not worse than aux02 by more than 15 %, and it tracks like a PD law, not like the
            // additive aux16 (no PD), which is 60x better. (Not "equal to aux02": the slow
            // table's input reaches its bound, |a| = 400, and 0.0019·a is of the order of the
            // PD term, so aux16w is 22 % better than aux02 with the computed terminal weight.)
            assert!(samples.iter().all(|v| v.slow_weight < 1e-2));
            let ratio = s.rms_position_error / aux02.rms_position_error;
            assert!(ratio < 1.15, "{ratio}");
            let aux16_tables = TableBytes::load(&tables_dir(), ControllerKind::Aux16, case)
                .unwrap_or_else(|e| panic!("{e}"));
            let (_, aux16) = run(
                &robot,
                &RunConfig::new(ControllerKind::Aux16, case),
                Some(&aux16_tables),
            )
            .unwrap_or_else(|e| panic!("{e}"));
            assert!(
                s.rms_position_error > 10.0 * aux16.rms_position_error,
                "{} vs aux16 {}",
                s.rms_position_error,
                aux16.rms_position_error
            );
        } else {
            // The soft spring is loaded: the weight is positive on the path.
            assert!(samples.iter().any(|v| v.slow_weight > 1e-2));
            assert!(s.rms_position_error < aux02.rms_position_error, "{s:?}");
        }
    }
}

#[test]
fn missing_or_corrupt_tables_are_errors() {
    let robot = Robot::ur5().unwrap_or_else(|e| panic!("{e}"));
    let config = RunConfig::new(ControllerKind::Aux16, 1);
    assert!(run(&robot, &config, None).is_err());
    let missing = TableBytes::load(&tables_dir().join("nope"), ControllerKind::Aux16, 1);
    assert!(missing.is_err());
    let mut t =
        TableBytes::load(&tables_dir(), ControllerKind::Aux16, 1).unwrap_or_else(|e| panic!("{e}"));
    let n = t.slow.len();
    t.slow[n / 2] ^= 1;
    let err = run(&robot, &config, Some(&t))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("slow table refused"), "{err}");
    // A valid table of the wrong shape (Besselmann: nθ = 2) is refused.
    let besselmann =
        std::fs::read(tables_dir().join("besselmann_lpv.bin")).unwrap_or_else(|e| panic!("{e}"));
    let t = TableBytes {
        slow: besselmann.clone(),
        fast: besselmann,
        paths: ["besselmann_lpv.bin".into(), "besselmann_lpv.bin".into()],
    };
    let err = run(&robot, &config, Some(&t))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("nθ = 6"), "{err}");
}

#[test]
fn compare_command_writes_the_summary_and_figures() {
    let out = std::env::temp_dir().join(format!("ur5-compare-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_ur5-sim"))
        .args(["compare", "--out"])
        .arg(&out)
        .arg("--tables")
        .arg(tables_dir())
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("aux16n"), "{text}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let runs = summary.as_array().unwrap_or_else(|| panic!("not an array"));
    assert_eq!(runs.len(), 8);
    for r in runs {
        for key in [
            "controller",
            "case",
            "rms_position_error",
            "final_position_error",
            "max_violation",
            "max_torsion",
            "max_torsion_rate",
        ] {
            assert!(r.get(key).is_some(), "{key} missing in {r}");
        }
        // The metrics next to the violation are finite numbers, and CASE 2 winds the spring.
        for key in ["max_violation", "max_torsion", "max_torsion_rate"] {
            let v = r[key].as_f64().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v >= 0.0, "{key} = {v} in {r}");
        }
        if r["case"] == 2 {
            assert!(r["max_torsion"].as_f64().unwrap_or(0.0) > 1e-4, "{r}");
        }
        // Membership of (12), (13), (14) with the physically calibrated DCSV: fractions of the
        // moving samples; the runs' preload stays under the fast specs' preload bound.
        let m = &r["dcsv"];
        assert!(m["samples"].as_u64().unwrap_or(0) > 100, "{r}");
        for key in ["cone", "first_integral", "omega"] {
            let v = m[key].as_f64().unwrap_or(f64::NAN);
            assert!((0.0..=1.0).contains(&v), "{key} = {v} in {r}");
        }
        let preload = m["max_torque_preload"].as_f64().unwrap_or(f64::NAN);
        assert!(preload > 0.0 && preload < 48.0, "{r}");
    }
    // dcsv.json: the limits it was calibrated from, the constants and the p search.
    let dcsv: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("dcsv.json")).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(dcsv["limits"]["joint1_torque"], 150.0, "{dcsv}");
    assert_eq!(dcsv["dcsv"]["gamma"][2], 150.0 * 3.15, "{dcsv}");
    let p = dcsv["dcsv"]["p"].as_f64().unwrap_or(f64::NAN);
    let search = dcsv["p_search"]
        .as_array()
        .unwrap_or_else(|| panic!("{dcsv}"));
    assert!(search.len() > 5, "{dcsv}");
    let chosen = search
        .iter()
        .find(|c| c["p"].as_f64() == Some(p))
        .unwrap_or_else(|| panic!("p = {p} is not a candidate: {dcsv}"));
    // The chosen p has the best score among the convex candidates.
    let best = search
        .iter()
        .filter(|c| c["convex"] == true)
        .filter_map(|c| c["score"].as_f64())
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(chosen["convex"], true, "{dcsv}");
    assert_eq!(chosen["score"].as_f64(), Some(best), "{dcsv}");
    assert!(text.contains("(14)") && text.contains("p search"), "{text}");
    for f in [
        "fig5.png",
        "fig5.svg",
        "fig5_error.png",
        "fig6.png",
        "fig6.svg",
        "fig5_time.png",
        "dcsv.png",
        "aux16_case2/timeseries.csv",
    ] {
        let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{f}: {len} bytes");
    }
    // The time series carries θ, z1 (every axis), z2, ρ, the inputs, q, q̇ and τ, one value
    // per header column; for aux16 every value is finite except ρ1, ρ2 while the spring is
    // unloaded (1/0 while the torsion is exactly 0, as in the first samples).
    let csv = std::fs::read_to_string(out.join("aux16_case2/timeseries.csv"))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    for col in [
        "torsion", "theta5", "z2_0", "z2_1", "z1_1_0", "z1_6_1", "rho1", "rho2", "rho3", "u_slow1",
        "u_slow6", "u_fast", "q1_ref", "q6", "qd1", "tau6",
    ] {
        assert!(header.contains(&col), "{col} missing in {header:?}");
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or_else(|e| panic!("{x}: {e}")))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 501);
    let torsion_col = header.iter().position(|c| *c == "torsion").unwrap();
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "row {k}");
        let spring_unloaded = row[torsion_col] == 0.0;
        for (col, v) in header.iter().zip(row) {
            let unloaded = spring_unloaded && (*col == "rho1" || *col == "rho2");
            assert!(v.is_finite() || unloaded, "{col} = {v} at row {k}");
        }
    }
    // The fast input is bounded by 1 and moves in CASE 2; q1_ref − q1 is the torsion column.
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap_or(usize::MAX);
    let (u_fast, q1_ref, q1, torsion) = (col("u_fast"), col("q1_ref"), col("q1"), col("torsion"));
    assert!(rows.iter().all(|r| r[u_fast].abs() <= 1.0));
    assert!(rows.iter().any(|r| r[u_fast] != 0.0));
    for r in &rows {
        assert!((r[q1_ref] - r[q1] - r[torsion]).abs() <= 1e-12, "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&out);
    // Bad arguments: one line on stderr, non-zero exit.
    for args in [
        vec![
            "run",
            "--controller",
            "aux99",
            "--case",
            "1",
            "--out",
            "/tmp/x",
        ],
        vec![
            "run",
            "--controller",
            "aux16",
            "--case",
            "3",
            "--out",
            "/tmp/x",
        ],
        vec![
            "run",
            "--controller",
            "aux16",
            "--case",
            "1",
            "--out",
            "/tmp/x",
            "--period",
            "0.001",
        ],
    ] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_ur5-sim"))
            .args(&args)
            .arg("--tables")
            .arg(tables_dir())
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}
