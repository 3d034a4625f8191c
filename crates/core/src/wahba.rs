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
    /// The direction in the reference frame (e.g. `beam_in_t`).
    pub in_ref: Vector3<f64>,
    /// The direction in the body frame (e.g. `beam_in_c`).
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
#[non_exhaustive]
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
/// three.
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
///
/// The loss is the optimum's own (Markley & Crassidis 2014, the two-observation case): `a1 + a2 − λmax` with
/// `λmax² = a1² + a2² + 2 a1 a2 cos(θb − θr)`, θb and θr the angles between the two
/// observations in each frame, evaluated without cancellation (see `two_vector_loss`).
pub fn solve_two(
    first: &VectorObservation,
    second: &VectorObservation,
) -> Result<WahbaSolution, WahbaError> {
    solve_two_with_path(first, second).map(|(solution, _)| solution)
}

/// [`solve_two`], also returning which branch of the formula was taken.
///
/// Works on the vectors as given, not normalised: each unit vector the formula names is its
/// vector times a reciprocal length folded into a scalar (`a1 b̂1×r̂1 = a1/(|b1||r1|) · b1×r1`),
/// so no product waits for a normalisation, four roots and divisions of the eight a
/// normalisation costs are saved, and fewer vectors are live at once (the solve is short enough
/// that register spills showed in its time).
pub fn solve_two_with_path(
    first: &VectorObservation,
    second: &VectorObservation,
) -> Result<(WahbaSolution, ClosedFormPath), WahbaError> {
    if usable_as_given(first) && usable_as_given(second) {
        closed_form(first, second)
    } else {
        closed_form_normalised(first, second)
    }
}

/// Squared lengths inside which the closed form uses a vector as given: the product of four of
/// them stays inside the normal range of `f64`.
const RAW_LENGTH_SQ: core::ops::RangeInclusive<f64> = 1e-75..=1e75;

/// Whether an observation can go into [`closed_form`] as it is: a positive finite weight and
/// both squared lengths in [`RAW_LENGTH_SQ`] (which also excludes zero, NaN and ∞).
#[inline(always)]
fn usable_as_given(obs: &VectorObservation) -> bool {
    obs.weight.is_finite()
        && obs.weight > 0.0
        && RAW_LENGTH_SQ.contains(&obs.in_ref.norm_squared())
        && RAW_LENGTH_SQ.contains(&obs.in_body.norm_squared())
}

/// [`solve_two_with_path`]'s rare path: each observation validated ([`unit`]'s errors) and
/// normalised, then solved again — unit vectors are usable as given, so that call takes the
/// common path (one level of recursion, no second copy of the formula in the sensor's flash).
/// Out of line, so that the common path stays short.
#[cold]
#[inline(never)]
fn closed_form_normalised(
    first: &VectorObservation,
    second: &VectorObservation,
) -> Result<(WahbaSolution, ClosedFormPath), WahbaError> {
    solve_two_with_path(&unit(first, 0)?, &unit(second, 1)?)
}

