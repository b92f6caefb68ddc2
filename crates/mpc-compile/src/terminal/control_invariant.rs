//! Step 3 (alternative): a robust control-invariant terminal set, computed with the dynamic
//! program's own one-step set as the pre-set operator (docs/formulation.md §11).
//!
//! `Pre(S)` is the set of states of Z from which the stage LP (the same input
//! parametrisation u(θ) and Pólya relaxation as every stage j ≥ 1) keeps the successor in S
//! for every θ and every disturbance vertex. It is monotone, and a set T ⊆ Pre(T) is robust
//! control invariant for exactly the decisions the DP can take. The iteration is Blanchini's
//! λ-contractive fixed point, in deviation coordinates about z_ref:
//!
//!   C_0 = Z,   C_{k+1} = Pre(λ C_k),
//!
//! and it stops at the first k with λ C_k ⊆ μ C_{k+1} for some μ < 1: then every x ∈ C_{k+1}
//! has a decision with x⁺ ∈ λ C_k ⊆ μ C_{k+1}, so T = C_{k+1} is robust control invariant with
//! margin μ (a finite test; it is met when the iterates approach the maximal λ-contractive set,
//! whose λ-image lies strictly inside it). λ = 1 gives the outer iterates K_k(Z) ⊇ C∞, the
//! maximal robust control-invariant set, which bound from above what any terminal set can reach.
//!
//! The operator is a closure so that this module stays below the dynamic program that supplies
//! it (`dp::preset`), and can be tested with any monotone operator.

use crate::dense::dot;
use crate::geometry::HPolytope;
use crate::options::{at_least_one, OptionsError};
use crate::tolerances::{REGION_REDUNDANCY, TERMINAL_ROW_IMPLIED};

/// Default `[terminal] max_iterations`.
pub(crate) const DEFAULT_MAX_ITERATIONS: usize = 100;

/// Default `[terminal] max_rows`.
pub(crate) const DEFAULT_MAX_ROWS: usize = 200;

/// Contraction factors tried, largest first, when `[terminal] contraction` is not given: the
/// set grows with λ towards C∞, and the margin 1 − μ (hence the terminal weight c/(1 − μ))
/// shrinks with it; 0.99 keeps the UR5 fast set within 7 % of C∞ (docs/ur5.md).
pub(crate) const AUTO_CONTRACTIONS: [f64; 7] = [0.99, 0.98, 0.95, 0.9, 0.8, 0.6, 0.3];

/// Largest margin μ accepted as "strictly inside" (μ < 1 with room for round-off).
pub(crate) const MAX_MARGIN: f64 = 1.0 - 1e-6;

/// `Pre(S) ∩ Z` (`None` when it is empty), or why it could not be computed (an LP failed).
pub(crate) type PreSet<'a> = dyn FnMut(&HPolytope) -> Result<Option<HPolytope>, String> + 'a;

/// Why the control-invariant step gave no set, no outer estimate, no weight or a failed check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlInvariantError {
    /// A field of [`ControlInvariantOptions`] is out of range.
    #[error(transparent)]
    Options(#[from] OptionsError),
    /// The pre-set or stage-cost operator failed (its message).
    #[error("{0}")]
    Operator(String),
    /// No contraction factor converged; why each failed, in the order tried.
    #[error(
        "no robust control-invariant set containing z_ref was found inside the state set: {}; \
         the disturbance or the input bounds may admit none (check [state], [input], \
         [disturbance] and z_ref), or raise max_iterations / max_rows",
        .tried.join("; ")
    )]
    NotFound {
        /// One line per λ tried.
        tried: Vec<String>,
    },
    /// The outer iterate `K_step(Z)` is empty.
    #[error("the {step}-step robust feasible set K_{step}(Z) is empty")]
    OuterEmpty {
        /// Its k.
        step: usize,
    },
    /// A vertex of T has no decision with successors in μ T up to the largest μ tried.
    #[error(
        "the vertex {vertex:?} of the terminal set has no decision keeping its successors in μ T for \
         μ up to {margin:.6}: the set is not contractive enough for a gauge weight; give P as a matrix"
    )]
    NoGaugeWeight {
        /// The vertex.
        vertex: Vec<f64>,
        /// The largest μ tried.
        margin: f64,
    },
    /// A support LP over T failed.
    #[error("a support LP over the terminal set failed")]
    SupportLp,
    /// T reaches beyond a row of Z.
    #[error("the terminal set leaves the state set: a row h z <= {bound} of Z reaches {support}")]
    LeavesStateSet {
        /// The row's right-hand side.
        bound: f64,
        /// max over T of the row.
        support: f64,
    },
    /// A vertex of T has no decision keeping every successor in T.
    #[error(
        "the terminal set is not control invariant: from its vertex {vertex:?} no decision of \
         the stage LP keeps every successor in it"
    )]
    NotInvariant {
        /// The vertex.
        vertex: Vec<f64>,
    },
}

