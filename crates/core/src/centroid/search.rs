//! The one streaming pass over the frame that finds where spots may be.
//!
//! Each column is eroded by vertical pairs, `e(row) = min(I(row), I(row + 1))`, and the maximum
//! of `e` over each block of [`BLOCK_PX`] × [`BLOCK_PX`] pixels is that block's level. An isolated
//! hot pixel does not survive the erosion (its neighbour is background), while any spot wider
//! than a pixel does (σ ≥ 0.6 px keeps at least half its peak). The brightest blocks are kept as
//! [`Candidate`]s for the window stage to confirm.
//!
//! The pass walks each band of [`BLOCK_PX`] rows once (with the row below it, which its last
//! pairs reach), in strips of up to [`STRIP_PX`] columns: one loop over the columns takes the
//! eroded maximum over the band's eight pairs — aligned loads of nine rows, each read once, and
//! element-wise `min`/`max` that the compiler vectorises — and only a band whose maximum can
//! enter the candidate list is reduced to block maxima. One strip-wide buffer (2 KiB for `u16`)
//! is the only state.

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
    /// The block's pixels in a `width` × `height` image, with the one row below it that its
    /// last pairs reach.
    pub(crate) fn rect(&self, width: usize, height: usize) -> WindowRect {
        let col = self.block_col * BLOCK_PX;
        let row = self.block_row * BLOCK_PX;
        WindowRect {
            col,
            row,
            width: BLOCK_PX.min(width.saturating_sub(col)),
            height: (BLOCK_PX + 1).min(height.saturating_sub(row)),
        }
    }
}

/// The [`MAX_CANDIDATES`] brightest blocks seen so far. Blocks are not merged: one wide spot may
/// hold several entries (up to 16 for σ = 3 px), which the window stage recognises as inside the
/// spot's window, so merging could only hide a second spot next to the first.
///
/// Until the list is full, entering is an append; from then on the list is a binary min-heap
/// (the weakest at the root), and a brighter block replaces the root and sinks to its place in
/// at most `log₂ 32 = 5` steps. Iterating ([`Candidates::into_iter`]) yields the kept blocks
/// brightest first and, among equal levels, in the order they were offered.
#[derive(Debug)]
pub(crate) struct Candidates {
    /// One key per kept block, `level · 2³² + (2³² − 1 − arrival)`: the largest key is the
    /// brightest block and, of equal levels, the first offered; the smallest is the weakest and
    /// the last offered. A min-heap once `len == MAX_CANDIDATES`.
    keys: [u64; MAX_CANDIDATES],
    /// (block column, block row) of each key.
    places: [(usize, usize); MAX_CANDIDATES],
    len: usize,
    /// Blocks taken so far (saturating; only the order of ties depends on it).
    arrivals: u32,
    /// A block must beat this level to enter: the weakest kept level once the list is full,
    /// else 0 (so an all-zero frame yields no candidate).
    floor: u16,
}

impl Candidates {
    pub(crate) fn new() -> Self {
        Self {
            keys: [0; MAX_CANDIDATES],
            places: [(0, 0); MAX_CANDIDATES],
            len: 0,
            arrivals: 0,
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
            self.insert(level, (block_col, block_row));
        }
    }

    /// Keeps a block brighter than the floor, in place of the weakest once the list is full.
    fn insert(&mut self, level: u16, place: (usize, usize)) {
        let key = (u64::from(level) << 32) | u64::from(u32::MAX - self.arrivals);
        self.arrivals = self.arrivals.saturating_add(1);
        if self.len < MAX_CANDIDATES {
            self.keys[self.len] = key;
            self.places[self.len] = place;
            self.len += 1;
            if self.len < MAX_CANDIDATES {
                return;
            }
            for parent in (0..MAX_CANDIDATES / 2).rev() {
                self.sink(parent);
            }
        } else {
            // The new key is larger than the root's: its level is above the floor.
            self.keys[0] = key;
            self.places[0] = place;
            self.sink(0);
        }
        self.floor = level_of(self.keys[0]);
    }

    /// Moves the key at `slot` down the (full) heap until no child is smaller.
    fn sink(&mut self, mut slot: usize) {
        loop {
            let left = 2 * slot + 1;
            let Some(&left_key) = self.keys.get(left) else {
                return;
            };
            let (child, child_key) = match self.keys.get(left + 1) {
                Some(&right_key) if right_key < left_key => (left + 1, right_key),
                _ => (left, left_key),
            };
            if child_key >= self.keys[slot] {
                return;
            }
            self.keys.swap(slot, child);
            self.places.swap(slot, child);
            slot = child;
        }
    }
}

impl IntoIterator for Candidates {
    type Item = Candidate;
    type IntoIter = BrightestFirst;

    /// The kept blocks, brightest first.
    fn into_iter(self) -> BrightestFirst {
        BrightestFirst(self)
    }
}

