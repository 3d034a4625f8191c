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
//! warning flag is `--` when clear; flags starting with `F` are faults that stop the axis.
//! Positions are integers in the axis's native units (microsteps or encoder counts); the
//! conversion to radians is per-axis configuration, and the command words are data
//! ([`ZaberCommands`]) because firmware versions and other ASCII controllers differ there.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::{RotaryTable, TableAngles, TableError, TableFailure, TableTiming, poll_until_settled};
use crate::error::DriverError;
use crate::transport::{Port, Transport, TransportError, printable};

/// The checksum of the bytes between the start character and the `:`.
pub fn checksum(body: &str) -> u8 {
    body.bytes()
        .fold(0u8, |sum, b| sum.wrapping_add(b))
        .wrapping_neg()
}

/// Encodes a command line addressed to one axis, terminator included. `command` is the
/// command with its arguments (`"move abs 10000"`); an empty command asks for the status.
pub fn encode_command(
    device: u8,
    axis: u8,
    id: Option<u8>,
    command: &str,
    with_checksum: bool,
) -> String {
    let mut body = format!("{device} {axis}");
    if let Some(id) = id {
        body.push_str(&format!(" {id:02}"));
    }
    if !command.is_empty() {
        body.push(' ');
        body.push_str(command);
    }
    if with_checksum {
        format!("/{body}:{:02X}\n", checksum(&body))
    } else {
        format!("/{body}\n")
    }
}

/// A reply line (`@…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// The answering device number.
    pub device: u8,
    /// The answering axis (0 for the whole device).
    pub axis: u8,
    /// The echoed message id, if the command had one.
    pub id: Option<u8>,
    /// `OK` (true) or `RJ` (false).
    pub accepted: bool,
    /// `BUSY` (true) or `IDLE` (false).
    pub busy: bool,
    /// The highest-priority warning flag, `--` when clear.
    pub flag: String,
    /// The data field (a position, a rejection reason, `0`).
    pub data: String,
}

impl Reply {
    /// True when the flag is a fault (`F…`).
    pub fn is_fault(&self) -> bool {
        self.flag.starts_with('F')
    }
}

/// Why a line is not a valid Zaber reply.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// The line does not start with `@`.
    #[error("not a reply line")]
    NotAReply,
    /// Fewer fields than a reply has; the line was cut off.
    #[error("reply has only {0} fields")]
    TooFewFields(usize),
    /// A field holds something the protocol does not allow there.
    #[error("field {field} is invalid: {text:?}")]
    BadField {
        /// Which field.
        field: &'static str,
        /// What was found.
        text: String,
    },
    /// The checksum after `:` does not match the line: bit errors on the cable.
    #[error("checksum mismatch: line says {received:02X}, computed {computed:02X}")]
    ChecksumMismatch {
        /// The checksum in the line.
        received: u8,
        /// The checksum of the line's content.
        computed: u8,
    },
}

/// The line after its start character without the `:CC` suffix, which (if present) must match.
fn verified_body(rest: &str) -> Result<&str, ParseError> {
    let Some((body, cc)) = rest.rsplit_once(':') else {
        return Ok(rest);
    };
    let received = u8::from_str_radix(cc, 16)
        .ok()
        .filter(|_| cc.len() == 2)
        .ok_or_else(|| ParseError::BadField {
            field: "checksum",
            text: cc.to_owned(),
        })?;
    let computed = checksum(body);
    if received != computed {
        return Err(ParseError::ChecksumMismatch { received, computed });
    }
    Ok(body)
}

