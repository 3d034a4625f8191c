//! Calibration of the inclinometer against the rotary table ([G] §3.3, Eqs. 15–20).
//!
//! At table position (β_j, γ_k) the up vector in the table's internal frame is
//! `r_g = [−sin β, sin γ cos β, cos γ cos β]` ([G] Eq. 16) and the inclinometer sees
//! `i_g = i_from_r · r_g` ([G] Eq. 17). Stacking all positions gives `i_from_r · A = D`
//! ([G] Eq. 19), solved as an orthogonal Procrustes problem by SVD with the determinant guard
//! ([G] Eq. 20). The residuals are stated in the instrument's own terms (η, μ), and the
//! rotation's covariance comes from the linearised tilt model, `s² (JᵀJ)⁻¹`.

use nalgebra::{Matrix3, SMatrix, Vector3};
use tscal_core::inclinometer::{Inclinometer, InclinometerError, Tilt, tilt_from_up};
use tscal_core::table::up_in_r;

use super::procrustes::{ProcrustesError, correlation, fit_rotation};
use super::run::{InclinometerObservation, PositionId};

/// The rotation's tangent (left perturbation `exp(ω) · i_from_r`) has three components.
const DOF: usize = 3;

/// The inclinometer calibration's result.
#[derive(Debug, Clone, PartialEq)]
pub struct InclinometerFit {
    /// The rotation from the table's internal frame to the inclinometer's.
    pub i_from_r: Matrix3<f64>,
    /// Covariance of the left rotation vector of `i_from_r`, rad².
    pub covariance: Matrix3<f64>,
    /// Per-position residuals, measured − modelled (η, μ), rad.
    pub residuals: Vec<(PositionId, Tilt)>,
    /// RMS of the η and μ residuals over both axes, rad.
    pub rms_axis_rad: f64,
    /// RMS angle between measured and modelled up vectors, rad.
    pub rms_angle_rad: f64,
    /// `Σ nₖ (Δηₖ² + Δμₖ²)` with nₖ the position's sample count, rad²: the residual sum of
    /// squares in units of one reading's variance (the χ² statistic times σ²).
    pub weighted_sum_sq_rad2: f64,
    /// Degrees of freedom, 2 × positions − 3.
    pub dof: usize,
}

/// Why the inclinometer could not be calibrated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InclinometerFitError {
    /// A reading is outside the instrument's range or not a valid tilt.
    #[error("{id}: {source}")]
    Reading {
        /// The position.
        id: PositionId,
        /// The inclinometer model's reason.
        source: InclinometerError,
    },
    /// Fewer positions than the two independent directions plus one redundant reading the
    /// fit and its residual σ need.
    #[error("the inclinometer sweep has {count} usable positions; at least {needed} are needed")]
    TooFewPositions {
        /// Positions given.
        count: usize,
        /// Positions needed.
        needed: usize,
    },
    /// The up vectors of the sweep are all parallel: β and γ never changed.
    #[error("the inclinometer sweep does not determine i_from_r: {0}")]
    Degenerate(#[from] ProcrustesError),
}

/// Fewest positions: 2 independent directions fix the rotation; one more gives a residual σ.
pub const MIN_POSITIONS: usize = 3;

