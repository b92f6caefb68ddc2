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

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{CompileOptions, CostToGo, StageReport};
use crate::mplp::{ApproximationReport, MplpSolution};
use crate::spec::Problem;

/// Version of the checkpoint layout; raise it whenever a payload type changes (2: the
/// approximation report counts triangles and regions apart).
pub const CHECKPOINT_FORMAT: u32 = 2;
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
pub struct FirstStageUnit {
    /// Explicit solution of the piece's first-stage mpLP.
    pub solution: MplpSolution,
    /// The stage report.
    pub report: StageReport,
    /// What the approximate first stage reached (None when exact).
    pub approximation: Option<ApproximationReport>,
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
        })
    }

    /// The work directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The same work directory in another mode.
    pub fn with_mode(&self, mode: CheckpointMode) -> Self {
        Self {
            mode,
            ..self.clone()
        }
    }

    /// The mode in force.
    pub fn mode(&self) -> CheckpointMode {
        self.mode
    }

    /// The file of `unit`.
    pub fn path(&self, unit: UnitKey) -> PathBuf {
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
    pub fn store<T: Serialize>(&self, unit: UnitKey, value: &T) -> Result<(), CheckpointError> {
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
    pub fn load<T: DeserializeOwned>(&self, unit: UnitKey) -> Result<Option<T>, CheckpointError> {
        let path = self.path(unit);
        let shown = path.display().to_string();
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(CheckpointError::Read {
                    path: shown,
                    source,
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
            crate::spec::hex(&found.spec_hash),
            crate::spec::hex(&expected.spec_hash)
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
    // text means equal options.
    let text = format!(
        "{:?} {:?} no_row_screening={} intermediate_partitions={}",
        options.mplp,
        options.mplp.simplex,
        options.no_row_screening,
        options.intermediate_partitions
    );
    Sha256::digest(text.as_bytes()).into()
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
