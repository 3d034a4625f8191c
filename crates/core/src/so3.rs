//! Rotations: the exponential and logarithm maps and the nearest rotation to a matrix.
//!
//! Convention: `exp(ω)` is the active rotation by |ω| about ω/|ω| (right-hand rule in the
//! frame's own coordinates), `exp(ω) = I + sin θ/θ [ω]× + (1 − cos θ)/θ² [ω]×²`. Frames in
//! tscal are all left-handed (DESIGN §2), so "right-hand rule" is a statement about the
//! matrix algebra, not the physical sense of rotation.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// The rotation matrix of a rotation vector (Rodrigues' formula).
pub fn exp(rotation_vector: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(*rotation_vector).into_inner()
}

/// The rotation vector of a rotation matrix, angle in [0, π]: the inverse of [`exp`].
///
/// The matrix must be a rotation; project it with [`project_to_so3`] first if unsure.
pub fn log(rotation: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(*rotation).scaled_axis()
}

/// The angle of the rotation taking `a` to `b` (the geodesic distance on SO(3)), rad.
pub fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    // cos θ = (tr(aᵀ b) − 1) / 2, and sin θ from the skew part, for accuracy at small angles.
    let m = a.transpose() * b;
    let skew = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    libm::atan2(0.5 * skew.norm(), 0.5 * (m.trace() - 1.0))
}

/// The rotation nearest to `m` in the Frobenius norm (orthogonal Procrustes with the
/// determinant guard): `U diag(1, 1, det U det V) Vᵀ` of the SVD `m = U S Vᵀ`.
///
/// Returns `None` if the SVD does not converge or `m` has a non-finite entry.
pub fn project_to_so3(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if !m.iter().all(|c| c.is_finite()) {
        return None;
    }
    let svd = m.try_svd(true, true, f64::EPSILON, SVD_MAX_ITERATIONS)?;
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = u.determinant() * v_t.determinant();
    let smallest = smallest_index(&svd.singular_values);
    let mut diag = Vector3::new(1.0, 1.0, 1.0);
    diag[smallest] = libm::copysign(1.0, d);
    Some(u * Matrix3::from_diagonal(&diag) * v_t)
}

/// Sweeps allowed to nalgebra's 3 × 3 SVD; it needs a handful, and a bound means a
/// pathological input returns an error instead of hanging the sensor.
pub(crate) const SVD_MAX_ITERATIONS: usize = 200;

/// The index of the smallest entry of a 3-vector (nalgebra does not promise an order).
pub(crate) fn smallest_index(s: &Vector3<f64>) -> usize {
    let mut best = 0;
    for i in 1..3 {
        if s[i] < s[best] {
            best = i;
        }
    }
    best
}