/// Calibrates `i_from_r` from the inclinometer sweep ([G] Eqs. 15–20). A position averaging n
/// readings weighs n times one reading (its variance is σ²/n).
pub fn calibrate_inclinometer(
    observations: &[InclinometerObservation],
    instrument: Inclinometer,
) -> Result<InclinometerFit, InclinometerFitError> {
    if observations.len() < MIN_POSITIONS {
        return Err(InclinometerFitError::TooFewPositions {
            count: observations.len(),
            needed: MIN_POSITIONS,
        });
    }
    let up_in_incl = observations
        .iter()
        .map(|o| {
            instrument
                .up_in_i(o.tilt)
                .map_err(|source| InclinometerFitError::Reading { id: o.id, source })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let up_in_r: Vec<Vector3<f64>> = observations
        .iter()
        .map(|o| up_in_r(o.table.beta, o.table.gamma))
        .collect();
    let weight = |o: &InclinometerObservation| f64::from(o.samples.max(1));
    let fit = fit_rotation(&correlation(
        up_in_incl
            .iter()
            .zip(&up_in_r)
            .zip(observations)
            .map(|((i, r), o)| (i, r, weight(o))),
    ))?;
    let i_from_r = fit.a_from_b;

    let mut residuals = Vec::with_capacity(observations.len());
    let mut jtj = Matrix3::zeros();
    let (mut sum_axis2, mut sum_angle2, mut weighted) = (0.0, 0.0, 0.0);
    for ((obs, measured), r_g) in observations.iter().zip(&up_in_incl).zip(&up_in_r) {
        let modelled = i_from_r * r_g;
        let predicted = tilt_from_up(&modelled)
            .map_err(|source| InclinometerFitError::Reading { id: obs.id, source })?;
        let residual = Tilt {
            eta: obs.tilt.eta - predicted.eta,
            mu: obs.tilt.mu - predicted.mu,
        };
        let square = residual.eta * residual.eta + residual.mu * residual.mu;
        sum_axis2 += square;
        weighted += weight(obs) * square;
        let cross = measured.cross(&modelled).norm();
        sum_angle2 += libm::atan2(cross, measured.dot(&modelled)).powi(2);
        residuals.push((obs.id, residual));
        let j = tilt_jacobian(&modelled);
        jtj += j.transpose() * j * weight(obs);
    }
    let n = observations.len() as f64;
    let dof = 2 * observations.len() - DOF;
    // JᵀJ is invertible: fit_rotation proved two independent directions, and each direction
    // contributes rank 2 to JᵀJ with the two spanning rank 3. A singular matrix would still be
    // reported as infinite σ rather than a panic.
    let covariance = jtj
        .try_inverse()
        .map_or(Matrix3::from_element(f64::INFINITY), |inv| {
            inv * (weighted / dof as f64)
        });
    Ok(InclinometerFit {
        i_from_r,
        covariance,
        residuals,
        rms_axis_rad: libm::sqrt(sum_axis2 / (2.0 * n)),
        rms_angle_rad: libm::sqrt(sum_angle2 / n),
        weighted_sum_sq_rad2: weighted,
        dof,
    })
}

/// A way the inclinometer sweep may have been written other than [G] Eq. 4 and Eq. 16 say:
/// the readings' axes swapped or a sign flipped, or the table's β and γ swapped or a sign
/// flipped. [`Convention::apply`] undoes it, so a convention that makes the fit consistent is
/// the likely cause of one that is not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Convention {
    /// η and μ swapped.
    pub tilt_swapped: bool,
    /// η's sign flipped.
    pub eta_flipped: bool,
    /// μ's sign flipped.
    pub mu_flipped: bool,
    /// The table's β and γ swapped.
    pub table_swapped: bool,
    /// β's sign flipped.
    pub beta_flipped: bool,
    /// γ's sign flipped.
    pub gamma_flipped: bool,
}

impl Convention {
    /// Every convention but the stated one, fewest changes first.
    pub fn alternatives() -> Vec<Self> {
        let mut all: Vec<Self> = (1u8..64)
            .map(|bits| Self {
                tilt_swapped: bits & 1 != 0,
                eta_flipped: bits & 2 != 0,
                mu_flipped: bits & 4 != 0,
                table_swapped: bits & 8 != 0,
                beta_flipped: bits & 16 != 0,
                gamma_flipped: bits & 32 != 0,
            })
            .collect();
        all.sort_by_key(|c| c.changes());
        all
    }

    fn changes(&self) -> usize {
        [
            self.tilt_swapped,
            self.eta_flipped,
            self.mu_flipped,
            self.table_swapped,
            self.beta_flipped,
            self.gamma_flipped,
        ]
        .iter()
        .filter(|c| **c)
        .count()
    }

    /// The observations read in this convention.
    pub fn apply(&self, observations: &[InclinometerObservation]) -> Vec<InclinometerObservation> {
        let sign = |flipped: bool| if flipped { -1.0 } else { 1.0 };
        observations
            .iter()
            .map(|o| {
                let (eta, mu) = if self.tilt_swapped {
                    (o.tilt.mu, o.tilt.eta)
                } else {
                    (o.tilt.eta, o.tilt.mu)
                };
                let (beta, gamma) = if self.table_swapped {
                    (o.table.gamma, o.table.beta)
                } else {
                    (o.table.beta, o.table.gamma)
                };
                let mut out = *o;
                out.tilt = Tilt {
                    eta: sign(self.eta_flipped) * eta,
                    mu: sign(self.mu_flipped) * mu,
                };
                out.table.beta = sign(self.beta_flipped) * beta;
                out.table.gamma = sign(self.gamma_flipped) * gamma;
                out
            })
            .collect()
    }
}

impl std::fmt::Display for Convention {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<&str> = [
            (self.tilt_swapped, "the inclinometer's η and μ swapped"),
            (self.eta_flipped, "η's sign flipped"),
            (self.mu_flipped, "μ's sign flipped"),
            (self.table_swapped, "the table's β and γ swapped"),
            (self.beta_flipped, "β's sign flipped"),
            (self.gamma_flipped, "γ's sign flipped"),
        ]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, text)| *text)
        .collect();
        write!(f, "{}", parts.join(", "))
    }
}

