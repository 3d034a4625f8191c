//! The scale-bar bundle ([W] §IV, Eqs. 10–14) on the simulated scene of [W] §V A.

use tscal_ntheo::adjustment::{Adjustment, State};
use tscal_ntheo::aims::AimSet;
use tscal_ntheo::bundle::*;
use tscal_ntheo::line::Line;
use tscal_ntheo::pose::Pose;
use tscal_ntheo::relative::RelativeError;
use tscal_sim::ntheo::{
    AngleBlunder, GrossError, Scene, SimConfig, SimRun, random_bars_mm, simulate,
};

fn noise_free(three_stations: bool) -> SimRun {
    simulate(&SimConfig {
        angle_sigma_rad: 0.0,
        three_stations,
        ..SimConfig::default()
    })
    .unwrap()
}

/// The angle between two rotations, from ‖R_a − R_b‖_F = 2√2 sin(θ/2) (no acos near 1).
fn rotation_error_rad(a: &Pose, b: &Pose) -> f64 {
    let f = (a.first_from_station.matrix() - b.first_from_station.matrix()).norm();
    2.0 * (f / (2.0 * std::f64::consts::SQRT_2)).min(1.0).asin()
}

#[test]
fn noise_free_aims_recover_the_poses_and_targets_exactly() {
    for three in [false, true] {
        let run = noise_free(three);
        let cal = calibrate(&run.stations, &run.calibration, &BundleOptions::default()).unwrap();
        for (est, truth) in cal.poses.iter().zip(&run.truth_poses) {
            assert!(
                rotation_error_rad(est, truth) < 1e-10,
                "{}",
                rotation_error_rad(est, truth)
            );
            let dt = (est.translation_mm - truth.translation_mm).norm();
            assert!(dt < 1e-9, "translation off by {dt} mm");
        }
        for (t, x) in cal.targets.iter().zip(&run.calibration_truth_mm) {
            assert!(
                (t.point_mm - x).norm() < 1e-9,
                "{}",
                (t.point_mm - x).norm()
            );
        }
        assert!(
            cal.bars
                .iter()
                .all(|b| !b.rejected && b.error_mm.abs() < 1e-9)
        );
    }
}

#[test]
fn a_mis_aimed_bar_is_rejected_and_the_rest_kept() {
    let run = simulate(&SimConfig {
        seed: 7,
        gross_errors: vec![GrossError {
            bar: 2,
            offset_mm: 10.0,
        }],
        ..SimConfig::default()
    })
    .unwrap();
    let cal = calibrate(&run.stations, &run.calibration, &BundleOptions::default()).unwrap();
    let rejected: Vec<usize> = cal
        .bars
        .iter()
        .filter(|b| b.rejected)
        .map(|b| b.index)
        .collect();
    let screen: Vec<_> = cal
        .bars
        .iter()
        .map(|b| (b.screening_error_mm, b.screening_sigma_mm))
        .collect();
    assert_eq!(rejected, vec![2], "{screen:?}");
}

/// Calibrates a run with a 0.2° θ blunder on one aim; returns the run, the calibration and
/// the rejected aims as (target, station).
fn calibrate_with_blunder(
    three_stations: bool,
    target: usize,
    station: usize,
) -> (SimRun, Calibration, Vec<(usize, Option<usize>)>) {
    let run = simulate(&SimConfig {
        seed: 11,
        three_stations,
        angle_blunders: vec![AngleBlunder {
            target,
            station,
            theta_rad: 0.2f64.to_radians(),
            phi_rad: 0.0,
        }],
        ..SimConfig::default()
    })
    .unwrap();
    let cal = calibrate(&run.stations, &run.calibration, &BundleOptions::default()).unwrap();
    let rejected = cal
        .rejected_aims
        .iter()
        .map(|a| (a.target, a.station))
        .collect();
    (run, cal, rejected)
}

