//! The published figures of [W] that the library's defaults and tests use: the rotary-table
//! accuracy, the simulated stations of Table I, the simulated `left_from_right` of §V A and the
//! true validation points of Table II. `tscal-sim` builds its scene from them.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use tscal_core::so3::project_to_so3;

use crate::line::Line;
use crate::pose::Pose;
use crate::station::Station;

/// [W]'s rotary-table accuracy, 0.005°, in rad.
pub const PAPER_ANGLE_SIGMA_RAD: f64 = 0.005 * std::f64::consts::PI / 180.0;

/// A line from Table I's printed numbers (the directions are unit to the printed four decimals
/// and non-zero, so normalising them is safe).
fn line(p: [f64; 3], d: [f64; 3]) -> Line {
    Line::new(Vector3::from(p), Unit::new_normalize(Vector3::from(d)))
}

/// [W] Table I, left N-theodolite.
pub fn table1_left() -> Station {
    Station {
        vertical: line([0.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
        horizontal: line([-226.3740, -872.3880, 0.0], [-0.9848, -0.1736, 0.0]),
        sight: line([-224.4910, -883.0710, 16.8030], [0.0, 0.0, -1.0]),
    }
}

/// [W] Table I, right N-theodolite.
pub fn table1_right() -> Station {
    Station {
        vertical: line([0.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
        horizontal: line([231.2980, -873.2570, 0.0], [-0.9848, -0.1736, 0.0]),
        sight: line([-229.4150, -883.9390, 16.8030], [0.0, 0.0, -1.0]),
    }
}

/// The simulated `left_from_right` that [W] §V A prints, orthonormalised.
pub fn paper_right_pose() -> Pose {
    #[rustfmt::skip]
    let r = Matrix3::new(
        0.9730, 0.2241, -0.0554,
        -0.2267, 0.9729, -0.0452,
        0.0438, 0.0566, 0.9974,
    );
    // The printed four decimals leave the matrix non-orthogonal by ~1e-4; its nearest rotation
    // exists since every entry is finite.
    let r = project_to_so3(&r).unwrap_or_else(Matrix3::identity);
    Pose {
        first_from_station: Rotation3::from_matrix_unchecked(r),
        translation_mm: Vector3::new(5093.0175, -377.6231, 284.7634),
    }
}

/// [W] Table II's true coordinates: 18 validation points, consecutive pairs being 900 mm bars.
pub const TABLE2_TRUTH_MM: [[f64; 3]; 18] = [
    [1866.181, 227.547, 2681.283],
    [2642.346, 27.911, 2271.755],
    [1154.868, 327.472, 2526.247],
    [2044.215, 381.778, 2399.310],
    [-2636.998, -840.931, 2615.029],
    [-1736.998, -840.931, 2615.029],
    [185.032, -680.128, 2314.229],
    [1085.032, -680.128, 2314.229],
    [365.104, -1636.532, 3185.671],
    [1168.409, -2029.927, 3285.379],
    [2197.774, 1640.075, 4036.364],
    [3005.761, 1849.804, 3699.955],
    [126.945, 989.221, 2178.261],
    [982.949, 1224.594, 2326.099],
    [2928.406, -2254.083, 2822.512],
    [3809.935, -2105.256, 2926.229],
    [3378.804, -79.464, 2905.110],
    [4263.811, -194.11, 3021.812],
];
