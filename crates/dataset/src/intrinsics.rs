//! The camera intrinsics as a file record.

use serde::{Deserialize, Serialize};
use tscal_core::camera::Intrinsics;

/// The six intrinsics of \[G\] Eqs. 1–3 as files write them, units in their names (calibration
/// files, truth files).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsRecord {
    /// Scale factor along u, px.
    pub ax_px: f64,
    /// Scale factor along v, px.
    pub ay_px: f64,
    /// Principal point column, px.
    pub u0_px: f64,
    /// Principal point row, px.
    pub v0_px: f64,
    /// First radial distortion coefficient (dimensionless).
    pub k1: f64,
    /// Second radial distortion coefficient (dimensionless).
    pub k2: f64,
}

impl IntrinsicsRecord {
    /// The record of the core's intrinsics.
    pub fn from_intrinsics(k: &Intrinsics) -> Self {
        Self {
            ax_px: k.ax,
            ay_px: k.ay,
            u0_px: k.u0,
            v0_px: k.v0,
            k1: k.k1,
            k2: k.k2,
        }
    }

    /// The core's intrinsics.
    pub fn to_intrinsics(&self) -> Intrinsics {
        Intrinsics {
            ax: self.ax_px,
            ay: self.ay_px,
            u0: self.u0_px,
            v0: self.v0_px,
            k1: self.k1,
            k2: self.k2,
        }
    }
}
