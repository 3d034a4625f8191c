//! Work inside one window: the spot's core and its thresholded centre of gravity.

use super::image::{ImageView, Sample, WindowRect, whole_adu_below};

/// The brightest 3 × 3 neighbourhood of a place, and how much of it is above a threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Core {
    /// Column of the neighbourhood's centre.
    pub col: usize,
    /// Row of the neighbourhood's centre.
    pub row: usize,
    /// Brightest sample of the neighbourhood, ADU.
    pub peak_adu: u16,
    /// Samples of the neighbourhood above the threshold.
    pub pixels_above: u8,
}

/// Centre of the 3 × 3 box of greatest sum whose centre lies in `search` (the box may reach one
/// pixel outside `search`, never outside the image). A single hot pixel moves such a sum far
/// less than a spot does. `search` lies inside an image of at least 3 × 3 px.
pub(crate) fn brightest_core_place<S: Sample>(
    image: &ImageView<'_, S>,
    search: WindowRect,
) -> (usize, usize) {
    let last_col = image.width().saturating_sub(2).max(1);
    let last_row = image.height().saturating_sub(2).max(1);
    let cols = search.col.clamp(1, last_col)..=(search.col + search.width - 1).clamp(1, last_col);
    let rows = search.row.clamp(1, last_row)..=(search.row + search.height - 1).clamp(1, last_row);
    let mut best = (0u32, *cols.start(), *rows.start());
    // Columns in chunks of up to 16 centres; down each chunk, the horizontal 3-sums of three
    // consecutive rows are kept, so every sample is summed three times, not nine.
    for chunk_start in cols.clone().step_by(CORE_CHUNK) {
        let chunk = chunk_start..(chunk_start + CORE_CHUNK).min(*cols.end() + 1);
        let mut three_rows = [[0u32; CORE_CHUNK]; 3];
        for row in *rows.start() - 1..=*rows.end() + 1 {
            // Centres are at least one pixel inside the image, so every row here exists.
            let span = image
                .row(row)
                .and_then(|samples| samples.get(chunk.start - 1..chunk.end + 1))
                .unwrap_or(&[]);
            let slot = row % 3;
            for (sum, three) in three_rows[slot].iter_mut().zip(span.windows(3)) {
                *sum = three.iter().map(|&value| u32::from(value.into())).sum();
            }
            if row < *rows.start() + 1 {
                continue;
            }
            let centre_row = row - 1;
            for (i, col) in chunk.clone().enumerate() {
                let sum = three_rows[0][i] + three_rows[1][i] + three_rows[2][i];
                // The first in row-major order wins a tie, whatever the chunking.
                if sum > best.0 || (sum == best.0 && (centre_row, col) < (best.2, best.1)) {
                    best = (sum, col, centre_row);
                }
            }
        }
    }
    (best.1, best.2)
}

/// Box centres handled together by [`brightest_core_place`].
const CORE_CHUNK: usize = 16;

/// The (up to) nine samples of the 3 × 3 box centred on (`col`, `row`) that lie in the image.
fn neighbourhood<'a, S: Sample>(
    image: &ImageView<'a, S>,
    col: usize,
    row: usize,
) -> impl Iterator<Item = S> + 'a {
    let rect = WindowRect {
        col: col.saturating_sub(1),
        row: row.saturating_sub(1),
        width: 3,
        height: 3,
    };
    let (rect, _) = clip(rect, image.width(), image.height());
    let image = *image;
    (rect.row..rect.row + rect.height).flat_map(move |r| {
        image
            .row(r)
            .and_then(|samples| samples.get(rect.col..rect.col + rect.width))
            .unwrap_or(&[])
            .iter()
            .copied()
    })
}

fn clip(rect: WindowRect, width: usize, height: usize) -> (WindowRect, bool) {
    let col_end = (rect.col + rect.width).min(width);
    let row_end = (rect.row + rect.height).min(height);
    let clipped = WindowRect {
        col: rect.col.min(col_end),
        row: rect.row.min(row_end),
        width: col_end.saturating_sub(rect.col),
        height: row_end.saturating_sub(rect.row),
    };
    (clipped, clipped != rect)
}

