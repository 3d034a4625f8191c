//! End to end through the CLI functions: `simulate ntheo` → `ntheo calibrate` → `ntheo measure`,
//! noise-free, so the written system must reproduce the simulation's truth.

use std::fs;

use tscal::cli::ntheo::{NtheoCommand, SimulateNtheoArgs, run, run_simulate};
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
        json: false,
    })
    .unwrap();
    let system_path = dir.join("system.json");
    run(&NtheoCommand::Calibrate {
        aims: dir.join("calibration-aims.json"),
        stations: vec![dir.join("left.json"), dir.join("right.json")],
        bar_mm: None,
        bar_sigma_mm: None,
        angle_sigma_deg: Some(0.005),
        reject_sigma: 4.0,
        reject_aim_sigma: 4.0,
        reject_mm: None,
        min_bars: 1,
        out: Some(system_path.clone()),
        write_problem: None,
        json: true,
    })
    .unwrap();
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
    fs::remove_dir_all(&dir).unwrap();
}
