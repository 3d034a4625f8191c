//! A virtual three-axis rotary table on Zaber ASCII controllers: axes move at a constant
//! angular speed (BUSY until they arrive), then the bench physics takes the new pose and
//! returns what the encoders read.

use std::time::{Duration, Instant};

use tscal_core::table::TableAngles;
use tscal_drivers::table::zaber::{self, Command, Reply, ZaberAxis, ZaberCommands};

use super::{Faults, Protocol, SharedPhysics, lock, take_lines};

/// The virtual table's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualTableConfig {
    /// The α, β, γ axes (same addresses and scale as the driver's configuration).
    pub axes: [ZaberAxis; 3],
    /// Command words it understands.
    pub commands: ZaberCommands,
    /// Angular speed of every axis, rad/s.
    pub speed_rad_per_s: f64,
    /// Travel limit of every axis, ±rad; targets beyond are rejected with `BADDATA`.
    pub limit_rad: f64,
}

#[derive(Debug, Clone, Copy)]
struct Motion {
    from_rad: f64,
    to_rad: f64,
    start: Instant,
    duration: Duration,
}

impl Motion {
    fn at(&self, now: Instant) -> f64 {
        let elapsed = now.saturating_duration_since(self.start);
        if elapsed >= self.duration || self.duration.is_zero() {
            return self.to_rad;
        }
        self.from_rad
            + (self.to_rad - self.from_rad) * (elapsed.as_secs_f64() / self.duration.as_secs_f64())
    }

    fn busy(&self, now: Instant) -> bool {
        now.saturating_duration_since(self.start) < self.duration
    }
}

/// The virtual table's state.
#[derive(Debug, Clone)]
pub struct VirtualTable {
    config: VirtualTableConfig,
    motions: [Motion; 3],
    /// What the encoders read after the last arrival.
    read_rad: [f64; 3],
    /// A move whose arrival the physics has not seen yet.
    arrival_pending: bool,
}

impl VirtualTable {
    /// A table at rest at α = β = γ = 0.
    pub fn new(config: VirtualTableConfig) -> Self {
        let now = Instant::now();
        let still = Motion {
            from_rad: 0.0,
            to_rad: 0.0,
            start: now,
            duration: Duration::ZERO,
        };
        Self {
            config,
            motions: [still; 3],
            read_rad: [0.0; 3],
            arrival_pending: false,
        }
    }

    fn axis_index(&self, device: u8, axis: u8) -> Option<usize> {
        self.config
            .axes
            .iter()
            .position(|a| a.device == device && a.axis == axis)
    }

    fn position_units(&self, index: usize, now: Instant) -> i64 {
        let rad = if self.motions[index].busy(now) {
            self.motions[index].at(now)
        } else {
            self.read_rad[index]
        };
        // Positions stay far inside ±2^53 for any configured travel limit.
        (rad * self.config.axes[index].units_per_rad).round() as i64
    }

    fn start_move(&mut self, index: usize, to_rad: f64, now: Instant) {
        let from_rad = self.motions[index].at(now);
        let duration =
            Duration::from_secs_f64((to_rad - from_rad).abs() / self.config.speed_rad_per_s);
        self.motions[index] = Motion {
            from_rad,
            to_rad,
            start: now,
            duration,
        };
        self.arrival_pending = true;
    }

    /// The reply to one command addressed to one of our axes (`None` if not addressed to us).
    fn reply_to(&mut self, command: &Command, now: Instant) -> Option<Reply> {
        let index = self.axis_index(command.device, command.axis)?;
        let busy = |table: &Self| table.motions[index].busy(now);
        let reply = |table: &Self, accepted, data: String| Reply {
            device: command.device,
            axis: command.axis,
            id: command.id,
            accepted,
            busy: busy(table),
            flag: "--".into(),
            data,
        };
        let text = command.words.join(" ");
        let commands = &self.config.commands;
        if text.is_empty() {
            return Some(reply(self, true, "0".into()));
        }
        if text == commands.get_position {
            return Some(reply(
                self,
                true,
                self.position_units(index, now).to_string(),
            ));
        }
        if text == commands.stop {
            let here = self.motions[index].at(now);
            self.motions[index] = Motion {
                from_rad: here,
                to_rad: here,
                start: now,
                duration: Duration::ZERO,
            };
            self.arrival_pending = true;
            return Some(reply(self, true, "0".into()));
        }
        if let Some(argument) = text.strip_prefix(commands.move_abs.as_str()) {
            let units_per_rad = self.config.axes[index].units_per_rad;
            let target_rad = match argument.trim().parse::<i64>() {
                // i64 → f64 is exact for any position a stage can hold.
                Ok(units) => units as f64 / units_per_rad,
                Err(_) => return Some(reply(self, false, "BADDATA".into())),
            };
            if target_rad.abs() > self.config.limit_rad {
                return Some(reply(self, false, "BADDATA".into()));
            }
            self.start_move(index, target_rad, now);
            return Some(reply(self, true, "0".into()));
        }
        Some(reply(self, false, "BADCOMMAND".into()))
    }
}

impl Protocol for VirtualTable {
    fn on_bytes(
        &mut self,
        rx: &mut Vec<u8>,
        physics: &SharedPhysics,
        faults: &Faults,
    ) -> Vec<Vec<u8>> {
        // Let an arrival reach the physics before answering, so a position read right after
        // the motion ends sees the new encoder reading.
        self.on_tick(physics, faults);
        let now = Instant::now();
        let mut replies = Vec::new();
        for line in take_lines(rx) {
            // A line with a bad checksum or not addressed to us gets no answer.
            let Ok(command) = zaber::parse_command(&line) else {
                continue;
            };
            let with_checksum = line.contains(':');
            if let Some(reply) = self.reply_to(&command, now) {
                replies.push(zaber::encode_reply(&reply, with_checksum).into_bytes());
            }
        }
        replies
    }

    fn on_tick(&mut self, physics: &SharedPhysics, _faults: &Faults) -> Vec<Vec<u8>> {
        let now = Instant::now();
        if self.arrival_pending && self.motions.iter().all(|m| !m.busy(now)) {
            let [alpha, beta, gamma] = self.motions.map(|m| m.to_rad);
            let read = lock(physics).move_table(&TableAngles { alpha, beta, gamma });
            self.read_rad = [read.alpha, read.beta, read.gamma];
            self.arrival_pending = false;
        }
        Vec::new()
    }
}
