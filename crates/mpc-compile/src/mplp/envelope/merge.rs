//! Merging the first stage's simplices into convex polytopes that share one law: the
//! two-parameter merge ([`crate::mplp::approximate`]) in any number of parameters.
//!
//! A region grows from a seed simplex, largest volume first, by the simplices across its
//! boundary facets on which the seed's law holds ([`LawTest::holds`]: feasible at their
//! vertices, hence on them, and within the tolerance by their excess LP) and whose union with
//! the region stays convex. Every region is thus a convex union of simplices, on each of
//! which its law is feasible and within the tolerance: the first stage's certificate holds
//! region by region, and the regions tile what the simplices tiled. A thin seed (see
//! [`super::laws`]) does not grow: its law's gain is of order 1/height, and extended over more
//! simplices it would amplify the round-off of every vertex read back from the rows; a thin
//! simplex may join a region grown from a fat seed, whose law it then takes.
//!
//! Convexity is tested on vertices only. A union of simplices joined through facets is
//! convex when every vertex lies inside the hyperplane of every boundary facet (a facet of
//! one member only): a point outside the union would be reached from inside by crossing a
//! boundary facet's hyperplane outwards, and could not be back inside it. Conversely a
//! convex union has every boundary facet on a supporting hyperplane. So the test is exact,
//! up to [`CONVEX`], and the region's rows are its boundary facets' hyperplanes, coplanar
//! ones once.

use std::collections::{BTreeMap, BTreeSet};

use rayon::prelude::*;

use super::laws::{thinness, Law, LawTest, THIN};
use super::{Envelope, Interpolation};
use crate::dense::dot;

/// A vertex counts as inside a hyperplane when it is at most this far outside it, relative
/// to the set's scale: coplanar facets (round-off of the lifted hull's coordinates) join.
const CONVEX: f64 = 1e-9;
/// Two boundary facets are one row when their unit normals differ by at most this (∞-norm)
/// and their offsets by at most [`CONVEX`] times the scale.
const COPLANAR_NORMAL: f64 = 1e-9;

/// A hyperplane `normal·z <= offset`, unit normal.
type Hyperplane = (Vec<f64>, f64);
/// A simplex's facet hyperplanes, opposite each of its vertices (None without a law).
type FacetPlanes = Option<Vec<Hyperplane>>;

/// A merged region: its rows `a z <= b` (unit normals) and its law.
pub(super) struct MergedRegion {
    pub a: Vec<Vec<f64>>,
    pub b: Vec<f64>,
    pub law: Law,
}

/// A simplex's facet opposite its vertex `i`: `normal·z <= offset`, unit normal.
fn facet_plane(interp: &Interpolation, i: usize, n: usize) -> Hyperplane {
    let row = &interp.lambda[i];
    let norm = dot(&row[..n], &row[..n]).sqrt();
    (row[..n].iter().map(|v| -v / norm).collect(), row[n] / norm)
}

/// |det| of the simplex's vertex matrix `[z_0 … z_n; 1 … 1]` (n! times its volume), by
/// Gaussian elimination with partial pivoting.
fn volume(env: &Envelope, s: &[usize]) -> f64 {
    let k = s.len();
    let mut m: Vec<Vec<f64>> = (0..k)
        .map(|row| {
            s.iter()
                .map(|&i| if row + 1 < k { env.points[i][row] } else { 1.0 })
                .collect()
        })
        .collect();
    let mut det = 1.0;
    for col in 0..k {
        let pivot = (col..k)
            .max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))
            .expect("non-empty");
        if m[pivot][col] == 0.0 {
            return 0.0;
        }
        m.swap(col, pivot);
        det *= m[col][col];
        let (top, below) = m.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for row in below {
            let f = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
        }
    }
    det.abs()
}

/// The facets of simplex `s`: (sorted vertex set without `s[i]`, i).
fn facets(s: &[usize]) -> impl Iterator<Item = (Vec<usize>, usize)> + '_ {
    (0..s.len()).map(move |skip| {
        let f: Vec<usize> = s
            .iter()
            .enumerate()
            .filter(|&(q, _)| q != skip)
            .map(|(_, &v)| v)
            .collect();
        (f, skip)
    })
}

