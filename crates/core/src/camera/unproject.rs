//! The inverse camera model: distorted pixel → unit beam (\[G\] Eqs. 3 → 1), exact to rounding.

use nalgebra::Vector3;

use super::lanes::Lanes;
#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
use super::lanes::{F64x2, Packed};
use super::{Intrinsics, Pixel, UnprojectError};

#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
mod avx;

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
///   branch, so many pixels pipeline, and with the crate's `simd` feature on x86-64
///   [`Unprojector::unproject_many`] runs it on four pixels per instruction (AVX, detected at
///   run time) or two (SSE2, the baseline) with the same rounding.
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
        let ([x, y, z], accepted) = if self.fast_newton_steps == 1 {
            self.fast_beam::<f64, 1>(pixel.u, pixel.v)
        } else {
            self.fast_beam::<f64, 2>(pixel.u, pixel.v)
        };
        if accepted {
            Ok(Vector3::new(x, y, z))
        } else {
            self.unproject_safeguarded(pixel)
        }
    }

    /// Unprojects `pixels[i]` into `beams[i]` for every `i` below the shorter length (the
    /// number returned), each bit for bit as [`Self::unproject`] would. With the crate's `simd`
    /// feature on x86-64 it is faster per pixel: the fast path runs on two or four pixels at
    /// once, with the same operations in each lane, and only the pixels it does not accept go
    /// through the per-pixel fallback. Without it (and on every other target) it calls
    /// [`Self::unproject`] for each pixel.
    pub fn unproject_many(
        &self,
        pixels: &[Pixel],
        beams: &mut [Result<Vector3<f64>, UnprojectError>],
    ) -> usize {
        let count = pixels.len().min(beams.len());
        let (pixels, beams) = (&pixels[..count], &mut beams[..count]);
        #[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
        {
            // The step count as a constant, so the steps are unrolled.
            if self.fast_newton_steps == 1 {
                self.unproject_packed::<1>(pixels, beams);
            } else {
                self.unproject_packed::<2>(pixels, beams);
            }
        }
        #[cfg(not(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2")))]
        for (pixel, beam) in pixels.iter().zip(beams) {
            *beam = self.unproject(*pixel);
        }
        count
    }

    /// [`Self::unproject_many`] on slices of equal length: four pixels at a time where the
    /// processor has AVX, else two (SSE2, always present on x86-64).
    #[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
    fn unproject_packed<const STEPS: usize>(
        &self,
        pixels: &[Pixel],
        beams: &mut [Result<Vector3<f64>, UnprojectError>],
    ) {
        if !avx::unproject_many::<STEPS>(self, pixels, beams) {
            self.unproject_chunks::<F64x2, STEPS>(pixels, beams);
        }
    }

    /// [`Self::unproject_many`] on slices of equal length, `P::WIDTH` pixels at a time through
    /// the fast path, and per pixel through the fallback where it does not accept them.
    #[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
    #[inline(always)]
    fn unproject_chunks<P: Packed, const STEPS: usize>(
        &self,
        pixels: &[Pixel],
        beams: &mut [Result<Vector3<f64>, UnprojectError>],
    ) {
        let mut pixel_chunks = pixels.chunks_exact(P::WIDTH);
        let mut beam_chunks = beams.chunks_exact_mut(P::WIDTH);
        let all_accepted = (1 << P::WIDTH) - 1;
        for (pixel_chunk, beam_chunk) in (&mut pixel_chunks).zip(&mut beam_chunks) {
            let (mut u, mut v) = (P::Array::default(), P::Array::default());
            for (lane, pixel) in pixel_chunk.iter().enumerate() {
                (u[lane], v[lane]) = (pixel.u, pixel.v);
            }
            let ([x, y, z], accepted) =
                self.fast_beam::<P, STEPS>(P::from_array(u), P::from_array(v));
            let [x, y, z] = [x.to_array(), y.to_array(), z.to_array()];
            let accepted = P::mask_bits(accepted);
            for (lane, (pixel, beam)) in pixel_chunk.iter().zip(beam_chunk).enumerate() {
                *beam = if accepted == all_accepted || accepted & (1 << lane) != 0 {
                    Ok(Vector3::new(x[lane], y[lane], z[lane]))
                } else {
                    self.unproject_safeguarded(*pixel)
                };
            }
        }
        let rest = pixel_chunks
            .remainder()
            .iter()
            .zip(beam_chunks.into_remainder());
        for (pixel, beam) in rest {
            *beam = self.unproject(*pixel);
        }
    }

    /// The fast path (see the type's docs) for the pixels `(u, v)` in each lane: the unit beam
    /// `[x, y, z]`, and whether it is accepted (never for a non-finite pixel or one beyond the
    /// fold; then the fallback decides). The same operations for every pixel, without a branch.
    #[inline(always)]
    fn fast_beam<L: Lanes, const STEPS: usize>(&self, u: L, v: L) -> ([L; 3], L::Mask) {
        let (xd, yd) = self.distorted_normalised(u, v);
        let (ratio, accepted) = self.fast_ratio::<L, STEPS>(xd * xd + yd * yd);
        (beam_of(xd * ratio, yd * ratio), accepted)
    }

    /// The distorted normalised coordinates (x', y') of the pixels (u, v) (Eq. 1 inverted).
    #[inline(always)]
    fn distorted_normalised<L: Lanes>(&self, u: L, v: L) -> (L, L) {
        (
            (u - L::splat(self.intrinsics.u0)) * L::splat(self.inv_scale.0),
            (v - L::splat(self.intrinsics.v0)) * L::splat(self.inv_scale.1),
        )
    }

    /// The fast path's ratio `r / r'` for the squared distorted radius `s` in each lane, after
    /// `STEPS` Newton steps from the series, and whether it is accepted.
    #[inline(always)]
    fn fast_ratio<L: Lanes, const STEPS: usize>(&self, s: L) -> (L, L::Mask) {
        let mut t = self.series_ratio(s);
        for _ in 1..STEPS {
            t = self.newton_step(s, t).0;
        }
        let (t, converged) = self.newton_step(s, t);
        let on_increasing_branch = s.lt(L::splat(self.rd_max_squared))
            & L::splat(0.0).lt(t)
            & (s * t * t).lt(L::splat(self.r_max_squared));
        (t, converged & on_increasing_branch)
    }

    /// One Newton step on `h(t) = t (1 + k1 u + k2 u²) − 1` with `u = s t² = r²`,
    /// `h'(t) = 1 + 3 k1 u + 5 k2 u²`, and whether the error it leaves is below rounding.
    #[inline(always)]
    fn newton_step<L: Lanes>(&self, s: L, t: L) -> (L, L::Mask) {
        let (k1, k2) = (self.intrinsics.k1, self.intrinsics.k2);
        let one = L::splat(1.0);
        let u = s * t * t;
        let residual = t * (one + L::splat(k1) * u + L::splat(k2) * u * u) - one;
        let slope = one + L::splat(3.0 * k1) * u + L::splat(5.0 * k2) * u * u;
        let step = residual / slope;
        let t = t - step;
        // Remaining error ≈ |h''| δ² / (2 |h'|), h'' = (6 k1 u + 20 k2 u²) / t: compared without
        // dividing. False for NaN.
        let curvature = (L::splat(6.0 * k1) * u + L::splat(20.0 * k2) * u * u).abs();
        let converged =
            (curvature * step * step).le(L::splat(2.0 * FAST_REMAINING_ERROR) * slope.abs() * t);
        (t, converged)
    }

    /// The inverse series' start `t = 1 + b1 s + … + b5 s⁵`.
    #[inline(always)]
    fn series_ratio<L: Lanes>(&self, s: L) -> L {
        let [b1, b2, b3, b4, b5] = self.inverse_series.map(L::splat);
        // Estrin's scheme: the same polynomial as Horner's in half the dependent steps.
        let s2 = s * s;
        (L::splat(1.0) + b1 * s) + s2 * ((b2 + b3 * s) + s2 * (b4 + b5 * s))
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
    fn unproject_safeguarded(&self, pixel: Pixel) -> Result<Vector3<f64>, UnprojectError> {
        if !(pixel.u.is_finite() && pixel.v.is_finite()) {
            return Err(UnprojectError::NotFinite);
        }
        let (xd, yd) = self.distorted_normalised(pixel.u, pixel.v);
        // sqrt of the sum rather than hypot: no overflow is possible here and hypot is slow.
        let rd = libm::sqrt(xd * xd + yd * yd);
        let r = self.undistort_radius(rd)?;
        // rd == 0 only at the principal point, where the ideal point is the distorted one.
        let ratio = if rd > 0.0 { r / rd } else { 1.0 };
        let [x, y, z] = beam_of(xd * ratio, yd * ratio);
        Ok(Vector3::new(x, y, z))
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
fn beam_of<L: Lanes>(x: L, y: L) -> [L; 3] {
    // The ray has norm ≥ 1: the division is safe.
    let inv_norm = L::splat(1.0) / (x * x + y * y + L::splat(1.0)).sqrt();
    [x * inv_norm, y * inv_norm, inv_norm]
}

/// The largest relative error of the series start for which one Newton step is used.
const ONE_STEP_START_ERROR: f64 = 1e-8;

/// The fast path's bound on the ratio's remaining relative error, below half an ulp of 1.
const FAST_REMAINING_ERROR: f64 = 1e-17;

/// Newton steps allowed in [`Intrinsics::unproject`]; quadratic convergence needs < 10 inside
/// the image, bisection near the invertible radius needs at most ~60.
const MAX_RADIAL_ITERATIONS: usize = 100;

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
                    let ([x, y, z], accepted) = match unprojector.fast_newton_steps {
                        1 => unprojector.fast_beam::<f64, 1>(pixel.u, pixel.v),
                        _ => unprojector.fast_beam::<f64, 2>(pixel.u, pixel.v),
                    };
                    assert!(accepted, "k1 {k1}: fast path refused {pixel:?}");
                    let Ok(fallback) = unprojector.unproject_safeguarded(pixel) else {
                        panic!("invertible pixel {pixel:?}");
                    };
                    let fast = Vector3::new(x, y, z);
                    assert!((fast - fallback).amax() <= 4.0 * f64::EPSILON, "{pixel:?}");
                }
            }
        }
    }

    /// Every packed width on this processor against the scalar path, bit for bit, on pixels
    /// on and far beyond the image (the fallback and its refusals in the same chunks as the
    /// fast path) and a non-finite one, in an odd count (a remainder after the chunks).
    #[test]
    #[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
    fn every_packed_width_gives_the_scalar_bits() {
        extern crate std;
        use std::vec::Vec;
        let mut pixels: Vec<Pixel> = (-2000..4000)
            .step_by(37)
            .flat_map(|u| {
                (-1500..2500).step_by(41).map(move |v| Pixel {
                    u: f64::from(u) + 0.25,
                    v: f64::from(v) - 0.5,
                })
            })
            .collect();
        pixels.push(Pixel {
            u: f64::NAN,
            v: 1.0,
        });
        assert_eq!(pixels.len() % 4, 3);
        let bits = |beam: &Result<Vector3<f64>, UnprojectError>| beam.map(|b| b.map(f64::to_bits));
        for (k1, k2) in [CASES[0], CASES[1], (-0.5, 0.0)] {
            let unprojector = unprojector(k1, k2);
            let expected: Vec<_> = pixels.iter().map(|p| unprojector.unproject(*p)).collect();
            assert!(expected.iter().any(Result::is_err) && expected.iter().any(Result::is_ok));
            let mut sse2 = std::vec![Err(UnprojectError::NotFinite); pixels.len()];
            let mut avx = sse2.clone();
            let has_avx = match unprojector.fast_newton_steps {
                1 => {
                    unprojector.unproject_chunks::<F64x2, 1>(&pixels, &mut sse2);
                    avx::unproject_many::<1>(&unprojector, &pixels, &mut avx)
                }
                _ => {
                    unprojector.unproject_chunks::<F64x2, 2>(&pixels, &mut sse2);
                    avx::unproject_many::<2>(&unprojector, &pixels, &mut avx)
                }
            };
            for (i, expected) in expected.iter().enumerate() {
                assert_eq!(bits(&sse2[i]), bits(expected), "SSE2, {:?}", pixels[i]);
                if has_avx {
                    assert_eq!(bits(&avx[i]), bits(expected), "AVX, {:?}", pixels[i]);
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
            assert!(!unprojector.fast_ratio::<f64, 2>(s).1, "s = {s}");
        }
        // Just inside the fold Newton's slope vanishes: the error estimate sends it on too.
        assert!(!unprojector.fast_ratio::<f64, 2>(0.9999 * rd_max_squared).1);
    }
}
