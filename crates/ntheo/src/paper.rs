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

/// The angle noise consistent with [W] Table II, 0.7″ in rad: at the stated 0.005° the aims
/// alone would give several times Table II's errors, while the 5–95 % band of single simulated
/// calibrations at 0.7″ holds its RMS 0.094 mm (docs/ntheo.md, "Table II at its real noise";
/// 0.6–0.9″ are all consistent, 0.7″ is the middle).
pub const TABLE2_ANGLE_SIGMA_RAD: f64 = 0.7 / 3600.0 * std::f64::consts::PI / 180.0;

/// The measuring volume of [W] §V A, 6700 × 4100 × 4000 mm: a box centred on the bounding box of
/// Table II's true points (whose extents in x and y are those two sides), in the first station's
/// frame, as (lowest corner, highest corner), mm.
pub fn measuring_volume_mm() -> (Vector3<f64>, Vector3<f64>) {
    let mut low = Vector3::repeat(f64::INFINITY);
    let mut high = Vector3::repeat(f64::NEG_INFINITY);
    for p in &TABLE2_TRUTH_MM {
        let p = Vector3::from(*p);
        low = low.inf(&p);
        high = high.sup(&p);
    }
    let centre = (low + high) / 2.0;
    let half = Vector3::new(6700.0, 4100.0, 4000.0) / 2.0;
    (centre - half, centre + half)
}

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

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use super::*;
    use crate::files::{parse_aims, parse_station, parse_system};

    fn fixture(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/ntheo")
            .join(name)
    }

    fn read(name: &str) -> String {
        std::fs::read_to_string(fixture(name)).unwrap()
    }

    /// Table IV's seven lengths reproduce to 0.01 mm in the authors' frame (TCS =
    /// Rx(+90°)·(WCS − V), θ about CMM z through V) with the printed R, T and the one misprint
    /// corrected. The lines miss by 50–70 mm, which the paper's R, T imply: no miss is asserted.
    #[test]
    fn table_4_lengths_reproduce_in_the_authors_frame() {
        let aims = parse_aims(&read("table4-angles.json"), &fixture("table4-angles.json")).unwrap();
        let system = parse_system(
            &read("system-authors.json"),
            &fixture("system-authors.json"),
        )
        .unwrap();
        assert_eq!(aims.corrections.len(), 1);
        let pairs: Vec<[usize; 2]> = aims.bars.iter().map(|b| b.ends).collect();
        let m = system
            .system
            .measure(&aims.to_targets(&system.readings), &pairs)
            .unwrap();
        assert_eq!(m.lengths.len(), 7);
        for (l, bar) in m.lengths.iter().zip(&aims.bars) {
            let paper = bar.reference_mm.unwrap();
            assert!(
                (l.length_mm - paper).abs() <= 0.01,
                "{:.4} mm vs the paper's {paper}",
                l.length_mm
            );
        }
    }

    /// The authors'-frame system is Table III turned into each station's TCS, with the vertical
    /// axis replaced by the TCS's −y (CMM z) through V, and the printed R, T.
    #[test]
    fn the_authors_frame_system_is_table_3_in_the_tcs() {
        let system = parse_system(
            &read("system-authors.json"),
            &fixture("system-authors.json"),
        )
        .unwrap();
        let q = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
        for (s, name) in system
            .system
            .stations
            .iter()
            .zip(["table3-left.json", "table3-right.json"])
        {
            let cmm = parse_station(&read(name), &fixture(name)).unwrap().station;
            let v = cmm.vertical.point_mm;
            assert!(s.station.vertical.point_mm.norm() < 1e-12);
            assert!((s.station.vertical.direction.into_inner() + Vector3::y()).norm() < 1e-12);
            for (tcs, wcs) in [
                (s.station.horizontal, cmm.horizontal),
                (s.station.sight, cmm.sight),
            ] {
                assert!((tcs.point_mm - q * (wcs.point_mm - v)).norm() < 1e-9);
                assert!(
                    (tcs.direction.into_inner() - q * wcs.direction.into_inner()).norm() < 1e-9
                );
            }
        }
        let printed: serde_json::Value =
            serde_json::from_str(&read("paper-extrinsics-tcs.json")).unwrap();
        let t = system.system.stations[1].pose.translation_mm;
        for i in 0..3 {
            assert!((t[i] - printed["T_mm"][i].as_f64().unwrap()).abs() < 1e-12);
        }
    }
}
