//! Checkpoints of a build: every finished (stage, piece) mpLP, and every explored grid cell
//! of a first-stage mpLP, as one bincode file in a work directory, so that a build can
//! resume after it was killed and so that the units of work can run as separate jobs
//! (`mpc-compile plan / run-part / merge`, docs/cluster.md).
//!
//! A file is `MAGIC`, a bincode [`Header`] and payload, and the SHA-256 of everything
//! before it. A file is used only when its digest, its header (format, compiler version,
//! spec hash, options, stage, piece, part) and its payload all check; anything else is
//! reported as a warning and the unit is computed again. bincode keeps every `f64` bit for
//! bit, so a unit read back is exactly the unit computed: tables do not depend on which
//! units came from checkpoints.
//!
//! Files are read with [`crate::input::read_bounded`] (regular files only, size checked
//! before reading, at most [`Checkpoints::size_limit`] bytes). The digest is not keyed: it
//! finds truncation and accidental corruption, not a file rewritten on purpose with its
//! digest recomputed. A work directory must therefore be trusted (docs/cluster.md,
//! "Trust"); what a payload can be checked against without solving its mpLP again is
//! checked at load ([`check_stage_unit`], [`check_first_stage_unit`], [`check_cell`]):
//! dimensions and finiteness (so that a payload of another shape is refused, never a
//! panic), non-empty sets, and the stage's LP rebuilt from the previous stage and solved at
//! sample points of the unit.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{CompileOptions, CostToGo, FirstStageChoice, FirstStageKind, StageReport};
use crate::dense::dot;
use crate::geometry::HPolytope;
use crate::mplp::{
    ApproximationOptions, ApproximationReport, AtPoint, CellOutcome, CriticalRegion, Mplp,
    MplpSolution, PointLp,
};
use crate::spec::Problem;
use crate::tolerances::{MPLP_ROW_ZERO, VERIFY_VALUE_GAP, VERIFY_VIOLATION};

/// Version of the checkpoint layout; raise it whenever a payload type changes (2: the
/// approximation report counts triangles and regions apart; 3: a stage report carries the
/// envelope report of an approximated stage; 4: a stage's envelope certificate carries its
/// certified excess, an approximate first stage records whether the exact one was kept; 5: an
/// approximate first stage past two states holds merged regions, where an older unit holds
/// one region per simplex and would give another table than a fresh build).
pub(crate) const CHECKPOINT_FORMAT: u32 = 5;
/// First bytes of every checkpoint file.
const MAGIC: &[u8; 8] = b"MPCCKPT\0";
/// Length of the SHA-256 trailer.
const DIGEST_LEN: usize = 32;

/// What a build does with its work directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CheckpointMode {
    /// Compute every unit and write its checkpoint (existing ones are replaced).
    Write,
    /// Use every valid checkpoint, compute and write the others (`build --resume`).
    Resume,
    /// Use checkpoints only: a missing or invalid unit is an error (`merge`).
    Require,
}

/// The work directory of one spec under one set of options.
#[derive(Clone, Debug)]
pub struct Checkpoints {
    dir: PathBuf,
    mode: CheckpointMode,
    spec_hash: [u8; 32],
    options_hash: [u8; 32],
    /// Largest file of a stage `j ≥ 1` read ([`stage_checkpoint_limit`]).
    stage_limit: u64,
}

/// Largest checkpoint of a first-stage unit (the whole first stage of a piece, or one cell
/// of it) that is read: 4 GiB. A first stage whose table the table tools can read
/// ([`crate::table::MAX_TABLE_FILE`], 1 GiB) has a checkpoint a few times larger, since it
/// keeps the law of every decision variable and the basis of every region, not only the
/// laws of `u` (measured: 1.7 times the table on besselmann_lpv, 2.2 times on
/// ur5_aux16_slow).
pub(crate) const FIRST_STAGE_CHECKPOINT_LIMIT: u64 = 4 * crate::table::MAX_TABLE_FILE;

/// Bytes of the report, header and vector lengths of a stage checkpoint, beyond its rows.
const STAGE_CHECKPOINT_ALLOWANCE: u64 = 1 << 20;

/// Largest checkpoint of a stage `j ≥ 1` that a build under `max_stage_rows` can use: its
/// payload is `J_j` and `X_j`, affine rows of `nz + 1` reals (8 bytes each in bincode, plus
/// at most 16 bytes of lengths), and every one of them becomes at least one Pólya row of
/// stage `j − 1`, so a unit with more than `max_stage_rows` of them is refused by the next
/// stage anyway ([`super::CompileError::TooManyRows`]). 400 MB for nz = 2 under the default
/// 10⁷ rows.
pub(crate) fn stage_checkpoint_limit(nz: usize, max_stage_rows: usize) -> u64 {
    (max_stage_rows as u64)
        .saturating_mul(8 * (nz as u64 + 1) + 16)
        .saturating_add(STAGE_CHECKPOINT_ALLOWANCE)
}

/// Which unit a checkpoint holds. `part` is the cell of the mpLP's domain grid (written for
/// the exact first stage), `None` for the whole mpLP (see docs/cluster.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct UnitKey {
    /// Stage j (0 = first stage).
    pub stage: u32,
    /// Scheduling piece (table order).
    pub piece: u32,
    /// Grid cell of the mpLP's domain, or the whole domain.
    pub part: Option<u32>,
}

/// Everything a checkpoint must match before its payload is trusted.
#[derive(Debug, PartialEq, Eq, Serialize, Deserialize)]
struct Header {
    format: u32,
    compiler_version: String,
    spec_hash: [u8; 32],
    options_hash: [u8; 32],
    unit: UnitKey,
}

/// One finished stage `j ≥ 1` of one piece: `J_j`, `X_j` and the stage's report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageUnit {
    /// The stage report (as computed, wall time included).
    pub report: StageReport,
    /// The piece's value function and feasible set.
    pub cost_to_go: CostToGo,
}

