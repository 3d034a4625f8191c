//! The `tscal` binary's sensor commands on the checked-in fixtures (`fixtures/sensor/`): exit
//! codes, one-line errors, the calibration file and its flash blob, `--json` output; and the
//! HTML reports (sensor, demo, N-theodolite), whose outline is compared with a golden file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tscal_core::calibration::{BLOB_LEN, SensorCalibration};

fn tscal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(args)
        .output()
        .expect("the tscal binary runs")
}

/// Runs `tscal` and asserts it succeeded (printing its stderr if not).
fn tscal_ok(args: &[&str]) -> Output {
    let out = tscal(args);
    assert!(
        out.status.success(),
        "tscal {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `tscal … --json` and parses what it prints.
fn tscal_json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&tscal_ok(args).stdout).expect("--json prints JSON")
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
    let report = tscal_json(&["calibrate", "sensor", &dataset, "--out", &cal, "--json"]);
    let rms = report["spot_rms_px"].as_f64().expect("spot_rms_px");
    assert!((0.2..0.26).contains(&rms), "rms {rms}");
    assert_eq!(report["quality"]["good"], serde_json::Value::Bool(true));
    assert_eq!(report["parameters"].as_array().map(Vec::len), Some(16));

    let verification = tscal_json(&[
        "verify",
        "sensor",
        &dataset,
        "--calibration",
        &cal,
        "--json",
    ]);
    assert_eq!(verification["variants"].as_array().map(Vec::len), Some(3));
    assert_eq!(verification["variants"][0]["label"], "calibrated");
    let yaw = verification["variants"][0]["yaw"]["mean_abs_deg"]
        .as_f64()
        .expect("yaw");
    assert!(yaw < 0.005, "calibrated yaw mean|dev| {yaw}°");

    let blob = dir.join("cal.bin").display().to_string();
    tscal_ok(&["calibration", "export", &cal, "--blob", &blob]);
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
    let report = tscal_json(&[
        "calibrate",
        "sensor",
        &fixture("noise-free-seed42"),
        "--out",
        &cal,
        "--json",
    ]);
    assert!(report["spot_rms_px"].as_f64().expect("rms") < 1e-9);
}