/// Parses a reply line (terminator removed). A checksum, if present, is verified.
pub fn parse_reply(line: &str) -> Result<Reply, ParseError> {
    let line = line.strip_suffix('\r').unwrap_or(line);
    let rest = line.strip_prefix('@').ok_or(ParseError::NotAReply)?;
    let body = verified_body(rest)?;
    let mut fields: Vec<&str> = body.split(' ').collect();
    // The optional message id sits between axis and reply flag.
    let id = match fields.get(2) {
        Some(text) if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) => {
            let id = text.parse::<u8>().map_err(|_| ParseError::BadField {
                field: "id",
                text: (*text).to_owned(),
            })?;
            fields.remove(2);
            Some(id)
        }
        _ => None,
    };
    if fields.len() < 6 {
        return Err(ParseError::TooFewFields(fields.len()));
    }
    let number = |field: &'static str, text: &str| {
        text.parse::<u8>().map_err(|_| ParseError::BadField {
            field,
            text: text.to_owned(),
        })
    };
    let choice = |field: &'static str, text: &str, yes: &str, no: &str| match text {
        t if t == yes => Ok(true),
        t if t == no => Ok(false),
        _ => Err(ParseError::BadField {
            field,
            text: text.to_owned(),
        }),
    };
    if fields[4].len() != 2 || !fields[4].is_ascii() {
        return Err(ParseError::BadField {
            field: "flag",
            text: fields[4].to_owned(),
        });
    }
    Ok(Reply {
        device: number("device", fields[0])?,
        axis: number("axis", fields[1])?,
        id,
        accepted: choice("reply flag", fields[2], "OK", "RJ")?,
        busy: choice("status", fields[3], "BUSY", "IDLE")?,
        flag: fields[4].to_owned(),
        data: fields[5..].join(" "),
    })
}

/// Encodes a reply line, terminator included (for the virtual table).
pub fn encode_reply(reply: &Reply, with_checksum: bool) -> String {
    let id = reply.id.map(|id| format!(" {id:02}")).unwrap_or_default();
    let body = format!(
        "{:02} {}{id} {} {} {} {}",
        reply.device,
        reply.axis,
        if reply.accepted { "OK" } else { "RJ" },
        if reply.busy { "BUSY" } else { "IDLE" },
        reply.flag,
        reply.data
    );
    if with_checksum {
        format!("@{body}:{:02X}\r\n", checksum(&body))
    } else {
        format!("@{body}\r\n")
    }
}

/// A command line as the device sees it (for the virtual table).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Command {
    /// Addressed device (0 = all).
    pub device: u8,
    /// Addressed axis (0 = all axes of the device).
    pub axis: u8,
    /// The message id to echo, if any.
    pub id: Option<u8>,
    /// The command words and arguments, space-separated (empty for a status query).
    pub words: Vec<String>,
}

/// Parses a command line (terminator removed). A checksum, if present, is verified.
pub fn parse_command(line: &str) -> Result<Command, ParseError> {
    let line = line.trim_end_matches(['\r', '\n']);
    let rest = line.strip_prefix('/').ok_or(ParseError::NotAReply)?;
    let body = verified_body(rest)?;
    let mut words = body.split_whitespace();
    let mut number = |field: &'static str| match words.next() {
        Some(text) => text.parse::<u8>().map_err(|_| ParseError::BadField {
            field,
            text: text.to_owned(),
        }),
        None => Ok(0),
    };
    let device = number("device")?;
    let axis = number("axis")?;
    let mut words = words.peekable();
    let id = match words.peek() {
        Some(text) if text.bytes().all(|b| b.is_ascii_digit()) => {
            let text = words.next().unwrap_or_default();
            Some(text.parse::<u8>().map_err(|_| ParseError::BadField {
                field: "id",
                text: text.to_owned(),
            })?)
        }
        _ => None,
    };
    Ok(Command {
        device,
        axis,
        id,
        words: words.map(str::to_owned).collect(),
    })
}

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
    /// Native position units per radian, signed to fix the direction (e.g. a 1/64-microstep
    /// stage with 0.000234375° per step has 244 462.9 units per radian).
    pub units_per_rad: f64,
}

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

/// A rotary table on Zaber ASCII controllers, one axis per table angle.
#[derive(Debug)]
pub struct ZaberTable<P> {
    transport: Transport<P>,
    config: ZaberConfig,
    last_id: u8,
}

impl<P: Port> ZaberTable<P> {
    /// A table over `transport`.
    pub fn new(transport: Transport<P>, config: ZaberConfig) -> Self {
        Self {
            transport,
            config,
            last_id: 0,
        }
    }

