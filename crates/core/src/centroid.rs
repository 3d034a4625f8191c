//! The laser spot's sub-pixel centre on the camera frame (DESIGN §3 "Centroid").
//!
//! [`find_spot`] takes an 8-bit or 16-bit [`ImageView`] and returns the spot's centre of gravity
//! as a [`Pixel`] in the camera model's convention — pixel centres at integer coordinates,
//! `u` = column, `v` = row, so the sample at (col, row) covers `[col − ½, col + ½] × [row − ½,
//! row + ½]` — with a [`SpotQuality`] record, or refuses the frame with a [`CentroidError`].
//!
//! ```
//! use tscal_core::centroid::{CentroidConfig, CentroidError, ImageView, find_spot};
//!
//! // A 64 × 64 8-bit ROI, background 10 ADU, with a small spot a little right of (30, 20).
//! let mut roi = [10u8; 64 * 64];
//! for (col, row, value) in [(29, 20, 60), (30, 20, 120), (31, 20, 80), (30, 19, 60), (30, 21, 60)] {
//!     roi[row * 64 + col] = value;
//! }
//! let view = ImageView::new(&roi, 64, 64, 64)?;
//! let spot = find_spot(&view, &CentroidConfig::DEFAULT)?;
//! // Threshold 10 + 3 × 0.5 ADU (noise floor); weights 48.5, 108.5, 68.5 along row 20.
//! assert!((spot.pixel.u - 30.062).abs() < 1e-3 && (spot.pixel.v - 20.0).abs() < 1e-9);
//! assert_eq!(spot.quality.saturated_pixels, 0);
//! # Ok::<(), CentroidError>(())
//! ```
//!
//! # Method
//! 1. **Search** (one streaming pass over the frame): each column is eroded by
//!    vertical pairs (`min(I(r), I(r + 1))`, so an isolated hot pixel vanishes) and the maximum
//!    of each 8 × 8 block is kept; the 32 brightest blocks are candidates.
//! 2. **Confirm**, brightest candidate first: centre a window of `2h + 1` px on the brightest
//!    3 × 3 box of the block; estimate background and noise from the window's outer ring
//!    (median, median difference of neighbours, clipped mean); the threshold is
//!    `T = background + threshold_sigma · noise`.
//!    A candidate is a spot when at least `min_core_pixels` of its 3 × 3 core exceed `T` and its
//!    core peak exceeds the background by `detect_sigma · noise`; otherwise (hot pixel, noise) the
//!    next candidate is tried, and if none passes the frame has [`CentroidError::NoSpot`].
//! 3. **Measure**: the thresholded centre of gravity (\[G\] ref. 20;
//!    `shared/reference/algorithms.md` §1.8) `u = Σ (Iᵢ − T)⁺ colᵢ / Σ (Iᵢ − T)⁺` over the window;
//!    the window is re-centred on the result and the measurement repeated until it stays put (at
//!    most [`MAX_RECENTRING`] times), so the window is symmetric about the spot.
//! 4. **Refuse** a window cut by the image border, a spot reaching the background ring, more than
//!    `max_saturated_pixels` saturated pixels, or a second blob outside the window whose core
//!    passes the same test as the spot's.
//!
//! # Validity
//! Noise-free, the error is the sampling S-curve (below 1e-3 px for σ ≥ 0.6 px) plus window
//! truncation (negligible while the spot fades below the threshold inside the window's ring; the
//! default 16 px covers σ ≤ 3 px at any 12-bit peak); the tests hold it to 0.02 px for σ in
//! 0.8 ..= 3 px. Below σ ≈ 0.5 px (a focused
//! spot) the S-curve reaches 0.05–0.1 px: defocus slightly. The background must be flat across
//! one window. The second-spot test first compares a candidate with the *spot's* threshold, so a
//! second spot is found where it stands out against the spot's background.

mod background;
mod config;
mod error;
mod image;
mod moments;
mod search;

pub use config::{CentroidConfig, MAX_HALF_WINDOW_PX, MAX_RING_PX};
pub use error::CentroidError;
use image::whole_adu_below;
pub use image::{ImageView, Sample, WindowRect};

use crate::camera::Pixel;
use background::{Background, ring_background};
use moments::{Core, Moments, brightest_core_place, core_at, thresholded_moments};
use search::{BrightestFirst, Candidate, Candidates, search};

/// Most re-centrings of the window on the measured centre.
pub const MAX_RECENTRING: usize = 4;

