//! A standing mutation campaign (issue 25; docs/reliability.md): version-1 and version-2
//! tables mutated field by field, CRC re-fixed, and every table tool run on each mutant.
//!
//! Tables: the stored `besselmann_lpv.bin` (v1) and `ur5_aux16_fast_case2.bin` (v2, five
//! pieces), an approximate table (v2 with the approximation section, compiled here from
//! `besselmann_lpv.toml` + `[approximation]`) and a signed one (`besselmann_lpv.bin` signed
//! here). Each has its spec.
//!
//! Mutations (deterministic from the seed; mutant `i` depends only on the seed and `i`):
//! per field class (every header field, the directory, piece records, piece geometry
//! (vertices, rows of the left inverse), pieces, A and f vertices, every per-piece section,
//! rows (H with k), laws (F with g), regions (law with value), the approximation and the
//! signature section) and per kind (a word set to 0, to a random value, to ±tiny, ±huge,
//! NaN or ±inf for f64, ±1 for integers; two records of a section swapped; one record
//! copied over another). The CRC is re-fixed after each.
//!
//! Tools, in process, each under `catch_unwind` in a worker thread with a deadline (a panic
//! is a crash, a missed deadline a hang): `Table::parse`; `check_table`; what `inspect`
//! reads; evaluation (`evaluate`, `evaluate_with_fallback`, `locate_piece`); `export-json`
//! (`JsonExport`), `export-c`; the decoders of `plot` and `sign` and the plot scene;
//! `sign_table`; `verify_signature`; a diff against the original (decoded controllers and
//! the runtime's outputs); `verify` against the spec.
//!
//! The key figure: a mutant whose output differs from the original's at verify's own
//! sample points (same sampler, seed and count; a different u beyond 1e-12 relative, or Ok
//! against Err) must fail `verify` (target 0), with 0 crashes and 0 hangs. For an
//! approximate spec, `verify` accepts any law within the spec's tolerance, so a mutant it
//! passes is also given to `verify --rebuild` ([`rebuild_mismatches`]), which must refuse it;
//! both counts are printed.
//!
//! `short_campaign` (in `make test`): a fixed-seed slice. `long_campaign` (ignored; `make
//! mutation-test`, env `MUTANTS`, `SEED`): prints the count table.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex, Once};
use std::time::{Duration, Instant};

use crate::common::bytes;
use mpc_compile::dp::{compile, CompileOptions, Silent};
use mpc_compile::export::{export_c, JsonExport};
use mpc_compile::geometry::{point_of, sample_simplex, HPolytope};
use mpc_compile::plot::{render, scene, Colouring, Format, PlotOptions, Slice};
use mpc_compile::spec::Problem;
use mpc_compile::table::check::{check_table, CheckOptions};
use mpc_compile::table::sign::{sign_table, Ed25519Signer};
use mpc_compile::table::{
    read_back_scheduled, read_left_inverses, read_scheduled_trees, read_tail,
    write_scheduled_table_tail, ScheduledController, TailSections, WriteOptions,
};
use mpc_compile::verify::{rebuild_mismatches, verify};
use mpc_runtime::format::{off, off2, sec2, Section, DIR_ENTRY_LEN};
use mpc_runtime::{EvalError, Table};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Samples of `verify` per mutant, and points of the output comparison.
const SAMPLES: usize = 40;
/// Seed of `verify` (and of the comparison points, which are verify's).
const VERIFY_SEED: u64 = 1;
/// Relative difference of u that counts as a different output.
const OUTPUT_TOL: f64 = 1e-12;
/// Seed and size of the slice in `make test`.
const SHORT_SEED: u64 = 20_250_601;
const SHORT_MUTANTS: usize = 200;
/// Mutants and seed of `make mutation-test` unless `MUTANTS` / `SEED` are set.
const LONG_MUTANTS: usize = 3000;
const LONG_SEED: u64 = 1;
/// Smallest deadline of a tool call; the deadline is also at least 40× the tool's time on
/// the original table.
const MIN_DEADLINE: Duration = Duration::from_secs(60);
/// Seed of the signing key of the signed table.
const KEY_SEED: [u8; 32] = [0x5a; 32];

// ---------------------------------------------------------------------------------------
// Tool calls under a deadline

thread_local! {
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// The name of the threads `guarded` runs the tools in.
const TOOL_THREAD: &str = "mutation-tool";

/// A panic hook that keeps the message and location for the tool thread that catches it
/// (instead of printing it); a panic on any other thread (another test's) goes to the hook
/// that was installed before, and is printed as usual.
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if std::thread::current().name() != Some(TOOL_THREAD) {
                return previous(info);
            }
            let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
                (*s).to_string()
            } else if let Some(s) = info.payload().downcast_ref::<String>() {
                s.clone()
            } else {
                "(non-string payload)".to_string()
            };
            let at = info
                .location()
                .map(|l| format!(" at {}:{}", l.file(), l.line()))
                .unwrap_or_default();
            LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg}{at}")));
        }));
    });
}

#[derive(Debug)]
enum Run<T> {
    Done(T),
    Panicked(String),
    Hung,
}

/// Runs `f` in a new thread (8 MiB stack, as the CLI's main thread) under `catch_unwind`;
/// `Hung` when it has not returned within `deadline` (the thread is then abandoned).
fn guarded<T: Send + 'static>(
    deadline: Duration,
    f: impl FnOnce() -> T + Send + 'static,
) -> (Run<T>, Duration) {
    let (tx, rx) = mpsc::channel();
    let start = Instant::now();
    let spawned = std::thread::Builder::new()
        .name(TOOL_THREAD.into())
        .stack_size(8 << 20)
        .spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(f));
            let r = r.map_err(|_| {
                LAST_PANIC
                    .with(|p| p.borrow_mut().take())
                    .unwrap_or_else(|| "panic".into())
            });
            let _ = tx.send(r);
        });
    if let Err(e) = spawned {
        return (Run::Panicked(format!("cannot spawn: {e}")), start.elapsed());
    }
    let r = match rx.recv_timeout(deadline) {
        Ok(Ok(v)) => Run::Done(v),
        Ok(Err(msg)) => Run::Panicked(msg),
        Err(_) => Run::Hung,
    };
    (r, start.elapsed())
}

// ---------------------------------------------------------------------------------------
// Field layout of a table

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ty {
    U8,
    U32,
    U64,
    F64,
}

