//! `mpc-compile simulate`: a run against the runtime and the model worked by hand, θ files
//! (also a written run read back), seeds, runs that leave the table (exit 3), the disturbance
//! options, the time plot, and every user error as one line with nothing written. Also the
//! tutorial's spec (docs/tutorial.md): it builds and verifies.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use mpc_runtime::Table;

use crate::common::{run, scratch, spec_path, table_path};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn dir() -> &'static PathBuf {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| scratch("simulate"))
}

/// The tutorial's spec and a table built from it (once).
fn tutorial() -> &'static (PathBuf, PathBuf) {
    static T: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    T.get_or_init(|| {
        let spec = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../docs/tutorial/double_integrator.toml");
        let table = dir().join("double_integrator.bin");
        let o = run(&["build", s(&spec), "-o", s(&table)]);
        assert!(o.status.success(), "{}", stderr(&o));
        (spec, table)
    })
}

/// The tutorial's plant with a disturbance on the velocity, v ∈ [−0.05, 0.05] × [0, 0.02]
/// (E = [[0, 0], [1, 1]]), and its table.
fn disturbed() -> &'static (PathBuf, PathBuf) {
    static T: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    T.get_or_init(|| {
        let text = std::fs::read_to_string(&tutorial().0).unwrap();
        let text = text.replace(
            "[state]",
            "E = [ [[0.0, 0.0], [1.0, 1.0]], [[0.0, 0.0], [1.0, 1.0]] ]\n\n\
             [disturbance]\nlower = [-0.05, 0.0]\nupper = [0.05, 0.02]\n\n[state]",
        );
        let spec = dir().join("disturbed.toml");
        std::fs::write(&spec, text).unwrap();
        let table = dir().join("disturbed.bin");
        let o = run(&["build", s(&spec), "-o", s(&table)]);
        assert!(o.status.success(), "{}", stderr(&o));
        (spec, table)
    })
}

/// The rows of a written run: header and fields.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn num(field: &str) -> f64 {
    field
        .parse()
        .unwrap_or_else(|_| panic!("not a number: {field:?}"))
}

/// Besselmann's plant by hand (docs/formulation.md §9): A_j, B_j of tables/specs/besselmann_lpv.toml.
fn besselmann_step(z: [f64; 2], u: f64, t: [f64; 2]) -> [f64; 2] {
    let a21 = t[0] * 0.25 + t[1] * -0.3;
    let b2 = t[1] - t[0];
    [0.85 * z[0] + u, a21 * z[0] + 0.65 * z[1] + b2 * u]
}

