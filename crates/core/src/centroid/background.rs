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

/// Side samples of the largest window: 65 rows of 2 × 4.
const SIDES_CAPACITY: usize = 2 * MAX_RING_PX as usize * (2 * MAX_HALF_WINDOW_PX as usize + 1);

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

/// Estimates background, noise and threshold from the `ring_px`-wide border of `rect` (which
/// lies inside the image and is at most 65 × 65 px), flooring the noise at `min_noise_adu`.
pub(crate) fn ring_background<S: Sample>(
    image: &ImageView<'_, S>,
    rect: WindowRect,
    config: &CentroidConfig,
) -> Background {
    let ring_px = usize::from(config.ring_px);
    let mut ring = Buffer::<RING_CAPACITY>::new();
    let mut differences = Buffer::<DIFFERENCE_CAPACITY>::new();
    // The side columns (`ring_px` on the left, `ring_px` on the right) of every row, one row
    // after the other at a fixed stride, so the vertical differences and the middle rows' ring
    // samples are each one contiguous, vectorised loop.
    let mut sides = Buffer::<SIDES_CAPACITY>::new();
    let mut stride = 0;
    let mut rows = 0;
    for (row, samples) in image.rows_of(rect) {
        let from_top = row - rect.row;
        let from_bottom = rect.row + rect.height - 1 - row;
        if from_top < ring_px || from_bottom < ring_px {
            ring.extend(samples);
            differences.extend_differences(samples, samples.get(1..).unwrap_or(&[]));
        }
        let left = ring_px.min(samples.len());
        let right = samples.len().saturating_sub(ring_px).max(left);
        sides.extend(&samples[..left]);
        sides.extend(&samples[right..]);
        stride = left + samples.len() - right;
        rows += 1;
    }
    let sides = sides.values();
    if let (Some(lower), Some(upper)) = (sides.get(stride..), sides.get(..sides.len() - stride)) {
        differences.extend_differences(lower, upper);
    }
    // The middle rows' side samples; the ring's first and last `ring_px` rows are in already.
    let middle = ring_px.min(rows)..rows.saturating_sub(ring_px).max(ring_px.min(rows));
    ring.extend(
        sides
            .get(middle.start * stride..middle.end * stride)
            .unwrap_or(&[]),
    );

    let ring = ring.values();
    if ring.is_empty() {
        return Background {
            level_adu: 0.0,
            noise_adu: config.min_noise_adu,
            threshold_adu: config.threshold_sigma * config.min_noise_adu,
            ring_fraction_above: 0.0,
        };
    }
    let median = kth_smallest(ring, ring.len() / 2);
    let differences = differences.values();
    let median_difference = if differences.is_empty() {
        0
    } else {
        kth_smallest(differences, differences.len() / 2)
    };
    let noise_adu =
        (SIGMA_PER_MAD * f64::from(median_difference) / SQRT_2).max(config.min_noise_adu);

    // Samples and the median are whole ADU, so `|value − median| ≤ 3σ` is
    // `|value − median| ≤ ⌊3σ⌋`: an integer test, and an exact integer sum.
    let clip = libm::floor((CLIP_SIGMA * noise_adu).min(f64::from(u16::MAX))) as u16;
    let (low, high) = (median.saturating_sub(clip), median.saturating_add(clip));
    let (sum, count) = ring.iter().fold((0u32, 0u32), |(sum, count), &value| {
        let inside = u32::from(low <= value && value <= high);
        (sum + inside * u32::from(value), count + inside)
    });
    // The median itself is always within the clip, so `count` ≥ 1.
    let level_adu = if count > 0 {
        f64::from(sum) / f64::from(count)
    } else {
        f64::from(median)
    };
    let threshold_adu = level_adu + config.threshold_sigma * noise_adu;
    // `value > T` exactly when `value > ⌊T⌋` for whole-ADU samples (T ≥ 0).
    let threshold_floor = libm::floor(threshold_adu.clamp(0.0, f64::from(u16::MAX))) as u16;
    let above = ring
        .iter()
        .filter(|&&value| value > threshold_floor)
        .count();
    Background {
        level_adu,
        noise_adu,
        threshold_adu,
        ring_fraction_above: above as f64 / ring.len() as f64,
    }
}