impl Ty {
    fn size(self) -> usize {
        match self {
            Ty::U8 => 1,
            Ty::U32 => 4,
            Ty::U64 | Ty::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Target {
    /// `records` records of `record` bytes from `at`; the words of type `ty` at byte offsets
    /// `words.0 .. words.1` of a record are mutated, whole records swapped or copied.
    Array {
        at: usize,
        records: usize,
        record: usize,
        ty: Ty,
        words: (usize, usize),
    },
    /// Arrays whose records belong together (H row and k; F and g of a law; a region's law
    /// and value), `(at, record bytes)` each: records swapped or copied in all of them.
    Parallel {
        parts: Vec<(usize, usize)>,
        records: usize,
    },
    /// Blocks `(at, len)` (the geometry of each piece): two of equal length swapped or copied.
    Blocks { blocks: Vec<(usize, usize)> },
}

#[derive(Clone, Debug)]
struct Field {
    /// Row of the count table ("header.dims", "H", ...).
    group: &'static str,
    /// Unit of the round-robin selection (a header field, or the group).
    class: String,
    /// Where (e.g. "piece 3 H").
    name: String,
    target: Target,
}

fn scalar(group: &'static str, class: &str, at: usize, ty: Ty) -> Field {
    Field {
        group,
        class: class.into(),
        name: class.into(),
        target: Target::Array {
            at,
            records: 1,
            record: ty.size(),
            ty,
            words: (0, ty.size()),
        },
    }
}

fn array(group: &'static str, name: String, at: usize, len: usize, record: usize, ty: Ty) -> Field {
    Field {
        group,
        class: group.into(),
        name,
        target: Target::Array {
            at,
            records: len / record,
            record,
            ty,
            words: (0, record),
        },
    }
}

fn bytes_field(group: &'static str, class: &str, at: usize, len: usize, record: usize) -> Field {
    let mut f = array(group, class.into(), at, len, record, Ty::U8);
    f.class = class.into();
    f
}

/// Record length of a partition section (either version).
fn record_len(s: usize, nz: usize, nu: usize, n: usize, m: usize) -> usize {
    match s {
        sec2::MONOMIALS => 4 * n,
        sec2::ROW_OFFSETS | sec2::REGION_LAW | sec2::TREE_LEAVES => 4,
        sec2::H => 8 * nz,
        sec2::K => 8,
        sec2::LAW_F => 8 * m * nu * nz,
        sec2::LAW_G => 8 * m * nu,
        sec2::VALUES | sec2::TREE_PLANES => 8 * (nz + 1),
        sec2::TREE_NODES => 16,
        _ => unreachable!(),
    }
}

fn section_type(s: usize) -> Ty {
    match s {
        sec2::MONOMIALS
        | sec2::ROW_OFFSETS
        | sec2::REGION_LAW
        | sec2::TREE_NODES
        | sec2::TREE_LEAVES => Ty::U32,
        _ => Ty::F64,
    }
}

/// The eleven partition sections, the composites, of one piece; `dir(s)` is the
/// directory index of section `s`.
fn partition_fields(
    out: &mut Vec<Field>,
    bytes: &[u8],
    piece: Option<usize>,
    dir: impl Fn(usize) -> usize,
    (nz, nu, n, m): (usize, usize, usize, usize),
) {
    let prefix = piece.map_or(String::new(), |p| format!("piece {p} "));
    let sec = |s: usize| bytes::section(bytes, dir(s));
    for s in 0..sec2::PIECE_COUNT {
        let (o, l) = sec(s);
        if l == 0 {
            continue;
        }
        let group = sec2::PIECE_NAMES[s];
        let rec = record_len(s, nz, nu, n, m);
        out.push(array(
            group,
            format!("{prefix}{group}"),
            o,
            l,
            rec,
            section_type(s),
        ));
    }
    let parallel = |group: &'static str, parts: &[usize]| -> Option<Field> {
        let mut v = Vec::new();
        let mut records = usize::MAX;
        for &s in parts {
            let (o, l) = sec(s);
            if l == 0 {
                continue;
            }
            let rec = record_len(s, nz, nu, n, m);
            records = records.min(l / rec);
            v.push((o, rec));
        }
        (records != usize::MAX && records >= 2).then(|| Field {
            group,
            class: group.into(),
            name: format!("{prefix}{group}"),
            target: Target::Parallel { parts: v, records },
        })
    };
    out.extend(parallel("rows (H, k)", &[sec2::H, sec2::K]));
    out.extend(parallel("laws (F, g)", &[sec2::LAW_F, sec2::LAW_G]));
    out.extend(parallel(
        "regions (law, value)",
        &[sec2::REGION_LAW, sec2::VALUES],
    ));
}

/// Every mutable field of a valid table.
fn fields_of(bytes: &[u8]) -> Vec<Field> {
    let t = Table::parse(bytes).expect("original parses");
    let d = t.dims();
    let (nz, nu, nt) = (d.nz, d.nu, d.ntheta);
    let mut out = Vec::new();
    let other = "header.other";
    let dims = "header.dims";
    let counts = "header.counts";
    let tol = "header.tolerance";
    out.push(bytes_field(other, "header.magic", 0, 8, 1));
    out.push(scalar(
        other,
        "header.byte order",
        off2::BYTE_ORDER,
        Ty::U32,
    ));
    out.push(scalar(other, "header.version", off2::VERSION, Ty::U32));
    out.push(scalar(
        counts,
        "header.header length",
        off2::HEADER_LEN,
        Ty::U32,
    ));
    out.push(scalar(
        counts,
        "header.file length",
        off2::FILE_LEN,
        Ty::U64,
    ));
    out.push(scalar(dims, "header.nz", off2::NZ, Ty::U32));
    out.push(scalar(dims, "header.nu", off2::NU, Ty::U32));
    out.push(scalar(dims, "header.ntheta", off2::NTHETA, Ty::U32));
    out.push(scalar(dims, "header.degree", off2::DEGREE, Ty::U32));
    out.push(bytes_field(
        "header.spec hash",
        "header.spec hash",
        off2::SPEC_HASH,
        32,
        1,
    ));
    if t.format_version() == 1 {
        out.push(scalar(counts, "header.monomials", off::MONOMIALS, Ty::U32));
        out.push(scalar(counts, "header.regions", off::REGIONS, Ty::U32));
        out.push(scalar(counts, "header.laws", off::LAWS, Ty::U32));
        out.push(scalar(counts, "header.rows", off::ROWS, Ty::U32));
        out.push(scalar(
            tol,
            "header.region tolerance",
            off::TOLERANCE,
            Ty::F64,
        ));
        out.push(scalar("header.flags", "header.flags", off::FLAGS, Ty::U32));
        out.push(scalar(
            counts,
            "header.tree nodes",
            off::TREE_NODES,
            Ty::U32,
        ));
        out.push(scalar(
            counts,
            "header.tree planes",
            off::TREE_PLANES,
            Ty::U32,
        ));
        out.push(scalar(
            counts,
            "header.tree leaf entries",
            off::TREE_LEAF_ENTRIES,
            Ty::U32,
        ));
        out.push(scalar(
            counts,
            "header.tree depth",
            off::TREE_DEPTH,
            Ty::U32,
        ));
        out.push(scalar(
            counts,
            "header.section count",
            off::SECTION_COUNT,
            Ty::U32,
        ));
        let count = Section::ALL.len();
        out.push(array(
            "directory",
            "directory".into(),
            off::DIRECTORY,
            count * DIR_ENTRY_LEN,
            DIR_ENTRY_LEN,
            Ty::U64,
        ));
        let (ao, al) = bytes::section(bytes, Section::AVertices as usize);
        out.push(array(
            "A vertices",
            "A vertices".into(),
            ao,
            al,
            8 * nz * nz,
            Ty::F64,
        ));
        let (fo, fl) = bytes::section(bytes, Section::FVertices as usize);
        out.push(array(
            "f vertices",
            "f vertices".into(),
            fo,
            fl,
            8 * nz,
            Ty::F64,
        ));
        // Version-1 section index of partition section s.
        let v1 = |s: usize| -> usize {
            let sec = match s {
                sec2::MONOMIALS => Section::Monomials,
                sec2::ROW_OFFSETS => Section::RowOffsets,
                sec2::H => Section::H,
                sec2::K => Section::K,
                sec2::REGION_LAW => Section::RegionLaw,
                sec2::LAW_F => Section::LawF,
                sec2::LAW_G => Section::LawG,
                sec2::VALUES => Section::Values,
                sec2::TREE_NODES => Section::TreeNodes,
                sec2::TREE_PLANES => Section::TreePlanes,
                _ => Section::TreeLeaves,
            };
            sec as usize
        };
        partition_fields(&mut out, bytes, None, v1, (nz, nu, nt, d.monomials));
        return out;
    }
    let pieces = t.piece_count();
    out.push(scalar(counts, "header.pieces", off2::PIECES, Ty::U32));
    out.push(scalar("header.flags", "header.flags", off2::FLAGS, Ty::U32));
    out.push(scalar(
        tol,
        "header.region tolerance",
        off2::REGION_TOLERANCE,
        Ty::F64,
    ));
    out.push(scalar(
        tol,
        "header.scheduling tolerance",
        off2::SCHEDULING_TOLERANCE,
        Ty::F64,
    ));
    out.push(scalar(
        counts,
        "header.section count",
        off2::SECTION_COUNT,
        Ty::U32,
    ));
    out.push(scalar(counts, "header.stage count", off2::STAGES, Ty::U32));
    out.push(Field {
        group: other,
        class: "header.reserved".into(),
        name: "header.reserved".into(),
        target: Target::Array {
            at: off2::RESERVED,
            records: off2::RESERVED_LEN / 4,
            record: 4,
            ty: Ty::U32,
            words: (0, 4),
        },
    });
    let count = sec2::section_count(pieces).unwrap();
    out.push(array(
        "directory",
        "directory".into(),
        off2::DIRECTORY,
        count * DIR_ENTRY_LEN,
        DIR_ENTRY_LEN,
        Ty::U64,
    ));
    let (ao, al) = bytes::section(bytes, sec2::A_VERTICES);
    out.push(array(
        "A vertices",
        "A vertices".into(),
        ao,
        al,
        8 * nz * nz,
        Ty::F64,
    ));
    let (fo, fl) = bytes::section(bytes, sec2::F_VERTICES);
    out.push(array(
        "f vertices",
        "f vertices".into(),
        fo,
        fl,
        8 * nz,
        Ty::F64,
    ));
    let (ro, rl) = bytes::section(bytes, sec2::PIECE_RECORDS);
    out.push(array(
        "piece records",
        "piece records".into(),
        ro,
        rl,
        40,
        Ty::U32,
    ));
    let (go, _) = bytes::section(bytes, sec2::PIECE_GEOMETRY);
    let row = 16 * nt;
    let mut at = go;
    let mut blocks = Vec::new();
    for p in 0..pieces {
        let part = t.partition(p).unwrap();
        let n = part.vertex_count();
        for (group, words) in [
            ("geometry.vertex", (0, 8 * nt)),
            ("geometry.left inverse", (8 * nt, 16 * nt)),
        ] {
            out.push(Field {
                group,
                class: group.into(),
                name: format!("piece {p} {group}"),
                target: Target::Array {
                    at,
                    records: n,
                    record: row,
                    ty: Ty::F64,
                    words,
                },
            });
        }
        blocks.push((at, n * row));
        at += n * row;
        partition_fields(
            &mut out,
            bytes,
            Some(p),
            |s| sec2::piece_section(p, s).unwrap(),
            (nz, nu, n, part.monomial_count()),
        );
    }
    if pieces >= 2 {
        out.push(Field {
            group: "pieces",
            class: "pieces".into(),
            name: "pieces (geometry blocks)".into(),
            target: Target::Blocks { blocks },
        });
    }
    let (po, pl) = bytes::section(bytes, sec2::approximation(pieces).unwrap());
    if pl > 0 {
        out.push(array(
            "approximation",
            "approximation".into(),
            po,
            pl,
            32,
            Ty::F64,
        ));
    }
    let (so, sl) = bytes::section(bytes, sec2::signature(pieces).unwrap());
    if sl > 0 {
        let g = "signature";
        out.push(scalar(g, "signature.algorithm", so, Ty::U32));
        out.push(scalar(g, "signature.reserved", so + 4, Ty::U32));
        out.push(bytes_field(g, "signature.key id", so + 8, 32, 8));
        out.push(bytes_field(g, "signature.bytes", so + 40, 64, 8));
    }
    out
}

// ---------------------------------------------------------------------------------------
// Mutations

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Zero,
    Random,
    Plus1,
    Minus1,
    Tiny,
    MinusTiny,
    Huge,
    MinusHuge,
    NaN,
    Inf,
    MinusInf,
    Swap,
    Duplicate,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Zero => "zero",
            Kind::Random => "random",
            Kind::Plus1 => "+1",
            Kind::Minus1 => "-1",
            Kind::Tiny => "+tiny",
            Kind::MinusTiny => "-tiny",
            Kind::Huge => "+huge",
            Kind::MinusHuge => "-huge",
            Kind::NaN => "NaN",
            Kind::Inf => "+inf",
            Kind::MinusInf => "-inf",
            Kind::Swap => "swap",
            Kind::Duplicate => "duplicate",
        }
    }
}

