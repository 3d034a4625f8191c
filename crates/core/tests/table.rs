//! Properties of the table rotation ([G] Eq. 10), Eq. 16 and the Euler inverse; the station and
//! inclinometer models and SO(3) helpers.

// Bit-exact comparisons are what some of these tests assert.
#![allow(clippy::float_cmp)]

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use tscal_core::inclinometer::{Inclinometer, InclinometerError, Tilt, TiltAxis, tilt_from_up};
use tscal_core::so3;
use tscal_core::station::{StationAngles, angles_from_beam, beam_in_t};
use tscal_core::table::{TableAngles, r_from_base, rx, ry, rz, up_in_r};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn euler_round_trip_away_from_gimbal_lock(
        alpha in -PI..PI, beta in -(FRAC_PI_2 - 1e-3)..(FRAC_PI_2 - 1e-3), gamma in -PI..PI,
    ) {
        let angles = TableAngles { alpha, beta, gamma };
        let m = r_from_base(&angles);
        prop_assert!((m.determinant() - 1.0).abs() < 1e-14);
        prop_assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-14);
        let back = TableAngles::from_r_from_base(&m);
        prop_assert!((back.alpha - alpha).abs() < 1e-11, "alpha {} vs {}", back.alpha, alpha);
        prop_assert!((back.beta - beta).abs() < 1e-11);
        prop_assert!((back.gamma - gamma).abs() < 1e-11);
    }

    #[test]
    fn gimbal_lock_still_reproduces_the_matrix(alpha in -PI..PI, gamma in -PI..PI, sign in prop::bool::ANY) {
        let beta = if sign { FRAC_PI_2 } else { -FRAC_PI_2 };
        let m = r_from_base(&TableAngles { alpha, beta, gamma });
        let back = TableAngles::from_r_from_base(&m);
        prop_assert_eq!(back.gamma, 0.0);
        prop_assert!((r_from_base(&back) - m).norm() < 1e-12);
    }

    #[test]
    fn up_in_r_is_eq16(alpha in -PI..PI, beta in -1.5..1.5f64, gamma in -PI..PI) {
        let m = r_from_base(&TableAngles { alpha, beta, gamma });
        let up = m * Vector3::new(0.0, 0.0, 1.0);
        prop_assert!((up - up_in_r(beta, gamma)).norm() < 1e-15);
    }

    #[test]
    fn station_angles_round_trip(hz in 0.0..(2.0 * PI), v in 1e-6..(PI - 1e-6), scale in 1e-3..1e3f64) {
        let beam = beam_in_t(StationAngles { hz, v });
        prop_assert!((beam.norm() - 1.0).abs() < 1e-15);
        let back = angles_from_beam(&(beam * scale)).unwrap();
        let dhz = (back.hz - hz + PI).rem_euclid(2.0 * PI) - PI;
        prop_assert!(dhz.abs() < 1e-9 && (back.v - v).abs() < 1e-12);
        prop_assert!((0.0..2.0 * PI).contains(&back.hz));
    }

    #[test]
    fn inclinometer_round_trip(eta in -0.26..0.26f64, mu in -0.26..0.26f64) {
        let up = Inclinometer::PAPER.up_in_i(Tilt { eta, mu }).unwrap();
        prop_assert!((up.norm() - 1.0).abs() < 1e-15);
        let back = tilt_from_up(&up).unwrap();
        prop_assert!((back.eta - eta).abs() < 1e-14 && (back.mu - mu).abs() < 1e-14);
    }

    #[test]
    fn so3_exp_log_round_trip(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64, angle in 0.0..3.1f64) {
        let Some(axis) = Vector3::new(x, y, z).try_normalize(1e-3) else { return Ok(()); };
        let w = axis * angle;
        let m = so3::exp(&w);
        prop_assert!((so3::log(&m) - w).norm() < 1e-10);
        prop_assert!((so3::angle_between(&Matrix3::identity(), &m) - angle).abs() < 1e-12);
        let noisy = m + Matrix3::from_fn(|i, j| 1e-3 * ((i * 3 + j) as f64).sin());
        let projected = so3::project_to_so3(&noisy).unwrap();
        prop_assert!((projected.determinant() - 1.0).abs() < 1e-12);
        prop_assert!(so3::angle_between(&projected, &m) < 3e-3);
    }
}

