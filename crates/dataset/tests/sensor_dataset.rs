//! Reading, writing and validating sensor datasets: round trips, every validation error with
//! its location, and a fuzzed parser.

use std::path::Path;

use proptest::prelude::*;
use serde_json::{Value, json};
use tscal_dataset::{
    FieldProblem, FileError, Location, Section, SensorDataset, parse_sensor_dataset, to_pretty_json,
};

const FILE: &str = "bench/run.json";

fn position(id: u32, alpha_deg: f64) -> Value {
    json!({
        "id": id,
        "commanded": { "alpha_deg": alpha_deg, "beta_deg": 0.0, "gamma_deg": 0.0 },
        "read": { "alpha_deg": alpha_deg + 1e-4, "beta_deg": -2e-5, "gamma_deg": 3e-5 },
        "station": { "hz_deg": 45.01, "v_deg": 90.02, "slope_distance_m": 5.001 },
        "spot": { "kind": "centroid", "u_px": 640.25 - 40.0 * alpha_deg, "v_px": 511.75 },
        "inclinometer": { "eta_deg": 0.17, "mu_deg": 0.26, "out_of_range": false }
    })
}

fn valid() -> Value {
    json!({
        "format": "tscal-sensor-dataset",
        "version": 1,
        "source": "hand-written test",
        "sensor": {
            "image_width_px": 1280, "image_height_px": 1024,
            "pixel_pitch_um": 5.3, "focal_length_mm": 12.0,
            "c_from_r_nominal": [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
            "i_from_r_nominal": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        },
        "accuracies": {
            "table_angle_sigma_arcsec": 1.0, "station_angle_sigma_arcsec": 1.0,
            "station_distance_sigma_mm": 1.0, "station_distance_sigma_ppm": 1.5,
            "inclinometer_sigma_deg": 0.0025, "inclinometer_range_deg": 15.0,
            "spot_sigma_px": 0.164
        },
        "default_pose": position(0, 0.0),
        "runs": {
            "imaging": [position(0, -2.0), position(1, 0.0), position(2, 2.0)],
            "inclinometer": [position(0, 0.0)],
            "verification": []
        }
    })
}

fn parse(value: &Value) -> Result<SensorDataset, FileError> {
    parse_sensor_dataset(&value.to_string(), Path::new(FILE))
}

/// The located field error of a mutated file.
fn field_error(value: &Value) -> (Location, String, FieldProblem) {
    match parse(value) {
        Err(FileError::Field {
            location,
            field,
            problem,
            ..
        }) => (location, field, problem),
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn a_valid_file_round_trips_byte_for_byte() {
    let dataset = parse(&valid()).expect("valid");
    let text = to_pretty_json(&dataset);
    let again = parse_sensor_dataset(&text, Path::new(FILE)).expect("own output reads back");
    assert_eq!(again, dataset);
    assert_eq!(to_pretty_json(&again), text);
    assert_eq!(
        dataset.runs.imaging[2].read.alpha_deg.to_bits(),
        2.0001_f64.to_bits()
    );
}

#[test]
fn accessors_convert_to_radians() {
    let dataset = parse(&valid()).expect("valid");
    let p = &dataset.runs.imaging[2];
    assert!((p.read.to_radians().alpha - 2.0001_f64.to_radians()).abs() < 1e-18);
    assert!((p.station.angles().v - 90.02_f64.to_radians()).abs() < 1e-18);
    assert!((dataset.accuracies.station_angle_sigma_rad() - 4.84813681109536e-6).abs() < 1e-18);
    let ideal = dataset.sensor.ideal_intrinsics();
    assert!((ideal.ax - 12.0 / 5.3e-3).abs() < 1e-9);
    assert!((ideal.u0 - 640.0).abs() < 1e-12);
}

#[test]
fn a_missing_field_names_the_position_and_field() {
    let mut value = valid();
    value["runs"]["imaging"][1]["station"]
        .as_object_mut()
        .expect("object")
        .remove("hz_deg");
    let (location, field, problem) = field_error(&value);
    assert_eq!(location, Location::position(Section::Imaging, 1, Some(1)));
    assert_eq!(field, "station");
    assert!(matches!(problem, FieldProblem::Malformed(m) if m.contains("hz_deg")));
}

#[test]
fn a_null_is_reported_as_not_finite() {
    let mut value = valid();
    value["runs"]["inclinometer"][0]["inclinometer"]["mu_deg"] = Value::Null;
    let (location, field, problem) = field_error(&value);
    assert_eq!(
        location,
        Location::position(Section::Inclinometer, 0, Some(0))
    );
    assert_eq!(field, "inclinometer.mu_deg");
    assert_eq!(problem, FieldProblem::NotFinite);
    let message = parse(&value).unwrap_err().to_string();
    assert!(
        message.starts_with(
            "bench/run.json: inclinometer position #0 (id 0): field `inclinometer.mu_deg`"
        ),
        "{message}"
    );
}

#[test]
fn an_unknown_field_is_refused() {
    let mut value = valid();
    value["runs"]["imaging"][0]["station"]["hz_degs"] = json!(1.0);
    let (location, field, problem) = field_error(&value);
    assert_eq!(location.index, Some(0));
    assert_eq!(field, "station.hz_degs");
    assert!(matches!(problem, FieldProblem::Malformed(m) if m.contains("unknown field")));
}

#[test]
fn a_spot_outside_the_image_is_refused() {
    let mut value = valid();
    value["runs"]["imaging"][2]["spot"]["u_px"] = json!(1279.6);
    let (location, field, problem) = field_error(&value);
    assert_eq!(location, Location::position(Section::Imaging, 2, Some(2)));
    assert_eq!(field, "spot");
    assert!(matches!(
        problem,
        FieldProblem::SpotOutsideImage { width_px: 1280, .. }
    ));
    // The last pixel's far edge is still on the sensor.
    value["runs"]["imaging"][2]["spot"]["u_px"] = json!(1279.5);
    parse(&value).expect("on the edge");
}

/// `samples` is optional: absent means one reading (and is not written back), a count of
/// averaged readings divides the position's σ by its root, and 0 is refused.
#[test]
fn the_sample_count_is_optional_and_at_least_one() {
    let mut value = valid();
    let dataset = parse(&value).expect("valid");
    assert_eq!(dataset.runs.imaging[0].samples, 1);
    assert!(!to_pretty_json(&dataset).contains("samples"));
    value["runs"]["imaging"][1]["samples"] = json!(4);
    let dataset = parse(&value).expect("a sample count loads");
    assert_eq!(dataset.runs.imaging[1].samples, 4);
    assert_eq!(
        dataset.runs.imaging[1].sigma_divisor().to_bits(),
        2.0f64.to_bits()
    );
    let text = to_pretty_json(&dataset);
    assert!(text.contains("\"samples\": 4"), "{text}");
    assert_eq!(
        parse_sensor_dataset(&text, Path::new(FILE)).expect("reads back"),
        dataset
    );
    value["runs"]["imaging"][1]["samples"] = json!(0);
    let (location, field, problem) = field_error(&value);
    assert_eq!(location, Location::position(Section::Imaging, 1, Some(1)));
    assert_eq!(field, "samples");
    assert!(matches!(problem, FieldProblem::OutOfInterval { .. }));
}

#[test]
fn an_unflagged_inclinometer_reading_beyond_range_is_refused() {
    let mut value = valid();
    value["runs"]["inclinometer"][0]["inclinometer"]["eta_deg"] = json!(15.2);
    let (_, field, problem) = field_error(&value);
    assert_eq!(field, "inclinometer.eta_deg");
    assert!(matches!(
        problem,
        FieldProblem::InclinometerBeyondRange { .. }
    ));
    // Flagged, as the instrument reports it, it loads but gives no tilt.
    value["runs"]["inclinometer"][0]["inclinometer"]["eta_deg"] = json!(15.0);
    value["runs"]["inclinometer"][0]["inclinometer"]["out_of_range"] = json!(true);
    let dataset = parse(&value).expect("flagged reading loads");
    assert_eq!(dataset.runs.inclinometer[0].inclinometer.tilt(), None);
}

#[test]
fn duplicate_ids_and_duplicate_positions_are_refused() {
    let mut value = valid();
    value["runs"]["imaging"][2]["id"] = json!(0);
    assert!(matches!(
        parse(&value),
        Err(FileError::DuplicateId {
            section: Section::Imaging,
            id: 0,
            first_index: 0,
            second_index: 2,
            ..
        })
    ));
    let mut value = valid();
    value["runs"]["imaging"][2]["commanded"]["alpha_deg"] = json!(-2.0);
    assert!(matches!(
        parse(&value),
        Err(FileError::DuplicatePosition {
            section: Section::Imaging,
            first_index: 0,
            second_index: 2,
            ..
        })
    ));
}

#[test]
fn station_readings_outside_their_intervals_are_refused() {
    for (field, bad) in [
        ("hz_deg", 360.0),
        ("v_deg", -0.1),
        ("slope_distance_m", 0.0),
    ] {
        let mut value = valid();
        value["default_pose"]["station"][field] = json!(bad);
        let (location, name, problem) = field_error(&value);
        assert_eq!(location, Location::section(Section::DefaultPose));
        assert_eq!(name, format!("station.{field}"));
        assert!(matches!(problem, FieldProblem::OutOfInterval { .. }));
    }
}

#[test]
fn the_default_pose_must_be_commanded_to_zero() {
    let mut value = valid();
    value["default_pose"]["commanded"]["beta_deg"] = json!(0.5);
    let (_, field, problem) = field_error(&value);
    assert_eq!(field, "commanded");
    assert_eq!(problem, FieldProblem::NotDefaultPose);
}

#[test]
fn a_reflection_is_not_a_mounting() {
    let mut value = valid();
    value["sensor"]["c_from_r_nominal"] =
        json!([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]);
    let (location, field, problem) = field_error(&value);
    assert_eq!(location, Location::section(Section::Sensor));
    assert_eq!(field, "c_from_r_nominal");
    assert_eq!(problem, FieldProblem::NotARotation);
}

#[test]
fn the_format_and_version_are_checked_first() {
    let mut value = valid();
    value["format"] = json!("tscal-sensor-truth");
    value["runs"] = json!(null);
    assert!(matches!(parse(&value), Err(FileError::WrongFormat { .. })));
    let mut value = valid();
    value["version"] = json!(2);
    assert!(matches!(
        parse(&value),
        Err(FileError::UnsupportedVersion { found: 2, .. })
    ));
}

#[test]
fn image_references_are_checked() {
    let mut value = valid();
    value["runs"]["imaging"][0]["spot"] = json!({"kind": "image", "file": "../elsewhere.png", "origin_u_px": 0, "origin_v_px": 0, "bit_depth": 12});
    let (_, field, problem) = field_error(&value);
    assert_eq!(field, "spot.file");
    assert!(matches!(problem, FieldProblem::BadImageRef(_)));
    value["runs"]["imaging"][0]["spot"]["file"] = json!("images/a.png");
    value["runs"]["imaging"][0]["spot"]["bit_depth"] = json!(10);
    assert!(matches!(
        field_error(&value).2,
        FieldProblem::BadImageRef(_)
    ));
    value["runs"]["imaging"][0]["spot"]["bit_depth"] = json!(12);
    parse(&value).expect("a well-formed reference parses without looking at the file");
}

#[test]
fn a_missing_image_file_is_reported_when_loading() {
    let dir = std::env::temp_dir().join(format!("tscal-dataset-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut value = valid();
    value["runs"]["imaging"][1]["spot"] = json!({"kind": "image", "file": "images/none.png", "origin_u_px": 0, "origin_v_px": 0, "bit_depth": 8});
    let path = dir.join("dataset.json");
    std::fs::write(&path, value.to_string()).expect("write");
    let error = tscal_dataset::load_sensor_dataset(&path).unwrap_err();
    assert!(matches!(
        error,
        FileError::Field {
            location: Location {
                section: Section::Imaging,
                index: Some(1),
                ..
            },
            problem: FieldProblem::ImageMissing(_),
            ..
        }
    ));
    std::fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn truncated_json_reports_line_and_column() {
    let text = to_pretty_json(&valid());
    let cut = &text[..text.len() / 2];
    assert!(matches!(
        parse_sensor_dataset(cut, Path::new(FILE)),
        Err(FileError::Syntax { line, .. }) if line > 1
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(2000)))]

    /// Random bytes never panic the parser.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = parse_sensor_dataset(&text, Path::new(FILE));
    }

    /// A valid file with one byte changed either parses to a valid dataset or gives an error;
    /// it never panics.
    #[test]
    fn one_changed_byte_never_panics(at in 0usize..4000, byte in any::<u8>()) {
        let mut bytes = to_pretty_json(&valid()).into_bytes();
        let at = at % bytes.len();
        bytes[at] = byte;
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(dataset) = parse_sensor_dataset(&text, Path::new(FILE)) {
            // What parses, re-serialises to something that parses to the same.
            let again = parse_sensor_dataset(&to_pretty_json(&dataset), Path::new(FILE));
            prop_assert_eq!(again.ok(), Some(dataset));
        }
    }

    /// Any finite f64 written to a field reads back bit for bit.
    #[test]
    fn floats_round_trip_exactly(x in any::<f64>().prop_filter("finite", |x| x.is_finite())) {
        let mut dataset = parse(&valid()).expect("valid");
        dataset.runs.imaging[0].read.alpha_deg = x;
        let again = parse_sensor_dataset(&to_pretty_json(&dataset), Path::new(FILE)).expect("valid");
        prop_assert_eq!(again.runs.imaging[0].read.alpha_deg.to_bits(), x.to_bits());
    }
}

/// The size of each version [`write_versions_until_killed`] writes: large enough that a plain
/// write takes milliseconds, so that most kills land inside one.
const VERSION_BYTES: usize = 2 << 20;
/// The environment variable naming the file the child process writes.
const WRITER_VAR: &str = "TSCAL_ATOMIC_WRITER_FILE";

/// The child side of `a_killed_atomic_write_leaves_a_complete_file`: writes versions of
/// [`VERSION_BYTES`] equal bytes (0, 1, 2, …) to the file `WRITER_VAR` names until it is
/// killed. Run only by that test (`--ignored --exact`); without the variable it has nothing to
/// write to and fails.
#[test]
#[ignore = "the child process of a_killed_atomic_write_leaves_a_complete_file"]
fn write_versions_until_killed() {
    let path = std::env::var_os(WRITER_VAR).expect("run by a_killed_atomic_write_…");
    for version in 0u8.. {
        tscal_dataset::write_atomic(
            Path::new(&path),
            &vec![version; VERSION_BYTES],
            tscal_dataset::Replace::Existing,
        )
        .expect("writable");
    }
}

/// A process replacing a file through `write_atomic` is killed with SIGKILL at spread points:
/// the file in place is always one complete version, never a truncated or mixed one (a plain
/// `std::fs::write` fails this at the first or second kill). 10 kills by default, 200 with
/// TSCAL_FULL_TESTS=1.
#[cfg(unix)]
#[test]
fn a_killed_atomic_write_leaves_a_complete_file() {
    let kills = if tscal_testkit::full() { 200 } else { 10 };
    let dir = tempfile_dir("atomic-kill");
    let path = dir.join("big.bin");
    tscal_dataset::write_atomic(
        &path,
        &vec![7; VERSION_BYTES],
        tscal_dataset::Replace::Never,
    )
    .expect("writable");
    // The writer's test name within this test binary (this file may be a module of it).
    let writer = match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::write_versions_until_killed"),
        None => "write_versions_until_killed".to_owned(),
    };
    for kill in 0..kills {
        let mut child = std::process::Command::new(std::env::current_exe().expect("test binary"))
            .args(["--ignored", "--exact", &writer, "--nocapture"])
            .env(WRITER_VAR, &path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("the test binary runs");
        // 10–60 ms: past the child's start, through several writes.
        let fraction = (f64::from(kill) * 0.618_033_988_749_895).fract();
        std::thread::sleep(std::time::Duration::from_secs_f64(0.01 + 0.05 * fraction));
        assert!(
            child.try_wait().expect("waitable").is_none(),
            "the writer runs"
        );
        child.kill().expect("killable");
        child.wait().expect("waitable");
        let bytes = std::fs::read(&path).expect("the file is still there");
        assert_eq!(bytes.len(), VERSION_BYTES, "kill {kill}: a partial file");
        assert!(
            bytes.iter().all(|&b| b == bytes[0]),
            "kill {kill}: versions mixed"
        );
        // The killed writer's temporary file, if it left one.
        for entry in std::fs::read_dir(&dir).expect("readable") {
            let entry = entry.expect("readable");
            if entry.file_name().to_string_lossy().ends_with(".tmp") {
                std::fs::remove_file(entry.path()).expect("removable");
            }
        }
    }
    std::fs::remove_dir_all(&dir).expect("removable");
}

/// A fresh directory for one test.
fn tempfile_dir(test: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tscal-dataset-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir is writable");
    dir
}
