//! The feasible parameter set of an mpLP from inside: the convex hull of support points.
//!
//! Starting from the support points in the axis and diagonal directions, every facet of the
//! hull is tested by the support LP in its outward normal; a facet whose support lies beyond
//! it is replaced by inserting the support point. When no facet moves, every facet of the
//! hull supports the set, so the hull is the set (it is a polytope, and each support point
//! is one of its vertices). A facet budget stops the growth earlier: the hull is then a
//! strict inner approximation, and the largest support gap left is reported.

use rayon::prelude::*;

use super::{lp, EnvelopeError};
use crate::geometry::{ConvexHull, HPolytope, Insertion};

/// A support point beyond a facet by more than this (relative to the set's diameter) is
/// inserted: far above the LPs' round-off (1e-9 on rows of order one), small enough that
/// the hull is the set for any tolerance of the value approximation.
const SET_GROWTH: f64 = 1e-7;
/// Distance (relative to the diameter) within which a point counts as on a hull facet: support
/// LPs in different directions that meet one vertex return it up to round-off, and two such
/// copies would make a sliver simplex in the envelope whose excess no sample can remove.
const SET_ON_FACET: f64 = 1e-8;
/// Planes of the hull whose normals and offsets agree within this (relative) are one row.
const SET_SAME_PLANE: f64 = 1e-9;

/// The inner approximation of the feasible set.
pub(super) struct InnerSet {
    /// The hull of the support points.
    pub hull: ConvexHull,
    /// Its planes, one row each (coplanar simplicial facets merged).
    pub polytope: HPolytope,
    /// Whether every facet supports the set (the hull is the set).
    pub exact: bool,
    /// Largest support gap over the facets not tested or not closed (0 when exact).
    pub gap: f64,
    /// Support LPs solved.
    pub lps: usize,
    /// Diameter of the first hull (the scale of the tolerances).
    pub scale: f64,
}

/// The inner approximation of the feasible parameter set of `p` with at most `max_facets`
/// simplicial facets (the last round may pass it; the growth stops there).
pub(super) fn inner_set(
    p: &lp::Lps<'_>,
    nz: usize,
    max_facets: usize,
) -> Result<InnerSet, EnvelopeError> {
    let mut directions: Vec<Vec<f64>> = Vec::new();
    for k in 0..nz {
        for sign in [1.0, -1.0] {
            let mut d = vec![0.0; nz];
            d[k] = sign;
            directions.push(d);
        }
    }
    // The 2^nz diagonals too (nz ≤ 6: at most 64 LPs), so that the first hull is not thin.
    if nz <= 6 {
        let norm = (nz as f64).sqrt();
        for signs in 0..(1usize << nz) {
            directions.push(
                (0..nz)
                    .map(|k| if (signs >> k) & 1 == 0 { 1.0 } else { -1.0 } / norm)
                    .collect(),
            );
        }
    }
    let found: Vec<Result<Option<Vec<f64>>, EnvelopeError>> =
        directions.par_iter().map(|d| p.support(d)).collect();
    let mut lps = found.len();
    let mut points = Vec::with_capacity(found.len());
    for f in found {
        points.push(f?.ok_or(EnvelopeError::EmptySet)?);
    }
    let scale = diameter(&points).max(f64::MIN_POSITIVE);
    let mut hull = ConvexHull::new(nz, &points, SET_ON_FACET * scale).map_err(|e| match e {
        crate::geometry::HullError::Flat { rank, .. } => EnvelopeError::FlatSet { rank },
        e => EnvelopeError::Lp(e.to_string()),
    })?;
    // Facets whose support LP showed them to be facets of the set.
    let mut closed = std::collections::BTreeSet::new();
    let mut gap = 0.0f64;
    loop {
        let open: Vec<usize> = hull.facet_ids().filter(|f| !closed.contains(f)).collect();
        if open.is_empty() {
            break;
        }
        if hull.facet_count() > max_facets {
            // Budget reached: measure what is left open.
            let gaps: Vec<Result<f64, EnvelopeError>> = open
                .par_iter()
                .map(|&f| {
                    let facet = hull.facet(f);
                    let x = p.support(&facet.normal)?.ok_or(EnvelopeError::EmptySet)?;
                    Ok(facet.distance(&x).max(0.0))
                })
                .collect();
            lps += gaps.len();
            for g in gaps {
                gap = gap.max(g?);
            }
            break;
        }
        let supports: Vec<Result<Vec<f64>, EnvelopeError>> = open
            .par_iter()
            .map(|&f| {
                p.support(&hull.facet(f).normal)?
                    .ok_or(EnvelopeError::EmptySet)
            })
            .collect();
        lps += supports.len();
        for (&f, x) in open.iter().zip(supports) {
            let x = x?;
            if !hull.is_alive(f) {
                continue;
            }
            if hull.facet(f).distance(&x) <= SET_GROWTH * scale {
                closed.insert(f);
                continue;
            }
            if !matches!(hull.insert(x), Insertion::Added { .. }) {
                // Beyond the facet by more than the growth threshold, yet not added: only
                // round-off of nearly flat facets does this.
                closed.insert(f);
            }
        }
    }
    let exact = gap <= SET_GROWTH * scale;
    let polytope = planes(&hull, scale);
    Ok(InnerSet {
        hull,
        polytope,
        exact,
        gap: if exact { 0.0 } else { gap },
        lps,
        scale,
    })
}

/// The hull's planes as rows, coplanar facets once (the largest offset of the group, so
/// that no hull vertex is cut off by round-off).
fn planes(hull: &ConvexHull, scale: f64) -> HPolytope {
    let mut rows: Vec<(Vec<f64>, f64)> = hull
        .facet_ids()
        .map(|f| (hull.facet(f).normal.clone(), hull.facet(f).offset))
        .collect();
    rows.sort_by(|a, b| {
        a.0.iter()
            .zip(&b.0)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.1.total_cmp(&b.1))
    });
    let mut kept: Vec<(Vec<f64>, f64)> = Vec::new();
    for (n, b) in rows {
        let same = kept.iter_mut().find(|(m, c)| {
            n.iter()
                .zip(m.iter())
                .all(|(x, y)| (x - y).abs() <= SET_SAME_PLANE)
                && (b - *c).abs() <= SET_SAME_PLANE * scale.max(1.0)
        });
        match same {
            Some((_, c)) => *c = c.max(b),
            None => kept.push((n, b)),
        }
    }
    let (a, b) = kept.into_iter().unzip();
    HPolytope::new(a, b)
}

/// Largest distance between two of the points.
fn diameter(points: &[Vec<f64>]) -> f64 {
    let mut d = 0.0f64;
    for (i, p) in points.iter().enumerate() {
        for q in &points[i + 1..] {
            d = d.max(
                p.iter()
                    .zip(q)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt(),
            );
        }
    }
    d
}
