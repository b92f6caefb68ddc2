//! Verification of a table against its spec: first what the spec alone determines
//! ([`structure_mismatches`]: dimensions, vertex systems, pieces, vertices, monomials,
//! approximation section, compared exactly), then the stage bounds of an approximate dynamic
//! program ([`StageBoundsCheck`]: each stage rebuilt and its excess solved again), then the
//! implicit first-stage LP.
//!
//! At random `(z, θ)` (z uniform in Z; θ on the scheduling set: a piece uniformly, then θ
//! uniformly in it, which is uniform on S when its faces have one dimension) the first-stage
//! LP of the piece the table uses for θ is solved directly with clarabel at
//! `ẑ = A(θ)z + f(θ)` and the piece's barycentric λ, and compared with the table evaluated
//! through `mpc-runtime`:
//! * feasibility must agree (`outside_but_feasible`, `inside_but_infeasible`);
//! * the table's value must equal the LP optimum, and the LP with the table's
//!   `u_α` fixed must reach the same optimum (`max_value_gap`, relative); for a spec with
//!   `[approximation]` both may exceed the optimum by the spec's
//!   `max(tolerance_abs, tolerance_rel · J*)` (never by what the table claims) but never
//!   fall below it, and `max_value_gap` measures what lies beyond that; a piece whose
//!   section claims bound 0 (the exact first stage kept in place of the approximation) is
//!   held to that claim, the optimum itself;
//! * the input the runtime applies must be `Σ_α λ^α (F_α ẑ + g_α)` with λ the barycentric
//!   coordinates of θ in the spec's piece and α the spec's monomials
//!   (`max_input_mismatch`), so the law the LP checked is the law that runs;
//! * the applied input `u(θ)` must satisfy `U` and put every disturbed successor
//!   in `X_1` at the sampled θ (`max_constraint_violation`).
//!
//! Then every region of every piece is checked at its Chebyshev centre ([`RegionCheck`](regions::RegionCheck)):
//! the LP feasible there, the region's law feasible and optimal (within the spec's
//! allowance), its stored value the optimum. A change in a region that no sample reaches is
//! found there.

mod rebuild;
mod regions;
mod rounded;
mod stages;
mod structure;

pub use rebuild::rebuild_mismatches;
pub use stages::{StageBoundCheck, StageBoundsCheck};
pub(crate) use structure::structure_mismatches;

use crate::dense::dot;
use mpc_runtime::{EvalError, Table};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::dp::{backward_pass, BuildObserver, CompileError, CompileOptions};
use crate::geometry::{point_of, sample_simplex, HPolytope};
use crate::lp::reference::{solve_lp, LpOutcome};
use crate::lp::simplex::{solve_boxed, SimplexOptions, SimplexOutcome};
use crate::spec::Problem;
use crate::table::left_inverse;
use crate::tolerances::{VERIFY_INPUT_MISMATCH, VERIFY_VALUE_GAP, VERIFY_VIOLATION};

/// Verification result (the JSON of `mpc-compile verify --json`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct VerifyReport {
    /// Samples drawn.
    pub samples: usize,
    /// Samples where the implicit LP is feasible.
    pub feasible: usize,
    /// LP feasible but ẑ in no region.
    pub outside_but_feasible: usize,
    /// ẑ in a region but the LP infeasible.
    pub inside_but_infeasible: usize,
    /// Largest relative value gap `|J_table − J_lp| / (1 + |J_lp|)`, over both the
    /// stored value and the LP re-solved with the table's law fixed.
    pub max_value_gap: f64,
    /// Largest `J_table − J*` (absolute; 0 up to round-off for an exact table).
    pub max_suboptimality: f64,
    /// Largest `(J_table − J*) / J*` over samples with `J* > 0`.
    pub max_relative_suboptimality: f64,
    /// Largest violation of U and of `successor ∈ X_1` by the applied input.
    pub max_constraint_violation: f64,
    /// Regions checked at their centre (see [`RegionCheck`](regions::RegionCheck)).
    pub regions_checked: usize,
    /// Regions without interior (never evaluated), not checked.
    pub regions_empty: usize,
    /// Regions whose check failed, and the first of them by name.
    pub region_failure_count: usize,
    /// The first failed regions, each with what is wrong.
    pub region_failures: Vec<String>,
    /// Samples where the reference LP solver failed (not counted above).
    pub solver_failures: usize,
    /// Largest `|u_runtime − Σ_α λ^α (F_α ẑ + g_α)|` (λ and α from the spec), relative to
    /// `1 + |u|`.
    pub max_input_mismatch: f64,
    /// An `f32` table: its certified rounding bounds (the largest over the pieces) and what
    /// the samples measured, evaluated with `Table::evaluate_f32` at `f32` inputs.
    pub rounding: Option<RoundingCheck>,
    /// An approximate dynamic program (nz ≥ 3 with `[approximation]`): the table's stage
    /// bounds against the excess of every stage rebuilt from the spec and solved again.
    pub stage_bounds: Option<StageBoundsCheck>,
    /// Where the table differs from what the spec defines ([`structure_mismatches`]); the
    /// samples are not drawn when it is not empty.
    pub structure: Vec<String>,
    /// Whether every check is within tolerance.
    pub passed: bool,
}

