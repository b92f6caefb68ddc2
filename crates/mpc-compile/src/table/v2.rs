//! Format versions 2 and 3 (scheduling pieces, optional certificate and signature sections;
//! version 3 adds `f32` numbers and the rounding certificate): encoder (version 3 only),
//! decoder (both) and the left inverses of the piece vertex matrices. Layout:
//! `docs/table-format.md` and [`mpc_runtime::format`] (`off2`, `sec2`, `piece_record`).
//!
//! The canonical layout is the version-1 one: sections back to back in directory order, each
//! at the next multiple of 8, zero padding, no trailing bytes; the CRC-32 is written last. The
//! per-piece partition sections are exactly the version-1 sections of the piece's
//! [`ExplicitController`] (without its vertex systems), so a piece encodes as a version-1 table
//! does.

use mpc_runtime::format::{
    self, off2, piece_record, sec2, Section, APPROXIMATION_WORDS, CERTIFICATE_WORDS_V3,
    FLAG_APPROXIMATION, FLAG_F32, FLAG_SIGNATURE, FLAG_STAGE_BOUNDS, FLAG_VALUES, FORMAT_VERSION_2,
    FORMAT_VERSION_3, MAX_PIECES, MAX_STAGES, PIECE_RECORD_WORDS, ROUNDING_WORDS,
    SIGNATURE_BYTES_OFFSET, SIGNATURE_KEY_ID_OFFSET, SIGNATURE_LEN,
};
use mpc_runtime::{Precision, Table, TableError};

use crate::dense::{dot_sequential as dot, solve_gauss_jordan, PivotTies};
use crate::tolerances::{TABLE_GRAM_PIVOT, TABLE_LEFT_INVERSE_WRITE};

use super::encode::{put_f64s, put_numbers, put_u32, put_u32s, put_u64, sections, u32_of};
use super::tree::{PointLocationTree, TreeNode};
use super::TableWriteError;
use crate::controller::{
    vertex_systems, AffineLaw, ControllerPiece, ExplicitController, Region, ScheduledController,
};
use crate::geometry::unit_index;

/// One piece's entry of the approximation section (`f64[4]`): the requested tolerances of a
/// bounded-size table and the bounds certified for it (all finite, ≥ 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproximationRecord {
    /// Requested absolute tolerance.
    pub tolerance_abs: f64,
    /// Requested relative tolerance.
    pub tolerance_rel: f64,
    /// Certified absolute bound.
    pub bound_abs: f64,
    /// Certified relative bound.
    pub bound_rel: f64,
}

impl ApproximationRecord {
    fn words(&self) -> [f64; APPROXIMATION_WORDS] {
        [
            self.tolerance_abs,
            self.tolerance_rel,
            self.bound_abs,
            self.bound_rel,
        ]
    }
}

/// One piece's rounding words of a version-3 certificate section (`f64[4]`, an `f32` table
/// only): bounds over every region of the piece on what storing and evaluating in `f32` does
/// (docs/table-format.md, "Rounding certificate"). All finite, ≥ 0.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct RoundingRecord {
    /// Largest `|u_f32 − u|∞` of the applied input.
    pub input: f64,
    /// Largest violation of the input and successor constraints (their units).
    pub violation: f64,
    /// Largest first-stage cost excess.
    pub cost_excess: f64,
    /// Largest `|ẑ_f32 − ẑ|∞`.
    pub zhat: f64,
}

impl From<mpc_runtime::RoundingBound> for RoundingRecord {
    /// The record as the runtime reads it back from a table.
    fn from(r: mpc_runtime::RoundingBound) -> Self {
        RoundingRecord {
            input: r.input,
            violation: r.violation,
            cost_excess: r.cost_excess,
            zhat: r.zhat,
        }
    }
}

impl RoundingRecord {
    fn words(&self) -> [f64; ROUNDING_WORDS] {
        [self.input, self.violation, self.cost_excess, self.zhat]
    }
}

/// The stage bounds of an approximate dynamic program (format version 3, flag bit 4, at the
/// end of the certificate section): per piece, e_j of every intermediate stage j = 1 … S
/// (S = N − 1), with `0 ≤ J̃_j − W_j ≤ e_j` on the stage's inner feasible set
/// (docs/table-format.md, "Stage bounds"). The writer stores the total [`Self::total`] after
/// them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageBoundsRecord {
    /// `bounds[p][j − 1]` = e_j of piece p; every piece has the same number of stages.
    pub bounds: Vec<Vec<f64>>,
}

impl StageBoundsRecord {
    /// Number of stages S (that of the first piece).
    pub fn stages(&self) -> usize {
        self.bounds.first().map_or(0, Vec::len)
    }

