//! Deep offline validation of a table, beyond what `Table::parse` checks (`mpc-compile
//! check`). A corrupted table with a re-fixed checksum parses; this finds what it breaks.
//!
//! Per piece: every region and tree row has unit norm; every region is non-empty (Chebyshev
//! ball); at sampled points (each region's Chebyshev centre, points on random chords through
//! it, and points of the partition's bounding box, inside and outside the regions) the tree
//! agrees with the sequential search; each region's law is finite and bounded by
//! [`CheckOptions::max_input`] at the piece's vertices and barycentre, at points of the
//! region; values, when stored, are finite and form a convex function (an mpLP value function
//! is convex, so each region's value is the largest of all regions' affine values there;
//! an approximate piece's values are only checked finite: they lie within a bound of a convex
//! function, `verify` checks that bound).
//! Also the region tolerance is at most [`CheckOptions::max_tolerance`], the vertex systems
//! are finite and bounded, and the scheduling pieces are sound for the piece rule (vertices on
//! the simplex, a left inverse that inverts them, no piece shadowed by an earlier one).

use mpc_runtime::{Partition, Table};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::HPolytope;
use crate::options::{non_negative, positive, OptionsError};
use crate::tolerances::{
    CHECK_MAX_REGION_TOLERANCE, CHECK_RAY_HIT, CHECK_VALUE_CONVEX, TABLE_LEFT_INVERSE,
    TABLE_REGION_MEMBERSHIP_F32, TABLE_ROW_UNIT_NORM, TABLE_ROW_UNIT_NORM_F32,
};

/// Thresholds of [`check_table`].
#[derive(Clone, Debug)]
pub struct CheckOptions {
    /// Points sampled per region (plus its centre).
    pub samples_per_region: usize,
    /// Points sampled in the bounding box of each partition.
    pub box_samples: usize,
    /// Largest |u_i| accepted from a law on its region.
    pub max_input: f64,
    /// Largest region tolerance accepted.
    pub max_tolerance: f64,
    /// Largest |entry| accepted in the vertex systems A_j, f_j.
    pub max_model: f64,
    /// Points sampled in each scheduling piece's interior (plus its barycentre).
    pub piece_samples: usize,
    /// Seed of the sampler.
    pub seed: u64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            samples_per_region: 20,
            box_samples: 2000,
            max_input: 1e9,
            max_tolerance: CHECK_MAX_REGION_TOLERANCE,
            max_model: 1e9,
            piece_samples: 50,
            seed: 1,
        }
    }
}

impl CheckOptions {
    /// Checks the thresholds: `max_input` and `max_model` finite and > 0, `max_tolerance`
    /// finite and >= 0 (the sample counts may be 0: that check is skipped).
    pub(crate) fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "CheckOptions";
        positive(S, "max_input", self.max_input)?;
        non_negative(S, "max_tolerance", self.max_tolerance)?;
        positive(S, "max_model", self.max_model)
    }
}

/// Figures of one piece.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PieceCheck {
    /// Piece index.
    pub piece: usize,
    /// Regions.
    pub regions: usize,
    /// Points where tree and sequential search were compared.
    pub points: usize,
    /// Largest | ‖row‖ − 1 | over region and tree rows.
    pub max_row_norm_error: f64,
    /// Largest |u_i| of a law at points of its region.
    pub max_abs_input: f64,
    /// Largest convexity defect of the values (0 when none stored).
    pub max_value_defect: f64,
    /// Whether the piece has a tree.
    pub tree: bool,
}

/// Result of [`check_table`].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CheckReport {
    /// One entry per piece.
    pub pieces: Vec<PieceCheck>,
    /// Every failure found (one line each), empty when the table passes.
    pub failures: Vec<String>,
}

/// Most failures kept per kind and piece (the count is reported).
const KEEP: usize = 5;

struct Failures {
    lines: Vec<String>,
    counts: std::collections::BTreeMap<&'static str, usize>,
}

impl Failures {
    fn push(&mut self, kind: &'static str, line: String) {
        let c = self.counts.entry(kind).or_insert(0);
        *c += 1;
        if *c <= KEEP {
            self.lines.push(line);
        }
    }
    fn finish(mut self, prefix: &str) -> Vec<String> {
        for (kind, c) in &self.counts {
            if *c > KEEP {
                self.lines
                    .push(format!("{prefix}{kind}: {} more like this", c - KEEP));
            }
        }
        self.lines
    }
}

