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
//! Every failure is a [`error::DriverError`] naming the instrument, the request and the raw
//! reply, with a per-driver `kind`. Ports: anything implementing [`transport::Port`] — a
//! `serialport` port (open it with `serialport::new(path, baud).open()`), or the in-memory
//! [`transport::duplex`] for tests; `tscal-sim`'s virtual instruments serve pty pairs.
//! Angles are radians and distances metres at every API; configuration files name their units
//! (`timeout_ms`, `range_rad`, `deg_per_unit`).
#![warn(missing_docs)]

pub mod duration_ms;
pub mod error;
#[doc(hidden)]
pub mod fuzzing;
pub mod geocom;
pub mod inclinometer;
pub mod modbus;
pub mod sensor_link;
pub mod table;
pub mod transport;
