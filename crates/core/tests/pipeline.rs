//! The attitude pipeline ([G] Eqs. 1–9) on noise-free synthetic measurements, and its refusals.

// Bit-exact comparisons are what some of these tests assert.
#![allow(clippy::float_cmp)]

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use tscal_core::calibration::{ObservationSigmas, SensorCalibration};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::centroid::{CentroidConfig, ImageView};
use tscal_core::inclinometer::{Tilt, tilt_from_up};
use tscal_core::link::StatusCode;
use tscal_core::pipeline::{Measurement, Pipeline, PipelineError, SpotInput};
use tscal_core::so3;
use tscal_core::station::{StationAngles, angles_from_beam};
use tscal_core::table::{TableAngles, r_from_base};

/// Table 1's calibrated sensor, with its printed c_from_i projected onto SO(3).
fn calibration() -> SensorCalibration {
    let printed = Matrix3::new(
        -0.0135, 0.9999, 0.0053, 0.0036, -0.0052, 0.9999, 0.9999, 0.0135, -0.0035,
    );
    SensorCalibration::new(
        7,
        Intrinsics {
            ax: 2269.28,
            ay: 2269.53,
            u0: 628.28,
            v0: 509.80,
            k1: 0.045,
            k2: -0.007,
        },
        so3::project_to_so3(&printed).unwrap(),
        ObservationSigmas {
            beam: 0.164 / 2269.0,
            up: 0.0025f64.to_radians(),
        },
        15f64.to_radians(),
    )
    .unwrap()
}

/// The perfect measurements of a sensor at attitude `t_from_c` seeing a beam whose
/// direction in the camera frame is `beam_in_c`.
fn measure(
    cal: &SensorCalibration,
    t_from_c: &Matrix3<f64>,
    beam_in_c: &Vector3<f64>,
) -> (Pixel, Tilt, StationAngles) {
    let pixel = cal.intrinsics().project(beam_in_c).unwrap();
    let station = angles_from_beam(&(t_from_c * beam_in_c)).unwrap();
    let up_in_c = t_from_c.transpose() * Vector3::new(0.0, 0.0, 1.0);
    let tilt = tilt_from_up(&(cal.c_from_i().transpose() * up_in_c)).unwrap();
    (pixel, tilt, station)
}

/// The nominal mounting of DESIGN §2: z_c along the table's roll axis x_r.
fn c_from_r() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// A sensor on the table at (α, β, γ), station looking along the base's x axis: the
    /// pipeline returns the attitude exactly, and the yaw/pitch/roll of c_from_t.
    #[test]
    fn recovers_the_attitude_from_perfect_measurements(
        alpha in -0.25..0.25f64, beta in -0.2..0.2f64, gamma in -0.2..0.2f64,
        u in 300.0..1000.0f64, v in 200.0..800.0f64,
    ) {
        let cal = calibration();
        let pipeline = Pipeline::new(&cal, CentroidConfig::DEFAULT).unwrap();
        let t_from_c = (c_from_r() * r_from_base(&TableAngles { alpha, beta, gamma })).transpose();
        let beam_in_c = cal.intrinsics().unproject(Pixel { u, v }).unwrap();
        let (pixel, tilt, station) = measure(&cal, &t_from_c, &beam_in_c);
        let result = pipeline.attitude(&Measurement { spot: SpotInput::Centroid(pixel), tilt, station }).unwrap();
        prop_assert!(so3::angle_between(&result.t_from_c, &t_from_c) < 1e-12);
        prop_assert!(result.quality.wahba_loss < 1e-20);
        let ypr = result.yaw_pitch_roll;
        let back = r_from_base(&ypr);
        prop_assert!((back - t_from_c.transpose()).norm() < 1e-12);
        prop_assert!((result.quality.beam_to_up_rad - beam_in_c.dot(&result.quality.up_in_c).acos()).abs() < 1e-12);
    }
}

#[test]
fn refusals_carry_the_links_status_codes() {
    let cal = calibration();
    let pipeline = Pipeline::new(&cal, CentroidConfig::DEFAULT).unwrap();
    let t_from_c = c_from_r().transpose();
    let beam_in_c = Vector3::new(0.01, 0.02, 1.0).normalize();
    let (pixel, tilt, station) = measure(&cal, &t_from_c, &beam_in_c);
    let ok = Measurement {
        spot: SpotInput::Centroid(pixel),
        tilt,
        station,
    };
    assert!(pipeline.attitude(&ok).is_ok());

    let over = Measurement {
        tilt: Tilt { eta: 0.3, mu: 0.0 },
        ..ok
    };
    let err = pipeline.attitude(&over).unwrap_err();
    assert!(matches!(err, PipelineError::Inclinometer(_)));
    assert_eq!(err.status_code(), StatusCode::InclinometerOutOfRange);

    let bad_station = Measurement {
        station: StationAngles {
            hz: 0.0,
            v: f64::NAN,
        },
        ..ok
    };
    assert_eq!(
        pipeline.attitude(&bad_station).unwrap_err(),
        PipelineError::InvalidStationAngles
    );
    assert_eq!(
        PipelineError::InvalidStationAngles.status_code(),
        StatusCode::StationInvalid
    );

    // A vertical beam in the station frame is parallel to the up vector there.
    let vertical = Measurement {
        station: StationAngles { hz: 0.0, v: 0.0 },
        ..ok
    };
    let err = pipeline.attitude(&vertical).unwrap_err();
    assert_eq!(err.status_code(), StatusCode::WahbaParallel);

    let far = Measurement {
        spot: SpotInput::Centroid(Pixel { u: 1e7, v: 0.0 }),
        ..ok
    };
    assert_eq!(
        pipeline.attitude(&far).unwrap_err().status_code(),
        StatusCode::UnprojectOutsideRadius
    );

    let dark = [10u8; 64 * 64];
    let view = ImageView::new(&dark, 64, 64, 64).unwrap();
    let no_spot = Measurement {
        spot: SpotInput::Image8 {
            view,
            origin_px: (600, 480),
        },
        ..ok
    };
    assert_eq!(
        pipeline.attitude(&no_spot).unwrap_err().status_code(),
        StatusCode::CentroidNoSpot
    );
}

#[test]
fn a_window_reports_its_spot_in_full_frame_pixels() {
    let cal = calibration();
    let pipeline = Pipeline::new(&cal, CentroidConfig::DEFAULT).unwrap();
    // A symmetric 5 × 5 blob centred on the window's sample (20, 30).
    let mut window = [12u8; 64 * 64];
    for dr in -2i32..=2 {
        for dc in -2i32..=2 {
            let weight = 200 - 30 * (dr.abs() + dc.abs());
            window[((30 + dr) * 64 + 20 + dc) as usize] = weight as u8;
        }
    }
    let view = ImageView::new(&window, 64, 64, 64).unwrap();
    let (pixel, quality) = pipeline
        .spot(&SpotInput::Image8 {
            view,
            origin_px: (600, 480),
        })
        .unwrap();
    assert!(
        (pixel.u - 620.0).abs() < 1e-9 && (pixel.v - 510.0).abs() < 1e-9,
        "{pixel:?}"
    );
    assert!(quality.is_some());
}
