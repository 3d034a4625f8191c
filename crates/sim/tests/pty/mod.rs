//! Support for the tests that run drivers against virtual instruments over pseudo-terminals.
#![allow(dead_code)] // each test binary uses its own part of this module

use std::sync::{Arc, Mutex};
use std::time::Duration;

use tscal_drivers::geocom::GeoComClient;
use tscal_drivers::geocom::rpc::{FineAdjust, LockIn, SetUserAtrState, SetUserLockState};
use tscal_sim::instruments::{SharedPhysics, SimplePhysics};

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
