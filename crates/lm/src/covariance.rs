//! Parameter covariance at the solution, and the detection of undeterminable parameters.
//!
//! With `J` the (robust-weighted) Jacobian at the solution, `m` residuals and `n` parameters:
//! `cov = s² (JᵀJ)⁻¹` with `s² = ‖r‖² / (m − n) = 2·cost / (m − n)`, the unbiased residual
//! variance factor (for a robust loss, `‖r‖²` and `J` are the IRLS-weighted ones, `Σ_b ρ'(s_b) s_b`).
//! If the residuals are already divided by their known standard deviations, `s²` should come out
//! near 1, and [`Covariance::unscaled`] is the covariance that trusts those σ instead.
//!
//! Everything is computed from the Householder QR of the column-normalised Jacobian
//! `J D⁻¹ = Q R` (`D` the column norms), never by forming or inverting `JᵀJ`: the singular
//! values `Σ` of R (those of `J D⁻¹`) decide whether the covariance exists, and then
//! `(JᵀJ)⁻¹ = D⁻¹ R⁻¹ R⁻ᵀ D⁻¹` (MINPACK `covar`). A singular value below
//! `singular_tolerance · σ_max` marks a direction the data do not constrain; the parameters
//! taking part in it (`|v_j| ≥ 0.2 max |v|`, `v` its right singular vector) are named in the
//! error. Unless the condition numbers are asked for, the SVD runs only where the bound
//! `σ_max/σ_min ≤ ‖R‖_F ‖R⁻¹‖_F` cannot settle that test.

use faer::Mat;

use super::factor::Factor;

/// Share of a null direction's largest component above which a parameter is named as taking part.
const NULL_PARTICIPATION: f64 = 0.2;

/// Covariance of the estimated tangent coordinates at the solution.
#[derive(Debug, Clone)]
pub struct Covariance {
    /// Parameter names, in tangent order.
    pub names: Vec<String>,
    /// Residual variance factor `s² = ‖r‖²/(m − n)` (weighted residuals for a robust loss).
    pub s2: f64,
    /// Degrees of freedom `m − n`.
    pub dof: usize,
    /// `(JᵀJ)⁻¹`, n × n: the covariance if the residuals are whitened by their true σ.
    pub unscaled: Mat<f64>,
    /// `s² (JᵀJ)⁻¹`, n × n, in the tangent coordinates' units squared.
    pub matrix: Mat<f64>,
    /// Standard deviations `√diag(matrix)`, in tangent order.
    pub std_dev: Vec<f64>,
    /// Correlation matrix, n × n, unit diagonal.
    pub correlation: Mat<f64>,
    /// Condition number `σ_max/σ_min` of the Jacobian as given (depends on parameter units);
    /// `None` unless [`Options::conditioning`](super::Options::conditioning).
    pub condition: Option<f64>,
    /// Condition number of the column-normalised Jacobian (units removed): what limits accuracy;
    /// `None` unless [`Options::conditioning`](super::Options::conditioning).
    pub scaled_condition: Option<f64>,
}

impl Covariance {
    /// Index of the parameter called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Standard deviation of the parameter called `name`.
    pub fn std_dev_of(&self, name: &str) -> Option<f64> {
        self.index_of(name).map(|j| self.std_dev[j])
    }
}

/// Why no covariance is available at the solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CovarianceError {
    /// The normal matrix `JᵀJ` is singular or nearly so: some combination of these parameters
    /// leaves every residual unchanged (e.g. two offsets entering only as their sum, or a sweep
    /// that never varies the axis that would separate them).
    #[error(
        "these parameters cannot be determined from these positions: {} (condition number of the column-normalised Jacobian {scaled_condition:.3e})",
        names.join(", ")
    )]
    Undeterminable {
        /// The parameters taking part in the unconstrained directions.
        names: Vec<String>,
        /// Each unconstrained direction as a unit vector in column-normalised tangent coordinates.
        null_directions: Vec<Vec<f64>>,
        /// `σ_max/σ_min` of the column-normalised Jacobian (infinite if exactly singular).
        scaled_condition: f64,
    },
    /// As many residuals as parameters: the fit is exact and `s²` undefined.
    #[error(
        "{residuals} residuals for {params} parameters leave no redundancy: the residual variance is undefined"
    )]
    NoRedundancy {
        /// Residual count m.
        residuals: usize,
        /// Parameter count n.
        params: usize,
    },
    /// The SVD of the Jacobian did not converge (non-finite or pathological Jacobian).
    #[error("the SVD of the Jacobian at the solution did not converge")]
    Decomposition,
    /// The solve was asked for no covariance ([`Options::covariance`](super::Options::covariance)
    /// false).
    #[error("no covariance was asked for (lm::Options::covariance is false)")]
    NotRequested,
}