/// One finished first stage of one piece: its explicit solution and report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct FirstStageUnit {
    /// Explicit solution of the piece's first-stage mpLP.
    pub solution: MplpSolution,
    /// The stage report.
    pub report: StageReport,
    /// What the approximate first stage reached (None when exact).
    pub approximation: Option<ApproximationReport>,
    /// Of an approximate first stage: whether `solution` is the exact or the approximate one
    /// (None when the spec's first stage is exact).
    pub choice: Option<FirstStageChoice>,
}

/// Why a checkpoint file was not used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not a whole checkpoint (truncated, overwritten, not ours).
    #[error("{path}: {what}")]
    Invalid {
        /// The file.
        path: String,
        /// What does not check.
        what: String,
    },
    /// The file cannot be written.
    #[error("{path}: cannot write checkpoint: {source}")]
    Write {
        /// The file.
        path: String,
        /// Cause.
        source: crate::table::TableWriteError,
    },
}

impl Checkpoints {
    /// The checkpoints of `problem` built with `options` in `dir` (created when missing).
    pub fn new(
        dir: &Path,
        mode: CheckpointMode,
        problem: &Problem,
        options: &CompileOptions,
    ) -> std::io::Result<Self> {
        if mode != CheckpointMode::Require {
            std::fs::create_dir_all(dir)?;
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            mode,
            spec_hash: problem.canonical_hash(),
            options_hash: options_hash(options),
            stage_limit: stage_checkpoint_limit(problem.nz, options.max_stage_rows),
        })
    }

    /// Largest file read as the checkpoint of `unit` (bytes): [`stage_checkpoint_limit`]
    /// for a stage `j ≥ 1`, [`FIRST_STAGE_CHECKPOINT_LIMIT`] for the first stage.
    pub(crate) fn size_limit(&self, unit: UnitKey) -> u64 {
        if unit.stage == 0 {
            FIRST_STAGE_CHECKPOINT_LIMIT
        } else {
            self.stage_limit
        }
    }

    /// The same work directory in another mode.
    pub(crate) fn with_mode(&self, mode: CheckpointMode) -> Self {
        Self {
            mode,
            ..self.clone()
        }
    }

    /// The mode in force.
    pub(crate) fn mode(&self) -> CheckpointMode {
        self.mode
    }

    /// The file of `unit`.
    pub(crate) fn path(&self, unit: UnitKey) -> PathBuf {
        let part = unit.part.map_or(String::new(), |c| format!("-part{c}"));
        self.dir.join(format!(
            "stage{}-piece{}{part}.ckpt",
            unit.stage, unit.piece
        ))
    }

    fn header(&self, unit: UnitKey) -> Header {
        Header {
            format: CHECKPOINT_FORMAT,
            compiler_version: env!("CARGO_PKG_VERSION").to_string(),
            spec_hash: self.spec_hash,
            options_hash: self.options_hash,
            unit,
        }
    }

    /// Write `value` as the checkpoint of `unit` (atomically: temporary file and rename
    /// in the same directory, so a killed writer never leaves a partial checkpoint).
    pub(crate) fn store<T: Serialize>(
        &self,
        unit: UnitKey,
        value: &T,
    ) -> Result<(), CheckpointError> {
        let path = self.path(unit);
        let config = bincode::config::standard();
        let encode_error = |e: bincode::error::EncodeError| CheckpointError::Invalid {
            path: path.display().to_string(),
            what: format!("cannot encode: {e}"),
        };
        let mut bytes = MAGIC.to_vec();
        bytes.extend(
            bincode::serde::encode_to_vec(self.header(unit), config).map_err(encode_error)?,
        );
        bytes.extend(bincode::serde::encode_to_vec(value, config).map_err(encode_error)?);
        let digest = Sha256::digest(&bytes);
        bytes.extend_from_slice(&digest);
        crate::table::write_bytes_atomically(&bytes, &path).map_err(|source| {
            CheckpointError::Write {
                path: path.display().to_string(),
                source,
            }
        })
    }

    /// The checkpoint of `unit`: `Ok(None)` when there is no file, `Err` when there is one
    /// that must not be trusted (the caller warns and computes the unit again).
    ///
    /// Only the envelope is checked here (size, digest, header, a payload that decodes to
    /// `T` exactly); what the payload says is checked by [`Self::load_checked`].
    pub(crate) fn load<T: DeserializeOwned>(
        &self,
        unit: UnitKey,
    ) -> Result<Option<T>, CheckpointError> {
        let path = self.path(unit);
        let shown = path.display().to_string();
        // (A missing file or a dangling link is "no checkpoint"; a device, a FIFO or a file
        // above the limit is refused before a byte is read.)
        let bytes = match crate::input::read_bounded(&path, self.size_limit(unit)) {
            Ok(b) => b,
            Err(crate::input::InputError::Io { source })
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                return Ok(None)
            }
            Err(crate::input::InputError::Io { source }) => {
                return Err(CheckpointError::Read {
                    path: shown,
                    source,
                })
            }
            Err(e) => {
                return Err(CheckpointError::Invalid {
                    path: shown,
                    what: format!("not read: {e}"),
                })
            }
        };
        let invalid = |what: String| CheckpointError::Invalid {
            path: shown.clone(),
            what,
        };
        if bytes.len() < MAGIC.len() + DIGEST_LEN || !bytes.starts_with(MAGIC) {
            return Err(invalid(format!(
                "not a checkpoint ({} bytes, no '{}' header)",
                bytes.len(),
                "MPCCKPT"
            )));
        }
        let (body, digest) = bytes.split_at(bytes.len() - DIGEST_LEN);
        if Sha256::digest(body).as_slice() != digest {
            return Err(invalid(
                "checksum mismatch (truncated or corrupted)".to_string(),
            ));
        }
        let config = bincode::config::standard();
        let rest = &body[MAGIC.len()..];
        let (header, used): (Header, usize) = bincode::serde::decode_from_slice(rest, config)
            .map_err(|e| invalid(format!("header does not decode: {e}")))?;
        let expected = self.header(unit);
        if header != expected {
            return Err(invalid(mismatch(&header, &expected)));
        }
        let (value, used_payload): (T, usize) =
            bincode::serde::decode_from_slice(&rest[used..], config)
                .map_err(|e| invalid(format!("payload does not decode: {e}")))?;
        if used + used_payload != rest.len() {
            return Err(invalid(format!(
                "{} bytes after the payload",
                rest.len() - used - used_payload
            )));
        }
        Ok(Some(value))
    }

    /// [`Self::load`], then `check` on the payload: a payload that `check` refuses is an
    /// [`CheckpointError::Invalid`] naming the file, the unit and what is wrong.
    pub(crate) fn load_checked<T: DeserializeOwned>(
        &self,
        unit: UnitKey,
        check: impl FnOnce(&T) -> Result<(), String>,
    ) -> Result<Option<T>, CheckpointError> {
        let Some(value) = self.load::<T>(unit)? else {
            return Ok(None);
        };
        check(&value).map_err(|what| CheckpointError::Invalid {
            path: self.path(unit).display().to_string(),
            what: format!("{}: {what}", describe(unit)),
        })?;
        Ok(Some(value))
    }
}

