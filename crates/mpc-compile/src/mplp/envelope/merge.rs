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
/// Fits of a region's law with its neighbours solved at a time (in parallel; the first that
/// holds, in the frontier's order, is taken, so the result does not depend on the threads).
const FIT_BATCH: usize = 2;
/// Most simplices added at once to keep a region convex.
const CLOSURE_MOST: usize = 12;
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
#[derive(Clone)]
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

    /// Whether every vertex lies inside every boundary facet's hyperplane (the module docs'
    /// test, for the whole region).
    fn convex(&self) -> bool {
        self.violated_facets().next().is_none()
    }

    /// The boundary facets with a vertex of the region outside their hyperplane.
    fn violated_facets(&self) -> impl Iterator<Item = &Vec<usize>> + '_ {
        self.boundary
            .iter()
            .filter(|(_, &at)| self.vertices.iter().any(|&z| self.outside(at, z)))
            .map(|(f, _)| f)
    }

    /// The simplices to add with `t` for a convex union: `t`, then the free neighbours across
    /// the boundary facets that a vertex lies outside of, round after round, until the union
    /// is convex. None when a round finds no free neighbour for such a facet, or the set
    /// passes `most` simplices.
    fn convex_closure(
        &self,
        t: usize,
        free: impl Fn(usize) -> bool,
        by_facet: &BTreeMap<Vec<usize>, Vec<usize>>,
        most: usize,
    ) -> Option<(Vec<usize>, Self)> {
        let mut trial = self.clone();
        let mut set = vec![t];
        trial.add(t);
        while !trial.convex() {
            let mut fill: BTreeSet<usize> = BTreeSet::new();
            for f in trial.violated_facets() {
                let (member, _) = trial.boundary[f];
                let across = by_facet[f].iter().copied().find(|&k| k != member)?;
                if !free(across) || set.contains(&across) {
                    return None;
                }
                fill.insert(across);
            }
            if set.len() + fill.len() > most {
                return None;
            }
            for k in fill {
                trial.add(k);
                set.push(k);
            }
        }
        Some((set, trial))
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
    fit_laws: bool,
    progress: super::Progress<'_>,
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
    let to_place = order.len();
    let report = |regions: &[MergedRegion], assigned: &[bool]| {
        progress(super::EnvelopeProgress::Merged {
            placed: assigned.iter().filter(|&&a| a).count(),
            simplices: to_place,
            regions: regions.len(),
        })
    };
    for seed in order {
        if assigned[seed] {
            continue;
        }
        let mut law = laws[seed].clone().expect("seeds have laws");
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
            report(&regions, &assigned);
            continue;
        }
        // The law's test on each simplex met, for this region and its current law.
        let mut holds: BTreeMap<usize, bool> = BTreeMap::new();
        // Simplices whose fit with the region failed are not tried again for it: a law on a
        // larger union would hold on the smaller one too (though the simplices that make the
        // union convex may differ by then, so this saves fits rather than proves a refusal).
        let mut fit_refused: BTreeSet<usize> = BTreeSet::new();
        loop {
            let frontier: BTreeSet<usize> = region
                .boundary
                .keys()
                .flat_map(|f| by_facet[f].iter().copied())
                .filter(|&k| !assigned[k] && planes[k].is_some())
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
            for &k in &frontier {
                if holds[&k] && !assigned[k] && region.convex_with(k) {
                    region.add(k);
                    assigned[k] = true;
                    added = true;
                }
            }
            if added {
                continue;
            }
            if !fit_laws {
                break;
            }
            // The law extends to no neighbour: a law fitted to the region and one neighbour
            // (the two-parameter merge's second step), with the neighbours that make their
            // union convex, tested on their hull, replaces it.
            let free = |k: usize| !assigned[k] && planes[k].is_some();
            let candidates: Vec<(usize, Vec<usize>, Growing<'_>)> = frontier
                .iter()
                .copied()
                .filter(|k| !fit_refused.contains(k))
                .filter_map(|k| {
                    let (set, trial) = region.convex_closure(k, free, &by_facet, CLOSURE_MOST)?;
                    Some((k, set, trial))
                })
                .collect();
            let mut fitted = None;
            for chunk in candidates.chunks(FIT_BATCH) {
                let tries: Vec<Option<Law>> = chunk
                    .par_iter()
                    .map(|(_, _, trial)| {
                        let ids: Vec<usize> = trial.vertices.iter().copied().collect();
                        let law = test.fit(&ids)?;
                        test.holds(&ids, &law).then_some(law)
                    })
                    .collect();
                for ((k, set, trial), found) in chunk.iter().zip(tries) {
                    match found {
                        Some(found) if fitted.is_none() => {
                            fitted = Some((set.clone(), trial.clone(), found))
                        }
                        Some(_) => {}
                        None => {
                            fit_refused.insert(*k);
                        }
                    }
                }
                if fitted.is_some() {
                    break;
                }
            }
            let Some((set, trial, fitted)) = fitted else {
                break;
            };
            for k in set {
                assigned[k] = true;
            }
            region = trial;
            law = fitted;
            holds.clear();
        }
        let (a, b) = region.rows();
        regions.push(MergedRegion { a, b, law });
        report(&regions, &assigned);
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

    /// A = (0,0) (1,0) (0,1), C = (1,0) (0,1) (2,−0.5) (reflex at (1,0) with A), and D =
    /// (0,0) (1,0) (2,−0.5), across A's facet that C's far vertex lies outside of: the three
    /// tile the triangle (0,0) (2,−0.5) (0,1).
    fn notch() -> Envelope {
        let mut env = plane();
        env.points = vec![
            vec![0.0, 0.0],
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![2.0, -0.5],
        ];
        env.values = vec![0.0; 4];
        env.decisions = vec![vec![0.0]; 4];
        env.simplices = vec![vec![0, 1, 2], vec![1, 2, 3], vec![0, 1, 3]];
        env
    }

    fn by_facet(env: &Envelope) -> BTreeMap<Vec<usize>, Vec<usize>> {
        let mut map: BTreeMap<Vec<usize>, Vec<usize>> = BTreeMap::new();
        for (k, s) in env.simplices.iter().enumerate() {
            for (f, _) in facets(s) {
                map.entry(f).or_default().push(k);
            }
        }
        map
    }

    #[test]
    fn a_reflex_union_is_closed_by_the_neighbour_across_the_facet_it_breaks() {
        let env = notch();
        let planes = facet_planes(&env);
        let facets = by_facet(&env);
        let region = growing(&env, &planes, 0);
        assert!(!region.convex_with(1), "A ∪ C is reflex at (1, 0)");
        let (set, closed) = region
            .convex_closure(1, |_| true, &facets, 12)
            .expect("D closes it");
        assert_eq!(set, vec![1, 2]);
        assert!(closed.convex());
        let (a, b) = closed.rows();
        assert_eq!(a.len(), 3, "the big triangle's three sides: {a:?} {b:?}");
        // D taken, or a budget of one simplex: no convex closure.
        assert!(region.convex_closure(1, |k| k != 2, &facets, 12).is_none());
        assert!(region.convex_closure(1, |_| true, &facets, 1).is_none());
        // A convex union needs nothing more.
        let square = plane();
        let planes = facet_planes(&square);
        let (set, _) = growing(&square, &planes, 0)
            .convex_closure(1, |_| true, &by_facet(&square), 12)
            .expect("the square is convex");
        assert_eq!(set, vec![1]);
    }

    #[test]
    fn the_volume_is_the_vertex_determinant() {
        let env = plane();
        // |det [z_0 z_1 z_2; 1 1 1]| = 2 · area.
        assert!((volume(&env, &env.simplices[0]) - 1.0).abs() < 1e-15);
        assert!((volume(&env, &env.simplices[2]) - 0.5).abs() < 1e-12);
    }
}
