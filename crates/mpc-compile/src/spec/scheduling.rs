//! The scheduling set S ⊆ Θ: a union of faces of the simplex Θ, each optionally split into
//! k^dim sub-simplices of equal volume (edgewise subdivision). See docs/formulation.md
//! ("Scheduling pieces") for what the compiler does with it and docs/spec.md for the syntax.

use super::error::{Ctx, SpecError, SpecErrorKind};
use super::schema::RawScheduling;
use super::Problem;

/// Largest number of pieces after subdivision (the runtime's `MAX_PIECES`).
pub(crate) const MAX_SCHEDULING_PIECES: usize = 4096;

/// The set θ can take, as the compiler uses it.
#[derive(Debug, Clone, PartialEq)]
pub struct SchedulingSet {
    /// The declared faces of Θ, each as its vertex indices in ascending order, in spec order.
    pub faces: Vec<Vec<usize>>,
    /// Subdivision factor k ≥ 1 of every face.
    pub split: usize,
    /// The pieces used by the compiler, in table order: every face subdivided, each piece
    /// as its vertices (points of Θ, length nθ). For `split = 1` a face's piece has the unit
    /// vectors of its indices, in ascending order.
    pub pieces: Vec<Vec<Vec<f64>>>,
}

impl SchedulingSet {
    /// Θ itself: one piece, the whole simplex (the default without `[scheduling]`).
    pub(crate) fn whole(ntheta: usize) -> Self {
        let face: Vec<usize> = (0..ntheta).collect();
        SchedulingSet {
            pieces: vec![subdivide(&face, ntheta, 1)
                .pop()
                .expect("split 1 gives one piece")],
            faces: vec![face],
            split: 1,
        }
    }

    /// True when the set is Θ with a single piece (tables are then format version 1 and the
    /// spec hash is that of a spec without `[scheduling]`).
    pub(crate) fn is_whole(&self, ntheta: usize) -> bool {
        self.split == 1 && self.faces.len() == 1 && self.faces[0].len() == ntheta
    }
}

/// `k^dim` with overflow reported as `None`.
fn pieces_of(dim: usize, k: usize) -> Option<usize> {
    let mut n: usize = 1;
    for _ in 0..dim {
        n = n.checked_mul(k)?;
    }
    Some(n)
}

/// Edgewise subdivision of the face with vertex indices `face` (ascending) into
/// `k^dim` simplices of equal volume, dim = `face.len() − 1`.
///
/// The face is mapped to `{x ∈ R^dim : k ≥ x_1 ≥ … ≥ x_dim ≥ 0}`, which the Kuhn
/// (Freudenthal) triangulation of the unit grid cuts into k^dim congruent simplices
/// `a, a + e_{π1}, a + e_{π1} + e_{π2}, …` (Edelsbrunner & Grayson, "Edgewise subdivision of a
/// simplex", 2000). They are enumerated depth first (deterministic), keeping only paths that
/// stay in the face, and mapped back by λ_0 = (k − x_1)/k, λ_i = (x_i − x_{i+1})/k,
/// λ_dim = x_dim/k.
pub(crate) fn subdivide(face: &[usize], ntheta: usize, k: usize) -> Vec<Vec<Vec<f64>>> {
    let dim = face.len() - 1;
    let to_theta = |x: &[usize]| -> Vec<f64> {
        let mut theta = vec![0.0; ntheta];
        for (i, &j) in face.iter().enumerate() {
            let upper = if i == 0 { k } else { x[i - 1] };
            let lower = if i == dim { 0 } else { x[i] };
            theta[j] = (upper - lower) as f64 / k as f64;
        }
        theta
    };
    // Ordered start points a (k ≥ a_1 ≥ … ≥ a_dim ≥ 0), lexicographic.
    let mut starts = Vec::new();
    let mut a = vec![0usize; dim];
    fn ordered(i: usize, hi: usize, a: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if i == a.len() {
            out.push(a.clone());
            return;
        }
        for v in 0..=hi {
            a[i] = v;
            ordered(i + 1, v, a, out);
        }
    }
    ordered(0, k, &mut a, &mut starts);
    let inside =
        |x: &[usize]| x.first().is_none_or(|&x1| x1 <= k) && x.windows(2).all(|w| w[0] >= w[1]);
    let mut out = Vec::new();
    for start in starts {
        // Depth-first over the permutations π, extending the path one unit step at a time.
        let mut stack: Vec<(Vec<Vec<usize>>, Vec<bool>)> =
            vec![(vec![start.clone()], vec![false; dim])];
        let mut found = Vec::new();
        while let Some((path, used)) = stack.pop() {
            if path.len() == dim + 1 {
                found.push(path);
                continue;
            }
            // Push in reverse so that axis 0 is explored first.
            for axis in (0..dim).rev() {
                if used[axis] {
                    continue;
                }
                let mut next = path.last().expect("path starts non-empty").clone();
                next[axis] += 1;
                if inside(&next) {
                    let mut p = path.clone();
                    p.push(next);
                    let mut u = used.clone();
                    u[axis] = true;
                    stack.push((p, u));
                }
            }
        }
        for path in found {
            out.push(path.iter().map(|x| to_theta(x)).collect());
        }
    }
    out
}

