//! Borrowed views of 8-bit and 16-bit camera frames, and rectangles inside them.

use super::CentroidError;

pub(crate) mod sealed {
    /// Only the sample types below may implement [`super::Sample`]. The per-type kernels of the
    /// ring statistics, which run in lanes of the sample's own width, live here, out of the
    /// public API.
    pub trait Sealed: Sized {
        /// `value` clamped into the type's range.
        fn saturating_from(value: u16) -> Self;
        /// `|self − other|`.
        fn abs_diff(self, other: Self) -> Self;
        /// How many of `values` are `≤ limit`: counters of the sample's width over chunks
        /// short enough not to overflow them, so the compare-and-count loop runs in as many
        /// vector lanes as the samples fill.
        fn count_at_most(values: &[Self], limit: Self) -> usize;
    }

    /// The kernels for one sample type: counters of its own width over chunks of at most its
    /// largest value, so no counter overflows.
    macro_rules! sealed_sample {
        ($sample:ty) => {
            impl Sealed for $sample {
                fn saturating_from(value: u16) -> Self {
                    <$sample>::try_from(value).unwrap_or(<$sample>::MAX)
                }

                fn abs_diff(self, other: Self) -> Self {
                    <$sample>::abs_diff(self, other)
                }

                fn count_at_most(values: &[Self], limit: Self) -> usize {
                    values
                        .chunks(usize::from(<$sample>::MAX))
                        .map(|chunk| {
                            let count = chunk.iter().fold(0 as $sample, |count, &value| {
                                count + <$sample>::from(value <= limit)
                            });
                            usize::from(count)
                        })
                        .sum()
                }
            }
        };
    }

    sealed_sample!(u8);
    sealed_sample!(u16);
}

/// A pixel sample the centroid accepts: `u8` for 8-bit cameras, `u16` for 10- to 16-bit cameras
/// (a 12-bit camera delivers `u16` samples in `0..=4095`; say so with
/// [`ImageView::with_saturation_level`]).
pub trait Sample: Copy + Ord + Default + Into<u16> + core::fmt::Debug + sealed::Sealed {
    /// The largest value the type holds; the default saturation level of a view.
    const MAX: Self;
}

impl Sample for u8 {
    const MAX: Self = u8::MAX;
}

impl Sample for u16 {
    const MAX: Self = u16::MAX;
}

/// `⌊T⌋` of a threshold `T ≥ 0` ADU, clamped to the `u16` range: a whole-ADU sample is above
/// `T` exactly when it is above `⌊T⌋`, so the tests against it are integer compares.
pub(crate) fn whole_adu_below(threshold_adu: f64) -> u16 {
    libm::floor(threshold_adu.clamp(0.0, f64::from(u16::MAX))) as u16
}

/// A borrowed, row-major camera frame (or region of interest) of `width` × `height` samples whose
/// rows start `stride` samples apart.
///
/// Pixel convention (the same as the camera model's `u`, `v`): the sample at column `col` and row
/// `row` is the pixel whose *centre* is at `u = col`, `v = row`; it covers
/// `[u − ½, u + ½] × [v − ½, v + ½]`. Row 0 is the first row in memory. A view of a region of
/// interest gives coordinates relative to the region's first pixel; add its offset before
/// unprojecting.
///
/// Build it with [`ImageView::new`], which checks the geometry once, so the centroid never indexes
/// out of the slice.
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a, S: Sample> {
    samples: &'a [S],
    width: usize,
    height: usize,
    stride: usize,
    saturation_level: S,
}

impl<'a, S: Sample> ImageView<'a, S> {
    /// Wraps `samples` as a `width` × `height` frame whose rows start `stride` samples apart.
    /// The last row needs only `width` samples, so the slice must hold at least
    /// `(height − 1) · stride + width` samples. The saturation level is `S::MAX`.
    ///
    /// # Errors
    /// [`CentroidError::ZeroSize`], [`CentroidError::StrideTooSmall`],
    /// [`CentroidError::SliceTooShort`].
    pub const fn new(
        samples: &'a [S],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, CentroidError> {
        if width == 0 || height == 0 {
            return Err(CentroidError::ZeroSize { width, height });
        }
        if stride < width {
            return Err(CentroidError::StrideTooSmall { stride, width });
        }
        // An overflowing size cannot fit in any slice: report it as the largest need.
        let needed = match (height - 1).checked_mul(stride) {
            Some(before_last_row) => match before_last_row.checked_add(width) {
                Some(needed) => needed,
                None => usize::MAX,
            },
            None => usize::MAX,
        };
        if samples.len() < needed {
            return Err(CentroidError::SliceTooShort {
                len: samples.len(),
                needed,
            });
        }
        Ok(Self {
            samples,
            width,
            height,
            stride,
            saturation_level: S::MAX,
        })
    }

