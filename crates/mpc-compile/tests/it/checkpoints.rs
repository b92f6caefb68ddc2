//! Resumable builds and builds as separate units of work, through the `mpc-compile` binary:
//! `build --work-dir` killed with SIGKILL mid-stage and `--resume`d; corrupted, truncated
//! and mismatched checkpoints ignored with a warning and recomputed; `plan` / `run-part` /
//! `merge` writing the table `build` writes, byte for byte (docs/cluster.md).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{run, scratch, spec_path, spec_text, table_path, BIN};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run and require success; returns stderr.
fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    stderr(&o)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// besselmann_lpv in `split` scheduling pieces, written to `dir`.
fn split_besselmann(dir: &Path, split: usize) -> PathBuf {
    let path = dir.join(format!("besselmann_split{split}.toml"));
    let text = format!(
        "{}\n[scheduling]\npieces = [[0, 1]]\nsplit = {split}\n",
        spec_text("besselmann_lpv.toml")
    );
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn plan_run_part_merge_writes_the_table_build_writes() {
    let dir = scratch("checkpoints/plan_merge");
    let spec = split_besselmann(&dir, 2);
    let work = dir.join("work");
    let built = dir.join("built.bin");
    ok(&["build", s(&spec), "-o", s(&built)]);

    let plan = run(&["plan", s(&spec), "--work-dir", s(&work)]);
    assert!(plan.status.success(), "{}", stderr(&plan));
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    assert_eq!(plan["horizon"], 3);
    assert_eq!(plan["pieces"], 2);
    // docs/cluster.md quotes `plan`'s output: its checkpoint format is the one `plan` prints.
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/cluster.md"),
    )
    .unwrap();
    let quoted = doc
        .split("\"checkpoint_format\": ")
        .nth(1)
        .and_then(|rest| rest.split(',').next())
        .expect("docs/cluster.md quotes checkpoint_format");
    assert_eq!(
        quoted,
        plan["checkpoint_format"].to_string(),
        "docs/cluster.md"
    );
    let stages: Vec<(u64, Option<u64>, usize)> = plan["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|st| {
            (
                st["stage"].as_u64().unwrap(),
                st["after"].as_u64(),
                st["parts"].as_array().unwrap().len(),
            )
        })
        .collect();
    // Stage 0: every piece's mpLP in its 4 × 4 grid cells (2-D parameter).
    assert_eq!(
        stages,
        vec![(2, None, 2), (1, Some(2), 2), (0, Some(1), 32)]
    );

    // Stage 1 before stage 2 is done: refused, naming the missing unit.
    let early = run(&[
        "run-part",
        s(&spec),
        "--work-dir",
        s(&work),
        "--stage",
        "1",
        "--part",
        "0",
    ]);
    assert!(!early.status.success());
    let msg = stderr(&early);
    assert!(
        msg.contains("stage 2 piece 0: no valid checkpoint") && msg.contains("run-part"),
        "{msg}"
    );
    // A part the plan does not have.
    let bad = run(&[
        "run-part",
        s(&spec),
        "--work-dir",
        s(&work),
        "--stage",
        "0",
        "--part",
        "32",
    ]);
    assert!(!bad.status.success());
    assert!(
        stderr(&bad).contains("no unit stage 0 part 32"),
        "{}",
        stderr(&bad)
    );

    // Parts of a stage in any order (here last first), stages in plan order.
    for (stage, _, parts) in &stages {
        for part in (0..*parts).rev() {
            let (st, pa) = (stage.to_string(), part.to_string());
            let args = [
                "run-part",
                s(&spec),
                "--work-dir",
                s(&work),
                "--stage",
                &st,
                "--part",
                &pa,
            ];
            // merge before the last part is there: refused, no table.
            if *stage == 0 && part == 0 {
                let merged = dir.join("early.bin");
                let o = run(&["merge", s(&spec), "--work-dir", s(&work), "-o", s(&merged)]);
                assert!(!o.status.success());
                assert!(
                    stderr(&o).contains("stage 0 piece 0: no valid checkpoint"),
                    "{}",
                    stderr(&o)
                );
                assert!(!merged.exists());
            }
            ok(&args);
            // Run again (a requeued job): nothing is computed.
            assert!(ok(&args).contains("already done"));
        }
    }
    let merged = dir.join("merged.bin");
    ok(&["merge", s(&spec), "--work-dir", s(&work), "-o", s(&merged)]);
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&built).unwrap()
    );
}

