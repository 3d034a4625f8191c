//! The acceptance check of the N-theodolite system on [W] §V A's simulated setup: calibrate
//! with 4 bars (8 points), measure Table II's 18 validation points, and check that the reported
//! uncertainty is honest (the errors against the truth are distributed as the reported joint
//! covariance says), that the paper's Table II is what the simulator's 0.7″ gives, and that a
//! third station beats two on the same targets.
//!
//! - `the_reported_covariance_is_honest_on_the_paper_setup` (default suite, a few seeds): each
//!   seed gives a χ² of the 18 points' 54 errors against their joint covariance and a χ² of the
//!   poses' errors against their joint covariance; pooled over the seeds they must lie in the χ²
//!   distribution's 99.9 % band.
//! - `hundred_seeds_against_table_2` (`--ignored`, the figures of docs/ntheo.md "Table II at
//!   its real noise"): 100 calibrations at 0.7″, RMS and max errors, the noise floor and the
//!   per-calibration band beside Table II, reported vs empirical spread within 25 %.
//!   `cargo test --release -p tscal-ntheo --test suite paper_sim -- --ignored --nocapture`

use faer::Mat;
use faer::prelude::*;
use nalgebra::Vector3;
use tscal_ntheo::bundle::{BundleOptions, Calibration, calibrate};
use tscal_ntheo::paper::TABLE2_TRUTH_MM;
use tscal_ntheo::pose::Pose;
use tscal_ntheo::system::{MeasuringSystem, SystemStation};
use tscal_sim::ntheo::{Scene, SimConfig};

/// [W] Table II's measured coordinates (the deviations column is their distance from the truth).
const TABLE2_MEASURED_MM: [[f64; 3]; 18] = [
    [1866.175, 227.488, 2681.276],
    [2642.353, 27.847, 2271.783],
    [1154.871, 327.406, 2526.264],
    [2044.207, 381.742, 2399.363],
    [-2636.854, -840.998, 2614.898],
    [-1737.008, -840.978, 2615.037],
    [185.022, -680.175, 2314.275],
    [1085.052, -680.183, 2314.291],
    [365.138, -1636.600, 3185.758],
    [1168.431, -2030.001, 3285.456],
    [2197.765, 1640.079, 4036.369],
    [3005.747, 1849.758, 3699.958],
    [126.950, 989.149, 2178.239],
    [982.923, 1224.546, 2326.114],
    [2928.477, -2254.125, 2822.550],
    [3809.991, -2105.308, 2926.265],
    [3378.892, -79.5413, 2904.984],
    [4263.831, -194.163, 3021.857],
];

