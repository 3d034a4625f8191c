//! `tscal acquire --simulated`: the virtual TS15, Zaber table, Modbus inclinometer and sensor
//! of `tscal-sim` over pseudo-terminal pairs, driven by the simulator's noisy bench
//! ([`tscal_sim::Bench`]) for a seed, and the real drivers opened on their host ends.
//!
//! The instruments read the bench through [`VirtualBench`]: every reading draws fresh noise,
//! so the recorded spread is the simulated instruments' noise, and a simulated acquisition of
//! [`Plan::of_simulation`](super::plan::Plan::of_simulation) is a statistically equivalent run
//! of the dataset `tscal simulate sensor` writes for the same seed (same scene — mountings,
//! intrinsics, positions — and same noise levels, other draws). Each position's noise is a
//! function of the seed and the position's index in the plan: a run interrupted and resumed
//! records the same numbers as one that was not (unless a fault made an instrument repeat an
//! exchange, which draws again).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometer, ModbusInclinometerConfig, RegisterFormat, RegisterMap,
    WordOrder,
};
use tscal_drivers::modbus::ReadFunction;
use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig};
use tscal_drivers::table::TableTiming;
use tscal_drivers::table::zaber::{ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable};
use tscal_drivers::transport::Transport;
use tscal_sim::SimConfig;
use tscal_sim::instruments::inclinometer::VirtualInclinometer;
use tscal_sim::instruments::sensor::VirtualSensor;
use tscal_sim::instruments::table::{VirtualTable, VirtualTableConfig};
use tscal_sim::instruments::ts15::{Ts15, Ts15Identity};
use tscal_sim::instruments::{SharedPhysics, SpawnError, VirtualBench, VirtualInstrument};

use super::sequencer::Instruments;

/// The simulated table controller's resolution, steps per radian.
const TABLE_UNITS_PER_RAD: f64 = 1e12;
/// The simulated table's speed, rad/s (fast: the simulation need not wait for real motors).
const TABLE_SPEED_RAD_PER_S: f64 = 5.0;
/// The inclinometer register resolution, degrees per count.
const INCLINOMETER_DEG_PER_UNIT: f64 = 1e-6;
/// The virtual sensor's exposure period.
const EXPOSURE_PERIOD: Duration = Duration::from_millis(5);

/// The drivers of a simulated bench, each on the host end of its pty.
pub type SimulatedInstruments = super::SerialInstruments;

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

/// Why the simulated bench could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimulatedError {
    /// The simulator's scene could not be built from the configuration.
    #[error("cannot build the simulated bench: {0}")]
    Sim(#[from] tscal_sim::SimError),
    /// A pty pair could not be opened.
    #[error(transparent)]
    Spawn(#[from] SpawnError),
    /// The inclinometer's register map is inconsistent (a bug in this module's constants).
    #[error("the simulated inclinometer's register map is invalid")]
    RegisterMap,
}

/// The inclinometer register map of the simulated bench (also the serial default): slave 1,
/// η and μ as big-endian 32-bit holding registers at 0x20 and 0x22 in 1e-6°, status at 0x24.
pub fn register_map(range_deg: f64) -> RegisterMap {
    let angle = |address| AngleRegister {
        address,
        format: RegisterFormat::I32(WordOrder::HighFirst),
        deg_per_unit: INCLINOMETER_DEG_PER_UNIT,
    };
    RegisterMap {
        slave: 1,
        function: ReadFunction::Holding,
        eta: angle(0x20),
        mu: angle(0x22),
        status: Some(0x24),
        range_rad: range_deg.to_radians(),
    }
}

/// Starts the virtual instruments for `config` and `seed` and opens the drivers on them, with
/// `timeout` per exchange. `first_position` is the plan index of the first position this run
/// measures (0 for a new recording, the count of recorded positions when resuming): the noise
/// of every position is that position's own (see the module docs).
pub fn start(
    config: &SimConfig,
    seed: u64,
    first_position: u64,
    timeout: Duration,
) -> Result<(SimulatedBench, SimulatedInstruments), SimulatedError> {
    let scene = tscal_sim::simulate::build_scene(config, seed)?;
    let physics: SharedPhysics = Arc::new(Mutex::new(VirtualBench::new(
        scene,
        config,
        seed,
        first_position,
    )));

    let mut station =
        VirtualInstrument::spawn("TS15", Ts15::new(Ts15Identity::default()), physics.clone())?;
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad: TABLE_UNITS_PER_RAD,
    };
    let table_config = ZaberConfig {
        instrument: "virtual table".into(),
        axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
        checksum: true,
        timing: TableTiming {
            timeout,
            poll_interval: Duration::from_millis(2),
            settle_dwell: Duration::ZERO,
        },
        commands: ZaberCommands::default(),
    };
    let mut table = VirtualInstrument::spawn(
        "table",
        VirtualTable::new(VirtualTableConfig {
            axes: table_config.axes,
            commands: table_config.commands.clone(),
            speed_rad_per_s: TABLE_SPEED_RAD_PER_S,
            // The paper's positions stay within ±20°; the stage travels ±180°.
            limit_rad: core::f64::consts::PI,
        }),
        physics.clone(),
    )?;
    let map = register_map(config.inclinometer.range_deg);
    let mut inclinometer = VirtualInstrument::spawn(
        "inclinometer",
        VirtualInclinometer::Modbus(map.clone()),
        physics.clone(),
    )?;
    let mut sensor =
        VirtualInstrument::spawn("sensor", VirtualSensor::new(EXPOSURE_PERIOD), physics)?;

    let port = |device: &mut VirtualInstrument| {
        // `spawn` just created the host end; it is taken once, here.
        device
            .take_port()
            .expect("a fresh virtual instrument has its port")
    };
    let mut station_config = GeoComConfig::new("virtual TS15");
    station_config.timeout = timeout;
    station_config.drain_quiet = Duration::from_millis(20);
    let mut sensor_config = SensorLinkConfig::new("virtual sensor");
    sensor_config.timeout = timeout;
    let instruments = Instruments {
        station: GeoComClient::new(Transport::new(port(&mut station)), station_config),
        table: ZaberTable::new(Transport::new(port(&mut table)), table_config),
        inclinometer: ModbusInclinometer::new(
            Transport::new(port(&mut inclinometer)),
            ModbusInclinometerConfig {
                instrument: "virtual inclinometer".into(),
                timeout,
                map,
            },
        )
        .map_err(|_| SimulatedError::RegisterMap)?,
        sensor: SensorLink::new(Transport::new(port(&mut sensor)), sensor_config),
    };
    Ok((
        SimulatedBench {
            station,
            table,
            inclinometer,
            sensor,
        },
        instruments,
    ))
}
