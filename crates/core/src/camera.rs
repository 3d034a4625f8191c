//! The pinhole camera with two-term radial distortion (\[G\] Eqs. 1–3) and its exact inversion.

use nalgebra::{SMatrix, Vector3};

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
    /// `beam_in_cam` need not be a unit vector; only its direction matters. Valid for any beam
    /// in front of the camera (z > 0). Outside the invertible radius (see [`Self::unproject`])
    /// the value is still the model's, but [`Self::unproject`] will refuse it.
    pub fn project(&self, beam_in_cam: &Vector3<f64>) -> Result<Pixel, ProjectError> {
        let (x, y) = self.normalised(beam_in_cam)?;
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
        beam_in_cam: &Vector3<f64>,
    ) -> Result<Projection, ProjectError> {
        let (x, y) = self.normalised(beam_in_cam)?;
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
        let inv_z = 1.0 / beam_in_cam.z;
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
    fn normalised(&self, beam_in_cam: &Vector3<f64>) -> Result<(f64, f64), ProjectError> {
        if !beam_in_cam.iter().all(|c| c.is_finite()) {
            return Err(ProjectError::NotFinite);
        }
        if beam_in_cam.z <= 0.0 {
            return Err(ProjectError::BehindCamera { z: beam_in_cam.z });
        }
        Ok((beam_in_cam.x / beam_in_cam.z, beam_in_cam.y / beam_in_cam.z))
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

/// The inverse camera model, with the invertible radius and a starting series worked out once.
///
/// The distortion is inverted on the 1-D radial equation `r' = r (1 + k1 r² + k2 r⁴)` (DESIGN §3)
/// for the ratio `t = r / r'`, a root of `t (1 + k1 s t² + k2 s² t⁴) = 1` with `s = r'²` (so no
/// square root of the pixel's radius is needed):
/// - **fast path**: `t` from the first six terms of the inverse series
///   `t = 1 + b1 s + … + b5 s⁵` (Drap & Lefèvre 2016, "An exact formula for calculating inverse
///   radial lens distortions", Sensors 16(6) 807, Eq. 12 with k3 = k4 = 0), then one Newton
///   step where the series is already within 1e-8 over the image (the paper's distortion) or
///   two (stronger distortion), accepted when the last step's predicted remaining error `|h''| δ² / (2 |h'|)` is
///   below 1e-17 (quadratic convergence: rounding has then been reached) and the root lies on
///   the increasing branch (`r < r_max`). Over the paper's image this holds at every pixel up
///   to |k1| = 0.5, |k2| = 0.2; the work is then the same at every pixel, with no data-dependent
///   branch, so many pixels pipeline (and [`Unprojector::unproject_many`] vectorises).
/// - **fallback** elsewhere: a safeguarded Newton iteration on r, started from one fixed-point
///   step and bracketed in `[0, r_max]`, with r_max the smallest positive root of
///   `1 + 3 k1 r² + 5 k2 r⁴` ([`Intrinsics::invertible_radius`]).
///
/// Where `r'` is at or beyond the image of r_max the model folds back on itself, and
/// [`UnprojectError::OutsideInvertibleRadius`] is returned instead of a wrong beam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unprojector {
    intrinsics: Intrinsics,
    /// 1/ax and 1/ay.
    inv_scale: (f64, f64),
    /// The invertible ideal radius r_max.
    r_max: f64,
    /// r_max's distorted radius: the largest r' that can be inverted.
    rd_max: f64,
    /// `r_max²` and `rd_max²`, for the fast path.
    r_max_squared: f64,
    rd_max_squared: f64,
    /// b1 ..= b5 of the inverse series of `t = r / r'` in `s = r'²`.
    inverse_series: [f64; 5],
    /// Newton steps of the fast path after the series: 1 or 2.
    fast_newton_steps: u8,
}

impl Unprojector {
    /// Prepares the inversion of `intrinsics`; fails if a parameter is not finite or a scale
    /// factor is not positive.
    pub fn new(intrinsics: &Intrinsics) -> Result<Self, UnprojectError> {
        if !intrinsics.is_valid() {
            return Err(UnprojectError::InvalidIntrinsics);
        }
        let r_max = intrinsics.invertible_radius();
        let rd_max = if r_max.is_finite() {
            let s = r_max * r_max;
            r_max * (1.0 + intrinsics.k1 * s + intrinsics.k2 * s * s)
        } else {
            f64::INFINITY
        };
        let (k1, k2) = (intrinsics.k1, intrinsics.k2);
        let (k1_2, k2_2) = (k1 * k1, k2 * k2);
        // Drap & Lefèvre 2016, Eq. 12 with k3 = k4 = 0 (checked in the tests against the
        // series reversion to this order).
        let inverse_series = [
            -k1,
            3.0 * k1_2 - k2,
            -12.0 * k1_2 * k1 + 8.0 * k1 * k2,
            55.0 * k1_2 * k1_2 - 55.0 * k1_2 * k2 + 5.0 * k2_2,
            -273.0 * k1_2 * k1_2 * k1 + 364.0 * k1_2 * k1 * k2 - 78.0 * k1 * k2_2,
        ];
        let mut unprojector = Self {
            intrinsics: *intrinsics,
            inv_scale: (1.0 / intrinsics.ax, 1.0 / intrinsics.ay),
            r_max,
            rd_max,
            r_max_squared: r_max * r_max,
            rd_max_squared: rd_max * rd_max,
            inverse_series,
            fast_newton_steps: 2,
        };
        unprojector.fast_newton_steps = unprojector.newton_steps_needed();
        Ok(unprojector)
    }

    /// The unit beam in the camera frame (z > 0) whose projection is `pixel`.
    pub fn unproject(&self, pixel: Pixel) -> Result<Vector3<f64>, UnprojectError> {
        let (xd, yd) = self.distorted_normalised(pixel);
        match self.fast_ratio(xd * xd + yd * yd, usize::from(self.fast_newton_steps)) {
            (ratio, true) => Ok(beam_of(xd * ratio, yd * ratio)),
            (_, false) => self.unproject_safeguarded(pixel, xd, yd),
        }
    }

    /// Unprojects `pixels[i]` into `beams[i]` for every `i` below the shorter length (the
    /// number returned), each bit for bit as [`Self::unproject`] would. Faster per pixel: the
    /// fast path's fixed sequence of operations runs over blocks of pixels in loops the compiler
    /// vectorises, and only the pixels it does not accept go through the per-pixel fallback.
    pub fn unproject_many(
        &self,
        pixels: &[Pixel],
        beams: &mut [Result<Vector3<f64>, UnprojectError>],
    ) -> usize {
        let count = pixels.len().min(beams.len());
        let (pixels, beams) = (&pixels[..count], &mut beams[..count]);
        // The step count as a constant, so each block's loop is unrolled and vectorised.
        if self.fast_newton_steps == 1 {
            self.unproject_blocks::<1>(pixels, beams);
        } else {
            self.unproject_blocks::<2>(pixels, beams);
        }
        count
    }

    /// [`Self::unproject_many`] on slices of equal length, with the fast path's `STEPS`.
    fn unproject_blocks<const STEPS: usize>(
        &self,
        pixels: &[Pixel],
        beams: &mut [Result<Vector3<f64>, UnprojectError>],
    ) {
        for (pixels, beams) in pixels.chunks(BATCH).zip(beams.chunks_mut(BATCH)) {
            let mut x = [0.0; BATCH];
            let mut y = [0.0; BATCH];
            let mut norm = [1.0; BATCH];
            let mut accepted = [false; BATCH];
            for (i, pixel) in pixels.iter().enumerate() {
                let (xd, yd) = self.distorted_normalised(*pixel);
                let (ratio, ok) = self.fast_ratio(xd * xd + yd * yd, STEPS);
                (x[i], y[i], accepted[i]) = (xd * ratio, yd * ratio, ok);
                norm[i] = x[i] * x[i] + y[i] * y[i] + 1.0;
            }
            // libm's square root is an `sqrtsd` the compiler does not vectorise: its own loop,
            // and the reciprocals in another, which it does.
            for norm in &mut norm {
                *norm = libm::sqrt(*norm);
            }
            for norm in &mut norm {
                *norm = 1.0 / *norm;
            }
            for (i, (pixel, beam)) in pixels.iter().zip(beams).enumerate() {
                let inv_norm = norm[i];
                *beam = if accepted[i] {
                    Ok(Vector3::new(x[i] * inv_norm, y[i] * inv_norm, inv_norm))
                } else {
                    self.unproject(*pixel)
                };
            }
        }
    }

    /// The distorted normalised coordinates (x', y') of a pixel (Eq. 1 inverted).
    #[inline]
    fn distorted_normalised(&self, pixel: Pixel) -> (f64, f64) {
        (
            (pixel.u - self.intrinsics.u0) * self.inv_scale.0,
            (pixel.v - self.intrinsics.v0) * self.inv_scale.1,
        )
    }

    /// The fast path for one pixel of squared distorted radius `s` (see the type's docs): the
    /// ratio `r / r'`, and whether it is accepted (never for a non-finite or out-of-range `s`;
    /// then the fallback decides). The same operations for every `s`, without a branch.
    #[inline(always)]
    fn fast_ratio(&self, s: f64, steps: usize) -> (f64, bool) {
        let (k1, k2) = (self.intrinsics.k1, self.intrinsics.k2);
        let mut t = self.series_ratio(s);
        let mut converged = false;
        for _ in 0..steps {
            // h(t) = t (1 + k1 u + k2 u²) − 1 with u = s t² = r², h'(t) = 1 + 3 k1 u + 5 k2 u².
            let u = s * t * t;
            let residual = t * (1.0 + k1 * u + k2 * u * u) - 1.0;
            let slope = 1.0 + 3.0 * k1 * u + 5.0 * k2 * u * u;
            let step = residual / slope;
            t -= step;
            // Remaining error ≈ |h''| δ² / (2 |h'|), h'' = (6 k1 u + 20 k2 u²) / t: compared
            // without dividing. False for NaN.
            let curvature = (6.0 * k1 * u + 20.0 * k2 * u * u).abs();
            converged = curvature * step * step <= 2.0 * FAST_REMAINING_ERROR * slope.abs() * t;
        }
        // `&`, not `&&`: every test is evaluated, so there is nothing to branch on.
        let on_increasing_branch =
            (s < self.rd_max_squared) & (t > 0.0) & (s * t * t < self.r_max_squared);
        (t, converged & on_increasing_branch)
    }

    /// The inverse series' start `t = 1 + b1 s + … + b5 s⁵`.
    #[inline(always)]
    fn series_ratio(&self, s: f64) -> f64 {
        let [b1, b2, b3, b4, b5] = self.inverse_series;
        // Estrin's scheme: the same polynomial as Horner's in half the dependent steps.
        let s2 = s * s;
        (1.0 + b1 * s) + s2 * ((b2 + b3 * s) + s2 * (b4 + b5 * s))
    }

    /// One Newton step after the series suffices (its start error ε leaves ≈ ε² after it) when
    /// the series alone is within [`ONE_STEP_START_ERROR`] out to the reference radius: 1.2 ×
    /// the principal point's distance from the pixel origin, the image corner for a centred
    /// principal point. Else two. A heuristic only for speed: every pixel is still checked.
    fn newton_steps_needed(&self) -> u8 {
        let x = 1.2 * self.intrinsics.u0 * self.inv_scale.0;
        let y = 1.2 * self.intrinsics.v0 * self.inv_scale.1;
        let s = x * x + y * y;
        let rd = libm::sqrt(s);
        let exact = match self.undistort_radius(rd) {
            Ok(r) if rd > 0.0 => r / rd,
            _ => return 2,
        };
        if (self.series_ratio(s) - exact).abs() <= ONE_STEP_START_ERROR * exact {
            1
        } else {
            2
        }
    }

    /// The fallback: the safeguarded iteration on r (see the type's docs), and every refusal.
    fn unproject_safeguarded(
        &self,
        pixel: Pixel,
        xd: f64,
        yd: f64,
    ) -> Result<Vector3<f64>, UnprojectError> {
        if !(pixel.u.is_finite() && pixel.v.is_finite()) {
            return Err(UnprojectError::NotFinite);
        }
        // sqrt of the sum rather than hypot: no overflow is possible here and hypot is slow.
        let rd = libm::sqrt(xd * xd + yd * yd);
        let r = self.undistort_radius(rd)?;
        // rd == 0 only at the principal point, where the ideal point is the distorted one.
        let ratio = if rd > 0.0 { r / rd } else { 1.0 };
        Ok(beam_of(xd * ratio, yd * ratio))
    }

    /// Solves `rd = r (1 + k1 r² + k2 r⁴)` for r in `[0, r_max)`.
    fn undistort_radius(&self, rd: f64) -> Result<f64, UnprojectError> {
        let (k1, k2) = (self.intrinsics.k1, self.intrinsics.k2);
        if rd >= self.rd_max {
            return Err(UnprojectError::OutsideInvertibleRadius {
                distorted_radius: rd,
                max_distorted_radius: self.rd_max,
            });
        }
        // Bracket [lo, hi] around the root of radial(r) − rd, increasing on [0, r_max].
        let (mut lo, mut hi) = (0.0, self.r_max);
        let s = rd * rd;
        let mut r = rd / (1.0 + k1 * s + k2 * s * s);
        if !(r > lo && r < hi) {
            r = if rd < hi { rd } else { 0.5 * hi };
        }
        for _ in 0..MAX_RADIAL_ITERATIONS {
            let s = r * r;
            let residual = r * (1.0 + k1 * s + k2 * s * s) - rd;
            if residual > 0.0 {
                hi = r;
            } else {
                lo = r;
            }
            let newton = r - residual / (1.0 + 3.0 * k1 * s + 5.0 * k2 * s * s);
            // Fall back to bisection when Newton leaves the bracket (near r_max the slope → 0).
            let is_newton = newton >= lo && newton <= hi;
            let next = if is_newton {
                newton
            } else if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * lo.max(rd)
            };
            let step = libm::fabs(next - r);
            // After a Newton step of relative size ≤ 1e-9 the error is ~(1e-9)² relative
            // (quadratic convergence): far below rounding, so nothing is left to gain.
            if step <= 2.0 * f64::EPSILON * next || (is_newton && step <= 1e-9 * next) {
                return Ok(next);
            }
            r = next;
        }
        // Only reachable by bisection right at r_max; the bracket has collapsed onto the root.
        Ok(r)
    }
}

