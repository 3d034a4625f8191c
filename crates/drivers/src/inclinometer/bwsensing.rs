//! The BWSENSING 0x77 binary protocol, in the two-byte-address form of the BWM826 manual
//! (<https://manuals.online/bw-sensing/measuring-instrument/bwm826/user-manual/wmt6>):
//!
//! ```text
//! frame = 0x77 | LEN | ADDR_hi ADDR_lo | CMD | DATA… | CS
//! LEN   = bytes after 0x77, CS included;  CS = (Σ LEN…last DATA byte) & 0xFF
//! read angles: CMD 0x04, no data          77 05 00 00 04 09
//! reply:       CMD 0x84, X Y Z, 4 bytes each, packed BCD: sign nibble (0 +, 1 −),
//!              3 integer digits, 4 fraction digits, degrees (00 02 01 30 = +2.0130°)
//! ```

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::{Inclinometer, InclinometerError, InclinometerFailure, Tilt, TiltReading};
use crate::error::{DriverError, Transient};
use crate::transport::{Port, Transport, TransportError, hex};

/// First byte of every frame.
pub const HEADER: u8 = 0x77;
/// The read-angles command; the reply's command is `READ_ANGLES | 0x80`.
pub const READ_ANGLES: u8 = 0x04;
/// Bit set in a reply's command byte.
pub const REPLY_BIT: u8 = 0x80;

/// Why a BWSENSING frame is not valid. Every variant is transient: each is what line noise,
/// a truncated frame or a late reply produces, and the next request is framed afresh.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The frame does not start with 0x77.
    #[error("frame starts with {0:#04x}, not 0x77")]
    BadHeader(u8),
    /// LEN disagrees with the frame's length, or is below the minimum of 5.
    #[error("length byte {declared} does not fit a frame of {actual} bytes")]
    BadLength {
        /// The LEN byte.
        declared: u8,
        /// Bytes actually present after 0x77.
        actual: usize,
    },
    /// The sum checksum does not match: bit errors on the line.
    #[error("checksum {received:#04x}, computed {computed:#04x}")]
    Checksum {
        /// The CS byte.
        received: u8,
        /// The sum of the frame's content.
        computed: u8,
    },
    /// The reply comes from another address or answers another command.
    #[error(
        "reply from address {address:#06x} with command {command:#04x} is not the one asked for"
    )]
    Unexpected {
        /// The reply's address.
        address: u16,
        /// The reply's command.
        command: u8,
    },
    /// The angle data is not 12 bytes of packed BCD with a 0/1 sign nibble.
    #[error("angle data is not packed BCD: {0}")]
    BadBcd(String),
}

impl Transient for FrameError {
    fn is_transient(&self) -> bool {
        true
    }
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Device address.
    pub address: u16,
    /// Command byte (with [`REPLY_BIT`] on replies).
    pub command: u8,
    /// Data bytes.
    pub data: Vec<u8>,
}

fn sum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0u8, |s, &b| s.wrapping_add(b))
}

impl Frame {
    /// Encodes the frame with header, length and checksum.
    pub fn encode(&self) -> Vec<u8> {
        // LEN counts LEN, address (2), command, data and CS; data is at most a few bytes.
        let len = u8::try_from(self.data.len() + 5).unwrap_or(u8::MAX);
        let [hi, lo] = self.address.to_be_bytes();
        let mut body = vec![len, hi, lo, self.command];
        body.extend_from_slice(&self.data);
        let cs = sum(&body);
        let mut frame = vec![HEADER];
        frame.extend(body);
        frame.push(cs);
        frame
    }

    /// Parses one complete frame.
    pub fn parse(frame: &[u8]) -> Result<Self, FrameError> {
        let (&header, rest) = frame.split_first().ok_or(FrameError::BadLength {
            declared: 0,
            actual: 0,
        })?;
        if header != HEADER {
            return Err(FrameError::BadHeader(header));
        }
        let declared = rest.first().copied().unwrap_or(0);
        if usize::from(declared) != rest.len() || declared < 5 {
            return Err(FrameError::BadLength {
                declared,
                actual: rest.len(),
            });
        }
        let (body, cs) = rest.split_at(rest.len() - 1);
        let computed = sum(body);
        if computed != cs[0] {
            return Err(FrameError::Checksum {
                received: cs[0],
                computed,
            });
        }
        Ok(Self {
            address: u16::from_be_bytes([body[1], body[2]]),
            command: body[3],
            data: body[4..].to_vec(),
        })
    }
}

/// Decodes one 4-byte packed-BCD angle in degrees.
pub fn decode_bcd_deg(bytes: [u8; 4]) -> Option<f64> {
    let nibbles: Vec<u8> = bytes.iter().flat_map(|b| [b >> 4, b & 0x0f]).collect();
    if nibbles.iter().any(|&n| n > 9) || nibbles[0] > 1 {
        return None;
    }
    let magnitude = nibbles[1..]
        .iter()
        .fold(0u32, |acc, &d| acc * 10 + u32::from(d));
    let deg = f64::from(magnitude) / 10_000.0;
    Some(if nibbles[0] == 1 { -deg } else { deg })
}

