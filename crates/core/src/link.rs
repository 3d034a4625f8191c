//! The serial link between the sensor and the host: messages, framing and a streaming decoder.
//!
//! # Frame layout
//!
//! ```text
//! 0x00 | COBS( postcard(Frame { seq, msg }) ++ CRC-32 LE ) | 0x00
//! ```
//!
//! - **body**: the [`Frame`] serialized with postcard 1.x: `seq` as a varint, then the message's
//!   variant index as a varint, then its fields in declaration order (integers as varints —
//!   `u8` as one raw byte —, `f64` as 8 little-endian bytes, `Option` as a `00`/`01` tag, byte
//!   strings as a varint length and the bytes). See [`messages`] for the tags.
//! - **CRC**: CRC-32/ISO-HDLC (the zlib / Ethernet CRC: reflected polynomial 0x04C11DB7, init
//!   and final XOR 0xFFFF_FFFF, check value `CRC("123456789") = 0xCBF43926`) of the body,
//!   appended little-endian. CRC-32 rather than CRC-16 because a raw window frame exceeds 1 KiB.
//! - **COBS** (consistent overhead byte stuffing, via `corncobs`) removes every 0x00 from body
//!   and CRC, so 0x00 only ever delimits frames.
//! - **delimiters**: the encoder writes 0x00 before *and* after each frame. The leading one
//!   ends whatever garbage preceded the frame on the line (start-up noise, a half-sent frame),
//!   so the frame that follows garbage is received; a receiver ignores empty frames (`00 00`).
//!
//! Sizes: a body is at most [`MAX_BODY_LEN`] bytes (a full 32 × 32 raw window), an encoded frame
//! with both delimiters at most [`MAX_ENCODED_LEN`] bytes.
//!
//! # Conversation
//!
//! - Each host frame is answered by a [`Status`] with `reply_to = Some(seq)` of that frame —
//!   `Ok`, or the code saying why it was refused — except: [`Command::ReadCalibration`] is
//!   answered by [`SensorMessage::Calibration`], [`Command::RequestRawWindow`] by a
//!   [`RawWindow`] (each, when impossible, by a `Status` with `CalibrationMissing` /
//!   `RawWindowUnavailable`), and a valid [`StationReading`] is not answered (an invalid one
//!   gets `StationInvalid`). A [`HostMessage::CalibrationUpload`] is stored only when
//!   [`SensorCalibration::decode`](crate::calibration::SensorCalibration::decode) accepts it;
//!   its answer is `Ok` or the blob's `Calibration*` code.
//! - A host frame the sensor's decoder rejects gets a `Status` with `LinkCrc`, `LinkCobs`,
//!   `LinkOversize` or `UnknownMessage`, `reply_to` being the frame's `seq` when it could be
//!   read ([`LinkError::Malformed`]), else `None`.
//! - While streaming, each exposure gives an [`Observation`], then an [`Attitude`] with the same
//!   `t_us` when a calibration and a station reading are there; a refused exposure gives a
//!   `Status` with the pipeline's code and `t_us`, `reply_to = None`.
//!
//! # Decoding
//!
//! [`Decoder`] takes bytes one at a time ([`Decoder::push`]) or as slices ([`Decoder::feed`])
//! and yields a result per delimiter-terminated frame. It never panics, whatever the bytes, and
//! counts every kind of rejection in [`DecoderStats`]; after any bad frame it starts again at the
//! next 0x00. Sequence gaps are the host driver's to count, from [`Frame::seq`].
//!
//! # Status codes
//!
//! | code | [`StatusCode`] | cause |
//! |---|---|---|
//! | 0x0000 | `Ok` | ping answered, command accepted |
//! | 0x0101 | `CentroidNoSpot` | no spot above threshold |
//! | 0x0102 | `CentroidMultipleSpots` | two or more spots |
//! | 0x0103 | `CentroidSaturated` | too many saturated pixels |
//! | 0x0104 | `CentroidWindowAtBorder` | window cut by the image border |
//! | 0x0105 | `CentroidInvalidImage` | buffer or centroid configuration inconsistent |
//! | 0x0106 | `CentroidSpotLargerThanWindow` | spot reaches the background ring (defocus) |
//! | 0x0201 | `InclinometerOutOfRange` | tilt outside the instrument's range |
//! | 0x0202 | `InclinometerInconsistent` | sin²η + sin²μ > 1 |
//! | 0x0203 | `InclinometerNotFinite` | non-finite tilt |
//! | 0x0204 | `InclinometerReadFailed` | no answer / SPI CRC from the inclinometer |
//! | 0x0205 | `InclinometerUpsideDown` | up vector below the inclinometer's xy plane |
//! | 0x0301 | `UnprojectOutsideRadius` | spot outside the invertible radius |
//! | 0x0302 | `UnprojectInvalidIntrinsics` | intrinsics unusable |
//! | 0x0303 | `UnprojectNotFinite` | non-finite pixel or beam |
//! | 0x0401 | `WahbaParallel` | beam and up vectors parallel |
//! | 0x0402 | `WahbaDegenerate` | zero/non-finite vector, bad weight, < 2 observations |
//! | 0x0403 | `WahbaSvdFailed` | the 3 × 3 SVD did not converge |
//! | 0x0501 | `StationNoReading` | no station reading received yet |
//! | 0x0502 | `StationInvalid` | non-finite angles, V outside [0, π] |
//! | 0x0601 | `CalibrationMissing` | no valid calibration stored |
//! | 0x0602 | `CalibrationBadLength` | blob length or length field wrong |
//! | 0x0603 | `CalibrationBadMagic` | blob magic wrong (erased flash) |
//! | 0x0604 | `CalibrationBadVersion` | blob format version unsupported |
//! | 0x0605 | `CalibrationBadCrc` | blob CRC mismatch |
//! | 0x0606 | `CalibrationNonFinite` | blob field NaN/∞ |
//! | 0x0607 | `CalibrationNotOrthonormal` | `c_from_i` not a proper rotation |
//! | 0x0608 | `CalibrationOutOfRange` | blob field outside its physical range |
//! | 0x0701 | `UnknownMessage` | host frame with good CRC that does not parse |
//! | 0x0702 | `LinkCrc` | host frame CRC mismatch or too short |
//! | 0x0703 | `LinkCobs` | host frame not valid COBS |
//! | 0x0704 | `LinkOversize` | host frame longer than the buffer |
//! | 0x0705 | `RawWindowUnavailable` | raw window requested, no spot image |
//!
//! # Example
//!
//! ```
//! use tscal_core::link::{self, Command, Decoder, Frame, HostMessage, MAX_ENCODED_LEN};
//!
//! let frame = Frame { seq: 7, msg: HostMessage::Command(Command::Ping) };
//! let mut buf = [0u8; MAX_ENCODED_LEN];
//! let bytes = link::encode(&frame, &mut buf)?;
//!
//! let mut decoder = Decoder::<HostMessage>::new();
//! let received: Vec<_> = decoder.feed(bytes).collect();
//! assert_eq!(received, [Ok(frame)]);
//! # Ok::<(), link::LinkError>(())
//! ```