/// lpv6_np0 at Pólya degree 1: a first-stage mpLP of 22 114 rows, explored in its
/// 4 × 4 grid of cells (PARALLEL_MIN_ROWS = 5 000).
fn split_first_stage(dir: &Path) -> PathBuf {
    let path = dir.join("lpv6_np1.toml");
    let text = spec_text("lpv6_np0.toml").replace("polya_degree = 0", "polya_degree = 1");
    assert!(text.contains("polya_degree = 1"));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn grid_cells_of_a_split_first_stage_are_parts_merged_to_the_bytes_of_build() {
    let dir = scratch("checkpoints/grid_cells");
    let spec = split_first_stage(&dir);
    let built = dir.join("built.bin");
    let report = dir.join("built.json");
    ok(&["build", s(&spec), "-o", s(&built), "--report", s(&report)]);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let first = report["stages"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(first["stage"], 0);
    assert!(first["mplp_rows"].as_u64().unwrap() >= 5_000, "{first}");

    let work = dir.join("work");
    let plan = run(&["plan", s(&spec), "--work-dir", s(&work)]);
    assert!(plan.status.success(), "{}", stderr(&plan));
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    let stages = plan["stages"].as_array().unwrap();
    let first_stage = stages.last().unwrap();
    assert_eq!(first_stage["stage"], 0);
    let cells = first_stage["parts"].as_array().unwrap();
    assert_eq!(cells.len(), 16);
    for (k, cell) in cells.iter().enumerate() {
        assert_eq!(cell["part"], k);
        assert_eq!(cell["piece"], 0);
        assert_eq!(cell["cell"], k);
        assert_eq!(cell["checkpoint"], format!("stage0-piece0-part{k}.ckpt"));
    }
    for st in stages {
        for part in st["parts"].as_array().unwrap() {
            let (stage, p) = (st["stage"].to_string(), part["part"].to_string());
            let out = ok(&[
                "run-part",
                s(&spec),
                "--work-dir",
                s(&work),
                "--stage",
                &stage,
                "--part",
                &p,
            ]);
            // Every cell of a split mpLP holds some of its regions.
            if st["stage"] == 0 {
                assert!(out.contains("grid cell explored"), "{out}");
            }
            let file = part["checkpoint"].as_str().unwrap();
            assert!(work.join(file).exists(), "{file}");
        }
    }
    // Nothing of the whole first stage before merge: the cells are all there is.
    assert!(!work.join("stage0-piece0.ckpt").exists());
    let merged = dir.join("merged.bin");
    let o = ok(&["merge", s(&spec), "--work-dir", s(&work), "-o", s(&merged)]);
    assert!(o.contains("piece 0 cell 15: from checkpoint"), "{o}");
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&built).unwrap()
    );

    // `build --resume` on those cells (two of them lost): only the lost ones are
    // explored again, and the table is the same.
    std::fs::remove_file(work.join("stage0-piece0-part3.ckpt")).unwrap();
    std::fs::remove_file(work.join("stage0-piece0-part12.ckpt")).unwrap();
    let resumed = dir.join("resumed.bin");
    let o = ok(&[
        "build",
        s(&spec),
        "-o",
        s(&resumed),
        "--work-dir",
        s(&work),
        "--resume",
    ]);
    assert!(o.contains("piece 0 cell 2: from checkpoint"), "{o}");
    assert!(!o.contains("piece 0 cell 3: from checkpoint"), "{o}");
    assert!(work.join("stage0-piece0-part3.ckpt").exists());
    assert!(work.join("stage0-piece0.ckpt").exists());
    assert_eq!(
        std::fs::read(&resumed).unwrap(),
        std::fs::read(&built).unwrap()
    );
}

