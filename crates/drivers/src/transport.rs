//! Byte transport to an instrument: per-call deadlines over any `Read + Write` port, with the
//! two framings the instruments use — text lines ended by CR LF (GeoCOM, Zaber ASCII) and
//! 0x00-delimited frames (the sensor's COBS link) — plus exact-length reads for binary
//! protocols (Modbus RTU, BWSENSING).
//!
//! A plain `Read + Write` has no notion of time, so the transport asks the port for one thing
//! more: [`Port::set_read_timeout`], the longest a single `read` may block. The transport then
//! enforces a deadline per call by shortening that timeout as the deadline approaches. Serial
//! ports ([`serialport::TTYPort`], `Box<dyn SerialPort>`) and the in-memory [`duplex`] implement
//! it.

mod duplex;

use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

use crate::error::Transient;

pub use duplex::{DuplexEnd, duplex};

/// A byte port whose reads can be bounded in time.
pub trait Port: Read + Write {
    /// Sets the longest time one `read` call may block before it returns
    /// `io::ErrorKind::TimedOut` (or `WouldBlock`).
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;
}

#[cfg(unix)]
impl Port for serialport::TTYPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        serialport::SerialPort::set_timeout(self, timeout).map_err(io::Error::from)
    }
}

impl Port for Box<dyn serialport::SerialPort> {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout).map_err(io::Error::from)
    }
}

impl<P: Port + ?Sized> Port for &mut P {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        (**self).set_read_timeout(timeout)
    }
}

/// Why a transport call failed.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// Nothing complete arrived before the deadline: the instrument is busy, switched off, on
    /// another baud rate, or dropped the reply. `partial` holds what did arrive (possibly empty).
    /// Transient: a lost or late reply is the commonest glitch on a serial line.
    #[error(
        "no complete reply within {waited:?} (received so far: {})",
        printable(partial)
    )]
    TimedOut {
        /// How long the call waited.
        waited: Duration,
        /// Bytes received before the deadline that did not complete a frame.
        partial: Vec<u8>,
    },
    /// The other end went away: the cable was pulled, the USB adapter vanished or the virtual
    /// device closed its end (end of file, broken pipe or EIO on a pty).
    /// Not transient: the port must be reopened.
    #[error("the port was closed by the other end ({0})")]
    Disconnected(String),
    /// More than `limit` bytes arrived without a delimiter: wrong baud rate, wrong protocol or
    /// a stream of line noise.
    /// Transient: the run is dropped and the next frame can be read (a wrong baud rate keeps
    /// failing, which a bounded retry then reports).
    #[error("{limit} bytes without a delimiter (starts with {})", printable(head))]
    Overlong {
        /// The configured maximum frame length.
        limit: usize,
        /// The first bytes of the run, for the error message.
        head: Vec<u8>,
    },
    /// Any other I/O failure of the port (permissions, device errors).
    /// Not transient.
    #[error("port I/O failed: {0}")]
    Io(#[from] io::Error),
}

impl Transient for TransportError {
    fn is_transient(&self) -> bool {
        matches!(self, Self::TimedOut { .. } | Self::Overlong { .. })
    }
}

/// Renders bytes for an error message: printable ASCII as is, everything else as `\xHH`.
pub fn printable(bytes: &[u8]) -> String {
    let mut text = String::with_capacity(bytes.len());
    for &byte in bytes {
        match byte {
            b'\r' => text.push_str("\\r"),
            b'\n' => text.push_str("\\n"),
            0x20..=0x7e => text.push(char::from(byte)),
            _ => text.push_str(&format!("\\x{byte:02X}")),
        }
    }
    text
}

/// Renders bytes as space-separated upper-case hex (`01 03 00 00`), for binary protocols.
pub fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The longest frame a transport accepts by default before it reports
/// [`TransportError::Overlong`].
pub const DEFAULT_MAX_FRAME: usize = 4096;

/// A port plus its receive buffer; all reads take a per-call timeout.
///
/// Use one `Transport` per instrument. It owns the bytes that arrived after the last complete
/// frame, so frames are never split or lost between calls.
#[derive(Debug)]
pub struct Transport<P> {
    port: P,
    rx: Vec<u8>,
    max_frame: usize,
    /// The last read ended in a timeout: a late reply may still be on its way.
    late_reply_possible: bool,
}

/// How a read ends.
#[derive(Debug, Clone, Copy)]
enum Framing {
    /// Up to and including this byte; the frame excludes it.
    Delimiter(u8),
    /// Exactly this many bytes.
    Length(usize),
    /// Whatever is there, at least one byte.
    Any,
}

impl<P: Port> Transport<P> {
    /// Wraps `port` with the default maximum frame length.
    pub fn new(port: P) -> Self {
        Self {
            port,
            rx: Vec::new(),
            max_frame: DEFAULT_MAX_FRAME,
            late_reply_possible: false,
        }
    }

