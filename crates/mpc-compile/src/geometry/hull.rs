//! Convex hull of points in R^d (d ≥ 2) with simplicial facets, built and grown one point at
//! a time (beneath–beyond): a point outside the hull removes the facets it sees and joins
//! each ridge of their boundary (the horizon) to itself.
//!
//! Used by the approximate dynamic program in three or more dimensions
//! ([`crate::mplp::envelope`]): the inner approximation of a feasible set is the hull of its
//! support points, and the lower envelope of lifted samples `(z_i, J_i)` is the lower part of
//! their hull in one dimension more.
//!
//! Hand-written: the qhull library's Rust binding generates its bindings with bindgen, so
//! every build of the compiler (the Python wheel too) would need libclang; the inputs here
//! are at most a few thousand points in at most seven dimensions, and the refinement needs
//! the facets created and removed by each insertion, which an incremental hull gives
//! directly. A point is outside a facet when its distance exceeds the hull's tolerance;
//! points within it (on a facet, or duplicates) are not inserted, so round-off cannot make
//! two facets disagree about a point: each facet's plane is computed once, from its own
//! vertices.

use std::collections::BTreeMap;

use crate::dense::dot;

/// A facet: `dim` vertices (point indices, ascending) and its outward unit normal `n` with
/// offset `b` (`n·x <= b` on the hull).
#[derive(Clone, Debug)]
pub struct HullFacet {
    /// Point indices of the vertices, ascending.
    pub vertices: Vec<usize>,
    /// Outward unit normal.
    pub normal: Vec<f64>,
    /// `normal · x` on the facet's plane.
    pub offset: f64,
    alive: bool,
}

impl HullFacet {
    /// Signed distance of `x` from the facet's plane (positive outside).
    pub fn distance(&self, x: &[f64]) -> f64 {
        dot(&self.normal, x) - self.offset
    }
}

/// Why no hull was built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HullError {
    /// The points span fewer than `dim` dimensions (the tolerance decides).
    #[error("the {points} points span {rank} of {dim} dimensions (no interior)")]
    Flat {
        /// Points given.
        points: usize,
        /// Dimensions they span.
        rank: usize,
        /// Dimension of the space.
        dim: usize,
    },
    /// A coordinate is not finite, or points have different lengths.
    #[error("point {0} is not a finite point of the hull's dimension")]
    BadPoint(usize),
}

/// What [`ConvexHull::insert`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Insertion {
    /// The point lies inside the hull or within the tolerance of it: not a vertex.
    Inside,
    /// The point is outside, but the facets it sees do not form a disk (round-off on nearly
    /// coplanar facets): not added, the hull is unchanged.
    Refused,
    /// The point is a new vertex (its index); these facets were removed and created.
    Added {
        /// Index of the point.
        point: usize,
        /// Facets removed (ids).
        removed: Vec<usize>,
        /// Facets created (ids).
        created: Vec<usize>,
    },
}

/// The hull: its points (vertices and points found inside), facets by id (removed ones keep
/// their id, unused), and the ridge index.
#[derive(Clone, Debug)]
pub struct ConvexHull {
    dim: usize,
    points: Vec<Vec<f64>>,
    facets: Vec<HullFacet>,
    /// Each ridge (a facet without one vertex, ascending) with the facets on either side.
    ridges: BTreeMap<Vec<usize>, [usize; 2]>,
    /// A point strictly inside (the centroid of the first simplex): orients new facets.
    interior: Vec<f64>,
    tol: f64,
}