/// Budgets and the contraction factor of the iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInvariantOptions {
    /// λ; `None` searches [`AUTO_CONTRACTIONS`] and keeps the first that converges.
    pub contraction: Option<f64>,
    /// Largest number of pre-set steps per λ.
    pub max_iterations: usize,
    /// Largest number of rows of an iterate.
    pub max_rows: usize,
}

impl Default for ControlInvariantOptions {
    fn default() -> Self {
        Self {
            contraction: None,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            max_rows: DEFAULT_MAX_ROWS,
        }
    }
}

impl ControlInvariantOptions {
    /// Checks every field: a given `contraction` in (0, 1), `max_iterations` and `max_rows`
    /// at least 1.
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "ControlInvariantOptions";
        if let Some(l) = self.contraction.filter(|l| !(*l > 0.0 && *l < 1.0)) {
            return Err(OptionsError::new(S, "contraction", l, "in (0, 1)"));
        }
        at_least_one(S, "max_iterations", self.max_iterations as u64)?;
        at_least_one(S, "max_rows", self.max_rows as u64)
    }
}

/// The terminal set and how it was reached.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlInvariantSet {
    /// T in the state coordinates z (normalised rows, irredundant).
    pub set: HPolytope,
    /// λ of the iteration that converged.
    pub contraction: f64,
    /// μ < 1 with λ C_k ⊆ μ T: every state of T has a decision whose successors lie in μ T.
    pub margin: f64,
    /// Pre-set steps of the converged iteration.
    pub iterations: usize,
    /// λ values tried before, with why each failed (auto search only).
    pub rejected: Vec<(f64, String)>,
    /// Radius of the largest ball inside T.
    pub inradius: f64,
}

/// One λ failed: how far it got.
#[derive(Debug, Clone, PartialEq)]
enum Failure {
    /// The pre-set became empty or lost z_ref from its interior at step k.
    Empty { step: usize },
    /// An iterate exceeded the row budget.
    Rows { step: usize, rows: usize },
    /// The budget of steps ran out; μ of the last step.
    Iterations { margin: f64, rows: usize },
    /// The operator failed.
    Operator(String),
}

impl Failure {
    fn describe(&self, lambda: f64, opts: &ControlInvariantOptions) -> String {
        match self {
            Failure::Empty { step } => format!(
                "λ = {lambda}: the {step}-step set no longer contains z_ref in its interior"
            ),
            Failure::Rows { step, rows } => format!(
                "λ = {lambda}: step {step} has {rows} rows, above max_rows = {}",
                opts.max_rows
            ),
            Failure::Iterations { margin, rows } => format!(
                "λ = {lambda}: not converged after max_iterations = {} steps (last margin μ = \
                 {margin:.6}, {rows} rows)",
                opts.max_iterations
            ),
            Failure::Operator(m) => format!("λ = {lambda}: {m}"),
        }
    }
}

/// `z_ref + s (S − z_ref)`.
pub(crate) fn scaled(set: &HPolytope, z_ref: &[f64], s: f64) -> HPolytope {
    let b = set
        .a
        .iter()
        .zip(&set.b)
        .map(|(h, g)| {
            let hz = dot(h, z_ref);
            hz + s * (g - hz)
        })
        .collect();
    HPolytope::new(set.a.clone(), b)
}

/// Smallest μ with `z_ref + s(inner − z_ref) ⊆ z_ref + μ(outer − z_ref)`, one support LP per row
/// of `outer`; `None` when z_ref is not in the interior of `outer` or an LP fails.
pub(crate) fn containment_margin(
    inner: &HPolytope,
    outer: &HPolytope,
    z_ref: &[f64],
) -> Option<f64> {
    let mut mu = 0.0f64;
    for (h, g) in outer.a.iter().zip(&outer.b) {
        let room = g - dot(h, z_ref);
        if room <= TERMINAL_ROW_IMPLIED * (1.0 + g.abs()) {
            return None;
        }
        let reach = inner.support(h)? - dot(h, z_ref);
        mu = mu.max(reach / room);
    }
    Some(mu)
}

