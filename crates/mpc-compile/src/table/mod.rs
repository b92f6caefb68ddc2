//! Binary table writer (format version 1, see `docs/table-format.md`) and read-back through
//! `mpc-runtime`'s parser.
//!
//! The layout constants come from [`mpc_runtime::format`], so writer and reader share one
//! definition. Output is deterministic: the bytes depend only on the [`ExplicitController`]
//! (and the tree options), never on time, addresses or hash-map order.
//!
//! # Examples
//!
//! A hand-made controller for a scalar LTI system (nz = nu = nθ = 1, d = 0) with two regions
//! `ẑ <= 0` (u = −ẑ) and `ẑ >= 0` (u = −0.5 ẑ), written, evaluated by the runtime and read back:
//!
//! ```
//! use mpc_compile::table::{
//!     read_back, write_table, write_table_with, AffineLaw, ExplicitController, Region,
//!     TableWriteError, WriteOptions,
//! };
//! use mpc_runtime::Table;
//!
//! let law = |gain: f64| AffineLaw { f: vec![gain], g: vec![0.0] };
//! let c = ExplicitController {
//!     nz: 1,
//!     nu: 1,
//!     ntheta: 1,
//!     degree: 0,
//!     monomials: vec![vec![0]],
//!     a_vertices: vec![vec![1.0]], // ẑ = z
//!     f_vertices: vec![vec![0.0]],
//!     laws: vec![law(-1.0), law(-0.5)],
//!     regions: vec![
//!         Region { h: vec![1.0, -1.0], k: vec![0.0, 2.0], law: 0, value: None }, // −2 <= ẑ <= 0
//!         Region { h: vec![-1.0, 1.0], k: vec![0.0, 2.0], law: 1, value: None }, // 0 <= ẑ <= 2
//!     ],
//!     region_tolerance: 1e-9,
//!     spec_hash: [0; 32],
//! };
//! let bytes = write_table(&c).unwrap();
//! let table = Table::parse(&bytes).unwrap();
//! let mut u = [0.0];
//! table.evaluate(&[1.5], &[1.0], &mut u).unwrap();
//! assert_eq!(u, [-0.75]);
//! assert_eq!(read_back(&bytes).unwrap(), c); // the tree is not part of the controller
//!
//! // Without the tree the runtime searches sequentially; the answers are the same.
//! let flat = write_table_with(&c, &WriteOptions { tree: None }).unwrap();
//! assert!(Table::parse(&flat).unwrap().tree_stats().is_none());
//!
//! // An inconsistent controller is rejected before anything is encoded.
//! let mut bad = c.clone();
//! bad.regions[1].law = 7;
//! assert!(matches!(write_table(&bad), Err(TableWriteError::LawIndex { law: 7, .. })));
//! ```

pub mod check;
pub mod diff;
mod encode;
mod load;
pub mod sign;
pub mod tree;
mod v2;

use std::fs;
use std::io::Write;
use std::path::Path;

use mpc_runtime::{Table, TableError, MAX_DEGREE, MAX_MONOMIALS, MAX_NTHETA, MAX_NU, MAX_NZ};

pub use crate::controller::{
    vertex_system, AffineLaw, ControllerPiece, ExplicitController, Region, ScheduledController,
    SCHEDULING_TOLERANCE,
};
pub(crate) use load::MAX_TABLE_FILE;
pub use load::{parse_table, read_table_bytes, TableLoadError};
pub(crate) use tree::PointLocationTree;
pub use tree::TreeOptions;
pub use v2::{
    left_inverse, left_inverse_error, signed_message, ApproximationRecord, LeftInverseError,
    RoundingRecord, SignatureRecord, StageBoundsRecord, TableSigner, TailRecords, TailSections,
};

/// Options of [`write_table_with`].
#[derive(Clone, Debug, PartialEq)]
pub struct WriteOptions {
    /// Build and store the point-location tree; `None` writes an empty tree section and the
    /// runtime then searches sequentially.
    pub tree: Option<TreeOptions>,
}

impl WriteOptions {
    /// Checks the tree options, when a tree is built ([`TreeOptions::validate`]).
    pub fn validate(&self) -> Result<(), crate::options::OptionsError> {
        match &self.tree {
            Some(t) => t.validate().map_err(|e| e.within("WriteOptions", "tree")),
            None => Ok(()),
        }
    }
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            tree: Some(TreeOptions::default()),
        }
    }
}

