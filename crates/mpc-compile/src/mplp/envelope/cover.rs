//! Fewer affine pieces for an intermediate stage's J̃: a subset of the envelope's pieces, each
//! raised by its own constant, that still bounds J from above, within what each simplex's
//! certified gap leaves of the tolerance.
//!
//! Every affine piece of J̃ becomes an epigraph row of the stage before, times its Pólya
//! monomials, so the pieces, not the simplices, set the size of the next stage's LPs. On a
//! simplex s of the envelope with vertices v (samples z_v, J_v) and interpolant p_s:
//! - a raised piece `p_k + c_k` with `p_k(z_v) + c_k >= J_v` at every vertex is ≥ p_s on s
//!   (both affine), hence ≥ J there (J ≤ p_s by convexity): the max of raised pieces that
//!   cover every simplex is an upper bound of J on X̃;
//! - `J̃' − p_s` is convex on s (a max of affine functions minus an affine one), so its
//!   largest value on s is at a vertex: `J̃' − J <= gap_s + max_v (J̃'(z_v) − J_v)` on s, with
//!   no LP beyond the envelope's own.
//!
//! Each piece is raised as far as every vertex's allowance permits (`c_k` the smallest
//! `J_v + σ_v − p_k(z_v)`, σ_v what the simplices around v leave of their tolerance), and
//! the pieces are chosen greedily, the one covering the most simplices first (set cover: the
//! smallest cover is NP-hard, the greedy one is within a logarithmic factor of it).

use std::collections::BinaryHeap;

use rayon::prelude::*;

use crate::dense::dot;

/// The chosen pieces and the certified bound of `J̃' − J` over the simplices.
pub(super) struct Covered {
    /// `(a, b)`: J̃'(z) = max a'z + b.
    pub(super) pieces: Vec<(Vec<f64>, f64)>,
    /// Largest over the simplices of `gap_s + max(0, max_v J̃'(z_v) − J_v)`.
    pub(super) bound: f64,
}

/// The envelope's data the cover reads.
pub(super) struct Envelope<'a> {
    /// Sample points and values (indexed by the simplices).
    pub(super) points: &'a [Vec<f64>],
    pub(super) values: &'a [f64],
    /// Simplices (sample indices).
    pub(super) simplices: &'a [Vec<usize>],
    /// Candidate pieces and, for each simplex, the candidate that is its interpolant.
    pub(super) pieces: &'a [(Vec<f64>, f64)],
    pub(super) piece_of: &'a [usize],
    /// Certified `max (p_s − J)` on each simplex.
    pub(super) gap: &'a [f64],
    /// The bound each simplex may reach.
    pub(super) target: &'a [f64],
}

/// The greedy cover (see the module docs).
pub(super) fn cover(e: &Envelope<'_>) -> Covered {
    // The vertices, compactly indexed, and their allowances.
    let mut index = vec![usize::MAX; e.points.len()];
    let mut vertices = Vec::new();
    for s in e.simplices {
        for &v in s {
            if index[v] == usize::MAX {
                index[v] = vertices.len();
                vertices.push(v);
            }
        }
    }
    let mut allowance = vec![f64::INFINITY; vertices.len()];
    for (s, simplex) in e.simplices.iter().enumerate() {
        let room = (e.target[s] - e.gap[s]).max(0.0);
        for &v in simplex {
            let a = &mut allowance[index[v]];
            *a = a.min(room);
        }
    }
    // Each candidate's values at the vertices, and how far it may rise.
    let at: Vec<Vec<f64>> = e
        .pieces
        .par_iter()
        .map(|(a, b)| vertices.iter().map(|&v| dot(a, &e.points[v]) + b).collect())
        .collect();
    let below = |k: usize, s: &[usize]| -> f64 {
        s.iter()
            .map(|&v| e.values[v] - at[k][index[v]])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let mut rise: Vec<f64> = at
        .par_iter()
        .map(|row| {
            row.iter()
                .zip(&vertices)
                .zip(&allowance)
                .map(|((p, &v), s)| e.values[v] + s - p)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    // A candidate always covers its own simplices (round-off of the interpolation may put it
    // a hair below a vertex's value; the bound counts what it then rises above the others).
    for (s, simplex) in e.simplices.iter().enumerate() {
        let k = e.piece_of[s];
        rise[k] = rise[k].max(below(k, simplex));
    }
    let covers: Vec<Vec<u32>> = (0..e.pieces.len())
        .into_par_iter()
        .map(|k| {
            (0..e.simplices.len())
                .filter(|&s| below(k, &e.simplices[s]) <= rise[k])
                .map(|s| s as u32)
                .collect()
        })
        .collect();
    // Greedy set cover with lazy counts: (uncovered simplices it covers, lowest index first).
    let mut covered = vec![false; e.simplices.len()];
    let mut left = e.simplices.len();
    let mut heap: BinaryHeap<(usize, std::cmp::Reverse<usize>)> = covers
        .iter()
        .enumerate()
        .map(|(k, c)| (c.len(), std::cmp::Reverse(k)))
        .collect();
    let mut chosen = Vec::new();
    while left > 0 {
        let Some((count, std::cmp::Reverse(k))) = heap.pop() else {
            break;
        };
        let now = covers[k].iter().filter(|&&s| !covered[s as usize]).count();
        if now < count {
            if now > 0 {
                heap.push((now, std::cmp::Reverse(k)));
            }
            continue;
        }
        for &s in &covers[k] {
            if !covered[s as usize] {
                covered[s as usize] = true;
                left -= 1;
            }
        }
        chosen.push(k);
    }
    chosen.sort_unstable();
    let pieces: Vec<(Vec<f64>, f64)> = chosen
        .iter()
        .map(|&k| (e.pieces[k].0.clone(), e.pieces[k].1 + rise[k]))
        .collect();
    // J̃' at the vertices, and the bound per simplex.
    let top: Vec<f64> = vertices
        .par_iter()
        .map(|&v| {
            pieces
                .iter()
                .map(|(a, b)| dot(a, &e.points[v]) + b)
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let bound = e
        .simplices
        .iter()
        .enumerate()
        .map(|(s, simplex)| {
            let over = simplex
                .iter()
                .map(|&v| top[index[v]] - e.values[v])
                .fold(0.0f64, f64::max);
            e.gap[s] + over
        })
        .fold(0.0f64, f64::max);
    Covered { pieces, bound }
}
