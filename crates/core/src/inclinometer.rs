//! The biaxial inclinometer (\[G\] Eq. 4): tilt readings to the up vector in its frame.

use nalgebra::Vector3;

/// A biaxial inclinometer reading: the inclinations of its x and y axes to the horizontal
/// plane, in radians (\[G\] η and μ).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Tilt {
    /// Inclination of the x axis, rad.
    pub eta: f64,
    /// Inclination of the y axis, rad.
    pub mu: f64,
}

/// The inclinometer's model: its measurement range.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Inclinometer {
    /// The largest |η| or |μ| the instrument reports, rad.
    pub range_rad: f64,
}

/// Which inclinometer axis a reading belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TiltAxis {
    /// The x axis (η).
    X,
    /// The y axis (μ).
    Y,
}

impl Inclinometer {
    /// The inclinometer of \[G\] §4: ±15° on both axes.
    pub const PAPER: Self = Self {
        range_rad: 15.0 * core::f64::consts::PI / 180.0,
    };

    /// The unit up vector in the inclinometer frame (\[G\] Eq. 4):
    /// `[sin η, sin μ, √(1 − sin²η − sin²μ)]`.
    ///
    /// Fails when a reading is outside the instrument's range or the two tilts cannot both hold
    /// (the root's argument is negative).
    pub fn up_in_i(&self, tilt: Tilt) -> Result<Vector3<f64>, InclinometerError> {
        for (axis, value_rad) in [(TiltAxis::X, tilt.eta), (TiltAxis::Y, tilt.mu)] {
            if !value_rad.is_finite() {
                return Err(InclinometerError::NotFinite { axis });
            }
            if libm::fabs(value_rad) > self.range_rad {
                return Err(InclinometerError::OutOfRange {
                    axis,
                    value_rad,
                    range_rad: self.range_rad,
                });
            }
        }
        let (sx, sy) = (libm::sin(tilt.eta), libm::sin(tilt.mu));
        let z2 = 1.0 - sx * sx - sy * sy;
        if z2 < 0.0 {
            return Err(InclinometerError::Inconsistent);
        }
        Ok(Vector3::new(sx, sy, libm::sqrt(z2)))
    }
}

/// The tilt an ideal inclinometer reports for an up vector in its frame: the exact inverse of
/// [`Inclinometer::up_in_i`] (no range check). The vector need not be unit length.
pub fn tilt_from_up(up_in_i: &Vector3<f64>) -> Result<Tilt, InclinometerError> {
    if !up_in_i.iter().all(|c| c.is_finite()) {
        return Err(InclinometerError::NotFinite { axis: TiltAxis::X });
    }
    let up = up_in_i
        .try_normalize(f64::MIN_POSITIVE)
        .ok_or(InclinometerError::Inconsistent)?;
    if up.z <= 0.0 {
        return Err(InclinometerError::UpsideDown);
    }
    Ok(Tilt {
        eta: libm::asin(up.x),
        mu: libm::asin(up.y),
    })
}

/// Why an inclinometer reading gives no up vector.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InclinometerError {
    /// A reading beyond the instrument's range: the sensor is tilted further than it measures.
    #[error("inclinometer {axis:?} reading {value_rad} rad is outside the range ±{range_rad} rad")]
    OutOfRange {
        /// The axis out of range.
        axis: TiltAxis,
        /// The reading, rad.
        value_rad: f64,
        /// The instrument's range, rad.
        range_rad: f64,
    },
    /// A reading is NaN or infinite (a failed conversion upstream).
    #[error("inclinometer {axis:?} reading is not finite")]
    NotFinite {
        /// The axis concerned.
        axis: TiltAxis,
    },
    /// sin²η + sin²μ > 1: no physical attitude gives these two readings (or the vector is zero).
    #[error("inclinometer readings are inconsistent (sin²η + sin²μ > 1)")]
    Inconsistent,
    /// The up vector points below the inclinometer's xy plane: it is upside down.
    #[error("the inclinometer is upside down")]
    UpsideDown,
}
