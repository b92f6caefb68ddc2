//! The table tools of the `mpc-compile` binary (inspect, eval, export-json, export-c,
//! diff-tables) on tables built by the binary in a temporary directory: outputs against the
//! library and the runtime, and every user error as one line with a non-zero exit.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use mpc_compile::export::TableJson;
use mpc_compile::table::{read_back, write_table_with, WriteOptions};
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{run, scratch, BIN};

fn spec(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tables/specs")
        .join(name)
}

struct Tables {
    dir: PathBuf,
    lpv: PathBuf,
    lpv_seq: PathBuf,
    robust: PathBuf,
}

/// Builds the Besselmann tables once with `mpc-compile build` (with and without tree).
fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(|| {
        let dir = scratch("cli_tools");
        let build = |spec_name: &str, out: &str, extra: &[&str]| {
            let path = dir.join(out);
            let o = Command::new(BIN)
                .arg("build")
                .arg(spec(spec_name))
                .arg("-o")
                .arg(&path)
                .args(extra)
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            path
        };
        Tables {
            lpv: build("besselmann_lpv.toml", "lpv.bin", &[]),
            lpv_seq: build("besselmann_lpv.toml", "lpv_seq.bin", &["--no-tree"]),
            robust: build("besselmann_robust.toml", "robust.bin", &[]),
            dir,
        }
    })
}

fn run_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let input = input.to_string();
    let feeder = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap().unwrap();
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

/// A user error: exit `code`, nothing on stdout, exactly one line on stderr containing
/// every one of `needles`.
fn assert_user_error(o: &Output, code: i32, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one line expected: {err}");
    assert!(!err.contains("internal error"), "{err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' missing in: {err}");
    }
}

fn json_list(u: &[f64]) -> String {
    serde_json::to_string(u).unwrap()
}

/// The batch line the tool must print for (z, θ), computed with the runtime. A table of
/// format version 2 or 3 (every table `build` writes) names the piece first.
fn expected_line(t: &Table<'_>, z: &[f64], theta: &[f64]) -> String {
    let mut u = vec![0.0; t.dims().nu];
    match t.evaluate(z, theta, &mut u) {
        Ok(e) => {
            let (zhat, value) = zhat_and_value(t, z, theta, &e);
            format!(
                r#"{{"status":"ok",{}"region":{},"law":{},"zhat":{},"u":{}{}}}"#,
                piece_field(t, e.piece),
                e.region,
                e.law,
                json_list(&zhat),
                json_list(&u),
                value
            )
        }
        Err(mpc_runtime::EvalError::Outside { max_violation }) => format!(
            r#"{{"status":"outside","max_violation":{}}}"#,
            serde_json::to_string(&max_violation).unwrap()
        ),
        Err(e) => panic!("unexpected runtime error {e}"),
    }
}

