//! Link messages from the results of the core's centroid and pipeline, so the sensor and any
//! host-side replay build them the same way.

use nalgebra::Vector3;

use super::messages::{Attitude, AttitudeQuality, AttitudeQuaternion, SpotSummary};
use crate::camera::Pixel;
use crate::centroid::SpotQuality;
use crate::pipeline::AttitudeResult;
use crate::station::{StationAngles, beam_in_t};

impl SpotSummary {
    /// The summary of a spot measured at `centroid` (full-frame pixel coordinates) with the
    /// centroid's `quality` record. Counts and window sides beyond `u16::MAX` (no such sensor)
    /// are sent as `u16::MAX`.
    pub fn from_quality(centroid: Pixel, quality: &SpotQuality) -> Self {
        Self {
            centroid,
            energy: quality.energy_adu,
            peak: quality.peak_adu,
            saturated_px: saturating_u16(quality.saturated_pixels),
            window_width: saturating_u16(quality.window.width),
            window_height: saturating_u16(quality.window.height),
        }
    }
}

impl Attitude {
    /// The attitude message for a pipeline result: `t_us` is the observation's time, `station`
    /// the reading the pipeline was given and `station_seq` the `seq` of the frame it came in.
    ///
    /// The residuals are the angles between each reference vector and the solution applied to
    /// its body vector: `∠(t_v, t_from_c · c_v)` with `t_v` from `station` (DESIGN.md §2) and
    /// `∠(t_g, t_from_c · c_g)` with `t_g = [0, 0, 1]`.
    pub fn from_result(
        t_us: u64,
        station_seq: u32,
        station: StationAngles,
        result: &AttitudeResult,
    ) -> Self {
        let t_from_c = &result.t_from_c;
        let quality = &result.quality;
        let up_in_t = Vector3::new(0.0, 0.0, 1.0);
        Self {
            t_us,
            station_seq,
            t_from_c: AttitudeQuaternion::from_rotation(t_from_c),
            yaw: result.yaw_pitch_roll.alpha,
            pitch: result.yaw_pitch_roll.beta,
            roll: result.yaw_pitch_roll.gamma,
            wahba_loss: quality.wahba_loss,
            quality: AttitudeQuality {
                beam_residual: angle_between(&beam_in_t(station), &(t_from_c * quality.beam_in_c)),
                up_residual: angle_between(&up_in_t, &(t_from_c * quality.up_in_c)),
                beam_up_angle: quality.beam_to_up_rad,
            },
        }
    }
}

/// `count` as a `u16`, or `u16::MAX` when it does not fit.
fn saturating_u16(count: impl TryInto<u16>) -> u16 {
    count.try_into().unwrap_or(u16::MAX)
}

/// The angle between two vectors of any non-zero length, `atan2(|a × b|, a · b)`: accurate
/// near 0 and π, where `acos` of the dot product loses half the digits. 0 for a zero vector.
fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    libm::atan2(a.cross(b).norm(), a.dot(b))
}
