//! The bench's geometry: the lever arm moves the beam exactly as a hand calculation says, and
//! without a lever arm the station's readings do not move at all.

use tscal_core::table::TableAngles;
use tscal_sim::simulate::build_scene;
use tscal_sim::{SimConfig, simulate};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

#[test]
fn without_a_lever_arm_the_station_readings_are_constant() {
    let mut config = SimConfig::default().noise_free();
    config.sensor.lever_arm_in_r_m = [0.0; 3];
    let dataset = simulate(&config, 11).expect("simulates").dataset;
    let reference = dataset.default_pose.station;
    let positions = dataset
        .runs
        .imaging
        .iter()
        .chain(&dataset.runs.inclinometer)
        .chain(&dataset.runs.verification);
    for p in positions {
        assert!(
            (p.station.hz_deg - reference.hz_deg).abs() < 1e-12,
            "id {}",
            p.id
        );
        assert!(
            (p.station.v_deg - reference.v_deg).abs() < 1e-12,
            "id {}",
            p.id
        );
        assert!((p.station.slope_distance_m - reference.slope_distance_m).abs() < 1e-12);
    }
    assert!((reference.slope_distance_m - config.station.distance_m).abs() < 1e-12);
}

/// A horizontal rotation α moves the prism at lever arm (lx, ly, lz) to
/// (lx cos α − ly sin α, lx sin α + ly cos α, lz) in the base (Eq. 10's Rz(α)ᵀ); seen from the
/// station at distance D along yaw φ, the beam's yaw changes by
/// δφ = atan2(D sin φ + Δy, D cos φ + Δx) − φ with Δ the prism's displacement, and stays level.
#[test]
fn a_horizontal_rotation_changes_hz_as_the_hand_calculation_says() {
    let config = SimConfig::default().noise_free();
    let scene = build_scene(&config, 12).expect("scene");
    let [lx, ly, _] = config.sensor.lever_arm_in_r_m;
    let (phi, d) = (deg(config.sensor.beam_yaw_deg), config.station.distance_m);
    let hz0 = deg(config.station.hz_at_default_deg);
    for alpha_deg in [-15.0, -7.0, 3.0, 15.0] {
        let (s, c) = (deg(alpha_deg).sin(), deg(alpha_deg).cos());
        let (dx, dy) = (lx * c - ly * s - lx, lx * s + ly * c - ly);
        let expected_dphi = (d * phi.sin() + dy).atan2(d * phi.cos() + dx) - phi;
        let seen = scene
            .observe(&TableAngles {
                alpha: deg(alpha_deg),
                beta: 0.0,
                gamma: 0.0,
            })
            .expect("observes");
        assert!(
            (seen.station.hz - hz0 - expected_dphi).abs() < 1e-13,
            "α {alpha_deg}"
        );
        assert!((seen.station.elevation()).abs() < 1e-13);
    }
}

/// A vertical rotation β moves the prism to (lx cos β + lz sin β, ly, −lx sin β + lz cos β)
/// (Eq. 10's Ry(β)ᵀ); the elevation becomes atan2(Δz, horizontal distance) and the yaw changes
/// by the horizontal displacement along x only.
#[test]
fn a_vertical_rotation_changes_v_as_the_hand_calculation_says() {
    let config = SimConfig::default().noise_free();
    let scene = build_scene(&config, 13).expect("scene");
    let [lx, _, lz] = config.sensor.lever_arm_in_r_m;
    let (phi, d) = (deg(config.sensor.beam_yaw_deg), config.station.distance_m);
    let hz0 = deg(config.station.hz_at_default_deg);
    for beta_deg in [-12.0, -5.0, 4.0, 12.0] {
        let (s, c) = (deg(beta_deg).sin(), deg(beta_deg).cos());
        let (dx, dz) = (lx * c + lz * s - lx, -lx * s + lz * c - lz);
        let (hx, hy) = (d * phi.cos() + dx, d * phi.sin());
        let expected_dphi = hy.atan2(hx) - phi;
        let expected_elevation = dz.atan2(hx.hypot(hy));
        let seen = scene
            .observe(&TableAngles {
                alpha: 0.0,
                beta: deg(beta_deg),
                gamma: 0.0,
            })
            .expect("observes");
        assert!(
            (seen.station.hz - hz0 - expected_dphi).abs() < 1e-13,
            "β {beta_deg}"
        );
        assert!(
            (seen.station.elevation() - expected_elevation).abs() < 1e-13,
            "β {beta_deg}"
        );
        // The correction is far above the station's 1″ noise: it matters.
        assert!(
            expected_elevation.abs() > 20.0 * deg(1.0 / 3600.0),
            "β {beta_deg}"
        );
    }
}

