//! Attitude from weighted vector observations: Wahba's problem (\[G\] Eqs. 7–9).
//!
//! Find the rotation `ref_from_body` minimising the loss
//! `L(A) = ½ Σ aᵢ |bᵢ − A rᵢ|²` (\[G\] Eq. 7 with the squared norms it means), where `bᵢ` is an
//! observation in the reference frame (the station frame `t`) and `rᵢ` the same direction in
//! the body frame (the camera frame `c`). Inputs are normalised first: a vector's length would
//! otherwise act as a hidden weight.
//!
//! Two solvers, which agree to rounding:
//! - [`solve_svd`]: Markley 1988, the SVD of `B = Σ aᵢ bᵢ rᵢᵀ` (\[G\] Eqs. 8–9), any n ≥ 2;
//! - [`solve_two`]: Markley 2002's closed-form optimal quaternion for exactly two observations,
//!   about 10× faster, no iteration: the sensor's primary path.
//!
//! Quaternion convention: Markley's attitude quaternion `q = [q_v; q4]` with
//! `A(q) = (q4² − |q_v|²) I + 2 q_v q_vᵀ − 2 q4 [q_v×]` and `b = A(q) r`. It is the conjugate of
//! nalgebra's active `UnitQuaternion` for the same matrix. Only the matrix is returned.

use nalgebra::{Matrix3, Vector3, Vector4};

use crate::so3::{SVD_MAX_ITERATIONS, smallest_index};

/// One vector observation: the same physical direction seen in the reference and body frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VectorObservation {
    /// The direction in the reference frame (e.g. `beam_in_station`).
    pub in_ref: Vector3<f64>,
    /// The direction in the body frame (e.g. `beam_in_cam`).
    pub in_body: Vector3<f64>,
    /// The weight aᵢ > 0, proportional to 1/σᵢ² of the observation's angular noise.
    pub weight: f64,
}

/// The optimal attitude and its loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WahbaSolution {
    /// The rotation minimising the loss: `in_ref ≈ ref_from_body · in_body`.
    pub ref_from_body: Matrix3<f64>,
    /// `½ Σ aᵢ |bᵢ − A rᵢ|²` at the solution (unit vectors).
    pub loss: f64,
}

/// Why no attitude could be determined.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WahbaError {
    /// Fewer than two observations: one direction leaves the rotation about it free.
    #[error("need at least two vector observations, got {count}")]
    TooFewObservations {
        /// How many were given.
        count: usize,
    },
    /// An observation vector is zero or not finite (or so short or long, below ~1e-154 or above
    /// ~1e154, that its squared length leaves the normal range of `f64`).
    #[error("observation {index} has a zero or non-finite vector")]
    DegenerateVector {
        /// Index of the offending observation.
        index: usize,
    },
    /// A weight is not a positive finite number.
    #[error("observation {index} has a weight that is not positive and finite")]
    InvalidWeight {
        /// Index of the offending observation.
        index: usize,
    },
    /// All directions are parallel (in either frame): the rotation about them is unobservable.
    /// For the sensor: the beam is (anti)parallel to the vertical.
    #[error("the observed directions are parallel: the attitude is not determined")]
    ParallelObservations,
    /// The 3 × 3 SVD did not converge (only for pathological input).
    #[error("the SVD did not converge")]
    SvdFailed,
}

/// |b1 × b2| below this (rad, ≈ the sine of the angle between them) counts as parallel.
const PARALLEL_SINE: f64 = 1e-12;

/// A validated observation with unit vectors.
fn unit(obs: &VectorObservation, index: usize) -> Result<VectorObservation, WahbaError> {
    if !(obs.weight.is_finite() && obs.weight > 0.0) {
        return Err(WahbaError::InvalidWeight { index });
    }
    match (unit_vector(&obs.in_ref), unit_vector(&obs.in_body)) {
        (Some(in_ref), Some(in_body)) => Ok(VectorObservation {
            in_ref,
            in_body,
            weight: obs.weight,
        }),
        _ => Err(WahbaError::DegenerateVector { index }),
    }
}