/// Why a controller could not be written.
#[derive(Debug, thiserror::Error)]
pub enum TableWriteError {
    /// A dimension is zero, too large for the runtime, or inconsistent with a vector length.
    #[error("inconsistent controller: {0}")]
    Dimension(String),
    /// A piece's vertices have no left inverse.
    #[error("inconsistent controller: piece {piece}: {source}")]
    LeftInverse {
        /// The piece.
        piece: usize,
        /// Why.
        source: v2::LeftInverseError,
    },
    /// A number is NaN or infinite.
    #[error("non-finite number in {what} at index {index}")]
    NonFinite {
        /// Which field.
        what: String,
        /// Index inside that field.
        index: usize,
    },
    /// A region refers to a law that does not exist.
    #[error("region {region} refers to law {law}, but there are {laws} laws")]
    LawIndex {
        /// Region index.
        region: usize,
        /// Law index given.
        law: usize,
        /// Number of laws.
        laws: usize,
    },
    /// Some regions carry a value and others do not.
    #[error("values must be given for every region or for none")]
    MixedValues,
    /// The monomial list is not the full set of distinct exponent vectors of the degree.
    #[error("bad monomials: {0}")]
    Monomials(String),
    /// Building the point-location tree failed.
    #[error("point-location tree: {0}")]
    Tree(String),
    /// The input table is not valid.
    #[error("input table: {0}")]
    Input(TableError),
    /// The runtime rejected the written bytes (a writer bug; never expected).
    #[error("runtime rejects the written table: {0}")]
    SelfCheck(TableError),
    /// An option outside its domain ([`WriteOptions::validate`], [`TreeOptions::validate`]).
    #[error("options: {0}")]
    Options(#[from] crate::options::OptionsError),
    /// File system error while writing.
    #[error("writing {path}: {source}")]
    Io {
        /// Target path.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
}

fn dim_err(msg: String) -> TableWriteError {
    TableWriteError::Dimension(msg)
}

fn check_len(what: &str, got: usize, want: usize) -> Result<(), TableWriteError> {
    if got == want {
        Ok(())
    } else {
        Err(dim_err(format!("{what} has length {got}, expected {want}")))
    }
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), TableWriteError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(index) => Err(TableWriteError::NonFinite {
            what: what.to_string(),
            index,
        }),
    }
}

fn check_range(what: &str, v: usize, min: usize, max: usize) -> Result<(), TableWriteError> {
    if v < min || v > max {
        Err(dim_err(format!("{what} = {v} outside {min}..={max}")))
    } else {
        Ok(())
    }
}

