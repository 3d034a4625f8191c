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
/// The angle comes from `atan2(|w|/2, (tr − 1)/2)` with `w` the skew part, so it is accurate at
/// every angle and never NaN for a matrix that is a rotation to rounding (an `acos` of
/// `(tr − 1)/2` is NaN when rounding pushes it past 1, e.g. for the product of two rotations
/// that agree). Near π the axis is taken from the symmetric part. The matrix must be a
/// rotation; project it with [`project_to_so3`] first if unsure.
pub fn log(rotation: &Matrix3<f64>) -> Vector3<f64> {
    let m = rotation;
    let w = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    let sin_2 = w.norm(); // 2 sin θ
    let cos = 0.5 * (m.trace() - 1.0);
    let angle = libm::atan2(0.5 * sin_2, cos);
    if angle < 1e-4 {
        // θ / (2 sin θ) = ½ (1 + θ²/6 + …): exact to rounding below 1e-4 rad.
        return w * (0.5 * (1.0 + angle * angle / 6.0));
    }
    if angle < core::f64::consts::PI - 1e-4 {
        return w * (angle / sin_2);
    }
    // Near π: (M + Mᵀ)/2 − cos θ I = (1 − cos θ) a aᵀ; take its largest column for the axis
    // and the sign from w = 2 sin θ a.
    let sym = 0.5 * (m + m.transpose()) - Matrix3::identity() * cos;
    let k = (0..3).fold(0, |best, i| {
        if sym[(i, i)] > sym[(best, best)] {
            i
        } else {
            best
        }
    });
    let column = sym.column(k).into_owned();
    let Some(mut axis) = column.try_normalize(f64::MIN_POSITIVE) else {
        return Vector3::zeros();
    };
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis * angle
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
