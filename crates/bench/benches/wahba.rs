//! The two-vector attitude: Markley's closed form against the 3 × 3 SVD path.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;
use tscal_core::so3;
use tscal_core::wahba::{VectorObservation, solve_svd, solve_two};

fn bench(c: &mut Criterion) {
    // A sensor-like pair: a near-horizontal beam and the vertical, weights of Table 1's noise.
    let truth = so3::exp(&Vector3::new(0.05, -0.1, 1.2));
    let beam_in_c = Vector3::new(0.01, -0.02, 1.0).normalize();
    let up_in_c = Vector3::new(0.1, 0.99, 0.05).normalize();
    let beam = VectorObservation {
        in_ref: truth * beam_in_c + Vector3::new(1e-5, 0.0, -1e-5),
        in_body: beam_in_c,
        weight: 1.0,
    };
    let up = VectorObservation {
        in_ref: truth * up_in_c + Vector3::new(0.0, 2e-5, 0.0),
        in_body: up_in_c,
        weight: 2.6,
    };
    let mut group = c.benchmark_group("wahba");
    group.bench_function("closed_form", |b| {
        b.iter(|| solve_two(black_box(&beam), black_box(&up)))
    });
    group.bench_function("svd", |b| b.iter(|| solve_svd(black_box(&[beam, up]))));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