/// Checks every consistency rule the runtime enforces, with messages in controller terms.
pub fn validate(c: &ExplicitController) -> Result<(), TableWriteError> {
    check_range("nz", c.nz, 1, MAX_NZ)?;
    check_range("nu", c.nu, 1, MAX_NU)?;
    check_range("ntheta", c.ntheta, 1, MAX_NTHETA)?;
    check_range("degree", c.degree, 0, MAX_DEGREE)?;
    let m = crate::dense::binomial((c.degree + c.ntheta - 1) as u64, c.degree as u64)
        .and_then(|m| usize::try_from(m).ok())
        .filter(|&m| m <= MAX_MONOMIALS)
        .ok_or_else(|| dim_err("too many monomials for the runtime".into()))?;
    if c.monomials.len() != m {
        return Err(TableWriteError::Monomials(format!(
            "{} monomials given, degree {} in {} variables has {m}",
            c.monomials.len(),
            c.degree,
            c.ntheta
        )));
    }
    for (i, a) in c.monomials.iter().enumerate() {
        check_len(&format!("monomial {i}"), a.len(), c.ntheta)?;
        if a.iter().map(|&e| u64::from(e)).sum::<u64>() != c.degree as u64 {
            return Err(TableWriteError::Monomials(format!(
                "monomial {i} {a:?} does not have degree {}",
                c.degree
            )));
        }
        if c.monomials[..i].contains(a) {
            return Err(TableWriteError::Monomials(format!(
                "monomial {i} {a:?} repeated"
            )));
        }
    }
    check_len("a_vertices", c.a_vertices.len(), c.ntheta)?;
    check_len("f_vertices", c.f_vertices.len(), c.ntheta)?;
    for j in 0..c.ntheta {
        check_len(
            &format!("a_vertices[{j}]"),
            c.a_vertices[j].len(),
            c.nz * c.nz,
        )?;
        check_finite(&format!("a_vertices[{j}]"), &c.a_vertices[j])?;
        check_len(&format!("f_vertices[{j}]"), c.f_vertices[j].len(), c.nz)?;
        check_finite(&format!("f_vertices[{j}]"), &c.f_vertices[j])?;
    }
    if c.laws.is_empty() || c.laws.len() > u32::MAX as usize {
        return Err(dim_err(format!("{} laws", c.laws.len())));
    }
    for (l, law) in c.laws.iter().enumerate() {
        check_len(&format!("laws[{l}].f"), law.f.len(), m * c.nu * c.nz)?;
        check_finite(&format!("laws[{l}].f"), &law.f)?;
        check_len(&format!("laws[{l}].g"), law.g.len(), m * c.nu)?;
        check_finite(&format!("laws[{l}].g"), &law.g)?;
    }
    if c.regions.is_empty() || c.regions.len() >= u32::MAX as usize {
        return Err(dim_err(format!("{} regions", c.regions.len())));
    }
    let with_values = c.regions.iter().filter(|r| r.value.is_some()).count();
    if with_values != 0 && with_values != c.regions.len() {
        return Err(TableWriteError::MixedValues);
    }
    let mut rows: u64 = 0;
    for (i, r) in c.regions.iter().enumerate() {
        check_len(&format!("regions[{i}].h"), r.h.len(), r.k.len() * c.nz)?;
        check_finite(&format!("regions[{i}].h"), &r.h)?;
        check_finite(&format!("regions[{i}].k"), &r.k)?;
        if r.law >= c.laws.len() {
            return Err(TableWriteError::LawIndex {
                region: i,
                law: r.law,
                laws: c.laws.len(),
            });
        }
        if let Some((a, b)) = &r.value {
            check_len(&format!("regions[{i}].value.a"), a.len(), c.nz)?;
            check_finite(&format!("regions[{i}].value.a"), a)?;
            check_finite(&format!("regions[{i}].value.b"), &[*b])?;
        }
        rows += r.k.len() as u64;
    }
    if rows > u64::from(u32::MAX) {
        return Err(dim_err(format!("{rows} H rows exceed the u32 range")));
    }
    if !(c.region_tolerance.is_finite() && c.region_tolerance >= 0.0) {
        return Err(dim_err(format!(
            "region_tolerance = {} must be finite and >= 0",
            c.region_tolerance
        )));
    }
    Ok(())
}