/// `v / |v|`, or `None` for a zero or non-finite vector. One division (a reciprocal) rather than
/// three: the closed form's time is mostly its chain of square roots and divisions.
fn unit_vector(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let norm_squared = v.norm_squared();
    // Also false for NaN and for an infinite component (norm² = ∞).
    if !(norm_squared.is_finite() && norm_squared >= f64::MIN_POSITIVE) {
        return None;
    }
    Some(v * (1.0 / libm::sqrt(norm_squared)))
}

/// `½ Σ aᵢ |bᵢ − A rᵢ|²` over unit observations.
fn loss_of(ref_from_body: &Matrix3<f64>, observations: &[VectorObservation]) -> f64 {
    observations
        .iter()
        .map(|o| 0.5 * o.weight * (o.in_ref - ref_from_body * o.in_body).norm_squared())
        .sum()
}

/// Markley 1988's SVD solution for any number n ≥ 2 of observations (\[G\] Eqs. 8–9):
/// `B = Σ aᵢ bᵢ rᵢᵀ = U S Vᵀ`, `A = U diag(1, 1, det U · det V) Vᵀ`.
///
/// Fails when the directions are all parallel (`s2 + d·s3 ≈ 0`: the rotation about them is
/// unobservable). Uses nalgebra's fixed-size 3 × 3 SVD only.
pub fn solve_svd(observations: &[VectorObservation]) -> Result<WahbaSolution, WahbaError> {
    if observations.len() < 2 {
        return Err(WahbaError::TooFewObservations {
            count: observations.len(),
        });
    }
    let mut b = Matrix3::zeros();
    for (index, obs) in observations.iter().enumerate() {
        let o = unit(obs, index)?;
        b += o.weight * o.in_ref * o.in_body.transpose();
    }
    let svd = b
        .try_svd(true, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(WahbaError::SvdFailed)?;
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(WahbaError::SvdFailed),
    };
    let s = svd.singular_values;
    let d = libm::copysign(1.0, u.determinant() * v_t.determinant());
    let smallest = smallest_index(&s);
    let largest = s.imax();
    // s2 + d·s3: the sum of the two smaller singular values with the sign fix.
    let s_mid = s.sum() - s[smallest] - s[largest];
    if s_mid + d * s[smallest] <= PARALLEL_SINE * s[largest] {
        return Err(WahbaError::ParallelObservations);
    }
    let mut diag = Vector3::new(1.0, 1.0, 1.0);
    diag[smallest] = d;
    let ref_from_body = u * Matrix3::from_diagonal(&diag) * v_t;
    let mut loss = 0.0;
    for (index, obs) in observations.iter().enumerate() {
        loss += loss_of(&ref_from_body, &[unit(obs, index)?]);
    }
    Ok(WahbaSolution {
        ref_from_body,
        loss,
    })
}

/// Which sign branch of Markley 2002's formula a solve used (α ≥ 0 or α < 0), and whether the
/// reference frame was re-referenced by a 180° rotation. For tests of both branches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClosedFormPath {
    /// `true` for the α ≥ 0 branch.
    pub alpha_non_negative: bool,
    /// The coordinate axis (0, 1, 2) of the 180° re-referencing rotation, if one was used.
    pub rereferenced_about: Option<usize>,
}

/// Markley 2002's closed-form optimal attitude from exactly two observations
/// ("Fast quaternion attitude estimation from two vector measurements", JGCD 25(2)).
///
/// With `b3 = b1×b2/|b1×b2|`, `r3 = r1×r2/|r1×r2|`, `s = a1 b1×r1 + a2 b2×r2`,
/// `c = 1 + b3·r3`, `α = c (a1 b1·r1 + a2 b2·r2) + (b3×r3)·s`, `β = (b3 + r3)·s`,
/// `γ = √(α² + β²)`, the optimal quaternion is
/// `[(γ+α)(b3×r3) + β(b3+r3); (γ+α)c] / (2√(γ(γ+α)c))` for α ≥ 0 and
/// `[β(b3×r3) + (γ−α)(b3+r3); βc] / (2√(γ(γ−α)c))` for α < 0.
///
/// The formula is singular at c = 0 (a 180° rotation about an axis perpendicular to r3). When
/// c < 1 the reference frame is first rotated by 180° about the coordinate axis that makes c
/// largest (one always gives c ≥ 1), solved there, and rotated back: exact, no fallback.
/// Fails when either pair of vectors is parallel.
pub fn solve_two(
    first: &VectorObservation,
    second: &VectorObservation,
) -> Result<WahbaSolution, WahbaError> {
    solve_two_with_path(first, second).map(|(solution, _)| solution)
}