#[test]
fn a_run_is_the_runtime_on_the_model() {
    let spec = spec_path("besselmann_lpv.toml");
    let table = table_path("besselmann_lpv.bin");
    let csv = dir().join("bessel.csv");
    let o = run(&[
        "simulate",
        s(&spec),
        s(&table),
        "--z0=7.5,-9.5",
        "--theta-const",
        "0.3,0.7",
        "--steps",
        "15",
        "-o",
        s(&csv),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("steps: 15 inside, 0 fallback, 0 outside, 0 infeasible"),
        "{}",
        stdout(&o)
    );
    let (header, rows) = read_csv(&csv);
    assert_eq!(
        header.join(","),
        "k,z1,z2,u1,theta1,theta2,stage_cost,status,state_violation,region_violation"
    );
    assert_eq!(rows.len(), 16);
    let bytes = std::fs::read(&table).unwrap();
    let t = Table::parse(&bytes).unwrap();
    let mut z = [7.5, -9.5];
    let mut total = 0.0;
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(num(&r[0]) as usize, k);
        // The state recomputed by hand, step after step.
        assert!(
            (num(&r[1]) - z[0]).abs() <= 1e-12 && (num(&r[2]) - z[1]).abs() <= 1e-12,
            "step {k}: {r:?} vs {z:?}"
        );
        if k == 15 {
            assert_eq!(r[7], "end");
            assert!(r[3].is_empty() && r[4].is_empty() && r[6].is_empty());
            break;
        }
        assert_eq!(r[7], "inside");
        // The input is the runtime's answer at the CSV's state, bit for bit.
        let zk = [num(&r[1]), num(&r[2])];
        let mut u = [0.0];
        t.evaluate(&zk, &[0.3, 0.7], &mut u).unwrap();
        assert_eq!(num(&r[3]).to_bits(), u[0].to_bits(), "step {k}");
        assert!((-0.5..=1.0).contains(&u[0]));
        // ∞-norm stage cost ‖z‖∞ + 0.01 |u|.
        let cost = zk[0].abs().max(zk[1].abs()) + 0.01 * u[0].abs();
        assert!((num(&r[6]) - cost).abs() <= 1e-12, "{k}: {} {cost}", r[6]);
        total += cost;
        z = besselmann_step(zk, u[0], [0.3, 0.7]);
    }
    // The run converges to the origin, and the summary's total is the sum of the rows.
    assert!(z[0].abs().max(z[1].abs()) < 0.5, "{z:?}");
    let line = stdout(&o);
    let printed: f64 = line
        .split("total stage cost ")
        .nth(1)
        .and_then(|r| r.split(';').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((printed - total).abs() <= 5e-6 * total, "{printed} {total}");
}

#[test]
fn theta_files_seeds_and_a_written_run_read_back() {
    let spec = spec_path("besselmann_lpv.toml");
    let table = table_path("besselmann_lpv.bin");
    let go = |extra: &[&str], out: &Path| {
        let mut args = vec![
            "simulate".to_string(),
            s(&spec).into(),
            s(&table).into(),
            "--z0=-9,7".into(),
            "-o".into(),
            s(out).into(),
        ];
        args.extend(extra.iter().map(|a| a.to_string()));
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        std::fs::read_to_string(out).unwrap()
    };
    let d = dir();
    let random = ["--theta-random", "simplex", "--steps", "12", "--seed", "3"];
    let a = go(&random, &d.join("a.csv"));
    assert_eq!(a, go(&random, &d.join("a2.csv")), "same seed, same run");
    let mut other = random;
    other[5] = "4";
    assert_ne!(
        a,
        go(&other, &d.join("a3.csv")),
        "another seed, another run"
    );
    // The θ columns of the written run, read back, give the same run byte for byte.
    let b = go(&["--theta-file", s(&d.join("a.csv"))], &d.join("b.csv"));
    assert_eq!(a, b);
    // A plain θ file (comments, blank lines, a header), with fewer steps than rows.
    let f = d.join("theta.csv");
    std::fs::write(&f, "# vertex switching\nt1,t2\n1,0\n\n0,1\n1,0\n0,1\n").unwrap();
    let c = go(&["--theta-file", s(&f), "--steps", "3"], &d.join("c.csv"));
    let thetas: Vec<String> = c
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(4).take(2).collect::<Vec<_>>().join(","))
        .collect();
    assert_eq!(thetas, ["1.0,0.0", "0.0,1.0", "1.0,0.0", ","]);
    // --theta-random vertices: every θ is a vertex.
    let v = go(
        &["--theta-random", "vertices", "--steps", "20"],
        &d.join("v.csv"),
    );
    for l in v.lines().skip(1).take(20) {
        let th: Vec<f64> = l.split(',').skip(4).take(2).map(num).collect();
        assert!(th == [1.0, 0.0] || th == [0.0, 1.0], "{l}");
    }
}

#[test]
fn a_run_that_leaves_the_table_fails_and_fallback_stays_in_the_input_set() {
    let (spec, table) = tutorial();
    let bytes = std::fs::read(table).unwrap();
    let t = Table::parse(&bytes).unwrap();
    // Full speed towards the wall at low gain: inside Z, but no input can stop in time.
    let (z0, theta) = ([4.5, 2.0], [1.0, 0.0]);
    let mut u = [0.0];
    assert!(matches!(
        t.evaluate(&z0, &theta, &mut u),
        Err(mpc_runtime::EvalError::Outside { .. })
    ));
    let csv = dir().join("left.csv");
    let png = dir().join("left.png");
    let base = [
        "simulate",
        s(spec),
        s(table),
        "--z0=4.5,2",
        "--theta-const=1,0",
        "--steps=6",
        "-o",
        s(&csv),
        "--plot",
        s(&png),
    ];
    let o = run(&base);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("LEFT THE TABLE at step 0"), "{text}");
    let (_, rows) = read_csv(&csv);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0][7], "outside");
    assert!(rows[0][3].is_empty(), "no input applied: {:?}", rows[0]);
    assert!(png.exists(), "the plot of a failed run is written too");
    // --fallback: the nearest law, projected onto |u| <= 1, is applied; still exit 3.
    let mut args = base.to_vec();
    args.push("--fallback");
    let o = run(&args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("LEFT THE TABLE: 6 steps used the fallback (first at step 0)"),
        "{}",
        stdout(&o)
    );
    let (_, rows) = read_csv(&csv);
    assert_eq!(rows.len(), 7);
    assert_eq!(rows[0][7], "fallback");
    for r in &rows[..6] {
        let u = num(&r[3]);
        assert!((-1.0..=1.0).contains(&u), "{r:?}");
        assert!(
            ["fallback", "infeasible", "inside"].contains(&r[7].as_str()),
            "{r:?}"
        );
    }
    // The wall is hit: some state violates |z1| <= 5.
    assert!(
        rows.iter()
            .any(|r| r[7] == "infeasible" && num(&r[8]) > 1e-6),
        "{rows:?}"
    );
}