    /// `Σ_j max_P e_{j,P}`, summed from stage 1: the stages' cost-to-go is the largest over
    /// the pieces, so the excess of stage j over the value built on the next one is at most
    /// the largest of the pieces' bounds, and these add up over the stages.
    pub fn total(&self) -> f64 {
        (0..self.stages())
            .map(|j| {
                self.bounds
                    .iter()
                    .map(|b| b.get(j).copied().unwrap_or(0.0))
                    .fold(0.0f64, f64::max)
            })
            .sum()
    }

    /// Reads the stage bounds of a parsed table (`None` when it has none).
    pub fn of_table(t: &Table<'_>) -> Option<Self> {
        let bounds = (0..t.piece_count())
            .map(|p| t.stage_bounds(p).map(|s| s.iter().collect()))
            .collect::<Option<Vec<Vec<f64>>>>()?;
        Some(StageBoundsRecord { bounds })
    }
}

/// The 104-byte signature section as stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignatureRecord {
    /// Algorithm word (1 = Ed25519, [`format::SIGNATURE_ED25519`]).
    pub algorithm: u32,
    /// Key identifier.
    pub key_id: [u8; 32],
    /// Signature over [`signed_message`].
    pub signature: [u8; 64],
}

/// Produces the signature section. The encoder lays the whole table out (header, directory,
/// every section, the signature section zero-filled), then calls [`TableSigner::sign`] with
/// the signed message: bytes `12 ..` (offset of the signature section).
pub trait TableSigner {
    /// Algorithm word written in the section.
    fn algorithm(&self) -> u32;
    /// Key identifier written in the section.
    fn key_id(&self) -> [u8; 32];
    /// Signs `message`; an error aborts the write.
    fn sign(&self, message: &[u8]) -> Result<[u8; 64], String>;
}

/// The precision and the optional certificate and signature sections of a version-3 table.
#[derive(Clone, Copy, Default)]
pub struct TailSections<'a> {
    /// One record per piece (flag bit 1).
    pub approximation: Option<&'a [ApproximationRecord]>,
    /// Signs the table (flag bit 2).
    pub signer: Option<&'a dyn TableSigner>,
    /// How the numbers are stored (flag bit 3 for `f32`).
    pub precision: Precision,
    /// One record per piece; required for an `f32` table, refused for an `f64` one.
    pub rounding: Option<&'a [RoundingRecord]>,
    /// The stage bounds of an approximate dynamic program (flag bit 4).
    pub stage_bounds: Option<&'a StageBoundsRecord>,
}

impl std::fmt::Debug for TailSections<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TailSections")
            .field("approximation", &self.approximation)
            .field("signer", &self.signer.map(|s| s.algorithm()))
            .field("precision", &self.precision)
            .field("rounding", &self.rounding)
            .field("stage_bounds", &self.stage_bounds)
            .finish()
    }
}

/// The tail sections as read from a table.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TailRecords {
    /// One record per piece, when flag bit 1 is set.
    pub approximation: Option<Vec<ApproximationRecord>>,
    /// The signature section, when flag bit 2 is set.
    pub signature: Option<SignatureRecord>,
    /// How the numbers are stored.
    pub precision: Precision,
    /// One record per piece, for an `f32` table.
    pub rounding: Option<Vec<RoundingRecord>>,
    /// The stage bounds, when flag bit 4 is set.
    pub stage_bounds: Option<StageBoundsRecord>,
}

/// Why [`left_inverse`] refuses a piece's vertices.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LeftInverseError {
    /// No vertices, vertices of different lengths, or more vertices than coordinates.
    #[error("{vertices} vertices of length {length}")]
    Shape {
        /// The number of vertices.
        vertices: usize,
        /// The length of the first.
        length: usize,
    },
    /// A unit vertex given twice.
    #[error("vertex e_{0} repeated")]
    RepeatedUnitVertex(usize),
    /// The Gram matrix has no pivot above [`TABLE_GRAM_PIVOT`].
    #[error("the vertices are affinely dependent")]
    SingularGram,
    /// `‖L V − I‖_max` above [`TABLE_LEFT_INVERSE_WRITE`] after refinement.
    #[error("the vertices are affinely dependent (|L V − I| = {error:e})")]
    Inexact {
        /// `‖L V − I‖_max`.
        error: f64,
    },
}

