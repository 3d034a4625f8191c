//! The acceptance check of the N-theodolite system on [W] §V A's simulated setup: over many
//! seeds, calibrate with 4 bars (8 points) and measure Table II's 18 validation points; compare
//! the errors with the paper's Table II and the reported 1σ with the empirical spread; and show
//! that a third station beats two on the same targets.
//!
//! Run with `cargo test -p tscal --test ntheo_paper_sim -- --nocapture` to see the figures
//! (BENCHMARKS.md, "N-theodolite").

use nalgebra::Vector3;
use tscal::ntheo::bundle::{BundleOptions, calibrate};
use tscal::ntheo::sim::{SimConfig, TABLE2_TRUTH_MM, simulate};
use tscal::ntheo::system::{MeasuringSystem, SystemStation, length_variance_mm2};

const SEEDS: u64 = 50;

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
    rejected: usize,
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

fn run(three_stations: bool) -> Stats {
    let mut stats = Stats::default();
    for seed in 1..=SEEDS {
        let run = simulate(&SimConfig {
            seed,
            three_stations,
            ..SimConfig::default()
        })
        .unwrap();
        let options = BundleOptions::default();
        let cal = calibrate(&run.stations, &run.calibration, &options).unwrap();
        stats.rejected += cal.bars.iter().filter(|b| b.rejected).count();
        let t = cal.poses[1].translation_mm;
        stats.t_samples.push(t);
        let c = cal.pose_covariances[1];
        stats
            .t_sigma_sq
            .push(Vector3::new(c[(3, 3)], c[(4, 4)], c[(5, 5)]));
        let system = MeasuringSystem {
            stations: run
                .stations
                .iter()
                .zip(cal.poses.iter().zip(&cal.pose_covariances))
                .enumerate()
                .map(|(k, (s, (pose, cov)))| SystemStation {
                    name: format!("s{k}"),
                    station: *s,
                    intrinsics_covariance: None,
                    pose: *pose,
                    pose_covariance: (k > 0).then_some(*cov),
                })
                .collect(),
            angle_sigma_rad: options.angle_sigma_rad,
        };
        let (points, joint) = system.measure(&run.validation.aims()).unwrap();
        let mut exact = system.clone();
        for s in &mut exact.stations {
            s.pose_covariance = None;
        }
        let (floor, _) = exact.measure(&run.validation.aims()).unwrap();
        stats
            .point_floor_sq
            .extend(floor.iter().map(|p| p.covariance_mm2.trace()));
        for (p, truth) in points.iter().zip(&run.validation_truth_mm) {
            stats
                .point_sq
                .push((p.intersection.point_mm - truth).norm_squared());
            stats.point_predicted_sq.push(p.covariance_mm2.trace());
        }
        for bar in &run.validation.bars {
            let [a, b] = bar.ends;
            let l = (points[a].intersection.point_mm - points[b].intersection.point_mm).norm();
            stats.bar_sq.push((l - bar.length_mm).powi(2));
            stats
                .bar_predicted_sq
                .push(length_variance_mm2(&points, &joint, a, b));
        }
    }
    stats
}

#[test]
#[ignore = "about 90 s in a debug build; run with --ignored (figures in BENCHMARKS.md)"]
fn the_paper_setup_meets_table_2_and_its_sigma_is_honest() {
    let paper: Vec<f64> = TABLE2_MEASURED_MM
        .iter()
        .zip(&TABLE2_TRUTH_MM)
        .map(|(m, t)| (Vector3::from(*m) - Vector3::from(*t)).norm_squared())
        .collect();
    let paper_bars: Vec<f64> = (0..9)
        .map(|b| {
            let l = |pts: &[[f64; 3]; 18]| {
                (Vector3::from(pts[2 * b]) - Vector3::from(pts[2 * b + 1])).norm()
            };
            (l(&TABLE2_MEASURED_MM) - l(&TABLE2_TRUTH_MM)).powi(2)
        })
        .collect();
    let two = run(false);
    let three = run(true);
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max).sqrt();
    println!(
        "N-theodolite, [W] simulated setup, σ = 0.005°, {SEEDS} seeds, 18 validation points, 9 bars"
    );
    println!(
        "  paper Table II (one run): RMS 3-D {:.3} mm, max {:.3} mm, RMS bar {:.3} mm",
        rms(&paper),
        max(&paper),
        rms(&paper_bars)
    );
    for (name, s) in [("two stations", &two), ("three stations", &three)] {
        println!(
            "  {name}: RMS 3-D {:.3} mm (predicted {:.3}; aims alone {:.3}), max {:.3} mm, RMS bar {:.3} mm (predicted {:.3}), bars rejected {}",
            rms(&s.point_sq),
            rms(&s.point_predicted_sq),
            rms(&s.point_floor_sq),
            max(&s.point_sq),
            rms(&s.bar_sq),
            rms(&s.bar_predicted_sq),
            s.rejected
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

    // [W]'s Table II is not reachable at its stated noise: the validation aims' own 0.005° noise,
    // with the extrinsics known exactly, already puts the RMS 3-D error several times above the
    // paper's figure (see docs/ntheo.md). Checked here so that the claim stays true.
    assert!(rms(&two.point_floor_sq) > 2.0 * rms(&paper));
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
    assert_eq!(two.rejected, 0, "a bar without a gross error was rejected");
}
