//! The instruments configuration (`tscal-instruments`, version 2): which dialect each
//! instrument speaks and how to talk to it — serial settings, reply timeouts, the station's
//! repeat policy and faces, the table's axis addresses, directions and homing, the
//! inclinometer's register map or BWSENSING address. The serial ports themselves are given on
//! the command line; a run's retry count is the plan's.
//!
//! ```json
//! { "format": "tscal-instruments", "version": 2,
//!   "station": { "instrument": "TS15",
//!                "serial": {"baud": 19200, "data_bits": 8, "parity": "none", "stop_bits": 1,
//!                           "flow_control": "none"},
//!                "timeout_ms": 15000, "drain_quiet_ms": 100, "checksum": false,
//!                "repeat": {"retries": 5, "initial_delay_ms": 100, "max_delay_ms": 1000},
//!                "faces": "face_one" },
//!   "table": { "serial": {…115200 8N1…}, "homing": {"home": {"timeout_ms": 60000}},
//!              "dialect": { "zaber": { "instrument": "rotary table",
//!              "axes": [{"device": 1, "axis": 1, "units_per_rad": 1.0}, …],
//!              "checksum": false,
//!              "timing": {"timeout_ms": 2000, "poll_interval_ms": 50, "settle_dwell_ms": 500},
//!              "commands": {"move_abs": "move abs", "get_position": "get pos", "stop": "stop"} } } },
//!   "inclinometer": { "serial": {…19200 8E1…}, "protocol": { "modbus": {
//!              "instrument": "inclinometer", "timeout_ms": 2000,
//!              "map": { "slave": 1, "function": "Holding", … } } } },
//!   "sensor": { "instrument": "sensor", "serial": {…115200 8N1…}, "timeout_ms": 2000,
//!               "queue_limit": 4096 } }
//! ```
//!
//! Each serial line's default is its protocol's documented one
//! (`tscal_drivers::serial::SerialSettings`): GeoCOM 19200 8N1, Zaber ASCII 115200 8N1, Modbus
//! RTU 19200 8E1, BWSENSING 9600 8N1, the sensor link 115200 8N1. A Zaber axis's
//! `units_per_rad` gives only its direction (its sign): the scale is read from the device at
//! start-up, and a configured magnitude other than 1 that disagrees with it is logged.
//!
//! The table dialect is `zaber` (Zaber ASCII, `tscal_drivers::table::zaber::ZaberConfig`) or
//! `pi_gcs` (PI GCS 2, `tscal_drivers::table::pi_gcs::PiGcsConfig`); the inclinometer protocol
//! `modbus` (Modbus RTU register map, `ModbusInclinometerConfig`) or `bwsensing` (BWSENSING 0x77,
//! `BwConfig`) — each exactly the driver's own configuration. `docs/acquisition.md` lists the
//! fields.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::inclinometer::bwsensing::{BwConfig, BwInclinometer};
use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometer, ModbusInclinometerConfig, RegisterFormat, RegisterMap,
    WordOrder,
};
use tscal_drivers::instruments::ExchangeFailure;
use tscal_drivers::modbus::ReadFunction;
use tscal_drivers::retry::RetryPolicy;
use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig};
use tscal_drivers::serial::SerialSettings;
use tscal_drivers::table::TableTiming;
use tscal_drivers::table::pi_gcs::{PiGcsConfig, PiGcsTable};
use tscal_drivers::table::zaber::{
    HomingPolicy, ZaberAxis, ZaberAxisInfo, ZaberCommands, ZaberConfig, ZaberTable,
};
use tscal_drivers::transport::{Port, Transport};

use super::log::LogQueue;
use super::sequencer::Instruments;
use tscal_dataset::{FileError, VersionedFile};

/// The `format` field of an instruments configuration.
pub const CONFIG_FORMAT: &str = "tscal-instruments";
/// The version this crate reads and writes.
pub const CONFIG_VERSION: u32 = 2;

