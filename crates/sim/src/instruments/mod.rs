//! Virtual instruments: a TS15 speaking GeoCOM, a Zaber rotary table, a Modbus or BWSENSING
//! inclinometer, and the attitude sensor's link, each serving the device end of a
//! pseudo-terminal pair on its own thread, so the real drivers (and `tscal acquire`) talk to
//! them exactly as to hardware. The pty parts ([`VirtualInstrument`], [`rig`]) are Unix only
//! (`serialport::TTYPort::pair`); the physics, faults and protocols build everywhere.
//!
//! Every instrument reads the bench through a [`BenchPhysics`] shared between them (the table
//! moves the scene; the station, inclinometer and sensor observe it) — the simulator's noisy
//! [`VirtualBench`], or the noise-free [`SimplePhysics`] — and each has switchable [`Faults`]
//! that apply to its replies.

pub mod faults;
pub mod inclinometer;
pub mod physics;
#[cfg(unix)]
pub mod rig;
pub mod sensor;
pub mod table;
pub mod ts15;
pub mod virtual_bench;

#[cfg(unix)]
use std::io::{self, Read, Write};
#[cfg(unix)]
use std::sync::Arc;
#[cfg(unix)]
use std::sync::atomic::{AtomicBool, Ordering};
#[cfg(unix)]
use std::thread::JoinHandle;
#[cfg(unix)]
use std::time::Duration;

#[cfg(unix)]
use serialport::{SerialPort, TTYPort};
#[cfg(unix)]
use tscal_drivers::serial::SerialSettings;

pub use faults::Faults;
pub use physics::{BenchPhysics, SharedPhysics, SimplePhysics, StationView};
pub use virtual_bench::VirtualBench;

#[cfg(unix)]
/// How often a device thread wakes up to look for requests and ticks.
const POLL: Duration = Duration::from_millis(2);

/// The protocol side of a virtual device: turns received bytes into replies.
pub trait Protocol: Send + 'static {
    /// Consumes the complete requests at the front of `rx` (leaving an incomplete tail) and
    /// returns the replies, one entry per reply message (faults apply per message).
    fn on_bytes(
        &mut self,
        rx: &mut Vec<u8>,
        physics: &SharedPhysics,
        faults: &Faults,
    ) -> Vec<Vec<u8>>;

    /// Called on every poll; returns unsolicited messages (a streaming sensor's frames).
    fn on_tick(&mut self, _physics: &SharedPhysics, _faults: &Faults) -> Vec<Vec<u8>> {
        Vec::new()
    }
}

#[cfg(unix)]
/// A running virtual instrument: its thread, its faults, and the host end of its port until
/// [`VirtualInstrument::take_port`] hands it to a driver.
#[derive(Debug)]
pub struct VirtualInstrument {
    name: String,
    host_end: Option<TTYPort>,
    faults: Arc<Faults>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

#[cfg(unix)]
/// Why a virtual instrument could not start.
#[derive(Debug, thiserror::Error)]
#[error("cannot open a pseudo-terminal pair for {name}: {source}")]
pub struct SpawnError {
    /// The instrument.
    pub name: String,
    /// The OS error.
    #[source]
    pub source: serialport::Error,
}

#[cfg(unix)]
impl VirtualInstrument {
    /// Starts `protocol` on a new pty pair, observing `physics`.
    pub fn spawn(
        name: impl Into<String>,
        protocol: impl Protocol,
        physics: SharedPhysics,
    ) -> Result<Self, SpawnError> {
        let name = name.into();
        let spawn_error = |source| SpawnError {
            name: name.clone(),
            source,
        };
        let (mut device_end, host_end) = TTYPort::pair().map_err(spawn_error)?;
        device_end.set_timeout(POLL).map_err(spawn_error)?;
        let faults = Arc::new(Faults::default());
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (faults, stop) = (Arc::clone(&faults), Arc::clone(&stop));
            std::thread::Builder::new()
                .name(format!("virtual {name}"))
                .spawn(move || serve(device_end, protocol, &physics, &faults, &stop))
                .map_err(|e| spawn_error(serialport::Error::from(e)))?
        };
        Ok(Self {
            name,
            host_end: Some(host_end),
            faults,
            stop,
            thread: Some(thread),
        })
    }

    /// The instrument's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The host end of the port (what a driver opens), once.
    pub fn take_port(&mut self) -> Option<TTYPort> {
        self.host_end.take()
    }

    /// The host end of the port set up with `settings`, once: the settings are passed through
    /// to the pseudo-terminal as to a real port, which accepts them but cannot enforce parity
    /// (see `tscal_drivers::serial`).
    pub fn take_port_with(
        &mut self,
        settings: &SerialSettings,
    ) -> Option<Result<TTYPort, serialport::Error>> {
        let mut port = self.host_end.take()?;
        Some(settings.apply(&mut port).map(|()| port))
    }

    /// The fault switches, shared with the device thread.
    pub fn faults(&self) -> &Faults {
        &self.faults
    }
}

#[cfg(unix)]
impl Drop for VirtualInstrument {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            // A device thread that panicked has nothing left to clean up.
            let _ = thread.join();
        }
    }
}

#[cfg(unix)]
/// The device thread: read, answer, tick, apply faults; until stopped, vanished, or the host
/// end is gone.
fn serve(
    mut port: TTYPort,
    mut protocol: impl Protocol,
    physics: &SharedPhysics,
    faults: &Faults,
    stop: &AtomicBool,
) {
    let mut rx = Vec::new();
    let mut chunk = [0u8; 512];
    while !stop.load(Ordering::Relaxed) && !faults.has_vanished() {
        match port.read(&mut chunk) {
            Ok(0) => return,
            Ok(n) => rx.extend_from_slice(&chunk[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) => {}
            // The host end closed (EIO on Linux): nobody is listening any more.
            Err(_) => return,
        }
        let mut outgoing = protocol.on_bytes(&mut rx, physics, faults);
        outgoing.extend(protocol.on_tick(physics, faults));
        for message in outgoing {
            let Some(bytes) = faults.apply(message) else {
                continue;
            };
            // A full pty buffer (host not reading) loses the message, like a UART overrun.
            if port.write_all(&bytes).is_err() {
                continue;
            }
        }
    }
    // Dropping `port` here closes the device end: the host sees a vanished device.
}

/// Locks the shared physics, recovering it if another instrument's thread panicked while
/// holding it (the scene itself is still consistent: every update is a single assignment).
pub(crate) fn lock(
    physics: &SharedPhysics,
) -> std::sync::MutexGuard<'_, dyn BenchPhysics + 'static> {
    physics
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Splits complete lines (ended by LF, CR removed) off the front of `rx`.
pub(crate) fn take_lines(rx: &mut Vec<u8>) -> Vec<String> {
    let mut lines = Vec::new();
    while let Some(end) = rx.iter().position(|&b| b == b'\n') {
        let mut line: Vec<u8> = rx.drain(..=end).collect();
        line.pop();
        if line.last() == Some(&b'\r') {
            line.pop();
        }
        lines.push(String::from_utf8_lossy(&line).into_owned());
    }
    lines
}
