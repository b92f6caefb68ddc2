//! `Table::parse`: one-time validation of a table held in a byte slice, and accessors.

use crate::error::TableError;
use crate::format::{self, off, Section, HEADER_LEN, SECTION_COUNT};
use crate::view::{le_u32_at, le_u64_at, F64View, LawView, RegionView, U32View};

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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of scheduling parameters (simplex vertices).
    pub ntheta: usize,
    /// Degree d of the law in θ.
    pub degree: usize,
    /// Number of monomials of degree d, `C(d + nθ − 1, d)`.
    pub monomials: usize,
    /// Number of regions.
    pub regions: usize,
    /// Number of distinct laws.
    pub laws: usize,
    /// Total number of H rows.
    pub rows: usize,
}

/// Size figures of the point-location tree.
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

/// A validated table borrowed from a byte slice. Created only by [`Table::parse`].
#[derive(Clone, Copy, Debug)]
pub struct Table<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) dims: Dims,
    pub(crate) tolerance: f64,
    pub(crate) sections: [&'a [u8]; SECTION_COUNT],
    pub(crate) has_values: bool,
    pub(crate) tree_nodes: usize,
    pub(crate) tree_planes: usize,
    pub(crate) tree_leaf_entries: usize,
    pub(crate) tree_depth: usize,
}

fn overflow<T>(v: Option<T>) -> Result<T, TableError> {
    v.ok_or(TableError::Overflow)
}

fn product(factors: &[usize]) -> Result<usize, TableError> {
    let mut p: usize = 1;
    for &f in factors {
        p = overflow(p.checked_mul(f))?;
    }
    Ok(p)
}