/// How to talk to the four instruments of a bench.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstrumentsConfig {
    /// Always [`CONFIG_FORMAT`].
    pub format: String,
    /// Always [`CONFIG_VERSION`].
    pub version: u32,
    /// The total station (Leica GeoCOM).
    pub station: StationConfig,
    /// The rotary table.
    pub table: TableConfig,
    /// The inclinometer.
    pub inclinometer: InclinometerConfig,
    /// The attitude sensor's link.
    pub sensor: SensorConfig,
}

/// The total station's line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationConfig {
    /// Its name in messages.
    pub instrument: String,
    /// The serial line (GeoCOM's default: 19200 8N1, [`SerialSettings::geocom`]).
    pub serial: SerialSettings,
    /// Reply timeout; measuring and motorised RPCs block until done (GeoCOM: ~15 s).
    pub timeout_ms: u64,
    /// After a timeout, input is drained until the line has been quiet this long.
    pub drain_quiet_ms: u64,
    /// Send and require CRC-16/ARC checksums.
    pub checksum: bool,
    /// How often a measurement the station answers with a "repeat" code (`TMC_BUSY`,
    /// `TMC_DIST_ERROR`, …) is sent again, with what backoff; every repeat is logged.
    /// Default: 5 retries, 100 ms doubling to 1 s.
    #[serde(default)]
    pub repeat: RetryPolicy,
    /// Which faces every position is measured in. Default: face I.
    #[serde(default)]
    pub faces: Faces,
}

/// Which faces of the station every position is measured in. The face is checked before the
/// first position is recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Faces {
    /// Face I only: a station found in face II is turned (`AUT_ChangeFace`) at start-up.
    #[default]
    FaceOne,
    /// Both faces at every position, Hz and V reduced to face I and averaged (cancels the
    /// collimation and vertical index errors); both faces are recorded.
    TwoFaces,
}

/// The rotary table's line and dialect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableConfig {
    /// The serial line (Zaber ASCII's default: 115200 8N1, [`SerialSettings::zaber_ascii`]).
    pub serial: SerialSettings,
    /// What start-up does with an unreferenced Zaber axis: `{"home": {"timeout_ms": …}}`
    /// homes it (the default, 60 s per axis), `"refuse"` stops with a message naming the
    /// axis (`tscal acquire --no-home`). Not used by PI GCS.
    #[serde(default)]
    pub homing: HomingPolicy,
    /// The controller's dialect, with its axes, timing and command words.
    pub dialect: TableDialect,
}

/// The table controllers the drivers speak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum TableDialect {
    /// Zaber ASCII, one axis per table angle on a daisy chain.
    Zaber(ZaberConfig),
    /// PI GCS 2, three axes on one controller.
    PiGcs(PiGcsConfig),
}

/// The inclinometer's line and protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InclinometerConfig {
    /// The serial line (Modbus RTU's default: 19200 8E1, [`SerialSettings::modbus_rtu`];
    /// BWSENSING's: 9600 8N1, [`SerialSettings::bwsensing`]).
    pub serial: SerialSettings,
    /// The protocol, with its register map or address.
    pub protocol: InclinometerProtocol,
}

/// The inclinometer protocols the drivers speak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum InclinometerProtocol {
    /// Modbus RTU through a register map.
    Modbus(ModbusInclinometerConfig),
    /// BWSENSING's 0x77 protocol.
    Bwsensing(BwConfig),
}

/// The attitude sensor's link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Its name in messages.
    pub instrument: String,
    /// The serial line (115200 8N1, [`SerialSettings::sensor_link`]).
    pub serial: SerialSettings,
    /// How long a command may wait for its answer.
    pub timeout_ms: u64,
    /// Frames kept while waiting for an answer, before the oldest are dropped.
    pub queue_limit: usize,
}

