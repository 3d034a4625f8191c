//! The imaging model of the calibration ([G] Eqs. 11–14): from the table's angles and the
//! station's readings to the spot on the image, with its analytic Jacobian.
//!
//! Per position: `c_v = c_from_r · r_from_base(α, β, γ) · base_v(φ)` ([G] Eq. 13, with the
//! table's read γ ≈ 0), projected by the camera model ([G] Eqs. 1–3). The residual is measured
//! minus modelled distorted pixel ([G] Eq. 14).
//!
//! Parameters on the manifold ℝ × SO(3) × ℝ⁶, tangent order
//! `[φ, ω_x, ω_y, ω_z, ax, ay, u0, v0, k1, k2]` with the rotation updated on the left:
//! `c_from_r ← exp(ω) · c_from_r` (a geodesic step, never 9 free numbers).

use nalgebra::{Matrix3, SMatrix, Vector3};
use tscal_core::camera::{Intrinsics, Pixel, ProjectError};
use tscal_core::so3;
use tscal_core::table::r_from_base;

use super::beam::{BeamCorrection, BeamDeviation};
use super::rotation::rotation_vector;
use super::run::{ImagingObservation, PositionId};

/// Number of tangent parameters of [`ImagingParams`].
pub const TANGENT_DIM: usize = 4 + Intrinsics::PARAM_COUNT;

/// Names of the tangent parameters, in order, with their units.
pub const PARAM_NAMES: [&str; TANGENT_DIM] = [
    "phi [rad]",
    "c_from_r.wx [rad]",
    "c_from_r.wy [rad]",
    "c_from_r.wz [rad]",
    "ax [px]",
    "ay [px]",
    "u0 [px]",
    "v0 [px]",
    "k1",
    "k2",
];

/// The unknowns of the imaging calibration ([G] Eq. 14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagingParams {
    /// Yaw φ of the beam in `base` at the default pose, rad ([G] Eq. 11).
    pub phi: f64,
    /// The camera's mounting on the table's internal frame.
    pub c_from_r: Matrix3<f64>,
    /// The camera's intrinsics ([G] Eqs. 1–3).
    pub intrinsics: Intrinsics,
}

impl ImagingParams {
    /// The parameters moved by a tangent step `delta` (order as [`PARAM_NAMES`]).
    pub fn retract(&self, delta: &[f64; TANGENT_DIM]) -> Self {
        let mut intrinsics = self.intrinsics.to_array();
        for (p, d) in intrinsics.iter_mut().zip(&delta[4..]) {
            *p += d;
        }
        Self {
            phi: self.phi + delta[0],
            c_from_r: so3::exp(&Vector3::new(delta[1], delta[2], delta[3])) * self.c_from_r,
            intrinsics: Intrinsics::from_array(intrinsics),
        }
    }

    /// The tangent vector from `reference` to `self`: the inverse of [`Self::retract`]
    /// (rotation part `log(self · referenceᵀ)`). Used to state parameter errors.
    pub fn difference(&self, reference: &Self) -> [f64; TANGENT_DIM] {
        let omega = rotation_vector(&(self.c_from_r * reference.c_from_r.transpose()));
        let mut out = [0.0; TANGENT_DIM];
        out[0] = self.phi - reference.phi;
        out[1..4].copy_from_slice(omega.as_slice());
        for (o, (a, b)) in out[4..].iter_mut().zip(
            self.intrinsics
                .to_array()
                .iter()
                .zip(reference.intrinsics.to_array()),
        ) {
            *o = a - b;
        }
        out
    }
}

/// One imaging position prepared for the model: the table's rotation, the beam deviation the
/// station read, and the measured spot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImagingPoint {
    /// The position it was measured at (sweep and index), for messages and reports.
    pub id: PositionId,
    /// `r_from_base` at the table's reading ([G] Eq. 10).
    pub r_from_base: Matrix3<f64>,
    /// The beam deviation from the station's reading ([G] Eq. 11).
    pub deviation: BeamDeviation,
    /// The measured spot, px.
    pub spot: Pixel,
    /// The residual's weight in the fit, `√samples`: a spot averaging n readings has σ/√n.
    pub weight: f64,
}

impl ImagingPoint {
    /// Prepares an observation, with the default-pose reading `hz0_rad`.
    pub fn new(obs: &ImagingObservation, hz0_rad: f64, correction: BeamCorrection) -> Self {
        Self {
            id: obs.id,
            r_from_base: r_from_base(&obs.table),
            deviation: BeamDeviation::from_station(obs.station, hz0_rad, correction),
            spot: obs.spot,
            weight: super::run::sigma_divisor(obs.samples),
        }
    }

    /// The beam in the table's internal frame, `r_from_base · base_v(φ)` ([G] Eq. 12).
    pub fn beam_in_r(&self, phi: f64) -> Vector3<f64> {
        self.r_from_base * self.deviation.beam_in_base(phi)
    }

    /// The beam in the camera frame ([G] Eq. 13).
    pub fn beam_in_cam(&self, params: &ImagingParams) -> Vector3<f64> {
        params.c_from_r * self.beam_in_r(params.phi)
    }

    /// The modelled distorted pixel ([G] Eqs. 13, 1–3).
    pub fn model_pixel(&self, params: &ImagingParams) -> Result<Pixel, ProjectError> {
        params.intrinsics.project(&self.beam_in_cam(params))
    }

