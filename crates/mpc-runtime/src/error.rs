//! Error types of table validation and of evaluation.

use core::fmt;

/// Why `Table::parse` rejected a byte slice.
///
/// Parsing stops at the first defect; `Display` gives a one-line reason without allocating.
///
/// # Examples
///
/// ```
/// use mpc_runtime::{Table, TableError};
///
/// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
///
/// // Cut after the fixed header: the declared length gives the truncation away.
/// let cut = &TABLE[..500];
/// let err = Table::parse(cut).unwrap_err();
/// assert_eq!(err, TableError::LengthMismatch { declared: TABLE.len() as u64, actual: 500 });
/// assert_eq!(
///     err.to_string(),
///     format!("table declares {} bytes but 500 bytes were given (truncated?)", TABLE.len())
/// );
///
/// // Cut inside the header.
/// assert_eq!(Table::parse(&TABLE[..100]).unwrap_err(), TableError::TooShort { len: 100 });
/// ```
///
/// Errors inside a piece's partition of a version-2 table (monomials, row offsets, law
/// indices, tree) use the version-1 variants with indices local to the piece.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TableError {
    /// Fewer bytes than the fixed header (or than the magic).
    TooShort {
        /// Bytes given.
        len: usize,
    },
    /// The first 8 bytes are not the table magic.
    BadMagic,
    /// The byte-order mark reads `01 02 03 04`: a big-endian table. Only little-endian is defined.
    BigEndian,
    /// The byte-order mark is neither little- nor big-endian.
    BadByteOrderMark {
        /// The mark as read little-endian.
        found: u32,
    },
    /// A format version this runtime does not read.
    UnsupportedVersion {
        /// Version in the header.
        found: u32,
    },
    /// The header length field is not the version-1 header length.
    BadHeaderLength {
        /// Value in the header.
        found: u32,
    },
    /// The declared total length differs from the slice length.
    LengthMismatch {
        /// Length in the header.
        declared: u64,
        /// Length of the slice.
        actual: usize,
    },
    /// Bytes follow the last section (the canonical layout ends at the last section's padding).
    TrailingBytes {
        /// Length implied by the directory.
        expected: usize,
    },
    /// The CRC-32 over the bytes after the checksum field does not match.
    ChecksumMismatch {
        /// Checksum stored in the header.
        stored: u32,
        /// Checksum of the bytes.
        computed: u32,
    },
    /// The directory does not have the version-1 number of sections.
    BadSectionCount {
        /// Value in the header.
        found: u32,
    },
    /// A dimension or count is zero where at least one is required, or inconsistent.
    BadDimension {
        /// Header field name.
        field: &'static str,
        /// Value in the header.
        value: u64,
    },
    /// A dimension exceeds a compile-time maximum of this runtime (e.g. `MAX_NZ`).
    TooLarge {
        /// Header field name.
        field: &'static str,
        /// Value in the header.
        value: u64,
        /// Maximum supported.
        max: u64,
    },
    /// A size computation overflowed `usize`.
    Overflow,
    /// Unknown header flag bits are set.
    BadFlags {
        /// Flags in the header.
        found: u32,
    },
    /// The region tolerance is negative or not finite.
    BadTolerance,
    /// A directory entry has the wrong offset or length for the header's dimensions.
    BadSection {
        /// Section name.
        section: &'static str,
    },
    /// A padding byte between sections is not zero.
    NonZeroPadding {
        /// Byte offset of the first non-zero padding byte.
        offset: usize,
    },
    /// A floating-point value in a section is NaN or infinite.
    NonFinite {
        /// Section name.
        section: &'static str,
        /// Index of the value inside the section.
        index: usize,
    },
    /// A monomial exponent vector does not sum to the degree.
    BadMonomial {
        /// Monomial index.
        index: usize,
    },
    /// Two monomials have the same exponent vector.
    DuplicateMonomial {
        /// Index of the later copy.
        index: usize,
    },
    /// Region row offsets do not start at 0, decrease, or do not end at the row count.
    BadRowOffsets {
        /// Region index at which the problem was found.
        region: usize,
    },
    /// A region refers to a law index ≥ the number of laws.
    BadLawIndex {
        /// Region index.
        region: usize,
    },
    /// A tree node is malformed: bad kind, child not in preorder position, plane index or leaf
    /// range out of order, or a node reachable twice / not at all.
    BadTreeNode {
        /// Node index.
        node: usize,
    },
    /// A tree leaf lists a region index out of range or not strictly increasing.
    BadTreeLeaf {
        /// Node index of the leaf.
        node: usize,
    },
    /// The tree is deeper than `MAX_TREE_DEPTH` or its depth differs from the header.
    BadTreeDepth {
        /// Depth found by the traversal (or the header value if the traversal stopped).
        depth: u64,
    },
    /// Version 2: the scheduling tolerance is not finite or outside
    /// `[format::MIN_SCHEDULING_TOLERANCE, format::MAX_SCHEDULING_TOLERANCE]`.
    BadSchedulingTolerance,
    /// Version 2: a reserved header byte is not zero.
    NonZeroReserved {
        /// Byte offset of the first non-zero reserved byte.
        offset: usize,
    },
    /// Version 2: a piece record is inconsistent (vertex count outside `1..=nθ`, monomial
    /// count not `C(d + n_P − 1, d)`, no region or no law, tree counts without a tree, or a
    /// non-zero reserved word).
    BadPiece {
        /// Piece index.
        piece: usize,
        /// Record field.
        field: &'static str,
    },
    /// Version 2: a piece vertex is not on the unit simplex (a coordinate below −1e-12 or a
    /// sum more than 1e-9 from 1).
    BadVertex {
        /// Piece index.
        piece: usize,
        /// Vertex index within the piece.
        vertex: usize,
    },
    /// Version 2: the stored L_P is not a left inverse of V_P (`L_P V_P = I` off by more than
    /// 1e-9 in some entry).
    NotLeftInverse {
        /// Piece index.
        piece: usize,
    },
    /// Version 2: a negative value in the approximation section.
    BadApproximation {
        /// Piece index.
        piece: usize,
    },
    /// Version 2: the signature section has an unknown algorithm or a non-zero reserved word.
    BadSignature,
    /// Version 3: the header's stage count is 0 or above `format::MAX_STAGES` with
    /// `format::FLAG_STAGE_BOUNDS`, or not 0 without it.
    BadStageCount {
        /// Stage count in the header.
        found: u32,
    },
    /// Version 3: a negative stage bound.
    BadStageBound {
        /// Piece index.
        piece: usize,
        /// Stage j (1 ..= S).
        stage: usize,
    },
    /// Version 3: the stored total of the stage bounds is not `Σ_j max_P e_{j,P}` (within
    /// `S · f64::EPSILON` of it, relative).
    BadStageTotal {
        /// Total in the table.
        stored: f64,
        /// The sum of the stored bounds.
        sum: f64,
    },
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TableError::TooShort { len } => write!(f, "table too short ({len} bytes)"),
            TableError::BadMagic => write!(f, "not an LPV-MPC table (bad magic)"),
            TableError::BigEndian => write!(
                f,
                "table is big-endian; only little-endian tables are supported"
            ),
            TableError::BadByteOrderMark { found } => {
                write!(f, "unknown byte-order mark {found:#010x}")
            }
            TableError::UnsupportedVersion { found } => write!(
                f,
                "unsupported table format version {found} (this runtime reads versions {} to {})",
                crate::format::FORMAT_VERSION,
                crate::format::FORMAT_VERSION_3
            ),
            TableError::BadHeaderLength { found } => write!(f, "bad header length {found}"),
            TableError::LengthMismatch { declared, actual } => write!(
                f,
                "table declares {declared} bytes but {actual} bytes were given (truncated?)"
            ),
            TableError::TrailingBytes { expected } => {
                write!(f, "bytes after the last section (expected total {expected})")
            }
            TableError::ChecksumMismatch { stored, computed } => write!(
                f,
                "checksum mismatch: stored {stored:#010x}, computed {computed:#010x} (corrupted table)"
            ),
            TableError::BadSectionCount { found } => write!(f, "bad section count {found}"),
            TableError::BadDimension { field, value } => {
                write!(f, "bad dimension {field} = {value}")
            }
            TableError::TooLarge { field, value, max } => write!(
                f,
                "{field} = {value} exceeds this runtime's maximum {max}"
            ),
            TableError::Overflow => write!(f, "size computation overflows"),
            TableError::BadFlags { found } => write!(f, "unknown header flags {found:#x}"),
            TableError::BadTolerance => write!(f, "region tolerance negative or not finite"),
            TableError::BadSection { section } => {
                write!(f, "section '{section}' has a wrong offset or length")
            }
            TableError::NonZeroPadding { offset } => {
                write!(f, "non-zero padding byte at offset {offset}")
            }
            TableError::NonFinite { section, index } => {
                write!(f, "non-finite number in section '{section}' at index {index}")
            }
            TableError::BadMonomial { index } => {
                write!(f, "monomial {index} does not have the table degree")
            }
            TableError::DuplicateMonomial { index } => write!(f, "monomial {index} is repeated"),
            TableError::BadRowOffsets { region } => {
                write!(f, "bad row offsets at region {region}")
            }
            TableError::BadLawIndex { region } => {
                write!(f, "region {region} refers to a law out of range")
            }
            TableError::BadTreeNode { node } => write!(f, "malformed tree node {node}"),
            TableError::BadTreeLeaf { node } => write!(f, "malformed tree leaf {node}"),
            TableError::BadTreeDepth { depth } => write!(f, "bad tree depth {depth}"),
            TableError::BadSchedulingTolerance => write!(
                f,
                "scheduling tolerance not finite or outside [{:e}, {:e}]",
                crate::format::MIN_SCHEDULING_TOLERANCE,
                crate::format::MAX_SCHEDULING_TOLERANCE
            ),
            TableError::NonZeroReserved { offset } => {
                write!(f, "non-zero reserved header byte at offset {offset}")
            }
            TableError::BadPiece { piece, field } => {
                write!(f, "piece {piece}: bad record field {field}")
            }
            TableError::BadVertex { piece, vertex } => {
                write!(f, "piece {piece}: vertex {vertex} is not on the unit simplex")
            }
            TableError::NotLeftInverse { piece } => {
                write!(f, "piece {piece}: stored L is not a left inverse of the vertex matrix")
            }
            TableError::BadApproximation { piece } => {
                write!(f, "piece {piece}: negative approximation tolerance or bound")
            }
            TableError::BadSignature => {
                write!(f, "signature section: unknown algorithm or non-zero reserved word")
            }
            TableError::BadStageCount { found } => write!(
                f,
                "stage count {found}: 1 ..= {} with the stage-bounds flag, 0 without it",
                crate::format::MAX_STAGES
            ),
            TableError::BadStageBound { piece, stage } => {
                write!(f, "piece {piece}: negative bound of stage {stage}")
            }
            TableError::BadStageTotal { stored, sum } => write!(
                f,
                "stage bounds: stored total {stored:e} is not the sum of the stages' largest bounds {sum:e}"
            ),
        }
    }
}

