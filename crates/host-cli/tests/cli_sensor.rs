//! The `tscal` binary's sensor commands on the checked-in fixtures (`fixtures/sensor/`): exit
//! codes, one-line errors, the calibration file and its flash blob, `--json` output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tscal_core::calibration::{BLOB_LEN, SensorCalibration};

fn tscal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(args)
        .output()
        .expect("the tscal binary runs")
}

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/sensor")
        .join(name)
        .join("dataset.json")
        .display()
        .to_string()
}

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tscal-cli-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir is writable");
    dir
}

fn stderr_line(output: &Output) -> String {
    let text = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(
        text.trim_end().lines().count(),
        1,
        "one-line error expected, got {text:?}"
    );
    text
}

#[test]
fn calibrate_verify_export_round_trip() {
    let dir = scratch("round-trip");
    let cal = dir.join("cal.json").display().to_string();
    let dataset = fixture("paper-seed42");
    let out = tscal(&["calibrate", "sensor", &dataset, "--out", &cal, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("--json prints JSON");
    let rms = report["spot_rms_px"].as_f64().expect("spot_rms_px");
    assert!((0.2..0.26).contains(&rms), "rms {rms}");
    assert_eq!(report["quality"]["good"], serde_json::Value::Bool(true));
    assert_eq!(report["parameters"].as_array().map(Vec::len), Some(16));

    let out = tscal(&[
        "verify",
        "sensor",
        &dataset,
        "--calibration",
        &cal,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let verification: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(verification["variants"].as_array().map(Vec::len), Some(3));
    assert_eq!(verification["variants"][0]["label"], "calibrated");
    let yaw = verification["variants"][0]["yaw"]["mean_abs_deg"]
        .as_f64()
        .expect("yaw");
    assert!(yaw < 0.005, "calibrated yaw mean|dev| {yaw}°");

    let blob = dir.join("cal.bin").display().to_string();
    let out = tscal(&["calibration", "export", &cal, "--blob", &blob]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&blob).expect("blob written");
    assert_eq!(bytes.len(), BLOB_LEN);
    let record = SensorCalibration::decode(&bytes).expect("the core decodes the blob");
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cal).expect("cal written")).expect("JSON");
    assert_eq!(file["format"], "tscal-sensor-calibration");
    assert_eq!(file["version"], 1);
    let ax = file["intrinsics"]["ax_px"].as_f64().expect("ax_px");
    assert_eq!(record.intrinsics().ax.to_bits(), ax.to_bits());
}

#[test]
fn noise_free_fixture_calibrates_exactly() {
    let dir = scratch("noise-free");
    let cal = dir.join("cal.json").display().to_string();
    let out = tscal(&[
        "calibrate",
        "sensor",
        &fixture("noise-free-seed42"),
        "--out",
        &cal,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert!(report["spot_rms_px"].as_f64().expect("rms") < 1e-9);
}

#[test]
fn a_mirrored_readout_is_refused_in_one_line() {
    let dir = scratch("mirrored");
    let run = dir.join("run").display().to_string();
    let out = tscal(&[
        "simulate",
        "sensor",
        "--seed",
        "3",
        "--mirrored-readout",
        "--out",
        &run,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dataset = dir.join("run/dataset.json").display().to_string();
    let cal = dir.join("cal.json");
    let out = tscal(&[
        "calibrate",
        "sensor",
        &dataset,
        "--out",
        &cal.display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let line = stderr_line(&out);
    assert!(
        line.contains("mirrored") && line.contains(&dataset),
        "{line}"
    );
    assert!(!cal.exists(), "no calibration is written for a refused run");
}

#[test]
fn a_missing_file_is_named() {
    let out = tscal(&[
        "verify",
        "sensor",
        "no/such/dataset.json",
        "--calibration",
        "no/cal.json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let line = stderr_line(&out);
    assert!(line.contains("no/such/dataset.json"), "{line}");
}

#[test]
fn every_command_has_help_with_units_and_defaults() {
    for (args, needle) in [
        (&["calibrate", "sensor", "--help"][..], "[default: 0]"),
        (&["verify", "sensor", "--help"][..], "degrees"),
        (&["calibration", "export", "--help"][..], "160 bytes"),
        (&["report", "sensor", "--help"][..], "SVG"),
        (&["demo", "--help"][..], "[default: 1]"),
        (&["simulate", "sensor", "--help"][..], "arcsec"),
    ] {
        let out = tscal(args);
        assert!(out.status.success(), "{args:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains(needle),
            "{args:?} help lacks {needle:?}:\n{text}"
        );
    }
}

#[test]
fn demo_runs_and_compares_with_the_paper() {
    let out = tscal(&["demo", "--seed", "2", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let demo: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(demo["seed"], 2);
    let paper = demo["paper"].as_array().expect("paper lines");
    assert!(
        paper
            .iter()
            .any(|l| l["quantity"] == "spot residual RMS [px]" && l["paper"] == 0.23)
    );
    assert_eq!(demo["truth"].as_array().map(Vec::len), Some(16));
}

#[test]
fn report_writes_the_figures() {
    let dir = scratch("report");
    let plots = dir.join("plots");
    let out = tscal(&[
        "report",
        "sensor",
        &fixture("paper-seed42"),
        "--plots",
        &plots.display().to_string(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in [
        "spot_residuals.svg",
        "residuals_per_position.svg",
        "fig7_calibrated.svg",
        "fig8_ideal_nominal_link.svg",
        "fig8_ideal_fitted_link.svg",
    ] {
        let svg = std::fs::read_to_string(plots.join(name)).expect("figure written");
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{name}");
    }
}