/// The left inverse L (n × nθ rows) of the vertex matrix V = [v_0 … v_{n−1}] (nθ × n): the
/// Moore–Penrose pseudo-inverse (VᵀV)⁻¹Vᵀ, so that `L V = I` and `λ = L θ` are the barycentric
/// coordinates of a θ in the piece's affine hull.
///
/// Deterministic. When every vertex is a unit vector of Θ (a face of Θ) the result is exact:
/// `L = Vᵀ`. Otherwise the normal equations are solved by Gaussian elimination with partial
/// pivoting and refined by one Newton–Schulz step `L ← 2L − L V L`. Affinely dependent vertices
/// (`‖L V − I‖_max >` [`TABLE_LEFT_INVERSE_WRITE`]) are an error.
pub fn left_inverse(vertices: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, LeftInverseError> {
    let n = vertices.len();
    let nt = vertices.first().map_or(0, Vec::len);
    if n == 0 || vertices.iter().any(|v| v.len() != nt) || n > nt {
        return Err(LeftInverseError::Shape {
            vertices: n,
            length: nt,
        });
    }
    let units: Vec<Option<usize>> = vertices.iter().map(|v| unit_index(v)).collect();
    if units.iter().all(Option::is_some) {
        let mut seen = vec![false; nt];
        let mut l = Vec::with_capacity(n);
        for j in units.into_iter().flatten() {
            if std::mem::replace(&mut seen[j], true) {
                return Err(LeftInverseError::RepeatedUnitVertex(j));
            }
            l.push((0..nt).map(|i| if i == j { 1.0 } else { 0.0 }).collect());
        }
        return Ok(l);
    }
    // Gram matrix G = VᵀV augmented with Vᵀ; solve G X = Vᵀ.
    let aug: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let mut row: Vec<f64> = (0..n).map(|l| dot(&vertices[k], &vertices[l])).collect();
            row.extend_from_slice(&vertices[k]);
            row
        })
        .collect();
    let l = solve_gauss_jordan(aug, n, TABLE_GRAM_PIVOT, PivotTies::First)
        .ok_or(LeftInverseError::SingularGram)?;
    // One Newton–Schulz step: L ← 2L − (L V) L.
    let lv = product_lv(&l, vertices);
    let refined: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            (0..nt)
                .map(|i| {
                    let mut s = 0.0;
                    for (m, lm) in l.iter().enumerate() {
                        s += lv[k][m] * lm[i];
                    }
                    2.0 * l[k][i] - s
                })
                .collect()
        })
        .collect();
    let err = left_inverse_error(&refined, vertices);
    if err.is_nan() || err > TABLE_LEFT_INVERSE_WRITE {
        return Err(LeftInverseError::Inexact { error: err });
    }
    Ok(refined)
}

/// `(L V)[k][m] = L_k · v_m`.
fn product_lv(l: &[Vec<f64>], vertices: &[Vec<f64>]) -> Vec<Vec<f64>> {
    l.iter()
        .map(|lk| vertices.iter().map(|v| dot(lk, v)).collect())
        .collect()
}

/// `max |L V − I|` entrywise.
pub fn left_inverse_error(l: &[Vec<f64>], vertices: &[Vec<f64>]) -> f64 {
    let lv = product_lv(l, vertices);
    let mut err = 0.0f64;
    for (k, row) in lv.iter().enumerate() {
        for (m, &x) in row.iter().enumerate() {
            let want = if k == m { 1.0 } else { 0.0 };
            err = err.max((x - want).abs());
        }
    }
    err
}

fn dim(msg: String) -> TableWriteError {
    TableWriteError::Dimension(msg)
}

