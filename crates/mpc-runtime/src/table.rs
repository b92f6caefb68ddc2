//! `Table::parse`: one-time validation of a table held in a byte slice, and accessors.

use crate::error::TableError;
use crate::format::{self, off, off2, sec2, Section, HEADER_LEN, SECTION_COUNT};
use crate::partition::{Counts, Partition, PIECE_SECTIONS};
use crate::real::Precision;
use crate::view::{le_u32_at, le_u64_at, le_usize_at, F64View, LawView, RegionView, U32View};

/// Largest state dimension nz this runtime accepts (ẑ lives in a stack array of this size).
pub const MAX_NZ: usize = 32;
/// Largest input dimension nu (u is accumulated in a stack array of this size).
pub const MAX_NU: usize = 32;
/// Largest number of scheduling parameters nθ (the renormalised θ lives on the stack).
pub const MAX_NTHETA: usize = 32;
/// Largest polynomial degree d in θ (bounds the cost of one monomial product θ^α).
pub const MAX_DEGREE: usize = 16;
/// Largest number of monomials (bounds the quadratic duplicate check at parse time).
pub const MAX_MONOMIALS: usize = 1024;
/// Largest tree depth (the parse-time traversal uses a stack array of this size).
pub const MAX_TREE_DEPTH: usize = 64;

/// Dimensions and counts from the table header.
///
/// For a version-2 table `regions`, `laws` and `rows` are totals over all pieces and
/// `monomials` is the largest per-piece count; the per-piece figures are on
/// [`Partition`]. For a version-1 table `pieces` is 1 and every figure is the partition's.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of scheduling parameters (vertices of Θ).
    pub ntheta: usize,
    /// Degree d of the laws (in θ for version 1, in each piece's λ for version 2).
    pub degree: usize,
    /// Number of monomials: `C(d + nθ − 1, d)` for version 1; for version 2 the largest
    /// `C(d + n_P − 1, d)` over the pieces.
    pub monomials: usize,
    /// Number of regions (version 2: over all pieces).
    pub regions: usize,
    /// Number of distinct laws (version 2: over all pieces).
    pub laws: usize,
    /// Total number of H rows (version 2: over all pieces).
    pub rows: usize,
    /// Number of scheduling pieces (1 for version 1).
    pub pieces: usize,
}

/// Size figures of the point-location tree.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TreeStats {
    /// All nodes.
    pub nodes: usize,
    /// Internal (split) nodes; equals the number of stored hyperplanes.
    pub internal_nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Region indices stored over all leaves.
    pub leaf_entries: usize,
    /// Edges on the longest root-to-leaf path.
    pub depth: usize,
    /// Bytes of the three tree sections (without padding).
    pub bytes: usize,
}

/// The approximation certificate of one piece (version 2, header flag
/// [`format::FLAG_APPROXIMATION`]): the tolerances the table was compiled to and the certified
/// bounds on the deviation of its law from the exact one.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproximationBound {
    /// Absolute tolerance requested.
    pub tolerance_abs: f64,
    /// Relative tolerance requested.
    pub tolerance_rel: f64,
    /// Certified absolute bound.
    pub bound_abs: f64,
    /// Certified relative bound.
    pub bound_rel: f64,
}

/// The rounding certificate of one piece of an `f32` table (format version 3, header flag
/// [`format::FLAG_F32`]): bounds, computed by the compiler over every region of the piece, on
/// what storing the numbers in `f32` and evaluating in `f32` ([`Table::evaluate_f32`]) can do
/// (docs/table-format.md, "Rounding certificate").
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundingBound {
    /// Largest `|u_f32 − u|∞` between the applied input and the exact law of the region at
    /// the exact ẑ.
    pub input: f64,
    /// Largest violation of the problem's input and successor constraints by the input as
    /// stored and evaluated (in the units of those constraints).
    pub violation: f64,
    /// Largest excess of the first-stage cost over what the exact table guarantees.
    pub cost_excess: f64,
    /// Largest `|ẑ_f32 − ẑ|∞`.
    pub zhat: f64,
}

/// The stage bounds of one piece of a table whose dynamic program approximated its
/// intermediate stages (format version 3, header flag [`format::FLAG_STAGE_BOUNDS`]): for
/// stage j = 1 … S (S = N − 1), `0 ≤ J̃_j − W_j ≤ e_j` on the stage's inner feasible set, where
/// J̃_j is the stored stage's certified upper envelope and W_j the value of stage j's LP built
/// on J̃_{j+1}; and the total `Σ_j max_P e_{j,P}` over the stages (the same for every piece).
/// The first stage built on J̃_1 then costs at most the total more than the one built on the
/// exact J_1 (docs/table-format.md, "Stage bounds").
///
/// Validated by [`Table::parse`]: every bound finite and ≥ 0, the total the sum within
/// round-off. A view into the table bytes.
#[derive(Clone, Copy, Debug)]
pub struct StageBounds<'a> {
    bounds: F64View<'a>,
    total: f64,
}

impl<'a> StageBounds<'a> {
    /// Number of stages S.
    pub fn stages(&self) -> usize {
        self.bounds.len()
    }

    /// e_j of stage `j` (1 ..= S), `None` otherwise.
    pub fn bound(&self, j: usize) -> Option<f64> {
        self.bounds.get(j.checked_sub(1)?)
    }

    /// e_1 … e_S in stage order.
    pub fn iter(&self) -> impl Iterator<Item = f64> + 'a {
        self.bounds.iter()
    }

    /// `Σ_j max_P e_{j,P}`: what the first stage built on J̃_1 may cost beyond the one built
    /// on the exact J_1, for every piece.
    pub fn total(&self) -> f64 {
        self.total
    }
}

