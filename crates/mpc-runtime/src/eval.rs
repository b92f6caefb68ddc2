//! On-line evaluation: piece location, ẑ = A(θ)z + f(θ), region location,
//! u = Σ_α λ^α (F_α ẑ + g_α).

use crate::error::EvalError;
use crate::partition::Partition;
use crate::real::{Precision, Real};
use crate::table::{Table, MAX_NTHETA, MAX_NU, MAX_NZ};
use crate::view::{chunks, dot, pair, row_bytes, U32View};

/// Tolerance on θ: accepted iff every `θ_i >= −THETA_TOL` and `|Σθ − 1| <= THETA_TOL`.
/// Accepted θ is renormalised (negative components set to 0, then divided by the sum) and the
/// renormalised θ is used for A(θ), f(θ), the piece location and (version 1) the monomials θ^α.
pub const THETA_TOL: f64 = 1e-6;

/// Result of one evaluation (`T` is the arithmetic: `f64` for [`Table::evaluate`], `f32`
/// for [`Table::evaluate_f32`]).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation<T = f64> {
    /// Region used (index in the piece's partition, table order).
    pub region: usize,
    /// Law used (index in the piece's partition).
    pub law: usize,
    /// `max_i (H_i ẑ − k_i)` of that region (−∞ for a region without rows). At most the
    /// region tolerance unless `fallback` is true.
    pub violation: T,
    /// `true` when ẑ was outside every region of the piece and the least-violated region's
    /// law was used.
    pub fallback: bool,
    /// Scheduling piece used (always 0 for a version-1 table).
    pub piece: usize,
}

/// Result of [`Table::locate_piece`]: the first piece whose simplex contains θ, and θ's
/// barycentric coordinates in it.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PieceLocation {
    /// Piece index (table order).
    pub piece: usize,
    /// λ = L_P θ clamped at 0 and renormalised to sum 1: the first n_P entries
    /// ([`Partition::vertex_count`]) are used, the rest are 0.
    pub lambda: [f64; MAX_NTHETA],
}

impl Evaluation<f64> {
    /// The result of an `f32` evaluation with its violation widened (exact).
    pub fn from_f32(e: &Evaluation<f32>) -> Evaluation<f64> {
        Evaluation {
            region: e.region,
            law: e.law,
            violation: f64::from(e.violation),
            fallback: e.fallback,
            piece: e.piece,
        }
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), EvalError> {
    if expected == found {
        Ok(())
    } else {
        Err(EvalError::Length {
            what,
            expected,
            found,
        })
    }
}

fn check_finite<T: Real>(what: &'static str, x: &[T]) -> Result<(), EvalError> {
    if x.iter().all(|v| v.finite()) {
        Ok(())
    } else {
        Err(EvalError::NonFiniteInput { what })
    }
}

/// λ = L θ for geometry rows `[v_k (nθ), L_k (nθ)]` (n of them, numbers of `width` bytes),
/// with `min_k λ_k` and the residual `max_i |(V λ − θ)_i|`. `None` if a value is not finite.
// `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
#[allow(clippy::arithmetic_side_effects)]
fn barycentric<T: Real>(
    geometry: &[u8],
    width: usize,
    ntheta: usize,
    theta: &[T],
    lambda: &mut [T; MAX_NTHETA],
) -> Option<(T, T)> {
    let half = ntheta.checked_mul(width)?;
    let row = half.checked_mul(2)?;
    let th = theta.get(..ntheta)?;
    lambda.fill(T::ZERO);
    let mut back = [T::ZERO; MAX_NTHETA];
    let mut min = T::INFINITY;
    for (l, r) in pair(lambda.iter_mut(), chunks(geometry, row)) {
        let (v, inv) = r.split_at_checked(half)?;
        *l = dot(inv, width, th);
        min = min.smaller(*l);
        for (b, vi) in pair(back.iter_mut(), chunks(v, width)) {
            *b += *l * T::decode(vi);
        }
    }
    let mut residual = T::ZERO;
    for (&b, &t) in pair(back.iter(), th) {
        residual = residual.larger((b - t).magnitude());
    }
    (min.finite() && residual.finite()).then_some((min, residual))
}

/// The piece [`Table::piece_of`] found for θ.
// Held on the stack once per evaluation; the runtime has no allocator to box it with.
#[allow(clippy::large_enum_variant)]
enum Piece<'a> {
    /// A table on the whole simplex (version 1): λ = θ, the first partition.
    Whole,
    /// The first piece: its λ was written, the partition is the table's first.
    First,
    /// Another piece, its partition built from the table.
    Other(Partition<'a>),
}

impl<'a> Partition<'a> {
    fn check_zhat<T: Real>(&self, zhat: &[T]) -> Result<(), EvalError> {
        check_len("zhat", self.nz, zhat.len())?;
        check_finite("zhat", zhat)
    }

