//! Modbus RTU framing (Modbus over Serial Line v1.02) as pure functions, and a small
//! synchronous master over a [`Transport`]:
//!
//! ```text
//! read request:  slave | 0x03/0x04 | start_hi start_lo | count_hi count_lo | crc_lo crc_hi
//! read reply:    slave | 0x03/0x04 | byte count | data… (big-endian registers) | crc_lo crc_hi
//! exception:     slave | function | 0x80 | code | crc_lo crc_hi
//! ```
//!
//! CRC-16/MODBUS (reflected 0xA001, init 0xFFFF) over everything before it, sent low byte
//! first. The master reads the reply by length (the 3.5-character silence of the spec is not
//! needed to delimit a reply whose length the header gives), and flushes stale input before
//! every request.

use std::time::Duration;

use crc::{CRC_16_MODBUS, Crc};
use serde::{Deserialize, Serialize};

use crate::error::Transient;
use crate::transport::{Port, Transport, TransportError, hex};

const CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_MODBUS);

/// The most registers one read may ask for (spec: 125).
pub const MAX_READ_REGISTERS: u16 = 125;

/// CRC-16/MODBUS of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC.checksum(bytes)
}

fn with_crc(mut frame: Vec<u8>) -> Vec<u8> {
    let crc = crc16(&frame);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

/// Which register table a read addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReadFunction {
    /// 0x03, read holding registers.
    Holding,
    /// 0x04, read input registers.
    Input,
}

impl ReadFunction {
    /// The function code.
    pub fn code(self) -> u8 {
        match self {
            Self::Holding => 0x03,
            Self::Input => 0x04,
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        match code {
            0x03 => Some(Self::Holding),
            0x04 => Some(Self::Input),
            _ => None,
        }
    }
}

/// Why a Modbus frame is not the expected one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Fewer bytes than the smallest valid frame. Transient (a truncated frame).
    #[error("frame of {0} bytes is too short")]
    TooShort(usize),
    /// The CRC does not match: bit errors on the bus, or two devices answering at once.
    /// Transient.
    #[error("CRC mismatch: frame says {received:04X}, computed {computed:04X}")]
    Crc {
        /// The CRC in the frame.
        received: u16,
        /// The CRC of the frame's content.
        computed: u16,
    },
    /// Another slave answered (address clash on the bus, or a late reply). Transient.
    #[error("reply from slave {found}, expected {expected}")]
    WrongSlave {
        /// The address that was asked.
        expected: u8,
        /// The address that answered.
        found: u8,
    },
    /// The reply's function code is not the request's (a late reply to another request, or
    /// corruption). Transient.
    #[error("reply has function {found:#04x}, expected {expected:#04x}")]
    WrongFunction {
        /// The request's function.
        expected: u8,
        /// The reply's function.
        found: u8,
    },
    /// The device answered with an exception (01 illegal function, 02 illegal data address —
    /// usually a wrong register map —, 03 illegal data value, 04 device failure, 05
    /// acknowledge, 06 slave device busy). Transient only for 05 and 06, which the Modbus
    /// application protocol defines as "try again later"; the others are a configuration or
    /// device fault.
    #[error("exception {0:#04x} from the device")]
    Exception(u8),
    /// The byte count does not match the registers asked for (corruption). Transient.
    #[error("reply holds {found} data bytes, expected {expected}")]
    ByteCount {
        /// Bytes for the requested registers.
        expected: usize,
        /// Bytes in the reply.
        found: usize,
    },
    /// A request with a function this module does not serve, or a register count of 0 or
    /// more than 125. Not transient.
    #[error("unsupported request: function {function:#04x}, {count} registers")]
    UnsupportedRequest {
        /// The function code.
        function: u8,
        /// The register count.
        count: u16,
    },
}

/// Modbus exception 05, ACKNOWLEDGE: the slave accepted a long request; poll again later.
pub const EXCEPTION_ACKNOWLEDGE: u8 = 0x05;
/// Modbus exception 06, SLAVE DEVICE BUSY: retry later.
pub const EXCEPTION_BUSY: u8 = 0x06;

impl Transient for FrameError {
    fn is_transient(&self) -> bool {
        match self {
            Self::Exception(code) => matches!(*code, EXCEPTION_ACKNOWLEDGE | EXCEPTION_BUSY),
            Self::UnsupportedRequest { .. } => false,
            Self::TooShort(_)
            | Self::Crc { .. }
            | Self::WrongSlave { .. }
            | Self::WrongFunction { .. }
            | Self::ByteCount { .. } => true,
        }
    }
}

/// Checks and strips the CRC.
fn verified(frame: &[u8]) -> Result<&[u8], FrameError> {
    if frame.len() < 4 {
        return Err(FrameError::TooShort(frame.len()));
    }
    let (body, crc) = frame.split_at(frame.len() - 2);
    let received = u16::from_le_bytes([crc[0], crc[1]]);
    let computed = crc16(body);
    if received != computed {
        return Err(FrameError::Crc { received, computed });
    }
    Ok(body)
}

/// A read request as the slave sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadRequest {
    /// Slave address.
    pub slave: u8,
    /// Which table.
    pub function: ReadFunction,
    /// First register.
    pub start: u16,
    /// Number of registers.
    pub count: u16,
}