/// Markley 2002's formula on two valid observations whose lengths are in [`RAW_LENGTH_SQ`].
#[inline(always)]
fn closed_form(
    first: &VectorObservation,
    second: &VectorObservation,
) -> Result<(WahbaSolution, ClosedFormPath), WahbaError> {
    let (b1, b2, r1, r2) = (
        &first.in_ref,
        &second.in_ref,
        &first.in_body,
        &second.in_body,
    );
    let (a1, a2) = (first.weight, second.weight);
    let (b1_sq, b2_sq, r1_sq, r2_sq) = (
        b1.norm_squared(),
        b2.norm_squared(),
        r1.norm_squared(),
        r2.norm_squared(),
    );
    let (b_cross, r_cross) = (b1.cross(b2), r1.cross(r2));
    let (b_cross_sq, r_cross_sq) = (b_cross.norm_squared(), r_cross.norm_squared());
    // |b1 × b2|² / (|b1|² |b2|²) is the squared sine of the angle between b1 and b2.
    let (b_scale, r_scale) = (b1_sq * b2_sq, r1_sq * r2_sq);
    let parallel_squared = PARALLEL_SINE * PARALLEL_SINE;
    if b_cross_sq < parallel_squared * b_scale || r_cross_sq < parallel_squared * r_scale {
        return Err(WahbaError::ParallelObservations);
    }
    let (b_cross_len, r_cross_len) = (libm::sqrt(b_cross_sq), libm::sqrt(r_cross_sq));
    // The loss's ingredients (see [`two_vector_loss`]), taken before the flip.
    let (dot_b, dot_r) = (b1.dot(b2), r1.dot(r2));
    let lengths = libm::sqrt(b_scale * r_scale);
    // The flip is chosen on the raw normals (its criterion is invariant to their lengths), in
    // parallel with their roots; everything after it sees the re-referenced b's.
    let (axis, flipped_dot) = rereference_axis(&b_cross, &r_cross);
    let signs = Vector3::from(FLIP_SIGNS[axis]);
    let (b1, b2, b_cross) = (
        b1.component_mul(&signs),
        b2.component_mul(&signs),
        b_cross.component_mul(&signs),
    );
    let (inv_b_len, inv_r_len) = (1.0 / b_cross_len, 1.0 / r_cross_len);
    let inv_normals = inv_b_len * inv_r_len;
    let c = 1.0 + flipped_dot * inv_normals;
    // a/(|b||r|): the weight with the observation's lengths folded in.
    let k1 = a1 / libm::sqrt(b1_sq * r1_sq);
    let k2 = a2 / libm::sqrt(b2_sq * r2_sq);
    let s = k1 * b1.cross(r1) + k2 * b2.cross(r2);
    let b3_x_r3 = b_cross.cross(&r_cross) * inv_normals;
    let b3_p_r3 = b_cross * inv_b_len + r_cross * inv_r_len;
    let alpha = c * (k1 * b1.dot(r1) + k2 * b2.dot(r2)) + b3_x_r3.dot(&s);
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
    // b' = F b with F the flip: A' = F A, so A = F A' (F is its own inverse): row k of A is
    // row k of A' times the flip's sign, folded into the scale.
    let inv_norm_squared = 1.0 / (4.0 * c * gamma * (gamma + alpha.abs()));
    let ref_from_body = attitude_matrix(
        &Vector4::new(v.x, v.y, v.z, m * c),
        &(signs * inv_norm_squared),
    );
    let loss = two_vector_loss(
        [a1, a2],
        [dot_b, b_cross_len],
        [dot_r, r_cross_len],
        lengths,
        [gamma, c],
    );
    Ok((
        WahbaSolution {
            ref_from_body,
            loss,
        },
        ClosedFormPath {
            alpha_non_negative: alpha >= 0.0,
            rereferenced_about: (axis < NO_FLIP).then_some(axis),
        },
    ))
}