const INT_KINDS: [Kind; 4] = [Kind::Zero, Kind::Random, Kind::Plus1, Kind::Minus1];
const F64_KINDS: [Kind; 9] = [
    Kind::Zero,
    Kind::Random,
    Kind::Tiny,
    Kind::MinusTiny,
    Kind::Huge,
    Kind::MinusHuge,
    Kind::NaN,
    Kind::Inf,
    Kind::MinusInf,
];
const RECORD_KINDS: [Kind; 2] = [Kind::Swap, Kind::Duplicate];

/// Blocks of equal length, by length, where there are two or more.
fn equal_blocks(blocks: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let mut by: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, &(_, l)) in blocks.iter().enumerate() {
        by.entry(l).or_default().push(i);
    }
    by.into_values().filter(|v| v.len() >= 2).collect()
}

fn kind_for(target: &Target, rng: &mut ChaCha8Rng) -> Option<Kind> {
    let (words, records): (&[Kind], bool) = match target {
        Target::Array { ty, records, .. } => (
            if *ty == Ty::F64 {
                &F64_KINDS
            } else {
                &INT_KINDS
            },
            *records >= 2,
        ),
        Target::Parallel { records, .. } => (&[], *records >= 2),
        Target::Blocks { blocks } => (&[], !equal_blocks(blocks).is_empty()),
    };
    // Record kinds a third of the time where they apply.
    if records && (words.is_empty() || rng.random_range(0..3) == 0) {
        return Some(RECORD_KINDS[rng.random_range(0..2)]);
    }
    (!words.is_empty()).then(|| words[rng.random_range(0..words.len())])
}

fn two(n: usize, rng: &mut ChaCha8Rng) -> (usize, usize) {
    let i = rng.random_range(0..n);
    let mut j = rng.random_range(0..n - 1);
    if j >= i {
        j += 1;
    }
    (i, j)
}

fn new_word(ty: Ty, old: &[u8], kind: Kind, rng: &mut ChaCha8Rng) -> Vec<u8> {
    if ty == Ty::F64 {
        let x = f64::from_le_bytes(old.try_into().unwrap());
        let y = match kind {
            Kind::Zero => 0.0,
            Kind::Random => rng.random_range(-1.0..1.0) * (2.0 * x.abs() + 1.0),
            Kind::Tiny => 1e-300,
            Kind::MinusTiny => -1e-300,
            Kind::Huge => 1e300,
            Kind::MinusHuge => -1e300,
            Kind::NaN => f64::NAN,
            Kind::Inf => f64::INFINITY,
            Kind::MinusInf => f64::NEG_INFINITY,
            _ => unreachable!(),
        };
        return y.to_le_bytes().to_vec();
    }
    let mut buf = [0u8; 8];
    buf[..old.len()].copy_from_slice(old);
    let x = u64::from_le_bytes(buf);
    let bits = 8 * ty.size() as u32;
    let mask = if bits == 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
    };
    let y = match kind {
        Kind::Zero => 0,
        // Half the time any value, half the time a small one (a valid index, count or
        // exponent is the hostile case).
        Kind::Random if rng.random_bool(0.5) => rng.random::<u64>(),
        Kind::Random => rng.random_range(0..=x.saturating_mul(2).max(4)),
        Kind::Plus1 => x.wrapping_add(1),
        Kind::Minus1 => x.wrapping_sub(1),
        _ => unreachable!(),
    } & mask;
    y.to_le_bytes()[..ty.size()].to_vec()
}