/// The signature section of a version-2 table (header flag [`format::FLAG_SIGNATURE`]).
///
/// [`Table::parse`] checks only its layout (algorithm [`format::SIGNATURE_ED25519`], reserved
/// word zero); with the cargo feature `signature`, `Table::verify_signature` checks the
/// Ed25519 signature over `signed_bytes` against a public key (the key id is that key).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignatureView<'a> {
    /// Algorithm word (1 = Ed25519).
    pub algorithm: u32,
    /// Key identifier.
    pub key_id: &'a [u8; 32],
    /// Signature bytes.
    pub signature: &'a [u8; 64],
    /// The signed message: table bytes from 12 (after the checksum field) up to the start of
    /// the signature section, so the header, flags and directory are signed.
    pub signed_bytes: &'a [u8],
}

/// A validated table borrowed from a byte slice. Created only by [`Table::parse`].
#[derive(Clone, Copy, Debug)]
pub struct Table<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) version: u32,
    pub(crate) dims: Dims,
    pub(crate) tolerance: f64,
    pub(crate) scheduling_tolerance: f64,
    /// The scheduling tolerance rounded to `f32` at parse time (for `f32` evaluation).
    pub(crate) scheduling_tolerance_f32: f32,
    pub(crate) has_values: bool,
    pub(crate) precision: Precision,
    pub(crate) a_vertices: &'a [u8],
    pub(crate) f_vertices: &'a [u8],
    /// Version 2: `u32[P][10]` piece records; empty for version 1.
    pub(crate) records: &'a [u8],
    /// Version 2: piece geometry; empty for version 1.
    pub(crate) geometry: &'a [u8],
    /// The certificate section (approximation words, then for version 3 rounding words).
    pub(crate) approximation: &'a [u8],
    pub(crate) has_approximation: bool,
    /// The stage bounds (`f64[P][S]`, then the total) after the certificate words; empty
    /// without [`format::FLAG_STAGE_BOUNDS`].
    pub(crate) stage_bounds: &'a [u8],
    /// S (0 without stage bounds).
    pub(crate) stages: usize,
    pub(crate) signature: &'a [u8],
    pub(crate) signature_offset: usize,
    /// Piece 0 (the only one of a version-1 table).
    pub(crate) first: Partition<'a>,
    /// One piece whose vertices are e_0 … e_{nθ−1} in order (L = V = I): λ is the
    /// renormalised θ, as in version 1, without computing L θ.
    pub(crate) whole_simplex: bool,
}

pub(crate) fn overflow<T>(v: Option<T>) -> Result<T, TableError> {
    v.ok_or(TableError::Overflow)
}

pub(crate) fn product(factors: &[usize]) -> Result<usize, TableError> {
    let mut p: usize = 1;
    for &f in factors {
        p = overflow(p.checked_mul(f))?;
    }
    Ok(p)
}

/// `C(n, k)` with checked `usize` arithmetic (native division on 32-bit targets); every
/// intermediate `r * (n − k + i) / i` is exact. `None` on overflow.
pub(crate) fn binomial(n: usize, k: usize) -> Option<usize> {
    let mut r: usize = 1;
    let mut i: usize = 1;
    while i <= k {
        r = r
            .checked_mul(n.checked_sub(k)?.checked_add(i)?)?
            .checked_div(i)?;
        i = i.checked_add(1)?;
    }
    Some(r)
}

/// Header reader: the fixed header is known to be present when it is used.
struct Header<'a>(&'a [u8]);

impl Header<'_> {
    fn u32(&self, at: usize) -> Result<u32, TableError> {
        le_u32_at(self.0, at).ok_or(TableError::TooShort { len: self.0.len() })
    }

    fn u64(&self, at: usize) -> Result<u64, TableError> {
        le_u64_at(self.0, at).ok_or(TableError::TooShort { len: self.0.len() })
    }

    /// A `u32` count in `min..=max`.
    fn count(
        &self,
        at: usize,
        field: &'static str,
        min: usize,
        max: usize,
    ) -> Result<usize, TableError> {
        let raw = self.u32(at)?;
        let v = usize::try_from(raw).map_err(|_| TableError::TooLarge {
            field,
            value: u64::from(raw),
            max: max as u64,
        })?;
        if v < min {
            return Err(TableError::BadDimension {
                field,
                value: u64::from(raw),
            });
        }
        if v > max {
            return Err(TableError::TooLarge {
                field,
                value: u64::from(raw),
                max: max as u64,
            });
        }
        Ok(v)
    }
}

