//! The runtime on an emulated Cortex-M4F, compared bit for bit with the host.
//!
//! For every case in [`CASES`] the check image of the firmware example
//! (`examples/firmware/src/bin/check`) is built with the table and with points generated here,
//! and run in QEMU (`netduinoplus2`: an STM32F405, Cortex-M4F, f64 in soft-float). Every
//! answer the image prints must equal, bit for bit, what the host runtime computes for the same
//! inputs: for `evaluate` (and `evaluate_with_fallback` after `Outside`) the piece, region, law,
//! fallback flag, the violation and u as IEEE 754 bits, or the error with its fields and u after
//! the call (which must be left unchanged). The signed case also checks that the signed table
//! is accepted and that a copy with one flipped byte is refused, with the CRC-32 left as it was
//! (by the checksum) and re-fixed (by the signature). Any difference fails the test: there is no
//! tolerance to widen.
//!
//! The image also counts the instructions of every call (QEMU `-icount shift=0`, TIM2 at one
//! count per instruction; `counter.rs` of the image); the report (printed, and written to
//! `target/tmp/firmware-qemu/report.md`) gives median and worst counts inside and outside every
//! region, image sizes and peak stack (docs/runtime.md, "On an emulated Cortex-M4F").
//!
//! Ignored by `cargo test` (it needs qemu-system-arm and the thumbv7em-none-eabihf target):
//! `make firmware-run`, part of `make test`, runs it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mpc_runtime::format::{crc32, CHECKSUM_START};
use mpc_runtime::{EvalError, Evaluation, Table, TableError};

/// The images, one per table: adding a table is one line.
const CASES: &[Case] = &[
    Case::f64("besselmann_lpv", "tables/besselmann_lpv.bin"),
    // The same controller stored in f32, evaluated with f32 arithmetic only.
    Case::f32("besselmann_lpv_f32", "tables/besselmann_lpv_f32.bin"),
    Case::f64("lpv6_np0", "tables/lpv6_np0.bin"),
    // 595 376 bytes. The aux16N slow table (1 179 704) and the exact fast CASE 2 tables
    // (1 172 400 and 2 596 896 bytes with the control-invariant terminal sets) exceed the
    // 1 MiB flash of memory-check.x; what ships is their approximate f32 form (docs/runtime.md).
    Case::f64("ur5_aux16_slow", "tables/ur5_aux16_slow.bin"),
    // Five pieces (edges of the 6-vertex simplex), nθ = 6: the pieced path on the chip.
    Case::f64("ur5_aux16_fast_case1", "tables/ur5_aux16_fast_case1.bin"),
    // The paper's controller as shipped (docs/ur5.md, "Deployment"): the aux16N slow and
    // fast CASE 2 tables, approximate, f32 and signed (26 048 + 215 008 bytes).
    Case::f32("ur5_aux16n_slow_f32", "tables/ur5_aux16n_slow_f32.bin"),
    Case::f32(
        "ur5_aux16n_fast_case2_f32",
        "tables/ur5_aux16n_fast_case2_f32.bin",
    ),
    // The firmware example's signed table under its demonstration key (feature signed-table).
    Case::signed(
        "firmware_signed",
        "crates/mpc-runtime/examples/firmware/src/table_signed.bin",
    ),
    // The f32 Besselmann table signed with the same key (feature signed-table, evaluate_f32).
    Case::signed_f32(
        "firmware_signed_f32",
        "crates/mpc-runtime/examples/firmware/src/table_f32_signed.bin",
    ),
];

/// Random points per table, before the fixed edge cases of [`special_points`].
const RANDOM_POINTS: usize = 300;
/// Wall-clock limit of one QEMU run (a run takes seconds; a hang fails the test).
const QEMU_TIMEOUT: Duration = Duration::from_secs(60);
/// u before every call, as the image sets it (a NaN; `Precision::SENTINEL` there).
const SENTINEL_BITS: u64 = 0x7FF8_0000_DEAD_BEEF;
/// The f32 sentinel of the image (`Precision::SENTINEL` for f32 there).
const SENTINEL_BITS_F32: u32 = 0x7FC0_BEEF;

/// Which evaluation API a case runs: `Table::evaluate` on f64 points, or
/// `Table::evaluate_f32` on the points rounded to f32 (bits printed with 8 digits).
#[derive(Clone, Copy, Debug)]
enum Precision {
    F64,
    F32,
}

