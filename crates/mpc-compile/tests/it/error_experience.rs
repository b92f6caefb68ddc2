//! The error experience of the `mpc-compile` binary, subcommand by subcommand.
//!
//! Every error a user can cause (missing file, a directory where a file is expected, a
//! damaged table, a bad spec, an out-of-range or malformed flag, wrong dimensions, an
//! unwritable output path) must exit non-zero and print exactly ONE non-empty line on stderr
//! that names the offending file or flag, with no panic message or backtrace, even with
//! `RUST_BACKTRACE=1` set.
//!
//! What is accepted for clap's own usage errors (unknown flag, a value that does not parse
//! as the flag's type, a negative number for an unsigned flag, a missing required argument):
//! exit code 2, a first line starting with `error:`, the flag, argument or value named in the
//! message, and clap's hint `For more information, try '--help'.`, at most 8 non-empty lines
//! in all (clap puts the missing argument on its own line and may add a usage or tip line).
//! That is clap's standard format and is not reformatted by the binary.
//!
//! `--help` of every subcommand must have an about line and a description for every
//! argument and option.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use crate::common::{run, scratch as fresh_dir, BIN};

/// Subcommands this file has error cases for (a new subcommand must be added here, see
/// `error_cases_cover_every_subcommand`).
const COVERED: &[&str] = &[
    "check",
    "keygen",
    "sign",
    "verify-signature",
    "build",
    "closed-loop",
    "verify",
    "solve-mplp",
    "inspect",
    "eval",
    "simulate",
    "export-json",
    "export-c",
    "diff-tables",
    "plot",
    "plan",
    "run-part",
    "merge",
];

/// Strings that must never reach a user.
const FORBIDDEN: &[&str] = &[
    "panicked",
    "RUST_BACKTRACE",
    "stack backtrace",
    "internal error",
    "note: run with",
];

/// A tiny spec (nz = nu = 1, nθ = 2, N = 1) that compiles in well under a second, for the
/// cases that must get past compilation (unwritable outputs).
const TINY_SPEC: &str = r#"
[problem]
name = "tiny"
norm = "inf"
horizon = 1
polya_degree = 1
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e3

[system]
A = [[[0.9]], [[1.2]]]
B = [[[1.0]], [[0.5]]]

[state]
lower = [-5.0]
upper = [5.0]

[input]
lower = [-1.0]
upper = [1.0]

[cost]
Q = [[1.0]]
R = [[0.1]]
"#;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/specs")
}

/// Scratch files shared by all cases.
struct Scratch {
    dir: PathBuf,
    /// A regular file: any path below it is unwritable, also for root.
    not_a_dir: PathBuf,
    /// An existing directory given where a file is expected.
    a_dir: PathBuf,
    missing: PathBuf,
    garbage: PathBuf,
    empty: PathBuf,
    truncated: PathBuf,
    flipped: PathBuf,
    tiny_spec: PathBuf,
    bad_json: PathBuf,
    bad_mplp: PathBuf,
    good_mplp: PathBuf,
}

fn scratch() -> &'static Scratch {
    static S: OnceLock<Scratch> = OnceLock::new();
    S.get_or_init(|| {
        let dir = fresh_dir("error_experience");
        std::fs::create_dir_all(dir.join("a_dir")).unwrap();
        let write = |name: &str, bytes: &[u8]| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        let table = std::fs::read(repo("tables/besselmann_lpv.bin")).unwrap();
        let mut flipped = table.clone();
        let mid = flipped.len() / 2;
        flipped[mid] ^= 0x10;
        let mplp = r#"{"c": [1], "G": [[-1], [-1]], "w": [0, 0], "S": [[-1], [1]],
                       "A_th": [[1], [-1]], "b_th": [1, 1]}"#;
        Scratch {
            not_a_dir: write("not_a_dir.txt", b"a file, not a directory\n"),
            a_dir: dir.join("a_dir"),
            missing: dir.join("missing.bin"),
            garbage: write("garbage.bin", b"this is not a table at all\n"),
            empty: write("empty.bin", b""),
            truncated: write("truncated.bin", &table[..table.len() / 3]),
            flipped: write("flipped.bin", &flipped),
            tiny_spec: write("tiny.toml", TINY_SPEC.as_bytes()),
            bad_json: write("bad.json", b"{\"c\": [1, "),
            bad_mplp: write("bad_mplp.json", mplp.replace("[0, 0]", "[0]").as_bytes()),
            good_mplp: write("good_mplp.json", mplp.as_bytes()),
            dir,
        }
    })
}