#[test]
fn the_default_runs_see_every_spot_and_every_tilt() {
    for seed in 0..5 {
        let dataset = simulate(&SimConfig::default(), seed)
            .expect("simulates")
            .dataset;
        for p in dataset
            .runs
            .imaging
            .iter()
            .chain(&dataset.runs.verification)
        {
            assert!(p.spot.centroid().is_some(), "seed {seed} id {}", p.id);
        }
        for p in dataset
            .runs
            .inclinometer
            .iter()
            .chain(&dataset.runs.verification)
        {
            assert!(!p.inclinometer.out_of_range, "seed {seed} id {}", p.id);
        }
    }
}

#[test]
fn beyond_its_range_the_inclinometer_saturates_and_flags() {
    let mut config = SimConfig::default();
    config.runs.inclinometer_gamma = tscal_sim::Grid::new(-20.0, 20.0, 10.0);
    let sim = simulate(&config, 14).expect("simulates");
    let mut flagged = 0;
    for (p, t) in sim
        .dataset
        .runs
        .inclinometer
        .iter()
        .zip(&sim.truth.runs.inclinometer)
    {
        let tilt = t.tilt.expect("upright");
        let beyond = tilt.eta_deg.abs() > 15.01 || tilt.mu_deg.abs() > 15.01;
        if beyond {
            assert!(p.inclinometer.out_of_range, "id {}", p.id);
            let saturated = |x: f64| (x.abs() - 15.0).abs() < f64::EPSILON;
            assert!(saturated(p.inclinometer.mu_deg) || saturated(p.inclinometer.eta_deg));
            flagged += 1;
        }
    }
    assert_eq!(flagged, 10, "γ = ±20° at five β");
}

#[test]
fn a_beam_outside_the_field_of_view_gives_no_spot() {
    let mut config = SimConfig::default();
    config.runs.imaging_alpha = tscal_sim::Grid::new(-30.0, 30.0, 30.0);
    config.runs.imaging_beta = tscal_sim::Grid::single(0.0);
    let sim = simulate(&config, 15).expect("simulates");
    let seen: Vec<bool> = sim
        .dataset
        .runs
        .imaging
        .iter()
        .map(|p| p.spot.centroid().is_some())
        .collect();
    assert_eq!(seen, [false, true, false]);
    assert!(sim.truth.runs.imaging[0].spot.is_none());
}

#[test]
fn the_true_c_from_i_is_table_1_projected_onto_so3() {
    let truth = simulate(&SimConfig::default(), 16)
        .expect("simulates")
        .truth;
    let c_from_i = truth.c_from_i.to_matrix();
    let printed = SimConfig::default().sensor.c_from_i_unprojected.to_matrix();
    assert!((c_from_i.transpose() * c_from_i - nalgebra::Matrix3::identity()).amax() < 1e-14);
    assert!((c_from_i.determinant() - 1.0).abs() < 1e-14);
    assert!((c_from_i - printed).amax() < 1e-4);
    let product = truth.c_from_r.to_matrix() * truth.i_from_r.to_matrix().transpose();
    assert!((product - c_from_i).amax() < 1e-15);
}

#[test]
fn a_mirrored_readout_reports_the_column_mirrored() {
    let plain = simulate(&SimConfig::default().noise_free(), 17).expect("simulates");
    let mut config = SimConfig::default().noise_free();
    config.sensor.mirrored_readout = true;
    let mirrored = simulate(&config, 17).expect("simulates");
    assert!(mirrored.truth.mirrored_readout);
    for (a, b) in plain
        .dataset
        .runs
        .imaging
        .iter()
        .zip(&mirrored.dataset.runs.imaging)
    {
        let (a, b) = (
            a.spot.centroid().expect("spot"),
            b.spot.centroid().expect("spot"),
        );
        assert!((a.u - (1279.0 - b.u)).abs() < 1e-9 && (a.v - b.v).abs() < 1e-12);
    }
}