impl<'a> Table<'a> {
    /// Validates `bytes` once and returns a view that evaluates without further checks.
    ///
    /// Reads format versions 1 and 2. Checked, in this order: magic, length of the fixed
    /// header, byte-order mark, version; then for version 1: header length, declared total
    /// length, CRC-32, section count, every dimension against the runtime maxima, the
    /// directory (canonical offsets, exact lengths, 8-byte alignment, zero padding, no
    /// trailing bytes), monomials (degree, count, distinct), finiteness of every float, row
    /// offsets (start 0, monotone, end = row count), law indices, and the tree (preorder
    /// layout, children after parents, plane and leaf ranges, depth). For version 2: declared
    /// length, CRC-32, piece count, header length, section count, dimensions, tolerances,
    /// flags, reserved bytes, the global sections of the directory, every piece record, the
    /// rest of the directory, finiteness of the global sections, each piece's geometry
    /// (vertices on the simplex, `L_P V_P = I`) and partition (as version 1), then the
    /// approximation section (with its stage bounds in version 3) and the signature section
    /// (see `docs/table-format.md`).
    /// All work is bounded by the runtime maxima and the table length; any failure is an
    /// `Err`; no input panics.
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::{Table, TableError};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    ///
    /// let table = Table::parse(TABLE).expect("the stored table is valid");
    /// assert_eq!(table.format_version(), 3);
    /// assert_eq!(table.as_bytes().len(), TABLE.len()); // a view, not a copy
    ///
    /// // Something that is not a table at all.
    /// assert_eq!(Table::parse(b"not a table").err(), Some(TableError::BadMagic));
    /// assert_eq!(Table::parse(&[]).err(), Some(TableError::TooShort { len: 0 }));
    ///
    /// // A truncated copy (e.g. an interrupted flash write).
    /// let cut = &TABLE[..TABLE.len() - 8];
    /// assert_eq!(
    ///     Table::parse(cut).err(),
    ///     Some(TableError::LengthMismatch { declared: TABLE.len() as u64, actual: cut.len() })
    /// );
    ///
    /// // One flipped bit anywhere after the checksum field is caught by the CRC-32.
    /// let mut damaged = TABLE.to_vec();
    /// let last = damaged.len() - 1;
    /// damaged[last] ^= 0x01;
    /// assert!(matches!(Table::parse(&damaged), Err(TableError::ChecksumMismatch { .. })));
    /// ```
    pub fn parse(bytes: &'a [u8]) -> Result<Table<'a>, TableError> {
        let len = bytes.len();
        let magic = bytes
            .first_chunk::<8>()
            .ok_or(TableError::TooShort { len })?;
        if *magic != format::MAGIC {
            return Err(TableError::BadMagic);
        }
        if len < format::HEADER_V2_FIXED_LEN {
            return Err(TableError::TooShort { len });
        }
        let h = Header(bytes);
        let bom = h.u32(off::BYTE_ORDER)?;
        if bom == format::BYTE_ORDER_MARK.swap_bytes() {
            return Err(TableError::BigEndian);
        }
        if bom != format::BYTE_ORDER_MARK {
            return Err(TableError::BadByteOrderMark { found: bom });
        }
        match h.u32(off::VERSION)? {
            format::FORMAT_VERSION => parse_v1(bytes),
            v @ (format::FORMAT_VERSION_2 | format::FORMAT_VERSION_3) => parse_v2(bytes, v),
            found => Err(TableError::UnsupportedVersion { found }),
        }
    }

    /// Dimensions and counts (see [`Dims`] for what they mean for a version-2 table).
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Format version of the table (1, 2 or 3).
    pub fn format_version(&self) -> u32 {
        self.version
    }

    /// Number of scheduling pieces (1 for a version-1 table).
    pub fn piece_count(&self) -> usize {
        self.dims.pieces
    }

    /// Piece `p` (table order), `None` when out of range. Piece 0 is kept in the `Table`;
    /// finding the geometry of a later piece walks the piece records before it (O(p)).
    pub fn partition(&self, p: usize) -> Option<Partition<'a>> {
        if p == 0 {
            return Some(self.first);
        }
        if p >= self.dims.pieces {
            return None;
        }
        let mut geometry_offset: usize = 0;
        for q in 0..p {
            geometry_offset = geometry_offset.checked_add(self.geometry_bytes(q)?)?;
        }
        self.build_partition(p, geometry_offset)
    }

    /// Bytes of piece `q`'s geometry rows, from its record.
    pub(crate) fn geometry_bytes(&self, q: usize) -> Option<usize> {
        let n = le_usize_at(self.records, q.checked_mul(format::PIECE_RECORD_LEN)?)?;
        n.checked_mul(self.dims.ntheta)?
            .checked_mul(2)?
            .checked_mul(self.precision.bytes())
    }

    /// Piece `p` of a version-2 table, its geometry at `geometry_offset` in the geometry
    /// section; reads its record and its eleven directory entries (validated by `parse`).
    pub(crate) fn build_partition(
        &self,
        p: usize,
        geometry_offset: usize,
    ) -> Option<Partition<'a>> {
        let rec_start = p.checked_mul(format::PIECE_RECORD_LEN)?;
        let rec = self.records.get(rec_start..)?;
        let counts = Counts::from_record(rec, p, self.dims.ntheta, self.dims.degree).ok()?;
        let geom_len = counts
            .vertices
            .checked_mul(self.dims.ntheta)?
            .checked_mul(2)?
            .checked_mul(self.precision.bytes())?;
        let geometry = self
            .geometry
            .get(geometry_offset..geometry_offset.checked_add(geom_len)?)?;
        let mut sections: [&'a [u8]; PIECE_SECTIONS] = [&[]; PIECE_SECTIONS];
        for (s, slot) in sections.iter_mut().enumerate() {
            *slot = dir_entry(self.bytes, sec2::piece_section(p, s)?)?.1;
        }
        Some(Partition {
            index: p,
            nz: self.dims.nz,
            nu: self.dims.nu,
            ntheta: self.dims.ntheta,
            counts,
            tolerance: self.tolerance,
            tolerance_f32: self.first.tolerance_f32,
            has_values: self.has_values,
            precision: self.precision,
            geometry: Some(geometry),
            sections,
        })
    }

    /// Number of regions of the first piece (the only one of a version-1 table; use
    /// [`Table::partition`] for the others and [`Dims::regions`] for the total).
    pub fn region_count(&self) -> usize {
        self.first.region_count()
    }

    /// Number of distinct laws of the first piece (the only one of a version-1 table; use
    /// [`Table::partition`] for the others).
    pub fn law_count(&self) -> usize {
        self.first.law_count()
    }

    /// Region membership tolerance: ẑ is in region r iff `H_r,i ẑ − k_r,i <= tol` for all rows.
    pub fn region_tolerance(&self) -> f64 {
        self.tolerance
    }

    /// How the table stores its numbers: `f64`, or `f32` (format version 3 with
    /// [`format::FLAG_F32`]; evaluate it with [`Table::evaluate_f32`]).
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Scheduling tolerance tol_s of the piece rule (see [`Table::locate_piece`]): the
    /// header's for version 2, [`THETA_TOL`](crate::THETA_TOL) for version 1.
    pub fn scheduling_tolerance(&self) -> f64 {
        self.scheduling_tolerance
    }

    /// Hash of the problem specification the table was compiled from.
    pub fn spec_hash(&self) -> [u8; 32] {
        let mut out = [0u8; 32];
        if let Some(src) = self
            .bytes
            .get(off::SPEC_HASH..)
            .and_then(|b| b.first_chunk::<32>())
        {
            out = *src;
        }
        out
    }

    /// The whole table.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// Number of entries of the section directory: [`SECTION_COUNT`] for version 1,
    /// `4 + 11·P + 2` ([`sec2::section_count`]) for versions 2 and 3.
    fn directory_len(&self) -> Option<usize> {
        if self.version == format::FORMAT_VERSION {
            Some(SECTION_COUNT)
        } else {
            sec2::section_count(self.dims.pieces)
        }
    }