#[test]
fn a_single_angle_blunder_seen_by_three_stations_loses_only_that_aim() {
    let (run, cal, rejected) = calibrate_with_blunder(true, 3, 2);
    assert_eq!(rejected, vec![(3, Some(2))], "{:?}", cal.rejected_aims);
    let blunder = &cal.rejected_aims[0];
    assert!(blunder.chi2 > 10.0 * blunder.critical, "{blunder:?}");
    assert!(cal.bars.iter().all(|b| !b.rejected));
    assert!(!cal.targets[3].rejected);
    // The rejected line is still reported, far from the adjusted target.
    assert!(cal.targets[3].distances_mm[2].unwrap() > 5.0);
    // As good as without the blunder: the poses agree with a clean run's to its noise.
    let clean = calibrate(&run.stations, &noisy(true, 11), &BundleOptions::default()).unwrap();
    for (a, b) in cal.poses.iter().zip(&clean.poses) {
        assert!((a.translation_mm - b.translation_mm).norm() < 2.0);
    }
}

#[test]
fn a_single_angle_blunder_seen_by_two_stations_loses_the_target_and_its_bar() {
    let (_, cal, rejected) = calibrate_with_blunder(false, 3, 1);
    assert_eq!(rejected, vec![(3, None)], "{:?}", cal.rejected_aims);
    assert!(cal.targets[3].rejected);
    assert!(cal.targets[3].miss_mm > 5.0, "{}", cal.targets[3].miss_mm);
    let rejected_bars: Vec<usize> = cal
        .bars
        .iter()
        .filter(|b| b.rejected)
        .map(|b| b.index)
        .collect();
    assert_eq!(rejected_bars, vec![1]);
}

#[test]
fn clean_aims_are_not_rejected() {
    for seed in 1..=5 {
        for three in [false, true] {
            let cal = calibrate(
                &noise_free(three).stations,
                &noisy(three, seed),
                &BundleOptions::default(),
            )
            .unwrap();
            assert!(
                cal.rejected_aims.is_empty(),
                "seed {seed}: {:?}",
                cal.rejected_aims
            );
        }
    }
}

fn noisy(three_stations: bool, seed: u64) -> AimSet {
    simulate(&SimConfig {
        seed,
        three_stations,
        ..SimConfig::default()
    })
    .unwrap()
    .calibration
}

#[test]
fn bad_inputs_are_clear_errors() {
    let run = noise_free(false);
    let options = BundleOptions::default();
    // A target only one station aimed at.
    let mut once = run.calibration.clone();
    once.targets[3].aims[1] = None;
    assert!(matches!(
        calibrate(&run.stations, &once, &options),
        Err(CalibrateError::TargetSeenOnce { count: 1, .. })
    ));
    // No bars: nothing fixes the scale.
    let mut no_bars = run.calibration.clone();
    no_bars.bars.clear();
    assert!(matches!(
        calibrate(&run.stations, &no_bars, &options),
        Err(CalibrateError::TooFewBars { remaining: 0, .. })
    ));
    // Fewer bars than asked for.
    let strict = BundleOptions::default().with_min_bars(5);
    assert!(matches!(
        calibrate(&run.stations, &run.calibration, &strict),
        Err(CalibrateError::TooFewBars { needed: 5, .. })
    ));
    // Too few common targets for the closed-form start.
    let mut few = run.calibration.clone();
    few.targets.truncate(6);
    few.bars.truncate(3);
    assert!(matches!(
        calibrate(&run.stations, &few, &options),
        Err(CalibrateError::Start(RelativeError::TooFewCommonTargets {
            found: 6,
            ..
        }))
    ));
    // Station files that do not match the aims.
    assert!(matches!(
        calibrate(&run.stations[..1], &run.calibration, &options),
        Err(CalibrateError::StationCount { aims: 2, given: 1 })
    ));
}

#[path = "../../../fuzz/corpus_check.rs"]
mod corpus_check;

