//! Rotation matrices in files: three rows of three numbers, `a_from_b[row][column]`.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// A rotation `a_from_b` written row by row: `[[m00, m01, m02], [m10, m11, m12], [m20, m21,
/// m22]]`, so that `v_in_a[i] = Σ_j rows[i][j] · v_in_b[j]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RotationRows(pub [[f64; 3]; 3]);

/// How far from orthonormal a file's rotation may be (max |RᵀR − I| entry). Loose enough for
/// values printed to 9 digits, tight enough to catch a mistyped entry.
pub const ORTHONORMALITY_TOLERANCE: f64 = 1e-6;

impl RotationRows {
    /// The rows of a matrix.
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        Self(core::array::from_fn(|i| {
            core::array::from_fn(|j| m[(i, j)])
        }))
    }

    /// The matrix.
    pub fn to_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.0[i][j])
    }

    /// Whether every entry is finite, the rows are orthonormal to
    /// [`ORTHONORMALITY_TOLERANCE`] and the determinant is positive (a proper rotation).
    pub fn is_rotation(&self) -> bool {
        let m = self.to_matrix();
        if !m.iter().all(|x| x.is_finite()) {
            return false;
        }
        let defect = m.transpose() * m - Matrix3::identity();
        defect.amax() <= ORTHONORMALITY_TOLERANCE && m.determinant() > 0.0
    }
}
