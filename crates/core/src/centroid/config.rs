//! The centroid's tuning, with `const` defaults usable in statics on the MCU.

use super::CentroidError;

/// Largest accepted [`CentroidConfig::half_window_px`] (a 65 × 65 px window).
pub const MAX_HALF_WINDOW_PX: u16 = 32;
/// Largest accepted [`CentroidConfig::ring_px`].
pub const MAX_RING_PX: u16 = 4;

/// How the spot is searched for, measured and refused.
///
/// Intensities are in ADU (raw counts); `sigma` means the noise estimated from the window's
/// background ring. Start from [`CentroidConfig::DEFAULT`] and set the fields to change (new
/// fields may be added, so it cannot be written as a struct literal outside this crate); that
/// works in a `static` too:
/// ```
/// use tscal_core::centroid::CentroidConfig;
/// static CONFIG: CentroidConfig = {
///     let mut config = CentroidConfig::DEFAULT;
///     config.max_saturated_pixels = 2;
///     config
/// };
/// assert!(CONFIG.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub struct CentroidConfig {
    /// Half the side of the square window, px: the window is `2 · half_window_px + 1` px wide,
    /// centred on the spot. The spot must fade below the threshold inside the ring: keep it at
    /// least `σ_spot · √(2 ln(peak / threshold)) + ring_px + 1`, about `4σ + 3` for a bright
    /// 12-bit spot (truncation biases the centre toward the window's centre, see
    /// `shared/reference/algorithms.md` §1.8). Range `ring_px + 2 ..= 32`; default 16 (spots up
    /// to σ = 3 px at any 12-bit peak).
    pub half_window_px: u16,
    /// Width of the window's outer ring that estimates background and noise, px. Range
    /// `1 ..= 4`; default 2.
    pub ring_px: u16,
    /// Threshold above background, in noise sigmas: each pixel weighs `max(I − T, 0)` with
    /// `T = background + threshold_sigma · noise`. Default 3.
    pub threshold_sigma: f64,
    /// A spot's brightest core pixel must exceed the background by this many noise sigmas.
    /// Default 8.
    pub detect_sigma: f64,
    /// A spot needs at least this many of the 9 pixels around its brightest place above the
    /// threshold, which rejects isolated hot pixels. Range `1 ..= 9`; default 3.
    pub min_core_pixels: u8,
    /// Saturated pixels tolerated in the window before the frame is refused. Default 0.
    pub max_saturated_pixels: u32,
    /// Floor of the noise estimate, ADU: a noise-free or quantised ring still has about 0.3 ADU
    /// of rounding noise. Must be > 0; default 0.5.
    pub min_noise_adu: f64,
    /// Largest fraction of the background ring allowed above the threshold before the spot is
    /// called larger than its window. Range `(0, 1]`; default 0.1 (noise alone reaches about
    /// 0.0013 at 3 sigma).
    pub max_ring_spot_fraction: f64,
}

impl CentroidConfig {
    /// The defaults: 33 × 33 px window with a 2-px ring, threshold 3σ, detection 8σ, 3 core
    /// pixels, no saturation allowed.
    pub const DEFAULT: Self = Self::new();

    /// The defaults (see [`CentroidConfig::DEFAULT`]).
    pub const fn new() -> Self {
        Self {
            half_window_px: 16,
            ring_px: 2,
            threshold_sigma: 3.0,
            detect_sigma: 8.0,
            min_core_pixels: 3,
            max_saturated_pixels: 0,
            min_noise_adu: 0.5,
            max_ring_spot_fraction: 0.1,
        }
    }

    /// Side of the window, px.
    pub const fn window_side_px(&self) -> usize {
        2 * self.half_window_px as usize + 1
    }

    /// Checks every field against its documented range.
    ///
    /// # Errors
    /// [`CentroidError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), CentroidError> {
        let invalid = |field, reason| Err(CentroidError::InvalidConfig { field, reason });
        if self.ring_px == 0 || self.ring_px > MAX_RING_PX {
            return invalid("ring_px", "must be in 1 ..= 4");
        }
        if self.half_window_px < self.ring_px + 2 || self.half_window_px > MAX_HALF_WINDOW_PX {
            return invalid("half_window_px", "must be in ring_px + 2 ..= 32");
        }
        if !(self.threshold_sigma.is_finite() && self.threshold_sigma >= 0.0) {
            return invalid("threshold_sigma", "must be finite and >= 0");
        }
        if !(self.detect_sigma.is_finite() && self.detect_sigma >= 0.0) {
            return invalid("detect_sigma", "must be finite and >= 0");
        }
        if self.min_core_pixels == 0 || self.min_core_pixels > 9 {
            return invalid("min_core_pixels", "must be in 1 ..= 9");
        }
        if !(self.min_noise_adu.is_finite() && self.min_noise_adu > 0.0) {
            return invalid("min_noise_adu", "must be finite and > 0");
        }
        if !(self.max_ring_spot_fraction > 0.0 && self.max_ring_spot_fraction <= 1.0) {
            return invalid("max_ring_spot_fraction", "must be in (0, 1]");
        }
        Ok(())
    }
}

impl Default for CentroidConfig {
    fn default() -> Self {
        Self::new()
    }
}
