//! The false-alarm rates of the verdict's tests on the simulator's paper bench with no fault:
//! over many seeds, how often each test calls a right calibration bad, with its Clopper–Pearson
//! 95 % interval. Opt-in (about 1 000 seeds; the figures are in docs/calibration.md):
//!
//! `cargo test --release -p tscal-calibration --lib -- --ignored false_alarm --nocapture`
//!
//! (`TSCAL_FALSE_ALARM_SEEDS=N` runs another number of seeds.)

use std::path::Path;

use crate::calibrate::{CHI_SQUARE_LEVEL, CalibrationOptions, calibrate};
use crate::dataset::run_from_dataset;
use crate::file::calibration_file;
use crate::verdict::{Cause, Warning};
use crate::verify::{VERIFY_LEVEL, verify_variants};

/// What one seed's calibration and verification said.
#[derive(Debug, Clone, Copy, Default)]
struct Alarms {
    imaging_chi_square: bool,
    inclinometer_chi_square: bool,
    bad_fit: bool,
    narrow_sweep: bool,
    mounting_warning: bool,
    verify_fail: [bool; 3],
    refused: bool,
}

fn alarms(seed: u64) -> Alarms {
    let Ok(simulation) = tscal_sim::simulate(&tscal_sim::SimConfig::default(), seed) else {
        return Alarms {
            refused: true,
            ..Alarms::default()
        };
    };
    let Ok(loaded) = run_from_dataset(&simulation.dataset, Path::new("sim")) else {
        return Alarms {
            refused: true,
            ..Alarms::default()
        };
    };
    let Ok(calibration) = calibrate(&loaded.run, &CalibrationOptions::default()) else {
        return Alarms {
            refused: true,
            ..Alarms::default()
        };
    };
    let q = &calibration.quality;
    let file = calibration_file(&calibration, "sim", 0);
    let verify_fail = verify_variants(&file, &loaded.run)
        .ok()
        .and_then(|r| r.judgement)
        .map_or([true; 3], |j| [!j.yaw.pass, !j.pitch.pass, !j.roll.pass]);
    Alarms {
        imaging_chi_square: q
            .causes
            .iter()
            .any(|c| matches!(c, Cause::ImagingNoise { .. })),
        inclinometer_chi_square: q.inclinometer_chi_square.failed(),
        bad_fit: !q.good,
        narrow_sweep: q
            .warnings
            .iter()
            .any(|w| matches!(w, Warning::NarrowSweep { .. })),
        mounting_warning: q
            .warnings
            .iter()
            .any(|w| matches!(w, Warning::MountingFarFromNominal { .. })),
        verify_fail,
        refused: false,
    }
}

/// `P(X ≤ k)` for X ~ Binomial(n, p), by summing the terms in logs.
fn binomial_cdf(k: usize, n: usize, p: f64) -> f64 {
    if p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return if k >= n { 1.0 } else { 0.0 };
    }
    let ln_choose = |j: usize| {
        libm::lgamma(n as f64 + 1.0)
            - libm::lgamma(j as f64 + 1.0)
            - libm::lgamma((n - j) as f64 + 1.0)
    };
    (0..=k.min(n))
        .map(|j| libm::exp(ln_choose(j) + j as f64 * p.ln() + (n - j) as f64 * (1.0 - p).ln()))
        .sum::<f64>()
        .min(1.0)
}

