//! Exact-in-structure convex polygon clipping for two-dimensional parameter spaces, and the
//! other planar kernels: the plot's tolerance-free clipper, the convex hull and the diameter
//! of a point set.
//!
//! The UR5 subsystems and most explicit-MPC problems people look at have a
//! two-dimensional parameter. There, a critical region is a convex polygon cut out
//! of the domain by tens of thousands of half-planes, and clipping the domain
//! polygon by each half-plane (O(vertices) per row) finds the facets directly,
//! without the LPs of general-dimension redundancy removal. Each edge remembers the
//! row that cut it, so the result is a subset of the input rows.

use super::HPolytope;

/// Where an edge of a [`Polygon`] comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum EdgeSource {
    /// Row `i` of the half-planes clipped with [`Polygon::clip`].
    Row(usize),
    /// Row `k` of the domain the polygon started from.
    Domain(usize),
    /// The enclosing square used to start (never left for a bounded domain).
    Enclosure,
}

/// A convex polygon as its vertices in counter-clockwise order; edge `i` runs from
/// vertex `i` to vertex `i + 1` and carries the row that supports it.
#[derive(Clone, Debug)]
pub(crate) struct Polygon {
    vertices: Vec<[f64; 2]>,
    sources: Vec<EdgeSource>,
    tol: f64,
}

impl Polygon {
    /// The polygon `{x : a_k x <= b_k}` of a two-dimensional H-polytope with
    /// normalised rows, starting from the square `|x_i| <= enclosure`.
    /// `tol` is the slack below which a vertex counts as on a line.
    pub(crate) fn from_polytope(p: &HPolytope, enclosure: f64, tol: f64) -> Self {
        let e = enclosure;
        let mut polygon = Self {
            vertices: vec![[-e, -e], [e, -e], [e, e], [-e, e]],
            sources: vec![EdgeSource::Enclosure; 4],
            tol,
        };
        for (k, (a, &b)) in p.a.iter().zip(&p.b).enumerate() {
            polygon.clip([a[0], a[1]], b, EdgeSource::Domain(k));
        }
        polygon
    }

    /// True when nothing is left.
    pub(crate) fn is_empty(&self) -> bool {
        self.vertices.len() < 3
    }

    /// Vertices in counter-clockwise order.
    pub(crate) fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }

    /// Sources of the edges (one per vertex, same order), sorted and without
    /// duplicates: the facets of the polygon.
    pub(crate) fn facets(&self) -> Vec<EdgeSource> {
        let mut out = self.sources.clone();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// An upper bound of the inscribed-circle radius: `2 area / perimeter` (a convex
    /// polygon is the union of the triangles from its incentre to its edges, each
    /// of height at least the inradius). 0 when empty.
    pub(crate) fn inradius_bound(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        let n = self.vertices.len();
        let (mut twice_area, mut perimeter) = (0.0, 0.0);
        for i in 0..n {
            let (p, q) = (self.vertices[i], self.vertices[(i + 1) % n]);
            twice_area += p[0] * q[1] - q[0] * p[1];
            perimeter += (q[0] - p[0]).hypot(q[1] - p[1]);
        }
        if perimeter > 0.0 {
            twice_area.abs() / perimeter
        } else {
            0.0
        }
    }

    /// Intersect with `{x : a x <= b}` (`a` of unit length). Rows that cut nothing
    /// off (every vertex within `tol`) leave the polygon untouched.
    pub(crate) fn clip(&mut self, a: [f64; 2], b: f64, source: EdgeSource) {
        if self.is_empty() {
            return;
        }
        let slack = |v: &[f64; 2]| a[0] * v[0] + a[1] * v[1] - b;
        let n = self.vertices.len();
        if self.vertices.iter().all(|v| slack(v) <= self.tol) {
            return;
        }
        if self.vertices.iter().all(|v| slack(v) >= -self.tol) {
            // The polygon lies on or outside the line: at most a segment is left.
            self.vertices.clear();
            self.sources.clear();
            return;
        }
        let mut vertices = Vec::with_capacity(n + 1);
        let mut sources = Vec::with_capacity(n + 1);
        for i in 0..n {
            let p = self.vertices[i];
            let q = self.vertices[(i + 1) % n];
            let (sp, sq) = (slack(&p), slack(&q));
            let p_in = sp <= self.tol;
            let q_in = sq <= self.tol;
            if p_in {
                vertices.push(p);
                // The edge from p keeps its row (up to q, or up to the exit point).
                sources.push(self.sources[i]);
            }
            if p_in != q_in {
                let t = (sp / (sp - sq)).clamp(0.0, 1.0);
                let x = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
                vertices.push(x);
                // Entering (outside → inside): the new point starts the old edge;
                // leaving: it starts the new line's edge.
                sources.push(if q_in { self.sources[i] } else { source });
            }
        }
        self.vertices = vertices;
        self.sources = sources;
        self.drop_short_edges();
    }

    /// Merge vertices closer than `tol`: an edge that short is a row through a
    /// vertex, not a facet.
    fn drop_short_edges(&mut self) {
        let mut i = 0;
        while self.vertices.len() >= 3 && i < self.vertices.len() {
            let n = self.vertices.len();
            let j = (i + 1) % n;
            let (p, q) = (self.vertices[i], self.vertices[j]);
            if (p[0] - q[0]).hypot(p[1] - q[1]) <= self.tol {
                // Edge i vanishes: vertex j is dropped and edge i takes j's successor
                // edge's role (the edge leaving the merged vertex is edge j).
                self.sources[i] = self.sources[j];
                self.vertices.remove(j);
                self.sources.remove(j);
                if j < i {
                    i -= 1;
                }
            } else {
                i += 1;
            }
        }
        if self.vertices.len() < 3 {
            self.vertices.clear();
            self.sources.clear();
        }
    }
}