/// Checks a parsed table; the report lists every failure (invalid options are the one
/// failure, [`CheckOptions::validate`]).
pub fn check_table(t: &Table<'_>, opts: &CheckOptions) -> CheckReport {
    let mut report = CheckReport::default();
    if let Err(e) = opts.validate() {
        report.failures.push(format!("options: {e}"));
        return report;
    }
    let tol = t.region_tolerance();
    // An f32 table carries the f32 membership tolerance (its certificate accounts for it).
    let max_tolerance = match t.precision() {
        mpc_runtime::Precision::F64 => opts.max_tolerance,
        mpc_runtime::Precision::F32 => opts.max_tolerance.max(TABLE_REGION_MEMBERSHIP_F32),
    };
    if !within(tol, max_tolerance) {
        report.failures.push(format!(
            "region tolerance {tol:e} exceeds {max_tolerance:e} (regions would accept points far outside)"
        ));
    }
    check_model(t, opts, &mut report.failures);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    check_pieces(t, opts, &mut rng, &mut report.failures);
    for p in 0..t.piece_count() {
        let Some(part) = t.partition(p) else {
            report.failures.push(format!("piece {p}: missing"));
            continue;
        };
        let (pc, lines) = check_piece(t, &part, opts, &mut rng);
        report.pieces.push(pc);
        report.failures.extend(lines);
    }
    report
}

/// The vertex systems A_j, f_j: finite and at most [`CheckOptions::max_model`] in magnitude.
fn check_model(t: &Table<'_>, opts: &CheckOptions, failures: &mut Vec<String>) {
    for j in 0..t.dims().ntheta {
        for (what, row) in [("A", t.a_vertex(j)), ("f", t.f_vertex(j))] {
            let Some(row) = row else {
                failures.push(format!("{what}_{j}: cannot be read"));
                continue;
            };
            if let Some(x) = row.iter().find(|x| !within(x.abs(), opts.max_model)) {
                failures.push(format!(
                    "{what}_{j}: entry {x:e} is not finite or beyond {:e} (a model of the tables' scale has no such entry)",
                    opts.max_model
                ));
            }
        }
    }
}

/// The scheduling pieces as the runtime's piece rule sees them: each piece's vertices lie on
/// the unit simplex and are affinely independent, its left inverse inverts them
/// (`‖L V − I‖ ≤ TABLE_LEFT_INVERSE`), and points of its relative interior locate to it: a
/// piece whose interior an earlier piece covers (a duplicate, or a piece moved onto another)
/// is never used there. Whether the pieces are the spec's is `verify`'s question.
fn check_pieces(
    t: &Table<'_>,
    opts: &CheckOptions,
    rng: &mut ChaCha8Rng,
    failures: &mut Vec<String>,
) {
    let nt = t.dims().ntheta;
    for p in 0..t.piece_count() {
        let Some(part) = t.partition(p) else {
            continue;
        };
        let n = part.vertex_count();
        let v: Option<Vec<Vec<f64>>> = (0..n)
            .map(|k| part.vertex(k).map(|r| r.iter().collect()))
            .collect();
        let l: Option<Vec<Vec<f64>>> = (0..n)
            .map(|k| part.left_inverse_row(k).map(|r| r.iter().collect()))
            .collect();
        let (Some(v), Some(l)) = (v, l) else {
            failures.push(format!("piece {p}: geometry cannot be read"));
            continue;
        };
        for (k, vk) in v.iter().enumerate() {
            let sum: f64 = vk.iter().sum();
            if vk.iter().any(|x| !within(-x, TABLE_LEFT_INVERSE))
                || !within((sum - 1.0).abs(), TABLE_LEFT_INVERSE)
            {
                failures.push(format!(
                    "piece {p}: vertex {k} {vk:?} is not on the unit simplex"
                ));
            }
        }
        let err = crate::table::left_inverse_error(&l, &v);
        if !within(err, TABLE_LEFT_INVERSE) {
            failures.push(format!(
                "piece {p}: its left inverse does not invert its vertices (max |L V − I| = {err:e})"
            ));
            continue;
        }
        // The barycentre, then random points with every λ_k at least 1 % of 1/n (strictly
        // inside, away from the faces that pieces legitimately share).
        let mut shadowed = None;
        for s in 0..=opts.piece_samples {
            let lambda: Vec<f64> = if s == 0 {
                vec![1.0 / n as f64; n]
            } else {
                let w: Vec<f64> = (0..n).map(|_| 0.01 + rng.random::<f64>()).collect();
                let sum: f64 = w.iter().sum();
                w.iter().map(|x| x / sum).collect()
            };
            let theta: Vec<f64> = (0..nt)
                .map(|i| v.iter().zip(&lambda).map(|(vk, lk)| vk[i] * lk).sum())
                .collect();
            match t.locate_piece(&theta) {
                Ok(loc) if loc.piece == p => {}
                Ok(loc) => {
                    shadowed = Some(format!(
                        "piece {p}: θ = {theta:?} of its interior locates to piece {} (an earlier piece covers it: a duplicate or moved piece)",
                        loc.piece
                    ));
                    break;
                }
                Err(e) => {
                    shadowed = Some(format!(
                        "piece {p}: θ = {theta:?} of its interior is refused by the piece rule ({e})"
                    ));
                    break;
                }
            }
        }
        failures.extend(shadowed);
    }
}

