//! Byte layout of the table formats (see `docs/table-format.md`).
//!
//! These constants are shared with the writer in `mpc-compile` so that both sides agree on
//! one layout. All integers and floats are little-endian; every section starts at a multiple
//! of [`SECTION_ALIGN`] from the start of the table and is followed by zero padding.
//!
//! Version 1 (one partition on the whole simplex): [`FORMAT_VERSION`], [`off`], [`Section`],
//! [`SECTION_COUNT`], [`HEADER_LEN`]. Version 2 (scheduling pieces, optional approximation and
//! signature sections): [`FORMAT_VERSION_2`], [`off2`], [`sec2`], [`piece_record`],
//! [`MAX_PIECES`], [`FLAG_APPROXIMATION`], [`FLAG_SIGNATURE`]. Version 3 (what the writer
//! emits): the layout of version 2, numbers stored as `f64` or, with [`FLAG_F32`], `f32`, and
//! a certificate section of [`CERTIFICATE_WORDS_V3`] words per piece (the approximation words,
//! then the [`ROUNDING_WORDS`] rounding bounds of an `f32` table), followed, with
//! [`FLAG_STAGE_BOUNDS`], by the stage bounds of an approximate dynamic program
//! ([`stage_bounds_len`], [`off2::STAGES`]). The magic, byte-order mark, checksum, alignment,
//! [`FLAG_VALUES`] and the tree node encoding are common to all.

/// The 8 bytes every table starts with.
pub const MAGIC: [u8; 8] = *b"LPVMPCTB";
/// Format version 1: one partition on the whole simplex (still read; `mpc-compile`'s
/// `write_table` of a single controller writes it, `build` writes version 3).
pub const FORMAT_VERSION: u32 = 1;
/// Format version 2: scheduling pieces (one partition per simplex P ⊆ Θ) and the optional
/// approximation and signature tail sections.
pub const FORMAT_VERSION_2: u32 = 2;
/// Format version 3, written for every table: version 2 with a precision flag
/// ([`FLAG_F32`]) and the rounding bounds in the certificate section.
pub const FORMAT_VERSION_3: u32 = 3;
/// Written as a little-endian `u32`; a big-endian writer would produce `01 02 03 04`.
pub const BYTE_ORDER_MARK: u32 = 0x0102_0304;
/// Alignment of every section offset and of the total length.
pub const SECTION_ALIGN: usize = 8;
/// Number of sections in the directory of a version-1 table.
pub const SECTION_COUNT: usize = 13;
/// Bytes of one directory entry: `u64` offset followed by `u64` length.
pub const DIR_ENTRY_LEN: usize = 16;
/// Total header length including the section directory.
pub const HEADER_LEN: usize = off::DIRECTORY + SECTION_COUNT * DIR_ENTRY_LEN;
/// The checksum covers `bytes[CHECKSUM_START..file_len]`, i.e. everything after the
/// checksum field, padding included.
pub const CHECKSUM_START: usize = off::CHECKSUM + 4;
/// Header flag: the value section (a, b per region) is present.
pub const FLAG_VALUES: u32 = 1;
/// Bytes of one tree node record (four `u32` words).
pub const NODE_LEN: usize = 16;
/// Tree node kind word: internal node `[0, plane, left, right]`.
pub const NODE_INTERNAL: u32 = 0;
/// Tree node kind word: leaf `[1, first_entry, entry_count, 0]`.
pub const NODE_LEAF: u32 = 1;