/// [`solve_two`], also returning which branch of the formula was taken.
pub fn solve_two_with_path(
    first: &VectorObservation,
    second: &VectorObservation,
) -> Result<(WahbaSolution, ClosedFormPath), WahbaError> {
    let o1 = unit(first, 0)?;
    let o2 = unit(second, 1)?;
    let (b_cross, b_scale) =
        plane_normal([&first.in_ref, &second.in_ref], [&o1.in_ref, &o2.in_ref]);
    let (r_cross, r_scale) = plane_normal(
        [&first.in_body, &second.in_body],
        [&o1.in_body, &o2.in_body],
    );
    let (b_norm_squared, r_norm_squared) = (b_cross.norm_squared(), r_cross.norm_squared());
    // |b̂1 × b̂2|² = |b1 × b2|² / (|b1|² |b2|²), compared without dividing.
    let parallel_squared = PARALLEL_SINE * PARALLEL_SINE;
    if b_norm_squared < parallel_squared * b_scale || r_norm_squared < parallel_squared * r_scale {
        return Err(WahbaError::ParallelObservations);
    }
    // Both reciprocal roots are independent: they overlap in the pipeline.
    let r3 = r_cross * (1.0 / libm::sqrt(r_norm_squared));
    let b3 = b_cross * (1.0 / libm::sqrt(b_norm_squared));
    let (axis, c) = rereference_axis(&b3, &r3);
    let signs = Vector3::from(FLIP_SIGNS[axis]);
    let b3 = b3.component_mul(&signs);
    let (b1, b2) = (
        o1.in_ref.component_mul(&signs),
        o2.in_ref.component_mul(&signs),
    );
    let (r1, r2) = (o1.in_body, o2.in_body);
    let (a1, a2) = (o1.weight, o2.weight);
    let s = a1 * b1.cross(&r1) + a2 * b2.cross(&r2);
    let b3_x_r3 = b3.cross(&r3);
    let b3_p_r3 = b3 + r3;
    let alpha = c * (a1 * b1.dot(&r1) + a2 * b2.dot(&r2)) + b3_x_r3.dot(&s);
    let beta = b3_p_r3.dot(&s);
    // sqrt of the sum rather than hypot: α, β are bounded by the weights, and hypot is slow.
    let gamma = libm::sqrt(alpha * alpha + beta * beta);
    // Both branches are `[m (b3×r3) + n (b3+r3); m c]` up to their positive normaliser
    // 2√(γ(γ ± α)c), each free of cancellation for its sign of α; the coefficients are
    // selected rather than branched on (the sign is random from solve to solve). The attitude
    // matrix is quadratic in q, so it is built from this unnormalised q and divided by |q|².
    let (m, n) = if alpha >= 0.0 {
        (gamma + alpha, beta)
    } else {
        (beta, gamma - alpha)
    };
    let v = m * b3_x_r3 + n * b3_p_r3;
    // |q|² = 2c (m² + n²) = 4 c γ (γ + |α|) in either branch (b3×r3 ⟂ b3+r3, |b3×r3|² =
    // (2 − c) c, |b3+r3|² = 2c): known before q is, so the division is off the critical path.
    let inv_norm_squared = 1.0 / (4.0 * c * gamma * (gamma + alpha.abs()));
    let rereferenced = attitude_matrix(&Vector4::new(v.x, v.y, v.z, m * c), inv_norm_squared);
    // b' = F b with F the flip: A' = F A, so A = F A' (F is its own inverse).
    let ref_from_body = Matrix3::from_fn(|row, col| signs[row] * rereferenced[(row, col)]);
    let rereferenced_about = (axis < NO_FLIP).then_some(axis);
    let loss = loss_of(&ref_from_body, &[o1, o2]);
    Ok((
        WahbaSolution {
            ref_from_body,
            loss,
        },
        ClosedFormPath {
            alpha_non_negative: alpha >= 0.0,
            rereferenced_about,
        },
    ))
}

