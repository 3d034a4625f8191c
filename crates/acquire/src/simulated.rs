//! `tscal acquire --simulated`: the virtual TS15, Zaber table, Modbus or BWSENSING inclinometer
//! and sensor of `tscal-sim` over pseudo-terminal pairs, speaking what an instruments
//! configuration ([`InstrumentsConfig`]) chooses, and the configured drivers on their host ends.
//!
//! The instruments read the bench through [`VirtualBench`]: every reading draws fresh noise,
//! so the recorded spread is the simulated instruments' noise, and a simulated acquisition of
//! [`Plan::of_simulation`](super::plan::Plan::of_simulation) is a statistically equivalent run
//! of the dataset `tscal simulate sensor` writes for the same seed (same scene — mountings,
//! intrinsics, positions — and same noise levels, other draws). Each position's noise is a
//! function of the seed and the position's index in the plan: a run interrupted and resumed
//! records the same numbers as one that was not (unless a fault made an instrument repeat an
//! exchange, which draws again).
//!
//! [`Quirks`] make the instruments behave as real ones do: [`Quirks::every`] is
//! `tscal_sim::instruments::rig::RigConfig::with_every_quirk` — a station that prints
//! decimals, answers 5 % of its measurements with a repeat code, starts in face II and has 10″
//! collimation and index errors, and a table that powers up unreferenced at another
//! resolution than its configuration's; the inclinometer line is 8E1 (Modbus RTU's default) in
//! every configuration.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use serialport::TTYPort;
use tscal_drivers::inclinometer::modbus::ModbusInclinometerConfig;
use tscal_drivers::retry::RetryPolicy;
use tscal_drivers::serial::SerialSettings;
use tscal_drivers::table::TableTiming;
use tscal_drivers::table::zaber::{HomingPolicy, ZaberAxis, ZaberCommands, ZaberConfig};
use tscal_sim::SimConfig;
use tscal_sim::instruments::inclinometer::VirtualInclinometer;
use tscal_sim::instruments::rig::RigConfig;
use tscal_sim::instruments::sensor::VirtualSensor;
use tscal_sim::instruments::table::{VirtualStage, VirtualTable, VirtualTableConfig};
use tscal_sim::instruments::ts15::{Ts15, Ts15Identity, Ts15Quirks};
use tscal_sim::instruments::{SharedPhysics, SpawnError, VirtualBench, VirtualInstrument};

use super::config::{
    CONFIG_FORMAT, CONFIG_VERSION, ConfigError, Faces, InclinometerConfig, InclinometerProtocol,
    InstrumentsConfig, Ports, SensorConfig, StationConfig, TableConfig, TableDialect,
    default_register_map, default_zaber_axes,
};
use super::sequencer::Instruments;

/// The simulated table controller's native units per radian at the factory resolution (fine
/// enough that the table's quantisation never shows beside its simulated reading noise).
const TABLE_UNITS_PER_RAD: f64 = 1e12;
/// The simulated table's speed, rad/s (fast: the simulation need not wait for real motors).
const TABLE_SPEED_RAD_PER_S: f64 = 5.0;
/// The virtual sensor's exposure period.
const EXPOSURE_PERIOD: Duration = Duration::from_millis(5);

/// The running virtual instruments (their threads stop when this is dropped) and their fault
/// switches.
#[derive(Debug)]
pub struct SimulatedBench {
    /// The virtual TS15.
    pub station: VirtualInstrument,
    /// The virtual table.
    pub table: VirtualInstrument,
    /// The virtual inclinometer.
    pub inclinometer: VirtualInstrument,
    /// The virtual sensor.
    pub sensor: VirtualInstrument,
}

/// How the virtual instruments depart from perfect ones.
#[derive(Debug, Clone, PartialEq)]
pub struct Quirks {
    /// The station's: decimals, repeat codes, face at power-up, collimation and index errors.
    pub station: Ts15Quirks,
    /// The table's stage: identity, resolution, whether it powers up referenced.
    pub stage: VirtualStage,
}

