//! The law of each first-stage region: the interpolation of its vertices' decisions, except on
//! a thin simplex, which takes a neighbour's law (across a facet, or around a vertex) when that
//! law is feasible at its vertices and within the tolerance on it. A thin simplex on which no
//! neighbour's law holds keeps its own law, unless its inradius is below half the runtime's
//! membership tolerance: then it gets no region (see [`choose`]).
//!
//! Why: on a simplex of width w the barycentric coordinates change by 1/w per unit of ẑ, so the
//! interpolated law's gain is of order |v_i − v_j| / w. Inside the simplex it is exact, but the
//! runtime applies it wherever ẑ is within its membership tolerance of the rows, and the
//! certificate reads the vertices back from the rows: both amplify round-off by 1/w. A fat
//! neighbour's law, extended over the thin simplex, changes by its own small gain only.

use super::lp::{excess_by_planes, Lps, Plane};
use super::{Envelope, EnvelopeError, EnvelopeOptions, Interpolation};
use crate::dense::dot;
use crate::mplp::approximate::FitVertex;
use crate::mplp::{Mplp, RowScreening};

/// A simplex is thin when its smallest height is below this fraction of its longest edge.
pub(super) const THIN: f64 = 1e-3;
/// A simplex is flat when its smallest height is below this fraction of its longest edge: its
/// vertices are coplanar up to round-off, its rows nearly parallel, and it holds no point
/// farther than that from its neighbours, which the runtime's membership tolerance covers.
/// It gets no region.
const FLAT: f64 = 1e-9;
/// A thin simplex whose inradius is below this fraction of the runtime's membership
/// tolerance ([`EnvelopeOptions::membership_tolerance`], in ẑ units) and on which no
/// neighbour's law holds gets no region.
pub(super) const SLIVER_INRADIUS: f64 = 0.5;
/// Simplices whose law a thin simplex tries (facet neighbours first, with repeats).
const STAR_CANDIDATES: usize = 24;
/// A neighbour's law holds at a vertex when no row (scaled by its largest coefficient, at
/// least 1) is violated by more than this: the LP's own primal accuracy.
const LAW_FEASIBLE: f64 = 1e-9;

/// An affine law with its value function.
#[derive(Clone, Debug)]
pub(super) struct Law {
    pub gain: Vec<Vec<f64>>,
    pub offset: Vec<f64>,
    pub value_a: Vec<f64>,
    pub value_b: f64,
}

impl Law {
    pub(super) fn decision(&self, z: &[f64]) -> Vec<f64> {
        self.gain
            .iter()
            .zip(&self.offset)
            .map(|(g, o)| dot(g, z) + o)
            .collect()
    }
}

/// The interpolated law of simplex `s`.
pub(super) fn interpolated(env: &Envelope, s: &[usize], interp: &Interpolation) -> Law {
    let n = env.points[0].len();
    let nv = env.decisions[0].len();
    let mut gain = vec![vec![0.0; n]; nv];
    let mut offset = vec![0.0; nv];
    for (row, &i) in interp.lambda.iter().zip(s) {
        for (q, vq) in env.decisions[i].iter().enumerate() {
            for (g, l) in gain[q].iter_mut().zip(&row[..n]) {
                *g += vq * l;
            }
            offset[q] += vq * row[n];
        }
    }
    // The offsets are set at the vertices' barycentre, where the law is the mean of their
    // decisions: through the barycentric inverse they carry its cancellation, of order
    // ε·|ẑ|/height, and on a thin simplex whose vertices all sit on an input bound the
    // interpolated input came out 1 + 1e-9, past the bound at the region's centre.
    let centre: Vec<f64> = (0..n)
        .map(|k| s.iter().map(|&i| env.points[i][k]).sum::<f64>() / s.len() as f64)
        .collect();
    for (q, (o, g)) in offset.iter_mut().zip(&gain).enumerate() {
        let mean = s.iter().map(|&i| env.decisions[i][q]).sum::<f64>() / s.len() as f64;
        *o = mean - dot(g, &centre);
    }
    Law {
        gain,
        offset,
        value_a: interp.value_a.clone(),
        value_b: interp.value_b,
    }
}

/// The inradius of the simplex with barycentric rows `lambda`: 1 / Σ_k ‖∇λ_k‖.
pub(super) fn inradius(interp: &Interpolation, n: usize) -> f64 {
    1.0 / interp
        .lambda
        .iter()
        .map(|row| dot(&row[..n], &row[..n]).sqrt())
        .sum::<f64>()
}

