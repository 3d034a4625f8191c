//! The four virtual instruments of one bench, started together on one shared physics, with
//! the driver configurations and serial settings that match them — what `tscal acquire
//! --simulated` needs. [`RigConfig::with_every_quirk`] is the bench as real instruments are:
//! a station that prints decimals, asks for 5 % of its measurements to be repeated, starts in
//! face II and has 10″ collimation and index errors; an unreferenced table of another
//! resolution; an 8E1 inclinometer.

use std::time::Duration;

use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometerConfig, RegisterFormat, RegisterMap, WordOrder,
};
use tscal_drivers::modbus::ReadFunction;
use tscal_drivers::table::TableTiming;
use tscal_drivers::table::zaber::{ZaberAxis, ZaberCommands, ZaberConfig};

use tscal_drivers::geocom::rpc::Face;
use tscal_drivers::serial::SerialSettings;

use super::inclinometer::VirtualInclinometer;
use super::sensor::VirtualSensor;
use super::table::{VirtualStage, VirtualTable, VirtualTableConfig};
use super::ts15::{Ts15, Ts15Identity, Ts15Quirks};
use super::{SharedPhysics, SpawnError, VirtualInstrument};

/// Native units per radian of a rotary stage with 0.000234375° per microstep (a 1/64-step,
/// 0.015° full-step stage such as Zaber's X-RSW series).
pub const STAGE_UNITS_PER_RAD: f64 = 180.0 / core::f64::consts::PI / 0.000_234_375;

/// What the rig's instruments are.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct RigConfig {
    /// The station's identity.
    pub ts15: Ts15Identity,
    /// How the station departs from a perfect one.
    pub ts15_quirks: Ts15Quirks,
    /// The table's axes, speed and limits.
    pub table: VirtualTableConfig,
    /// What the table's stage reports and how it powers up.
    pub stage: VirtualStage,
    /// The inclinometer's serial settings (its virtual end accepts any; the host end is set up
    /// with these, see [`VirtualInstrument::take_port_with`]).
    pub inclinometer_serial: SerialSettings,
    /// The inclinometer's register map (Modbus RTU).
    pub inclinometer_map: RegisterMap,
    /// The sensor's exposure period while streaming.
    pub exposure_period: Duration,
}

impl Default for RigConfig {
    /// A perfect TS15; a table with α on device 1 axis 1, β on 1/2, γ on 2/1, 30°/s, ±180°,
    /// powering up unreferenced at the factory resolution; an inclinometer with η, μ as int32
    /// µdeg (high word first) in holding registers 0–3 and a status word in 4, ±15°, at
    /// Modbus RTU's 19200 8E1; a sensor exposing at 20 Hz.
    fn default() -> Self {
        let axis = |device, axis| ZaberAxis {
            device,
            axis,
            units_per_rad: STAGE_UNITS_PER_RAD,
        };
        let angle = |address| AngleRegister {
            address,
            format: RegisterFormat::I32(WordOrder::HighFirst),
            deg_per_unit: 1e-6,
        };
        Self {
            ts15: Ts15Identity::default(),
            ts15_quirks: Ts15Quirks::default(),
            stage: VirtualStage::default(),
            inclinometer_serial: SerialSettings::modbus_rtu(),
            table: VirtualTableConfig {
                axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
                commands: ZaberCommands::default(),
                speed_rad_per_s: 30f64.to_radians(),
                limit_rad: core::f64::consts::PI,
            },
            inclinometer_map: RegisterMap {
                slave: 1,
                function: ReadFunction::Holding,
                eta: angle(0),
                mu: angle(2),
                status: Some(4),
                range_rad: 15f64.to_radians(),
            },
            exposure_period: Duration::from_millis(50),
        }
    }
}

impl RigConfig {
    /// The default rig with every real-instrument quirk at once (see the module docs): the
    /// station's repeat draws seeded with `seed`, the stage at 128 microsteps a step.
    pub fn with_every_quirk(seed: u64) -> Self {
        let ten_arcsec = (10.0f64 / 3600.0).to_radians();
        Self {
            ts15_quirks: Ts15Quirks {
                decimals: true,
                repeat_rate: 0.05,
                seed,
                start_face: Face::Two,
                collimation_rad: ten_arcsec,
                index_rad: ten_arcsec,
            },
            stage: VirtualStage {
                resolution: 128,
                ..VirtualStage::default()
            },
            // The default inclinometer is 8E1 already (Modbus RTU's default).
            ..Self::default()
        }
    }

    /// The table driver's configuration for this rig.
    pub fn zaber_config(&self, timeout: Duration) -> ZaberConfig {
        ZaberConfig {
            instrument: "virtual rotary table".into(),
            axes: self.table.axes,
            checksum: false,
            timing: TableTiming {
                timeout,
                poll_interval: Duration::from_millis(10),
                settle_dwell: Duration::ZERO,
            },
            commands: self.table.commands.clone(),
        }
    }

    /// The inclinometer driver's configuration for this rig.
    pub fn inclinometer_config(&self, timeout: Duration) -> ModbusInclinometerConfig {
        ModbusInclinometerConfig {
            instrument: "virtual inclinometer".into(),
            timeout,
            map: self.inclinometer_map.clone(),
        }
    }
}

/// The four running instruments. Take each one's port with [`VirtualInstrument::take_port`].
#[derive(Debug)]
pub struct VirtualRig {
    /// The total station (GeoCOM).
    pub ts15: VirtualInstrument,
    /// The rotary table (Zaber ASCII).
    pub table: VirtualInstrument,
    /// The inclinometer (Modbus RTU).
    pub inclinometer: VirtualInstrument,
    /// The attitude sensor (link frames).
    pub sensor: VirtualInstrument,
}

impl VirtualRig {
    /// Starts the four instruments on `physics`.
    pub fn spawn(config: &RigConfig, physics: &SharedPhysics) -> Result<Self, SpawnError> {
        Ok(Self {
            ts15: VirtualInstrument::spawn(
                "TS15",
                Ts15::with_quirks(config.ts15.clone(), config.ts15_quirks),
                physics.clone(),
            )?,
            table: VirtualInstrument::spawn(
                "rotary table",
                VirtualTable::with_stage(config.table.clone(), config.stage.clone()),
                physics.clone(),
            )?,
            inclinometer: VirtualInstrument::spawn(
                "inclinometer",
                VirtualInclinometer::Modbus(config.inclinometer_map.clone()),
                physics.clone(),
            )?,
            sensor: VirtualInstrument::spawn(
                "sensor",
                VirtualSensor::new(config.exposure_period),
                physics.clone(),
            )?,
        })
    }
}