impl ConvexHull {
    /// The hull of `points` in R^dim (each of length dim). `tol` is the absolute distance
    /// within which a point counts as on a facet. The first simplex is chosen greedily
    /// (each next point farthest from the span of the chosen ones, first index on ties);
    /// the other points are inserted in order.
    pub fn new(dim: usize, points: &[Vec<f64>], tol: f64) -> Result<Self, HullError> {
        if let Some(i) = points
            .iter()
            .position(|p| p.len() != dim || p.iter().any(|v| !v.is_finite()))
        {
            return Err(HullError::BadPoint(i));
        }
        let chosen = first_simplex(dim, points, tol)?;
        let interior: Vec<f64> = (0..dim)
            .map(|k| chosen.iter().map(|&i| points[i][k]).sum::<f64>() / (dim + 1) as f64)
            .collect();
        let mut hull = Self {
            dim,
            points: points.to_vec(),
            facets: Vec::new(),
            ridges: BTreeMap::new(),
            interior,
            tol,
        };
        for skip in 0..=dim {
            let mut vertices: Vec<usize> = chosen
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != skip)
                .map(|(_, &i)| i)
                .collect();
            vertices.sort_unstable();
            let id = hull.make_facet(vertices);
            hull.link(id);
        }
        for i in 0..points.len() {
            if !chosen.contains(&i) {
                hull.insert_index(i);
            }
        }
        Ok(hull)
    }

    /// Dimension of the space.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Every point given or inserted, by index.
    pub fn points(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// The facet with id `id` (removed or not).
    pub fn facet(&self, id: usize) -> &HullFacet {
        &self.facets[id]
    }

    /// Whether facet `id` is a facet of the current hull.
    pub fn is_alive(&self, id: usize) -> bool {
        self.facets[id].alive
    }

    /// Ids of the current facets, ascending.
    pub fn facet_ids(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.facets.len()).filter(|&i| self.facets[i].alive)
    }

    /// Number of current facets.
    pub fn facet_count(&self) -> usize {
        self.facets.iter().filter(|f| f.alive).count()
    }

    /// Largest distance of `x` outside the hull (≤ 0 inside).
    pub fn distance(&self, x: &[f64]) -> f64 {
        self.facet_ids()
            .map(|i| self.facets[i].distance(x))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Add the point `x` (stored whether or not it becomes a vertex).
    pub fn insert(&mut self, x: Vec<f64>) -> Insertion {
        assert_eq!(x.len(), self.dim, "point of the hull's dimension");
        self.points.push(x);
        self.insert_index(self.points.len() - 1)
    }

    fn insert_index(&mut self, p: usize) -> Insertion {
        let x = &self.points[p];
        // The visible facets: those the point is beyond, reached from the farthest one
        // through neighbours only, so that the region replaced is connected even where
        // round-off makes a facet far from it look visible too.
        let mut start: Option<(usize, f64)> = None;
        for f in self.facet_ids() {
            let d = self.facets[f].distance(x);
            if d > self.tol && start.is_none_or(|(_, best)| d > best) {
                start = Some((f, d));
            }
        }
        let Some((start, _)) = start else {
            return Insertion::Inside;
        };
        let mut visible = vec![start];
        let mut queue = vec![start];
        while let Some(f) = queue.pop() {
            for ridge in ridges_of(&self.facets[f].vertices) {
                let pair = self.ridges[&ridge];
                let other = if pair[0] == f { pair[1] } else { pair[0] };
                if !visible.contains(&other) && self.facets[other].distance(x) > self.tol {
                    visible.push(other);
                    queue.push(other);
                }
            }
        }
        visible.sort_unstable();
        let is_visible = |f: usize| visible.binary_search(&f).is_ok();
        // The horizon: ridges of visible facets whose other facet is not visible.
        let mut horizon: Vec<(Vec<usize>, usize)> = Vec::new();
        for &f in &visible {
            for ridge in ridges_of(&self.facets[f].vertices) {
                let pair = self.ridges[&ridge];
                let other = if pair[0] == f { pair[1] } else { pair[0] };
                if !is_visible(other) {
                    horizon.push((ridge, other));
                }
            }
        }
        // The new facets close the hull only if the horizon is a closed manifold: every face
        // of a horizon ridge without one vertex is on exactly two horizon ridges. Round-off on
        // nearly coplanar facets can make the visible set pinched; such a point is refused and
        // the hull stays as it was.
        let mut faces: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
        for (ridge, _) in &horizon {
            for face in ridges_of(ridge) {
                *faces.entry(face).or_insert(0) += 1;
            }
        }
        if faces.values().any(|&c| c != 2) {
            return Insertion::Refused;
        }
        for &f in &visible {
            self.facets[f].alive = false;
            for ridge in ridges_of(&self.facets[f].vertices) {
                // A ridge between two visible facets went with the first of them.
                let Some(pair) = self.ridges.get_mut(&ridge) else {
                    continue;
                };
                if is_visible(pair[0]) && is_visible(pair[1]) {
                    self.ridges.remove(&ridge);
                } else if pair[0] == f {
                    pair[0] = usize::MAX;
                } else {
                    pair[1] = usize::MAX;
                }
            }
        }
        let mut created = Vec::with_capacity(horizon.len());
        for (ridge, _) in horizon {
            let mut vertices = ridge;
            vertices.push(p);
            vertices.sort_unstable();
            let id = self.make_facet(vertices);
            self.link(id);
            created.push(id);
        }
        Insertion::Added {
            point: p,
            removed: visible,
            created,
        }
    }

    /// Record facet `id` on each of its ridges (the free side of a ridge whose old facet was
    /// removed, or a new ridge).
    fn link(&mut self, id: usize) {
        for ridge in ridges_of(&self.facets[id].vertices) {
            let pair = self.ridges.entry(ridge).or_insert([usize::MAX; 2]);
            if pair[0] == usize::MAX {
                pair[0] = id;
            } else {
                pair[1] = id;
            }
        }
    }

    /// A facet on `vertices`, its normal orthogonal to their span, pointing away from the
    /// interior point.
    fn make_facet(&mut self, vertices: Vec<usize>) -> usize {
        let base = &self.points[vertices[0]];
        let edges: Vec<Vec<f64>> = vertices[1..]
            .iter()
            .map(|&i| {
                self.points[i]
                    .iter()
                    .zip(base)
                    .map(|(a, b)| a - b)
                    .collect()
            })
            .collect();
        let mut normal = orthogonal_complement(&edges, self.dim);
        let mut offset = dot(&normal, base);
        if dot(&normal, &self.interior) > offset {
            normal.iter_mut().for_each(|v| *v = -*v);
            offset = -offset;
        }
        self.facets.push(HullFacet {
            vertices,
            normal,
            offset,
            alive: true,
        });
        self.facets.len() - 1
    }
}

