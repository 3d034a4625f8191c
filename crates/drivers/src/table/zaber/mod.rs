//! Zaber ASCII protocol (Zaber ASCII Protocol Manual, <https://www.zaber.com/protocol-manual>):
//!
//! ```text
//! command: /<device> <axis> [<id>] <command> [<args>][:<CC>]\n     /1 1 07 move abs 10000
//! reply:   @<dd> <a> [<id>] <OK|RJ> <IDLE|BUSY> <flag> <data>[:<CC>]\r\n   @01 1 07 OK IDLE -- 0
//! ```
//!
//! The optional message id (0…99) is echoed in the reply; the driver sends one with every
//! command so a late reply to a timed-out command is recognised and skipped.
//!
//! `CC` is two upper-case hex digits, `(−Σ bytes between the start character and ':') mod 256`
//! (`/1:CF`). Lines starting `#` (info) and `!` (alerts) are not replies and are skipped. The
//! warning flag is `--` when clear, and is classed as the manual does ([`flags`]).
//! Positions are integers in the axis's native units (microsteps or encoder counts); the
//! conversion to radians comes from the device itself: `limit.cycle.dist`, the native units of
//! one full turn of a rotary axis. The motion command words are data ([`ZaberCommands`])
//! because firmware versions and other ASCII controllers differ there.
//!
//! # Start-up
//!
//! A stage just powered up has no reference position (flag `WR`): it counts from wherever it
//! stood, and refuses absolute moves. [`ZaberTable::connect`] (run by the first move or
//! position read if not called before) therefore
//!
//! 1. asks every device on the chain for its id (`/0 0 get deviceid`, a broadcast) and checks
//!    that every configured device answered;
//! 2. reads each axis's device id, firmware (`get version`), serial number
//!    (`get system.serial`), peripheral id (`get peripheralid`), microstep resolution
//!    (`get resolution`) and native units per turn (`get limit.cycle.dist`), whose scale is the
//!    one used (a configured magnitude that differs is logged and ignored);
//! 3. reads every axis's flags (`warnings`): faults stop the start-up, warnings and notices are
//!    logged, and an axis with `WR` or `WH` is homed (`home`, then polled until idle) or — with
//!    [`HomingPolicy::Refuse`] — refused with an error naming the axis and the flag.
//!
//! Every time-out, late reply, flag, fault and homing is a `tracing` event (target
//! `tscal_drivers::table::zaber`); the library installs no subscriber.

mod codec;
pub mod flags;

use std::collections::HashMap;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::{RotaryTable, TableAngles, TableError, TableFailure, TableTiming, poll_until_settled};
use crate::error::DriverError;
use crate::transport::{Port, Transport, TransportError, printable};
use flags::{FlagClass, flag_class, flag_meaning, needs_homing, parse_warnings};

pub use codec::{
    Command, ParseError, Reply, checksum, encode_command, encode_reply, parse_command, parse_reply,
};

/// The command words that differ between Zaber firmware versions and other ASCII controllers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZaberCommands {
    /// Absolute move, followed by the target in native units (`"move abs"`).
    pub move_abs: String,
    /// Position query; the reply data is the position in native units (`"get pos"`).
    pub get_position: String,
    /// Decelerating stop (`"stop"`).
    pub stop: String,
}

impl Default for ZaberCommands {
    fn default() -> Self {
        Self {
            move_abs: "move abs".into(),
            get_position: "get pos".into(),
            stop: "stop".into(),
        }
    }
}

/// Where one table axis lives on the daisy chain and how its units map to radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZaberAxis {
    /// Device number on the chain (1…99).
    pub device: u8,
    /// Axis number on the device (1…9).
    pub axis: u8,
    /// Only the sign is used: it fixes the direction of the table angle against the axis's
    /// native direction (write `1` or `-1` to give the direction alone). The scale is the
    /// device's own (`limit.cycle.dist` / 2π, read at [`ZaberTable::connect`]); any other
    /// configured magnitude that differs from it by more than
    /// [`SCALE_TOLERANCE`] is logged as a warning and recorded in
    /// [`ZaberAxisInfo::configured_units_per_rad`]. (A 1/64-microstep stage with 0.000234375°
    /// per microstep turns 1 536 000 units a revolution, 244 461.99 units per radian.)
    pub units_per_rad: f64,
}

