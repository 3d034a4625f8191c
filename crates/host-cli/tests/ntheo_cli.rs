//! End to end through the CLI functions: `simulate ntheo` → `ntheo calibrate` → `ntheo measure`
//! → `report ntheo`, noise-free, so the written system must reproduce the simulation's truth.

use std::fs;

use tscal::cli::ntheo::{NtheoCommand, SimulateNtheoArgs, run, run_simulate};
use tscal::cli::report::{ReportNtheoArgs, run_ntheo};
use tscal_dataset::ntheo::TruthFile;
use tscal_ntheo::files::parse_system;

#[test]
fn simulate_calibrate_measure_round_trip() {
    let dir = std::env::temp_dir().join(format!("tscal-ntheo-cli-{}", std::process::id()));
    run_simulate(&SimulateNtheoArgs {
        out_dir: dir.clone(),
        sigma_deg: 0.0,
        bar_sigma_mm: 0.001,
        seed: 1,
        three_stations: false,
        gross_mm: None,
        gross_bar: 0,
        blunder_deg: None,
        blunder_target: 0,
        blunder_station: 0,
        force: false,
        json: false,
    })
    .unwrap();
    let system_path = dir.join("system.json");
    let calibrate = |left: std::path::PathBuf, out: std::path::PathBuf, force: bool| {
        run(&NtheoCommand::Calibrate {
            aims: dir.join("calibration-aims.json"),
            stations: vec![left, dir.join("right.json")],
            bar_mm: None,
            bar_sigma_mm: None,
            angle_sigma_deg: Some(0.005),
            reject_sigma: 4.0,
            reject_aim_sigma: 4.0,
            reject_mm: None,
            min_bars: 1,
            out: Some(out),
            write_problem: None,
            force,
            json: true,
        })
    };
    let left = dir.join("left.json");
    calibrate(left.clone(), system_path.clone(), false).unwrap();
    // An output that is an input (here the first station file, through a hard link) is refused
    // before anything runs, and the input is left as it was.
    let before = fs::read(&left).unwrap();
    let link = dir.join("left-link.json");
    fs::hard_link(&left, &link).unwrap();
    let error = calibrate(left.clone(), link, true).unwrap_err().to_string();
    assert!(error.contains("a hard link to it"), "{error}");
    assert_eq!(fs::read(&left).unwrap(), before);
    run(&NtheoCommand::Measure {
        angles: dir.join("validation-aims.json"),
        system: system_path.clone(),
        json: true,
    })
    .unwrap();
    let system = parse_system(&fs::read_to_string(&system_path).unwrap(), &system_path).unwrap();
    let truth: TruthFile =
        serde_json::from_str(&fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let pose = system.system.stations[1].pose;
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
    // The report of the validation, with the calibration's bars beside it.
    let html = dir.join("report.html");
    run_ntheo(&ReportNtheoArgs {
        angles: dir.join("validation-aims.json"),
        system: system_path,
        calibration_aims: Some(dir.join("calibration-aims.json")),
        plots: None,
        html: Some(html.clone()),
        force: false,
        json: true,
    })
    .unwrap();
    let outline = tscal::report::html::outline(&fs::read_to_string(&html).unwrap());
    for line in [
        "  figure ntheo_volume",
        "  figure ntheo_bar_deviations",
        "  table bar-table: 7 columns, 9 rows",
        "section calibration-bars: Calibration bars",
        "  table calibration-bar-table: 7 columns, 4 rows",
    ] {
        assert!(outline.lines().any(|l| l == line), "{line:?} in\n{outline}");
    }
    fs::remove_dir_all(&dir).unwrap();
}