/// "stage 1 piece 0", "stage 0 piece 2 cell 5".
fn describe(unit: UnitKey) -> String {
    let cell = unit.part.map_or(String::new(), |c| format!(" cell {c}"));
    format!("stage {} piece {}{cell}", unit.stage, unit.piece)
}

/// The first field in which a checkpoint's header differs from the one expected.
fn mismatch(found: &Header, expected: &Header) -> String {
    if found.format != expected.format {
        format!(
            "checkpoint format {} (this compiler writes {})",
            found.format, expected.format
        )
    } else if found.compiler_version != expected.compiler_version {
        format!(
            "written by mpc-compile {} (this is {})",
            found.compiler_version, expected.compiler_version
        )
    } else if found.spec_hash != expected.spec_hash {
        format!(
            "written for spec hash {} (this spec is {})",
            crate::encoding::hex(&found.spec_hash),
            crate::encoding::hex(&expected.spec_hash)
        )
    } else if found.options_hash != expected.options_hash {
        "written with other compile options".to_string()
    } else {
        format!("holds {:?}, expected {:?}", found.unit, expected.unit)
    }
}

/// SHA-256 of the options that change what a unit computes (not those that only refuse
/// or report: row limit, certification, accepting a bound).
fn options_hash(options: &CompileOptions) -> [u8; 32] {
    // Debug output of f64 is the shortest text that reads back to the same bits, so equal
    // text means equal options. (The text names `no_row_screening`, the negation of
    // `row_screening`, so that checkpoints written before that field's rename stay valid.)
    let text = format!(
        "{:?} {:?} no_row_screening={} intermediate_partitions={}",
        options.mplp, options.mplp.simplex, !options.row_screening, options.intermediate_partitions
    );
    Sha256::digest(text.as_bytes()).into()
}

// ---- What a payload read back must satisfy ----------------------------------------------
//
// Every test below is a property of every unit this build computes for that stage and
// piece, so a unit that fails one was not computed by it (another problem's payload, a
// corrupted or edited file): it is refused, never used, and never a panic further on. The
// tests that solve LPs are sampled (see `samples_for`); they show that the unit is
// consistent with the previous stage, not that it is complete.

/// Rows of a stage unit's LP read by its sampled LPs: a stage unit `j ≥ 1` is checked at as
/// many points as this budget allows over the LP's rows (at least [`MIN_SAMPLES`]), so the
/// check of a small stage looks at every affine piece and facet (every stored spec: stage
/// LPs of a few hundred to 8 000 rows), and a stage of 10⁶ rows at [`MIN_SAMPLES`] points.
/// Each point is one LP solve, warm-started from the previous point's basis, all rows read:
/// a fraction of the unit's mpLP solve (about three screened LPs per affine piece).
const SAMPLE_ROW_BUDGET: usize = 4_000_000;

/// The same budget for a first-stage unit (split among the cells of a split one): smaller,
/// since `--certify` checks every region of the first stage. Every region of the
/// Besselmann tables, about a hundred of the thousand of a UR5 piece.
const FIRST_STAGE_SAMPLE_ROW_BUDGET: usize = 500_000;

/// Sample points of a stage unit however large its LP.
const MIN_SAMPLES: usize = 16;

/// Sampled regions of a first-stage unit or cell however large its LP.
const MIN_FIRST_STAGE_SAMPLES: usize = 4;

/// Step from a facet of `X_j` to the probe points on either side of it, relative to the
/// radius of the largest ball in `X_j`: far above the accuracy of the facets (the
/// exploration's, about 1e-9), far below the size of the set.
const FACET_PROBE_STEP: f64 = 1e-3;

/// Sample points allowed for a stage LP of `rows` rows.
fn samples_for(rows: usize) -> usize {
    (SAMPLE_ROW_BUDGET / rows.max(1)).max(MIN_SAMPLES)
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Affine values agree: `|a − b| <= VERIFY_VALUE_GAP · (1 + |a|)`.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= VERIFY_VALUE_GAP * (1.0 + a.abs())
}

/// `rows` of `n` finite entries each.
fn check_rows(what: &str, rows: &[Vec<f64>], n: usize) -> Result<(), String> {
    for (i, r) in rows.iter().enumerate() {
        if r.len() != n {
            return Err(format!(
                "{what} row {i} has {} coefficients, expected {n}",
                r.len()
            ));
        }
        if !finite(r) {
            return Err(format!("{what} row {i} has a non-finite coefficient"));
        }
    }
    Ok(())
}