/// The largest relative difference between a configured and the device's scale that is not
/// worth a warning: a scale typed with six significant digits.
pub const SCALE_TOLERANCE: f64 = 1e-5;

/// Settings of a [`ZaberTable`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZaberConfig {
    /// Name used in errors, e.g. `"rotary table on /dev/ttyUSB1"`.
    pub instrument: String,
    /// The α, β, γ axes in that order.
    pub axes: [ZaberAxis; 3],
    /// Append and require `:CC` checksums.
    pub checksum: bool,
    /// Timeouts and settle polling.
    pub timing: TableTiming,
    /// The command words.
    pub commands: ZaberCommands,
}

/// What [`ZaberTable::connect`] does with an axis that has no reference position (`WR`) or
/// has not been homed (`WH`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum HomingPolicy {
    /// Home it (`home`) and wait up to `timeout` for it to finish.
    Home {
        /// How long homing one axis may take.
        #[serde(rename = "timeout_ms", with = "crate::duration_ms")]
        timeout: Duration,
    },
    /// Refuse to go on ([`TableFailure::NotReferenced`]): the operator homes the stage, e.g.
    /// because homing would sweep the mounted sensor through its cables.
    Refuse,
}

impl Default for HomingPolicy {
    /// Home, allowing 60 s per axis (a full turn at the slowest default speed of a rotary
    /// stage takes well under that).
    fn default() -> Self {
        Self::Home {
            timeout: Duration::from_secs(60),
        }
    }
}

/// What one axis said about itself at [`ZaberTable::connect`], for the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZaberAxisInfo {
    /// Device number on the chain.
    pub device: u8,
    /// Axis number on the device.
    pub axis: u8,
    /// The device's id (`get deviceid`), naming its product.
    pub device_id: String,
    /// The firmware version (`get version`).
    pub firmware: String,
    /// The device's serial number (`get system.serial`).
    pub serial: String,
    /// The peripheral (stage) id of the axis (`get peripheralid`; `0` on integrated devices).
    pub peripheral_id: String,
    /// Microsteps per full step (`get resolution`).
    pub resolution: u32,
    /// Native units of one full turn (`get limit.cycle.dist`).
    pub units_per_turn: u64,
    /// The scale in use, signed as configured: `units_per_turn / 2π`.
    pub units_per_rad: f64,
    /// The configuration's `units_per_rad`, for the record.
    pub configured_units_per_rad: f64,
    /// The flags the axis had before start-up (e.g. `["WR"]` just after power-up).
    pub flags_at_start: Vec<String>,
    /// Whether start-up homed the axis.
    pub homed: bool,
}

/// Setting and command words every Zaber ASCII firmware from 6.06 on understands.
mod words {
    pub const DEVICE_ID: &str = "get deviceid";
    pub const VERSION: &str = "get version";
    pub const SERIAL: &str = "get system.serial";
    pub const PERIPHERAL_ID: &str = "get peripheralid";
    pub const RESOLUTION: &str = "get resolution";
    pub const UNITS_PER_TURN: &str = "get limit.cycle.dist";
    pub const WARNINGS: &str = "warnings";
    pub const HOME: &str = "home";
}

/// How long the line must stay quiet before a broadcast's replies are taken as complete.
const BROADCAST_QUIET: Duration = Duration::from_millis(100);

/// A rotary table on Zaber ASCII controllers, one axis per table angle.
#[derive(Debug)]
pub struct ZaberTable<P> {
    transport: Transport<P>,
    config: ZaberConfig,
    homing: HomingPolicy,
    last_id: u8,
    /// What start-up found; `None` until it ran.
    info: Option<[ZaberAxisInfo; 3]>,
    /// The signed scale of every axis, from `info`.
    scales: Option<[f64; 3]>,
    /// The last flag each (device, axis) reported, to log changes once.
    flags_seen: HashMap<(u8, u8), String>,
}

impl<P: Port> ZaberTable<P> {
    /// A table over `transport` with the default [`HomingPolicy`]. Nothing is sent until
    /// [`ZaberTable::connect`] or the first command.
    pub fn new(transport: Transport<P>, config: ZaberConfig) -> Self {
        Self {
            transport,
            config,
            homing: HomingPolicy::default(),
            last_id: 0,
            info: None,
            scales: None,
            flags_seen: HashMap::new(),
        }
    }

