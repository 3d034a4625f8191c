//! The pinhole camera with two-term radial distortion (\[G\] Eqs. 1–3) and its exact inversion.

use nalgebra::{SMatrix, Vector3};

mod lanes;
mod unproject;

pub use unproject::Unprojector;

/// The six intrinsic parameters of \[G\] Eq. 1–3.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Intrinsics {
    /// Scale factor along u: focal length over pixel pitch, in px.
    pub ax: f64,
    /// Scale factor along v, in px.
    pub ay: f64,
    /// Principal point u coordinate, in px.
    pub u0: f64,
    /// Principal point v coordinate, in px.
    pub v0: f64,
    /// First radial distortion coefficient (dimensionless).
    pub k1: f64,
    /// Second radial distortion coefficient (dimensionless).
    pub k2: f64,
}

/// A (distorted, as measured) image position in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pixel {
    /// Column coordinate, px.
    pub u: f64,
    /// Row coordinate, px.
    pub v: f64,
}

impl Intrinsics {
    /// Number of intrinsic parameters, the column count of
    /// [`Projection::d_pixel_d_intrinsics`].
    pub const PARAM_COUNT: usize = 6;

    /// The ideal intrinsics of a sensor's design (\[G\] Table 1, "ideal value"): scale factors
    /// focal length over pixel pitch, principal point at the image centre, no distortion.
    ///
    /// The image centre follows \[G\]: half the pixel counts (640, 512 for 1280 × 1024).
    pub fn ideal(focal_length_m: f64, pixel_pitch_m: f64, width_px: u32, height_px: u32) -> Self {
        let scale = focal_length_m / pixel_pitch_m;
        Self {
            ax: scale,
            ay: scale,
            u0: f64::from(width_px) / 2.0,
            v0: f64::from(height_px) / 2.0,
            k1: 0.0,
            k2: 0.0,
        }
    }

    /// The parameters in the order ax, ay, u0, v0, k1, k2.
    pub const fn to_array(&self) -> [f64; 6] {
        [self.ax, self.ay, self.u0, self.v0, self.k1, self.k2]
    }

    /// Builds intrinsics from the order ax, ay, u0, v0, k1, k2.
    pub const fn from_array(p: [f64; 6]) -> Self {
        Self {
            ax: p[0],
            ay: p[1],
            u0: p[2],
            v0: p[3],
            k1: p[4],
            k2: p[5],
        }
    }

    /// Whether every parameter is finite and both scale factors are positive.
    fn is_valid(&self) -> bool {
        self.to_array().iter().all(|p| p.is_finite()) && self.ax > 0.0 && self.ay > 0.0
    }

    /// Projects a beam direction in the camera frame to the distorted pixel (\[G\] Eqs. 1–3).
    ///
    /// `beam_in_c` need not be a unit vector; only its direction matters. Valid for any beam
    /// in front of the camera (z > 0). Outside the invertible radius (see [`Self::unproject`])
    /// the value is still the model's, but [`Self::unproject`] will refuse it.
    pub fn project(&self, beam_in_c: &Vector3<f64>) -> Result<Pixel, ProjectError> {
        let (x, y) = self.normalised(beam_in_c)?;
        let r2 = x * x + y * y;
        let f = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        // Same operation order as `project_with_jacobian`, so both give identical bits.
        let (xd, yd) = (x * f, y * f);
        Ok(Pixel {
            u: self.u0 + self.ax * xd,
            v: self.v0 + self.ay * yd,
        })
    }

    /// Projects like [`Self::project`] and returns the analytic Jacobians of the distorted
    /// pixel with respect to the six intrinsics (columns ax, ay, u0, v0, k1, k2) and to the
    /// (unnormalised) beam vector.
    pub fn project_with_jacobian(
        &self,
        beam_in_c: &Vector3<f64>,
    ) -> Result<Projection, ProjectError> {
        let (x, y) = self.normalised(beam_in_c)?;
        let r2 = x * x + y * y;
        let f = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        let (xd, yd) = (x * f, y * f);
        let pixel = Pixel {
            u: self.u0 + self.ax * xd,
            v: self.v0 + self.ay * yd,
        };
        let d_pixel_d_intrinsics = SMatrix::<f64, 2, 6>::new(
            xd,
            0.0,
            1.0,
            0.0,
            self.ax * x * r2,
            self.ax * x * r2 * r2, //
            0.0,
            yd,
            0.0,
            1.0,
            self.ay * y * r2,
            self.ay * y * r2 * r2,
        );
        // d(x', y')/d(x, y): x' = x f(r²), ∂f/∂x = 2x (k1 + 2 k2 r²).
        let g = 2.0 * (self.k1 + 2.0 * self.k2 * r2);
        let d_distorted_d_ideal =
            SMatrix::<f64, 2, 2>::new(f + x * x * g, x * y * g, x * y * g, f + y * y * g);
        // d(x, y)/d(beam): x = bx / bz, y = by / bz.
        let inv_z = 1.0 / beam_in_c.z;
        let d_ideal_d_beam =
            SMatrix::<f64, 2, 3>::new(inv_z, 0.0, -x * inv_z, 0.0, inv_z, -y * inv_z);
        let scale = SMatrix::<f64, 2, 2>::new(self.ax, 0.0, 0.0, self.ay);
        Ok(Projection {
            pixel,
            d_pixel_d_intrinsics,
            d_pixel_d_beam: scale * d_distorted_d_ideal * d_ideal_d_beam,
        })
    }