/// Encodes degrees as packed BCD (rounded to 0.0001°), or `None` beyond ±999.9999°.
pub fn encode_bcd_deg(deg: f64) -> Option<[u8; 4]> {
    let magnitude = (deg.abs() * 10_000.0).round();
    if !magnitude.is_finite() || magnitude > 9_999_999.0 {
        return None;
    }
    // Checked just above: 0 ≤ magnitude ≤ 9 999 999.
    let mut rest = magnitude as u32;
    let mut nibbles = [0u8; 8];
    for slot in nibbles[1..].iter_mut().rev() {
        *slot = (rest % 10) as u8;
        rest /= 10;
    }
    nibbles[0] = u8::from(deg < 0.0 && magnitude > 0.0);
    Some([0, 1, 2, 3].map(|i| (nibbles[2 * i] << 4) | nibbles[2 * i + 1]))
}

/// Decodes the 12 data bytes of a read-angles reply into (x, y, z) degrees.
pub fn decode_angles(data: &[u8]) -> Result<[f64; 3], FrameError> {
    let bad = || FrameError::BadBcd(hex(data));
    if data.len() != 12 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (slot, chunk) in out.iter_mut().zip(data.chunks_exact(4)) {
        *slot = decode_bcd_deg([chunk[0], chunk[1], chunk[2], chunk[3]]).ok_or_else(bad)?;
    }
    Ok(out)
}

/// Settings of a [`BwInclinometer`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BwConfig {
    /// Name used in errors.
    pub instrument: String,
    /// Device address (0 for a single device).
    pub address: u16,
    /// Reply timeout.
    #[serde(rename = "timeout_ms", with = "crate::duration_ms")]
    pub timeout: Duration,
    /// The measuring range; readings beyond are flagged [`super::TiltStatus::OverRange`].
    pub range_rad: f64,
}

/// A BWSENSING inclinometer; η is its X angle, μ its Y angle.
#[derive(Debug)]
pub struct BwInclinometer<P> {
    transport: Transport<P>,
    config: BwConfig,
}

impl<P: Port> BwInclinometer<P> {
    /// A driver over `transport`.
    pub fn new(transport: Transport<P>, config: BwConfig) -> Self {
        Self { transport, config }
    }

    /// Reads one frame, skipping bytes before the 0x77 header.
    fn read_frame(&mut self) -> Result<Vec<u8>, TransportError> {
        let deadline = Instant::now() + self.config.timeout;
        let remaining = || deadline.saturating_duration_since(Instant::now());
        loop {
            let byte = self.transport.read_exact(1, remaining())?;
            if byte[0] == HEADER {
                break;
            }
        }
        let len = self.transport.read_exact(1, remaining())?;
        let rest = self
            .transport
            .read_exact(usize::from(len[0]).saturating_sub(1), remaining())?;
        let mut frame = vec![HEADER, len[0]];
        frame.extend(rest);
        Ok(frame)
    }
}

impl<P: Port> Inclinometer for BwInclinometer<P> {
    fn read_tilt(&mut self) -> Result<TiltReading, InclinometerError> {
        self.read_angles().map_err(DriverError::logged)
    }
}

impl<P: Port> BwInclinometer<P> {
    /// One reading: the read-angles exchange, decoded and classified.
    fn read_angles(&mut self) -> Result<TiltReading, InclinometerError> {
        let request = Frame {
            address: self.config.address,
            command: READ_ANGLES,
            data: Vec::new(),
        }
        .encode();
        let instrument = self.config.instrument.clone();
        let fail = |reply: &[u8], kind| DriverError {
            instrument: instrument.clone(),
            request: hex(&request),
            reply: hex(reply),
            kind,
        };
        // Stale bytes (a late reply, line noise) are dropped first.
        let _ = self
            .transport
            .discard_stale(Duration::from_millis(20), self.config.timeout);
        self.transport
            .write_all(&request)
            .map_err(|e| fail(&[], e.into()))?;
        let raw = self.read_frame().map_err(|e| {
            let partial = match &e {
                TransportError::TimedOut { partial, .. } => partial.clone(),
                _ => Vec::new(),
            };
            fail(&partial, InclinometerFailure::Transport(e))
        })?;
        let frame = Frame::parse(&raw).map_err(|e| fail(&raw, e.into()))?;
        if frame.address != self.config.address || frame.command != READ_ANGLES | REPLY_BIT {
            let kind = FrameError::Unexpected {
                address: frame.address,
                command: frame.command,
            };
            return Err(fail(&raw, kind.into()));
        }
        let [x_deg, y_deg, _z_deg] =
            decode_angles(&frame.data).map_err(|e| fail(&raw, e.into()))?;
        let tilt = Tilt {
            eta: x_deg.to_radians(),
            mu: y_deg.to_radians(),
        };
        Ok(TiltReading::classify(tilt, self.config.range_rad, 0))
    }
}