/// One mutation of `field`: (offset, bytes changed, what).
fn mutate(
    bytes: &mut [u8],
    field: &Field,
    kind: Kind,
    rng: &mut ChaCha8Rng,
) -> (usize, usize, String) {
    match (&field.target, kind) {
        (
            &Target::Array {
                at,
                records,
                record,
                ty,
                words,
            },
            Kind::Swap | Kind::Duplicate,
        ) => {
            let (i, j) = two(records, rng);
            let (a, b) = (at + i * record, at + j * record);
            if kind == Kind::Swap {
                bytes::swap_blocks(bytes, a, b, record);
            } else {
                bytes.copy_within(a..a + record, b);
            }
            let _ = (ty, words);
            (a.min(b), record, format!("records {i} and {j}"))
        }
        (
            &Target::Array {
                at,
                records,
                record,
                ty,
                words,
            },
            _,
        ) => {
            let r = rng.random_range(0..records);
            let w = words.0 + ty.size() * rng.random_range(0..(words.1 - words.0) / ty.size());
            let o = at + r * record + w;
            let new = new_word(ty, &bytes[o..o + ty.size()], kind, rng);
            bytes[o..o + ty.size()].copy_from_slice(&new);
            (
                o,
                ty.size(),
                format!("record {r} word {}", (w - words.0) / ty.size()),
            )
        }
        (Target::Parallel { parts, records }, _) => {
            let (i, j) = two(*records, rng);
            for &(at, rec) in parts {
                let (a, b) = (at + i * rec, at + j * rec);
                if kind == Kind::Swap {
                    bytes::swap_blocks(bytes, a, b, rec);
                } else {
                    bytes.copy_within(a..a + rec, b);
                }
            }
            let (at, rec) = parts[0];
            (at + i.min(j) * rec, rec, format!("records {i} and {j}"))
        }
        (Target::Blocks { blocks }, _) => {
            let groups = equal_blocks(blocks);
            let g = &groups[rng.random_range(0..groups.len())];
            let (x, y) = two(g.len(), rng);
            let (i, j) = (g[x], g[y]);
            let ((a, len), (b, _)) = (blocks[i], blocks[j]);
            if kind == Kind::Swap {
                bytes::swap_blocks(bytes, a, b, len);
            } else {
                bytes.copy_within(a..a + len, b);
            }
            (a.min(b), len, format!("pieces {i} and {j}"))
        }
    }
}

/// A mutation, reproducible from the seed and its index.
#[derive(Clone, Debug)]
struct Mutant {
    index: usize,
    subject: usize,
    group: &'static str,
    class: String,
    field: String,
    kind: Kind,
    offset: usize,
    len: usize,
    what: String,
}

fn mix(seed: u64, i: u64) -> u64 {
    let mut z = seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Mutant `index`: subject round robin, then its classes round robin (rotated by the seed),
/// field, kind and position at random; `None` when 32 tries changed no byte.
fn make_mutant(subjects: &[Subject], seed: u64, index: usize) -> Option<(Mutant, Vec<u8>)> {
    let s = index % subjects.len();
    let subject = &subjects[s];
    let round = index / subjects.len();
    let classes = &subject.classes;
    let class = &classes[(round + seed as usize % classes.len()) % classes.len()];
    let candidates: Vec<&Field> = subject
        .fields
        .iter()
        .filter(|f| &f.class == class)
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, index as u64));
    for _ in 0..32 {
        let field = candidates[rng.random_range(0..candidates.len())];
        let Some(kind) = kind_for(&field.target, &mut rng) else {
            continue;
        };
        let mut bytes = subject.bytes.to_vec();
        let (offset, len, what) = mutate(&mut bytes, field, kind, &mut rng);
        if bytes[..] == subject.bytes[..] {
            continue;
        }
        bytes::fix_crc(&mut bytes);
        return Some((
            Mutant {
                index,
                subject: s,
                group: field.group,
                class: field.class.clone(),
                field: field.name.clone(),
                kind,
                offset,
                len,
                what,
            },
            bytes,
        ));
    }
    None
}

// ---------------------------------------------------------------------------------------
// Subjects: the tables, their specs, the sample points and the original outputs

struct Subject {
    name: &'static str,
    bytes: Arc<Vec<u8>>,
    problem: Arc<Problem>,
    fields: Vec<Field>,
    classes: Vec<String>,
    /// verify's sample points (same sampler, seed and count).
    points: Arc<Vec<(Vec<f64>, Vec<f64>)>>,
    /// Points inside the original partition (a random region's interior, pulled back to z).
    inside: Arc<Vec<(Vec<f64>, Vec<f64>)>>,
    /// The original's strict outputs at `points` and `inside` (`None`: an error).
    out_points: Vec<Option<Vec<f64>>>,
    out_inside: Vec<Option<Vec<f64>>>,
    original: Arc<ScheduledController>,
    signed: bool,
    /// Options of `check`.
    check: CheckOptions,
    /// Deadline of each tool.
    deadlines: BTreeMap<&'static str, Duration>,
}

fn spec(name: &str) -> Problem {
    Problem::from_toml_str(&crate::common::spec_text(name), name).unwrap()
}

/// Rejection sampling in Z, as verify's `sample_in`.
fn sample_in(p: &HPolytope, lo: &[f64], hi: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut x: Vec<f64> = Vec::new();
    for _ in 0..10_000 {
        x = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| rng.random_range(*l..=*h))
            .collect();
        if p.max_violation(&x) <= 0.0 {
            return x;
        }
    }
    x
}

/// The (z, θ) verify draws for `samples` and `seed`: z in Z, a piece of the spec, θ
/// uniform in it (the draws of `verify::verify_with`, in the same order).
fn verify_points(problem: &Problem, samples: usize, seed: u64) -> Vec<(Vec<f64>, Vec<f64>)> {
    let state = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone());
    let (lo, hi) = state.normalized().bounding_box().unwrap();
    let pieces = &problem.scheduling.pieces;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..samples)
        .map(|_| {
            let z = sample_in(&state, &lo, &hi, &mut rng);
            let sampled = rng.random_range(0..pieces.len());
            let lambda = sample_simplex(pieces[sampled].len(), &mut rng);
            (z, point_of(&pieces[sampled], &lambda))
        })
        .collect()
}

/// z with A(θ) z + f(θ) = ẑ (Gaussian elimination), `None` when singular.
fn pull_back(t: &Table<'_>, zhat: &[f64], theta: &[f64]) -> Option<Vec<f64>> {
    let n = t.dims().nz;
    let mut a = vec![0.0; n * n];
    let mut b = zhat.to_vec();
    for (j, &th) in theta.iter().enumerate() {
        for (x, v) in a.iter_mut().zip(t.a_vertex(j)?.iter()) {
            *x += th * v;
        }
        for (x, v) in b.iter_mut().zip(t.f_vertex(j)?.iter()) {
            *x -= th * v;
        }
    }
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| a[x * n + c].abs().total_cmp(&a[y * n + c].abs()))?;
        if a[p * n + c].abs() < 1e-12 {
            return None;
        }
        for j in 0..n {
            a.swap(c * n + j, p * n + j);
        }
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r * n + c] / a[c * n + c];
            for j in c..n {
                a[r * n + j] -= f * a[c * n + j];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|j| a[r * n + j] * x[j]).sum();
        x[r] = (b[r] - s) / a[r * n + r];
    }
    Some(x)
}

