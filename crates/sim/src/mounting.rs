//! The true camera mounting: the nominal `c_from_r` of DESIGN §2 turned by a small
//! misalignment, chosen so that the default pose's spot lands near the image centre (as a
//! real bench is set up: the sensor is turned on the table until the spot is central).

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::so3;

use crate::error::SimError;
use crate::noise::Noise;

/// `c_from_r = tilt · roll · nominal`: `roll` turns the camera about its optical axis by an
/// angle uniform in ±`roll_max` (rad); `tilt` is the smallest rotation that takes the default
/// beam onto the pixel `target`.
///
/// The tilt's rotation vector is the normalised cross product of the two beams times the angle
/// between them: pure matrix algebra (`exp(ω) · from = to` holds whatever the frame's
/// handedness), not a physical axis.
pub fn true_c_from_r(
    nominal: &Matrix3<f64>,
    beam_at_default_in_r: &Vector3<f64>,
    intrinsics: &Intrinsics,
    target: Pixel,
    roll_max: f64,
    noise: &mut Noise,
) -> Result<Matrix3<f64>, SimError> {
    let roll = so3::exp(&Vector3::new(0.0, 0.0, noise.symmetric(roll_max)));
    let from = roll * nominal * beam_at_default_in_r;
    let to = intrinsics
        .unproject(target)
        .map_err(|_| SimError::Geometry("the default spot's target pixel cannot be unprojected"))?;
    let axis = from.cross(&to);
    let angle = libm::atan2(axis.norm(), from.dot(&to));
    let tilt = match axis.try_normalize(1e-15) {
        Some(axis) => so3::exp(&(axis * angle)),
        None if from.dot(&to) > 0.0 => Matrix3::identity(),
        None => {
            return Err(SimError::Geometry(
                "the nominal mounting points the camera away from the station",
            ));
        }
    };
    Ok(tilt * roll * nominal)
}