    /// Uses `homing` for unreferenced axes.
    pub fn with_homing(mut self, homing: HomingPolicy) -> Self {
        self.homing = homing;
        self
    }

    /// What start-up found, once it ran.
    pub fn axes_info(&self) -> Option<&[ZaberAxisInfo; 3]> {
        self.info.as_ref()
    }

    /// Runs the start-up (see the module docs) unless it already ran, and returns what every
    /// axis said about itself.
    pub fn connect(&mut self) -> Result<[ZaberAxisInfo; 3], TableError> {
        if let Some(info) = &self.info {
            return Ok(info.clone());
        }
        let chain = self.broadcast(words::DEVICE_ID)?;
        tracing::info!(
            instrument = %self.config.instrument,
            devices = ?chain.iter().map(|reply| reply.device).collect::<Vec<_>>(),
            "devices on the chain",
        );
        let [a, b, c] = self.config.axes;
        let info = [
            self.start_axis(a, &chain)?,
            self.start_axis(b, &chain)?,
            self.start_axis(c, &chain)?,
        ];
        self.scales = Some(info.each_ref().map(|axis| axis.units_per_rad));
        self.info = Some(info.clone());
        Ok(info)
    }

    /// Start-up steps 2 and 3 for one axis; `chain` holds every device's `get deviceid` reply.
    fn start_axis(
        &mut self,
        axis: ZaberAxis,
        chain: &[Reply],
    ) -> Result<ZaberAxisInfo, TableError> {
        let Some(identity) = chain.iter().find(|reply| reply.device == axis.device) else {
            return Err(self.error(
                words::DEVICE_ID,
                "",
                TableFailure::DeviceMissing {
                    device: axis.device,
                    found: chain.iter().map(|reply| reply.device).collect(),
                },
            ));
        };
        let device_id = identity.data.clone();
        let device = ZaberAxis { axis: 0, ..axis };
        let firmware = self.exchange(device, words::VERSION)?.data;
        let serial = self.exchange(device, words::SERIAL)?.data;
        let peripheral_id = self.exchange(axis, words::PERIPHERAL_ID)?.data;
        let resolution = self.setting(axis, words::RESOLUTION)?;
        let units_per_turn: u64 = self.setting(axis, words::UNITS_PER_TURN)?;
        if units_per_turn == 0 {
            return Err(self.error(
                words::UNITS_PER_TURN,
                "0",
                TableFailure::NotRotary {
                    device: axis.device,
                    axis: axis.axis,
                },
            ));
        }
        // u64 → f64 is exact below 2^53; no stage turns that many units a revolution.
        let device_units_per_rad = units_per_turn as f64 / core::f64::consts::TAU;
        let configured = axis.units_per_rad.abs();
        // A magnitude of 1 states the direction only: nothing to compare (no stage turns one
        // unit a radian).
        let direction_only = (configured - 1.0).abs() < f64::EPSILON;
        let agrees =
            (configured - device_units_per_rad).abs() <= SCALE_TOLERANCE * device_units_per_rad;
        if !agrees && !direction_only {
            tracing::warn!(
                instrument = %self.config.instrument,
                device = axis.device,
                axis = axis.axis,
                configured_units_per_rad = axis.units_per_rad,
                device_units_per_rad,
                "the configured scale is not the device's; using the device's",
            );
        }
        let flags_at_start = self.warnings(axis)?;
        let homed = self.reference(axis, &flags_at_start)?;
        let info = ZaberAxisInfo {
            device: axis.device,
            axis: axis.axis,
            device_id,
            firmware,
            serial,
            peripheral_id,
            resolution,
            units_per_turn,
            units_per_rad: device_units_per_rad.copysign(axis.units_per_rad),
            configured_units_per_rad: axis.units_per_rad,
            flags_at_start,
            homed,
        };
        tracing::info!(
            instrument = %self.config.instrument,
            device = info.device,
            axis = info.axis,
            device_id = %info.device_id,
            firmware = %info.firmware,
            serial = %info.serial,
            peripheral_id = %info.peripheral_id,
            resolution = info.resolution,
            units_per_turn = info.units_per_turn,
            homed = info.homed,
            "axis ready",
        );
        Ok(info)
    }