    /// Sets the longest accepted frame (bytes without a delimiter).
    pub fn with_max_frame(mut self, max_frame: usize) -> Self {
        self.max_frame = max_frame;
        self
    }

    /// The wrapped port.
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }

    /// Gives the port back (buffered, unread bytes are lost).
    pub fn into_inner(self) -> P {
        self.port
    }

    /// Writes all of `bytes` and flushes.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.port.write_all(bytes).map_err(classify)?;
        self.port.flush().map_err(classify)
    }

    /// Reads one line ended by LF (the CR before it, if any, is removed) and returns it without
    /// its terminator. Bytes that are not valid UTF-8 come back as U+FFFD.
    pub fn read_line(&mut self, timeout: Duration) -> Result<String, TransportError> {
        let mut line = self.read_framed(Framing::Delimiter(b'\n'), timeout)?;
        if line.last() == Some(&b'\r') {
            line.pop();
        }
        Ok(String::from_utf8_lossy(&line).into_owned())
    }

    /// Reads one frame ended by a 0x00 byte and returns it without the delimiter.
    pub fn read_zero_delimited(&mut self, timeout: Duration) -> Result<Vec<u8>, TransportError> {
        self.read_framed(Framing::Delimiter(0x00), timeout)
    }

    /// Reads exactly `count` bytes.
    pub fn read_exact(
        &mut self,
        count: usize,
        timeout: Duration,
    ) -> Result<Vec<u8>, TransportError> {
        self.read_framed(Framing::Length(count), timeout)
    }

    /// Returns the bytes buffered or, if there are none, waits up to `timeout` for at least
    /// one: for streams whose framing is done by the caller (the sensor link's decoder).
    pub fn read_some(&mut self, timeout: Duration) -> Result<Vec<u8>, TransportError> {
        self.read_framed(Framing::Any, timeout)
    }

    /// Throws away everything buffered and everything that arrives until the line has been
    /// quiet for `quiet` (or `max_wait` has passed). Returns the discarded bytes. Use it to
    /// drain a late reply after a timeout, before the next request.
    pub fn drain(
        &mut self,
        quiet: Duration,
        max_wait: Duration,
    ) -> Result<Vec<u8>, TransportError> {
        let mut discarded = std::mem::take(&mut self.rx);
        let end = Instant::now() + max_wait;
        let mut chunk = [0u8; 256];
        loop {
            let now = Instant::now();
            if now >= end {
                return Ok(discarded);
            }
            self.port.set_read_timeout(quiet.min(end - now))?;
            match self.port.read(&mut chunk) {
                Ok(0) => return Ok(discarded),
                Ok(n) => discarded.extend_from_slice(&chunk[..n]),
                Err(e) if is_timeout(&e) => return Ok(discarded),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(classify(e)),
            }
        }
    }

    /// Discards input left over from earlier exchanges; call it before writing a request.
    /// Normally that is what is buffered or has already arrived (no waiting); after a read
    /// timed out, a late reply may still be coming, so it waits until the line has been quiet
    /// for `quiet_after_timeout` (at most `max_wait`). Returns the number of bytes discarded.
    pub fn discard_stale(
        &mut self,
        quiet_after_timeout: Duration,
        max_wait: Duration,
    ) -> Result<usize, TransportError> {
        let quiet = if self.late_reply_possible {
            quiet_after_timeout
        } else {
            Duration::ZERO
        };
        self.late_reply_possible = false;
        Ok(self.drain(quiet, max_wait)?.len())
    }

    fn read_framed(
        &mut self,
        framing: Framing,
        timeout: Duration,
    ) -> Result<Vec<u8>, TransportError> {
        let start = Instant::now();
        let mut chunk = [0u8; 256];
        // Even with no time left, look once at what the port already holds: a caller whose
        // deadline has just passed still gets a reply that is there.
        let mut looked = false;
        loop {
            if let Some(frame) = self.take_frame(framing)? {
                return Ok(frame);
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout && looked {
                self.late_reply_possible = true;
                return Err(TransportError::TimedOut {
                    waited: elapsed,
                    partial: self.rx.clone(),
                });
            }
            self.port
                .set_read_timeout(timeout.saturating_sub(elapsed))?;
            looked = true;
            match self.port.read(&mut chunk) {
                Ok(0) => return Err(TransportError::Disconnected("end of file".into())),
                Ok(n) => self.rx.extend_from_slice(&chunk[..n]),
                Err(e) if is_timeout(&e) || e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(classify(e)),
            }
        }
    }

    /// Removes and returns the first complete frame from the buffer, if there is one.
    fn take_frame(&mut self, framing: Framing) -> Result<Option<Vec<u8>>, TransportError> {
        match framing {
            Framing::Delimiter(delimiter) => match self.rx.iter().position(|&b| b == delimiter) {
                Some(end) if end <= self.max_frame => {
                    let mut frame: Vec<u8> = self.rx.drain(..=end).collect();
                    frame.pop();
                    Ok(Some(frame))
                }
                Some(end) => Err(self.overlong(end + 1)),
                None if self.rx.len() > self.max_frame => Err(self.overlong(self.rx.len())),
                None => Ok(None),
            },
            Framing::Length(count) if self.rx.len() >= count => {
                Ok(Some(self.rx.drain(..count).collect()))
            }
            Framing::Length(_) => Ok(None),
            Framing::Any if self.rx.is_empty() => Ok(None),
            Framing::Any => Ok(Some(std::mem::take(&mut self.rx))),
        }
    }

    /// Drops the first `run` buffered bytes (an undelimited run) and reports them.
    fn overlong(&mut self, run: usize) -> TransportError {
        let dropped: Vec<u8> = self.rx.drain(..run).collect();
        TransportError::Overlong {
            limit: self.max_frame,
            head: dropped.into_iter().take(32).collect(),
        }
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
    )
}

