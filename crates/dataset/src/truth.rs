//! The truth behind a simulated sensor dataset: every parameter the calibration estimates, and
//! the noise-free value of every reading.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::inclinometer::Tilt;

use crate::intrinsics::IntrinsicsRecord;
use crate::rotation::RotationRows;
use crate::sensor::{StationReading, TableAnglesDeg};

/// The `format` field of a truth file.
pub const SENSOR_TRUTH_FORMAT: &str = "tscal-sensor-truth";
/// The version of the truth format this crate reads and writes.
pub const SENSOR_TRUTH_VERSION: u32 = 1;

/// The true parameters of a simulated bench (`tscal-sensor-truth`, version 1).
///
/// Frames as in DESIGN §2: `t_from_base = Rz(θ₀)` in \[G\] Eq. 10's form, the beam at the
/// default pose has yaw φ in `base` and is level, `i_from_r = c_from_iᵀ · c_from_r` (\[G\] Eq. 21).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorTruth {
    /// Always [`SENSOR_TRUTH_FORMAT`].
    pub format: String,
    /// Always [`SENSOR_TRUTH_VERSION`].
    pub version: u32,
    /// The seed the simulation ran with.
    pub seed: u64,
    /// The true intrinsics (\[G\] Eqs. 1–3).
    pub intrinsics: IntrinsicsRecord,
    /// The true camera mounting on the table's internal frame.
    pub c_from_r: RotationRows,
    /// The true inclinometer mounting on the table's internal frame.
    pub i_from_r: RotationRows,
    /// The true camera-from-inclinometer rotation, `c_from_r · i_from_rᵀ` (\[G\] Eq. 21).
    pub c_from_i: RotationRows,
    /// Angle between the true and the nominal `c_from_r`, degrees.
    pub c_from_r_misalignment_deg: f64,
    /// The beam's yaw φ in `base` at the default pose (\[G\] Eq. 11), degrees.
    pub beam_yaw_deg: f64,
    /// The station's orientation: `t_from_base = Rz(θ₀)`, degrees.
    pub theta0_deg: f64,
    /// The station's noise-free Hz at the default pose, Hz₀ = φ − θ₀ in [0, 360), degrees.
    pub station_hz_at_default_deg: f64,
    /// The prism's reflection centre relative to the table's rotation centre, in `r`, m.
    pub lever_arm_in_r_m: [f64; 3],
    /// The station's origin (start of the distance measurement) in `base`, m.
    pub station_in_base_m: [f64; 3],
    /// The camera's readout was simulated mirrored left–right (column `width − 1 − u`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mirrored_readout: bool,
    /// The truth at the default pose.
    pub default_pose: PositionTruth,
    /// The truth at every position of the three runs, in the dataset's order.
    pub runs: RunsTruth,
}

impl SensorTruth {
    /// The true intrinsics in the core's type.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics.to_intrinsics()
    }

    /// The lever arm as a vector in `r`, m.
    pub fn lever_arm_in_r(&self) -> Vector3<f64> {
        Vector3::from(self.lever_arm_in_r_m)
    }

    /// θ₀ of `t_from_base = Rz(θ₀)`, rad.
    pub fn theta0_rad(&self) -> f64 {
        self.theta0_deg.to_radians()
    }

    /// The true `c_from_r` as a matrix.
    pub fn c_from_r(&self) -> Matrix3<f64> {
        self.c_from_r.to_matrix()
    }
}

/// The truth of each run, position by position in the dataset's order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunsTruth {
    /// The imaging sweep.
    pub imaging: Vec<PositionTruth>,
    /// The inclinometer sweep.
    pub inclinometer: Vec<PositionTruth>,
    /// The verification positions.
    pub verification: Vec<PositionTruth>,
}

/// The noise-free state of one position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionTruth {
    /// The position's id in the dataset.
    pub id: u32,
    /// The angles the table actually stood at.
    pub table: TableAnglesDeg,
    /// What a noise-free station would read.
    pub station: StationReading,
    /// The unit beam direction in the camera frame.
    pub beam_in_cam: [f64; 3],
    /// The true (distorted) spot position, or `None` when the beam misses the sensor.
    pub spot: Option<SpotTruth>,
    /// The true tilt of the inclinometer (possibly beyond its range), `None` when it is
    /// upside down.
    pub tilt: Option<TiltTruth>,
}

/// A true spot position, px.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotTruth {
    /// Column, px.
    pub u_px: f64,
    /// Row, px.
    pub v_px: f64,
}

impl SpotTruth {
    /// The pixel in the core's type.
    pub fn pixel(&self) -> Pixel {
        Pixel {
            u: self.u_px,
            v: self.v_px,
        }
    }
}

/// A true tilt, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TiltTruth {
    /// η, degrees.
    pub eta_deg: f64,
    /// μ, degrees.
    pub mu_deg: f64,
}

impl TiltTruth {
    /// The tilt in radians.
    pub fn tilt(&self) -> Tilt {
        Tilt {
            eta: self.eta_deg.to_radians(),
            mu: self.mu_deg.to_radians(),
        }
    }
}