#[test]
fn a_mirrored_readout_is_refused_in_one_line() {
    let dir = scratch("mirrored");
    let run = dir.join("run").display().to_string();
    tscal_ok(&[
        "simulate",
        "sensor",
        "--seed",
        "3",
        "--mirrored-readout",
        "--out",
        &run,
    ]);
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

/// The beam correction switched off, through the data: every imaging position's station reading
/// replaced by the default pose's, as if the beam never moved. The tool prints the χ² test,
/// says the fit is bad in one line and writes no calibration.
#[test]
fn a_dataset_without_the_beam_correction_is_a_bad_fit() {
    let dir = scratch("beam-off");
    let mut dataset: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(fixture("paper-seed42")).expect("fixture readable"),
    )
    .expect("fixture is JSON");
    let default_station = dataset["default_pose"]["station"].clone();
    for position in dataset["runs"]["imaging"]
        .as_array_mut()
        .expect("imaging run")
    {
        position["station"] = default_station.clone();
    }
    let path = dir.join("dataset.json");
    std::fs::write(&path, dataset.to_string()).expect("temp dir is writable");
    let cal = dir.join("cal.json");
    let out = tscal(&[
        "calibrate",
        "sensor",
        &path.display().to_string(),
        "--out",
        &cal.display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let line = stderr_line(&out);
    assert!(
        line.contains("the fit is bad") && line.contains("χ²"),
        "{line}"
    );
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        report.contains("χ² test") && report.contains("BAD FIT"),
        "{report}"
    );
    assert!(!cal.exists(), "no calibration is written for a bad fit");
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

/// Compares the outline of the HTML page `html` (sections, tables with their row counts,
/// figures) with `tests/golden/NAME.outline`; `TSCAL_UPDATE_GOLDEN=1` rewrites the golden file
/// after an intended change. Also checks the page is self-contained: every image inlined, no
/// address outside it.
fn assert_outline(name: &str, html: &Path) {
    let page = std::fs::read_to_string(html).expect("the HTML report is written");
    assert!(
        !page.contains("http://") && !page.contains("https://") && !page.contains("<script"),
        "{name}: the page must open offline, without scripts"
    );
    assert_eq!(
        page.matches("<img src=\"data:image/png;base64,").count(),
        page.matches("<img").count(),
        "{name}: every figure inlined"
    );
    let outline = tscal::report::html::outline(&page);
    let golden = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.outline"));
    if std::env::var_os("TSCAL_UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, &outline).expect("golden file is writable");
    }
    let expected = std::fs::read_to_string(&golden).expect("golden file exists");
    assert_eq!(
        outline,
        expected,
        "{name}: outline differs from {}",
        golden.display()
    );
}

#[test]
fn demo_runs_and_compares_with_the_paper() {
    let dir = scratch("demo-report");
    let demo = tscal_json(&[
        "demo",
        "--seed",
        "2",
        "--report",
        &dir.display().to_string(),
        "--json",
    ]);
    assert_eq!(demo["seed"], 2);
    let paper = demo["paper"].as_array().expect("paper lines");
    assert!(
        paper
            .iter()
            .any(|l| l["quantity"] == "spot residual RMS [px]" && l["paper"] == 0.23)
    );
    assert_eq!(demo["truth"].as_array().map(Vec::len), Some(16));
    assert_outline("demo", &dir.join("report.html"));
    assert!(dir.join("fig7_calibrated.png").is_file());
}

#[test]
fn report_writes_the_figures_and_the_page() {
    let dir = scratch("report");
    let plots = dir.join("plots");
    let html = dir.join("report.html");
    let dataset = fixture("paper-seed42");
    let report = tscal_json(&[
        "report",
        "sensor",
        &dataset,
        "--plots",
        &plots.display().to_string(),
        "--html",
        &html.display().to_string(),
        "--json",
    ]);
    for name in [
        "spot_residuals",
        "residuals_per_position",
        "inclinometer_residuals",
        "fig7_calibrated",
        "fig8_ideal_fitted_link",
        "verification_ideal_nominal_link",
    ] {
        let svg = std::fs::read_to_string(plots.join(format!("{name}.svg"))).expect("SVG written");
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{name}");
        let png = std::fs::read(plots.join(format!("{name}.png"))).expect("PNG written");
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{name}.png signature"
        );
    }
    assert_eq!(report["dataset"]["path"], dataset.as_str());
    assert_eq!(
        report["dataset"]["sha256"].as_str().map(str::len),
        Some(64),
        "SHA-256 in hex"
    );
    assert!(
        report["provenance"]["tool"]
            .as_str()
            .is_some_and(|t| t == format!("tscal {}", env!("CARGO_PKG_VERSION"))),
        "{}",
        report["provenance"]
    );
    assert_outline("report-sensor", &html);
}

#[test]
fn report_ntheo_on_table_iv() {
    let dir = scratch("report-ntheo");
    let html = dir.join("report.html");
    let ntheo = |name: &str| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/ntheo")
            .join(name)
            .display()
            .to_string()
    };
    let out = tscal_json(&[
        "report",
        "ntheo",
        &ntheo("table4-angles.json"),
        "--system",
        &ntheo("system.json"),
        "--plots",
        &dir.display().to_string(),
        "--html",
        &html.display().to_string(),
        "--json",
    ]);
    let bars = out["bars"].as_array().expect("bars");
    assert_eq!(bars.len(), 7, "Table IV's seven placements");
    assert!(
        bars.iter().all(|b| b["paper_mm"].is_number()),
        "each beside the paper's"
    );
    for name in ["ntheo_volume", "ntheo_bar_deviations"] {
        assert!(dir.join(format!("{name}.png")).is_file(), "{name}");
    }
    assert_outline("report-ntheo", &html);
}

/// `report sensor --calibration` reports on a stored calibration without refitting: on its own
/// dataset the spot residual RMS is the calibration's.
#[test]
fn report_takes_a_stored_calibration() {
    let dir = scratch("report-stored");
    let cal = dir.join("cal.json").display().to_string();
    let dataset = fixture("paper-seed42");
    let calibrated = tscal_json(&["calibrate", "sensor", &dataset, "--out", &cal, "--json"]);
    let plots = dir.join("plots").display().to_string();
    let report = tscal_json(&[
        "report",
        "sensor",
        &dataset,
        "--calibration",
        &cal,
        "--plots",
        &plots,
        "--json",
    ]);
    assert!(report["calibration"].is_null(), "not refitted");
    let (stored, recomputed) = (
        calibrated["spot_rms_px"].as_f64().expect("spot_rms_px"),
        report["spot_rms_px"].as_f64().expect("spot_rms_px"),
    );
    assert!(
        (stored - recomputed).abs() < 1e-9 * stored,
        "{stored} vs {recomputed}"
    );
    assert_eq!(
        report["verification"]["variants"].as_array().map(Vec::len),
        Some(3)
    );
    assert_eq!(report["plots"].as_array().map(Vec::len), Some(10));
}
