//! The acquisition's end-to-end check, through the `tscal` binary exactly as a user runs it: `tscal
//! acquire --simulated --seed 7` (the default plan, the paper's 208 + 25 + 27 positions, over
//! the virtual instruments on pty pairs), then `tscal calibrate sensor` and `tscal verify
//! sensor` on the recording, against the same two commands on the JSON dataset `tscal simulate
//! sensor --seed 7` writes for the same seed (same scene, same positions, other noise draws).
//!
//! The recording averages `samples_per_position` = 3 readings of the station, inclinometer and
//! sensor at each position, so its noise is that of the JSON dataset divided by up to √3 (the
//! table's positioning and encoder errors are drawn once per position in both and are not
//! averaged). It must therefore be at least as accurate: every compared figure of the recording
//! must be at most the JSON dataset's. The margin of that comparison: with 27 verification
//! positions a mean |deviation| has a relative standard error of √(π/2 − 1)/√27 ≈ 15 %, so the
//! ratio recording / JSON of two independent draws scatters by ≈ 21 % around its expectation,
//! which is ≤ 1/√3 ≈ 0.58 when the noise floor dominates; a ratio above 1 is then ≥ 3.4 σ away.
//! The residual RMS figures average over 416 (spot) and 50 (inclinometer) residuals and scatter
//! far less: the spot residual RMS ratio is ≈ 1/√3 ≈ 0.58 (± 5 % from the residual count;
//! 0.54 for seed 7); a ratio above 0.75 would mean the samples were not averaged (1 without
//! averaging).
//!
//! The simulated run is reproducible (each position's noise is keyed by the seed and the
//! position's index), so these figures are too. Seed 7: the recording calibrates to mean
//! |dev| 0.0023°, 0.0012°, 0.0013° (yaw, pitch, roll), spot RMS 0.119 px, inclinometer RMS
//! 0.0024°; the JSON dataset to 0.0033°, 0.0024°, 0.0019°, 0.222 px, 0.0039°.

use std::path::Path;
use std::process::{Command, Output};
use std::time::Instant;

const SEED: &str = "7";