/// Clips a convex polygon (vertices in order) with the half-plane `a·p <= b`, without a
/// tolerance (Sutherland–Hodgman): vertices with `a·p − b <= 0` are kept and a crossing point
/// is added where an edge crosses the line strictly. The plot's clipper.
///
/// Not [`Polygon::clip`] with a zero tolerance: that one also adds the crossing point of an
/// edge that ends exactly on the line, `p + 1·(q − p)`, which can differ from `q` by
/// rounding and leave a near-duplicate vertex; the plot needs neither the edges' rows nor
/// the merging of short edges.
pub(crate) fn clip_half_plane(poly: &[[f64; 2]], a: [f64; 2], b: f64) -> Vec<[f64; 2]> {
    let side = |p: &[f64; 2]| a[0] * p[0] + a[1] * p[1] - b;
    let mut out = Vec::with_capacity(poly.len() + 1);
    for (i, p) in poly.iter().enumerate() {
        let q = &poly[(i + 1) % poly.len()];
        let (sp, sq) = (side(p), side(q));
        if sp <= 0.0 {
            out.push(*p);
        }
        // The edge crosses the line strictly: add the crossing point.
        if (sp < 0.0 && sq > 0.0) || (sp > 0.0 && sq < 0.0) {
            let t = sp / (sp - sq);
            out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
        }
    }
    out
}

