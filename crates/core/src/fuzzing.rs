//! The checks behind the fuzz targets in `fuzz/` and the corpus tests in `tests/fuzz_corpus.rs`,
//! kept here so that both run the same code. Not part of the API.
//!
//! Each function takes arbitrary bytes and panics only when a parser breaks a promise it makes
//! (a panic inside the parser, or a decoded value that does not survive its encoder): a panic
//! here is a finding, never a rejected input.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::calibration::{BLOB_LEN, SensorCalibration, blob_crc, offset};
use crate::link::{
    self, CRC_LEN, Decoder, Frame, HostMessage, LinkError, MAX_BODY_LEN, MAX_ENCODED_LEN,
    SensorMessage,
};

/// [`SensorCalibration::decode`] on `bytes`, and on `bytes` with a correct CRC when they are
/// [`BLOB_LEN`] long (so that mutated blobs reach the field checks). A blob that decodes must
/// re-encode to the same bytes.
pub fn calibration_blob(bytes: &[u8]) {
    check_blob(bytes);
    if let Ok(blob) = <[u8; BLOB_LEN]>::try_from(bytes) {
        let mut fixed = blob;
        fixed[offset::CRC..].copy_from_slice(&blob_crc(&blob).to_le_bytes());
        check_blob(&fixed);
    }
}

fn check_blob(bytes: &[u8]) {
    if let Ok(calibration) = SensorCalibration::decode(bytes) {
        assert_eq!(
            calibration.encode()[..],
            *bytes,
            "a decoded blob re-encodes to other bytes"
        );
    }
}

/// The link decoders of both directions fed `bytes` as a byte stream, then fed `bytes` as a
/// frame body with a correct CRC and COBS framing (so that mutated bodies reach postcard).
///
/// Checked: the decoder's counters agree with what it yielded; a body framed correctly yields
/// exactly one result, a message or [`LinkError::Malformed`]; every decoded frame re-encodes
/// into a frame that decodes and re-encodes to the same bytes; a received calibration upload
/// goes through [`calibration_blob`] as the sensor would decode it.
pub fn link_stream(bytes: &[u8]) {
    stream::<HostMessage>(bytes);
    stream::<SensorMessage>(bytes);
    let mut framed = [0u8; MAX_ENCODED_LEN];
    if let Some(frame) = frame_body(bytes, &mut framed) {
        assert!(
            matches!(
                single::<HostMessage>(frame),
                Ok(_) | Err(LinkError::Malformed { .. })
            ),
            "a correctly framed body failed below postcard"
        );
        assert!(
            matches!(
                single::<SensorMessage>(frame),
                Ok(_) | Err(LinkError::Malformed { .. })
            ),
            "a correctly framed body failed below postcard"
        );
    }
}

/// A message type of the link, with what the fuzz check does with a decoded one.
trait Message: Serialize + DeserializeOwned {
    /// Runs the message's payload through its own parser, if it carries one.
    fn check_payload(&self) {}
}

impl Message for HostMessage {
    fn check_payload(&self) {
        if let HostMessage::CalibrationUpload(blob) = self {
            calibration_blob(blob.as_slice());
        }
    }
}

impl Message for SensorMessage {
    fn check_payload(&self) {
        if let SensorMessage::Calibration(blob) = self {
            calibration_blob(blob.as_slice());
        }
    }
}

fn stream<M: Message>(bytes: &[u8]) {
    let mut decoder = Decoder::<M>::new();
    let mut yielded = link::DecoderStats::default();
    for result in decoder.feed(bytes) {
        let counter = match result {
            Ok(frame) => {
                check_frame(&frame);
                &mut yielded.frames
            }
            Err(LinkError::Oversize) => &mut yielded.oversize_frames,
            Err(LinkError::Cobs) => &mut yielded.cobs_errors,
            Err(LinkError::Malformed { .. }) => &mut yielded.malformed_frames,
            Err(LinkError::TooShort { .. } | LinkError::Crc { .. }) => &mut yielded.crc_errors,
            Err(e @ (LinkError::MessageTooLarge | LinkError::BufferTooSmall { .. })) => {
                panic!("the decoder yielded an encoder error: {e:?}")
            }
        };
        *counter += 1;
    }
    assert_eq!(decoder.stats(), yielded, "decoder counters disagree");
}

/// Re-encodes a decoded frame; the result must decode to a frame that encodes identically.
fn check_frame<M: Message>(frame: &Frame<M>) {
    frame.msg.check_payload();
    let mut first = [0u8; MAX_ENCODED_LEN];
    let encoded = link::encode(frame, &mut first).expect("a decoded frame re-encodes");
    let again = single::<M>(encoded).expect("a re-encoded frame decodes");
    let mut second = [0u8; MAX_ENCODED_LEN];
    let reencoded = link::encode(&again, &mut second).expect("a decoded frame re-encodes");
    assert_eq!(encoded, reencoded, "decode→encode is not stable");
}

/// Decodes a buffer that must hold exactly one frame.
fn single<M: Message>(encoded: &[u8]) -> Result<Frame<M>, LinkError> {
    let mut decoder = Decoder::<M>::new();
    let mut results = decoder.feed(encoded);
    let first = results.next().expect("a framed buffer yields a result");
    assert!(results.next().is_none(), "one frame yielded two results");
    first
}

/// `body` with its CRC, COBS-stuffed between delimiters as [`link::encode`] frames a message;
/// `None` when it is longer than a body can be.
fn frame_body<'b>(body: &[u8], out: &'b mut [u8; MAX_ENCODED_LEN]) -> Option<&'b [u8]> {
    if body.len() > MAX_BODY_LEN {
        return None;
    }
    let mut raw = [0u8; MAX_BODY_LEN + CRC_LEN];
    let raw_len = body.len() + CRC_LEN;
    raw[..body.len()].copy_from_slice(body);
    raw[body.len()..raw_len].copy_from_slice(&link::frame_crc(body).to_le_bytes());
    out[0] = corncobs::ZERO;
    // `out` holds `MAX_ENCODED_LEN` bytes, the worst case for a raw frame of at most
    // `MAX_BODY_LEN + CRC_LEN` bytes plus the leading delimiter.
    let stuffed_len = corncobs::encode_buf(&raw[..raw_len], &mut out[1..]);
    Some(&out[..1 + stuffed_len])
}
