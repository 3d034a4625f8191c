//! The rotation vector of a rotation close to the identity, robust to rounding.
//!
//! `tscal_core::so3::log` goes through nalgebra's `Rotation3::scaled_axis`, whose angle is
//! `acos((tr − 1)/2)`: for a product of two rotations that agree to rounding the argument can
//! exceed 1 by an ulp and the result is NaN. The errors and misalignments this crate reports are
//! such products, so they use this form instead: the axis from the skew part and the angle by
//! `atan2(|skew|/2, (tr − 1)/2)`, accurate at small angles and exact to rounding at the
//! identity. Valid for angles below π − 1e-6 (the skew part vanishes at π); every use here is a
//! deviation of a few degrees at most.

use nalgebra::{Matrix3, Vector3};

/// The rotation vector ω with `exp(ω) = rotation` (see the module's doc for the validity).
pub fn rotation_vector(rotation: &Matrix3<f64>) -> Vector3<f64> {
    let skew = 0.5
        * Vector3::new(
            rotation[(2, 1)] - rotation[(1, 2)],
            rotation[(0, 2)] - rotation[(2, 0)],
            rotation[(1, 0)] - rotation[(0, 1)],
        );
    let sin_angle = skew.norm();
    let angle = libm::atan2(sin_angle, 0.5 * (rotation.trace() - 1.0));
    if sin_angle > 0.0 {
        skew * (angle / sin_angle)
    } else {
        Vector3::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use tscal_core::so3;

    proptest! {
        /// The inverse of `exp` for angles up to 3 rad, to rounding.
        #[test]
        fn inverts_exp(w in proptest::array::uniform3(-1.7f64..1.7)) {
            let w = Vector3::from(w);
            prop_assume!(w.norm() < 3.0);
            prop_assert!((rotation_vector(&so3::exp(&w)) - w).norm() < 1e-12);
        }

        /// Products of rotations equal to rounding give a tiny, finite vector.
        #[test]
        fn finite_at_the_identity(w in proptest::array::uniform3(-3.0f64..3.0)) {
            let r = so3::exp(&Vector3::from(w));
            let v = rotation_vector(&(r * r.transpose()));
            prop_assert!(v.iter().all(|c| c.is_finite()) && v.norm() < 1e-14);
        }
    }
}