/// Validates `[scheduling]` against nθ and subdivides it.
pub(crate) fn validate(
    ctx: Ctx<'_>,
    raw: &RawScheduling,
    ntheta: usize,
) -> Result<SchedulingSet, SpecError> {
    use SpecErrorKind::Value;
    // Without `pieces`, S = Θ: the one face of every vertex (which `split` may subdivide).
    let Some(listed) = &raw.pieces else {
        return finish(ctx, raw, vec![(0..ntheta).collect()], ntheta);
    };
    let mut faces: Vec<Vec<usize>> = Vec::with_capacity(listed.value.len());
    for (p, piece) in listed.value.iter().enumerate() {
        for (i, &v) in piece.value.iter().enumerate() {
            if v >= ntheta {
                return Err(ctx.err(
                    Value,
                    piece.part(i),
                    piece.part_path(i),
                    format!(
                        "vertex index {v} out of range: system.A has {ntheta} vertices (0..={})",
                        ntheta - 1
                    ),
                ));
            }
            if piece.value[..i].contains(&v) {
                return Err(ctx.err(
                    Value,
                    piece.part(i),
                    piece.part_path(i),
                    format!("vertex index {v} repeated in this piece"),
                ));
            }
        }
        let mut face = piece.value.clone();
        face.sort_unstable();
        for (q, other) in faces.iter().enumerate() {
            let within = |a: &[usize], b: &[usize]| a.iter().all(|v| b.contains(v));
            let (inner, outer) = if within(&face, other) {
                (p, q)
            } else if within(other, &face) {
                (q, p)
            } else {
                continue;
            };
            return Err(ctx.err(
                Value,
                listed.part(p),
                listed.part_path(p),
                format!(
                    "scheduling.pieces[{inner}] is contained in scheduling.pieces[{outer}] \
                     (a piece must not be a face of another; list each face once)"
                ),
            ));
        }
        faces.push(face);
    }
    finish(ctx, raw, faces, ntheta)
}

/// Checks `split` against the faces and subdivides them.
fn finish(
    ctx: Ctx<'_>,
    raw: &RawScheduling,
    faces: Vec<Vec<usize>>,
    ntheta: usize,
) -> Result<SchedulingSet, SpecError> {
    use SpecErrorKind::Value;
    let split = raw.split.as_ref().map_or(1, |s| s.value);
    let split_err = |msg: String| match &raw.split {
        Some(s) => ctx.err(Value, &s.span, &s.path, msg),
        None => ctx.err(Value, &raw.span, "scheduling", msg),
    };
    if split == 0 {
        return Err(split_err("split must be >= 1, found 0".into()));
    }
    let mut total: usize = 0;
    for face in &faces {
        total = pieces_of(face.len() - 1, split)
            .and_then(|n| total.checked_add(n))
            .filter(|&n| n <= MAX_SCHEDULING_PIECES)
            .ok_or_else(|| {
                split_err(format!(
                    "split = {split} makes more than {MAX_SCHEDULING_PIECES} pieces \
                     (each face of dimension d gives split^d); lower split or list fewer faces"
                ))
            })?;
    }
    let pieces = faces
        .iter()
        .flat_map(|f| subdivide(f, ntheta, split))
        .collect();
    Ok(SchedulingSet {
        faces,
        split,
        pieces,
    })
}

/// `Σ_j v_j M_j` over the vertex data `ms`; `v = e_j` returns `ms[j]` exactly.
fn combine<T: Clone>(ms: &[T], v: &[f64], axpy: impl Fn(&mut T, f64, &T), zero: T) -> T {
    if let Some(j) = crate::geometry::unit_index(v) {
        return ms[j].clone();
    }
    let mut out = zero;
    for (m, &vj) in ms.iter().zip(v) {
        if vj != 0.0 {
            axpy(&mut out, vj, m);
        }
    }
    out
}

