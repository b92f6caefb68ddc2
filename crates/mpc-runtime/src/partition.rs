//! One scheduling piece: the simplex P ⊆ Θ (its vertices and the left inverse L_P of the
//! vertex matrix V_P) and the partition of ẑ-space compiled for it (monomials in λ, regions,
//! laws, optional point-location tree).

use crate::error::TableError;
use crate::format::{self, piece_record, sec2};
use crate::real::{Precision, Real};
use crate::table::{binomial, overflow, product, MAX_MONOMIALS, MAX_NTHETA, MAX_TREE_DEPTH};
use crate::view::{chunks, le_u32_at, F64View, LawView, RegionRows, RegionView, U32View};

/// Sections of one partition (the version-2 per-piece order, [`sec2`]).
pub(crate) const PIECE_SECTIONS: usize = sec2::PIECE_COUNT;

/// Counts of one partition: from the version-1 header or a version-2 piece record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Counts {
    pub(crate) vertices: usize,
    pub(crate) monomials: usize,
    pub(crate) regions: usize,
    pub(crate) laws: usize,
    pub(crate) rows: usize,
    pub(crate) tree_nodes: usize,
    pub(crate) tree_planes: usize,
    pub(crate) tree_leaf_entries: usize,
    pub(crate) tree_depth: usize,
}

impl Counts {
    /// Reads and checks piece record `piece` (40 bytes at the start of `rec`): vertex count
    /// in `1..=ntheta`, monomial count `C(d + n_P − 1, d) <= MAX_MONOMIALS`, at least one
    /// region and one law, tree counts consistent and depth `<= MAX_TREE_DEPTH`, word 9 zero.
    pub(crate) fn from_record(
        rec: &[u8],
        piece: usize,
        ntheta: usize,
        degree: usize,
    ) -> Result<Counts, TableError> {
        let bad = |field: &'static str| TableError::BadPiece { piece, field };
        let word = |w: usize, field: &'static str| -> Result<usize, TableError> {
            let raw = le_u32_at(rec, overflow(w.checked_mul(4))?).ok_or(bad(field))?;
            usize::try_from(raw).map_err(|_| TableError::TooLarge {
                field,
                value: u64::from(raw),
                max: usize::MAX as u64,
            })
        };
        let vertices = word(piece_record::VERTICES, "vertices")?;
        if vertices == 0 || vertices > ntheta {
            return Err(bad("vertices"));
        }
        let monomials = word(piece_record::MONOMIALS, "monomials")?;
        if monomials > MAX_MONOMIALS {
            return Err(TableError::TooLarge {
                field: "monomials",
                value: monomials as u64,
                max: MAX_MONOMIALS as u64,
            });
        }
        let full = degree
            .checked_add(vertices.saturating_sub(1))
            .and_then(|n| binomial(n, degree));
        if full != Some(monomials) {
            return Err(bad("monomials"));
        }
        let regions = word(piece_record::REGIONS, "regions")?;
        if regions == 0 {
            return Err(bad("regions"));
        }
        let laws = word(piece_record::LAWS, "laws")?;
        if laws == 0 {
            return Err(bad("laws"));
        }
        let rows = word(piece_record::ROWS, "rows")?;
        let tree_nodes = word(piece_record::TREE_NODES, "tree_nodes")?;
        let tree_planes = word(piece_record::TREE_PLANES, "tree_planes")?;
        let tree_leaf_entries = word(piece_record::TREE_LEAF_ENTRIES, "tree_leaf_entries")?;
        let tree_depth = word(piece_record::TREE_DEPTH, "tree_depth")?;
        if tree_depth > MAX_TREE_DEPTH {
            return Err(TableError::TooLarge {
                field: "tree_depth",
                value: tree_depth as u64,
                max: MAX_TREE_DEPTH as u64,
            });
        }
        if tree_nodes == 0 && (tree_planes != 0 || tree_leaf_entries != 0 || tree_depth != 0) {
            return Err(bad("tree_nodes"));
        }
        if word(piece_record::RESERVED, "reserved")? != 0 {
            return Err(bad("reserved"));
        }
        Ok(Counts {
            vertices,
            monomials,
            regions,
            laws,
            rows,
            tree_nodes,
            tree_planes,
            tree_leaf_entries,
            tree_depth,
        })
    }

    /// Exact byte lengths of the eleven partition sections, in [`sec2`] order, with numbers
    /// of `width` bytes (8 or 4).
    pub(crate) fn lengths(
        &self,
        nz: usize,
        nu: usize,
        has_values: bool,
        width: usize,
    ) -> Result<[usize; PIECE_SECTIONS], TableError> {
        let nz1 = overflow(nz.checked_add(1))?;
        let w = width;
        Ok([
            product(&[self.monomials, self.vertices, 4])?,
            product(&[overflow(self.regions.checked_add(1))?, 4])?,
            product(&[self.rows, nz, w])?,
            product(&[self.rows, w])?,
            product(&[self.regions, 4])?,
            product(&[self.laws, self.monomials, nu, nz, w])?,
            product(&[self.laws, self.monomials, nu, w])?,
            if has_values {
                product(&[self.regions, nz1, w])?
            } else {
                0
            },
            product(&[self.tree_nodes, format::NODE_LEN])?,
            product(&[self.tree_planes, nz1, w])?,
            product(&[self.tree_leaf_entries, 4])?,
        ])
    }
}