/// `(a − o) × (b − o)`: twice the signed area of the triangle `o a b` (positive when
/// counter-clockwise).
pub(crate) fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Largest distance between two of the points (all pairs).
pub(crate) fn diameter(pts: &[[f64; 2]]) -> f64 {
    let mut d: f64 = 0.0;
    for a in pts {
        for b in pts {
            d = d.max(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
        }
    }
    d
}

/// Convex hull, counter-clockwise (Andrew's monotone chain), collinear points dropped.
pub(crate) fn convex_hull(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = pts.to_vec();
    p.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn unit_box() -> HPolytope {
        HPolytope::from_box(&[-1.0, -1.0], &[1.0, 1.0])
    }

    #[test]
    fn box_has_four_facets() {
        let p = Polygon::from_polytope(&unit_box(), 1e3, 1e-9);
        assert_eq!(p.vertices().len(), 4);
        assert_eq!(
            p.facets(),
            (0..4).map(EdgeSource::Domain).collect::<Vec<_>>()
        );
    }

    #[test]
    fn corner_cut_and_redundant_rows() {
        let mut p = Polygon::from_polytope(&unit_box(), 1e3, 1e-9);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        p.clip([s, s], 10.0, EdgeSource::Row(0)); // far away: nothing cut
        p.clip([s, s], s, EdgeSource::Row(1)); // x + y <= 1 cuts the corner
        p.clip([s, s], 2.0 * s, EdgeSource::Row(2)); // implied by row 1
        p.clip([1.0, 0.0], 1.0, EdgeSource::Row(3)); // duplicate of a domain row
        assert_eq!(p.vertices().len(), 5);
        let f = p.facets();
        assert!(f.contains(&EdgeSource::Row(1)));
        assert!(!f.contains(&EdgeSource::Row(0)) && !f.contains(&EdgeSource::Row(2)));
    }

    #[test]
    fn line_through_a_vertex_is_not_a_facet() {
        let mut p = Polygon::from_polytope(&unit_box(), 1e3, 1e-9);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // x + y <= 2 touches the corner (1, 1) only.
        p.clip([s, s], 2.0 * s, EdgeSource::Row(0));
        assert_eq!(p.vertices().len(), 4);
        assert!(!p.facets().contains(&EdgeSource::Row(0)));
        // x − y <= 0 through two opposite corners halves the square.
        p.clip([s, -s], 0.0, EdgeSource::Row(1));
        assert_eq!(p.vertices().len(), 3);
        assert!(p.facets().contains(&EdgeSource::Row(1)));
    }

    #[test]
    fn inradius_bound_is_exact_for_squares_and_bounds_slivers() {
        let square = Polygon::from_polytope(&unit_box(), 1e3, 1e-9);
        assert!((square.inradius_bound() - 1.0).abs() < 1e-12);
        // A 2 × 0.002 strip has inradius 0.001; the bound is 2·0.004/4.004.
        let mut strip = square.clone();
        strip.clip([0.0, 1.0], -0.998, EdgeSource::Row(0));
        let bound = strip.inradius_bound();
        assert!((bound - 0.008 / 4.004).abs() < 1e-12, "{bound}");
        let mut empty = square;
        empty.clip([1.0, 0.0], -2.0, EdgeSource::Row(1));
        assert_eq!(empty.inradius_bound(), 0.0);
    }

    #[test]
    fn emptied_by_opposite_rows() {
        let mut p = Polygon::from_polytope(&unit_box(), 1e3, 1e-9);
        p.clip([1.0, 0.0], -0.5, EdgeSource::Row(0));
        p.clip([-1.0, 0.0], -0.5, EdgeSource::Row(1));
        assert!(p.is_empty());
    }

    /// Against the LP-based redundancy removal: the facets found by clipping
    /// describe the same set and are as many as the irredundant rows.
    #[test]
    fn agrees_with_lp_redundancy_removal() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let domain = HPolytope::from_box(&[-3.0, -2.0], &[2.0, 3.0]);
        for trial in 0..200 {
            let m = 3 + trial % 40;
            let mut rows = Vec::new();
            let mut rhs = Vec::new();
            for _ in 0..m {
                let t: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                rows.push(vec![t.cos(), t.sin()]);
                rhs.push(rng.random_range(0.2..2.5));
            }
            let mut polygon = Polygon::from_polytope(&domain, 1e3, 1e-9);
            for (i, (a, &b)) in rows.iter().zip(&rhs).enumerate() {
                polygon.clip([a[0], a[1]], b, EdgeSource::Row(i));
            }
            let lp = HPolytope::new(rows.clone(), rhs.clone())
                .intersect(&domain)
                .remove_redundant(1e-9);
            let facets = polygon.facets();
            assert_eq!(facets.len(), lp.len(), "trial {trial}");
            let clipped = HPolytope::new(
                facets
                    .iter()
                    .map(|s| match *s {
                        EdgeSource::Row(i) => rows[i].clone(),
                        EdgeSource::Domain(k) => domain.a[k].clone(),
                        EdgeSource::Enclosure => unreachable!("bounded domain"),
                    })
                    .collect(),
                facets
                    .iter()
                    .map(|s| match *s {
                        EdgeSource::Row(i) => rhs[i],
                        EdgeSource::Domain(k) => domain.b[k],
                        EdgeSource::Enclosure => unreachable!(),
                    })
                    .collect(),
            );
            for _ in 0..300 {
                let x = [rng.random_range(-3.5..2.5), rng.random_range(-2.5..3.5)];
                let margin = lp.max_violation(&x);
                if margin.abs() > 1e-9 {
                    assert_eq!(
                        margin < 0.0,
                        clipped.max_violation(&x) < 0.0,
                        "trial {trial} at {x:?}"
                    );
                }
            }
        }
    }
}
