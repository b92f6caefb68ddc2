//! On-line evaluation: piece location, ẑ = A(θ)z + f(θ), region location,
//! u = Σ_α λ^α (F_α ẑ + g_α).

use crate::error::EvalError;
use crate::partition::Partition;
use crate::table::{Table, MAX_NTHETA, MAX_NU, MAX_NZ};
use crate::view::{chunks, dot, le_f64, pair, row_bytes, U32View};

/// Tolerance on θ: accepted iff every `θ_i >= −THETA_TOL` and `|Σθ − 1| <= THETA_TOL`.
/// Accepted θ is renormalised (negative components set to 0, then divided by the sum) and the
/// renormalised θ is used for A(θ), f(θ), the piece location and (version 1) the monomials θ^α.
pub const THETA_TOL: f64 = 1e-6;

/// Result of one evaluation.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Region used (index in the piece's partition, table order).
    pub region: usize,
    /// Law used (index in the piece's partition).
    pub law: usize,
    /// `max_i (H_i ẑ − k_i)` of that region (−∞ for a region without rows). At most the
    /// region tolerance unless `fallback` is true.
    pub violation: f64,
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

fn check_finite(what: &'static str, x: &[f64]) -> Result<(), EvalError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(EvalError::NonFiniteInput { what })
    }
}

/// λ = L θ for geometry rows `[v_k (nθ), L_k (nθ)]` (n of them), with `min_k λ_k` and the
/// residual `max_i |(V λ − θ)_i|`. `None` if a value is not finite.
fn barycentric(
    geometry: &[u8],
    ntheta: usize,
    theta: &[f64],
) -> Option<([f64; MAX_NTHETA], f64, f64)> {
    let half = ntheta.checked_mul(8)?;
    let row = half.checked_mul(2)?;
    let th = theta.get(..ntheta)?;
    let mut lambda = [0.0; MAX_NTHETA];
    let mut back = [0.0; MAX_NTHETA];
    let mut min = f64::INFINITY;
    for (l, r) in pair(lambda.iter_mut(), chunks(geometry, row)) {
        let (v, inv) = r.split_at_checked(half)?;
        *l = dot(inv, th);
        min = min.min(*l);
        for (b, vi) in pair(back.iter_mut(), chunks(v, 8)) {
            *b += *l * le_f64(vi);
        }
    }
    let mut residual: f64 = 0.0;
    for (b, t) in pair(back.iter(), th) {
        residual = residual.max((b - t).abs());
    }
    (min.is_finite() && residual.is_finite()).then_some((lambda, min, residual))
}

impl<'a> Partition<'a> {
    fn check_zhat(&self, zhat: &[f64]) -> Result<(), EvalError> {
        check_len("zhat", self.nz, zhat.len())?;
        check_finite("zhat", zhat)
    }

    /// Reference location: the first region in table order with every row
    /// `H_i ẑ − k_i <= tol`. `Outside` carries the least violation over the partition's
    /// regions.
    pub fn locate_sequential(&self, zhat: &[f64]) -> Result<usize, EvalError> {
        self.check_zhat(zhat)?;
        for r in 0..self.counts.regions {
            let region = self.region(r).ok_or(EvalError::Corrupt)?;
            if region.contains(zhat, self.tolerance) {
                return Ok(r);
            }
        }
        Err(self.outside(zhat))
    }

    /// Location through the partition's tree when it has one, else
    /// [`Partition::locate_sequential`]; both return the same region.
    pub fn locate(&self, zhat: &[f64]) -> Result<usize, EvalError> {
        self.check_zhat(zhat)?;
        let Some(candidates) = self.tree_candidates(zhat) else {
            return self.locate_sequential(zhat);
        };
        self.first_containing(candidates, zhat)
            .unwrap_or_else(|| Err(self.outside(zhat)))
    }

    fn first_containing(
        &self,
        candidates: U32View<'_>,
        zhat: &[f64],
    ) -> Option<Result<usize, EvalError>> {
        for r in candidates.iter() {
            let Ok(r) = usize::try_from(r) else {
                return Some(Err(EvalError::Corrupt));
            };
            let Some(region) = self.region(r) else {
                return Some(Err(EvalError::Corrupt));
            };
            if region.contains(zhat, self.tolerance) {
                return Some(Ok(r));
            }
        }
        None
    }

