//! The three-axis rotary table's rotation (\[G\] Eq. 10), the gravity vector in its frame
//! (\[G\] Eq. 16), and the inverse: yaw, pitch, roll from a rotation.
//!
//! Frames (DESIGN §2): `base` is the table's fixed base, `r` its internal frame; at
//! α = β = γ = 0 they coincide, z is the horizontal-rotation (vertical) axis, y the
//! vertical-rotation axis, x the roll axis. The yaw, pitch and roll of an attitude are the
//! (α, β, γ) of the same factorisation.

use nalgebra::{Matrix3, Vector3};

/// Table angles, or the yaw/pitch/roll of an attitude, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TableAngles {
    /// Horizontal rotation α (yaw), about the vertical axis, rad.
    pub alpha: f64,
    /// Vertical rotation β (pitch), about the middle frame's axis, rad.
    pub beta: f64,
    /// Roll rotation γ, about the internal frame's axis, rad.
    pub gamma: f64,
}

/// \[G\] Eq. 10's rotation about z: `[[cos α, sin α, 0], [−sin α, cos α, 0], [0, 0, 1]]`.
pub fn rz(alpha: f64) -> Matrix3<f64> {
    let (s, c) = (libm::sin(alpha), libm::cos(alpha));
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

/// \[G\] Eq. 10's rotation about y: `[[cos β, 0, −sin β], [0, 1, 0], [sin β, 0, cos β]]`.
pub fn ry(beta: f64) -> Matrix3<f64> {
    let (s, c) = (libm::sin(beta), libm::cos(beta));
    Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

/// \[G\] Eq. 10's rotation about x: `[[1, 0, 0], [0, cos γ, sin γ], [0, −sin γ, cos γ]]`.
pub fn rx(gamma: f64) -> Matrix3<f64> {
    let (s, c) = (libm::sin(gamma), libm::cos(gamma));
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)
}

/// `r_from_base(α, β, γ) = Rx(γ) · Ry(β) · Rz(α)` (\[G\] Eq. 10).
pub fn r_from_base(angles: &TableAngles) -> Matrix3<f64> {
    rx(angles.gamma) * ry(angles.beta) * rz(angles.alpha)
}

/// The up vector in the table's internal frame at (β, γ) (\[G\] Eq. 16):
/// `r_from_base · [0, 0, 1] = [−sin β, sin γ cos β, cos γ cos β]` (α drops out).
pub fn up_in_r(beta: f64, gamma: f64) -> Vector3<f64> {
    let (sb, cb) = (libm::sin(beta), libm::cos(beta));
    Vector3::new(-sb, libm::sin(gamma) * cb, libm::cos(gamma) * cb)
}

/// Below this cos β the yaw and roll are no longer separable (gimbal lock): |β| within about
/// 2e-6° of 90°.
const GIMBAL_LOCK_COS: f64 = 1e-10;

impl TableAngles {
    /// The table angles of a rotation `r_from_base = Rx(γ) Ry(β) Rz(α)`: the inverse of
    /// [`r_from_base`], with α, γ in (−π, π] and β in [−π/2, π/2].
    ///
    /// Away from gimbal lock: α = atan2(M01, M00), β = −asin(M02) (computed as
    /// atan2(−M02, √(M00² + M01²)) for accuracy), γ = atan2(M12, M22).
    ///
    /// Gimbal lock (|β| = 90°, cos β < 1e-10): only α − γ (β = +90°) or α + γ (β = −90°) is
    /// determined. The roll is then reported as γ = 0 and the whole rotation about the vertical
    /// goes into α = atan2(−M10, M11), so that `r_from_base(from_r_from_base(M)) = M` still
    /// holds.
    pub fn from_r_from_base(m: &Matrix3<f64>) -> Self {
        let cos_beta = libm::hypot(m[(0, 0)], m[(0, 1)]);
        let beta = libm::atan2(-m[(0, 2)], cos_beta);
        if cos_beta < GIMBAL_LOCK_COS {
            return Self {
                alpha: libm::atan2(-m[(1, 0)], m[(1, 1)]),
                beta,
                gamma: 0.0,
            };
        }
        Self {
            alpha: libm::atan2(m[(0, 1)], m[(0, 0)]),
            beta,
            gamma: libm::atan2(m[(1, 2)], m[(2, 2)]),
        }
    }
}