/// An H-polytope in `n` dimensions with finite rows, as many right-hand sides as rows.
fn check_polytope(what: &str, p: &HPolytope, n: usize) -> Result<(), String> {
    if p.a.len() != p.b.len() {
        return Err(format!(
            "{what} has {} rows and {} right-hand sides",
            p.a.len(),
            p.b.len()
        ));
    }
    check_rows(what, &p.a, n)?;
    if !finite(&p.b) {
        return Err(format!("{what} has a non-finite right-hand side"));
    }
    Ok(())
}

/// Finite affine pieces `(gradient, constant)` over `n` parameters. (Their maximum is then
/// a finite convex function: nothing more is needed for convexity.)
fn check_pieces(what: &str, pieces: &[(Vec<f64>, f64)], n: usize) -> Result<(), String> {
    for (k, (g, c)) in pieces.iter().enumerate() {
        if g.len() != n {
            return Err(format!(
                "{what} piece {k} has {} coefficients, expected nz = {n}",
                g.len()
            ));
        }
        if !finite(g) || !c.is_finite() {
            return Err(format!(
                "{what} piece {k} is not finite (a cost-to-go is a max of finite affine pieces)"
            ));
        }
    }
    Ok(())
}

/// `max_k g_k·z + c_k`.
fn max_of_pieces(pieces: &[(Vec<f64>, f64)], z: &[f64]) -> f64 {
    pieces
        .iter()
        .map(|(g, c)| dot(g, z) + c)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The largest ball inside `p`, when it has a positive radius.
fn interior_ball(p: &HPolytope) -> Option<(Vec<f64>, f64)> {
    p.normalized()
        .chebyshev_ball()
        .filter(|(c, r)| *r > 0.0 && r.is_finite() && finite(c))
}

/// What a stage unit `j ≥ 1` read back is checked against ([`check_stage_unit`]).
pub(super) struct StageCheck<'a> {
    /// The problem restricted to the unit's scheduling piece.
    pub problem: &'a Problem,
    /// Stage j.
    pub stage: usize,
    /// Scheduling piece.
    pub piece: usize,
    /// `J_{j+1}` and `X_{j+1}` (the terminal cost, or the previous stage's units, checked).
    pub next: &'a CostToGo,
    /// The state set (the stage mpLP's parameter set).
    pub state_set: &'a HPolytope,
    /// The build's options (limits, mpLP box and simplex settings).
    pub options: &'a CompileOptions,
}