    /// Sends `command` to `axis` and returns its reply; `RJ` and fault flags become errors.
    fn exchange(&mut self, axis: ZaberAxis, command: &str) -> Result<Reply, TableError> {
        // A failing discard is not this call's error; the read below will report it.
        let _ = self
            .transport
            .discard_stale(Duration::from_millis(20), self.config.timing.timeout);
        self.last_id = (self.last_id + 1) % 100;
        let id = self.last_id;
        let line = encode_command(
            axis.device,
            axis.axis,
            Some(id),
            command,
            self.config.checksum,
        );
        let request = line.trim_end().to_owned();
        let fail = |reply: &str, kind| DriverError {
            instrument: self.config.instrument.clone(),
            request: request.clone(),
            reply: reply.to_owned(),
            kind,
        };
        self.transport
            .write_all(line.as_bytes())
            .map_err(|e| fail("", e.into()))?;
        let deadline = Instant::now() + self.config.timing.timeout;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            let raw = match self.transport.read_line(remaining) {
                Ok(raw) => raw,
                Err(e) => {
                    let partial = match &e {
                        TransportError::TimedOut { partial, .. } => printable(partial),
                        _ => String::new(),
                    };
                    return Err(fail(&partial, e.into()));
                }
            };
            // Skip info/alert lines and noise before the reply on the same line.
            let Some(start) = raw.find('@') else { continue };
            let reply = parse_reply(&raw[start..]).map_err(|e| fail(&raw, e.into()))?;
            if self.config.checksum && !raw.contains(':') {
                return Err(fail(
                    &raw,
                    ParseError::BadField {
                        field: "checksum",
                        text: String::new(),
                    }
                    .into(),
                ));
            }
            if (reply.device, reply.axis, reply.id) != (axis.device, axis.axis, Some(id)) {
                continue; // a late reply to an earlier command
            }
            if !reply.accepted {
                return Err(fail(&raw, TableFailure::Rejected(reply.data)));
            }
            if reply.is_fault() {
                return Err(fail(&raw, TableFailure::Fault(reply.flag)));
            }
            return Ok(reply);
        }
    }

    fn read_position(&mut self, axis: ZaberAxis) -> Result<f64, TableError> {
        let command = self.config.commands.get_position.clone();
        let reply = self.exchange(axis, &command)?;
        let units: i64 = reply.data.trim().parse().map_err(|_| DriverError {
            instrument: self.config.instrument.clone(),
            request: command,
            reply: reply.data.clone(),
            kind: TableFailure::Malformed(ParseError::BadField {
                field: "position",
                text: reply.data.clone(),
            }),
        })?;
        // i64 → f64 loses nothing for any real stage's travel (< 2^53 units).
        Ok(units as f64 / axis.units_per_rad)
    }
}

impl<P: Port> RotaryTable for ZaberTable<P> {
    fn move_to(&mut self, target: TableAngles) -> Result<(), TableError> {
        for (axis, angle_rad) in
            self.config
                .axes
                .into_iter()
                .zip([target.alpha, target.beta, target.gamma])
        {
            let units = angle_rad * axis.units_per_rad;
            // Beyond ±2^53 the rounding is no longer exact; no stage travels that far.
            if !units.is_finite() || units.abs() > 9.0e15 {
                return Err(DriverError {
                    instrument: self.config.instrument.clone(),
                    request: format!("{} {angle_rad} rad", self.config.commands.move_abs),
                    reply: String::new(),
                    kind: TableFailure::TargetOutOfRange { angle_rad },
                });
            }
            let command = format!("{} {}", self.config.commands.move_abs, units.round() as i64);
            self.exchange(axis, &command)?;
        }
        Ok(())
    }

    fn position(&mut self) -> Result<TableAngles, TableError> {
        let [a, b, c] = self.config.axes;
        Ok(TableAngles {
            alpha: self.read_position(a)?,
            beta: self.read_position(b)?,
            gamma: self.read_position(c)?,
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
