//! A straight line in space: a point (mm) and a unit direction. Every axis of an N-theodolite is
//! one ([W] §III A, Fig. 4), and so is every sight line it produces.

use nalgebra::{Rotation3, Unit, Vector3};

/// How far from unit length a direction read from a file may be before it is refused. [W] prints
/// its directions to four decimals (Table III's `(-0.9764, 0.0000, 0.2161)` has norm 1.00006), so
/// anything within this is a rounded unit vector and is renormalised; anything further is a
/// mistake in the file.
pub const UNIT_NORM_TOLERANCE: f64 = 1e-3;

/// A direction given for a line is not usable.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LineError {
    /// The direction (or point) has a NaN or infinite component: the producer wrote garbage.
    #[error("line has a non-finite component")]
    NotFinite,
    /// The direction is (nearly) the zero vector, so it names no direction at all.
    #[error("direction is the zero vector (norm {norm:e})")]
    ZeroDirection {
        /// The norm found.
        norm: f64,
    },
    /// The direction is not a unit vector within [`UNIT_NORM_TOLERANCE`]: the file holds
    /// something other than a normalised direction (a point, or a vector in other units).
    #[error("direction has norm {norm} (must be 1 within {UNIT_NORM_TOLERANCE})")]
    NotUnit {
        /// The norm found.
        norm: f64,
    },
}

/// A line through `point_mm` along `direction`. For a sight line the direction is the laser's
/// propagation direction (from the station toward the target); for a rotation axis it is the
/// axis about which a positive angle turns right-handedly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// A point on the line, mm.
    pub point_mm: Vector3<f64>,
    /// The unit direction (dimensionless): the laser's propagation sense, or the axis's
    /// right-handed rotation sense.
    pub direction: Unit<Vector3<f64>>,
}

impl Line {
    /// A line from a point and a direction read from outside (a file, a user): the direction must
    /// be a unit vector within [`UNIT_NORM_TOLERANCE`] and is then renormalised.
    pub fn from_rounded(
        point_mm: Vector3<f64>,
        direction: Vector3<f64>,
    ) -> Result<Self, LineError> {
        if !point_mm
            .iter()
            .chain(direction.iter())
            .all(|v| v.is_finite())
        {
            return Err(LineError::NotFinite);
        }
        let norm = direction.norm();
        if norm < 1e-9 {
            return Err(LineError::ZeroDirection { norm });
        }
        if (norm - 1.0).abs() > UNIT_NORM_TOLERANCE {
            return Err(LineError::NotUnit { norm });
        }
        Ok(Self {
            point_mm,
            direction: Unit::new_unchecked(direction / norm),
        })
    }

    /// A line from a point and an already normalised direction.
    pub fn new(point_mm: Vector3<f64>, direction: Unit<Vector3<f64>>) -> Self {
        Self {
            point_mm,
            direction,
        }
    }

    /// The vector from the nearest point of the line to `x_mm`, perpendicular to the line (mm).
    pub fn offset_of(&self, x_mm: &Vector3<f64>) -> Vector3<f64> {
        let rel = x_mm - self.point_mm;
        rel - self.direction.into_inner() * self.direction.dot(&rel)
    }

    /// Perpendicular distance of `x_mm` from the line, mm.
    pub fn distance_to(&self, x_mm: &Vector3<f64>) -> f64 {
        self.offset_of(x_mm).norm()
    }

    /// Signed position of the foot of `x_mm` along the line, mm from `point_mm` (positive ahead
    /// of the point along the direction).
    pub fn station_of(&self, x_mm: &Vector3<f64>) -> f64 {
        self.direction.dot(&(x_mm - self.point_mm))
    }

    /// This line rotated by `angle_rad` (right-handed) about the line `axis`: points are moved
    /// about the axis point, directions are only rotated. This is the elementary motion of [W]
    /// Eqs. 1–4.
    pub fn rotated_about(&self, axis: &Line, angle_rad: f64) -> Self {
        let rot = Rotation3::from_axis_angle(&axis.direction, angle_rad);
        Self {
            point_mm: axis.point_mm + rot * (self.point_mm - axis.point_mm),
            direction: Unit::new_unchecked(rot * self.direction.into_inner()),
        }
    }

    /// The same line with its point moved to the foot of the perpendicular from `x_mm`.
    pub fn with_point_nearest(&self, x_mm: &Vector3<f64>) -> Self {
        Self {
            point_mm: self.point_mm + self.direction.into_inner() * self.station_of(x_mm),
            direction: self.direction,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounded_directions_are_renormalised_and_bad_ones_refused() {
        let p = Vector3::zeros();
        let line = Line::from_rounded(p, Vector3::new(-0.9764, 0.0, 0.2161)).unwrap();
        assert!((line.direction.norm() - 1.0).abs() < 1e-15);
        assert_eq!(
            Line::from_rounded(p, Vector3::zeros()),
            Err(LineError::ZeroDirection { norm: 0.0 })
        );
        assert!(matches!(
            Line::from_rounded(p, Vector3::new(0.0, 2.0, 0.0)),
            Err(LineError::NotUnit { .. })
        ));
        assert_eq!(
            Line::from_rounded(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::x()),
            Err(LineError::NotFinite)
        );
    }

    #[test]
    fn offset_is_perpendicular_and_station_is_along() {
        let line = Line::new(Vector3::new(1.0, 2.0, 3.0), Vector3::z_axis());
        let x = Vector3::new(4.0, 6.0, 10.0);
        assert_eq!(line.offset_of(&x), Vector3::new(3.0, 4.0, 0.0));
        assert!((line.distance_to(&x) - 5.0).abs() < 1e-12);
        assert!((line.station_of(&x) - 7.0).abs() < 1e-12);
        assert!(line.with_point_nearest(&x).point_mm.relative_eq(
            &Vector3::new(1.0, 2.0, 10.0),
            1e-12,
            1e-12
        ));
    }

    #[test]
    fn rotation_about_an_offset_axis_moves_the_point_about_the_axis() {
        let axis = Line::new(Vector3::new(1.0, 0.0, 0.0), Vector3::z_axis());
        let line = Line::new(Vector3::new(2.0, 0.0, 0.0), Vector3::x_axis());
        let turned = line.rotated_about(&axis, std::f64::consts::FRAC_PI_2);
        assert!(
            turned
                .point_mm
                .relative_eq(&Vector3::new(1.0, 1.0, 0.0), 1e-12, 1e-12)
        );
        assert!(
            turned
                .direction
                .relative_eq(&Vector3::y_axis(), 1e-12, 1e-12)
        );
    }
}
