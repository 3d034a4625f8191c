//! Instrument drivers for the calibration bench: the Leica GeoCOM total station, the rotary
//! table, the inclinometer and the sensor's link, each a trait or client over a [`transport`]
//! that is generic over the serial port, with every protocol codec a pure function over bytes.
//!
//! | instrument | API | protocol (codec) |
//! |---|---|---|
//! | total station | [`geocom::GeoComClient::call`] with the [`geocom::rpc`] types | GeoCOM ASCII ([`geocom::codec`], [`geocom::return_code`]) |
//! | rotary table | [`table::RotaryTable`] | Zaber ASCII ([`table::zaber`]) |
//! | inclinometer | [`inclinometer::Inclinometer`] | Modbus RTU register map ([`modbus`], [`inclinometer::modbus`]), BWSENSING 0x77 ([`inclinometer::bwsensing`]) |
//! | attitude sensor | [`sensor_link::SensorLink`] | `tscal_core::link` COBS frames |
//!
//! [`instruments`] holds one trait per instrument ([`instruments::Station`],
//! [`instruments::Sensor`], [`table::RotaryTable`], [`inclinometer::Inclinometer`]) for code
//! that sequences a run over any of them.
//!
//! Every failure is a [`error::DriverError`] naming the instrument, the request and the raw
//! reply, with a per-driver `kind` that says whether retrying can help
//! ([`error::Transient`]). Ports: anything implementing [`transport::Port`] — a `serialport`
//! port (open it with [`serial::SerialSettings::open`], which carries each protocol's
//! documented baud rate, data bits, parity and stop bits), or the in-memory
//! [`transport::duplex`] for tests; `tscal-sim`'s virtual instruments serve pty pairs.
//! Retries, faults, time-outs and recoveries are `tracing` events; no subscriber is installed
//! here.
//! Angles are radians and distances metres at every API; configuration files name their units
//! (`timeout_ms`, `range_rad`, `deg_per_unit`).
#![warn(missing_docs)]

pub mod duration_ms;
pub mod error;
pub mod geocom;
pub mod inclinometer;
pub mod instruments;
pub mod modbus;
pub mod retry;
pub mod sensor_link;
pub mod serial;
pub mod table;
pub mod transport;
