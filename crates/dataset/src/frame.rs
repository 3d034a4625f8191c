//! Grey-level camera frames (a full frame or a window of one) as PGM or PNG files.
//!
//! Pixel values are stored unscaled: an 8-bit frame holds 0…255 (PGM maxval 255, PNG 8-bit),
//! a 12-bit frame holds 0…4095 (PGM maxval 4095 with two big-endian bytes per pixel, PNG 16-bit
//! grey with values up to 4095). Rows are stored top to bottom, row `v` of the file is image
//! row `origin_v_px + v` of the sensor (see [`crate::ImageRef`]).

use std::io::Cursor;
use std::path::{Path, PathBuf};

/// The largest frame side accepted when decoding, px: refuses absurd headers before
/// allocating.
pub const MAX_SIDE_PX: u32 = 16_384;

/// A grey-level frame: `width_px × height_px` values, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyFrame {
    width_px: u32,
    height_px: u32,
    bit_depth: u8,
    pixels: Vec<u16>,
}

/// Why a frame could not be built, read or written.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// A frame with no pixel, a side above [`MAX_SIDE_PX`], or a bit depth other than 8 or 12.
    #[error("unsupported frame shape {width_px} × {height_px} px at {bit_depth} bit")]
    Shape {
        /// Width, px.
        width_px: u32,
        /// Height, px.
        height_px: u32,
        /// Bit depth.
        bit_depth: u8,
    },
    /// A pixel value above the bit depth's maximum.
    #[error("pixel value {value} exceeds the {bit_depth}-bit maximum")]
    ValueTooLarge {
        /// The value.
        value: u16,
        /// The frame's bit depth.
        bit_depth: u8,
    },
    /// The file name does not end in `.pgm` or `.png`.
    #[error("{}: not a .pgm or .png file", path.display())]
    UnknownKind {
        /// The file.
        path: PathBuf,
    },
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The bytes are not a PGM of the expected depth (truncated, wrong magic, wrong maxval).
    #[error("malformed PGM: {0}")]
    Pgm(&'static str),
    /// The bytes are not a grey PNG of the expected depth.
    #[error("malformed PNG: {0}")]
    Png(String),
}

/// The two file kinds, chosen by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// Netpbm binary grey map (`P5`).
    Pgm,
    /// Portable Network Graphics, grey.
    Png,
}

impl FileKind {
    /// The kind of a file name, from its extension (case-insensitive).
    pub fn of(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "pgm" => Some(Self::Pgm),
            "png" => Some(Self::Png),
            _ => None,
        }
    }
}

impl GreyFrame {
    /// A black frame.
    pub fn new(width_px: u32, height_px: u32, bit_depth: u8) -> Result<Self, FrameError> {
        let count = pixel_count(width_px, height_px, bit_depth)?;
        Ok(Self {
            width_px,
            height_px,
            bit_depth,
            pixels: vec![0; count],
        })
    }

    /// A frame from row-major values, each at most the bit depth's maximum.
    pub fn from_pixels(
        width_px: u32,
        height_px: u32,
        bit_depth: u8,
        pixels: Vec<u16>,
    ) -> Result<Self, FrameError> {
        if pixels.len() != pixel_count(width_px, height_px, bit_depth)? {
            return Err(FrameError::Shape {
                width_px,
                height_px,
                bit_depth,
            });
        }
        let frame = Self {
            width_px,
            height_px,
            bit_depth,
            pixels,
        };
        let max = frame.max_value();
        if let Some(&value) = frame.pixels.iter().find(|&&p| p > max) {
            return Err(FrameError::ValueTooLarge { value, bit_depth });
        }
        Ok(frame)
    }

    /// Width, px.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }

    /// Height, px.
    pub fn height_px(&self) -> u32 {
        self.height_px
    }

    /// Bit depth: 8 or 12.
    pub fn bit_depth(&self) -> u8 {
        self.bit_depth
    }

    /// The largest value a pixel can hold (255 or 4095): a saturated pixel.
    pub fn max_value(&self) -> u16 {
        max_value(self.bit_depth)
    }

    /// The row-major pixel values.
    pub fn pixels(&self) -> &[u16] {
        &self.pixels
    }

    /// The value at column `u`, row `v` of this frame, if inside it.
    pub fn get(&self, u: u32, v: u32) -> Option<u16> {
        (u < self.width_px && v < self.height_px)
            .then(|| self.pixels[v as usize * self.width_px as usize + u as usize])
    }

