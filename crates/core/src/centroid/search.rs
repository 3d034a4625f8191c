//! The one streaming pass over the frame that finds where spots may be.
//!
//! Each row is eroded horizontally by pairs, `e(col) = min(I(col), I(col + 1))`, and the maximum
//! of `e` over each block of [`BLOCK_PX`] × [`BLOCK_PX`] pixels is that block's level. An isolated
//! hot pixel does not survive the erosion (its neighbour is background), while any spot wider
//! than a pixel does (σ ≥ 0.6 px keeps at least half its peak). The brightest blocks are kept as
//! [`Candidate`]s for the window stage to confirm.
//!
//! The pass walks each band of [`BLOCK_PX`] rows once, in strips of up to [`STRIP_PX`] columns:
//! one loop over the columns takes the eroded maximum over the band's eight rows, three shifted
//! passes turn it into block maxima, and a band whose best block cannot enter the candidate list
//! is skipped. Every sample is read once, by element-wise `min`/`max` loops that the compiler
//! vectorises; two strip-wide buffers (2 × 2 KiB for `u16`) are the only state.

use super::image::{ImageView, Sample, WindowRect};

/// Side of a search block, px.
pub(crate) const BLOCK_PX: usize = 8;
/// Columns per strip of the pass.
const STRIP_PX: usize = 1024;
/// Most candidates kept; of a frame with more bright blocks, only the brightest are looked at.
pub(crate) const MAX_CANDIDATES: usize = 32;

/// A block whose eroded maximum is among the brightest of the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Candidate {
    /// Maximum of the pair-eroded samples in the block, ADU.
    pub level: u16,
    /// Block column (the block starts at pixel column `BLOCK_PX · block_col`).
    pub block_col: usize,
    /// Block row.
    pub block_row: usize,
}

impl Candidate {
    /// The block's pixels in a `width` × `height` image, with the one column past it that its
    /// last pairs reach.
    pub(crate) fn rect(&self, width: usize, height: usize) -> WindowRect {
        let col = self.block_col * BLOCK_PX;
        let row = self.block_row * BLOCK_PX;
        WindowRect {
            col,
            row,
            width: (BLOCK_PX + 1).min(width.saturating_sub(col)),
            height: BLOCK_PX.min(height.saturating_sub(row)),
        }
    }
}

/// The [`MAX_CANDIDATES`] brightest blocks seen so far. Blocks are not merged: one wide spot may
/// hold several entries (up to 16 for σ = 3 px), which the window stage recognises as inside the
/// spot's window, so merging could only hide a second spot next to the first.
#[derive(Debug)]
pub(crate) struct Candidates {
    items: [Candidate; MAX_CANDIDATES],
    len: usize,
    /// A block must beat this level to enter: the weakest kept level once the list is full,
    /// else 0 (so an all-zero frame yields no candidate).
    floor: u16,
}

impl Candidates {
    pub(crate) fn new() -> Self {
        Self {
            items: [Candidate::default(); MAX_CANDIDATES],
            len: 0,
            floor: 0,
        }
    }

    /// Whether a block of `level` would enter the list.
    #[inline]
    pub(crate) fn would_take(&self, level: u16) -> bool {
        level > self.floor
    }

    /// Offers a block; cheap when the block is not brighter than the weakest kept one.
    #[inline]
    pub(crate) fn offer(&mut self, level: u16, block_col: usize, block_row: usize) {
        if self.would_take(level) {
            self.insert(Candidate {
                level,
                block_col,
                block_row,
            });
        }
    }

    fn insert(&mut self, entry: Candidate) {
        if self.len < MAX_CANDIDATES {
            self.items[self.len] = entry;
            self.len += 1;
        } else if let Some(weakest) = self.items.iter_mut().min_by_key(|c| c.level) {
            *weakest = entry;
        }
        if self.len == MAX_CANDIDATES {
            self.floor = self.items.iter().map(|c| c.level).min().unwrap_or(0);
        }
    }