/// Check a stage unit `j ≥ 1` read back.
///
/// * Shape: the report is of this stage and piece and counts the payload's pieces and rows;
///   every piece of `J_j` and row of `X_j` has `nz` finite coefficients. (`J_j`, a max of
///   finite affine pieces, is then convex and finite.)
/// * Sets: `X_j` has an inscribed ball of positive radius and lies in the state set (the
///   parameter set of the stage's mpLP, which contains its feasible set).
/// * Recomputable: the stage LP is rebuilt from `J_{j+1}`, `X_{j+1}` as the build builds it
///   (its rows are a function of them and the spec) and solved at sample points: the
///   Chebyshev centre of `X_j`; for every row of `X_j`, the point where the ray from the
///   centre along the row's normal leaves `X_j`, probed just inside (the LP is feasible and
///   its optimum is `J_j` there) and just outside when that is still in the state set (the
///   LP is infeasible: `X_j` is not smaller than the stage's feasible set); for every affine
///   piece, the centre of the part of `X_j` where it is the maximum (the LP's optimum is
///   that piece's value: a piece raised or lowered beyond the tolerance shows there). Values
///   agree within [`VERIFY_VALUE_GAP`] relative to `1 + |J|`. Past two states with
///   `[approximation]` the stored J̃_j is an upper approximation on an inner set: it may
///   exceed the LP's optimum by the spec's tolerance ([`approximation_allowance`]) but not
///   fall below it, and the set is not probed from outside. A small stage is probed at
///   every row and piece, a large one at as many as [`SAMPLE_ROW_BUDGET`] allows.
///
/// Not detected: a change below the tolerance, or a lowered piece that is nowhere the
/// maximum any more, in a part of `X_j` no sample reaches.
pub(super) fn check_stage_unit(unit: &StageUnit, ctx: &StageCheck) -> Result<(), String> {
    let nz = ctx.problem.nz;
    let j = ctx.stage;
    let report = &unit.report;
    if report.stage != j || report.piece != ctx.piece {
        return Err(format!(
            "its report is of stage {} piece {}",
            report.stage, report.piece
        ));
    }
    let cost = &unit.cost_to_go;
    if cost.pieces.is_empty() {
        return Err(format!("J_{j} has no affine piece"));
    }
    check_pieces(&format!("J_{j}"), &cost.pieces, nz)?;
    check_polytope(&format!("X_{j}"), &cost.feasible, nz)?;
    if report.value_pieces != cost.pieces.len() || report.feasible_set_rows != cost.feasible.len() {
        return Err(format!(
            "its report counts {} value pieces and {} rows of X_{j}, the payload has {} and {}",
            report.value_pieces,
            report.feasible_set_rows,
            cost.pieces.len(),
            cost.feasible.len()
        ));
    }
    let feasible = cost.feasible.normalized();
    let Some((centre, radius)) = interior_ball(&feasible) else {
        return Err(format!("X_{j} is empty (it has no inscribed ball)"));
    };
    let state_set = ctx.state_set.normalized();
    for (a, &b) in state_set.a.iter().zip(&state_set.b) {
        match feasible.support(a) {
            Some(v) if v <= b + VERIFY_VIOLATION * (1.0 + b.abs()) => {}
            Some(v) => {
                return Err(format!(
                    "X_{j} leaves the state set: max {a:?}·z over X_{j} is {v}, above {b}"
                ))
            }
            None => return Err(format!("X_{j}: the support LP along {a:?} fails")),
        }
    }

    let rebuild = |e: String| format!("its stage LP cannot be rebuilt to check it: {e}");
    let builder =
        super::StageBuilder::new(ctx.problem, j, ctx.next).map_err(|e| rebuild(e.to_string()))?;
    super::limits::check_stage_size(&builder, ctx.problem, ctx.next, j, ctx.options)
        .map_err(|e| rebuild(e.to_string()))?;
    let stage_lp = builder
        .build(ctx.state_set)
        .map_err(|e| rebuild(e.to_string()))?;
    let mut lp = PointLp::new(&stage_lp.mplp, Vec::new(), &ctx.options.mplp);
    let samples = samples_for(stage_lp.mplp.g.len());
    let allowance = approximation_allowance(unit, ctx, &feasible)?;
    let check_value = |lp: &mut PointLp, z: &[f64], what: &str| -> Result<(), String> {
        match lp.at(z, None) {
            AtPoint::Optimal(v) => {
                let stored = max_of_pieces(&cost.pieces, z);
                let agrees = match allowance {
                    None => close(v, stored),
                    Some(allowed) => {
                        let slack = VERIFY_VALUE_GAP * (1.0 + v.abs());
                        stored >= v - slack && stored - v <= allowed + slack
                    }
                };
                if agrees {
                    Ok(())
                } else {
                    let claim = allowance.map_or(String::new(), |allowed| {
                        format!(" (an upper approximation may exceed it by at most {allowed})")
                    });
                    Err(format!(
                        "J_{j} is {stored} at {what} z = {z:?}, where the stage LP rebuilt from \
                         stage {} gives {v}{claim}",
                        j + 1
                    ))
                }
            }
            AtPoint::Infeasible => Err(format!(
                "X_{j} contains {what} z = {z:?}, where the stage LP rebuilt from stage {} is \
                 infeasible",
                j + 1
            )),
            AtPoint::Unknown => Ok(()),
        }
    };
    check_value(&mut lp, &centre, "its Chebyshev centre")?;
    let mut used = 1;
    // The facets: half of the samples at most.
    let step = FACET_PROBE_STEP * radius;
    for (i, normal) in feasible.a.iter().enumerate() {
        if used + 2 > samples.div_ceil(2) {
            break;
        }
        used += 2;
        // Where the ray centre + t·normal leaves X_j.
        let exit = feasible
            .a
            .iter()
            .zip(&feasible.b)
            .filter_map(|(a, &b)| {
                let along = dot(a, normal);
                // A divide-by-zero guard: a row (nearly) parallel to the ray does not stop it.
                (along > 1e-12).then(|| (b - dot(a, &centre)) / along)
            })
            .fold(f64::INFINITY, f64::min);
        if !exit.is_finite() {
            continue;
        }
        let at =
            |t: f64| -> Vec<f64> { centre.iter().zip(normal).map(|(c, d)| c + t * d).collect() };
        check_value(
            &mut lp,
            &at(exit - step),
            &format!("the point inside its row {i}"),
        )?;
        let outside = at(exit + step);
        // An approximate stage's set is an inner approximation: only the exact one must
        // reach the stage's feasible set.
        if allowance.is_none() && state_set.max_violation(&outside) < 0.0 {
            if let AtPoint::Optimal(v) = lp.at(&outside, None) {
                return Err(format!(
                    "the stage LP rebuilt from stage {} is feasible (value {v}) at z = \
                     {outside:?}, outside X_{j} beyond its row {i}: X_{j} is smaller than the \
                     stage's feasible set",
                    j + 1
                ));
            }
        }
    }
    // The affine pieces: the rest of the samples.
    let budget = samples.saturating_sub(used).max(MIN_SAMPLES / 2);
    let count = cost.pieces.len();
    for k in (0..count).step_by(count.div_ceil(budget).max(1)) {
        let (gk, ck) = &cost.pieces[k];
        let mut region = feasible.clone();
        for (i, (g, c)) in cost.pieces.iter().enumerate() {
            if i != k {
                region
                    .a
                    .push(g.iter().zip(gk).map(|(x, y)| x - y).collect());
                region.b.push(ck - c);
            }
        }
        // (A piece that is nowhere the maximum, e.g. one of two equal to round-off, has no
        // point of its own.)
        if let Some((z, _)) = interior_ball(&region) {
            check_value(&mut lp, &z, &format!("the centre of its piece {k}"))?;
        }
    }
    Ok(())
}

/// Past two states with `[approximation]`, how far the stored J̃_j may exceed the stage LP's
/// optimum W_j: max(a, r·max J̃_j over X̃_j) from the spec's tolerances (J̃_j ≥ W_j, so the
/// max of J̃_j bounds W_j's), or the stored bound when the build accepts bounds beyond the
/// tolerance (`--accept-bound`); None for an exact stage.
fn approximation_allowance(
    unit: &StageUnit,
    ctx: &StageCheck,
    feasible: &HPolytope,
) -> Result<Option<f64>, String> {
    let Some(envelope) = super::options::stage_envelope_options(ctx.problem) else {
        return Ok(None);
    };
    let j = ctx.stage;
    let mut highest = f64::NEG_INFINITY;
    for (k, (g, c)) in unit.cost_to_go.pieces.iter().enumerate() {
        let top = feasible
            .support(g)
            .ok_or_else(|| format!("X_{j}: the support LP of J_{j}'s piece {k} fails"))?;
        highest = highest.max(top + c);
    }
    let mut allowed = envelope
        .tolerance_abs
        .max(envelope.tolerance_rel * highest.abs());
    if ctx.options.accept_bound {
        if let Some(r) = &unit.report.approximation {
            allowed = allowed.max(r.bound_abs);
        }
    }
    Ok(Some(allowed))
}

