//! Incremental double description of a polyhedron `{y : a_k' y <= b_k}` in R^D:
//! its vertices and extreme rays, updated one inequality at a time.
//!
//! The vertex–ray pairs are kept in homogeneous form (a vertex is `(y, 1)`, a ray
//! `(r, 0)`), so one update rule serves both. Adjacency uses the combinatorial test
//! of Fukuda and Prodon: two generators are adjacent iff no third generator is
//! tight on every inequality both are tight on. Tight sets are recorded when a
//! generator is created (the inequalities it was built on), not re-measured, so
//! the combinatorics stay consistent under round-off.
//!
//! Written here because the crates available do exact or batch vertex enumeration
//! only; the value-function exploration needs cheap incremental cuts in R^3..R^5.

use crate::tolerances::POLYTOPE_AFFINE_RANK;

/// A vertex or an extreme ray.
#[derive(Clone, Debug)]
pub(crate) struct Generator {
    /// The point (vertex) or direction (ray).
    pub point: Vec<f64>,
    /// Whether this is a ray.
    pub is_ray: bool,
    /// Inequalities tight at the generator, ascending ids.
    pub tight: Vec<u32>,
    alive: bool,
}

/// What adding an inequality did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Cut {
    /// No generator violates it beyond the tolerance: not added.
    Redundant,
    /// Added with this id; `removed` generators were cut off.
    Added { id: u32, removed: usize },
}

/// The polyhedron as its generators and the inequalities added so far.
#[derive(Clone, Debug)]
pub(crate) struct DoubleDescription {
    dim: usize,
    /// Inequalities `a y <= b`.
    rows: Vec<(Vec<f64>, f64)>,
    gens: Vec<Generator>,
    /// Ids of the alive generators, ascending.
    alive_ids: Vec<u32>,
    /// The alive generators packed for the scan of every cut (same order as
    /// `alive_ids`): `dim` coordinates, then the homogeneous coordinate (1 vertex,
    /// 0 ray) and the tight tolerance. Contiguous, because scanning the points
    /// through their own allocations was most of the time of a cut.
    packed: Vec<f64>,
    /// Scratch: slack of each generator under the inequality being added.
    slack: Vec<f64>,
    /// Generators tight on each inequality (dead ones removed on compaction).
    incidence: Vec<Vec<u32>>,
    dead: usize,
    /// Relative tolerance of "tight".
    eps: f64,
}

impl DoubleDescription {
    /// A polyhedron given by inequalities and its complete, correct generator list
    /// (vertices and rays, tight sets derived with tolerance `eps`).
    pub(crate) fn new(
        dim: usize,
        rows: Vec<(Vec<f64>, f64)>,
        generators: Vec<(Vec<f64>, bool)>,
        eps: f64,
    ) -> Self {
        let mut dd = Self {
            dim,
            incidence: vec![Vec::new(); rows.len()],
            rows,
            gens: Vec::new(),
            alive_ids: Vec::new(),
            packed: Vec::new(),
            slack: Vec::new(),
            dead: 0,
            eps,
        };
        for (point, is_ray) in generators {
            let tight = (0..dd.rows.len() as u32)
                .filter(|&k| dd.slack_of(k, &point, is_ray).abs() <= dd.tol(&point, is_ray))
                .collect();
            dd.push(Generator {
                point,
                is_ray,
                tight,
                alive: true,
            });
        }
        dd
    }

    /// The box `lo <= y <= hi` (rows `y_i <= hi_i` then `−y_i <= −lo_i`).
    pub(crate) fn from_box(lo: &[f64], hi: &[f64], eps: f64) -> Self {
        let dim = lo.len();
        let mut rows = Vec::new();
        for (sign, bound) in [(1.0, hi), (-1.0, lo)] {
            for (i, &v) in bound.iter().enumerate() {
                let mut a = vec![0.0; dim];
                a[i] = sign;
                rows.push((a, sign * v));
            }
        }
        let corners = (0..1usize << dim)
            .map(|mask| {
                let p = (0..dim)
                    .map(|i| if mask >> i & 1 == 1 { hi[i] } else { lo[i] })
                    .collect();
                (p, false)
            })
            .collect();
        Self::new(dim, rows, corners, eps)
    }

