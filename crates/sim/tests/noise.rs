//! The injected noise has the configured standard deviations (sample σ within 10 % over
//! thousands of positions), and the same seed gives byte-identical files.

use crate::common;

use std::path::{Path, PathBuf};

use tscal_sim::{Grid, SimConfig, Simulation, simulate};

/// The sample standard deviation about zero (the noise is zero-mean by construction).
fn sigma(samples: &[f64]) -> f64 {
    (samples.iter().map(|x| x * x).sum::<f64>() / samples.len() as f64).sqrt()
}

fn assert_within_10_percent(name: &str, samples: &[f64], expected: f64) {
    let measured = sigma(samples);
    eprintln!(
        "{name}: sample σ {measured:e}, configured {expected:e} (n = {})",
        samples.len()
    );
    assert!(
        (measured / expected - 1.0).abs() < 0.10,
        "{name}: sample σ {measured:e} vs configured {expected:e} over {} samples",
        samples.len()
    );
}

fn wrap_deg(x: f64) -> f64 {
    (x + 180.0).rem_euclid(360.0) - 180.0
}

/// A dense imaging sweep (61 × 49 = 2989 positions) at the paper's noise.
fn dense() -> Simulation {
    let mut config = SimConfig::default();
    config.runs.imaging_alpha = Grid::new(-15.0, 15.0, 0.5);
    config.runs.imaging_beta = Grid::new(-12.0, 12.0, 0.5);
    simulate(&config, 2024).expect("simulates")
}

#[test]
fn every_noise_has_its_configured_sigma() {
    let config = SimConfig::default();
    let sim = dense();
    let pairs: Vec<_> = sim
        .dataset
        .runs
        .imaging
        .iter()
        .zip(&sim.truth.runs.imaging)
        .collect();
    assert_eq!(pairs.len(), 2989);
    let arcsec = 1.0 / 3600.0;
    let collect =
        |f: &dyn Fn(&tscal_dataset::Position, &tscal_dataset::PositionTruth) -> [f64; 3]| {
            let mut all = [Vec::new(), Vec::new(), Vec::new()];
            for (p, t) in &pairs {
                for (axis, value) in all.iter_mut().zip(f(p, t)) {
                    axis.push(value);
                }
            }
            all
        };
    let positioning = collect(&|p, t| {
        [
            t.table.alpha_deg - p.commanded.alpha_deg,
            t.table.beta_deg - p.commanded.beta_deg,
            t.table.gamma_deg - p.commanded.gamma_deg,
        ]
    });
    let reading = collect(&|p, t| {
        [
            p.read.alpha_deg - t.table.alpha_deg,
            p.read.beta_deg - t.table.beta_deg,
            p.read.gamma_deg - t.table.gamma_deg,
        ]
    });
    for axis in 0..3 {
        assert_within_10_percent(
            "table positioning",
            &positioning[axis],
            config.table.positioning_sigma_arcsec * arcsec,
        );
        assert_within_10_percent(
            "table reading",
            &reading[axis],
            config.table.reading_sigma_arcsec * arcsec,
        );
    }
    let station = collect(&|p, t| {
        [
            wrap_deg(p.station.hz_deg - t.station.hz_deg),
            p.station.v_deg - t.station.v_deg,
            // Normalised by each position's σ = 1 mm + 1.5 ppm · d.
            (p.station.slope_distance_m - t.station.slope_distance_m)
                / (1e-3 + 1.5e-6 * t.station.slope_distance_m),
        ]
    });
    assert_within_10_percent(
        "station Hz",
        &station[0],
        config.station.angle_sigma_arcsec * arcsec,
    );
    assert_within_10_percent(
        "station V",
        &station[1],
        config.station.angle_sigma_arcsec * arcsec,
    );
    assert_within_10_percent("station distance / σ", &station[2], 1.0);
    let spot = collect(&|p, t| {
        let measured = p.spot.centroid().expect("spot");
        let truth = t.spot.expect("spot").pixel();
        [measured.u - truth.u, measured.v - truth.v, 0.0]
    });
    assert_within_10_percent("centroid u", &spot[0], config.spot.centroid_sigma_px);
    assert_within_10_percent("centroid v", &spot[1], config.spot.centroid_sigma_px);
    let tilt = collect(&|p, t| {
        let truth = t.tilt.expect("upright");
        [
            p.inclinometer.eta_deg - truth.eta_deg,
            p.inclinometer.mu_deg - truth.mu_deg,
            0.0,
        ]
    });
    assert_within_10_percent("inclinometer η", &tilt[0], config.inclinometer.sigma_deg);
    assert_within_10_percent("inclinometer μ", &tilt[1], config.inclinometer.sigma_deg);
}