/// Version-2 header flag: the approximation section ([`sec2::approximation`]) is present.
pub const FLAG_APPROXIMATION: u32 = 2;
/// Version-2 header flag: the signature section ([`sec2::signature`]) is present.
pub const FLAG_SIGNATURE: u32 = 4;
/// Every flag bit defined by version 2; other bits must be zero.
pub const FLAGS_V2: u32 = FLAG_VALUES | FLAG_APPROXIMATION | FLAG_SIGNATURE;
/// Version-3 header flag: every number of the A, f, geometry and partition sections is an
/// `f32` (4 bytes) instead of an `f64`; the header tolerances and the certificate stay `f64`.
/// The certificate section then carries the rounding bounds.
pub const FLAG_F32: u32 = 8;
/// Version-3 header flag: the certificate section ends with the stage bounds of an
/// approximate dynamic program (every intermediate stage's value function replaced by a
/// certified upper envelope): per piece the bounds e_1 … e_S, then the total
/// `Σ_j max_P e_{j,P}` ([`stage_bounds_len`]; S in the header at [`off2::STAGES`]). The
/// certificate section is then present with or without the other two flags; its per-piece
/// words come first when either is set.
pub const FLAG_STAGE_BOUNDS: u32 = 16;
/// Every flag bit defined by version 3; other bits must be zero.
pub const FLAGS_V3: u32 = FLAGS_V2 | FLAG_F32 | FLAG_STAGE_BOUNDS;
/// Largest stage count S of the stage bounds ([`FLAG_STAGE_BOUNDS`]).
pub const MAX_STAGES: usize = 64;

/// `f64` rounding bounds per piece in a version-3 certificate section (zero unless
/// [`FLAG_F32`]): the largest `|u_f32 − u|∞` of the applied input, the largest violation of
/// the problem's constraints (input set and successor set, in their units), the largest cost
/// excess, and the largest `|ẑ_f32 − ẑ|∞` (docs/table-format.md, "Rounding certificate").
pub const ROUNDING_WORDS: usize = 4;
/// `f64` words per piece of a version-3 certificate section: [`APPROXIMATION_WORDS`]
/// (zero unless [`FLAG_APPROXIMATION`]) then [`ROUNDING_WORDS`]. Present when either flag is.
pub const CERTIFICATE_WORDS_V3: usize = APPROXIMATION_WORDS + ROUNDING_WORDS;

/// Bytes of the stage bounds at the end of a version-3 certificate section
/// ([`FLAG_STAGE_BOUNDS`]): `f64[pieces][stages]` (piece by piece, stage 1 first) then one
/// `f64` total, `8 · (pieces · stages + 1)`. `None` on overflow.
pub const fn stage_bounds_len(pieces: usize, stages: usize) -> Option<usize> {
    match pieces.checked_mul(stages) {
        Some(n) => match n.checked_add(1) {
            Some(words) => words.checked_mul(8),
            None => None,
        },
        None => None,
    }
}
/// Smallest scheduling tolerance of an `f32` table: λ = L θ computed in `f32` carries a
/// round-off of a few 1e-8 (θ on the simplex, L of order one).
pub const MIN_SCHEDULING_TOLERANCE_F32: f64 = 1e-6;
/// [`VERTEX_MIN_COORDINATE`] of an `f32` table.
pub const VERTEX_MIN_COORDINATE_F32: f64 = -1e-7;
/// [`VERTEX_SUM_TOL`] of an `f32` table (vertex coordinates rounded to `f32`).
pub const VERTEX_SUM_TOL_F32: f64 = 1e-6;
/// [`LEFT_INVERSE_TOL`] of an `f32` table.
pub const LEFT_INVERSE_TOL_F32: f64 = 1e-6;
/// Largest number of scheduling pieces of a version-2 table.
pub const MAX_PIECES: usize = 4096;
/// Length of the fixed part of a version-2 header (the directory follows it).
pub const HEADER_V2_FIXED_LEN: usize = 128;
/// `u32` words of one piece record (see [`piece_record`]).
pub const PIECE_RECORD_WORDS: usize = 10;
/// Bytes of one piece record.
pub const PIECE_RECORD_LEN: usize = PIECE_RECORD_WORDS * 4;
/// `f64` values per piece in the approximation section: tolerance_abs, tolerance_rel,
/// bound_abs, bound_rel.
pub const APPROXIMATION_WORDS: usize = 4;
/// Bytes of the signature section when present: `u32` algorithm, `u32` 0, `[u8; 32]` key id,
/// `[u8; 64]` signature.
pub const SIGNATURE_LEN: usize = 104;
/// Signature algorithm word: Ed25519 (the only one defined).
pub const SIGNATURE_ED25519: u32 = 1;
/// Byte offset of the key id inside the signature section.
pub const SIGNATURE_KEY_ID_OFFSET: usize = 8;
/// Byte offset of the signature bytes inside the signature section.
pub const SIGNATURE_BYTES_OFFSET: usize = 40;
/// Largest scheduling tolerance a version-2 header may carry.
pub const MAX_SCHEDULING_TOLERANCE: f64 = 1e-3;
/// Smallest scheduling tolerance a version-2 header may carry: λ = L θ and its residual
/// `V λ − θ` carry the round-off of the products (about 1e-16), so a smaller tolerance refuses
/// points of the pieces themselves, their barycentres among them.
pub const MIN_SCHEDULING_TOLERANCE: f64 = 1e-12;
/// Smallest accepted coordinate of a piece vertex (vertices lie on the unit simplex).
pub const VERTEX_MIN_COORDINATE: f64 = -1e-12;
/// Accepted distance of a piece vertex's coordinate sum from 1.
pub const VERTEX_SUM_TOL: f64 = 1e-9;
/// Entrywise tolerance of the parse-time check `L_P V_P = I`.
pub const LEFT_INVERSE_TOL: f64 = 1e-9;

