//! Three-axis rotary tables: the [`RotaryTable`] trait the acquisition sequencer drives, with
//! two publicly documented ASCII dialects behind it — [`zaber`] (Zaber ASCII, exercised against
//! the virtual table) and [`pi_gcs`] (PI GCS 2.0, scripted tests only).
//!
//! Angles follow \[G\] Eq. 10, `r_from_base(α, β, γ) = Rx(γ) · Ry(β) · Rz(α)`: α turns about the
//! vertical (horizontal rotation), β about the table's y axis (vertical rotation), γ about its
//! x axis (roll). Always radians at this API; each controller converts to its own units.

pub mod pi_gcs;
pub mod zaber;

use std::time::Duration;

pub use tscal_core::table::TableAngles;

use crate::error::{DriverError, Transient};
use crate::transport::TransportError;

/// Why a table command failed.
#[derive(Debug, thiserror::Error)]
pub enum TableFailure {
    /// The port failed, closed, or the controller did not answer in time (transient as the
    /// [`TransportError`] says).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The reply line is not in the controller's protocol (noise, truncation, bad checksum).
    /// Transient.
    #[error("malformed reply: {0}")]
    Malformed(#[from] zaber::ParseError),
    /// A PI GCS reply is not `<axis>=<value>` lines for the axes asked (wrong axis ids in the
    /// configuration, or noise; transient as the [`pi_gcs::ParseError`] says).
    #[error("malformed GCS reply: {0}")]
    MalformedGcs(#[from] pi_gcs::ParseError),
    /// The controller refused the command (`RJ` with its reason, e.g. `BADDATA` for a target
    /// beyond the travel limits, `BADCOMMAND` for a command this firmware lacks). Transient
    /// only for Zaber's `AGAIN` ("send the command again").
    #[error("command rejected: {0}")]
    Rejected(String),
    /// The axis reports a fault flag (Zaber `F…`: stalled, driver disabled, encoder error);
    /// the axis has stopped and needs attention. Not transient.
    #[error("axis fault flag {flag} ({})", zaber::flags::flag_meaning(.0), flag = .0)]
    Fault(String),
    /// The requested angle is not finite or does not fit the controller's position range.
    /// Not transient.
    #[error("target {angle_rad} rad is outside what the axis can represent")]
    TargetOutOfRange {
        /// The requested angle.
        angle_rad: f64,
    },
    /// The axes were still moving when the settle timeout ran out (a stall, or a timeout too
    /// short for the move). Not transient.
    #[error("axes still moving after {0:?}")]
    NotSettled(Duration),
    /// The axis has no reference position (Zaber `WR`) or was not homed (`WH`), so absolute
    /// positions are about an arbitrary zero and the stage refuses absolute moves; homing was
    /// not allowed ([`zaber::HomingPolicy::Refuse`]) or did not clear the flag. Not transient.
    #[error(
        "axis {axis} of device {device} is not referenced ({flag}: {}); home it, or allow \
         homing at start-up",
        zaber::flags::flag_meaning(flag)
    )]
    NotReferenced {
        /// The device.
        device: u8,
        /// The axis.
        axis: u8,
        /// The flag that says so.
        flag: String,
    },
    /// A configured device did not answer the start-up broadcast: wrong device number, a
    /// device switched off, or a broken daisy chain. Not transient.
    #[error("device {device} is not on the chain (devices that answered: {found:?})")]
    DeviceMissing {
        /// The configured device.
        device: u8,
        /// The devices that answered.
        found: Vec<u8>,
    },
    /// The axis reports no units per turn (`limit.cycle.dist` = 0): it is not a rotary axis.
    /// Not transient.
    #[error("axis {axis} of device {device} is not rotary (limit.cycle.dist = 0)")]
    NotRotary {
        /// The device.
        device: u8,
        /// The axis.
        axis: u8,
    },
}

impl Transient for TableFailure {
    fn is_transient(&self) -> bool {
        match self {
            Self::Transport(e) => e.is_transient(),
            Self::Malformed(e) => e.is_transient(),
            Self::MalformedGcs(e) => e.is_transient(),
            Self::Rejected(reason) => reason == "AGAIN",
            Self::Fault(_)
            | Self::TargetOutOfRange { .. }
            | Self::NotSettled(_)
            | Self::NotReferenced { .. }
            | Self::DeviceMissing { .. }
            | Self::NotRotary { .. } => false,
        }
    }
}

/// How long a table driver waits: per reply, between settle polls, and after settling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableTiming {
    /// Reply timeout per command.
    #[serde(rename = "timeout_ms", with = "crate::duration_ms")]
    pub timeout: Duration,
    /// Pause between status polls while waiting to settle.
    #[serde(rename = "poll_interval_ms", with = "crate::duration_ms")]
    pub poll_interval: Duration,
    /// Extra wait after all axes report settled, for the mechanics to stop ringing.
    #[serde(rename = "settle_dwell_ms", with = "crate::duration_ms")]
    pub settle_dwell: Duration,
}

/// Polls `settled` until it returns true, then waits the dwell; gives `not_settled()` once
/// `timeout` has passed. Shared by every dialect's [`RotaryTable::wait_settled`].
fn poll_until_settled(
    timing: &TableTiming,
    timeout: Duration,
    mut settled: impl FnMut() -> Result<bool, TableError>,
    not_settled: impl FnOnce() -> TableError,
) -> Result<(), TableError> {
    let start = std::time::Instant::now();
    loop {
        if settled()? {
            std::thread::sleep(timing.settle_dwell);
            return Ok(());
        }
        if start.elapsed() >= timeout {
            return Err(not_settled());
        }
        std::thread::sleep(timing.poll_interval);
    }
}

/// A failed table exchange, with instrument, request and raw reply.
pub type TableError = DriverError<TableFailure>;

/// A three-axis rotary table.
pub trait RotaryTable {
    /// Starts moving all three axes to `target` and returns without waiting for the motion.
    fn move_to(&mut self, target: TableAngles) -> Result<(), TableError>;

    /// The current axis angles, as the controller reports them (moving or not).
    fn position(&mut self) -> Result<TableAngles, TableError>;

    /// Blocks until every axis is idle (plus the controller's configured settle dwell) and
    /// returns the settled position; [`TableFailure::NotSettled`] after `timeout`.
    fn wait_settled(&mut self, timeout: Duration) -> Result<TableAngles, TableError>;

    /// Stops all axes (decelerating), e.g. on Ctrl-C or an error elsewhere.
    fn stop(&mut self) -> Result<(), TableError>;
}
