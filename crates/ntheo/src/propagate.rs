//! First-order error propagation ([W] §III C, Eqs. 5–9): the covariance of a sight line and of a
//! triangulated point from the rotary tables' angle σ, the intrinsics' covariance from the CMM
//! fits, and (for a calibrated system) the extrinsics' covariance from the bundle adjustment.
//!
//! [W] propagates variances only (element-wise squared Jacobians, Eqs. 5, 8, 9), which drops the
//! correlations; here the full `J Σ Jᵀ` is formed, and [W]'s `E_V`, `E_P` are the square roots of
//! the traces of its direction and point blocks.

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector3};

/// A 1σ error ellipsoid of a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// The semi-axes, mm, largest first.
    pub semi_axes_mm: [f64; 3],
    /// The unit axis directions, in the order of `semi_axes_mm`.
    pub axes: [Vector3<f64>; 3],
}

impl Ellipsoid {
    /// The 1σ ellipsoid of a 3×3 covariance in mm² (negative rounding in eigenvalues clamps to 0).
    pub fn from_covariance(covariance_mm2: &Matrix3<f64>) -> Self {
        let eigen = SymmetricEigen::new(*covariance_mm2);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        Self {
            semi_axes_mm: order.map(|k| eigen.eigenvalues[k].max(0.0).sqrt()),
            axes: order.map(|k| eigen.eigenvectors.column(k).into_owned()),
        }
    }
}

/// The sight line's direction error `E_V` and position error `E_P` of [W] Eqs. 8–9 from the 6×6
/// covariance of (point, direction): square roots of the traces of the two blocks.
pub fn sight_line_errors(covariance: &Matrix6<f64>) -> (f64, f64) {
    let e_p_mm = covariance.fixed_view::<3, 3>(0, 0).trace().max(0.0).sqrt();
    let e_v = covariance.fixed_view::<3, 3>(3, 3).trace().max(0.0).sqrt();
    (e_v, e_p_mm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ellipsoid_of_a_diagonal_covariance_is_its_square_roots() {
        let e = Ellipsoid::from_covariance(&Matrix3::from_diagonal(&Vector3::new(4.0, 9.0, 1.0)));
        for (got, want) in e.semi_axes_mm.iter().zip([3.0, 2.0, 1.0]) {
            assert!((got - want).abs() < 1e-12);
        }
        assert!((e.axes[0].y.abs() - 1.0).abs() < 1e-15);
    }
}
