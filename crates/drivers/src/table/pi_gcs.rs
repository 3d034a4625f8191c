//! PI General Command Set (GCS 2.0), after the PI C-863 manual MS249E §8: three-letter
//! mnemonics, `?` for queries, arguments separated by single spaces, LF-terminated:
//!
//! ```text
//! MOV 1 10.0 2 -5.5 3 0\n     move axes 1, 2, 3 (no reply; errors via ERR?)
//! POS? 1 2 3\n                1=10.0 \n2=-5.5 \n3=0\n   (every line but the last ends "SP LF")
//! ONT? 1 2 3\n                1=1 \n2=0 \n3=1\n         (on target)
//! STP\n                       stop all axes (sets error 10, "stopped by command")
//! ERR?\n                      0\n                        (last error code, cleared by reading)
//! ```
//!
//! Axis identifiers are strings (`1`, `A`); positions are in the controller's units (degrees on
//! PI rotary stages), converted by each axis's `units_per_rad`. The mnemonics are configuration
//! ([`GcsCommands`]) like Zaber's, so the same [`super::RotaryTable`] code serves both.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::{RotaryTable, TableAngles, TableError, TableFailure, TableTiming, poll_until_settled};
use crate::error::DriverError;
use crate::transport::{Port, Transport, TransportError, printable};

impl crate::error::Transient for ParseError {
    fn is_transient(&self) -> bool {
        !matches!(self, Self::WrongAxis { .. })
    }
}

/// The GCS error code `STP` leaves behind ("controller was stopped by command").
pub const ERROR_STOPPED_BY_COMMAND: i64 = 10;

/// Why a GCS reply could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// A line is not `<axis>=<value>` (noise or a truncated reply). Transient.
    #[error("line {0:?} is not <axis>=<value>")]
    NotAxisValue(String),
    /// A value is not a number of the expected kind (noise). Transient.
    #[error("{0:?} is not a number")]
    NotANumber(String),
    /// The reply lists other axes than those asked for: the configured axis ids are not the
    /// controller's. Not transient.
    #[error("reply names axis {found:?}, expected {expected:?}")]
    WrongAxis {
        /// The axis asked for.
        expected: String,
        /// The axis in the reply.
        found: String,
    },
}

/// Encodes a command with `<axis> <value>` pairs (or bare axis ids for queries), LF included.
pub fn encode(command: &str, args: &[String]) -> String {
    let mut line = command.to_owned();
    for arg in args {
        line.push(' ');
        line.push_str(arg);
    }
    line.push('\n');
    line
}

/// Reads `<axis>=<value>` lines, checking they name `axes` in order.
pub fn parse_axis_values(lines: &[String], axes: &[&str]) -> Result<Vec<String>, ParseError> {
    lines
        .iter()
        .zip(axes)
        .map(|(line, &expected)| {
            let (axis, value) = line
                .trim_end()
                .split_once('=')
                .ok_or_else(|| ParseError::NotAxisValue(line.clone()))?;
            if axis != expected {
                return Err(ParseError::WrongAxis {
                    expected: expected.to_owned(),
                    found: axis.to_owned(),
                });
            }
            Ok(value.to_owned())
        })
        .collect()
}

/// The mnemonics, configurable because GCS 1 controllers and other ASCII stages differ.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsCommands {
    /// Absolute move (`MOV`).
    pub move_abs: String,
    /// Position query (`POS?`).
    pub position: String,
    /// On-target query (`ONT?`).
    pub on_target: String,
    /// Stop all axes (`STP`).
    pub stop: String,
    /// Last error query (`ERR?`).
    pub error: String,
}

impl Default for GcsCommands {
    fn default() -> Self {
        Self {
            move_abs: "MOV".into(),
            position: "POS?".into(),
            on_target: "ONT?".into(),
            stop: "STP".into(),
            error: "ERR?".into(),
        }
    }
}

/// One table axis on a GCS controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsAxis {
    /// The controller's axis identifier.
    pub id: String,
    /// Controller units per radian, signed to fix the direction (57.29577951308232 for a
    /// stage in degrees).
    pub units_per_rad: f64,
}

/// Settings of a [`PiGcsTable`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiGcsConfig {
    /// Name used in errors.
    pub instrument: String,
    /// The α, β, γ axes in that order.
    pub axes: [GcsAxis; 3],
    /// Timeouts and settle polling.
    pub timing: TableTiming,
    /// The mnemonics.
    pub commands: GcsCommands,
}

/// A rotary table on one PI GCS controller.
#[derive(Debug)]
pub struct PiGcsTable<P> {
    transport: Transport<P>,
    config: PiGcsConfig,
}

impl<P: Port> PiGcsTable<P> {
    /// A table over `transport`.
    pub fn new(transport: Transport<P>, config: PiGcsConfig) -> Self {
        Self { transport, config }
    }

    fn fail(&self, request: &str, reply: &str, kind: TableFailure) -> TableError {
        DriverError {
            instrument: self.config.instrument.clone(),
            request: request.trim_end().to_owned(),
            reply: reply.to_owned(),
            kind,
        }
        .logged()
    }

