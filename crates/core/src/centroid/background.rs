//! Background level and noise from the outer ring of a window.
//!
//! The median of the ring is a background estimate that ignores a few spot or hot pixels in it.
//! The noise comes from differences of neighbouring ring samples (along the top and bottom rows,
//! down the side columns): the median absolute difference × 1.4826 / √2 is the Gaussian sigma of
//! white noise, and a smooth gradient (vignetting, or a spot too wide for its window reaching the
//! ring) barely changes it, so such a ring shows up as samples far above the threshold instead of
//! as inflated noise. The background is then refined to the mean of the ring samples within 3
//! sigma of the median (the median alone is quantised to whole ADU). Valid where the background
//! is flat across one window.

use core::f64::consts::SQRT_2;

use super::image::{ImageView, Sample, WindowRect};
use super::{CentroidConfig, MAX_HALF_WINDOW_PX, MAX_RING_PX};

/// Ring samples of the largest window: `65² − 57²` = 976.
const RING_CAPACITY: usize = {
    let side = 2 * MAX_HALF_WINDOW_PX as usize + 1;
    let inner = side - 2 * MAX_RING_PX as usize;
    side * side - inner * inner
};

/// Neighbour differences of the largest ring: `2 · ring` rows and `2 · ring` columns of 64 each.
const DIFFERENCE_CAPACITY: usize = 4 * MAX_RING_PX as usize * 2 * MAX_HALF_WINDOW_PX as usize;

/// Gaussian sigma over the median absolute deviation.
const SIGMA_PER_MAD: f64 = 1.4826;
/// Ring samples farther than this many sigmas from the median are left out of the mean.
const CLIP_SIGMA: f64 = 3.0;

/// Background statistics of one window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Background {
    /// Background level, ADU.
    pub level_adu: f64,
    /// Noise, one sigma, ADU (at least the configured floor).
    pub noise_adu: f64,
    /// Threshold `level + threshold_sigma · noise`, ADU.
    pub threshold_adu: f64,
    /// Fraction of the ring's samples above the threshold (0 for an empty ring).
    pub ring_fraction_above: f64,
}

/// The ring's samples.
struct RingSamples {
    values: [u16; RING_CAPACITY],
    len: usize,
}

impl RingSamples {
    fn extend<S: Sample>(&mut self, samples: &[S]) {
        for &sample in samples {
            if let Some(slot) = self.values.get_mut(self.len) {
                *slot = sample.into();
                self.len += 1;
            }
        }
    }
}