    /// Inequality `id`.
    pub(crate) fn row(&self, id: u32) -> &(Vec<f64>, f64) {
        &self.rows[id as usize]
    }

    /// Number of inequalities added (redundant ones included).
    pub(crate) fn rows(&self) -> usize {
        self.rows.len()
    }

    /// Generator `id` (alive or not).
    pub(crate) fn generator(&self, id: u32) -> &Generator {
        &self.gens[id as usize]
    }

    /// Whether generator `id` is still part of the description.
    pub(crate) fn is_alive(&self, id: u32) -> bool {
        self.gens[id as usize].alive
    }

    /// Ids of the current generators, ascending (creation order).
    pub(crate) fn alive(&self) -> impl Iterator<Item = u32> + '_ {
        self.alive_ids.iter().copied()
    }

    /// Number of generator ids handed out so far (alive or not).
    pub(crate) fn generators_created(&self) -> usize {
        self.gens.len()
    }

    /// Ids of the current generators tight on inequality `id`.
    pub(crate) fn tight_on(&self, id: u32) -> impl Iterator<Item = u32> + '_ {
        self.incidence[id as usize]
            .iter()
            .copied()
            .filter(|&g| self.gens[g as usize].alive)
    }

    /// Whether inequality `id` defines a facet of the (full-dimensional) polyhedron.
    ///
    /// Conservative: a row is kept when either of two tests says facet, since
    /// keeping a redundant row costs only space while dropping a facet enlarges the
    /// polytope, possibly well beyond that facet.
    /// - Rank: the tight generators (vertices, and rays as directions) span
    ///   `dim − 1` dimensions, within a relative 1e-7. Misses facets narrower than
    ///   that.
    /// - Combinatorial, from the recorded tight sets: at least `dim` generators and
    ///   no other inequality tight on all of them and more (a smaller face lies in
    ///   a facet with more generators); of rows with the same tight set, the first
    ///   counts. Exact for consistent tight sets, which round-off can break on tiny
    ///   polytopes.
    pub(crate) fn is_facet(&self, id: u32) -> bool {
        self.is_facet_by_incidence(id) || self.is_facet_by_rank(id)
    }

    fn is_facet_by_rank(&self, id: u32) -> bool {
        let mut points: Vec<&[f64]> = Vec::new();
        let mut directions: Vec<&[f64]> = Vec::new();
        for g in self.tight_on(id) {
            let gen = &self.gens[g as usize];
            if gen.is_ray {
                directions.push(&gen.point);
            } else {
                points.push(&gen.point);
            }
        }
        affine_rank(&points, &directions) + 1 >= self.dim
    }

    fn is_facet_by_incidence(&self, id: u32) -> bool {
        let face: Vec<u32> = self.tight_on(id).collect();
        if face.len() < self.dim {
            return false;
        }
        // Every inequality tight on the whole face is tight on its first generator.
        let others = &self.gens[face[0] as usize].tight;
        !others.iter().any(|&j| {
            j != id
                && face
                    .iter()
                    .all(|&g| self.gens[g as usize].tight.binary_search(&j).is_ok())
                && (j < id || self.tight_on(j).count() > face.len())
        })
    }

    /// Bounding box of the vertices, or None if there are none.
    pub(crate) fn vertex_box(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        let mut vertices = self.alive().filter(|&g| !self.gens[g as usize].is_ray);
        let first = vertices.next()?;
        let mut lo = self.gens[first as usize].point.clone();
        let mut hi = lo.clone();
        for g in vertices {
            for ((l, h), &v) in lo.iter_mut().zip(&mut hi).zip(&self.gens[g as usize].point) {
                *l = l.min(v);
                *h = h.max(v);
            }
        }
        Some((lo, hi))
    }

    /// `a y − b` (vertex) or `a y` (ray) for inequality `k`.
    fn slack_of(&self, k: u32, point: &[f64], is_ray: bool) -> f64 {
        let (a, b) = &self.rows[k as usize];
        let ay: f64 = a.iter().zip(point).map(|(x, y)| x * y).sum();
        if is_ray {
            ay
        } else {
            ay - b
        }
    }

    fn tol(&self, point: &[f64], is_ray: bool) -> f64 {
        if is_ray {
            self.eps
        } else {
            self.eps * point.iter().fold(1.0f64, |m, v| m.max(v.abs()))
        }
    }

    fn push(&mut self, g: Generator) -> u32 {
        let id = self.gens.len() as u32;
        let g_point_copy = g.point.clone();
        let g_is_ray = g.is_ray;
        let g_tol = self.tol(&g.point, g.is_ray);
        for &k in &g.tight {
            self.incidence[k as usize].push(id);
        }
        self.gens.push(g);
        self.alive_ids.push(id);
        self.packed.extend_from_slice(&g_point_copy);
        self.packed.push(if g_is_ray { 0.0 } else { 1.0 });
        self.packed.push(g_tol);
        self.slack.push(0.0);
        id
    }

    /// Add `a y <= b` (`a` should be normalised). Deterministic: the result depends
    /// only on the sequence of inequalities.
    pub(crate) fn add(&mut self, a: Vec<f64>, b: f64) -> Cut {
        let id = self.rows.len() as u32;
        // Classify: slack > 0 violated, 0 tight (within the tolerance), < 0 inside.
        let mut slack = std::mem::take(&mut self.slack);
        let mut out = Vec::new();
        let mut tight = Vec::new();
        let stride = self.dim + 2;
        for (&g, packed) in self.alive_ids.iter().zip(self.packed.chunks_exact(stride)) {
            let ay: f64 = a.iter().zip(packed).map(|(x, y)| x * y).sum();
            let s = ay - b * packed[self.dim];
            let tol = packed[self.dim + 1];
            slack[g as usize] = if s > tol {
                out.push(g);
                s
            } else if s >= -tol {
                tight.push(g);
                0.0
            } else {
                s
            };
        }
        if out.is_empty() {
            self.slack = slack;
            return Cut::Redundant;
        }
        self.rows.push((a, b));
        self.incidence.push(Vec::new());

        // New generators on the hyperplane: one per edge from an outside to an
        // inside generator (combinatorial adjacency on the old description).
        let mut created: Vec<Generator> = Vec::new();
        let mut lists: Vec<u32> = Vec::new();
        let mut partners: Vec<u32> = Vec::new();
        for &o in &out {
            // A partner shares at least dim − 1 of o's tight inequalities, so it is
            // on one of the (|Z(o)| − dim + 2) shortest incidence lists among them.
            let z_o = &self.gens[o as usize].tight;
            if z_o.len() + 1 < self.dim {
                continue;
            }
            lists.clear();
            lists.extend_from_slice(z_o);
            lists.sort_by_key(|&k| self.incidence[k as usize].len());
            lists.truncate(z_o.len() + 2 - self.dim);
            partners.clear();
            if self.dim == 1 {
                // Edges need no common inequality on a line: every inside generator.
                partners.extend(
                    self.alive_ids
                        .iter()
                        .copied()
                        .filter(|&g| slack[g as usize] < 0.0),
                );
            }
            for &k in &lists {
                partners.extend(self.incidence[k as usize].iter().copied().filter(|&g| {
                    self.gens[g as usize].alive
                        && slack[g as usize] < 0.0
                        && count_common_sorted(z_o, &self.gens[g as usize].tight) + 1 >= self.dim
                }));
            }
            partners.sort_unstable();
            partners.dedup();
            for &i in &partners {
                let common =
                    intersect_sorted(&self.gens[o as usize].tight, &self.gens[i as usize].tight);
                if !self.adjacent(o, i, &common) {
                    continue;
                }
                let (so, si) = (slack[o as usize], slack[i as usize]);
                let (go, gi) = (&self.gens[o as usize], &self.gens[i as usize]);
                let (ho, hi) = (
                    f64::from(u8::from(!go.is_ray)),
                    f64::from(u8::from(!gi.is_ray)),
                );
                let h = so * hi - si * ho;
                let mut point: Vec<f64> = gi
                    .point
                    .iter()
                    .zip(&go.point)
                    .map(|(yi, yo)| so * yi - si * yo)
                    .collect();
                let is_ray = h <= 0.0;
                if is_ray {
                    let norm = point.iter().map(|v| v * v).sum::<f64>().sqrt();
                    point.iter_mut().for_each(|v| *v /= norm);
                } else {
                    point.iter_mut().for_each(|v| *v /= h);
                }
                let mut tight_set = common;
                tight_set.push(id);
                created.push(Generator {
                    point,
                    is_ray,
                    tight: tight_set,
                    alive: true,
                });
            }
        }
        let removed = out.len();
        for &o in &out {
            self.gens[o as usize].alive = false;
        }
        self.dead += removed;
        let gens = &self.gens;
        let mut kept = 0;
        for i in 0..self.alive_ids.len() {
            let g = self.alive_ids[i];
            if gens[g as usize].alive {
                self.alive_ids[kept] = g;
                self.packed
                    .copy_within(i * stride..(i + 1) * stride, kept * stride);
                kept += 1;
            }
        }
        self.alive_ids.truncate(kept);
        self.packed.truncate(kept * stride);
        self.slack = slack;
        for &t in &tight {
            self.gens[t as usize].tight.push(id);
            self.incidence[id as usize].push(t);
        }
        for g in created {
            self.push(g);
        }
        if self.dead > 1024 && self.dead * 2 > self.gens.len() {
            self.compact_incidence();
        }
        Cut::Added { id, removed }
    }

    /// Combinatorial adjacency of `u` and `v` with common tight set `common`.
    fn adjacent(&self, u: u32, v: u32, common: &[u32]) -> bool {
        if common.len() + 1 < self.dim {
            return false;
        }
        if common.is_empty() {
            // Only on a line: every generator is tight on the empty set, so the two
            // are adjacent iff they are the only ones.
            return self.alive_ids.len() == 2;
        }
        // Scan the shortest incidence list among the common inequalities.
        let Some(&k) = common
            .iter()
            .min_by_key(|&&k| self.incidence[k as usize].len())
        else {
            return false;
        };
        !self.incidence[k as usize].iter().any(|&g| {
            g != u
                && g != v
                && self.gens[g as usize].alive
                && is_subset_sorted(common, &self.gens[g as usize].tight)
        })
    }

    fn compact_incidence(&mut self) {
        let gens = &self.gens;
        for list in &mut self.incidence {
            list.retain(|&g| gens[g as usize].alive);
        }
        self.dead = 0;
    }
}