/// The normal `v1 × v2` of the plane of two directions, and `|v1|² |v2|²`, the squared length
/// it has when the two are perpendicular (so `|v1 × v2|² / scale` is the squared sine of their
/// angle). Taken from the `raw` vectors whenever their lengths keep it far from overflow and
/// underflow: the cross product then need not wait for the normalisation (the closed form is one
/// chain of roots and divisions, and this takes one root and one division off it); otherwise
/// from the `unit` vectors, with scale 1.
fn plane_normal(raw: [&Vector3<f64>; 2], unit: [&Vector3<f64>; 2]) -> (Vector3<f64>, f64) {
    let scale = raw[0].norm_squared() * raw[1].norm_squared();
    if (1e-150..=1e150).contains(&scale) {
        (raw[0].cross(raw[1]), scale)
    } else {
        (unit[0].cross(unit[1]), 1.0)
    }
}

/// Index into [`FLIP_SIGNS`] for "no re-referencing".
const NO_FLIP: usize = 3;

/// The diagonals of the 180° rotations about x, y and z, and the identity's.
const FLIP_SIGNS: [[f64; 3]; 4] = [
    [1.0, -1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
];

/// Which 180° re-referencing the closed form needs, and its `c = 1 + b3·r3` after it.
///
/// `c` is used as is when it is ≥ 1; otherwise the coordinate axis whose flip makes it largest
/// is taken (one always gives c > 1: flipping axis k gives `1 − b3·r3 + 2 b3ₖ r3ₖ`, and the three
/// sum to `3 − b3·r3 > 3` when `b3·r3 < 0`). Selects rather than branches, as the need is random
/// from solve to solve.
fn rereference_axis(b3: &Vector3<f64>, r3: &Vector3<f64>) -> (usize, f64) {
    let unflipped = 1.0 + b3.dot(r3);
    let (mut axis, mut c) = (NO_FLIP, unflipped);
    for candidate in 0..3 {
        let flipped = 1.0 + flip(b3, candidate).dot(r3);
        let better = unflipped < 1.0 && flipped > c;
        axis = if better { candidate } else { axis };
        c = if better { flipped } else { c };
    }
    (axis, c)
}

/// A vector rotated by 180° about coordinate axis `axis`: the other two components negated.
fn flip(v: &Vector3<f64>, axis: usize) -> Vector3<f64> {
    let mut out = -v;
    out[axis] = v[axis];
    out
}

/// Markley's attitude matrix of the quaternion `[q_v; q4]` scaled to unit length:
/// `A = ((q4² − |q_v|²) I + 2 q_v q_vᵀ − 2 q4 [q_v×]) · scale` with `scale = 1 / |q|²`. `q` is
/// the closed form's unnormalised quaternion, whose squared length `4γ(γ ± α)c` is > 0 for
/// non-parallel pairs.
fn attitude_matrix(q: &Vector4<f64>, scale: f64) -> Matrix3<f64> {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let (xx, yy, zz, ww) = (x * x, y * y, z * z, w * w);
    let (xy, xz, yz) = (x * y, x * z, y * z);
    let (wx, wy, wz) = (w * x, w * y, w * z);
    let diagonal = ww - xx - yy - zz;
    Matrix3::new(
        diagonal + 2.0 * xx,
        2.0 * (xy + wz),
        2.0 * (xz - wy),
        2.0 * (xy - wz),
        diagonal + 2.0 * yy,
        2.0 * (yz + wx),
        2.0 * (xz + wy),
        2.0 * (yz - wx),
        diagonal + 2.0 * zz,
    ) * scale
}
