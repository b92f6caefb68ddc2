//! Input files of `ur5-sim` under careless or hostile use (issue 25, M3 and a low item): a
//! table or URDF that is a FIFO (it hung), a device (read without end), a file far larger than
//! any table (read whole), and a URDF of 30 000 joints (7.2 GB allocated). Each is refused with
//! one line naming the file, before it is read or the model is allocated.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::scratch;

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs `ur5-sim` with stdin `[]` (for `dynamics`), killed after `secs`: a hang is a test
/// failure, not a stuck test.
fn ur5_sim_within(args: &[&str], secs: u64) -> Outcome {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ur5-sim"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    {
        use std::io::Write;
        // The command may exit before reading stdin: a broken pipe is fine.
        let mut stdin = child.stdin.take().unwrap_or_else(|| panic!("no stdin"));
        let _ = stdin.write_all(b"[]");
    }
    let mut out = child.stdout.take().unwrap_or_else(|| panic!("no stdout"));
    let mut err = child.stderr.take().unwrap_or_else(|| panic!("no stderr"));
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap_or_else(|e| panic!("{e}")) {
            break s;
        }
        if start.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("ur5-sim {args:?} did not end within {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Outcome {
        code: status.code(),
        stdout: t_out.join().unwrap_or_default(),
        stderr: t_err.join().unwrap_or_default(),
    }
}

/// Exit 1 and one stderr line `ur5-sim: error: …` containing every needle.
fn assert_refused(o: &Outcome, needles: &[&str]) {
    assert_eq!(o.code, Some(1), "stderr: {}", o.stderr);
    assert_eq!(o.stderr.trim_end().lines().count(), 1, "{}", o.stderr);
    assert!(o.stderr.starts_with("ur5-sim: error: "), "{}", o.stderr);
    for n in needles {
        assert!(o.stderr.contains(n), "{n:?} not in {}", o.stderr);
    }
}

fn mkfifo(path: &Path) {
    let made = Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap_or_else(|e| panic!("mkfifo: {e}"));
    assert!(made.success());
}

/// A copy of the stored aux16 slow and CASE 2 fast tables in a scratch directory.
fn aux16_tables(name: &str) -> PathBuf {
    let dir = scratch(&format!("hostile/{name}"));
    let stored = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tables");
    for f in ["ur5_aux16_slow.bin", "ur5_aux16_fast_case2.bin"] {
        std::fs::copy(stored.join(f), dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    dir
}

fn run_aux16(tables: &Path) -> Outcome {
    let out = tables.join("out");
    ur5_sim_within(
        &[
            "run",
            "--controller",
            "aux16",
            "--case",
            "2",
            "--out",
            &out.display().to_string(),
            "--tables",
            &tables.display().to_string(),
        ],
        30,
    )
}

#[cfg(unix)]
#[test]
fn tables_that_are_not_regular_or_too_large_are_refused_before_reading() {
    let dir = aux16_tables("tables");
    let fast = dir.join("ur5_aux16_fast_case2.bin");
    let name = fast.display().to_string();
    // A FIFO (no writer ever comes, so reading it would block forever).
    std::fs::remove_file(&fast).unwrap_or_else(|e| panic!("{e}"));
    mkfifo(&fast);
    assert_refused(&run_aux16(&dir), &[&name, "a FIFO, not a regular file"]);
    // A sparse file of 1.5 GiB (the limit is 1 GiB): refused by its size, not read.
    std::fs::remove_file(&fast).unwrap_or_else(|e| panic!("{e}"));
    std::fs::File::create(&fast)
        .and_then(|f| f.set_len(3 << 29))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_refused(
        &run_aux16(&dir),
        &[&name, "1610612736 bytes, more than the 1073741824"],
    );
    // A link to /dev/zero, which never ends: refused as a device.
    std::fs::remove_file(&fast).unwrap_or_else(|e| panic!("{e}"));
    std::os::unix::fs::symlink("/dev/zero", &fast).unwrap_or_else(|e| panic!("{e}"));
    assert_refused(&run_aux16(&dir), &[&name, "a device, not a regular file"]);
    assert!(!dir.join("out").join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_urdf_that_is_a_fifo_or_a_device_is_refused_before_reading() {
    let dir = scratch("hostile/urdf_fifo");
    let fifo = dir.join("arm.urdf");
    mkfifo(&fifo);
    let name = fifo.display().to_string();
    let o = ur5_sim_within(&["dynamics", "--urdf", &name], 20);
    assert_refused(&o, &[&name, "a FIFO, not a regular file"]);
    let o = ur5_sim_within(&["dynamics", "--urdf", "/dev/zero"], 20);
    assert_refused(&o, &["/dev/zero", "a device, not a regular file"]);
    // A file over the 16 MiB limit is refused by its size, before it is read.
    let big = dir.join("big.urdf");
    std::fs::File::create(&big)
        .and_then(|f| f.set_len(20 << 20))
        .unwrap_or_else(|e| panic!("{e}"));
    let name = big.display().to_string();
    let o = ur5_sim_within(&["dynamics", "--urdf", &name], 20);
    assert_refused(&o, &[&name, "20971520 bytes, more than the 16777216"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A serial chain of `n` revolute joints (n + 1 links), each link a unit mass.
fn chain_urdf(n: usize) -> String {
    let link = |i: usize| {
        format!(
            "  <link name=\"l{i}\"><inertial><origin xyz=\"0 0 0.05\" rpy=\"0 0 0\"/><mass value=\"1\"/>\
             <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n"
        )
    };
    let mut text = String::from("<robot name=\"chain\">\n");
    text.push_str(&link(0));
    for i in 1..=n {
        text.push_str(&link(i));
        text.push_str(&format!(
            "  <joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"0 0 0.1\" rpy=\"0 0 0\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"100\" velocity=\"3\"/></joint>\n",
            i - 1
        ));
    }
    text.push_str("</robot>\n");
    text
}

#[test]
fn a_urdf_with_too_many_joints_is_refused_before_the_model_is_allocated() {
    let dir = scratch("hostile/urdf_joints");
    // A chain within the bound is a model.
    let ok = dir.join("chain8.urdf");
    std::fs::write(&ok, chain_urdf(8)).unwrap_or_else(|e| panic!("{e}"));
    let o = ur5_sim_within(&["dynamics", "--urdf", &ok.display().to_string()], 20);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert_eq!(o.stdout.trim(), "[]");
    // 100 joints (n × n matrices) and 30 000 (7.2 GB of them) are over the joint limit.
    for n in [100, 30_000] {
        let path = dir.join(format!("chain{n}.urdf"));
        std::fs::write(&path, chain_urdf(n)).unwrap_or_else(|e| panic!("{e}"));
        let name = path.display().to_string();
        let o = ur5_sim_within(&["dynamics", "--urdf", &name], 20);
        assert_refused(
            &o,
            &[&name, &format!("{n} joints, more than the 64 accepted")],
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