    /// The region tolerance in the arithmetic of `T`.
    fn tolerance_in<T: Real>(&self) -> T {
        T::pick(self.tolerance, self.tolerance_f32)
    }

    /// Reference location: the first region in table order with every row
    /// `H_i ẑ − k_i <= tol`. `Outside` carries the least violation over the partition's
    /// regions.
    pub fn locate_sequential(&self, zhat: &[f64]) -> Result<usize, EvalError> {
        self.check_zhat(zhat)?;
        self.locate_sequential_in(zhat)
    }

    fn locate_sequential_in<T: Real>(&self, zhat: &[T]) -> Result<usize, EvalError> {
        let tol = self.tolerance_in::<T>();
        for r in 0..self.counts.regions {
            let region = self.region(r).ok_or(EvalError::Corrupt)?;
            if region.contains_in(zhat, tol) {
                return Ok(r);
            }
        }
        Err(outside(self.least_violated_in(zhat, None)))
    }

    /// Location through the partition's tree when it has one, else
    /// [`Partition::locate_sequential`]; both return the same region. `Outside` carries the
    /// least violation over the candidates of ẑ's tree leaf (over every region without a
    /// tree, or when the leaf lists none).
    pub fn locate(&self, zhat: &[f64]) -> Result<usize, EvalError> {
        self.check_zhat(zhat)?;
        self.locate_in(zhat).map_err(outside)
    }

    /// [`Partition::locate`] on a checked ẑ; `Err` carries the least-violated candidate
    /// (`None` when every violation is NaN).
    fn locate_in<T: Real>(&self, zhat: &[T]) -> Result<usize, Option<(usize, T)>> {
        let candidates = self.tree_candidates(zhat);
        let tol = self.tolerance_in::<T>();
        match candidates.filter(|c| !c.is_empty()) {
            Some(list) => {
                // The membership tests stop at a region's first violated row; the violations
                // (every row) are computed only when no candidate contains ẑ.
                for r in list.iter() {
                    let r = usize::try_from(r).map_err(|_| None)?;
                    if self.region_rows(r).ok_or(None)?.contains_in(zhat, tol) {
                        return Ok(r);
                    }
                }
                Err(self.least_violated_in(zhat, Some(list)))
            }
            None if candidates.is_some() => Err(self.least_violated_in(zhat, None)),
            None => match self.locate_sequential_in(zhat) {
                Ok(r) => Ok(r),
                Err(_) => Err(self.least_violated_in(zhat, None)),
            },
        }
    }

    /// The least-violated region `argmin_r max_i (H_r,i ẑ − k_r,i)` of the partition (first
    /// in table order on ties) and its violation; `None` if every violation is NaN or `zhat`
    /// does not have nz entries.
    pub fn least_violated(&self, zhat: &[f64]) -> Option<(usize, f64)> {
        if zhat.len() != self.nz {
            return None;
        }
        self.least_violated_in(zhat, None)
    }

    /// The least-violated region among `only` (all regions when `None`).
    fn least_violated_in<T: Real>(
        &self,
        zhat: &[T],
        only: Option<U32View<'_>>,
    ) -> Option<(usize, T)> {
        let mut best: Option<(usize, T)> = None;
        match only {
            Some(list) => {
                for r in list.iter() {
                    let r = usize::try_from(r).ok()?;
                    best = better(best, r, self.region_rows(r)?.violation_in(zhat));
                }
            }
            None => {
                for r in 0..self.counts.regions {
                    best = better(best, r, self.region_rows(r)?.violation_in(zhat));
                }
            }
        }
        best
    }

