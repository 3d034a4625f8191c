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
/// Entering is an append to a buffer of twice the list's length. Only when the buffer is full
/// does it keep its [`MAX_CANDIDATES`] largest keys (in the order they came) and raise the floor
/// to the weakest of them, so a block costs a compare, and an append while it beats the floor
/// (the 64 blocks of a 64 × 64 window are appends alone). The buffer always holds the brightest
/// [`MAX_CANDIDATES`] of all blocks offered: a block left out was at or below a floor that as
/// many brighter, earlier blocks had set. [`Candidates::brightest_first`] yields those,
/// brightest first and, among equal levels, in the order offered.
#[derive(Debug)]
pub(crate) struct Candidates {
    /// The key of the block in each slot: its level times 256 plus `255 − slot`, so the largest
    /// key is the brightest block and, of equal levels, the first offered (slots follow the
    /// order blocks came in); 0 in a slot already yielded. Slots at and past `len` are unused.
    keys: [u32; BUFFER],
    /// (block column, block row) of the block in each slot.
    places: [(usize, usize); BUFFER],
    len: usize,
    /// A block must beat this level to enter: the weakest kept level since the buffer was
    /// last cut, else 0 (so an all-zero frame yields no candidate, and no key is 0).
    floor: u16,
}

/// Slots of the buffer.
const BUFFER: usize = 2 * MAX_CANDIDATES;
/// Bits of a key below the level.
const SLOT_BITS: u32 = 8;
/// The slot bits of a key: `255 − slot`.
const SLOT_MASK: u32 = (1 << SLOT_BITS) - 1;
const _: () = assert!(BUFFER <= SLOT_MASK as usize + 1);

impl Candidates {
    pub(crate) fn new() -> Self {
        Self {
            keys: [0; BUFFER],
            places: [(0, 0); BUFFER],
            len: 0,
            floor: 0,
        }
    }

    /// Whether a block of `level` would enter the list.
    #[inline]
    pub(crate) fn would_take(&self, level: u16) -> bool {
        level > self.floor
    }

    /// Offers a block; a compare when the block is not brighter than the floor.
    #[inline]
    pub(crate) fn offer(&mut self, level: u16, block_col: usize, block_row: usize) {
        if !self.would_take(level) {
            return;
        }
        if self.len == BUFFER {
            self.keep_brightest();
            if !self.would_take(level) {
                return;
            }
        }
        let slot = self.len;
        if let (Some(key), Some(place)) = (self.keys.get_mut(slot), self.places.get_mut(slot)) {
            *key = key_of(level, slot);
            *place = (block_col, block_row);
            self.len += 1;
        }
    }

    /// Cuts the full buffer to its [`MAX_CANDIDATES`] largest keys, moved to the first slots in
    /// the order they came, and raises the floor to the weakest kept level.
    #[cold]
    #[inline(never)]
    fn keep_brightest(&mut self) {
        let mut keys = self.keys;
        let (_, &mut weakest, _) = keys.select_nth_unstable_by(MAX_CANDIDATES - 1, |a, b| b.cmp(a));
        self.floor = level_of(weakest);
        // Keys differ, so exactly MAX_CANDIDATES are at least the weakest kept; a slot only
        // moves down, onto one already read (`kept ≤ slot < len ≤ BUFFER`: in bounds).
        let mut kept = 0;
        for slot in 0..self.len {
            let key = self.keys[slot];
            if key >= weakest {
                self.keys[kept] = key_of(level_of(key), kept);
                self.places[kept] = self.places[slot];
                kept += 1;
            }
        }
        self.len = kept;
    }

    /// The brightest [`MAX_CANDIDATES`] blocks, brightest first.
    pub(crate) fn brightest_first(&mut self) -> BrightestFirst<'_> {
        BrightestFirst {
            list: self,
            left: MAX_CANDIDATES,
        }
    }

    /// The block a key names.
    fn candidate(&self, key: u32) -> Candidate {
        let (block_col, block_row) = self.places.get(slot_of(key)).copied().unwrap_or_default();
        Candidate {
            level: level_of(key),
            block_col,
            block_row,
        }
    }
}

/// The brightest [`MAX_CANDIDATES`] buffered blocks, taken brightest first: the window stage
/// usually stops after one, so each step picks the largest key left rather than sorting them
/// all, and [`BrightestFirst::brighter_than`] hands over the rest above a level at once.
#[derive(Debug)]
pub(crate) struct BrightestFirst<'a> {
    list: &'a mut Candidates,
    /// How many more may be yielded.
    left: usize,
}

impl Iterator for BrightestFirst<'_> {
    type Item = Candidate;

    /// The brightest block not yet yielded.
    fn next(&mut self) -> Option<Candidate> {
        self.left = self.left.checked_sub(1)?;
        let list = &mut *self.list;
        let keys = list.keys.get_mut(..list.len)?;
        // A maximum over plain integers (it vectorises); the key says its slot.
        let key = keys.iter().copied().max().filter(|&key| key > 0)?;
        let candidate = list.candidate(key);
        if let Some(yielded) = list.keys.get_mut(slot_of(key)) {
            *yielded = 0;
        }
        Some(candidate)
    }
}