/// Checks what version 2 adds to [`ScheduledController::validate`]: piece count, values in
/// every piece or in none, the tail records.
fn validate_v2(c: &ScheduledController, tail: &TailSections<'_>) -> Result<bool, TableWriteError> {
    if c.pieces.len() > MAX_PIECES {
        return Err(dim(format!(
            "{} pieces (at most {MAX_PIECES})",
            c.pieces.len()
        )));
    }
    let with_values = c
        .pieces
        .iter()
        .filter(|p| p.controller.regions.iter().all(|r| r.value.is_some()))
        .count();
    if with_values != 0 && with_values != c.pieces.len() {
        return Err(TableWriteError::MixedValues);
    }
    if let Some(a) = tail.approximation {
        if a.len() != c.pieces.len() {
            return Err(dim(format!(
                "{} approximation records for {} pieces",
                a.len(),
                c.pieces.len()
            )));
        }
        for (p, r) in a.iter().enumerate() {
            if !r.words().iter().all(|x| x.is_finite() && *x >= 0.0) {
                return Err(dim(format!(
                    "approximation record of piece {p} {r:?}: every entry must be finite and >= 0"
                )));
            }
        }
    }
    if let Some(b) = tail.stage_bounds {
        let stages = b.stages();
        if b.bounds.len() != c.pieces.len() {
            return Err(dim(format!(
                "stage bounds of {} pieces for {} pieces",
                b.bounds.len(),
                c.pieces.len()
            )));
        }
        if !(1..=MAX_STAGES).contains(&stages) || b.bounds.iter().any(|p| p.len() != stages) {
            return Err(dim(format!(
                "stage bounds: every piece needs the same number of stages, 1 ..= {MAX_STAGES} \
                 ({:?} given)",
                b.bounds.iter().map(Vec::len).collect::<Vec<_>>()
            )));
        }
        for (p, bounds) in b.bounds.iter().enumerate() {
            if let Some(j) = bounds.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(dim(format!(
                    "stage bound of piece {p}, stage {}: {} (must be finite and >= 0)",
                    j + 1,
                    bounds[j]
                )));
            }
        }
    }
    let f32_table = tail.precision == Precision::F32;
    match tail.rounding {
        None if f32_table => {
            return Err(dim(
                "an f32 table needs its rounding certificate (one record per piece)".into(),
            ))
        }
        Some(_) if !f32_table => {
            return Err(dim(
                "a rounding certificate belongs to an f32 table only".into()
            ))
        }
        Some(r) if r.len() != c.pieces.len() => {
            return Err(dim(format!(
                "{} rounding records for {} pieces",
                r.len(),
                c.pieces.len()
            )))
        }
        Some(r) => {
            if let Some((p, bad)) = r
                .iter()
                .enumerate()
                .find(|(_, r)| !r.words().iter().all(|x| x.is_finite() && *x >= 0.0))
            {
                return Err(dim(format!(
                    "rounding record of piece {p} {bad:?}: every entry must be finite and >= 0"
                )));
            }
        }
        None => {}
    }
    Ok(with_values == c.pieces.len())
}