    /// The axis's flags (`warnings`), each logged as its class says.
    fn warnings(&mut self, axis: ZaberAxis) -> Result<Vec<String>, TableError> {
        let reply = self.exchange(axis, words::WARNINGS)?;
        let flags = parse_warnings(&reply.data).ok_or_else(|| {
            self.error(
                words::WARNINGS,
                &reply.data,
                TableFailure::Malformed(ParseError::BadField {
                    field: "warnings",
                    text: reply.data.clone(),
                }),
            )
        })?;
        for flag in &flags {
            let meaning = flag_meaning(flag);
            match flag_class(flag) {
                FlagClass::Fault => {
                    tracing::error!(device = axis.device, axis = axis.axis, %flag, meaning, "axis fault");
                    return Err(self.error(
                        words::WARNINGS,
                        &reply.data,
                        TableFailure::Fault(flag.clone()),
                    ));
                }
                FlagClass::Warning => {
                    tracing::warn!(device = axis.device, axis = axis.axis, %flag, meaning, "axis warning");
                }
                FlagClass::Notice | FlagClass::Clear => {
                    tracing::info!(device = axis.device, axis = axis.axis, %flag, meaning, "axis notice");
                }
            }
        }
        Ok(flags)
    }

    /// Homes `axis` if `flags` say it needs it and the policy allows; returns whether it did.
    fn reference(&mut self, axis: ZaberAxis, flags: &[String]) -> Result<bool, TableError> {
        let Some(flag) = flags.iter().find(|flag| needs_homing(flag)).cloned() else {
            return Ok(false);
        };
        let not_referenced = |flag: String| TableFailure::NotReferenced {
            device: axis.device,
            axis: axis.axis,
            flag,
        };
        let HomingPolicy::Home { timeout } = self.homing else {
            return Err(self.error(words::WARNINGS, &flag, not_referenced(flag.clone())));
        };
        tracing::info!(
            instrument = %self.config.instrument,
            device = axis.device,
            axis = axis.axis,
            %flag,
            "homing an unreferenced axis",
        );
        self.exchange(axis, words::HOME)?;
        let timing = self.config.timing;
        let instrument = self.config.instrument.clone();
        let not_settled = || DriverError {
            instrument,
            request: words::HOME.into(),
            reply: String::new(),
            kind: TableFailure::NotSettled(timeout),
        };
        poll_until_settled(
            &timing,
            timeout,
            || Ok(!self.exchange(axis, "")?.busy),
            not_settled,
        )?;
        let after = self.warnings(axis)?;
        if let Some(flag) = after.into_iter().find(|flag| needs_homing(flag)) {
            return Err(self.error(words::HOME, &flag, not_referenced(flag.clone())));
        }
        tracing::info!(device = axis.device, axis = axis.axis, "homed");
        Ok(true)
    }

    /// A numeric setting of `axis`.
    fn setting<T: std::str::FromStr>(
        &mut self,
        axis: ZaberAxis,
        command: &str,
    ) -> Result<T, TableError> {
        let reply = self.exchange(axis, command)?;
        reply.data.trim().parse().map_err(|_| {
            self.error(
                command,
                &reply.data,
                TableFailure::Malformed(ParseError::BadField {
                    field: "setting",
                    text: reply.data.clone(),
                }),
            )
        })
    }

    /// The signed scale of every axis, running the start-up first if it has not run.
    fn scales(&mut self) -> Result<[f64; 3], TableError> {
        if let Some(scales) = self.scales {
            return Ok(scales);
        }
        Ok(self.connect()?.each_ref().map(|info| info.units_per_rad))
    }

    /// The failure of `request`, logged ([`DriverError::logged`]).
    fn error(&self, request: &str, reply: &str, kind: TableFailure) -> TableError {
        DriverError {
            instrument: self.config.instrument.clone(),
            request: request.to_owned(),
            reply: reply.to_owned(),
            kind,
        }
        .logged()
    }

