//! The N-theodolite bundle adjustment on [W] §V A's simulated setup (two stations, 4 bars =
//! 8 targets, σ = 0.005°): the first adjustment (every aim and bar, from the closed-form start,
//! with the covariance) as `bundle::first_adjustment(..).solve(..)` — the work
//! `bench/ntheo_vs_scipy.py` gives `scipy.optimize.least_squares` — and, for reference, the whole
//! `calibrate` (start, adjustment, aim and bar screening with their re-solves, report).
//!
//! Inputs: the files of `tscal simulate ntheo` in `$NTHEO_BENCH_DIR` (as
//! `bench/run_ntheo_vs_scipy.sh` writes them, so both sides read the same numbers), else the
//! same simulation (seed 1) in process.
//!
//! `cargo bench -p tscal-bench --bench ntheo`

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use tscal_ntheo::aims::AimSet;
use tscal_ntheo::bundle::{BundleOptions, calibrate, first_adjustment};
use tscal_ntheo::files;
use tscal_ntheo::station::Station;
use tscal_sim::ntheo::{SimConfig, simulate};

fn from_files(dir: &Path) -> (Vec<Station>, AimSet, f64) {
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let stations: Vec<_> = ["left.json", "right.json"]
        .iter()
        .map(|n| files::parse_station(&read(n), Path::new(n)).expect("a station file"))
        .collect();
    let aims = files::parse_aims(
        &read("calibration-aims.json"),
        Path::new("calibration-aims.json"),
    )
    .expect("an aims file");
    let conventions: Vec<_> = stations.iter().map(|s| s.readings).collect();
    let set = aims.to_aim_set(&conventions).expect("consistent aims");
    (
        stations.iter().map(|s| s.station).collect(),
        set,
        aims.angle_sigma_rad,
    )
}

fn bench(c: &mut Criterion) {
    let (stations, aims, sigma) = match std::env::var_os("NTHEO_BENCH_DIR") {
        Some(dir) => from_files(Path::new(&dir)),
        None => {
            let config = SimConfig::default();
            let run = simulate(&config).expect("the paper's setup simulates");
            (run.stations, run.calibration, config.angle_sigma_rad)
        }
    };
    let options = BundleOptions::default().with_angle_sigma_rad(sigma);
    let adjustment = first_adjustment(&stations, &aims, &options).expect("a start");
    // Measure successful adjustments, not early refusals.
    let solution = adjustment.solve(&options.lm).expect("converges");
    println!(
        "ntheo bundle: {} aims, {} bars, cost {:.12e}, {} iterations",
        adjustment.observations.len(),
        adjustment.bars.len(),
        solution.cost,
        solution.iterations
    );
    calibrate(&stations, &aims, &options).expect("calibrates");
    let mut group = c.benchmark_group("ntheo_bundle");
    group.bench_function("adjust", |b| {
        b.iter(|| black_box(&adjustment).solve(&options.lm))
    });
    group.bench_function("calibrate", |b| {
        b.iter(|| calibrate(&stations, black_box(&aims), &options))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