    /// The ideal normalised coordinates (x, y) of Eq. 1.
    fn normalised(&self, beam_in_c: &Vector3<f64>) -> Result<(f64, f64), ProjectError> {
        if !beam_in_c.iter().all(|c| c.is_finite()) {
            return Err(ProjectError::NotFinite);
        }
        if beam_in_c.z <= 0.0 {
            return Err(ProjectError::BehindCamera { z: beam_in_c.z });
        }
        Ok((beam_in_c.x / beam_in_c.z, beam_in_c.y / beam_in_c.z))
    }

    /// The largest ideal radius r (in normalised coordinates) up to which the radial map
    /// `r ↦ r (1 + k1 r² + k2 r⁴)` is strictly increasing, i.e. the smallest positive root of
    /// `1 + 3 k1 r² + 5 k2 r⁴`; `f64::INFINITY` when it has none.
    pub fn invertible_radius(&self) -> f64 {
        // Quadratic in s = r²: 5 k2 s² + 3 k1 s + 1 = 0.
        let (a, b) = (5.0 * self.k2, 3.0 * self.k1);
        let smallest_positive_root = if a == 0.0 {
            if b < 0.0 { -1.0 / b } else { f64::INFINITY }
        } else {
            let disc = b * b - 4.0 * a;
            if disc < 0.0 {
                f64::INFINITY
            } else {
                // Numerically stable roots: q = -(b + sign(b) √disc) / 2, s = q / a and 1 / q.
                let q = -0.5 * (b + libm::copysign(libm::sqrt(disc), b));
                let roots = [q / a, 1.0 / q];
                roots
                    .into_iter()
                    .filter(|s| *s > 0.0 && s.is_finite())
                    .fold(f64::INFINITY, f64::min)
            }
        };
        libm::sqrt(smallest_positive_root)
    }

    /// Unprojects a distorted pixel to the unit beam direction in the camera frame (z > 0),
    /// the exact inverse of [`Self::project`] (\[G\] Eqs. 3 → 1).
    ///
    /// A convenience for [`Unprojector::new`] then [`Unprojector::unproject`]; to unproject
    /// many pixels with the same intrinsics, build the [`Unprojector`] once.
    pub fn unproject(&self, pixel: Pixel) -> Result<Vector3<f64>, UnprojectError> {
        Unprojector::new(self)?.unproject(pixel)
    }
}

/// A projected pixel with the analytic Jacobians the host's least squares needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The distorted pixel.
    pub pixel: Pixel,
    /// ∂(u', v') / ∂(ax, ay, u0, v0, k1, k2).
    pub d_pixel_d_intrinsics: SMatrix<f64, 2, 6>,
    /// ∂(u', v') / ∂(beam_in_c), with respect to the unnormalised vector.
    pub d_pixel_d_beam: SMatrix<f64, 2, 3>,
}

/// Why a beam could not be projected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProjectError {
    /// The beam points away from the image plane (z ≤ 0 in the camera frame): no spot.
    #[error("beam is behind the camera (z = {z})")]
    BehindCamera {
        /// The beam's z component in the camera frame.
        z: f64,
    },
    /// A component of the beam is NaN or infinite.
    #[error("beam has a non-finite component")]
    NotFinite,
}

/// Why a pixel could not be unprojected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UnprojectError {
    /// The pixel lies where the radial distortion folds back on itself (the radial map is no
    /// longer increasing), so no unique beam maps to it.
    #[error(
        "pixel is outside the distortion's invertible radius (distorted radius {distorted_radius}, max {max_distorted_radius})"
    )]
    OutsideInvertibleRadius {
        /// The distorted normalised radius of the pixel.
        distorted_radius: f64,
        /// The largest distorted radius the model can invert.
        max_distorted_radius: f64,
    },
    /// The pixel has a NaN or infinite coordinate.
    #[error("pixel has a non-finite coordinate")]
    NotFinite,
    /// A scale factor is not positive or a parameter is not finite.
    #[error("intrinsics are not valid (non-finite, or ax/ay not positive)")]
    InvalidIntrinsics,
}
