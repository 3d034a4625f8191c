//! The spot centroid on rendered spots: accuracy, every refusal, and robustness to any input.

#[path = "support/gaussian_spot.rs"]
mod gaussian_spot;

use gaussian_spot::{GaussianSpot, add_noise, render, to_u8, to_u16};
use proptest::prelude::*;
use tscal_core::centroid::{CentroidConfig, CentroidError, ImageView, Spot, find_spot};

const CONFIG: CentroidConfig = CentroidConfig::DEFAULT;

/// [`CONFIG`] with `edit` applied.
fn config_with(edit: impl FnOnce(&mut CentroidConfig)) -> CentroidConfig {
    let mut config = CONFIG;
    edit(&mut config);
    config
}

fn spot(u: f64, v: f64, sigma_px: f64, peak_adu: f64) -> GaussianSpot {
    GaussianSpot {
        u,
        v,
        sigma_px,
        peak_adu,
    }
}

fn find_u8(
    frame: &[u8],
    width: usize,
    height: usize,
    config: &CentroidConfig,
) -> Result<Spot, CentroidError> {
    find_spot(&ImageView::new(frame, width, height, width)?, config)
}

/// A `width` × `height` 8-bit frame: background 12 ADU, Gaussian noise of `noise_adu`.
fn noisy_u8(width: usize, height: usize, spots: &[GaussianSpot], noise_adu: f64) -> Vec<u8> {
    let mut frame = render(width, height, 12.0, spots);
    add_noise(&mut frame, noise_adu, 0xC0FFEE);
    to_u8(&frame)
}

fn distance_px(found: &Spot, truth: &GaussianSpot) -> f64 {
    (found.pixel.u - truth.u).hypot(found.pixel.v - truth.v)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Noise-free 8-bit spots are found within 0.02 px of the truth. Rounding to whole ADU is
    /// the only noise left (0.29 ADU rms a pixel); for a well-exposed spot (peak ≥ 100 ADU) it
    /// moves the centre by about 0.004 px rms, but a dim one (peak 60 ADU) reaches 0.02 px.
    #[test]
    fn gaussian_spot_u8_within_0_02_px(
        sigma_px in 0.8f64..3.0,
        u in 24.0f64..40.0,
        v in 24.0f64..40.0,
        background in 0.0f64..20.0,
        peak in 100.0f64..230.0,
    ) {
        let truth = spot(u, v, sigma_px, peak);
        let frame = to_u8(&render(64, 64, background, &[truth]));
        let found = find_u8(&frame, 64, 64, &CONFIG);
        prop_assert!(found.is_ok(), "{found:?}");
        let found = found.unwrap_or_else(|_| unreachable!());
        prop_assert!(distance_px(&found, &truth) <= 0.02, "{found:?} vs {truth:?}");
        prop_assert_eq!(found.quality.saturated_pixels, 0);
    }

    /// The same for 12-bit samples in `u16`.
    #[test]
    fn gaussian_spot_u16_12bit_within_0_02_px(
        sigma_px in 0.8f64..3.0,
        u in 24.0f64..40.0,
        v in 24.0f64..40.0,
        background in 0.0f64..300.0,
        peak in 200.0f64..3700.0,
    ) {
        let truth = spot(u, v, sigma_px, peak);
        let frame = to_u16(&render(64, 64, background, &[truth]), 4095);
        let image = ImageView::new(&frame, 64, 64, 64);
        prop_assert!(image.is_ok());
        let image = image.unwrap_or_else(|_| unreachable!()).with_saturation_level(4095);
        let found = find_spot(&image, &CONFIG);
        prop_assert!(found.is_ok(), "{found:?}");
        let found = found.unwrap_or_else(|_| unreachable!());
        prop_assert!(distance_px(&found, &truth) <= 0.02, "{found:?} vs {truth:?}");
    }

    /// Any bytes, any geometry, any configuration: an answer or an error, never a panic.
    #[test]
    fn random_views_never_panic(
        bytes in proptest::collection::vec(any::<u8>(), 0..3000),
        width in 0usize..70,
        height in 0usize..70,
        stride in 0usize..80,
        half_window_px in 0u16..40,
        ring_px in 0u16..6,
        max_saturated_pixels in 0u32..10,
        min_core_pixels in 0u8..11,
    ) {
        let config = config_with(|c| {
            c.half_window_px = half_window_px;
            c.ring_px = ring_px;
            c.max_saturated_pixels = max_saturated_pixels;
            c.min_core_pixels = min_core_pixels;
        });
        if let Ok(image) = ImageView::new(&bytes, width, height, stride) {
            let _ = find_spot(&image, &config);
        }
        let wide: Vec<u16> = bytes.chunks_exact(2).map(|p| u16::from_le_bytes([p[0], p[1]])).collect();
        if let Ok(image) = ImageView::new(&wide, width, height, stride) {
            let _ = find_spot(&image.with_saturation_level(4095), &config);
        }
    }

    /// Random blobs and hot pixels on a random frame never panic either (more spot-like input
    /// than random bytes, reaching the measurement and second-spot stages).
    #[test]
    fn random_spotty_frames_never_panic(
        spots in proptest::collection::vec((0.0f64..96.0, 0.0f64..80.0, 0.3f64..8.0, 0.0f64..400.0), 0..4),
        hot in proptest::collection::vec((0usize..96 * 80, any::<u8>()), 0..20),
        noise_adu in 0.0f64..20.0,
    ) {
        let spots: Vec<GaussianSpot> = spots.into_iter().map(|(u, v, s, p)| spot(u, v, s, p)).collect();
        let mut frame = noisy_u8(96, 80, &spots, noise_adu);
        for (index, value) in hot {
            frame[index] = value;
        }
        let _ = find_u8(&frame, 96, 80, &CONFIG);
    }
}

