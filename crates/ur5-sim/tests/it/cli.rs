//! The `ur5-sim` command line: `dynamics`, and `lpv-specs` into a new directory.

use std::io::Write;
use std::process::{Command, Stdio};

use crate::common::{max_abs_diff, ur5};

fn run(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ur5-sim"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    // The command may exit before reading stdin (bad arguments): a broken pipe is fine.
    let _ = child
        .stdin
        .take()
        .unwrap_or_else(|| panic!("no stdin"))
        .write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn dynamics_prints_model_quantities() {
    let input = r#"[{"q":[0,0,0,0,0,0],"qd":[0,0,0,0,0,0],"qdd":[0,0,0,0,0,0]},
                    {"q":[0.3,-1.0,1.2,-0.5,0.8,0.2],"qd":[0.5,-0.4,0.6,1.0,-0.8,1.5],"qdd":[1,2,3,-1,-2,-3]}]"#;
    let (code, out, err) = run(&["dynamics"], input);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}"));
    let arr = v.as_array().unwrap_or_else(|| panic!("not an array"));
    assert_eq!(arr.len(), 2);
    let r = ur5();
    let vec_of = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .unwrap_or_else(|| panic!("not an array"))
            .iter()
            .map(|y| y.as_f64().unwrap_or_else(|| panic!("not a number")))
            .collect()
    };
    let q = [0.3, -1.0, 1.2, -0.5, 0.8, 0.2];
    let qd = [0.5, -0.4, 0.6, 1.0, -0.8, 1.5];
    let qdd = [1.0, 2.0, 3.0, -1.0, -2.0, -3.0];
    // JSON text round-trips f64 to within one unit in the last place.
    let close = |a: Vec<f64>, b: &[f64]| {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() <= 4.0 * f64::EPSILON * y.abs().max(1e-300),
                "{x} vs {y}"
            );
        }
    };
    let case = &arr[1];
    let tau = r
        .inverse_dynamics(&q, &qd, &qdd)
        .unwrap_or_else(|e| panic!("{e}"));
    close(vec_of(&case["tau"]), &tau);
    close(
        vec_of(&case["h"]),
        &r.bias(&q, &qd).unwrap_or_else(|e| panic!("{e}")),
    );
    close(
        vec_of(&case["g"]),
        &r.gravity_torque(&q).unwrap_or_else(|e| panic!("{e}")),
    );
    let m = r.mass_matrix(&q).unwrap_or_else(|e| panic!("{e}"));
    for i in 0..6 {
        close(vec_of(&case["M"][i]), m.row(i));
    }
    let jb = r.body_jacobian(&q).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(case["J_body"].as_array().map(Vec::len), Some(6));
    for i in 0..6 {
        close(vec_of(&case["J_body"][i]), jb.row(i));
    }
    // q = 0 flange position in the last column of T_base_tool.
    let t0 = &arr[0]["T_base_tool"];
    let p: Vec<f64> = (0..3)
        .map(|i| t0[i][3].as_f64().unwrap_or(f64::NAN))
        .collect();
    assert!(max_abs_diff(&p, &[-0.81725, -0.19145, -0.005491]) < 1e-12);
    assert_eq!(vec_of(&t0[3]), vec![0.0, 0.0, 0.0, 1.0]);
    // Deterministic output.
    let (_, again, _) = run(&["dynamics"], input);
    assert_eq!(out, again);
}

#[test]
fn bad_input_gives_one_line_error_and_nonzero_exit() {
    let cases = [
        ("not json", "JSON array"),
        (r#"{"q":[0,0,0,0,0,0]}"#, "JSON array"),
        (r#"[{"q":[0,0,0,0,0,0],"qd":[0,0,0,0,0,0]}]"#, "qdd"),
        (
            r#"[{"q":[0,0,0,0,0],"qd":[0,0,0,0,0,0],"qdd":[0,0,0,0,0,0]}]"#,
            "case 0: q has 5 entries",
        ),
        (
            r#"[{"q":[0,0,0,0,0,0],"qd":[0,0,0,0,0,0],"qdd":[0,0,0,0,0,0],"x":1}]"#,
            "unknown field",
        ),
        (
            r#"[{"q":[0,0,0,0,0,"a"],"qd":[0,0,0,0,0,0],"qdd":[0,0,0,0,0,0]}]"#,
            "JSON array",
        ),
        (
            r#"[{"q":[0,0,0,0,0,1e999],"qd":[0,0,0,0,0,0],"qdd":[0,0,0,0,0,0]}]"#,
            "JSON array",
        ),
    ];
    for (input, needle) in cases {
        let (code, out, err) = run(&["dynamics"], input);
        assert_ne!(code, 0, "{input}");
        assert!(out.is_empty(), "{input}: stdout {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{input}: {err}");
        assert!(err.contains(needle), "{input}: {err}");
        assert!(err.starts_with("ur5-sim: error: "), "{err}");
    }
    let (code, _, err) = run(&["dynamics", "--urdf", "/nonexistent.urdf"], "[]");
    assert_ne!(code, 0);
    assert!(err.contains("cannot read"), "{err}");
    let (code, _, err) = run(&["dynamics", "--tool", "nope"], "[]");
    assert_ne!(code, 0);
    assert!(err.contains("tool link `nope`"), "{err}");
}

#[test]
fn other_tool_link_and_empty_input() {
    let (code, out, _) = run(&["dynamics", "--tool", "wrist_3_link"], "[]");
    assert_eq!((code, out.trim()), (0, "[]"));
}

#[test]
fn lpv_specs_creates_its_output_directory() {
    let dir = std::env::temp_dir().join(format!("ur5-sim-lpv-specs-{}", std::process::id()));
    let out = dir.join("nested").join("specs");
    let _ = std::fs::remove_dir_all(&dir);
    let (code, stdout, err) = run(&["lpv-specs", "--out", &out.display().to_string()], "");
    assert_eq!(code, 0, "{err}");
    let written: Vec<&str> = stdout.lines().collect();
    assert!(!written.is_empty());
    for path in written {
        assert!(std::path::Path::new(path).is_file(), "{path}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