/// The unit beam along the ray `[x, y, 1]` of ideal normalised coordinates (Eq. 1 inverted).
#[inline(always)]
fn beam_of(x: f64, y: f64) -> Vector3<f64> {
    // The ray has norm ≥ 1: the division is safe.
    let inv_norm = 1.0 / libm::sqrt(x * x + y * y + 1.0);
    Vector3::new(x * inv_norm, y * inv_norm, inv_norm)
}

/// Pixels per block of [`Unprojector::unproject_many`] (its stack buffers: 4 × 16 × 8 bytes).
const BATCH: usize = 16;

/// The largest relative error of the series start for which one Newton step is used.
const ONE_STEP_START_ERROR: f64 = 1e-8;

/// The fast path's bound on the ratio's remaining relative error, below half an ulp of 1.
const FAST_REMAINING_ERROR: f64 = 1e-17;

/// Newton steps allowed in [`Intrinsics::unproject`]; quadratic convergence needs < 10 inside
/// the image, bisection near the invertible radius needs at most ~60.
const MAX_RADIAL_ITERATIONS: usize = 100;

/// A projected pixel with the analytic Jacobians the host's least squares needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The distorted pixel.
    pub pixel: Pixel,
    /// ∂(u', v') / ∂(ax, ay, u0, v0, k1, k2).
    pub d_pixel_d_intrinsics: SMatrix<f64, 2, 6>,
    /// ∂(u', v') / ∂(beam_in_cam), with respect to the unnormalised vector.
    pub d_pixel_d_beam: SMatrix<f64, 2, 3>,
}