proptest! {
    // A full frame takes a while to render and search in a debug build.
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// A spot anywhere on a full 1280 × 1024 frame, across the search's strips.
    #[test]
    fn spot_anywhere_on_a_full_frame(
        u in 17.0f64..1262.0,
        v in 17.0f64..1006.0,
        sigma_px in 0.8f64..3.0,
    ) {
        let truth = spot(u, v, sigma_px, 150.0);
        let frame = to_u8(&render(1280, 1024, 9.0, &[truth]));
        let found = find_u8(&frame, 1280, 1024, &CONFIG);
        prop_assert!(found.is_ok(), "{found:?}");
        let found = found.unwrap_or_else(|_| unreachable!());
        prop_assert!(distance_px(&found, &truth) <= 0.02, "{found:?} vs {truth:?}");
    }
}

#[test]
fn noisy_spot_is_found_within_noise_limits() {
    // σ = 1.2 px, peak 180 ADU over 2 ADU noise: the CoG noise is about 0.01 px.
    for (index, (u, v)) in [(700.3, 401.7), (20.9, 1000.2), (1023.5, 512.0)]
        .into_iter()
        .enumerate()
    {
        let truth = spot(u, v, 1.2, 180.0);
        let mut frame = render(1280, 1024, 12.0, &[truth]);
        add_noise(&mut frame, 2.0, 17 + index as u64);
        let found = find_u8(&to_u8(&frame), 1280, 1024, &CONFIG);
        let Ok(found) = found else {
            panic!("{found:?}");
        };
        assert!(distance_px(&found, &truth) < 0.05, "{found:?} vs {truth:?}");
        let quality = found.quality;
        assert!((quality.background_adu - 12.0).abs() < 0.5, "{quality:?}");
        assert!((1.0..4.0).contains(&quality.noise_adu), "{quality:?}");
        assert_eq!(quality.window.width, CONFIG.window_side_px());
    }
}

#[test]
fn view_with_a_stride_measures_the_region_of_interest() {
    let truth = spot(70.25, 40.6, 1.5, 150.0);
    let full = to_u8(&render(128, 96, 20.0, &[truth]));
    // ROI starting at column 40, row 10, 60 × 60 px, inside the 128-wide buffer.
    let roi = &full[10 * 128 + 40..];
    let image = ImageView::new(roi, 60, 60, 128);
    let Ok(image) = image else {
        panic!("{image:?}");
    };
    let found = find_spot(&image, &CONFIG);
    let Ok(found) = found else {
        panic!("{found:?}");
    };
    assert!((found.pixel.u + 40.0 - truth.u).abs() < 0.02, "{found:?}");
    assert!((found.pixel.v + 10.0 - truth.v).abs() < 0.02, "{found:?}");
}

#[test]
fn spot_among_brighter_hot_pixels_is_found() {
    let truth = spot(300.4, 200.8, 1.0, 180.0);
    let mut frame = noisy_u8(640, 480, &[truth], 2.0);
    for (col, row) in [
        (10, 10),
        (500, 100),
        (301 + 20, 200),
        (100, 400),
        (639, 479),
    ] {
        frame[row * 640 + col] = 255;
    }
    let found = find_u8(&frame, 640, 480, &CONFIG);
    let Ok(found) = found else {
        panic!("{found:?}");
    };
    assert!(distance_px(&found, &truth) < 0.05, "{found:?}");
}