/// The kept candidates, taken brightest first: the window stage usually stops after a few, so
/// each step picks the largest key left rather than sorting them all.
#[derive(Debug)]
pub(crate) struct BrightestFirst(Candidates);

impl Iterator for BrightestFirst {
    type Item = Candidate;

    /// The brightest block not yet yielded.
    fn next(&mut self) -> Option<Candidate> {
        let list = &mut self.0;
        let kept = list.keys.get(..list.len)?;
        let (slot, &key) = kept.iter().enumerate().max_by_key(|&(_, &key)| key)?;
        let (block_col, block_row) = list.places[slot];
        // Fill the hole with the last kept block (no block is offered any more).
        list.len -= 1;
        list.keys[slot] = list.keys[list.len];
        list.places[slot] = list.places[list.len];
        Some(Candidate {
            level: level_of(key),
            block_col,
            block_row,
        })
    }
}

/// The block level held in a key's upper half.
fn level_of(key: u64) -> u16 {
    // The upper half was a `u16` level.
    u16::try_from(key >> 32).unwrap_or(u16::MAX)
}

/// Runs the streaming pass over the whole of `image` and returns the brightest places.
pub(crate) fn search<S: Sample>(image: &ImageView<'_, S>) -> Candidates {
    let mut candidates = Candidates::new();
    let mut levels = [S::default(); STRIP_PX];
    for strip_start in (0..image.width()).step_by(STRIP_PX) {
        let len = (image.width() - strip_start).min(STRIP_PX);
        let levels = &mut levels[..len];
        for band_start in (0..image.height()).step_by(BLOCK_PX) {
            // The band's rows and the one below it: pairs (row, row + 1) exist for
            // row < height − 1.
            let mut rows: [&[S]; BLOCK_PX + 1] = [&[]; BLOCK_PX + 1];
            let band = WindowRect {
                col: strip_start,
                row: band_start,
                width: len,
                height: BLOCK_PX + 1,
            };
            let mut row_count = 0;
            for (slot, (_, samples)) in rows.iter_mut().zip(image.rows_of(band)) {
                *slot = samples;
                row_count += 1;
            }
            if row_count == BLOCK_PX + 1 {
                erode_band(levels, &rows);
            } else {
                levels.fill(S::default());
                for pair in rows[..row_count].windows(2) {
                    erode_max_into(levels, pair[0], pair[1]);
                }
            }
            let band_max = levels.iter().copied().fold(S::default(), S::max);
            if !candidates.would_take(band_max.into()) {
                continue;
            }
            let block_row = band_start / BLOCK_PX;
            let first_block_col = strip_start / BLOCK_PX;
            let mut blocks = levels.chunks_exact(BLOCK_PX);
            for (index, block) in (&mut blocks).enumerate() {
                candidates.offer(block_max(block).into(), first_block_col + index, block_row);
            }
            let last = blocks.remainder();
            if !last.is_empty() {
                let index = len / BLOCK_PX;
                candidates.offer(block_max(last).into(), first_block_col + index, block_row);
            }
        }
    }
    candidates
}

/// `out[i] = max over the band's eight pairs of min(rows[k][i], rows[k + 1][i])` for a full
/// band (its [`BLOCK_PX`] rows and the one below), in one pass over the columns: each row is
/// loaded once, the running maximum stays in registers, and the compiler vectorises across
/// columns. Every row holds `out.len()` samples.
#[inline]
fn erode_band<S: Sample>(out: &mut [S], rows: &[&[S]; BLOCK_PX + 1]) {
    let len = out.len();
    let [r0, r1, r2, r3, r4, r5, r6, r7, r8] = rows;
    // Slices of exactly `len` samples, so the loop below has no bounds checks and vectorises.
    let (Some(r0), Some(r1), Some(r2), Some(r3), Some(r4), Some(r5), Some(r6), Some(r7), Some(r8)) = (
        r0.get(..len),
        r1.get(..len),
        r2.get(..len),
        r3.get(..len),
        r4.get(..len),
        r5.get(..len),
        r6.get(..len),
        r7.get(..len),
        r8.get(..len),
    ) else {
        return;
    };
    for (i, out) in out.iter_mut().enumerate() {
        let (a0, a1, a2, a3, a4) = (r0[i], r1[i], r2[i], r3[i], r4[i]);
        let (a5, a6, a7, a8) = (r5[i], r6[i], r7[i], r8[i]);
        let upper = a0.min(a1).max(a1.min(a2)).max(a2.min(a3).max(a3.min(a4)));
        let lower = a4.min(a5).max(a5.min(a6)).max(a6.min(a7).max(a7.min(a8)));
        *out = upper.max(lower);
    }
}

/// `out[i] = max(out[i], min(upper[i], lower[i]))`: one more vertical pair, for the last,
/// short band of a frame. Both rows hold `out.len()` samples.
#[inline]
fn erode_max_into<S: Sample>(out: &mut [S], upper: &[S], lower: &[S]) {
    for ((out, &a), &b) in out.iter_mut().zip(upper).zip(lower) {
        *out = (*out).max(a.min(b));
    }
}