mod bytes;
mod decoder;
mod from_core;
pub mod messages;
mod remote;
mod status;

pub use bytes::ByteBuf;
use crc::{CRC_32_ISO_HDLC, Crc};
pub use decoder::{Decoder, DecoderStats, Frames};
pub use messages::{
    Attitude, AttitudeQuality, AttitudeQuaternion, CalibrationBlob, Command, Frame, HostFrame,
    HostMessage, MAX_WINDOW_PIXELS, MAX_WINDOW_SIDE, Observation, RawWindow, RawWindowError,
    SensorFrame, SensorMessage, SpotSummary, StationReading, Status,
};
use serde::Serialize;
pub use status::{StatusCode, StatusFlags};

/// The frame CRC: CRC-32/ISO-HDLC.
const FRAME_CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);
/// Bytes of CRC after the body.
pub const CRC_LEN: usize = 4;

/// The largest body (postcard bytes, before the CRC): a [`RawWindow`] of 32 × 32 px with every
/// varint at its longest — `seq` 5, tag 1, `t_us` 10, origin 3 + 3, size 1 + 1, pixel count 2,
/// pixels 1024.
pub const MAX_BODY_LEN: usize = 5 + 1 + 10 + 3 + 3 + 1 + 1 + 2 + MAX_WINDOW_PIXELS;
/// The largest COBS-encoded frame without its delimiters.
pub const MAX_STUFFED_LEN: usize = corncobs::max_encoded_len(MAX_BODY_LEN + CRC_LEN) - 1;
/// The largest encoded frame with both delimiters: a buffer of this size always suffices for
/// [`encode`].
pub const MAX_ENCODED_LEN: usize = MAX_STUFFED_LEN + 2;