#[test]
fn disturbances_constant_random_and_worst_vertex() {
    let (spec, table) = disturbed();
    let go = |kind: &str, name: &str| {
        let csv = dir().join(name);
        let o = run(&[
            "simulate",
            s(spec),
            s(table),
            "--z0=-3,0.5",
            "--theta-random=simplex",
            "--steps=15",
            "--seed=9",
            &format!("--disturbance={kind}"),
            "-o",
            s(&csv),
        ]);
        assert_eq!(o.status.code(), Some(0), "{kind}: {}", stderr(&o));
        let (header, rows) = read_csv(&csv);
        assert_eq!(&header[6..8], ["v1", "v2"]);
        rows
    };
    let v_of = |r: &Vec<String>| [num(&r[6]), num(&r[7])];
    for r in &go("none", "none.csv")[..15] {
        assert_eq!(v_of(r), [0.0, 0.0]);
    }
    for r in &go("0.01,0.02", "const.csv")[..15] {
        assert_eq!(v_of(r), [0.01, 0.02]);
    }
    let random = go("random", "random.csv");
    assert_eq!(random, go("random", "random2.csv"), "seeded");
    let mut distinct = std::collections::BTreeSet::new();
    for r in &random[..15] {
        let v = v_of(r);
        assert!(
            (-0.05..=0.05).contains(&v[0]) && (0.0..=0.02).contains(&v[1]),
            "{v:?}"
        );
        distinct.insert(format!("{v:?}"));
    }
    assert!(distinct.len() > 10, "{distinct:?}");
    // Worst vertex: of the four corners of V, the one with the largest ‖z_{k+1}‖∞ (Q = I),
    // first in the spec's vertex order (bit i of the index = upper bound of v_i) on ties.
    let worst = go("worst-vertex", "worst.csv");
    let corners = [[-0.05, 0.0], [0.05, 0.0], [-0.05, 0.02], [0.05, 0.02]];
    for r in &worst[..15] {
        let (z, u) = ([num(&r[1]), num(&r[2])], num(&r[3]));
        let g = 0.5 * num(&r[4]) + num(&r[5]);
        let next = |v: [f64; 2]| {
            let n = [z[0] + z[1] + 0.5 * g * u, z[1] + g * u + v[0] + v[1]];
            n[0].abs().max(n[1].abs())
        };
        let best = corners
            .iter()
            .fold(None::<([f64; 2], f64)>, |b, &c| match b {
                Some((_, m)) if next(c) <= m => b,
                _ => Some((c, next(c))),
            })
            .unwrap();
        let chosen = v_of(r);
        assert!(
            (next(chosen) - best.1).abs() <= 1e-12 * (1.0 + best.1),
            "step {}: {chosen:?} gives {}, {:?} gives {}",
            r[0],
            next(chosen),
            best.0,
            best.1
        );
        assert!(corners.contains(&chosen), "{chosen:?}");
    }
    // A constant outside V is refused, before anything is written.
    let out = dir().join("never.csv");
    let o = run(&[
        "simulate",
        s(spec),
        s(table),
        "--z0=-3,0.5",
        "--theta-const=0.5,0.5",
        "--steps=3",
        "--disturbance=0.1,0",
        "-o",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("--disturbance") && err.contains("outside the spec's disturbance set"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn the_time_plot_has_one_panel_per_signal() {
    let png_size = |p: &Path| {
        let b = std::fs::read(p).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
        let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    };
    let (spec, table) = tutorial();
    let png = dir().join("plain.png");
    let svg = dir().join("plain.svg");
    for out in [&png, &svg] {
        let o = run(&[
            "simulate",
            s(spec),
            s(table),
            "--z0=-4,1",
            "--theta-random=simplex",
            "--steps=25",
            "--plot",
            s(out),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    // Title band 56 px, three panels (states, inputs, θ) of 300 px.
    assert_eq!(png_size(&png), (1200, 56 + 3 * 300));
    let text = std::fs::read_to_string(&svg).unwrap();
    for label in [
        "state z",
        "input u (bounds dashed)",
        "scheduling θ",
        "step k",
        "z1",
        "u1",
        "θ2",
    ] {
        assert!(text.contains(label), "{label} missing from the SVG");
    }
    // A disturbance adds a fourth panel.
    let (spec, table) = disturbed();
    let png = dir().join("disturbed.png");
    let o = run(&[
        "simulate",
        s(spec),
        s(table),
        "--z0=-4,1",
        "--theta-const=0.5,0.5",
        "--steps=25",
        "--disturbance=random",
        "--plot",
        s(&png),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(png_size(&png), (1200, 56 + 4 * 300));
}

#[test]
fn user_errors_are_one_line_and_write_nothing() {
    let spec = spec_path("besselmann_lpv.toml");
    let table = table_path("besselmann_lpv.bin");
    let d = dir().join("errors");
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("run.csv");
    let bad_value = d.join("bad_value.csv");
    std::fs::write(&bad_value, "0.5,0.5\n0.5,abc\n").unwrap();
    let bad_count = d.join("bad_count.csv");
    std::fs::write(&bad_count, "0.2,0.3,0.5\n").unwrap();
    let off = d.join("off.csv");
    std::fs::write(&off, "0.5,0.5\n# fine so far\n0.9,0.3\n").unwrap();
    let two = d.join("two.csv");
    std::fs::write(&two, "1,0\n0,1\n").unwrap();
    let robust = spec_path("besselmann_robust.toml");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--z0=1,2,3", "--theta-const=0.5,0.5", "--steps=3"],
            vec!["--z0 has 3 values", "nz = 2"],
        ),
        (
            vec!["--z0=1,x", "--theta-const=0.5,0.5", "--steps=3"],
            vec!["--z0", "'x' is not a finite number"],
        ),
        (
            vec!["--z0=1,2", "--theta-const=0.7,0.7", "--steps=3"],
            vec!["--theta-const", "off the unit simplex", "sum 1.4"],
        ),
        (vec!["--z0=1,2", "--theta-const=0.5,0.5"], vec!["--steps"]),
        (
            vec!["--z0=1,2", "--theta-const=0.5,0.5", "--steps=0"],
            vec!["--steps must be in 1..="],
        ),
        (
            vec!["--z0=1,2", "--theta-file", s(&bad_value)],
            vec!["bad_value.csv:2", "column 2 'abc'"],
        ),
        (
            vec!["--z0=1,2", "--theta-file", s(&bad_count)],
            vec!["bad_count.csv:1", "expected 2 numbers", "found 3"],
        ),
        (
            vec!["--z0=1,2", "--theta-file", s(&off)],
            vec!["off.csv:3", "off the unit simplex"],
        ),
        (
            vec!["--z0=1,2", "--theta-file", s(&two), "--steps=5"],
            vec!["--steps 5", "2 θ rows"],
        ),
        (
            vec![
                "--z0=1,2",
                "--theta-const=0.5,0.5",
                "--steps=3",
                "--disturbance=random",
            ],
            vec!["no disturbance", "nv = 0"],
        ),
        (
            vec![
                "--z0=1,2",
                "--theta-const=0.5,0.5",
                "--steps=3",
                "--disturbance=worst",
            ],
            vec!["--disturbance 'worst'", "worst-vertex"],
        ),
        (
            vec![
                "--z0=1,2",
                "--theta-const=0.5,0.5",
                "--steps=3",
                "--plot",
                "x.jpg",
            ],
            vec!["x.jpg", ".png or .svg"],
        ),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["simulate", s(&spec), s(&table), "-o", s(&out)];
        args.extend(extra.iter().copied());
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert_eq!(
            err.lines().count(),
            1,
            "{extra:?}: one line expected: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{extra:?}: '{n}' missing in: {err}");
        }
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
    // A table built from another spec.
    let o = run(&[
        "simulate",
        s(&robust),
        s(&table),
        "--z0=1,2",
        "--theta-const=0.5,0.5",
        "--steps=3",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("different spec") && stderr(&o).contains("spec hash"),
        "{}",
        stderr(&o)
    );
    // The output may not overwrite an input.
    let o = run(&[
        "simulate",
        s(&spec),
        s(&table),
        "--z0=1,2",
        "--theta-file",
        s(&two),
        "-o",
        s(&two),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is the input file"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&two).unwrap(), "1,0\n0,1\n");
}

/// docs/tutorial.md's spec stays valid: it builds, and `verify` passes on its table.
#[test]
fn tutorial_spec_builds_and_verifies() {
    let (spec, table) = tutorial();
    let o = run(&["verify", s(spec), s(table), "--samples", "400"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).trim_end().ends_with("PASSED"), "{}", stdout(&o));
}