/// The largest of a block's (at most [`BLOCK_PX`]) column levels.
#[inline]
fn block_max<S: Sample>(levels: &[S]) -> S {
    levels.iter().copied().fold(S::default(), S::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Candidates {
        /// Every candidate, in the order the iteration yields them, and how many there are.
        fn drain_all(self) -> ([Candidate; MAX_CANDIDATES], usize) {
            let mut all = [Candidate::default(); MAX_CANDIDATES];
            let mut len = 0;
            for (slot, candidate) in all.iter_mut().zip(self) {
                *slot = candidate;
                len += 1;
            }
            (all, len)
        }
    }

    #[test]
    fn full_list_keeps_the_brightest_blocks() {
        let mut candidates = Candidates::new();
        for i in 0..(2 * MAX_CANDIDATES) {
            candidates.offer(u16::try_from(i + 1).unwrap_or(u16::MAX), i, 0);
        }
        let (sorted, len) = candidates.drain_all();
        assert_eq!(len, MAX_CANDIDATES);
        let levels: [u16; MAX_CANDIDATES] = core::array::from_fn(|i| sorted[i].level);
        let expected: [u16; MAX_CANDIDATES] =
            core::array::from_fn(|i| u16::try_from(2 * MAX_CANDIDATES - i).unwrap_or(0));
        assert_eq!(levels, expected);
    }

    #[test]
    fn equal_levels_keep_the_order_offered() {
        let mut candidates = Candidates::new();
        for (level, col) in [(5, 0), (9, 1), (5, 2), (9, 3), (7, 4), (5, 5)] {
            candidates.offer(level, col, 0);
        }
        let (sorted, len) = candidates.drain_all();
        let order: [(u16, usize); 6] =
            core::array::from_fn(|i| (sorted[i].level, sorted[i].block_col));
        assert_eq!(len, 6);
        assert_eq!(order, [(9, 1), (9, 3), (7, 4), (5, 0), (5, 2), (5, 5)]);
    }

    #[test]
    fn full_list_drops_the_weakest_and_the_last_offered_of_a_tie() {
        let mut candidates = Candidates::new();
        for col in 0..MAX_CANDIDATES {
            candidates.offer(10, col, 0);
        }
        // Not above the floor: ignored. Above it: enters first, and the last 10 leaves.
        candidates.offer(10, 99, 0);
        candidates.offer(11, 100, 0);
        let (sorted, len) = candidates.drain_all();
        assert_eq!(len, MAX_CANDIDATES);
        assert_eq!((sorted[0].level, sorted[0].block_col), (11, 100));
        let rest: [usize; MAX_CANDIDATES - 1] = core::array::from_fn(|i| sorted[i + 1].block_col);
        let expected: [usize; MAX_CANDIDATES - 1] = core::array::from_fn(|i| i);
        assert_eq!(rest, expected);
    }

    #[test]
    fn hot_pixel_does_not_survive_erosion_but_a_pair_does() {
        let mut frame = [10u8; 32 * 16];
        frame[3 * 32 + 5] = 250; // isolated hot pixel in block (0, 0)
        frame[6 * 32 + 12] = 240; // a horizontal pair in block (1, 0): not a vertical one
        frame[6 * 32 + 13] = 240;
        frame[11 * 32 + 20] = 200; // two vertically adjacent bright pixels in block (2, 1)
        frame[12 * 32 + 20] = 190;
        let Ok(image) = ImageView::new(&frame, 32, 16, 32) else {
            panic!("valid view");
        };
        let (sorted, len) = search(&image).drain_all();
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
        assert_eq!(search(&image).drain_all().1, 0);
    }

    #[test]
    fn pairs_at_strip_and_band_seams_and_in_the_last_band_are_seen() {
        // Width 1100: strips of 1024 and 76 columns. Height 20: bands of 8, 8 and 4 rows.
        let (width, height) = (1100, 20);
        let mut frame = [0u8; 1100 * 20];
        let mut set = |col: usize, row: usize, value: u8| frame[row * width + col] = value;
        set(1023, 3, 90); // last column of the first strip
        set(1023, 4, 90);
        set(1024, 7, 60); // first column of the second strip, a pair across two bands
        set(1024, 8, 60);
        set(1095, 18, 30); // the last, short band
        set(1095, 19, 30);
        set(500, 19, 200); // the last row has no row below: no pair
        let Ok(image) = ImageView::new(&frame, width, height, width) else {
            panic!("valid view");
        };
        let (sorted, len) = search(&image).drain_all();
        assert_eq!(len, 3);
        let found: [(u16, usize, usize); 3] =
            core::array::from_fn(|i| (sorted[i].level, sorted[i].block_col, sorted[i].block_row));
        assert_eq!(found, [(90, 127, 0), (60, 128, 0), (30, 136, 2)]);
    }
}
