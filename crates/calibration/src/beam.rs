//! The station's laser beam in the table's base frame, with the beam correction ([G] Eq. 11,
//! DESIGN §4).
//!
//! The prism sits off the table's rotation centre, so the beam from the station moves as the
//! table turns. The station stays locked on the prism and its readings say where the beam went:
//! the beam's azimuth in `base` is `φ + (Hz − Hz₀)` and its elevation is `ψ + δψ = 90° − V`
//! (ψ = 0: both instruments are levelled). With both levelled, `t` and `base` differ only by a
//! rotation about the vertical, so this form is exact, not a small-angle approximation.

use nalgebra::Vector3;
use tscal_core::station::StationAngles;
use tscal_core::table::rz;

/// The part of the beam direction the station measures at one table position: the horizontal
/// deviation `δφ = Hz − Hz₀` from the default pose and the elevation `ψ + δψ`, both rad.
///
/// [`BeamCorrection::Off`] drops both (δφ = 0, ψ + δψ = 0): the beam is taken as fixed, as if
/// the prism sat on the rotation centre. It exists only to show that the fit then fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamDeviation {
    /// Horizontal deviation `Hz − Hz₀`, rad (same sense as Hz: clockwise seen from above).
    pub delta_hz: f64,
    /// Elevation of the beam above the horizon, `90° − V`, rad.
    pub elevation: f64,
}

/// Whether the beam is corrected with the station's readings ([G] §3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum BeamCorrection {
    /// Use the station's Hz and V at every position (the paper's method; the only right one).
    #[default]
    FromStation,
    /// Ignore the station's readings. Wrong whenever the prism is off the rotation centre;
    /// only for the test that shows the residuals then rise far above the spot noise.
    Off,
}

impl BeamDeviation {
    /// The deviation read by the station at `station`, relative to the default-pose reading
    /// `hz0_rad`. The difference of the two Hz is wrapped to (−π, π].
    pub fn from_station(station: StationAngles, hz0_rad: f64, correction: BeamCorrection) -> Self {
        match correction {
            BeamCorrection::FromStation => Self {
                delta_hz: wrap_angle(station.hz - hz0_rad),
                elevation: station.elevation(),
            },
            BeamCorrection::Off => Self {
                delta_hz: 0.0,
                elevation: 0.0,
            },
        }
    }

    /// The unit beam in `base` for the beam yaw φ ([G] Eq. 11):
    /// `[cos(φ+δφ) cos(ψ+δψ), sin(φ+δφ) cos(ψ+δψ), sin(ψ+δψ)]`.
    pub fn beam_in_base(&self, phi: f64) -> Vector3<f64> {
        let azimuth = phi + self.delta_hz;
        let (se, ce) = (libm::sin(self.elevation), libm::cos(self.elevation));
        Vector3::new(libm::cos(azimuth) * ce, libm::sin(azimuth) * ce, se)
    }

    /// ∂(beam_in_base)/∂φ: `[−sin(φ+δφ) cos(ψ+δψ), cos(φ+δφ) cos(ψ+δψ), 0]`.
    pub fn d_beam_in_base_d_phi(&self, phi: f64) -> Vector3<f64> {
        let azimuth = phi + self.delta_hz;
        let ce = libm::cos(self.elevation);
        Vector3::new(-libm::sin(azimuth) * ce, libm::cos(azimuth) * ce, 0.0)
    }
}

/// φ only turns the beam about the vertical: `beam_in_base(φ) = Rz(φ)ᵀ · beam_in_base(0)`
/// with Eq. 10's Rz. The closed-form start uses this to make φ a 1-D search over 3 × 3 sums.
pub fn phi_rotation(phi: f64) -> nalgebra::Matrix3<f64> {
    rz(phi).transpose()
}

/// An angle wrapped to (−π, π].
pub fn wrap_angle(angle: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    let wrapped = angle - tau * libm::round(angle / tau);
    if wrapped <= -core::f64::consts::PI {
        wrapped + tau
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// With both instruments levelled, the beam in `base` is the station's beam turned by
        /// θ₀ = φ − Hz₀ about the vertical: `t_v = Rz(θ₀) · base_v` (DESIGN §5).
        #[test]
        fn beam_in_base_is_station_beam_turned_by_theta0(
            phi in -3.0f64..3.0, hz0 in 0.0f64..core::f64::consts::TAU, hz in 0.0f64..core::f64::consts::TAU, v in 1.2f64..1.9,
        ) {
            let station = StationAngles { hz, v };
            let deviation = BeamDeviation::from_station(station, hz0, BeamCorrection::FromStation);
            let beam_in_t = rz(phi - hz0) * deviation.beam_in_base(phi);
            prop_assert!((beam_in_t - tscal_core::station::beam_in_t(station)).norm() < 1e-12);
        }

        /// The analytic ∂/∂φ matches a central difference, and φ acts as `Rz(φ)ᵀ`.
        #[test]
        fn phi_derivative_and_rotation(phi in -3.0f64..3.0, d in -0.1f64..0.1, e in -0.3f64..0.3) {
            let deviation = BeamDeviation { delta_hz: d, elevation: e };
            let h = 1e-6;
            let numeric = (deviation.beam_in_base(phi + h) - deviation.beam_in_base(phi - h)) / (2.0 * h);
            prop_assert!((numeric - deviation.d_beam_in_base_d_phi(phi)).norm() < 1e-9);
            let turned = phi_rotation(phi) * deviation.beam_in_base(0.0);
            prop_assert!((turned - deviation.beam_in_base(phi)).norm() < 1e-14);
        }

        #[test]
        fn wrap_angle_is_in_range_and_congruent(a in -100.0f64..100.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -core::f64::consts::PI && w <= core::f64::consts::PI);
            prop_assert!(libm::sin(w - a).abs() < 1e-9 && libm::cos(w - a) > 0.0);
        }
    }

    #[test]
    fn correction_off_is_a_fixed_horizontal_beam() {
        let station = StationAngles { hz: 1.0, v: 1.5 };
        let deviation = BeamDeviation::from_station(station, 0.3, BeamCorrection::Off);
        assert_eq!(
            deviation,
            BeamDeviation {
                delta_hz: 0.0,
                elevation: 0.0
            }
        );
    }
}