/// Why a beam could not be projected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's (Table 1) and a strong distortion, as in the benches.
    const CASES: [(f64, f64); 2] = [(0.045, -0.007), (0.3, -0.1)];

    fn unprojector(k1: f64, k2: f64) -> Unprojector {
        let cam = Intrinsics::from_array([2269.28, 2269.53, 628.28, 509.80, k1, k2]);
        match Unprojector::new(&cam) {
            Ok(unprojector) => unprojector,
            Err(error) => panic!("valid intrinsics: {error}"),
        }
    }

    #[test]
    fn inverse_series_is_the_reversion_of_the_radial_map() {
        // Reverts t = 1 / (1 + k1 s t² + k2 s² t⁴) as truncated power series in s: each
        // fixed-point pass fixes one more coefficient.
        for (k1, k2) in [(0.3, -0.1), (-0.45, 0.17), (0.045, -0.007)] {
            let mut t = [0.0f64; 6];
            t[0] = 1.0;
            let product = |a: &[f64; 6], b: &[f64; 6]| {
                let mut out = [0.0; 6];
                for i in 0..6 {
                    for j in 0..6 - i {
                        out[i + j] += a[i] * b[j];
                    }
                }
                out
            };
            for _ in 0..8 {
                let t2 = product(&t, &t);
                let t4 = product(&t2, &t2);
                let mut denominator = [0.0; 6];
                denominator[0] = 1.0;
                for i in 1..6 {
                    denominator[i] += k1 * t2[i - 1];
                    if i >= 2 {
                        denominator[i] += k2 * t4[i - 2];
                    }
                }
                let mut inverse = [0.0; 6];
                inverse[0] = 1.0;
                for i in 1..6 {
                    inverse[i] = -(1..=i)
                        .map(|j| denominator[j] * inverse[i - j])
                        .sum::<f64>();
                }
                t = inverse;
            }
            let series = unprojector(k1, k2).inverse_series;
            for (b, expected) in series.iter().zip(&t[1..]) {
                assert!(
                    (b - expected).abs() <= 1e-13 * expected.abs(),
                    "{b} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn fast_path_takes_every_pixel_of_the_paper_image_and_matches_the_fallback() {
        for (k1, k2) in CASES {
            let unprojector = unprojector(k1, k2);
            for v in (0..=1024).step_by(8) {
                for u in (0..=1280).step_by(8) {
                    let pixel = Pixel {
                        u: f64::from(u) - 0.5,
                        v: f64::from(v) - 0.5,
                    };
                    let (xd, yd) = unprojector.distorted_normalised(pixel);
                    let steps = usize::from(unprojector.fast_newton_steps);
                    let (ratio, accepted) = unprojector.fast_ratio(xd * xd + yd * yd, steps);
                    assert!(accepted, "k1 {k1}: fast path refused {pixel:?}");
                    let Ok(fallback) = unprojector.unproject_safeguarded(pixel, xd, yd) else {
                        panic!("invertible pixel {pixel:?}");
                    };
                    let fast = beam_of(xd * ratio, yd * ratio);
                    assert!((fast - fallback).amax() <= 4.0 * f64::EPSILON, "{pixel:?}");
                }
            }
        }
    }

    #[test]
    fn paper_distortion_needs_one_newton_step_and_the_strong_one_two() {
        assert_eq!(unprojector(0.045, -0.007).fast_newton_steps, 1);
        assert_eq!(unprojector(0.3, -0.1).fast_newton_steps, 2);
    }

    #[test]
    fn fast_path_refuses_what_it_cannot_vouch_for() {
        let unprojector = unprojector(0.3, -0.1);
        // At and beyond the fold, and non-finite input: the fallback decides (and refuses).
        let rd_max_squared = unprojector.rd_max_squared;
        for s in [
            rd_max_squared,
            1.5 * rd_max_squared,
            f64::NAN,
            f64::INFINITY,
        ] {
            assert!(!unprojector.fast_ratio(s, 2).1, "s = {s}");
        }
        // Just inside the fold Newton's slope vanishes: the error estimate sends it on too.
        assert!(!unprojector.fast_ratio(0.9999 * rd_max_squared, 2).1);
    }
}