/// `count` points inside the original partition: θ as verify draws it, a random region of
/// its piece, ẑ in the region's Chebyshev ball, z pulled back.
fn inside_points(
    t: &Table<'_>,
    problem: &Problem,
    count: usize,
    seed: u64,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let pieces = &problem.scheduling.pieces;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let mut u = vec![0.0; t.dims().nu];
    let mut tries = 0;
    while out.len() < count && tries < 100 * count {
        tries += 1;
        let sampled = rng.random_range(0..pieces.len());
        let lambda = sample_simplex(pieces[sampled].len(), &mut rng);
        let theta = point_of(&pieces[sampled], &lambda);
        let Ok(loc) = t.locate_piece(&theta) else {
            continue;
        };
        let part = t.partition(loc.piece).unwrap();
        let r = rng.random_range(0..part.region_count());
        let reg = part.region(r).unwrap();
        let h: Vec<Vec<f64>> = (0..reg.rows())
            .map(|i| reg.h_row(i).unwrap().iter().collect())
            .collect();
        let k: Vec<f64> = reg.k().iter().collect();
        let Some((c, radius)) = HPolytope::new(h, k).chebyshev_ball() else {
            continue;
        };
        if !(radius > 1e-9 && radius.is_finite()) {
            continue;
        }
        let dir: Vec<f64> = c.iter().map(|_| rng.random_range(-1.0..1.0)).collect();
        let norm = dir.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
        let step = 0.5 * radius.min(1e3) * rng.random::<f64>() / norm;
        let zhat: Vec<f64> = c.iter().zip(&dir).map(|(c, d)| c + step * d).collect();
        let Some(z) = pull_back(t, &zhat, &theta) else {
            continue;
        };
        if t.evaluate(&z, &theta, &mut u).is_ok() {
            out.push((z, theta));
        }
    }
    out
}

fn outputs(t: &Table<'_>, points: &[(Vec<f64>, Vec<f64>)]) -> Vec<Option<Vec<f64>>> {
    let mut u = vec![0.0; t.dims().nu];
    points
        .iter()
        .map(|(z, th)| t.evaluate(z, th, &mut u).ok().map(|_| u.clone()))
        .collect()
}

/// Points where the outputs differ (u beyond [`OUTPUT_TOL`] relative, or Ok against Err),
/// and the largest |Δu|.
fn differences(a: &[Option<Vec<f64>>], b: &[Option<Vec<f64>>]) -> (usize, f64) {
    let mut n = 0;
    let mut max = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        match (x, y) {
            (Some(x), Some(y)) => {
                let mut differ = false;
                for (p, q) in x.iter().zip(y) {
                    let d = (p - q).abs();
                    if d > OUTPUT_TOL * (1.0 + p.abs()) {
                        differ = true;
                        max = max.max(d);
                    }
                }
                n += usize::from(differ);
            }
            (None, None) => {}
            _ => {
                n += 1;
                max = f64::INFINITY;
            }
        }
    }
    (n, max)
}

fn approximate_table() -> (Vec<u8>, Problem) {
    let text = format!(
        "{}\n[approximation]\ntolerance_abs = 0.05\ntolerance_rel = 0.01\n",
        crate::common::spec_text("besselmann_lpv.toml")
    );
    let problem = Problem::from_toml_str(&text, "besselmann_lpv_approximate.toml").unwrap();
    let compiled = compile(&problem, &CompileOptions::default(), &Silent).unwrap();
    let tail = TailSections {
        approximation: Some(&compiled.approximation),
        ..TailSections::default()
    };
    let bytes =
        write_scheduled_table_tail(&compiled.controller, &WriteOptions::default(), &tail).unwrap();
    (bytes, problem)
}

fn signer() -> Ed25519Signer {
    Ed25519Signer::from_seed(&KEY_SEED)
}

fn subjects(check: &CheckOptions) -> Vec<Subject> {
    let stored = |n: &str| std::fs::read(crate::common::table_path(n)).unwrap();
    let bessel = stored("besselmann_lpv.bin");
    let signed = sign_table(&bessel, &signer()).unwrap();
    let (approx, approx_problem) = approximate_table();
    let list = vec![
        (
            "besselmann_lpv (v1)",
            bessel,
            spec("besselmann_lpv.toml"),
            false,
        ),
        (
            "ur5_aux16_fast_case2 (v2, 5 pieces)",
            stored("ur5_aux16_fast_case2.bin"),
            spec("ur5_aux16_fast_case2.toml"),
            false,
        ),
        ("besselmann approximate (v2)", approx, approx_problem, false),
        (
            "besselmann signed (v2)",
            signed,
            spec("besselmann_lpv.toml"),
            true,
        ),
    ];
    let mut out = Vec::new();
    for (name, bytes, problem, signed) in list {
        let t = Table::parse(&bytes).unwrap();
        let fields = fields_of(&bytes);
        let mut classes: Vec<String> = Vec::new();
        for f in &fields {
            if !classes.contains(&f.class) && kinds_possible(f) {
                classes.push(f.class.clone());
            }
        }
        let points = verify_points(&problem, SAMPLES, VERIFY_SEED);
        let inside = inside_points(&t, &problem, SAMPLES, VERIFY_SEED + 1);
        let out_points = outputs(&t, &points);
        let out_inside = outputs(&t, &inside);
        let original = read_back_scheduled(&bytes).unwrap();
        let problem = Arc::new(problem);
        out.push(Subject {
            name,
            bytes: Arc::new(bytes),
            fields,
            classes,
            points: Arc::new(points),
            inside: Arc::new(inside),
            out_points,
            out_inside,
            original: Arc::new(original),
            signed,
            problem,
            check: check.clone(),
            deadlines: BTreeMap::new(),
        });
    }
    out
}

fn kinds_possible(f: &Field) -> bool {
    match &f.target {
        Target::Array { records, .. } => *records >= 1,
        Target::Parallel { records, .. } => *records >= 2,
        Target::Blocks { blocks } => !equal_blocks(blocks).is_empty(),
    }
}

// ---------------------------------------------------------------------------------------
// The tools

/// What `inspect` reads (its `info`, text and JSON): every accessor it calls, plus the
/// views of every law, monomial, tree node, plane and leaf.
fn inspect_walk(t: &Table<'_>) -> f64 {
    let d = t.dims();
    let mut acc = d.nz as f64 + d.regions as f64 + d.laws as f64 + d.rows as f64;
    acc += t.region_tolerance() + f64::from(t.format_version());
    acc += t.spec_hash().iter().map(|&b| f64::from(b)).sum::<f64>();
    acc += f64::from(u8::from(t.has_values()));
    if t.format_version() == 1 {
        for r in 0..t.region_count() {
            acc += t.region(r).map_or(0.0, |v| v.rows() as f64);
        }
        if let Some(s) = t.tree_stats() {
            for n in 0..s.nodes {
                acc += f64::from(u8::from(t.tree_node(n).is_some()));
            }
        }
        for m in 0..d.monomials {
            acc += t.monomial(m).map_or(0.0, |v| v.iter().map(f64::from).sum());
        }
        for i in 0..Section::ALL.len() {
            acc += bytes::section(t.as_bytes(), i).1 as f64;
        }
        for l in 0..t.law_count() {
            acc += t.law(l).map_or(0.0, |l| l.g_all().iter().sum());
        }
    } else {
        acc += t.scheduling_tolerance();
        acc += f64::from(u8::from(t.signature().is_some()));
        let count = sec2::section_count(d.pieces).unwrap_or(0);
        for i in 0..count {
            acc += sec2::name(i, d.pieces).len() as f64;
            acc += bytes::section(t.as_bytes(), i).1 as f64;
        }
    }
    for j in 0..d.ntheta {
        acc += t.a_vertex(j).map_or(0.0, |v| v.iter().sum());
        acc += t.f_vertex(j).map_or(0.0, |v| v.iter().sum());
    }
    for p in 0..t.piece_count() {
        let Some(part) = t.partition(p) else { continue };
        for k in 0..part.vertex_count() {
            acc += part.vertex(k).map_or(0.0, |v| v.iter().sum());
            acc += part.left_inverse_row(k).map_or(0.0, |v| v.iter().sum());
        }
        for m in 0..part.monomial_count() {
            acc += part
                .monomial(m)
                .map_or(0.0, |v| v.iter().map(f64::from).sum());
        }
        acc += (part.row_count() + part.law_count()) as f64 + part.region_tolerance();
        for r in 0..part.region_count() {
            if let Some(v) = part.region(r) {
                acc += v.rows() as f64 + v.law() as f64 + v.k().iter().sum::<f64>();
                acc += v.value_b().unwrap_or(0.0);
            }
        }
        for l in 0..part.law_count() {
            if let Some(law) = part.law(l) {
                for m in 0..part.monomial_count() {
                    acc += law.f(m).map_or(0.0, |v| v.iter().sum());
                    acc += law.g(m).map_or(0.0, |v| v.iter().sum());
                }
            }
        }
        if let Some(s) = part.tree_stats() {
            acc += (s.leaves + s.leaf_entries + s.depth + s.bytes) as f64;
            for n in 0..s.nodes {
                match part.tree_node(n) {
                    Some(mpc_runtime::TreeNode::Leaf { first, count }) => {
                        acc += part
                            .tree_leaf(first, count)
                            .map_or(0.0, |v| v.iter().map(f64::from).sum());
                    }
                    Some(_) => {}
                    None => acc += 1.0,
                }
            }
            for q in 0..s.internal_nodes {
                acc += part
                    .tree_plane(q)
                    .map_or(0.0, |(a, b)| a.iter().sum::<f64>() + b);
            }
        }
        if let Some(a) = t.approximation(p) {
            acc += a.tolerance_abs + a.tolerance_rel + a.bound_abs + a.bound_rel;
        }
        if let Some(b) = t.stage_bounds(p) {
            acc += b.iter().sum::<f64>() + b.total();
        }
    }
    acc
}