    /// The same view with samples at or above `level` counted as saturated (4095 for a 12-bit
    /// camera in `u16` samples).
    #[must_use]
    pub const fn with_saturation_level(self, level: S) -> Self {
        Self {
            saturation_level: level,
            ..self
        }
    }

    /// Number of columns.
    pub const fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub const fn height(&self) -> usize {
        self.height
    }

    /// Distance between the starts of consecutive rows, in samples.
    pub const fn stride(&self) -> usize {
        self.stride
    }

    /// Samples at or above this value are saturated.
    pub const fn saturation_level(&self) -> S {
        self.saturation_level
    }

    /// The `width` samples of row `row`, or `None` past the last row.
    pub fn row(&self, row: usize) -> Option<&'a [S]> {
        if row >= self.height {
            return None;
        }
        let start = row * self.stride;
        self.samples.get(start..start + self.width)
    }

    /// The samples of `rect`, row by row. `rect` must lie inside the view (callers clip first);
    /// rows or columns outside it are skipped rather than read.
    pub(crate) fn rows_of(&self, rect: WindowRect) -> impl Iterator<Item = (usize, &'a [S])> + 'a {
        let fits = rect
            .col
            .checked_add(rect.width)
            .is_some_and(|end| end <= self.width)
            && rect.row <= self.height;
        let count = if fits {
            rect.height.min(self.height - rect.row)
        } else {
            0
        };
        let start = rect
            .row
            .saturating_mul(self.stride)
            .saturating_add(rect.col);
        let width = rect.width;
        // `stride ≥ width ≥ 1` (checked by `new`), so the chunks are never empty; `new` proved
        // that every row below the height holds `width` samples, so no chunk is short.
        self.samples
            .get(start..)
            .unwrap_or(&[])
            .chunks(self.stride)
            .take(count)
            .filter_map(move |samples| samples.get(..width))
            .zip(rect.row..)
            .map(|(samples, row)| (row, samples))
    }
}

/// An axis-aligned rectangle of pixels: columns `col .. col + width`, rows `row .. row + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WindowRect {
    /// First column.
    pub col: usize,
    /// First row.
    pub row: usize,
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
}

impl WindowRect {
    /// The square of side `2 · half + 1` centred on (`centre_col`, `centre_row`), cut to a
    /// `width` × `height` image; the flag says whether it had to be cut.
    pub(crate) fn square_clipped(
        centre_col: usize,
        centre_row: usize,
        half: usize,
        width: usize,
        height: usize,
    ) -> (Self, bool) {
        let col = centre_col.saturating_sub(half);
        let row = centre_row.saturating_sub(half);
        let col_end = (centre_col + half + 1).min(width);
        let row_end = (centre_row + half + 1).min(height);
        let rect = Self {
            col,
            row,
            width: col_end.saturating_sub(col),
            height: row_end.saturating_sub(row),
        };
        let side = 2 * half + 1;
        (rect, rect.width != side || rect.height != side)
    }

    /// Whether `inner` lies wholly inside `self`.
    pub(crate) fn contains(&self, inner: &Self) -> bool {
        inner.col >= self.col
            && inner.row >= self.row
            && inner.col + inner.width <= self.col + self.width
            && inner.row + inner.height <= self.row + self.height
    }

    /// Whether the two rectangles share at least one pixel.
    pub(crate) fn overlaps(&self, other: &Self) -> bool {
        self.col < other.col + other.width
            && other.col < self.col + self.width
            && self.row < other.row + other.height
            && other.row < self.row + self.height
    }
}
