//! Attitude from weighted vector observations: Wahba's problem ([G] Eqs. 7–9).
//!
//! Find the rotation `ref_from_body` minimising the loss
//! `L(A) = ½ Σ aᵢ |bᵢ − A rᵢ|²` ([G] Eq. 7 with the squared norms it means), where `bᵢ` is an
//! observation in the reference frame (the station frame `t`) and `rᵢ` the same direction in
//! the body frame (the camera frame `c`). Inputs are normalised first: a vector's length would
//! otherwise act as a hidden weight.
//!
//! Two solvers, which agree to rounding:
//! - [`solve_svd`]: Markley 1988, the SVD of `B = Σ aᵢ bᵢ rᵢᵀ` ([G] Eqs. 8–9), any n ≥ 2;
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
    /// An observation vector is zero or not finite.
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
    let normalise = |v: &Vector3<f64>| {
        if v.iter().all(|c| c.is_finite()) {
            v.try_normalize(f64::MIN_POSITIVE)
        } else {
            None
        }
    };
    match (normalise(&obs.in_ref), normalise(&obs.in_body)) {
        (Some(in_ref), Some(in_body)) => Ok(VectorObservation {
            in_ref,
            in_body,
            weight: obs.weight,
        }),
        _ => Err(WahbaError::DegenerateVector { index }),
    }
}

/// `½ Σ aᵢ |bᵢ − A rᵢ|²` over unit observations.
fn loss_of(ref_from_body: &Matrix3<f64>, observations: &[VectorObservation]) -> f64 {
    observations
        .iter()
        .map(|o| 0.5 * o.weight * (o.in_ref - ref_from_body * o.in_body).norm_squared())
        .sum()
}

/// Markley 1988's SVD solution for any number n ≥ 2 of observations ([G] Eqs. 8–9):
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
    let (b_cross, r_cross) = (o1.in_ref.cross(&o2.in_ref), o1.in_body.cross(&o2.in_body));
    let (b_norm, r_norm) = (b_cross.norm(), r_cross.norm());
    if b_norm < PARALLEL_SINE || r_norm < PARALLEL_SINE {
        return Err(WahbaError::ParallelObservations);
    }
    let r3 = r_cross / r_norm;
    let mut b3 = b_cross / b_norm;
    // Re-reference: flip[k] is the diagonal of the 180° rotation about axis k.
    let mut rereferenced_about = None;
    if 1.0 + b3.dot(&r3) < 1.0 {
        let mut best = 1.0 + b3.dot(&r3);
        for axis in 0..3 {
            let c = 1.0 + flip(&b3, axis).dot(&r3);
            if c > best {
                best = c;
                rereferenced_about = Some(axis);
            }
        }
    }
    let (b1, b2) = match rereferenced_about {
        Some(axis) => {
            b3 = flip(&b3, axis);
            (flip(&o1.in_ref, axis), flip(&o2.in_ref, axis))
        }
        None => (o1.in_ref, o2.in_ref),
    };
    let (r1, r2) = (o1.in_body, o2.in_body);
    let (a1, a2) = (o1.weight, o2.weight);
    let s = a1 * b1.cross(&r1) + a2 * b2.cross(&r2);
    let c = 1.0 + b3.dot(&r3);
    let b3_x_r3 = b3.cross(&r3);
    let b3_p_r3 = b3 + r3;
    let alpha = c * (a1 * b1.dot(&r1) + a2 * b2.dot(&r2)) + b3_x_r3.dot(&s);
    let beta = b3_p_r3.dot(&s);
    // sqrt of the sum rather than hypot: α, β are bounded by the weights, and hypot is slow.
    let gamma = libm::sqrt(alpha * alpha + beta * beta);
    let q = if alpha >= 0.0 {
        let k = gamma + alpha;
        let v = k * b3_x_r3 + beta * b3_p_r3;
        Vector4::new(v.x, v.y, v.z, k * c) / (2.0 * libm::sqrt(gamma * k * c))
    } else {
        let k = gamma - alpha;
        let v = beta * b3_x_r3 + k * b3_p_r3;
        Vector4::new(v.x, v.y, v.z, beta * c) / (2.0 * libm::sqrt(gamma * k * c))
    };
    let mut ref_from_body = attitude_matrix(&q);
    if let Some(axis) = rereferenced_about {
        // b' = F b with F the flip: A' = F A, so A = F A' (F is its own inverse).
        for col in 0..3 {
            let column = flip(&ref_from_body.column(col).into_owned(), axis);
            ref_from_body.set_column(col, &column);
        }
    }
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

/// A vector rotated by 180° about coordinate axis `axis`: the other two components negated.
fn flip(v: &Vector3<f64>, axis: usize) -> Vector3<f64> {
    let mut out = -v;
    out[axis] = v[axis];
    out
}

/// Markley's attitude matrix of a unit quaternion `[q_v; q4]`:
/// `A = (q4² − |q_v|²) I + 2 q_v q_vᵀ − 2 q4 [q_v×]`.
fn attitude_matrix(q: &Vector4<f64>) -> Matrix3<f64> {
    let v = Vector3::new(q.x, q.y, q.z);
    let w = q.w;
    let cross = Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0);
    Matrix3::identity() * (w * w - v.norm_squared()) + 2.0 * v * v.transpose() - 2.0 * w * cross
}