/// The runtime at every point: strict (the outputs compared), with fallback, and the
/// piece location.
fn eval_all(t: &Table<'_>, points: &[(Vec<f64>, Vec<f64>)]) -> Vec<Option<Vec<f64>>> {
    let mut u = vec![0.0; t.dims().nu];
    let mut out = Vec::with_capacity(points.len());
    for (z, th) in points {
        let _ = t.locate_piece(th);
        let _ = t.evaluate_with_fallback(z, th, &mut u);
        let r = t.evaluate(z, th, &mut u);
        if let Err(EvalError::Corrupt) = r {
            // Counted as an error output like any other.
        }
        out.push(r.ok().map(|_| u.clone()));
    }
    out
}

/// The plot of piece 0 (what `plot` does: decode, scene, render to SVG).
fn plot(bytes: &[u8]) -> Result<usize, String> {
    let s = read_back_scheduled(bytes).map_err(|e| e.to_string())?;
    let _ = read_left_inverses(bytes).map_err(|e| e.to_string())?;
    let c = &s.pieces[0].controller;
    let opts = PlotOptions {
        name: "mutant".into(),
        slice: Slice::default_for(c.nz).map_err(|e| e.to_string())?,
        colouring: Colouring::Law,
        grid: 40,
        trajectory: None,
        piece: (s.pieces.len() > 1).then_some((0, s.pieces.len())),
        space: mpc_compile::plot::Space::Zhat,
    };
    let sc = scene(c, &opts).map_err(|e| e.to_string())?;
    let image = render(&sc, Format::Svg).map_err(|e| e.to_string())?;
    Ok(image.len())
}

#[derive(Clone, Debug, PartialEq)]
enum Verdict {
    Passed,
    Failed(String),
    Refused(String),
}

/// Everything the tools said about one mutant.
#[derive(Clone, Debug, Default)]
struct Outcome {
    accepted: bool,
    parse_error: String,
    check_failures: Option<Vec<String>>,
    verify: Option<Verdict>,
    differs: usize,
    max_du: f64,
    differs_inside: usize,
    signature_valid: bool,
    decoded_equal: Option<bool>,
    /// For a mutant that `verify` passes: whether `verify --rebuild` refuses it (it is not
    /// the table the spec compiles to).
    rebuild_refused: Option<bool>,
    crashes: Vec<(&'static str, String)>,
    hangs: Vec<&'static str>,
    seconds: BTreeMap<&'static str, f64>,
}

struct Runner<'a> {
    subject: &'a Subject,
    outcome: Outcome,
}

impl Runner<'_> {
    fn run<T: Send + 'static>(
        &mut self,
        tool: &'static str,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> Option<T> {
        let deadline = self
            .subject
            .deadlines
            .get(tool)
            .copied()
            .unwrap_or(MIN_DEADLINE);
        let (r, took) = guarded(deadline, f);
        *self.outcome.seconds.entry(tool).or_default() += took.as_secs_f64();
        match r {
            Run::Done(v) => Some(v),
            Run::Panicked(msg) => {
                self.outcome.crashes.push((tool, msg));
                None
            }
            Run::Hung => {
                self.outcome.hangs.push(tool);
                None
            }
        }
    }
}

/// Runs every tool on `bytes` (a mutant of `subject`, or the original itself).
fn run_tools(subject: &Subject, bytes: Vec<u8>) -> Outcome {
    let bytes = Arc::new(bytes);
    let mut r = Runner {
        subject,
        outcome: Outcome::default(),
    };
    let b = bytes.clone();
    let parsed = r.run("parse", move || {
        Table::parse(&b).map(|_| ()).map_err(|e| e.to_string())
    });
    match parsed {
        Some(Ok(())) => r.outcome.accepted = true,
        Some(Err(e)) => r.outcome.parse_error = e,
        None => {}
    }
    let accepted = r.outcome.accepted;
    if accepted {
        let (b, opts) = (bytes.clone(), subject.check.clone());
        r.outcome.check_failures = r.run("check", move || {
            let t = Table::parse(&b).unwrap();
            check_table(&t, &opts).failures
        });
        let b = bytes.clone();
        r.run("inspect", move || inspect_walk(&Table::parse(&b).unwrap()));
        let (b, points, inside) = (
            bytes.clone(),
            subject.points.clone(),
            subject.inside.clone(),
        );
        if let Some((p, i)) = r.run("eval", move || {
            let t = Table::parse(&b).unwrap();
            (eval_all(&t, &points), eval_all(&t, &inside))
        }) {
            let (n, max) = differences(&subject.out_points, &p);
            r.outcome.differs = n;
            r.outcome.max_du = max;
            r.outcome.differs_inside = differences(&subject.out_inside, &i).0;
        }
        let b = bytes.clone();
        let valid = r.run("verify-signature", move || {
            let t = Table::parse(&b).unwrap();
            t.verify_signature(&signer().public_key()).is_ok()
        });
        r.outcome.signature_valid = valid == Some(true);
    }
    // The tools that read the bytes themselves: they must refuse a rejected table cleanly.
    let b = bytes.clone();
    r.run("export-json", move || {
        JsonExport::from_table(&b).map(|j| {
            let text = serde_json::to_string(&j).unwrap_or_default();
            JsonExport::from_json_str(&text).is_ok()
        })
    });
    let b = bytes.clone();
    r.run("export-c", move || {
        export_c(&b, "mpc_table").map(|c| c.source.len())
    });
    let b = bytes.clone();
    r.run("decode", move || {
        (
            read_back_scheduled(&b).is_ok(),
            read_scheduled_trees(&b).is_ok(),
            read_left_inverses(&b).is_ok(),
            read_tail(&b).is_ok(),
        )
    });
    let b = bytes.clone();
    r.run("plot", move || plot(&b));
    let b = bytes.clone();
    r.run("sign", move || sign_table(&b, &signer()).map(|s| s.len()));
    let (b, original) = (bytes.clone(), subject.original.clone());
    r.outcome.decoded_equal = r
        .run("diff", move || {
            read_back_scheduled(&b).ok().map(|c| c == *original)
        })
        .flatten();
    let (b, problem) = (bytes.clone(), subject.problem.clone());
    r.outcome.verify = r.run("verify", move || {
        match verify(&problem, &b, SAMPLES, VERIFY_SEED) {
            Ok(rep) if rep.passed => Verdict::Passed,
            Ok(rep) => Verdict::Failed(if rep.structure.is_empty() {
                format!(
                    "sampled: feasible {} outside_but_feasible {} inside_but_infeasible {} value gap {:.2e} input mismatch {:.2e} violation {:.2e} solver failures {}",
                    rep.feasible,
                    rep.outside_but_feasible,
                    rep.inside_but_infeasible,
                    rep.max_value_gap,
                    rep.max_input_mismatch,
                    rep.max_constraint_violation,
                    rep.solver_failures
                )
            } else {
                format!("structure: {}", rep.structure.join("; "))
            }),
            Err(e) => Verdict::Refused(e.to_string()),
        }
    });
    if r.outcome.verify == Some(Verdict::Passed) && r.outcome.decoded_equal != Some(true) {
        let (b, problem) = (bytes.clone(), subject.problem.clone());
        r.outcome.rebuild_refused = r.run("verify --rebuild", move || {
            rebuild_mismatches(&problem, &b).map_or(true, |d| !d.is_empty())
        });
    }
    r.outcome
}

