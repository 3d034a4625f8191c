//! The `tscal ntheo` commands through the binary: `simulate ntheo` → `ntheo calibrate` →
//! `ntheo measure` (noise-free, so the written system must reproduce the simulation's truth),
//! [W] Table IV on the shipped fixtures, the sample CMM file, and the guards on what users give.

use std::path::{Path, PathBuf};

use tscal_dataset::ntheo::TruthFile;
use tscal_ntheo::files::parse_system;

use crate::binary::{tscal, tscal_ok};

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/ntheo")
        .join(name)
        .display()
        .to_string()
}

fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tscal-ntheo-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir is writable");
    dir
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A noise-free simulation in `dir`; returns the paths of left, right, calibration aims.
fn simulated(dir: &Path) -> [String; 3] {
    let d = dir.display().to_string();
    tscal_ok(&["simulate", "ntheo", "--out-dir", &d, "--sigma-deg", "0"]);
    ["left.json", "right.json", "calibration-aims.json"].map(|f| dir.join(f).display().to_string())
}

#[test]
fn simulate_calibrate_measure_round_trip_with_aims_after_the_stations() {
    let dir = scratch("round-trip");
    let [left, right, aims] = simulated(&dir);
    let system_path = dir.join("system.json");
    let system = system_path.display().to_string();
    // AIMS last, after the station files: the order the usage line shows.
    let out = tscal_ok(&[
        "ntheo",
        "calibrate",
        "--angle-sigma-deg",
        "0.005",
        "--out",
        &system,
        "--stations",
        &left,
        &right,
        &aims,
    ]);
    assert!(text(&out.stdout).contains(&format!("system written to {system}")));
    let validation = dir.join("validation-aims.json").display().to_string();
    tscal_ok(&[
        "ntheo",
        "measure",
        &validation,
        "--system",
        &system,
        "--json",
    ]);
    let parsed = parse_system(
        &std::fs::read_to_string(&system_path).unwrap(),
        &system_path,
    )
    .unwrap();
    let truth: TruthFile =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let pose = parsed.system.stations[1].pose;
    let t: nalgebra::Vector3<f64> = truth.poses[1].translation_mm.into();
    assert!((pose.translation_mm - t).norm() < 1e-8);
    let m = pose.first_from_station.matrix();
    for (i, row) in truth.poses[1]
        .rotation_first_from_station
        .iter()
        .enumerate()
    {
        for (j, v) in row.iter().enumerate() {
            assert!((m[(i, j)] - v).abs() < 1e-10);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_out_the_calibration_says_where_the_result_went() {
    let dir = scratch("no-out");
    let [left, right, aims] = simulated(&dir);
    let out = tscal_ok(&[
        "ntheo",
        "calibrate",
        &aims,
        "--angle-sigma-deg",
        "0.005",
        "--stations",
        &left,
        &right,
    ]);
    assert!(
        text(&out.stdout).contains("system not written (no --out given)"),
        "{}",
        text(&out.stdout)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn swapped_or_repeated_station_files_are_refused() {
    let dir = scratch("swapped");
    let [left, right, aims] = simulated(&dir);
    let swapped = tscal(&["ntheo", "calibrate", &aims, "--stations", &right, &left]);
    assert!(!swapped.status.success());
    assert!(
        text(&swapped.stderr)
            .contains("in the order [right, left] but the aims list [left, right]"),
        "{}",
        text(&swapped.stderr)
    );
    let twice = tscal(&["ntheo", "calibrate", &aims, "--stations", &left, &left]);
    assert!(!twice.status.success());
    assert!(
        text(&twice.stderr).contains("\"left\" is given twice"),
        "{}",
        text(&twice.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_file_error_names_the_file_once() {
    let dir = scratch("file-error");
    let [left, right, aims] = simulated(&dir);
    // A zero direction: the content error names the file and the field.
    let mut station: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&left).unwrap()).unwrap();
    station["sight"]["direction"] = serde_json::json!([0.0, 0.0, 0.0]);
    let zero = serde_json::to_string(&station).unwrap();
    std::fs::write(&left, zero).unwrap();
    let out = tscal(&["ntheo", "calibrate", &aims, "--stations", &left, &right]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert_eq!(err.matches(left.as_str()).count(), 1, "{err}");
    assert!(err.contains("sight: direction is the zero vector"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn table_4_lengths_through_the_readme_command() {
    let angles = fixture("table4-angles.json");
    let system = fixture("system-authors.json");
    let out = tscal_ok(&["ntheo", "measure", &angles, "--system", &system, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Every --json record names its format and version.
    assert_eq!(v["format"], "tscal-ntheo-measurement");
    assert_eq!(v["version"], 1);
    let lengths = v["lengths"].as_array().unwrap();
    assert_eq!(lengths.len(), 7);
    for l in lengths {
        let d = l["minus_reference_mm"].as_f64().unwrap();
        assert!(d.abs() <= 0.01, "{l}");
    }
    let corrections = v["corrections"].as_array().unwrap();
    assert_eq!(corrections.len(), 1);
    assert!(
        corrections[0]
            .as_str()
            .unwrap()
            .contains("printed 69.935°, used 69.635°")
    );
    // The lines miss by 50–70 mm, about 100 σ: measure warns.
    assert!(
        v["warning"]
            .as_str()
            .unwrap()
            .contains("14 of 14 points miss"),
        "{}",
        v["warning"]
    );
    let out = tscal_ok(&["ntheo", "measure", &angles, "--system", &system]);
    assert!(text(&out.stdout).contains("corrected: point 4, station right, horizontal reading"));
    assert!(text(&out.stderr).starts_with("warning: 14 of 14 points miss"));
}

#[test]
fn the_sample_cmm_file_gives_a_station() {
    let dir = scratch("cmm");
    let out = dir.join("left.json").display().to_string();
    let report = tscal_ok(&[
        "ntheo",
        "intrinsics",
        &fixture("cmm-left.json"),
        "--out",
        &out,
    ]);
    assert!(text(&report.stdout).contains("station left"));
    let station =
        tscal_ntheo::files::parse_station(&std::fs::read_to_string(&out).unwrap(), Path::new(&out))
            .unwrap();
    assert!(station.covariance.is_some());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An output that is an input (the first station file, through a hard link) is refused before
/// anything runs, and the input is left as it was; `report ntheo` then writes the validation's
/// page with the calibration's bars beside it.
#[test]
fn an_output_that_is_an_input_is_refused_and_the_report_has_every_section() {
    let dir = scratch("outputs-and-report");
    let [left, right, aims] = simulated(&dir);
    let system = dir.join("system.json").display().to_string();
    tscal_ok(&[
        "ntheo",
        "calibrate",
        &aims,
        "--angle-sigma-deg",
        "0.005",
        "--stations",
        &left,
        &right,
        "--out",
        &system,
    ]);
    let before = std::fs::read(&left).unwrap();
    let link = dir.join("left-link.json");
    std::fs::hard_link(&left, &link).unwrap();
    let link = link.display().to_string();
    let out = tscal(&[
        "ntheo",
        "calibrate",
        &aims,
        "--angle-sigma-deg",
        "0.005",
        "--stations",
        &left,
        &right,
        "--out",
        &link,
        "--force",
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("a hard link to it"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(std::fs::read(&left).unwrap(), before);
    let html = dir.join("report.html");
    let validation = dir.join("validation-aims.json").display().to_string();
    tscal_ok(&[
        "report",
        "ntheo",
        &validation,
        "--system",
        &system,
        "--calibration-aims",
        &aims,
        "--html",
        &html.display().to_string(),
        "--json",
    ]);
    let outline = tscal::report::html::outline(&std::fs::read_to_string(&html).unwrap());
    for line in [
        "  figure ntheo_volume",
        "  figure ntheo_bar_deviations",
        "  table bar-table: 7 columns, 9 rows",
        "section calibration-bars: Calibration bars",
        "  table calibration-bar-table: 7 columns, 4 rows",
    ] {
        assert!(outline.lines().any(|l| l == line), "{line:?} in\n{outline}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