fn write_to_temp(sim: &Simulation, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tscal-sim-{name}-{}", std::process::id()));
    sim.write(&dir, true).expect("writes");
    dir
}

/// Every file under `dir`, sorted, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("readable") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).expect("readable");
                out.push((path.strip_prefix(dir).expect("inside").to_owned(), bytes));
            }
        }
    }
    out.sort();
    out
}

/// FNV-1a, 64 bit: a hash written out here so the test does not trust a library's.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[test]
fn the_same_seed_writes_byte_identical_files() {
    let mut config = SimConfig::default();
    config.spot.render = Some(tscal_sim::RenderConfig::default());
    config.runs.imaging_alpha = Grid::new(-15.0, 15.0, 10.0);
    config.runs.imaging_beta = Grid::new(-12.0, 12.0, 12.0);
    let first = write_to_temp(&simulate(&config, 7).expect("simulates"), "a");
    let second = write_to_temp(&simulate(&config, 7).expect("simulates"), "b");
    let other = write_to_temp(&simulate(&config, 8).expect("simulates"), "c");
    let (a, b, c) = (files(&first), files(&second), files(&other));
    assert!(a.len() > 10, "dataset, truth and frames");
    let hashes = |f: &[(PathBuf, Vec<u8>)]| {
        f.iter()
            .map(|(p, bytes)| (p.clone(), fnv1a(bytes)))
            .collect::<Vec<_>>()
    };
    assert_eq!(hashes(&a), hashes(&b));
    assert_ne!(hashes(&a), hashes(&c));
    for dir in [first, second, other] {
        std::fs::remove_dir_all(dir).expect("clean up");
    }
}

#[test]
fn switching_a_noise_off_leaves_the_others_unchanged() {
    let noisy = simulate(&SimConfig::default(), 9).expect("simulates");
    let mut config = SimConfig::default();
    config.spot.centroid_sigma_px = 0.0;
    let quiet = simulate(&config, 9).expect("simulates");
    let (a, b) = (
        &noisy.dataset.runs.imaging[5],
        &quiet.dataset.runs.imaging[5],
    );
    assert_eq!(a.station, b.station);
    assert_eq!(a.read, b.read);
    assert_eq!(a.inclinometer, b.inclinometer);
    assert_ne!(a.spot, b.spot);
    assert_eq!(noisy.dataset.runs.verification.len(), 27);
    assert_eq!(
        noisy
            .dataset
            .runs
            .verification
            .iter()
            .map(|p| p.commanded)
            .collect::<Vec<_>>(),
        quiet
            .dataset
            .runs
            .verification
            .iter()
            .map(|p| p.commanded)
            .collect::<Vec<_>>()
    );
}

/// At the paper's noise the imaging residual at the true parameters is the paper's 0.23 px
/// (2-D RMS): 0.164 px per axis of centroid noise plus the table's and station's 1″ seen
/// through 2269 px/rad (about 0.011 px each).
#[test]
fn the_residual_at_the_truth_is_the_papers() {
    let mut rms_by_seed = Vec::new();
    for seed in 0..10 {
        let sim = simulate(&SimConfig::default(), seed).expect("simulates");
        let squares: Vec<f64> = sim
            .dataset
            .runs
            .imaging
            .iter()
            .map(|p| {
                let recorded = p.spot.centroid().expect("spot");
                let modelled = common::modelled_spot(p, &sim.dataset, &sim.truth);
                (recorded.u - modelled.u).powi(2) + (recorded.v - modelled.v).powi(2)
            })
            .collect();
        rms_by_seed.push((squares.iter().sum::<f64>() / squares.len() as f64).sqrt());
    }
    let mean = rms_by_seed.iter().sum::<f64>() / rms_by_seed.len() as f64;
    eprintln!(
        "imaging residual at the truth, 2-D RMS per seed: {rms_by_seed:.4?}, mean {mean:.4} px"
    );
    assert!((0.22..0.25).contains(&mean), "{mean}");
}
