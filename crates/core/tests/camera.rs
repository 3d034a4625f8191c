//! Properties of the camera model and its inversion ([G] Eqs. 1–3).

// Bit-exact comparisons are what some of these tests assert.
#![allow(clippy::float_cmp)]

use nalgebra::Vector3;
use proptest::prelude::*;
use tscal_core::camera::{Intrinsics, Pixel, ProjectError, UnprojectError, Unprojector};

#[path = "support/intrinsics.rs"]
mod support;
use support::intrinsics;

/// A pixel anywhere on the 1280 × 1024 image (corners included).
fn pixel() -> impl Strategy<Value = Pixel> {
    (-0.5..1279.5f64, -0.5..1023.5f64).prop_map(|(u, v)| Pixel { u, v })
}

fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    libm::atan2(a.cross(b).norm(), a.dot(b))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn project_of_unproject_is_identity(cam in intrinsics(), p in pixel()) {
        match cam.unproject(p) {
            Ok(beam) => {
                prop_assert!((beam.norm() - 1.0).abs() < 1e-15);
                prop_assert!(beam.z > 0.0);
                let back = cam.project(&beam).unwrap();
                prop_assert!((back.u - p.u).abs() < 1e-9, "u {} vs {}", back.u, p.u);
                prop_assert!((back.v - p.v).abs() < 1e-9, "v {} vs {}", back.v, p.v);
            }
            Err(UnprojectError::OutsideInvertibleRadius { distorted_radius, max_distorted_radius }) => {
                prop_assert!(distorted_radius >= max_distorted_radius);
                // Beyond the fold the radial map is not monotonic: its slope at r_max is zero.
                let r = cam.invertible_radius();
                let slope = 1.0 + 3.0 * cam.k1 * r * r + 5.0 * cam.k2 * r.powi(4);
                prop_assert!(slope.abs() < 1e-9, "slope at r_max {slope}");
            }
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    #[test]
    fn unproject_of_project_is_identity(cam in intrinsics(), p in pixel()) {
        // Beams from the image, restricted to where the model is invertible.
        let x = (p.u - cam.u0) / cam.ax;
        let y = (p.v - cam.v0) / cam.ay;
        prop_assume!(libm::hypot(x, y) < cam.invertible_radius() * (1.0 - 1e-6));
        let beam = Vector3::new(x, y, 1.0).normalize();
        let pixel = cam.project(&beam).unwrap();
        let back = cam.unproject(pixel).unwrap();
        prop_assert!(angle_between(&beam, &back) < 1e-12, "error {}", angle_between(&beam, &back));
    }

    #[test]
    fn jacobians_match_central_differences(cam in intrinsics(), p in pixel(), scale in 0.2..5.0f64) {
        let beam = Vector3::new((p.u - cam.u0) / cam.ax, (p.v - cam.v0) / cam.ay, 1.0) * scale;
        let proj = cam.project_with_jacobian(&beam).unwrap();
        prop_assert_eq!(proj.pixel, cam.project(&beam).unwrap());
        let params = cam.to_array();
        for k in 0..6 {
            // u, v are linear in every intrinsic: the step only has to beat rounding.
            let h = 1e-4 * params[k].abs().max(1.0);
            let (mut plus, mut minus) = (params, params);
            plus[k] += h;
            minus[k] -= h;
            let fp = Intrinsics::from_array(plus).project(&beam).unwrap();
            let fm = Intrinsics::from_array(minus).project(&beam).unwrap();
            let du = (fp.u - fm.u) / (2.0 * h);
            let dv = (fp.v - fm.v) / (2.0 * h);
            let tol = 1e-6 * (1.0 + proj.d_pixel_d_intrinsics[(0, k)].abs());
            prop_assert!((du - proj.d_pixel_d_intrinsics[(0, k)]).abs() < tol, "du/dp{k}");
            let tol = 1e-6 * (1.0 + proj.d_pixel_d_intrinsics[(1, k)].abs());
            prop_assert!((dv - proj.d_pixel_d_intrinsics[(1, k)]).abs() < tol, "dv/dp{k}");
        }
        for k in 0..3 {
            let h = 1e-7 * scale;
            let (mut plus, mut minus) = (beam, beam);
            plus[k] += h;
            minus[k] -= h;
            let fp = cam.project(&plus).unwrap();
            let fm = cam.project(&minus).unwrap();
            let du = (fp.u - fm.u) / (2.0 * h);
            let dv = (fp.v - fm.v) / (2.0 * h);
            let tol = 1e-5 * (1.0 + proj.d_pixel_d_beam[(0, k)].abs());
            prop_assert!((du - proj.d_pixel_d_beam[(0, k)]).abs() < tol, "du/db{k}: {du} vs {}", proj.d_pixel_d_beam[(0, k)]);
            let tol = 1e-5 * (1.0 + proj.d_pixel_d_beam[(1, k)].abs());
            prop_assert!((dv - proj.d_pixel_d_beam[(1, k)]).abs() < tol, "dv/db{k}");
        }
    }

    #[test]
    fn projection_depends_only_on_direction(cam in intrinsics(), p in pixel(), scale in 1e-3..1e3f64) {
        let beam = Vector3::new((p.u - cam.u0) / cam.ax, (p.v - cam.v0) / cam.ay, 1.0);
        let a = cam.project(&beam).unwrap();
        let b = cam.project(&(beam * scale)).unwrap();
        prop_assert!((a.u - b.u).abs() < 1e-9 && (a.v - b.v).abs() < 1e-9);
    }
}

#[test]
fn strong_distortion_outside_the_fold_is_an_error() {
    // k1 = -0.5 folds at r² = 1/1.5: the image corner (r ≈ 0.36) is fine, r' = 0.6 is not.
    let cam = Intrinsics {
        ax: 2264.0,
        ay: 2264.0,
        u0: 640.0,
        v0: 512.0,
        k1: -0.5,
        k2: 0.0,
    };
    let r_max = cam.invertible_radius();
    assert!((r_max - (1.0f64 / 1.5).sqrt()).abs() < 1e-15);
    let rd_max = r_max * (1.0 - 0.5 * r_max * r_max);
    let far = Pixel {
        u: 640.0 + 2264.0 * rd_max * 1.0001,
        v: 512.0,
    };
    assert!(matches!(
        cam.unproject(far),
        Err(UnprojectError::OutsideInvertibleRadius { .. })
    ));
    let near = Pixel {
        u: 640.0 + 2264.0 * rd_max * 0.9999,
        v: 512.0,
    };
    let beam = cam.unproject(near).unwrap();
    let back = cam.project(&beam).unwrap();
    assert!((back.u - near.u).abs() < 1e-9);
}

#[test]
fn paper_distortion_is_invertible_everywhere() {
    // Table 1's calibrated k1 = 0.045, k2 = -0.007: monotonic far beyond the image.
    let cam = Intrinsics::PAPER_TABLE1;
    assert!(cam.invertible_radius() > 1.5);
}

#[test]
fn beams_behind_the_camera_and_bad_input_are_errors() {
    let cam = Intrinsics::ideal(0.012, 5.3e-6, 1280, 1024);
    assert_eq!(cam.u0, 640.0);
    assert!((cam.ax - 2264.150943396).abs() < 1e-6);
    assert!(matches!(
        cam.project(&Vector3::new(0.0, 0.0, -1.0)),
        Err(ProjectError::BehindCamera { .. })
    ));
    assert!(matches!(
        cam.project(&Vector3::new(0.1, 0.0, 0.0)),
        Err(ProjectError::BehindCamera { .. })
    ));
    assert_eq!(
        cam.project(&Vector3::new(f64::NAN, 0.0, 1.0)),
        Err(ProjectError::NotFinite)
    );
    assert_eq!(
        cam.unproject(Pixel {
            u: f64::NAN,
            v: 0.0
        }),
        Err(UnprojectError::NotFinite)
    );
    let bad = Intrinsics { ax: 0.0, ..cam };
    assert_eq!(
        bad.unproject(Pixel { u: 1.0, v: 1.0 }),
        Err(UnprojectError::InvalidIntrinsics)
    );
}

#[test]
fn principal_point_is_the_optical_axis() {
    let cam = Intrinsics::PAPER_TABLE1;
    let beam = cam
        .unproject(Pixel {
            u: cam.u0,
            v: cam.v0,
        })
        .unwrap();
    assert_eq!(beam, Vector3::new(0.0, 0.0, 1.0));
}

/// Pixels on and far beyond the image, and a non-finite one.
fn batch() -> impl Strategy<Value = Vec<Pixel>> {
    let far = (-5000.0..6000.0f64, -5000.0..6000.0f64).prop_map(|(u, v)| Pixel { u, v });
    let bad = Just(Pixel {
        u: f64::NAN,
        v: 3.0,
    });
    prop::collection::vec(prop_oneof![8 => pixel(), 2 => far, 1 => bad], 0..70)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn unproject_many_is_unproject_bit_for_bit(cam in intrinsics(), pixels in batch(), spare in 0..3usize) {
        let unprojector = Unprojector::new(&cam).unwrap();
        let mut beams = vec![Err(UnprojectError::NotFinite); pixels.len() + spare];
        prop_assert_eq!(unprojector.unproject_many(&pixels, &mut beams), pixels.len());
        // Compared as bits: `==` would take -0.0 for 0.0.
        let bits = |beam: Result<Vector3<f64>, UnprojectError>| beam.map(|b| b.map(f64::to_bits));
        for (pixel, beam) in pixels.iter().zip(&beams) {
            prop_assert_eq!(bits(*beam), bits(unprojector.unproject(*pixel)));
        }
        // The shorter slice bounds the work.
        let mut short = vec![Err(UnprojectError::NotFinite); pixels.len() / 2];
        prop_assert_eq!(unprojector.unproject_many(&pixels, &mut short), pixels.len() / 2);
    }
}