/// Regression: the product of two rotations that agree to rounding has (tr − 1)/2 slightly
/// above 1, where an acos-based log returned NaN (found by the calibration developer).
#[test]
fn log_of_a_near_identity_product_is_finite_and_tiny() {
    for k in 0..200 {
        let w = Vector3::new((k as f64 * 0.37).sin(), (k as f64 * 1.3).cos(), 0.5)
            * (0.1 + k as f64 * 0.015);
        let r = so3::exp(&w);
        let delta = so3::log(&(r.transpose() * r));
        assert!(
            delta.iter().all(|c| c.is_finite()) && delta.norm() < 1e-14,
            "{delta:?}"
        );
    }
    let near_pi = Vector3::new(0.3, -0.5, 0.8).normalize() * (PI - 1e-7);
    assert!((so3::log(&so3::exp(&near_pi)) - near_pi).norm() < 1e-8);
    let pi = Vector3::new(0.0, 0.6, 0.8) * PI;
    let back = so3::log(&so3::exp(&pi));
    assert!(
        (back - pi).norm() < 1e-8 || (back + pi).norm() < 1e-8,
        "{back:?}"
    );
}

#[test]
fn elementary_rotations_are_eq10() {
    let a = 0.3f64;
    let (s, c) = (a.sin(), a.cos());
    assert!((rz(a) - Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)).norm() < 1e-16);
    assert!((ry(a) - Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)).norm() < 1e-16);
    assert!((rx(a) - Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)).norm() < 1e-16);
    let m = r_from_base(&TableAngles {
        alpha: 0.1,
        beta: 0.2,
        gamma: 0.3,
    });
    assert!((m - rx(0.3) * ry(0.2) * rz(0.1)).norm() < 1e-16);
}

#[test]
fn station_beam_follows_the_surveyor_frame() {
    // Hz = 90° is +y (clockwise from x seen from above in the left-handed frame); V = 90° is level.
    let beam = beam_in_t(StationAngles {
        hz: FRAC_PI_2,
        v: FRAC_PI_2,
    });
    assert!((beam - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
    let up = beam_in_t(StationAngles { hz: 1.0, v: 0.0 });
    assert!((up - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
    assert!(angles_from_beam(&Vector3::zeros()).is_err());
    assert_eq!(
        StationAngles { hz: 0.0, v: 0.25 }.elevation(),
        FRAC_PI_2 - 0.25
    );
}

#[test]
fn inclinometer_refuses_out_of_range_and_impossible_readings() {
    let incl = Inclinometer::PAPER;
    let over = 15.01f64.to_radians();
    assert!(matches!(
        incl.up_in_i(Tilt { eta: over, mu: 0.0 }),
        Err(InclinometerError::OutOfRange {
            axis: TiltAxis::X,
            ..
        })
    ));
    assert!(matches!(
        incl.up_in_i(Tilt {
            eta: 0.0,
            mu: -over
        }),
        Err(InclinometerError::OutOfRange {
            axis: TiltAxis::Y,
            ..
        })
    ));
    assert!(matches!(
        incl.up_in_i(Tilt {
            eta: f64::NAN,
            mu: 0.0
        }),
        Err(InclinometerError::NotFinite { .. })
    ));
    let wide = Inclinometer { range_rad: PI };
    assert_eq!(
        wide.up_in_i(Tilt { eta: 1.2, mu: 1.2 }),
        Err(InclinometerError::Inconsistent)
    );
    assert_eq!(
        tilt_from_up(&Vector3::new(0.0, 0.0, -1.0)),
        Err(InclinometerError::UpsideDown)
    );
    let level = incl.up_in_i(Tilt { eta: 0.0, mu: 0.0 }).unwrap();
    assert_eq!(level, Vector3::new(0.0, 0.0, 1.0));
}