/// The covariance from the weighted Jacobian already in `factor.a` and the weighted residuals'
/// squared norm, with the condition numbers if `conditioning`. Overwrites `factor`.
///
/// Whether the covariance exists is decided by the singular values of R. Without the
/// condition numbers, the SVD is skipped where a bound settles it: `σ_max/σ_min ≤ ‖R‖_F ‖R⁻¹‖_F`
/// (each 2-norm is at most its Frobenius norm), so when that product is below
/// `1 / (2 · singular_tolerance)` no singular value is below `singular_tolerance · σ_max`, and
/// `R⁻¹`, which the covariance needs anyway, has answered. Otherwise (nearly singular, or a loose
/// bound) the SVD decides, as it always does with the condition numbers.
pub(crate) fn analyze(
    names: &[String],
    factor: &mut Factor,
    residual_norm2: f64,
    singular_tolerance: f64,
    conditioning: bool,
) -> Result<Covariance, CovarianceError> {
    let (m, n) = factor.a.shape();

    let mut scale = vec![1.0; n];
    for (j, scale) in scale.iter_mut().enumerate() {
        let column = factor.a.col_as_slice_mut(j);
        let norm = column.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 0.0 {
            *scale = norm;
            column.iter_mut().for_each(|a| *a /= norm);
        }
    }
    factor.qr();
    let r_inverse = factor.r_inverse();
    let bound = factor.r_frobenius_norm() * r_inverse.frobenius_norm();
    let regular_by_bound = bound.is_finite() && 2.0 * singular_tolerance * bound < 1.0;
    let scaled_condition = if conditioning || !regular_by_bound {
        Some(null_test(names, factor, singular_tolerance)?)
    } else {
        None
    };
    let (condition, scaled_condition) = if conditioning {
        // J's own singular values, from R·D of the same factorisation.
        let mut raw_sigma = vec![0.0; n];
        factor
            .rescaled_singular_values(&scale, &mut raw_sigma)
            .map_err(|_| CovarianceError::Decomposition)?;
        (Some(ratio_max_min(&raw_sigma)), scaled_condition)
    } else {
        (None, None)
    };
    if m <= n {
        return Err(CovarianceError::NoRedundancy {
            residuals: m,
            params: n,
        });
    }

    let mut unscaled = r_inverse.gram();
    for k in 0..n {
        for (j, u) in unscaled.col_as_slice_mut(k).iter_mut().enumerate() {
            *u /= scale[j] * scale[k];
        }
    }
    let dof = m - n;
    let s2 = residual_norm2 / dof as f64;
    let matrix = Mat::from_fn(n, n, |j, k| s2 * unscaled[(j, k)]);
    let std_dev: Vec<f64> = (0..n).map(|j| matrix[(j, j)].sqrt()).collect();
    let correlation = Mat::from_fn(n, n, |j, k| {
        if j == k {
            1.0
        } else {
            unscaled[(j, k)] / (unscaled[(j, j)] * unscaled[(k, k)]).sqrt()
        }
    });
    Ok(Covariance {
        names: names.to_vec(),
        s2,
        dof,
        unscaled,
        matrix,
        std_dev,
        correlation,
        condition,
        scaled_condition,
    })
}

/// The singular values of the R in `factor` (of the column-normalised Jacobian): the
/// parameters of any direction below `singular_tolerance · σ_max` as the error, else the
/// condition number `σ_max/σ_min`.
fn null_test(
    names: &[String],
    factor: &mut Factor,
    singular_tolerance: f64,
) -> Result<f64, CovarianceError> {
    let n = factor.a.ncols();
    // Singular values only: the vectors are needed only to name the parameters of a null
    // direction.
    factor
        .svd_of_r(false, false)
        .map_err(|_| CovarianceError::Decomposition)?;
    let sigma: Vec<f64> = (0..n).map(|i| factor.sigma[i]).collect();
    let scaled_condition = ratio_max_min(&sigma);
    let sigma_max = sigma.iter().fold(0.0, |a: f64, &s| a.max(s));
    if sigma.iter().all(|&s| s > singular_tolerance * sigma_max) {
        return Ok(scaled_condition);
    }
    factor
        .svd_of_r(false, true)
        .map_err(|_| CovarianceError::Decomposition)?;
    // The null set again, from the singular values of the run that computed V, so that its
    // indices name V's columns (the two runs may round the values differently).
    let null: Vec<usize> = (0..n)
        .filter(|&i| factor.sigma[i] <= singular_tolerance * sigma_max)
        .collect();
    let null_directions: Vec<Vec<f64>> = null
        .iter()
        .map(|&i| (0..n).map(|j| factor.v[(j, i)]).collect())
        .collect();
    let mut involved = vec![false; n];
    for direction in &null_directions {
        let largest = direction.iter().fold(0.0, |a: f64, &v| a.max(v.abs()));
        for (flag, v) in involved.iter_mut().zip(direction) {
            *flag |= v.abs() >= NULL_PARTICIPATION * largest;
        }
    }
    let names = names
        .iter()
        .zip(&involved)
        .filter(|&(_, &i)| i)
        .map(|(n, _)| n.clone())
        .collect();
    Err(CovarianceError::Undeterminable {
        names,
        null_directions,
        scaled_condition,
    })
}

/// `max/min` of non-negative singular values (infinite when the smallest is 0).
fn ratio_max_min(values: &[f64]) -> f64 {
    let max = values.iter().fold(0.0, |a: f64, &s| a.max(s));
    let min = values.iter().fold(f64::INFINITY, |a: f64, &s| a.min(s));
    if min > 0.0 { max / min } else { f64::INFINITY }
}