    /// Residual `measured − modelled` (px, [G] Eq. 14) and its 2 × 10 Jacobian with respect
    /// to the tangent parameters (the negative of the model's).
    pub fn residual_with_jacobian(
        &self,
        params: &ImagingParams,
    ) -> Result<([f64; 2], SMatrix<f64, 2, TANGENT_DIM>), ProjectError> {
        let beam_in_cam = self.beam_in_cam(params);
        let projection = params.intrinsics.project_with_jacobian(&beam_in_cam)?;
        let d_beam_d_phi =
            params.c_from_r * self.r_from_base * self.deviation.d_beam_in_base_d_phi(params.phi);
        // exp(ω) c_v ≈ c_v + ω × c_v = c_v − [c_v]× ω.
        let d_beam_d_omega = -beam_in_cam.cross_matrix();
        let d_pixel_d_phi = projection.d_pixel_d_beam * d_beam_d_phi;
        let d_pixel_d_omega = projection.d_pixel_d_beam * d_beam_d_omega;
        let mut jacobian = SMatrix::<f64, 2, TANGENT_DIM>::zeros();
        jacobian
            .fixed_view_mut::<2, 1>(0, 0)
            .copy_from(&(-d_pixel_d_phi));
        jacobian
            .fixed_view_mut::<2, 3>(0, 1)
            .copy_from(&(-d_pixel_d_omega));
        jacobian
            .fixed_view_mut::<2, 6>(0, 4)
            .copy_from(&(-projection.d_pixel_d_intrinsics));
        let residual = [
            self.spot.u - projection.pixel.u,
            self.spot.v - projection.pixel.v,
        ];
        Ok((residual, jacobian))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::Sweep;
    use proptest::prelude::*;

    fn nominal_params(phi: f64, tilt: [f64; 3], k: (f64, f64)) -> ImagingParams {
        let nominal = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
        ImagingParams {
            phi,
            c_from_r: so3::exp(&Vector3::from(tilt)) * nominal,
            intrinsics: Intrinsics {
                k1: k.0,
                k2: k.1,
                ..Intrinsics::PAPER_TABLE1
            },
        }
    }

    fn point(alpha: f64, beta: f64, delta_hz: f64, elevation: f64) -> ImagingPoint {
        ImagingPoint {
            id: PositionId {
                sweep: Sweep::Imaging,
                index: 0,
            },
            r_from_base: r_from_base(&tscal_core::table::TableAngles {
                alpha,
                beta,
                gamma: 0.0,
            }),
            deviation: BeamDeviation {
                delta_hz,
                elevation,
            },
            spot: Pixel { u: 600.0, v: 500.0 },
            weight: 1.0,
        }
    }

    proptest! {
        /// The analytic Jacobian matches central differences through `retract`, column by
        /// column, over the paper's sweep range.
        #[test]
        fn jacobian_matches_finite_differences(
            phi in -0.05f64..0.05,
            tilt in proptest::array::uniform3(-0.02f64..0.02),
            alpha in -0.27f64..0.27, beta in -0.21f64..0.21,
            delta_hz in -0.003f64..0.003, elevation in -0.003f64..0.003,
            k1 in -0.1f64..0.1, k2 in -0.05f64..0.05,
        ) {
            let params = nominal_params(phi, tilt, (k1, k2));
            let p = point(alpha, beta, delta_hz, elevation);
            let (_, jacobian) = p.residual_with_jacobian(&params).unwrap();
            for col in 0..TANGENT_DIM {
                // Steps scaled to each parameter's size so the difference is well conditioned.
                let h = if (4..8).contains(&col) { 1e-4 } else { 1e-7 };
                let mut step = [0.0; TANGENT_DIM];
                step[col] = h;
                let plus = p.residual_with_jacobian(&params.retract(&step)).unwrap().0;
                step[col] = -h;
                let minus = p.residual_with_jacobian(&params.retract(&step)).unwrap().0;
                for row in 0..2 {
                    let numeric = (plus[row] - minus[row]) / (2.0 * h);
                    let analytic = jacobian[(row, col)];
                    prop_assert!(
                        (numeric - analytic).abs() <= 1e-5 * (1.0 + analytic.abs()),
                        "column {} row {}: numeric {} analytic {}", PARAM_NAMES[col], row, numeric, analytic
                    );
                }
            }
        }

        /// `difference` inverts `retract`.
        #[test]
        fn difference_inverts_retract(delta in proptest::array::uniform10(-0.1f64..0.1)) {
            let params = nominal_params(0.01, [0.0; 3], (0.04, -0.01));
            let moved = params.retract(&delta);
            let back = moved.difference(&params);
            for (a, b) in back.iter().zip(&delta) {
                prop_assert!((a - b).abs() < 1e-12);
            }
        }
    }

    /// At the default pose with the nominal mounting and no deviation, the beam runs along the
    /// camera's z axis: the spot is at the principal point.
    #[test]
    fn default_pose_images_at_the_principal_point() {
        let params = nominal_params(0.0, [0.0; 3], (0.045, -0.007));
        let pixel = point(0.0, 0.0, 0.0, 0.0).model_pixel(&params).unwrap();
        assert!((pixel.u - params.intrinsics.u0).abs() < 1e-9);
        assert!((pixel.v - params.intrinsics.v0).abs() < 1e-9);
    }
}
