//! Borrowed views of 8-bit and 16-bit camera frames, and rectangles inside them.

use super::CentroidError;

mod sealed {
    /// Only the sample types below may implement [`super::Sample`].
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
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

    /// Up to `count` samples down column `col` from row `first_row`, one per row (fewer past
    /// the last row, none for a column outside the view).
    pub(crate) fn column(
        &self,
        col: usize,
        first_row: usize,
        count: usize,
    ) -> impl Iterator<Item = S> + 'a {
        let start = if col < self.width {
            first_row.saturating_mul(self.stride).saturating_add(col)
        } else {
            usize::MAX
        };
        let rows_left = self.height.saturating_sub(first_row);
        // `stride ≥ width ≥ 1` (checked by `new`), so the step is never zero.
        self.samples
            .get(start..)
            .unwrap_or(&[])
            .iter()
            .step_by(self.stride)
            .take(count.min(rows_left))
            .copied()
    }

    /// The samples of `rect`, row by row. `rect` must lie inside the view (callers clip first);
    /// rows or columns outside it are skipped rather than read.
    pub(crate) fn rows_of(&self, rect: WindowRect) -> impl Iterator<Item = (usize, &'a [S])> + '_ {
        (rect.row..rect.row + rect.height).filter_map(move |row| {
            let samples = self.row(row)?.get(rect.col..rect.col + rect.width)?;
            Some((row, samples))
        })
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