impl ScheduledController {
    /// Checks the piece geometry and every piece's controller against the global data.
    pub(crate) fn validate(&self) -> Result<(), TableWriteError> {
        let dim = |m: String| TableWriteError::Dimension(m);
        if self.pieces.is_empty() {
            return Err(dim("a scheduled controller needs at least one piece".into()));
        }
        if self.a_vertices.len() != self.ntheta || self.f_vertices.len() != self.ntheta {
            return Err(dim(format!(
                "{} A and {} f vertices for nθ = {}",
                self.a_vertices.len(),
                self.f_vertices.len(),
                self.ntheta
            )));
        }
        if !(self.scheduling_tolerance.is_finite()
            && (0.0..=1e-3).contains(&self.scheduling_tolerance))
        {
            return Err(dim(format!(
                "scheduling_tolerance = {} must be in 0..=1e-3",
                self.scheduling_tolerance
            )));
        }
        for (p, piece) in self.pieces.iter().enumerate() {
            let c = &piece.controller;
            if piece.vertices.is_empty() || piece.vertices.len() > self.ntheta {
                return Err(dim(format!(
                    "piece {p} has {} vertices (1..={} allowed)",
                    piece.vertices.len(),
                    self.ntheta
                )));
            }
            for (k, v) in piece.vertices.iter().enumerate() {
                let on_simplex = v.len() == self.ntheta
                    && v.iter().all(|x| x.is_finite() && *x >= -1e-12)
                    && (v.iter().sum::<f64>() - 1.0).abs() <= 1e-9;
                if !on_simplex {
                    return Err(dim(format!(
                        "piece {p} vertex {k} {v:?} is not a point of Θ"
                    )));
                }
            }
            let same = c.nz == self.nz
                && c.nu == self.nu
                && c.degree == self.degree
                && c.ntheta == piece.vertices.len()
                && c.region_tolerance == self.region_tolerance
                && c.spec_hash == self.spec_hash;
            if !same {
                return Err(dim(format!(
                    "piece {p}: its controller's dimensions, tolerance or hash differ from the table's"
                )));
            }
            validate(c)?;
            for (k, v) in piece.vertices.iter().enumerate() {
                if c.a_vertices[k] != vertex_system(&self.a_vertices, v)
                    || c.f_vertices[k] != vertex_system(&self.f_vertices, v)
                {
                    return Err(dim(format!(
                        "piece {p} vertex {k}: its A/f are not the vertex systems at the vertex"
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Validates `c`, builds the point-location tree with default options and encodes the table.
pub fn write_table(c: &ExplicitController) -> Result<Vec<u8>, TableWriteError> {
    write_table_with(c, &WriteOptions::default())
}

/// As [`write_table`] with explicit options. The result is parsed back by the runtime as a
/// self-check before it is returned.
pub fn write_table_with(
    c: &ExplicitController,
    opts: &WriteOptions,
) -> Result<Vec<u8>, TableWriteError> {
    opts.validate()?;
    validate(c)?;
    let tree = match &opts.tree {
        Some(t) => Some(tree::build_tree(c, t)?),
        None => None,
    };
    let bytes = encode::encode(c, tree.as_ref())?;
    Table::parse(&bytes).map_err(TableWriteError::SelfCheck)?;
    Ok(bytes)
}

/// [`write_scheduled_table_with`] with the default options (tree built).
pub fn write_scheduled_table(c: &ScheduledController) -> Result<Vec<u8>, TableWriteError> {
    write_scheduled_table_with(c, &WriteOptions::default())
}

/// Writes a scheduled controller in format version 3 (one tree per piece, built with `opts`
/// on the piece's controller). Self-checked like [`write_table_with`].
pub fn write_scheduled_table_with(
    c: &ScheduledController,
    opts: &WriteOptions,
) -> Result<Vec<u8>, TableWriteError> {
    write_scheduled_table_tail(c, opts, &TailSections::default())
}

/// As [`write_scheduled_table_with`], with the precision and the optional certificate and
/// signature sections. For `f32` the controller's numbers must be `f32` values already
/// ([`ScheduledController::rounded_to_f32`]) and the trees are built with the `f32` margin.
pub fn write_scheduled_table_tail(
    c: &ScheduledController,
    opts: &WriteOptions,
    tail: &TailSections<'_>,
) -> Result<Vec<u8>, TableWriteError> {
    opts.validate()?;
    c.validate()?;
    if tail.precision == mpc_runtime::Precision::F32 && !c.is_f32() {
        return Err(TableWriteError::Dimension(
            "an f32 table is written from a controller rounded to f32 (a writer bug)".into(),
        ));
    }
    let mut trees = Vec::with_capacity(c.pieces.len());
    for piece in &c.pieces {
        trees.push(match &opts.tree {
            Some(t) => {
                let t = match tail.precision {
                    mpc_runtime::Precision::F64 => t.clone(),
                    mpc_runtime::Precision::F32 => t.for_f32(),
                };
                Some(tree::build_tree(&piece.controller, &t)?)
            }
            None => None,
        });
    }
    let bytes = v2::encode_v3(c, &trees, tail)?;
    Table::parse(&bytes).map_err(TableWriteError::SelfCheck)?;
    Ok(bytes)
}

/// Writes the table of a scheduled controller (default options) to `path` atomically, as
/// [`write_table_file`] does.
pub fn write_scheduled_table_file(
    c: &ScheduledController,
    path: &Path,
) -> Result<(), TableWriteError> {
    let bytes = write_scheduled_table_with(c, &WriteOptions::default())?;
    write_bytes_atomically(&bytes, path)
}

/// Decodes a table of either version into a [`ScheduledController`] (a version-1 table is
/// [`ScheduledController::whole_simplex`]), through `mpc-runtime`'s parser. Trees are not part
/// of the controller; see [`read_scheduled_trees`].
pub fn read_back_scheduled(bytes: &[u8]) -> Result<ScheduledController, TableError> {
    let t = Table::parse(bytes)?;
    if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
        return Ok(ScheduledController::whole_simplex(read_back(bytes)?));
    }
    Ok(v2::parse_and_decode(bytes)?.controller)
}

/// The point-location tree of every piece (one entry for a version-1 table), `None` for a
/// piece stored without one. Region indices are local to the piece.
pub fn read_scheduled_trees(bytes: &[u8]) -> Result<Vec<Option<PointLocationTree>>, TableError> {
    let t = Table::parse(bytes)?;
    if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
        return Ok(vec![tree::read_tree(bytes)?]);
    }
    Ok(v2::parse_and_decode(bytes)?.trees)
}

/// The stored left inverse L_P of every piece (rows k = 0 .. n_P − 1, nθ entries each); the
/// identity for a version-1 table.
pub fn read_left_inverses(bytes: &[u8]) -> Result<Vec<Vec<Vec<f64>>>, TableError> {
    let t = Table::parse(bytes)?;
    if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
        let n = t.dims().ntheta;
        let id = (0..n)
            .map(|j| (0..n).map(|i| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        return Ok(vec![id]);
    }
    Ok(v2::parse_and_decode(bytes)?.left_inverses)
}

/// The tail sections of a table (both absent for a version-1 table).
pub fn read_tail(bytes: &[u8]) -> Result<TailRecords, TableError> {
    let t = Table::parse(bytes)?;
    if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
        return Ok(TailRecords::default());
    }
    Ok(v2::parse_and_decode(bytes)?.tail)
}

/// Writes the table of `c` to `path` atomically: a temporary file in the same directory is
/// written, flushed to disk (`fsync`) and renamed over `path`; the directory is then synced.
/// A crash leaves either the old file or the new one, never a partial table.
pub fn write_table_file(c: &ExplicitController, path: &Path) -> Result<(), TableWriteError> {
    let bytes = write_table(c)?;
    write_bytes_atomically(&bytes, path)
}

/// The atomic file write used by [`write_table_file`], for already encoded bytes.
///
/// An existing `path` must be a regular file that is not read-only (a device such as
/// `/dev/null`, a FIFO or a directory is refused, never replaced); its permissions are kept.
/// A symbolic link is written through: the link stays and its target is replaced. A process
/// killed between write and rename (`kill -9`) leaves `.NAME.tmp.HOST.PID` beside the target
/// ([`temp_host_id`]); the next write to the same target on the same host removes every such
/// file of this host whose process is no longer alive ([`remove_stale_temp_files`]).
pub fn write_bytes_atomically(bytes: &[u8], path: &Path) -> Result<(), TableWriteError> {
    let io = |source: std::io::Error| TableWriteError::Io {
        path: path.display().to_string(),
        source,
    };
    // A symbolic link is written through (the link is kept, its target replaced); a
    // dangling one is refused. An existing target must be a regular, writable file: a device,
    // FIFO, socket or directory is never replaced, and its permissions are kept.
    let resolved;
    let mut path = path;
    if fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        resolved = fs::canonicalize(path).map_err(|_| {
            io(std::io::Error::other(
                "dangling symbolic link; give a file path",
            ))
        })?;
        path = &resolved;
    }
    let existing = match fs::metadata(path) {
        Ok(m) if !m.is_file() => {
            return Err(io(std::io::Error::other(
                "not a regular file (a device, FIFO, socket or directory is never replaced); give a file path",
            )))
        }
        Ok(m) if m.permissions().readonly() => {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::PermissionDenied,
                "the file is read-only; it is not replaced",
            )))
        }
        Ok(m) => Some(m.permissions()),
        Err(_) => None,
    };
    let name = path
        .file_name()
        .ok_or_else(|| io(std::io::Error::other("path has no file name")))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    remove_stale_temp_files(&dir, name);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp.{}.{}", temp_host_id(), std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        if let Some(p) = &existing {
            f.set_permissions(p.clone())?;
        }
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        // Persist the rename itself (directories can be opened and synced on Unix).
        #[cfg(unix)]
        fs::File::open(&dir)?.sync_all()?;
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Longest host part of a temp file name (characters).
const MAX_HOST_ID: usize = 64;

/// The host part of temp file names: this machine's host name (`/proc/sys/kernel/hostname`,
/// else `/etc/hostname`, else `$HOSTNAME`, else `host`) with every character but ASCII
/// letters, digits and `-` replaced by `_`, at most 64 characters. A directory shared by the
/// nodes of a cluster holds temp files of several hosts; a PID only means something on its own
/// host.
pub(crate) fn temp_host_id() -> String {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| {
        let read = |p: &str| crate::input::read_bounded_text(Path::new(p), 4096).ok();
        let name = read("/proc/sys/kernel/hostname")
            .or_else(|| read("/etc/hostname"))
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_default();
        let id: String = name
            .trim()
            .chars()
            .take(MAX_HOST_ID)
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        if id.is_empty() {
            "host".into()
        } else {
            id
        }
    })
    .clone()
}

/// Removes the `.NAME.tmp.HOST.PID` files in `dir` left by writers of `name` on this host
/// ([`temp_host_id`]) that were killed before their rename: those whose PID names no running
/// process. Temp files of other hosts (another node's write in progress on a shared
/// directory) and of the older `.NAME.tmp.PID` form (host unknown) are kept. Where liveness
/// cannot be told (no `/proc`, as outside Linux) nothing is removed; a PID reused by another
/// process only keeps a stale file, never removes a live one. Errors are ignored: the cleanup
/// must not fail the write.
pub(crate) fn remove_stale_temp_files(dir: &Path, name: &std::ffi::OsStr) {
    let proc_fs = Path::new("/proc");
    if !proc_fs.join("self").exists() {
        return;
    }
    let Some(name) = name.to_str() else {
        return;
    };
    let prefix = format!(".{name}.tmp.{}.", temp_host_id());
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name.to_str().and_then(|n| n.strip_prefix(&prefix)) else {
            continue;
        };
        let is_pid = !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit());
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_pid && is_file && pid != std::process::id().to_string() && !proc_fs.join(pid).exists()
        {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Decodes a table back into an [`ExplicitController`] through `mpc-runtime`'s parser (so it
/// accepts exactly what the runtime accepts). The tree, if any, is not part of the controller;
/// see [`tree::read_tree`].
pub fn read_back(bytes: &[u8]) -> Result<ExplicitController, TableError> {
    let t = Table::parse(bytes)?;
    let d = t.dims();
    // The views exist for every index below `dims`, as `parse` has checked the layout.
    let missing = TableError::Overflow;
    let mut monomials = Vec::with_capacity(d.monomials);
    for m in 0..d.monomials {
        monomials.push(t.monomial(m).ok_or(missing)?.iter().collect());
    }
    let mut a_vertices = Vec::with_capacity(d.ntheta);
    let mut f_vertices = Vec::with_capacity(d.ntheta);
    for j in 0..d.ntheta {
        a_vertices.push(t.a_vertex(j).ok_or(missing)?.iter().collect());
        f_vertices.push(t.f_vertex(j).ok_or(missing)?.iter().collect());
    }
    let mut laws = Vec::with_capacity(d.laws);
    for l in 0..d.laws {
        let v = t.law(l).ok_or(missing)?;
        laws.push(AffineLaw {
            f: v.f_all().iter().collect(),
            g: v.g_all().iter().collect(),
        });
    }
    let mut regions = Vec::with_capacity(d.regions);
    for r in 0..d.regions {
        let v = t.region(r).ok_or(missing)?;
        let value = match (v.value_a(), v.value_b()) {
            (Some(a), Some(b)) => Some((a.iter().collect(), b)),
            _ => None,
        };
        regions.push(Region {
            h: v.h().iter().collect(),
            k: v.k().iter().collect(),
            law: v.law(),
            value,
        });
    }
    Ok(ExplicitController {
        nz: d.nz,
        nu: d.nu,
        ntheta: d.ntheta,
        degree: d.degree,
        monomials,
        a_vertices,
        f_vertices,
        laws,
        regions,
        region_tolerance: t.region_tolerance(),
        spec_hash: t.spec_hash(),
    })
}
