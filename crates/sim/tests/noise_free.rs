//! Noise-free data are exactly consistent with the models the calibration fits: DESIGN §4's
//! imaging model with the beam correction, [G] Eq. 16–18 for the inclinometer, and the
//! lever-arm geometry for the station.

use crate::common;

use nalgebra::Vector3;
use tscal_core::inclinometer::tilt_from_up;
use tscal_core::station::beam_in_t;
use tscal_core::table::{r_from_base, rz, up_in_r};
use tscal_dataset::{Position, SensorDataset, SensorTruth};
use tscal_sim::{SimConfig, simulate};

fn noise_free(seed: u64) -> (SensorDataset, SensorTruth) {
    let sim =
        simulate(&SimConfig::default().noise_free(), seed).expect("the default bench simulates");
    (sim.dataset, sim.truth)
}

fn all_positions(dataset: &SensorDataset) -> impl Iterator<Item = &Position> {
    std::iter::once(&dataset.default_pose)
        .chain(&dataset.runs.imaging)
        .chain(&dataset.runs.inclinometer)
        .chain(&dataset.runs.verification)
}

/// DESIGN §4: `c_v = c_from_r · r_from_base(read) · base_v`, with base_v's yaw
/// φ + (Hz − Hz₀) and elevation 90° − V from the station's readings.
#[test]
fn reprojecting_the_truth_gives_the_recorded_centroids() {
    for seed in [1, 2, 3] {
        let (dataset, truth) = noise_free(seed);
        let mut compared = 0;
        for p in all_positions(&dataset) {
            let Some(recorded) = p.spot.centroid() else {
                continue;
            };
            let modelled = common::modelled_spot(p, &dataset, &truth);
            assert!(
                (modelled.u - recorded.u).abs() < 1e-9 && (modelled.v - recorded.v).abs() < 1e-9,
                "seed {seed} id {}: modelled {modelled:?} recorded {recorded:?}",
                p.id
            );
            compared += 1;
        }
        // Every imaging and verification position has its spot on the sensor.
        assert!(compared >= dataset.runs.imaging.len() + dataset.runs.verification.len());
    }
}

/// [G] Eq. 17: `i_g = i_from_r · r_g(β, γ)`, and Eq. 4 inverted.
#[test]
fn the_inclinometer_reads_the_true_tilt() {
    let (dataset, truth) = noise_free(4);
    let i_from_r = truth.i_from_r.to_matrix();
    for p in all_positions(&dataset) {
        let read = p.read.to_radians();
        let tilt = tilt_from_up(&(i_from_r * up_in_r(read.beta, read.gamma))).expect("upright");
        let recorded = p.inclinometer.tilt().expect("in range");
        assert!((tilt.eta - recorded.eta).abs() < 1e-12, "id {}", p.id);
        assert!((tilt.mu - recorded.mu).abs() < 1e-12, "id {}", p.id);
    }
}

/// The station sees the prism at `r_from_baseᵀ · lever_arm` from its own origin, through
/// `t_from_base = Rz(θ₀)`.
#[test]
fn the_station_beam_follows_the_lever_arm() {
    let (dataset, truth) = noise_free(5);
    let lever_arm = truth.lever_arm_in_r();
    let station_in_base = Vector3::from(truth.station_in_base_m);
    let t_from_base = rz(truth.theta0_rad());
    for p in all_positions(&dataset) {
        let line_in_base =
            r_from_base(&p.read.to_radians()).transpose() * lever_arm - station_in_base;
        let expected = t_from_base * line_in_base / line_in_base.norm();
        let recorded = beam_in_t(p.station.angles());
        assert!((expected - recorded).amax() < 1e-12, "id {}", p.id);
        assert!((line_in_base.norm() - p.station.slope_distance_m).abs() < 1e-12);
    }
}

/// The beam is level at the default pose and its yaw in `base` is φ; the default spot lands
/// near the image centre and the mounting is within about 1° of nominal.
#[test]
fn the_default_pose_is_set_up_as_in_the_paper() {
    let (dataset, truth) = noise_free(6);
    let station = dataset.default_pose.station;
    assert!((station.v_deg - 90.0).abs() < 1e-12);
    assert!((station.hz_deg - truth.station_hz_at_default_deg).abs() < 1e-12);
    assert!((truth.beam_yaw_deg - truth.theta0_deg - station.hz_deg).abs() < 1e-9);
    let spot = dataset
        .default_pose
        .spot
        .centroid()
        .expect("default spot on the sensor");
    assert!(
        (spot.u - 640.0).abs() <= 8.0 && (spot.v - 512.0).abs() <= 8.0,
        "{spot:?}"
    );
    assert!(
        truth.c_from_r_misalignment_deg < 1.1,
        "{}",
        truth.c_from_r_misalignment_deg
    );
    assert_eq!(dataset.runs.imaging.len(), 208);
    assert_eq!(dataset.runs.inclinometer.len(), 25);
    assert_eq!(dataset.runs.verification.len(), 27);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

    /// For any lever arm and pose, the camera sees the beam the station reports, rebuilt as
    /// DESIGN §4 does: yaw φ + (Hz − Hz₀), elevation 90° − V, through `r_from_base`.
    #[test]
    fn the_station_reading_rebuilds_the_camera_beam(
        lever in proptest::array::uniform3(-0.1f64..0.1),
        alpha_deg in -20.0f64..20.0,
        beta_deg in -15.0f64..15.0,
        gamma_deg in -15.0f64..15.0,
    ) {
        let mut config = SimConfig::default().noise_free();
        config.sensor.lever_arm_in_r_m = lever;
        let scene = tscal_sim::simulate::build_scene(&config, 0).expect("scene");
        let pose = tscal_core::table::TableAngles {
            alpha: alpha_deg.to_radians(),
            beta: beta_deg.to_radians(),
            gamma: gamma_deg.to_radians(),
        };
        let seen = scene.observe(&pose).expect("observes");
        let yaw = scene.beam_yaw + (seen.station.hz - config.station.hz_at_default_deg.to_radians());
        let elevation = seen.station.elevation();
        let beam_in_base = Vector3::new(
            libm::cos(yaw) * libm::cos(elevation),
            libm::sin(yaw) * libm::cos(elevation),
            libm::sin(elevation),
        );
        let rebuilt = scene.c_from_r * r_from_base(&pose) * beam_in_base;
        proptest::prop_assert!((rebuilt - seen.beam_in_c).amax() < 1e-12);
        let prism = r_from_base(&pose).transpose() * Vector3::from(lever);
        proptest::prop_assert!(((prism - scene.station_in_base).norm() - seen.slope_distance_m).abs() < 1e-12);
    }
}
