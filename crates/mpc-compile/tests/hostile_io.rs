//! Output and input files under careless or hostile use (issue items 1 and 3): non-regular
//! output targets, symlinks, permissions, output = input, closed stdout pipes and full disks,
//! files that are not tables, unbounded batch lines. Each failed on the code before.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_mpc-compile");

fn stored(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tables")
        .join(name)
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("hostile_io")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn export_json(table: &Path, out: &Path) -> Output {
    run(&[
        "export-json".as_ref(),
        table.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ])
}

fn one_line_error(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(needle), "{err}");
}

fn no_temp_files(d: &Path) {
    for e in std::fs::read_dir(d).unwrap() {
        let n = e.unwrap().file_name();
        assert!(
            !n.to_string_lossy().contains(".tmp."),
            "temp file left: {n:?}"
        );
    }
}

#[cfg(unix)]
#[test]
fn non_regular_outputs_are_refused_and_kept() {
    use std::os::unix::fs::FileTypeExt;
    let d = dir("nonregular");
    let t = stored("besselmann_lpv.bin");
    // A FIFO (made by mkfifo) must stay a FIFO.
    let fifo = d.join("fifo");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let o = export_json(&t, &fifo);
    one_line_error(&o, "not a regular file");
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    // A directory.
    let sub = d.join("sub");
    std::fs::create_dir(&sub).unwrap();
    one_line_error(&export_json(&t, &sub), "not a regular file");
    assert!(sub.is_dir());
    // A device, read-only for the test: /dev/null stays a character device.
    one_line_error(
        &export_json(&t, Path::new("/dev/null")),
        "not a regular file",
    );
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    no_temp_files(&d);
}

#[cfg(unix)]
#[test]
fn symlinks_are_written_through_and_permissions_kept() {
    use std::os::unix::fs::PermissionsExt;
    let d = dir("links");
    let t = stored("besselmann_lpv.bin");
    let target = d.join("target.json");
    std::fs::write(&target, "old").unwrap();
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o640)).unwrap();
    let link = d.join("link.json");
    std::os::unix::fs::symlink("target.json", &link).unwrap();
    let o = export_json(&t, &link);
    assert!(o.status.success(), "{o:?}");
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let text = std::fs::read_to_string(&target).unwrap();
    assert!(text.starts_with('{'), "target replaced through the link");
    let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o640, "permissions kept");
    // Dangling link: refused, nothing created.
    let dangling = d.join("dangling.json");
    std::os::unix::fs::symlink("missing.json", &dangling).unwrap();
    one_line_error(&export_json(&t, &dangling), "dangling symbolic link");
    assert!(!d.join("missing.json").exists());
    // Read-only file: refused, content and mode kept.
    let ro = d.join("ro.json");
    std::fs::write(&ro, "keep").unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o444)).unwrap();
    one_line_error(&export_json(&t, &ro), "read-only");
    assert_eq!(std::fs::read_to_string(&ro).unwrap(), "keep");
    assert_eq!(
        std::fs::metadata(&ro).unwrap().permissions().mode() & 0o777,
        0o444
    );
    no_temp_files(&d);
}

#[test]
fn output_equal_to_input_is_refused() {
    let d = dir("same");
    let t = d.join("t.bin");
    std::fs::copy(stored("besselmann_lpv.bin"), &t).unwrap();
    let before = std::fs::read(&t).unwrap();
    one_line_error(&export_json(&t, &t), "is the input file");
    let png = d.join("t.png");
    std::fs::copy(&t, &png).unwrap();
    let o = run(&[
        "plot".as_ref(),
        png.as_os_str(),
        "-o".as_ref(),
        png.as_os_str(),
    ]);
    one_line_error(&o, "is the input file");
    assert_eq!(std::fs::read(&png).unwrap(), before);
    // build SPEC -o SPEC and --report SPEC.
    let spec = d.join("s.toml");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tables/specs/besselmann_lpv.toml"),
        &spec,
    )
    .unwrap();
    let text = std::fs::read(&spec).unwrap();
    let o = run(&[
        "build".as_ref(),
        spec.as_os_str(),
        "-o".as_ref(),
        spec.as_os_str(),
    ]);
    one_line_error(&o, "is the input file");
    let out = d.join("o.bin");
    let o = run(&[
        "build".as_ref(),
        spec.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--report".as_ref(),
        spec.as_os_str(),
    ]);
    one_line_error(&o, "is the input file");
    assert_eq!(std::fs::read(&spec).unwrap(), text);
    assert!(!out.exists());
    assert_eq!(std::fs::read(&t).unwrap(), before);
}