/// Byte offsets of the version-2 header fields (128 bytes, then the directory).
pub mod off2 {
    /// `[u8; 8]` magic (as version 1).
    pub const MAGIC: usize = 0;
    /// `u32` CRC-32 of `bytes[CHECKSUM_START..]` (as version 1).
    pub const CHECKSUM: usize = 8;
    /// `u32` byte-order mark (as version 1).
    pub const BYTE_ORDER: usize = 12;
    /// `u32` format version = 2.
    pub const VERSION: usize = 16;
    /// `u32` header length = `128 + 16 · S` ([`super::sec2::header_len`]).
    pub const HEADER_LEN: usize = 20;
    /// `u64` total table length in bytes.
    pub const FILE_LEN: usize = 24;
    /// `u32` state dimension nz.
    pub const NZ: usize = 32;
    /// `u32` input dimension nu.
    pub const NU: usize = 36;
    /// `u32` number of scheduling parameters nθ.
    pub const NTHETA: usize = 40;
    /// `u32` polynomial degree d of the laws in λ.
    pub const DEGREE: usize = 44;
    /// `u32` number of pieces P (1 ..= [`super::MAX_PIECES`]).
    pub const PIECES: usize = 48;
    /// `u32` flags ([`super::FLAGS_V2`]); other bits must be zero.
    pub const FLAGS: usize = 52;
    /// `f64` region membership tolerance.
    pub const REGION_TOLERANCE: usize = 56;
    /// `f64` scheduling tolerance ([`super::MIN_SCHEDULING_TOLERANCE`] ..=
    /// [`super::MAX_SCHEDULING_TOLERANCE`]).
    pub const SCHEDULING_TOLERANCE: usize = 64;
    /// `[u8; 32]` hash of the problem specification.
    pub const SPEC_HASH: usize = 72;
    /// `u32` number of directory entries S = 4 + 11·P + 2.
    pub const SECTION_COUNT: usize = 104;
    /// `u32` number of stages of the stage bounds (1 ..= [`super::MAX_STAGES`]) with
    /// [`super::FLAG_STAGE_BOUNDS`], 0 otherwise (and always 0 in version 2).
    pub const STAGES: usize = 108;
    /// Reserved bytes `112 .. 128`, all zero.
    pub const RESERVED: usize = 112;
    /// Length of the reserved bytes.
    pub const RESERVED_LEN: usize = 16;
    /// Start of the section directory.
    pub const DIRECTORY: usize = 128;
}