/// The λ-contractive iteration for one λ.
fn iterate(
    state: &HPolytope,
    z_ref: &[f64],
    lambda: f64,
    pre: &mut PreSet<'_>,
    opts: &ControlInvariantOptions,
) -> Result<(HPolytope, f64, usize), Failure> {
    let mut current = state.normalized().remove_redundant(REGION_REDUNDANCY);
    let mut last_margin = f64::INFINITY;
    for step in 1..=opts.max_iterations {
        let target = scaled(&current, z_ref, lambda);
        let next = pre(&target)
            .map_err(Failure::Operator)?
            .ok_or(Failure::Empty { step })?
            .normalized()
            .remove_redundant(REGION_REDUNDANCY);
        if next.len() > opts.max_rows {
            return Err(Failure::Rows {
                step,
                rows: next.len(),
            });
        }
        if next.chebyshev_ball().is_none_or(|(_, r)| r <= 0.0) {
            return Err(Failure::Empty { step });
        }
        let margin = containment_margin(&target, &next, z_ref).ok_or(Failure::Empty { step })?;
        if margin <= MAX_MARGIN {
            return Ok((next, margin, step));
        }
        last_margin = margin;
        current = next;
    }
    Err(Failure::Iterations {
        margin: last_margin,
        rows: current.len(),
    })
}

/// The robust control-invariant set of `pre` inside `state`, about `z_ref`.
pub fn control_invariant_set(
    state: &HPolytope,
    z_ref: &[f64],
    pre: &mut PreSet<'_>,
    opts: &ControlInvariantOptions,
) -> Result<ControlInvariantSet, ControlInvariantError> {
    opts.validate()?;
    let lambdas: Vec<f64> = match opts.contraction {
        Some(l) => vec![l],
        None => AUTO_CONTRACTIONS.to_vec(),
    };
    let mut rejected = Vec::new();
    for &lambda in &lambdas {
        match iterate(state, z_ref, lambda, pre, opts) {
            Ok((set, margin, iterations)) => {
                let inradius = set.chebyshev_ball().map_or(0.0, |(_, r)| r);
                return Ok(ControlInvariantSet {
                    set,
                    contraction: lambda,
                    margin,
                    iterations,
                    rejected,
                    inradius,
                });
            }
            Err(Failure::Operator(m)) => return Err(ControlInvariantError::Operator(m)),
            Err(f) => rejected.push((lambda, f.describe(lambda, opts))),
        }
    }
    Err(ControlInvariantError::NotFound {
        tried: rejected.into_iter().map(|(_, m)| m).collect(),
    })
}

/// The outer iterates K_k(Z) = Pre^k(Z) (λ = 1) until two agree within the round-off of
/// [`MAX_MARGIN`] or `max_iterations` is reached: every iterate contains C∞. Returns the last
/// iterate and the number of steps.
pub(crate) fn outer_estimate(
    state: &HPolytope,
    z_ref: &[f64],
    pre: &mut PreSet<'_>,
    max_iterations: usize,
) -> Result<(HPolytope, usize), ControlInvariantError> {
    let mut current = state.normalized().remove_redundant(REGION_REDUNDANCY);
    for step in 1..=max_iterations {
        let Some(next) = pre(&current).map_err(ControlInvariantError::Operator)? else {
            return Err(ControlInvariantError::OuterEmpty { step });
        };
        let next = next.normalized().remove_redundant(REGION_REDUNDANCY);
        let done = containment_margin(&current, &next, z_ref)
            .is_some_and(|mu| mu <= 1.0 + (1.0 - MAX_MARGIN));
        current = next;
        if done {
            return Ok((current, step));
        }
    }
    Ok((current, max_iterations))
}

