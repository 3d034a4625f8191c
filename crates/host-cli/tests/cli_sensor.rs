//! The `tscal` binary's sensor commands on the checked-in fixtures (`fixtures/sensor/`): exit
//! codes, one-line errors, the calibration file and its flash blob, `--json` output; and the
//! HTML reports (sensor, demo, N-theodolite), whose outline is compared with a golden file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tscal_core::calibration::{BLOB_LEN, SensorCalibration};

use crate::binary::{tscal, tscal_ok};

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
    assert_eq!(file["version"], 2);
    assert_eq!(file["verdict"]["verdict"], "good");
    let provenance = &file["provenance"];
    assert!(
        provenance["tool"]
            .as_str()
            .expect("tool")
            .starts_with("tscal ")
    );
    assert_eq!(provenance["dataset"], dataset.as_str());
    assert_eq!(
        provenance["dataset_sha256"].as_str().map(str::len),
        Some(64)
    );
    assert_eq!(
        file["covariance"]["names"].as_array().map(Vec::len),
        Some(13)
    );
    for (json, format) in [
        (&report, "tscal-calibration-report"),
        (&verification, "tscal-verification-report"),
    ] {
        assert_eq!(json["format"], format);
        assert_eq!(json["version"], 1);
    }
    assert_eq!(verification["judgement"]["pass"], true, "{verification}");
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
    assert!(line.contains("BAD FIT") && line.contains("χ²"), "{line}");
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
        &ntheo("system-authors.json"),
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

/// The paper fixture's dataset as JSON, changed by `mutate` and written to `dir`.
fn mutated_fixture(dir: &Path, mutate: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut dataset: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(fixture("paper-seed42")).expect("fixture readable"),
    )
    .expect("fixture is JSON");
    mutate(&mut dataset);
    let path = dir.join("dataset.json");
    std::fs::write(&path, dataset.to_string()).expect("temp dir is writable");
    path.display().to_string()
}

/// η's sign flipped in the inclinometer sweep: exit 1, the cause named, no file; with
/// `--force` the file is written and records the verdict.
#[test]
fn a_sign_flipped_inclinometer_is_a_bad_fit_with_its_cause() {
    let dir = scratch("eta-flipped");
    let dataset = mutated_fixture(&dir, |d| {
        for p in d["runs"]["inclinometer"].as_array_mut().expect("run") {
            let eta = p["inclinometer"]["eta_deg"].as_f64().expect("eta");
            p["inclinometer"]["eta_deg"] = serde_json::json!(-eta);
        }
    });
    let cal = dir.join("cal.json");
    let cal_text = cal.display().to_string();
    let out = tscal(&["calibrate", "sensor", &dataset, "--out", &cal_text]);
    assert_eq!(out.status.code(), Some(1));
    let line = stderr_line(&out);
    assert!(
        line.contains("BAD FIT") && line.contains("inclinometer axes swapped or a sign flipped"),
        "{line}"
    );
    assert!(line.contains("η's sign flipped"), "{line}");
    assert!(!cal.exists(), "no calibration is written for a bad fit");
    let out = tscal(&[
        "calibrate",
        "sensor",
        &dataset,
        "--out",
        &cal_text,
        "--force",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cal).expect("--force writes"))
            .expect("JSON");
    assert_eq!(file["verdict"]["verdict"], "bad_fit");
}

/// The dataset's nominal camera mounting rolled 180° about the optical axis (the camera's x and
/// y rows negated): the calibration does not need it, and calibrates to the noise floor.
#[test]
fn a_camera_rolled_half_round_calibrates() {
    let dir = scratch("rolled");
    let dataset = mutated_fixture(&dir, |d| {
        let rows = &mut d["sensor"]["c_from_r_nominal"];
        for row in 0..2 {
            for col in 0..3 {
                let x = rows[row][col].as_f64().expect("entry");
                rows[row][col] = serde_json::json!(if x == 0.0 { 0.0 } else { -x });
            }
        }
    });
    let cal = dir.join("cal.json").display().to_string();
    let report = tscal_json(&["calibrate", "sensor", &dataset, "--out", &cal, "--json"]);
    assert_eq!(report["quality"]["good"], true, "{}", report["quality"]);
    let rms = report["spot_rms_px"].as_f64().expect("rms");
    assert!((0.2..0.26).contains(&rms), "rms {rms}");
    let verification = tscal_json(&[
        "verify",
        "sensor",
        &dataset,
        "--calibration",
        &cal,
        "--json",
    ]);
    assert_eq!(
        verification["judgement"]["pass"], true,
        "{}",
        verification["judgement"]
    );
}

