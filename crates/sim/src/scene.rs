//! The bench's noise-free physics (DESIGN §2, §4): where the prism is, which way the beam
//! goes, what a perfect station, camera and inclinometer would read at a true table pose.
//!
//! Frames, all left-handed as in \[G\]:
//! - `base`: the table's fixed base, levelled (z up); `r`: its internal frame,
//!   `r_from_base = Rx(γ) Ry(β) Rz(α)` of the *true* angles (\[G\] Eq. 10).
//! - `t`: the levelled station, `t_from_base = Rz(θ₀)` in Eq. 10's form, so a beam of yaw
//!   ϑ in `base` reads Hz = ϑ − θ₀; with θ₀ = φ − Hz₀ the yaw is φ + (Hz − Hz₀), which is
//!   the beam correction of DESIGN §4 exactly.
//! - `c`: the camera, `beam_in_c = c_from_r · r_from_base · beam_in_base`; `i`: the
//!   inclinometer, `up_in_i = i_from_r · r_from_base · [0, 0, 1]`.
//!
//! The prism's reflection centre (the origin of `c`) sits at `lever_arm_in_r` from the
//! rotation centre, so it moves as the table turns and the beam from the fixed station moves
//! with it (\[G\] Fig. 4). The station stands `distance` away horizontally at the prism's height
//! at the default pose, in the direction that makes the default beam's yaw φ and elevation 0.

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::inclinometer::{Tilt, tilt_from_up};
use tscal_core::station::{StationAngles, angles_from_beam};
use tscal_core::table::{TableAngles, r_from_base, rz, up_in_r};
use tscal_dataset::SensorDesign;

use crate::error::SimError;

/// The true geometry of the bench.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The sensor's design (image size for "is the spot on the sensor").
    pub design: SensorDesign,
    /// The true intrinsics.
    pub intrinsics: Intrinsics,
    /// The true camera mounting.
    pub c_from_r: Matrix3<f64>,
    /// The true inclinometer mounting.
    pub i_from_r: Matrix3<f64>,
    /// The prism's reflection centre in `r`, m.
    pub lever_arm_in_r: Vector3<f64>,
    /// The beam's yaw at the default pose, φ, rad.
    pub beam_yaw: f64,
    /// The station's orientation θ₀ (`t_from_base = Rz(θ₀)`), rad.
    pub theta0: f64,
    /// The station's origin in `base`, m.
    pub station_in_base: Vector3<f64>,
    /// The camera's readout is mirrored left–right (DESIGN §2): the sensor reports column
    /// `width − 1 − u` for a spot at `u`. No proper rotation then explains the spots; the
    /// calibration must detect it.
    pub mirrored_readout: bool,
}

/// What perfect instruments read at one true pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The station's angles to the prism.
    pub station: StationAngles,
    /// The slope distance from the station to the prism's reflection centre, m.
    pub slope_distance_m: f64,
    /// The unit beam (propagation direction, station to prism) in `base`.
    pub beam_in_base: Vector3<f64>,
    /// The unit beam in the camera frame.
    pub beam_in_c: Vector3<f64>,
    /// The distorted spot, when the beam lands on the sensor.
    pub spot: Option<Pixel>,
    /// The inclinometer's true tilt (possibly beyond its range); `None` upside down.
    pub tilt: Option<Tilt>,
}

impl Scene {
    /// Places the station for a beam of yaw `beam_yaw` (rad) at the default pose, level, at
    /// horizontal distance `distance_m`, reading `hz_at_default` (rad) there.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        design: SensorDesign,
        intrinsics: Intrinsics,
        c_from_r: Matrix3<f64>,
        i_from_r: Matrix3<f64>,
        lever_arm_in_r: Vector3<f64>,
        beam_yaw: f64,
        distance_m: f64,
        hz_at_default: f64,
    ) -> Result<Self, SimError> {
        if !(distance_m.is_finite() && distance_m > lever_arm_in_r.norm() * 10.0) {
            return Err(SimError::Config {
                field: "station.distance_m",
                why: "must be finite and at least ten times the lever arm",
            });
        }
        let beam_at_default = Vector3::new(libm::cos(beam_yaw), libm::sin(beam_yaw), 0.0);
        Ok(Self {
            design,
            intrinsics,
            c_from_r,
            i_from_r,
            lever_arm_in_r,
            beam_yaw,
            theta0: beam_yaw - hz_at_default,
            // At the default pose `r` = `base`, so the prism is at the lever arm.
            station_in_base: lever_arm_in_r - beam_at_default * distance_m,
            mirrored_readout: false,
        })
    }

    /// `t_from_base = Rz(θ₀)`.
    pub fn t_from_base(&self) -> Matrix3<f64> {
        rz(self.theta0)
    }

    /// The prism's reflection centre in `base` at a true pose, m.
    pub fn prism_in_base(&self, table: &TableAngles) -> Vector3<f64> {
        r_from_base(table).transpose() * self.lever_arm_in_r
    }

    /// What perfect instruments read at a true table pose.
    pub fn observe(&self, table: &TableAngles) -> Result<Observation, SimError> {
        let r_from_base = r_from_base(table);
        let line_in_base = r_from_base.transpose() * self.lever_arm_in_r - self.station_in_base;
        let slope_distance_m = line_in_base.norm();
        // `new` keeps the station ten lever arms away, so the line is never short.
        let beam_in_base = line_in_base
            .try_normalize(1e-3)
            .ok_or(SimError::Geometry("the prism is at the station"))?;
        let station = angles_from_beam(&(self.t_from_base() * beam_in_base))
            .map_err(|_| SimError::Geometry("the beam has no station angles"))?;
        let beam_in_c = self.c_from_r * r_from_base * beam_in_base;
        let up_in_i = self.i_from_r * up_in_r(table.beta, table.gamma);
        Ok(Observation {
            station,
            slope_distance_m,
            beam_in_base,
            beam_in_c,
            spot: self.spot(&beam_in_c),
            tilt: tilt_from_up(&up_in_i).ok(),
        })
    }

    /// Where a beam lands on the sensor, if it does: in front of the camera, inside the
    /// radius where the distortion model is monotonic (beyond it a real lens would not image
    /// the ray where the model says), and on the pixel array; mirrored if the readout is.
    pub fn spot(&self, beam_in_c: &Vector3<f64>) -> Option<Pixel> {
        if beam_in_c.z <= 0.0 {
            return None;
        }
        let ideal_radius = libm::hypot(beam_in_c.x, beam_in_c.y) / beam_in_c.z;
        if ideal_radius >= self.intrinsics.invertible_radius() {
            return None;
        }
        let mut pixel = self.intrinsics.project(beam_in_c).ok()?;
        if self.mirrored_readout {
            pixel.u = f64::from(self.design.image_width_px) - 1.0 - pixel.u;
        }
        self.design.contains(pixel).then_some(pixel)
    }
}