/// ∂(η, μ)/∂ω of the modelled tilt at `up = exp(ω) · i_from_r · r_g` (ω = 0):
/// η = asin(up_x), μ = asin(up_y) for a unit up ([G] Eq. 4), ∂up/∂ω = −[up]×.
fn tilt_jacobian(up: &Vector3<f64>) -> SMatrix<f64, 2, 3> {
    let d_up = -up.cross_matrix();
    let scale_eta = 1.0 / libm::sqrt((1.0 - up.x * up.x).max(f64::MIN_POSITIVE));
    let scale_mu = 1.0 / libm::sqrt((1.0 - up.y * up.y).max(f64::MIN_POSITIVE));
    let mut j = SMatrix::<f64, 2, 3>::zeros();
    j.row_mut(0).copy_from(&(d_up.row(0) * scale_eta));
    j.row_mut(1).copy_from(&(d_up.row(1) * scale_mu));
    j
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::Sweep;
    use proptest::prelude::*;
    use tscal_core::so3;
    use tscal_core::table::TableAngles;

    /// The paper's inclinometer sweep: β, γ in −10°…10° by 5°, read from an inclinometer at
    /// `i_from_r`, optionally with a deterministic per-position tilt offset.
    fn sweep(
        i_from_r: &Matrix3<f64>,
        offset: impl Fn(usize) -> (f64, f64),
    ) -> Vec<InclinometerObservation> {
        let mut out = Vec::new();
        for j in 0..5 {
            for k in 0..5 {
                let (beta, gamma) = (
                    (-10.0 + 5.0 * j as f64).to_radians(),
                    (-10.0 + 5.0 * k as f64).to_radians(),
                );
                let index = out.len();
                let tilt = tilt_from_up(&(i_from_r * up_in_r(beta, gamma))).unwrap();
                let (de, dm) = offset(index);
                out.push(InclinometerObservation {
                    id: PositionId {
                        sweep: Sweep::Inclinometer,
                        index,
                    },
                    samples: 1,
                    table: TableAngles {
                        alpha: 0.0,
                        beta,
                        gamma,
                    },
                    tilt: Tilt {
                        eta: tilt.eta + de,
                        mu: tilt.mu + dm,
                    },
                });
            }
        }
        out
    }

    proptest! {
        /// Noise-free readings give back i_from_r to rounding with zero residuals.
        #[test]
        fn noise_free_sweep_recovers_the_rotation(rot in proptest::array::uniform3(-0.05f64..0.05)) {
            let truth = so3::exp(&Vector3::from(rot));
            let fit = calibrate_inclinometer(&sweep(&truth, |_| (0.0, 0.0)), Inclinometer::PAPER).unwrap();
            prop_assert!(so3::angle_between(&fit.i_from_r, &truth) < 1e-12);
            prop_assert!(fit.rms_axis_rad < 1e-13 && fit.rms_angle_rad < 1e-13);
        }
    }

    /// With alternating ±e offsets the residual RMS is close to e and σ of the rotation is of
    /// the order of e / √n.
    #[test]
    fn residuals_and_sigma_scale_with_the_reading_error() {
        let e = 0.0025f64.to_radians();
        let obs = sweep(&Matrix3::identity(), |i| {
            if i % 2 == 0 { (e, -e) } else { (-e, e) }
        });
        let fit = calibrate_inclinometer(&obs, Inclinometer::PAPER).unwrap();
        assert!(
            (fit.rms_axis_rad / e - 1.0).abs() < 0.1,
            "rms {}",
            fit.rms_axis_rad / e
        );
        let sigma = fit.covariance[(0, 0)].sqrt();
        assert!(
            sigma > 0.1 * e / 5.0 && sigma < 10.0 * e / 5.0,
            "sigma {sigma}"
        );
    }

    #[test]
    fn a_sweep_that_never_tilts_is_refused() {
        let mut obs = sweep(&Matrix3::identity(), |_| (0.0, 0.0));
        for o in &mut obs {
            o.table.beta = 0.0;
            o.table.gamma = 0.0;
            o.tilt = Tilt { eta: 0.0, mu: 0.0 };
        }
        assert!(matches!(
            calibrate_inclinometer(&obs, Inclinometer::PAPER),
            Err(InclinometerFitError::Degenerate(_))
        ));
    }

    #[test]
    fn an_out_of_range_reading_names_its_position() {
        let mut obs = sweep(&Matrix3::identity(), |_| (0.0, 0.0));
        obs[7].tilt.eta = 0.5;
        let err = calibrate_inclinometer(&obs, Inclinometer::PAPER).unwrap_err();
        assert!(
            err.to_string().starts_with("inclinometer position 7"),
            "{err}"
        );
    }
}