/// Encodes a validated scheduled controller with one tree (or none) per piece, in format
/// version 3 (for `f32`, the controller's numbers are expected to be `f32` values already).
pub(super) fn encode_v3(
    c: &ScheduledController,
    trees: &[Option<PointLocationTree>],
    tail: &TailSections<'_>,
) -> Result<Vec<u8>, TableWriteError> {
    let has_values = validate_v2(c, tail)?;
    let pieces = c.pieces.len();
    let count = sec2::section_count(pieces).ok_or_else(|| dim("too many pieces".into()))?;
    let header_len = sec2::header_len(pieces).ok_or_else(|| dim("too many pieces".into()))?;
    let precision = tail.precision;
    let mut secs: Vec<Vec<u8>> = vec![Vec::new(); count];
    for a in &c.a_vertices {
        put_numbers(&mut secs[sec2::A_VERTICES], a, precision);
    }
    for f in &c.f_vertices {
        put_numbers(&mut secs[sec2::F_VERTICES], f, precision);
    }
    for (p, piece) in c.pieces.iter().enumerate() {
        let pc = &piece.controller;
        let tree = trees.get(p).and_then(Option::as_ref);
        let l = left_inverse(&piece.vertices)
            .map_err(|source| TableWriteError::LeftInverse { piece: p, source })?;
        for (v, lk) in piece.vertices.iter().zip(&l) {
            put_numbers(&mut secs[sec2::PIECE_GEOMETRY], v, precision);
            put_numbers(&mut secs[sec2::PIECE_GEOMETRY], lk, precision);
        }
        let (nodes, planes, entries, depth) = match tree {
            Some(t) => (t.nodes.len(), t.planes.len(), t.leaves.len(), t.depth),
            None => (0, 0, 0, 0),
        };
        let rows: usize = pc.regions.iter().map(|r| r.k.len()).sum();
        let mut record = [0u32; PIECE_RECORD_WORDS];
        record[piece_record::VERTICES] = u32_of("piece vertices", piece.vertices.len())?;
        record[piece_record::MONOMIALS] = u32_of("monomials", pc.monomials.len())?;
        record[piece_record::REGIONS] = u32_of("regions", pc.regions.len())?;
        record[piece_record::LAWS] = u32_of("laws", pc.laws.len())?;
        record[piece_record::ROWS] = u32_of("rows", rows)?;
        record[piece_record::TREE_NODES] = u32_of("tree nodes", nodes)?;
        record[piece_record::TREE_PLANES] = u32_of("tree planes", planes)?;
        record[piece_record::TREE_LEAF_ENTRIES] = u32_of("tree leaf entries", entries)?;
        record[piece_record::TREE_DEPTH] = u32_of("tree depth", depth)?;
        put_u32s(&mut secs[sec2::PIECE_RECORDS], record);
        // The version-1 sections of the piece, without its vertex systems.
        let v1 = sections(pc, tree, precision)?;
        let per_piece = [
            (sec2::MONOMIALS, Section::Monomials),
            (sec2::ROW_OFFSETS, Section::RowOffsets),
            (sec2::H, Section::H),
            (sec2::K, Section::K),
            (sec2::REGION_LAW, Section::RegionLaw),
            (sec2::LAW_F, Section::LawF),
            (sec2::LAW_G, Section::LawG),
            (sec2::VALUES, Section::Values),
            (sec2::TREE_NODES, Section::TreeNodes),
            (sec2::TREE_PLANES, Section::TreePlanes),
            (sec2::TREE_LEAVES, Section::TreeLeaves),
        ];
        for (s2, s1) in per_piece {
            let index = sec2::piece_section(p, s2).ok_or_else(|| dim("too many pieces".into()))?;
            secs[index] = v1[s1 as usize].clone();
        }
    }
    let approx_index = sec2::approximation(pieces).ok_or_else(|| dim("too many pieces".into()))?;
    let sig_index = sec2::signature(pieces).ok_or_else(|| dim("too many pieces".into()))?;
    let mut flags = if has_values { FLAG_VALUES } else { 0 };
    if tail.approximation.is_some() {
        flags |= FLAG_APPROXIMATION;
    }
    if precision == Precision::F32 {
        flags |= FLAG_F32;
    }
    // The certificate section: per piece the approximation words then the rounding words,
    // each zero when its flag is not set; present when either is.
    if tail.approximation.is_some() || tail.rounding.is_some() {
        for p in 0..pieces {
            let mut words = [0.0; CERTIFICATE_WORDS_V3];
            if let Some(r) = tail.approximation.and_then(|a| a.get(p)) {
                words[..APPROXIMATION_WORDS].copy_from_slice(&r.words());
            }
            if let Some(r) = tail.rounding.and_then(|a| a.get(p)) {
                words[APPROXIMATION_WORDS..].copy_from_slice(&r.words());
            }
            put_f64s(&mut secs[approx_index], &words);
        }
    }
    // Then the stage bounds, piece by piece, and their total.
    let stages = tail.stage_bounds.map_or(0, StageBoundsRecord::stages);
    if let Some(b) = tail.stage_bounds {
        flags |= FLAG_STAGE_BOUNDS;
        for bounds in &b.bounds {
            put_f64s(&mut secs[approx_index], bounds);
        }
        put_f64s(&mut secs[approx_index], &[b.total()]);
    }
    if tail.signer.is_some() {
        flags |= FLAG_SIGNATURE;
        secs[sig_index] = vec![0u8; SIGNATURE_LEN];
    }

    let mut out = vec![0u8; header_len];
    let mut sig_offset = 0;
    for (i, sec) in secs.iter().enumerate() {
        let entry = off2::DIRECTORY + i * format::DIR_ENTRY_LEN;
        let start = out.len();
        if i == sig_index {
            sig_offset = start;
        }
        put_u64(&mut out, entry, start as u64);
        put_u64(&mut out, entry + 8, sec.len() as u64);
        out.extend_from_slice(sec);
        let padded = format::align_up(out.len()).ok_or_else(|| dim("table too large".into()))?;
        out.resize(padded, 0);
    }
    out[off2::MAGIC..off2::MAGIC + 8].copy_from_slice(&format::MAGIC);
    put_u32(&mut out, off2::BYTE_ORDER, format::BYTE_ORDER_MARK);
    put_u32(&mut out, off2::VERSION, FORMAT_VERSION_3);
    put_u32(
        &mut out,
        off2::HEADER_LEN,
        u32_of("header length", header_len)?,
    );
    let total = out.len() as u64;
    put_u64(&mut out, off2::FILE_LEN, total);
    put_u32(&mut out, off2::NZ, u32_of("nz", c.nz)?);
    put_u32(&mut out, off2::NU, u32_of("nu", c.nu)?);
    put_u32(&mut out, off2::NTHETA, u32_of("ntheta", c.ntheta)?);
    put_u32(&mut out, off2::DEGREE, u32_of("degree", c.degree)?);
    put_u32(&mut out, off2::PIECES, u32_of("pieces", pieces)?);
    put_u32(&mut out, off2::FLAGS, flags);
    out[off2::REGION_TOLERANCE..off2::REGION_TOLERANCE + 8]
        .copy_from_slice(&c.region_tolerance.to_le_bytes());
    out[off2::SCHEDULING_TOLERANCE..off2::SCHEDULING_TOLERANCE + 8]
        .copy_from_slice(&c.scheduling_tolerance.to_le_bytes());
    out[off2::SPEC_HASH..off2::SPEC_HASH + 32].copy_from_slice(&c.spec_hash);
    put_u32(
        &mut out,
        off2::SECTION_COUNT,
        u32_of("section count", count)?,
    );
    put_u32(&mut out, off2::STAGES, u32_of("stages", stages)?);
    if let Some(signer) = tail.signer {
        let signature = signer
            .sign(&out[format::CHECKSUM_START..sig_offset])
            .map_err(|e| dim(format!("signing the table: {e}")))?;
        put_u32(&mut out, sig_offset, signer.algorithm());
        let key = sig_offset + SIGNATURE_KEY_ID_OFFSET;
        out[key..key + 32].copy_from_slice(&signer.key_id());
        let sig = sig_offset + SIGNATURE_BYTES_OFFSET;
        out[sig..sig + 64].copy_from_slice(&signature);
    }
    let crc = format::crc32(&out[format::CHECKSUM_START..]);
    put_u32(&mut out, off2::CHECKSUM, crc);
    Ok(out)
}