    /// The kept candidates, brightest first.
    pub(crate) fn into_sorted(mut self) -> ([Candidate; MAX_CANDIDATES], usize) {
        self.items[..self.len].sort_unstable_by_key(|c| core::cmp::Reverse(c.level));
        (self.items, self.len)
    }
}

/// Runs the streaming pass over the whole of `image` and returns the brightest places.
pub(crate) fn search<S: Sample>(image: &ImageView<'_, S>) -> Candidates {
    let mut candidates = Candidates::new();
    // Pairs (col, col + 1) exist for col < width − 1.
    let pair_cols = image.width().saturating_sub(1);
    let mut levels = [S::default(); STRIP_PX];
    let mut scratch = [S::default(); STRIP_PX];
    for strip_start in (0..pair_cols).step_by(STRIP_PX) {
        let len = (pair_cols - strip_start).min(STRIP_PX);
        let (levels, scratch) = (&mut levels[..len], &mut scratch[..len]);
        for band_start in (0..image.height()).step_by(BLOCK_PX) {
            let mut band: [&[S]; BLOCK_PX] = [&[]; BLOCK_PX];
            let mut band_rows = 0;
            for (slot, row) in band.iter_mut().zip(band_start..image.height()) {
                // The view proved every row below the height holds `width` samples.
                *slot = image.row(row).unwrap_or(&[]);
                band_rows += 1;
            }
            if band_rows == BLOCK_PX {
                erode_band(levels, &band, strip_start);
            } else {
                levels.fill(S::default());
                for row in &band[..band_rows] {
                    erode_max_into(levels, row, strip_start);
                }
            }
            let block_max = block_maxima(levels, scratch);
            let band_max = block_max.iter().copied().fold(S::default(), S::max);
            if !candidates.would_take(band_max.into()) {
                continue;
            }
            let block_row = band_start / BLOCK_PX;
            for (index, &level) in block_max.iter().step_by(BLOCK_PX).enumerate() {
                candidates.offer(level.into(), strip_start / BLOCK_PX + index, block_row);
            }
        }
    }
    candidates
}

/// `out[i] = max over the band's rows of min(row[col + i], row[col + i + 1])` for a full band
/// of [`BLOCK_PX`] rows, in one pass over the columns (the compiler keeps the running maximum in
/// registers and vectorises across columns). The pairs lie inside the rows:
/// `col + out.len() ≤ width − 1`.
#[inline]
fn erode_band<S: Sample>(out: &mut [S], band: &[&[S]; BLOCK_PX], col: usize) {
    let len = out.len();
    let mut rows: [&[S]; BLOCK_PX] = [&[]; BLOCK_PX];
    for (row, samples) in rows.iter_mut().zip(band) {
        let Some(samples) = samples.get(col..col + len + 1) else {
            return;
        };
        *row = samples;
    }
    let [r0, r1, r2, r3, r4, r5, r6, r7] = rows;
    let (r0, r1, r2, r3) = (&r0[..=len], &r1[..=len], &r2[..=len], &r3[..=len]);
    let (r4, r5, r6, r7) = (&r4[..=len], &r5[..=len], &r6[..=len], &r7[..=len]);
    for (i, out) in out.iter_mut().enumerate() {
        let upper = r0[i].min(r0[i + 1]).max(r1[i].min(r1[i + 1]));
        let upper = upper.max(r2[i].min(r2[i + 1])).max(r3[i].min(r3[i + 1]));
        let lower = r4[i].min(r4[i + 1]).max(r5[i].min(r5[i + 1]));
        let lower = lower.max(r6[i].min(r6[i + 1])).max(r7[i].min(r7[i + 1]));
        *out = upper.max(lower);
    }
}

/// `out[i] = max(out[i], min(row[col + i], row[col + i + 1]))` for the `out.len()` pairs from
/// column `col` (they lie inside the row: `col + out.len() ≤ width − 1`). Used for the last,
/// short band of a frame.
#[inline]
fn erode_max_into<S: Sample>(out: &mut [S], row: &[S], col: usize) {
    let len = out.len();
    let (Some(left), Some(right)) = (row.get(col..col + len), row.get(col + 1..col + 1 + len))
    else {
        return;
    };
    for ((out, &l), &r) in out.iter_mut().zip(left).zip(right) {
        *out = (*out).max(l.min(r));
    }
}

