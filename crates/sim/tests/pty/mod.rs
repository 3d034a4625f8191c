//! Support for the tests that run drivers against virtual instruments over pseudo-terminals.
#![allow(dead_code)] // each test binary uses its own part of this module

use std::sync::{Arc, Mutex};
use std::time::Duration;

use tscal_drivers::geocom::rpc::{FineAdjust, LockIn, SetUserAtrState, SetUserLockState};
use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::serial::SerialSettings;
use tscal_drivers::transport::Transport;
use tscal_sim::instruments::ts15::Ts15;
use tscal_sim::instruments::{SharedPhysics, SimplePhysics, VirtualInstrument};

/// Reply timeout of every driver here: generous, because the machine running the tests may be
/// loaded and a healthy reply must never time out.
pub const TIMEOUT: Duration = Duration::from_millis(800);

/// A noise-free bench, as the test sees it and as the instruments share it.
pub fn physics() -> (Arc<Mutex<SimplePhysics>>, SharedPhysics) {
    let simple = Arc::new(Mutex::new(SimplePhysics::paper_like()));
    let shared: SharedPhysics = simple.clone();
    (simple, shared)
}

/// Switches ATR and lock on, fine-adjusts onto the prism and locks in.
pub fn lock_on(ts: &mut GeoComClient<serialport::TTYPort>) {
    ts.call(&SetUserAtrState { on: true }).unwrap();
    ts.call(&SetUserLockState { on: true }).unwrap();
    ts.call(&FineAdjust {
        search_hz_rad: 0.02,
        search_v_rad: 0.02,
    })
    .unwrap();
    ts.call(&LockIn).unwrap();
}

/// `station` on a pty pair, and a client with `config` (its timeout set to [`TIMEOUT`]) on the
/// host end, opened with GeoCOM's serial settings.
pub fn ts15(
    physics: SharedPhysics,
    station: Ts15,
    mut config: GeoComConfig,
) -> (VirtualInstrument, GeoComClient<serialport::TTYPort>) {
    let mut device = VirtualInstrument::spawn("TS15", station, physics).unwrap();
    config.timeout = TIMEOUT;
    let port = device
        .take_port_with(&SerialSettings::geocom())
        .unwrap()
        .unwrap();
    (device, GeoComClient::new(Transport::new(port), config))
}
