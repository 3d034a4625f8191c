//! The bench behind the virtual instruments (`VirtualBench`): one reading per call at the
//! table's current pose, the same physics as the dataset's records, and each position's noise
//! a function of the seed and the position's index only.

use tscal_core::table::TableAngles;
use tscal_sim::SimConfig;
use tscal_sim::instruments::VirtualBench;
use tscal_sim::instruments::physics::BenchPhysics;
use tscal_sim::simulate::build_scene;

#[test]
fn the_instruments_see_the_scene_at_the_commanded_pose() {
    let config = SimConfig::default().noise_free();
    let scene = build_scene(&config, 3).expect("scene");
    let mut bench = VirtualBench::new(scene.clone(), &config, 3, 0);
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
    let mut bench = VirtualBench::new(scene, &config, 4, 0);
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

/// The readings at every position of a run, `first` being the run's first position index.
fn readings(first: u64, poses: &[TableAngles]) -> Vec<(TableAngles, [f64; 6])> {
    let config = SimConfig::default();
    let mut bench = VirtualBench::new(build_scene(&config, 5).expect("scene"), &config, 5, first);
    poses
        .iter()
        .map(|pose| {
            // A table whose axes arrive one after another settles more than once.
            bench.move_table(&TableAngles { beta: 0.0, ..*pose });
            let read = bench.move_table(pose);
            let station = bench.station_reading().expect("locked");
            let spot = bench.spot().expect("spot");
            let tilt = bench.tilt();
            let readings = [
                station.angles.hz,
                station.slope_distance_m,
                spot.u,
                spot.v,
                tilt.eta,
                bench.tilt().mu,
            ];
            (read, readings)
        })
        .collect()
}

#[test]
fn a_run_resumed_at_a_position_reads_what_the_whole_run_read_there() {
    let poses: Vec<TableAngles> = (0..6)
        .map(|i| TableAngles {
            alpha: 0.01 * f64::from(i),
            beta: -0.02 * f64::from(i % 3),
            gamma: 0.0,
        })
        .collect();
    let whole = readings(0, &poses);
    let resumed = readings(4, &poses[4..]);
    assert_eq!(whole[4..], resumed[..]);
    // Different positions (even at the same pose) draw different noise.
    let again = readings(1, &poses[..1]);
    for (a, b) in whole[0].1.iter().zip(&again[0].1) {
        assert!((a - b).abs() > 0.0, "{a} at positions 0 and 1");
    }
}
