//! Where a station stands relative to the first: the extrinsic parameters R, T of [W] Eq. 10.

use nalgebra::{Rotation3, Unit, Vector3};

use super::line::Line;

/// The rigid motion `first_from_station`: maps a point in a station's frame to the first
/// station's frame, `x_in_first = rotation * x_in_station + translation_mm` ([W] Eq. 10 with R,
/// T for the right station). The first station's own pose is the identity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `first_from_station`, a proper rotation.
    pub first_from_station: Rotation3<f64>,
    /// The station frame's origin in the first station's frame, mm.
    pub translation_mm: Vector3<f64>,
}

impl Pose {
    /// The identity: the first station's pose.
    pub fn identity() -> Self {
        Self {
            first_from_station: Rotation3::identity(),
            translation_mm: Vector3::zeros(),
        }
    }

    /// A point of the station frame in the first station's frame.
    pub fn point_to_first(&self, x_in_station_mm: &Vector3<f64>) -> Vector3<f64> {
        self.first_from_station * x_in_station_mm + self.translation_mm
    }

    /// A point of the first station's frame in this station's frame.
    pub fn point_from_first(&self, x_in_first_mm: &Vector3<f64>) -> Vector3<f64> {
        self.first_from_station.inverse() * (x_in_first_mm - self.translation_mm)
    }

    /// A station-frame line in the first station's frame.
    pub fn line_to_first(&self, line: &Line) -> Line {
        Line::new(
            self.point_to_first(&line.point_mm),
            Unit::new_unchecked(self.first_from_station * line.direction.into_inner()),
        )
    }

    /// The pose of a station given relative to this one: `first_from_other = first_from_this ·
    /// this_from_other` (this pose being `first_from_this`).
    pub fn compose(&self, this_from_other: &Pose) -> Self {
        Self {
            first_from_station: self.first_from_station * this_from_other.first_from_station,
            translation_mm: self.point_to_first(&this_from_other.translation_mm),
        }
    }

    /// The pose moved by a tangent step `[δω (rad), δT (mm)]`: `R ← Exp(δω) R`, `T ← T + δT`
    /// (a left, i.e. first-frame, rotation increment: geodesic on SO(3)).
    pub fn retracted(&self, delta: &[f64; 6]) -> Self {
        let omega = Vector3::new(delta[0], delta[1], delta[2]);
        Self {
            first_from_station: Rotation3::new(omega) * self.first_from_station,
            translation_mm: self.translation_mm + Vector3::new(delta[3], delta[4], delta[5]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn to_first_and_back_is_the_identity(
            w in (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64),
            t in (-5e3..5e3f64, -5e3..5e3f64, -5e3..5e3f64),
            x in (-5e3..5e3f64, -5e3..5e3f64, -5e3..5e3f64),
        ) {
            let pose = Pose {
                first_from_station: Rotation3::new(Vector3::new(w.0, w.1, w.2)),
                translation_mm: Vector3::new(t.0, t.1, t.2),
            };
            let x = Vector3::new(x.0, x.1, x.2);
            prop_assert!((pose.point_from_first(&pose.point_to_first(&x)) - x).norm() < 1e-9);
        }
    }
}