/// `verify` judges: a calibration whose ax_px is 700 px off fails yaw, exit 1.
#[test]
fn verify_fails_a_wrong_calibration() {
    let dir = scratch("verify-fail");
    let dataset = fixture("paper-seed42");
    let cal = dir.join("cal.json");
    let cal_text = cal.display().to_string();
    tscal_ok(&["calibrate", "sensor", &dataset, "--out", &cal_text]);
    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cal).expect("written")).expect("JSON");
    let ax = file["intrinsics"]["ax_px"].as_f64().expect("ax");
    file["intrinsics"]["ax_px"] = serde_json::json!(ax + 700.0);
    let wrong = dir.join("wrong.json");
    std::fs::write(&wrong, file.to_string()).expect("writable");
    let wrong = wrong.display().to_string();
    let out = tscal(&["verify", "sensor", &dataset, "--calibration", &wrong]);
    assert_eq!(out.status.code(), Some(1));
    let line = stderr_line(&out);
    assert!(line.contains("FAIL") && line.contains("yaw"), "{line}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("yaw   FAIL"), "{text}");
    // User limits instead of the predicted ones: generous ones pass the right calibration.
    tscal_ok(&[
        "verify",
        "sensor",
        &dataset,
        "--calibration",
        &cal_text,
        "--max-dev-deg",
        "1,1,1",
    ]);
}