/// The loss `½ Σ aᵢ |b̂ᵢ − A r̂ᵢ|²` at the optimum of a two-observation problem, without
/// cancellation. It is `a1 + a2 − λmax` with `λmax² = (a1 + a2)² − 2 a1 a2 (1 − cos Δ)`,
/// Δ = θb − θr (Markley & Crassidis 2014, the two-observation case), so `a1 + a2 − λmax = 2 a1 a2 (1 − cos Δ) /
/// (a1 + a2 + λmax)`; and λmax = γ / c of the closed form (the quaternion's normalisation;
/// invariant to the re-referencing flip), so no root is needed. The proptest
/// `closed_form_loss_is_the_loss_at_its_rotation` checks it against the loss evaluated at the
/// returned rotation.
/// `ref_pair` and `body_pair` are `[v1·v2, |v1 × v2|]` of each frame's (unnormalised) vectors and
/// `lengths` the product of the four lengths, so that `cos Δ = (P_b P_r + S_b S_r) / lengths`; for
/// |Δ| < 90° `1 − cos Δ = sin² Δ / (1 + cos Δ)` with `sin Δ = (S_b P_r − P_b S_r) / lengths`.
/// One division in all.
fn two_vector_loss(
    weights: [f64; 2],
    ref_pair: [f64; 2],
    body_pair: [f64; 2],
    lengths: f64,
    [gamma, c]: [f64; 2],
) -> f64 {
    let [a1, a2] = weights;
    let ([dot_b, sin_b], [dot_r, sin_r]) = (ref_pair, body_pair);
    let cos_delta = dot_b * dot_r + sin_b * sin_r;
    let sin_delta = sin_b * dot_r - dot_b * sin_r;
    // 1 − cos Δ = numerator / denominator.
    let (numerator, denominator) = if cos_delta > 0.0 {
        (sin_delta * sin_delta, lengths * (lengths + cos_delta))
    } else {
        (lengths - cos_delta, lengths)
    };
    // 2 a1 a2 (1 − cos Δ) / (a1 + a2 + γ/c), multiplied through by c.
    2.0 * a1 * a2 * numerator * c / (denominator * ((a1 + a2) * c + gamma))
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

/// Which 180° re-referencing the closed form needs, and `F b_n · r_n` after it, for the plane
/// normals `b_n`, `r_n` (any lengths) and F the flip: `c = 1 + F b_n · r_n / (|b_n| |r_n|)`.
///
/// No flip when `b_n · r_n ≥ 0` (c ≥ 1); otherwise the coordinate axis whose flip makes c
/// largest (one always gives c > 1: flipping axis k gives `c = 1 − b3·r3 + 2 b3ₖ r3ₖ`, and the
/// three sum to `3 − b3·r3 > 3` when `b3·r3 < 0`). Selects rather than branches, as the need is
/// random from solve to solve.
fn rereference_axis(b_normal: &Vector3<f64>, r_normal: &Vector3<f64>) -> (usize, f64) {
    let unflipped = b_normal.dot(r_normal);
    let (mut axis, mut dot) = (NO_FLIP, unflipped);
    for candidate in 0..3 {
        let flipped = flip(b_normal, candidate).dot(r_normal);
        let better = unflipped < 0.0 && flipped > dot;
        axis = if better { candidate } else { axis };
        dot = if better { flipped } else { dot };
    }
    (axis, dot)
}

/// A vector rotated by 180° about coordinate axis `axis`: the other two components negated.
fn flip(v: &Vector3<f64>, axis: usize) -> Vector3<f64> {
    let mut out = -v;
    out[axis] = v[axis];
    out
}

/// Markley's attitude matrix of the quaternion `[q_v; q4]` with row k scaled by `row_scale[k]`:
/// `diag(row_scale) · ((q4² − |q_v|²) I + 2 q_v q_vᵀ − 2 q4 [q_v×])`. With every scale
/// `±1 / |q|²` this is the rotation of the unnormalised quaternion, rows flipped; the closed
/// form's `|q|² = 4γ(γ ± α)c` is > 0 for non-parallel pairs.
fn attitude_matrix(q: &Vector4<f64>, row_scale: &Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let (xx, yy, zz, ww) = (x * x, y * y, z * z, w * w);
    let (xy, xz, yz) = (x * y, x * z, y * z);
    let (wx, wy, wz) = (w * x, w * y, w * z);
    let diagonal = ww - xx - yy - zz;
    let (s0, s1, s2) = (row_scale.x, row_scale.y, row_scale.z);
    Matrix3::new(
        (diagonal + 2.0 * xx) * s0,
        2.0 * (xy + wz) * s0,
        2.0 * (xz - wy) * s0,
        2.0 * (xy - wz) * s1,
        (diagonal + 2.0 * yy) * s1,
        2.0 * (yz + wx) * s1,
        2.0 * (xz + wy) * s2,
        2.0 * (yz - wx) * s2,
        (diagonal + 2.0 * zz) * s2,
    )
}