    /// Sets the value at column `u`, row `v`, clamped to the bit depth's maximum; outside
    /// the frame it does nothing.
    pub fn set(&mut self, u: u32, v: u32, value: u16) {
        if u < self.width_px && v < self.height_px {
            let max = self.max_value();
            self.pixels[v as usize * self.width_px as usize + u as usize] = value.min(max);
        }
    }

    /// The frame as a binary PGM (`P5`).
    pub fn encode_pgm(&self) -> Vec<u8> {
        let mut bytes = format!(
            "P5\n{} {}\n{}\n",
            self.width_px,
            self.height_px,
            self.max_value()
        )
        .into_bytes();
        for &p in &self.pixels {
            if self.bit_depth == 8 {
                // An 8-bit frame's values are at most 255 (checked on every write).
                bytes.push(p as u8);
            } else {
                bytes.extend_from_slice(&p.to_be_bytes());
            }
        }
        bytes
    }

    /// Reads a binary PGM whose maxval must be that of `bit_depth` (255 or 4095).
    pub fn decode_pgm(bytes: &[u8], bit_depth: u8) -> Result<Self, FrameError> {
        let mut rest = bytes
            .strip_prefix(b"P5")
            .ok_or(FrameError::Pgm("no P5 magic"))?;
        let mut header = [0u32; 3];
        for value in &mut header {
            rest = skip_space_and_comments(rest);
            let digits = rest.iter().take_while(|b| b.is_ascii_digit()).count();
            if digits == 0 || digits > 6 {
                return Err(FrameError::Pgm("bad header number"));
            }
            *value = rest[..digits]
                .iter()
                .fold(0u32, |acc, d| acc * 10 + u32::from(d - b'0'));
            rest = &rest[digits..];
        }
        // Exactly one whitespace byte separates the header from the raster.
        rest = match rest.split_first() {
            Some((b, tail)) if b.is_ascii_whitespace() => tail,
            _ => return Err(FrameError::Pgm("no whitespace after maxval")),
        };
        let [width_px, height_px, maxval] = header;
        // Nothing is allocated before the raster is known to be there in full.
        let count = pixel_count(width_px, height_px, bit_depth)?;
        if maxval != u32::from(max_value(bit_depth)) {
            return Err(FrameError::Pgm("maxval does not match the bit depth"));
        }
        let bytes_per_pixel = if bit_depth == 8 { 1 } else { 2 };
        if rest.len() != count * bytes_per_pixel {
            return Err(FrameError::Pgm("raster size does not match the header"));
        }
        let pixels: Vec<u16> = if bit_depth == 8 {
            rest.iter().map(|&b| u16::from(b)).collect()
        } else {
            rest.chunks_exact(2)
                .map(|c| u16::from_be_bytes([c[0], c[1]]))
                .collect()
        };
        Self::from_pixels(width_px, height_px, bit_depth, pixels)
    }