/// The facet's ridges: its vertices without one, in the order of the vertex left out.
fn ridges_of(vertices: &[usize]) -> impl Iterator<Item = Vec<usize>> + '_ {
    (0..vertices.len()).map(move |skip| {
        vertices
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != skip)
            .map(|(_, &v)| v)
            .collect()
    })
}

/// Orthonormalise `rows` (Gram–Schmidt, each vector projected twice); what remains of the
/// unit vectors after projection is orthogonal to them.
fn orthonormal_basis(rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(rows.len());
    for r in rows {
        let mut v = r.clone();
        for _ in 0..2 {
            for q in &basis {
                let c = dot(&v, q);
                v.iter_mut().zip(q).for_each(|(a, b)| *a -= c * b);
            }
        }
        let norm = dot(&v, &v).sqrt();
        // A zero remainder (a dependent vector) adds nothing to the span.
        if norm > 0.0 {
            v.iter_mut().for_each(|a| *a /= norm);
            basis.push(v);
        }
    }
    basis
}

/// A unit vector orthogonal to the `dim − 1` vectors `edges`: the unit axis with the largest
/// remainder after projection onto their span, projected and normalised.
fn orthogonal_complement(edges: &[Vec<f64>], dim: usize) -> Vec<f64> {
    let basis = orthonormal_basis(edges);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for k in 0..dim {
        let mut v = vec![0.0; dim];
        v[k] = 1.0;
        for _ in 0..2 {
            for q in &basis {
                let c = dot(&v, q);
                v.iter_mut().zip(q).for_each(|(a, b)| *a -= c * b);
            }
        }
        let norm = dot(&v, &v).sqrt();
        if best.as_ref().is_none_or(|(n, _)| norm > *n) {
            best = Some((norm, v));
        }
    }
    let (norm, mut v) = best.expect("dim >= 1");
    v.iter_mut().for_each(|a| *a /= norm);
    v
}