/// The Clopper–Pearson interval of `k` successes in `n` at confidence 1 − `alpha`, by
/// bisection of the binomial distribution function.
fn clopper_pearson(k: usize, n: usize, alpha: f64) -> (f64, f64) {
    let solve = |f: &dyn Fn(f64) -> bool| {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if f(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let lower = if k == 0 {
        0.0
    } else {
        // P(X ≥ k; p) = α/2.
        solve(&|p| 1.0 - binomial_cdf(k - 1, n, p) < 0.5 * alpha)
    };
    let upper = if k == n {
        1.0
    } else {
        // P(X ≤ k; p) = α/2.
        solve(&|p| binomial_cdf(k, n, p) > 0.5 * alpha)
    };
    (lower, upper)
}

#[test]
fn clopper_pearson_matches_known_intervals() {
    // 0 of 1000: upper = 1 − 0.025^(1/1000) = 0.003682; 5 of 1000: (0.00162, 0.01162).
    let (lo, hi) = clopper_pearson(0, 1000, 0.05);
    assert!(lo == 0.0 && (hi - 0.003_682).abs() < 2e-6, "{lo} {hi}");
    let (lo, hi) = clopper_pearson(5, 1000, 0.05);
    assert!(
        (lo - 0.001_624).abs() < 2e-6 && (hi - 0.011_620).abs() < 2e-5,
        "{lo} {hi}"
    );
}

#[test]
#[ignore = "about 1 000 seeds: run in release (see the module's doc)"]
fn false_alarm_rates_on_the_paper_bench() {
    let seeds: u64 = std::env::var("TSCAL_FALSE_ALARM_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    let mut all: Vec<(u64, Alarms)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                scope.spawn(move || {
                    (1 + t..=seeds)
                        .step_by(threads as usize)
                        .map(|seed| (seed, alarms(seed)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("a seed panicked"))
            .collect()
    });
    all.sort_by_key(|(seed, _)| *seed);
    let alarming: Vec<u64> = all
        .iter()
        .filter(|(_, a)| a.bad_fit || a.verify_fail.iter().any(|f| *f) || a.refused)
        .map(|(seed, _)| *seed)
        .collect();
    println!("seeds with a BAD FIT or a verify FAIL: {alarming:?}");
    let all: Vec<Alarms> = all.into_iter().map(|(_, a)| a).collect();
    let n = all.len();
    let count = |f: &dyn Fn(&Alarms) -> bool| all.iter().filter(|a| f(a)).count();
    let rows: [(&str, f64, usize); 10] = [
        (
            "imaging χ² (two-sided)",
            CHI_SQUARE_LEVEL,
            count(&|a| a.imaging_chi_square),
        ),
        (
            "inclinometer χ² (two-sided)",
            CHI_SQUARE_LEVEL,
            count(&|a| a.inclinometer_chi_square),
        ),
        (
            "calibrate BAD FIT (any cause)",
            f64::NAN,
            count(&|a| a.bad_fit),
        ),
        ("narrow-sweep warning", f64::NAN, count(&|a| a.narrow_sweep)),
        ("mounting warning", f64::NAN, count(&|a| a.mounting_warning)),
        (
            "verify FAIL yaw",
            VERIFY_LEVEL,
            count(&|a| a.verify_fail[0]),
        ),
        (
            "verify FAIL pitch",
            VERIFY_LEVEL,
            count(&|a| a.verify_fail[1]),
        ),
        (
            "verify FAIL roll",
            VERIFY_LEVEL,
            count(&|a| a.verify_fail[2]),
        ),
        (
            "verify FAIL (any angle)",
            3.0 * VERIFY_LEVEL,
            count(&|a| a.verify_fail.iter().any(|f| *f)),
        ),
        ("calibration refused", f64::NAN, count(&|a| a.refused)),
    ];
    println!("| test | nominal level | alarms in {n} seeds | rate | Clopper–Pearson 95 % |");
    println!("| --- | --- | --- | --- | --- |");
    for (name, level, k) in rows {
        let (lo, hi) = clopper_pearson(k, n, 0.05);
        let level = if level.is_nan() {
            "—".to_owned()
        } else {
            format!("{:.2} %", 100.0 * level)
        };
        println!(
            "| {name} | {level} | {k} | {:.2} % | {:.2}–{:.2} % |",
            100.0 * k as f64 / n as f64,
            100.0 * lo,
            100.0 * hi
        );
    }
    assert_eq!(count(&|a| a.refused), 0, "a clean seed was refused");
}
