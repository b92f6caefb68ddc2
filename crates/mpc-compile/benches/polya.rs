//! Pólya expansion at the UR5 size (nθ = 6, degree 2, Pólya degree 5, 100 decision
//! variables): building the operator, and applying it to one affine polynomial into a flat
//! buffer and into owned `AffineForm` rows.

use criterion::{criterion_group, criterion_main, Criterion};
use mpc_compile::polya::{monomial_count, AffineForm, HomogeneousPoly, PolyaOperator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const NTHETA: usize = 6;
const DEGREE: u32 = 2;
const POLYA_DEGREE: u32 = 5;
const NVAR: usize = 100;

/// A homogeneous polynomial with random affine coefficients in [−1, 1].
fn random_affine_poly(rng: &mut ChaCha8Rng) -> HomogeneousPoly {
    let forms: Vec<AffineForm> = (0..monomial_count(NTHETA, DEGREE).expect("count"))
        .map(|_| AffineForm {
            lin: (0..NVAR).map(|_| rng.random_range(-1.0..1.0)).collect(),
            constant: rng.random_range(-1.0..1.0),
        })
        .collect();
    HomogeneousPoly::from_forms(NTHETA, DEGREE, NVAR, &forms).expect("polynomial")
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("polya_ur5_size");
    group.bench_function("operator_build", |b| {
        b.iter(|| PolyaOperator::new(NTHETA, DEGREE, POLYA_DEGREE).expect("operator"))
    });
    let op = PolyaOperator::new(NTHETA, DEGREE, POLYA_DEGREE).expect("operator");
    let mut rng = ChaCha8Rng::seed_from_u64(55);
    let polys: Vec<HomogeneousPoly> = (0..64).map(|_| random_affine_poly(&mut rng)).collect();
    let mut i = 0;
    let mut buf = Vec::new();
    group.bench_function("apply_flat_into", |b| {
        b.iter(|| {
            i = (i + 1) % polys.len();
            op.apply_flat_into(&polys[i], &mut buf).expect("apply");
            buf.len()
        })
    });
    group.bench_function("apply_owned_rows", |b| {
        b.iter(|| {
            i = (i + 1) % polys.len();
            op.apply(&polys[i]).expect("apply").len()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
