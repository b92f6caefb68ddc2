//! Merging accepted triangles into convex polygons that share one affine law.
//!
//! A triangle's law (the interpolation of its vertices' decisions) is affine in x, so it
//! extends beyond the triangle. Extended across an edge (p, q) to the neighbouring triangle
//! T = (q, p, d) it is
//! - feasible on T when it is feasible at d: it is feasible at p and q already, and the LP's
//!   feasible set is convex jointly in (x, v), so feasibility at T's vertices is feasibility
//!   on T;
//! - within tolerance on T when T's excess LP, with the law's (affine) cost at T's vertices
//!   in place of the samples' values, is ≤ 0 (the same LP and test as a triangle's).
//!
//! A region grows from a seed triangle, largest area first, by neighbours that pass both
//! tests and keep it convex; then the next unassigned triangle seeds a region. Every region
//! is thus a convex union of accepted triangles on each of which its law is feasible and
//! within tolerance: the certificate of the construction holds region by region. The
//! approximate value is no longer the (convex) lower envelope but a discontinuous
//! piecewise-affine function within the same bound. Triangles not within tolerance (a
//! reached budget) are kept as they are.

use std::collections::{BTreeMap, BTreeSet};

use super::Triangulation;
use super::{
    cross, AffineLaw, ApproximationError, ApproximationOptions, Bound, FlatRows, GroupedRows,
    LawAt, Lp, RowMap, RETRY_PIVOT_TOL, RETRY_REFACTOR_EVERY,
};
use crate::lp::simplex::SimplexOptions;
use crate::tolerances::APPROXIMATE_LAW_EXTENSION;

/// A region of the approximate solution: a convex polygon and its law.
pub(super) struct MergedRegion {
    /// Vertices, counter-clockwise, without collinear ones.
    pub ring: Vec<[f64; 2]>,
    pub law: AffineLaw,
}

/// Sine of the turn below which a polygon vertex counts as collinear: kept while growing
/// (every ring edge stays a triangle edge, so neighbours are found by edge), dropped from the
/// region's rows.
const COLLINEAR_SINE: f64 = 1e-9;

/// Sine of the turn at (a, b, c): positive for a left (convex, counter-clockwise) turn.
fn turn_sine(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let l1 = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let l2 = ((c[0] - b[0]).powi(2) + (c[1] - b[1]).powi(2)).sqrt();
    cross(a, b, c) / (l1 * l2)
}

fn sorted(t: [usize; 3]) -> [usize; 3] {
    let mut k = t;
    k.sort_unstable();
    k
}

/// The mpLP's rows `g v <= w + s x` with their scales (largest coefficient, at least 1, as
/// the certificate scales them), computed once for every feasibility test of the merge, and
/// the row groups of the screening when they are known.
pub(super) struct ScaledRows<'a> {
    rows: &'a FlatRows,
    screen: Option<&'a GroupedRows>,
}

impl<'a> ScaledRows<'a> {
    pub(super) fn new(rows: &'a FlatRows, screen: Option<&'a GroupedRows>) -> Self {
        Self { rows, screen }
    }

    /// Scaled residual of row i at (x, v): positive when violated.
    fn residual(&self, i: usize, v: &[f64], x: &[f64]) -> f64 {
        self.rows.residual(i, v, x) / self.rows.scale[i]
    }

    /// Calls `f(row, residual)` for the rows whose scaled residual at (v, x) exceeds
    /// `above` (≥ 0), in order, while `f` returns true. The rows of a group whose generators
    /// all hold at (v, x) are not read: each is a nonnegative combination of them with a
    /// looser constant ([`RowScreening`](crate::mplp::RowScreening)), so it holds too (its
    /// residual is ≤ 0 up to round-off, far below any `above` used here).
    fn violated(&self, v: &[f64], x: &[f64], above: f64, mut f: impl FnMut(usize, f64) -> bool) {
        let mut rows = |range: std::ops::Range<usize>| {
            range.into_iter().all(|i| {
                let r = self.residual(i, v, x);
                r <= above || f(i, r)
            })
        };
        let Some(screen) = self.screen else {
            rows(0..self.rows.len());
            return;
        };
        for (range, group) in &screen.runs {
            let holds = group.is_some_and(|k| screen.holds(k, v, x));
            if !holds && !rows(range.clone()) {
                return;
            }
        }
    }

