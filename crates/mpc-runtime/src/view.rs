//! Read-only views into the table bytes: values are decoded on access with
//! `from_le_bytes`, so the table is never copied and needs no alignment in memory.
//!
//! Decoding a number of the wrong length gives NaN ([`Real::decode`]); that is unreachable
//! for views created by `Table::parse`, and exists so that the evaluation path has no panic
//! branch (any NaN is caught by the final finiteness checks).

use crate::real::{Precision, Real};

/// Decodes a little-endian `u32` at byte offset `off`.
#[inline]
pub(crate) fn le_u32_at(b: &[u8], off: usize) -> Option<u32> {
    b.get(off..)?
        .first_chunk::<4>()
        .map(|c| u32::from_le_bytes(*c))
}

/// Decodes a little-endian `u64` at byte offset `off`.
#[inline]
pub(crate) fn le_u64_at(b: &[u8], off: usize) -> Option<u64> {
    b.get(off..)?
        .first_chunk::<8>()
        .map(|c| u64::from_le_bytes(*c))
}

/// A `u32` at byte offset `off`, converted to `usize`.
#[inline]
pub(crate) fn le_usize_at(b: &[u8], off: usize) -> Option<usize> {
    usize::try_from(le_u32_at(b, off)?).ok()
}

/// Dot product of a packed little-endian row of `width`-byte numbers with `x`, summed left
/// to right in the arithmetic of `T`.
///
/// Uses `min(row len, x len)` terms; callers pass rows of exactly `x.len()` values.
#[inline]
// `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
#[allow(clippy::arithmetic_side_effects)]
pub(crate) fn dot<T: Real>(row: &[u8], width: usize, x: &[T]) -> T {
    let mut s = T::ZERO;
    for (c, &xi) in pair(chunks(row, width), x) {
        s += T::decode(c) * xi;
    }
    s
}

/// A packed array of little-endian numbers inside the table, stored as `f64` or `f32`
/// ([`Precision`]) and read as `f64` (exactly, for `f32`).
#[derive(Clone, Copy, Debug)]
pub struct F64View<'a> {
    bytes: &'a [u8],
    precision: Precision,
}

impl<'a> F64View<'a> {
    pub(crate) fn new(bytes: &'a [u8], precision: Precision) -> Self {
        F64View { bytes, precision }
    }

    pub(crate) fn raw(&self) -> &'a [u8] {
        self.bytes
    }

    /// Bytes per stored number (8 or 4).
    pub(crate) fn width(&self) -> usize {
        self.precision.bytes()
    }

    /// How the numbers are stored.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.bytes.len().checked_div(self.width()).unwrap_or(0)
    }

    /// `true` when the view holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `i`-th value, `None` when out of range.
    pub fn get(&self, i: usize) -> Option<f64> {
        let w = self.width();
        let start = i.checked_mul(w)?;
        Some(f64::decode(self.bytes.get(start..start.checked_add(w)?)?))
    }

    /// All values in order.
    pub fn iter(&self) -> impl Iterator<Item = f64> + 'a {
        chunks(self.bytes, self.width()).map(f64::decode)
    }

    /// The values as stored, in order, for an `f32` view; `None` for an `f64` view (whose
    /// numbers an `f32` would round).
    pub fn iter_f32(&self) -> Option<impl Iterator<Item = f32> + 'a> {
        (self.precision == Precision::F32).then(|| chunks(self.bytes, 4).map(f32::decode))
    }

    /// Sub-view of `count` values starting at value `start`.
    pub(crate) fn slice(&self, start: usize, count: usize) -> Option<F64View<'a>> {
        let w = self.width();
        let a = start.checked_mul(w)?;
        let b = a.checked_add(count.checked_mul(w)?)?;
        Some(F64View::new(self.bytes.get(a..b)?, self.precision))
    }
}

/// A packed array of little-endian `u32` values inside the table.
#[derive(Clone, Copy, Debug)]
pub struct U32View<'a> {
    bytes: &'a [u8],
}

