//! The bench behind the virtual instruments (`BenchPhysics`): one reading per call at the
//! table's current pose, the same physics as the dataset's records. Unix-only, as the virtual
//! instruments are.
#![cfg(unix)]

use tscal_core::table::TableAngles;
use tscal_sim::instruments::physics::BenchPhysics;
use tscal_sim::simulate::build_scene;
use tscal_sim::{Bench, SimConfig};

#[test]
fn the_instruments_see_the_scene_at_the_commanded_pose() {
    let config = SimConfig::default().noise_free();
    let scene = build_scene(&config, 3).expect("scene");
    let mut bench = Bench::new(scene.clone(), &config, 3);
    let pose = TableAngles {
        alpha: 0.1,
        beta: -0.05,
        gamma: 0.02,
    };
    let read = BenchPhysics::move_table(&mut bench, &pose);
    assert_eq!(read, pose);
    let truth = scene.observe(&pose).expect("observes");
    let station = bench.station_reading().expect("locked");
    assert!((station.angles.hz - truth.station.hz).abs() < 1e-15);
    assert!((station.slope_distance_m - truth.slope_distance_m).abs() < 1e-15);
    assert_eq!(bench.spot(), truth.spot);
    assert_eq!(Some(bench.tilt()), truth.tilt);
}

#[test]
fn each_call_is_a_new_noisy_reading() {
    let config = SimConfig::default();
    let scene = build_scene(&config, 4).expect("scene");
    let mut bench = Bench::new(scene, &config, 4);
    let pose = TableAngles {
        alpha: 0.0,
        beta: 0.0,
        gamma: 0.0,
    };
    BenchPhysics::move_table(&mut bench, &pose);
    let (first, second) = (bench.spot().expect("spot"), bench.spot().expect("spot"));
    assert!((first.u - second.u).abs() > 0.0);
    // Both within a few σ (0.164 px) of each other.
    assert!((first.u - second.u).abs() < 1.5 && (first.v - second.v).abs() < 1.5);
    let (a, b) = (bench.tilt(), bench.tilt());
    assert!((a.eta - b.eta).abs() > 0.0 && (a.eta - b.eta).abs() < 10.0 * 0.0025_f64.to_radians());
}