    /// Whether some row is violated by more than `above` (≥ 0) at (v, x).
    fn violates(&self, v: &[f64], x: &[f64], above: f64) -> bool {
        let mut found = false;
        self.violated(v, x, above, |_, _| {
            found = true;
            false
        });
        found
    }
}

/// A region under construction: a counter-clockwise ring of sample indices (collinear ones
/// kept, so every ring edge is a triangle edge), its triangles and its law.
struct Group {
    ring: Vec<usize>,
    triangles: Vec<[usize; 3]>,
    law: usize,
    /// Changes whenever the group grows: refusals are remembered per (law, version).
    version: usize,
    area: f64,
    /// A triangle not within tolerance (a reached budget): neither grows nor is absorbed.
    frozen: bool,
    alive: bool,
}

/// The regions: the triangles of `tri` merged as described in the module documentation.
/// Sweeps over the regions, largest first, let each absorb neighbours (triangles or regions)
/// on which its law is feasible and within tolerance and whose union with it is convex,
/// until a sweep merges nothing.
pub(super) fn merge_triangles(
    lp: &mut Lp<'_>,
    tri: &Triangulation,
    cache: &BTreeMap<[usize; 3], Bound>,
    options: &ApproximationOptions,
) -> Result<Vec<MergedRegion>, ApproximationError> {
    let x = |k: usize| tri.x[k];
    let scaled = ScaledRows::new(lp.rows, lp.screen);
    let mut laws = Vec::new();
    let mut groups = Vec::new();
    let mut owner: BTreeMap<[usize; 3], usize> = BTreeMap::new();
    for t in tri.live() {
        owner.insert(sorted(t), groups.len());
        groups.push(Group {
            ring: t.to_vec(),
            triangles: vec![t],
            law: laws.len(),
            version: groups.len(),
            area: cross(x(t[0]), x(t[1]), x(t[2])) / 2.0,
            frozen: cache[&sorted(t)].excess > 0.0,
            alive: true,
        });
        laws.push(AffineLaw::interpolate(tri, t));
    }
    let mut next_version = groups.len();
    // (law, version of the neighbour) whose extension failed; (group, group) whose fit failed.
    let mut refused: BTreeSet<(usize, usize)> = BTreeSet::new();
    let mut fit_refused: BTreeSet<(usize, usize)> = BTreeSet::new();
    // The group across ring edge (a, b) of group `g`, if any.
    let across = |owner: &BTreeMap<[usize; 3], usize>, a: usize, b: usize| {
        let id = *tri.edge.get(&(b, a))?;
        owner.get(&sorted(tri.tris[id]?)).copied()
    };
    loop {
        let mut order: Vec<usize> = (0..groups.len())
            .filter(|&g| groups[g].alive && !groups[g].frozen)
            .collect();
        order.sort_by(|&a, &b| {
            groups[b]
                .area
                .partial_cmp(&groups[a].area)
                .expect("finite areas")
                .then(a.cmp(&b))
        });
        let mut merged_any = false;
        for g in order {
            if !groups[g].alive {
                continue;
            }
            'grow: loop {
                let ring = groups[g].ring.clone();
                let m = ring.len();
                // Extensions first (they keep the law, so what was refused stays refused),
                // then fits (each changes the law).
                for fit in [false, true] {
                    for e in 0..m {
                        let Some(h) = across(&owner, ring[e], ring[(e + 1) % m]) else {
                            continue; // an edge of X
                        };
                        let law = groups[g].law;
                        if h == g || groups[h].frozen {
                            continue;
                        }
                        let tried = if fit {
                            fit_refused.contains(&(g, h))
                        } else {
                            refused.contains(&(law, groups[h].version))
                        };
                        if tried {
                            continue;
                        }
                        let Some(union) = union_ring(&ring, &groups[h].ring, |a, b| {
                            across(&owner, a, b) == Some(h)
                        }) else {
                            continue;
                        };
                        let n = union.len();
                        let convex = (0..n).all(|i| {
                            turn_sine(
                                x(union[(i + n - 1) % n]),
                                x(union[i]),
                                x(union[(i + 1) % n]),
                            ) >= -COLLINEAR_SINE
                        });
                        if !convex {
                            continue; // may turn convex as either grows elsewhere: not remembered
                        }
                        if fit {
                            // The fit is feasible at every vertex of the union. No law is
                            // feasible on a union that contains this one either, so a refusal
                            // stands for the pair whatever either absorbs later.
                            let fitted = fit_law(lp, &scaled, &union, tri, options)?;
                            match fitted {
                                Some(fitted)
                                    if law_holds(
                                        lp,
                                        &scaled,
                                        &fitted,
                                        Polygon {
                                            ring: &union,
                                            triangles: [&groups[g].triangles, &groups[h].triangles],
                                        },
                                        &union,
                                        tri,
                                        cache,
                                        options,
                                    )? =>
                                {
                                    groups[g].law = laws.len();
                                    laws.push(fitted);
                                }
                                _ => {
                                    fit_refused.insert((g, h));
                                    continue;
                                }
                            }
                        } else {
                            // The law is feasible at g's vertices: only h's others are tested.
                            let holds = law_holds(
                                lp,
                                &scaled,
                                &laws[law],
                                Polygon {
                                    ring: &groups[h].ring,
                                    triangles: [&groups[h].triangles, &[]],
                                },
                                &ring,
                                tri,
                                cache,
                                options,
                            )?;
                            if !holds {
                                refused.insert((law, groups[h].version));
                                continue;
                            }
                        }
                        let absorbed = std::mem::take(&mut groups[h].triangles);
                        for t in &absorbed {
                            owner.insert(sorted(*t), g);
                        }
                        let area = groups[h].area;
                        groups[h].alive = false;
                        let gr = &mut groups[g];
                        gr.triangles.extend(absorbed);
                        gr.ring = union;
                        gr.area += area;
                        gr.version = next_version;
                        next_version += 1;
                        merged_any = true;
                        continue 'grow;
                    }
                }
                break;
            }
        }
        if !merged_any {
            break;
        }
    }
    Ok(groups
        .into_iter()
        .filter(|g| g.alive)
        .map(|g| MergedRegion {
            ring: drop_collinear(g.ring.iter().map(|&k| tri.x[k]).collect()),
            law: laws[g.law].clone(),
        })
        .collect())
}