/// The fuzz target's minimised corpus (`fuzz/corpus/ntheo_files/`), run through the same check as
/// the fuzzer, so that every test run covers it without one.
#[test]
fn ntheo_files_corpus() {
    corpus_check::run("ntheo_files", tscal_ntheo::fuzzing::ntheo_files);
}

/// Whether the calibration of [W] §V A's setup with four bars placed at random (`placement`
/// seeds the placement and the noise) reaches the minimum that the same adjustment started at
/// the truth reaches, and `calibrate` returns a result. `None`: a bar end no station can aim
/// at (the placement is not a session anyone could record).
fn reaches_the_global_minimum(placement: u64) -> Option<Result<(), String>> {
    let config = SimConfig {
        calibration_bars_mm: random_bars_mm(placement),
        seed: placement,
        ..SimConfig::default()
    };
    let scene = Scene::new(&config).ok()?;
    let run = scene.run(placement);
    let options = BundleOptions::default().with_angle_sigma_rad(config.angle_sigma_rad);
    let lines: Vec<Vec<Option<Line>>> = run
        .calibration
        .targets
        .iter()
        .map(|t| {
            t.aims
                .iter()
                .zip(&run.stations)
                .map(|(a, s)| a.map(|a| s.sight_line(a)))
                .collect()
        })
        .collect();
    let bars: Vec<usize> = (0..run.calibration.bars.len()).collect();
    let truth = State {
        poses: run.truth_poses[1..].to_vec(),
        points_mm: run.calibration_truth_mm.clone(),
    };
    let sigma = config.angle_sigma_rad;
    let outcome = (|| {
        let reference =
            Adjustment::new(&run.stations, &run.calibration, &lines, &bars, truth, sigma)
                .and_then(|a| a.solve_without_covariance(&options.lm))
                .map_err(|e| format!("from the truth: {e}"))?;
        let ours = first_adjustment(&run.stations, &run.calibration, &options)
            .and_then(|a| a.solve_without_covariance(&options.lm))
            .map_err(|e| format!("from the closed-form start: {e}"))?;
        let (a, b) = (&reference.0.poses[0], &ours.0.poses[0]);
        let dr = rotation_error_rad(a, b);
        let dt = (a.translation_mm - b.translation_mm).norm();
        if dr > 1e-6 || dt > 1e-2 {
            return Err(format!(
                "another minimum: {dr:.2e} rad, {dt:.3} mm from the truth's (cost {:.3e} vs {:.3e})",
                ours.1, reference.1
            ));
        }
        calibrate(&run.stations, &run.calibration, &options)
            .map(|_| ())
            .map_err(|e| format!("calibrate: {e}"))
    })();
    Some(outcome)
}

/// Runs `placements` and returns (reachable placements, failures).
fn global_minimum_over(placements: std::ops::RangeInclusive<u64>) -> (usize, Vec<(u64, String)>) {
    let mut reachable = 0;
    let mut failures = Vec::new();
    for p in placements {
        match reaches_the_global_minimum(p) {
            None => {}
            Some(outcome) => {
                reachable += 1;
                if let Err(why) = outcome {
                    failures.push((p, why));
                }
            }
        }
    }
    (reachable, failures)
}

#[test]
fn random_placements_reach_the_global_minimum() {
    // The cheap run of the 1000-placement check below.
    let (reachable, failures) = global_minimum_over(1..=3);
    assert!(reachable >= 2, "{reachable}");
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
#[ignore = "1000 placements: a few minutes in a release build; cargo test --release -p tscal-ntheo --test suite bundle -- --ignored --nocapture"]
fn a_thousand_random_placements_reach_the_global_minimum() {
    let (reachable, failures) = global_minimum_over(1..=1000);
    println!(
        "{} of {reachable} reachable placements reach the global minimum; failures: {failures:?}",
        reachable - failures.len()
    );
    assert!(reachable >= 900);
    assert!(failures.len() * 1000 <= reachable, "{failures:?}");
}
