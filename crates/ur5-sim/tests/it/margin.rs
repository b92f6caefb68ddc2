//! The initial joint-1 torsion of a run (`RunConfig::torsion_offset`, `ur5-sim run
//! --torsion-offset`) and the disturbance-margin study (`study::margin`, `ur5-sim margin`).

use std::path::PathBuf;
use std::process::Command;

use crate::common::{scratch, ur5};
use ur5_sim::simulation::path::JointPath;
use ur5_sim::simulation::plant::{FlexiblePlant, PlantInput, CASE_2};
use ur5_sim::study::margin::{bisect, bracket, Boundary, Disturbance};
use ur5_sim::study::run::{run, timeseries_csv, ControllerKind, RunConfig, TableBytes};
use ur5_sim::SimError;

fn tables_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tables")
}

#[test]
fn state_with_torsion_turns_the_link_back_from_the_spring_reference() {
    let robot = ur5();
    let plant =
        FlexiblePlant::new(robot.clone(), 0, CASE_2, 1e-3).unwrap_or_else(|e| panic!("{e}"));
    let q = [0.3, -1.0, 1.2, -0.5, 0.8, 0.2];
    let s = plant
        .state_with_torsion(&q, 0.25, 0.01)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.q, vec![0.25 - 0.01, -1.0, 1.2, -0.5, 0.8, 0.2]);
    assert_eq!(s.qd, vec![0.0; 6]);
    // The spring is wound by the torsion: its torque at the reference is K · torsion.
    let tau = plant.spring_torque(&s, 0.25);
    assert!((tau - CASE_2.stiffness * 0.01).abs() < 1e-12, "{tau}");
    // Torsion 0 is the configuration with the spring joint at the reference, bit for bit.
    let zero = plant
        .state_with_torsion(&q, q[0], 0.0)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(zero.q, q.to_vec());
    for bad in [f64::NAN, f64::INFINITY] {
        let e = plant.state_with_torsion(&q, 0.0, bad);
        assert!(
            matches!(&e, Err(SimError::Parameter(m)) if m.contains("initial torsion")),
            "{e:?}"
        );
    }
    assert!(plant.state_with_torsion(&q[..5], 0.0, 0.0).is_err());
}

#[test]
fn the_offset_sets_the_initial_torsion_and_deflection_of_a_run() {
    let robot = ur5();
    let q1d0 = JointPath::paper(&robot, 3.0)
        .and_then(|p| p.at(&robot, 0.0))
        .unwrap_or_else(|e| panic!("{e}"))
        .q[0];
    // aux02 commands q1,ref = q1,d: the first sample's torsion is the offset itself.
    for offset in [0.02, -0.015] {
        let config = RunConfig {
            torsion_offset: offset,
            hold: 0.0,
            path_duration: 0.5,
            ..RunConfig::new(ControllerKind::Aux02, 2)
        };
        let (samples, summary) = run(&robot, &config, None).unwrap_or_else(|e| panic!("{e}"));
        let first = &samples[0];
        assert_eq!(first.q[0], q1d0 - offset);
        assert_eq!(first.qd, vec![0.0; 6]);
        assert_eq!(first.spring_ref, q1d0);
        assert!((first.torsion - offset).abs() < 1e-15, "{}", first.torsion);
        assert!((first.deflection + offset).abs() < 1e-15);
        // The fast state seen at t = 0 is (−offset/δ_s, 0), δ_s = 0.2 rad in CASE 2.
        assert!((first.z2[0] + offset / 0.2).abs() < 1e-12, "{:?}", first.z2);
        assert_eq!(summary.torsion_offset, offset);
    }
    let out_of_range = RunConfig {
        torsion_offset: 1.5,
        ..RunConfig::new(ControllerKind::Aux02, 2)
    };
    let e = run(&robot, &out_of_range, None).map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("torsion offset 1.5 rad"), "{e}");
}