/// A convex polygon of the merge: its ring of samples and its triangles (in up to two
/// lists, a region's and its neighbour's).
struct Polygon<'a> {
    ring: &'a [usize],
    triangles: [&'a [[usize; 3]]; 2],
}

/// Whether `law`, feasible at the vertices of the convex polygon `poly` that are in
/// `checked`, is feasible at its others too (hence on the polygon) and within tolerance on
/// it: its excess LP with the law's values is ≤ 0. Two bounds on that LP's maximum, from
/// the triangles' own excess LPs (`cache`), decide it without solving it when they can:
/// - on a triangle T, the law's cost ℓ exceeds the envelope E (affine there) by at most
///   d_T = max over T's vertices of ℓ − J, so its excess ℓ − J* − max(a, r·J*) is at most
///   d_T plus T's excess: when that is ≤ 0 on every triangle, the polygon's excess is ≤ 0;
/// - at a vertex x_k of a triangle, the excess is at least ℓ(x_k) − J_k − max(a, r·J_k)
///   (J_k is the optimum there): when that is > 0, the polygon's excess is > 0.
#[allow(clippy::too_many_arguments)]
fn law_holds(
    lp: &mut Lp<'_>,
    rows: &ScaledRows<'_>,
    law: &AffineLaw,
    poly: Polygon<'_>,
    checked: &[usize],
    tri: &Triangulation,
    cache: &BTreeMap<[usize; 3], Bound>,
    options: &ApproximationOptions,
) -> Result<bool, ApproximationError> {
    let infeasible = poly.ring.iter().filter(|k| !checked.contains(k)).any(|&k| {
        let c = tri.x[k];
        rows.violates(&law.decision(c), &c, APPROXIMATE_LAW_EXTENSION)
    });
    if infeasible {
        return Ok(false);
    }
    let (a, r) = (options.tolerance_abs, options.tolerance_rel);
    let above = |k: usize| law.value(tri.x[k]) - tri.j[k];
    let mut bounded = true;
    for t in poly.triangles.iter().flat_map(|list| list.iter()) {
        if t.iter().any(|&k| above(k) - a.max(r * tri.j[k]) > 0.0) {
            return Ok(false);
        }
        let d = t
            .iter()
            .map(|&k| above(k))
            .fold(f64::NEG_INFINITY, f64::max);
        bounded &= d + cache[&sorted(*t)].excess <= 0.0;
    }
    if bounded {
        return Ok(true);
    }
    let corners: Vec<[f64; 2]> = poly.ring.iter().map(|&k| tri.x[k]).collect();
    let values: Vec<f64> = corners.iter().map(|&c| law.value(c)).collect();
    // An LP that fails numerically (twice, see `Lp::solve`) proves nothing: no merge, counted.
    match lp.excess(&corners, &values, a, r, &tri.hint(poly.ring)) {
        Ok(found) => Ok(found.is_some_and(|(excess, _, _)| excess <= 0.0)),
        Err(ApproximationError::Lp(_)) => {
            lp.failures += 1;
            Ok(false)
        }
        Err(e) => Err(e),
    }
}