impl ReadRequest {
    /// The request frame, CRC included.
    pub fn encode(&self) -> Vec<u8> {
        let [start_hi, start_lo] = self.start.to_be_bytes();
        let [count_hi, count_lo] = self.count.to_be_bytes();
        with_crc(vec![
            self.slave,
            self.function.code(),
            start_hi,
            start_lo,
            count_hi,
            count_lo,
        ])
    }

    /// Parses a request frame (8 bytes with CRC).
    pub fn parse(frame: &[u8]) -> Result<Self, FrameError> {
        let body = verified(frame)?;
        let &[slave, function, start_hi, start_lo, count_hi, count_lo] = body else {
            return Err(FrameError::TooShort(frame.len()));
        };
        let count = u16::from_be_bytes([count_hi, count_lo]);
        let function = ReadFunction::from_code(function)
            .filter(|_| (1..=MAX_READ_REGISTERS).contains(&count))
            .ok_or(FrameError::UnsupportedRequest { function, count })?;
        Ok(Self {
            slave,
            function,
            start: u16::from_be_bytes([start_hi, start_lo]),
            count,
        })
    }

    /// The length of the reply frame this request expects, CRC included.
    pub fn reply_len(&self) -> usize {
        5 + 2 * usize::from(self.count)
    }

    /// Encodes the slave's reply carrying `registers`.
    pub fn encode_reply(&self, registers: &[u16]) -> Vec<u8> {
        let mut frame = vec![self.slave, self.function.code()];
        // A reply holds at most 125 registers (250 bytes), so the count fits a byte.
        frame.push(u8::try_from(registers.len() * 2).unwrap_or(u8::MAX));
        frame.extend(registers.iter().flat_map(|r| r.to_be_bytes()));
        with_crc(frame)
    }

    /// Encodes an exception reply to this request.
    pub fn encode_exception(&self, code: u8) -> Vec<u8> {
        with_crc(vec![self.slave, self.function.code() | 0x80, code])
    }

    /// Parses the reply to this request into its registers.
    pub fn parse_reply(&self, frame: &[u8]) -> Result<Vec<u16>, FrameError> {
        let body = verified(frame)?;
        let (slave, function) = (body[0], body[1]);
        if slave != self.slave {
            return Err(FrameError::WrongSlave {
                expected: self.slave,
                found: slave,
            });
        }
        if function == self.function.code() | 0x80 {
            return Err(FrameError::Exception(body.get(2).copied().unwrap_or(0)));
        }
        if function != self.function.code() {
            return Err(FrameError::WrongFunction {
                expected: self.function.code(),
                found: function,
            });
        }
        let expected = 2 * usize::from(self.count);
        let data = body.get(3..).unwrap_or_default();
        if body.get(2).map(|&n| usize::from(n)) != Some(expected) || data.len() != expected {
            return Err(FrameError::ByteCount {
                expected,
                found: data.len(),
            });
        }
        Ok(data
            .chunks_exact(2)
            .map(|pair| u16::from_be_bytes([pair[0], pair[1]]))
            .collect())
    }
}

/// Why a master read failed.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    /// The port failed, closed, or the slave did not answer in time (transient as the
    /// [`TransportError`] says).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The reply frame is wrong (CRC, slave, function, exception, length; transient as the
    /// [`FrameError`] says).
    #[error(transparent)]
    Frame(#[from] FrameError),
}

impl Transient for MasterError {
    fn is_transient(&self) -> bool {
        match self {
            Self::Transport(e) => e.is_transient(),
            Self::Frame(e) => e.is_transient(),
        }
    }
}

/// A Modbus RTU master on one serial line.
#[derive(Debug)]
pub struct Master<P> {
    transport: Transport<P>,
    timeout: Duration,
}

impl<P: Port> Master<P> {
    /// A master over `transport` waiting `timeout` for each reply.
    pub fn new(transport: Transport<P>, timeout: Duration) -> Self {
        Self { transport, timeout }
    }

    /// Reads registers. On failure, returns the request and whatever reply bytes arrived (as
    /// hex) with the error, for the caller's error context.
    pub fn read(
        &mut self,
        request: &ReadRequest,
    ) -> Result<Vec<u16>, (String, String, MasterError)> {
        let frame = request.encode();
        let shown = hex(&frame);
        // Stale bytes (a late reply, line noise) would shift the framing: drop them first.
        let _ = self
            .transport
            .discard_stale(Duration::from_millis(20), self.timeout);
        self.transport
            .write_all(&frame)
            .map_err(|e| (shown.clone(), String::new(), e.into()))?;
        // An exception reply is 5 bytes, a normal one reply_len(); read the common header first.
        let mut reply = self
            .transport
            .read_exact(5, self.timeout)
            .map_err(|e| (shown.clone(), partial(&e), e.into()))?;
        if reply[1] & 0x80 == 0 && request.reply_len() > 5 {
            let rest = self
                .transport
                .read_exact(request.reply_len() - 5, self.timeout)
                .map_err(|e| {
                    (
                        shown.clone(),
                        format!("{} {}", hex(&reply), partial(&e)),
                        e.into(),
                    )
                })?;
            reply.extend_from_slice(&rest);
        }
        request.parse_reply(&reply).map_err(|e| {
            // Whatever follows a bad frame is garbage too.
            let _ = self
                .transport
                .drain(Duration::from_millis(20), self.timeout);
            (shown, hex(&reply), e.into())
        })
    }
}

fn partial(e: &TransportError) -> String {
    match e {
        TransportError::TimedOut { partial, .. } => hex(partial),
        _ => String::new(),
    }
}