/// Another sensor's calibration (another simulated bench's mounting) fails the verification.
#[test]
fn verify_fails_another_sensors_calibration() {
    let dir = scratch("other-sensor");
    let run = dir.join("run").display().to_string();
    tscal_ok(&["simulate", "sensor", "--seed", "5", "--out", &run]);
    let cal = dir.join("cal.json").display().to_string();
    let other = dir.join("run/dataset.json").display().to_string();
    tscal_ok(&["calibrate", "sensor", &other, "--out", &cal]);
    let out = tscal(&[
        "verify",
        "sensor",
        &fixture("paper-seed42"),
        "--calibration",
        &cal,
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr_line(&out).contains("verification FAIL"));
}

/// An inclinometer range of 8° saturates the sweep's ±10° positions: they are skipped and
/// listed, the calibration runs, and the verification skips its saturated positions too.
#[test]
fn saturated_readings_are_skipped_and_listed() {
    let dir = scratch("saturated");
    let run = dir.join("run").display().to_string();
    tscal_ok(&[
        "simulate",
        "sensor",
        "--seed",
        "2",
        "--inclinometer-range-deg",
        "8",
        "--out",
        &run,
    ]);
    let dataset = dir.join("run/dataset.json").display().to_string();
    let cal = dir.join("cal.json").display().to_string();
    let report = tscal_json(&["calibrate", "sensor", &dataset, "--out", &cal, "--json"]);
    let skipped = report["skipped"].as_array().expect("skipped");
    let flagged = skipped
        .iter()
        .filter(|s| s["reason"] == "tilt_out_of_range" && s["id"]["sweep"] == "inclinometer")
        .count();
    assert!(flagged >= 9, "{skipped:?}");
    let verification = tscal_json(&[
        "verify",
        "sensor",
        &dataset,
        "--calibration",
        &cal,
        "--json",
    ]);
    let positions = verification["positions"].as_u64().expect("positions");
    let skipped = verification["skipped"].as_array().map_or(0, Vec::len) as u64;
    assert_eq!(positions + skipped, 27, "{verification}");
}

/// A copy of the paper fixture's dataset in `dir` (it references no image files).
fn dataset_copy(dir: &Path) -> PathBuf {
    let path = dir.join("ds.json");
    std::fs::copy(fixture("paper-seed42"), &path).expect("temp dir is writable");
    path
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_input_left_as_it_was() {
    let dir = scratch("same-file");
    let dataset = dataset_copy(&dir);
    let before = std::fs::read(&dataset).expect("readable");
    let link = dir.join("link.json");
    std::fs::hard_link(&dataset, &link).expect("hard links work here");
    let ds = dataset.display().to_string();
    let dotted = dir.join(".").join("ds.json").display().to_string();
    let link = link.display().to_string();
    for args in [
        vec!["calibrate", "sensor", &ds, "--out", &dotted, "--force"],
        vec!["calibrate", "sensor", &ds, "--out", &link, "--force"],
        vec![
            "calibrate",
            "sensor",
            &ds,
            "--out",
            "x.json",
            "--write-problem",
            &ds,
        ],
        vec!["calibration", "export", &ds, "--blob", &link, "--force"],
    ] {
        let out = tscal(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let line = stderr_line(&out);
        assert!(
            line.contains("the same file as the input"),
            "{args:?}: {line}"
        );
        assert_eq!(
            std::fs::read(&dataset).expect("readable"),
            before,
            "{args:?}"
        );
    }
}

#[test]
fn an_existing_output_is_replaced_only_with_force() {
    let dir = scratch("force");
    let cal = dir.join("cal.json");
    std::fs::write(&cal, "a good calibration").expect("writable");
    let (ds, cal_arg) = (fixture("paper-seed42"), cal.display().to_string());
    let out = tscal(&["calibrate", "sensor", &ds, "--out", &cal_arg]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr_line(&out).contains("exists; --force replaces it"));
    assert_eq!(std::fs::read(&cal).expect("kept"), b"a good calibration");
    tscal_ok(&["calibrate", "sensor", &ds, "--out", &cal_arg, "--force"]);
    let written = std::fs::read_to_string(&cal).expect("written");
    assert!(written.contains("tscal-sensor-calibration"));
    let help =
        String::from_utf8_lossy(&tscal(&["calibrate", "sensor", "--help"]).stdout).into_owned();
    assert!(help.contains("--force"), "{help}");
}

/// `tscal calibrate sensor … --force` killed with SIGKILL at random points while it replaces a
/// good calibration: the file in place is always a complete calibration (the old one or the
/// new, which are the same bytes here but for the time of writing), never a partial one. 20 kills by default, 200 with
/// TSCAL_FULL_TESTS=1.
#[cfg(unix)]
#[test]
fn a_write_killed_at_any_point_never_leaves_a_partial_file() {
    let kills = if tscal_testkit::full() { 200 } else { 20 };
    let dir = scratch("sigkill");
    let cal = dir.join("cal.json");
    let (ds, cal_arg) = (fixture("paper-seed42"), cal.display().to_string());
    let args = ["calibrate", "sensor", &ds, "--out", &cal_arg, "--force"];
    let started = std::time::Instant::now();
    tscal_ok(&args);
    let run_time = started.elapsed();
    // The calibration without the line that dates it (`"written_utc": …`).
    let undated = |bytes: Vec<u8>| -> Vec<String> {
        String::from_utf8(bytes)
            .expect("UTF-8")
            .lines()
            .filter(|line| !line.contains("\"written_utc\""))
            .map(str::to_owned)
            .collect()
    };
    let good = undated(std::fs::read(&cal).expect("written"));
    let mut killed_running = 0;
    for kill in 0..kills {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tscal"))
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("the tscal binary runs");
        // Spread evenly over the whole run and a little past its end, in an order that
        // interleaves early and late (the golden-ratio sequence).
        let fraction = (f64::from(kill) * 0.618_033_988_749_895).fract();
        let at = run_time.mul_f64(1.1 * fraction);
        std::thread::sleep(at);
        if child.try_wait().expect("waitable").is_none() {
            killed_running += 1;
        }
        let _ = child.kill();
        let _ = child.wait();
        assert_eq!(
            undated(std::fs::read(&cal).expect("the calibration is still there")),
            good,
            "kill {kill} at {at:?}"
        );
    }
    assert!(
        killed_running > kills / 2,
        "only {killed_running} of {kills} kills hit a running process"
    );
}

/// Four `calibrate` runs onto one new output at once: exactly one succeeds, the others stop
/// at once naming the one that holds the output (or find it written), and the file is a
/// valid calibration. 10 rounds by default, 50 with TSCAL_FULL_TESTS=1.
#[test]
fn concurrent_writers_leave_one_valid_file_and_one_success() {
    let rounds = if tscal_testkit::full() { 50 } else { 10 };
    let dir = scratch("concurrent");
    let ds = fixture("paper-seed42");
    for round in 0..rounds {
        let cal = dir.join(format!("cal-{round}.json"));
        let cal_arg = cal.display().to_string();
        let children: Vec<_> = (0..4)
            .map(|_| {
                Command::new(env!("CARGO_BIN_EXE_tscal"))
                    .args(["calibrate", "sensor", &ds, "--out", &cal_arg])
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .expect("the tscal binary runs")
            })
            .collect();
        let outputs: Vec<Output> = children
            .into_iter()
            .map(|c| c.wait_with_output().expect("waitable"))
            .collect();
        let successes = outputs.iter().filter(|o| o.status.success()).count();
        assert_eq!(successes, 1, "round {round}");
        for failed in outputs.iter().filter(|o| !o.status.success()) {
            let line = stderr_line(failed);
            assert!(
                line.contains("being written by another process (pid ")
                    || line.contains("exists; --force replaces it"),
                "round {round}: {line}"
            );
        }
        let file: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&cal).expect("written"))
                .expect("a complete JSON file");
        assert_eq!(file["format"], "tscal-sensor-calibration", "round {round}");
    }
}

/// `tscal calibrate sensor … | head -c 1`: the closed pipe ends nothing but the printing —
/// no panic, exit 0, and the calibration is written.
#[test]
fn a_closed_pipe_is_not_a_crash_and_the_output_is_still_written() {
    let dir = scratch("pipe");
    let cal = dir.join("cal.json");
    let script = format!(
        "set -o pipefail; {} calibrate sensor {} --out {} | head -c 1 > /dev/null",
        env!("CARGO_BIN_EXE_tscal"),
        fixture("paper-seed42"),
        cal.display()
    );
    let out = Command::new("bash")
        .args(["-c", &script])
        .output()
        .expect("bash runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(cal.exists(), "the calibration is written");
}
