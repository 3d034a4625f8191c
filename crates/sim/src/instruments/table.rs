//! A virtual three-axis rotary table on Zaber ASCII controllers: axes move at a constant
//! angular speed (BUSY until they arrive), then the bench physics takes the new pose and
//! returns what the encoders read.
//!
//! It powers up as a real stage does: without a reference position (flag `WR` on every
//! axis), refusing `move abs` (`RJ … WR BADDATA`) until the axis is homed (`home`: a move to
//! the home position, 0, after which the flag clears). It answers the identity and scale
//! settings a driver reads at start-up (`get deviceid`, `get version`, `get system.serial`,
//! `get system.axiscount`, `get peripheralid`, `get resolution`, `get limit.cycle.dist`) and
//! `warnings`, and every scope of the command grammar: one axis (`/1 2 …`), a whole device
//! (`/1 0 …` or `/1 …`: status, identity, `warnings`, `home`, `stop`, `get pos` of every axis)
//! and every device (`/0 0 …` or `/ …`, answered by each device in turn).

use std::time::{Duration, Instant};

use tscal_core::table::TableAngles;
use tscal_drivers::table::zaber::flags::{NO_REFERENCE, encode_warnings};
use tscal_drivers::table::zaber::{self, Command, Reply, ZaberAxis, ZaberCommands};

use super::{Faults, Protocol, SharedPhysics, lock, take_lines};

/// The virtual table's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualTableConfig {
    /// The α, β, γ axes: addresses, and native units per radian at the factory resolution of
    /// [`FACTORY_RESOLUTION`] microsteps a step.
    pub axes: [ZaberAxis; 3],
    /// Command words it understands.
    pub commands: ZaberCommands,
    /// Angular speed of every axis, rad/s.
    pub speed_rad_per_s: f64,
    /// Travel limit of every axis, ±rad; targets beyond are rejected with `BADDATA`.
    pub limit_rad: f64,
}

/// The microstep resolution [`VirtualTableConfig::axes`]' scales are given at.
pub const FACTORY_RESOLUTION: u32 = 64;

/// What the stage says about itself and how it powers up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VirtualStage {
    /// `get deviceid` (the same for every device on the chain).
    pub device_id: u32,
    /// `get version`.
    pub firmware: String,
    /// Device n reports `get system.serial` = `serial_base + n`.
    pub serial_base: u32,
    /// `get peripheralid` of every axis.
    pub peripheral_id: u32,
    /// Microsteps per full step (`get resolution`): the native units of every axis scale by
    /// `resolution / FACTORY_RESOLUTION` from the configured ones.
    pub resolution: u32,
    /// Power up with a reference position (as after homing), instead of flag `WR`.
    pub referenced_at_power_up: bool,
}