#[test]
fn refuses_a_frame_without_a_spot() {
    let flat = noisy_u8(200, 100, &[], 2.0);
    assert!(matches!(
        find_u8(&flat, 200, 100, &CONFIG),
        Err(CentroidError::NoSpot { .. })
    ));
    // An isolated hot pixel does not survive the search's erosion, so the brightest candidate
    // is a noise peak; two adjacent hot pixels do survive, and are refused as too small.
    let mut hot_pixel = flat.clone();
    hot_pixel[50 * 200 + 100] = 255;
    let refusal = find_u8(&hot_pixel, 200, 100, &CONFIG);
    assert!(
        matches!(refusal, Err(CentroidError::NoSpot { peak_adu, .. }) if peak_adu < 255),
        "{refusal:?}"
    );
    // (The erosion is by vertical pairs: the second hot pixel is the one below.)
    hot_pixel[51 * 200 + 100] = 255;
    let refusal = find_u8(&hot_pixel, 200, 100, &CONFIG);
    assert!(
        matches!(
            refusal,
            Err(CentroidError::NoSpot {
                col: 99..=101,
                row: 50..=51,
                peak_adu: 255,
                core_pixels: 2,
                ..
            })
        ),
        "{refusal:?}"
    );
    // A faint spot, peak 6σ: below the 8σ detection limit.
    let faint = noisy_u8(200, 100, &[spot(100.0, 50.0, 1.5, 12.0)], 2.0);
    assert!(matches!(
        find_u8(&faint, 200, 100, &CONFIG),
        Err(CentroidError::NoSpot { .. })
    ));
    let dark = vec![0u8; 200 * 100];
    assert!(matches!(
        find_u8(&dark, 200, 100, &CONFIG),
        Err(CentroidError::NoSpot { peak_adu: 0, .. })
    ));
}

#[test]
fn refuses_two_spots() {
    let first = spot(100.3, 60.2, 1.5, 200.0);
    for second in [
        spot(400.0, 300.0, 1.5, 200.0),
        // Much fainter but still 20σ.
        spot(600.7, 20.1, 1.0, 40.0),
        // Just outside the first's 33-px window.
        spot(100.3 + 22.0, 60.2, 1.0, 150.0),
    ] {
        let frame = noisy_u8(640, 480, &[first, second], 2.0);
        let refusal = find_u8(&frame, 640, 480, &CONFIG);
        let Err(CentroidError::TwoSpots {
            first: found,
            second_col,
            second_row,
        }) = refusal
        else {
            panic!("{refusal:?} for {second:?}");
        };
        assert!(
            (found.u - first.u).hypot(found.v - first.v) < 0.1,
            "{found:?}"
        );
        assert!((second_col as f64 - second.u).abs() <= 1.0, "{second_col}");
        assert!((second_row as f64 - second.v).abs() <= 1.0, "{second_row}");
    }
}

#[test]
fn refuses_a_saturated_spot_unless_allowed() {
    let frame = noisy_u8(128, 128, &[spot(64.2, 63.7, 1.5, 600.0)], 2.0);
    let refusal = find_u8(&frame, 128, 128, &CONFIG);
    let Err(CentroidError::Saturated {
        saturated_pixels,
        allowed: 0,
        ..
    }) = refusal
    else {
        panic!("{refusal:?}");
    };
    assert!(saturated_pixels > 1);
    let tolerant = config_with(|c| c.max_saturated_pixels = saturated_pixels);
    let found = find_u8(&frame, 128, 128, &tolerant);
    assert!(
        matches!(found, Ok(spot) if spot.quality.saturated_pixels == saturated_pixels),
        "{found:?}"
    );
}

#[test]
fn refuses_a_saturated_12bit_spot_at_its_saturation_level() {
    let frame = to_u16(
        &render(64, 64, 100.0, &[spot(32.0, 32.0, 1.2, 6000.0)]),
        4095,
    );
    let Ok(image) = ImageView::new(&frame, 64, 64, 64) else {
        panic!("valid view");
    };
    // As a 16-bit view nothing reaches 65535; as a 12-bit one the top is saturated.
    assert!(find_spot(&image, &CONFIG).is_ok());
    let refusal = find_spot(&image.with_saturation_level(4095), &CONFIG);
    assert!(
        matches!(refusal, Err(CentroidError::Saturated { .. })),
        "{refusal:?}"
    );
}

