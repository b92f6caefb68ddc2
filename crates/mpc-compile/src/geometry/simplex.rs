//! Points of a simplex: sampling uniformly and mapping barycentric coordinates.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The point `Σ_k λ_k v_k` of a piece with vertices `v_k`.
pub fn point_of(vertices: &[Vec<f64>], lambda: &[f64]) -> Vec<f64> {
    let mut theta = vec![0.0; vertices.first().map_or(0, Vec::len)];
    for (v, &l) in vertices.iter().zip(lambda) {
        for (t, x) in theta.iter_mut().zip(v) {
            *t += l * x;
        }
    }
    theta
}

/// Uniform sample of the unit simplex (normalised exponentials).
pub fn sample_simplex(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let e: Vec<f64> = (0..n).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|v| v / s).collect()
}

/// `Some(j)` when `v` is the unit vector e_j.
pub(crate) fn unit_index(v: &[f64]) -> Option<usize> {
    let j = v.iter().position(|&x| x == 1.0)?;
    v.iter()
        .enumerate()
        .all(|(i, &x)| i == j || x == 0.0)
        .then_some(j)
}