/// Certified and measured rounding of an `f32` table.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RoundingCheck {
    /// The certificate recomputed from the spec and the stored numbers (largest over the
    /// pieces; [`crate::dp::rounding::ExactLaw::RoundedToNearest`]: the stored region and law
    /// taken as the exact ones up to rounding to nearest): what the measurements are held to.
    pub certified: crate::table::RoundingRecord,
    /// What the table's own rounding section says (reported, not trusted).
    pub claimed: crate::table::RoundingRecord,
    /// The spec's `[table] max_rounding_violation`: the table's claimed violation must not
    /// exceed it (the build refuses such a table).
    pub limit: f64,
    /// Largest `|u_f32 − Σ_α λ^α (F_α ẑ + g_α)|∞` with the stored law in `f64` at the exact
    /// ẑ and λ of the `f32` inputs (at most twice the certified input error: the certificate
    /// is against the law before rounding).
    pub measured_input: f64,
    /// Largest violation of U and of `successor ∈ X_1` by the `f32` input.
    pub measured_violation: f64,
    /// Largest excess of the cost of the stored law beyond the spec's allowance.
    pub measured_cost_excess: f64,
}

/// Errors of verification.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// The table is invalid.
    #[error("table: {0}")]
    Table(String),
    /// Spec hash mismatch.
    #[error("the table was built from a different spec (spec hash {table} in the table, {spec} for the spec given)")]
    HashMismatch {
        /// Hash in the table.
        table: String,
        /// Hash of the spec.
        spec: String,
    },
    /// A piece's vertices have no left inverse.
    #[error("table: {0}")]
    LeftInverse(#[source] crate::table::LeftInverseError),
    /// The rounding certificate of an `f32` table could not be recomputed.
    #[error("table: the rounding certificate: {0}")]
    Rounding(#[source] crate::dp::rounding::RoundingError),
    /// Rebuilding the first-stage LP failed.
    #[error(transparent)]
    Compile(#[from] CompileError),
}

struct Quiet;
impl BuildObserver for Quiet {}

/// Sample uniformly from a bounded polytope by rejection from its bounding box.
fn sample_in(p: &HPolytope, lo: &[f64], hi: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut x: Vec<f64> = Vec::new();
    for _ in 0..10_000 {
        x = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| rng.random_range(*l..=*h))
            .collect();
        if p.max_violation(&x) <= 0.0 {
            return x;
        }
    }
    x
}

/// Solver of the implicit first-stage LPs in [`verify_with`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Reference {
    /// clarabel (interior point; independent of the compiler's simplex). Default.
    #[default]
    Clarabel,
    /// The exact dense simplex of `lp::simplex`, cold-started and reading every row
    /// (no screening). Much faster on LPs with 10⁵–10⁶ rows, where clarabel takes
    /// minutes per sample; independent of the exploration and of the row screening,
    /// but not of the simplex itself.
    Simplex,
}