/// The four serial ports of a bench, by name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortNames {
    /// The total station's port.
    pub station: String,
    /// The rotary table's port.
    pub table: String,
    /// The inclinometer's port.
    pub inclinometer: String,
    /// The sensor's port.
    pub sensor: String,
}

/// The four ports of a bench, open.
#[derive(Debug)]
pub struct Ports<P> {
    /// The total station's port.
    pub station: P,
    /// The rotary table's port.
    pub table: P,
    /// The inclinometer's port.
    pub inclinometer: P,
    /// The sensor's port.
    pub sensor: P,
}

/// Why a configuration cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file cannot be used: unreadable, malformed, another format or version, or a value
    /// out of its range (a zero baud rate or timeout, a zero or non-finite axis scale, an
    /// inclinometer range outside (0°, 90°), a register map wider than one read).
    #[error(transparent)]
    File(#[from] FileError),
    /// An instrument failed its start-up (the table's identity, scale, flags or homing).
    #[error("cannot start the instruments: {0}")]
    Setup(Box<ExchangeFailure>),
    /// A serial port could not be opened.
    #[error("cannot open {port} for the {instrument}: {source}")]
    Port {
        /// The port.
        port: String,
        /// The instrument on it.
        instrument: &'static str,
        /// The OS error.
        #[source]
        source: serialport::Error,
    },
}

const WIDE_MAP: &str = "the registers span more than one read (125 registers)";