fn region_polytope(part: &Partition<'_>, r: usize, nz: usize) -> Option<HPolytope> {
    let reg = part.region(r)?;
    let mut a = Vec::with_capacity(reg.rows());
    for i in 0..reg.rows() {
        a.push(reg.h_row(i)?.iter().collect::<Vec<_>>());
    }
    let b: Vec<f64> = reg.k().iter().collect();
    debug_assert!(a.iter().all(|row| row.len() == nz));
    Some(HPolytope::new(a, b))
}

/// u of law `l` at (ẑ, λ).
fn law_at(part: &Partition<'_>, l: usize, zhat: &[f64], lambda: &[f64], nu: usize) -> Vec<f64> {
    let mut u = vec![0.0; nu];
    let Some(law) = part.law(l) else {
        return vec![f64::NAN; nu];
    };
    for m in 0..part.monomial_count() {
        let Some(exp) = part.monomial(m) else {
            return vec![f64::NAN; nu];
        };
        let w: f64 = exp
            .iter()
            .zip(lambda)
            .map(|(e, x)| x.powi(e as i32))
            .product();
        let (Some(f), Some(g)) = (law.f(m), law.g(m)) else {
            return vec![f64::NAN; nu];
        };
        let f: Vec<f64> = f.iter().collect();
        for (i, ui) in u.iter_mut().enumerate() {
            let row = &f[i * zhat.len()..(i + 1) * zhat.len()];
            let fz: f64 = row.iter().zip(zhat).map(|(a, b)| a * b).sum();
            *ui += w * (fz + g.get(i).unwrap_or(f64::NAN));
        }
    }
    u
}