/// Word indices inside a version-2 piece record (`u32[10]`).
pub mod piece_record {
    /// n_P, number of vertices of the piece (1 ..= nθ).
    pub const VERTICES: usize = 0;
    /// m_P = C(d + n_P − 1, d), number of monomials in λ.
    pub const MONOMIALS: usize = 1;
    /// R_P ≥ 1 regions.
    pub const REGIONS: usize = 2;
    /// L_P ≥ 1 laws.
    pub const LAWS: usize = 3;
    /// Total H rows of the piece's regions.
    pub const ROWS: usize = 4;
    /// Tree nodes (0: no tree).
    pub const TREE_NODES: usize = 5;
    /// Tree planes (= internal nodes).
    pub const TREE_PLANES: usize = 6;
    /// Region indices stored over all leaves.
    pub const TREE_LEAF_ENTRIES: usize = 7;
    /// Tree depth.
    pub const TREE_DEPTH: usize = 8;
    /// Reserved, 0.
    pub const RESERVED: usize = 9;
}

/// Section indices of a version-2 directory: 4 global sections, 11 per piece, 2 tail sections.
pub mod sec2 {
    /// Global: `f64[nθ][nz][nz]` vertex matrices A_j.
    pub const A_VERTICES: usize = 0;
    /// Global: `f64[nθ][nz]` vertex offsets f_j.
    pub const F_VERTICES: usize = 1;
    /// Global: `u32[P][10]` piece records ([`super::piece_record`]).
    pub const PIECE_RECORDS: usize = 2;
    /// Global: `f64[Σ n_P][2·nθ]`: per vertex, its θ coordinates then the row of L_P.
    pub const PIECE_GEOMETRY: usize = 3;
    /// Number of global sections.
    pub const GLOBAL_COUNT: usize = 4;
    /// Number of sections per piece.
    pub const PIECE_COUNT: usize = 11;
    /// Number of tail sections.
    pub const TAIL_COUNT: usize = 2;

    /// Per piece: `u32[m_P][n_P]` exponents of λ.
    pub const MONOMIALS: usize = 0;
    /// Per piece: `u32[R_P + 1]` row offsets.
    pub const ROW_OFFSETS: usize = 1;
    /// Per piece: `f64[rows][nz]` H.
    pub const H: usize = 2;
    /// Per piece: `f64[rows]` k.
    pub const K: usize = 3;
    /// Per piece: `u32[R_P]` region law.
    pub const REGION_LAW: usize = 4;
    /// Per piece: `f64[L_P][m_P][nu][nz]` law F.
    pub const LAW_F: usize = 5;
    /// Per piece: `f64[L_P][m_P][nu]` law g.
    pub const LAW_G: usize = 6;
    /// Per piece: `f64[R_P][nz + 1]` values, or empty.
    pub const VALUES: usize = 7;
    /// Per piece: `u32[nodes][4]` tree nodes.
    pub const TREE_NODES: usize = 8;
    /// Per piece: `f64[planes][nz + 1]` tree planes.
    pub const TREE_PLANES: usize = 9;
    /// Per piece: `u32[entries]` tree leaves.
    pub const TREE_LEAVES: usize = 10;

    /// Names of the global sections (in error messages).
    pub const GLOBAL_NAMES: [&str; GLOBAL_COUNT] = [
        "A vertices",
        "f vertices",
        "piece records",
        "piece geometry",
    ];
    /// Names of the per-piece sections, in order (the version-1 names).
    pub const PIECE_NAMES: [&str; PIECE_COUNT] = [
        "monomials",
        "row offsets",
        "H",
        "k",
        "region law",
        "law F",
        "law g",
        "values",
        "tree nodes",
        "tree planes",
        "tree leaves",
    ];
    /// Name of the approximation section.
    pub const APPROXIMATION_NAME: &str = "approximation";
    /// Name of the signature section.
    pub const SIGNATURE_NAME: &str = "signature";
    /// Name of the stage bounds at the end of the approximation section (in error messages).
    pub const STAGE_BOUNDS_NAME: &str = "stage bounds";

    /// Directory index of section `s` (0 ..= 10) of piece `piece`: `4 + 11·piece + s`.
    pub const fn piece_section(piece: usize, s: usize) -> Option<usize> {
        if s >= PIECE_COUNT {
            return None;
        }
        match piece.checked_mul(PIECE_COUNT) {
            Some(v) => match v.checked_add(GLOBAL_COUNT) {
                Some(i) => i.checked_add(s),
                None => None,
            },
            None => None,
        }
    }

