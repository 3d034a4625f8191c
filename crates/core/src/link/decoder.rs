//! The streaming frame decoder: delimiter → COBS → CRC → postcard.

use core::marker::PhantomData;

use serde::de::DeserializeOwned;

use super::{CRC_LEN, Frame, LinkError, MAX_STUFFED_LEN, frame_crc};

/// Counts of what a [`Decoder`] has seen since it was made. Counters wrap at `u32::MAX`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Frames decoded into messages.
    pub frames: u32,
    /// Frames whose CRC did not match, or too short to hold one.
    pub crc_errors: u32,
    /// Frames that were not valid COBS.
    pub cobs_errors: u32,
    /// Frames longer than the buffer, skipped.
    pub oversize_frames: u32,
    /// Frames with a good CRC that held no known message.
    pub malformed_frames: u32,
}

/// Reassembles frames of messages `M` from a byte stream (layout in the [module docs](super)).
///
/// Holds one stuffed frame ([`MAX_STUFFED_LEN`] bytes) in a fixed buffer; `const`, so it can
/// live in a `static` on the MCU. The sensor decodes [`HostMessage`](super::HostMessage)s, the
/// host [`SensorMessage`](super::SensorMessage)s.
#[derive(Debug)]
pub struct Decoder<M> {
    buf: [u8; MAX_STUFFED_LEN],
    len: usize,
    /// The current frame outgrew `buf`; skip to the next delimiter.
    overflowed: bool,
    stats: DecoderStats,
    message: PhantomData<fn() -> M>,
}

impl<M: DeserializeOwned> Default for Decoder<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: DeserializeOwned> Decoder<M> {
    /// An empty decoder, waiting for a delimiter-terminated frame.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_STUFFED_LEN],
            len: 0,
            overflowed: false,
            stats: DecoderStats {
                frames: 0,
                crc_errors: 0,
                cobs_errors: 0,
                oversize_frames: 0,
                malformed_frames: 0,
            },
            message: PhantomData,
        }
    }

    /// What the decoder has seen so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Takes one byte; returns the frame (or why it was rejected) when `byte` ends one.
    /// Empty frames (two delimiters in a row) yield nothing.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame<M>, LinkError>> {
        if byte != corncobs::ZERO {
            match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.overflowed = true,
            }
            return None;
        }
        let result = self.finish_frame();
        self.len = 0;
        self.overflowed = false;
        let stats = &mut self.stats;
        let counter = match &result {
            None => return None,
            Some(Ok(_)) => &mut stats.frames,
            Some(Err(LinkError::Oversize)) => &mut stats.oversize_frames,
            Some(Err(LinkError::Cobs)) => &mut stats.cobs_errors,
            Some(Err(LinkError::Malformed { .. })) => &mut stats.malformed_frames,
            // `TooShort`, `Crc`; the encoder's errors cannot come out of `finish_frame`.
            Some(Err(_)) => &mut stats.crc_errors,
        };
        *counter = counter.wrapping_add(1);
        result
    }

    /// Takes a slice; the iterator yields a result per frame ended within it. Bytes are consumed
    /// as the iterator advances: drop it early and the rest of the slice is not seen.
    pub fn feed<'d, 'b>(&'d mut self, bytes: &'b [u8]) -> Frames<'d, 'b, M> {
        Frames {
            decoder: self,
            bytes,
        }
    }

    /// Decodes the stuffed bytes collected since the last delimiter.
    fn finish_frame(&mut self) -> Option<Result<Frame<M>, LinkError>> {
        if self.overflowed {
            return Some(Err(LinkError::Oversize));
        }
        if self.len == 0 {
            return None;
        }
        Some(self.unstuff_and_parse())
    }

    fn unstuff_and_parse(&mut self) -> Result<Frame<M>, LinkError> {
        // `len <= MAX_STUFFED_LEN` as `push` never writes past the buffer.
        let stuffed = &mut self.buf[..self.len];
        let raw_len = corncobs::decode_in_place(stuffed).map_err(|_| LinkError::Cobs)?;
        // `decode_in_place` returns at most the stuffed length.
        let raw = stuffed.get(..raw_len).ok_or(LinkError::Cobs)?;
        let body_len = raw
            .len()
            .checked_sub(CRC_LEN)
            .ok_or(LinkError::TooShort { len: raw.len() })?;
        // `crc_bytes` is exactly `CRC_LEN` = 4 bytes long.
        let (body, crc_bytes) = raw.split_at(body_len);
        let stored = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
        let computed = frame_crc(body);
        if stored != computed {
            return Err(LinkError::Crc { stored, computed });
        }
        match postcard::take_from_bytes::<Frame<M>>(body) {
            Ok((frame, [])) => Ok(frame),
            _ => Err(LinkError::Malformed {
                seq: postcard::take_from_bytes::<u32>(body)
                    .ok()
                    .map(|(seq, _)| seq),
            }),
        }
    }
}

/// The frames ended within a slice given to [`Decoder::feed`].
#[derive(Debug)]
pub struct Frames<'d, 'b, M> {
    decoder: &'d mut Decoder<M>,
    bytes: &'b [u8],
}

impl<M: DeserializeOwned> Iterator for Frames<'_, '_, M> {
    type Item = Result<Frame<M>, LinkError>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some((&byte, rest)) = self.bytes.split_first() {
            self.bytes = rest;
            if let Some(result) = self.decoder.push(byte) {
                return Some(result);
            }
        }
        None
    }
}