    /// Sends `command` with a fresh message id to `device`/`axis` (0 = all) and returns the
    /// id and the request as shown in errors.
    fn send(&mut self, device: u8, axis: u8, command: &str) -> Result<(u8, String), TableError> {
        // A failing discard is not this call's error; the read after will report it.
        let _ = self
            .transport
            .discard_stale(Duration::from_millis(20), self.config.timing.timeout);
        self.last_id = (self.last_id + 1) % 100;
        let id = self.last_id;
        let line = encode_command(device, axis, Some(id), command, self.config.checksum);
        let request = line.trim_end().to_owned();
        self.transport
            .write_all(line.as_bytes())
            .map_err(|e| self.error(&request, "", e.into()))?;
        Ok((id, request))
    }

    /// Reads lines until a reply to message `id` from `axis` (of any device when `device` is
    /// 0) arrives within `wait`; `Ok(None)` if none did. Info and alert lines, noise and late
    /// replies to earlier commands are skipped.
    fn receive(
        &mut self,
        request: &str,
        (device, axis, id): (u8, u8, u8),
        wait: Duration,
    ) -> Result<Option<(String, Reply)>, TableError> {
        let deadline = Instant::now() + wait;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            let raw = match self.transport.read_line(remaining) {
                Ok(raw) => raw,
                Err(TransportError::TimedOut { partial, .. }) if partial.is_empty() => {
                    return Ok(None);
                }
                Err(e) => {
                    let partial = match &e {
                        TransportError::TimedOut { partial, .. } => printable(partial),
                        _ => String::new(),
                    };
                    return Err(self.error(request, &partial, e.into()));
                }
            };
            let Some(start) = raw.find('@') else { continue };
            let reply =
                parse_reply(&raw[start..]).map_err(|e| self.error(request, &raw, e.into()))?;
            if self.config.checksum && !raw.contains(':') {
                let missing = ParseError::BadField {
                    field: "checksum",
                    text: String::new(),
                };
                return Err(self.error(request, &raw, missing.into()));
            }
            let from_asked = device == 0 || reply.device == device;
            if !(from_asked && reply.axis == axis && reply.id == Some(id)) {
                tracing::debug!(
                    instrument = %self.config.instrument,
                    %request,
                    reply = %raw,
                    "skipped a reply to another command",
                );
                continue;
            }
            return Ok(Some((raw, reply)));
        }
    }

    /// Sends `command` to `axis` (`axis.axis = 0`: the whole device) and returns its reply,
    /// checked ([`ZaberTable::check`]).
    fn exchange(&mut self, axis: ZaberAxis, command: &str) -> Result<Reply, TableError> {
        let (id, request) = self.send(axis.device, axis.axis, command)?;
        let timeout = self.config.timing.timeout;
        match self.receive(&request, (axis.device, axis.axis, id), timeout)? {
            Some((raw, reply)) => self.check(&request, &raw, reply),
            None => {
                let timed_out = TransportError::TimedOut {
                    waited: timeout,
                    partial: Vec::new(),
                };
                Err(self.error(&request, "", timed_out.into()))
            }
        }
    }

    /// Sends `command` to axis `axis` of `device`, or with `axis = 0` to the whole device
    /// (`/1 0 get deviceid`), and returns its checked reply (`RJ`, faults and an unreferenced
    /// axis's refusal are errors). For every device at once, see [`ZaberTable::broadcast`].
    pub fn command(&mut self, device: u8, axis: u8, command: &str) -> Result<Reply, TableError> {
        let address = ZaberAxis {
            device,
            axis,
            units_per_rad: 1.0,
        };
        self.exchange(address, command)
    }

    /// Sends `command` to every device (`/0 0 …`) and returns each device's checked reply, in
    /// the order they came: replies are collected until the line has been quiet for 100 ms
    /// after the first (at most the reply timeout before it).
    pub fn broadcast(&mut self, command: &str) -> Result<Vec<Reply>, TableError> {
        let (id, request) = self.send(0, 0, command)?;
        let mut replies = Vec::new();
        let mut wait = self.config.timing.timeout;
        while let Some((raw, reply)) = self.receive(&request, (0, 0, id), wait)? {
            replies.push(self.check(&request, &raw, reply)?);
            wait = BROADCAST_QUIET;
        }
        if replies.is_empty() {
            tracing::warn!(instrument = %self.config.instrument, %request, "no device answered");
        }
        Ok(replies)
    }

    /// Turns `RJ` and fault flags into errors (`RJ` on an unreferenced axis into
    /// [`TableFailure::NotReferenced`]) and logs flags that changed.
    fn check(&mut self, request: &str, raw: &str, reply: Reply) -> Result<Reply, TableError> {
        let key = (reply.device, reply.axis);
        if self.flags_seen.get(&key) != Some(&reply.flag) {
            let meaning = flag_meaning(&reply.flag);
            let (device, axis, flag) = (reply.device, reply.axis, &reply.flag);
            match flag_class(flag) {
                FlagClass::Fault => tracing::error!(device, axis, %flag, meaning, "axis fault"),
                FlagClass::Warning => tracing::warn!(device, axis, %flag, meaning, "axis warning"),
                FlagClass::Notice => tracing::info!(device, axis, %flag, meaning, "axis notice"),
                FlagClass::Clear => tracing::info!(device, axis, "axis flags cleared"),
            }
            self.flags_seen.insert(key, reply.flag.clone());
        }
        if !reply.accepted {
            let kind = if needs_homing(&reply.flag) {
                TableFailure::NotReferenced {
                    device: reply.device,
                    axis: reply.axis,
                    flag: reply.flag,
                }
            } else {
                TableFailure::Rejected(reply.data)
            };
            return Err(self.error(request, raw, kind));
        }
        if reply.is_fault() {
            return Err(self.error(request, raw, TableFailure::Fault(reply.flag)));
        }
        Ok(reply)
    }

    fn read_position(&mut self, axis: ZaberAxis, units_per_rad: f64) -> Result<f64, TableError> {
        let command = self.config.commands.get_position.clone();
        let reply = self.exchange(axis, &command)?;
        let units: i64 = reply.data.trim().parse().map_err(|_| {
            self.error(
                &command,
                &reply.data,
                TableFailure::Malformed(ParseError::BadField {
                    field: "position",
                    text: reply.data.clone(),
                }),
            )
        })?;
        // i64 → f64 loses nothing for any real stage's travel (< 2^53 units).
        Ok(units as f64 / units_per_rad)
    }
}

