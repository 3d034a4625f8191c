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

use super::image::{ImageView, Sample, WindowRect, whole_adu_below};
use super::{CentroidConfig, MAX_HALF_WINDOW_PX, MAX_RING_PX};

/// Ring samples of the largest window: `65² − 57²` = 976.
const RING_CAPACITY: usize = {
    let side = 2 * MAX_HALF_WINDOW_PX as usize + 1;
    let inner = side - 2 * MAX_RING_PX as usize;
    side * side - inner * inner
};

/// Neighbour differences of the largest ring: `2 · ring` rows and `2 · ring` columns of 64 each.
const DIFFERENCE_CAPACITY: usize = 4 * MAX_RING_PX as usize * 2 * MAX_HALF_WINDOW_PX as usize;

/// Samples of the side bands of the largest ring: `2 · ring` columns down 65 rows.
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
    // Rows and columns of the ring, relative to the window; a narrow (clipped) window's bands
    // may meet, and then no row or column is taken twice.
    let top = 0..ring_px.min(rect.height);
    let bottom = rect.height.saturating_sub(ring_px).max(top.end)..rect.height;
    let middle = top.end..bottom.start;
    let left = 0..ring_px.min(rect.width);
    let right = rect.width.saturating_sub(ring_px).max(left.end)..rect.width;
    let mut ring = Buffer::<S, RING_CAPACITY>::new();
    let mut differences = Buffer::<S, DIFFERENCE_CAPACITY>::new();
    // The top and bottom rows whole, with the differences along them.
    for row in top.chain(bottom) {
        let samples = image
            .row(rect.row + row)
            .and_then(|samples| samples.get(rect.col..rect.col + rect.width))
            .unwrap_or(&[]);
        ring.extend(samples);
        differences.extend_differences(samples, samples.get(1..).unwrap_or(&[]));
    }
    // The side bands, gathered row by row into `band`-wide rows: a column's neighbour down it
    // is `band` samples on, so the differences down every side column are one pass, and the
    // middle rows' samples (the top and bottom rows are in already) one copy.
    let band = left.len() + right.len();
    let mut sides = [S::default(); SIDES_CAPACITY];
    let gathered = band == 2 * ring_px
        && match ring_px {
            1 => gather_sides::<S, 1>(image, rect, &mut sides),
            2 => gather_sides::<S, 2>(image, rect, &mut sides),
            3 => gather_sides::<S, 3>(image, rect, &mut sides),
            4 => gather_sides::<S, 4>(image, rect, &mut sides),
            _ => false,
        };
    if !gathered {
        // A window narrower than two bands: its bands meet.
        for ((_, samples), slots) in image.rows_of(rect).zip(sides.chunks_exact_mut(band.max(1))) {
            let left = samples.get(left.clone()).unwrap_or(&[]);
            let right = samples.get(right.clone()).unwrap_or(&[]);
            for (slot, &sample) in slots.iter_mut().zip(left.iter().chain(right)) {
                *slot = sample;
            }
        }
    }
    let sides = sides.get(..rect.height * band).unwrap_or(&[]);
    differences.extend_differences(sides, sides.get(band..).unwrap_or(&[]));
    ring.extend(
        sides
            .get(middle.start * band..middle.end * band)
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
    let median: u16 = kth_smallest(ring, ring.len() / 2).into();
    let differences = differences.values();
    let median_difference: u16 = if differences.is_empty() {
        0
    } else {
        kth_smallest(differences, differences.len() / 2).into()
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
        let value: u16 = value.into();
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
    let threshold_floor = whole_adu_below(threshold_adu);
    let above = ring.len() - S::count_at_most(ring, S::saturating_from(threshold_floor));
    Background {
        level_adu,
        noise_adu,
        threshold_adu,
        ring_fraction_above: above as f64 / ring.len() as f64,
    }
}

/// Copies the first and the last `R` samples of every row of `rect` (at least `2R` wide) into
/// `sides`, `2R` per row; false (and nothing copied) if `sides` is too short.
fn gather_sides<S: Sample, const R: usize>(
    image: &ImageView<'_, S>,
    rect: WindowRect,
    sides: &mut [S],
) -> bool {
    let Some(sides) = sides.get_mut(..rect.height * 2 * R) else {
        return false;
    };
    for ((_, samples), slots) in image.rows_of(rect).zip(sides.chunks_exact_mut(2 * R)) {
        let (Some(left), Some(right)) = (samples.first_chunk::<R>(), samples.last_chunk::<R>())
        else {
            continue;
        };
        if let Some((left_slots, rest)) = slots.split_first_chunk_mut::<R>() {
            *left_slots = *left;
            if let Some(right_slots) = rest.first_chunk_mut::<R>() {
                *right_slots = *right;
            }
        }
    }
    true
}

/// A fixed-capacity list of samples (of the ring, or differences of neighbours), in the
/// sample type, so the counting passes over it run in as many lanes as the samples fill.
struct Buffer<S, const N: usize> {
    values: [S; N],
    len: usize,
}

impl<S: Sample, const N: usize> Buffer<S, N> {
    fn new() -> Self {
        Self {
            values: [S::default(); N],
            len: 0,
        }
    }

    /// Appends `samples`. The capacities hold the largest ring a valid config gives, so nothing
    /// is ever left out; a segment that would not fit is skipped rather than indexed past.
    fn extend(&mut self, samples: &[S]) {
        if let Some(slots) = self.values.get_mut(self.len..self.len + samples.len()) {
            slots.copy_from_slice(samples);
            self.len += samples.len();
        }
    }

    /// Appends `|a[i] − b[i]|` for the common length.
    fn extend_differences(&mut self, a: &[S], b: &[S]) {
        let count = a.len().min(b.len());
        if let Some(slots) = self.values.get_mut(self.len..self.len + count) {
            for ((slot, &a), &b) in slots.iter_mut().zip(a).zip(b) {
                *slot = a.abs_diff(b);
            }
            self.len += count;
        }
    }

    fn values(&self) -> &[S] {
        &self.values[..self.len]
    }
}

/// The `k`-th smallest (from 0) of `values` (`k < values.len()`), by bisection on the value:
/// the answer is the least `t` with more than `k` values `≤ t`, and each step halves the range
/// `min ..= max` with one branch-free counting pass that vectorises. The same value as a sort
/// would give, in `⌈log₂(max − min + 1)⌉` passes — about 4 for an 8-bit ring of noise, at most
/// 16 — with no histogram to clear or scan.
fn kth_smallest<S: Sample>(values: &[S], k: usize) -> S {
    let (low, high) = values
        .iter()
        .fold((S::MAX, S::default()), |(low, high), &v| {
            (low.min(v), high.max(v))
        });
    let (mut low, mut high): (u16, u16) = (low.into(), high.into());
    // Invariant: at most `k` values lie below `low`, more than `k` are `≤ high`.
    while low < high {
        let mid = low + (high - low) / 2;
        if S::count_at_most(values, S::saturating_from(mid)) > k {
            high = mid;
        } else {
            low = mid + 1;
        }
    }
    S::saturating_from(low)
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use crate::centroid::image::sealed::Sealed;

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

    proptest::proptest! {
        #[test]
        fn counts_agree_in_both_sample_widths(
            values in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..1200),
            limit in proptest::prelude::any::<u8>(),
        ) {
            // Past 255 (u8) values the counters restart per chunk.
            let expected = values.iter().filter(|&&v| v <= limit).count();
            let wide: std::vec::Vec<u16> = values.iter().map(|&v| u16::from(v) * 257).collect();
            proptest::prop_assert_eq!(u8::count_at_most(&values, limit), expected);
            proptest::prop_assert_eq!(u16::count_at_most(&wide, u16::from(limit) * 257), expected);
            let k = values.len() / 2;
            if !values.is_empty() {
                let mut sorted = values.clone();
                sorted.sort_unstable();
                proptest::prop_assert_eq!(kth_smallest(&values, k), sorted[k]);
            }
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
