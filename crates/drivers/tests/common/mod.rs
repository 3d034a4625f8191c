//! Test support: a scripted serial port that checks the exact bytes a driver sends and
//! answers with the exact bytes a device would.
#![allow(dead_code)] // each test binary uses its own part of this module

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::time::Duration;

use tscal_drivers::transport::{Port, hex};

/// One step of a conversation with a device.
#[derive(Debug, Clone)]
pub enum Step {
    /// The driver must write exactly these bytes next.
    Expect(Vec<u8>),
    /// The device then answers with these bytes.
    Reply(Vec<u8>),
}

/// `Expect` from text.
pub fn expect(text: &str) -> Step {
    Step::Expect(text.as_bytes().to_vec())
}

/// `Reply` from text.
pub fn reply(text: &str) -> Step {
    Step::Reply(text.as_bytes().to_vec())
}

/// A port that plays a script. Reads with nothing to deliver sleep for the read timeout and
/// then time out, like a silent serial line.
#[derive(Debug)]
pub struct ScriptedPort {
    steps: VecDeque<Step>,
    written: Vec<u8>,
    readable: VecDeque<u8>,
    timeout: Duration,
}

impl ScriptedPort {
    pub fn new(steps: impl IntoIterator<Item = Step>) -> Self {
        let mut port = Self {
            steps: steps.into_iter().collect(),
            written: Vec::new(),
            readable: VecDeque::new(),
            timeout: Duration::ZERO,
        };
        port.release_replies();
        port
    }

    /// Panics unless the whole script was played and nothing unexpected was written.
    pub fn finish(&self) {
        assert!(
            self.steps.is_empty(),
            "script not finished, next step: {:?}",
            self.steps.front()
        );
        assert!(
            self.written.is_empty(),
            "unexpected bytes written: {}",
            hex(&self.written)
        );
    }

    fn release_replies(&mut self) {
        while let Some(Step::Reply(bytes)) = self.steps.front() {
            self.readable.extend(bytes.iter().copied());
            self.steps.pop_front();
        }
    }
}

impl Write for ScriptedPort {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.written.extend_from_slice(buf);
        while let Some(Step::Expect(expected)) = self.steps.front() {
            let n = expected.len().min(self.written.len());
            assert_eq!(
                String::from_utf8_lossy(&self.written[..n]),
                String::from_utf8_lossy(&expected[..n]),
                "driver wrote {} where the device expects {}",
                hex(&self.written[..n]),
                hex(&expected[..n])
            );
            if self.written.len() < expected.len() {
                break;
            }
            self.written.drain(..expected.len());
            self.steps.pop_front();
            self.release_replies();
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Read for ScriptedPort {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.readable.is_empty() {
            std::thread::sleep(self.timeout);
            return Err(io::Error::new(io::ErrorKind::TimedOut, "script is silent"));
        }
        let n = buf.len().min(self.readable.len());
        for (slot, byte) in buf.iter_mut().zip(self.readable.drain(..n)) {
            *slot = byte;
        }
        Ok(n)
    }
}

impl Port for ScriptedPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.timeout = timeout;
        Ok(())
    }
}