/// What a first-stage unit or cell read back is checked against ([`check_first_stage_unit`],
/// [`check_cell`]).
pub(super) struct FirstStageCheck<'a> {
    /// Scheduling piece.
    pub piece: usize,
    /// The piece's first-stage mpLP, built from `J_1`, `X_1` (checked).
    pub mplp: &'a Mplp,
    /// The approximate first stage's options, when the spec has `[approximation]`.
    pub approximation: Option<&'a ApproximationOptions>,
    /// Regions sampled by LP at most (of the whole first stage, or of one cell).
    pub samples: usize,
    /// The build's options (mpLP box and simplex settings).
    pub options: &'a CompileOptions,
}

impl<'a> FirstStageCheck<'a> {
    /// The check of piece `piece`'s first stage against `mplp`, its samples shared by `cells`
    /// units (1 for the whole first stage).
    pub(crate) fn new(
        piece: usize,
        mplp: &'a Mplp,
        approximation: Option<&'a ApproximationOptions>,
        cells: usize,
        options: &'a CompileOptions,
    ) -> Self {
        Self {
            piece,
            mplp,
            approximation,
            samples: (FIRST_STAGE_SAMPLE_ROW_BUDGET / mplp.g.len().max(1) / cells.max(1))
                .max(MIN_FIRST_STAGE_SAMPLES),
            options,
        }
    }
}

/// Rows of the mpLP's internal form, the rows a region's basis indexes before the `2 nz`
/// box rows: every inequality and both halves of every equality whose decision part is not
/// negligible. The rule is `InternalForm::new`'s (mplp/form.rs), which moves the other rows
/// into the domain.
fn internal_rows(p: &Mplp) -> usize {
    let kept = |g: &[f64], w: f64, s: &[f64]| {
        let gn = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let scale = gn
            .max(s.iter().fold(0.0f64, |a, v| a.max(v.abs())))
            .max(w.abs());
        scale != 0.0 && gn > MPLP_ROW_ZERO * scale
    };
    let rows = (0..p.g.len())
        .filter(|&i| kept(&p.g[i], p.w[i], &p.s[i]))
        .count();
    let equalities = (0..p.aeq.len())
        .filter(|&i| kept(&p.aeq[i], p.beq[i], &p.seq[i]))
        .count();
    rows + 2 * equalities
}

/// Every region has `nx` finite rows, a finite law of every decision variable and a finite
/// value; with `basis_bound`, a basis of `nz` rows of the internal form.
fn check_regions(
    regions: &[CriticalRegion],
    p: &Mplp,
    basis_bound: Option<usize>,
) -> Result<(), String> {
    let (nx, nd) = (p.nx(), p.nz());
    for (k, r) in regions.iter().enumerate() {
        let region = format!("region {k}");
        check_polytope(
            &region,
            &HPolytope {
                a: r.a.clone(),
                b: r.b.clone(),
            },
            nx,
        )?;
        if r.gain.len() != nd || r.offset.len() != nd {
            return Err(format!(
                "{region}: its law has {} and {} rows, the first-stage LP has {nd} decision \
                 variables",
                r.gain.len(),
                r.offset.len()
            ));
        }
        check_rows(&format!("{region}: law"), &r.gain, nx)?;
        if !finite(&r.offset) {
            return Err(format!("{region}: its law has a non-finite offset"));
        }
        if r.value_a.len() != nx || !finite(&r.value_a) || !r.value_b.is_finite() {
            return Err(format!(
                "{region}: its value is not a finite affine function of {nx} parameters"
            ));
        }
        if let Some(bound) = basis_bound {
            if r.basis.len() != nd {
                return Err(format!(
                    "{region}: its basis has {} rows, expected {nd}",
                    r.basis.len()
                ));
            }
            if let Some(i) = r.basis.iter().find(|&&i| i >= bound) {
                return Err(format!(
                    "{region}: its basis names row {i}, the LP has {bound} (box rows included)"
                ));
            }
        }
    }
    Ok(())
}

/// At the centre of sampled regions: the law satisfies every row of the first-stage LP
/// (within [`VERIFY_VIOLATION`], rows scaled by their largest coefficient), the stored value
/// is the law's cost, and the LP's optimum is that value (exact), or is below it by at most
/// the certified `bound` `(abs, rel)` (approximate).
fn sample_regions(
    regions: &[CriticalRegion],
    ctx: &FirstStageCheck,
    bound: Option<(f64, f64)>,
) -> Result<(), String> {
    let p = ctx.mplp;
    let mut lp = PointLp::new(p, Vec::new(), &ctx.options.mplp);
    let stride = regions.len().div_ceil(ctx.samples.max(1)).max(1);
    for (k, region) in regions.iter().enumerate().step_by(stride) {
        let Some((x, _)) = interior_ball(&region.polytope()) else {
            continue;
        };
        let z = region.optimiser(&x);
        let rows =
            p.g.iter()
                .zip(&p.w)
                .zip(&p.s)
                .map(|((g, w), s)| (g, *w, s, false));
        let equalities = p
            .aeq
            .iter()
            .zip(&p.beq)
            .zip(&p.seq)
            .map(|((g, w), s)| (g, *w, s, true));
        for (i, (g, w, s, equality)) in rows.chain(equalities).enumerate() {
            let scale = g.iter().chain(s).fold(1.0f64, |a, v| a.max(v.abs()));
            let residual = (dot(g, &z) - w - dot(s, &x)) / scale;
            let violation = if equality { residual.abs() } else { residual };
            if violation > VERIFY_VIOLATION {
                return Err(format!(
                    "region {k}: its law violates row {i} of the first-stage LP by \
                     {violation:.1e} at the region's centre x = {x:?}"
                ));
            }
        }
        let value = region.value(&x);
        let cost = dot(&p.c, &z) + if p.d.is_empty() { 0.0 } else { dot(&p.d, &x) };
        if !close(cost, value) {
            return Err(format!(
                "region {k}: its value at its centre x = {x:?} is {value}, the cost of its law \
                 {cost}"
            ));
        }
        match lp.at(&x, None) {
            AtPoint::Optimal(v) => {
                let slack = VERIFY_VALUE_GAP * (1.0 + v.abs());
                let allowed = bound.map_or(0.0, |(abs, rel)| abs.max(rel * v));
                if value < v - slack || value > v + allowed + slack {
                    return Err(format!(
                        "region {k}: its value at its centre x = {x:?} is {value}, the \
                         first-stage LP's optimum {v}{}",
                        bound.map_or(String::new(), |(abs, rel)| format!(
                            " (certified bound max({abs:e}, {rel:e} × optimum))"
                        ))
                    ));
                }
            }
            AtPoint::Infeasible => {
                return Err(format!(
                    "region {k}: its centre x = {x:?} is infeasible for the first-stage LP"
                ))
            }
            AtPoint::Unknown => {}
        }
    }
    Ok(())
}

