//! The instruments configuration (`tscal-instruments`, version 1): which dialect each
//! instrument speaks and how to talk to it — baud rates, reply timeouts, the table's axis
//! addresses and scales, the inclinometer's register map or BWSENSING address. The serial
//! ports themselves are given on the command line; a run's retry count is the plan's.
//!
//! ```json
//! { "format": "tscal-instruments", "version": 1,
//!   "station": { "instrument": "TS15", "baud": 19200, "timeout_ms": 15000,
//!                "drain_quiet_ms": 100, "checksum": false },
//!   "table": { "baud": 115200, "dialect": { "zaber": { "instrument": "rotary table",
//!              "axes": [{"device": 1, "axis": 1, "units_per_rad": 572957.8}, …],
//!              "checksum": false,
//!              "timing": {"timeout_ms": 2000, "poll_interval_ms": 50, "settle_dwell_ms": 500},
//!              "commands": {"move_abs": "move abs", "get_position": "get pos", "stop": "stop"} } } },
//!   "inclinometer": { "baud": 9600, "protocol": { "modbus": { "instrument": "inclinometer",
//!              "timeout_ms": 2000, "map": { "slave": 1, "function": "Holding", … } } } },
//!   "sensor": { "instrument": "sensor", "baud": 115200, "timeout_ms": 2000, "queue_limit": 4096 } }
//! ```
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
use serialport::TTYPort;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::inclinometer::bwsensing::{BwConfig, BwInclinometer};
use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometer, ModbusInclinometerConfig, RegisterFormat, RegisterMap,
    WordOrder,
};
use tscal_drivers::modbus::ReadFunction;
use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig};
use tscal_drivers::table::TableTiming;
use tscal_drivers::table::pi_gcs::{PiGcsConfig, PiGcsTable};
use tscal_drivers::table::zaber::{ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable};
use tscal_drivers::transport::{Port, Transport};

use super::sequencer::Instruments;
use tscal_dataset::{FileError, VersionedFile};

/// The `format` field of an instruments configuration.
pub const CONFIG_FORMAT: &str = "tscal-instruments";
/// The version this crate reads and writes.
pub const CONFIG_VERSION: u32 = 1;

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
    /// Baud rate (GeoCOM's default is 19200).
    pub baud: u32,
    /// Reply timeout; measuring and motorised RPCs block until done (GeoCOM: ~15 s).
    pub timeout_ms: u64,
    /// After a timeout, input is drained until the line has been quiet this long.
    pub drain_quiet_ms: u64,
    /// Send and require CRC-16/ARC checksums.
    pub checksum: bool,
}