    /// Directory entry `index` (any format version): the section's offset in the file and
    /// its bytes (empty for an empty section). `None` when `index` is past the directory
    /// ([`Section`] for version 1, [`sec2`] for versions 2 and 3 name the indices).
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::format::sec2;
    /// use mpc_runtime::Table;
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).unwrap();
    /// // Section 3 of piece 0 is its k (one number per H row).
    /// let index = sec2::piece_section(0, 3).unwrap();
    /// assert_eq!(sec2::name(index, 1), "k");
    /// let (offset, k) = table.directory_entry(index).unwrap();
    /// assert_eq!(k.len(), 8 * table.dims().rows);
    /// assert_eq!(&TABLE[offset..offset + k.len()], k);
    /// assert!(table.directory_entry(sec2::section_count(1).unwrap()).is_none());
    /// ```
    pub fn directory_entry(&self, index: usize) -> Option<(usize, &'a [u8])> {
        if index >= self.directory_len()? {
            return None;
        }
        dir_entry(self.bytes, index)
    }

    /// `true` when every region (of every piece) carries its value `a'ẑ + b`.
    pub fn has_values(&self) -> bool {
        self.has_values
    }

    /// Exponent vector of monomial `m` of the first piece (the only one of a version-1
    /// table, where it has nθ entries; use [`Table::partition`] for the others).
    pub fn monomial(&self, m: usize) -> Option<U32View<'a>> {
        self.first.monomial(m)
    }

    /// Vertex matrix A_j (nz × nz, row-major).
    pub fn a_vertex(&self, j: usize) -> Option<F64View<'a>> {
        let per = self.dims.nz.checked_mul(self.dims.nz)?;
        F64View::new(self.a_vertices, self.precision).slice(j.checked_mul(per)?, per)
    }

    /// Vertex offset f_j (nz).
    pub fn f_vertex(&self, j: usize) -> Option<F64View<'a>> {
        F64View::new(self.f_vertices, self.precision)
            .slice(j.checked_mul(self.dims.nz)?, self.dims.nz)
    }

    /// Region `r` of the first piece (the only one of a version-1 table; use
    /// [`Table::partition`] for the others), `None` when out of range.
    pub fn region(&self, r: usize) -> Option<RegionView<'a>> {
        self.first.region(r)
    }

    /// Law `l` of the first piece (the only one of a version-1 table; use
    /// [`Table::partition`] for the others), `None` when out of range.
    pub fn law(&self, l: usize) -> Option<LawView<'a>> {
        self.first.law(l)
    }

    /// Tree size figures of the first piece (the only one of a version-1 table; use
    /// [`Table::partition`] for the others), `None` when it has no tree.
    pub fn tree_stats(&self) -> Option<TreeStats> {
        self.first.tree_stats()
    }

    /// The approximation certificate of piece `p`, `None` when the table has none (always for
    /// version 1) or `p` is out of range.
    pub fn approximation(&self, p: usize) -> Option<ApproximationBound> {
        if !self.has_approximation {
            return None;
        }
        let v = self.certificate_words(p)?;
        Some(ApproximationBound {
            tolerance_abs: v.get(0)?,
            tolerance_rel: v.get(1)?,
            bound_abs: v.get(2)?,
            bound_rel: v.get(3)?,
        })
    }

    /// The rounding certificate of piece `p`, `None` unless the table is `f32` (or `p` is out
    /// of range).
    pub fn rounding(&self, p: usize) -> Option<RoundingBound> {
        if self.precision != Precision::F32 {
            return None;
        }
        let v = self.certificate_words(p)?;
        let at = format::APPROXIMATION_WORDS;
        Some(RoundingBound {
            input: v.get(at)?,
            violation: v.get(at.checked_add(1)?)?,
            cost_excess: v.get(at.checked_add(2)?)?,
            zhat: v.get(at.checked_add(3)?)?,
        })
    }

    /// Number of stages S of the stage bounds (0 when the table has none).
    pub fn stage_count(&self) -> usize {
        self.stages
    }

    /// The stage bounds of piece `p`, `None` when the table has none (header flag
    /// [`format::FLAG_STAGE_BOUNDS`] not set; always for versions 1 and 2) or `p` is out of
    /// range.
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::Table;
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// // An exact table (and any table of two states) has no stage bounds.
    /// let table = Table::parse(TABLE).unwrap();
    /// assert_eq!(table.stage_count(), 0);
    /// assert!(table.stage_bounds(0).is_none());
    /// ```
    pub fn stage_bounds(&self, p: usize) -> Option<StageBounds<'a>> {
        if self.stages == 0 || p >= self.dims.pieces {
            return None;
        }
        let all = F64View::new(self.stage_bounds, Precision::F64);
        let per_table = self.dims.pieces.checked_mul(self.stages)?;
        Some(StageBounds {
            bounds: all.slice(p.checked_mul(self.stages)?, self.stages)?,
            total: all.get(per_table)?,
        })
    }

    /// The certificate words of piece `p` (4 per piece in version 2, 8 in version 3).
    fn certificate_words(&self, p: usize) -> Option<F64View<'a>> {
        let per = certificate_words(self.version);
        F64View::new(self.approximation, Precision::F64).slice(p.checked_mul(per)?, per)
    }

    /// The signature section, `None` when the table has none (always for version 1).
    pub fn signature(&self) -> Option<SignatureView<'a>> {
        let s = self.signature;
        let algorithm = le_u32_at(s, 0)?;
        let key_id = s
            .get(format::SIGNATURE_KEY_ID_OFFSET..)?
            .first_chunk::<32>()?;
        let signature = s
            .get(format::SIGNATURE_BYTES_OFFSET..)?
            .first_chunk::<64>()?;
        let signed_bytes = self
            .bytes
            .get(format::CHECKSUM_START..self.signature_offset)?;
        Some(SignatureView {
            algorithm,
            key_id,
            signature,
            signed_bytes,
        })
    }
}