/// Check the whole first stage of a piece read back: the report is of this piece and counts
/// the solution; regions, feasible set and value pieces have the first-stage LP's dimensions
/// and finite entries; the feasible set is not empty; an approximation report exactly when
/// the spec asks for one, with the spec's tolerances and a bound not below them, or, when the
/// exact first stage was kept, a zero bound and counts that fit the choice; and the sampled
/// regions of [`sample_regions`]. (`--certify` checks every region.)
pub(super) fn check_first_stage_unit(
    unit: &FirstStageUnit,
    ctx: &FirstStageCheck,
) -> Result<(), String> {
    let (report, solution) = (&unit.report, &unit.solution);
    if report.stage != 0 || report.piece != ctx.piece {
        return Err(format!(
            "its report is of stage {} piece {}",
            report.stage, report.piece
        ));
    }
    if report.regions != solution.regions.len()
        || report.value_pieces != solution.value_pieces.len()
        || report.feasible_set_rows != solution.feasible_set.len()
    {
        return Err(format!(
            "its report counts {} regions, {} value pieces and {} feasible-set rows, the \
             solution has {}, {} and {}",
            report.regions,
            report.value_pieces,
            report.feasible_set_rows,
            solution.regions.len(),
            solution.value_pieces.len(),
            solution.feasible_set.len()
        ));
    }
    if solution.regions.is_empty() {
        return Err("it has no region".into());
    }
    let nx = ctx.mplp.nx();
    check_regions(&solution.regions, ctx.mplp, None)?;
    check_polytope("its feasible set", &solution.feasible_set, nx)?;
    check_pieces("its value function", &solution.value_pieces, nx)?;
    if interior_ball(&solution.feasible_set).is_none() {
        return Err("its feasible set is empty (it has no inscribed ball)".into());
    }
    let bound = match (ctx.approximation, &unit.approximation, &unit.choice) {
        (None, None, None) => None,
        (Some(_), Some(r), Some(c)) if c.first_stage == FirstStageKind::Exact => {
            let n = solution.regions.len();
            if r.regions != n
                || r.bound_abs != 0.0
                || r.bound_rel != 0.0
                || c.exact_regions != Some(n)
                || n > c.approximate_regions
                || c.exact_error.is_some()
            {
                return Err(format!(
                    "it holds the exact first stage ({n} regions) in place of the approximate \
                     one, but its reports (regions {}, bound max({:e}, {:e} × optimum); exact \
                     {:?}, approximate {}) do not fit it",
                    r.regions, r.bound_abs, r.bound_rel, c.exact_regions, c.approximate_regions
                ));
            }
            None
        }
        (Some(a), Some(r), Some(c)) => {
            if c.approximate_regions != solution.regions.len() || c.exact_regions.is_some() {
                return Err(format!(
                    "it holds the approximate first stage ({} regions), but its choice counts \
                     {} approximate and {:?} exact regions",
                    solution.regions.len(),
                    c.approximate_regions,
                    c.exact_regions
                ));
            }
            let bound_ok = r.bound_abs.is_finite()
                && r.bound_abs >= a.tolerance_abs
                && (!r.within_tolerance || r.bound_abs == a.tolerance_abs);
            if r.regions != solution.regions.len()
                || r.bound_rel != a.tolerance_rel
                || !bound_ok
                || !r.worst_failing_gap.is_finite()
            {
                return Err(format!(
                    "its approximation report ({} regions, bound max({:e}, {:e} × optimum), \
                     within tolerance: {}) does not fit the solution ({} regions) or the spec's \
                     tolerances ({:e}, {:e})",
                    r.regions,
                    r.bound_abs,
                    r.bound_rel,
                    r.within_tolerance,
                    solution.regions.len(),
                    a.tolerance_abs,
                    a.tolerance_rel
                ));
            }
            Some((r.bound_abs, r.bound_rel))
        }
        (None, _, _) => {
            return Err("it holds an approximate first stage; the spec's is exact".into())
        }
        (Some(_), None, _) => {
            return Err(
                "it holds an exact first stage; the spec asks for an approximate one".into(),
            )
        }
        (Some(_), Some(_), None) => {
            return Err(
                "its approximate first stage does not record whether the exact one was kept".into(),
            )
        }
    };
    sample_regions(&solution.regions, ctx, bound)
}