/// The set as row pairs |p_i (z − z_ref)| ≤ 1 when it is symmetric about z_ref (every row has
/// its negation with the same distance to z_ref, relative tolerance `tol`): the rows P0 of its
/// gauge ‖P0 (z − z_ref)‖∞, keeping the smaller distance of each pair. `None` otherwise.
pub(crate) fn symmetric_rows(set: &HPolytope, z_ref: &[f64], tol: f64) -> Option<Vec<Vec<f64>>> {
    let rows: Vec<(&Vec<f64>, f64)> = set
        .a
        .iter()
        .zip(&set.b)
        .map(|(h, g)| (h, g - dot(h, z_ref)))
        .collect();
    if rows.iter().any(|(_, room)| *room <= 0.0) {
        return None;
    }
    let mut used = vec![false; rows.len()];
    let mut p0 = Vec::new();
    for i in 0..rows.len() {
        if used[i] {
            continue;
        }
        let (h, room) = rows[i];
        let partner = (0..rows.len()).find(|&j| {
            !used[j]
                && j != i
                && h.iter().zip(rows[j].0).all(|(a, b)| (a + b).abs() <= tol)
                && (rows[j].1 - room).abs() <= tol * room.max(rows[j].1)
        })?;
        used[i] = true;
        used[partner] = true;
        let room = room.min(rows[partner].1);
        p0.push(h.iter().map(|v| v / room).collect());
    }
    Some(p0)
}

/// {z : |p_i (z − z_ref)| ≤ 1}, rows normalised, +p before −p.
pub(crate) fn pairs_set(p0: &[Vec<f64>], z_ref: &[f64]) -> HPolytope {
    let mut a = Vec::with_capacity(2 * p0.len());
    let mut b = Vec::with_capacity(2 * p0.len());
    for p in p0 {
        let n = p.iter().map(|v| v * v).sum::<f64>().sqrt();
        let unit: Vec<f64> = p.iter().map(|v| v / n).collect();
        let hz = dot(&unit, z_ref);
        b.push(hz + 1.0 / n);
        a.push(unit.clone());
        b.push(-hz + 1.0 / n);
        a.push(unit.iter().map(|v| -v).collect());
    }
    HPolytope::new(a, b)
}

/// Everything the control-invariant terminal step computed, for reports (the spec hash covers
/// the resulting `P` and `terminal_set` themselves).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlInvariantIngredients {
    /// The set T and how it was reached.
    pub set: ControlInvariantSet,
    /// The gauge weight, when `P = "lyapunov"` asked for it.
    pub weight: Option<GaugeWeight>,
    /// Vertices of T at which invariance was checked.
    pub vertices_checked: usize,
    /// The outer iterate K_k(Z) ⊇ C∞ and its k.
    pub outer: (HPolytope, usize),
    /// Shares of Z's bounding box covered by T, by the outer iterate and by Z.
    pub shares: [f64; 3],
}

impl ControlInvariantIngredients {
    /// One line for the build log.
    pub(crate) fn summary(&self) -> String {
        let s = &self.set;
        let mut out = format!(
            "terminal set: robust control invariant for the stage LP, λ = {} after {} steps \
             (successors within μ = {:.6} of it), {} rows, invariance checked at {} vertices; \
             {:.1} % of the state box, where C∞ ⊆ K_{}(Z) covers {:.1} % and Z {:.1} %",
            s.contraction,
            s.iterations,
            s.margin,
            s.set.len(),
            self.vertices_checked,
            100.0 * self.shares[0],
            self.outer.1,
            100.0 * self.shares[1],
            100.0 * self.shares[2],
        );
        for (_, why) in &s.rejected {
            out.push_str(&format!("; rejected {why}"));
        }
        if let Some(w) = &self.weight {
            out.push_str(&format!(
                "; P = {:?} = c/(1 − μ)·P0 (gauge of the set) with c = {:.4e}, μ = {:.6}",
                w.p, w.c, w.margin
            ));
        }
        out
    }
}

/// The least stage cost at a state with every successor in a set (`None` when no decision
/// reaches it), or why it could not be computed.
pub(crate) type StageCost<'a> = dyn FnMut(&[f64], &HPolytope) -> Result<Option<f64>, String> + 'a;