const IDENTITY_LEN: usize = (2 * MAX_NTHETA - 1) * 8;

/// 63 little-endian f64: zeros with a single 1.0 in the middle, so that the `n` values from
/// index `31 − k` are the unit vector e_k of length `n` (identity geometry of version 1).
static IDENTITY: [u8; IDENTITY_LEN] = identity_bytes();

// Evaluated at compile time only (as the CRC table).
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn identity_bytes() -> [u8; IDENTITY_LEN] {
    let mut b = [0u8; IDENTITY_LEN];
    let one = 1.0f64.to_le_bytes();
    let mut i = 0;
    while i < 8 {
        b[(MAX_NTHETA - 1) * 8 + i] = one[i];
        i += 1;
    }
    b
}

/// Unit vector e_k of length `n` as a view (`None` unless `k < n <= MAX_NTHETA`).
fn unit_vector(k: usize, n: usize) -> Option<F64View<'static>> {
    if k >= n || n > MAX_NTHETA {
        return None;
    }
    let start = (MAX_NTHETA - 1).checked_sub(k)?.checked_mul(8)?;
    let end = start.checked_add(n.checked_mul(8)?)?;
    Some(F64View::new(IDENTITY.get(start..end)?, Precision::F64))
}

/// One scheduling piece of a table and its partition, borrowed from the table bytes.
///
/// Obtained from [`Table::partition`](crate::Table::partition); a version-1 table has one,
/// piece 0, whose vertices are the unit vectors e_0 .. e_{nθ−1} (V = L = I). The laws of a
/// piece are polynomials in the piece's barycentric coordinates λ (n_P of them), so
/// [`Partition::monomial`] has [`Partition::vertex_count`] exponents.
///
/// # Examples
///
/// ```
/// use mpc_runtime::Table;
///
/// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
/// let table = Table::parse(TABLE).unwrap();
/// assert_eq!(table.piece_count(), 1); // one piece, the whole simplex
/// let p = table.partition(0).unwrap();
/// assert_eq!(p.vertex_count(), 2);
/// assert_eq!(p.vertex(1).unwrap().iter().collect::<Vec<_>>(), [0.0, 1.0]);
/// assert_eq!(p.region_count(), table.region_count());
///
/// let mut zhat = [0.0; 2];
/// table.compute_zhat(&[1.0, -2.0], &[0.3, 0.7], &mut zhat).unwrap();
/// assert_eq!(p.locate(&zhat), table.locate(&zhat));
/// assert!(table.partition(1).is_none());
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Partition<'a> {
    pub(crate) index: usize,
    pub(crate) nz: usize,
    pub(crate) nu: usize,
    pub(crate) ntheta: usize,
    pub(crate) counts: Counts,
    pub(crate) tolerance: f64,
    /// The region tolerance rounded to `f32` (at parse time, so that `f32` evaluation has
    /// no `f64` operation).
    pub(crate) tolerance_f32: f32,
    pub(crate) has_values: bool,
    pub(crate) precision: Precision,
    /// `[n_P][2·nθ]` numbers (vertex, row of L_P); `None`: identity geometry (version 1).
    pub(crate) geometry: Option<&'a [u8]>,
    pub(crate) sections: [&'a [u8]; PIECE_SECTIONS],
}