    /// The frame as a grey PNG (8-bit, or 16-bit holding 12-bit values).
    pub fn encode_png(&self) -> Result<Vec<u8>, FrameError> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width_px, self.height_px);
        encoder.set_color(png::ColorType::Grayscale);
        let data: Vec<u8> = if self.bit_depth == 8 {
            encoder.set_depth(png::BitDepth::Eight);
            // An 8-bit frame's values are at most 255 (checked on every write).
            self.pixels.iter().map(|&p| p as u8).collect()
        } else {
            encoder.set_depth(png::BitDepth::Sixteen);
            self.pixels.iter().flat_map(|p| p.to_be_bytes()).collect()
        };
        let png_error = |e: png::EncodingError| FrameError::Png(e.to_string());
        let mut writer = encoder.write_header().map_err(png_error)?;
        writer.write_image_data(&data).map_err(png_error)?;
        writer.finish().map_err(png_error)?;
        Ok(bytes)
    }

    /// Reads a grey PNG: 8-bit for `bit_depth` 8, 16-bit with values ≤ 4095 for 12.
    pub fn decode_png(bytes: &[u8], bit_depth: u8) -> Result<Self, FrameError> {
        let png_error = |e: png::DecodingError| FrameError::Png(e.to_string());
        let mut reader = png::Decoder::new(Cursor::new(bytes))
            .read_info()
            .map_err(png_error)?;
        let (width_px, height_px) = reader.info().size();
        pixel_count(width_px, height_px, bit_depth)?;
        let expected_depth = if bit_depth == 8 {
            png::BitDepth::Eight
        } else {
            png::BitDepth::Sixteen
        };
        if reader.output_color_type() != (png::ColorType::Grayscale, expected_depth) {
            return Err(FrameError::Png(format!(
                "expected grey {expected_depth:?}-bit samples, found {:?}",
                reader.output_color_type()
            )));
        }
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| FrameError::Png("image too large".into()))?;
        // Deflate expands at most 1032:1, so a file cannot hold more than 1032 bytes of image
        // data per byte: a header claiming more is refused before the buffer is allocated.
        if size > bytes.len().saturating_mul(MAX_DEFLATE_RATIO) {
            return Err(FrameError::Png(format!(
                "{width_px} × {height_px} px cannot be stored in {} bytes",
                bytes.len()
            )));
        }
        let mut data = vec![0; size];
        let info = reader.next_frame(&mut data).map_err(png_error)?;
        let data = &data[..info.buffer_size()];
        let pixels: Vec<u16> = if bit_depth == 8 {
            data.iter().map(|&b| u16::from(b)).collect()
        } else {
            data.chunks_exact(2)
                .map(|c| u16::from_be_bytes([c[0], c[1]]))
                .collect()
        };
        Self::from_pixels(width_px, height_px, bit_depth, pixels)
    }

    /// Writes the frame, as PGM or PNG by the file's extension, atomically
    /// ([`crate::write_atomic`]), replacing an existing file.
    pub fn write(&self, path: &Path) -> Result<(), FrameError> {
        let bytes = match FileKind::of(path) {
            Some(FileKind::Pgm) => self.encode_pgm(),
            Some(FileKind::Png) => self.encode_png()?,
            None => {
                return Err(FrameError::UnknownKind {
                    path: path.to_owned(),
                });
            }
        };
        crate::write_atomic(path, &bytes, crate::Replace::Existing).map_err(|source| {
            FrameError::Io {
                path: path.to_owned(),
                source,
            }
        })
    }

    /// Reads a frame of the given bit depth, as PGM or PNG by the file's extension.
    pub fn read(path: &Path, bit_depth: u8) -> Result<Self, FrameError> {
        let kind = FileKind::of(path).ok_or_else(|| FrameError::UnknownKind {
            path: path.to_owned(),
        })?;
        let bytes = std::fs::read(path).map_err(|source| FrameError::Io {
            path: path.to_owned(),
            source,
        })?;
        match kind {
            FileKind::Pgm => Self::decode_pgm(&bytes, bit_depth),
            FileKind::Png => Self::decode_png(&bytes, bit_depth),
        }
    }
}

/// Deflate's largest expansion, output bytes per input byte (zlib's technical details: a
/// 258-byte match in 2 bits at best, so at most 1032 bytes per input byte).
const MAX_DEFLATE_RATIO: usize = 1032;

/// The number of pixels of a frame of this shape, or why the shape is not supported.
fn pixel_count(width_px: u32, height_px: u32, bit_depth: u8) -> Result<usize, FrameError> {
    let shape_ok = (1..=MAX_SIDE_PX).contains(&width_px)
        && (1..=MAX_SIDE_PX).contains(&height_px)
        && (bit_depth == 8 || bit_depth == 12);
    if !shape_ok {
        return Err(FrameError::Shape {
            width_px,
            height_px,
            bit_depth,
        });
    }
    // Both sides are at most MAX_SIDE_PX = 2¹⁴, so the product fits 2²⁸.
    Ok(width_px as usize * height_px as usize)
}

/// The largest value of a pixel of `bit_depth` (8 or 12) bits.
fn max_value(bit_depth: u8) -> u16 {
    (1u16 << bit_depth) - 1
}

fn skip_space_and_comments(mut bytes: &[u8]) -> &[u8] {
    loop {
        match bytes.first() {
            Some(b) if b.is_ascii_whitespace() => bytes = &bytes[1..],
            Some(b'#') => {
                let line = bytes
                    .iter()
                    .position(|&b| b == b'\n')
                    .unwrap_or(bytes.len());
                bytes = &bytes[line..];
            }
            _ => return bytes,
        }
    }
}