/// The core at (`col`, `row`): its peak and how many of its samples exceed `threshold_adu`.
pub(crate) fn core_at<S: Sample>(
    image: &ImageView<'_, S>,
    col: usize,
    row: usize,
    threshold_adu: f64,
) -> Core {
    let (peak_adu, pixels_above) =
        neighbourhood(image, col, row).fold((0u16, 0u8), |(peak, above), value| {
            let value: u16 = value.into();
            (
                peak.max(value),
                above + u8::from(f64::from(value) > threshold_adu),
            )
        });
    Core {
        col,
        row,
        peak_adu,
        pixels_above,
    }
}

/// Thresholded first moments of a window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Moments {
    /// Centre of gravity, column coordinate (pixel centres at integers).
    pub u: f64,
    /// Centre of gravity, row coordinate.
    pub v: f64,
    /// Total weight `Σ max(I − T, 0)`, ADU.
    pub energy_adu: f64,
    /// Brightest sample, ADU.
    pub peak_adu: u16,
    /// Samples above the threshold.
    pub pixels_above: u32,
    /// Samples at or above the saturation level.
    pub saturated: u32,
}

/// Centre of gravity with threshold `T` (\[G\] ref. 20; `shared/reference/algorithms.md` §1.8):
/// `u = Σ max(Iᵢ − T, 0) · colᵢ / Σ max(Iᵢ − T, 0)`, `v` likewise with rows. The weight is
/// continuous in `I`, so a symmetric spot gives a centre free of threshold bias; what remains is
/// the sampling S-curve (below 1e-3 px for σ ≥ 0.6 px) and truncation by the window (negligible
/// while the window reaches 3σ past the centre). `energy_adu` is 0 when nothing exceeds `T`,
/// and then `u`, `v` are the window's centre.
pub(crate) fn thresholded_moments<S: Sample>(
    image: &ImageView<'_, S>,
    rect: WindowRect,
    threshold_adu: f64,
) -> Moments {
    let saturation: u16 = image.saturation_level().into();
    // For whole-ADU samples, `value > T` exactly when `value > floor(T)`. The sums run over the
    // samples above it in exact integers — `Σ I`, `Σ I·col`, `Σ col` and their counts, with
    // and without the row — and T comes in once at the end, by linearity:
    // `Σ (I − T) col = Σ I·col − T Σ col`. Most rows of a window hold no sample above the
    // threshold and none saturated: their (vectorised) maximum says so, and they are not
    // looked at again.
    let threshold_floor = whole_adu_below(threshold_adu);
    let mut peak_adu = 0u16;
    let mut saturated = 0u32;
    let mut above = Sums::default();
    let mut row_weighted = Sums::default();
    for (row, samples) in image.rows_of(rect) {
        let row_peak: u16 = samples.iter().copied().max().unwrap_or_default().into();
        peak_adu = peak_adu.max(row_peak);
        if row_peak <= threshold_floor && row_peak < saturation {
            continue;
        }
        if row_peak >= saturation {
            let count = samples
                .iter()
                .filter(|&&sample| sample.into() >= saturation)
                .count();
            // At most a row of a window (≤ 65 samples): the count fits.
            saturated += u32::try_from(count).unwrap_or(u32::MAX);
        }
        let mut row_sums = Sums::default();
        let mut take = |offset: usize, sample: S| {
            let value: u16 = sample.into();
            if value > threshold_floor {
                row_sums.count += 1;
                row_sums.value += u64::from(value);
                row_sums.value_col += u64::from(value) * offset as u64;
                row_sums.col += offset as u64;
            }
        };
        // Four samples a step: most are below the threshold, and the loop's own work is then
        // shared by four compares.
        let mut quads = samples.chunks_exact(4);
        for (index, quad) in (&mut quads).enumerate() {
            for (k, &sample) in quad.iter().enumerate() {
                take(4 * index + k, sample);
            }
        }
        let tail_start = samples.len() - quads.remainder().len();
        for (k, &sample) in quads.remainder().iter().enumerate() {
            take(tail_start + k, sample);
        }
        let row_offset = (row - rect.row) as u64;
        above.add(&row_sums, 1);
        row_weighted.add(&row_sums, row_offset);
    }
    // Exact integers below 2⁵³ (a 65 × 65 window of 16-bit samples sums to < 2⁴⁰).
    let energy_adu = above.value as f64 - above.count as f64 * threshold_adu;
    let (du, dv) = if energy_adu > 0.0 {
        (
            (above.value_col as f64 - above.col as f64 * threshold_adu) / energy_adu,
            (row_weighted.value as f64 - row_weighted.count as f64 * threshold_adu) / energy_adu,
        )
    } else {
        (
            rect.width.saturating_sub(1) as f64 / 2.0,
            rect.height.saturating_sub(1) as f64 / 2.0,
        )
    };
    Moments {
        u: rect.col as f64 + du,
        v: rect.row as f64 + dv,
        energy_adu: energy_adu.max(0.0),
        peak_adu,
        // At most 65² samples: the count fits.
        pixels_above: u32::try_from(above.count).unwrap_or(u32::MAX),
        saturated,
    }
}