/// `min c'y s.t. G y <= h, A_eq y = b_eq` by the chosen reference solver.
fn solve_reference(
    reference: Reference,
    c: &[f64],
    g: &[Vec<f64>],
    h: &[f64],
    a_eq: &[Vec<f64>],
    b_eq: &[f64],
) -> LpOutcome {
    match reference {
        Reference::Clarabel => solve_lp(c, g, h, a_eq, b_eq),
        Reference::Simplex => {
            // Equalities as pairs of inequalities.
            let mut rows: Vec<Vec<f64>> = g.to_vec();
            let mut rhs = h.to_vec();
            for (a, &b) in a_eq.iter().zip(b_eq) {
                rows.push(a.clone());
                rhs.push(b);
                rows.push(a.iter().map(|v| -v).collect());
                rhs.push(-b);
            }
            let settings = SimplexOptions::default();
            match solve_boxed(c, &rows, &rhs, SIMPLEX_BOX, &settings) {
                (SimplexOutcome::Optimal(opt), false) => {
                    // Multipliers of the inequality rows from the optimal basis.
                    let mut dual_ub = vec![0.0; g.len()];
                    for (&row, &l) in opt.basis.iter().zip(&opt.lambda) {
                        if row < g.len() {
                            dual_ub[row] = l;
                        }
                    }
                    LpOutcome::Optimal {
                        value: opt.value,
                        x: opt.y,
                        dual_ub,
                    }
                }
                (SimplexOutcome::Optimal(_), true) => {
                    LpOutcome::Failed("simplex reference: the LP is unbounded (box reached)".into())
                }
                (SimplexOutcome::Infeasible { .. }, _) => LpOutcome::Infeasible,
                (SimplexOutcome::BadStart, _) => LpOutcome::Failed("simplex: bad start".into()),
                (SimplexOutcome::Failed(msg), _) => LpOutcome::Failed(msg),
            }
        }
    }
}

/// Bounding box of the simplex reference (the compiler's default).
const SIMPLEX_BOX: f64 = 1e7;

/// Verify `table_bytes` against `problem` at `samples` random points (clarabel).
pub fn verify(
    problem: &Problem,
    table_bytes: &[u8],
    samples: usize,
    seed: u64,
) -> Result<VerifyReport, VerifyError> {
    verify_with(problem, table_bytes, samples, seed, Reference::Clarabel)
}