/// Offset and bytes of directory entry `index` (offset and length as stored; validated by
/// `parse`; the directory starts at the same offset in every version).
fn dir_entry(bytes: &[u8], index: usize) -> Option<(usize, &[u8])> {
    let entry = off2::DIRECTORY.checked_add(index.checked_mul(format::DIR_ENTRY_LEN)?)?;
    let o = usize::try_from(le_u64_at(bytes, entry)?).ok()?;
    let l = usize::try_from(le_u64_at(bytes, entry.checked_add(8)?)?).ok()?;
    Some((o, bytes.get(o..o.checked_add(l)?)?))
}

/// Sequential reader of the canonical directory: each section at the next multiple of 8 after
/// the previous one, with exactly the expected length, zero padding, nothing after the last.
struct Directory<'a> {
    bytes: &'a [u8],
    cursor: usize,
}

impl<'a> Directory<'a> {
    fn next(
        &mut self,
        index: usize,
        want: usize,
        name: &'static str,
    ) -> Result<&'a [u8], TableError> {
        let bad = TableError::BadSection { section: name };
        let entry = overflow(
            off::DIRECTORY.checked_add(overflow(index.checked_mul(format::DIR_ENTRY_LEN))?),
        )?;
        let offset = le_u64_at(self.bytes, entry).ok_or(bad)?;
        let length = le_u64_at(self.bytes, overflow(entry.checked_add(8))?).ok_or(bad)?;
        if usize::try_from(offset).ok() != Some(self.cursor)
            || usize::try_from(length).ok() != Some(want)
        {
            return Err(bad);
        }
        let end = overflow(self.cursor.checked_add(want))?;
        let section = self.bytes.get(self.cursor..end).ok_or(bad)?;
        let padded = overflow(format::align_up(end))?;
        let padding = self.bytes.get(end..padded).ok_or(bad)?;
        if let Some(p) = padding.iter().position(|&b| b != 0) {
            return Err(TableError::NonZeroPadding {
                offset: end.saturating_add(p),
            });
        }
        self.cursor = padded;
        Ok(section)
    }

    fn finish(self) -> Result<(), TableError> {
        if self.cursor != self.bytes.len() {
            return Err(TableError::TrailingBytes {
                expected: self.cursor,
            });
        }
        Ok(())
    }
}

fn read_f64(bytes: &[u8], at: usize) -> Result<f64, TableError> {
    bytes
        .get(at..)
        .and_then(|b| b.first_chunk::<8>())
        .map(|c| f64::from_le_bytes(*c))
        .ok_or(TableError::TooShort { len: bytes.len() })
}

/// Declared length and CRC-32 (common to both versions).
fn check_length_and_checksum(h: &Header<'_>, file_len_at: usize) -> Result<(), TableError> {
    let len = h.0.len();
    let declared = h.u64(file_len_at)?;
    if usize::try_from(declared).ok() != Some(len) {
        return Err(TableError::LengthMismatch {
            declared,
            actual: len,
        });
    }
    let stored = h.u32(off::CHECKSUM)?;
    let computed = format::crc32(h.0.get(format::CHECKSUM_START..).unwrap_or(&[]));
    if stored != computed {
        return Err(TableError::ChecksumMismatch { stored, computed });
    }
    Ok(())
}

/// Certificate words per piece of a version-2 or version-3 table.
fn certificate_words(version: u32) -> usize {
    if version == format::FORMAT_VERSION_3 {
        format::CERTIFICATE_WORDS_V3
    } else {
        format::APPROXIMATION_WORDS
    }
}

/// Finiteness of the global vertex sections.
fn check_vertices_finite(a: &[u8], f: &[u8], precision: Precision) -> Result<(), TableError> {
    for (s, name) in [(a, "A vertices"), (f, "f vertices")] {
        if let Some(index) = F64View::new(s, precision)
            .iter()
            .position(|v| !v.is_finite())
        {
            return Err(TableError::NonFinite {
                section: name,
                index,
            });
        }
    }
    Ok(())
}

