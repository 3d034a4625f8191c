//! The image's output on the semihosting console: one line per event, for the host check.
//!
//! ```text
//! record <index>                 before the records' answers (decimal index in the input file)
//! frame <hex>                    one encoded sensor link frame, both 0x00 delimiters included
//! input-error <description>      the input file is unreadable; the run stops
//! stack-high-water-bytes <n>     deepest stack use since reset
//! stack-region-bytes <n>         RAM available to the stack
//! end <records>                  the run finished; records processed
//! ```
//!
//! The `frame` lines concatenated are exactly the byte stream the sensor would send on its serial
//! link; the other lines are the test harness's bookkeeping.

use core::fmt::Write;

use cortex_m_semihosting::hio::{self, HostStream};

/// The console, or nothing when no host is attached (then the run's output is lost, and
/// only the exit status remains).
#[derive(Clone, Copy)]
pub struct Console {
    stdout: Option<HostStream>,
}

impl core::fmt::Debug for Console {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Console")
            .field("attached", &self.stdout.is_some())
            .finish()
    }
}

impl Console {
    /// Opens the host's standard output.
    pub fn open() -> Self {
        Self {
            stdout: hio::hstdout().ok(),
        }
    }

    /// Writes `bytes` as a `frame` line in lowercase hex.
    pub fn frame(&mut self, bytes: &[u8]) {
        const HEX: &[u8; 16] = b"0123456789abcdef";
        let Some(stdout) = self.stdout.as_mut() else {
            return;
        };
        // Console output failing has no remedy on the sensor: the line is then lost, and the
        // host check reports the missing frame.
        let _ = stdout.write_all(b"frame ");
        let mut chunk = [0u8; 64];
        for pair in bytes.chunks(chunk.len() / 2) {
            for (byte, hex) in pair.iter().zip(chunk.chunks_exact_mut(2)) {
                hex[0] = HEX[usize::from(byte >> 4)];
                hex[1] = HEX[usize::from(byte & 0x0f)];
            }
            let _ = stdout.write_all(&chunk[..2 * pair.len()]);
        }
        let _ = stdout.write_all(b"\n");
    }

    /// Writes a `<key> <value>` line.
    pub fn line(&mut self, key: &str, value: impl core::fmt::Display) {
        if let Some(stdout) = self.stdout.as_mut() {
            let _ = writeln!(stdout, "{key} {value}");
        }
    }
}