/// `dim + 1` affinely independent points: the first point of the list, then each time the
/// point farthest from the affine span of those chosen (more than `tol` away).
fn first_simplex(dim: usize, points: &[Vec<f64>], tol: f64) -> Result<Vec<usize>, HullError> {
    let flat = |rank| HullError::Flat {
        points: points.len(),
        rank,
        dim,
    };
    if points.is_empty() {
        return Err(flat(0));
    }
    // Start from the point farthest from the first, so that the simplex is not thin
    // because of where the list starts.
    let far = |from: &[f64]| {
        let mut best = (0usize, -1.0f64);
        for (i, p) in points.iter().enumerate() {
            let d: f64 = p.iter().zip(from).map(|(a, b)| (a - b).powi(2)).sum();
            if d > best.1 {
                best = (i, d);
            }
        }
        best.0
    };
    let mut chosen = vec![far(&points[0])];
    let mut basis: Vec<Vec<f64>> = Vec::new();
    while chosen.len() <= dim {
        let base = &points[chosen[0]];
        let mut best: Option<(usize, f64)> = None;
        for (i, p) in points.iter().enumerate() {
            let mut v: Vec<f64> = p.iter().zip(base).map(|(a, b)| a - b).collect();
            for _ in 0..2 {
                for q in &basis {
                    let c = dot(&v, q);
                    v.iter_mut().zip(q).for_each(|(a, b)| *a -= c * b);
                }
            }
            let d = dot(&v, &v).sqrt();
            if best.is_none_or(|(_, bd)| d > bd) {
                best = Some((i, d));
            }
        }
        let (i, d) = best.expect("points not empty");
        if d <= tol {
            return Err(flat(chosen.len() - 1));
        }
        let edge: Vec<f64> = points[i].iter().zip(base).map(|(a, b)| a - b).collect();
        basis = orthonormal_basis(&[basis, vec![edge]].concat());
        chosen.push(i);
    }
    Ok(chosen)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cube(dim: usize) -> Vec<Vec<f64>> {
        (0..1usize << dim)
            .map(|m| (0..dim).map(|k| ((m >> k) & 1) as f64).collect())
            .collect()
    }

    /// Every point lies inside every facet (within the tolerance), every facet's vertices lie
    /// on its plane, and every ridge has two facets.
    fn assert_consistent(h: &ConvexHull) {
        for f in h.facet_ids() {
            let facet = h.facet(f);
            for p in h.points() {
                assert!(facet.distance(p) <= 1e-9, "point outside facet {f}");
            }
            for &v in &facet.vertices {
                assert!(facet.distance(&h.points()[v]).abs() <= 1e-9);
            }
            for ridge in ridges_of(&facet.vertices) {
                let pair = h.ridges[&ridge];
                assert!(pair.iter().all(|&g| g != usize::MAX && h.is_alive(g)));
            }
        }
    }

    #[test]
    fn cube_hull_has_the_cube_planes() {
        for dim in 2..=5 {
            let h = ConvexHull::new(dim, &cube(dim), 1e-9).unwrap();
            assert_consistent(&h);
            let mut planes: Vec<(Vec<i64>, i64)> = h
                .facet_ids()
                .map(|f| {
                    let fc = h.facet(f);
                    (
                        fc.normal.iter().map(|v| v.round() as i64).collect(),
                        fc.offset.round() as i64,
                    )
                })
                .collect();
            planes.sort();
            planes.dedup();
            assert_eq!(planes.len(), 2 * dim, "dim {dim}");
            // A triangulated d-cube boundary: each of the 2d square faces in simplices whose
            // volumes sum to the face's.
            assert!(h.facet_count() >= 2 * dim);
        }
    }

    #[test]
    fn random_points_inside_are_not_vertices_and_outside_ones_grow_the_hull() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for dim in 2..=6 {
            let mut h = ConvexHull::new(dim, &cube(dim), 1e-9).unwrap();
            for _ in 0..50 {
                let x: Vec<f64> = (0..dim).map(|_| rng.random_range(0.01..0.99)).collect();
                assert_eq!(h.insert(x), Insertion::Inside);
            }
            let mut x: Vec<f64> = vec![0.5; dim];
            x[0] = 1.5;
            let Insertion::Added {
                removed, created, ..
            } = h.insert(x.clone())
            else {
                panic!("outside point not added")
            };
            assert!(!removed.is_empty() && !created.is_empty());
            assert_consistent(&h);
            assert!(h.distance(&x).abs() <= 1e-12);
        }
    }

    #[test]
    fn points_on_a_sphere_are_all_vertices() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for dim in 3..=5 {
            let pts: Vec<Vec<f64>> = (0..60)
                .map(|_| {
                    let v: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let n = dot(&v, &v).sqrt();
                    v.iter().map(|a| a / n).collect()
                })
                .collect();
            let h = ConvexHull::new(dim, &pts, 1e-12).unwrap();
            assert_consistent(&h);
            let mut on: Vec<usize> = h
                .facet_ids()
                .flat_map(|f| h.facet(f).vertices.clone())
                .collect();
            on.sort_unstable();
            on.dedup();
            assert_eq!(on.len(), 60, "dim {dim}");
        }
    }

    #[test]
    fn flat_and_bad_points_are_refused() {
        let flat = vec![
            vec![0.0, 0.0, 0.0],
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
        ];
        assert!(matches!(
            ConvexHull::new(3, &flat, 1e-9),
            Err(HullError::Flat { rank: 2, .. })
        ));
        let bad = vec![vec![0.0, f64::NAN], vec![1.0, 0.0], vec![0.0, 1.0]];
        assert_eq!(
            ConvexHull::new(2, &bad, 1e-9).unwrap_err(),
            HullError::BadPoint(0)
        );
    }
}
