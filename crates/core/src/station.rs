//! Total-station angles and the beam vector (DESIGN §2).
//!
//! The station frame `t` is the surveyor's left-handed frame: x toward Hz = 0, y toward
//! Hz = 90° (Hz grows clockwise seen from above), z up. The beam vector is the unit
//! propagation direction of the laser, from the station to the prism.

use nalgebra::Vector3;

/// A total station's angle reading, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StationAngles {
    /// Horizontal direction Hz, clockwise from the station's zero, rad.
    pub hz: f64,
    /// Zenith angle V (0 = straight up; elevation = π/2 − V), rad.
    pub v: f64,
}

impl StationAngles {
    /// The elevation above the horizon, π/2 − V.
    pub fn elevation(&self) -> f64 {
        core::f64::consts::FRAC_PI_2 - self.v
    }
}

/// The unit beam vector in the station frame: `[sin V cos Hz, sin V sin Hz, cos V]`.
pub fn beam_in_t(angles: StationAngles) -> Vector3<f64> {
    let (sv, cv) = (libm::sin(angles.v), libm::cos(angles.v));
    Vector3::new(sv * libm::cos(angles.hz), sv * libm::sin(angles.hz), cv)
}

/// The angles a station reads for a beam direction (need not be unit length): the inverse of
/// [`beam_in_t`], with Hz in [0, 2π) and V in [0, π]. At the zenith and nadir Hz is
/// undefined and returned as 0.
pub fn angles_from_beam(beam_in_t: &Vector3<f64>) -> Result<StationAngles, StationError> {
    if !beam_in_t.iter().all(|c| c.is_finite()) {
        return Err(StationError::NotFinite);
    }
    let horizontal = libm::hypot(beam_in_t.x, beam_in_t.y);
    if horizontal == 0.0 && beam_in_t.z == 0.0 {
        return Err(StationError::ZeroBeam);
    }
    let mut hz = libm::atan2(beam_in_t.y, beam_in_t.x);
    if hz < 0.0 {
        hz += core::f64::consts::TAU;
    }
    // atan2 of a tiny negative y returns -0.0 + TAU, which rounds to TAU: keep [0, 2π).
    if hz >= core::f64::consts::TAU {
        hz = 0.0;
    }
    Ok(StationAngles {
        hz,
        v: libm::atan2(horizontal, beam_in_t.z),
    })
}

/// Why a beam vector has no station angles.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StationError {
    /// The beam vector is zero: no direction.
    #[error("beam vector is zero")]
    ZeroBeam,
    /// A component is NaN or infinite.
    #[error("beam vector has a non-finite component")]
    NotFinite,
}