/// Smallest height over longest edge of the simplex with barycentric rows `lambda`: the
/// height opposite vertex k is 1/‖∇λ_k‖.
pub(super) fn thinness(env: &Envelope, s: &[usize], interp: &Interpolation) -> f64 {
    let n = env.points[0].len();
    let height = interp
        .lambda
        .iter()
        .map(|row| 1.0 / dot(&row[..n], &row[..n]).sqrt())
        .fold(f64::INFINITY, f64::min);
    let mut edge = 0.0f64;
    for (k, &i) in s.iter().enumerate() {
        for &j in &s[k + 1..] {
            let d: f64 = env.points[i]
                .iter()
                .zip(&env.points[j])
                .map(|(a, b)| (a - b).powi(2))
                .sum();
            edge = edge.max(d.sqrt());
        }
    }
    height / edge
}

/// How a law is tested on a simplex: against the samples' values, the mpLP's rows at the
/// vertices, the lower planes of J around them, and last the excess LP by row generation.
pub(super) struct LawTest<'a> {
    env: &'a Envelope,
    lps: Lps<'a>,
    p: &'a Mplp,
    tolerance: (f64, f64),
    /// The samples on a common simplex with each sample (whose planes bound J around it).
    next: Vec<Vec<usize>>,
    /// The rows a law's fit starts from at each sample ([`fit_start`]).
    fit_start: Vec<Vec<usize>>,
}

/// Rows per decision variable a law's fit starts from at each vertex.
const FIT_START_PER_DECISION: usize = 2;

/// At most `most` of a sample's near-active rows, evenly spread over them: where a law's fit
/// starts at that sample. A sample on a degenerate face has tens of thousands of rows near
/// active (the Pólya rows of one constraint touch together), and the fit's LP over all of them
/// took seconds; the row generation adds whichever rows the fitted law violates.
fn fit_start(active: &[usize], most: usize) -> Vec<usize> {
    if active.len() <= most {
        return active.to_vec();
    }
    let step = active.len().div_ceil(most);
    active.iter().copied().step_by(step).collect()
}

impl<'a> LawTest<'a> {
    pub(super) fn new(
        env: &'a Envelope,
        p: &'a Mplp,
        screening: Option<&RowScreening>,
        options: &EnvelopeOptions,
    ) -> Result<Self, EnvelopeError> {
        let next = env.samples_around();
        Ok(Self {
            env,
            lps: Lps::new(p, screening)?,
            p,
            tolerance: (options.tolerance_abs, options.tolerance_rel),
            next,
            fit_start: env
                .active
                .iter()
                .map(|a| fit_start(a, FIT_START_PER_DECISION * p.c.len()))
                .collect(),
        })
    }

    /// Whether `law` is feasible at every vertex of `s` and its cost within the tolerance on
    /// `s`: the excess LP over the vertices with the law's values (the law is affine, so its
    /// cost is the interpolation of those values). Cheap tests first: a vertex where the
    /// law's cost is already beyond the tolerance refuses it (the excess is at least that),
    /// an excess bound from the lower planes of J within the tolerance accepts it (it is at
    /// least the excess).
    pub(super) fn holds(&self, s: &[usize], law: &Law) -> bool {
        let env = self.env;
        let (a, r) = self.tolerance;
        let mut values = Vec::with_capacity(s.len());
        let mut decisions = Vec::with_capacity(s.len());
        for &i in s {
            let v = law.decision(&env.points[i]);
            let cost = dot(&self.p.c, &v);
            let j = env.values[i];
            if cost - j - a.max(r * j) > 0.0 {
                return false;
            }
            values.push(cost);
            decisions.push(v);
        }
        for (&i, v) in s.iter().zip(&decisions) {
            if !self.lps.feasible(v, &env.points[i], LAW_FEASIBLE) {
                return false;
            }
        }
        let z: Vec<Vec<f64>> = s.iter().map(|&i| env.points[i].clone()).collect();
        let mut around: Vec<usize> = s
            .iter()
            .flat_map(|&i| self.next[i].iter().copied())
            .collect();
        around.sort_unstable();
        around.dedup();
        let planes: Vec<&Plane> = around
            .iter()
            .filter_map(|&i| env.planes[i].as_ref())
            .collect();
        if excess_by_planes(&z, &values, &planes, a, r).is_some_and(|(e, _)| e <= 0.0) {
            return true;
        }
        let mut hint: Vec<usize> = s
            .iter()
            .flat_map(|&i| env.active[i].iter().copied())
            .collect();
        hint.sort_unstable();
        hint.dedup();
        matches!(self.lps.excess(&z, &values, a, r, &hint), Ok(Some((e, _))) if e <= 0.0)
    }
}