    /// Directory index of the approximation section: `4 + 11·P`.
    pub const fn approximation(pieces: usize) -> Option<usize> {
        piece_section(pieces, 0)
    }

    /// Directory index of the signature section: `5 + 11·P`.
    pub const fn signature(pieces: usize) -> Option<usize> {
        piece_section(pieces, 1)
    }

    /// Number of directory entries S = 4 + 11·P + 2.
    pub const fn section_count(pieces: usize) -> Option<usize> {
        piece_section(pieces, TAIL_COUNT)
    }

    /// Header length `128 + 16·S` of a table with `pieces` pieces.
    pub const fn header_len(pieces: usize) -> Option<usize> {
        match section_count(pieces) {
            Some(s) => match s.checked_mul(super::DIR_ENTRY_LEN) {
                Some(b) => b.checked_add(super::HEADER_V2_FIXED_LEN),
                None => None,
            },
            None => None,
        }
    }

    /// Name of directory entry `index` of a table with `pieces` pieces (`"?"` out of range).
    pub fn name(index: usize, pieces: usize) -> &'static str {
        if let Some(n) = GLOBAL_NAMES.get(index) {
            return n;
        }
        if approximation(pieces) == Some(index) {
            return APPROXIMATION_NAME;
        }
        if signature(pieces) == Some(index) {
            return SIGNATURE_NAME;
        }
        let within = index
            .checked_sub(GLOBAL_COUNT)
            .filter(|&i| i / PIECE_COUNT < pieces)
            .and_then(|i| i.checked_rem(PIECE_COUNT));
        within
            .and_then(|s| PIECE_NAMES.get(s))
            .copied()
            .unwrap_or("?")
    }
}

/// Byte offsets of the header fields.
pub mod off {
    /// `[u8; 8]` magic.
    pub const MAGIC: usize = 0;
    /// `u32` CRC-32 of `bytes[CHECKSUM_START..]`.
    pub const CHECKSUM: usize = 8;
    /// `u32` byte-order mark.
    pub const BYTE_ORDER: usize = 12;
    /// `u32` format version.
    pub const VERSION: usize = 16;
    /// `u32` header length (must equal [`super::HEADER_LEN`]).
    pub const HEADER_LEN: usize = 20;
    /// `u64` total table length in bytes.
    pub const FILE_LEN: usize = 24;
    /// `u32` state dimension nz.
    pub const NZ: usize = 32;
    /// `u32` input dimension nu.
    pub const NU: usize = 36;
    /// `u32` number of scheduling parameters nθ.
    pub const NTHETA: usize = 40;
    /// `u32` polynomial degree d of the law in θ.
    pub const DEGREE: usize = 44;
    /// `u32` number of monomials of degree d in nθ variables.
    pub const MONOMIALS: usize = 48;
    /// `u32` number of regions.
    pub const REGIONS: usize = 52;
    /// `u32` number of distinct laws.
    pub const LAWS: usize = 56;
    /// `u32` total number of H rows over all regions.
    pub const ROWS: usize = 60;
    /// `f64` region membership tolerance.
    pub const TOLERANCE: usize = 64;
    /// `[u8; 32]` hash of the problem specification.
    pub const SPEC_HASH: usize = 72;
    /// `u32` flags ([`super::FLAG_VALUES`]); other bits must be zero.
    pub const FLAGS: usize = 104;
    /// `u32` number of tree nodes (0: no tree).
    pub const TREE_NODES: usize = 108;
    /// `u32` number of tree hyperplanes (= internal nodes).
    pub const TREE_PLANES: usize = 112;
    /// `u32` total number of region indices stored in tree leaves.
    pub const TREE_LEAF_ENTRIES: usize = 116;
    /// `u32` tree depth (edges on the longest root-to-leaf path).
    pub const TREE_DEPTH: usize = 120;
    /// `u32` number of directory entries (must equal [`super::SECTION_COUNT`]).
    pub const SECTION_COUNT: usize = 124;
    /// Start of the section directory.
    pub const DIRECTORY: usize = 128;
}