#[cfg(target_os = "linux")]
#[test]
fn full_disk_on_stdout_is_a_clean_error() {
    let t = stored("besselmann_lpv.bin");
    for args in [
        vec!["inspect".into(), t.clone().into_os_string()],
        vec![
            "eval".into(),
            t.clone().into_os_string(),
            "--z".into(),
            "1,-2".into(),
            "--theta".into(),
            "0.3,0.7".into(),
        ],
        vec![
            "diff-tables".into(),
            t.clone().into_os_string(),
            t.clone().into_os_string(),
        ],
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = Command::new(BIN).args(&args).stdout(full).output().unwrap();
        let code = o.status.code();
        let expected = if args[0] == "diff-tables" { 2 } else { 1 };
        assert_eq!(code, Some(expected), "{args:?}: {o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("cannot write to standard output"), "{err}");
        assert!(!err.contains("internal error"), "{err}");
    }
}

#[test]
fn closed_stdout_pipe_is_a_clean_error() {
    let t = stored("ur5_aux16n_slow.bin");
    for cmd in ["inspect", "check"] {
        // The reader is closed before the child starts: every write gets EPIPE.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = Command::new(BIN)
            .arg(cmd)
            .arg(&t)
            .stdout(writer)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{cmd}: {o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("Broken pipe"), "{err}");
        assert!(!err.contains("internal error"), "{err}");
    }
}

#[cfg(unix)]
#[test]
fn non_tables_are_refused_before_reading_them_whole() {
    // /dev/zero never ends: the magic check must come first.
    let o = run(&["inspect".as_ref(), "/dev/zero".as_ref()]);
    one_line_error(&o, "bad magic");
    // An endless batch line is refused at the bound.
    let o = run(&[
        "eval".as_ref(),
        stored("besselmann_lpv.bin").as_os_str(),
        "--batch".as_ref(),
        "/dev/zero".as_ref(),
    ]);
    one_line_error(&o, "longer than 1048576 bytes");
}

#[test]
fn plot_value_with_values_near_f64_max_ends_with_an_error() {
    use mpc_runtime::format::{crc32, off, Section, CHECKSUM_START, DIR_ENTRY_LEN};
    let d = dir("plot_huge");
    let mut b = std::fs::read(stored("besselmann_lpv.bin")).unwrap();
    let at = off::DIRECTORY + DIR_ENTRY_LEN * Section::Values as usize;
    let o = u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
    let l = u64::from_le_bytes(b[at + 8..at + 16].try_into().unwrap()) as usize;
    let nz = 2;
    for r in 0..l / (8 * (nz + 1)) {
        let v: f64 = if r % 2 == 1 { 1e308 } else { -1e308 };
        let k = o + 8 * (r * (nz + 1) + nz);
        b[k..k + 8].copy_from_slice(&v.to_le_bytes());
    }
    let crc = crc32(&b[CHECKSUM_START..]);
    b[8..12].copy_from_slice(&crc.to_le_bytes());
    let t = d.join("huge.bin");
    std::fs::write(&t, &b).unwrap();
    let png = d.join("huge.png");
    let mut child = Command::new(BIN)
        .args([
            "plot".as_ref(),
            t.as_os_str(),
            "--value".as_ref(),
            "-o".as_ref(),
            png.as_os_str(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > std::time::Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("plot --value did not end within 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("overflows f64"), "{err}");
    assert!(!png.exists());
}

#[test]
fn huge_theta_is_printed_in_exponent_form() {
    let o = run(&[
        "eval".as_ref(),
        stored("besselmann_lpv.bin").as_os_str(),
        "--z".as_ref(),
        "1,-2".as_ref(),
        "--theta".as_ref(),
        "1e308,0.5".as_ref(),
    ]);
    one_line_error(&o, "sum 1e308)");
    assert!(
        o.stderr.len() < 200,
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A writer killed between write and rename (`kill -9`) leaves `.NAME.tmp.PID`; the next
/// write to the same output removes it when that process is gone, and keeps the temp
/// files of live writers and of other outputs.
#[cfg(target_os = "linux")]
#[test]
fn stale_temp_files_of_dead_writers_are_removed() {
    let d = dir("stale_temp");
    // A PID that was alive and is not any more: a finished child's.
    let mut child = Command::new("true").spawn().unwrap();
    child.wait().unwrap();
    let dead = child.id();
    assert!(!Path::new("/proc").join(dead.to_string()).exists());
    let live = std::process::id();
    let stale = d.join(format!(".out.json.tmp.{dead}"));
    let of_live_writer = d.join(format!(".out.json.tmp.{live}"));
    let of_other_output = d.join(format!(".other.json.tmp.{dead}"));
    let not_a_pid = d.join(".out.json.tmp.12ab");
    for f in [&stale, &of_live_writer, &of_other_output, &not_a_pid] {
        std::fs::write(f, b"partial").unwrap();
    }
    let o = export_json(&stored("besselmann_lpv.bin"), &d.join("out.json"));
    assert!(o.status.success(), "{o:?}");
    assert!(!stale.exists(), "stale temp file of a dead writer kept");
    assert!(of_live_writer.exists());
    assert!(of_other_output.exists());
    assert!(not_a_pid.exists());
}

fn digit_run(text: &str) -> usize {
    let mut longest = 0;
    let mut run = 0;
    for c in text.chars() {
        run = if c.is_ascii_digit() { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    longest
}

/// Stored values of ±1e308 (a valid checksum) must be printed in exponent form by every
/// tool that shows them, not as 309-digit numbers.
#[test]
fn huge_stored_values_are_printed_in_exponent_form() {
    use mpc_runtime::format::{crc32, off, Section, CHECKSUM_START, DIR_ENTRY_LEN};
    let d = dir("huge_values");
    let good = stored("besselmann_lpv.bin");
    let mut b = std::fs::read(&good).unwrap();
    let at = off::DIRECTORY + DIR_ENTRY_LEN * Section::Values as usize;
    let o = u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
    let l = u64::from_le_bytes(b[at + 8..at + 16].try_into().unwrap()) as usize;
    for r in 0..l / 24 {
        let v: f64 = if r % 2 == 1 { 1e308 } else { -1e308 };
        b[o + 8 * (3 * r + 2)..o + 8 * (3 * r + 3)].copy_from_slice(&v.to_le_bytes());
    }
    let crc = crc32(&b[CHECKSUM_START..]);
    b[8..12].copy_from_slice(&crc.to_le_bytes());
    let t = d.join("huge.bin");
    std::fs::write(&t, &b).unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tables/specs/besselmann_lpv.toml");
    let t = t.as_os_str();
    let calls: Vec<Vec<&std::ffi::OsStr>> = vec![
        vec!["inspect".as_ref(), t],
        vec!["inspect".as_ref(), t, "--json".as_ref()],
        vec!["check".as_ref(), t],
        vec!["diff-tables".as_ref(), t, good.as_os_str()],
        vec![
            "eval".as_ref(),
            t,
            "--z".as_ref(),
            "1,-2".as_ref(),
            "--theta".as_ref(),
            "0.5,0.5".as_ref(),
        ],
        vec![
            "eval".as_ref(),
            t,
            "--z=-9,-9".as_ref(),
            "--theta".as_ref(),
            "1e308,0".as_ref(),
        ],
        vec![
            "verify".as_ref(),
            spec.as_os_str(),
            t,
            "--samples".as_ref(),
            "20".as_ref(),
        ],
    ];
    for args in calls {
        let o = run(&args);
        for text in [&o.stdout, &o.stderr] {
            let text = String::from_utf8_lossy(text);
            assert!(digit_run(&text) < 25, "{args:?}: {text}");
        }
    }
}