impl Precision {
    fn bits(self) -> u32 {
        match self {
            Precision::F64 => 64,
            Precision::F32 => 32,
        }
    }

    fn encode(self, v: f64, out: &mut Vec<u8>) {
        match self {
            Precision::F64 => out.extend_from_slice(&v.to_le_bytes()),
            Precision::F32 => out.extend_from_slice(&(v as f32).to_le_bytes()),
        }
    }

    /// The lines the image must print for point `i`: E, then F after `E err Outside`.
    fn expected(self, table: &Table<'_>, i: usize, p: &Point) -> (Vec<String>, Class) {
        match self {
            Precision::F64 => {
                let nu = table.dims().nu;
                let mut u = vec![f64::from_bits(SENTINEL_BITS); nu];
                let r = table.evaluate(&p.z, &p.theta, &mut u);
                let mut lines = vec![result_line("E", i, &r, &u)];
                let class = match r {
                    Ok(_) => Class::Inside,
                    Err(EvalError::Outside { .. }) => {
                        let mut u = vec![f64::from_bits(SENTINEL_BITS); nu];
                        let r = table.evaluate_with_fallback(&p.z, &p.theta, &mut u);
                        lines.push(result_line("F", i, &r, &u));
                        Class::Outside
                    }
                    Err(_) => Class::Error,
                };
                (lines, class)
            }
            Precision::F32 => {
                let nu = table.dims().nu;
                let z: Vec<f32> = p.z.iter().map(|&v| v as f32).collect();
                let th: Vec<f32> = p.theta.iter().map(|&v| v as f32).collect();
                let sentinel = f32::from_bits(SENTINEL_BITS_F32);
                let mut u = vec![sentinel; nu];
                let r = table.evaluate_f32(&z, &th, &mut u);
                let mut lines = vec![result_line_f32("E", i, &r, &u)];
                let class = match r {
                    Ok(_) => Class::Inside,
                    Err(EvalError::Outside { .. }) => {
                        let mut u = vec![sentinel; nu];
                        let r = table.evaluate_f32_with_fallback(&z, &th, &mut u);
                        lines.push(result_line_f32("F", i, &r, &u));
                        Class::Outside
                    }
                    Err(_) => Class::Error,
                };
                (lines, class)
            }
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Case {
    name: &'static str,
    /// Path from the workspace root.
    table: &'static str,
    precision: Precision,
    /// Built with `--no-default-features --features check,signed-table`.
    signed: bool,
}

impl Case {
    const fn f64(name: &'static str, table: &'static str) -> Case {
        Case {
            name,
            table,
            precision: Precision::F64,
            signed: false,
        }
    }

    const fn f32(name: &'static str, table: &'static str) -> Case {
        Case {
            precision: Precision::F32,
            ..Case::f64(name, table)
        }
    }

    const fn signed_f32(name: &'static str, table: &'static str) -> Case {
        Case {
            signed: true,
            ..Case::f32(name, table)
        }
    }

    const fn signed(name: &'static str, table: &'static str) -> Case {
        Case {
            signed: true,
            ..Case::f64(name, table)
        }
    }
}

#[derive(Clone, Debug)]
struct Point {
    z: Vec<f64>,
    theta: Vec<f64>,
}

/// What `evaluate` made of a point on the host.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Class {
    Inside,
    Outside,
    Error,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

// ---------------------------------------------------------------------------------------------
// Points

/// SplitMix64: small, deterministic, enough for test points.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    /// Standard normal (Box–Muller).
    fn normal(&mut self) -> f64 {
        let a = 1.0 - self.unit();
        let b = self.unit();
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// FNV-1a: the seed of a case from its name, so that adding a case changes no other's points.
fn seed(name: &str) -> u64 {
    name.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3)
    })
}

fn vertices(table: &Table<'_>, p: usize) -> Vec<Vec<f64>> {
    let part = table.partition(p).expect("piece in range");
    (0..part.vertex_count())
        .map(|k| part.vertex(k).expect("vertex").iter().collect())
        .collect()
}

/// θ on piece `p`: a vertex, a point of a facet of the piece's simplex, or an interior point.
fn theta_on_piece(rng: &mut Rng, verts: &[Vec<f64>]) -> Vec<f64> {
    let n = verts.len();
    let mut lambda: Vec<f64> = (0..n).map(|_| -(1.0 - rng.unit()).ln()).collect();
    match rng.below(10) {
        0 => {
            let k = rng.below(n);
            lambda
                .iter_mut()
                .enumerate()
                .for_each(|(j, l)| *l = f64::from(j == k));
        }
        1 if n > 1 => lambda[rng.below(n)] = 0.0,
        _ => {}
    }
    let sum: f64 = lambda.iter().sum();
    let ntheta = verts[0].len();
    let mut theta = vec![0.0; ntheta];
    for (l, v) in lambda.iter().zip(verts) {
        for (t, vi) in theta.iter_mut().zip(v) {
            *t += l / sum * vi;
        }
    }
    theta
}

fn inside(table: &Table<'_>, z: &[f64], theta: &[f64]) -> bool {
    let mut u = vec![0.0; table.dims().nu];
    table.evaluate(z, theta, &mut u).is_ok()
}

/// The largest s found by bisection with s·d inside (None when 0 is not inside).
fn boundary(table: &Table<'_>, d: &[f64], theta: &[f64]) -> Option<f64> {
    let at = |s: f64| inside(table, &d.iter().map(|x| x * s).collect::<Vec<_>>(), theta);
    if !at(0.0) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..64 {
        if !at(hi) {
            break;
        }
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if at(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// Random points: θ on a random piece, z along a random direction at a random fraction of the
/// distance to the boundary of the partition along it (seven in ten inside, the others up to
/// twice that distance: outside every region), then [`special_points`].
fn generate(table: &Table<'_>, seed: u64, n: usize) -> Vec<Point> {
    let mut rng = Rng(seed);
    let nz = table.dims().nz;
    let pieces: Vec<Vec<Vec<f64>>> = (0..table.piece_count())
        .map(|p| vertices(table, p))
        .collect();
    let mut points = Vec::with_capacity(n + 8);
    for _ in 0..n {
        let piece = rng.below(pieces.len());
        let theta = theta_on_piece(&mut rng, &pieces[piece]);
        let d: Vec<f64> = (0..nz).map(|_| rng.normal()).collect();
        let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
        let d: Vec<f64> = d.iter().map(|x| x / norm).collect();
        let reach = boundary(table, &d, &theta).unwrap_or(1.0);
        let s = if rng.below(10) < 7 {
            rng.unit()
        } else {
            1.0 + rng.unit()
        };
        points.push(Point {
            z: d.iter().map(|x| x * reach * s).collect(),
            theta,
        });
    }
    points.extend(special_points(table, &pieces[0][0]));
    points
}

/// Edge cases at the first vertex v of piece 0: z = 0; θ off the simplex (1.01·v); θ with a
/// component −5e-7 (accepted, clamped and renormalised); θ at the barycentre of the simplex
/// (in no piece of a table whose pieces are faces); z NaN; z = 1e300 (overflow).
fn special_points(table: &Table<'_>, v: &[f64]) -> Vec<Point> {
    let nz = table.dims().nz;
    let ntheta = v.len();
    let at = |z: f64, theta: Vec<f64>| Point {
        z: vec![z; nz],
        theta,
    };
    let mut nudged = v.to_vec();
    if let (Some(hi), Some(lo)) = (
        (0..ntheta).find(|&i| v[i] > 0.5),
        (0..ntheta).find(|&i| v[i] == 0.0),
    ) {
        nudged[hi] += 5e-7;
        nudged[lo] -= 5e-7;
    }
    vec![
        at(0.0, v.to_vec()),
        at(0.0, v.iter().map(|x| 1.01 * x).collect()),
        at(0.0, nudged),
        at(0.0, vec![1.0 / ntheta as f64; ntheta]),
        at(f64::NAN, v.to_vec()),
        at(1e300, v.to_vec()),
    ]
}

/// The points file of the image (layout in the image's `points.rs`).
fn encode_points(precision: Precision, nz: usize, ntheta: usize, points: &[Point]) -> Vec<u8> {
    let mut b = b"MPCPTS01".to_vec();
    for v in [
        precision.bits(),
        nz as u32,
        ntheta as u32,
        points.len() as u32,
    ] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for p in points {
        for &v in p.z.iter().chain(&p.theta) {
            precision.encode(v, &mut b);
        }
    }
    b
}

// ---------------------------------------------------------------------------------------------
// The lines the image prints (grammar in its main.rs)

fn hex16(v: f64) -> String {
    format!("{:016x}", v.to_bits())
}

fn eval_error(e: &EvalError) -> String {
    match *e {
        EvalError::Length {
            what,
            expected,
            found,
        } => format!("Length {what} {expected} {found}"),
        EvalError::NonFiniteInput { what } => format!("NonFiniteInput {what}"),
        EvalError::ThetaOffSimplex { min, sum } => {
            format!("ThetaOffSimplex {} {}", hex16(min), hex16(sum))
        }
        EvalError::NonFiniteResult { what } => format!("NonFiniteResult {what}"),
        EvalError::Outside { max_violation } => format!("Outside {}", hex16(max_violation)),
        EvalError::Corrupt => "Corrupt".into(),
        EvalError::ThetaOffSchedulingSet { distance } => {
            format!("ThetaOffSchedulingSet {}", hex16(distance))
        }
        _ => "Other".into(),
    }
}

/// [`result_line`] of an f32 evaluation (violation and u as 8-digit bits).
fn result_line_f32(
    tag: &str,
    i: usize,
    r: &Result<Evaluation<f32>, EvalError>,
    u: &[f32],
) -> String {
    let mut s = format!("{tag} {i} ");
    match r {
        Ok(e) => write!(
            s,
            "ok p={} r={} l={} f={} v={:08x}",
            e.piece,
            e.region,
            e.law,
            u8::from(e.fallback),
            e.violation.to_bits()
        ),
        Err(e) => write!(s, "err {}", eval_error(e)),
    }
    .expect("write to a String");
    let u: Vec<String> = u.iter().map(|&v| format!("{:08x}", v.to_bits())).collect();
    write!(s, " u={}", u.join(",")).expect("write to a String");
    s
}

fn result_line(tag: &str, i: usize, r: &Result<Evaluation, EvalError>, u: &[f64]) -> String {
    let mut s = format!("{tag} {i} ");
    match r {
        Ok(e) => write!(
            s,
            "ok p={} r={} l={} f={} v={}",
            e.piece,
            e.region,
            e.law,
            u8::from(e.fallback),
            hex16(e.violation)
        ),
        Err(e) => write!(s, "err {}", eval_error(e)),
    }
    .expect("write to a String");
    let u: Vec<String> = u.iter().map(|&v| hex16(v)).collect();
    write!(s, " u={}", u.join(",")).expect("write to a String");
    s
}

/// As the image prints a refused table: the name, and the two sums of a checksum mismatch.
fn table_error(e: &TableError) -> String {
    match e {
        TableError::ChecksumMismatch { stored, computed } => {
            format!("ChecksumMismatch {stored:08x} {computed:08x}")
        }
        other => format!("{other:?}")
            .split([' ', '{', '('])
            .next()
            .unwrap_or_default()
            .to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// Building and running

/// qemu-system-arm (or `$QEMU_SYSTEM_ARM`), checked to run.
fn qemu() -> String {
    let q = std::env::var("QEMU_SYSTEM_ARM").unwrap_or_else(|_| "qemu-system-arm".into());
    let ok = Command::new(&q)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "{q} not found: install QEMU's system emulator for Arm (Debian/Ubuntu package \
         qemu-system-arm), or run `make firmware-run`, which tries to"
    );
    q
}

/// Writes `bytes` unless the file already holds them (the image's build script reruns when
/// the file's modification time changes).
fn write_if_changed(path: &Path, bytes: &[u8]) {
    if std::fs::read(path).ok().as_deref() != Some(bytes) {
        std::fs::write(path, bytes).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    }
}

/// Builds the check image of `case` (own target directory per case, so a second run rebuilds
/// nothing) and returns the ELF.
fn build_image(case: &Case, table: &Path, points: &Path, scratch: &Path) -> PathBuf {
    let firmware = root().join("crates/mpc-runtime/examples/firmware");
    let target_dir = scratch.join("cargo").join(case.name);
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&firmware)
        .args(["build", "--release", "--bin", "check"])
        .args(if case.signed {
            &["--no-default-features", "--features", "check,signed-table"][..]
        } else {
            &["--features", "check"][..]
        })
        .env("CARGO_TARGET_DIR", &target_dir)
        .env("MPC_FIRMWARE_TABLE", table)
        .env("MPC_FIRMWARE_POINTS", points)
        // Host flags would be wrong for the Cortex-M target.
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS");
    let out = cmd.output().expect("run cargo");
    assert!(
        out.status.success(),
        "building the check image for {} failed:\n{}",
        case.name,
        String::from_utf8_lossy(&out.stderr)
    );
    target_dir.join("thumbv7em-none-eabihf/release/check")
}

/// Runs `elf` in QEMU; the semihosting output goes to `out`. Returns the exit status.
fn run_qemu(qemu: &str, elf: &Path, out: &Path) -> Result<i32, String> {
    let _ = std::fs::remove_file(out);
    let chardev = format!("file,id=semihosting,path={}", out.display());
    let mut child = Command::new(qemu)
        .args(["-machine", "netduinoplus2", "-display", "none"])
        .args(["-monitor", "none", "-serial", "none", "-icount", "shift=0"])
        .args(["-chardev", &chardev])
        .args([
            "-semihosting-config",
            "enable=on,target=native,chardev=semihosting",
        ])
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {qemu}: {e}"))?;
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            return match status.code() {
                Some(c) => Ok(c),
                None => Err(format!("QEMU killed by a signal; stderr: {err}")),
            };
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("QEMU did not exit within {QEMU_TIMEOUT:?}"));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sizes of the sections of a 32-bit little-endian ELF file, by name.
fn elf_sections(elf: &[u8]) -> Vec<(String, u32)> {
    let u16_at = |o: usize| u16::from_le_bytes([elf[o], elf[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes(elf[o..o + 4].try_into().expect("4 bytes"));
    assert_eq!(&elf[..5], b"\x7fELF\x01", "not a 32-bit ELF file");
    let (shoff, shentsize, shnum, shstrndx) = (
        u32_at(0x20) as usize,
        u16_at(0x2E),
        u16_at(0x30),
        u16_at(0x32),
    );
    let header = |i: usize| shoff + i * shentsize;
    let strtab = u32_at(header(shstrndx) + 16) as usize;
    (0..shnum)
        .map(|i| {
            let h = header(i);
            let name_at = strtab + u32_at(h) as usize;
            let end = elf[name_at..].iter().position(|&b| b == 0).unwrap_or(0);
            let name = String::from_utf8_lossy(&elf[name_at..name_at + end]).into_owned();
            (name, u32_at(h + 20))
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The check

/// Counts of one table, for the report.
#[derive(Default)]
struct Measured {
    inside: Vec<u64>,
    outside: Vec<u64>,
    fallback: Vec<u64>,
    errors: usize,
    /// Σ over inside points of the θ check, piece location, ẑ and region location (each
    /// without the θ check it repeats) and of evaluate.
    split: [u64; 5],
    /// Counts of one soft-float dadd, dmul, ddiv, dcmplt and of a 256-byte copy.
    soft_float: Vec<(String, u64)>,
    parse: Option<u64>,
    signature: Option<u64>,
    stack: Option<u64>,
    /// Most stack one `evaluate` used (through the image's measuring wrapper).
    eval_stack: u64,
    flash: u64,
    ram_static: u64,
    table_bytes: u64,
    points_bytes: u64,
    qemu: Duration,
    build: Duration,
    /// TIM2 counts per instruction (1 under QEMU 7.2).
    counts_per_instruction: f64,
}

fn median_worst(v: &[u64]) -> String {
    if v.is_empty() {
        return "–".into();
    }
    let mut s = v.to_vec();
    s.sort_unstable();
    format!("{} / {}", s[s.len() / 2], s[s.len() - 1])
}

fn number(word: Option<&str>, line: &str) -> Result<u64, String> {
    word.and_then(|w| w.parse().ok())
        .ok_or_else(|| format!("bad line `{line}`"))
}

/// Builds and runs one case; `Err` lists what differs.
fn check_case(case: &Case, qemu: &str, scratch: &Path) -> Result<Measured, String> {
    let table_path = root().join(case.table);
    let bytes =
        std::fs::read(&table_path).unwrap_or_else(|e| panic!("read {}: {e}", table_path.display()));
    let table = Table::parse(&bytes).unwrap_or_else(|e| panic!("{}: {e}", case.table));
    let d = table.dims();
    let points = generate(&table, seed(case.name), RANDOM_POINTS);
    let points_path = scratch.join(format!("{}.points", case.name));
    let encoded = encode_points(case.precision, d.nz, d.ntheta, &points);
    write_if_changed(&points_path, &encoded);
    let t0 = Instant::now();
    let built = build_image(case, &table_path, &points_path, scratch);
    let elf = scratch.join(format!("{}.elf", case.name));
    std::fs::copy(&built, &elf).expect("copy the image");
    let mut m = Measured {
        build: t0.elapsed(),
        table_bytes: bytes.len() as u64,
        points_bytes: encoded.len() as u64,
        ..Measured::default()
    };
    image_sizes(&std::fs::read(&elf).expect("read the image"), &mut m);

    let out_path = scratch.join(format!("{}.out", case.name));
    let t0 = Instant::now();
    let status = run_qemu(qemu, &elf, &out_path).map_err(|e| format!("{}: {e}", case.name))?;
    m.qemu = t0.elapsed();
    let output = std::fs::read_to_string(&out_path).unwrap_or_default();
    let lines: Vec<&str> = output.lines().collect();
    if status != 0 || lines.last() != Some(&format!("END {}", points.len()).as_str()) {
        let tail: Vec<&str> = lines.iter().rev().take(5).rev().copied().collect();
        return Err(format!(
            "{}: image exited with status {status}; last lines:\n{}",
            case.name,
            tail.join("\n")
        ));
    }

    let mut problems = Vec::new();
    let (empty, rate) = calibration(&lines, &mut problems)?;
    m.counts_per_instruction = rate;
    let expect_d = format!(
        "D {} {} {} {} {} {}",
        table.format_version(),
        bytes.len(),
        d.nz,
        d.nu,
        d.ntheta,
        d.pieces
    );
    if !lines.contains(&expect_d.as_str()) {
        problems.push(format!("missing `{expect_d}`"));
    }
    if case.signed {
        check_signed(&bytes, &lines, &mut problems)?;
    }
    let mut expected = Vec::new();
    let mut classes = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let (lines, class) = case.precision.expected(&table, i, p);
        expected.extend(lines);
        classes.push(class);
    }
    compare_answers(&lines, &expected, &points, &mut problems);
    tally(&lines, &classes, empty, &mut m)?;
    if m.inside.len() + m.outside.len() + m.errors != points.len() {
        problems.push("not one T line per point".into());
    }
    if m.inside.is_empty() || m.outside.is_empty() {
        problems.push(format!(
            "points should fall inside and outside: {} inside, {} outside",
            m.inside.len(),
            m.outside.len()
        ));
    }
    if problems.is_empty() {
        Ok(m)
    } else {
        Err(format!("{}:\n{}", case.name, problems.join("\n")))
    }
}

/// The counter's counts per instruction, from `spin(n)` (2n instructions plus the call) at two
/// n, and the overhead of a pair of reads, to subtract. QEMU 7.2 gives exactly 1 (counter.rs of
/// the image); another rate is reported and the counts are scaled by it.
fn calibration(lines: &[&str], problems: &mut Vec<String>) -> Result<(u64, f64), String> {
    let mut empty = 0;
    let mut spins = Vec::new();
    for l in lines {
        match l.split(' ').collect::<Vec<_>>().as_slice() {
            ["C", "empty", n] => empty = number(Some(n), l)?,
            ["C", "spin", n, c, _] => spins.push((number(Some(n), l)?, number(Some(c), l)?)),
            _ => {}
        }
    }
    let rate = match spins.as_slice() {
        [(n1, c1), (n2, c2)] if n2 > n1 => (*c2 as f64 - *c1 as f64) / (2 * (n2 - n1)) as f64,
        _ => f64::NAN,
    };
    if !(rate > 0.0 && rate.is_finite()) {
        problems.push(format!("counter calibration unusable: {spins:?}"));
    }
    Ok((empty, rate))
}

/// The E and F lines of the image against the host's, in order.
fn compare_answers(
    lines: &[&str],
    expected: &[String],
    points: &[Point],
    problems: &mut Vec<String>,
) {
    let got: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.starts_with("E ") || l.starts_with("F "))
        .collect();
    if got.len() != expected.len() {
        problems.push(format!(
            "{} E/F lines, expected {}",
            got.len(),
            expected.len()
        ));
    }
    let differing: Vec<String> = got
        .iter()
        .zip(expected)
        .filter(|(g, e)| **g != e.as_str())
        .take(10)
        .map(|(g, e)| {
            let i: Option<usize> = g.split(' ').nth(1).and_then(|w| w.parse().ok());
            let p = i.and_then(|i| points.get(i));
            format!("target {g}\nhost   {e}\npoint  {p:?}")
        })
        .collect();
    if !differing.is_empty() {
        problems.push(format!("answers differ:\n{}", differing.join("\n")));
    }
}

/// Collects the counts (T, P, C and M lines) as instructions (overhead subtracted, scaled by
/// the calibrated rate), by the host's class of each point.
fn tally(lines: &[&str], classes: &[Class], empty: u64, m: &mut Measured) -> Result<(), String> {
    let rate = m.counts_per_instruction;
    for l in lines {
        let w: Vec<&str> = l.split(' ').collect();
        let count = |k: usize| -> Option<u64> {
            w.get(k)
                .and_then(|s| s.parse::<u64>().ok())
                .map(|c| (c.saturating_sub(empty) as f64 / rate).round() as u64)
        };
        match w.first() {
            Some(&"T") => {
                let i = number(w.get(1).copied(), l)? as usize;
                let eval = count(2).ok_or_else(|| format!("bad line `{l}`"))?;
                let depth = number(w.get(8).copied(), l)?;
                m.eval_stack = m.eval_stack.max(depth);
                match classes.get(i) {
                    Some(Class::Inside) => {
                        m.inside.push(eval);
                        if let (Some(t), Some(p), Some(z), Some(r)) =
                            (count(4), count(5), count(6), count(7))
                        {
                            let parts = [t, p.saturating_sub(t), z.saturating_sub(t), r, eval];
                            for (s, v) in m.split.iter_mut().zip(parts) {
                                *s += v;
                            }
                        }
                    }
                    Some(Class::Outside) => {
                        m.outside.push(eval);
                        m.fallback.extend(count(3));
                    }
                    _ => m.errors += 1,
                }
            }
            Some(&"P") => m.parse = count(2),
            Some(&"S") if w.get(1..3) == Some(&["table", "ok"][..]) => m.signature = count(3),
            Some(&"C") if w.len() == 3 && w[1] != "empty" => {
                m.soft_float.push((w[1].to_string(), count(2).unwrap_or(0)));
            }
            Some(&"M") => m.stack = w.get(2).and_then(|s| s.parse().ok()),
            _ => {}
        }
    }
    Ok(())
}

/// Flash (vector table, code, constants) and static RAM of the image.
fn image_sizes(elf: &[u8], m: &mut Measured) {
    for (name, size) in elf_sections(elf) {
        match name.as_str() {
            ".vector_table" | ".text" | ".rodata" => m.flash += u64::from(size),
            ".data" | ".bss" => m.ram_static += u64::from(size),
            _ => {}
        }
    }
}

/// The S lines of the signed image: the table accepted, the tampered copies refused as the
/// host refuses them.
fn check_signed(bytes: &[u8], lines: &[&str], problems: &mut Vec<String>) -> Result<(), String> {
    let offset_line = lines
        .iter()
        .find(|l| l.starts_with("S tamper-offset "))
        .ok_or("no `S tamper-offset` line")?;
    let offset = number(offset_line.split(' ').nth(2), offset_line)? as usize;
    let mut tampered = bytes.to_vec();
    tampered[offset] ^= 0x01;
    let checksum = match Table::parse(&tampered) {
        Err(e) => format!("S tampered err Table {}", table_error(&e)),
        Ok(_) => "S tampered ok".into(),
    };
    let mut fixed = tampered.clone();
    let crc = crc32(&fixed[CHECKSUM_START..]);
    fixed[CHECKSUM_START - 4..CHECKSUM_START].copy_from_slice(&crc.to_le_bytes());
    assert!(
        Table::parse(&fixed).is_ok(),
        "the CRC-fixed copy is a valid table: only the signature can refuse it"
    );
    let signature = signature_verdict(bytes, &fixed);
    let table_line = lines
        .iter()
        .find(|l| l.starts_with("S table "))
        .ok_or("no `S table` line")?;
    if !table_line.starts_with("S table ok ") {
        problems.push(format!("signed table refused: `{table_line}`"));
    }
    for want in [checksum, signature] {
        if !lines.contains(&want.as_str()) {
            problems.push(format!("missing `{want}`"));
        }
    }
    Ok(())
}

/// The line of the CRC-fixed copy: `Invalid` from the host's own verification when this build
/// has the runtime's `signature` feature (as `make test` builds it); otherwise the one refusal a
/// valid table with a changed signed byte can get.
#[cfg(feature = "signature")]
fn signature_verdict(bytes: &[u8], fixed: &[u8]) -> String {
    use mpc_runtime::SignatureError;
    let key: [u8; 32] = Table::parse(bytes)
        .expect("signed table")
        .signature()
        .expect("signature section")
        .key_id
        .to_owned();
    assert!(Table::parse_signed(bytes, &key).is_ok());
    match Table::parse_signed(fixed, &key) {
        Err(SignatureError::Invalid) => "S tampered-crc err Invalid".into(),
        other => panic!("host verification of the CRC-fixed copy: {other:?}"),
    }
}

#[cfg(not(feature = "signature"))]
fn signature_verdict(_: &[u8], _: &[u8]) -> String {
    "S tampered-crc err Invalid".into()
}

fn report(cases: &[(&Case, Measured)]) -> String {
    let mut s = String::from(
        "| table | points in / out / err | evaluate inside: median / worst | outside: median / \
         worst | fallback: median / worst | inside, share of evaluate: θ check / piece / ẑ / \
         region / rest | parse | flash: code + table + points | RAM: static + peak stack (evaluate) | \
         QEMU |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (case, m) in cases {
        let share = |k: usize| 100.0 * m.split[k] as f64 / m.split[4].max(1) as f64;
        let rest = 100.0 - (0..4).map(share).sum::<f64>();
        // The steps are timed through the public f64 API only: an f32 image has no split.
        let split = if m.split[..4].iter().all(|&c| c == 0) {
            "–".to_string()
        } else {
            format!(
                "{:.0} / {:.0} / {:.0} / {:.0} / {:.0} %",
                share(0),
                share(1),
                share(2),
                share(3),
                rest
            )
        };
        let parse = match (m.parse, m.signature) {
            (Some(p), _) => p.to_string(),
            (None, Some(p)) => format!("{p} (parse_signed)"),
            (None, None) => "–".into(),
        };
        writeln!(
            s,
            "| {} | {} / {} / {} | {} | {} | {} | {} | {} | \
             {} + {} + {} | {} + {} ({}) | {:.1} s |",
            case.name,
            m.inside.len(),
            m.outside.len(),
            m.errors,
            median_worst(&m.inside),
            median_worst(&m.outside),
            median_worst(&m.fallback),
            split,
            parse,
            m.flash - m.table_bytes - m.points_bytes,
            m.table_bytes,
            m.points_bytes,
            m.ram_static,
            m.stack.map_or("–".into(), |v| v.to_string()),
            m.eval_stack,
            m.qemu.as_secs_f64()
        )
        .expect("write to a String");
    }
    for (case, m) in cases {
        if m.counts_per_instruction != 1.0 {
            writeln!(
                s,
                "\n{}: the counter ran at {} counts per instruction (not 1): counts scaled, \
                 resolution {:.1} instructions.",
                case.name,
                m.counts_per_instruction,
                1.0 / m.counts_per_instruction
            )
            .expect("write to a String");
        }
    }
    if let Some((_, m)) = cases.first() {
        let ops: Vec<String> = m
            .soft_float
            .iter()
            .map(|(n, c)| format!("{n} {c}"))
            .collect();
        writeln!(
            s,
            "\nOne f64 soft-float operation, one 256-byte copy (call included): {}.",
            ops.join(", ")
        )
        .expect("write to a String");
    }
    s
}

#[test]
#[ignore = "needs qemu-system-arm and the thumbv7em-none-eabihf target: make firmware-run"]
fn stored_tables_on_cortex_m4f_match_the_host_bit_for_bit() {
    let qemu = qemu();
    let scratch = Path::new(env!("CARGO_TARGET_TMPDIR")).join("firmware-qemu");
    std::fs::create_dir_all(&scratch).expect("scratch directory");
    let start = Instant::now();
    let mut done = Vec::new();
    let mut failures = Vec::new();
    for case in CASES {
        let t = Instant::now();
        match check_case(case, &qemu, &scratch) {
            Ok(m) => {
                println!(
                    "ok {} ({} points; {:.1} s: build {:.1} s, QEMU {:.1} s)",
                    case.name,
                    m.inside.len() + m.outside.len() + m.errors,
                    t.elapsed().as_secs_f64(),
                    m.build.as_secs_f64(),
                    m.qemu.as_secs_f64()
                );
                done.push((case, m));
            }
            Err(e) => {
                println!("FAILED {}", case.name);
                failures.push(e);
            }
        }
    }
    let text = format!(
        "Instructions per call (QEMU netduinoplus2, -icount shift=0; counter overhead \
         subtracted); bytes; total {:.1} s.\n\n{}",
        start.elapsed().as_secs_f64(),
        report(&done)
    );
    std::fs::write(scratch.join("report.md"), &text).expect("write the report");
    println!("{text}");
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