/// The inclinometer register map of the default configuration (and of the simulated bench):
/// slave 1, η and μ as big-endian 32-bit holding registers at 0x20 and 0x22 in 1e-6°, status at
/// 0x24.
pub fn default_register_map(range_deg: f64) -> RegisterMap {
    let angle = |address| AngleRegister {
        address,
        format: RegisterFormat::I32(WordOrder::HighFirst),
        deg_per_unit: 1e-6,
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

/// The Zaber axes of the default configuration (and of the simulated bench): α on device 1
/// axis 1, β on device 1 axis 2, γ on device 2 axis 1, each turning in its native direction
/// (`units_per_rad` 1: the direction only; the scale is the device's own).
pub fn default_zaber_axes() -> [ZaberAxis; 3] {
    [(1, 1), (1, 2), (2, 1)].map(|(device, axis)| ZaberAxis {
        device,
        axis,
        units_per_rad: 1.0,
    })
}

impl VersionedFile for InstrumentsConfig {
    const FORMAT: &'static str = CONFIG_FORMAT;
    const VERSION: u32 = CONFIG_VERSION;

    fn check(&self, path: &Path) -> Result<(), FileError> {
        let bad = |field: &str, why: &str| FileError::invalid(path, field, why);
        let positive = |field: &str, value: u64| {
            if value == 0 {
                Err(bad(field, "must be positive"))
            } else {
                Ok(())
            }
        };
        for (field, baud) in [
            ("station.serial.baud", self.station.serial.baud),
            ("table.serial.baud", self.table.serial.baud),
            ("inclinometer.serial.baud", self.inclinometer.serial.baud),
            ("sensor.serial.baud", self.sensor.serial.baud),
        ] {
            positive(field, u64::from(baud))?;
        }
        positive("station.timeout_ms", self.station.timeout_ms)?;
        positive("sensor.timeout_ms", self.sensor.timeout_ms)?;
        let scale = |field: String, units_per_rad: f64| {
            if units_per_rad.is_finite() && units_per_rad != 0.0 {
                Ok(())
            } else {
                Err(FileError::invalid(
                    path,
                    field,
                    "must be finite and non-zero",
                ))
            }
        };
        let (dialect, timing, scales): (&str, TableTiming, Vec<f64>) = match &self.table.dialect {
            TableDialect::Zaber(c) => ("zaber", c.timing, c.axes.map(|a| a.units_per_rad).into()),
            TableDialect::PiGcs(c) => (
                "pi_gcs",
                c.timing,
                c.axes.iter().map(|a| a.units_per_rad).collect(),
            ),
        };
        for (k, units_per_rad) in scales.into_iter().enumerate() {
            scale(
                format!("table.dialect.{dialect}.axes[{k}].units_per_rad"),
                units_per_rad,
            )?;
        }
        if timing.timeout.is_zero() {
            return Err(bad("table.dialect.*.timeout_ms", "must be positive"));
        }
        let (protocol, timeout, range_rad) = match &self.inclinometer.protocol {
            InclinometerProtocol::Modbus(c) => {
                if c.map.request().is_none() {
                    return Err(bad("inclinometer.protocol.modbus.map", WIDE_MAP));
                }
                ("modbus", c.timeout, c.map.range_rad)
            }
            InclinometerProtocol::Bwsensing(c) => ("bwsensing", c.timeout, c.range_rad),
        };
        if timeout.is_zero() {
            return Err(bad(
                "inclinometer.protocol.*.timeout_ms",
                "must be positive",
            ));
        }
        if !(range_rad > 0.0 && range_rad < core::f64::consts::FRAC_PI_2) {
            let field = match protocol {
                "modbus" => "inclinometer.protocol.modbus.map.range_rad",
                _ => "inclinometer.protocol.bwsensing.range_rad",
            };
            return Err(bad(field, "must be within (0, π/2)"));
        }
        Ok(())
    }
}

impl InstrumentsConfig {
    /// The configuration used without `--config`: a GeoCOM station at 19200 8N1 (15 s
    /// timeout, the default repeat policy, face I), a Zaber ASCII table at 115200 8N1
    /// (devices 1/1, 1/2, 2/1 for α, β, γ in their native directions, scale read from the
    /// devices, unreferenced axes homed, no checksums), a Modbus RTU inclinometer at 19200 8E1
    /// with [`default_register_map`] (±15°), the sensor at 115200 8N1.
    pub fn serial_default() -> Self {
        Self {
            format: CONFIG_FORMAT.to_owned(),
            version: CONFIG_VERSION,
            station: StationConfig {
                instrument: "total station".into(),
                serial: SerialSettings::geocom(),
                timeout_ms: 15_000,
                drain_quiet_ms: 100,
                checksum: false,
                repeat: RetryPolicy::default(),
                faces: Faces::FaceOne,
            },
            table: TableConfig {
                serial: SerialSettings::zaber_ascii(),
                homing: HomingPolicy::default(),
                dialect: TableDialect::Zaber(ZaberConfig {
                    instrument: "rotary table".into(),
                    axes: default_zaber_axes(),
                    checksum: false,
                    timing: TableTiming {
                        timeout: Duration::from_secs(2),
                        poll_interval: Duration::from_millis(50),
                        settle_dwell: Duration::from_millis(500),
                    },
                    commands: ZaberCommands::default(),
                }),
            },
            inclinometer: InclinometerConfig {
                serial: SerialSettings::modbus_rtu(),
                protocol: InclinometerProtocol::Modbus(ModbusInclinometerConfig {
                    instrument: "inclinometer".into(),
                    timeout: Duration::from_secs(2),
                    map: default_register_map(15.0),
                }),
            },
            sensor: SensorConfig {
                instrument: "sensor".into(),
                serial: SerialSettings::sensor_link(),
                timeout_ms: 2_000,
                queue_limit: 4_096,
            },
        }
    }

    /// The configuration as pretty JSON.
    pub fn to_json(&self) -> String {
        tscal_dataset::to_pretty_json(self)
    }

    /// Opens the four ports with their serial settings, and the drivers on them
    /// ([`InstrumentsConfig::connect`]).
    pub fn open(&self, names: &PortNames) -> Result<Instruments, ConfigError> {
        // The drivers set their own read timeouts; this one only bounds the first read.
        let timeout = Duration::from_millis(100);
        let open = |port: &str, settings: &SerialSettings, instrument| {
            settings
                .open(port, timeout)
                .map_err(|source| ConfigError::Port {
                    port: port.to_owned(),
                    instrument,
                    source,
                })
        };
        let ports = Ports {
            station: open(&names.station, &self.station.serial, "total station")?,
            table: open(&names.table, &self.table.serial, "rotary table")?,
            inclinometer: open(
                &names.inclinometer,
                &self.inclinometer.serial,
                "inclinometer",
            )?,
            sensor: open(&names.sensor, &self.sensor.serial, "sensor")?,
        };
        self.connect(ports)
    }

    /// The drivers on ports already open, and the table's start-up (a Zaber table reports
    /// its identity and scale, and unreferenced axes are homed or refused as `table.homing`
    /// says). Fails for a table that does not start, and for a register map the Modbus
    /// driver cannot read in one request (which [`InstrumentsConfig::parse`] refuses already).
    pub fn connect<P: Port + 'static>(&self, ports: Ports<P>) -> Result<Instruments, ConfigError> {
        let station = &self.station;
        let mut station_config = GeoComConfig::new(station.instrument.clone());
        station_config.checksum = station.checksum;
        station_config.timeout = Duration::from_millis(station.timeout_ms);
        station_config.drain_quiet = Duration::from_millis(station.drain_quiet_ms);
        station_config.repeat = station.repeat;
        let mut table_axes = None;
        let table: Box<dyn tscal_drivers::table::RotaryTable> = match &self.table.dialect {
            TableDialect::Zaber(c) => {
                let mut table = ZaberTable::new(Transport::new(ports.table), c.clone())
                    .with_homing(self.table.homing);
                let info = table
                    .connect()
                    .map_err(|e| ConfigError::Setup(Box::new(ExchangeFailure::from(&e))))?;
                table_axes = Some(info);
                Box::new(table)
            }
            TableDialect::PiGcs(c) => {
                Box::new(PiGcsTable::new(Transport::new(ports.table), c.clone()))
            }
        };
        let inclinometer: Box<dyn tscal_drivers::inclinometer::Inclinometer> =
            match &self.inclinometer.protocol {
                InclinometerProtocol::Modbus(c) => {
                    let driver =
                        ModbusInclinometer::new(Transport::new(ports.inclinometer), c.clone())
                            .map_err(|_| {
                                FileError::invalid(
                                    Path::new("the instruments configuration"),
                                    "inclinometer.protocol.modbus.map",
                                    WIDE_MAP,
                                )
                            })?;
                    Box::new(driver)
                }
                InclinometerProtocol::Bwsensing(c) => Box::new(BwInclinometer::new(
                    Transport::new(ports.inclinometer),
                    c.clone(),
                )),
            };
        let mut sensor_config = SensorLinkConfig::new(self.sensor.instrument.clone());
        sensor_config.timeout = Duration::from_millis(self.sensor.timeout_ms);
        sensor_config.queue_limit = self.sensor.queue_limit;
        Ok(Instruments {
            station: Box::new(GeoComClient::new(
                Transport::new(ports.station),
                station_config,
            )),
            table,
            inclinometer,
            sensor: Box::new(SensorLink::new(Transport::new(ports.sensor), sensor_config)),
            faces: station.faces,
            table_axes,
            log: LogQueue::default(),
        })
    }

    /// What the recording says of each instrument besides the station's own identity: its
    /// dialect, port and serial settings (and the station's faces).
    pub fn descriptions(&self, names: &PortNames) -> BTreeMap<String, String> {
        let table = match &self.table.dialect {
            TableDialect::Zaber(_) => "Zaber ASCII",
            TableDialect::PiGcs(_) => "PI GCS",
        };
        let inclinometer = match &self.inclinometer.protocol {
            InclinometerProtocol::Modbus(_) => "Modbus RTU",
            InclinometerProtocol::Bwsensing(_) => "BWSENSING",
        };
        let faces = match self.station.faces {
            Faces::FaceOne => "face I",
            Faces::TwoFaces => "two faces",
        };
        BTreeMap::from([
            (
                "station line".to_owned(),
                format!(
                    "GeoCOM on {} at {}, {faces}",
                    names.station,
                    line(&self.station.serial)
                ),
            ),
            (
                "table".to_owned(),
                format!("{table} on {} at {}", names.table, line(&self.table.serial)),
            ),
            (
                "inclinometer".to_owned(),
                format!(
                    "{inclinometer} on {} at {}",
                    names.inclinometer,
                    line(&self.inclinometer.serial)
                ),
            ),
            (
                "sensor".to_owned(),
                format!(
                    "tscal link on {} at {}",
                    names.sensor,
                    line(&self.sensor.serial)
                ),
            ),
        ])
    }
}

/// A serial line as `19200 8E1`.
fn line(settings: &SerialSettings) -> String {
    use tscal_drivers::serial::{FlowControl, Parity};
    let parity = match settings.parity {
        Parity::None => 'N',
        Parity::Odd => 'O',
        Parity::Even => 'E',
    };
    let flow = match settings.flow_control {
        FlowControl::None => "",
        FlowControl::Software => " XON/XOFF",
        FlowControl::Hardware => " RTS/CTS",
    };
    format!(
        "{} {}{parity}{}{flow}",
        settings.baud,
        u8::from(settings.data_bits),
        u8::from(settings.stop_bits)
    )
}

/// What the table's start-up found, for the recording's metadata: one line per axis.
pub fn describe_axes(axes: &[ZaberAxisInfo; 3]) -> String {
    axes.iter()
        .zip(["α", "β", "γ"])
        .map(|(a, angle)| {
            format!(
                "{angle}: device {} axis {} (id {}, firmware {}, serial {}, peripheral {}), \
                 {} microsteps/step, {} units/turn = {:.4} units/rad, flags at start {:?}{}",
                a.device,
                a.axis,
                a.device_id,
                a.firmware,
                a.serial,
                a.peripheral_id,
                a.resolution,
                a.units_per_turn,
                a.units_per_rad,
                a.flags_at_start,
                if a.homed { ", homed" } else { "" }
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use tscal_drivers::table::pi_gcs::{GcsAxis, GcsCommands};

    #[test]
    fn the_default_configuration_reads_back() {
        let config = InstrumentsConfig::serial_default();
        assert_eq!(
            InstrumentsConfig::parse(&config.to_json(), Path::new("c.json")).unwrap(),
            config
        );
    }

    /// docs/acquisition.md shows the default configuration as it is.
    #[test]
    fn the_documented_default_is_the_default() {
        let json = InstrumentsConfig::serial_default().to_json();
        let docs = include_str!("../../../docs/acquisition.md");
        assert!(
            docs.contains(&format!("```json\n{}\n```", json.trim_end())),
            "{json}"
        );
    }

    #[test]
    fn the_defaults_are_the_protocols_and_give_no_scale() {
        let config = InstrumentsConfig::serial_default();
        assert_eq!(config.station.serial, SerialSettings::geocom());
        assert_eq!(config.table.serial, SerialSettings::zaber_ascii());
        assert_eq!(config.inclinometer.serial, SerialSettings::modbus_rtu());
        assert_eq!(config.sensor.serial, SerialSettings::sensor_link());
        assert_eq!(config.station.faces, Faces::FaceOne);
        assert_eq!(config.table.homing, HomingPolicy::default());
        let TableDialect::Zaber(zaber) = &config.table.dialect else {
            panic!("the default table is a Zaber table");
        };
        assert!(
            zaber
                .axes
                .iter()
                .all(|a| (a.units_per_rad - 1.0).abs() < f64::EPSILON)
        );
        // The optional fields may be left out.
        let json = config.to_json();
        let value: serde_json::Value = serde_json::from_str(&json).unwrap();
        let mut value = value;
        for (section, field) in [
            ("station", "repeat"),
            ("station", "faces"),
            ("table", "homing"),
        ] {
            value[section].as_object_mut().unwrap().remove(field);
        }
        let parsed = InstrumentsConfig::parse(&value.to_string(), Path::new("c.json")).unwrap();
        assert_eq!(parsed, config);
        let two = json.replace(r#""faces": "face_one""#, r#""faces": "two_faces""#);
        let parsed = InstrumentsConfig::parse(&two, Path::new("c.json")).unwrap();
        assert_eq!(parsed.station.faces, Faces::TwoFaces);
    }

    #[test]
    fn a_pi_gcs_table_and_a_bwsensing_inclinometer_read_back() {
        let mut config = InstrumentsConfig::serial_default();
        let axis = |id: &str| GcsAxis {
            id: id.into(),
            units_per_rad: 1f64.to_degrees(),
        };
        config.table.dialect = TableDialect::PiGcs(PiGcsConfig {
            instrument: "PI stage".into(),
            axes: [axis("1"), axis("2"), axis("3")],
            timing: TableTiming {
                timeout: Duration::from_secs(3),
                poll_interval: Duration::from_millis(100),
                settle_dwell: Duration::from_millis(200),
            },
            commands: GcsCommands::default(),
        });
        config.inclinometer.protocol = InclinometerProtocol::Bwsensing(BwConfig {
            instrument: "BW".into(),
            address: 0,
            timeout: Duration::from_secs(1),
            range_rad: 30f64.to_radians(),
        });
        let json = config.to_json();
        assert!(
            json.contains(r#""pi_gcs""#) && json.contains(r#""bwsensing""#),
            "{json}"
        );
        assert!(json.contains(r#""poll_interval_ms": 100"#), "{json}");
        assert_eq!(
            InstrumentsConfig::parse(&json, Path::new("c.json")).unwrap(),
            config
        );
    }

    #[test]
    fn errors_name_the_file_and_the_field() {
        let json = InstrumentsConfig::serial_default().to_json();
        let mistyped = json.replacen(r#""device": 1"#, r#""device": "one""#, 1);
        let e = InstrumentsConfig::parse(&mistyped, Path::new("c.json")).unwrap_err();
        let message = e.to_string();
        assert!(
            message.starts_with("c.json: field `table.dialect.zaber.axes[0].device`"),
            "{message}"
        );
        let unknown = json.replacen(r#""checksum": false"#, r#""checksum": false, "echo": 1"#, 1);
        let e = InstrumentsConfig::parse(&unknown, Path::new("c.json")).unwrap_err();
        assert!(e.to_string().contains("echo"), "{e}");
        let config = InstrumentsConfig::serial_default();
        let mut zero = config.clone();
        zero.inclinometer.serial.baud = 0;
        let e = InstrumentsConfig::parse(&zero.to_json(), Path::new("c.json")).unwrap_err();
        assert!(e.to_string().contains("inclinometer.serial.baud"), "{e}");
        let parity = json.replacen(r#""parity": "even""#, r#""parity": "mark""#, 1);
        let e = InstrumentsConfig::parse(&parity, Path::new("c.json")).unwrap_err();
        assert!(e.to_string().contains("inclinometer.serial.parity"), "{e}");
        let wrong = json.replacen(CONFIG_FORMAT, "tscal-plan", 1);
        let e = InstrumentsConfig::parse(&wrong, Path::new("c.json")).unwrap_err();
        assert!(matches!(e, FileError::WrongFormat { .. }), "{e}");
        let mut config = InstrumentsConfig::serial_default();
        if let TableDialect::Zaber(zaber) = &mut config.table.dialect {
            zaber.axes[2].units_per_rad = 0.0;
        }
        let e = InstrumentsConfig::parse(&config.to_json(), Path::new("c.json")).unwrap_err();
        assert!(
            e.to_string()
                .contains("table.dialect.zaber.axes[2].units_per_rad"),
            "{e}"
        );
    }
}