/// The bytes a version-2 signature covers: `bytes[12 .. offset of the signature section]`
/// (`None` for a version-1 table or a table without a signature section).
pub fn signed_message(bytes: &[u8]) -> Option<&[u8]> {
    let raw = Raw::new(bytes).ok()?;
    if raw.flags & FLAG_SIGNATURE == 0 {
        return None;
    }
    let (start, _) = raw.entry(sec2::signature(raw.pieces)?)?;
    bytes.get(format::CHECKSUM_START..start)
}

/// Version-2 bytes already accepted by `Table::parse`, read field by field.
struct Raw<'a> {
    bytes: &'a [u8],
    pieces: usize,
    flags: u32,
    version: u32,
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn f64s(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

fn u32s(b: &[u8]) -> Vec<u32> {
    b.chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect()
}

impl<'a> Raw<'a> {
    fn new(bytes: &'a [u8]) -> Result<Self, TableError> {
        let version = u32_at(bytes, off2::VERSION).unwrap_or(0);
        if version != FORMAT_VERSION_2 && version != FORMAT_VERSION_3 {
            return Err(TableError::UnsupportedVersion { found: version });
        }
        let pieces = u32_at(bytes, off2::PIECES).ok_or(TableError::Overflow)? as usize;
        let flags = u32_at(bytes, off2::FLAGS).ok_or(TableError::Overflow)?;
        Ok(Raw {
            bytes,
            pieces,
            flags,
            version,
        })
    }

    /// How the numbers are stored.
    fn precision(&self) -> Precision {
        if self.flags & FLAG_F32 != 0 {
            Precision::F32
        } else {
            Precision::F64
        }
    }

    /// Numbers of a section, widened to `f64` (exact for `f32`).
    fn numbers(&self, b: &[u8]) -> Vec<f64> {
        match self.precision() {
            Precision::F64 => f64s(b),
            Precision::F32 => b
                .chunks_exact(4)
                .map(|c| f64::from(f32::from_le_bytes(c.try_into().expect("4 bytes"))))
                .collect(),
        }
    }

    fn entry(&self, index: usize) -> Option<(usize, usize)> {
        let at = off2::DIRECTORY + index * format::DIR_ENTRY_LEN;
        let start = usize::try_from(u64_at(self.bytes, at)?).ok()?;
        let len = usize::try_from(u64_at(self.bytes, at + 8)?).ok()?;
        Some((start, len))
    }

    fn section(&self, index: usize) -> Result<&'a [u8], TableError> {
        let (start, len) = self.entry(index).ok_or(TableError::Overflow)?;
        self.bytes
            .get(start..start.checked_add(len).ok_or(TableError::Overflow)?)
            .ok_or(TableError::Overflow)
    }

    fn piece_section(&self, p: usize, s: usize) -> Result<&'a [u8], TableError> {
        self.section(sec2::piece_section(p, s).ok_or(TableError::Overflow)?)
    }

    fn u32(&self, at: usize) -> Result<usize, TableError> {
        Ok(u32_at(self.bytes, at).ok_or(TableError::Overflow)? as usize)
    }

    fn f64(&self, at: usize) -> Result<f64, TableError> {
        Ok(f64::from_bits(
            u64_at(self.bytes, at).ok_or(TableError::Overflow)?,
        ))
    }
}

/// A decoded version-2 table: the controller, one tree (or none) per piece, the tails and the
/// stored left inverses.
pub(super) struct DecodedV2 {
    pub controller: ScheduledController,
    pub trees: Vec<Option<PointLocationTree>>,
    pub left_inverses: Vec<Vec<Vec<f64>>>,
    pub tail: TailRecords,
}