/// Maps the ways a port reports a vanished peer onto [`TransportError::Disconnected`].
fn classify(e: io::Error) -> TransportError {
    const EIO: i32 = 5; // what Linux returns on a pty whose other end is closed
    let gone = matches!(
        e.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::UnexpectedEof
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::NotConnected
    ) || e.raw_os_error() == Some(EIO);
    if gone {
        TransportError::Disconnected(e.to_string())
    } else {
        TransportError::Io(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHORT: Duration = Duration::from_millis(50);

    #[test]
    fn lines_are_split_at_lf_and_lose_their_cr() {
        let (mut device, host) = duplex();
        let mut transport = Transport::new(host);
        device.write_all(b"%R1P,0,1:0\r\nsecond\npart").unwrap();
        assert_eq!(transport.read_line(SHORT).unwrap(), "%R1P,0,1:0");
        assert_eq!(transport.read_line(SHORT).unwrap(), "second");
        match transport.read_line(SHORT) {
            Err(TransportError::TimedOut { partial, .. }) => assert_eq!(partial, b"part"),
            other => panic!("expected a timeout, got {other:?}"),
        }
        device.write_all(b"ial\r\n").unwrap();
        assert_eq!(transport.read_line(SHORT).unwrap(), "partial");
    }

    #[test]
    fn zero_delimited_frames_and_exact_reads_share_the_buffer() {
        let (mut device, host) = duplex();
        let mut transport = Transport::new(host);
        device.write_all(&[1, 2, 0, 0, 7, 8, 9]).unwrap();
        assert_eq!(transport.read_zero_delimited(SHORT).unwrap(), vec![1, 2]);
        assert_eq!(
            transport.read_zero_delimited(SHORT).unwrap(),
            Vec::<u8>::new()
        );
        assert_eq!(transport.read_exact(2, SHORT).unwrap(), vec![7, 8]);
        assert!(matches!(
            transport.read_exact(2, SHORT),
            Err(TransportError::TimedOut { .. })
        ));
    }

    #[test]
    fn a_run_without_delimiter_is_overlong_and_dropped() {
        let (mut device, host) = duplex();
        let mut transport = Transport::new(host).with_max_frame(8);
        device.write_all(b"0123456789ABCDEF\nok\n").unwrap();
        assert!(matches!(
            transport.read_line(SHORT),
            Err(TransportError::Overlong { limit: 8, .. })
        ));
        assert_eq!(transport.read_line(SHORT).unwrap(), "ok");
    }

    #[test]
    fn drain_discards_pending_bytes() {
        let (mut device, host) = duplex();
        let mut transport = Transport::new(host);
        device.write_all(b"late reply\r\n").unwrap();
        let dropped = transport.drain(SHORT, Duration::from_secs(1)).unwrap();
        assert_eq!(dropped, b"late reply\r\n");
        assert!(matches!(
            transport.read_line(SHORT),
            Err(TransportError::TimedOut { .. })
        ));
    }

    #[test]
    fn a_closed_peer_is_a_disconnect() {
        let (device, host) = duplex();
        let mut transport = Transport::new(host);
        drop(device);
        assert!(matches!(
            transport.read_line(SHORT),
            Err(TransportError::Disconnected(_))
        ));
    }

    #[test]
    fn printable_escapes_control_bytes() {
        assert_eq!(printable(b"%R1P\r\n\x00\xff"), "%R1P\\r\\n\\x00\\xFF");
        assert_eq!(hex(&[0x01, 0xab]), "01 AB");
    }
}