/// The rotary table's line and dialect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableConfig {
    /// Baud rate of the serial line, bit/s (framing 8N1, the serial port crate's default).
    pub baud: u32,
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
    /// Baud rate of the serial line, bit/s (framing 8N1, the serial port crate's default).
    pub baud: u32,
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
    /// Baud rate of the serial line, bit/s (framing 8N1, the serial port crate's default).
    pub baud: u32,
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
/// axis 1, β on device 1 axis 2, γ on device 2 axis 1, each with `units_per_rad`.
pub fn default_zaber_axes(units_per_rad: f64) -> [ZaberAxis; 3] {
    [(1, 1), (1, 2), (2, 1)].map(|(device, axis)| ZaberAxis {
        device,
        axis,
        units_per_rad,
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
            ("station.baud", self.station.baud),
            ("table.baud", self.table.baud),
            ("inclinometer.baud", self.inclinometer.baud),
            ("sensor.baud", self.sensor.baud),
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
    /// The configuration used without `--config`: a GeoCOM station at 19200 baud (15 s
    /// timeout), a Zaber ASCII table at 115200 baud (devices 1/1, 1/2, 2/1 for α, β, γ,
    /// 10 000 steps per degree, no checksums), a Modbus RTU inclinometer at 9600 baud with
    /// [`default_register_map`] (±15°), the sensor at 115200 baud.
    pub fn serial_default() -> Self {
        Self {
            format: CONFIG_FORMAT.to_owned(),
            version: CONFIG_VERSION,
            station: StationConfig {
                instrument: "total station".into(),
                baud: 19_200,
                timeout_ms: 15_000,
                drain_quiet_ms: 100,
                checksum: false,
            },
            table: TableConfig {
                baud: 115_200,
                dialect: TableDialect::Zaber(ZaberConfig {
                    instrument: "rotary table".into(),
                    axes: default_zaber_axes(10_000f64.to_degrees()),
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
                baud: 9_600,
                protocol: InclinometerProtocol::Modbus(ModbusInclinometerConfig {
                    instrument: "inclinometer".into(),
                    timeout: Duration::from_secs(2),
                    map: default_register_map(15.0),
                }),
            },
            sensor: SensorConfig {
                instrument: "sensor".into(),
                baud: 115_200,
                timeout_ms: 2_000,
                queue_limit: 4_096,
            },
        }
    }

    /// The configuration as pretty JSON.
    pub fn to_json(&self) -> String {
        tscal_dataset::to_pretty_json(self)
    }

    /// Opens the four ports at the configured baud rates and the drivers on them.
    pub fn open(&self, names: &PortNames) -> Result<Instruments, ConfigError> {
        let open = |port: &str, baud: u32, instrument| {
            serialport::new(port, baud)
                .open_native()
                .map_err(|source| ConfigError::Port {
                    port: port.to_owned(),
                    instrument,
                    source,
                })
        };
        let ports: Ports<TTYPort> = Ports {
            station: open(&names.station, self.station.baud, "total station")?,
            table: open(&names.table, self.table.baud, "rotary table")?,
            inclinometer: open(&names.inclinometer, self.inclinometer.baud, "inclinometer")?,
            sensor: open(&names.sensor, self.sensor.baud, "sensor")?,
        };
        self.connect(ports)
    }

    /// The drivers on ports already open. Fails only for a register map the Modbus driver
    /// cannot read in one request (which [`InstrumentsConfig::parse`] refuses already).
    pub fn connect<P: Port + 'static>(&self, ports: Ports<P>) -> Result<Instruments, ConfigError> {
        let station = &self.station;
        let mut station_config = GeoComConfig::new(station.instrument.clone());
        station_config.checksum = station.checksum;
        station_config.timeout = Duration::from_millis(station.timeout_ms);
        station_config.drain_quiet = Duration::from_millis(station.drain_quiet_ms);
        let table: Box<dyn tscal_drivers::table::RotaryTable> = match &self.table.dialect {
            TableDialect::Zaber(c) => {
                Box::new(ZaberTable::new(Transport::new(ports.table), c.clone()))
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
        })
    }

    /// What the recording says of each instrument besides the station's own identity: its
    /// dialect, port and baud rate.
    pub fn descriptions(&self, names: &PortNames) -> BTreeMap<String, String> {
        let table = match &self.table.dialect {
            TableDialect::Zaber(_) => "Zaber ASCII",
            TableDialect::PiGcs(_) => "PI GCS",
        };
        let inclinometer = match &self.inclinometer.protocol {
            InclinometerProtocol::Modbus(_) => "Modbus RTU",
            InclinometerProtocol::Bwsensing(_) => "BWSENSING",
        };
        BTreeMap::from([
            (
                "table".to_owned(),
                format!("{table} on {} at {} baud", names.table, self.table.baud),
            ),
            (
                "inclinometer".to_owned(),
                format!(
                    "{inclinometer} on {} at {} baud",
                    names.inclinometer, self.inclinometer.baud
                ),
            ),
            (
                "sensor".to_owned(),
                format!(
                    "tscal link on {} at {} baud",
                    names.sensor, self.sensor.baud
                ),
            ),
        ])
    }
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
        let unknown = json.replacen(r#""baud": 19200"#, r#""baud": 19200, "parity": "even""#, 1);
        let e = InstrumentsConfig::parse(&unknown, Path::new("c.json")).unwrap_err();
        assert!(e.to_string().contains("parity"), "{e}");
        let zero = json.replacen(r#""baud": 9600"#, r#""baud": 0"#, 1);
        let e = InstrumentsConfig::parse(&zero, Path::new("c.json")).unwrap_err();
        assert!(e.to_string().contains("inclinometer.baud"), "{e}");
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
