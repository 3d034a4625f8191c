//! The test inputs compiled into the image: a script of what the sensor's flash, link and
//! hardware deliver, in order.
//!
//! The file is written by the host generator (`tests/tests/firmware/inputs.rs` in the repository)
//! and checked in as `inputs/session.bin`; the host check regenerates it and requires the same
//! bytes, so both sides compute from identical inputs.
//!
//! # Format, version 1 (all integers little-endian, `f64` as IEEE-754 binary64)
//!
//! | offset | size | field |
//! |---:|---:|---|
//! | 0 | 4 | magic `b"TSFW"` |
//! | 4 | 2 | format version, `u16` = 1 |
//! | 6 | 2 | record count, `u16` |
//! | 8 | … | records |
//!
//! Each record is a kind byte, a `u16` payload length and the payload:
//!
//! | kind | record | payload |
//! |---:|---|---|
//! | 1 | [`Record::FlashCalibration`] | the calibration blob as stored in flash (any length) |
//! | 2 | [`Record::HostBytes`] | bytes arriving on the link from the host (encoded host frames) |
//! | 3 | [`Record::Exposure`] | `t_us: u64`, `eta_rad: f64`, `mu_rad: f64`, `origin_u: u16`, `origin_v: u16`, `width: u16`, `height: u16`, then `width × height` 8-bit samples row-major |
//!
//! The parser never panics: any inconsistency (short payload, unknown kind, trailing bytes) is an
//! [`InputError`] naming the byte offset.

use tscal_core::inclinometer::Tilt;

/// The file's first four bytes.
pub const MAGIC: [u8; 4] = *b"TSFW";
/// The only format version this firmware reads.
pub const FORMAT_VERSION: u16 = 1;

/// One step of the script.
#[derive(Debug, Clone, Copy)]
pub enum Record<'a> {
    /// The calibration blob read from flash at start-up (the sensor is restarted with it).
    FlashCalibration(&'a [u8]),
    /// Bytes received on the link from the host.
    HostBytes(&'a [u8]),
    /// One camera exposure with the inclinometer reading taken with it.
    Exposure(Exposure<'a>),
}

/// A camera exposure: the region of interest around the spot and the tilt read at mid-exposure.
#[derive(Debug, Clone, Copy)]
pub struct Exposure<'a> {
    /// The sensor's clock at mid-exposure, µs.
    pub t_us: u64,
    /// The inclinometer's reading.
    pub tilt: Tilt,
    /// Image column of the region's first sample, px.
    pub origin_u: u16,
    /// Image row of the region's first sample, px.
    pub origin_v: u16,
    /// Columns of the region.
    pub width: usize,
    /// Rows of the region.
    pub height: usize,
    /// `width × height` 8-bit samples, row-major.
    pub samples: &'a [u8],
}

/// Why the input file cannot be read; `offset` is the byte position in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputError {
    /// The file does not start with [`MAGIC`]: it is not a test input file.
    BadMagic,
    /// The file's version is not [`FORMAT_VERSION`]: generator and firmware are out of step.
    BadVersion {
        /// The version found.
        found: u16,
    },
    /// The file ends inside a header or a payload: it was truncated.
    Truncated {
        /// Where the missing bytes should start.
        offset: usize,
    },
    /// A record kind this firmware does not know.
    UnknownKind {
        /// The kind byte.
        kind: u8,
        /// Where the record starts.
        offset: usize,
    },
    /// An exposure payload whose length is not its header plus `width × height` samples.
    BadExposure {
        /// Where the record starts.
        offset: usize,
    },
    /// Bytes remain after the last record the header announced.
    TrailingBytes {
        /// Where they start.
        offset: usize,
    },
}

/// The records of an input file, in order.
#[derive(Debug, Clone)]
pub struct Records<'a> {
    bytes: &'a [u8],
    offset: usize,
    remaining: u16,
}

impl<'a> Records<'a> {
    /// Checks the file header and returns the records after it.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, InputError> {
        let mut reader = Reader { bytes, offset: 0 };
        if reader.take(4)? != MAGIC {
            return Err(InputError::BadMagic);
        }
        let version = reader.u16()?;
        if version != FORMAT_VERSION {
            return Err(InputError::BadVersion { found: version });
        }
        let remaining = reader.u16()?;
        Ok(Self {
            bytes,
            offset: reader.offset,
            remaining,
        })
    }

    fn next_record(&mut self) -> Result<Record<'a>, InputError> {
        let start = self.offset;
        let mut reader = Reader {
            bytes: self.bytes,
            offset: start,
        };
        let kind = reader.take(1)?[0];
        let len = usize::from(reader.u16()?);
        let payload_offset = reader.offset;
        let payload = reader.take(len)?;
        self.offset = reader.offset;
        match kind {
            1 => Ok(Record::FlashCalibration(payload)),
            2 => Ok(Record::HostBytes(payload)),
            3 => exposure(payload, payload_offset).map(Record::Exposure),
            _ => Err(InputError::UnknownKind {
                kind,
                offset: start,
            }),
        }
    }
}

impl<'a> Iterator for Records<'a> {
    type Item = Result<Record<'a>, InputError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.remaining == 0 {
            if self.offset == self.bytes.len() {
                return None;
            }
            let offset = self.offset;
            self.offset = self.bytes.len();
            return Some(Err(InputError::TrailingBytes { offset }));
        }
        self.remaining -= 1;
        let record = self.next_record();
        if record.is_err() {
            // Nothing after a bad record can be trusted.
            self.remaining = 0;
            self.offset = self.bytes.len();
        }
        Some(record)
    }
}

/// Parses an exposure payload found at `offset` in the file.
fn exposure(payload: &[u8], offset: usize) -> Result<Exposure<'_>, InputError> {
    let mut reader = Reader {
        bytes: payload,
        offset: 0,
    };
    let bad = InputError::BadExposure { offset };
    let t_us = reader.u64().map_err(|_| bad)?;
    let eta = reader.f64().map_err(|_| bad)?;
    let mu = reader.f64().map_err(|_| bad)?;
    let origin_u = reader.u16().map_err(|_| bad)?;
    let origin_v = reader.u16().map_err(|_| bad)?;
    let width = usize::from(reader.u16().map_err(|_| bad)?);
    let height = usize::from(reader.u16().map_err(|_| bad)?);
    let samples = &payload[reader.offset..];
    if width.checked_mul(height) != Some(samples.len()) {
        return Err(bad);
    }
    Ok(Exposure {
        t_us,
        tilt: Tilt { eta, mu },
        origin_u,
        origin_v,
        width,
        height,
        samples,
    })
}

/// A cursor over the file's bytes.
struct Reader<'a> {
    bytes: &'a [u8],
    offset: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, len: usize) -> Result<&'a [u8], InputError> {
        let truncated = InputError::Truncated {
            offset: self.offset,
        };
        let end = self.offset.checked_add(len).ok_or(truncated)?;
        let taken = self.bytes.get(self.offset..end).ok_or(truncated)?;
        self.offset = end;
        Ok(taken)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], InputError> {
        let mut array = [0u8; N];
        array.copy_from_slice(self.take(N)?);
        Ok(array)
    }

    fn u16(&mut self) -> Result<u16, InputError> {
        self.array().map(u16::from_le_bytes)
    }

    fn u64(&mut self) -> Result<u64, InputError> {
        self.array().map(u64::from_le_bytes)
    }

    fn f64(&mut self) -> Result<f64, InputError> {
        self.array().map(f64::from_le_bytes)
    }
}