    /// Accumulates Σ_α λ^α (F_α ẑ + g_α) of `law` into `u` (first nu entries).
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    fn apply_law<T: Real>(
        &self,
        law: usize,
        zhat: &[T],
        lambda: &[T],
        u: &mut [T],
    ) -> Result<(), EvalError> {
        let (nz, nu) = (self.nz, self.nu);
        let w = self.precision.bytes();
        let view = self.law(law).ok_or(EvalError::Corrupt)?;
        let f_block = nu.checked_mul(nz).and_then(|v| v.checked_mul(w));
        let f_block = f_block.ok_or(EvalError::Corrupt)?;
        let g_block = nu.checked_mul(w).ok_or(EvalError::Corrupt)?;
        let mono_bytes = self
            .counts
            .vertices
            .checked_mul(4)
            .ok_or(EvalError::Corrupt)?;
        let blocks = pair(
            chunks(view.f_all().raw(), f_block),
            chunks(view.g_all().raw(), g_block),
        );
        let monomials = chunks(self.section(crate::format::sec2::MONOMIALS), mono_bytes);
        for ((f, g), alpha) in pair(blocks, monomials) {
            let weight = power(lambda, U32View::new(alpha));
            let rows = pair(u.iter_mut(), chunks(f, row_bytes(nz, w)));
            for ((ui, row), gi) in pair(rows, chunks(g, w)) {
                *ui += weight * (dot(row, w, zhat) + T::decode(gi));
            }
        }
        Ok(())
    }
}

/// `best` with candidate `(r, v)` taken when its violation is smaller (NaN never is).
fn better<T: Real>(best: Option<(usize, T)>, r: usize, v: T) -> Option<(usize, T)> {
    if v.nan() {
        return best;
    }
    match best {
        Some((_, b)) if v >= b => best,
        _ => Some((r, v)),
    }
}

/// The `Outside` error for the least violation found (∞ when none was a number).
fn outside<T: Real>(least: Option<(usize, T)>) -> EvalError {
    EvalError::Outside {
        max_violation: least.map_or(f64::INFINITY, |(_, v)| v.widen()),
    }
}

impl<'a> Table<'a> {
    /// Validates θ and returns it renormalised onto the simplex (first nθ entries used).
    pub fn normalise_theta(&self, theta: &[f64]) -> Result<[f64; MAX_NTHETA], EvalError> {
        let mut out = [0.0; MAX_NTHETA];
        self.normalise_theta_into(theta, &mut out)?;
        Ok(out)
    }

    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    /// [`Table::normalise_theta`] into `out`, whose entries must be zero.
    fn normalise_theta_into<T: Real>(
        &self,
        theta: &[T],
        out: &mut [T; MAX_NTHETA],
    ) -> Result<(), EvalError> {
        check_len("theta", self.dims.ntheta, theta.len())?;
        check_finite("theta", theta)?;
        let mut min = T::INFINITY;
        let mut sum = T::ZERO;
        for &t in theta {
            min = min.smaller(t);
            sum += t;
        }
        if min < -T::THETA_TOL || (sum - T::ONE).magnitude() > T::THETA_TOL {
            return Err(EvalError::ThetaOffSimplex {
                min: min.widen(),
                sum: sum.widen(),
            });
        }
        let mut clamped_sum = T::ZERO;
        for (o, &t) in out.iter_mut().zip(theta) {
            *o = t.larger(T::ZERO);
            clamped_sum += *o;
        }
        // clamped_sum >= sum >= 1 − THETA_TOL > 0. Only the nθ entries in use (the rest
        // stay 0, as 0 / sum would leave them).
        for o in out.iter_mut().take(theta.len()) {
            *o /= clamped_sum;
        }
        Ok(())
    }

    /// The piece of θ: θ is checked and renormalised as in [`Table::normalise_theta`]; the
    /// piece is then the first P in table order whose λ = L_P θ has `min_k λ_k >= −tol_s`
    /// and `max_i |(V_P λ − θ)_i| <= tol_s` (tol_s = [`Table::scheduling_tolerance`]); λ is
    /// clamped at 0 and renormalised to sum 1. A version-1 table has one piece with
    /// V = L = I, so λ is the renormalised θ.
    ///
    /// `Err(EvalError::ThetaOffSchedulingSet { distance })` when no piece qualifies, with
    /// `distance` the smallest over the pieces of `max(−min_k λ_k, residual)`.
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::Table;
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).unwrap();
    /// let loc = table.locate_piece(&[0.3, 0.7]).unwrap();
    /// assert_eq!(loc.piece, 0);
    /// assert_eq!(&loc.lambda[..2], &[0.3, 0.7]);
    /// ```
    pub fn locate_piece(&self, theta: &[f64]) -> Result<PieceLocation, EvalError> {
        let th = self.normalise_theta(theta)?;
        let mut lambda = [0.0; MAX_NTHETA];
        let piece = match self.piece_of(&th, &mut lambda)? {
            Piece::Whole => {
                lambda = th;
                0
            }
            Piece::First => 0,
            Piece::Other(part) => part.index,
        };
        Ok(PieceLocation { piece, lambda })
    }

