//! The calibration's imaging model (DESIGN §4) evaluated at the truth, for the tests.

use nalgebra::Vector3;
use tscal_core::camera::Pixel;
use tscal_core::table::r_from_base;
use tscal_dataset::{Position, SensorDataset, SensorTruth};

/// `project(c_from_r · r_from_base(read) · base_v)` with base_v's yaw φ + (Hz − Hz₀) and
/// elevation 90° − V from the station's readings, all parameters true.
pub fn modelled_spot(p: &Position, dataset: &SensorDataset, truth: &SensorTruth) -> Pixel {
    let hz0 = dataset.default_pose.station.angles().hz;
    let station = p.station.angles();
    let yaw = truth.beam_yaw_deg.to_radians() + (station.hz - hz0);
    let elevation = station.elevation();
    let beam_in_base = Vector3::new(
        libm::cos(yaw) * libm::cos(elevation),
        libm::sin(yaw) * libm::cos(elevation),
        libm::sin(elevation),
    );
    let beam_in_c = truth.c_from_r() * r_from_base(&p.read.to_radians()) * beam_in_base;
    truth
        .intrinsics()
        .project(&beam_in_c)
        .expect("in front of the camera")
}