/// Dimension of the affine hull of `points` plus the span of `directions`
/// (Gram–Schmidt, relative tolerance 1e-7).
pub(crate) fn affine_rank(points: &[&[f64]], directions: &[&[f64]]) -> usize {
    let Some(first) = points.first() else {
        return 0;
    };
    let scale = points
        .iter()
        .flat_map(|p| p.iter())
        .fold(1.0f64, |m, v| m.max(v.abs()));
    let mut basis: Vec<Vec<f64>> = Vec::new();
    let candidates = points[1..]
        .iter()
        .map(|p| {
            (
                p.iter()
                    .zip(first.iter())
                    .map(|(a, b)| a - b)
                    .collect::<Vec<f64>>(),
                scale,
            )
        })
        .chain(directions.iter().map(|d| (d.to_vec(), 1.0)));
    for (mut v, size) in candidates {
        for q in &basis {
            let c: f64 = v.iter().zip(q).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(q).for_each(|(x, y)| *x -= c * y);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > POLYTOPE_AFFINE_RANK * size {
            basis.push(v.iter().map(|x| x / norm).collect());
            if basis.len() == first.len() {
                break;
            }
        }
    }
    basis.len()
}

fn intersect_sorted(a: &[u32], b: &[u32]) -> Vec<u32> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(a[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out
}

fn count_common_sorted(a: &[u32], b: &[u32]) -> usize {
    let (mut i, mut j, mut n) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                n += 1;
                i += 1;
                j += 1;
            }
        }
    }
    n
}