impl<'a> Partition<'a> {
    /// A placeholder with no content (replaced before a `Table` is returned).
    pub(crate) const EMPTY: Partition<'static> = Partition {
        index: 0,
        nz: 0,
        nu: 0,
        ntheta: 0,
        counts: Counts {
            vertices: 0,
            monomials: 0,
            regions: 0,
            laws: 0,
            rows: 0,
            tree_nodes: 0,
            tree_planes: 0,
            tree_leaf_entries: 0,
            tree_depth: 0,
        },
        tolerance: 0.0,
        tolerance_f32: 0.0,
        has_values: false,
        precision: Precision::F64,
        geometry: None,
        sections: [&[]; PIECE_SECTIONS],
    };

    pub(crate) fn section(&self, s: usize) -> &'a [u8] {
        self.sections.get(s).copied().unwrap_or(&[])
    }

    /// Index of the piece in table order.
    pub fn index(&self) -> usize {
        self.index
    }

    /// Number of vertices n_P of the piece's simplex (1 ..= nθ; nθ for a version-1 table).
    pub fn vertex_count(&self) -> usize {
        self.counts.vertices
    }

    /// θ coordinates of vertex `k` (nθ values), `None` when out of range.
    pub fn vertex(&self, k: usize) -> Option<F64View<'a>> {
        self.geometry_row(k, 0)
    }

    /// Row `k` of the left inverse L_P (nθ values: λ_k = row · θ), `None` when out of range.
    pub fn left_inverse_row(&self, k: usize) -> Option<F64View<'a>> {
        self.geometry_row(k, self.ntheta)
    }

    fn geometry_row(&self, k: usize, skip: usize) -> Option<F64View<'a>> {
        if k >= self.counts.vertices {
            return None;
        }
        match self.geometry {
            None => unit_vector(k, self.ntheta),
            Some(g) => {
                let row = self.ntheta.checked_mul(2)?;
                F64View::new(g, self.precision)
                    .slice(k.checked_mul(row)?.checked_add(skip)?, self.ntheta)
            }
        }
    }

    /// Number of monomials m_P = C(d + n_P − 1, d) of the laws.
    pub fn monomial_count(&self) -> usize {
        self.counts.monomials
    }

    /// Exponent vector of monomial `m` (n_P entries, exponents of λ).
    pub fn monomial(&self, m: usize) -> Option<U32View<'a>> {
        let n = self.counts.vertices;
        if m >= self.counts.monomials {
            return None;
        }
        U32View::new(self.section(sec2::MONOMIALS)).slice(m.checked_mul(n)?, n)
    }

    /// Number of regions of this partition.
    pub fn region_count(&self) -> usize {
        self.counts.regions
    }

    /// Number of distinct laws of this partition.
    pub fn law_count(&self) -> usize {
        self.counts.laws
    }

    /// Total number of H rows of this partition's regions.
    pub fn row_count(&self) -> usize {
        self.counts.rows
    }

    /// `true` when every region carries its value `a'ẑ + b` (the same for every piece).
    pub fn has_values(&self) -> bool {
        self.has_values
    }

    /// Region membership tolerance (the table's).
    pub fn region_tolerance(&self) -> f64 {
        self.tolerance
    }

    /// How the partition's numbers are stored (the table's precision).
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// A view of section `s` of this partition with the table's precision.
    pub(crate) fn numbers(&self, s: usize) -> F64View<'a> {
        F64View::new(self.section(s), self.precision)
    }

    /// Region `r` (index local to this partition), `None` when out of range.
    pub fn region(&self, r: usize) -> Option<RegionView<'a>> {
        let RegionRows { nz, h, k } = self.region_rows(r)?;
        let law = usize::try_from(U32View::new(self.section(sec2::REGION_LAW)).get(r)?).ok()?;
        let value = if self.has_values {
            let per = nz.checked_add(1)?;
            Some(self.numbers(sec2::VALUES).slice(r.checked_mul(per)?, per)?)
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

    /// The rows of region `r` only (what a membership test reads), `None` when out of range.
    pub(crate) fn region_rows(&self, r: usize) -> Option<RegionRows<'a>> {
        let offsets = U32View::new(self.section(sec2::ROW_OFFSETS));
        let a = usize::try_from(offsets.get(r)?).ok()?;
        let b = usize::try_from(offsets.get(r.checked_add(1)?)?).ok()?;
        let rows = b.checked_sub(a)?;
        let nz = self.nz;
        let h = self
            .numbers(sec2::H)
            .slice(a.checked_mul(nz)?, rows.checked_mul(nz)?)?;
        let k = self.numbers(sec2::K).slice(a, rows)?;
        Some(RegionRows { nz, h, k })
    }

    /// Law `l` (index local to this partition), `None` when out of range.
    pub fn law(&self, l: usize) -> Option<LawView<'a>> {
        let m = self.counts.monomials;
        let per_f = product(&[m, self.nu, self.nz]).ok()?;
        let per_g = m.checked_mul(self.nu)?;
        let f = self
            .numbers(sec2::LAW_F)
            .slice(l.checked_mul(per_f)?, per_f)?;
        let g = self
            .numbers(sec2::LAW_G)
            .slice(l.checked_mul(per_g)?, per_g)?;
        Some(LawView {
            nz: self.nz,
            nu: self.nu,
            f,
            g,
        })
    }

    /// Each monomial sums to the degree and all are distinct.
    pub(crate) fn check_monomials(&self, degree: usize) -> Result<(), TableError> {
        let row = overflow(self.counts.vertices.checked_mul(4))?;
        let all = self.section(sec2::MONOMIALS);
        let degree = degree as u64;
        for (i, mono) in chunks(all, row).enumerate() {
            let mut sum: u64 = 0;
            for e in U32View::new(mono).iter() {
                sum = overflow(sum.checked_add(u64::from(e)))?;
            }
            if sum != degree {
                return Err(TableError::BadMonomial { index: i });
            }
            if chunks(all, row).take(i).any(|earlier| earlier == mono) {
                return Err(TableError::DuplicateMonomial { index: i });
            }
        }
        Ok(())
    }

    /// Every float of the partition's sections is finite.
    pub(crate) fn check_finite(&self) -> Result<(), TableError> {
        const FLOAT_SECTIONS: [usize; 6] = [
            sec2::H,
            sec2::K,
            sec2::LAW_F,
            sec2::LAW_G,
            sec2::VALUES,
            sec2::TREE_PLANES,
        ];
        for s in FLOAT_SECTIONS {
            if let Some(index) = self.numbers(s).iter().position(|v| !v.is_finite()) {
                return Err(TableError::NonFinite {
                    section: sec2::PIECE_NAMES.get(s).copied().unwrap_or("?"),
                    index,
                });
            }
        }
        Ok(())
    }

    /// Row offsets start at 0, never decrease and end at the row count; law indices in range.
    pub(crate) fn check_regions(&self) -> Result<(), TableError> {
        let offsets = U32View::new(self.section(sec2::ROW_OFFSETS));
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
        if usize::try_from(prev).ok() != Some(self.counts.rows) {
            return Err(TableError::BadRowOffsets {
                region: self.counts.regions,
            });
        }
        let laws = U32View::new(self.section(sec2::REGION_LAW));
        for (i, l) in laws.iter().enumerate() {
            if usize::try_from(l).map_or(true, |l| l >= self.counts.laws) {
                return Err(TableError::BadLawIndex { region: i });
            }
        }
        Ok(())
    }

    /// `true` when the piece's vertices are e_0 … e_{nθ−1} in order and L is the identity
    /// (exactly), or the geometry is implicit (version 1).
    pub(crate) fn is_identity_geometry(&self) -> bool {
        if self.geometry.is_none() {
            return true;
        }
        if self.counts.vertices != self.ntheta {
            return false;
        }
        (0..self.counts.vertices).all(|k| {
            let unit = |v: Option<F64View<'_>>| {
                v.is_some_and(|v| {
                    v.iter()
                        .enumerate()
                        .all(|(i, x)| x == if i == k { 1.0 } else { 0.0 })
                })
            };
            unit(self.vertex(k)) && unit(self.left_inverse_row(k))
        })
    }

    /// Vertices on the simplex and `L_P V_P = I` within [`format::LEFT_INVERSE_TOL`] (for an
    /// `f32` table within [`format::LEFT_INVERSE_TOL_F32`], and likewise for the vertex
    /// tolerances: the stored numbers are rounded to `f32`).
    pub(crate) fn check_geometry(&self) -> Result<(), TableError> {
        let Some(g) = self.geometry else {
            return Ok(());
        };
        let (min_coordinate, sum_tol, inverse_tol) = match self.precision {
            Precision::F64 => (
                format::VERTEX_MIN_COORDINATE,
                format::VERTEX_SUM_TOL,
                format::LEFT_INVERSE_TOL,
            ),
            Precision::F32 => (
                format::VERTEX_MIN_COORDINATE_F32,
                format::VERTEX_SUM_TOL_F32,
                format::LEFT_INVERSE_TOL_F32,
            ),
        };
        let piece = self.index;
        let nt = self.ntheta;
        let w = self.precision.bytes();
        let half = overflow(nt.checked_mul(w))?;
        let row = overflow(half.checked_mul(2))?;
        for (k, r) in chunks(g, row).enumerate() {
            let v = F64View::new(r.get(..half).unwrap_or(&[]), self.precision);
            let mut sum = 0.0;
            for x in v.iter() {
                if x < min_coordinate {
                    return Err(TableError::BadVertex { piece, vertex: k });
                }
                sum += x;
            }
            if (sum - 1.0).abs() > sum_tol {
                return Err(TableError::BadVertex { piece, vertex: k });
            }
        }
        // (L V)_{jk} = Σ_i L_{j,i} v_{k,i}.
        for (j, rj) in chunks(g, row).enumerate() {
            let l = rj.get(half..).unwrap_or(&[]);
            for (k, rk) in chunks(g, row).enumerate() {
                let v = rk.get(..half).unwrap_or(&[]);
                let mut s = 0.0;
                for (a, b) in crate::view::pair(chunks(l, w), chunks(v, w)) {
                    s += f64::decode(a) * f64::decode(b);
                }
                let want = if j == k { 1.0 } else { 0.0 };
                let err = (s - want).abs();
                if err.is_nan() || err > inverse_tol {
                    return Err(TableError::NotLeftInverse { piece });
                }
            }
        }
        Ok(())
    }
}