#[test]
fn merge_with_other_options_refuses_the_parts() {
    let dir = scratch("checkpoints/merge_options");
    let spec = spec_path("besselmann_lpv.toml");
    let work = dir.join("work");
    for stage in ["2", "1", "0"] {
        ok(&[
            "run-part",
            s(&spec),
            "--work-dir",
            s(&work),
            "--stage",
            stage,
            "--part",
            "0",
        ]);
    }
    let out = dir.join("t.bin");
    let o = run(&[
        "merge",
        s(&spec),
        "--work-dir",
        s(&work),
        "-o",
        s(&out),
        "--no-row-screening",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("written with other compile options"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn a_build_killed_mid_stage_resumes_to_the_same_bytes() {
    let dir = scratch("checkpoints/kill_resume");
    let spec = spec_path("lpv6_np0.toml");
    let work = dir.join("work");
    let table = dir.join("t.bin");
    let mut child = Command::new(BIN)
        .args(["build", s(&spec), "-o", s(&table), "--work-dir", s(&work)])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Stages run N−1 = 2, 1, 0; once stage 1 is checkpointed the build is in stage 0
    // (about 2 s of the 4 s build).
    let stage1 = work.join("stage1-piece0.ckpt");
    let started = Instant::now();
    while !stage1.exists() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no stage 1 checkpoint"
        );
        assert!(child.try_wait().unwrap().is_none(), "build ended early");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !work.join("stage0-piece0.ckpt").exists() && !table.exists(),
        "the build finished before it was killed; the test needs it killed in stage 0"
    );
    let log = ok(&[
        "build",
        s(&spec),
        "-o",
        s(&table),
        "--work-dir",
        s(&work),
        "--resume",
    ]);
    assert!(log.contains("stage 2 piece 0: from checkpoint"), "{log}");
    assert!(log.contains("stage 1 piece 0: from checkpoint"), "{log}");
    assert!(!log.contains("stage 0 piece 0: from checkpoint"), "{log}");
    assert!(!log.contains("warning"), "{log}");
    // The stored table is `build`'s (make check-tables compares them byte for byte).
    assert_eq!(
        std::fs::read(&table).unwrap(),
        std::fs::read(table_path("lpv6_np0.bin")).unwrap()
    );
}

/// Copy every file of `from` into a fresh `to`.
fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn untrusted_checkpoints_are_recomputed_with_a_warning() {
    let dir = scratch("checkpoints/untrusted");
    let spec = spec_path("besselmann_lpv.toml");
    let good = dir.join("good");
    let reference = dir.join("reference.bin");
    ok(&[
        "build",
        s(&spec),
        "-o",
        s(&reference),
        "--work-dir",
        s(&good),
    ]);
    // Checkpoints of another spec (besselmann_robust has the same stages).
    let other = dir.join("other");
    ok(&[
        "build",
        s(&spec_path("besselmann_robust.toml")),
        "-o",
        s(&dir.join("other.bin")),
        "--work-dir",
        s(&other),
    ]);
    fn read(p: &Path) -> Vec<u8> {
        std::fs::read(p).unwrap()
    }
    type Damage = Box<dyn Fn(&Path)>;
    let other_stage2 = other.join("stage2-piece0.ckpt");
    let cases: Vec<(&str, &str, Damage, &str)> = vec![
        (
            "flipped byte",
            "stage1-piece0.ckpt",
            Box::new(|w: &Path| {
                let p = w.join("stage1-piece0.ckpt");
                let mut b = read(&p);
                let i = b.len() / 2;
                b[i] ^= 0x01;
                std::fs::write(&p, b).unwrap();
            }),
            "checksum mismatch",
        ),
        (
            "truncated",
            "stage0-piece0.ckpt",
            Box::new(|w: &Path| {
                let p = w.join("stage0-piece0.ckpt");
                let b = read(&p);
                std::fs::write(&p, &b[..b.len() - 100]).unwrap();
            }),
            "checksum mismatch",
        ),
        (
            "empty",
            "stage2-piece0.ckpt",
            Box::new(|w: &Path| std::fs::write(w.join("stage2-piece0.ckpt"), b"").unwrap()),
            "not a checkpoint",
        ),
        (
            "other spec",
            "stage2-piece0.ckpt",
            Box::new(move |w: &Path| {
                std::fs::copy(&other_stage2, w.join("stage2-piece0.ckpt")).unwrap();
            }),
            "written for spec hash",
        ),
        (
            "other unit",
            "stage1-piece0.ckpt",
            Box::new(|w: &Path| {
                std::fs::copy(w.join("stage2-piece0.ckpt"), w.join("stage1-piece0.ckpt")).unwrap();
            }),
            "holds UnitKey { stage: 2",
        ),
    ];
    let dir = scratch("checkpoints/untrusted_cases");
    for (what, file, damage, reason) in cases {
        let work = dir.join(what.replace(' ', "_"));
        copy_dir(&good, &work);
        damage(&work);
        // merge trusts checkpoints only: it refuses, and writes nothing.
        let merged = work.join("merged.bin");
        let o = run(&["merge", s(&spec), "--work-dir", s(&work), "-o", s(&merged)]);
        assert!(!o.status.success(), "{what}: merge accepted it");
        assert!(stderr(&o).contains(reason), "{what}: {}", stderr(&o));
        assert!(!merged.exists(), "{what}");
        // build --resume warns, recomputes that unit, and writes the same table.
        let table = work.join("t.bin");
        let args = [
            "build",
            s(&spec),
            "-o",
            s(&table),
            "--work-dir",
            s(&work),
            "--resume",
        ];
        let log = ok(&args);
        assert!(
            log.contains("warning") && log.contains(file) && log.contains(reason),
            "{what}: {log}"
        );
        assert!(
            !log.contains(&format!("from checkpoint {}", s(&work.join(file)))),
            "{what}: {log}"
        );
        assert_eq!(read(&table), read(&reference), "{what}");
        // The unit was checkpointed again: a second resume trusts every file.
        let again = ok(&args);
        assert!(!again.contains("warning"), "{what}: {again}");
        assert_eq!(
            again.matches("from checkpoint").count(),
            3,
            "{what}: {again}"
        );
        assert_eq!(read(&table), read(&reference), "{what}");
    }
}

#[test]
fn work_dir_flags_are_checked() {
    let dir = scratch("checkpoints/flags");
    let spec = spec_path("besselmann_lpv.toml");
    let out = dir.join("t.bin");
    let o = run(&["build", s(&spec), "-o", s(&out), "--resume"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--resume needs --work-dir"),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "build",
        s(&spec),
        "-o",
        s(&out),
        "--work-dir",
        s(&dir.join("w")),
        "--export-mplp",
        s(&dir.join("m")),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--export-mplp cannot be combined"),
        "{}",
        stderr(&o)
    );
    let file = dir.join("a_file");
    std::fs::write(&file, b"x").unwrap();
    let o = run(&["build", s(&spec), "-o", s(&out), "--work-dir", s(&file)]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("a file of that name exists"),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "merge",
        s(&spec),
        "--work-dir",
        s(&dir.join("none")),
        "-o",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    assert!(!out.exists());
}

/// The header of a checkpoint as bincode writes it (format, compiler version, spec hash,
/// options hash, unit): decoded only to find where the payload starts.
type CheckpointHeader = (u32, String, [u8; 32], [u8; 32], mpc_compile::dp::UnitKey);

/// The checkpoint layout of docs/cluster.md: magic, header, payload, SHA-256 of the rest.
const CHECKPOINT_MAGIC: &[u8] = b"MPCCKPT\0";

/// `(magic + header, payload)` of a checkpoint file's bytes.
fn split_checkpoint(bytes: &[u8]) -> (Vec<u8>, Vec<u8>) {
    assert!(bytes.starts_with(CHECKPOINT_MAGIC));
    let body = &bytes[..bytes.len() - 32];
    let rest = &body[CHECKPOINT_MAGIC.len()..];
    let (_, used): (CheckpointHeader, usize) =
        bincode::serde::decode_from_slice(rest, bincode::config::standard()).unwrap();
    let head = CHECKPOINT_MAGIC.len() + used;
    (body[..head].to_vec(), body[head..].to_vec())
}

/// A checkpoint of `head` and `payload` with its digest recomputed, as a hostile or careless
/// user could write it: the envelope checks, only the payload can tell.
fn refixed_checkpoint(head: &[u8], payload: &[u8]) -> Vec<u8> {
    use sha2::Digest;
    let mut bytes = head.to_vec();
    bytes.extend_from_slice(payload);
    let digest = sha2::Sha256::digest(&bytes);
    bytes.extend_from_slice(&digest);
    bytes
}

/// Deletes the first stage's checkpoints in `work`: a resumed build then computes the first
/// stage from the stage units there (a payload used would show in the table).
fn remove_first_stage_checkpoints(work: &Path) {
    for e in std::fs::read_dir(work).unwrap() {
        let path = e.unwrap().path();
        if path
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("stage0-")
        {
            std::fs::remove_file(path).unwrap();
        }
    }
}

/// besselmann_lpv reduced to one state (same horizon, inputs and options).
const ONE_STATE_SPEC: &str = r#"
[problem]
name = "one_state"
norm = "inf"
horizon = 3
polya_degree = 1
input_degree = 1
vertex_penalty = 0.001
cost_bound = 1e4

[system]
A = [[[0.85]], [[0.65]]]
B = [[[1.0]], [[-1.0]]]

[state]
lower = [-10.0]
upper = [8.0]

[input]
lower = [-0.5]
upper = [1.0]

[cost]
Q = [[1.0]]
R = [[0.01]]
P = [[1.0]]
"#;

#[test]
fn checkpoint_payloads_with_a_recomputed_digest_are_checked_before_use() {
    use mpc_compile::dp::checkpoint::StageUnit;
    let dir = scratch("checkpoints/payloads");
    let spec = spec_path("besselmann_lpv.toml");
    let good = dir.join("good");
    let reference = dir.join("reference.bin");
    ok(&[
        "build",
        s(&spec),
        "-o",
        s(&reference),
        "--work-dir",
        s(&good),
    ]);
    let one_state = dir.join("one_state.toml");
    std::fs::write(&one_state, ONE_STATE_SPEC).unwrap();
    let one_state_work = dir.join("one_state_work");
    ok(&[
        "build",
        s(&one_state),
        "-o",
        s(&dir.join("one_state.bin")),
        "--work-dir",
        s(&one_state_work),
    ]);
    let file = "stage1-piece0.ckpt";
    let (head, payload) = split_checkpoint(&std::fs::read(good.join(file)).unwrap());
    let config = bincode::config::standard();
    let (unit, _): (StageUnit, usize) =
        bincode::serde::decode_from_slice(&payload, config).unwrap();
    let edited = |edit: &dyn Fn(&mut StageUnit)| {
        let mut u = unit.clone();
        edit(&mut u);
        bincode::serde::encode_to_vec(&u, config).unwrap()
    };
    let (_, one_state_payload) =
        split_checkpoint(&std::fs::read(one_state_work.join(file)).unwrap());
    let rows = unit.cost_to_go.feasible.b.len();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        // An nz = 1 payload under this spec's header (issue 25 M4: an index out of bounds).
        (
            "one-state payload",
            one_state_payload,
            "coefficients, expected",
        ),
        (
            "NaN in J",
            edited(&|u| u.cost_to_go.pieces[0].1 = f64::NAN),
            "not finite",
        ),
        (
            "-inf in X",
            edited(&|u| u.cost_to_go.feasible.b[0] = f64::NEG_INFINITY),
            "non-finite",
        ),
        // Values and sets a build would not have computed (M5).
        (
            "J raised",
            edited(&|u| {
                for p in &mut u.cost_to_go.pieces {
                    p.1 += 0.5;
                }
            }),
            "stage 1 piece 0",
        ),
        (
            "X shrunk",
            edited(&|u| {
                for b in &mut u.cost_to_go.feasible.b[..rows] {
                    *b *= 0.5;
                }
            }),
            "stage 1 piece 0",
        ),
    ];
    for (what, payload, reason) in cases {
        let work = dir.join(what.replace([' ', '='], "_"));
        copy_dir(&good, &work);
        std::fs::write(work.join(file), refixed_checkpoint(&head, &payload)).unwrap();
        // merge and run-part trust checkpoints only: a clear error, exit code 1, no panic.
        let merged = work.join("merged.bin");
        let o = run(&["merge", s(&spec), "--work-dir", s(&work), "-o", s(&merged)]);
        assert_eq!(o.status.code(), Some(1), "{what}: merge: {}", stderr(&o));
        assert!(
            stderr(&o).contains(file) && stderr(&o).contains(reason),
            "{what}: {}",
            stderr(&o)
        );
        assert!(!merged.exists(), "{what}");
        let o = run(&[
            "run-part",
            s(&spec),
            "--work-dir",
            s(&work),
            "--stage",
            "0",
            "--part",
            "0",
        ]);
        assert_eq!(o.status.code(), Some(1), "{what}: run-part: {}", stderr(&o));
        assert!(stderr(&o).contains(file), "{what}: {}", stderr(&o));
        // build --resume --certify warns, computes the unit again and writes the table (the
        // first stage computed from it, not resumed: a payload used would show in the table).
        remove_first_stage_checkpoints(&work);
        let table = work.join("t.bin");
        let log = ok(&[
            "build",
            s(&spec),
            "-o",
            s(&table),
            "--work-dir",
            s(&work),
            "--resume",
            "--certify",
        ]);
        assert!(
            log.contains("warning") && log.contains(file) && log.contains(reason),
            "{what}: {log}"
        );
        assert_eq!(
            std::fs::read(&table).unwrap(),
            std::fs::read(&reference).unwrap(),
            "{what}"
        );
    }
}

#[test]
fn approximate_stages_resume_within_the_tolerance_and_not_below_the_stage_lp() {
    use mpc_compile::dp::checkpoint::StageUnit;
    // Past two states every intermediate stage is an upper approximation J̃_j on an inner
    // set: its checkpoint is trusted when J̃_j is at most the spec's tolerance above the
    // stage LP rebuilt from it, never below.
    let dir = scratch("checkpoints/approximate");
    let spec = dir.join("three.toml");
    std::fs::write(
        &spec,
        format!(
            "{}\n[approximation]\ntolerance_abs = 0.01\ntolerance_rel = 0.01\n",
            crate::common::THREE_STATES
        ),
    )
    .unwrap();
    let good = dir.join("good");
    let reference = dir.join("reference.bin");
    ok(&[
        "build",
        s(&spec),
        "-o",
        s(&reference),
        "--work-dir",
        s(&good),
    ]);
    let resumed = dir.join("resumed.bin");
    let log = ok(&[
        "build",
        s(&spec),
        "-o",
        s(&resumed),
        "--work-dir",
        s(&good),
        "--resume",
    ]);
    assert!(
        !log.contains("warning") && log.contains("stage 1 piece 0: from checkpoint"),
        "{log}"
    );
    assert_eq!(
        std::fs::read(&resumed).unwrap(),
        std::fs::read(&reference).unwrap()
    );
    let file = "stage1-piece0.ckpt";
    let (head, payload) = split_checkpoint(&std::fs::read(good.join(file)).unwrap());
    let config = bincode::config::standard();
    let (unit, _): (StageUnit, usize) =
        bincode::serde::decode_from_slice(&payload, config).unwrap();
    for (what, shift) in [("J lowered", -0.05), ("J raised", 1.0)] {
        let mut u = unit.clone();
        for p in &mut u.cost_to_go.pieces {
            p.1 += shift;
        }
        let work = dir.join(what.replace(' ', "_"));
        copy_dir(&good, &work);
        let edited = bincode::serde::encode_to_vec(&u, config).unwrap();
        std::fs::write(work.join(file), refixed_checkpoint(&head, &edited)).unwrap();
        remove_first_stage_checkpoints(&work);
        let table = work.join("t.bin");
        let log = ok(&[
            "build",
            s(&spec),
            "-o",
            s(&table),
            "--work-dir",
            s(&work),
            "--resume",
        ]);
        assert!(
            log.contains("warning") && log.contains(file) && log.contains("stage LP rebuilt"),
            "{what}: {log}"
        );
        assert_eq!(
            std::fs::read(&table).unwrap(),
            std::fs::read(&reference).unwrap(),
            "{what}"
        );
    }
}
