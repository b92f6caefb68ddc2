//! Work estimated before work starts (issue item 2): specs whose stage LPs or parameter box
//! would take minutes and gigabytes are refused at once, with the numbers, the field to
//! change and the flag that lifts the limit. Each of these ran for minutes or aborted
//! allocating before.

use std::path::PathBuf;
use std::process::Output;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_mpc-compile");

/// A box-constrained spec with `nz` states, `ntheta` vertex systems (distinct A_j) and
/// input degree `d`; one input, N = 1.
fn spec(nz: usize, ntheta: usize, d: usize, np: usize) -> String {
    let matrix = |f: &dyn Fn(usize, usize) -> f64, rows: usize, cols: usize| {
        let rows: Vec<String> = (0..rows)
            .map(|i| {
                let r: Vec<String> = (0..cols).map(|j| format!("{:?}", f(i, j))).collect();
                format!("[{}]", r.join(", "))
            })
            .collect();
        format!("[{}]", rows.join(", "))
    };
    let list = |m: &dyn Fn(usize) -> String| {
        let v: Vec<String> = (0..ntheta).map(m).collect();
        format!("[{}]", v.join(", "))
    };
    let a = list(&|k| {
        matrix(
            &|i, j| if i == j { 0.5 + 0.01 * k as f64 } else { 0.0 },
            nz,
            nz,
        )
    });
    let b = list(&|_| matrix(&|_, _| 1.0, nz, 1));
    let q = matrix(&|i, j| if i == j { 1.0 } else { 0.0 }, nz, nz);
    let bound = |v: f64| format!("[{}]", vec![format!("{v:?}"); nz].join(", "));
    format!(
        "[problem]\nname = \"hostile\"\nnorm = \"inf\"\nhorizon = 1\npolya_degree = {np}\n\
         input_degree = {d}\nvertex_penalty = 0.001\ncost_bound = 1e3\n\n\
         [system]\nA = {a}\nB = {b}\n\n[state]\nlower = {}\nupper = {}\n\n\
         [input]\nlower = [-1.0]\nupper = [1.0]\n\n[cost]\nQ = {q}\nR = [[0.1]]\n",
        bound(-5.0),
        bound(5.0)
    )
}

fn write_spec(name: &str, text: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("work_limits");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs `build SPEC -o OUT extra…` and returns the output and its wall time.
fn build(spec: &PathBuf, extra: &[&str]) -> (Output, Duration, PathBuf) {
    let out = spec.with_extension("bin");
    let _ = std::fs::remove_file(&out);
    let t0 = Instant::now();
    let o = std::process::Command::new(BIN)
        .arg("build")
        .arg(spec)
        .arg("-o")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    (o, t0.elapsed(), out)
}

/// Refused with exit 1, one line naming the spec and every `needle`, fast, nothing written.
fn refused(spec: &PathBuf, extra: &[&str], needles: &[&str]) {
    let (o, took, out) = build(spec, extra);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(&spec.display().to_string()), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing in {err}");
    }
    // Measured 0.02–0.35 s; the bound leaves room for a loaded machine.
    assert!(took < Duration::from_secs(3), "refused only after {took:?}");
    assert!(!out.exists());
}

#[test]
fn box_state_set_with_many_corners_is_refused_at_once() {
    // nz = 22: 2^22 corners, 2.8 GB after 10 s before.
    let s = write_spec("nz22", &spec(22, 1, 1, 0));
    refused(
        &s,
        &[],
        &[
            "nz = 22",
            "system.A[0]",
            "2^22 = 4194304",
            "--max-box-corners",
        ],
    );
    // The limit is the flag's: 2^3 corners refused below 8, built at 8.
    let s = write_spec("nz3", &spec(3, 1, 1, 0));
    refused(&s, &["--max-box-corners", "7"], &["2^3 = 8", "limit of 7"]);
    let (o, _, out) = build(&s, &["--max-box-corners", "8"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    // The largest flag cannot lift the memory ceiling (nz = 32, the runtime's largest:
    // 2^32 corners, 3.8 TB, which would abort in the allocator): refused before any work.
    let s = write_spec("nz32", &spec(32, 1, 1, 0));
    refused(
        &s,
        &["--max-box-corners", "18446744073709551615"],
        &["2^32 = 4294967296", "at most 16 GiB"],
    );
}

#[test]
fn many_vertices_with_degree_two_are_refused_at_once() {
    // nz = 1, nθ = 32, d = 2, N = 1: a 1 kB spec that ran for minutes at several GB.
    let s = write_spec("theta32_d2", &spec(1, 32, 2, 1));
    refused(
        &s,
        &[],
        &[
            "233376 Pólya rows",
            "1091² columns",
            "system.A",
            "problem.input_degree",
            "--max-work",
        ],
    );
    // With the work limit lifted, the memory estimate (4.2 GB) meets its own limit.
    refused(
        &s,
        &["--max-work", "1e12", "--max-memory", "2"],
        &["about 4.2 GB", "limit of 2 GB", "--max-memory"],
    );
}

#[test]
fn limits_are_the_flags() {
    // A small spec builds under the defaults and is refused under tighter limits.
    let s = write_spec("small", &spec(1, 2, 1, 1));
    let (o, _, out) = build(&s, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    refused(&s, &["--max-work", "10"], &["limit of 1e1", "--max-work"]);
    refused(
        &s,
        &["--max-memory", "1e-9"],
        &["limit of 0.000000001 GB", "--max-memory"],
    );
    for bad in ["0", "-1", "nan", "lots"] {
        let (o, _, _) = build(&s, &["--max-memory", bad]);
        assert_eq!(o.status.code(), Some(2), "--max-memory {bad}");
        let (o, _, _) = build(&s, &["--max-work", bad]);
        assert_eq!(o.status.code(), Some(2), "--max-work {bad}");
    }
}