fn is_subset_sorted(small: &[u32], big: &[u32]) -> bool {
    let mut j = 0;
    for &s in small {
        while j < big.len() && big[j] < s {
            j += 1;
        }
        if j == big.len() || big[j] != s {
            return false;
        }
        j += 1;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn sorted_vertices(dd: &DoubleDescription) -> Vec<Vec<f64>> {
        let mut v: Vec<Vec<f64>> = dd
            .alive()
            .filter(|&g| !dd.generator(g).is_ray)
            .map(|g| dd.generator(g).point.clone())
            .collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v
    }

    /// Vertices by brute force: every `dim`-subset of rows, solved and kept if feasible.
    fn brute_force(rows: &[(Vec<f64>, f64)], dim: usize) -> Vec<Vec<f64>> {
        use faer::linalg::solvers::Solve;
        use faer::Mat;
        let m = rows.len();
        let mut out: Vec<Vec<f64>> = Vec::new();
        let mut idx: Vec<usize> = (0..dim).collect();
        loop {
            let a = Mat::from_fn(dim, dim, |i, j| rows[idx[i]].0[j]);
            let b = Mat::from_fn(dim, 1, |i, _| rows[idx[i]].1);
            let lu = a.partial_piv_lu();
            let x = lu.solve(&b);
            let x: Vec<f64> = (0..dim).map(|i| x[(i, 0)]).collect();
            let resid = (0..dim)
                .map(|i| {
                    (rows[idx[i]]
                        .0
                        .iter()
                        .zip(&x)
                        .map(|(p, q)| p * q)
                        .sum::<f64>()
                        - rows[idx[i]].1)
                        .abs()
                })
                .fold(0.0f64, f64::max);
            if x.iter().all(|v| v.is_finite())
                && resid < 1e-9
                && rows
                    .iter()
                    .all(|(r, b)| r.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() <= b + 1e-9)
                && !out
                    .iter()
                    .any(|y| y.iter().zip(&x).all(|(p, q)| (p - q).abs() < 1e-7))
            {
                out.push(x);
            }
            let mut k = dim;
            while k > 0 && idx[k - 1] == m - dim + k - 1 {
                k -= 1;
            }
            if k == 0 {
                break;
            }
            idx[k - 1] += 1;
            for j in k..dim {
                idx[j] = idx[j - 1] + 1;
            }
        }
        out.sort_by(|a, b| a.partial_cmp(b).unwrap());
        out
    }

    #[test]
    fn random_cuts_of_a_box_match_brute_force_vertices() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for dim in 1..=4 {
            for _ in 0..20 {
                let lo = vec![-1.0; dim];
                let hi = vec![1.0; dim];
                let mut dd = DoubleDescription::from_box(&lo, &hi, 1e-10);
                let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
                for (sign, bound) in [(1.0, &hi), (-1.0, &lo)] {
                    for (i, &v) in bound.iter().enumerate() {
                        let mut a = vec![0.0; dim];
                        a[i] = sign;
                        rows.push((a, sign * v));
                    }
                }
                for _ in 0..12 {
                    let a: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let n = a.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let a: Vec<f64> = a.iter().map(|v| v / n).collect();
                    let b = rng.random_range(0.2..0.9);
                    dd.add(a.clone(), b);
                    rows.push((a, b));
                }
                assert_same_points(&sorted_vertices(&dd), &brute_force(&rows, dim));
            }
        }
    }

    /// Brute-force facets: rows tight on brute-force vertices spanning `dim − 1`
    /// dimensions, the first of rows with the same tight vertices.
    fn brute_force_facets(rows: &[(Vec<f64>, f64)], dim: usize) -> Vec<usize> {
        let vertices = brute_force(rows, dim);
        let tight = |k: usize| -> Vec<usize> {
            let (a, b) = &rows[k];
            (0..vertices.len())
                .filter(|&v| {
                    (a.iter().zip(&vertices[v]).map(|(p, q)| p * q).sum::<f64>() - b).abs() < 1e-9
                })
                .collect()
        };
        let mut facets: Vec<usize> = Vec::new();
        for k in 0..rows.len() {
            let t = tight(k);
            let points: Vec<&[f64]> = t.iter().map(|&v| &vertices[v][..]).collect();
            if !points.is_empty()
                && affine_rank(&points, &[]) + 1 >= dim
                && !facets.iter().any(|&f| tight(f) == t)
            {
                facets.push(k);
            }
        }
        facets
    }

    #[test]
    fn facets_match_brute_force_on_random_cuts_of_a_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for dim in 2..=4 {
            for _ in 0..20 {
                let (lo, hi) = (vec![-1.0; dim], vec![1.0; dim]);
                let mut dd = DoubleDescription::from_box(&lo, &hi, 1e-10);
                for _ in 0..10 {
                    let a: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let n = a.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let a: Vec<f64> = a.iter().map(|v| v / n).collect();
                    dd.add(a, rng.random_range(0.2..0.9));
                }
                let rows: Vec<(Vec<f64>, f64)> =
                    (0..dd.rows() as u32).map(|id| dd.row(id).clone()).collect();
                let got: Vec<usize> = (0..rows.len()).filter(|&k| dd.is_facet(k as u32)).collect();
                assert_eq!(got, brute_force_facets(&rows, dim), "dim {dim}");
            }
        }
    }

    #[test]
    fn a_facet_narrower_than_any_rank_tolerance_is_a_facet() {
        // The cube cut at a corner 1e-10 deep: the new facet is a triangle of side
        // about 1.4e-10, and the plane it replaces (x0 <= 1) is still a facet.
        let mut dd = DoubleDescription::from_box(&[-1.0; 3], &[1.0; 3], 1e-13);
        let n = 3f64.sqrt();
        let Cut::Added { id, removed } = dd.add(vec![1.0 / n; 3], (3.0 - 1e-10) / n) else {
            panic!("the corner cut was not added");
        };
        assert_eq!(removed, 1);
        assert!(dd.is_facet(id));
        assert!((0..dd.rows() as u32).all(|k| dd.is_facet(k)));
        // A cut through the cube's centre parallel to the first makes the corner
        // cut redundant (its face: no generator left).
        let Cut::Added { id: half, .. } = dd.add(vec![1.0 / n; 3], 0.0) else {
            panic!("the half-space cut was not added");
        };
        assert!(dd.is_facet(half));
        assert!(!dd.is_facet(id));
    }

    fn assert_same_points(got: &[Vec<f64>], want: &[Vec<f64>]) {
        assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
        for (g, w) in got.iter().zip(want) {
            for (p, q) in g.iter().zip(w) {
                assert!((p - q).abs() < 1e-8, "{g:?} vs {w:?}");
            }
        }
    }

    #[test]
    fn degenerate_cuts_through_vertices_keep_the_description_exact() {
        // Cuts through box corners and the centre: many generators tight on them.
        let mut dd = DoubleDescription::from_box(&[-1.0; 3], &[1.0; 3], 1e-10);
        let s = 1.0 / 3f64.sqrt();
        let cuts = [
            (vec![s, s, s], s),
            (vec![-s, -s, s], s),
            (vec![1.0, 0.0, 0.0], 0.0),
            (vec![0.0, 1.0, 0.0], 0.0),
        ];
        let mut rows: Vec<(Vec<f64>, f64)> = (0..6)
            .map(|k| {
                let mut a = vec![0.0; 3];
                a[k % 3] = if k < 3 { 1.0 } else { -1.0 };
                (a, 1.0)
            })
            .collect();
        for (a, b) in cuts {
            dd.add(a.clone(), b);
            rows.push((a, b));
            let mut got = sorted_vertices(&dd);
            got.iter_mut().flatten().for_each(|v| {
                if v.abs() < 1e-12 {
                    *v = 0.0
                }
            });
            assert_same_points(&got, &brute_force(&rows, 3));
        }
    }

    #[test]
    fn an_upward_ray_survives_lower_cuts_and_yields_the_epigraph() {
        // Epigraph of max(x, −x) on [−1, 1]: generators (±1, 0) via cuts.
        let rows = vec![
            (vec![1.0, 0.0], 1.0),
            (vec![-1.0, 0.0], 1.0),
            (vec![0.0, -1.0], 10.0),
        ];
        let mut dd = DoubleDescription::new(
            2,
            rows,
            vec![
                (vec![1.0, -10.0], false),
                (vec![-1.0, -10.0], false),
                (vec![0.0, 1.0], true),
            ],
            1e-12,
        );
        assert_eq!(dd.add(vec![0.0, -1.0], 10.0), Cut::Redundant); // t >= −10 again
        let r = std::f64::consts::FRAC_1_SQRT_2;
        assert!(matches!(dd.add(vec![r, -r], 0.0), Cut::Added { .. })); // t >= x
        assert!(matches!(dd.add(vec![-r, -r], 0.0), Cut::Added { .. })); // t >= −x
        assert_same_points(
            &sorted_vertices(&dd),
            &[vec![-1.0, 1.0], vec![0.0, 0.0], vec![1.0, 1.0]],
        );
        let rays: Vec<_> = dd.alive().filter(|&g| dd.generator(g).is_ray).collect();
        assert_eq!(rays.len(), 1);
        assert_eq!(dd.add(vec![0.0, -1.0], 5.0), Cut::Redundant);
    }
}
