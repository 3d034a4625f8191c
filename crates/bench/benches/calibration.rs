//! The full sensor calibration (closed-form start, LM, covariance, inclinometer Procrustes and
//! covariance, Eq. 21) on the paper's 208 + 25 positions from already extracted centroids
//! (`tscal-sim`, default bench, seed 1). Target: ≤ 1 ms.
//!
//! `cargo bench -p tscal-bench --bench calibration`

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use tscal_calibration::calibrate::{CalibrationOptions, Outliers, calibrate};
use tscal_calibration::dataset::run_from_dataset;
use tscal_sim::SimConfig;

fn bench(c: &mut Criterion) {
    let simulation =
        tscal_sim::simulate(&SimConfig::default(), 1).expect("the default bench simulates");
    let run = run_from_dataset(&simulation.dataset, Path::new("sim"))
        .expect("simulated centroids")
        .run;
    assert_eq!((run.imaging.len(), run.inclinometer.len()), (208, 25));
    let plain = CalibrationOptions::default().with_outliers(Outliers::Keep);
    let robust = CalibrationOptions::default();
    // Measure successful calibrations, not early refusals.
    assert!(calibrate(&run, &plain).expect("calibrates").quality.good);
    assert!(calibrate(&run, &robust).expect("calibrates").quality.good);
    let mut group = c.benchmark_group("sensor_calibration_208_25");
    group.bench_function("least_squares", |b| {
        b.iter(|| calibrate(black_box(&run), &plain))
    });
    group.bench_function("robust_reject_refit", |b| {
        b.iter(|| calibrate(black_box(&run), &robust))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