impl Default for VirtualStage {
    /// An illustrative identity (not a catalogue entry), the factory resolution, and no
    /// reference position at power-up.
    fn default() -> Self {
        Self {
            device_id: 50_081,
            firmware: "7.25".into(),
            serial_base: 90_000,
            peripheral_id: 0,
            resolution: FACTORY_RESOLUTION,
            referenced_at_power_up: false,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Motion {
    from_rad: f64,
    to_rad: f64,
    start: Instant,
    duration: Duration,
}

impl Motion {
    fn still(at_rad: f64, now: Instant) -> Self {
        Self {
            from_rad: at_rad,
            to_rad: at_rad,
            start: now,
            duration: Duration::ZERO,
        }
    }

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

/// One axis's state.
#[derive(Debug, Clone, Copy)]
struct Axis {
    motion: Motion,
    /// What the encoders read after the last arrival.
    read_rad: f64,
    /// Has a reference position.
    referenced: bool,
    /// A `home` is under way: the axis is referenced once this motion ends.
    homing: bool,
}

/// The virtual table's state.
#[derive(Debug, Clone)]
pub struct VirtualTable {
    config: VirtualTableConfig,
    stage: VirtualStage,
    axes: [Axis; 3],
    /// The devices on the chain, ascending.
    devices: Vec<u8>,
    /// A move whose arrival the physics has not seen yet.
    arrival_pending: bool,
}

impl VirtualTable {
    /// A table at rest at α = β = γ = 0 with the default [`VirtualStage`]: unreferenced.
    pub fn new(config: VirtualTableConfig) -> Self {
        Self::with_stage(config, VirtualStage::default())
    }

    /// A table at rest at α = β = γ = 0 that is `stage`.
    pub fn with_stage(config: VirtualTableConfig, stage: VirtualStage) -> Self {
        let now = Instant::now();
        let axis = Axis {
            motion: Motion::still(0.0, now),
            read_rad: 0.0,
            referenced: stage.referenced_at_power_up,
            homing: false,
        };
        let mut devices: Vec<u8> = config.axes.iter().map(|a| a.device).collect();
        devices.sort_unstable();
        devices.dedup();
        Self {
            config,
            stage,
            axes: [axis; 3],
            devices,
            arrival_pending: false,
        }
    }

    /// Native units per radian of axis `index` at the stage's resolution.
    fn units_per_rad(&self, index: usize) -> f64 {
        self.config.axes[index].units_per_rad * f64::from(self.stage.resolution)
            / f64::from(FACTORY_RESOLUTION)
    }

    /// The indices of the table axes on `device`, in axis order.
    fn axes_of(&self, device: u8) -> Vec<usize> {
        let mut indices: Vec<usize> = (0..3)
            .filter(|&i| self.config.axes[i].device == device)
            .collect();
        indices.sort_by_key(|&i| self.config.axes[i].axis);
        indices
    }

    fn referenced(&mut self, index: usize, now: Instant) -> bool {
        let axis = &mut self.axes[index];
        if axis.homing && !axis.motion.busy(now) {
            axis.homing = false;
            axis.referenced = true;
        }
        axis.referenced
    }

    fn flag(&mut self, index: usize, now: Instant) -> &'static str {
        if self.referenced(index, now) {
            "--"
        } else {
            NO_REFERENCE
        }
    }

    fn position_units(&self, index: usize, now: Instant) -> i64 {
        let axis = &self.axes[index];
        let rad = if axis.motion.busy(now) {
            axis.motion.at(now)
        } else {
            axis.read_rad
        };
        // Positions stay far inside ±2^53 for any configured travel limit.
        (rad * self.units_per_rad(index)).round() as i64
    }

    fn start_move(&mut self, index: usize, to_rad: f64, now: Instant) {
        let from_rad = self.axes[index].motion.at(now);
        let duration =
            Duration::from_secs_f64((to_rad - from_rad).abs() / self.config.speed_rad_per_s);
        self.axes[index].motion = Motion {
            from_rad,
            to_rad,
            start: now,
            duration,
        };
        self.arrival_pending = true;
    }

    fn stop_axis(&mut self, index: usize, now: Instant) {
        let here = self.axes[index].motion.at(now);
        self.axes[index].motion = Motion::still(here, now);
        self.axes[index].homing = false;
        self.arrival_pending = true;
    }

    /// The value of the device setting `text` asks for, if it asks for one.
    fn device_setting(&self, device: u8, text: &str) -> Option<String> {
        Some(match text {
            "get deviceid" => self.stage.device_id.to_string(),
            "get version" => self.stage.firmware.clone(),
            "get system.serial" => (self.stage.serial_base + u32::from(device)).to_string(),
            "get system.axiscount" => self.axes_of(device).len().to_string(),
            _ => return None,
        })
    }

    /// `(accepted, data)` for `text` sent to axis `index`.
    fn axis_command(&mut self, index: usize, text: &str, now: Instant) -> (bool, String) {
        let commands = &self.config.commands;
        if text.is_empty() {
            return (true, "0".into());
        }
        if text == commands.get_position {
            return (true, self.position_units(index, now).to_string());
        }
        if text == commands.stop {
            self.stop_axis(index, now);
            return (true, "0".into());
        }
        if let Some(argument) = text.strip_prefix(commands.move_abs.as_str()) {
            let units_per_rad = self.units_per_rad(index);
            let target_rad = match argument.trim().parse::<i64>() {
                // i64 → f64 is exact for any position a stage can hold.
                Ok(units) => units as f64 / units_per_rad,
                Err(_) => return (false, "BADDATA".into()),
            };
            // An axis without a reference position refuses absolute moves.
            if target_rad.abs() > self.config.limit_rad || !self.referenced(index, now) {
                return (false, "BADDATA".into());
            }
            self.start_move(index, target_rad, now);
            return (true, "0".into());
        }
        match text {
            "home" => {
                self.start_move(index, 0.0, now);
                self.axes[index].homing = true;
                (true, "0".into())
            }
            "warnings" | "warnings clear" => {
                let flags: &[&str] = if self.referenced(index, now) {
                    &[]
                } else {
                    &[NO_REFERENCE]
                };
                (true, encode_warnings(flags))
            }
            "get peripheralid" => (true, self.stage.peripheral_id.to_string()),
            "get resolution" => (true, self.stage.resolution.to_string()),
            "get limit.cycle.dist" => {
                let per_turn = self.units_per_rad(index).abs() * core::f64::consts::TAU;
                (true, (per_turn.round() as u64).to_string())
            }
            _ => match self.device_setting(self.config.axes[index].device, text) {
                Some(data) => (true, data),
                None => (false, "BADCOMMAND".into()),
            },
        }
    }

    /// The reply of `device` to `command` (its `axis` 0: the whole device).
    fn device_reply(&mut self, device: u8, command: &Command, now: Instant) -> Reply {
        let text = command.words.join(" ");
        let reply = |accepted, busy, flag: &str, data: String| Reply {
            device,
            axis: command.axis,
            id: command.id,
            accepted,
            busy,
            flag: flag.into(),
            data,
        };
        let indices = self.axes_of(device);
        if command.axis != 0 {
            let Some(index) = indices
                .iter()
                .copied()
                .find(|&i| self.config.axes[i].axis == command.axis)
            else {
                return reply(false, false, "--", "BADAXIS".into());
            };
            let (accepted, data) = self.axis_command(index, &text, now);
            let flag = self.flag(index, now);
            return reply(accepted, self.axes[index].motion.busy(now), flag, data);
        }
        let (accepted, data) = match text.as_str() {
            "" => (true, "0".into()),
            "home" | "stop" => {
                for &index in &indices {
                    self.axis_command(index, &text, now);
                }
                (true, "0".into())
            }
            "warnings" | "warnings clear" => {
                let unreferenced = indices.iter().any(|&i| !self.referenced(i, now));
                let flags: &[&str] = if unreferenced { &[NO_REFERENCE] } else { &[] };
                (true, encode_warnings(flags))
            }
            t if t == self.config.commands.get_position => {
                let positions: Vec<String> = indices
                    .iter()
                    .map(|&i| self.position_units(i, now).to_string())
                    .collect();
                (true, positions.join(" "))
            }
            t => match self.device_setting(device, t) {
                Some(data) => (true, data),
                None => (false, "BADCOMMAND".into()),
            },
        };
        let busy = indices.iter().any(|&i| self.axes[i].motion.busy(now));
        let flag = if indices.iter().any(|&i| !self.referenced(i, now)) {
            NO_REFERENCE
        } else {
            "--"
        };
        reply(accepted, busy, flag, data)
    }

    /// The replies to one command: one from the addressed device, one from every device for a
    /// broadcast, none for a device not on the chain.
    fn replies_to(&mut self, command: &Command, now: Instant) -> Vec<Reply> {
        let targets: Vec<u8> = if command.device == 0 {
            self.devices.clone()
        } else if self.devices.contains(&command.device) {
            vec![command.device]
        } else {
            Vec::new()
        };
        targets
            .into_iter()
            .map(|device| self.device_reply(device, command, now))
            .collect()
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
            // A line with a bad checksum gets no answer.
            let Ok(command) = zaber::parse_command(&line) else {
                continue;
            };
            let with_checksum = line.contains(':');
            for reply in self.replies_to(&command, now) {
                replies.push(zaber::encode_reply(&reply, with_checksum).into_bytes());
            }
        }
        replies
    }

    fn on_tick(&mut self, physics: &SharedPhysics, _faults: &Faults) -> Vec<Vec<u8>> {
        let now = Instant::now();
        if self.arrival_pending && self.axes.iter().all(|a| !a.motion.busy(now)) {
            let [alpha, beta, gamma] = self.axes.map(|a| a.motion.to_rad);
            let read = lock(physics).move_table(&TableAngles { alpha, beta, gamma });
            for (axis, read_rad) in self
                .axes
                .iter_mut()
                .zip([read.alpha, read.beta, read.gamma])
            {
                axis.read_rad = read_rad;
            }
            self.arrival_pending = false;
        }
        Vec::new()
    }
}