/// ẑ = A(θ)z + f(θ) from the runtime, and `,"value":V` when the table stores values (the
/// region's value at ẑ), as `eval` prints them.
fn zhat_and_value(
    t: &Table<'_>,
    z: &[f64],
    theta: &[f64],
    e: &mpc_runtime::Evaluation,
) -> (Vec<f64>, String) {
    let mut zhat = vec![0.0; t.dims().nz];
    t.compute_zhat(z, theta, &mut zhat).unwrap();
    let value = t
        .partition(e.piece)
        .and_then(|p| p.region(e.region))
        .and_then(|r| r.value_at(&zhat))
        .map_or(String::new(), |v| {
            format!(r#","value":{}"#, serde_json::to_string(&v).unwrap())
        });
    (zhat, value)
}

/// `"piece":P,` for a table of format version 2 or 3, nothing for version 1.
fn piece_field(t: &Table<'_>, piece: usize) -> String {
    if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
        String::new()
    } else {
        format!(r#""piece":{piece},"#)
    }
}

#[test]
fn inspect_reports_the_table_figures() {
    let t = tables();
    let bytes = std::fs::read(&t.lpv).unwrap();
    let table = Table::parse(&bytes).unwrap();
    let d = table.dims();
    let o = run(&["inspect", s(&t.lpv), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["nz"], d.nz);
    assert_eq!(v["nu"], d.nu);
    assert_eq!(v["ntheta"], d.ntheta);
    assert_eq!(v["degree"], d.degree);
    assert_eq!(v["monomials"], d.monomials);
    assert_eq!(v["regions"], d.regions);
    assert_eq!(v["laws"], d.laws);
    assert_eq!(v["h_rows"], d.rows);
    assert_eq!(v["bytes_total"], bytes.len());
    // `build` writes format version 3: one piece on the whole simplex, its figures per piece.
    assert_eq!(v["format_version"], 3);
    assert_eq!(v["precision"], "f64");
    assert_eq!(v["region_tolerance"], table.region_tolerance());
    let problem = mpc_compile::spec::Problem::from_file(&spec("besselmann_lpv.toml")).unwrap();
    assert_eq!(
        v["spec_hash"],
        mpc_compile::spec::hex(&problem.canonical_hash())
    );
    assert_eq!(table.piece_count(), 1);
    assert_eq!(v["pieces"].as_array().unwrap().len(), 1);
    let piece = &v["pieces"][0];
    assert_eq!(piece["regions"], d.regions);
    assert_eq!(
        piece["vertices"],
        serde_json::json!([[1.0, 0.0], [0.0, 1.0]])
    );
    let stats = table.partition(0).unwrap().tree_stats().unwrap();
    assert_eq!(piece["tree"]["nodes"], stats.nodes);
    assert_eq!(piece["tree"]["depth"], stats.depth);
    assert_eq!(piece["tree"]["leaf_entries"], stats.leaf_entries);
    let sections = v["sections"].as_array().unwrap();
    let fmt = mpc_runtime::format::sec2::section_count(1).unwrap();
    assert_eq!(sections.len(), fmt);
    let section_bytes: u64 = sections.iter().map(|s| s["bytes"].as_u64().unwrap()).sum();
    let header = mpc_runtime::format::sec2::header_len(1).unwrap() as u64;
    assert!(section_bytes + header <= bytes.len() as u64);

    let o = run(&["inspect", s(&t.lpv_seq), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["pieces"][0]["tree"].is_null());

    let o = run(&["inspect", s(&t.lpv)]);
    assert!(o.status.success());
    let text = stdout(&o);
    for needle in [
        format!("regions         {} ({} distinct laws", d.regions, d.laws),
        format!("{} bytes", bytes.len()),
        format!("depth {}", stats.depth),
        mpc_compile::spec::hex(&table.spec_hash()),
    ] {
        assert!(text.contains(&needle), "'{needle}' missing in:\n{text}");
    }
}

#[test]
fn eval_single_point_matches_the_runtime() {
    let t = tables();
    let bytes = std::fs::read(&t.lpv).unwrap();
    let table = Table::parse(&bytes).unwrap();
    // An inside point, and one far outside (exit 3 without --fallback).
    for (z, theta, code) in [
        ([1.0, -2.0], [0.3, 0.7], 0),
        ([-4.5, 3.25], [1.0, 0.0], 0),
        ([100.0, 2.0], [0.5, 0.5], 3),
    ] {
        let zs = format!("--z={},{}", z[0], z[1]);
        let ts = format!("--theta={},{}", theta[0], theta[1]);
        let o = run(&["eval", s(&t.lpv), &zs, &ts, "--json"]);
        assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
        assert_eq!(stdout(&o).trim_end(), expected_line(&table, &z, &theta));
    }
    // Text form names region and law, then ẑ, u and the value rounded for people: u is
    // round-off of 0 here (about 1e-16), printed as 0 with a note.
    let o = run(&["eval", s(&t.lpv), "--z", "1,-2", "--theta", "0.3,0.7"]);
    assert!(o.status.success());
    let mut u = [0.0];
    let e = table.evaluate(&[1.0, -2.0], &[0.3, 0.7], &mut u).unwrap();
    assert!(u[0] != 0.0 && u[0].abs() < 1e-12, "{u:?}");
    let (_, value) = zhat_and_value(&table, &[1.0, -2.0], &[0.3, 0.7], &e);
    let value: f64 = value.trim_start_matches(r#","value":"#).parse().unwrap();
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        format!("piece {}  region {}  law {}", e.piece, e.region, e.law)
    );
    // By hand: A(θ) = [[0.85, 0], [0.3·0.25 + 0.7·(−0.3), 0.65]] = [[0.85, 0], [−0.135, 0.65]],
    // so ẑ = A(θ)(1, −2) = (0.85, −1.435).
    assert_eq!(lines[1], "zhat   [0.85, -1.435]   (A(θ) z + f(θ))");
    assert_eq!(lines[2], "u      [0]");
    let printed: f64 = lines[3]
        .strip_prefix("value  ")
        .and_then(|r| r.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        printed != value && (printed - value).abs() <= 5e-6 * value.abs(),
        "{} vs {value}",
        lines[3]
    );
    assert!(lines[4].contains("printed as 0") && lines[4].contains("--json"));
    // --fallback: the least-violated region's law, exit 0.
    let o = run(&[
        "eval",
        s(&t.lpv),
        "--z=100,2",
        "--theta=0.5,0.5",
        "--fallback",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = table
        .evaluate_with_fallback(&[100.0, 2.0], &[0.5, 0.5], &mut u)
        .unwrap();
    assert!(e.fallback);
    let (zhat, value) = zhat_and_value(&table, &[100.0, 2.0], &[0.5, 0.5], &e);
    assert_eq!(
        stdout(&o).trim_end(),
        format!(
            r#"{{"status":"ok",{}"region":{},"law":{},"zhat":{},"u":{}{value},"fallback":true,"violation":{},"projected":false}}"#,
            piece_field(&table, e.piece),
            e.region,
            e.law,
            json_list(&zhat),
            json_list(&u),
            serde_json::to_string(&e.violation).unwrap()
        )
    );
}

#[test]
fn eval_fallback_inputs_are_clipped_with_the_spec_or_flagged() {
    let t = tables();
    let bytes = std::fs::read(&t.lpv).unwrap();
    let table = Table::parse(&bytes).unwrap();
    // At z = (−10, 25), θ = (0.5, 0.5) the least-violated region's law gives u ≈ −11.7,
    // far below the input bound −0.5 of besselmann_lpv.toml.
    let (z, theta) = ([-10.0, 25.0], [0.5, 0.5]);
    let mut u = [0.0];
    let e = table.evaluate_with_fallback(&z, &theta, &mut u).unwrap();
    assert!(e.fallback && u[0] < -1.0, "{u:?}");
    let spec_path = spec("besselmann_lpv.toml");
    let base = [
        "eval",
        s(&t.lpv),
        "--z=-10,25",
        "--theta=0.5,0.5",
        "--fallback",
    ];
    // Without --spec: the law's input as it is, said loudly.
    let o = run(&base);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("FALLBACK"), "{text}");
    assert!(
        text.contains("NOT CLIPPED") && text.contains("--spec"),
        "{text}"
    );
    // With --spec: projected onto U = [−0.5, 1], the law's input kept in u_law.
    let mut args = base.to_vec();
    args.extend(["--spec", s(&spec_path), "--json"]);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert_eq!(v["u"], serde_json::json!([-0.5]));
    assert_eq!(v["u_law"], serde_json::json!(u));
    assert_eq!(v["projected"], serde_json::json!(true));
    args.pop();
    let text = stdout(&run(&args));
    assert!(
        text.contains("u      [-0.5]   (clipped: projected onto the input set of the spec; the law gives [-11.6819])"),
        "{text}"
    );
    // An inside point is never altered by --spec.
    let o = run(&[
        "eval",
        s(&t.lpv),
        "--z=1,-2",
        "--theta=0.3,0.7",
        "--fallback",
        "--spec",
        s(&spec_path),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert_eq!(v["fallback"], serde_json::json!(false));
    assert!(
        v.get("projected").is_none() && v.get("u_law").is_none(),
        "{v}"
    );
    // A spec the table was not built from is refused.
    assert_user_error(
        &run(&[
            "eval",
            s(&t.lpv),
            "--z=1,-2",
            "--theta=0.3,0.7",
            "--spec",
            s(&spec("besselmann_robust.toml")),
        ]),
        1,
        &["different spec", "spec hash"],
    );
}

#[test]
fn eval_batch_answers_every_line_in_order() {
    let t = tables();
    let bytes = std::fs::read(&t.robust).unwrap();
    let table = Table::parse(&bytes).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut input = String::new();
    let mut expected = Vec::new();
    for i in 0..300 {
        if i % 50 == 7 {
            // Bad lines of several kinds, each answered with its line number.
            let (line, needle) = match (i / 50) % 6 {
                0 => ("not json".to_string(), "invalid point"),
                1 => (r#"{"z":[1,2]}"#.to_string(), "missing field `theta`"),
                2 => (r#"{"z":[1,2,3],"theta":[0.5,0.5]}"#.to_string(), "nz = 2"),
                3 => (r#"{"z":[1,2],"theta":[0.9,0.9]}"#.to_string(), "simplex"),
                4 => (String::new(), "empty line"),
                _ => (
                    r#"{"z":[1e999,2],"theta":[1,0]}"#.to_string(),
                    "out of range",
                ),
            };
            input.push_str(&line);
            input.push('\n');
            expected.push(Err((i + 1, needle)));
            continue;
        }
        let z = [rng.random_range(-13.0..11.0), rng.random_range(-13.0..11.0)];
        let a: f64 = rng.random();
        let theta = [a, 1.0 - a];
        input.push_str(&format!(
            r#"{{"z":{},"theta":{}}}"#,
            json_list(&z),
            json_list(&theta)
        ));
        input.push('\n');
        expected.push(Ok(expected_line(&table, &z, &theta)));
    }
    let file = t.dir.join("batch.jsonl");
    std::fs::write(&file, &input).unwrap();
    for o in [
        run(&["eval", s(&t.robust), "--batch", s(&file)]),
        run_stdin(&["eval", s(&t.robust), "--batch", "-"], &input),
    ] {
        // Some lines are bad: exit 1 after answering all of them, summary on stderr.
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("6 of 300 lines gave an error (first: line 8)"));
        let out = stdout(&o);
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), expected.len());
        let (mut ok, mut outside) = (0, 0);
        for (line, want) in lines.iter().zip(&expected) {
            match want {
                Ok(w) => {
                    assert_eq!(line, w);
                    ok += usize::from(w.contains("\"ok\""));
                    outside += usize::from(w.contains("\"outside\""));
                }
                Err((n, needle)) => {
                    let v: serde_json::Value = serde_json::from_str(line).unwrap();
                    assert_eq!(v["status"], "error");
                    assert_eq!(v["line"], *n);
                    let msg = v["message"].as_str().unwrap();
                    assert!(msg.starts_with(&format!("line {n}: ")), "{msg}");
                    assert!(msg.contains(needle), "'{needle}' missing in {msg}");
                }
            }
        }
        assert!(ok > 50 && outside > 20, "ok {ok}, outside {outside}");
    }
    // All lines good: exit 0.
    let good: String = input
        .lines()
        .enumerate()
        .filter(|(i, _)| i % 50 != 7)
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let o = run_stdin(&["eval", s(&t.robust), "--batch", "-"], &good);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().count(), 294);
}

#[test]
fn eval_user_errors_are_one_clear_line() {
    let t = tables();
    let lpv = s(&t.lpv);
    assert_user_error(
        &run(&["eval", lpv, "--z=1,2,3", "--theta=0.5,0.5"]),
        1,
        &["--z has 3 values", "nz = 2", "give 2 numbers"],
    );
    assert_user_error(
        &run(&["eval", lpv, "--z=1,2", "--theta=1"]),
        1,
        &["--theta has 1 values", "ntheta = 2"],
    );
    assert_user_error(
        &run(&["eval", lpv, "--z=1,abc", "--theta=0.5,0.5"]),
        1,
        &["--z", "'abc' is not a number"],
    );
    assert_user_error(
        &run(&["eval", lpv, "--z=1,2", "--theta=0.7,0.7"]),
        1,
        &["--theta is off the unit simplex", "sum to 1"],
    );
    assert_user_error(
        &run(&["eval", lpv, "--z=nan,2", "--theta=0.5,0.5"]),
        1,
        &["--z contains NaN or infinity", "finite"],
    );
    assert_user_error(
        &run(&["eval", lpv, "--z=", "--theta=0.5,0.5"]),
        1,
        &["--z is empty"],
    );
    let missing = t.dir.join("no_such.bin");
    assert_user_error(
        &run(&["eval", s(&missing), "--z=1,2", "--theta=0.5,0.5"]),
        1,
        &["cannot read table", "no_such.bin", "check the path"],
    );
    assert_user_error(
        &run(&["eval", lpv, "--batch", s(&missing)]),
        1,
        &["cannot read batch file", "check the path"],
    );
    // Missing arguments are usage errors (clap, exit 2).
    let o = run(&["eval", lpv, "--z=1,2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--theta"));
}

#[test]
fn damaged_tables_are_rejected_by_every_tool() {
    let t = tables();
    let bytes = std::fs::read(&t.lpv).unwrap();
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 4;
    let flipped_path = t.dir.join("flipped.bin");
    std::fs::write(&flipped_path, &flipped).unwrap();
    let truncated_path = t.dir.join("truncated.bin");
    std::fs::write(&truncated_path, &bytes[..bytes.len() - 8]).unwrap();
    let text_path = t.dir.join("text.bin");
    std::fs::write(&text_path, "this is not a table, it is some text").unwrap();
    let out_dir = t.dir.join("never");
    for (path, needle) in [
        (&flipped_path, "checksum mismatch"),
        (&truncated_path, "truncated"),
        (&text_path, "bad magic"),
    ] {
        let p = s(path);
        let fix = "mpc-compile build";
        assert_user_error(&run(&["inspect", p]), 1, &[p, needle, fix]);
        assert_user_error(
            &run(&["eval", p, "--z=1,2", "--theta=0.5,0.5"]),
            1,
            &[p, needle, fix],
        );
        assert_user_error(&run(&["export-json", p]), 1, &[p, needle, fix]);
        assert_user_error(
            &run(&["export-c", p, "-o", s(&out_dir)]),
            1,
            &[p, needle, fix],
        );
        assert_user_error(&run(&["diff-tables", s(&t.lpv), p]), 2, &[p, needle, fix]);
    }
    assert!(!out_dir.exists(), "export-c wrote output for a bad table");
}

#[test]
fn export_json_round_trips_to_the_same_table() {
    let t = tables();
    let out = t.dir.join("lpv.json");
    let o = run(&["export-json", s(&t.lpv), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    // Stdout form is the same text.
    let o = run(&["export-json", s(&t.lpv)]);
    assert_eq!(stdout(&o), text);
    // `build` writes format version 3: schema 2 with the one piece on the whole simplex.
    let json = JsonExport::from_json_str(&text).unwrap();
    let JsonExport::Pieces(sj) = &json else {
        panic!("schema 1 for a table of format version 3")
    };
    assert_eq!(sj.schema_version, 2);
    assert_eq!(sj.format_version, 3);
    let bytes = std::fs::read(&t.lpv).unwrap();
    let sc = read_back_scheduled(&bytes).unwrap();
    assert_eq!(sj.pieces.len(), 1);
    assert_eq!(sj.pieces[0].vertices, vec![vec![1.0, 0.0], vec![0.0, 1.0]]);
    assert_eq!(sj.scheduling_tolerance, sc.scheduling_tolerance);
    let c = &sc.pieces[0].controller;
    let pj = &sj.pieces[0];
    assert_eq!(pj.regions.len(), c.regions.len());
    for (r, rj) in c.regions.iter().zip(&pj.regions) {
        assert_eq!(rj.a.concat(), r.h);
        assert_eq!(rj.b, r.k);
        assert_eq!(rj.law, r.law);
        let (a, b) = r.value.clone().unwrap();
        assert_eq!(rj.value_a.as_ref(), Some(&a));
        assert_eq!(rj.value_b, Some(b));
    }
    assert_eq!(pj.laws.len(), c.laws.len());
    assert_eq!(pj.laws[0].len(), c.monomials.len());
    assert_eq!(pj.laws[0][1].monomial, c.monomials[1]);
    // JSON → controller → table without tree is byte-identical to `build --no-tree`.
    let back = json.to_controller().unwrap();
    assert_eq!(back, sc);
    let encoded = write_scheduled_table_with(&back, &WriteOptions { tree: None }).unwrap();
    assert_eq!(encoded, std::fs::read(&t.lpv_seq).unwrap());
    // The regions follow solve-mplp's field names.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in ["A", "b", "value_a", "value_b", "law"] {
        assert!(v["pieces"][0]["regions"][0].get(key).is_some(), "{key}");
    }
    for key in ["vertices", "regions", "laws", "monomials"] {
        assert!(v["pieces"][0].get(key).is_some(), "{key}");
    }
    for key in [
        "A_vertices",
        "f_vertices",
        "region_tolerance",
        "scheduling_tolerance",
        "spec_hash",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }

    // Schema 1: the same controller written in format version 1 by `write_table_with`.
    let c1 = read_back(&bytes).unwrap();
    assert_eq!(&c1, c);
    let v1 = t.dir.join("lpv_v1.bin");
    std::fs::write(
        &v1,
        write_table_with(&c1, &WriteOptions::default()).unwrap(),
    )
    .unwrap();
    let text = stdout(&run(&["export-json", s(&v1)]));
    let json: TableJson = serde_json::from_str(&text).unwrap();
    assert_eq!((json.schema_version, json.format_version), (1, 1));
    assert_eq!(json.regions, pj.regions);
    assert_eq!(json.laws, pj.laws);
    let back = json.to_controller().unwrap();
    assert_eq!(back, c1);
    let encoded = write_table_with(&back, &WriteOptions { tree: None }).unwrap();
    assert_eq!(
        encoded,
        write_table_with(&c1, &WriteOptions { tree: None }).unwrap()
    );
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in ["A", "b", "value_a", "value_b", "law"] {
        assert!(v["regions"][0].get(key).is_some(), "{key}");
    }
    for key in [
        "monomials",
        "A_vertices",
        "f_vertices",
        "region_tolerance",
        "spec_hash",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
}

#[test]
fn export_c_writes_deterministic_files() {
    let t = tables();
    let d1 = t.dir.join("c1");
    let d2 = t.dir.join("c2");
    for d in [&d1, &d2] {
        let o = run(&["export-c", s(&t.lpv), "-o", s(d), "--name", "ctl"]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for f in ["ctl.h", "ctl.c"] {
        let a = std::fs::read(d1.join(f)).unwrap();
        assert!(!a.is_empty());
        assert_eq!(a, std::fs::read(d2.join(f)).unwrap(), "{f}");
    }
    let h = std::fs::read_to_string(d1.join("ctl.h")).unwrap();
    assert!(h.contains(
        "int ctl_evaluate(const double *z, const double *theta, double *u, int *region);"
    ));
    assert!(h.contains("#define CTL_OUTSIDE 1"));
    // Default name.
    let d3 = t.dir.join("c3");
    assert!(run(&["export-c", s(&t.lpv), "-o", s(&d3)]).status.success());
    assert!(d3.join("mpc_table.c").exists());
    assert_user_error(
        &run(&["export-c", s(&t.lpv), "-o", s(&d3), "--name", "9-bad"]),
        1,
        &["--name", "9-bad", "C identifier"],
    );
    // An output "directory" that is a file.
    assert_user_error(
        &run(&["export-c", s(&t.lpv), "-o", s(&t.lpv)]),
        1,
        &["cannot create output directory"],
    );
}

#[test]
fn diff_tables_reports_identity_and_differences() {
    let t = tables();
    let copy = t.dir.join("lpv_copy.bin");
    std::fs::copy(&t.lpv, &copy).unwrap();
    let o = run(&["diff-tables", s(&t.lpv), s(&copy)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("identical"));

    // Same controller, with and without tree: only the tree differs, laws agree exactly
    // (format version 3: the sections of the table's one piece).
    let o = run(&["diff-tables", s(&t.lpv), s(&t.lpv_seq), "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["identical"], false);
    let fields: Vec<&str> = v["header"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["field"].as_str().unwrap())
        .collect();
    assert_eq!(fields, ["tree_nodes", "tree_depth", "tree_leaf_entries"]);
    assert_eq!(
        v["sections"],
        serde_json::json!([
            "piece 0: tree nodes",
            "piece 0: tree planes",
            "piece 0: tree leaves"
        ])
    );
    let sm = &v["sampling"];
    assert_eq!(sm["samples"], 2000);
    assert_eq!(sm["max_u_diff"], 0.0);
    assert_eq!(sm["only_a_inside"], 0);
    assert_eq!(sm["only_b_inside"], 0);
    let total: u64 = [
        "both_inside",
        "only_a_inside",
        "only_b_inside",
        "both_outside",
        "errors",
    ]
    .iter()
    .map(|k| sm[k].as_u64().unwrap())
    .sum();
    assert_eq!(total, 2000);
    assert!(sm["both_inside"].as_u64().unwrap() > 1000);
    assert!(
        sm["both_outside"].as_u64().unwrap() > 0,
        "box margin reaches outside"
    );

    // LPV vs robust: different controllers; the reported worst point reproduces.
    let o = run(&[
        "diff-tables",
        s(&t.lpv),
        s(&t.robust),
        "--json",
        "--samples",
        "500",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let fields: Vec<&str> = v["header"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["field"].as_str().unwrap())
        .collect();
    for f in ["degree", "regions", "laws", "spec_hash"] {
        assert!(fields.contains(&f), "{f} in {fields:?}");
    }
    let at = &v["sampling"]["max_u_diff_at"];
    let vec_of = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (z, theta) = (vec_of(&at["z"]), vec_of(&at["theta"]));
    let (ba, bb) = (
        std::fs::read(&t.lpv).unwrap(),
        std::fs::read(&t.robust).unwrap(),
    );
    let (ta, tb) = (Table::parse(&ba).unwrap(), Table::parse(&bb).unwrap());
    let (mut ua, mut ub) = ([0.0], [0.0]);
    ta.evaluate(&z, &theta, &mut ua).unwrap();
    tb.evaluate(&z, &theta, &mut ub).unwrap();
    let diff = v["sampling"]["max_u_diff"].as_f64().unwrap();
    assert!(diff > 1e-3, "the controllers differ");
    assert!(((ua[0] - ub[0]).abs() - diff).abs() <= 1e-12 * diff);

    // Text form.
    let o = run(&["diff-tables", s(&t.lpv), s(&t.robust)]);
    let text = stdout(&o);
    assert!(text.contains("different") && text.contains("largest |u_A - u_B|"));
    assert!(text.contains("regions"));
    assert_user_error(
        &run(&["diff-tables", s(&t.lpv), s(&t.dir.join("missing.bin"))]),
        2,
        &["missing.bin", "check the path"],
    );
}

#[test]
fn every_tool_has_complete_help() {
    let cases: [(&str, &[&str]); 6] = [
        ("inspect", &["<TABLE>", "--json"]),
        (
            "eval",
            &[
                "<TABLE>",
                "--z",
                "--theta",
                "--batch",
                "--json",
                "--fallback",
                "--spec",
                "not clipped",
                "Exit status",
            ],
        ),
        (
            "simulate",
            &[
                "<SPEC>",
                "<TABLE>",
                "--z0",
                "--theta-const",
                "--theta-file",
                "--theta-random",
                "--steps",
                "--disturbance",
                "worst-vertex",
                "--fallback",
                "--plot",
                "Exit status: 0",
                "3 the run left the table",
            ],
        ),
        ("export-json", &["<TABLE>", "--output", "regions"]),
        (
            "export-c",
            &["<TABLE>", "--output", "--name", "Status codes"],
        ),
        (
            "diff-tables",
            &["<A>", "<B>", "--samples", "--seed", "--json", "Exit status"],
        ),
    ];
    let top = stdout(&run(&["--help"]));
    for (cmd, needles) in cases {
        assert!(top.contains(cmd), "{cmd} missing from the top-level help");
        let o = run(&[cmd, "--help"]);
        assert!(o.status.success(), "{cmd} --help");
        let help = stdout(&o);
        for n in needles {
            assert!(help.contains(n), "{cmd} --help lacks {n}:\n{help}");
        }
    }
}

#[test]
fn closed_loop_trajectory_is_written_and_plotted() {
    let t = tables();
    let csv = t.dir.join("run.csv");
    let png = t.dir.join("run.png");
    let spec_path = spec("besselmann_lpv.toml");
    let args = [
        "closed-loop",
        "--spec",
        s(&spec_path),
        "--table",
        &format!("lpv={}", s(&t.lpv)),
        "--grid",
        "3",
        "--sequences",
        "1",
        "--steps",
        "12",
        "--trajectory-out",
        s(&csv),
        "--trajectory-run",
        "4",
    ];
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "z1,z2");
    assert_eq!(lines.len(), 1 + 13, "header and z_0 … z_12");
    // Run 4 of a 3 × 3 grid over [-10, 8]² starts at the centre (-1, -1).
    let z0: Vec<f64> = lines[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(z0, vec![-1.0, -1.0]);
    let o = run(&["plot", s(&t.lpv), "-o", s(&png), "--trajectory", s(&csv)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut bad = args.to_vec();
    let n = bad.len();
    bad[n - 1] = "99";
    assert_user_error(&run(&bad), 1, &["--trajectory-run 99"]);
}

#[test]
fn solve_mplp_certify_adds_a_passed_certificate() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_certify");
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("di.json");
    let problem = crate::common::mplp_examples::double_integrator_mpc(3, false);
    std::fs::write(&input, serde_json::to_vec(&problem).unwrap()).unwrap();
    let out = dir.join("di_regions.json");
    let o = run(&["solve-mplp", s(&input), "-o", s(&out), "--certify"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("certificate PASSED"), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let regions = json["regions"].as_array().unwrap().len();
    let certificate = &json["certificate"];
    assert_eq!(certificate["regions"].as_u64(), Some(regions as u64));
    assert!(certificate["vertices"].as_u64().unwrap() >= 3 * regions as u64);
    assert!(certificate["max_primal_violation"].as_f64().unwrap() <= 1e-7);
    assert_eq!(certificate["dual_failure_count"].as_u64(), Some(0));
    // Without the flag, no certificate.
    let o = run(&["solve-mplp", s(&input), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert!(json.get("certificate").is_none());
}

// ---------------------------------------------------------------------------------------
// Tables with scheduling pieces.

use crate::common::pieces;

use mpc_compile::export::JsonExport;
use mpc_compile::table::{read_back_scheduled, write_scheduled_table_with};

/// A 3-vertex variant of Besselmann's example (N = 2) with two scheduling pieces.
const THREE_VERTEX_SPEC: &str = r#"
[problem]
name = "three_vertex_pieces"
norm = "inf"
horizon = 2
polya_degree = 1
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [
  [[0.85, 0.0], [0.25, 0.65]],
  [[0.85, 0.0], [-0.3, 0.65]],
  [[0.8, 0.1], [0.0, 0.7]],
]
B = [
  [[1.0], [-1.0]],
  [[1.0], [1.0]],
  [[1.0], [0.5]],
]

[state]
lower = [-10.0, -10.0]
upper = [8.0, 8.0]

[input]
lower = [-0.5]
upper = [1.0]

[cost]
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[0.01]]
P = [[1.0, 0.0], [0.0, 1.0]]
"#;

/// Builds the 3-vertex spec with `[scheduling]` `pieces` (or none) and returns the table.
fn build_three_vertex(name: &str, pieces: Option<&str>) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_tools_pieces");
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = THREE_VERTEX_SPEC.to_string();
    if let Some(p) = pieces {
        text.push_str(&format!("\n[scheduling]\npieces = {p}\n"));
    }
    let spec = dir.join(format!("{name}.toml"));
    std::fs::write(&spec, text).unwrap();
    let out = dir.join(format!("{name}.bin"));
    let o = run(&["build", s(&spec), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

#[test]
fn compiled_pieced_table_works_in_every_tool() {
    let table = build_three_vertex("edges", Some("[[0, 1], [1, 2]]"));
    let p = s(&table);
    let bytes = std::fs::read(&table).unwrap();
    let t = Table::parse(&bytes).unwrap();
    assert_eq!((t.format_version(), t.piece_count()), (3, 2));

    // inspect: pieces with their vertices and figures, totals.
    let o = run(&["inspect", p, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format_version"], 3);
    let ps = v["pieces"].as_array().unwrap();
    assert_eq!(ps.len(), 2);
    assert_eq!(
        ps[1]["vertices"],
        serde_json::json!([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    );
    let sum: u64 = ps.iter().map(|q| q["regions"].as_u64().unwrap()).sum();
    assert_eq!(sum, v["regions"].as_u64().unwrap());
    for (q, piece) in ps.iter().enumerate() {
        let part = t.partition(q).unwrap();
        assert_eq!(
            piece["regions"].as_u64().unwrap() as usize,
            part.region_count()
        );
        assert!(piece["tree"]["nodes"].as_u64().unwrap() > 0);
    }
    let text = stdout(&run(&["inspect", p]));
    assert!(
        text.contains("pieces          2") && text.contains("piece 1"),
        "{text}"
    );
    assert!(text.contains("vertices (0, 1, 0) (0, 0, 1)"), "{text}");

    // eval: the piece is reported, θ off the scheduling set is one clear error line.
    let (z, theta) = ([1.0, 2.0], [0.0, 0.3, 0.7]);
    let mut u = [0.0];
    let e = t.evaluate(&z, &theta, &mut u).unwrap();
    assert_eq!(e.piece, 1);
    let o = run(&["eval", p, "--z=1,2", "--theta=0,0.3,0.7"]);
    assert_eq!(
        stdout(&o).lines().next().unwrap(),
        format!("piece 1  region {}  law {}", e.region, e.law)
    );
    let o = run(&["eval", p, "--z=1,2", "--theta=0,0.3,0.7", "--json"]);
    assert_eq!(stdout(&o).trim_end(), expected_line(&t, &z, &theta));
    let o = run(&["eval", p, "--z=1,2", "--theta=0.5,0,0.5"]);
    assert_user_error(&o, 1, &["--theta", "scheduling set", "inspect"]);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut input = String::new();
    let mut want = Vec::new();
    for i in 0..300 {
        let z: Vec<f64> = (0..2).map(|_| rng.random_range(-12.0..10.0)).collect();
        let theta = if i % 3 == 0 {
            pieces::simplex_point(&mut rng, 3)
        } else {
            let q = i % 2;
            let lambda = pieces::simplex_point(&mut rng, 2);
            pieces::theta_of(&[pieces::e(q, 3), pieces::e(q + 1, 3)], &lambda)
        };
        input.push_str(&format!(
            r#"{{"z":{},"theta":{}}}"#,
            json_list(&z),
            json_list(&theta)
        ));
        input.push('\n');
        let mut u = [0.0];
        want.push(match t.evaluate(&z, &theta, &mut u) {
            Ok(e) => Some((e.piece, e.region, u[0])),
            Err(_) => None,
        });
    }
    let o = run_stdin(&["eval", p, "--batch", "-"], &input);
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 300);
    let (mut ok, mut off) = (0, 0);
    for (line, w) in lines.iter().zip(&want) {
        match w {
            Some((piece, region, u)) => {
                ok += 1;
                assert_eq!(line["status"], "ok");
                assert_eq!(line["piece"].as_u64().unwrap() as usize, *piece);
                assert_eq!(line["region"].as_u64().unwrap() as usize, *region);
                assert_eq!(line["u"][0].as_f64().unwrap(), *u);
            }
            None if line["status"] == "error" => {
                off += 1;
                assert!(line["message"].as_str().unwrap().contains("scheduling set"));
            }
            None => assert_eq!(line["status"], "outside"),
        }
    }
    assert!(
        ok > 100 && off > 30,
        "{ok} ok, {off} off the scheduling set"
    );

    // export-json: schema 2, read back into the same table bit for bit.
    let o = run(&["export-json", p]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let json = JsonExport::from_json_str(&text).unwrap();
    let JsonExport::Pieces(sj) = &json else {
        panic!("schema 1 for a pieced table")
    };
    assert_eq!(sj.schema_version, 2);
    assert_eq!(sj.pieces.len(), 2);
    assert_eq!(
        sj.pieces[0].vertices,
        vec![pieces::e(0, 3), pieces::e(1, 3)]
    );
    let c = json.to_controller().unwrap();
    assert_eq!(c, read_back_scheduled(&bytes).unwrap());
    assert_eq!(
        write_scheduled_table_with(&c, &WriteOptions::default()).unwrap(),
        bytes
    );

    // plot: one piece at a time, named in the title; out-of-range pieces are an error.
    let svg = table.with_extension("svg");
    let o = run(&["plot", p, "--piece", "1", "-o", s(&svg)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let image = std::fs::read_to_string(&svg).unwrap();
    assert!(image.contains("piece 1 of 2"), "title");
    let o = run(&["plot", p, "--piece", "2", "-o", s(&svg)]);
    assert_user_error(&o, 1, &["--piece 2", "2 scheduling pieces"]);
    let o = run(&[
        "plot",
        p,
        "--piece",
        "0",
        "--law",
        "1",
        "--theta",
        "0,0.5,0.5",
        "-o",
        s(&svg),
    ]);
    assert_user_error(&o, 1, &["--theta", "not in piece 0"]);

    // export-c: the pieced evaluation function.
    let out = table.with_extension("c_out");
    let o = run(&["export-c", p, "-o", s(&out), "--name", "edges"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let h = std::fs::read_to_string(out.join("edges.h")).unwrap();
    assert!(h.contains("edges_evaluate_piece") && h.contains("#define EDGES_PIECES 2 "));

    // diff-tables: identical to itself; against the whole-simplex table, the piece geometry
    // and the missing piece are reported.
    let o = run(&["diff-tables", p, p]);
    assert_eq!(o.status.code(), Some(0));
    let whole = build_three_vertex("whole", None);
    let o = run(&["diff-tables", p, s(&whole), "--json", "--samples", "400"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let sections: Vec<&str> = r["sections"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert!(
        sections.iter().any(|x| x.starts_with("piece 0: geometry")),
        "{sections:?}"
    );
    assert!(sections.contains(&"piece 1: only in A"), "{sections:?}");
    let fields: Vec<&str> = r["header"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["field"].as_str().unwrap())
        .collect();
    // Both tables are written in format version 3; the piece count differs.
    assert!(fields.contains(&"pieces"), "{fields:?}");
    assert!(!fields.contains(&"format_version"), "{fields:?}");
    let sampled = &r["sampling"];
    assert!(
        sampled["off_scheduling_set_a"].as_u64().unwrap() > 50,
        "{sampled}"
    );
    assert!(sampled["both_inside"].as_u64().unwrap() > 100, "{sampled}");
}

#[test]
fn hand_made_pieces_in_inspect_json_and_diff() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_tools_hand_pieces");
    std::fs::create_dir_all(&dir).unwrap();
    let c = pieces::four_pieces(3, true);
    let bytes = write_scheduled_table_with(&c, &WriteOptions::default()).unwrap();
    let path = dir.join("four.bin");
    std::fs::write(&path, &bytes).unwrap();
    let v: serde_json::Value =
        serde_json::from_slice(&run(&["inspect", s(&path), "--json"]).stdout).unwrap();
    let ps = v["pieces"].as_array().unwrap();
    assert_eq!(ps.len(), 4);
    assert_eq!(ps[2]["vertices"], serde_json::json!([[0.0, 0.0, 0.0, 1.0]]));
    assert_eq!(
        ps[3]["vertices"][2],
        serde_json::json!([0.25, 0.25, 0.25, 0.25])
    );
    assert_eq!(ps[2]["monomials"], 1);
    let total: u64 = ps.iter().map(|p| p["bytes"].as_u64().unwrap()).sum();
    assert!(total < bytes.len() as u64 && total > bytes.len() as u64 / 2);
    // JSON round trip of the hand-made controller (fractional vertices included).
    let text = stdout(&run(&["export-json", s(&path)]));
    let back = JsonExport::from_json_str(&text)
        .unwrap()
        .to_controller()
        .unwrap();
    assert_eq!(back, c);
    // A changed piece geometry is a reported difference.
    let mut moved = c.clone();
    moved.pieces.swap(0, 1);
    let other = dir.join("swapped.bin");
    std::fs::write(
        &other,
        write_scheduled_table_with(&moved, &WriteOptions::default()).unwrap(),
    )
    .unwrap();
    let o = run(&["diff-tables", s(&path), s(&other)]);
    assert_eq!(o.status.code(), Some(1));
    let text = stdout(&o);
    assert!(
        text.contains("piece 0: geometry") && text.contains("piece 1: geometry"),
        "{text}"
    );
    assert!(!text.contains("piece 2"), "{text}");
    // θ = e1 is in both edges; in the swapped table the first piece containing it is [e2, e1].
    let o = run(&[
        "eval",
        s(&other),
        "--z=0.1,0.1",
        "--theta=0,1,0,0",
        "--json",
    ]);
    let line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(line["piece"], 0);
}

/// `build` says once, in words, when a stage's Powers–Reznick bound asks for a higher Pólya
/// degree than the spec's, naming the stage and the degree from the report; and says nothing
/// when no stage does.
#[test]
fn build_says_when_the_polya_degree_is_below_the_powers_reznick_bound() {
    let dir = scratch("polya_note");
    let build = |name: &str| {
        let table = dir.join(format!("{name}.bin"));
        let report = dir.join(format!("{name}.json"));
        let o = run(&[
            "build",
            s(&spec(&format!("{name}.toml"))),
            "-o",
            s(&table),
            "--report",
            s(&report),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
        (stderr(&o), r)
    };
    let (err, report) = build("besselmann_lpv");
    let np = report["polya_degree"].as_u64().unwrap();
    let mut short = Vec::new();
    for st in report["stages"].as_array().unwrap() {
        if let Some(req) = st["powers_reznick"]["max_required_np"].as_u64() {
            if req > np {
                short.push((st["stage"].as_u64().unwrap(), req));
            }
        }
    }
    assert!(
        !short.is_empty(),
        "the Besselmann report has a stage short of Np"
    );
    assert_eq!(
        err.matches("mpc-compile: note: Pólya degree").count(),
        1,
        "{err}"
    );
    assert!(
        err.contains(&format!("Np = {np} (problem.polya_degree)")),
        "{err}"
    );
    for (stage, req) in short {
        assert!(
            err.contains(&format!("stage {stage} asks for Np >= {req}")),
            "{err}"
        );
    }
    let (err, report) = build("besselmann_robust");
    let np = report["polya_degree"].as_u64().unwrap();
    assert!(report["stages"]
        .as_array()
        .unwrap()
        .iter()
        .all(|st| st["powers_reznick"]["max_required_np"]
            .as_u64()
            .is_none_or(|r| r <= np)));
    assert!(!err.contains("Pólya degree"), "{err}");
}

/// An f32 table in export-json carries its precision and rounding certificate, and the
/// controller it describes written back with them is the stored table byte for byte;
/// diff-tables names the precision when it differs.
#[test]
fn export_json_and_diff_tables_know_the_precision() {
    let stored = crate::common::table_path("besselmann_lpv_f32.bin");
    let o = run(&["export-json", s(&stored)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let JsonExport::Pieces(sj) = JsonExport::from_json_str(&stdout(&o)).unwrap() else {
        panic!("schema 1 for a table of format version 3")
    };
    assert_eq!(sj.precision, "f32");
    let bytes = std::fs::read(&stored).unwrap();
    let t = Table::parse(&bytes).unwrap();
    assert_eq!(sj.rounding.len(), t.piece_count());
    assert_eq!(sj.rounding[0].violation, t.rounding(0).unwrap().violation);
    let back = JsonExport::Pieces(sj.clone()).to_controller().unwrap();
    let tail = mpc_compile::table::TailSections {
        precision: mpc_runtime::Precision::F32,
        rounding: Some(&sj.rounding),
        ..Default::default()
    };
    let again =
        mpc_compile::table::write_scheduled_table_tail(&back, &WriteOptions::default(), &tail)
            .unwrap();
    assert_eq!(again, bytes);
    // An f64 table: "f64" and no rounding key.
    let o = run(&[
        "export-json",
        s(&crate::common::table_path("besselmann_lpv.bin")),
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["precision"], "f64");
    assert!(v.get("rounding").is_none());
    // diff-tables: the f64 and f32 builds of one controller differ in precision.
    let o = run(&[
        "diff-tables",
        s(&crate::common::table_path("besselmann_lpv.bin")),
        s(&stored),
        "--samples",
        "0",
    ]);
    assert!(stdout(&o).contains("precision"), "{}", stdout(&o));
}