/// The terminal weight that fits a symmetric control-invariant set T = {‖P0 (z − z_ref)‖∞ ≤ 1}:
/// V_f(z) = ‖P (z − z_ref)‖∞ with P = c/(1 − μ)·P0, where every vertex of T has a decision
/// with stage cost ℓ ≤ c and successors in μ T. For the model without disturbance and with
/// (z_ref, u_ref) an equilibrium, the stage LP at s·x_v (s ∈ [0, 1], x_v a vertex, convex
/// combinations of vertices) has the decision s·Σα u_v, so the DP's value with terminal cost
/// V_f satisfies J_{N−1} ≤ ℓ + μ·c/(1 − μ) ≤ V_f on T: the terminal cost decreases.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeWeight {
    /// P = c/(1 − μ)·P0.
    pub p: Vec<Vec<f64>>,
    /// Largest least stage cost at a vertex of T.
    pub c: f64,
    /// μ used for the successors.
    pub margin: f64,
}

/// Fractions of the way from `margin` to 1 tried for the successors' set μ T: the vertex LPs are
/// feasible at μ = margin in exact arithmetic, a little room absorbs round-off, and the first
/// feasible μ gives the smallest c/(1 − μ).
const MARGIN_STEPS: [f64; 4] = [0.1, 0.3, 0.6, 0.9];

/// The weight of [`GaugeWeight`]; `vertices` are T's vertices.
pub(crate) fn gauge_weight(
    p0: &[Vec<f64>],
    z_ref: &[f64],
    vertices: &[Vec<f64>],
    margin: f64,
    cost: &mut StageCost<'_>,
) -> Result<GaugeWeight, ControlInvariantError> {
    let set = pairs_set(p0, z_ref);
    let mut last_failed = None;
    for step in MARGIN_STEPS {
        let mu = margin + step * (1.0 - margin);
        let target = scaled(&set, z_ref, mu);
        let mut c = 0.0f64;
        let mut feasible = true;
        for v in vertices {
            match cost(v, &target).map_err(ControlInvariantError::Operator)? {
                Some(l) => c = c.max(l),
                None => {
                    feasible = false;
                    last_failed = Some(v.clone());
                    break;
                }
            }
        }
        if feasible {
            let scale = c / (1.0 - mu);
            return Ok(GaugeWeight {
                p: p0
                    .iter()
                    .map(|r| r.iter().map(|x| x * scale).collect())
                    .collect(),
                c,
                margin: mu,
            });
        }
    }
    Err(ControlInvariantError::NoGaugeWeight {
        vertex: last_failed.unwrap_or_default(),
        margin: margin + MARGIN_STEPS[MARGIN_STEPS.len() - 1] * (1.0 - margin),
    })
}

/// The check after the computation: T ⊆ Z (a support LP per row of Z) and T ⊆ Pre(T) (the
/// stage LP with successors in T feasible at every vertex of T; T is convex and so is the set
/// of states with a feasible decision, so the vertices suffice). Returns the vertices checked.
pub(crate) fn check_invariant(
    set: &HPolytope,
    state: &HPolytope,
    vertices: &[Vec<f64>],
    cost: &mut StageCost<'_>,
) -> Result<usize, ControlInvariantError> {
    for (h, &bound) in state.a.iter().zip(&state.b) {
        let support = set.support(h).ok_or(ControlInvariantError::SupportLp)?;
        if support > bound + TERMINAL_ROW_IMPLIED * (1.0 + bound.abs()) {
            return Err(ControlInvariantError::LeavesStateSet { bound, support });
        }
    }
    for v in vertices {
        if cost(v, set)
            .map_err(ControlInvariantError::Operator)?
            .is_none()
        {
            return Err(ControlInvariantError::NotInvariant { vertex: v.clone() });
        }
    }
    Ok(vertices.len())
}