fn combine_matrices(ms: &[Vec<Vec<f64>>], v: &[f64]) -> Vec<Vec<f64>> {
    let zero: Vec<Vec<f64>> = ms[0].iter().map(|r| vec![0.0; r.len()]).collect();
    combine(
        ms,
        v,
        |out, s, m| {
            for (orow, mrow) in out.iter_mut().zip(m) {
                for (o, x) in orow.iter_mut().zip(mrow) {
                    *o += s * x;
                }
            }
        },
        zero,
    )
}

fn combine_vectors(ms: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
    combine(
        ms,
        v,
        |out, s, m| {
            for (o, x) in out.iter_mut().zip(m) {
                *o += s * x;
            }
        },
        vec![0.0; ms[0].len()],
    )
}

impl Problem {
    /// The problem restricted to one piece: its vertex systems are those of `self` at the
    /// piece's vertices (A(v_k), B(v_k), E(v_k), f(v_k)), so θ ∈ piece with barycentric
    /// coordinates λ is the restricted problem's "θ". Everything else is unchanged; the
    /// restricted problem's scheduling set is its whole simplex.
    pub(crate) fn restricted_to(&self, vertices: &[Vec<f64>]) -> Problem {
        let mut p = self.clone();
        p.ntheta = vertices.len();
        p.a = vertices
            .iter()
            .map(|v| combine_matrices(&self.a, v))
            .collect();
        p.b = vertices
            .iter()
            .map(|v| combine_matrices(&self.b, v))
            .collect();
        p.e = vertices
            .iter()
            .map(|v| combine_matrices(&self.e, v))
            .collect();
        p.f = vertices
            .iter()
            .map(|v| combine_vectors(&self.f, v))
            .collect();
        p.scheduling = SchedulingSet::whole(vertices.len());
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume_ok(pieces: &[Vec<Vec<f64>>], face: &[usize]) {
        // Every piece has the vertices of the face's lattice and lies in the face.
        for p in pieces {
            for v in p {
                assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                for (j, &x) in v.iter().enumerate() {
                    assert!(x >= 0.0);
                    if !face.contains(&j) {
                        assert_eq!(x, 0.0);
                    }
                }
            }
        }
    }

    #[test]
    fn subdivision_counts_and_cover() {
        for (face, k) in [(vec![0, 1], 4), (vec![0, 1, 2], 3), (vec![1, 2, 3, 4], 2)] {
            let pieces = subdivide(&face, 5, k);
            let dim = face.len() - 1;
            assert_eq!(pieces.len(), k.pow(dim as u32));
            volume_ok(&pieces, &face);
            // Distinct pieces.
            for i in 0..pieces.len() {
                for j in 0..i {
                    assert_ne!(pieces[i], pieces[j]);
                }
            }
        }
        // split 1: the face itself, unit vectors in ascending order.
        let one = subdivide(&[1, 3], 4, 1);
        assert_eq!(
            one,
            vec![vec![vec![0.0, 1.0, 0.0, 0.0], vec![0.0, 0.0, 0.0, 1.0]]]
        );
        // A vertex cannot be split.
        assert_eq!(subdivide(&[2], 3, 5).len(), 1);
    }

    #[test]
    fn subdivided_triangle_covers_random_points_with_equal_areas() {
        use rand::{Rng, SeedableRng};
        let pieces = subdivide(&[0, 1, 2], 3, 4);
        let area = |p: &Vec<Vec<f64>>| {
            let (a, b, c) = (&p[0], &p[1], &p[2]);
            ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0
        };
        for p in &pieces {
            assert!((area(p) - area(&pieces[0])).abs() < 1e-12);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..500 {
            let (x, y): (f64, f64) = (rng.random(), rng.random());
            let (x, y) = if x + y > 1.0 {
                (1.0 - x, 1.0 - y)
            } else {
                (x, y)
            };
            let theta = [x, y, 1.0 - x - y];
            let inside = pieces.iter().filter(|p| {
                // barycentric in the 2-D (θ0, θ1) chart
                let (a, b, c) = (&p[0], &p[1], &p[2]);
                let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
                let l1 =
                    ((theta[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (theta[1] - a[1])) / det;
                let l2 =
                    ((b[0] - a[0]) * (theta[1] - a[1]) - (theta[0] - a[0]) * (b[1] - a[1])) / det;
                l1 >= -1e-12 && l2 >= -1e-12 && l1 + l2 <= 1.0 + 1e-12
            });
            assert!(inside.count() >= 1, "{theta:?} not covered");
        }
    }
}