/// Decodes version-2 bytes that `Table::parse` has accepted.
pub(super) fn decode_v2(bytes: &[u8]) -> Result<DecodedV2, TableError> {
    let raw = Raw::new(bytes)?;
    let nz = raw.u32(off2::NZ)?;
    let nu = raw.u32(off2::NU)?;
    let ntheta = raw.u32(off2::NTHETA)?;
    let degree = raw.u32(off2::DEGREE)?;
    let region_tolerance = raw.f64(off2::REGION_TOLERANCE)?;
    let scheduling_tolerance = raw.f64(off2::SCHEDULING_TOLERANCE)?;
    let mut spec_hash = [0u8; 32];
    spec_hash.copy_from_slice(
        bytes
            .get(off2::SPEC_HASH..off2::SPEC_HASH + 32)
            .ok_or(TableError::Overflow)?,
    );
    let a_vertices: Vec<Vec<f64>> = raw
        .numbers(raw.section(sec2::A_VERTICES)?)
        .chunks(nz * nz)
        .map(<[f64]>::to_vec)
        .collect();
    let f_vertices: Vec<Vec<f64>> = raw
        .numbers(raw.section(sec2::F_VERTICES)?)
        .chunks(nz)
        .map(<[f64]>::to_vec)
        .collect();
    let records = u32s(raw.section(sec2::PIECE_RECORDS)?);
    let geometry = raw.numbers(raw.section(sec2::PIECE_GEOMETRY)?);
    let has_values = raw.flags & FLAG_VALUES != 0;
    let mut geo = geometry.chunks(2 * ntheta);
    let mut pieces = Vec::with_capacity(raw.pieces);
    let mut trees = Vec::with_capacity(raw.pieces);
    let mut left_inverses = Vec::with_capacity(raw.pieces);
    for (p, rec) in records.chunks(PIECE_RECORD_WORDS).enumerate() {
        let n = rec[piece_record::VERTICES] as usize;
        let mut vertices = Vec::with_capacity(n);
        let mut l = Vec::with_capacity(n);
        for _ in 0..n {
            let row = geo.next().ok_or(TableError::Overflow)?;
            vertices.push(row[..ntheta].to_vec());
            l.push(row[ntheta..].to_vec());
        }
        let sec = |s: usize| raw.piece_section(p, s);
        let monomials: Vec<Vec<u32>> = u32s(sec(sec2::MONOMIALS)?)
            .chunks(n)
            .map(<[u32]>::to_vec)
            .collect();
        let m = monomials.len();
        let offsets = u32s(sec(sec2::ROW_OFFSETS)?);
        let h = raw.numbers(sec(sec2::H)?);
        let k = raw.numbers(sec(sec2::K)?);
        let region_law = u32s(sec(sec2::REGION_LAW)?);
        let law_f = raw.numbers(sec(sec2::LAW_F)?);
        let law_g = raw.numbers(sec(sec2::LAW_G)?);
        let values = raw.numbers(sec(sec2::VALUES)?);
        let laws = law_g
            .chunks(m * nu)
            .zip(law_f.chunks(m * nu * nz))
            .map(|(g, f)| AffineLaw {
                f: f.to_vec(),
                g: g.to_vec(),
            })
            .collect();
        let regions = offsets
            .windows(2)
            .enumerate()
            .map(|(r, w)| {
                let (a, b) = (w[0] as usize, w[1] as usize);
                Region {
                    h: h[a * nz..b * nz].to_vec(),
                    k: k[a..b].to_vec(),
                    law: region_law[r] as usize,
                    value: has_values.then(|| {
                        let v = &values[r * (nz + 1)..(r + 1) * (nz + 1)];
                        (v[..nz].to_vec(), v[nz])
                    }),
                }
            })
            .collect();
        let controller = ExplicitController {
            nz,
            nu,
            ntheta: n,
            degree,
            monomials,
            a_vertices: vertex_systems(&a_vertices, &vertices),
            f_vertices: vertex_systems(&f_vertices, &vertices),
            laws,
            regions,
            region_tolerance,
            spec_hash,
        };
        let nodes = u32s(sec(sec2::TREE_NODES)?);
        let tree = if nodes.is_empty() {
            None
        } else {
            let nodes = nodes
                .chunks(4)
                .map(|w| {
                    if w[0] == format::NODE_INTERNAL {
                        TreeNode::Internal {
                            plane: w[1] as usize,
                            left: w[2] as usize,
                            right: w[3] as usize,
                        }
                    } else {
                        TreeNode::Leaf {
                            first: w[1] as usize,
                            count: w[2] as usize,
                        }
                    }
                })
                .collect();
            let planes = raw
                .numbers(sec(sec2::TREE_PLANES)?)
                .chunks(nz + 1)
                .map(|c| (c[..nz].to_vec(), c[nz]))
                .collect();
            Some(PointLocationTree {
                nodes,
                planes,
                leaves: u32s(sec(sec2::TREE_LEAVES)?),
                depth: rec[piece_record::TREE_DEPTH] as usize,
            })
        };
        pieces.push(ControllerPiece {
            vertices,
            controller,
        });
        trees.push(tree);
        left_inverses.push(l);
    }
    let mut tail = TailRecords {
        precision: raw.precision(),
        ..TailRecords::default()
    };
    let per_piece = if raw.version == FORMAT_VERSION_3 {
        CERTIFICATE_WORDS_V3
    } else {
        APPROXIMATION_WORDS
    };
    let section = f64s(raw.section(sec2::approximation(raw.pieces).ok_or(TableError::Overflow)?)?);
    // The per-piece words, then (flag bit 4) the stage bounds.
    let words = if raw.flags & FLAG_APPROXIMATION != 0 || raw.precision() == Precision::F32 {
        raw.pieces * per_piece
    } else {
        0
    };
    let (certificate, after) = section
        .split_at_checked(words)
        .ok_or(TableError::Overflow)?;
    if raw.precision() == Precision::F32 {
        tail.rounding = Some(
            certificate
                .chunks(per_piece)
                .map(|w| RoundingRecord {
                    input: w[APPROXIMATION_WORDS],
                    violation: w[APPROXIMATION_WORDS + 1],
                    cost_excess: w[APPROXIMATION_WORDS + 2],
                    zhat: w[APPROXIMATION_WORDS + 3],
                })
                .collect(),
        );
    }
    if raw.flags & FLAG_APPROXIMATION != 0 {
        tail.approximation = Some(
            certificate
                .chunks(per_piece)
                .map(|w| ApproximationRecord {
                    tolerance_abs: w[0],
                    tolerance_rel: w[1],
                    bound_abs: w[2],
                    bound_rel: w[3],
                })
                .collect(),
        );
    }
    if raw.flags & FLAG_STAGE_BOUNDS != 0 {
        let stages = raw.u32(off2::STAGES)?;
        tail.stage_bounds = Some(StageBoundsRecord {
            bounds: after
                .chunks(stages.max(1))
                .take(raw.pieces)
                .map(<[f64]>::to_vec)
                .collect(),
        });
    }
    if raw.flags & FLAG_SIGNATURE != 0 {
        let s = raw.section(sec2::signature(raw.pieces).ok_or(TableError::Overflow)?)?;
        let mut key_id = [0u8; 32];
        key_id.copy_from_slice(&s[SIGNATURE_KEY_ID_OFFSET..SIGNATURE_KEY_ID_OFFSET + 32]);
        let mut signature = [0u8; 64];
        signature.copy_from_slice(&s[SIGNATURE_BYTES_OFFSET..SIGNATURE_BYTES_OFFSET + 64]);
        tail.signature = Some(SignatureRecord {
            algorithm: u32_at(s, 0).ok_or(TableError::Overflow)?,
            key_id,
            signature,
        });
    }
    Ok(DecodedV2 {
        controller: ScheduledController {
            nz,
            nu,
            ntheta,
            degree,
            a_vertices,
            f_vertices,
            pieces,
            region_tolerance,
            scheduling_tolerance,
            spec_hash,
        },
        trees,
        left_inverses,
        tail,
    })
}