/// `C(n, k)` with checked `usize` arithmetic (native division on 32-bit targets); every
/// intermediate `r * (n − k + i) / i` is exact. `None` on overflow.
fn binomial(n: usize, k: usize) -> Option<usize> {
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
    /// Checked, in this order: magic, length of the fixed header, byte-order mark, version,
    /// header length, declared total length, CRC-32, section count, every dimension against
    /// the runtime maxima, the directory (canonical offsets, exact lengths, 8-byte alignment,
    /// zero padding, no trailing bytes), monomials (degree, count, distinct), finiteness of
    /// every float, row offsets (start 0, monotone, end = row count), law indices, and the
    /// tree (preorder layout, children after parents, plane and leaf ranges, depth).
    /// Any failure is an `Err`; no input panics.
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::{Table, TableError};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    ///
    /// let table = Table::parse(TABLE).expect("the stored table is valid");
    /// assert_eq!(table.format_version(), 1);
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
        if len < HEADER_LEN {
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
        let version = h.u32(off::VERSION)?;
        if version != format::FORMAT_VERSION {
            return Err(TableError::UnsupportedVersion { found: version });
        }
        let header_len = h.u32(off::HEADER_LEN)?;
        if usize::try_from(header_len).ok() != Some(HEADER_LEN) {
            return Err(TableError::BadHeaderLength { found: header_len });
        }
        let declared = h.u64(off::FILE_LEN)?;
        if usize::try_from(declared).ok() != Some(len) {
            return Err(TableError::LengthMismatch {
                declared,
                actual: len,
            });
        }
        let stored = h.u32(off::CHECKSUM)?;
        let computed = format::crc32(bytes.get(format::CHECKSUM_START..).unwrap_or(&[]));
        if stored != computed {
            return Err(TableError::ChecksumMismatch { stored, computed });
        }
        let section_count = h.u32(off::SECTION_COUNT)?;
        if usize::try_from(section_count).ok() != Some(SECTION_COUNT) {
            return Err(TableError::BadSectionCount {
                found: section_count,
            });
        }

        let dims = read_dims(&h)?;
        let tolerance = f64::from_le_bytes(
            *bytes
                .get(off::TOLERANCE..)
                .and_then(|b| b.first_chunk::<8>())
                .ok_or(TableError::TooShort { len })?,
        );
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(TableError::BadTolerance);
        }
        let flags = h.u32(off::FLAGS)?;
        if flags & !format::FLAG_VALUES != 0 {
            return Err(TableError::BadFlags { found: flags });
        }
        let has_values = flags & format::FLAG_VALUES != 0;

        let tree_nodes = h.count(off::TREE_NODES, "tree_nodes", 0, u32::MAX as usize)?;
        let tree_planes = h.count(off::TREE_PLANES, "tree_planes", 0, u32::MAX as usize)?;
        let tree_leaf_entries = h.count(
            off::TREE_LEAF_ENTRIES,
            "tree_leaf_entries",
            0,
            u32::MAX as usize,
        )?;
        let tree_depth = h.count(off::TREE_DEPTH, "tree_depth", 0, MAX_TREE_DEPTH)?;
        if tree_nodes == 0 && (tree_planes != 0 || tree_leaf_entries != 0 || tree_depth != 0) {
            return Err(TableError::BadDimension {
                field: "tree_nodes",
                value: 0,
            });
        }

        let expected = expected_lengths(
            &dims,
            has_values,
            tree_nodes,
            tree_planes,
            tree_leaf_entries,
        )?;
        let sections = read_directory(bytes, &expected)?;

        let table = Table {
            bytes,
            dims,
            tolerance,
            sections,
            has_values,
            tree_nodes,
            tree_planes,
            tree_leaf_entries,
            tree_depth,
        };
        table.check_monomials()?;
        table.check_finite()?;
        table.check_regions()?;
        crate::tree::check_tree(&table)?;
        Ok(table)
    }

    pub(crate) fn section(&self, s: Section) -> &'a [u8] {
        self.sections.get(s as usize).copied().unwrap_or(&[])
    }

    fn check_monomials(&self) -> Result<(), TableError> {
        let nt = self.dims.ntheta;
        let row = overflow(nt.checked_mul(4))?;
        let all = self.section(Section::Monomials);
        let degree = self.dims.degree as u64;
        for (i, mono) in crate::view::chunks(all, row).enumerate() {
            let mut sum: u64 = 0;
            for e in U32View::new(mono).iter() {
                sum = overflow(sum.checked_add(u64::from(e)))?;
            }
            if sum != degree {
                return Err(TableError::BadMonomial { index: i });
            }
            if crate::view::chunks(all, row)
                .take(i)
                .any(|earlier| earlier == mono)
            {
                return Err(TableError::DuplicateMonomial { index: i });
            }
        }
        Ok(())
    }

    fn check_finite(&self) -> Result<(), TableError> {
        const FLOAT_SECTIONS: [Section; 8] = [
            Section::AVertices,
            Section::FVertices,
            Section::H,
            Section::K,
            Section::LawF,
            Section::LawG,
            Section::Values,
            Section::TreePlanes,
        ];
        for s in FLOAT_SECTIONS {
            if let Some(index) = F64View::new(self.section(s))
                .iter()
                .position(|v| !v.is_finite())
            {
                return Err(TableError::NonFinite {
                    section: s.name(),
                    index,
                });
            }
        }
        Ok(())
    }

    fn check_regions(&self) -> Result<(), TableError> {
        let offsets = U32View::new(self.section(Section::RowOffsets));
        if offsets.get(0) != Some(0) {
            return Err(TableError::BadRowOffsets { region: 0 });
        }
        let mut prev: u32 = 0;
        for (i, o) in offsets.iter().enumerate().skip(1) {
            if o < prev {
                return Err(TableError::BadRowOffsets { region: i });
            }
            prev = o;
        }
        if usize::try_from(prev).ok() != Some(self.dims.rows) {
            return Err(TableError::BadRowOffsets {
                region: self.dims.regions,
            });
        }
        let laws = U32View::new(self.section(Section::RegionLaw));
        for (i, l) in laws.iter().enumerate() {
            if usize::try_from(l).map_or(true, |l| l >= self.dims.laws) {
                return Err(TableError::BadLawIndex { region: i });
            }
        }
        Ok(())
    }

    /// Dimensions and counts.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Format version of the table (always 1 for a table this runtime accepted).
    pub fn format_version(&self) -> u32 {
        format::FORMAT_VERSION
    }

    /// Number of regions.
    pub fn region_count(&self) -> usize {
        self.dims.regions
    }

    /// Number of distinct laws.
    pub fn law_count(&self) -> usize {
        self.dims.laws
    }

    /// Region membership tolerance: ẑ is in region r iff `H_r,i ẑ − k_r,i <= tol` for all rows.
    pub fn region_tolerance(&self) -> f64 {
        self.tolerance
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

    /// `true` when every region carries its value `a'ẑ + b`.
    pub fn has_values(&self) -> bool {
        self.has_values
    }

    /// Exponent vector of monomial `m` (nθ entries).
    pub fn monomial(&self, m: usize) -> Option<U32View<'a>> {
        U32View::new(self.section(Section::Monomials))
            .slice(m.checked_mul(self.dims.ntheta)?, self.dims.ntheta)
    }

    /// Vertex matrix A_j (nz × nz, row-major).
    pub fn a_vertex(&self, j: usize) -> Option<F64View<'a>> {
        let per = self.dims.nz.checked_mul(self.dims.nz)?;
        F64View::new(self.section(Section::AVertices)).slice(j.checked_mul(per)?, per)
    }

    /// Vertex offset f_j (nz).
    pub fn f_vertex(&self, j: usize) -> Option<F64View<'a>> {
        F64View::new(self.section(Section::FVertices))
            .slice(j.checked_mul(self.dims.nz)?, self.dims.nz)
    }

    /// Region `r` (table order), `None` when out of range.
    pub fn region(&self, r: usize) -> Option<RegionView<'a>> {
        let offsets = U32View::new(self.section(Section::RowOffsets));
        let a = usize::try_from(offsets.get(r)?).ok()?;
        let b = usize::try_from(offsets.get(r.checked_add(1)?)?).ok()?;
        let rows = b.checked_sub(a)?;
        let nz = self.dims.nz;
        let h = F64View::new(self.section(Section::H))
            .slice(a.checked_mul(nz)?, rows.checked_mul(nz)?)?;
        let k = F64View::new(self.section(Section::K)).slice(a, rows)?;
        let law = usize::try_from(U32View::new(self.section(Section::RegionLaw)).get(r)?).ok()?;
        let value = if self.has_values {
            let per = nz.checked_add(1)?;
            Some(F64View::new(self.section(Section::Values)).slice(r.checked_mul(per)?, per)?)
        } else {
            None
        };
        Some(RegionView {
            nz,
            h,
            k,
            law,
            value,
        })
    }

    /// Law `l`, `None` when out of range.
    pub fn law(&self, l: usize) -> Option<LawView<'a>> {
        let d = &self.dims;
        let per_f = product(&[d.monomials, d.nu, d.nz]).ok()?;
        let per_g = d.monomials.checked_mul(d.nu)?;
        let f = F64View::new(self.section(Section::LawF)).slice(l.checked_mul(per_f)?, per_f)?;
        let g = F64View::new(self.section(Section::LawG)).slice(l.checked_mul(per_g)?, per_g)?;
        Some(LawView {
            nz: d.nz,
            nu: d.nu,
            f,
            g,
        })
    }

    /// Tree size figures, `None` when the table has no tree.
    pub fn tree_stats(&self) -> Option<TreeStats> {
        if self.tree_nodes == 0 {
            return None;
        }
        let bytes = self
            .section(Section::TreeNodes)
            .len()
            .saturating_add(self.section(Section::TreePlanes).len())
            .saturating_add(self.section(Section::TreeLeaves).len());
        Some(TreeStats {
            nodes: self.tree_nodes,
            internal_nodes: self.tree_planes,
            leaves: self.tree_nodes.saturating_sub(self.tree_planes),
            leaf_entries: self.tree_leaf_entries,
            depth: self.tree_depth,
            bytes,
        })
    }
}