/// One region while it grows.
struct Growing<'a> {
    env: &'a Envelope,
    planes: &'a [FacetPlanes],
    /// Boundary facets: facet → (member simplex, its vertex opposite the facet).
    boundary: BTreeMap<Vec<usize>, (usize, usize)>,
    vertices: BTreeSet<usize>,
    tolerance: f64,
}

impl Growing<'_> {
    fn outside(&self, (k, i): (usize, usize), z: usize) -> bool {
        let (normal, offset) = &self.planes[k].as_ref().expect("a member has planes")[i];
        dot(normal, &self.env.points[z]) - offset > self.tolerance
    }

    /// Whether the union with simplex `t` is convex (see the module docs).
    fn convex_with(&self, t: usize) -> bool {
        let s = &self.env.simplices[t];
        let new_vertices: Vec<usize> = s
            .iter()
            .copied()
            .filter(|v| !self.vertices.contains(v))
            .collect();
        let mut shared = BTreeSet::new();
        let mut new_facets = Vec::new();
        for (f, i) in facets(s) {
            if self.boundary.contains_key(&f) {
                shared.insert(f);
            } else {
                new_facets.push((t, i));
            }
        }
        for (f, &at) in &self.boundary {
            if !shared.contains(f) && new_vertices.iter().any(|&z| self.outside(at, z)) {
                return false;
            }
        }
        new_facets
            .iter()
            .all(|&at| self.vertices.iter().all(|&z| !self.outside(at, z)))
    }

    fn add(&mut self, t: usize) {
        let s = &self.env.simplices[t];
        for (f, i) in facets(s) {
            if self.boundary.remove(&f).is_none() {
                self.boundary.insert(f, (t, i));
            }
        }
        self.vertices.extend(s.iter().copied());
    }

    /// The region's rows: its boundary facets' hyperplanes, coplanar ones once (the loosest).
    fn rows(&self) -> (Vec<Vec<f64>>, Vec<f64>) {
        let mut rows: Vec<Hyperplane> = Vec::new();
        for &(k, i) in self.boundary.values() {
            let (normal, offset) = &self.planes[k].as_ref().expect("a member has planes")[i];
            let same = rows.iter_mut().find(|(a, b)| {
                (b - offset).abs() <= self.tolerance
                    && a.iter()
                        .zip(normal)
                        .all(|(x, y)| (x - y).abs() <= COPLANAR_NORMAL)
            });
            match same {
                Some(row) => row.1 = row.1.max(*offset),
                None => rows.push((normal.clone(), *offset)),
            }
        }
        rows.into_iter().unzip()
    }
}