#[derive(Debug, Default)]
struct Stats {
    point_sq: Vec<f64>,
    point_predicted_sq: Vec<f64>,
    /// Predicted with the extrinsics taken as exact: the aims' own noise floor.
    point_floor_sq: Vec<f64>,
    bar_sq: Vec<f64>,
    bar_predicted_sq: Vec<f64>,
    t_samples: Vec<Vector3<f64>>,
    t_sigma_sq: Vec<Vector3<f64>>,
    /// Σ over seeds of the validation points' joint χ², and its degrees of freedom.
    points_chi2: f64,
    points_dof: usize,
    /// Σ over seeds and stations of the poses' χ², and its degrees of freedom.
    poses_chi2: f64,
    poses_dof: usize,
    rejected_bars: usize,
    rejected_aims: usize,
    /// Each seed's RMS 3-D error of the validation points, mm.
    seed_rms: Vec<f64>,
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

/// `eᵀ C⁻¹ e` for a positive definite `c`.
fn mahalanobis(c: &Mat<f64>, e: &[f64]) -> f64 {
    let rhs = Mat::from_fn(e.len(), 1, |i, _| e[i]);
    let x = c
        .llt(faer::Side::Lower)
        .expect("the joint covariance is positive definite")
        .solve(&rhs);
    e.iter().enumerate().map(|(i, v)| v * x[(i, 0)]).sum()
}

/// The poses' errors (tangent of `R ← Exp(δω) R`: δω = log(R_est R_trueᵀ), then δT), stations
/// 1, 2, … stacked.
fn pose_errors(cal: &Calibration, truth: &[Pose]) -> Vec<f64> {
    cal.poses
        .iter()
        .zip(truth)
        .skip(1)
        .flat_map(|(pose, truth)| {
            let omega =
                (pose.first_from_station * truth.first_from_station.inverse()).scaled_axis();
            let dt = pose.translation_mm - truth.translation_mm;
            [omega.x, omega.y, omega.z, dt.x, dt.y, dt.z]
        })
        .collect()
}

fn run(three_stations: bool, seeds: std::ops::RangeInclusive<u64>) -> Stats {
    let config = SimConfig {
        three_stations,
        ..SimConfig::default()
    };
    let scene = Scene::new(&config).unwrap();
    let mut stats = Stats::default();
    for seed in seeds {
        let run = scene.run(seed);
        let options = BundleOptions::default().with_angle_sigma_rad(config.angle_sigma_rad);
        let cal = calibrate(&run.stations, &run.calibration, &options).unwrap();
        stats.rejected_bars += cal.bars.iter().filter(|b| b.rejected).count();
        stats.rejected_aims += cal.rejected_aims.len();
        stats.t_samples.push(cal.poses[1].translation_mm);
        let c = cal.pose_covariances[1];
        stats
            .t_sigma_sq
            .push(Vector3::new(c[(3, 3)], c[(4, 4)], c[(5, 5)]));
        let e = pose_errors(&cal, &run.truth_poses);
        stats.poses_chi2 += mahalanobis(&cal.joint_pose_covariance, &e);
        stats.poses_dof += e.len();
        let system = MeasuringSystem {
            stations: run
                .stations
                .iter()
                .zip(&cal.poses)
                .enumerate()
                .map(|(k, (s, pose))| SystemStation {
                    name: format!("s{k}"),
                    station: *s,
                    intrinsics_covariance: None,
                    pose: *pose,
                })
                .collect(),
            pose_covariance: Some(cal.joint_pose_covariance.clone()),
            angle_sigma_rad: options.angle_sigma_rad,
        };
        let aims = run.validation.aims();
        let pairs: Vec<[usize; 2]> = run.validation.bars.iter().map(|b| b.ends).collect();
        let measured = system.measure(&aims, &pairs).unwrap();
        let joint = system.joint_covariance(&aims).unwrap();
        let exact = MeasuringSystem {
            pose_covariance: None,
            ..system.clone()
        };
        let floor = exact.measure(&aims, &[]).unwrap();
        stats
            .point_floor_sq
            .extend(floor.points.iter().map(|p| p.covariance_mm2.trace()));
        let mut errors = Vec::new();
        let mut seed_sq = Vec::new();
        for (p, truth) in measured.points.iter().zip(&run.validation_truth_mm) {
            let e = p.intersection.point_mm - truth;
            errors.extend(e.iter());
            seed_sq.push(e.norm_squared());
            stats.point_predicted_sq.push(p.covariance_mm2.trace());
        }
        stats.seed_rms.push(rms(&seed_sq));
        stats.point_sq.extend(seed_sq);
        stats.points_chi2 += mahalanobis(&joint, &errors);
        stats.points_dof += errors.len();
        for (length, bar) in measured.lengths.iter().zip(&run.validation.bars) {
            stats
                .bar_sq
                .push((length.length_mm - bar.length_mm).powi(2));
            stats.bar_predicted_sq.push(length.sigma_mm.powi(2));
        }
    }
    stats
}

/// The 99.9 % two-sided band of χ²(k)/k (Wilson–Hilferty: (χ²/k)^(1/3) is nearly normal with
/// mean 1 − 2/(9k) and variance 2/(9k)).
fn chi2_band(dof: usize) -> (f64, f64) {
    let v = 2.0 / (9.0 * dof as f64);
    let z = 3.29;
    (
        (1.0 - v - z * v.sqrt()).powi(3),
        (1.0 - v + z * v.sqrt()).powi(3),
    )
}

fn assert_honest(name: &str, s: &Stats) {
    for (what, chi2, dof) in [
        ("validation points", s.points_chi2, s.points_dof),
        ("poses", s.poses_chi2, s.poses_dof),
    ] {
        let (lo, hi) = chi2_band(dof);
        let ratio = chi2 / dof as f64;
        println!(
            "  {name}, {what}: χ²/dof {ratio:.3} over {dof} dof (99.9 % band {lo:.3}–{hi:.3})"
        );
        assert!(
            (lo..=hi).contains(&ratio),
            "{name}, {what}: χ²/dof = {ratio:.3} outside {lo:.3}–{hi:.3}"
        );
    }
    assert_eq!(
        s.rejected_bars, 0,
        "{name}: a bar without a gross error was rejected"
    );
    assert_eq!(
        s.rejected_aims, 0,
        "{name}: an aim without a blunder was rejected"
    );
}

#[test]
fn the_reported_covariance_is_honest_on_the_paper_setup() {
    let two = run(false, 1..=4);
    let three = run(true, 1..=4);
    assert_honest("two stations", &two);
    assert_honest("three stations", &three);
    // At 0.7″ Table II's RMS is of the simulated calibrations' order (their 5–95 % band is in
    // the 100-seed run); at the stated 0.005° the aims alone would give several times it.
    let paper = rms(&table2_errors_sq());
    let predicted = rms(&two.point_predicted_sq);
    assert!(
        (0.3 * predicted..3.0 * predicted).contains(&paper),
        "Table II RMS {paper:.3} mm vs predicted {predicted:.3} mm"
    );
    // A third station beats two on the same targets (predicted, and the prediction is honest).
    assert!(rms(&three.point_predicted_sq) < 0.9 * rms(&two.point_predicted_sq));
}

fn table2_errors_sq() -> Vec<f64> {
    TABLE2_MEASURED_MM
        .iter()
        .zip(&TABLE2_TRUTH_MM)
        .map(|(m, t)| (Vector3::from(*m) - Vector3::from(*t)).norm_squared())
        .collect()
}

/// The `q` quantile of `v` (nearest rank).
fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
#[ignore = "100 seeds: about 2 min in a release build; run with --ignored (figures in docs/ntheo.md)"]
fn hundred_seeds_against_table_2() {
    const SEEDS: u64 = 100;
    let paper = table2_errors_sq();
    let paper_bars: Vec<f64> = (0..9)
        .map(|b| {
            let l = |pts: &[[f64; 3]; 18]| {
                (Vector3::from(pts[2 * b]) - Vector3::from(pts[2 * b + 1])).norm()
            };
            (l(&TABLE2_MEASURED_MM) - l(&TABLE2_TRUTH_MM)).powi(2)
        })
        .collect();
    let two = run(false, 1..=SEEDS);
    let three = run(true, 1..=SEEDS);
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max).sqrt();
    let sigma_arcsec = SimConfig::default().angle_sigma_rad.to_degrees() * 3600.0;
    println!(
        "N-theodolite, [W] simulated setup, σ = {sigma_arcsec:.2}″, {SEEDS} calibrations, 18 validation points, 9 bars"
    );
    println!(
        "  paper Table II (one run): RMS 3-D {:.3} mm, max {:.3} mm, RMS bar {:.3} mm",
        rms(&paper),
        max(&paper),
        rms(&paper_bars)
    );
    for (name, s) in [("two stations", &two), ("three stations", &three)] {
        println!(
            "  {name}: RMS 3-D {:.3} mm (predicted {:.3}; noise floor, true extrinsics, {:.3}), per-calibration RMS 5–95 % {:.3}–{:.3} mm (median {:.3}), max {:.3} mm, RMS bar {:.3} mm (predicted {:.3}), bars rejected {}, aims rejected {}",
            rms(&s.point_sq),
            rms(&s.point_predicted_sq),
            rms(&s.point_floor_sq),
            quantile(&s.seed_rms, 0.05),
            quantile(&s.seed_rms, 0.95),
            quantile(&s.seed_rms, 0.5),
            max(&s.point_sq),
            rms(&s.bar_sq),
            rms(&s.bar_predicted_sq),
            s.rejected_bars,
            s.rejected_aims
        );
    }
    let mean_t = two.t_samples.iter().sum::<Vector3<f64>>() / two.t_samples.len() as f64;
    let spread_t: Vector3<f64> = two
        .t_samples
        .iter()
        .map(|t| (t - mean_t).component_mul(&(t - mean_t)))
        .sum::<Vector3<f64>>()
        / (two.t_samples.len() - 1) as f64;
    let reported_t = two.t_sigma_sq.iter().sum::<Vector3<f64>>() / two.t_sigma_sq.len() as f64;
    println!(
        "  two stations, T σ reported ({:.3}, {:.3}, {:.3}) mm vs empirical ({:.3}, {:.3}, {:.3}) mm",
        reported_t.x.sqrt(),
        reported_t.y.sqrt(),
        reported_t.z.sqrt(),
        spread_t.x.sqrt(),
        spread_t.y.sqrt(),
        spread_t.z.sqrt()
    );
    assert_honest("two stations", &two);
    assert_honest("three stations", &three);
    // Table II's one run is a typical calibration at this noise.
    let band = quantile(&two.seed_rms, 0.05)..=quantile(&two.seed_rms, 0.95);
    assert!(
        band.contains(&rms(&paper)),
        "Table II RMS {:.3} outside {band:?}",
        rms(&paper)
    );
    // The reported 1σ matches the empirical spread within 25 %.
    for (what, reported, empirical) in [
        (
            "3-D point",
            rms(&two.point_predicted_sq),
            rms(&two.point_sq),
        ),
        ("bar length", rms(&two.bar_predicted_sq), rms(&two.bar_sq)),
        (
            "3-D point, three stations",
            rms(&three.point_predicted_sq),
            rms(&three.point_sq),
        ),
    ] {
        let ratio = reported / empirical;
        assert!(
            (0.75..=1.25).contains(&ratio),
            "{what}: reported/empirical = {ratio:.3}"
        );
    }
    for k in 0..3 {
        let ratio = (reported_t[k] / spread_t[k]).sqrt();
        assert!(
            (0.75..=1.25).contains(&ratio),
            "T[{k}]: reported/empirical = {ratio:.3}"
        );
    }
    // A third station beats two on the same targets.
    assert!(rms(&three.point_sq) < rms(&two.point_sq));
}