// ---------------------------------------------------------------------------------------
// The campaign

#[derive(Clone, Copy, Debug, Default)]
struct Counts {
    mutants: usize,
    rejected: usize,
    check_failed: usize,
    check_passed: usize,
    verify_failed: usize,
    differs: usize,
    differs_verify_passed: usize,
    differs_rebuild_passed: usize,
    inside_differs: usize,
    inside_differs_verify_passed: usize,
    signature_valid: usize,
    crashes: usize,
    hangs: usize,
}

impl Counts {
    fn add(&mut self, o: &Outcome, signed: bool) {
        self.mutants += 1;
        let verify_passed = o.verify == Some(Verdict::Passed);
        if !o.accepted {
            self.rejected += 1;
        } else {
            match &o.check_failures {
                Some(f) if f.is_empty() => self.check_passed += 1,
                Some(_) => self.check_failed += 1,
                None => {}
            }
            self.verify_failed += usize::from(!verify_passed);
            self.differs += usize::from(o.differs > 0);
            self.differs_verify_passed += usize::from(o.differs > 0 && verify_passed);
            self.differs_rebuild_passed +=
                usize::from(o.differs > 0 && verify_passed && o.rebuild_refused != Some(true));
            self.inside_differs += usize::from(o.differs_inside > 0);
            self.inside_differs_verify_passed += usize::from(o.differs_inside > 0 && verify_passed);
            self.signature_valid += usize::from(signed && o.signature_valid);
        }
        self.crashes += usize::from(!o.crashes.is_empty());
        self.hangs += usize::from(!o.hangs.is_empty());
    }

    fn merge(&mut self, c: &Counts) {
        self.mutants += c.mutants;
        self.rejected += c.rejected;
        self.check_failed += c.check_failed;
        self.check_passed += c.check_passed;
        self.verify_failed += c.verify_failed;
        self.differs += c.differs;
        self.differs_verify_passed += c.differs_verify_passed;
        self.differs_rebuild_passed += c.differs_rebuild_passed;
        self.inside_differs += c.inside_differs;
        self.inside_differs_verify_passed += c.inside_differs_verify_passed;
        self.signature_valid += c.signature_valid;
        self.crashes += c.crashes;
        self.hangs += c.hangs;
    }
}

const HEADINGS: [&str; 13] = [
    "mutants",
    "rejected",
    "check-failed",
    "check-passed",
    "verify-failed",
    "differs",
    "differs, verify PASSED",
    "differs, verify --rebuild PASSED",
    "inside-differs",
    "inside-differs, verify passed",
    "signature valid",
    "crashes",
    "hangs",
];

fn row(name: &str, c: &Counts) -> String {
    let v = [
        c.mutants,
        c.rejected,
        c.check_failed,
        c.check_passed,
        c.verify_failed,
        c.differs,
        c.differs_verify_passed,
        c.differs_rebuild_passed,
        c.inside_differs,
        c.inside_differs_verify_passed,
        c.signature_valid,
        c.crashes,
        c.hangs,
    ];
    let cells: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("| {name} | {} |", cells.join(" | "))
}