impl<P: Port> RotaryTable for ZaberTable<P> {
    fn move_to(&mut self, target: TableAngles) -> Result<(), TableError> {
        let scales = self.scales()?;
        for ((axis, units_per_rad), angle_rad) in
            self.config
                .axes
                .into_iter()
                .zip(scales)
                .zip([target.alpha, target.beta, target.gamma])
        {
            let units = angle_rad * units_per_rad;
            // Beyond ±2^53 the rounding is no longer exact; no stage travels that far.
            if !units.is_finite() || units.abs() > 9.0e15 {
                let request = format!("{} {angle_rad} rad", self.config.commands.move_abs);
                return Err(self.error(&request, "", TableFailure::TargetOutOfRange { angle_rad }));
            }
            let command = format!("{} {}", self.config.commands.move_abs, units.round() as i64);
            self.exchange(axis, &command)?;
        }
        Ok(())
    }

    fn position(&mut self) -> Result<TableAngles, TableError> {
        let [sa, sb, sc] = self.scales()?;
        let [a, b, c] = self.config.axes;
        Ok(TableAngles {
            alpha: self.read_position(a, sa)?,
            beta: self.read_position(b, sb)?,
            gamma: self.read_position(c, sc)?,
        })
    }

    fn wait_settled(&mut self, timeout: Duration) -> Result<TableAngles, TableError> {
        let timing = self.config.timing;
        let instrument = self.config.instrument.clone();
        let not_settled = || DriverError {
            instrument,
            request: "status poll".into(),
            reply: String::new(),
            kind: TableFailure::NotSettled(timeout),
        };
        let idle = |table: &mut Self| -> Result<bool, TableError> {
            let mut busy = false;
            for axis in table.config.axes {
                busy |= table.exchange(axis, "")?.busy;
            }
            Ok(!busy)
        };
        poll_until_settled(&timing, timeout, || idle(self), not_settled)?;
        self.position()
    }

    fn stop(&mut self) -> Result<(), TableError> {
        let command = self.config.commands.stop.clone();
        for axis in self.config.axes {
            self.exchange(axis, &command)?;
        }
        Ok(())
    }
}
