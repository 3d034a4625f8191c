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

/// Side of the largest window: 65 samples down one of its columns.
const SIDE_CAPACITY: usize = 2 * MAX_HALF_WINDOW_PX as usize + 1;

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
    // Rows and columns of the ring, relative to the window; a narrow (clipped) window's bands
    // may meet, and then no row or column is taken twice.
    let top = 0..ring_px.min(rect.height);
    let bottom = rect.height.saturating_sub(ring_px).max(top.end)..rect.height;
    let middle = top.end..bottom.start;
    let left = 0..ring_px.min(rect.width);
    let right = rect.width.saturating_sub(ring_px).max(left.end)..rect.width;
    let mut ring = Buffer::<RING_CAPACITY>::new();
    let mut differences = Buffer::<DIFFERENCE_CAPACITY>::new();
    // The top and bottom rows whole, with the differences along them.
    for row in top.chain(bottom) {
        let samples = image
            .row(rect.row + row)
            .and_then(|samples| samples.get(rect.col..rect.col + rect.width))
            .unwrap_or(&[]);
        ring.extend(samples);
        differences.extend_differences(samples, samples.get(1..).unwrap_or(&[]));
    }
    // Each side column gathered down the whole window once: the differences down it, and its
    // samples of the middle rows (the top and bottom rows are in already).
    let mut column = [0u16; SIDE_CAPACITY];
    for col in left.chain(right) {
        let mut len = 0;
        for (slot, sample) in
            column
                .iter_mut()
                .zip(image.column(rect.col + col, rect.row, rect.height))
        {
            *slot = sample.into();
            len += 1;
        }
        let column = column.get(..len).unwrap_or(&[]);
        differences.extend_differences(column, column.get(1..).unwrap_or(&[]));
        ring.extend(column.get(middle.clone()).unwrap_or(&[]));
    }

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
    // `low ≤ value ≤ high` as one unsigned compare, and a mask rather than a branch, so the
    // loop vectorises; at most 976 samples of 65 535 ADU, so the sum fits in 32 bits.
    let (sum, count) = ring.iter().fold((0u32, 0u32), |(sum, count), &value| {
        let inside = u32::from(value.wrapping_sub(low) <= high - low);
        (
            sum + (u32::from(value) & 0u32.wrapping_sub(inside)),
            count + inside,
        )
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
    let above = ring.len() - count_at_most(ring, threshold_floor);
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

/// The `k`-th smallest (from 0) of `values` (`k < values.len()`), by bisection on the value:
/// the answer is the least `t` with more than `k` values `≤ t`, and each step halves the range
/// `min ..= max` with one branch-free counting pass that vectorises. The same value as a sort
/// would give, in `⌈log₂(max − min + 1)⌉` passes — about 4 for an 8-bit ring of noise, at most
/// 16 — with no histogram to clear or scan.
fn kth_smallest(values: &[u16], k: usize) -> u16 {
    let (mut low, mut high) = values
        .iter()
        .fold((u16::MAX, 0), |(low, high), &v| (low.min(v), high.max(v)));
    // Invariant: at most `k` values lie below `low`, more than `k` are `≤ high`.
    while low < high {
        let mid = low + (high - low) / 2;
        if count_at_most(values, mid) > k {
            high = mid;
        } else {
            low = mid + 1;
        }
    }
    low
}

/// How many of `values` are `≤ limit`: 16-bit counters over chunks short enough not to
/// overflow them, so the compare-and-count loop runs in 16-bit vector lanes.
fn count_at_most(values: &[u16], limit: u16) -> usize {
    values
        .chunks(usize::from(u16::MAX))
        .map(|chunk| {
            let count = chunk
                .iter()
                .fold(0u16, |count, &value| count + u16::from(value <= limit));
            usize::from(count)
        })
        .sum()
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