impl<'a> BrightestFirst<'a> {
    /// The blocks still to be yielded whose level is above `level`, brightest first: one pass
    /// picks them and a sort orders just those (after the spot, usually only the spot's other
    /// blocks and none of the background's), so each step is a read, not a search.
    pub(crate) fn brighter_than(self, level: u16) -> impl Iterator<Item = Candidate> + 'a {
        let list = self.list;
        // Every key of a level above `level` exceeds this one.
        let bound = key_of(level, 0);
        let mut picked = [0u32; BUFFER];
        let mut count = 0;
        // Branch-free: every key is written, and the next one over it unless it is picked
        // (`count` ≤ the key's index < BUFFER: in bounds).
        for &key in &list.keys[..list.len] {
            picked[count] = key;
            count += usize::from(key > bound);
        }
        let picked_keys = &mut picked[..count];
        // Insertion sort, largest first: a few keys, all different.
        for end in 1..picked_keys.len() {
            let key = picked_keys[end];
            let mut slot = end;
            while slot > 0 && picked_keys[slot - 1] < key {
                picked_keys[slot] = picked_keys[slot - 1];
                slot -= 1;
            }
            picked_keys[slot] = key;
        }
        // The brightest keys left are the ones still to be yielded.
        let count = count.min(self.left);
        let list = &*list;
        picked
            .into_iter()
            .take(count)
            .map(move |key| list.candidate(key))
    }
}

/// The key of a block of `level` in `slot` (< 256).
fn key_of(level: u16, slot: usize) -> u32 {
    (u32::from(level) << SLOT_BITS) | (SLOT_MASK - (slot as u32 & SLOT_MASK))
}

/// The slot a key names.
fn slot_of(key: u32) -> usize {
    (SLOT_MASK - (key & SLOT_MASK)) as usize
}

/// The block level of a key.
fn level_of(key: u32) -> u16 {
    // The bits above the slot's were a `u16` level.
    u16::try_from(key >> SLOT_BITS).unwrap_or(u16::MAX)
}

/// Runs the streaming pass over the whole of `image`, offering every block to `candidates`.
pub(crate) fn search<S: Sample>(image: &ImageView<'_, S>, candidates: &mut Candidates) {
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
    extern crate std;

    use super::*;

    impl Candidates {
        /// Every candidate, in the order the iteration yields them, and how many there are.
        fn drain_all(mut self) -> ([Candidate; MAX_CANDIDATES], usize) {
            let mut all = [Candidate::default(); MAX_CANDIDATES];
            let mut len = 0;
            for (slot, candidate) in all.iter_mut().zip(self.brightest_first()) {
                *slot = candidate;
                len += 1;
            }
            (all, len)
        }
    }

    fn searched<S: Sample>(image: &ImageView<'_, S>) -> Candidates {
        let mut candidates = Candidates::new();
        search(image, &mut candidates);
        candidates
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
        let (sorted, len) = searched(&image).drain_all();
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

    /// The brightest [`MAX_CANDIDATES`] of `levels` (offered as blocks 0, 1, …), brightest
    /// first and, of equal levels, first offered first: what the list must yield.
    fn brightest_by_sorting(levels: &[u16]) -> std::vec::Vec<(u16, usize)> {
        let mut all: std::vec::Vec<(u16, usize)> = levels
            .iter()
            .enumerate()
            .filter(|&(_, &level)| level > 0)
            .map(|(col, &level)| (level, col))
            .collect();
        all.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        all.truncate(MAX_CANDIDATES);
        all
    }

    proptest::proptest! {
        /// However many blocks are offered and however often the buffer is cut, the list
        /// yields exactly the brightest, in order; and after `taken` have been yielded, the
        /// rest above a level are the next ones of that order.
        #[test]
        fn list_yields_the_brightest_in_order(
            levels in proptest::collection::vec(0u16..40, 0..600),
            taken in 0usize..4,
            above in 0u16..40,
        ) {
            let expected = brightest_by_sorting(&levels);
            let mut candidates = Candidates::new();
            for (col, &level) in levels.iter().enumerate() {
                candidates.offer(level, col, 7);
            }
            let mut brightest = candidates.brightest_first();
            let mut yielded = std::vec::Vec::new();
            for candidate in brightest.by_ref().take(taken) {
                yielded.push((candidate.level, candidate.block_col));
            }
            let rest: std::vec::Vec<(u16, usize)> = brightest
                .brighter_than(above)
                .map(|candidate| (candidate.level, candidate.block_col))
                .collect();
            let first = expected.len().min(taken);
            proptest::prop_assert_eq!(&yielded[..], &expected[..first]);
            let expected_rest: std::vec::Vec<(u16, usize)> =
                expected[first..].iter().copied().filter(|&(level, _)| level > above).collect();
            proptest::prop_assert_eq!(rest, expected_rest);
        }
    }

    #[test]
    fn all_zero_frame_has_no_candidate() {
        let frame = [0u16; 40 * 40];
        let Ok(image) = ImageView::new(&frame, 40, 40, 40) else {
            panic!("valid view");
        };
        assert_eq!(searched(&image).drain_all().1, 0);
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
        let (sorted, len) = searched(&image).drain_all();
        assert_eq!(len, 3);
        let found: [(u16, usize, usize); 3] =
            core::array::from_fn(|i| (sorted[i].level, sorted[i].block_col, sorted[i].block_row));
        assert_eq!(found, [(90, 127, 0), (60, 128, 0), (30, 136, 2)]);
    }
}