/// A measured spot.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Spot {
    /// Sub-pixel centre (pixel centres at integers, `u` = column, `v` = row).
    pub pixel: Pixel,
    /// How the measurement went.
    pub quality: SpotQuality,
}

/// Quality of a spot measurement; intensities in ADU (raw counts).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SpotQuality {
    /// Total weight of the centre of gravity, `Σ max(I − T, 0)` over the window, ADU.
    pub energy_adu: f64,
    /// Brightest sample in the window, ADU.
    pub peak_adu: u16,
    /// Samples in the window at or above the view's saturation level.
    pub saturated_pixels: u32,
    /// Samples in the window above the threshold.
    pub pixels_above_threshold: u32,
    /// The window the centre was measured in.
    pub window: WindowRect,
    /// Background level from the window's ring, ADU.
    pub background_adu: f64,
    /// Noise (one sigma) from the window's ring, at least `min_noise_adu`, ADU.
    pub noise_adu: f64,
    /// Threshold `T` the weights are taken above, ADU.
    pub threshold_adu: f64,
}

/// Finds the one laser spot in `image` and measures its sub-pixel centre (see the module docs
/// for the method and where it is valid).
///
/// Reads every sample once in the search pass, then only small windows. No allocation; the
/// largest stack buffers are the search's strip of column levels (2 KiB for `u16`) and the ring
/// statistics' samples, neighbour differences and side bands (5 KiB for `u16`, half that for
/// `u8`, for the largest, 65-px window).
///
/// # Errors
/// [`CentroidError::InvalidConfig`], [`CentroidError::ImageSmallerThanWindow`],
/// [`CentroidError::NoSpot`], [`CentroidError::WindowClipped`],
/// [`CentroidError::SpotLargerThanWindow`], [`CentroidError::Saturated`],
/// [`CentroidError::TwoSpots`].
pub fn find_spot<S: Sample>(
    image: &ImageView<'_, S>,
    config: &CentroidConfig,
) -> Result<Spot, CentroidError> {
    config.validate()?;
    let window_side_px = config.window_side_px();
    if image.width() < window_side_px || image.height() < window_side_px {
        return Err(CentroidError::ImageSmallerThanWindow {
            width: image.width(),
            height: image.height(),
            window_side_px,
        });
    }
    // Brightest first; the spot's test stops at the first that passes, the second-spot test
    // takes the rest.
    let mut list = Candidates::new();
    search(image, &mut list);
    let mut candidates = list.brightest_first();
    let mut brightest = None;
    while let Some(candidate) = candidates.next() {
        let look = Look::at(image, &candidate, config);
        if look.is_spot(config) {
            let spot = measure(image, look, config)?;
            refuse_second_spot(image, &spot, candidates, config)?;
            return Ok(spot);
        }
        brightest.get_or_insert(look);
    }
    Err(match brightest {
        Some(look) => look.no_spot(),
        None => CentroidError::NoSpot {
            col: 0,
            row: 0,
            peak_adu: 0,
            background_adu: 0.0,
            noise_adu: config.min_noise_adu,
            core_pixels: 0,
        },
    })
}

/// A first look at a place: its core, its window and the window's background.
#[derive(Debug, Clone, Copy)]
struct Look {
    core: Core,
    window: WindowRect,
    clipped: bool,
    background: Background,
}

impl Look {
    /// Looks around the brightest 3 × 3 box of a candidate block.
    fn at<S: Sample>(
        image: &ImageView<'_, S>,
        candidate: &Candidate,
        config: &CentroidConfig,
    ) -> Self {
        let block = candidate.rect(image.width(), image.height());
        let (col, row) = brightest_core_place(image, block);
        Self::centred(image, col, row, config)
    }

    /// Looks at the window centred on (`col`, `row`).
    fn centred<S: Sample>(
        image: &ImageView<'_, S>,
        col: usize,
        row: usize,
        config: &CentroidConfig,
    ) -> Self {
        let (window, clipped) = WindowRect::square_clipped(
            col,
            row,
            usize::from(config.half_window_px),
            image.width(),
            image.height(),
        );
        let background = ring_background(image, window, config);
        Self {
            core: core_at(image, col, row, background.threshold_adu),
            window,
            clipped,
            background,
        }
    }

    /// The refusal when this is the best place but no spot.
    fn no_spot(&self) -> CentroidError {
        CentroidError::NoSpot {
            col: self.core.col,
            row: self.core.row,
            peak_adu: self.core.peak_adu,
            background_adu: self.background.level_adu,
            noise_adu: self.background.noise_adu,
            core_pixels: self.core.pixels_above,
        }
    }