impl Quirks {
    /// A perfect station in face I and a stage referenced at power-up at the factory
    /// resolution.
    pub fn none() -> Self {
        Self {
            station: Ts15Quirks::default(),
            stage: VirtualStage {
                referenced_at_power_up: true,
                ..VirtualStage::default()
            },
        }
    }

    /// Every real-instrument quirk at once (see the module docs), the station's repeat draws
    /// seeded with `seed`.
    pub fn every(seed: u64) -> Self {
        let rig = RigConfig::with_every_quirk(seed);
        Self {
            station: rig.ts15_quirks,
            stage: rig.stage,
        }
    }
}

/// Why the simulated bench could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimulatedError {
    /// The simulator's scene could not be built from the configuration.
    #[error("cannot build the simulated bench: {0}")]
    Sim(#[from] tscal_sim::SimError),
    /// A pty pair could not be opened.
    #[error(transparent)]
    Spawn(#[from] SpawnError),
    /// The instruments configuration asks for an instrument the simulator does not have.
    #[error("the simulator has no virtual {0}")]
    NoVirtual(&'static str),
    /// The drivers refused the configuration, or an instrument did not start.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A port's serial settings could not be applied to its pseudo-terminal.
    #[error("cannot set up the pseudo-terminal of the virtual {instrument}: {source}")]
    Serial {
        /// The instrument.
        instrument: &'static str,
        /// The OS error.
        #[source]
        source: serialport::Error,
    },
}

/// The instruments configuration of the simulated bench: the default dialects and serial
/// settings (GeoCOM in face I, Zaber ASCII with checksums, the axes' directions only, homing
/// allowed, Modbus RTU at 19200 8E1 with [`default_register_map`] over the simulator's
/// inclinometer range, the sensor link), fast polling, short repeat delays and `timeout` for
/// every reply.
pub fn instruments_config(config: &SimConfig, timeout: Duration) -> InstrumentsConfig {
    let timeout_ms = u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX);
    let modbus = ModbusInclinometerConfig {
        instrument: "virtual inclinometer".into(),
        timeout,
        map: default_register_map(config.inclinometer.range_deg),
    };
    InstrumentsConfig {
        format: CONFIG_FORMAT.to_owned(),
        version: CONFIG_VERSION,
        station: StationConfig {
            instrument: "virtual TS15".into(),
            serial: SerialSettings::geocom(),
            timeout_ms,
            drain_quiet_ms: 20,
            checksum: false,
            repeat: RetryPolicy {
                retries: 5,
                initial_delay: Duration::from_millis(5),
                max_delay: Duration::from_millis(50),
            },
            faces: Faces::FaceOne,
        },
        table: TableConfig {
            serial: SerialSettings::zaber_ascii(),
            homing: HomingPolicy::Home { timeout },
            dialect: TableDialect::Zaber(ZaberConfig {
                instrument: "virtual table".into(),
                axes: default_zaber_axes(),
                checksum: true,
                timing: TableTiming {
                    timeout,
                    poll_interval: Duration::from_millis(2),
                    settle_dwell: Duration::ZERO,
                },
                commands: ZaberCommands::default(),
            }),
        },
        inclinometer: InclinometerConfig {
            serial: SerialSettings::modbus_rtu(),
            protocol: InclinometerProtocol::Modbus(modbus),
        },
        sensor: SensorConfig {
            instrument: "virtual sensor".into(),
            serial: SerialSettings::sensor_link(),
            timeout_ms,
            queue_limit: 4_096,
        },
    }
}

/// Starts virtual instruments that speak what `instruments` configures (a Zaber table; a
/// Modbus or BWSENSING inclinometer), with `quirks`, on the simulator's bench for `config` and
/// `seed`. The virtual table turns each axis in the configured direction at its own scale
/// (the configuration's magnitude is not the device's: the driver reads the device's).
/// `first_position` is the plan index of the first position this run measures (0 for a new
/// recording, the count of recorded positions when resuming): the noise of every position is
/// that position's own (see the module docs). Their ports are in the bench
/// ([`SimulatedBench::take_ports`]).
pub fn spawn(
    config: &SimConfig,
    instruments: &InstrumentsConfig,
    quirks: &Quirks,
    seed: u64,
    first_position: u64,
) -> Result<SimulatedBench, SimulatedError> {
    let scene = tscal_sim::simulate::build_scene(config, seed)?;
    let physics: SharedPhysics = Arc::new(Mutex::new(VirtualBench::new(
        scene,
        config,
        seed,
        first_position,
    )));
    let TableDialect::Zaber(zaber) = &instruments.table.dialect else {
        return Err(SimulatedError::NoVirtual("PI GCS table"));
    };
    let inclinometer = match &instruments.inclinometer.protocol {
        InclinometerProtocol::Modbus(modbus) => VirtualInclinometer::Modbus(modbus.map.clone()),
        InclinometerProtocol::Bwsensing(bw) => VirtualInclinometer::Bwsensing {
            address: bw.address,
        },
    };
    let axes = zaber.axes.map(|axis| ZaberAxis {
        units_per_rad: TABLE_UNITS_PER_RAD.copysign(axis.units_per_rad),
        ..axis
    });
    Ok(SimulatedBench {
        station: VirtualInstrument::spawn(
            "TS15",
            Ts15::with_quirks(Ts15Identity::default(), quirks.station),
            physics.clone(),
        )?,
        table: VirtualInstrument::spawn(
            "table",
            VirtualTable::with_stage(
                VirtualTableConfig {
                    axes,
                    commands: zaber.commands.clone(),
                    speed_rad_per_s: TABLE_SPEED_RAD_PER_S,
                    // The paper's positions stay within ±20°; the stage travels ±180°.
                    limit_rad: core::f64::consts::PI,
                },
                quirks.stage.clone(),
            ),
            physics.clone(),
        )?,
        inclinometer: VirtualInstrument::spawn("inclinometer", inclinometer, physics.clone())?,
        sensor: VirtualInstrument::spawn("sensor", VirtualSensor::new(EXPOSURE_PERIOD), physics)?,
    })
}

impl SimulatedBench {
    /// The host ends of the four ports, once (what the drivers open), set up with the serial
    /// settings `instruments` configures, as real ports would be.
    pub fn take_ports(
        &mut self,
        instruments: &InstrumentsConfig,
    ) -> Option<Result<Ports<TTYPort>, SimulatedError>> {
        let station = self.station.take_port_with(&instruments.station.serial)?;
        let table = self.table.take_port_with(&instruments.table.serial)?;
        let inclinometer = self
            .inclinometer
            .take_port_with(&instruments.inclinometer.serial)?;
        let sensor = self.sensor.take_port_with(&instruments.sensor.serial)?;
        let serial = |instrument| move |source| SimulatedError::Serial { instrument, source };
        let ports = || -> Result<_, SimulatedError> {
            Ok(Ports {
                station: station.map_err(serial("station"))?,
                table: table.map_err(serial("table"))?,
                inclinometer: inclinometer.map_err(serial("inclinometer"))?,
                sensor: sensor.map_err(serial("sensor"))?,
            })
        };
        Some(ports())
    }
}

/// [`spawn`]s the virtual instruments and connects the configured drivers to them.
pub fn start(
    config: &SimConfig,
    instruments: &InstrumentsConfig,
    quirks: &Quirks,
    seed: u64,
    first_position: u64,
) -> Result<(SimulatedBench, Instruments), SimulatedError> {
    let mut bench = spawn(config, instruments, quirks, seed, first_position)?;
    // `spawn` just created the host ends; they are taken once, here.
    let ports = bench
        .take_ports(instruments)
        .expect("a freshly spawned bench has its ports")?;
    let drivers = instruments.connect(ports)?;
    Ok((bench, drivers))
}
