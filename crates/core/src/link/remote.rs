//! Serde shapes of the core's records that the link carries as they are.
//!
//! The records themselves derive serde only with the crate's `serde` feature; the link always
//! needs it, so it declares their shapes here (serde's "remote" derive: the same fields in the
//! same order, checked by the compiler against the real types).

use serde::{Deserialize, Serialize};

use crate::camera::Pixel;
use crate::inclinometer::Tilt;
use crate::station::StationAngles;

#[derive(Serialize, Deserialize)]
#[serde(remote = "Pixel")]
pub(super) struct PixelShape {
    u: f64,
    v: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "Tilt")]
pub(super) struct TiltShape {
    eta: f64,
    mu: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "StationAngles")]
pub(super) struct StationAnglesShape {
    hz: f64,
    v: f64,
}