    /// Piece rule on a renormalised θ.
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    /// λ goes into `lambda` (not written for [`Piece::Whole`], where λ = θ); no partition is
    /// copied for the first piece.
    fn piece_of<T: Real>(
        &self,
        th: &[T; MAX_NTHETA],
        lambda: &mut [T; MAX_NTHETA],
    ) -> Result<Piece<'a>, EvalError> {
        if self.whole_simplex {
            // λ = L θ = θ exactly; skipping it keeps version 1's arithmetic.
            return Ok(Piece::Whole);
        }
        let nt = self.dims.ntheta;
        let width = self.precision.bytes();
        let tol = T::pick(self.scheduling_tolerance, self.scheduling_tolerance_f32);
        let mut distance = T::INFINITY;
        let mut offset: usize = 0;
        for p in 0..self.dims.pieces {
            let len = self.geometry_bytes(p).ok_or(EvalError::Corrupt)?;
            let end = offset.checked_add(len).ok_or(EvalError::Corrupt)?;
            let geometry = self.geometry.get(offset..end).ok_or(EvalError::Corrupt)?;
            if let Some((min, residual)) = barycentric(geometry, width, nt, th, lambda) {
                distance = distance.smaller((-min).larger(residual));
                if min >= -tol && residual <= tol {
                    // The entries past nθ are 0 and stay so: only the first nθ are visited.
                    let mut sum = T::ZERO;
                    for l in lambda.iter_mut().take(nt) {
                        *l = l.larger(T::ZERO);
                        sum += *l;
                    }
                    if sum > T::ZERO && sum.finite() {
                        for l in lambda.iter_mut().take(nt) {
                            *l /= sum;
                        }
                        return Ok(if p == 0 {
                            Piece::First
                        } else {
                            Piece::Other(self.build_partition(p, offset).ok_or(EvalError::Corrupt)?)
                        });
                    }
                }
            }
            offset = end;
        }
        Err(EvalError::ThetaOffSchedulingSet {
            distance: distance.widen(),
        })
    }

    /// ẑ = Σ_j θ_j (A_j z + f_j) for a θ already normalised by [`Table::normalise_theta`].
    // `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
    #[allow(clippy::arithmetic_side_effects)]
    /// Into `zhat`, whose entries must be zero.
    fn zhat_into<T: Real>(
        &self,
        z: &[T],
        theta: &[T],
        zhat: &mut [T; MAX_NZ],
    ) -> Result<(), EvalError> {
        let nz = self.dims.nz;
        let w = self.precision.bytes();
        let mat_bytes = nz.checked_mul(nz).and_then(|v| v.checked_mul(w));
        let mat_bytes = mat_bytes.ok_or(EvalError::Corrupt)?;
        let vec_bytes = nz.checked_mul(w).ok_or(EvalError::Corrupt)?;
        let vertices = pair(
            chunks(self.a_vertices, mat_bytes),
            chunks(self.f_vertices, vec_bytes),
        );
        for ((a, f), &t) in pair(vertices, theta) {
            let rows = pair(zhat.iter_mut(), chunks(a, row_bytes(nz, w)));
            for ((zi, row), fi) in pair(rows, chunks(f, w)) {
                *zi += t * (dot(row, w, z) + T::decode(fi));
            }
        }
        let zh = zhat.get(..nz).ok_or(EvalError::Corrupt)?;
        if !zh.iter().all(|v| v.finite()) {
            return Err(EvalError::NonFiniteResult { what: "zhat" });
        }
        Ok(())
    }

    /// Computes ẑ = A(θ) z + f(θ) into `zhat_out` (nz entries), with θ checked and
    /// renormalised as in [`Table::evaluate`]. ẑ uses the global vertices only, so this does
    /// not locate the piece (θ off the scheduling set of a version-2 table is accepted here).
    pub fn compute_zhat(
        &self,
        z: &[f64],
        theta: &[f64],
        zhat_out: &mut [f64],
    ) -> Result<(), EvalError> {
        check_len("z", self.dims.nz, z.len())?;
        check_len("zhat", self.dims.nz, zhat_out.len())?;
        check_finite("z", z)?;
        let th = self.normalise_theta(theta)?;
        let mut zhat = [0.0; MAX_NZ];
        self.zhat_into(z, &th, &mut zhat)?;
        for (o, v) in zhat_out.iter_mut().zip(zhat) {
            *o = v;
        }
        Ok(())
    }

    /// Reference location in the first piece's partition (the only one of a version-1 table;
    /// use [`Table::partition`] for the others): the first region in table order with every
    /// row `H_i ẑ − k_i <= tol`. `Outside` carries the least violation over its regions.
    pub fn locate_sequential(&self, zhat: &[f64]) -> Result<usize, EvalError> {
        self.first.locate_sequential(zhat)
    }

    /// Location in the first piece's partition (the only one of a version-1 table; use
    /// [`Table::partition`] for the others): through its tree when it has one, else
    /// [`Table::locate_sequential`].
    /// The tree's leaves list, in table order, every region that can contain a point of the
    /// leaf cell, so both return the same region.
    ///
    /// # Examples
    ///
    /// The two halves of [`Table::evaluate`] done by hand: ẑ = A(θ)z + f(θ), then location.
    ///
    /// ```
    /// use mpc_runtime::{EvalError, Table};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).expect("valid table");
    /// assert!(table.tree_stats().is_some()); // this table carries a point-location tree
    ///
    /// let mut zhat = [0.0; 2];
    /// table.compute_zhat(&[1.0, -2.0], &[0.3, 0.7], &mut zhat).unwrap();
    /// let r = table.locate(&zhat).expect("inside the partition");
    /// assert_eq!(table.locate_sequential(&zhat), Ok(r)); // tree and linear search agree
    /// assert!(table.region(r).unwrap().contains(&zhat, table.region_tolerance()));
    ///
    /// assert!(matches!(table.locate(&[1e3, 1e3]), Err(EvalError::Outside { .. })));
    /// assert_eq!(
    ///     table.locate(&[0.0]),
    ///     Err(EvalError::Length { what: "zhat", expected: 2, found: 1 })
    /// );
    /// ```
    pub fn locate(&self, zhat: &[f64]) -> Result<usize, EvalError> {
        self.first.locate(zhat)
    }

    /// The least-violated region of the first piece's partition (the only one of a version-1
    /// table; use [`Table::partition`] for the others), `argmin_r max_i (H_r,i ẑ − k_r,i)`
    /// (first in table order on ties), and its violation; `None` if every violation is NaN.
    pub fn least_violated(&self, zhat: &[f64]) -> Option<(usize, f64)> {
        self.first.least_violated(zhat)
    }

    /// Full on-line evaluation: θ checked and renormalised (see [`THETA_TOL`]), the piece P
    /// and its barycentric coordinates λ located ([`Table::locate_piece`]), ẑ = A(θ)z + f(θ)
    /// with the global vertices, the first region r of P's partition containing ẑ, and
    /// u = Σ_α λ^α (F_{P,law(r),α} ẑ + g_{P,law(r),α}). For a version-1 table (one piece,
    /// V = L = I) λ = θ: u = Σ_α θ^α (F_{law,α} ẑ + g_{law,α}).
    ///
    /// `z` has nz entries, `theta` nθ, `u_out` nu. Errors: [`EvalError::Length`],
    /// [`EvalError::NonFiniteInput`], [`EvalError::ThetaOffSimplex`],
    /// [`EvalError::ThetaOffSchedulingSet`] (version 2 only), [`EvalError::NonFiniteResult`],
    /// [`EvalError::Outside`]. On `Err`, `u_out` is unchanged. Uses no heap and a fixed amount
    /// of stack. [`Evaluation::region`] and [`Evaluation::law`] are indices local to
    /// [`Evaluation::piece`].
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::{EvalError, Table};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).expect("valid table");
    ///
    /// let mut u = [0.0; 1];
    /// let e = table.evaluate(&[1.0, -2.0], &[0.3, 0.7], &mut u).expect("inside");
    /// assert!(!e.fallback && e.violation <= table.region_tolerance());
    /// assert_eq!(e.law, table.region(e.region).unwrap().law());
    ///
    /// // Wrong lengths name the argument and both lengths.
    /// assert_eq!(
    ///     table.evaluate(&[1.0, -2.0, 0.0], &[0.3, 0.7], &mut u),
    ///     Err(EvalError::Length { what: "z", expected: 2, found: 3 })
    /// );
    /// assert_eq!(
    ///     table.evaluate(&[1.0, -2.0], &[1.0], &mut u),
    ///     Err(EvalError::Length { what: "theta", expected: 2, found: 1 })
    /// );
    /// assert_eq!(
    ///     table.evaluate(&[1.0, -2.0], &[0.3, 0.7], &mut [0.0; 2]),
    ///     Err(EvalError::Length { what: "u", expected: 1, found: 2 })
    /// );
    ///
    /// // NaN input, and θ off the unit simplex (negative component, or sum ≠ 1).
    /// assert_eq!(
    ///     table.evaluate(&[f64::NAN, 0.0], &[0.3, 0.7], &mut u),
    ///     Err(EvalError::NonFiniteInput { what: "z" })
    /// );
    /// assert!(matches!(
    ///     table.evaluate(&[1.0, -2.0], &[-0.1, 1.1], &mut u),
    ///     Err(EvalError::ThetaOffSimplex { .. })
    /// ));
    /// assert!(matches!(
    ///     table.evaluate(&[1.0, -2.0], &[0.5, 0.6], &mut u),
    ///     Err(EvalError::ThetaOffSimplex { .. })
    /// ));
    ///
    /// // A state whose successor ẑ lies outside the compiled partition.
    /// match table.evaluate(&[50.0, 0.0], &[0.3, 0.7], &mut u) {
    ///     Err(EvalError::Outside { max_violation }) => {
    ///         assert!(max_violation > table.region_tolerance())
    ///     }
    ///     other => panic!("expected Outside, got {other:?}"),
    /// }
    /// ```
    pub fn evaluate(
        &self,
        z: &[f64],
        theta: &[f64],
        u_out: &mut [f64],
    ) -> Result<Evaluation, EvalError> {
        self.evaluate_inner(z, theta, u_out, false)
    }

    /// As [`Table::evaluate`], but when ẑ is outside every region the law of the
    /// least-violated region of the located piece is applied (`fallback = true`, `violation`
    /// reports by how much). Input errors (lengths, NaN, θ off the simplex or off the
    /// scheduling set) are still errors.
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::{EvalError, Table};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).expect("valid table");
    /// let (z, theta) = ([50.0, 0.0], [0.3, 0.7]);
    /// let mut u = [0.0; 1];
    ///
    /// // Outside the partition `evaluate` refuses; the fallback applies the nearest law.
    /// assert!(matches!(table.evaluate(&z, &theta, &mut u), Err(EvalError::Outside { .. })));
    /// let e = table.evaluate_with_fallback(&z, &theta, &mut u).expect("a law is applied");
    /// assert!(e.fallback && e.violation > table.region_tolerance());
    /// assert!(u[0].is_finite());
    ///
    /// // Inside the partition both agree exactly.
    /// let mut u1 = [0.0; 1];
    /// let mut u2 = [0.0; 1];
    /// let e1 = table.evaluate(&[1.0, -2.0], &theta, &mut u1).unwrap();
    /// let e2 = table.evaluate_with_fallback(&[1.0, -2.0], &theta, &mut u2).unwrap();
    /// assert_eq!((e1, u1), (e2, u2));
    /// assert!(!e2.fallback);
    ///
    /// // Input errors are not masked by the fallback.
    /// assert!(matches!(
    ///     table.evaluate_with_fallback(&z, &[0.5, 0.6], &mut u),
    ///     Err(EvalError::ThetaOffSimplex { .. })
    /// ));
    /// ```
    pub fn evaluate_with_fallback(
        &self,
        z: &[f64],
        theta: &[f64],
        u_out: &mut [f64],
    ) -> Result<Evaluation, EvalError> {
        self.evaluate_inner(z, theta, u_out, true)
    }

    /// [`Table::evaluate`] in `f32` arithmetic for a table that stores `f32` numbers
    /// ([`Table::precision`]): every stored number is read as an `f32` and every operation is
    /// an `f32` operation, so a single-precision FPU runs it without a soft-float call (the
    /// figures of an `Err` are widened to `f64`). The compiler's rounding certificate
    /// ([`Table::rounding`]) bounds what this arithmetic changes against the exact law.
    /// `Err(EvalError::NotSinglePrecision)` for an `f64` table.
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_runtime::{EvalError, Table};
    ///
    /// static TABLE: &[u8] = include_bytes!("../../../tables/besselmann_lpv.bin");
    /// let table = Table::parse(TABLE).expect("valid table");
    /// let mut u = [0.0f32; 1];
    /// assert_eq!(
    ///     table.evaluate_f32(&[1.0, -2.0], &[0.3, 0.7], &mut u),
    ///     Err(EvalError::NotSinglePrecision) // this table stores f64 numbers
    /// );
    /// ```
    pub fn evaluate_f32(
        &self,
        z: &[f32],
        theta: &[f32],
        u_out: &mut [f32],
    ) -> Result<Evaluation<f32>, EvalError> {
        if self.precision != Precision::F32 {
            return Err(EvalError::NotSinglePrecision);
        }
        self.evaluate_inner(z, theta, u_out, false)
    }

    /// [`Table::evaluate_with_fallback`] in `f32` arithmetic (see [`Table::evaluate_f32`]).
    pub fn evaluate_f32_with_fallback(
        &self,
        z: &[f32],
        theta: &[f32],
        u_out: &mut [f32],
    ) -> Result<Evaluation<f32>, EvalError> {
        if self.precision != Precision::F32 {
            return Err(EvalError::NotSinglePrecision);
        }
        self.evaluate_inner(z, theta, u_out, true)
    }

    fn evaluate_inner<T: Real>(
        &self,
        z: &[T],
        theta: &[T],
        u_out: &mut [T],
        fallback: bool,
    ) -> Result<Evaluation<T>, EvalError> {
        let nz = self.dims.nz;
        check_len("z", nz, z.len())?;
        check_len("u", self.dims.nu, u_out.len())?;
        check_finite("z", z)?;
        // Buffers filled in place: the arrays of MAX_NTHETA and MAX_NZ numbers are not moved
        // (on the Cortex-M4F a 256-byte copy costs about 240 instructions).
        let mut th = [T::ZERO; MAX_NTHETA];
        self.normalise_theta_into(theta, &mut th)?;
        let mut lambda_buf = [T::ZERO; MAX_NTHETA];
        let piece = self.piece_of(&th, &mut lambda_buf)?;
        let (part, lambda) = match &piece {
            Piece::Whole => (&self.first, &th),
            Piece::First => (&self.first, &lambda_buf),
            Piece::Other(p) => (p, &lambda_buf),
        };
        let mut zhat_buf = [T::ZERO; MAX_NZ];
        self.zhat_into(z, &th, &mut zhat_buf)?;
        let zhat = zhat_buf.get(..nz).ok_or(EvalError::Corrupt)?;
        // Outside every region, the fallback is the least-violated candidate of ẑ's tree
        // leaf: its cost is the tree depth plus one leaf, not a scan of the partition.
        let (region, used_fallback) = match part.locate_in(zhat) {
            Ok(r) => (r, false),
            Err(Some((r, _))) if fallback => (r, true),
            Err(least) => return Err(outside(least)),
        };
        let view = part.region(region).ok_or(EvalError::Corrupt)?;
        let law = view.law();
        let mut u = [T::ZERO; MAX_NU];
        part.apply_law(law, zhat, lambda, &mut u)?;
        let u = u.get(..self.dims.nu).ok_or(EvalError::Corrupt)?;
        if !u.iter().all(|v| v.finite()) {
            return Err(EvalError::NonFiniteResult { what: "u" });
        }
        for (o, v) in u_out.iter_mut().zip(u) {
            *o = *v;
        }
        Ok(Evaluation {
            region,
            law,
            violation: view.violation_in(zhat),
            fallback: used_fallback,
            piece: part.index,
        })
    }
}

/// x^α = Π_i x_i^{α_i} by repeated multiplication (exponents are at most `MAX_DEGREE`).
// `T` is `f32` or `f64` (sealed): float arithmetic cannot panic; integers stay checked.
#[allow(clippy::arithmetic_side_effects)]
fn power<T: Real>(x: &[T], alpha: U32View<'_>) -> T {
    let mut w = T::ONE;
    for (&t, e) in x.iter().zip(alpha.iter()) {
        for _ in 0..e {
            w *= t;
        }
    }
    w
}