fn parse_v1(bytes: &[u8]) -> Result<Table<'_>, TableError> {
    let len = bytes.len();
    if len < HEADER_LEN {
        return Err(TableError::TooShort { len });
    }
    let h = Header(bytes);
    let header_len = h.u32(off::HEADER_LEN)?;
    if usize::try_from(header_len).ok() != Some(HEADER_LEN) {
        return Err(TableError::BadHeaderLength { found: header_len });
    }
    check_length_and_checksum(&h, off::FILE_LEN)?;
    let section_count = h.u32(off::SECTION_COUNT)?;
    if usize::try_from(section_count).ok() != Some(SECTION_COUNT) {
        return Err(TableError::BadSectionCount {
            found: section_count,
        });
    }

    let (dims, counts) = read_dims(&h)?;
    let tolerance = read_f64(bytes, off::TOLERANCE)?;
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(TableError::BadTolerance);
    }
    let flags = h.u32(off::FLAGS)?;
    if flags & !format::FLAG_VALUES != 0 {
        return Err(TableError::BadFlags { found: flags });
    }
    let has_values = flags & format::FLAG_VALUES != 0;

    let any = u32::MAX as usize;
    let tree_nodes = h.count(off::TREE_NODES, "tree_nodes", 0, any)?;
    let tree_planes = h.count(off::TREE_PLANES, "tree_planes", 0, any)?;
    let tree_leaf_entries = h.count(off::TREE_LEAF_ENTRIES, "tree_leaf_entries", 0, any)?;
    let tree_depth = h.count(off::TREE_DEPTH, "tree_depth", 0, MAX_TREE_DEPTH)?;
    if tree_nodes == 0 && (tree_planes != 0 || tree_leaf_entries != 0 || tree_depth != 0) {
        return Err(TableError::BadDimension {
            field: "tree_nodes",
            value: 0,
        });
    }
    let counts = Counts {
        tree_nodes,
        tree_planes,
        tree_leaf_entries,
        tree_depth,
        ..counts
    };

    let expected = expected_lengths(&dims, &counts, has_values)?;
    #[allow(clippy::cast_possible_truncation)] // rounding to f32 is the point
    let tolerance_f32 = tolerance as f32;
    let mut dir = Directory {
        bytes,
        cursor: HEADER_LEN,
    };
    let mut sections: [&[u8]; SECTION_COUNT] = [&[]; SECTION_COUNT];
    for ((slot, &want), s) in sections.iter_mut().zip(&expected).zip(Section::ALL) {
        *slot = dir.next(s as usize, want, s.name())?;
    }
    dir.finish()?;
    let sec = |s: Section| sections.get(s as usize).copied().unwrap_or(&[]);

    let first = Partition {
        index: 0,
        nz: dims.nz,
        nu: dims.nu,
        ntheta: dims.ntheta,
        counts,
        tolerance,
        tolerance_f32,
        has_values,
        precision: Precision::F64,
        geometry: None,
        sections: [
            sec(Section::Monomials),
            sec(Section::RowOffsets),
            sec(Section::H),
            sec(Section::K),
            sec(Section::RegionLaw),
            sec(Section::LawF),
            sec(Section::LawG),
            sec(Section::Values),
            sec(Section::TreeNodes),
            sec(Section::TreePlanes),
            sec(Section::TreeLeaves),
        ],
    };
    let table = Table {
        bytes,
        version: format::FORMAT_VERSION,
        dims,
        tolerance,
        scheduling_tolerance: crate::eval::THETA_TOL,
        scheduling_tolerance_f32: <f32 as crate::real::Real>::THETA_TOL,
        has_values,
        precision: Precision::F64,
        a_vertices: sec(Section::AVertices),
        f_vertices: sec(Section::FVertices),
        records: &[],
        geometry: &[],
        approximation: &[],
        has_approximation: false,
        stage_bounds: &[],
        stages: 0,
        signature: &[],
        signature_offset: len,
        first,
        whole_simplex: true,
    };
    first.check_monomials(dims.degree)?;
    check_vertices_finite(table.a_vertices, table.f_vertices, Precision::F64)?;
    first.check_finite()?;
    first.check_regions()?;
    crate::tree::check_tree(&first)?;
    Ok(table)
}