fn table_text(first: &str, rows: &[(String, Counts)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| {first} | {} |", HEADINGS.join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(HEADINGS.len()));
    for (n, c) in rows {
        let _ = writeln!(s, "{}", row(n, c));
    }
    s
}

/// A mutant that got through verify with a different output, crashed or hung a tool, or
/// kept a valid signature.
fn finding(subjects: &[Subject], seed: u64, m: &Mutant, o: &Outcome) -> Option<String> {
    let mut why = Vec::new();
    let verify_passed = o.verify == Some(Verdict::Passed);
    // A different output that verify passes is a finding unless `verify --rebuild` refuses
    // it: for an approximate spec, verify accepts any law within the spec's
    // max(tolerance_abs, tolerance_rel J*); only the rebuild says it is not the compiled one.
    if o.accepted && o.differs > 0 && verify_passed && o.rebuild_refused != Some(true) {
        why.push(format!(
            "output differs at {} of {SAMPLES} verify points (max |du| {:e}) but verify PASSED and verify --rebuild accepted it",
            o.differs, o.max_du,
        ));
    }
    for (tool, msg) in &o.crashes {
        why.push(format!("{tool} PANICKED: {msg}"));
    }
    for tool in &o.hangs {
        why.push(format!("{tool} HUNG"));
    }
    if subjects[m.subject].signed && o.signature_valid {
        why.push("signature still valid".into());
    }
    if why.is_empty() {
        return None;
    }
    let check = match &o.check_failures {
        None => "-".to_string(),
        Some(f) if f.is_empty() => "passed".into(),
        Some(f) => format!("failed ({})", f.first().cloned().unwrap_or_default()),
    };
    Some(format!(
        "SEED={seed} mutant #{}: {} / {} / {} {} at byte {} (+{}): {}; parse {}; check {check}; verify {:?}",
        m.index,
        subjects[m.subject].name,
        m.field,
        m.kind.name(),
        m.what,
        m.offset,
        m.len,
        why.join("; "),
        if o.accepted { "accepted".to_string() } else { format!("rejected ({})", o.parse_error) },
        o.verify
    ))
}

struct Report {
    per_table: Vec<(String, Counts)>,
    per_group: Vec<(String, Counts)>,
    per_kind: Vec<(String, Counts)>,
    total: Counts,
    findings: Vec<String>,
    noop: usize,
    seconds: f64,
    setup: f64,
    /// Classes of a table no mutant drew.
    uncovered: Vec<String>,
    tool_seconds: BTreeMap<&'static str, f64>,
}

impl Report {
    fn text(&self, seed: u64, mutants: usize) -> String {
        let mut rows = self.per_table.clone();
        rows.push(("total".into(), self.total));
        let mut s = format!(
            "mutation campaign: seed {seed}, {mutants} mutants requested, {} run ({} no-op draws skipped), {} verify samples, {:.1} s on {} threads (set-up {:.1} s)\n\n",
            self.total.mutants,
            self.noop,
            SAMPLES,
            self.seconds,
            workers(),
            self.setup
        );
        s += &table_text("table", &rows);
        s += "\n";
        s += &table_text("field class (all tables)", &self.per_group);
        s += "\n";
        s += &table_text("kind (all tables)", &self.per_kind);
        let tools: Vec<String> = self
            .tool_seconds
            .iter()
            .map(|(t, x)| format!("{t} {x:.1} s"))
            .collect();
        let _ = writeln!(s, "\ntool time (summed over threads): {}", tools.join(", "));
        if !self.uncovered.is_empty() {
            let _ = writeln!(s, "classes not drawn: {}", self.uncovered.join(", "));
        }
        if self.findings.is_empty() {
            s += "\nno mutant got through verify with a different output, crashed or hung a tool\n";
        } else {
            let _ = writeln!(s, "\n{} findings:", self.findings.len());
            for f in &self.findings {
                let _ = writeln!(s, "  {f}");
            }
        }
        s
    }
}

fn workers() -> usize {
    std::thread::available_parallelism().map_or(2, |n| n.get())
}

/// Per-tool deadlines: at least [`MIN_DEADLINE`], at least 40× the time on the original.
fn calibrate(subjects: &mut [Subject]) {
    for s in subjects.iter_mut() {
        let o = run_tools(s, s.bytes.to_vec());
        assert!(
            o.accepted && o.crashes.is_empty() && o.hangs.is_empty(),
            "{}: the original must parse and run every tool: {o:?}",
            s.name
        );
        assert_eq!(
            o.check_failures,
            Some(vec![]),
            "{}: the original fails check",
            s.name
        );
        assert_eq!(
            o.verify,
            Some(Verdict::Passed),
            "{}: the original fails verify",
            s.name
        );
        assert_eq!(
            o.differs + o.differs_inside,
            0,
            "{}: outputs not reproducible",
            s.name
        );
        assert_eq!(o.signature_valid, s.signed, "{}: signature", s.name);
        // The comparison points are verify's: the original is inside at as many of them as
        // verify finds feasible (an exact or passing table: inside iff feasible).
        let rep = verify(&s.problem, &s.bytes, SAMPLES, VERIFY_SEED).unwrap();
        let inside = s.out_points.iter().filter(|u| u.is_some()).count();
        assert_eq!(
            (
                rep.feasible,
                rep.outside_but_feasible,
                rep.inside_but_infeasible
            ),
            (inside, 0, 0),
            "{}: the comparison points are not verify's",
            s.name
        );
        let deadlines = o
            .seconds
            .iter()
            .map(|(&t, &x)| (t, MIN_DEADLINE.max(Duration::from_secs_f64(40.0 * x))))
            .collect();
        s.deadlines = deadlines;
    }
}

fn campaign(seed: u64, mutants: usize, check: &CheckOptions, progress: bool) -> Report {
    install_panic_hook();
    let start = Instant::now();
    let mut subjects = subjects(check);
    calibrate(&mut subjects);
    let setup = start.elapsed().as_secs_f64();
    let subjects = &subjects;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(Mutant, Outcome)>> = Mutex::new(Vec::new());
    let noop = AtomicUsize::new(0);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mutation-campaign");
    let _ = std::fs::create_dir_all(&dir);
    std::thread::scope(|scope| {
        for w in 0..workers() {
            let (next, results, noop, dir) = (&next, &results, &noop, &dir);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= mutants {
                    break;
                }
                let Some((m, bytes)) = make_mutant(subjects, seed, i) else {
                    noop.fetch_add(1, Ordering::Relaxed);
                    continue;
                };
                // Where an abort (which no catch_unwind sees) would have happened.
                let _ = std::fs::write(
                    dir.join(format!("current-{w}.txt")),
                    format!("SEED={seed} mutant #{i}: {m:?}\n"),
                );
                let o = run_tools(&subjects[m.subject], bytes);
                let mut res = results.lock().unwrap();
                res.push((m, o));
                if progress && res.len() % 100 == 0 {
                    eprintln!(
                        "  {} mutants done, {:.0} s",
                        res.len(),
                        start.elapsed().as_secs_f64()
                    );
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|(m, _)| m.index);
    let mut per_table = vec![Counts::default(); subjects.len()];
    let mut per_group: BTreeMap<&'static str, Counts> = BTreeMap::new();
    let mut per_kind: BTreeMap<&'static str, Counts> = BTreeMap::new();
    let mut total = Counts::default();
    let mut findings = Vec::new();
    let mut tool_seconds = BTreeMap::new();
    for (m, o) in &results {
        let signed = subjects[m.subject].signed;
        per_table[m.subject].add(o, signed);
        per_group.entry(m.group).or_default().add(o, signed);
        per_kind.entry(m.kind.name()).or_default().add(o, signed);
        for (t, x) in &o.seconds {
            *tool_seconds.entry(*t).or_insert(0.0) += x;
        }
        findings.extend(finding(subjects, seed, m, o));
    }
    for c in &per_table {
        total.merge(c);
    }
    let mut uncovered = Vec::new();
    for (i, s) in subjects.iter().enumerate() {
        for c in &s.classes {
            if !results.iter().any(|(m, _)| m.subject == i && &m.class == c) {
                uncovered.push(format!("{}: {c}", s.name));
            }
        }
    }
    Report {
        per_table: subjects
            .iter()
            .zip(per_table)
            .map(|(s, c)| (s.name.to_string(), c))
            .collect(),
        per_group: per_group
            .into_iter()
            .map(|(k, c)| (k.to_string(), c))
            .collect(),
        per_kind: per_kind
            .into_iter()
            .map(|(k, c)| (k.to_string(), c))
            .collect(),
        total,
        findings,
        noop: noop.into_inner(),
        seconds: start.elapsed().as_secs_f64(),
        setup,
        tool_seconds,
        uncovered,
    }
}

fn env_or(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v}: not a number")),
        Err(_) => default,
    }
}

fn assert_clean(report: &Report, text: &str) {
    let t = &report.total;
    assert!(
        t.crashes == 0 && t.hangs == 0 && t.differs_rebuild_passed == 0 && t.signature_valid == 0,
        "mutation campaign: {} crashes, {} hangs, {} mutants with a different output that pass verify and verify --rebuild, {} with a valid signature\n{text}",
        t.crashes,
        t.hangs,
        t.differs_rebuild_passed,
        t.signature_valid
    );
}

/// `check` in the short slice: fewer sample points (the UR5 table's 4 556 regions take
/// seconds with the defaults); the long campaign uses the defaults.
fn short_check() -> CheckOptions {
    CheckOptions {
        samples_per_region: 2,
        box_samples: 200,
        ..CheckOptions::default()
    }
}

/// The slice in `make test`: every field class of every table, fixed seed.
#[test]
fn short_campaign() {
    let report = campaign(SHORT_SEED, SHORT_MUTANTS, &short_check(), false);
    let text = report.text(SHORT_SEED, SHORT_MUTANTS);
    println!("{text}");
    // The slice reaches every class of every table.
    assert_eq!(report.total.mutants + report.noop, SHORT_MUTANTS);
    assert!(
        report.uncovered.is_empty(),
        "not drawn: {:?}",
        report.uncovered
    );
    assert!(report.total.rejected > 0 && report.total.check_passed > 0);
    assert_clean(&report, &text);
}

/// `make mutation-test` (MUTANTS, SEED): prints the count table.
#[test]
#[ignore = "long; run with `make mutation-test`"]
fn long_campaign() {
    let seed = env_or("SEED", LONG_SEED);
    let mutants = env_or("MUTANTS", LONG_MUTANTS as u64) as usize;
    let report = campaign(seed, mutants, &CheckOptions::default(), true);
    let text = report.text(seed, mutants);
    println!("{text}");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mutation-campaign");
    let path = dir.join(format!("report-seed{seed}-n{mutants}.md"));
    if std::fs::write(&path, &text).is_ok() {
        println!("report written to {}", path.display());
    }
    assert_clean(&report, &text);
}
