//! Why a frame was refused.

use crate::camera::Pixel;

/// Why [`super::find_spot`] refused a frame or a view could not be built.
///
/// Positions are pixel columns and rows in the view's convention (see [`super::ImageView`]);
/// intensities are in ADU (the camera's raw counts).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CentroidError {
    /// The view has no pixels: a zero width or height was given (an empty ROI).
    #[error("image view has zero size ({width} × {height} px)")]
    ZeroSize {
        /// Width given, px.
        width: usize,
        /// Height given, px.
        height: usize,
    },
    /// Rows would overlap: the row stride given is smaller than the width (a wrong stride, often
    /// bytes given where samples were expected or the reverse).
    #[error("row stride {stride} is smaller than the width {width} (samples)")]
    StrideTooSmall {
        /// Stride given, samples.
        stride: usize,
        /// Width given, px.
        width: usize,
    },
    /// The slice ends before the last row does: a truncated frame buffer or wrong dimensions.
    #[error("image slice holds {len} samples but width, height and stride need {needed}")]
    SliceTooShort {
        /// Samples in the slice.
        len: usize,
        /// Samples the geometry needs, `(height − 1) · stride + width`.
        needed: usize,
    },
    /// A configuration field is out of its documented range.
    #[error("centroid configuration field `{field}` {reason}")]
    InvalidConfig {
        /// The field of [`super::CentroidConfig`].
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The image is smaller than one measurement window, so no spot can be measured without
    /// truncation (an ROI smaller than `2 · half_window_px + 1`).
    #[error("image of {width} × {height} px is smaller than the {window_side_px}-px window")]
    ImageSmallerThanWindow {
        /// Image width, px.
        width: usize,
        /// Image height, px.
        height: usize,
        /// Side of the window, px.
        window_side_px: usize,
    },
    /// Nothing in the frame stands significantly above the background: the laser is off, the
    /// beam misses the prism, or the spot is too faint. An isolated hot pixel is no spot either
    /// (fewer than `min_core_pixels` pixels above the threshold around the brightest place).
    #[error(
        "no spot: brightest candidate at (col {col}, row {row}) peaks at {peak_adu} ADU over a \
         background of {background_adu:.1} ± {noise_adu:.2} ADU with {core_pixels} pixel(s) above \
         the threshold"
    )]
    NoSpot {
        /// Column of the brightest candidate's core (0 when the frame has no candidate at all).
        col: usize,
        /// Row of the brightest candidate's core.
        row: usize,
        /// Brightest sample of the candidate's 3 × 3 core, ADU.
        peak_adu: u16,
        /// Background around the candidate, ADU.
        background_adu: f64,
        /// Noise around the candidate (one sigma), ADU.
        noise_adu: f64,
        /// Pixels of the 3 × 3 core above the threshold.
        core_pixels: u8,
    },
    /// A second significant blob lies outside the spot's window: a ghost reflection, a second
    /// prism or a stray light source. Which one is the beam is ambiguous, so neither is used.
    #[error(
        "two spots: one at (u {:.2}, v {:.2}), another at (col {second_col}, row {second_row})",
        first.u,
        first.v
    )]
    TwoSpots {
        /// Centroid of the brightest spot.
        first: Pixel,
        /// Column of the other blob's core.
        second_col: usize,
        /// Row of the other blob's core.
        second_row: usize,
    },
    /// The spot has more saturated pixels than allowed: its flat top hides the centre, so the
    /// exposure or laser power is too high.
    #[error(
        "saturated spot at (u {:.2}, v {:.2}): {saturated_pixels} pixels at or above the \
         saturation level, {allowed} allowed",
        centre.u,
        centre.v
    )]
    Saturated {
        /// The (biased) centroid, for diagnosis only.
        centre: Pixel,
        /// Saturated pixels in the window.
        saturated_pixels: u32,
        /// `max_saturated_pixels` of the configuration.
        allowed: u32,
    },
    /// The spot's window does not fit inside the image: the spot is within `half_window_px` of
    /// the border, so the centroid would be truncated and biased toward the image.
    #[error(
        "window of half-size {half_window_px} px around (col {centre_col}, row {centre_row}) \
         is cut by the border of the {width} × {height} px image"
    )]
    WindowClipped {
        /// Column of the window centre.
        centre_col: usize,
        /// Row of the window centre.
        centre_row: usize,
        /// Half the window side, px.
        half_window_px: usize,
        /// Image width, px.
        width: usize,
        /// Image height, px.
        height: usize,
    },
    /// The spot reaches the window's background ring: it is larger than the window (defocused,
    /// or `half_window_px` too small for its width), so the centroid would be truncated.
    #[error(
        "spot at (u {:.2}, v {:.2}) is larger than its window: {ring_fraction:.2} of the \
         background ring is above the threshold",
        centre.u,
        centre.v
    )]
    SpotLargerThanWindow {
        /// The (biased) centroid, for diagnosis only.
        centre: Pixel,
        /// Fraction of the ring pixels above the threshold.
        ring_fraction: f64,
    },
}