impl LawTest<'_> {
    /// A law fitted to the samples `ids`: feasible at each, with its cost within the tolerance
    /// of the sample's value there, at the least total cost ([`Lps::fit_law`]); whether it
    /// holds on their hull is [`Self::holds`]'s to say.
    pub(super) fn fit(&self, ids: &[usize]) -> Option<Law> {
        let env = self.env;
        let (a, r) = self.tolerance;
        let vertices: Vec<FitVertex<'_>> = ids
            .iter()
            .map(|&i| FitVertex {
                x: &env.points[i],
                cost_bound: env.values[i] + a.max(r * env.values[i]),
                active: &self.fit_start[i],
            })
            .collect();
        let fitted = self.lps.fit_law(&vertices)?;
        Some(Law {
            gain: fitted.gain,
            offset: fitted.offset,
            value_a: fitted.value_a,
            value_b: fitted.value_b,
        })
    }
}

/// The facets of simplex `s` (its vertices without one, in the order of the vertex left out).
fn facets_of(s: &[usize]) -> impl Iterator<Item = Vec<usize>> + '_ {
    (0..s.len()).map(move |skip| {
        s.iter()
            .enumerate()
            .filter(|&(q, _)| q != skip)
            .map(|(_, &v)| v)
            .collect()
    })
}

/// The law of every simplex (None for a degenerate or flat one): interpolated, or on a thin simplex
/// the first neighbour's (across its facets in order) that is not thin and holds there.
pub(super) fn choose(
    env: &Envelope,
    interpolations: &[Option<Interpolation>],
    test: &LawTest<'_>,
    options: &EnvelopeOptions,
) -> Vec<Option<Law>> {
    let sliver_inradius = SLIVER_INRADIUS * options.membership_tolerance;
    use rayon::prelude::*;
    let mut by_facet: std::collections::BTreeMap<Vec<usize>, Vec<usize>> = Default::default();
    for (k, s) in env.simplices.iter().enumerate() {
        for facet in facets_of(s) {
            by_facet.entry(facet).or_default().push(k);
        }
    }
    let mut by_vertex: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (k, s) in env.simplices.iter().enumerate() {
        for &v in s {
            by_vertex.entry(v).or_default().push(k);
        }
    }
    let thin: Vec<bool> = env
        .simplices
        .iter()
        .zip(interpolations)
        .map(|(s, i)| i.as_ref().is_some_and(|i| thinness(env, s, i) < THIN))
        .collect();
    let own: Vec<Option<Law>> = env
        .simplices
        .iter()
        .zip(interpolations)
        .map(|(s, i)| i.as_ref().map(|i| interpolated(env, s, i)))
        .collect();
    (0..env.simplices.len())
        .into_par_iter()
        .map(|k| {
            let mine = own[k].clone()?;
            let s = &env.simplices[k];
            if interpolations[k]
                .as_ref()
                .is_some_and(|i| thinness(env, s, i) < FLAT)
            {
                return None;
            }
            if !thin[k] {
                return Some(mine);
            }
            // The neighbours across its facets first, then the other simplices around its
            // vertices, most shared vertices first.
            let mut candidates: Vec<(usize, usize)> = Vec::new();
            for facet in facets_of(s) {
                for &other in &by_facet[&facet] {
                    candidates.push((0, other));
                }
            }
            let mut around: Vec<usize> = s
                .iter()
                .flat_map(|v| by_vertex[v].iter().copied())
                .collect();
            around.sort_unstable();
            for group in around.chunk_by(|a, b| a == b) {
                candidates.push((s.len() + 1 - group.len(), group[0]));
            }
            candidates.sort_unstable();
            // Each test reads every row of the LP at the vertices (and may solve an excess
            // LP): the facet neighbours and the few simplices sharing most vertices.
            candidates.truncate(STAR_CANDIDATES);
            let mut tried = std::collections::BTreeSet::new();
            for (_, other) in candidates {
                if other == k || thin[other] || !tried.insert(other) {
                    continue;
                }
                if let Some(law) = &own[other] {
                    if test.holds(s, law) {
                        return Some(law.clone());
                    }
                }
            }
            // No neighbour's law holds. A sliver narrower than the runtime's membership
            // tolerance gets no region: its own law's gain is of order 1/height, and the table's
            // gain·ẑ + offset then loses about ε·|ẑ|/height to cancellation (its input was
            // infeasible at its centre on the three-state target shape, inradius 3.4e-8); every
            // point of it is within its inradius of a facet it shares with a neighbour, whose
            // region the runtime extends that far.
            let sliver = interpolations[k]
                .as_ref()
                .is_some_and(|i| inradius(i, s.len() - 1) < sliver_inradius);
            (!sliver).then_some(mine)
        })
        .collect()
}
