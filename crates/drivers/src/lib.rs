//! Instrument drivers for the calibration bench: the Leica GeoCOM total station, the rotary
//! table, the inclinometer and the sensor's link, each a trait or client over a [`transport`]
//! that is generic over the serial port, with every protocol codec a pure function over bytes.
#![warn(missing_docs)]

pub mod duration_ms;
pub mod error;
pub mod geocom;
pub mod inclinometer;
pub mod modbus;
pub mod sensor_link;
pub mod table;
pub mod transport;
