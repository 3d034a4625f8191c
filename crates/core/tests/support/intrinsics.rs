//! The proptest strategy for camera intrinsics shared by the camera's and the calibration
//! record's tests (both include this file with `#[path]`; it is not part of the library).

use proptest::prelude::*;
use tscal_core::camera::Intrinsics;

/// Intrinsics near the paper's sensor: ax = ay ≈ 2264 px, principal point near the centre of
/// the 1280 × 1024 image, |k1| ≤ 0.5, |k2| ≤ 0.2 (the range over which `Unprojector`'s fast
/// path is stated to hold).
pub fn intrinsics() -> impl Strategy<Value = Intrinsics> {
    (
        2200.0..2330.0f64,
        2200.0..2330.0f64,
        600.0..680.0f64,
        480.0..545.0f64,
        -0.5..0.5f64,
        -0.2..0.2f64,
    )
        .prop_map(|(ax, ay, u0, v0, k1, k2)| Intrinsics::from_array([ax, ay, u0, v0, k1, k2]))
}