fn check_piece(
    t: &Table<'_>,
    part: &Partition<'_>,
    opts: &CheckOptions,
    rng: &mut ChaCha8Rng,
) -> (PieceCheck, Vec<String>) {
    let d = t.dims();
    let (nz, nu) = (d.nz, d.nu);
    let p = part.index();
    let pre = format!("piece {p}: ");
    let mut f = Failures {
        lines: Vec::new(),
        counts: Default::default(),
    };
    let mut pc = PieceCheck {
        piece: p,
        regions: part.region_count(),
        tree: part.tree_stats().is_some(),
        ..Default::default()
    };
    // Rows (rounded to f32 in an f32 table: their norm is 1 within the f32 round-off).
    let unit_norm = match part.precision() {
        mpc_runtime::Precision::F64 => TABLE_ROW_UNIT_NORM,
        mpc_runtime::Precision::F32 => TABLE_ROW_UNIT_NORM_F32,
    };
    let mut polys = Vec::with_capacity(part.region_count());
    for r in 0..part.region_count() {
        let Some(poly) = region_polytope(part, r, nz) else {
            f.push("region", format!("{pre}region {r}: cannot be read"));
            continue;
        };
        for (i, row) in poly.a.iter().enumerate() {
            let e = (row.iter().map(|x| x * x).sum::<f64>().sqrt() - 1.0).abs();
            pc.max_row_norm_error = pc.max_row_norm_error.max(e);
            if !within(e, unit_norm) {
                f.push(
                    "row norm",
                    format!("{pre}region {r} row {i}: norm differs from 1 by {e:.3e}"),
                );
            }
        }
        polys.push((r, poly));
    }
    let mut i = 0;
    while let Some((n, _)) = part.tree_plane(i) {
        let e = (n.iter().map(|x| x * x).sum::<f64>().sqrt() - 1.0).abs();
        pc.max_row_norm_error = pc.max_row_norm_error.max(e);
        if !within(e, unit_norm) {
            f.push(
                "tree plane norm",
                format!("{pre}tree plane {i}: norm differs from 1 by {e:.3e}"),
            );
        }
        i += 1;
    }
    // λ at which laws are checked: the piece's vertices and barycentre.
    let n = part.vertex_count();
    let mut lambdas: Vec<Vec<f64>> = (0..n)
        .map(|k| (0..n).map(|j| f64::from(u8::from(j == k))).collect())
        .collect();
    lambdas.push(vec![1.0 / n as f64; n]);
    // Points per region.
    // The values of an approximate piece (merged regions) are within a bound of a convex
    // function, not convex themselves: only checked finite. A piece whose approximation
    // section says bound 0 is exact (the build kept the exact first stage): convex.
    let values = part.has_values();
    let convex_values = values
        && t.approximation(p)
            .is_none_or(|a| a.bound_abs == 0.0 && a.bound_rel == 0.0);
    let mut lo = vec![f64::INFINITY; nz];
    let mut hi = vec![f64::NEG_INFINITY; nz];
    let mut points: Vec<(usize, Vec<f64>)> = Vec::new();
    for (r, poly) in &polys {
        let Some((c, radius)) = poly.normalized().chebyshev_ball() else {
            f.push(
                "empty region",
                format!("{pre}region {r}: empty (no interior point)"),
            );
            continue;
        };
        if radius.is_nan() || radius <= 0.0 || c.iter().any(|x| !x.is_finite()) {
            f.push(
                "empty region",
                format!("{pre}region {r}: no interior (Chebyshev radius {radius:e})"),
            );
            continue;
        }
        points.push((*r, c.clone()));
        for _ in 0..opts.samples_per_region {
            let dir: Vec<f64> = (0..nz).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
            // Largest step along dir inside the region.
            let mut tmax = f64::INFINITY;
            for (row, b) in poly.a.iter().zip(&poly.b) {
                let hd: f64 = row.iter().zip(&dir).map(|(a, x)| a * x).sum();
                if hd > CHECK_RAY_HIT {
                    let hc: f64 = row.iter().zip(&c).map(|(a, x)| a * x).sum();
                    tmax = tmax.min((b - hc) / hd);
                }
            }
            if !tmax.is_finite() {
                tmax = radius.max(1.0);
            }
            let s = rng.random::<f64>() * 0.999 * tmax;
            points.push((*r, c.iter().zip(&dir).map(|(ci, di)| ci + s * di).collect()));
        }
    }
    for (_, x) in &points {
        for (i, v) in x.iter().enumerate() {
            lo[i] = lo[i].min(*v);
            hi[i] = hi[i].max(*v);
        }
    }
    for (r, x) in &points {
        let reg = part.region(*r);
        let law = reg.map_or(usize::MAX, |g| g.law());
        for lambda in &lambdas {
            let u = law_at(part, law, x, lambda, nu);
            for v in &u {
                let a = v.abs();
                if a.is_finite() {
                    pc.max_abs_input = pc.max_abs_input.max(a);
                }
                if !within(a, opts.max_input) {
                    f.push(
                        "law",
                        format!(
                            "{pre}region {r} law {law}: u = {v:e} at a point of the region (λ = {lambda:?}), beyond {:e}",
                            opts.max_input
                        ),
                    );
                }
            }
        }
        if values {
            let own = reg.and_then(|g| g.value_at(x)).unwrap_or(f64::NAN);
            if !own.is_finite() {
                f.push("value", format!("{pre}region {r}: value not finite"));
                continue;
            }
            for (s, _) in polys.iter().filter(|_| convex_values) {
                let other = part
                    .region(*s)
                    .and_then(|g| g.value_at(x))
                    .unwrap_or(f64::NAN);
                let defect = other - own;
                let scale = CHECK_VALUE_CONVEX * (1.0 + own.abs().max(other.abs()));
                if defect > 0.0 {
                    pc.max_value_defect = pc.max_value_defect.max(defect);
                }
                if !within(defect, scale) {
                    f.push(
                        "value",
                        format!(
                            "{pre}region {r}: value {own:e} below region {s}'s affine value {other:e} at one of its points (not convex)"
                        ),
                    );
                }
            }
        }
    }
    // Box points (inside and outside the regions).
    if lo.iter().all(|x| x.is_finite()) {
        for _ in 0..opts.box_samples {
            let x: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .map(|(a, b)| {
                    let w = (b - a).max(1e-9); // guard: a flat box still gets a width
                    a - 0.05 * w + rng.random::<f64>() * 1.1 * w
                })
                .collect();
            points.push((usize::MAX, x));
        }
    }
    for (_, x) in &points {
        let tree = part.locate(x);
        let seq = part.locate_sequential(x);
        pc.points += 1;
        let same = match (&tree, &seq) {
            (Ok(a), Ok(b)) => a == b,
            (Err(_), Err(_)) => true,
            _ => false,
        };
        if !same {
            f.push(
                "tree",
                format!(
                    "{pre}tree gives {} but the sequential search {} at ẑ = {x:?}",
                    show(&tree),
                    show(&seq)
                ),
            );
        }
    }
    (pc, f.finish(&pre))
}

fn show(r: &Result<usize, mpc_runtime::EvalError>) -> String {
    match r {
        Ok(i) => format!("region {i}"),
        Err(_) => "no region".into(),
    }
}

/// `x <= limit`, false for NaN.
fn within(x: f64, limit: f64) -> bool {
    x <= limit
}