/// Sliding maxima over 2, 4 and 8 columns (vector-friendly shifted passes between the two
/// buffers): element `BLOCK_PX · j` of the result is the maximum of block `j` of `levels`.
fn block_maxima<'a, S: Sample>(levels: &'a mut [S], scratch: &'a mut [S]) -> &'a [S] {
    sliding_max(levels, scratch, 1);
    sliding_max(scratch, levels, 2);
    sliding_max(levels, scratch, 4);
    scratch
}

/// `to[i] = max(from[i], from[i + shift])`, or `from[i]` where `i + shift` is past the end.
#[inline]
fn sliding_max<S: Sample>(from: &[S], to: &mut [S], shift: usize) {
    let split = from.len().saturating_sub(shift);
    let (head, tail) = to.split_at_mut(split);
    for ((to, &here), &ahead) in head
        .iter_mut()
        .zip(from)
        .zip(&from[shift.min(from.len())..])
    {
        *to = here.max(ahead);
    }
    tail.copy_from_slice(&from[split..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_list_keeps_the_brightest_blocks() {
        let mut candidates = Candidates::new();
        for i in 0..(2 * MAX_CANDIDATES) {
            candidates.offer(u16::try_from(i + 1).unwrap_or(u16::MAX), i, 0);
        }
        let (sorted, len) = candidates.into_sorted();
        assert_eq!(len, MAX_CANDIDATES);
        let levels: [u16; MAX_CANDIDATES] = core::array::from_fn(|i| sorted[i].level);
        let expected: [u16; MAX_CANDIDATES] =
            core::array::from_fn(|i| u16::try_from(2 * MAX_CANDIDATES - i).unwrap_or(0));
        assert_eq!(levels, expected);
    }

    #[test]
    fn hot_pixel_does_not_survive_erosion_but_a_pair_does() {
        let mut frame = [10u8; 32 * 16];
        frame[3 * 32 + 5] = 250; // isolated hot pixel in block (0, 0)
        frame[11 * 32 + 20] = 200; // two adjacent bright pixels in block (2, 1)
        frame[11 * 32 + 21] = 190;
        let Ok(image) = ImageView::new(&frame, 32, 16, 32) else {
            panic!("valid view");
        };
        let (sorted, len) = search(&image).into_sorted();
        assert!(len > 0);
        assert_eq!(
            sorted[0],
            Candidate {
                level: 190,
                block_col: 2,
                block_row: 1
            }
        );
        assert!(sorted[1..len].iter().all(|c| c.level == 10));
    }

    #[test]
    fn all_zero_frame_has_no_candidate() {
        let frame = [0u16; 40 * 40];
        let Ok(image) = ImageView::new(&frame, 40, 40, 40) else {
            panic!("valid view");
        };
        assert_eq!(search(&image).into_sorted().1, 0);
    }

    #[test]
    fn pairs_at_chunk_seams_and_in_the_tail_are_seen() {
        // Width 1100: 34 full chunks of 32 pairs (0..1088) and a tail of 11. Pairs at a chunk
        // seam (1023, 1024) / (1024, 1025) and in the tail (1095, 1096) are all seen.
        let width = 1100;
        let mut frame = [0u8; 1100 * 16];
        frame[1023] = 90;
        frame[1024] = 90;
        frame[width + 1025] = 60;
        frame[width + 1026] = 60;
        frame[1095] = 30;
        frame[1096] = 30;
        let Ok(image) = ImageView::new(&frame, width, 16, width) else {
            panic!("valid view");
        };
        let (sorted, len) = search(&image).into_sorted();
        assert_eq!(len, 3);
        assert_eq!((sorted[0].level, sorted[0].block_col), (90, 127));
        assert_eq!((sorted[1].level, sorted[1].block_col), (60, 128));
        assert_eq!((sorted[2].level, sorted[2].block_col), (30, 136));
    }
}