#[test]
fn offset_zero_is_the_default_run() {
    let robot = ur5();
    let tables =
        TableBytes::load(&tables_dir(), ControllerKind::Aux16, 2).unwrap_or_else(|e| panic!("{e}"));
    let default = RunConfig::new(ControllerKind::Aux16, 2);
    assert_eq!(default.torsion_offset, 0.0);
    let (a, sa) = run(&robot, &default, Some(&tables)).unwrap_or_else(|e| panic!("{e}"));
    let zero = RunConfig {
        torsion_offset: 0.0,
        ..default.clone()
    };
    let (b, _) = run(&robot, &zero, Some(&tables)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(timeseries_csv(&a), timeseries_csv(&b));
    // summary.json of the default run has no offset field; an offset run records it.
    let json = serde_json::to_string(&sa).unwrap_or_else(|e| panic!("{e}"));
    assert!(!json.contains("torsion_offset"), "{json}");
    let moved = RunConfig {
        torsion_offset: 1e-3,
        ..default
    };
    let (c, sc) = run(&robot, &moved, Some(&tables)).unwrap_or_else(|e| panic!("{e}"));
    assert_ne!(timeseries_csv(&a), timeseries_csv(&c));
    let json = serde_json::to_string(&sc).unwrap_or_else(|e| panic!("{e}"));
    assert!(json.contains("\"torsion_offset\":0.001"), "{json}");
}

#[test]
fn the_coupling_disturbance_is_a_constant_torque_on_the_link_of_joint_1() {
    let robot = ur5();
    let plant =
        FlexiblePlant::new(robot.clone(), 0, CASE_2, 1e-3).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plant.spring_joint_disturbance(), 0.0);
    assert!(plant
        .clone()
        .with_spring_joint_disturbance(f64::NAN)
        .is_err());
    let pushed = plant
        .clone()
        .with_spring_joint_disturbance(0.05)
        .unwrap_or_else(|e| panic!("{e}"));
    // At rest with the spring unloaded and the other joints' torques holding gravity, the
    // link of joint 1 accelerates by d / m11 (joint 1 has no gravity load).
    let q = vec![0.0, -1.2, 1.0, -0.5, 1.5, 0.0];
    let state = plant
        .state_with_torsion(&q, 0.0, 0.0)
        .unwrap_or_else(|e| panic!("{e}"));
    let g = robot
        .inverse_dynamics(&q, &[0.0; 6], &[0.0; 6])
        .unwrap_or_else(|e| panic!("{e}"));
    let input = PlantInput {
        tau: g,
        spring_ref: 0.0,
    };
    let x: Vec<f64> = state.q.iter().chain(&state.qd).copied().collect();
    let at_rest = plant
        .state_derivative(&x, &input)
        .unwrap_or_else(|e| panic!("{e}"));
    let accel = pushed
        .state_derivative(&x, &input)
        .unwrap_or_else(|e| panic!("{e}"));
    let minv_d = robot
        .forward_dynamics(&q, &[0.0; 6], &[0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap_or_else(|e| panic!("{e}"));
    let free = robot
        .forward_dynamics(&q, &[0.0; 6], &[0.0; 6])
        .unwrap_or_else(|e| panic!("{e}"));
    for i in 0..6 {
        assert!(at_rest[6 + i].abs() < 1e-9, "{at_rest:?}");
        let expected = minv_d[i] - free[i];
        assert!((accel[6 + i] - expected).abs() < 1e-9, "{i}: {accel:?}");
    }
    assert!(accel[6] > 0.0);
    // The same in the integrator: one step moves joint 1 forward, 0 leaves the state alone.
    let mut a = state.clone();
    let mut b = state.clone();
    plant
        .advance(&mut a, &input, 0.01)
        .unwrap_or_else(|e| panic!("{e}"));
    pushed
        .advance(&mut b, &input, 0.01)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(a.qd[0].abs() < 1e-9, "{:?}", a.qd);
    assert!(b.qd[0] > 1e-4, "{:?}", b.qd);

    // A run with aux02 (q1,ref = q1,d): at the end of a long hold the spring holds the
    // torque, so the link rests deflected by d / K.
    let config = RunConfig {
        coupling_disturbance: 0.05,
        hold: 12.0,
        ..RunConfig::new(ControllerKind::Aux02, 2)
    };
    let (samples, summary) = run(&robot, &config, None).unwrap_or_else(|e| panic!("{e}"));
    let last = samples.last().unwrap_or_else(|| panic!("no samples"));
    let steady = 0.05 / CASE_2.stiffness;
    assert!(
        (last.deflection - steady).abs() < 1e-3 * steady,
        "{} vs {steady}",
        last.deflection
    );
    assert_eq!(summary.coupling_disturbance, 0.05);
    let json = serde_json::to_string(&summary).unwrap_or_else(|e| panic!("{e}"));
    assert!(json.contains("\"coupling_disturbance\":0.05"), "{json}");
    assert!(!json.contains("torsion_offset"), "{json}");
}

#[test]
fn brackets_are_the_fast_tables_state_bound_and_full_input_torque() {
    let robot = ur5();
    let b = |case, d| bracket(&robot, case, d).unwrap_or_else(|e| panic!("{e}"));
    assert!((b(2, Disturbance::Torsion) - 0.8).abs() < 1e-15);
    assert!((b(2, Disturbance::Coupling) - 5.0 * 0.2 * CASE_2.stiffness).abs() < 1e-12);
    assert!((b(1, Disturbance::Torsion) - 4.0 * 150.0 / 1e11).abs() < 1e-20);
    // 5 K δ_s = 750 N·m, clipped to the accepted 200 N·m.
    assert_eq!(b(1, Disturbance::Coupling), 200.0);
}

fn threshold(t: f64) -> impl FnMut(f64) -> Result<bool, ()> {
    move |x| Ok(x <= t)
}

#[test]
fn bisection_brackets_the_threshold_of_a_synthetic_predicate() {
    for t in [0.0, 1e-6, 0.1234, 0.5, 0.79999] {
        let b = bisect(threshold(t), 0.8, 16).unwrap_or_else(|()| panic!());
        let (lo, hi) = (
            b.passing.unwrap_or_else(|| panic!("{t}")),
            b.failing.unwrap_or_else(|| panic!("{t}")),
        );
        assert!(lo <= t && t < hi, "{t}: {b:?}");
        // 16 halvings of 0.8 (up to the rounding of the midpoints, 0.8 is not dyadic).
        assert!((hi - lo - 0.8 / 65536.0).abs() < 1e-15, "{t}: {b:?}");
        assert_eq!(b.precision, hi - lo);
        assert_eq!(b.evaluations, 18);
    }
    // 0 fails: no margin, one evaluation.
    let b = bisect(|x: f64| Ok::<_, ()>(x < 0.0), 0.8, 16).unwrap_or_else(|()| panic!());
    assert_eq!(
        b,
        Boundary {
            passing: None,
            failing: Some(0.0),
            precision: 0.0,
            evaluations: 1
        }
    );
    // The bracket's end passes: the margin is at least the end, two evaluations.
    let b = bisect(threshold(1.0), 0.8, 16).unwrap_or_else(|()| panic!());
    assert_eq!((b.passing, b.failing, b.evaluations), (Some(0.8), None, 2));
    // The predicate's error ends the bisection.
    let mut calls = 0;
    let r = bisect(
        |x: f64| {
            calls += 1;
            if x > 0.3 && x < 0.5 {
                Err(x)
            } else {
                Ok(x < 0.2)
            }
        },
        0.8,
        16,
    );
    assert_eq!(r, Err(0.4));
    assert_eq!(calls, 3);
    // Not an interval: the bisection finds a boundary, not the smallest failure.
    let b = bisect(
        |x: f64| Ok::<_, ()>(x <= 0.5 && !(0.1..0.11).contains(&x)),
        0.8,
        10,
    )
    .unwrap_or_else(|()| panic!());
    assert!(b.passing.is_some_and(|x| x > 0.49), "{b:?}");
}

#[test]
fn margin_command_writes_its_runs_and_refuses_bad_options() {
    let out = scratch("margin_cli");
    let run_cli = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_ur5-sim"))
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let tables = tables_dir();
    let tables = tables.to_str().unwrap_or_else(|| panic!("path"));
    let outs = out.to_str().unwrap_or_else(|| panic!("path"));
    // One step, no checks: 0, ±0.8, ±0.4 rad (five runs).
    let (code, stdout, stderr) = run_cli(&[
        "margin",
        "--controller",
        "aux16",
        "--case",
        "2",
        "--tables",
        tables,
        "--out",
        outs,
        "--steps",
        "1",
        "--check-points",
        "0",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("aux16 CASE 2"), "{stdout}");
    let text = std::fs::read_to_string(out.join("margin.json")).unwrap_or_else(|e| panic!("{e}"));
    let r: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r["upper"], 0.8);
    assert_eq!(r["precision"], 0.4);
    let probes = r["probes"].as_array().unwrap_or_else(|| panic!("{r}"));
    assert_eq!(r["runs"].as_u64(), Some(probes.len() as u64));
    assert_eq!(probes.len(), 5, "{r}");
    assert_eq!(probes[0]["value"], 0.0);
    assert_eq!(probes[0]["passes"], true);
    for p in probes {
        let clean = p["finished"] == true
            && p["slow_fallbacks"] == 0
            && p["fast_fallbacks"] == 0
            && p["errors"] == 0;
        assert_eq!(p["passes"], clean, "{p}");
    }
    for (m, sign) in r["signs"]
        .as_array()
        .unwrap_or_else(|| panic!("{r}"))
        .iter()
        .zip([1.0, -1.0])
    {
        assert_eq!(m["sign"], sign);
        let b = &m["bisection"];
        // Each end of the bracket is a run that passed / failed.
        for (end, passes) in [("passing", true), ("failing", false)] {
            if let Some(x) = b[end].as_f64() {
                assert!(
                    probes
                        .iter()
                        .any(|p| p["value"] == sign * x && p["passes"] == passes),
                    "{end} {x}: {r}"
                );
            }
        }
    }
    for (args, message) in [
        (
            vec!["--controller", "aux02", "--case", "2"],
            "it runs on no table",
        ),
        (vec!["--controller", "aux16", "--case", "3"], "--case 3"),
        (
            vec![
                "--controller",
                "aux16",
                "--case",
                "2",
                "--disturbance",
                "wind",
            ],
            "--disturbance wind: the valid values are torsion and coupling",
        ),
        (
            vec!["--controller", "aux16", "--case", "2", "--steps", "0"],
            "--steps 0",
        ),
        (
            vec![
                "--controller",
                "aux16",
                "--case",
                "2",
                "--check-points",
                "101",
            ],
            "--check-points 101",
        ),
    ] {
        let mut all = vec!["margin", "--out", outs, "--tables", tables];
        all.extend(args);
        let (code, _, stderr) = run_cli(&all);
        assert_eq!(code, 2, "{all:?}: {stderr}");
        assert!(stderr.contains(message), "{all:?}: {stderr}");
    }
    // `run --torsion-offset` out of its range is a usage error that writes nothing.
    let run_out = out.join("run");
    let (code, _, stderr) = run_cli(&[
        "run",
        "--controller",
        "aux02",
        "--case",
        "2",
        "--out",
        run_out.to_str().unwrap_or_else(|| panic!("path")),
        "--torsion-offset",
        "-1.5",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("--torsion-offset -1.5 rad is outside the accepted range -1 ..= 1 rad"),
        "{stderr}"
    );
    assert!(!run_out.exists());
}