fn tscal(args: &[&str]) -> Output {
    let output = Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(args)
        .output()
        .expect("the tscal binary runs");
    assert!(
        output.status.success(),
        "tscal {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// A directory of the test's own, removed when dropped.
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("acquire-end-to-end-")
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("the target dir is writable")
}

fn path(dir: &Path, name: &str) -> String {
    dir.join(name).display().to_string()
}

/// What the comparison looks at: the calibration's residuals and the calibrated verification.
#[derive(Debug, Clone, Copy)]
struct Accuracy {
    spot_rms_px: f64,
    inclinometer_rms_deg: f64,
    /// Mean |deviation| of yaw, pitch, roll, degrees.
    mean_abs_deg: [f64; 3],
    /// RMS deviation of yaw, pitch, roll, degrees.
    rms_deg: [f64; 3],
}

/// Calibrates `run` (a recording or a JSON dataset) and verifies it on its own verification
/// positions.
fn calibrate_and_verify(run: &str, dir: &Path, name: &str) -> Accuracy {
    let cal = path(dir, &format!("{name}.cal.json"));
    let out = tscal(&["calibrate", "sensor", run, "--out", &cal, "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("--json is JSON");
    assert_eq!(report["quality"]["good"], true, "{name}: {report}");
    let out = tscal(&["verify", "sensor", run, "--calibration", &cal, "--json"]);
    let verification: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let calibrated = &verification["variants"][0];
    assert_eq!(calibrated["label"], "calibrated");
    assert_eq!(verification["positions"], 27, "{name}");
    let number = |v: &serde_json::Value| v.as_f64().expect("a number");
    let angles =
        |field: &str| ["yaw", "pitch", "roll"].map(|angle| number(&calibrated[angle][field]));
    Accuracy {
        spot_rms_px: number(&report["spot_rms_px"]),
        inclinometer_rms_deg: number(&report["inclinometer_rms_deg"]),
        mean_abs_deg: angles("mean_abs_deg"),
        rms_deg: angles("rms_deg"),
    }
}

#[test]
fn a_simulated_acquisition_calibrates_at_least_as_well_as_the_simulators_dataset() {
    let dir = scratch();
    let recording = path(dir.path(), "run.mcap");
    let started = Instant::now();
    tscal(&[
        "acquire",
        "--simulated",
        "--seed",
        SEED,
        "--out",
        &recording,
    ]);
    let acquired_s = started.elapsed().as_secs_f64();
    let simulated = dir.path().join("simulated");
    tscal(&[
        "simulate",
        "sensor",
        "--seed",
        SEED,
        "--out",
        &simulated.display().to_string(),
    ]);
    let dataset = simulated.join("dataset.json").display().to_string();

    let started = Instant::now();
    let from_recording = calibrate_and_verify(&recording, dir.path(), "recording");
    let calibrated_s = started.elapsed().as_secs_f64();
    let from_dataset = calibrate_and_verify(&dataset, dir.path(), "dataset");
    eprintln!(
        "acquire {acquired_s:.1} s, calibrate + verify {calibrated_s:.1} s\n\
         recording: {from_recording:?}\nJSON dataset: {from_dataset:?}"
    );

    let at_least_as_good = |what: &str, recording: f64, dataset: f64| {
        assert!(
            recording <= dataset,
            "{what}: recording {recording:.5} vs JSON dataset {dataset:.5}"
        );
    };
    at_least_as_good(
        "spot residual RMS, px",
        from_recording.spot_rms_px,
        from_dataset.spot_rms_px,
    );
    at_least_as_good(
        "inclinometer residual RMS, °",
        from_recording.inclinometer_rms_deg,
        from_dataset.inclinometer_rms_deg,
    );
    let spot_ratio = from_recording.spot_rms_px / from_dataset.spot_rms_px;
    assert!(
        spot_ratio < 0.75,
        "spot residual RMS ratio {spot_ratio:.3}: the recording's samples are not averaged"
    );
    for (k, angle) in ["yaw", "pitch", "roll"].into_iter().enumerate() {
        at_least_as_good(
            &format!("{angle} mean |dev|, °"),
            from_recording.mean_abs_deg[k],
            from_dataset.mean_abs_deg[k],
        );
        at_least_as_good(
            &format!("{angle} RMS dev, °"),
            from_recording.rms_deg[k],
            from_dataset.rms_deg[k],
        );
    }

    // One byte changed in a verification position's chunk: refused with what was read and
    // where the damage is; with --accept-damaged calibrated from the intact part, saying so.
    let mut bytes = std::fs::read(&recording).expect("recorded");
    let at = bytes.len() * 93 / 100;
    bytes[at] ^= 0x01;
    let damaged = path(dir.path(), "damaged.mcap");
    std::fs::write(&damaged, &bytes).expect("writable");
    let cal = path(dir.path(), "damaged.cal.json");
    let refused = Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(["calibrate", "sensor", &damaged, "--out", &cal])
        .output()
        .expect("the tscal binary runs");
    assert_eq!(refused.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains(" of 261 positions; chunk ")
            && stderr.contains(" at byte ")
            && stderr.contains(&format!("`tscal acquire --resume {damaged}` finishes it"))
            && stderr.contains("--accept-damaged"),
        "{stderr}"
    );
    assert!(!Path::new(&cal).exists());
    let accepted = tscal(&[
        "calibrate",
        "sensor",
        &damaged,
        "--out",
        &cal,
        "--accept-damaged",
    ]);
    let report = String::from_utf8_lossy(&accepted.stdout);
    assert!(
        report.starts_with("note: ") && report.contains("of 261 positions; chunk "),
        "{report}"
    );
}