    /// Whether the core is a blob significantly above the background.
    fn is_spot(&self, config: &CentroidConfig) -> bool {
        is_significant(
            &self.core,
            self.background.level_adu,
            self.background.noise_adu,
            config,
        )
    }
}

/// The detection test shared by the spot and any second spot.
fn is_significant(
    core: &Core,
    background_adu: f64,
    noise_adu: f64,
    config: &CentroidConfig,
) -> bool {
    core.pixels_above >= config.min_core_pixels
        && f64::from(core.peak_adu) - background_adu >= config.detect_sigma * noise_adu
}

/// Measures the confirmed spot of `look`, re-centring its window until it stays put.
fn measure<S: Sample>(
    image: &ImageView<'_, S>,
    mut look: Look,
    config: &CentroidConfig,
) -> Result<Spot, CentroidError> {
    let clipped_error = |look: &Look| CentroidError::WindowClipped {
        centre_col: look.core.col,
        centre_row: look.core.row,
        half_window_px: usize::from(config.half_window_px),
        width: image.width(),
        height: image.height(),
    };
    if look.clipped {
        return Err(clipped_error(&look));
    }
    let mut moments = thresholded_moments(image, look.window, look.background.threshold_adu);
    for _ in 0..MAX_RECENTRING {
        // Moments are a convex combination of window coordinates, so they are ≥ 0.
        let col = libm::round(moments.u) as usize;
        let row = libm::round(moments.v) as usize;
        if (col, row) == (look.core.col, look.core.row) {
            break;
        }
        look = Look::centred(image, col, row, config);
        if look.clipped {
            return Err(clipped_error(&look));
        }
        moments = thresholded_moments(image, look.window, look.background.threshold_adu);
    }
    let spot = spot_of(&look, &moments);
    if moments.energy_adu <= 0.0 {
        return Err(look.no_spot());
    }
    let ring_fraction = look.background.ring_fraction_above;
    if ring_fraction > config.max_ring_spot_fraction {
        return Err(CentroidError::SpotLargerThanWindow {
            centre: spot.pixel,
            ring_fraction,
        });
    }
    if moments.saturated > config.max_saturated_pixels {
        return Err(CentroidError::Saturated {
            centre: spot.pixel,
            saturated_pixels: moments.saturated,
            allowed: config.max_saturated_pixels,
        });
    }
    Ok(spot)
}

fn spot_of(look: &Look, moments: &Moments) -> Spot {
    Spot {
        pixel: Pixel {
            u: moments.u,
            v: moments.v,
        },
        quality: SpotQuality {
            energy_adu: moments.energy_adu,
            peak_adu: moments.peak_adu,
            saturated_pixels: moments.saturated,
            pixels_above_threshold: moments.pixels_above,
            window: look.window,
            background_adu: look.background.level_adu,
            noise_adu: look.background.noise_adu,
            threshold_adu: look.background.threshold_adu,
        },
    }
}

/// Refuses the frame if a candidate dimmer than the spot (`others`, brightest first) is a second
/// blob outside the spot's window. Candidates are first held against the spot's own threshold
/// and detection test (cheap), and only those that pass are confirmed against their own
/// surroundings.
fn refuse_second_spot<S: Sample>(
    image: &ImageView<'_, S>,
    spot: &Spot,
    others: BrightestFirst<'_>,
    config: &CentroidConfig,
) -> Result<(), CentroidError> {
    let quality = &spot.quality;
    // Only a block with a pair above the spot's threshold can hold a second spot.
    for other in others.brighter_than(whole_adu_below(quality.threshold_adu)) {
        let block = other.rect(image.width(), image.height());
        if quality.window.contains(&block) {
            continue;
        }
        let (col, row) = brightest_core_place(image, block);
        let core_place = WindowRect {
            col,
            row,
            width: 1,
            height: 1,
        };
        if quality.window.overlaps(&core_place) {
            continue;
        }
        let core = core_at(image, col, row, quality.threshold_adu);
        if !is_significant(&core, quality.background_adu, quality.noise_adu, config) {
            continue;
        }
        if Look::centred(image, col, row, config).is_spot(config) {
            return Err(CentroidError::TwoSpots {
                first: spot.pixel,
                second_col: col,
                second_row: row,
            });
        }
    }
    Ok(())
}