/// Rows added per vertex and round to the fit's relaxed LP (the most violated first).
const FIT_ROWS_PER_ROUND: usize = 16;
/// Rounds after which a fit that still violates a row is given up (no merge).
const FIT_MAX_ROUNDS: usize = 40;

/// An affine law `v(x) = F x + g` feasible at every vertex of the ring `union` (hence on it)
/// at the least total cost at those vertices, within the tolerance at each ([`fit_law_at`]).
fn fit_law(
    lp: &mut Lp<'_>,
    scaled: &ScaledRows<'_>,
    union: &[usize],
    tri: &Triangulation,
    options: &ApproximationOptions,
) -> Result<Option<AffineLaw>, ApproximationError> {
    let (tolerance_abs, tolerance_rel) = (options.tolerance_abs, options.tolerance_rel);
    let vertices: Vec<FitVertex<'_>> = union
        .iter()
        .map(|&k| FitVertex {
            x: &tri.x[k],
            cost_bound: tri.j[k] + tolerance_abs.max(tolerance_rel * tri.j[k]),
            active: &tri.active[k],
        })
        .collect();
    Ok(fit_law_at(lp, scaled, &vertices)?.map(|fitted| AffineLaw {
        gain: fitted.gain,
        offset: fitted.offset,
        value_a: fitted.value_a,
        value_b: fitted.value_b,
    }))
}

/// A vertex of a law's fit: its point, the largest cost the law may have there, and the rows
/// near active at its sample's decision (where the row generation starts).
pub(in crate::mplp) struct FitVertex<'a> {
    pub x: &'a [f64],
    pub cost_bound: f64,
    pub active: &'a [usize],
}

/// A fitted law `v(x) = F x + g` (one row of F per decision) and its cost `q'x + q0`.
pub(in crate::mplp) struct FittedLaw {
    pub gain: Vec<Vec<f64>>,
    pub offset: Vec<f64>,
    pub value_a: Vec<f64>,
    pub value_b: f64,
}