impl<'a> U32View<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        U32View { bytes }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.bytes.len() / 4
    }

    /// `true` when the view holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `i`-th value, `None` when out of range.
    pub fn get(&self, i: usize) -> Option<u32> {
        le_u32_at(self.bytes, i.checked_mul(4)?)
    }

    /// All values in order.
    pub fn iter(&self) -> impl Iterator<Item = u32> + 'a {
        chunks(self.bytes, 4).map(|c| c.first_chunk::<4>().map_or(0, |a| u32::from_le_bytes(*a)))
    }

    /// Sub-view of `count` values starting at value `start`.
    pub(crate) fn slice(&self, start: usize, count: usize) -> Option<U32View<'a>> {
        let a = start.checked_mul(4)?;
        let b = a.checked_add(count.checked_mul(4)?)?;
        Some(U32View::new(self.bytes.get(a..b)?))
    }
}

/// One critical region: `{ẑ : H ẑ <= k + tol}`, its law index and optional value `a'ẑ + b`.
#[derive(Clone, Copy, Debug)]
pub struct RegionView<'a> {
    pub(crate) nz: usize,
    pub(crate) h: F64View<'a>,
    pub(crate) k: F64View<'a>,
    pub(crate) law: usize,
    pub(crate) value: Option<F64View<'a>>,
}

impl<'a> RegionView<'a> {
    /// Number of halfspace rows.
    pub fn rows(&self) -> usize {
        self.k.len()
    }

    /// Row `i` of H (nz values).
    pub fn h_row(&self, i: usize) -> Option<F64View<'a>> {
        if i >= self.rows() {
            return None;
        }
        self.h.slice(i.checked_mul(self.nz)?, self.nz)
    }

    /// All of H, row-major (rows × nz).
    pub fn h(&self) -> F64View<'a> {
        self.h
    }

    /// The offsets k (one per row).
    pub fn k(&self) -> F64View<'a> {
        self.k
    }

    /// Index of the region's law.
    pub fn law(&self) -> usize {
        self.law
    }

    /// Value gradient `a` (nz values), if the table stores values.
    pub fn value_a(&self) -> Option<F64View<'a>> {
        self.value?.slice(0, self.nz)
    }

    /// Value offset `b`, if the table stores values.
    pub fn value_b(&self) -> Option<f64> {
        self.value?.get(self.nz)
    }

    /// `max_i (H_i ẑ − k_i)`, or −∞ for a region without rows. `zhat` must have nz entries
    /// (shorter input uses only the leading terms; the caller checks lengths).
    pub fn violation(&self, zhat: &[f64]) -> f64 {
        self.violation_in(zhat)
    }

    /// [`RegionView::violation`] in the arithmetic of `T`.
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    pub(crate) fn violation_in<T: Real>(&self, zhat: &[T]) -> T {
        self.rows_only().violation_in(zhat)
    }

    /// The rows of the region, without its law and value.
    pub(crate) fn rows_only(&self) -> RegionRows<'a> {
        RegionRows {
            nz: self.nz,
            h: self.h,
            k: self.k,
        }
    }

    /// Membership test used everywhere (sequential search, tree leaves, writer tests):
    /// every row satisfies `H_i ẑ − k_i <= tol`.
    pub fn contains(&self, zhat: &[f64], tol: f64) -> bool {
        self.contains_in(zhat, tol)
    }

    /// [`RegionView::contains`] in the arithmetic of `T`.
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    pub(crate) fn contains_in<T: Real>(&self, zhat: &[T], tol: T) -> bool {
        self.rows_only().contains_in(zhat, tol)
    }

    /// Value `a'ẑ + b` at `zhat`, if the table stores values.
    pub fn value_at(&self, zhat: &[f64]) -> Option<f64> {
        let a = self.value_a()?;
        Some(dot(a.raw(), a.width(), zhat) + self.value_b()?)
    }
}

/// The rows `H ẑ <= k` of one region and nothing else: what point location reads of each
/// candidate region (its law and value only once the region is found).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RegionRows<'a> {
    pub(crate) nz: usize,
    pub(crate) h: F64View<'a>,
    pub(crate) k: F64View<'a>,
}

