//! `unproject` per point (one at a time, and through `unproject_many`) over every 16th pixel
//! corner of a 1280 × 1024 image, and `project`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use tscal_core::camera::{Intrinsics, Pixel, UnprojectError, Unprojector};

/// Every 16th pixel corner of the 1280 × 1024 image (81 × 65 = 5 265 points: the full grid's statistics
/// at a bench-friendly size).
fn corners() -> Vec<Pixel> {
    let mut out = Vec::new();
    for v in (0..=1024).step_by(16) {
        for u in (0..=1280).step_by(16) {
            out.push(Pixel {
                u: f64::from(u) - 0.5,
                v: f64::from(v) - 0.5,
            });
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let pixels = corners();
    let mut group = c.benchmark_group("camera");
    group.throughput(Throughput::Elements(pixels.len() as u64));
    for (name, k1, k2) in [("paper", 0.045, -0.007), ("strong", 0.3, -0.1)] {
        let cam = Intrinsics {
            k1,
            k2,
            ..Intrinsics::PAPER_TABLE1
        };
        // The sensor builds the unprojector once, when it loads its calibration.
        let unprojector = Unprojector::new(&cam).expect("valid intrinsics");
        group.bench_function(format!("unproject_{name}"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for p in &pixels {
                    acc += unprojector
                        .unproject(black_box(*p))
                        .map_or(0.0, |beam| beam.x);
                }
                acc
            })
        });
        // The batch entry point, as the host and the peers comparison use it.
        let mut out = vec![Err(UnprojectError::NotFinite); pixels.len()];
        group.bench_function(format!("unproject_many_{name}"), |b| {
            b.iter(|| unprojector.unproject_many(black_box(&pixels), &mut out))
        });
        let beams: Vec<_> = pixels
            .iter()
            .filter_map(|p| cam.unproject(*p).ok())
            .collect();
        group.bench_function(format!("project_{name}"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for beam in &beams {
                    acc += cam.project(black_box(beam)).map_or(0.0, |p| p.u);
                }
                acc
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