    /// Sends `line` and reads the reply's lines (up to the first not ending in a space).
    fn query(&mut self, line: &str) -> Result<Vec<String>, TableError> {
        // A failing discard is not this call's error; the read below will report it.
        let _ = self
            .transport
            .discard_stale(Duration::from_millis(20), self.config.timing.timeout);
        self.transport
            .write_all(line.as_bytes())
            .map_err(|e| self.fail(line, "", e.into()))?;
        let deadline = Instant::now() + self.config.timing.timeout;
        let mut lines = Vec::new();
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            match self.transport.read_line(remaining) {
                Ok(reply) if reply.ends_with(' ') => lines.push(reply),
                Ok(reply) => {
                    lines.push(reply);
                    return Ok(lines);
                }
                Err(e) => {
                    let partial = match &e {
                        TransportError::TimedOut { partial, .. } => printable(partial),
                        _ => String::new(),
                    };
                    return Err(self.fail(
                        line,
                        &format!("{}{partial}", lines.join("\\n")),
                        e.into(),
                    ));
                }
            }
        }
    }

    /// Sends a command without reply, then checks `ERR?`; codes in `expected` are not errors.
    fn command(&mut self, line: &str, expected: &[i64]) -> Result<(), TableError> {
        self.transport
            .write_all(line.as_bytes())
            .map_err(|e| self.fail(line, "", e.into()))?;
        let error_query = encode(&self.config.commands.error, &[]);
        let reply = self.query(&error_query)?;
        let text = reply
            .last()
            .map(|l| l.trim())
            .unwrap_or_default()
            .to_owned();
        let code: i64 = text
            .parse()
            .map_err(|_| self.fail(line, &text, ParseError::NotANumber(text.clone()).into()))?;
        if code == 0 || expected.contains(&code) {
            Ok(())
        } else {
            Err(self.fail(
                line,
                &text,
                TableFailure::Rejected(format!("GCS error {code}")),
            ))
        }
    }

    fn axis_query(&mut self, command: &str) -> Result<(String, Vec<String>), TableError> {
        let ids: Vec<String> = self.config.axes.iter().map(|a| a.id.clone()).collect();
        let line = encode(command, &ids);
        let reply = self.query(&line)?;
        let id_refs: Vec<&str> = ids.iter().map(String::as_str).collect();
        let values = parse_axis_values(&reply, &id_refs)
            .and_then(|v| {
                if v.len() == ids.len() {
                    Ok(v)
                } else {
                    Err(ParseError::NotAxisValue(reply.join("\\n")))
                }
            })
            .map_err(|e| self.fail(&line, &reply.join("\\n"), e.into()))?;
        Ok((line, values))
    }
}

impl<P: Port> RotaryTable for PiGcsTable<P> {
    fn move_to(&mut self, target: TableAngles) -> Result<(), TableError> {
        let mut args = Vec::new();
        for (axis, angle_rad) in
            self.config
                .axes
                .iter()
                .zip([target.alpha, target.beta, target.gamma])
        {
            let units = angle_rad * axis.units_per_rad;
            if !units.is_finite() {
                let request = format!("{} {angle_rad} rad", self.config.commands.move_abs);
                return Err(self.fail(&request, "", TableFailure::TargetOutOfRange { angle_rad }));
            }
            args.push(axis.id.clone());
            args.push(units.to_string());
        }
        let line = encode(&self.config.commands.move_abs, &args);
        self.command(&line, &[])
    }

    fn position(&mut self) -> Result<TableAngles, TableError> {
        let command = self.config.commands.position.clone();
        let (line, values) = self.axis_query(&command)?;
        let mut angles = [0.0; 3];
        for ((slot, axis), value) in angles.iter_mut().zip(&self.config.axes).zip(&values) {
            let units: f64 = value.trim().parse().map_err(|_| {
                self.fail(&line, value, ParseError::NotANumber(value.clone()).into())
            })?;
            *slot = units / axis.units_per_rad;
        }
        let [alpha, beta, gamma] = angles;
        Ok(TableAngles { alpha, beta, gamma })
    }

    fn wait_settled(&mut self, timeout: Duration) -> Result<TableAngles, TableError> {
        let timing = self.config.timing;
        let command = self.config.commands.on_target.clone();
        let not_settled = self.fail(&command, "", TableFailure::NotSettled(timeout));
        let on_target = |table: &mut Self| -> Result<bool, TableError> {
            let (_, values) = table.axis_query(&command)?;
            Ok(values.iter().all(|v| v.trim() == "1"))
        };
        poll_until_settled(&timing, timeout, || on_target(self), || not_settled)?;
        self.position()
    }

    fn stop(&mut self) -> Result<(), TableError> {
        let line = encode(&self.config.commands.stop, &[]);
        self.command(&line, &[ERROR_STOPPED_BY_COMMAND])
    }
}
