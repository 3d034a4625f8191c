//! An in-memory, thread-safe byte pipe pair with read timeouts — a serial cable for tests that
//! must not depend on ptys (and so also run on Windows).

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use super::Port;

/// One direction of the cable.
#[derive(Debug, Default)]
struct Pipe {
    state: Mutex<PipeState>,
    readable: Condvar,
}

#[derive(Debug, Default)]
struct PipeState {
    bytes: VecDeque<u8>,
    /// Set when either end drops: no more bytes will come, writes are refused.
    closed: bool,
}

/// One end of an in-memory cable made by [`duplex`]. Reads block up to the read timeout
/// (default 1 s) and then fail with `TimedOut`; once the other end is dropped, reads return the
/// remaining bytes and then end of file, and writes fail with `BrokenPipe`.
#[derive(Debug)]
pub struct DuplexEnd {
    rx: Arc<Pipe>,
    tx: Arc<Pipe>,
    timeout: Duration,
}

/// Makes a connected pair of in-memory ends: bytes written to one are read from the other.
pub fn duplex() -> (DuplexEnd, DuplexEnd) {
    let a_to_b = Arc::new(Pipe::default());
    let b_to_a = Arc::new(Pipe::default());
    let timeout = Duration::from_secs(1);
    (
        DuplexEnd {
            rx: Arc::clone(&b_to_a),
            tx: Arc::clone(&a_to_b),
            timeout,
        },
        DuplexEnd {
            rx: a_to_b,
            tx: b_to_a,
            timeout,
        },
    )
}

impl Read for DuplexEnd {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        let deadline = Instant::now() + self.timeout;
        let mut state = self.rx.state.lock().unwrap_or_else(PoisonError::into_inner);
        loop {
            if !state.bytes.is_empty() {
                let count = buf.len().min(state.bytes.len());
                for (slot, byte) in buf.iter_mut().zip(state.bytes.drain(..count)) {
                    *slot = byte;
                }
                return Ok(count);
            }
            if state.closed {
                return Ok(0);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "duplex read timed out",
                ));
            }
            state = self
                .rx
                .readable
                .wait_timeout(state, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

impl Write for DuplexEnd {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut state = self.tx.state.lock().unwrap_or_else(PoisonError::into_inner);
        if state.closed {
            return Err(io::Error::new(
                io::ErrorKind::BrokenPipe,
                "the other duplex end is gone",
            ));
        }
        state.bytes.extend(buf);
        self.tx.readable.notify_all();
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Port for DuplexEnd {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.timeout = timeout;
        Ok(())
    }
}

impl Drop for DuplexEnd {
    fn drop(&mut self) {
        for pipe in [&self.rx, &self.tx] {
            pipe.state
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .closed = true;
            pipe.readable.notify_all();
        }
    }
}