fn p(path: &Path) -> String {
    path.display().to_string()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// What a case must produce.
enum Expect {
    /// Non-zero exit, exactly one stderr line containing every needle.
    User(Vec<String>),
    /// clap usage error (see the file docs) mentioning every needle.
    Usage(Vec<String>),
}

struct Case {
    args: Vec<String>,
    expect: Expect,
}

fn user(args: &[&str], needles: &[&str]) -> Case {
    Case {
        args: args.iter().map(|s| s.to_string()).collect(),
        expect: Expect::User(needles.iter().map(|s| s.to_string()).collect()),
    }
}

fn usage(args: &[&str], needles: &[&str]) -> Case {
    Case {
        args: args.iter().map(|s| s.to_string()).collect(),
        expect: Expect::Usage(needles.iter().map(|s| s.to_string()).collect()),
    }
}

/// Checks one case; `Err` describes the failure with the full output.
fn check(case: &Case) -> Result<(), String> {
    let o = run(&case.args);
    let err = text(&o.stderr);
    // Shown with `--nocapture`, to review the wording of every message.
    println!("$ mpc-compile {}\n{err}", case.args.join(" "));
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let show = || {
        format!(
            "mpc-compile {}\n  exit {:?}\n  stderr:\n{}",
            case.args.join(" "),
            o.status.code(),
            err
        )
    };
    if o.status.success() {
        return Err(format!("succeeded, expected an error: {}", show()));
    }
    if o.status.code().is_none() {
        return Err(format!("killed by a signal: {}", show()));
    }
    if let Some(f) = FORBIDDEN.iter().find(|f| err.contains(*f)) {
        return Err(format!("stderr contains '{f}': {}", show()));
    }
    let (message, needles) = match &case.expect {
        Expect::User(needles) => {
            if lines.len() != 1 {
                return Err(format!(
                    "{} stderr lines, expected 1: {}",
                    lines.len(),
                    show()
                ));
            }
            if let Some(part) = repeated_part(lines[0]) {
                return Err(format!("'{part}' is printed twice in a row: {}", show()));
            }
            (lines[0].to_string(), needles)
        }
        Expect::Usage(needles) => {
            let ok = o.status.code() == Some(2)
                && lines.len() <= 8
                && lines.first().is_some_and(|l| l.starts_with("error:"))
                && lines.iter().any(|l| l.contains("try '--help'"));
            if !ok {
                return Err(format!("not a clap usage error: {}", show()));
            }
            (err.clone(), needles)
        }
    };
    match needles.iter().find(|n| !message.contains(n.as_str())) {
        Some(n) => Err(format!("'{n}' missing from the message: {}", show())),
        None => Ok(()),
    }
}

/// A run of `: `-separated parts that is followed by the same run ("parameter set: unbounded:
/// parameter set: unbounded"), as printed when an error and its cause both show the cause.
fn repeated_part(line: &str) -> Option<String> {
    let parts: Vec<&str> = line.split(": ").collect();
    for n in 1..=parts.len() / 2 {
        for i in 0..=parts.len() - 2 * n {
            if parts[i..i + n] == parts[i + n..i + 2 * n] {
                return Some(parts[i..i + n].join(": "));
            }
        }
    }
    None
}

/// Runs every case and reports all failures at once.
fn check_all(cases: &[Case]) {
    let failures: Vec<String> = cases.iter().filter_map(|c| check(c).err()).collect();
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n\n")
    );
}

/// Damaged or unreadable tables, as `[args before] TABLE [args after]` for every tool.
fn table_cases(before: &[&str], after: &[&str]) -> Vec<Case> {
    let s = scratch();
    let mut cases = Vec::new();
    for path in [
        &s.missing,
        &s.a_dir,
        &s.garbage,
        &s.empty,
        &s.truncated,
        &s.flipped,
    ] {
        let path = p(path);
        let mut args: Vec<&str> = before.to_vec();
        args.push(&path);
        args.extend_from_slice(after);
        cases.push(user(&args, &[&path]));
    }
    cases
}