/// The sections of a version-1 table, in directory and file order.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    /// `u32[monomials][ntheta]` exponent vectors, in law order.
    Monomials = 0,
    /// `f64[ntheta][nz][nz]` vertex matrices A_j, row-major.
    AVertices = 1,
    /// `f64[ntheta][nz]` vertex offsets f_j.
    FVertices = 2,
    /// `u32[regions + 1]` prefix offsets of each region's rows.
    RowOffsets = 3,
    /// `f64[rows][nz]` halfspace normals H.
    H = 4,
    /// `f64[rows]` halfspace offsets k.
    K = 5,
    /// `u32[regions]` law index of each region.
    RegionLaw = 6,
    /// `f64[laws][monomials][nu][nz]` feedback matrices F.
    LawF = 7,
    /// `f64[laws][monomials][nu]` offsets g.
    LawG = 8,
    /// `f64[regions][nz + 1]` value function a' (nz) then b; empty without [`FLAG_VALUES`].
    Values = 9,
    /// `u32[tree_nodes][4]` tree node records.
    TreeNodes = 10,
    /// `f64[tree_planes][nz + 1]` split hyperplanes a' (nz) then b: go left iff a'ẑ <= b.
    TreePlanes = 11,
    /// `u32[tree_leaf_entries]` candidate region indices of the leaves.
    TreeLeaves = 12,
}

impl Section {
    /// All sections in file order.
    pub const ALL: [Section; SECTION_COUNT] = [
        Section::Monomials,
        Section::AVertices,
        Section::FVertices,
        Section::RowOffsets,
        Section::H,
        Section::K,
        Section::RegionLaw,
        Section::LawF,
        Section::LawG,
        Section::Values,
        Section::TreeNodes,
        Section::TreePlanes,
        Section::TreeLeaves,
    ];

    /// Short human-readable name used in error messages.
    pub const fn name(self) -> &'static str {
        match self {
            Section::Monomials => "monomials",
            Section::AVertices => "A vertices",
            Section::FVertices => "f vertices",
            Section::RowOffsets => "row offsets",
            Section::H => "H",
            Section::K => "k",
            Section::RegionLaw => "region law",
            Section::LawF => "law F",
            Section::LawG => "law g",
            Section::Values => "values",
            Section::TreeNodes => "tree nodes",
            Section::TreePlanes => "tree planes",
            Section::TreeLeaves => "tree leaves",
        }
    }
}

/// Rounds `n` up to a multiple of [`SECTION_ALIGN`]; `None` on overflow.
pub const fn align_up(n: usize) -> Option<usize> {
    match n.checked_add(SECTION_ALIGN - 1) {
        Some(m) => Some(m & !(SECTION_ALIGN - 1)),
        None => None,
    }
}

/// CRC-32 (IEEE 802.3 polynomial, reflected, as in zlib/PNG): init and final xor `0xFFFF_FFFF`.
///
/// Hand-written on purpose: the runtime has no dependencies so that it can be audited and built
/// for any target. A 1 KiB lookup table is generated at compile time.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        let idx = ((crc ^ u32::from(b)) & 0xFF) as usize;
        // `idx < 256` always; `get` keeps the code free of a panic path.
        let entry = match CRC_TABLE.get(idx) {
            Some(v) => *v,
            None => 0,
        };
        crc = entry ^ (crc >> 8);
    }
    !crc
}

const CRC_TABLE: [u32; 256] = crc_table();

// Evaluated at compile time only: an out-of-range index or overflow here would be a build error,
// not a run-time panic.
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn crc_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // The catalogue check value of CRC-32/ISO-HDLC for "123456789".
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn header_is_aligned() {
        assert_eq!(HEADER_LEN % SECTION_ALIGN, 0);
        assert_eq!(HEADER_LEN, 128 + 13 * 16);
        assert_eq!(align_up(0), Some(0));
        assert_eq!(align_up(1), Some(8));
        assert_eq!(align_up(16), Some(16));
        assert_eq!(align_up(usize::MAX), None);
    }
}
