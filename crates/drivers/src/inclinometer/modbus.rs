//! An inclinometer behind Modbus RTU whose registers are described by configuration: which
//! registers hold η, μ and (optionally) a status word, in which format and scale.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::{Inclinometer, InclinometerError, InclinometerFailure, Tilt, TiltReading};
use crate::error::DriverError;
use crate::modbus::{MAX_READ_REGISTERS, Master, MasterError, ReadFunction, ReadRequest};
use crate::transport::{Port, Transport};

/// Order of the two 16-bit registers of a 32-bit value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WordOrder {
    /// High word in the lower register address (Modbus "big-endian", ABCD).
    HighFirst,
    /// Low word first (CDAB, "word-swapped").
    LowFirst,
}

/// How a value is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RegisterFormat {
    /// One register, two's complement.
    I16,
    /// One register, unsigned.
    U16,
    /// Two registers, two's complement.
    I32(WordOrder),
    /// Two registers, IEEE-754 single.
    F32(WordOrder),
}

impl RegisterFormat {
    /// Registers the value occupies.
    pub fn width(self) -> u16 {
        match self {
            Self::I16 | Self::U16 => 1,
            Self::I32(_) | Self::F32(_) => 2,
        }
    }

    /// Decodes the value from its registers (exactly `width()` of them).
    fn decode(self, registers: &[u16]) -> f64 {
        let word32 = |order: WordOrder| match order {
            WordOrder::HighFirst => (u32::from(registers[0]) << 16) | u32::from(registers[1]),
            WordOrder::LowFirst => (u32::from(registers[1]) << 16) | u32::from(registers[0]),
        };
        match self {
            // Reinterpreting the register's bits as two's complement is the format's definition.
            Self::I16 => f64::from(registers[0] as i16),
            Self::U16 => f64::from(registers[0]),
            Self::I32(order) => f64::from(word32(order) as i32),
            Self::F32(order) => f64::from(f32::from_bits(word32(order))),
        }
    }

    /// Encodes a raw value into registers (for the virtual inclinometer).
    pub fn encode(self, raw: f64) -> Vec<u16> {
        let words = |bits: u32, order: WordOrder| {
            // Splitting a u32 into its two halves.
            let (high, low) = ((bits >> 16) as u16, bits as u16);
            match order {
                WordOrder::HighFirst => vec![high, low],
                WordOrder::LowFirst => vec![low, high],
            }
        };
        match self {
            // `as` saturates out-of-range floats, which is what a saturated sensor reports.
            Self::I16 => vec![raw.round() as i16 as u16],
            Self::U16 => vec![raw.round() as u16],
            Self::I32(order) => words(raw.round() as i32 as u32, order),
            Self::F32(order) => words((raw as f32).to_bits(), order),
        }
    }
}

/// One angle in the register map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngleRegister {
    /// First register address.
    pub address: u16,
    /// Storage format.
    pub format: RegisterFormat,
    /// Degrees per raw unit (0.001 for "int16 in millidegrees", 1.0 for float32 in degrees).
    pub deg_per_unit: f64,
}

/// The register map of a Modbus inclinometer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegisterMap {
    /// Slave address, 1…247.
    pub slave: u8,
    /// Holding or input registers.
    pub function: ReadFunction,
    /// η (x axis).
    pub eta: AngleRegister,
    /// μ (y axis).
    pub mu: AngleRegister,
    /// A status register that reads 0 when the device is fine, if the device has one.
    pub status: Option<u16>,
    /// The measuring range; readings beyond are flagged [`super::TiltStatus::OverRange`].
    pub range_rad: f64,
}

impl RegisterMap {
    /// The single read request covering every register in the map, or `None` if they span
    /// more than 125 registers.
    pub fn request(&self) -> Option<ReadRequest> {
        let spans = [
            (self.eta.address, self.eta.format.width()),
            (self.mu.address, self.mu.format.width()),
        ]
        .into_iter()
        .chain(self.status.map(|a| (a, 1)));
        let (mut start, mut end) = (u32::MAX, 0u32);
        for (address, width) in spans {
            start = start.min(u32::from(address));
            end = end.max(u32::from(address) + u32::from(width));
        }
        let count = u16::try_from(end - start)
            .ok()
            .filter(|&c| c <= MAX_READ_REGISTERS)?;
        Some(ReadRequest {
            slave: self.slave,
            function: self.function,
            start: u16::try_from(start).ok()?,
            count,
        })
    }
}

/// Settings of a [`ModbusInclinometer`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModbusInclinometerConfig {
    /// Name used in errors.
    pub instrument: String,
    /// Reply timeout.
    #[serde(rename = "timeout_ms", with = "crate::duration_ms")]
    pub timeout: Duration,
    /// The register map.
    pub map: RegisterMap,
}

/// Why a register map cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the register map spans more than 125 registers or beyond address 65535")]
pub struct RegisterMapError;

/// An inclinometer read over Modbus RTU through a register map.
#[derive(Debug)]
pub struct ModbusInclinometer<P> {
    master: Master<P>,
    config: ModbusInclinometerConfig,
    request: ReadRequest,
}

impl<P: Port> ModbusInclinometer<P> {
    /// A driver over `transport`; fails if the map cannot be read in one request.
    pub fn new(
        transport: Transport<P>,
        config: ModbusInclinometerConfig,
    ) -> Result<Self, RegisterMapError> {
        let request = config.map.request().ok_or(RegisterMapError)?;
        Ok(Self {
            master: Master::new(transport, config.timeout),
            config,
            request,
        })
    }
}

impl<P: Port> Inclinometer for ModbusInclinometer<P> {
    fn read_tilt(&mut self) -> Result<TiltReading, InclinometerError> {
        self.read_registers().map_err(DriverError::logged)
    }
}

impl<P: Port> ModbusInclinometer<P> {
    /// One reading: the register block, decoded and classified.
    fn read_registers(&mut self) -> Result<TiltReading, InclinometerError> {
        let fail = |request: String, reply: String, kind| DriverError {
            instrument: self.config.instrument.clone(),
            request,
            reply,
            kind,
        };
        let registers = self
            .master
            .read(&self.request)
            .map_err(|(request, reply, e)| {
                let kind = match e {
                    MasterError::Transport(e) => InclinometerFailure::Transport(e),
                    MasterError::Frame(e) => InclinometerFailure::Modbus(e),
                };
                fail(request, reply, kind)
            })?;
        let map = &self.config.map;
        let at = |address: u16, width: u16| {
            let offset = usize::from(address - self.request.start);
            &registers[offset..offset + usize::from(width)]
        };
        let angle_rad = |reg: &AngleRegister| {
            (reg.format.decode(at(reg.address, reg.format.width())) * reg.deg_per_unit).to_radians()
        };
        let (eta_rad, mu_rad) = (angle_rad(&map.eta), angle_rad(&map.mu));
        if !eta_rad.is_finite() || !mu_rad.is_finite() {
            return Err(fail(
                crate::transport::hex(&self.request.encode()),
                format!("{registers:?}"),
                InclinometerFailure::NotFinite,
            ));
        }
        let device_status = map.status.map_or(0, |a| at(a, 1)[0]);
        let tilt = Tilt {
            eta: eta_rad,
            mu: mu_rad,
        };
        Ok(TiltReading::classify(tilt, map.range_rad, device_status))
    }
}