/// A fixed-capacity list of 16-bit values (ring samples, or differences of neighbours).
struct Buffer<const N: usize> {
    values: [u16; N],
    len: usize,
}

impl<const N: usize> Buffer<N> {
    fn new() -> Self {
        Self {
            values: [0; N],
            len: 0,
        }
    }

    /// Appends `samples`. The capacities hold the largest ring a valid config gives, so nothing
    /// is ever left out; a segment that would not fit is skipped rather than indexed past.
    fn extend<S: Sample>(&mut self, samples: &[S]) {
        if let Some(slots) = self.values.get_mut(self.len..self.len + samples.len()) {
            for (slot, &sample) in slots.iter_mut().zip(samples) {
                *slot = sample.into();
            }
            self.len += samples.len();
        }
    }

    /// Appends `|a[i] − b[i]|` for the common length.
    fn extend_differences<S: Sample>(&mut self, a: &[S], b: &[S]) {
        let count = a.len().min(b.len());
        if let Some(slots) = self.values.get_mut(self.len..self.len + count) {
            for ((slot, &a), &b) in slots.iter_mut().zip(a).zip(b) {
                *slot = a.into().abs_diff(b.into());
            }
            self.len += count;
        }
    }

    fn values(&self) -> &[u16] {
        &self.values[..self.len]
    }
}

/// The `k`-th smallest (from 0) of `values` (`k < values.len()`), by two counting passes: a
/// histogram of the high bytes finds the bin holding it, a histogram of the low bytes within
/// that bin finds it there. The same value as a sort would give, in linear time.
fn kth_smallest(values: &[u16], k: usize) -> u16 {
    let (low, high) = values
        .iter()
        .fold((u16::MAX, 0), |(low, high), &v| (low.min(v), high.max(v)));
    // The usual case (8-bit samples, or a background far from a multiple of 256) has every
    // value in one high-byte bin, found without the first histogram.
    let all_in_one_bin = low >> 8 == high >> 8;
    let (high, rank) = if all_in_one_bin {
        (high >> 8, k)
    } else {
        let mut histogram = [0u16; 256];
        for &value in values {
            histogram[usize::from(value >> 8)] += 1;
        }
        bin_of_rank(&histogram, k)
    };
    let mut histogram = [0u16; 256];
    if all_in_one_bin {
        for &value in values {
            histogram[usize::from(value & 0xFF)] += 1;
        }
    } else {
        for &value in values {
            if value >> 8 == high {
                histogram[usize::from(value & 0xFF)] += 1;
            }
        }
    }
    let (low, _) = bin_of_rank(&histogram, rank);
    (high << 8) | low
}

/// The bin holding the `k`-th counted value (from 0), and that value's rank within the bin.
fn bin_of_rank(histogram: &[u16; 256], k: usize) -> (u16, usize) {
    let mut before = 0;
    for (bin, &count) in (0u16..).zip(histogram) {
        let count = usize::from(count);
        if k < before + count {
            return (bin, k - before);
        }
        before += count;
    }
    // Only for k ≥ the total count, which the callers rule out.
    (u8::MAX.into(), 0)
}

#[cfg(test)]
mod tests {
    extern crate std;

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

    proptest::proptest! {
        #[test]
        fn kth_smallest_is_the_sorted_value(
            values in proptest::collection::vec(proptest::prelude::any::<u16>(), 1..600),
            narrow in proptest::prelude::any::<bool>(),
            pick in 0.0..1.0f64,
        ) {
            // Also values in one high-byte bin, as 8-bit frames give.
            let values: std::vec::Vec<u16> =
                values.iter().map(|&v| if narrow { v % 256 } else { v }).collect();
            let k = ((values.len() as f64 * pick) as usize).min(values.len() - 1);
            let mut sorted = values.clone();
            sorted.sort_unstable();
            proptest::prop_assert_eq!(kth_smallest(&values, k), sorted[k]);
        }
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
