//! The one streaming pass over the frame that finds where spots may be.
//!
//! Each row is eroded horizontally by pairs, `e(col) = min(I(col), I(col + 1))`, and the maximum
//! of `e` over each block of [`BLOCK_PX`] × [`BLOCK_PX`] pixels is that block's level. An isolated
//! hot pixel does not survive the erosion (its neighbour is background), while any spot wider
//! than a pixel does (σ ≥ 0.6 px keeps at least half its peak). The brightest blocks are kept as
//! [`Candidate`]s for the window stage to confirm.
//!
//! The pass reads the frame row by row in vertical strips of [`STRIP_PX`] columns, with one
//! strip-wide accumulator of vertical maxima (no allocation; 2 KiB of stack for `u16`); the inner
//! loops are element-wise `min`/`max` that the compiler vectorises.

use super::image::{ImageView, Sample, WindowRect};

/// Side of a search block, px.
pub(crate) const BLOCK_PX: usize = 8;
/// Columns per strip of the pass (a multiple of [`BLOCK_PX`]).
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

    /// Offers a block; cheap when the block is not brighter than the weakest kept one.
    #[inline]
    pub(crate) fn offer(&mut self, level: u16, block_col: usize, block_row: usize) {
        if level > self.floor {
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
    let mut vertical_max = [S::default(); STRIP_PX];
    for strip_start in (0..pair_cols).step_by(STRIP_PX) {
        let strip_end = (strip_start + STRIP_PX).min(pair_cols);
        let vertical_max = &mut vertical_max[..strip_end - strip_start];
        for block_row_start in (0..image.height()).step_by(BLOCK_PX) {
            let block_row_end = (block_row_start + BLOCK_PX).min(image.height());
            for row in block_row_start..block_row_end {
                // The view proved every row holds `width` samples; `row` is below the height.
                let Some(samples) = image.row(row) else {
                    continue;
                };
                // strip_end ≤ width − 1, so both slices lie inside the row.
                let left = &samples[strip_start..strip_end];
                let right = &samples[strip_start + 1..strip_end + 1];
                if row == block_row_start {
                    erode_into(vertical_max, left, right);
                } else {
                    erode_max_into(vertical_max, left, right);
                }
            }
            let block_row = block_row_start / BLOCK_PX;
            let first_block_col = strip_start / BLOCK_PX;
            for (index, block) in vertical_max.chunks(BLOCK_PX).enumerate() {
                let level = block.iter().copied().max().unwrap_or_default();
                candidates.offer(level.into(), first_block_col + index, block_row);
            }
        }
    }
    candidates
}

/// `out[i] = min(left[i], right[i])`.
#[inline]
fn erode_into<S: Sample>(out: &mut [S], left: &[S], right: &[S]) {
    for ((out, &l), &r) in out.iter_mut().zip(left).zip(right) {
        *out = l.min(r);
    }
}

/// `out[i] = max(out[i], min(left[i], right[i]))`.
#[inline]
fn erode_max_into<S: Sample>(out: &mut [S], left: &[S], right: &[S]) {
    for ((out, &l), &r) in out.iter_mut().zip(left).zip(right) {
        *out = (*out).max(l.min(r));
    }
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
    fn pairs_across_a_strip_seam_are_seen() {
        // Width 1100 splits into strips 0..1024 and 1024..1099; the pair (1023, 1024) belongs to
        // the first strip, the pair (1024, 1025) to the second.
        let width = 1100;
        let mut frame = [0u8; 1100 * 2];
        frame[1023] = 90;
        frame[1024] = 90;
        frame[width + 1025] = 60;
        frame[width + 1026] = 60;
        let Ok(image) = ImageView::new(&frame, width, 2, width) else {
            panic!("valid view");
        };
        let (sorted, len) = search(&image).into_sorted();
        assert_eq!(len, 2);
        assert_eq!((sorted[0].level, sorted[0].block_col), (90, 127));
        assert_eq!((sorted[1].level, sorted[1].block_col), (60, 128));
    }
}