/// Parses `bytes` with the runtime (which accepts exactly the valid tables) and decodes them.
pub(super) fn parse_and_decode(bytes: &[u8]) -> Result<DecodedV2, TableError> {
    let t = Table::parse(bytes)?;
    if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
        return Err(TableError::UnsupportedVersion {
            found: t.format_version(),
        });
    }
    decode_v2(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_inverse_of_faces_is_exact_transpose() {
        let e = |j: usize| (0..4).map(|i| if i == j { 1.0 } else { 0.0 }).collect();
        let v: Vec<Vec<f64>> = vec![e(2), e(0)];
        let l = left_inverse(&v).unwrap();
        assert_eq!(l, v);
        assert_eq!(left_inverse_error(&l, &v), 0.0);
        assert!(left_inverse(&[e(1), e(1)]).is_err());
    }

    #[test]
    fn left_inverse_of_a_sub_simplex() {
        // Half of the edge [e0, e1] and a point inside the triangle.
        let v = vec![
            vec![0.5, 0.5, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.2, 0.3, 0.5],
        ];
        let l = left_inverse(&v).unwrap();
        assert!(left_inverse_error(&l, &v) <= 1e-15, "{l:?}");
        // λ of a point of the piece.
        let lam = [0.2, 0.3, 0.5];
        let theta: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|k| lam[k] * v[k][i]).sum())
            .collect();
        for k in 0..3 {
            assert!((dot(&l[k], &theta) - lam[k]).abs() <= 1e-15);
        }
        assert!(left_inverse(&[vec![0.5, 0.5, 0.0], vec![0.5, 0.5, 0.0]]).is_err());
        assert!(left_inverse(&[
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.5, 0.5, 0.0]
        ])
        .is_err());
    }
}