/// Versions 2 and 3 (`version`): one layout; version 3 adds the precision flag and the
/// rounding words of the certificate section.
fn parse_v2(bytes: &[u8], version: u32) -> Result<Table<'_>, TableError> {
    let len = bytes.len();
    let h = Header(bytes);
    check_length_and_checksum(&h, off2::FILE_LEN)?;
    let pieces = h.count(off2::PIECES, "pieces", 1, format::MAX_PIECES)?;
    let header_len = overflow(sec2::header_len(pieces))?;
    let found = h.u32(off2::HEADER_LEN)?;
    if usize::try_from(found).ok() != Some(header_len) {
        return Err(TableError::BadHeaderLength { found });
    }
    if len < header_len {
        return Err(TableError::TooShort { len });
    }
    let section_count = overflow(sec2::section_count(pieces))?;
    let found = h.u32(off2::SECTION_COUNT)?;
    if usize::try_from(found).ok() != Some(section_count) {
        return Err(TableError::BadSectionCount { found });
    }
    let nz = h.count(off2::NZ, "nz", 1, MAX_NZ)?;
    let nu = h.count(off2::NU, "nu", 1, MAX_NU)?;
    let ntheta = h.count(off2::NTHETA, "ntheta", 1, MAX_NTHETA)?;
    let degree = h.count(off2::DEGREE, "degree", 0, MAX_DEGREE)?;
    let tolerance = read_f64(bytes, off2::REGION_TOLERANCE)?;
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(TableError::BadTolerance);
    }
    let flags = h.u32(off2::FLAGS)?;
    let defined = if version == format::FORMAT_VERSION_3 {
        format::FLAGS_V3
    } else {
        format::FLAGS_V2
    };
    if flags & !defined != 0 {
        return Err(TableError::BadFlags { found: flags });
    }
    let has_values = flags & format::FLAG_VALUES != 0;
    let has_approximation = flags & format::FLAG_APPROXIMATION != 0;
    let has_stage_bounds = flags & format::FLAG_STAGE_BOUNDS != 0;
    let precision = if flags & format::FLAG_F32 != 0 {
        Precision::F32
    } else {
        Precision::F64
    };
    let w = precision.bytes();
    let scheduling_tolerance = read_f64(bytes, off2::SCHEDULING_TOLERANCE)?;
    let min_scheduling_tolerance = match precision {
        Precision::F64 => format::MIN_SCHEDULING_TOLERANCE,
        Precision::F32 => format::MIN_SCHEDULING_TOLERANCE_F32,
    };
    if !(scheduling_tolerance.is_finite()
        && (min_scheduling_tolerance..=format::MAX_SCHEDULING_TOLERANCE)
            .contains(&scheduling_tolerance))
    {
        return Err(TableError::BadSchedulingTolerance);
    }
    let stage_word = h.u32(off2::STAGES)?;
    let stages = usize::try_from(stage_word).unwrap_or(usize::MAX);
    if has_stage_bounds != (stages != 0) || stages > format::MAX_STAGES {
        return Err(TableError::BadStageCount { found: stage_word });
    }
    let reserved_end = overflow(off2::RESERVED.checked_add(off2::RESERVED_LEN))?;
    let reserved = bytes
        .get(off2::RESERVED..reserved_end)
        .ok_or(TableError::TooShort { len })?;
    if let Some(p) = reserved.iter().position(|&b| b != 0) {
        return Err(TableError::NonZeroReserved {
            offset: off2::RESERVED.saturating_add(p),
        });
    }

    // Global sections, then the piece records they announce.
    let mut dir = Directory {
        bytes,
        cursor: header_len,
    };
    let name = |i: usize| sec2::name(i, pieces);
    let a_vertices = dir.next(
        sec2::A_VERTICES,
        product(&[ntheta, nz, nz, w])?,
        name(sec2::A_VERTICES),
    )?;
    let f_vertices = dir.next(
        sec2::F_VERTICES,
        product(&[ntheta, nz, w])?,
        name(sec2::F_VERTICES),
    )?;
    let records = dir.next(
        sec2::PIECE_RECORDS,
        product(&[pieces, format::PIECE_RECORD_LEN])?,
        name(sec2::PIECE_RECORDS),
    )?;
    let mut total_vertices: usize = 0;
    let mut dims = Dims {
        nz,
        nu,
        ntheta,
        degree,
        monomials: 0,
        regions: 0,
        laws: 0,
        rows: 0,
        pieces,
    };
    for (p, rec) in crate::view::chunks(records, format::PIECE_RECORD_LEN).enumerate() {
        let c = Counts::from_record(rec, p, ntheta, degree)?;
        total_vertices = overflow(total_vertices.checked_add(c.vertices))?;
        dims.monomials = dims.monomials.max(c.monomials);
        dims.regions = overflow(dims.regions.checked_add(c.regions))?;
        dims.laws = overflow(dims.laws.checked_add(c.laws))?;
        dims.rows = overflow(dims.rows.checked_add(c.rows))?;
    }
    let geometry = dir.next(
        sec2::PIECE_GEOMETRY,
        product(&[total_vertices, ntheta, 2, w])?,
        name(sec2::PIECE_GEOMETRY),
    )?;
    for (p, rec) in crate::view::chunks(records, format::PIECE_RECORD_LEN).enumerate() {
        let lengths =
            Counts::from_record(rec, p, ntheta, degree)?.lengths(nz, nu, has_values, w)?;
        for (s, &want) in lengths.iter().enumerate() {
            let index = overflow(sec2::piece_section(p, s))?;
            dir.next(index, want, name(index))?;
        }
    }
    let approx_index = overflow(sec2::approximation(pieces))?;
    let words = certificate_words(version);
    let certificate_len = if has_approximation || precision == Precision::F32 {
        product(&[pieces, words, 8])?
    } else {
        0
    };
    let stage_bounds_len = overflow(format::stage_bounds_len(pieces, stages))?;
    let certificate = dir.next(
        approx_index,
        overflow(certificate_len.checked_add(if has_stage_bounds {
            stage_bounds_len
        } else {
            0
        }))?,
        name(approx_index),
    )?;
    let (approximation, stage_bounds) =
        certificate
            .split_at_checked(certificate_len)
            .ok_or(TableError::BadSection {
                section: name(approx_index),
            })?;
    let signature_offset = dir.cursor;
    let sig_index = overflow(sec2::signature(pieces))?;
    let signature = dir.next(
        sig_index,
        if flags & format::FLAG_SIGNATURE != 0 {
            format::SIGNATURE_LEN
        } else {
            0
        },
        name(sig_index),
    )?;
    dir.finish()?;

    #[allow(clippy::cast_possible_truncation)] // rounding to f32 is the point
    let (tolerance_f32, scheduling_tolerance_f32) = (tolerance as f32, scheduling_tolerance as f32);
    let mut first = Partition::EMPTY;
    first.tolerance_f32 = tolerance_f32;
    let mut table = Table {
        bytes,
        version,
        dims,
        tolerance,
        scheduling_tolerance,
        scheduling_tolerance_f32,
        has_values,
        precision,
        a_vertices,
        f_vertices,
        records,
        geometry,
        approximation,
        has_approximation,
        stage_bounds,
        stages,
        signature,
        signature_offset,
        first,
        whole_simplex: false,
    };
    // Content: global floats, then piece by piece, then the tail.
    check_vertices_finite(a_vertices, f_vertices, precision)?;
    if let Some(index) = F64View::new(geometry, precision)
        .iter()
        .position(|v| !v.is_finite())
    {
        return Err(TableError::NonFinite {
            section: name(sec2::PIECE_GEOMETRY),
            index,
        });
    }
    let corrupt = TableError::BadSection {
        section: name(sec2::PIECE_RECORDS),
    };
    let mut geometry_offset: usize = 0;
    for p in 0..pieces {
        let part = table.build_partition(p, geometry_offset).ok_or(corrupt)?;
        part.check_geometry()?;
        part.check_monomials(degree)?;
        part.check_finite()?;
        part.check_regions()?;
        crate::tree::check_tree(&part)?;
        if p == 0 {
            table.first = part;
            table.whole_simplex = pieces == 1 && part.is_identity_geometry();
        }
        geometry_offset =
            overflow(geometry_offset.checked_add(table.geometry_bytes(p).ok_or(corrupt)?))?;
    }
    let approx = F64View::new(approximation, Precision::F64);
    if let Some(index) = approx.iter().position(|v| !v.is_finite()) {
        return Err(TableError::NonFinite {
            section: sec2::APPROXIMATION_NAME,
            index,
        });
    }
    if let Some(index) = approx.iter().position(|v| v < 0.0) {
        return Err(TableError::BadApproximation {
            piece: index.checked_div(words).unwrap_or(0),
        });
    }
    // Version 3: the half a flag does not announce is zero (one encoding per table).
    let unused_half = |i: usize| {
        let rounding = i.checked_rem(words).unwrap_or(0) >= format::APPROXIMATION_WORDS;
        if rounding {
            precision != Precision::F32
        } else {
            !has_approximation
        }
    };
    if let Some(index) = approx
        .iter()
        .enumerate()
        .position(|(i, v)| v != 0.0 && unused_half(i))
    {
        return Err(TableError::BadApproximation {
            piece: index.checked_div(words).unwrap_or(0),
        });
    }
    check_stage_bounds(stage_bounds, pieces, stages)?;
    if !signature.is_empty()
        && (le_u32_at(signature, 0) != Some(format::SIGNATURE_ED25519)
            || le_u32_at(signature, 4) != Some(0))
    {
        return Err(TableError::BadSignature);
    }
    Ok(table)
}