/// Check one explored grid cell of an exact first stage read back: its regions as in
/// [`check_first_stage_unit`], with bases of the internal form's rows (the combination
/// recomputes a region found in several cells from its basis), its feasibility cuts of the
/// LP's dimension; the markers ("outside", "box too small") carry nothing to check.
pub(super) fn check_cell(outcome: &CellOutcome, ctx: &FirstStageCheck) -> Result<(), String> {
    let CellOutcome::Explored(partial) = outcome else {
        return Ok(());
    };
    let p = ctx.mplp;
    check_regions(&partial.regions, p, Some(internal_rows(p) + 2 * p.nz()))?;
    check_polytope("its feasibility cuts", &partial.cuts, p.nx())?;
    sample_regions(&partial.regions, ctx, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::HPolytope;

    fn work_dir(name: &str) -> (PathBuf, Checkpoints) {
        let dir =
            std::env::temp_dir().join(format!("mpc-checkpoint-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let problem = Problem::from_toml_str(
            include_str!("../../../../tables/specs/besselmann_lpv.toml"),
            "besselmann_lpv.toml",
        )
        .unwrap();
        let c = Checkpoints::new(
            &dir,
            CheckpointMode::Resume,
            &problem,
            &CompileOptions::default(),
        )
        .unwrap();
        (dir, c)
    }

    const UNIT: UnitKey = UnitKey {
        stage: 1,
        piece: 0,
        part: None,
    };

    #[test]
    fn every_f64_bit_survives_a_round_trip() {
        let (dir, c) = work_dir("bits");
        let awkward = [
            -0.0,
            f64::MIN_POSITIVE / 3.0, // subnormal
            0.1 + 0.2,
            f64::MAX,
            f64::from_bits(0x7ff8_0000_dead_beef), // NaN with a payload
        ];
        let value = CostToGo {
            pieces: vec![(awkward.to_vec(), -0.0)],
            feasible: HPolytope::new(vec![awkward.to_vec()], vec![1e-300]),
        };
        c.store(UNIT, &value).unwrap();
        let back: CostToGo = c.load(UNIT).unwrap().unwrap();
        let bits = |v: &CostToGo| -> Vec<u64> {
            v.pieces[0]
                .0
                .iter()
                .chain([&v.pieces[0].1])
                .chain(v.feasible.a.iter().flatten())
                .chain(&v.feasible.b)
                .map(|x| x.to_bits())
                .collect()
        };
        assert_eq!(bits(&back), bits(&value));
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// The first stage of the Hénon spec keeps the exact partition: its unit survives bincode
    /// with the choice and passes its check, and a unit whose choice, bound or counts do not
    /// fit the solution is refused.
    #[test]
    fn a_first_stage_unit_is_checked_against_its_choice() {
        let problem = Problem::from_toml_str(
            include_str!("../../benches/specs/henon_lpv_approx.toml"),
            "henon_lpv_approx.toml",
        )
        .unwrap();
        let options = CompileOptions::default();
        let pass = super::super::backward_pass(&problem, &options, &super::super::Silent).unwrap();
        let first = &pass.pieces[0];
        let approximation = super::super::options::approximation_options(&problem);
        let unit = super::super::units::first_stage_unit(
            first,
            0,
            approximation.as_ref(),
            &options,
            &super::super::Silent,
        )
        .unwrap();
        let choice = unit.choice.clone().expect("a choice");
        assert_eq!(choice.first_stage, FirstStageKind::Exact);
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&unit, config).unwrap();
        let (back, _): (FirstStageUnit, usize) =
            bincode::serde::decode_from_slice(&bytes, config).unwrap();
        assert_eq!(back.choice, Some(choice));
        let ctx = FirstStageCheck::new(0, &first.mplp, approximation.as_ref(), 1, &options);
        check_first_stage_unit(&back, &ctx).unwrap();
        let refused = |edit: &dyn Fn(&mut FirstStageUnit), reason: &str| {
            let mut u = back.clone();
            edit(&mut u);
            let e = check_first_stage_unit(&u, &ctx).unwrap_err();
            assert!(e.contains(reason), "{e}");
        };
        refused(
            &|u| u.choice.as_mut().unwrap().first_stage = FirstStageKind::Approximate,
            "choice counts",
        );
        refused(
            &|u| u.approximation.as_mut().unwrap().bound_abs = 0.01,
            "do not fit it",
        );
        refused(
            &|u| u.choice.as_mut().unwrap().approximate_regions = 3,
            "do not fit it",
        );
        refused(&|u| u.choice = None, "does not record whether");
    }

    #[test]
    fn a_checkpoint_of_another_compiler_version_or_format_is_refused() {
        let (dir, c) = work_dir("version");
        let value = vec![1.0f64, 2.0];
        // Write a file as another compiler would: same layout, other header fields.
        let write_as = |edit: &dyn Fn(&mut Header)| {
            let mut header = c.header(UNIT);
            edit(&mut header);
            let config = bincode::config::standard();
            let mut bytes = MAGIC.to_vec();
            bytes.extend(bincode::serde::encode_to_vec(&header, config).unwrap());
            bytes.extend(bincode::serde::encode_to_vec(&value, config).unwrap());
            let digest = Sha256::digest(&bytes);
            bytes.extend_from_slice(&digest);
            std::fs::write(c.path(UNIT), bytes).unwrap();
        };
        write_as(&|_| {});
        assert_eq!(c.load::<Vec<f64>>(UNIT).unwrap(), Some(value.clone()));
        write_as(&|h| h.compiler_version = "0.0.1".into());
        let e = c.load::<Vec<f64>>(UNIT).unwrap_err().to_string();
        assert!(e.contains("written by mpc-compile 0.0.1"), "{e}");
        write_as(&|h| h.format = CHECKPOINT_FORMAT + 1);
        let e = c.load::<Vec<f64>>(UNIT).unwrap_err().to_string();
        assert!(e.contains("checkpoint format"), "{e}");
        // A payload of another type does not decode (or leaves bytes over).
        write_as(&|_| {});
        assert!(c.load::<Vec<String>>(UNIT).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
