//! Dual-axis inclinometers: the [`Inclinometer`] trait, a register-map driver over
//! [`crate::modbus`] ([`modbus::ModbusInclinometer`]) and the BWSENSING 0x77 binary protocol
//! ([`bwsensing::BwInclinometer`]).
//!
//! η and μ are the tilt angles of \[G\] Eq. 4, `i_g = [sin η, sin μ, √(1 − sin²η − sin²μ)]`:
//! η is the reading of the inclinometer's x axis, μ of its y axis.

pub mod bwsensing;
pub mod modbus;

use crate::error::{DriverError, Transient};
use crate::transport::TransportError;

pub use tscal_core::inclinometer::Tilt;

/// One dual-axis reading with its quality.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TiltReading {
    /// η and μ, radians.
    pub tilt: Tilt,
    /// Whether the reading can be used.
    pub status: TiltStatus,
}

impl TiltReading {
    /// A reading classified against `range_rad` and a device status word (0 = fine).
    pub fn classify(tilt: Tilt, range_rad: f64, device_status: u16) -> Self {
        let status = if device_status != 0 {
            TiltStatus::DeviceFlag(device_status)
        } else if tilt.eta.abs() > range_rad || tilt.mu.abs() > range_rad {
            TiltStatus::OverRange
        } else {
            TiltStatus::Valid
        };
        Self { tilt, status }
    }
}

/// The quality of a [`TiltReading`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TiltStatus {
    /// Within range, no device flag.
    Valid,
    /// |η| or |μ| beyond the configured measuring range (±15° in \[G\]): the value is the
    /// sensor's saturated output, not the tilt.
    OverRange,
    /// The device's status register is non-zero (meaning device-specific, e.g. temperature
    /// out of range, self-test failed).
    DeviceFlag(u16),
}

/// Why an inclinometer read failed.
#[derive(Debug, thiserror::Error)]
pub enum InclinometerFailure {
    /// The port failed, closed, or the device did not answer in time (transient as the
    /// [`TransportError`] says).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A Modbus reply was wrong (CRC, slave, function, exception, length; transient as the
    /// [`crate::modbus::FrameError`] says).
    #[error("Modbus: {0}")]
    Modbus(#[from] crate::modbus::FrameError),
    /// A BWSENSING reply was wrong (header, checksum, command, BCD digits). Transient.
    #[error("BWSENSING: {0}")]
    Bwsensing(#[from] bwsensing::FrameError),
    /// A register decoded to a non-finite number (a float32 NaN from a failing sensor).
    /// Not transient: the sensor itself reports garbage.
    #[error("register value is not a finite number")]
    NotFinite,
}

impl Transient for InclinometerFailure {
    fn is_transient(&self) -> bool {
        match self {
            Self::Transport(e) => e.is_transient(),
            Self::Modbus(e) => e.is_transient(),
            Self::Bwsensing(e) => e.is_transient(),
            Self::NotFinite => false,
        }
    }
}

/// A failed inclinometer exchange, with instrument, request and raw reply.
pub type InclinometerError = DriverError<InclinometerFailure>;

/// A dual-axis inclinometer.
pub trait Inclinometer {
    /// Takes one reading of η and μ.
    fn read_tilt(&mut self) -> Result<TiltReading, InclinometerError>;
}