/// Estimates background, noise and threshold from the `ring_px`-wide border of `rect` (which
/// lies inside the image and is at most 65 × 65 px), flooring the noise at `min_noise_adu`.
pub(crate) fn ring_background<S: Sample>(
    image: &ImageView<'_, S>,
    rect: WindowRect,
    config: &CentroidConfig,
) -> Background {
    let ring_px = usize::from(config.ring_px);
    let mut ring = RingSamples {
        values: [0; RING_CAPACITY],
        len: 0,
    };
    let mut differences = [0u16; DIFFERENCE_CAPACITY];
    let mut difference_count = 0;
    let mut push_difference = |a: S, b: S| {
        if let Some(slot) = differences.get_mut(difference_count) {
            *slot = a.into().abs_diff(b.into());
            difference_count += 1;
        }
    };
    let mut previous_row: Option<&[S]> = None;
    for (row, samples) in image.rows_of(rect) {
        let from_top = row - rect.row;
        let from_bottom = rect.row + rect.height - 1 - row;
        let left = ring_px.min(samples.len());
        let right = samples.len().saturating_sub(ring_px).max(left);
        if from_top < ring_px || from_bottom < ring_px {
            ring.extend(samples);
            for pair in samples.windows(2) {
                push_difference(pair[0], pair[1]);
            }
        } else {
            ring.extend(&samples[..left]);
            ring.extend(&samples[right..]);
        }
        if let Some(previous) = previous_row {
            let sides = samples[..left].iter().zip(&previous[..left]);
            let sides = sides.chain(samples[right..].iter().zip(&previous[right..]));
            for (&a, &b) in sides {
                push_difference(a, b);
            }
        }
        previous_row = Some(samples);
    }

    // Order does not matter for anything below, so the ring is selected in place.
    let ring = &mut ring.values[..ring.len];
    if ring.is_empty() {
        return Background {
            level_adu: 0.0,
            noise_adu: config.min_noise_adu,
            threshold_adu: config.threshold_sigma * config.min_noise_adu,
            ring_fraction_above: 0.0,
        };
    }
    let median = f64::from(*ring.select_nth_unstable(ring.len() / 2).1);
    let differences = &mut differences[..difference_count];
    let median_difference = if differences.is_empty() {
        0
    } else {
        let middle = differences.len() / 2;
        *differences.select_nth_unstable(middle).1
    };
    let noise_adu =
        (SIGMA_PER_MAD * f64::from(median_difference) / SQRT_2).max(config.min_noise_adu);

    let (sum, count) = ring
        .iter()
        .map(|&value| f64::from(value))
        .filter(|value| (value - median).abs() <= CLIP_SIGMA * noise_adu)
        .fold((0.0, 0usize), |(sum, count), value| {
            (sum + value, count + 1)
        });
    // The median itself is always within the clip, so `count` ≥ 1.
    let level_adu = if count > 0 {
        sum / count as f64
    } else {
        median
    };
    let threshold_adu = level_adu + config.threshold_sigma * noise_adu;
    let above = ring
        .iter()
        .filter(|&&value| f64::from(value) > threshold_adu)
        .count();
    Background {
        level_adu,
        noise_adu,
        threshold_adu,
        ring_fraction_above: above as f64 / ring.len() as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Background of the ring of a whole `side` × `side` frame.
    fn ring_of_frame(frame: &[u8], side: usize, ring_px: u16) -> Background {
        let view = match ImageView::new(frame, side, side, side) {
            Ok(view) => view,
            Err(error) => panic!("valid view: {error}"),
        };
        let rect = WindowRect {
            col: 0,
            row: 0,
            width: side,
            height: side,
        };
        let config = CentroidConfig {
            ring_px,
            ..CentroidConfig::DEFAULT
        };
        ring_background(&view, rect, &config)
    }

    #[test]
    fn largest_ring_fits_the_capacity() {
        assert_eq!(RING_CAPACITY, 976);
    }

    #[test]
    fn ring_of_a_flat_window_is_its_level_with_the_noise_floor() {
        let frame = [37u8; 25 * 25];
        let background = ring_of_frame(&frame, 25, 2);
        assert!((background.level_adu - 37.0).abs() < 1e-12);
        assert!((background.noise_adu - 0.5).abs() < 1e-12);
        assert!((background.threshold_adu - 38.5).abs() < 1e-12);
        assert!(background.ring_fraction_above.abs() < 1e-12);
    }

    #[test]
    fn ring_ignores_the_inside_and_a_few_outliers() {
        // 18 / 22 by pixel parity; the ring has 16 of each, two 18s become hot (255) and the
        // centre is bright. Sorted ring: 14 × 18, 16 × 22, 2 × 255, so the median (index 16) is
        // 22. Of the 32 neighbour differences, 28 are 4 and the 4 touching a hot corner 233, so
        // the median difference is 4, and the clipped mean (±3σ around 22) is
        // (14 · 18 + 16 · 22) / 30.
        let mut frame = [0u8; 9 * 9];
        for (index, value) in frame.iter_mut().enumerate() {
            *value = if index % 2 == 0 { 18 } else { 22 };
        }
        frame[4 * 9 + 4] = 250;
        frame[0] = 255;
        frame[80] = 255;
        let background = ring_of_frame(&frame, 9, 1);
        assert!((background.noise_adu - 4.0 * SIGMA_PER_MAD / SQRT_2).abs() < 1e-12);
        assert!((background.level_adu - 604.0 / 30.0).abs() < 1e-12);
        // Only the two hot samples exceed 604 / 30 + 3σ.
        assert!((background.ring_fraction_above - 2.0 / 32.0).abs() < 1e-12);
    }

    #[test]
    fn a_gradient_across_the_ring_is_no_noise() {
        // 10 + col: the ring spans 10 ..= 18 ADU but neighbours differ by at most 1.
        let mut frame = [0u8; 9 * 9];
        for (index, value) in frame.iter_mut().enumerate() {
            *value = 10 + (index % 9) as u8;
        }
        let background = ring_of_frame(&frame, 9, 1);
        assert!((background.noise_adu - SIGMA_PER_MAD / SQRT_2).abs() < 1e-12);
        // Median and clipped mean 14 ADU, threshold 14 + 3σ ≈ 17.1: the nine 18s exceed it.
        assert!((background.level_adu - 14.0).abs() < 1e-12);
        assert!((background.ring_fraction_above - 9.0 / 32.0).abs() < 1e-12);
    }
}