    /// The least-violated region `argmin_r max_i (H_r,i ẑ − k_r,i)` of the partition (first
    /// in table order on ties) and its violation; `None` if every violation is NaN or `zhat`
    /// does not have nz entries.
    pub fn least_violated(&self, zhat: &[f64]) -> Option<(usize, f64)> {
        if zhat.len() != self.nz {
            return None;
        }
        let mut best: Option<(usize, f64)> = None;
        for r in 0..self.counts.regions {
            let v = self.region(r)?.violation(zhat);
            if v.is_nan() {
                continue;
            }
            if best.is_none_or(|(_, b)| v < b) {
                best = Some((r, v));
            }
        }
        best
    }

    fn outside(&self, zhat: &[f64]) -> EvalError {
        let max_violation = self.least_violated(zhat).map_or(f64::INFINITY, |(_, v)| v);
        EvalError::Outside { max_violation }
    }

    /// Accumulates Σ_α λ^α (F_α ẑ + g_α) of `law` into `u` (first nu entries).
    fn apply_law(
        &self,
        law: usize,
        zhat: &[f64],
        lambda: &[f64],
        u: &mut [f64],
    ) -> Result<(), EvalError> {
        let (nz, nu) = (self.nz, self.nu);
        let view = self.law(law).ok_or(EvalError::Corrupt)?;
        let f_block = nu.checked_mul(nz).and_then(|v| v.checked_mul(8));
        let f_block = f_block.ok_or(EvalError::Corrupt)?;
        let g_block = nu.checked_mul(8).ok_or(EvalError::Corrupt)?;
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
            let w = power(lambda, U32View::new(alpha));
            let rows = pair(u.iter_mut(), chunks(f, row_bytes(nz)));
            for ((ui, row), gi) in pair(rows, chunks(g, 8)) {
                *ui += w * (dot(row, zhat) + le_f64(gi));
            }
        }
        Ok(())
    }
}

impl<'a> Table<'a> {
    /// Validates θ and returns it renormalised onto the simplex (first nθ entries used).
    pub fn normalise_theta(&self, theta: &[f64]) -> Result<[f64; MAX_NTHETA], EvalError> {
        check_len("theta", self.dims.ntheta, theta.len())?;
        check_finite("theta", theta)?;
        let mut min = f64::INFINITY;
        let mut sum = 0.0;
        for &t in theta {
            min = min.min(t);
            sum += t;
        }
        if min < -THETA_TOL || (sum - 1.0).abs() > THETA_TOL {
            return Err(EvalError::ThetaOffSimplex { min, sum });
        }
        let mut out = [0.0; MAX_NTHETA];
        let mut clamped_sum = 0.0;
        for (o, &t) in out.iter_mut().zip(theta) {
            *o = t.max(0.0);
            clamped_sum += *o;
        }
        // clamped_sum >= sum >= 1 − THETA_TOL > 0.
        for o in out.iter_mut() {
            *o /= clamped_sum;
        }
        Ok(out)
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
        let (part, lambda) = self.piece_of(&th)?;
        Ok(PieceLocation {
            piece: part.index,
            lambda,
        })
    }

    /// Piece rule on a renormalised θ.
    fn piece_of(
        &self,
        th: &[f64; MAX_NTHETA],
    ) -> Result<(Partition<'a>, [f64; MAX_NTHETA]), EvalError> {
        if self.version == crate::format::FORMAT_VERSION {
            return Ok((self.first, *th));
        }
        let nt = self.dims.ntheta;
        let tol = self.scheduling_tolerance;
        let mut distance = f64::INFINITY;
        let mut offset: usize = 0;
        for p in 0..self.dims.pieces {
            let len = self.geometry_bytes(p).ok_or(EvalError::Corrupt)?;
            let end = offset.checked_add(len).ok_or(EvalError::Corrupt)?;
            let geometry = self.geometry.get(offset..end).ok_or(EvalError::Corrupt)?;
            if let Some((mut lambda, min, residual)) = barycentric(geometry, nt, th) {
                distance = distance.min((-min).max(residual));
                if min >= -tol && residual <= tol {
                    let mut sum = 0.0;
                    for l in lambda.iter_mut() {
                        *l = l.max(0.0);
                        sum += *l;
                    }
                    if sum > 0.0 && sum.is_finite() {
                        for l in lambda.iter_mut() {
                            *l /= sum;
                        }
                        let part = if p == 0 {
                            self.first
                        } else {
                            self.build_partition(p, offset).ok_or(EvalError::Corrupt)?
                        };
                        return Ok((part, lambda));
                    }
                }
            }
            offset = end;
        }
        Err(EvalError::ThetaOffSchedulingSet { distance })
    }