/// The stage bounds (`f64[pieces][stages]` then the total; empty without them): finite,
/// ≥ 0, and the total `Σ_j max_P e_{j,P}` within `S · ε` of it, relative.
fn check_stage_bounds(bytes: &[u8], pieces: usize, stages: usize) -> Result<(), TableError> {
    if bytes.is_empty() {
        return Ok(());
    }
    let v = F64View::new(bytes, Precision::F64);
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(TableError::NonFinite {
            section: sec2::STAGE_BOUNDS_NAME,
            index,
        });
    }
    let per_table = overflow(pieces.checked_mul(stages))?;
    if let Some(index) = v.iter().take(per_table).position(|x| x < 0.0) {
        return Err(TableError::BadStageBound {
            piece: index.checked_div(stages).unwrap_or(0),
            stage: index
                .checked_rem(stages)
                .and_then(|j| j.checked_add(1))
                .unwrap_or(0),
        });
    }
    let mut sum = 0.0f64;
    for j in 0..stages {
        let mut largest = 0.0f64;
        for p in 0..pieces {
            let at = overflow(p.checked_mul(stages).and_then(|i| i.checked_add(j)))?;
            largest = largest.max(v.get(at).ok_or(TableError::Overflow)?);
        }
        sum += largest;
    }
    let stored = v.get(per_table).ok_or(TableError::Overflow)?;
    #[allow(clippy::cast_precision_loss)] // stages <= MAX_STAGES
    let roundoff = stages as f64 * f64::EPSILON * sum;
    if (stored - sum).abs() > roundoff {
        return Err(TableError::BadStageTotal { stored, sum });
    }
    Ok(())
}

fn read_dims(h: &Header<'_>) -> Result<(Dims, Counts), TableError> {
    let nz = h.count(off::NZ, "nz", 1, MAX_NZ)?;
    let nu = h.count(off::NU, "nu", 1, MAX_NU)?;
    let ntheta = h.count(off::NTHETA, "ntheta", 1, MAX_NTHETA)?;
    let degree = h.count(off::DEGREE, "degree", 0, MAX_DEGREE)?;
    let monomials = h.count(off::MONOMIALS, "monomials", 1, MAX_MONOMIALS)?;
    // An overflowing binomial is certainly not a count within MAX_MONOMIALS.
    let full = degree
        .checked_add(ntheta.saturating_sub(1))
        .and_then(|n| binomial(n, degree));
    if full != Some(monomials) {
        return Err(TableError::BadDimension {
            field: "monomials",
            value: monomials as u64,
        });
    }
    let any = u32::MAX as usize;
    let regions = h.count(off::REGIONS, "regions", 1, any)?;
    let laws = h.count(off::LAWS, "laws", 1, any)?;
    let rows = h.count(off::ROWS, "rows", 0, any)?;
    let dims = Dims {
        nz,
        nu,
        ntheta,
        degree,
        monomials,
        regions,
        laws,
        rows,
        pieces: 1,
    };
    let counts = Counts {
        vertices: ntheta,
        monomials,
        regions,
        laws,
        rows,
        ..Counts::default()
    };
    Ok((dims, counts))
}

fn expected_lengths(
    d: &Dims,
    c: &Counts,
    has_values: bool,
) -> Result<[usize; SECTION_COUNT], TableError> {
    let p = c.lengths(d.nz, d.nu, has_values, 8)?;
    let get = |s: usize| p.get(s).copied().unwrap_or(0);
    Ok([
        get(sec2::MONOMIALS),
        product(&[d.ntheta, d.nz, d.nz, 8])?,
        product(&[d.ntheta, d.nz, 8])?,
        get(sec2::ROW_OFFSETS),
        get(sec2::H),
        get(sec2::K),
        get(sec2::REGION_LAW),
        get(sec2::LAW_F),
        get(sec2::LAW_G),
        get(sec2::VALUES),
        get(sec2::TREE_NODES),
        get(sec2::TREE_PLANES),
        get(sec2::TREE_LEAVES),
    ])
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects
)]
mod tests {
    use super::*;

    static V1: &[u8] = include_bytes!("../benches/data/besselmann_lpv.bin");
    static PIECED: &[u8] = include_bytes!("../../../tables/ur5_aux16_fast_case2.bin");

    /// The directory decoded independently: (offset, length) of entry `i`.
    fn stored(bytes: &[u8], i: usize) -> (usize, usize) {
        let at = 128 + 16 * i;
        let word = |a: usize| u64::from_le_bytes(bytes[a..a + 8].try_into().unwrap()) as usize;
        (word(at), word(at + 8))
    }

    #[test]
    fn directory_entry_is_the_stored_directory_and_ends_with_it() {
        for (bytes, count) in [(V1, SECTION_COUNT), (PIECED, 0)] {
            let t = Table::parse(bytes).unwrap();
            assert_eq!(t.format_version() == format::FORMAT_VERSION, count != 0);
            let count = if count == 0 {
                sec2::section_count(t.dims().pieces).unwrap()
            } else {
                count
            };
            for i in 0..count {
                let (offset, section) = t.directory_entry(i).unwrap();
                let (o, l) = stored(bytes, i);
                assert_eq!((offset, section.len()), (o, l), "entry {i}");
                assert_eq!(section, &bytes[o..o + l]);
            }
            for past in [count, count + 1, usize::MAX / 16, usize::MAX] {
                assert!(t.directory_entry(past).is_none(), "entry {past}");
            }
        }
    }

    #[test]
    fn directory_entry_names_the_sections_the_tables_use() {
        let t = Table::parse(V1).unwrap();
        let k = t.directory_entry(Section::K as usize).unwrap().1;
        assert_eq!(k.len(), 8 * t.dims().rows);
        assert_eq!(k, t.first.section(3));
        let t = Table::parse(PIECED).unwrap();
        for p in 0..t.dims().pieces {
            let part = t.partition(p).unwrap();
            for s in 0..PIECE_SECTIONS {
                let (_, bytes) = t
                    .directory_entry(sec2::piece_section(p, s).unwrap())
                    .unwrap();
                assert_eq!(bytes, part.section(s), "piece {p} section {s}");
            }
        }
    }
}