/// [`verify`] with the implicit LPs solved by `reference`.
pub fn verify_with(
    problem: &Problem,
    table_bytes: &[u8],
    samples: usize,
    seed: u64,
    reference: Reference,
) -> Result<VerifyReport, VerifyError> {
    let table = Table::parse(table_bytes).map_err(|e| VerifyError::Table(format!("{e:?}")))?;
    let spec_hash = problem.canonical_hash();
    if table.spec_hash() != spec_hash {
        return Err(VerifyError::HashMismatch {
            table: crate::encoding::hex(&table.spec_hash()),
            spec: crate::encoding::hex(&spec_hash),
        });
    }
    // An approximate dynamic program: every intermediate stage's envelope is certified again
    // as it is rebuilt (its excess, the number the table's e_j must reach).
    let stages_approximated = problem.approximation.is_some()
        && crate::spec::Approximation::approximates_stages(problem.nz)
        && problem.horizon >= 2;
    let options = CompileOptions {
        certify: stages_approximated,
        ..CompileOptions::default()
    };
    let pass = backward_pass(problem, &options, &Quiet)?;
    if table.piece_count() != pass.pieces.len() {
        return Err(VerifyError::Table(format!(
            "the table has {} scheduling pieces, the spec {}",
            table.piece_count(),
            pass.pieces.len()
        )));
    }
    let mut rep = VerifyReport {
        samples,
        structure: structure_mismatches(problem, &pass, &table),
        ..VerifyReport::default()
    };
    if !rep.structure.is_empty() {
        rep.samples = 0;
        rep.passed = false;
        return Ok(rep);
    }
    rep.stage_bounds = stages::check_stage_bounds(&pass, problem.horizon, &table);
    // The tolerance comes from the spec, never from the table's own section; but a piece
    // whose section claims bound 0 (the exact first stage kept in place of the
    // approximation) is held to that claim: exact.
    let exact_piece: Vec<bool> = (0..table.piece_count())
        .map(|p| {
            table
                .approximation(p)
                .is_some_and(|b| b.bound_abs == 0.0 && b.bound_rel == 0.0)
        })
        .collect();
    let allowed_excess = |piece: usize, optimum: f64| match &problem.approximation {
        Some(a) if !exact_piece[piece] => a.tolerance_abs.max(a.tolerance_rel * optimum),
        _ => 0.0,
    };
    // The part of `found − optimum` not covered by the allowance, relative.
    let beyond = |piece: usize, found: f64, optimum: f64| -> f64 {
        let allowed = allowed_excess(piece, optimum);
        let excess = found - optimum;
        let out = if excess < 0.0 {
            -excess
        } else {
            (excess - allowed).max(0.0)
        };
        out / (1.0 + optimum.abs())
    };
    let left_inverses: Vec<Vec<Vec<f64>>> = pass
        .pieces
        .iter()
        .map(|p| left_inverse(&p.vertices).map_err(VerifyError::LeftInverse))
        .collect::<Result<_, _>>()?;
    let x1 = &pass.next.feasible;
    let state = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone());
    let (lo, hi) = state
        .normalized()
        .bounding_box()
        .ok_or(VerifyError::Compile(CompileError::ExplorationBox))?;
    let f32_table = table.precision() == mpc_runtime::Precision::F32;
    // The bounds the measurements are held to come from the spec, the stored numbers and
    // the rounding model ([`crate::dp::rounding`]), never from the table's own section.
    let mut rounding = match f32_table {
        false => None,
        true => {
            let stored = crate::table::read_back_scheduled(table_bytes)
                .map_err(|e| VerifyError::Table(format!("{e}")))?;
            let records = crate::dp::rounding::rounding_certificate(
                problem,
                x1,
                &pass.pieces,
                crate::dp::rounding::ExactLaw::RoundedToNearest,
                &stored,
            )
            .map_err(VerifyError::Rounding)?;
            let largest = |records: &mut dyn Iterator<Item = crate::table::RoundingRecord>| {
                records.fold(crate::table::RoundingRecord::default(), |m, r| {
                    crate::table::RoundingRecord {
                        input: m.input.max(r.input),
                        violation: m.violation.max(r.violation),
                        cost_excess: m.cost_excess.max(r.cost_excess),
                        zhat: m.zhat.max(r.zhat),
                    }
                })
            };
            Some(RoundingCheck {
                certified: largest(&mut records.into_iter()),
                claimed: largest(
                    &mut (0..table.piece_count())
                        .filter_map(|p| table.rounding(p))
                        .map(crate::table::RoundingRecord::from),
                ),
                limit: problem.max_rounding_violation,
                ..RoundingCheck::default()
            })
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nz = problem.nz;
    let nu = problem.nu;
    let vertices: Vec<Vec<f64>> = if problem.disturbance_vertices.is_empty() {
        vec![vec![0.0; problem.nv]]
    } else {
        problem.disturbance_vertices.clone()
    };
    for _ in 0..samples {
        let mut z = sample_in(&state, &lo, &hi, &mut rng);
        let sampled = rng.random_range(0..pass.pieces.len());
        let lambda = sample_simplex(pass.pieces[sampled].vertices.len(), &mut rng);
        let mut theta = point_of(&pass.pieces[sampled].vertices, &lambda);
        let (z32, theta32): (Vec<f32>, Vec<f32>) = (
            z.iter().map(|&x| x as f32).collect(),
            theta.iter().map(|&x| x as f32).collect(),
        );
        if f32_table {
            // The f32 caller's inputs are the truth of the comparison.
            z = z32.iter().map(|&x| f64::from(x)).collect();
            theta = theta32.iter().map(|&x| f64::from(x)).collect();
            let sum: f64 = theta.iter().map(|t| t.max(0.0)).sum();
            theta.iter_mut().for_each(|t| *t = t.max(0.0) / sum);
        }
        // The piece the table uses (the first containing θ: the sampled one but on a
        // shared face) and θ's coordinates in it.
        let located = table
            .locate_piece(&theta)
            .map_err(|e| VerifyError::Table(format!("θ {theta:?} of piece {sampled}: {e:?}")))?;
        let piece = &pass.pieces[located.piece];
        // θ's barycentric coordinates in the spec's piece, clamped as the runtime does.
        let lambda = spec_lambda(&left_inverses[located.piece], &theta);
        let lambda = lambda.as_slice();
        let partition = table
            .partition(located.piece)
            .ok_or_else(|| VerifyError::Table("piece".into()))?;
        let (lp, layout) = (&piece.mplp, &piece.layout);
        let n_dec = lp.nz();
        let mut zhat = vec![0.0; nz];
        for (j, &t) in theta.iter().enumerate() {
            for (i, zi) in zhat.iter_mut().enumerate() {
                *zi += t * (dot(&problem.a[j][i], &z) + problem.f[j][i]);
            }
        }
        let h: Vec<f64> =
            lp.w.iter()
                .zip(&lp.s)
                .map(|(w, s)| w + dot(s, &zhat))
                .collect();
        let implicit = solve_reference(reference, &lp.c, &lp.g, &h, &[], &[]);
        let mut u = vec![0.0; nu];
        let explicit = if f32_table {
            let mut u32s = vec![0.0f32; nu];
            let e = table.evaluate_f32(&z32, &theta32, &mut u32s);
            u = u32s.iter().map(|&x| f64::from(x)).collect();
            e.map(|e| mpc_runtime::Evaluation::<f64>::from_f32(&e))
        } else {
            table.evaluate(&z, &theta, &mut u)
        };
        match (&implicit, &explicit) {
            (LpOutcome::Optimal { value, .. }, Ok(ev)) => {
                rep.feasible += 1;
                let region = partition
                    .region(ev.region)
                    .ok_or_else(|| VerifyError::Table("region".into()))?;
                // Stored value against the optimum.
                if let (Some(a), Some(b)) = (region.value_a(), region.value_b()) {
                    let a: Vec<f64> = a.iter().collect();
                    rep.record_cost(dot(&a, &zhat) + b, *value, &|f, o| {
                        beyond(located.piece, f, o)
                    });
                }
                // LP with the table's u_α fixed reaches the optimum.
                let law = partition
                    .law(ev.law)
                    .ok_or_else(|| VerifyError::Table("law".into()))?;
                let (a_eq, b_eq) = fixed_law_rows(&law, layout, &zhat, nu, n_dec)?;
                // The input applied is the law at the spec's λ and monomials.
                let expected = input_of_law(&law, &layout.monomials, lambda, &zhat, nu)
                    .ok_or_else(|| VerifyError::Table("law block".into()))?;
                for (a, b) in u.iter().zip(&expected) {
                    if let Some(r) = rounding.as_mut() {
                        let d = (a - b).abs();
                        r.measured_input =
                            r.measured_input
                                .max(if d.is_nan() { f64::INFINITY } else { d });
                        continue;
                    }
                    let m = (a - b).abs() / (1.0 + b.abs());
                    rep.max_input_mismatch =
                        rep.max_input_mismatch
                            .max(if m.is_nan() { f64::INFINITY } else { m });
                }
                match solve_reference(reference, &lp.c, &lp.g, &h, &a_eq, &b_eq) {
                    LpOutcome::Optimal { value: fixed, .. } => {
                        if let Some(r) = rounding.as_mut() {
                            let over = fixed - value - allowed_excess(located.piece, *value);
                            r.measured_cost_excess = r.measured_cost_excess.max(over);
                        } else {
                            rep.record_cost(fixed, *value, &|f, o| beyond(located.piece, f, o))
                        }
                    }
                    LpOutcome::Infeasible => match rounding.as_mut() {
                        // Rounded inputs may miss the feasible set by their rounding.
                        Some(r) => {
                            let fixed: Vec<usize> = (0..layout.n_mono())
                                .flat_map(|a| (0..nu).map(move |i| layout.u(a, i)))
                                .collect();
                            match rounded::nearest_input(lp, &zhat, &fixed, &b_eq) {
                                Some(near) => {
                                    r.measured_input = r.measured_input.max(near.distance);
                                    // (The reference LP's value leaves out d'ẑ.)
                                    let d = if lp.d.is_empty() {
                                        0.0
                                    } else {
                                        dot(&lp.d, &zhat)
                                    };
                                    let over = near.cost
                                        - d
                                        - value
                                        - allowed_excess(located.piece, *value);
                                    r.measured_cost_excess = r.measured_cost_excess.max(over);
                                }
                                None => rep.solver_failures += 1,
                            }
                        }
                        None => rep.max_value_gap = f64::INFINITY,
                    },
                    _ => rep.solver_failures += 1,
                }
                // True constraints at the sampled θ.
                let viol = constraint_violation(problem, x1, &vertices, &zhat, &theta, &u);
                match rounding.as_mut() {
                    Some(r) => r.measured_violation = r.measured_violation.max(viol.max(0.0)),
                    None => {
                        rep.max_constraint_violation =
                            rep.max_constraint_violation.max(viol.max(0.0))
                    }
                }
            }
            (LpOutcome::Optimal { .. }, Err(EvalError::Outside { .. })) => {
                rep.feasible += 1;
                rep.outside_but_feasible += 1;
            }
            (LpOutcome::Infeasible, Ok(_)) => rep.inside_but_infeasible += 1,
            (LpOutcome::Infeasible, Err(EvalError::Outside { .. })) => {}
            (_, Err(e)) => return Err(VerifyError::Table(format!("evaluation failed: {e:?}"))),
            _ => rep.solver_failures += 1,
        }
    }
    let regions = regions::check_regions(
        &pass,
        &table,
        nu,
        &regions::Allowance {
            beyond: &beyond,
            allowed: &allowed_excess,
            rounded: f32_table,
            constraints: f32_table.then_some(regions::Constraints {
                problem,
                x1,
                disturbances: &vertices,
            }),
        },
    );
    if let Some(r) = rounding.as_mut() {
        r.measured_input = r.measured_input.max(regions.rounded_input);
        r.measured_cost_excess = r.measured_cost_excess.max(regions.rounded_cost_excess);
        r.measured_violation = r.measured_violation.max(regions.rounded_violation);
    }
    rep.regions_checked = regions.checked;
    rep.regions_empty = regions.empty;
    rep.region_failure_count = regions.failure_count;
    rep.region_failures = regions.failures;
    rep.solver_failures += regions.solver_failures;
    // Measured rounding within the certificate (beyond the tolerances of an f64 table).
    let rounding_ok = rounding.as_ref().is_none_or(|r| {
        r.claimed.violation <= r.limit
            && r.measured_input <= 2.0 * r.certified.input + VERIFY_INPUT_MISMATCH
            && r.measured_violation <= r.certified.violation + VERIFY_VIOLATION
            && r.measured_cost_excess
                <= r.certified.cost_excess + VERIFY_VALUE_GAP * (1.0 + r.certified.cost_excess)
    });
    rep.rounding = rounding;
    rep.passed = rounding_ok
        && rep
            .stage_bounds
            .as_ref()
            .is_none_or(StageBoundsCheck::passed)
        && rep.outside_but_feasible == 0
        && rep.region_failure_count == 0
        && rep.inside_but_infeasible == 0
        && rep.max_value_gap <= VERIFY_VALUE_GAP
        && rep.max_constraint_violation <= VERIFY_VIOLATION
        && rep.max_input_mismatch <= VERIFY_INPUT_MISMATCH
        && rep.solver_failures == 0;
    Ok(rep)
}

impl VerifyReport {
    /// Records the cost `found` of the table (a stored value, or the LP with its law fixed)
    /// against the optimum; `beyond` is the relative excess beyond the piece's allowance.
    fn record_cost(&mut self, found: f64, optimum: f64, beyond: &dyn Fn(f64, f64) -> f64) {
        self.max_value_gap = self.max_value_gap.max(beyond(found, optimum));
        self.max_suboptimality = self.max_suboptimality.max(found - optimum);
        if optimum > 0.0 {
            self.max_relative_suboptimality = self
                .max_relative_suboptimality
                .max((found - optimum) / optimum);
        }
    }
}

/// The rows `y_{u(α, i)} = F_{α,i} ẑ + g_{α,i}` that fix every `u_α` of the first-stage
/// LP (`n_dec` decision variables) to a stored law at `zhat`.
fn fixed_law_rows(
    law: &mpc_runtime::LawView<'_>,
    layout: &crate::dp::StageLayout,
    zhat: &[f64],
    nu: usize,
    n_dec: usize,
) -> Result<(Vec<Vec<f64>>, Vec<f64>), VerifyError> {
    let nz = zhat.len();
    let mut a_eq = Vec::new();
    let mut b_eq = Vec::new();
    for a in 0..layout.n_mono() {
        let f: Vec<f64> = law
            .f(a)
            .ok_or_else(|| VerifyError::Table("law block".into()))?
            .iter()
            .collect();
        for i in 0..nu {
            let mut row = vec![0.0; n_dec];
            row[layout.u(a, i)] = 1.0;
            let g = law
                .g(a)
                .and_then(|g| g.get(i))
                .ok_or_else(|| VerifyError::Table("law offset".into()))?;
            let fz: f64 = f
                .iter()
                .skip(i * nz)
                .take(nz)
                .zip(zhat)
                .map(|(x, y)| x * y)
                .sum();
            a_eq.push(row);
            b_eq.push(fz + g);
        }
    }
    Ok((a_eq, b_eq))
}

/// Largest violation by the applied input `u` at θ of the input set and of `successor ∈
/// X_1` for every disturbance vertex (negative when every constraint holds with slack).
fn constraint_violation(
    problem: &Problem,
    x1: &HPolytope,
    disturbances: &[Vec<f64>],
    zhat: &[f64],
    theta: &[f64],
    u: &[f64],
) -> f64 {
    let mut viol = problem
        .input_set
        .a
        .iter()
        .zip(&problem.input_set.b)
        .map(|(r, b)| dot(r, u) - b)
        .fold(f64::NEG_INFINITY, f64::max);
    for v in disturbances {
        let mut succ = zhat.to_vec();
        for (j, &t) in theta.iter().enumerate() {
            for (i, si) in succ.iter_mut().enumerate() {
                *si += t * dot(&problem.b[j][i], u);
                if problem.nv > 0 {
                    *si += t * dot(&problem.e[j][i], v);
                }
            }
        }
        viol = viol.max(x1.max_violation(&succ));
    }
    viol
}

/// λ = L θ clamped at 0 and renormalised to sum 1 (the runtime's rule).
fn spec_lambda(l: &[Vec<f64>], theta: &[f64]) -> Vec<f64> {
    let mut lambda: Vec<f64> = l.iter().map(|row| dot(row, theta).max(0.0)).collect();
    let sum: f64 = lambda.iter().sum();
    for x in &mut lambda {
        *x /= sum;
    }
    lambda
}

/// `λ^α = Π_k λ_k^{α_k}`.
fn monomial_weight(alpha: &[u32], lambda: &[f64]) -> f64 {
    alpha
        .iter()
        .zip(lambda)
        .map(|(&e, &l)| l.powi(e as i32))
        .product()
}

/// `Σ_α λ^α (F_α ẑ + g_α)` of a stored law with the spec's monomials; `None` when a block
/// is missing.
fn input_of_law(
    law: &mpc_runtime::LawView<'_>,
    monomials: &[Vec<u32>],
    lambda: &[f64],
    zhat: &[f64],
    nu: usize,
) -> Option<Vec<f64>> {
    let nz = zhat.len();
    let mut u = vec![0.0; nu];
    for (a, alpha) in monomials.iter().enumerate() {
        let w = monomial_weight(alpha, lambda);
        let f: Vec<f64> = law.f(a)?.iter().collect();
        let g = law.g(a)?;
        for (i, ui) in u.iter_mut().enumerate() {
            *ui += w * (dot(f.get(i * nz..(i + 1) * nz)?, zhat) + g.get(i)?);
        }
    }
    Some(u)
}