impl core::error::Error for TableError {}

/// Why an evaluation produced no control input. On every error the output buffer is unchanged.
///
/// # Examples
///
/// A control loop that keeps the previous input when the law cannot be applied, and tells
/// input errors (a bug or a sensor fault upstream) from a state outside the partition.
///
/// ```
/// use mpc_runtime::{EvalError, Table};
///
/// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
///
/// /// Writes the new input into `u`, or leaves the previous one there.
/// fn control(table: &Table<'_>, z: &[f64], theta: &[f64], u: &mut [f64]) -> &'static str {
///     match table.evaluate(z, theta, u) {
///         Ok(_) => "ok",
///         Err(EvalError::Outside { .. }) => "outside: hold input",
///         Err(EvalError::ThetaOffSimplex { .. } | EvalError::ThetaOffSchedulingSet { .. }) => {
///             "bad theta: hold input"
///         }
///         Err(EvalError::Length { .. } | EvalError::NonFiniteInput { .. }) => "bad input",
///         Err(_) => "no law",
///     }
/// }
///
/// let table = Table::parse(TABLE).unwrap();
/// let mut u = [0.25];
/// assert_eq!(control(&table, &[50.0, 0.0], &[0.3, 0.7], &mut u), "outside: hold input");
/// assert_eq!(u, [0.25]);
/// assert_eq!(control(&table, &[1.0, -2.0], &[0.7, 0.7], &mut u), "bad theta: hold input");
/// assert_eq!(control(&table, &[1.0, f64::INFINITY], &[0.3, 0.7], &mut u), "bad input");
/// assert_eq!(u, [0.25]);
/// assert_eq!(control(&table, &[1.0, -2.0], &[0.3, 0.7], &mut u), "ok");
///
/// let e = EvalError::Length { what: "theta", expected: 2, found: 3 };
/// assert_eq!(e.to_string(), "theta has length 3, expected 2");
/// ```
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EvalError {
    /// An input or output slice has the wrong length.
    Length {
        /// Which argument: `"z"`, `"theta"`, `"zhat"` or `"u"`.
        what: &'static str,
        /// Length required by the table.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// An input contains NaN or an infinity.
    NonFiniteInput {
        /// Which argument.
        what: &'static str,
    },
    /// θ is not on the unit simplex within `THETA_TOL`.
    ThetaOffSimplex {
        /// Smallest component.
        min: f64,
        /// Sum of the components.
        sum: f64,
    },
    /// An intermediate result (ẑ or u) overflowed to a non-finite value.
    NonFiniteResult {
        /// `"zhat"` or `"u"`.
        what: &'static str,
    },
    /// ẑ lies in no region (by more than the region tolerance).
    Outside {
        /// The violation of the least-violated region, `min_r max_i (H_r,i ẑ − k_r,i)`; it is
        /// greater than the region tolerance.
        max_violation: f64,
    },
    /// Internal inconsistency; cannot happen for a `Table` returned by `Table::parse`. It exists
    /// so that evaluation has no panic path.
    Corrupt,
    /// θ (on the simplex) lies in no scheduling piece of a version-2 table: for every piece
    /// P, λ = L_P θ has a component below −tol_s or `max_i |(V_P λ − θ)_i| > tol_s`.
    ThetaOffSchedulingSet {
        /// Smallest over the pieces of `max(−min_k λ_k, residual)`; greater than tol_s.
        distance: f64,
    },
    /// `Table::evaluate_f32` on a table that stores `f64` numbers (an `f32` caller would
    /// round them silently; use `Table::evaluate`).
    NotSinglePrecision,
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EvalError::Length {
                what,
                expected,
                found,
            } => write!(f, "{what} has length {found}, expected {expected}"),
            EvalError::NonFiniteInput { what } => write!(f, "{what} contains NaN or infinity"),
            EvalError::ThetaOffSimplex { min, sum } => write!(
                f,
                "theta is off the unit simplex (min component {min}, sum {sum})"
            ),
            EvalError::NonFiniteResult { what } => write!(f, "{what} overflowed"),
            EvalError::Outside { max_violation } => write!(
                f,
                "state outside every region (least violation {max_violation})"
            ),
            EvalError::Corrupt => write!(f, "internal table inconsistency"),
            EvalError::ThetaOffSchedulingSet { distance } => write!(
                f,
                "theta is in no scheduling piece of the table (distance {distance})"
            ),
            EvalError::NotSinglePrecision => write!(
                f,
                "the table stores f64 numbers: evaluate it with evaluate, not evaluate_f32"
            ),
        }
    }
}

impl core::error::Error for EvalError {}