/// An affine law feasible at every vertex (hence on their convex hull), with cost at most
/// each vertex's `cost_bound` there, at the least total cost at the vertices: the LP in
/// (F, g) with the mpLP's rows at every vertex, solved by row generation, in any number of
/// parameters. It starts from the rows active at each vertex's sample decision (they hold
/// its optimality certificate, so the relaxed LP is bounded), adds the most violated rows of
/// the current law and solves again, until the law violates no row
/// ([`APPROXIMATE_LAW_EXTENSION`]`/10`). A relaxed LP that is infeasible shows that no such
/// law exists. None when there is none, or when the rounds run out.
pub(super) fn fit_law_at(
    lp: &mut Lp<'_>,
    scaled: &ScaledRows<'_>,
    vertices: &[FitVertex<'_>],
) -> Result<Option<FittedLaw>, ApproximationError> {
    let mp = lp.p;
    let nv = mp.c.len();
    let n = vertices.first().map_or(0, |v| v.x.len());
    let width = n + 1;
    // Columns: F[k][0..n], g[k] for each decision k.
    let mut c = vec![0.0; width * nv];
    for vertex in vertices {
        for (i, ci) in mp.c.iter().enumerate() {
            for (d, xd) in vertex.x.iter().enumerate() {
                c[width * i + d] += ci * xd;
            }
            c[width * i + n] += ci;
        }
    }
    let mut chosen: BTreeSet<(usize, usize)> = BTreeSet::new();
    for (b, vertex) in vertices.iter().enumerate() {
        chosen.extend(vertex.active.iter().map(|&i| (b, i)));
    }
    let mut careful = false;
    for _ in 0..FIT_MAX_ROUNDS {
        let (mut rows, mut h): (Vec<Vec<f64>>, Vec<f64>) = chosen
            .iter()
            .map(|&(b, i)| {
                let map = LawAt(vertices[b].x);
                let mut row = Vec::with_capacity(width * nv);
                map.row(&mp.g[i], &mp.s[i], &mut row);
                (row, map.rhs(mp.w[i], &mp.s[i]))
            })
            .unzip();
        // The tolerance at every vertex, c'v(x_k) <= its bound: necessary for the excess test
        // that follows, so a law that cannot meet it is not fitted.
        for vertex in vertices {
            let mut row = Vec::with_capacity(width * nv);
            for &ci in &mp.c {
                row.extend(vertex.x.iter().map(|&xd| ci * xd));
                row.push(ci);
            }
            rows.push(row);
            h.push(vertex.cost_bound);
        }
        // A numerical failure only means no merge here, not a failed build (counted).
        let normal = lp.settings;
        if careful {
            lp.settings = SimplexOptions {
                pivot_tol: RETRY_PIVOT_TOL,
                refactor_every: RETRY_REFACTOR_EVERY,
                ..normal
            };
        }
        let solved = lp.solve(&c, &rows, &h);
        lp.settings = normal;
        let y = match solved {
            Ok(Some(y)) => y,
            Ok(None) => return Ok(None),
            Err(_) => {
                lp.failures += 1;
                return Ok(None);
            }
        };
        let law = law_of(mp, &y, n);
        let mut added = false;
        let mut inaccurate = false;
        for (b, vertex) in vertices.iter().enumerate() {
            let v: Vec<f64> = law
                .gain
                .iter()
                .zip(&law.offset)
                .map(|(g, o)| {
                    g.iter()
                        .zip(vertex.x)
                        .fold(0.0, |acc, (gd, xd)| acc + gd * xd)
                        + o
                })
                .collect();
            let mut worst: Vec<(f64, usize)> = Vec::new();
            scaled.violated(&v, vertex.x, APPROXIMATE_LAW_EXTENSION / 10.0, |i, r| {
                if !chosen.contains(&(b, i)) {
                    worst.push((r, i));
                } else if r > APPROXIMATE_LAW_EXTENSION {
                    inaccurate = true;
                }
                true
            });
            let most = |a: &(f64, usize), b: &(f64, usize)| {
                b.0.partial_cmp(&a.0).expect("finite").then(a.1.cmp(&b.1))
            };
            if worst.len() > FIT_ROWS_PER_ROUND {
                worst.select_nth_unstable_by(FIT_ROWS_PER_ROUND, most);
                worst.truncate(FIT_ROWS_PER_ROUND);
            }
            for &(_, i) in &worst {
                chosen.insert((b, i));
                added = true;
            }
        }
        if inaccurate {
            // The relaxed LP's optimum violates one of its own rows: a simplex answer
            // inaccurate beyond its tolerance. Solved again with the careful settings of
            // `Lp::solve`'s second attempt; if that is inaccurate too, no merge is made
            // (counted as a failure).
            if careful {
                lp.failures += 1;
                return Ok(None);
            }
            careful = true;
            continue;
        }
        if !added {
            return Ok(Some(law));
        }
    }
    Ok(None)
}

/// The law of the fit's solution `y` (F[k][0..n], g[k] per decision k) and its cost.
fn law_of(mp: &crate::mplp::Mplp, y: &[f64], n: usize) -> FittedLaw {
    let nv = mp.c.len();
    let width = n + 1;
    let gain: Vec<Vec<f64>> = (0..nv)
        .map(|i| y[width * i..width * i + n].to_vec())
        .collect();
    let offset: Vec<f64> = (0..nv).map(|i| y[width * i + n]).collect();
    let value_a = (0..n)
        .map(|d| (0..nv).map(|i| mp.c[i] * gain[i][d]).sum())
        .collect();
    let value_b = (0..nv).map(|i| mp.c[i] * offset[i]).sum();
    FittedLaw {
        gain,
        offset,
        value_a,
        value_b,
    }
}

/// The ring of the union of two counter-clockwise rings `g` and `h` whose common boundary is
/// the chain of `g`'s edges (a, b) with `shared(a, b)`; None unless that chain is one run
/// that leaves part of `g`'s boundary free.
fn union_ring(
    g: &[usize],
    h: &[usize],
    shared: impl Fn(usize, usize) -> bool,
) -> Option<Vec<usize>> {
    let m = g.len();
    let is_shared: Vec<bool> = (0..m).map(|i| shared(g[i], g[(i + 1) % m])).collect();
    let count = is_shared.iter().filter(|&&s| s).count();
    if count == 0 || count == m {
        return None;
    }
    // The run of shared edges: it starts after a free edge.
    let start = (0..m).find(|&i| is_shared[i] && !is_shared[(i + m - 1) % m])?;
    if (0..count).any(|k| !is_shared[(start + k) % m]) {
        return None; // more than one run
    }
    let (s, e) = (g[start], g[(start + count) % m]);
    // g from e forward to s, then h after s up to (excluding) e.
    let mut out: Vec<usize> = (0..=m - count)
        .map(|k| g[(start + count + k) % m])
        .collect();
    debug_assert_eq!(*out.last().expect("non-empty"), s);
    let hs = h.iter().position(|&v| v == s)?;
    let n = h.len();
    for k in 1..n {
        let v = h[(hs + k) % n];
        if v == e {
            return Some(out);
        }
        if out.contains(&v) {
            return None;
        }
        out.push(v);
    }
    None
}

/// `ring` without its collinear vertices.
fn drop_collinear(mut ring: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let mut i = 0;
    while ring.len() > 3 && i < ring.len() {
        let m = ring.len();
        let (a, b, c) = (ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]);
        if turn_sine(a, b, c).abs() <= COLLINEAR_SINE {
            ring.remove(i);
        } else {
            i += 1;
        }
    }
    ring
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_union_of_two_rings_replaces_their_common_chain() {
        // Square 0-1-2-3 split by the diagonal 0-2: (0, 1, 2) and (0, 2, 3).
        let g = [0, 1, 2];
        let h = [0, 2, 3];
        let union = union_ring(&g, &h, |a, b| (a, b) == (2, 0)).expect("one shared edge");
        assert_eq!(union, vec![0, 1, 2, 3]);
        // A chain of two edges (collinear vertex 4 between 2 and 0).
        let g = [0, 1, 2, 4];
        let h = [0, 4, 2, 3];
        let union = union_ring(&g, &h, |a, b| matches!((a, b), (2, 4) | (4, 0)));
        assert_eq!(union, Some(vec![0, 1, 2, 3]));
        // Nothing shared, or everything: no union.
        assert_eq!(union_ring(&g, &h, |_, _| false), None);
        assert_eq!(union_ring(&g, &h, |_, _| true), None);
        // Two separate runs: no union.
        assert_eq!(
            union_ring(&[0, 1, 2, 3], &h, |a, b| matches!((a, b), (0, 1) | (2, 3))),
            None
        );
    }

    #[test]
    fn collinear_vertices_are_dropped_and_turns_have_a_sign() {
        let ring = vec![[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(
            drop_collinear(ring),
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
        );
        assert!(turn_sine([0.0, 0.0], [1.0, 0.0], [1.0, 1.0]) > 0.99);
        assert!(turn_sine([0.0, 0.0], [1.0, 0.0], [1.0, -1.0]) < -0.99);
    }
}