/// Why a frame could not be encoded or was rejected by the [`Decoder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// Encoding: the message serializes to more than [`MAX_BODY_LEN`] bytes (a message type
    /// outside this module's).
    #[error("message serializes to more than {MAX_BODY_LEN} bytes")]
    MessageTooLarge,
    /// Encoding: the output buffer is smaller than the frame's worst-case encoded length.
    #[error("output buffer of {available} bytes, frame needs up to {needed}")]
    BufferTooSmall {
        /// Worst-case encoded length of this frame, bytes.
        needed: usize,
        /// The buffer's length, bytes.
        available: usize,
    },
    /// Decoding: more than [`MAX_STUFFED_LEN`] bytes without a delimiter: a lost delimiter
    /// merged frames, or the line carries something else. Skipped up to the next 0x00.
    #[error("frame longer than {MAX_STUFFED_LEN} bytes")]
    Oversize,
    /// Decoding: the bytes between two delimiters are not valid COBS (a run length pointing past
    /// the end): corruption, or the tail of a frame whose start was missed.
    #[error("frame is not valid COBS")]
    Cobs,
    /// Decoding: the unstuffed frame is too short to hold a CRC: line noise.
    #[error("frame of {len} bytes is too short to hold a CRC")]
    TooShort {
        /// Unstuffed length, bytes.
        len: usize,
    },
    /// Decoding: the CRC does not match the body: bits corrupted on the line.
    #[error("frame CRC mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    Crc {
        /// The CRC carried by the frame.
        stored: u32,
        /// The CRC of the received body.
        computed: u32,
    },
    /// Decoding: the CRC matches but the body is not a message of this type: an unknown message
    /// tag, command or status code (a newer peer), invalid content (a raw window whose size
    /// does not match its pixels), or trailing bytes.
    #[error("frame with a good CRC holds no known message (seq {seq:?})")]
    Malformed {
        /// The frame's `seq` when at least that could be read.
        seq: Option<u32>,
    },
}

/// Encodes `frame` into `out` and returns the encoded bytes, both delimiters included.
///
/// `out` must hold the frame's worst-case length (body + CRC stuffed, plus two delimiters);
/// [`MAX_ENCODED_LEN`] bytes always do. Uses `MAX_BODY_LEN + CRC_LEN` bytes of stack for the
/// unstuffed frame.
pub fn encode<'b, M: Serialize>(
    frame: &Frame<M>,
    out: &'b mut [u8],
) -> Result<&'b [u8], LinkError> {
    let mut raw = [0u8; MAX_BODY_LEN + CRC_LEN];
    let body_len = postcard::to_slice(frame, &mut raw[..MAX_BODY_LEN])
        .map_err(|_| LinkError::MessageTooLarge)?
        .len();
    let raw_len = body_len + CRC_LEN;
    let crc = FRAME_CRC.checksum(&raw[..body_len]);
    raw[body_len..raw_len].copy_from_slice(&crc.to_le_bytes());

    // `max_encoded_len` counts the trailing delimiter; add the leading one.
    let needed = corncobs::max_encoded_len(raw_len) + 1;
    if out.len() < needed {
        return Err(LinkError::BufferTooSmall {
            needed,
            available: out.len(),
        });
    }
    out[0] = corncobs::ZERO;
    // `encode_buf` panics only on an output shorter than `max_encoded_len`, checked above; it
    // writes the trailing delimiter itself.
    let stuffed_len = corncobs::encode_buf(&raw[..raw_len], &mut out[1..]);
    Ok(&out[..1 + stuffed_len])
}

#[cfg(test)]
mod tests;