/// Integer sums over the samples above the threshold of a window (or one row of it), columns
/// counted from the window's first.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    /// How many samples.
    count: u64,
    /// `Σ I`.
    value: u64,
    /// `Σ I · col`.
    value_col: u64,
    /// `Σ col`.
    col: u64,
}

impl Sums {
    /// Adds `weight ×` another's sums.
    fn add(&mut self, other: &Self, weight: u64) {
        self.count += weight * other.count;
        self.value += weight * other.value;
        self.value_col += weight * other.value_col;
        self.col += weight * other.col;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(frame: &[u16], width: usize, height: usize) -> ImageView<'_, u16> {
        match ImageView::new(frame, width, height, width) {
            Ok(view) => view,
            Err(error) => panic!("valid view: {error}"),
        }
    }

    #[test]
    fn core_prefers_a_blob_to_a_brighter_hot_pixel() {
        let mut frame = [10u16; 12 * 6];
        frame[2 * 12 + 2] = 200; // hot pixel: 3×3 sum 280
        for (col, row, value) in [(8, 3, 60), (9, 3, 60), (8, 2, 50), (9, 2, 50)] {
            frame[row * 12 + col] = value; // blob: 3×3 sum up to 270
        }
        frame[4 * 12 + 8] = 40;
        let image = view(&frame, 12, 6);
        let search = WindowRect {
            col: 0,
            row: 0,
            width: 12,
            height: 6,
        };
        let (col, row) = brightest_core_place(&image, search);
        assert!((8..=9).contains(&col) && (2..=3).contains(&row));
        let core = core_at(&image, col, row, 20.0);
        assert!(core.pixels_above >= 4);
        assert_eq!(core_at(&image, 2, 2, 20.0).pixels_above, 1);
    }

    #[test]
    fn moments_weigh_each_pixel_by_its_excess_over_the_threshold() {
        let mut frame = [5u16; 7 * 7];
        frame[3 * 7 + 2] = 15; // weight 10 at (2, 3)
        frame[3 * 7 + 3] = 35; // weight 30 at (3, 3)
        frame[6 * 7 + 6] = u16::MAX; // saturated
        let image = view(&frame, 7, 7);
        let rect = WindowRect {
            col: 1,
            row: 1,
            width: 6,
            height: 6,
        };
        let moments = thresholded_moments(&image, rect, 5.0);
        let saturated_weight = f64::from(u16::MAX - 5);
        let energy = 40.0 + saturated_weight;
        let u = (2.0 * 10.0 + 3.0 * 30.0 + 6.0 * saturated_weight) / energy;
        let v = (3.0 * 40.0 + 6.0 * saturated_weight) / energy;
        assert!((moments.u - u).abs() < 1e-12 && (moments.v - v).abs() < 1e-12);
        assert!((moments.energy_adu - energy).abs() < 1e-9);
        assert_eq!(
            (moments.pixels_above, moments.saturated, moments.peak_adu),
            (3, 1, u16::MAX)
        );
    }
}