    /// ẑ = Σ_j θ_j (A_j z + f_j) for a θ already normalised by [`Table::normalise_theta`].
    fn zhat_normalised(&self, z: &[f64], theta: &[f64]) -> Result<[f64; MAX_NZ], EvalError> {
        let nz = self.dims.nz;
        let mut zhat = [0.0; MAX_NZ];
        let mat_bytes = nz.checked_mul(nz).and_then(|v| v.checked_mul(8));
        let mat_bytes = mat_bytes.ok_or(EvalError::Corrupt)?;
        let vec_bytes = nz.checked_mul(8).ok_or(EvalError::Corrupt)?;
        let vertices = pair(
            chunks(self.a_vertices, mat_bytes),
            chunks(self.f_vertices, vec_bytes),
        );
        for ((a, f), &t) in pair(vertices, theta) {
            let rows = pair(zhat.iter_mut(), chunks(a, row_bytes(nz)));
            for ((zi, row), fi) in pair(rows, chunks(f, 8)) {
                *zi += t * (dot(row, z) + le_f64(fi));
            }
        }
        let zh = zhat.get(..nz).ok_or(EvalError::Corrupt)?;
        if !zh.iter().all(|v| v.is_finite()) {
            return Err(EvalError::NonFiniteResult { what: "zhat" });
        }
        Ok(zhat)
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
        let zhat = self.zhat_normalised(z, &th)?;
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

    fn evaluate_inner(
        &self,
        z: &[f64],
        theta: &[f64],
        u_out: &mut [f64],
        fallback: bool,
    ) -> Result<Evaluation, EvalError> {
        let nz = self.dims.nz;
        check_len("z", nz, z.len())?;
        check_len("u", self.dims.nu, u_out.len())?;
        check_finite("z", z)?;
        let th = self.normalise_theta(theta)?;
        let (part, lambda) = self.piece_of(&th)?;
        let zhat_buf = self.zhat_normalised(z, &th)?;
        let zhat = zhat_buf.get(..nz).ok_or(EvalError::Corrupt)?;
        let (region, used_fallback) = match part.locate(zhat) {
            Ok(r) => (r, false),
            Err(EvalError::Outside { max_violation }) if fallback => {
                match part.least_violated(zhat) {
                    Some((r, _)) => (r, true),
                    None => return Err(EvalError::Outside { max_violation }),
                }
            }
            Err(e) => return Err(e),
        };
        let view = part.region(region).ok_or(EvalError::Corrupt)?;
        let law = view.law();
        let mut u = [0.0; MAX_NU];
        part.apply_law(law, zhat, &lambda, &mut u)?;
        let u = u.get(..self.dims.nu).ok_or(EvalError::Corrupt)?;
        if !u.iter().all(|v| v.is_finite()) {
            return Err(EvalError::NonFiniteResult { what: "u" });
        }
        for (o, v) in u_out.iter_mut().zip(u) {
            *o = *v;
        }
        Ok(Evaluation {
            region,
            law,
            violation: view.violation(zhat),
            fallback: used_fallback,
            piece: part.index,
        })
    }
}

/// x^α = Π_i x_i^{α_i} by repeated multiplication (exponents are at most `MAX_DEGREE`).
fn power(x: &[f64], alpha: U32View<'_>) -> f64 {
    let mut w = 1.0;
    for (&t, e) in x.iter().zip(alpha.iter()) {
        for _ in 0..e {
            w *= t;
        }
    }
    w
}