#[test]
fn build_errors() {
    let s = scratch();
    let out = p(&s.dir.join("out.bin"));
    let tiny = p(&s.tiny_spec);
    let mut cases = vec![
        user(
            &["build", &p(&s.missing), "-o", &out],
            &[&p(&s.missing), "check the path"],
        ),
        user(
            &["build", &p(&s.a_dir), "-o", &out],
            &[&p(&s.a_dir), "directory"],
        ),
        // A binary file given as the spec.
        user(
            &["build", &p(&repo("tables/besselmann_lpv.bin")), "-o", &out],
            &["besselmann_lpv.bin", "UTF-8"],
        ),
        // Unwritable outputs: the compile succeeds, the write must fail cleanly.
        user(
            &["build", &tiny, "-o", "/nonexistent/dir/x.bin"],
            &["cannot write '/nonexistent/dir/x.bin'", "directory exists"],
        ),
        user(
            &["build", &tiny, "-o", &p(&s.not_a_dir.join("x.bin"))],
            &["not_a_dir.txt"],
        ),
        user(&["build", &tiny, "-o", &p(&s.a_dir)], &[&p(&s.a_dir)]),
        user(
            &[
                "build",
                &tiny,
                "-o",
                &out,
                "--report",
                &p(&s.not_a_dir.join("r.json")),
            ],
            &["not_a_dir.txt"],
        ),
        user(
            &[
                "build",
                &tiny,
                "-o",
                &out,
                "--export-mplp",
                &p(&s.not_a_dir.join("mplps")),
            ],
            &["not_a_dir.txt"],
        ),
        // A stage larger than the row limit is refused before it is built.
        user(
            &["build", &tiny, "-o", &out, "--max-stage-rows", "10"],
            &["tiny", "Pólya rows before reduction", "--max-stage-rows"],
        ),
        usage(
            &["build", &tiny, "-o", &out, "--max-stage-rows", "many"],
            &["--max-stage-rows"],
        ),
        usage(&["build", &tiny], &["--output"]),
        usage(
            &["build", &tiny, "-o", &out, "--no-such-flag"],
            &["--no-such-flag"],
        ),
    ];
    // Every bad-spec fixture: one line naming the fixture file.
    let mut fixtures: Vec<PathBuf> = std::fs::read_dir(fixture_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    fixtures.sort();
    assert!(fixtures.len() >= 10, "fixtures not found");
    for f in &fixtures {
        let name = f.file_name().unwrap().to_str().unwrap();
        cases.push(user(&["build", &p(f), "-o", &out], &[name]));
    }
    check_all(&cases);
    assert!(
        !s.dir.join("out.bin").exists(),
        "a failed build left an output"
    );
}

#[test]
fn verify_errors() {
    let s = scratch();
    let spec = p(&repo("tables/specs/besselmann_lpv.toml"));
    let table = p(&repo("tables/besselmann_lpv.bin"));
    let robust = p(&repo("tables/besselmann_robust.bin"));
    let bad_spec = p(&fixture_dir().join("horizon_zero.toml"));
    let mut cases = vec![
        user(&["verify", &p(&s.missing), &table], &[&p(&s.missing)]),
        user(&["verify", &p(&s.a_dir), &table], &[&p(&s.a_dir)]),
        user(&["verify", &bad_spec, &table], &["horizon_zero.toml"]),
        // A table built from another spec.
        user(
            &["verify", &spec, &robust],
            &["besselmann_robust.bin", "different spec", "rebuild"],
        ),
        user(&["verify", &spec, &table, "--samples", "0"], &["--samples"]),
        usage(&["verify", &spec, &table, "--samples", "-1"], &["'-1'"]),
        usage(
            &["verify", &spec, &table, "--samples", "many"],
            &["--samples"],
        ),
        usage(&["verify", &spec, &table, "--seed", "-3"], &["'-3'"]),
        usage(&["verify", &spec], &["<TABLE>"]),
    ];
    cases.extend(table_cases(&["verify", &spec], &["--samples", "1"]));
    check_all(&cases);
}

#[test]
fn solve_mplp_errors() {
    let s = scratch();
    let out = p(&s.dir.join("regions.json"));
    let cases = vec![
        user(
            &["solve-mplp", &p(&s.missing), "-o", &out],
            &[&p(&s.missing)],
        ),
        user(&["solve-mplp", &p(&s.a_dir), "-o", &out], &[&p(&s.a_dir)]),
        user(
            &["solve-mplp", &p(&s.garbage), "-o", &out],
            &["garbage.bin"],
        ),
        user(&["solve-mplp", &p(&s.bad_json), "-o", &out], &["bad.json"]),
        user(
            &["solve-mplp", &p(&s.bad_mplp), "-o", &out],
            &["bad_mplp.json", "w"],
        ),
        user(
            &[
                "solve-mplp",
                &p(&s.good_mplp),
                "-o",
                "/nonexistent/dir/x.json",
            ],
            &["/nonexistent/dir/x.json"],
        ),
        user(
            &[
                "solve-mplp",
                &p(&s.good_mplp),
                "-o",
                &p(&s.not_a_dir.join("x.json")),
            ],
            &["not_a_dir.txt"],
        ),
        usage(&["solve-mplp", &p(&s.good_mplp)], &["--output"]),
    ];
    check_all(&cases);
}

#[test]
fn inspect_errors() {
    let mut cases = table_cases(&["inspect"], &[]);
    cases.push(usage(&["inspect"], &["<TABLE>"]));
    cases.push(usage(&["inspect", "a", "b"], &["b"]));
    check_all(&cases);
}

#[test]
fn eval_errors() {
    let s = scratch();
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let mut cases = table_cases(&["eval"], &["--z=0,0", "--theta=0.5,0.5"]);
    cases.extend([
        // Wrong dimensions and values: nz = 2, nθ = 2.
        user(&["eval", &t, "--z=1", "--theta=0.5,0.5"], &["--z", "2"]),
        user(&["eval", &t, "--z=1,2,3", "--theta=0.5,0.5"], &["--z", "2"]),
        user(&["eval", &t, "--z=1,2", "--theta=1"], &["--theta", "2"]),
        user(&["eval", &t, "--z=NaN,0", "--theta=0.5,0.5"], &["--z"]),
        user(&["eval", &t, "--z=inf,0", "--theta=0.5,0.5"], &["--z"]),
        user(&["eval", &t, "--z=0,0", "--theta=NaN,0.5"], &["--theta"]),
        user(&["eval", &t, "--z=a,0", "--theta=0.5,0.5"], &["--z", "'a'"]),
        user(&["eval", &t, "--z=", "--theta=0.5,0.5"], &["--z"]),
        user(&["eval", &t, "--z=1,,2", "--theta=0.5,0.5"], &["--z"]),
        user(
            &["eval", &t, "--z=0,0", "--theta=-0.5,1.5"],
            &["--theta", "simplex"],
        ),
        user(
            &["eval", &t, "--z=0,0", "--theta=0.5,0.6"],
            &["--theta", "simplex"],
        ),
        user(&["eval", &t, "--batch", &p(&s.missing)], &[&p(&s.missing)]),
        user(&["eval", &t, "--batch", &p(&s.a_dir)], &[&p(&s.a_dir)]),
        usage(&["eval", &t, "--z=0,0"], &["--theta"]),
        usage(&["eval", &t], &["--z"]),
        usage(
            &["eval", &t, "--z=0,0", "--theta=0.5,0.5", "--batch", "-"],
            &["--batch"],
        ),
    ]);
    check_all(&cases);
}

#[test]
fn export_json_errors() {
    let s = scratch();
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let mut cases = table_cases(&["export-json"], &[]);
    cases.extend([
        user(
            &["export-json", &t, "-o", "/nonexistent/dir/x.json"],
            &["/nonexistent/dir/x.json"],
        ),
        user(
            &["export-json", &t, "-o", &p(&s.not_a_dir.join("x.json"))],
            &["not_a_dir.txt"],
        ),
        user(&["export-json", &t, "-o", &p(&s.a_dir)], &[&p(&s.a_dir)]),
    ]);
    check_all(&cases);
}

#[test]
fn export_c_errors() {
    let s = scratch();
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let out = p(&s.dir.join("c_out"));
    let mut cases = table_cases(&["export-c"], &["-o", &out]);
    cases.extend([
        user(
            &["export-c", &t, "-o", &p(&s.not_a_dir.join("c"))],
            &["not_a_dir.txt"],
        ),
        // The output directory is a regular file.
        user(
            &["export-c", &t, "-o", &p(&s.not_a_dir)],
            &["not_a_dir.txt"],
        ),
        user(&["export-c", &t, "-o", &out, "--name", "1bad"], &["--name"]),
        user(&["export-c", &t, "-o", &out, "--name", ""], &["--name"]),
        user(&["export-c", &t, "-o", &out, "--name", "a-b"], &["--name"]),
        usage(&["export-c", &t], &["--output"]),
    ]);
    check_all(&cases);
}

#[test]
fn diff_tables_errors() {
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let mut cases = table_cases(&["diff-tables", &t], &[]);
    cases.extend(table_cases(&["diff-tables"], &[&t]));
    cases.extend([
        usage(&["diff-tables", &t, &t, "--samples", "-5"], &["'-5'"]),
        usage(&["diff-tables", &t, &t, "--samples", "1e3"], &["--samples"]),
        usage(&["diff-tables", &t], &["<B>"]),
    ]);
    check_all(&cases);
    // An error is exit 2 (1 means "different").
    let s = scratch();
    let o = run(&["diff-tables".into(), t.clone(), p(&s.garbage)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
}

#[test]
fn closed_loop_errors() {
    let s = scratch();
    let spec = p(&repo("tables/specs/besselmann_lpv.toml"));
    let t = format!("lpv={}", p(&repo("tables/besselmann_lpv.bin")));
    let cl = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["closed-loop", "--spec", &spec, "--table", &t]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let user_v = |args: Vec<String>, needles: &[&str]| Case {
        args,
        expect: Expect::User(needles.iter().map(|s| s.to_string()).collect()),
    };
    let mut cases = vec![
        user(
            &["closed-loop", "--spec", &p(&s.missing), "--table", &t],
            &[&p(&s.missing)],
        ),
        user(
            &["closed-loop", "--spec", &p(&s.a_dir), "--table", &t],
            &[&p(&s.a_dir)],
        ),
        user(
            &[
                "closed-loop",
                "--spec",
                &p(&fixture_dir().join("horizon_zero.toml")),
                "--table",
                &t,
            ],
            &["horizon_zero.toml"],
        ),
        user(
            &["closed-loop", "--spec", &spec, "--table", "no_equals_sign"],
            &["--table"],
        ),
        user(
            &["closed-loop", "--spec", &spec, "--table", "=x.bin"],
            &["--table"],
        ),
        user_v(cl(&["--table", &t]), &["--table", "twice"]),
        user(
            &[
                "closed-loop",
                "--spec",
                &spec,
                "--table",
                &format!("clairvoyant-mpc={}", &t[4..]),
            ],
            &["--table", "reserved"],
        ),
        user_v(cl(&["--grid", "0"]), &["--grid"]),
        user_v(cl(&["--steps", "0"]), &["--steps"]),
        user_v(cl(&["--sequences", "0"]), &["--sequences"]),
        user_v(
            cl(&[
                "--grid",
                "2",
                "--steps",
                "2",
                "--sequences",
                "1",
                "--json",
                "/nonexistent/dir/x.json",
            ]),
            &["/nonexistent/dir/x.json"],
        ),
        usage(&["closed-loop", "--spec", &spec], &["--table"]),
        usage(
            &[
                "closed-loop",
                "--spec",
                &spec,
                "--table",
                &t,
                "--theta",
                "gaussian",
            ],
            &["--theta"],
        ),
        usage(
            &[
                "closed-loop",
                "--spec",
                &spec,
                "--table",
                &t,
                "--grid",
                "-1",
            ],
            &["'-1'"],
        ),
    ];
    for bad in [&s.missing, &s.a_dir, &s.garbage, &s.truncated, &s.flipped] {
        let arg = format!("x={}", p(bad));
        cases.push(user(
            &["closed-loop", "--spec", &spec, "--table", &arg],
            &[&p(bad)],
        ));
    }
    check_all(&cases);
}

#[test]
fn plot_errors() {
    let s = scratch();
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let png = p(&s.dir.join("plot.png"));
    let mut cases = table_cases(&["plot"], &["-o", &png]);
    cases.extend([
        user(
            &["plot", &t, "-o", "/nonexistent/dir/x.png"],
            &["/nonexistent/dir/x.png"],
        ),
        user(
            &["plot", &t, "-o", &p(&s.not_a_dir.join("x.svg"))],
            &["not_a_dir.txt"],
        ),
        user(&["plot", &t, "-o", &p(&s.dir.join("x.gif"))], &["x.gif"]),
        // A clap range check: clap's usage-error format.
        usage(
            &["plot", &t, "-o", &png, "--grid", "0"],
            &["--grid", "1..=2000"],
        ),
        // nu = 1: only component 1 exists.
        user(&["plot", &t, "-o", &png, "--law", "0"], &["--law"]),
        user(&["plot", &t, "-o", &png, "--law", "2"], &["--law"]),
        user(
            &["plot", &t, "-o", &png, "--law", "1", "--theta", "0.5,0.6"],
            &["--theta"],
        ),
        user(
            &["plot", &t, "-o", &png, "--law", "1", "--theta", "1"],
            &["--theta"],
        ),
        user(&["plot", &t, "-o", &png, "--slice", "1,5"], &["--slice"]),
        user(&["plot", &t, "-o", &png, "--slice", "x"], &["--slice"]),
        user(
            &["plot", &t, "-o", &png, "--trajectory", &p(&s.missing)],
            &[&p(&s.missing)],
        ),
        user(
            &["plot", &t, "-o", &png, "--trajectory", &p(&s.garbage)],
            &["garbage.bin"],
        ),
        usage(&["plot", &t], &["--output"]),
        usage(&["plot", &t, "-o", &png, "--grid", "-2"], &["'-2'"]),
    ]);
    check_all(&cases);
}

#[test]
fn check_and_signature_errors() {
    let s = scratch();
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let out = p(&s.dir.join("signed.bin"));
    let missing = p(&s.missing);
    let garbage = p(&s.garbage);
    let mut cases = table_cases(&["check"], &[]);
    cases.extend([
        user(
            &["keygen", "--out", "/nonexistent/dir/k"],
            &["/nonexistent/dir/k"],
        ),
        usage(&["keygen"], &["--out"]),
        user(&["sign", &t, "--key", &missing, "-o", &out], &[&missing]),
        user(&["sign", &t, "--key", &garbage, "-o", &out], &[&garbage]),
        user(
            &["sign", &t, "--key", &garbage, "-o", &t],
            &["is the input file"],
        ),
        usage(&["sign", &t, "-o", &out], &["--key"]),
        user(&["verify-signature", &t, "--key", &missing], &[&missing]),
        user(&["verify-signature", &t, "--key", &garbage], &[&garbage]),
        usage(&["verify-signature", &t], &["--key"]),
    ]);
    check_all(&cases);
}

#[test]
fn plan_run_part_and_merge_errors() {
    let s = scratch();
    let spec = p(&repo("tables/specs/besselmann_lpv.toml"));
    let missing = p(&s.missing);
    let work = s.dir.join("work");
    let w = p(&work);
    let table = p(&s.dir.join("t.bin"));
    let cases = vec![
        user(&["plan", &missing, "--work-dir", &w], &[&missing]),
        user(
            &["plan", &spec, "--work-dir", "/dev/null/x"],
            &["/dev/null/x"],
        ),
        usage(&["plan", &spec], &["--work-dir"]),
        user(
            &[
                "run-part",
                &spec,
                "--work-dir",
                &w,
                "--stage",
                "9",
                "--part",
                "0",
            ],
            &["stage 9", "mpc-compile plan"],
        ),
        // Stage 0 needs stage 1's checkpoint, which is checked against stage 2's: nothing
        // has written them yet, and the one to run first is named.
        user(
            &[
                "run-part",
                &spec,
                "--work-dir",
                &w,
                "--stage",
                "0",
                "--part",
                "0",
            ],
            &["stage 2", "run-part"],
        ),
        usage(
            &["run-part", &spec, "--work-dir", &w, "--stage", "0"],
            &["--part"],
        ),
        user(
            &["merge", &spec, "--work-dir", &w, "-o", &table],
            &["no valid checkpoint", "run-part"],
        ),
        user(
            &["merge", &spec, "--work-dir", &w, "-o", &spec],
            &["is the input file"],
        ),
        usage(&["merge", &spec, "--work-dir", &w], &["--output"]),
    ];
    check_all(&cases);
    assert!(!s.dir.join("t.bin").exists(), "merge wrote a table");
}

#[test]
fn simulate_errors() {
    let s = scratch();
    let spec = p(&repo("tables/specs/besselmann_lpv.toml"));
    let t = p(&repo("tables/besselmann_lpv.bin"));
    let other = p(&repo("tables/specs/besselmann_robust.toml"));
    let csv = p(&s.dir.join("run.csv"));
    let cases = [
        // nz = 2, nθ = 2.
        user(
            &[
                "simulate",
                &spec,
                &t,
                "--z0=1",
                "--theta-const=0.5,0.5",
                "-o",
                &csv,
            ],
            &["--z0", "2"],
        ),
        user(
            &[
                "simulate",
                &spec,
                &t,
                "--z0=0,0",
                "--theta-const=0.5,0.6",
                "-o",
                &csv,
            ],
            &["--theta", "simplex"],
        ),
        user(
            &[
                "simulate",
                &other,
                &t,
                "--z0=0,0",
                "--theta-const=0.5,0.5",
                "-o",
                &csv,
            ],
            &["hash"],
        ),
        user(
            &[
                "simulate",
                &spec,
                &p(&s.garbage),
                "--z0=0,0",
                "--theta-const=0.5,0.5",
                "-o",
                &csv,
            ],
            &[&p(&s.garbage)],
        ),
        user(
            &[
                "simulate",
                &spec,
                &t,
                "--z0=0,0",
                "--theta-file",
                &p(&s.missing),
                "-o",
                &csv,
            ],
            &[&p(&s.missing)],
        ),
        user(
            &[
                "simulate",
                &spec,
                &t,
                "--z0=0,0",
                "--theta-const=0.5,0.5",
                "-o",
                &spec,
            ],
            &["is the input file"],
        ),
        usage(&["simulate", &spec, &t, "--theta-const=0.5,0.5"], &["--z0"]),
    ];
    check_all(&cases);
    assert!(
        !s.dir.join("run.csv").exists(),
        "a refused simulate wrote its CSV"
    );
}

#[test]
fn error_cases_cover_every_subcommand() {
    for cmd in subcommands() {
        assert!(
            COVERED.contains(&cmd.as_str()),
            "subcommand '{cmd}' has no error cases in this file"
        );
    }
}

/// Subcommand names from the top-level `--help` (without `help`).
fn subcommands() -> Vec<String> {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let help = text(&o.stdout);
    let mut names = Vec::new();
    let mut in_commands = false;
    for line in help.lines() {
        if line.starts_with("Commands:") {
            in_commands = true;
            continue;
        }
        if in_commands {
            if !line.starts_with("  ") {
                break;
            }
            let name = line.split_whitespace().next().unwrap_or("");
            // A command line carries its description on the same line.
            assert!(
                line.trim_start().len() > name.len(),
                "command '{name}' has no description in --help"
            );
            if name != "help" {
                names.push(name.to_string());
            }
        }
    }
    assert!(
        names.len() >= COVERED.len(),
        "commands not found in:\n{help}"
    );
    names
}

/// Problems of one `--help` text: missing about, arguments or options without description.
fn help_problems(cmd: &str, help: &str) -> Vec<String> {
    let mut problems = Vec::new();
    let lines: Vec<&str> = help.lines().collect();
    match lines.first() {
        Some(l) if !l.trim().is_empty() && !l.starts_with("Usage:") => {}
        _ => problems.push(format!("{cmd}: no about text")),
    }
    let mut in_section = false;
    for (i, line) in lines.iter().enumerate() {
        if line.starts_with("Arguments:") || line.starts_with("Options:") {
            in_section = true;
            continue;
        }
        if !line.starts_with(' ') {
            in_section = false;
            continue;
        }
        if !in_section {
            continue;
        }
        let item = line.trim_start();
        let indent = line.len() - item.len();
        // clap indents items by 2 (`-s, --long`, `<ARG>`) or 6 (`--long` without a short form).
        let is_item = (indent == 2 || indent == 6)
            && (item.starts_with('-') || item.starts_with('<') || item.starts_with('['));
        if !is_item {
            continue;
        }
        // Name and description are separated by at least two spaces; a long name puts
        // the description on the next, deeper-indented line.
        let same_line = item
            .split_once("  ")
            .is_some_and(|(_, rest)| !rest.trim().is_empty());
        let next_line = lines.get(i + 1).is_some_and(|n| {
            let t = n.trim_start();
            n.len() - t.len() > indent + 2 && !t.is_empty()
        });
        if !(same_line || next_line) {
            problems.push(format!("{cmd}: '{item}' has no description"));
        }
    }
    problems
}

#[test]
fn every_subcommand_help_is_complete() {
    let mut problems = Vec::new();
    for cmd in subcommands() {
        let o = run(&[cmd.clone(), "--help".into()]);
        if !o.status.success() {
            problems.push(format!("{cmd} --help failed: {}", text(&o.stderr)));
            continue;
        }
        problems.extend(help_problems(&cmd, &text(&o.stdout)));
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn help_checker_detects_a_missing_description() {
    let help = "About\n\nUsage: x [OPTIONS]\n\nOptions:\n      --good <N>  Described\n      --bad\n  -h, --help  Print help\n";
    assert_eq!(
        help_problems("x", help),
        vec!["x: '--bad' has no description"]
    );
    let no_about = "Usage: x\n\nOptions:\n  -h, --help  Print help\n";
    assert_eq!(help_problems("x", no_about), vec!["x: no about text"]);
}

/// `solve-mplp` with a `c` shorter than the rows of `G` names `c` (it blamed `G[0]`).
#[test]
fn solve_mplp_names_c_when_c_is_short() {
    let s = scratch();
    let short_c = s.dir.join("short_c.json");
    std::fs::write(
        &short_c,
        r#"{"c": [1], "G": [[-1, 1], [-1, 1]], "w": [0, 0], "S": [[-1], [1]],
            "A_th": [[1], [-1]], "b_th": [1, 1]}"#,
    )
    .unwrap();
    let out = p(&s.dir.join("short_c_out.json"));
    check_all(&[user(
        &["solve-mplp", &p(&short_c), "-o", &out],
        &["short_c.json: c: expected 2 entries (one per column of G), found 1"],
    )]);
}

/// The I/O error of a missing spec is the text docs/spec.md shows: the tool prints the
/// library's text, not one of its own.
#[test]
fn spec_io_error_is_the_text_of_docs_spec_md() {
    let docs = std::fs::read_to_string(repo("docs/spec.md")).unwrap();
    let row = docs
        .lines()
        .find(|l| l.starts_with("| I/O |"))
        .expect("docs/spec.md has an I/O row in its error table");
    let example = row.split('`').nth(1).expect("a `quoted` example");
    let dir = scratch().dir.join("io_text");
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new(BIN)
        .current_dir(&dir)
        .args(["build", "missing.toml", "-o", "out.bin"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(text(&o.stderr), format!("mpc-compile: error: {example}\n"));
}

/// Failures that reach the user through a chain of causes (the command's context, the
/// file, the library error) print each cause once, on one line: a failing build (spec path →
/// compile error) and a failing mpLP solve (input path → mpLP error). `check` also refuses
/// a repeated part in every other case of this file.
#[test]
fn error_causes_are_printed_once() {
    let s = scratch();
    // An approximate first stage whose region budget runs out before the tolerance.
    let spec = s.dir.join("budget.toml");
    let body = std::fs::read_to_string(repo("tables/specs/besselmann_lpv.toml")).unwrap()
        + "\n[approximation]\ntolerance_rel = 1e-6\nmax_regions = 2\n";
    std::fs::write(&spec, body).unwrap();
    let out = s.dir.join("budget.bin");
    // An LP infeasible at every parameter (its variable must have x ≥ 2 and x ≤ −2).
    let infeasible = s.dir.join("infeasible.json");
    std::fs::write(
        &infeasible,
        r#"{"c": [1], "G": [[-1], [1]], "w": [-2, -2], "S": [[0], [0]],
            "A_th": [[1], [-1]], "b_th": [1, 1]}"#,
    )
    .unwrap();
    let solved = p(&s.dir.join("infeasible_out.json"));
    check_all(&[
        user(
            &["build", &p(&spec), "-o", &p(&out)],
            &[
                "budget.toml: piece 0: approximation.max_regions = 2 reached",
                "no table written",
            ],
        ),
        user(
            &["solve-mplp", &p(&infeasible), "-o", &solved],
            &["infeasible.json: the problem is infeasible for every parameter"],
        ),
    ]);
    assert!(!out.exists(), "a failed build wrote {}", out.display());
    for (line, twice) in [
        ("a: b: c", None),
        (
            "t.toml: parameter set: unbounded: parameter set: unbounded",
            Some("parameter set: unbounded"),
        ),
        ("x: x", Some("x")),
    ] {
        assert_eq!(repeated_part(line).as_deref(), twice, "{line}");
    }
}