impl RegionRows<'_> {
    /// `max_i (H_i ẑ − k_i)` in the arithmetic of `T` (NaN counts as +∞).
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    pub(crate) fn violation_in<T: Real>(&self, zhat: &[T]) -> T {
        let w = self.h.width();
        let mut worst = T::NEG_INFINITY;
        let rows = pair(
            chunks(self.h.raw(), row_bytes(self.nz, w)),
            chunks(self.k.raw(), w),
        );
        for (row, k) in rows {
            let v = dot(row, w, zhat) - T::decode(k);
            // NaN counts as the worst possible violation.
            if v.nan() {
                return T::INFINITY;
            }
            if v > worst {
                worst = v;
            }
        }
        worst
    }

    /// Every row satisfies `H_i ẑ − k_i <= tol` in the arithmetic of `T` (NaN: not).
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    pub(crate) fn contains_in<T: Real>(&self, zhat: &[T], tol: T) -> bool {
        let w = self.h.width();
        let rows = pair(
            chunks(self.h.raw(), row_bytes(self.nz, w)),
            chunks(self.k.raw(), w),
        );
        for (row, k) in rows {
            // NaN means "not contained".
            let v = dot(row, w, zhat) - T::decode(k);
            if v.nan() || v > tol {
                return false;
            }
        }
        true
    }
}

/// Consecutive `size`-byte chunks of `b` (a trailing shorter rest is dropped), like
/// `chunks_exact` but without its zero-size assertion: a size of 0 yields nothing. Sizes come
/// from validated dimensions and are never 0; this keeps even dead panic branches out.
#[inline]
pub(crate) fn chunks(b: &[u8], size: usize) -> Chunks<'_> {
    Chunks { rest: b, size }
}

/// Iterator returned by [`chunks`].
pub(crate) struct Chunks<'a> {
    rest: &'a [u8],
    size: usize,
}

impl<'a> Iterator for Chunks<'a> {
    type Item = &'a [u8];

    #[inline]
    fn next(&mut self) -> Option<&'a [u8]> {
        if self.size == 0 {
            return None;
        }
        let (head, tail) = self.rest.split_at_checked(self.size)?;
        self.rest = tail;
        Some(head)
    }
}

/// Lock-step iteration like `Iterator::zip`, but without `zip`'s random-access
/// specialisation: that computes lengths by dividing by the chunk size and so keeps a
/// division-by-zero panic branch in optimised code. This adapter only calls `next`.
pub(crate) struct Pair<A, B>(A, B);

impl<A: Iterator, B: Iterator> Iterator for Pair<A, B> {
    type Item = (A::Item, B::Item);

    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        let a = self.0.next()?;
        Some((a, self.1.next()?))
    }
}

/// `Pair` of two iterables.
#[inline]
pub(crate) fn pair<A: IntoIterator, B: IntoIterator>(a: A, b: B) -> Pair<A::IntoIter, B::IntoIter> {
    Pair(a.into_iter(), b.into_iter())
}

/// Bytes of one packed row of `nz` numbers of `width` bytes; at least `width` (and at least
/// 1) so that a chunk size is never zero.
#[inline]
pub(crate) fn row_bytes(nz: usize, width: usize) -> usize {
    nz.saturating_mul(width).max(width).max(1)
}

/// One affine law: per monomial α, `F_α` (nu × nz, row-major) and `g_α` (nu).
#[derive(Clone, Copy, Debug)]
pub struct LawView<'a> {
    pub(crate) nz: usize,
    pub(crate) nu: usize,
    pub(crate) f: F64View<'a>,
    pub(crate) g: F64View<'a>,
}

impl<'a> LawView<'a> {
    /// `F_α` of monomial `m` (nu × nz values, row-major).
    pub fn f(&self, m: usize) -> Option<F64View<'a>> {
        let per = self.nu.checked_mul(self.nz)?;
        self.f.slice(m.checked_mul(per)?, per)
    }

    /// `g_α` of monomial `m` (nu values).
    pub fn g(&self, m: usize) -> Option<F64View<'a>> {
        self.g.slice(m.checked_mul(self.nu)?, self.nu)
    }

    /// All F blocks, monomial-major (monomials × nu × nz).
    pub fn f_all(&self) -> F64View<'a> {
        self.f
    }

    /// All g blocks, monomial-major (monomials × nu).
    pub fn g_all(&self) -> F64View<'a> {
        self.g
    }
}