fn read_dims(h: &Header<'_>) -> Result<Dims, TableError> {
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
    Ok(Dims {
        nz,
        nu,
        ntheta,
        degree,
        monomials,
        regions,
        laws,
        rows,
    })
}

fn expected_lengths(
    d: &Dims,
    has_values: bool,
    tree_nodes: usize,
    tree_planes: usize,
    tree_leaf_entries: usize,
) -> Result<[usize; SECTION_COUNT], TableError> {
    let nz1 = overflow(d.nz.checked_add(1))?;
    Ok([
        product(&[d.monomials, d.ntheta, 4])?,
        product(&[d.ntheta, d.nz, d.nz, 8])?,
        product(&[d.ntheta, d.nz, 8])?,
        product(&[overflow(d.regions.checked_add(1))?, 4])?,
        product(&[d.rows, d.nz, 8])?,
        product(&[d.rows, 8])?,
        product(&[d.regions, 4])?,
        product(&[d.laws, d.monomials, d.nu, d.nz, 8])?,
        product(&[d.laws, d.monomials, d.nu, 8])?,
        if has_values {
            product(&[d.regions, nz1, 8])?
        } else {
            0
        },
        product(&[tree_nodes, format::NODE_LEN])?,
        product(&[tree_planes, nz1, 8])?,
        product(&[tree_leaf_entries, 4])?,
    ])
}

/// Checks the canonical layout: sections back to back in directory order, each at the next
/// multiple of 8, zero padding, nothing after the last section's padding.
fn read_directory<'a>(
    bytes: &'a [u8],
    expected: &[usize; SECTION_COUNT],
) -> Result<[&'a [u8]; SECTION_COUNT], TableError> {
    let mut sections: [&'a [u8]; SECTION_COUNT] = [&[]; SECTION_COUNT];
    let mut cursor = HEADER_LEN;
    for ((slot, &want), s) in sections.iter_mut().zip(expected).zip(Section::ALL) {
        let bad = TableError::BadSection { section: s.name() };
        let entry = overflow(
            off::DIRECTORY.checked_add(overflow((s as usize).checked_mul(format::DIR_ENTRY_LEN))?),
        )?;
        let offset = le_u64_at(bytes, entry).ok_or(bad)?;
        let length = le_u64_at(bytes, overflow(entry.checked_add(8))?).ok_or(bad)?;
        if usize::try_from(offset).ok() != Some(cursor)
            || usize::try_from(length).ok() != Some(want)
        {
            return Err(bad);
        }
        let end = overflow(cursor.checked_add(want))?;
        *slot = bytes.get(cursor..end).ok_or(bad)?;
        let padded = overflow(format::align_up(end))?;
        let padding = bytes.get(end..padded).ok_or(bad)?;
        if let Some(p) = padding.iter().position(|&b| b != 0) {
            return Err(TableError::NonZeroPadding {
                offset: end.saturating_add(p),
            });
        }
        cursor = padded;
    }
    if cursor != bytes.len() {
        return Err(TableError::TrailingBytes { expected: cursor });
    }
    Ok(sections)
}
