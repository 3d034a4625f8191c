//! `tscal acquire --simulated`: the virtual TS15, Zaber table, Modbus inclinometer and sensor
//! of `tscal-sim` over pseudo-terminal pairs, driven by the simulator's noisy bench
//! ([`tscal_sim::Bench`]) for a seed, and the real drivers opened on their host ends.
//!
//! The bench measures once per table arrival, in the order the table arrives, so a simulated
//! acquisition of [`Plan::of_simulation`] records the very readings `tscal simulate sensor`
//! writes for the same seed (to the instruments' resolutions: the table's 1e-12 rad steps, the
//! inclinometer's 1e-6° registers). Repeated samples at one position read the same values:
//! the bench's noise is per position, so the recorded spread is 0.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use serialport::TTYPort;
use tscal_core::camera::Pixel;
use tscal_core::inclinometer::Tilt;
use tscal_core::table::TableAngles;
use tscal_dataset::Position;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometer, ModbusInclinometerConfig, RegisterFormat, RegisterMap,
    WordOrder,
};
use tscal_drivers::modbus::ReadFunction;
use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig};
use tscal_drivers::table::zaber::{ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable};
use tscal_drivers::transport::Transport;
use tscal_sim::instruments::inclinometer::VirtualInclinometer;
use tscal_sim::instruments::sensor::VirtualSensor;
use tscal_sim::instruments::table::{VirtualTable, VirtualTableConfig};
use tscal_sim::instruments::ts15::{Ts15, Ts15Identity};
use tscal_sim::instruments::{
    BenchPhysics, SharedPhysics, SpawnError, StationView, VirtualInstrument,
};
use tscal_sim::{Bench, SimConfig};

use super::plan::PlannedPosition;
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
pub type SimulatedInstruments = Instruments<
    GeoComClient<TTYPort>,
    ZaberTable<TTYPort>,
    ModbusInclinometer<TTYPort>,
    SensorLink<TTYPort>,
>;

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

/// The simulator's bench as the virtual instruments observe it: one noisy measurement per
/// table arrival, read by every instrument until the next.
struct RecordedBench {
    bench: Bench,
    next_id: u32,
    range_deg: f64,
    last: Option<Position>,
}

impl RecordedBench {
    fn arrive(&mut self, commanded: &TableAngles) -> Option<Position> {
        let id = self.next_id;
        self.next_id += 1;
        self.bench
            .measure(id, commanded, "")
            .ok()
            .map(|m| m.position)
    }
}

impl BenchPhysics for RecordedBench {
    fn move_table(&mut self, commanded: &TableAngles) -> TableAngles {
        self.last = self.arrive(commanded);
        self.last
            .as_ref()
            .map_or(*commanded, |p| p.read.to_radians())
    }

    fn station_reading(&mut self) -> Option<StationView> {
        let station = self.last.as_ref()?.station;
        Some(StationView {
            angles: station.angles(),
            slope_distance_m: station.slope_distance_m,
        })
    }

    fn tilt(&mut self) -> Tilt {
        let Some(reading) = self.last.as_ref().map(|p| p.inclinometer) else {
            return Tilt { eta: 0.0, mu: 0.0 };
        };
        // The simulator reports a saturated axis at exactly the limit; the virtual device
        // flags only readings beyond it, so a saturated axis is reported just past it.
        let past = |deg: f64| {
            if reading.out_of_range && deg.abs() >= self.range_deg {
                deg * (1.0 + 1e-6)
            } else {
                deg
            }
        };
        Tilt {
            eta: past(reading.eta_deg).to_radians(),
            mu: past(reading.mu_deg).to_radians(),
        }
    }

    fn spot(&mut self) -> Option<Pixel> {
        self.last.as_ref()?.spot.centroid()
    }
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
/// `timeout` per exchange. `already_measured` are the positions a resumed run has recorded:
/// the bench measures them first (unseen), so the noise of the remaining positions is what an
/// uninterrupted run would have read.
pub fn start(
    config: &SimConfig,
    seed: u64,
    timeout: Duration,
    already_measured: &[PlannedPosition],
) -> Result<(SimulatedBench, SimulatedInstruments), SimulatedError> {
    let scene = tscal_sim::simulate::build_scene(config, seed)?;
    let mut recorded = RecordedBench {
        bench: Bench::new(scene, config, seed),
        next_id: 0,
        range_deg: config.inclinometer.range_deg,
        last: None,
    };
    for position in already_measured {
        recorded.arrive(&position.commanded.to_radians());
    }
    let physics: SharedPhysics = Arc::new(Mutex::new(recorded));

    let mut station = VirtualInstrument::spawn(
        "TS15",
        Ts15::new(Ts15Identity::default()),
        physics.clone(),
    )?;
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad: TABLE_UNITS_PER_RAD,
    };
    let table_config = ZaberConfig {
        instrument: "virtual table".into(),
        axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
        checksum: true,
        timeout,
        poll_interval: Duration::from_millis(2),
        settle_dwell: Duration::ZERO,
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
        device.take_port().expect("a fresh virtual instrument has its port")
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