/// Fraction of the points of a regular grid on `bbox` (at most `max_points`, cell centres) that
/// lie in each of `sets`: the share of the state box a set covers, in any dimension.
pub(crate) fn box_shares(
    bbox: (&[f64], &[f64]),
    sets: &[&HPolytope],
    max_points: usize,
) -> Vec<f64> {
    let (lo, hi) = bbox;
    let n = lo.len().max(1);
    let per_axis = ((max_points as f64).powf(1.0 / n as f64).floor() as usize).max(1);
    let total = per_axis.pow(n as u32);
    let mut inside = vec![0usize; sets.len()];
    let mut x = vec![0.0; lo.len()];
    for k in 0..total {
        let mut rest = k;
        for i in 0..lo.len() {
            let cell = rest % per_axis;
            rest /= per_axis;
            x[i] = lo[i] + (hi[i] - lo[i]) * (cell as f64 + 0.5) / per_axis as f64;
        }
        for (count, set) in inside.iter_mut().zip(sets) {
            if set.contains(&x, 0.0) {
                *count += 1;
            }
        }
    }
    inside.iter().map(|&c| c as f64 / total as f64).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pre-set of x⁺ = a x + u + v, |u| ≤ 1, |v| ≤ w on the line, in Z = [−10, 10]:
    /// Pre([l, h]) = [(l + w − 1)/a, (h − w + 1)/a] ∩ Z (a > 0).
    fn scalar_pre(a: f64, w: f64) -> impl FnMut(&HPolytope) -> Result<Option<HPolytope>, String> {
        move |s: &HPolytope| {
            let mut hi = f64::INFINITY;
            let mut lo = f64::NEG_INFINITY;
            for (h, g) in s.a.iter().zip(&s.b) {
                if h[0] > 0.0 {
                    hi = hi.min(g / h[0]);
                } else {
                    lo = lo.max(g / h[0]);
                }
            }
            let (l, h) = ((lo + w - 1.0) / a, (hi - w + 1.0) / a);
            let (l, h) = (l.max(-10.0), h.min(10.0));
            Ok((l < h).then(|| HPolytope::from_box(&[l], &[h])))
        }
    }

    #[test]
    fn unstable_scalar_system_converges_to_its_maximal_contractive_interval() {
        // a = 2, w = 0.2: C∞ = {|x| ≤ (1 − w)/(a − 1)} = [−0.8, 0.8]; the λ-contractive set
        // is {|x| ≤ (1 − w)/(a − λ)}, reached in finitely many steps only for λ < 1.
        let z = HPolytope::from_box(&[-10.0], &[10.0]);
        let mut pre = scalar_pre(2.0, 0.2);
        let opts = ControlInvariantOptions {
            contraction: Some(0.9),
            ..Default::default()
        };
        let out = control_invariant_set(&z, &[0.0], &mut pre, &opts).unwrap();
        let hi = out.set.support(&[1.0]).unwrap();
        assert!(hi <= 0.8 + 1e-12 && hi > 0.7, "{hi}");
        // Invariance, from the operator itself: T ⊆ Pre(T).
        let again = pre(&out.set).unwrap().unwrap();
        assert!(containment_margin(&out.set, &again, &[0.0]).unwrap() <= 1.0 + 1e-12);
        assert!(out.margin < 1.0);
        let (outer, _) = outer_estimate(&z, &[0.0], &mut pre, 200).unwrap();
        assert!((outer.support(&[1.0]).unwrap() - 0.8).abs() < 1e-5);
    }

    #[test]
    fn a_disturbance_larger_than_the_input_admits_no_set() {
        let z = HPolytope::from_box(&[-10.0], &[10.0]);
        let mut pre = scalar_pre(2.0, 1.5);
        let err = control_invariant_set(&z, &[0.0], &mut pre, &Default::default()).unwrap_err();
        let err = err.to_string();
        assert!(err.contains("no longer contains z_ref"), "{err}");
    }

    #[test]
    fn budgets_are_reported_with_the_size_so_far() {
        let z = HPolytope::from_box(&[-10.0], &[10.0]);
        let mut pre = scalar_pre(2.0, 0.2);
        let opts = ControlInvariantOptions {
            contraction: Some(0.999),
            max_iterations: 2,
            ..Default::default()
        };
        let err = control_invariant_set(&z, &[0.0], &mut pre, &opts)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("max_iterations = 2") && err.contains("2 rows"),
            "{err}"
        );
    }

    #[test]
    fn symmetric_sets_give_their_gauge_rows() {
        let s = HPolytope::from_box(&[-1.0, -2.0], &[3.0, 2.0]);
        assert!(symmetric_rows(&s, &[0.0, 0.0], 1e-9).is_none());
        let p0 = symmetric_rows(&s, &[1.0, 0.0], 1e-9).unwrap();
        let back = pairs_set(&p0, &[1.0, 0.0]);
        for (d, want) in [([1.0, 0.0], 3.0), ([-1.0, 0.0], 1.0), ([0.0, 1.0], 2.0)] {
            assert!((back.support(&d).unwrap() - want).abs() < 1e-12);
        }
    }
}