#[test]
fn refuses_a_window_cut_by_the_border() {
    for (u, v) in [(5.0, 30.0), (30.0, 58.5), (63.0, 63.0), (11.4, 40.0)] {
        let frame = to_u8(&render(64, 64, 10.0, &[spot(u, v, 1.0, 150.0)]));
        let refusal = find_u8(&frame, 64, 64, &CONFIG);
        assert!(
            matches!(
                refusal,
                Err(CentroidError::WindowClipped {
                    half_window_px: 16,
                    width: 64,
                    height: 64,
                    ..
                })
            ),
            "{refusal:?} at ({u}, {v})"
        );
    }
}

#[test]
fn refuses_a_spot_larger_than_its_window() {
    let frame = to_u8(&render(96, 96, 10.0, &[spot(48.0, 47.5, 8.0, 150.0)]));
    let refusal = find_u8(&frame, 96, 96, &CONFIG);
    assert!(
        matches!(refusal, Err(CentroidError::SpotLargerThanWindow { .. })),
        "{refusal:?}"
    );
    let wide = config_with(|c| c.half_window_px = 32);
    let found = find_u8(&frame, 96, 96, &wide);
    assert!(
        matches!(found, Ok(spot) if (spot.pixel.u - 48.0).abs() < 0.02 && (spot.pixel.v - 47.5).abs() < 0.02),
        "{found:?}"
    );
}

#[test]
fn refuses_an_image_smaller_than_the_window() {
    let frame = [10u8; 32 * 30];
    assert_eq!(
        find_u8(&frame, 32, 30, &CONFIG),
        Err(CentroidError::ImageSmallerThanWindow {
            width: 32,
            height: 30,
            window_side_px: 33
        })
    );
}

#[test]
fn refuses_malformed_views() {
    let samples = [0u8; 100];
    assert_eq!(
        ImageView::new(&samples, 0, 10, 10).map(|_| ()),
        Err(CentroidError::ZeroSize {
            width: 0,
            height: 10
        })
    );
    assert_eq!(
        ImageView::new(&samples, 10, 0, 10).map(|_| ()),
        Err(CentroidError::ZeroSize {
            width: 10,
            height: 0
        })
    );
    assert_eq!(
        ImageView::new(&samples, 10, 5, 9).map(|_| ()),
        Err(CentroidError::StrideTooSmall {
            stride: 9,
            width: 10
        })
    );
    assert_eq!(
        ImageView::new(&samples, 10, 10, 11).map(|_| ()),
        Err(CentroidError::SliceTooShort {
            len: 100,
            needed: 109
        })
    );
    assert_eq!(
        ImageView::new(&samples, 2, usize::MAX, usize::MAX / 2).map(|_| ()),
        Err(CentroidError::SliceTooShort {
            len: 100,
            needed: usize::MAX
        })
    );
    // The last row needs only `width` samples, not a whole stride.
    assert!(ImageView::new(&samples, 10, 10, 10).is_ok());
    assert!(ImageView::new(&samples, 1, 10, 11).is_ok());
}

#[test]
fn refuses_invalid_configurations() {
    let bad = [
        (config_with(|c| c.ring_px = 0), "ring_px"),
        (config_with(|c| c.ring_px = 5), "ring_px"),
        (config_with(|c| c.half_window_px = 3), "half_window_px"),
        (config_with(|c| c.half_window_px = 33), "half_window_px"),
        (
            config_with(|c| c.threshold_sigma = f64::NAN),
            "threshold_sigma",
        ),
        (config_with(|c| c.detect_sigma = -1.0), "detect_sigma"),
        (config_with(|c| c.min_core_pixels = 10), "min_core_pixels"),
        (config_with(|c| c.min_noise_adu = 0.0), "min_noise_adu"),
        (
            config_with(|c| c.max_ring_spot_fraction = 0.0),
            "max_ring_spot_fraction",
        ),
    ];
    let frame = [0u8; 64 * 64];
    for (config, field) in bad {
        let refusal = find_u8(&frame, 64, 64, &config);
        assert!(
            matches!(refusal, Err(CentroidError::InvalidConfig { field: f, .. }) if f == field),
            "{refusal:?} for {field}"
        );
    }
    assert_eq!(CONFIG.validate(), Ok(()));
    assert_eq!(CentroidConfig::default(), CONFIG);
}