/// The merged regions of the simplices with a law (`laws[k]`, None for a flat simplex, which
/// gets no region), in seed order.
pub(super) fn merge(
    env: &Envelope,
    interpolations: &[Option<Interpolation>],
    laws: &[Option<Law>],
    test: &LawTest<'_>,
    scale: f64,
) -> Vec<MergedRegion> {
    let n = env.points[0].len();
    let planes: Vec<FacetPlanes> = interpolations
        .iter()
        .zip(laws)
        .map(|(interp, law)| {
            let interp = interp.as_ref()?;
            law.as_ref()?;
            Some((0..=n).map(|i| facet_plane(interp, i, n)).collect())
        })
        .collect();
    let mut by_facet: BTreeMap<Vec<usize>, Vec<usize>> = BTreeMap::new();
    for (k, s) in env.simplices.iter().enumerate() {
        for (f, _) in facets(s) {
            by_facet.entry(f).or_default().push(k);
        }
    }
    let volumes: Vec<f64> = env.simplices.iter().map(|s| volume(env, s)).collect();
    let mut order: Vec<usize> = (0..env.simplices.len())
        .filter(|&k| laws[k].is_some())
        .collect();
    order.sort_by(|&a, &b| volumes[b].total_cmp(&volumes[a]).then(a.cmp(&b)));
    let mut assigned = vec![false; env.simplices.len()];
    let mut regions = Vec::new();
    for seed in order {
        if assigned[seed] {
            continue;
        }
        let law = laws[seed].clone().expect("seeds have laws");
        assigned[seed] = true;
        let mut region = Growing {
            env,
            planes: &planes,
            boundary: BTreeMap::new(),
            vertices: BTreeSet::new(),
            tolerance: CONVEX * scale,
        };
        region.add(seed);
        let thin_seed = interpolations[seed]
            .as_ref()
            .is_some_and(|i| thinness(env, &env.simplices[seed], i) < THIN);
        if thin_seed {
            let (a, b) = region.rows();
            regions.push(MergedRegion { a, b, law });
            continue;
        }
        // The law's test on each simplex met, for this region.
        let mut holds: BTreeMap<usize, bool> = BTreeMap::new();
        loop {
            let frontier: BTreeSet<usize> = region
                .boundary
                .keys()
                .flat_map(|f| by_facet[f].iter().copied())
                .filter(|&k| !assigned[k] && planes[k].is_some())
                .filter(|k| holds.get(k) != Some(&false))
                .collect();
            let untested: Vec<usize> = frontier
                .iter()
                .copied()
                .filter(|k| !holds.contains_key(k))
                .collect();
            let results: Vec<bool> = untested
                .par_iter()
                .map(|&k| test.holds(&env.simplices[k], &law))
                .collect();
            holds.extend(untested.into_iter().zip(results));
            let mut added = false;
            for k in frontier {
                if holds[&k] && !assigned[k] && region.convex_with(k) {
                    region.add(k);
                    assigned[k] = true;
                    added = true;
                }
            }
            if !added {
                break;
            }
        }
        let (a, b) = region.rows();
        regions.push(MergedRegion { a, b, law });
    }
    regions
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::HPolytope;

    /// Triangles in the plane: A = (0,0) (1,0) (0,1); B = (1,0) (0,1) (1,1) completes the unit
    /// square; C = (1,0) (0,1) (2,−0.5) makes the corner (1,0) reflex.
    fn plane() -> Envelope {
        let points = vec![
            vec![0.0, 0.0],
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![1.0, 1.0],
            vec![2.0, -0.5],
        ];
        Envelope {
            values: vec![0.0; points.len()],
            decisions: vec![vec![0.0]; points.len()],
            simplices: vec![vec![0, 1, 2], vec![1, 2, 3], vec![1, 2, 4]],
            set: HPolytope::from_box(&[0.0, -1.0], &[2.0, 1.0]),
            pieces: Vec::new(),
            report: Default::default(),
            active: Vec::new(),
            planes: Vec::new(),
            points,
        }
    }

    fn growing<'a>(env: &'a Envelope, planes: &'a [FacetPlanes], seed: usize) -> Growing<'a> {
        let mut g = Growing {
            env,
            planes,
            boundary: BTreeMap::new(),
            vertices: BTreeSet::new(),
            tolerance: CONVEX,
        };
        g.add(seed);
        g
    }

    fn facet_planes(env: &Envelope) -> Vec<FacetPlanes> {
        env.simplices
            .iter()
            .map(|s| {
                let i = env.interpolation(s).expect("a proper triangle");
                Some((0..3).map(|k| facet_plane(&i, k, 2)).collect())
            })
            .collect()
    }

    #[test]
    fn a_convex_union_joins_and_a_reflex_one_does_not() {
        let env = plane();
        let planes = facet_planes(&env);
        let region = growing(&env, &planes, 0);
        assert!(region.convex_with(1), "the square is convex");
        assert!(!region.convex_with(2), "the corner (1, 0) is reflex");
    }

    #[test]
    fn the_rows_of_a_merged_square_are_its_four_sides() {
        let env = plane();
        let planes = facet_planes(&env);
        let mut region = growing(&env, &planes, 0);
        region.add(1);
        let (a, b) = region.rows();
        assert_eq!(a.len(), 4, "{a:?} {b:?}");
        let square = HPolytope::new(a, b);
        for (z, inside) in [
            ([0.5, 0.5], true),
            ([0.99, 0.99], true),
            ([1.01, 0.5], false),
            ([0.5, -0.01], false),
        ] {
            assert_eq!(square.contains(&z, 0.0), inside, "{z:?}");
        }
    }

    #[test]
    fn the_volume_is_the_vertex_determinant() {
        let env = plane();
        // |det [z_0 z_1 z_2; 1 1 1]| = 2 · area.
        assert!((volume(&env, &env.simplices[0]) - 1.0).abs() < 1e-15);
        assert!((volume(&env, &env.simplices[2]) - 0.5).abs() < 1e-12);
    }
}
