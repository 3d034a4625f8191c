//! The integrated calibration of the TS-attitude sensor ([G] §3): the imaging model by LM
//! (Eqs. 11–14), the inclinometer by Procrustes (Eqs. 15–20), and their combination (Eq. 21).
//!
//! Steps:
//! 1. refuse data that cannot determine the parameters (too few positions, a sweep that varies
//!    only one axis);
//! 2. a closed-form start ([`super::initial`]): ideal intrinsics, φ and `c_from_r` from the
//!    back-projected beams; a mirrored readout is detected here;
//! 3. LM on the pixel residuals; then, unless outliers are kept, a Huber-robust LM from there,
//!    rejection of the positions the robust fit flags as gross errors, and a final plain LM on
//!    the rest, whose `s² (JᵀJ)⁻¹` is the reported covariance (so the σ are those of an
//!    ordinary least-squares fit on the accepted positions);
//! 4. the fit is judged against the stated spot noise: residuals far above it, or many
//!    rejected positions, mean a wrong model (a sign convention, the beam correction) and the
//!    calibration says so;
//! 5. `i_from_r` from the inclinometer sweep and `c_from_i = c_from_r · i_from_rᵀ`.

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, UnprojectError};
use tscal_core::inclinometer::Inclinometer;
use tscal_core::so3;

use tscal_lm::{self as lm, CovarianceError, Loss, Robust, SolveError};

use super::beam::BeamCorrection;
use super::imaging::{ImagingParams, ImagingPoint, TANGENT_DIM};
use super::imaging_problem::ImagingProblem;
use super::inclinometer::{InclinometerFit, InclinometerFitError, calibrate_inclinometer};
use super::initial::{Start, StartError, closed_form_start};
use super::run::{CalibrationRun, PositionId};
use tscal_dataset::calibration::CalibrationFile;

/// How gross spot errors are treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Outliers {
    /// Robust fit (Huber), reject the positions it flags, refit the rest (default).
    #[default]
    Reject,
    /// Plain least squares on every position.
    Keep,
}

/// Options of [`calibrate`]. The default is the paper's method with gross-error rejection; build
/// others from it with the `with_*` methods (the struct may gain fields), e.g.
/// `CalibrationOptions::default().with_outliers(Outliers::Keep)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct CalibrationOptions {
    /// Beam correction from the station's readings; [`BeamCorrection::Off`] only for the test
    /// that shows the fit then fails.
    pub beam_correction: BeamCorrection,
    /// Gross-error handling.
    pub outliers: Outliers,
}

impl CalibrationOptions {
    /// Sets [`beam_correction`](Self::beam_correction): whether the beam is corrected with the
    /// station's readings ([G] Eq. 11).
    #[must_use]
    pub fn with_beam_correction(mut self, beam_correction: BeamCorrection) -> Self {
        self.beam_correction = beam_correction;
        self
    }

    /// Sets [`outliers`](Self::outliers): whether gross spot errors are rejected by a robust fit
    /// or kept in a plain least-squares fit.
    #[must_use]
    pub fn with_outliers(mut self, outliers: Outliers) -> Self {
        self.outliers = outliers;
        self
    }
}

/// Huber scale, in units of the expected block norm σ√2 of a spot residual.
const HUBER_SCALE: f64 = 2.0;
/// Block norm beyond which a position is rejected as a gross error, in units of σ√2
/// (P(‖r‖ > 5σ√2) = e⁻²⁵ for a clean 2-D Gaussian spot: no clean position is ever rejected).
const REJECT_NORM: f64 = 5.0;
/// The fit is bad when the residual variance exceeds the one the stated spot σ explains by more
/// than this many standard deviations of its χ² distribution, `s²/σ² > 1 + k √(2/dof)`: with
/// 406 degrees of freedom (the paper's sweep) an RMS 19 % above the expected one ([G]'s 0.23 px
/// is √2 · 0.164 px). A clean fit exceeds it with probability ~1e-9.
const BAD_FIT_CHI2_SIGMAS: f64 = 6.0;
/// The fit is bad when the fitted camera mounting is further than this from the design's
/// nominal mounting, rad (10°: a third of the field of view). A flipped sign of β, for one, is
/// fitted perfectly by a beam from behind (φ + 180°) and a camera turned half round.
const MAX_MOUNTING_DEVIATION_RAD: f64 = 10.0 * core::f64::consts::PI / 180.0;
/// Spot σ used where the stated one is 0 (noise-free simulated data), px: it sets the robust
/// loss's scale and the expected RMS, which must be positive.
const NOISE_FREE_SPOT_SIGMA_PX: f64 = 1e-6;
/// The fit is bad when more than this share of the positions is rejected: then it is the model,
/// not the spots, that is wrong.
const BAD_FIT_REJECTED_SHARE: f64 = 0.1;
/// Fewest distinct values of α and of β in the imaging sweep (two fix a direction; β must vary
/// to separate φ from the camera's yaw, α to separate u0 from the camera's yaw).
const MIN_DISTINCT_ANGLES: usize = 2;
/// Table readings closer than this count as the same angle, rad (≈ 0.2″).
const SAME_ANGLE_RAD: f64 = 1e-6;

/// Why a run could not be calibrated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// Fewer imaging positions than unknowns: the imaging model is not determined.
    #[error(
        "the imaging sweep has {count} positions, fewer than the {params} parameters of the imaging model"
    )]
    TooFewPositions {
        /// Positions given.
        count: usize,
        /// Parameters to determine.
        params: usize,
    },
    /// The imaging sweep moves only one table axis: φ, the camera's yaw and u0 (α fixed) or the
    /// camera's tilt and v0 (β fixed) cannot be told apart.
    #[error(
        "the imaging sweep varies only {varied}: {fixed} takes {distinct} distinct value(s); both α and β must vary"
    )]
    SweepVariesOneAxis {
        /// The axis that varies (or "neither axis").
        varied: &'static str,
        /// The axis that does not.
        fixed: &'static str,
        /// Its number of distinct values.
        distinct: usize,
    },
    /// No closed-form start (degenerate beams, or a mirrored readout).
    #[error(transparent)]
    Start(#[from] StartError),
    /// The LM could not start (the model cannot be evaluated at the start).
    #[error("the imaging fit could not start: {0}")]
    Solve(#[from] SolveError),
    /// The data leave some parameters undetermined (rank-deficient Jacobian), named in the
    /// message.
    #[error("imaging calibration: {0}")]
    Undeterminable(CovarianceError),
    /// A measured spot cannot be back-projected with the calibrated intrinsics (it lies beyond
    /// the calibrated distortion's invertible radius).
    #[error("{id}: the spot cannot be back-projected with the calibrated intrinsics: {source}")]
    Unproject {
        /// The position.
        id: PositionId,
        /// The camera model's reason.
        source: UnprojectError,
    },
    /// The inclinometer calibration failed.
    #[error("inclinometer calibration: {0}")]
    Inclinometer(#[from] InclinometerFitError),
}

/// The calibrated parameters: what the sensor needs ([G] Table 1) and what links it to the
/// bench (φ, Hz₀, `c_from_r`, `i_from_r`) for the verification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationParams {
    /// Camera intrinsics ([G] Eqs. 1–3).
    pub intrinsics: Intrinsics,
    /// Inclinometer to camera ([G] Eq. 21).
    pub c_from_i: Matrix3<f64>,
    /// Table internal frame to camera ([G] Eq. 13).
    pub c_from_r: Matrix3<f64>,
    /// Table internal frame to inclinometer ([G] Eq. 20).
    pub i_from_r: Matrix3<f64>,
    /// Beam yaw in `base` at the default pose, rad ([G] Eq. 11).
    pub phi_rad: f64,
    /// The station's Hz at the default pose, rad (θ₀ = φ − Hz₀ links `t` and `base`).
    pub hz0_rad: f64,
}

/// One position's spot residual at the solution.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SpotResidual {
    /// The position.
    pub id: PositionId,
    /// The measured spot, px.
    pub u_px: f64,
    /// The measured spot, px.
    pub v_px: f64,
    /// Measured − modelled u, px.
    pub du_px: f64,
    /// Measured − modelled v, px.
    pub dv_px: f64,
    /// Angle between the back-projected spot and the modelled beam, degrees.
    pub angle_deg: f64,
    /// Rejected as a gross error (not used in the final fit).
    pub rejected: bool,
}

impl SpotResidual {
    /// The residual's length, px.
    pub fn norm_px(&self) -> f64 {
        libm::hypot(self.du_px, self.dv_px)
    }
}

/// The χ² test of the spot residuals against the stated spot noise: the normalised residual
/// variance `s²/σ²` (χ²/dof), which is 1 ± √(2/dof) when the model describes the data.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ChiSquareTest {
    /// Degrees of freedom of the final fit (2 × accepted positions − parameters).
    pub dof: usize,
    /// `s²/σ²` with `s²` the final fit's residual variance and σ the stated spot σ per axis.
    pub variance_ratio: f64,
    /// How many standard deviations `√(2/dof)` of its distribution the ratio lies above 1.
    pub sigmas_above_noise: f64,
    /// The ratio above which the fit is bad, `1 + k √(2/dof)`.
    pub bad_above: f64,
}

impl ChiSquareTest {
    /// The test of a fit with residual RMS `rms_px` over `dof` degrees of freedom, where the
    /// stated noise explains `expected_rms_px`.
    fn new(rms_px: f64, expected_rms_px: f64, dof: usize) -> Self {
        let variance_ratio = (rms_px / expected_rms_px).powi(2);
        let spread = libm::sqrt(2.0 / dof.max(1) as f64);
        Self {
            dof,
            variance_ratio,
            sigmas_above_noise: (variance_ratio - 1.0) / spread,
            bad_above: 1.0 + BAD_FIT_CHI2_SIGMAS * spread,
        }
    }

    /// Whether the residuals exceed what the stated noise explains.
    pub fn failed(&self) -> bool {
        self.variance_ratio > self.bad_above
    }
}

/// The verdict on a fit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitQuality {
    /// Whether the fit is consistent with the stated noise.
    pub good: bool,
    /// The χ² test of the spot residuals (one of the verdict's criteria).
    pub chi_square: ChiSquareTest,
    /// The reasons it is not, one sentence each (empty when good).
    pub problems: Vec<String>,
}

/// The imaging fit: estimate, covariance, residuals, how the LM ended.
#[derive(Debug, Clone)]
pub struct ImagingFit {
    /// The imaging parameters at the final LM solution ([G] Eqs. 11–14).
    pub params: ImagingParams,
    /// The closed-form start.
    pub start: ImagingParams,
    /// RMS beam angle of the start, rad.
    pub start_rms_angle_rad: f64,
    /// Covariance of the tangent coordinates ([`PARAM_NAMES`] order), from the final fit.
    pub covariance: lm::Covariance,
    /// Every position's residual at the estimate, rejected ones included, in sweep order.
    pub residuals: Vec<SpotResidual>,
    /// RMS residual distance over the accepted positions, px ([G] §4's "0.23 pixel").
    pub rms_px: f64,
    /// RMS residual angle over the accepted positions, rad ([G] §4's "0.0059°").
    pub rms_angle_rad: f64,
    /// RMS expected from the stated spot σ, `σ √(2 − n/N)`, px.
    pub expected_rms_px: f64,
    /// Why the final LM stopped.
    pub termination: lm::Termination,
    /// LM iterations over all stages.
    pub iterations: usize,
}

/// A calibration: the parameters and everything the report states about them.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The calibrated parameters: the sensor's ([G] Table 1) and the bench link.
    pub params: CalibrationParams,
    /// The inclinometer's range, rad (from the dataset).
    pub inclinometer_range_rad: f64,
    /// The imaging model's LM fit, with its covariance and residuals ([G] Eqs. 11–14).
    pub imaging: ImagingFit,
    /// `i_from_r` by Procrustes from the inclinometer sweep ([G] Eqs. 15–20).
    pub inclinometer: InclinometerFit,
    /// Covariance of the left rotation vector of `c_from_i`, rad²:
    /// `cov(c_from_r) + c_from_i · cov(i_from_r) · c_from_iᵀ` (the two fits are independent).
    pub c_from_i_covariance: Matrix3<f64>,
    /// Whether the imaging fit is consistent with the stated spot noise, and if not, why.
    pub quality: FitQuality,
}

/// Calibrates a run ([G] §3, see the module's doc).
pub fn calibrate(
    run: &CalibrationRun,
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    check_imaging_sweep(run)?;
    let (points, start) = imaging_start(run, options.beam_correction)?;
    let spot_sigma_px = run.accuracy.spot_sigma_px.max(NOISE_FREE_SPOT_SIGMA_PX);
    let sigma_block = spot_sigma_px * core::f64::consts::SQRT_2;

    let plain = lm::Options::default();
    let mut fit = lm::solve(&ImagingProblem { points: &points }, start.params, &plain)?;
    let mut iterations = fit.iterations;
    let mut rejected = vec![false; points.len()];
    if options.outliers == Outliers::Reject {
        let robust_options = lm::Options::default()
            .with_robust(Some(
                Robust::new(Loss::Huber, HUBER_SCALE * sigma_block)
                    .with_reject_norm(REJECT_NORM * sigma_block),
            ))
            .with_covariance(false);
        let robust = lm::solve(
            &ImagingProblem { points: &points },
            fit.params,
            &robust_options,
        )?;
        iterations += robust.iterations;
        if let Some(report) = &robust.robust {
            for block in report.rejected() {
                rejected[block.block] = true;
            }
        }
        let kept: Vec<ImagingPoint> = points
            .iter()
            .zip(&rejected)
            .filter(|(_, r)| !**r)
            .map(|(p, _)| *p)
            .collect();
        fit = lm::solve(&ImagingProblem { points: &kept }, robust.params, &plain)?;
        iterations += fit.iterations;
    }
    let covariance = fit
        .covariance
        .clone()
        .map_err(CalibrationError::Undeterminable)?;
    let params = fit.params;

    let residuals = spot_residuals(&points, &params, &rejected)?;
    let accepted: Vec<&SpotResidual> = residuals.iter().filter(|r| !r.rejected).collect();
    let n_accepted = accepted.len() as f64;
    let rms_px = accepted_rms_px(&residuals);
    let rms_angle_rad = libm::sqrt(
        accepted
            .iter()
            .map(|r| r.angle_deg.to_radians().powi(2))
            .sum::<f64>()
            / n_accepted,
    );
    let expected_rms_px =
        spot_sigma_px * libm::sqrt((2.0 - TANGENT_DIM as f64 / n_accepted).max(0.0));
    let imaging = ImagingFit {
        params,
        start: start.params,
        start_rms_angle_rad: start.rms_angle_rad,
        covariance,
        residuals,
        rms_px,
        rms_angle_rad,
        expected_rms_px,
        termination: fit.termination.clone(),
        iterations,
    };
    let quality = judge(&imaging, &rejected, &run.design.nominal_c_from_r);

    let inclinometer = calibrate_inclinometer(
        &run.inclinometer,
        Inclinometer {
            range_rad: run.design.inclinometer_range_rad,
        },
    )?;
    let c_from_i = params.c_from_r * inclinometer.i_from_r.transpose();
    let cov_c_from_r = rotation_block(&imaging.covariance);
    let c_from_i_covariance =
        cov_c_from_r + c_from_i * inclinometer.covariance * c_from_i.transpose();
    Ok(Calibration {
        params: CalibrationParams {
            intrinsics: params.intrinsics,
            c_from_i,
            c_from_r: params.c_from_r,
            i_from_r: inclinometer.i_from_r,
            phi_rad: params.phi,
            hz0_rad: run.station_at_default.hz,
        },
        inclinometer_range_rad: run.design.inclinometer_range_rad,
        imaging,
        inclinometer,
        c_from_i_covariance,
        quality,
    })
}

/// The imaging positions of `run` as the LM sees them (the beam corrected by `correction`, the
/// deviations taken from the default pose's reading) and the closed-form start from them.
pub(crate) fn imaging_start(
    run: &CalibrationRun,
    correction: BeamCorrection,
) -> Result<(Vec<ImagingPoint>, Start), CalibrationError> {
    let hz0 = run.station_at_default.hz;
    let points: Vec<ImagingPoint> = run
        .imaging
        .iter()
        .map(|o| ImagingPoint::new(o, hz0, correction))
        .collect();
    let start = closed_form_start(
        &points,
        run.design.ideal_intrinsics(),
        &run.design.nominal_c_from_r,
    )?;
    Ok((points, start))
}

/// Refuses imaging sweeps that cannot determine the model (before any fitting).
fn check_imaging_sweep(run: &CalibrationRun) -> Result<(), CalibrationError> {
    if run.imaging.len() < TANGENT_DIM {
        return Err(CalibrationError::TooFewPositions {
            count: run.imaging.len(),
            params: TANGENT_DIM,
        });
    }
    let distinct = |values: Vec<f64>| {
        let mut values = values;
        values.sort_by(f64::total_cmp);
        values.dedup_by(|a, b| (*a - *b).abs() < SAME_ANGLE_RAD);
        values.len()
    };
    let alphas = distinct(run.imaging.iter().map(|o| o.table.alpha).collect());
    let betas = distinct(run.imaging.iter().map(|o| o.table.beta).collect());
    match (alphas >= MIN_DISTINCT_ANGLES, betas >= MIN_DISTINCT_ANGLES) {
        (true, true) => Ok(()),
        (true, false) => Err(CalibrationError::SweepVariesOneAxis {
            varied: "α",
            fixed: "β",
            distinct: betas,
        }),
        (false, true) => Err(CalibrationError::SweepVariesOneAxis {
            varied: "β",
            fixed: "α",
            distinct: alphas,
        }),
        (false, false) => Err(CalibrationError::SweepVariesOneAxis {
            varied: "neither axis",
            fixed: "α",
            distinct: alphas,
        }),
    }
}

/// The spot residuals of `run`'s imaging positions under a stored calibration, without
/// refitting: its intrinsics, `c_from_r` and link (φ, Hz₀) in the model of [G] Eqs. 11–14, the
/// positions the file records as rejected marked so. How well a calibration explains a dataset
/// (its own, or a later one of the same sensor on the same bench).
pub fn residuals_under(
    run: &CalibrationRun,
    file: &CalibrationFile,
) -> Result<Vec<SpotResidual>, CalibrationError> {
    let hz0 = file.bench.hz0_deg.to_radians();
    let points: Vec<ImagingPoint> = run
        .imaging
        .iter()
        .map(|o| ImagingPoint::new(o, hz0, BeamCorrection::FromStation))
        .collect();
    let params = ImagingParams {
        phi: file.bench.phi_deg.to_radians(),
        c_from_r: file.bench.c_from_r.to_matrix(),
        intrinsics: file.intrinsics.to_intrinsics(),
    };
    let rejected: Vec<bool> = run
        .imaging
        .iter()
        .map(|o| file.fit.imaging_rejected.contains(&o.id.index))
        .collect();
    spot_residuals(&points, &params, &rejected)
}

/// The RMS residual distance over the accepted positions, px (0 when none is accepted).
pub fn accepted_rms_px(residuals: &[SpotResidual]) -> f64 {
    let accepted: Vec<f64> = residuals
        .iter()
        .filter(|r| !r.rejected)
        .map(|r| r.norm_px().powi(2))
        .collect();
    if accepted.is_empty() {
        return 0.0;
    }
    libm::sqrt(accepted.iter().sum::<f64>() / accepted.len() as f64)
}

/// Residuals in px and degrees at `params` for every position.
fn spot_residuals(
    points: &[ImagingPoint],
    params: &ImagingParams,
    rejected: &[bool],
) -> Result<Vec<SpotResidual>, CalibrationError> {
    points
        .iter()
        .zip(rejected)
        .map(|(point, &rejected)| {
            let modelled_beam = point.beam_in_cam(params);
            let measured_beam = params.intrinsics.unproject(point.spot).map_err(|source| {
                CalibrationError::Unproject {
                    id: point.id,
                    source,
                }
            })?;
            let (residual, _) =
                point
                    .residual_with_jacobian(params)
                    .map_err(|_| CalibrationError::Unproject {
                        id: point.id,
                        source: UnprojectError::NotFinite,
                    })?;
            Ok(SpotResidual {
                id: point.id,
                u_px: point.spot.u,
                v_px: point.spot.v,
                du_px: residual[0],
                dv_px: residual[1],
                angle_deg: angle_between(&measured_beam, &modelled_beam).to_degrees(),
                rejected,
            })
        })
        .collect()
}

/// The angle between two non-zero vectors, rad (atan2 form: accurate at small angles).
pub(crate) fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    libm::atan2(a.cross(b).norm(), a.dot(b))
}

/// The 3 × 3 covariance block of `c_from_r`'s rotation vector.
fn rotation_block(covariance: &lm::Covariance) -> Matrix3<f64> {
    Matrix3::from_fn(|j, k| covariance.matrix[(1 + j, 1 + k)])
}

/// Judges the fit against the stated noise (see [`BAD_FIT_CHI2_SIGMAS`],
/// [`MAX_MOUNTING_DEVIATION_RAD`], [`BAD_FIT_REJECTED_SHARE`]).
fn judge(imaging: &ImagingFit, rejected: &[bool], nominal_c_from_r: &Matrix3<f64>) -> FitQuality {
    let mut problems = Vec::new();
    let chi_square = ChiSquareTest::new(
        imaging.rms_px,
        imaging.expected_rms_px,
        imaging.covariance.dof,
    );
    if chi_square.failed() {
        problems.push(format!(
            "the spot residual RMS {:.3} px is {:.2}× the {:.3} px the stated spot noise explains \
             (χ²/dof {:.2}, {:.0} standard deviations above the noise's 1 over {} degrees of \
             freedom): the model does not describe the data (beam correction, a sign convention \
             of the table or station angles, or the stated noise)",
            imaging.rms_px,
            imaging.rms_px / imaging.expected_rms_px,
            imaging.expected_rms_px,
            chi_square.variance_ratio,
            chi_square.sigmas_above_noise,
            chi_square.dof
        ));
    }
    let mounting_deviation = so3::angle_between(&imaging.params.c_from_r, nominal_c_from_r);
    if mounting_deviation > MAX_MOUNTING_DEVIATION_RAD {
        problems.push(format!(
            "the fitted camera mounting c_from_r is {:.1}° from the nominal one (φ = {:.1}°): \
             a sign convention of the table angles (β), or the dataset's nominal mounting, is wrong",
            mounting_deviation.to_degrees(),
            imaging.params.phi.to_degrees()
        ));
    }
    let n_rejected = rejected.iter().filter(|r| **r).count();
    if n_rejected as f64 > BAD_FIT_REJECTED_SHARE * rejected.len() as f64 {
        problems.push(format!(
            "{n_rejected} of {} positions were rejected as gross errors: the model, not the spots, is wrong",
            rejected.len()
        ));
    }
    if !imaging.termination.converged() {
        problems.push(format!(
            "the imaging fit did not converge: {:?}",
            imaging.termination
        ));
    }
    FitQuality {
        good: problems.is_empty(),
        chi_square,
        problems,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testbench::{Noise, Truth, paper_run};
    use tscal_core::so3;

    fn relative_error(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1.0)
    }

    /// Noise-free data: every parameter to 1e-9 relative (DESIGN §4).
    #[test]
    fn noise_free_run_recovers_every_parameter() {
        let truth = Truth::paper();
        let run = paper_run(&truth, &mut Noise::none());
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        let got = cal.params;
        let want = truth.sensor(run.station_at_default.hz);
        for (g, w) in got
            .intrinsics
            .to_array()
            .iter()
            .zip(want.intrinsics.to_array())
        {
            assert!(relative_error(*g, w) < 1e-9, "intrinsic {g} vs {w}");
        }
        assert!((got.phi_rad - want.phi_rad).abs() < 1e-9);
        assert!(so3::angle_between(&got.c_from_r, &want.c_from_r) < 1e-9);
        assert!(so3::angle_between(&got.i_from_r, &want.i_from_r) < 1e-9);
        assert!(so3::angle_between(&got.c_from_i, &want.c_from_i) < 1e-9);
        assert!(cal.imaging.rms_px < 1e-9, "rms {}", cal.imaging.rms_px);
        assert!(cal.imaging.residuals.iter().all(|r| !r.rejected));
    }

    /// At the paper's noise the residual RMS is what the noise explains and the fit is judged good.
    #[test]
    fn paper_noise_gives_the_paper_residual() {
        let truth = Truth::paper();
        let run = paper_run(&truth, &mut Noise::new(7, 0.164, 0.0025f64.to_radians()));
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        assert!(cal.quality.good, "{:?}", cal.quality);
        assert!(
            (0.21..0.25).contains(&cal.imaging.rms_px),
            "rms {}",
            cal.imaging.rms_px
        );
        let err = cal.imaging.params.difference(&truth.imaging);
        for (j, (e, s)) in err.iter().zip(&cal.imaging.covariance.std_dev).enumerate() {
            assert!(
                e.abs() < 4.0 * s,
                "{}: error {e} sigma {s}",
                crate::imaging::PARAM_NAMES[j]
            );
        }
    }

    /// Without the beam correction the residuals rise above what the spot noise explains and
    /// the verdict says so.
    #[test]
    fn beam_correction_off_is_a_bad_fit() {
        let run = paper_run(&Truth::paper(), &mut Noise::new(3, 0.164, 0.0));
        let options = CalibrationOptions {
            beam_correction: BeamCorrection::Off,
            ..Default::default()
        };
        let cal = calibrate(&run, &options).unwrap();
        assert_bad_fit(&cal);
    }

    /// The χ² test of the verdict, not a fixed ratio: how far the RMS rises depends on the
    /// lever arm (the e2e tests print it for the simulator's bench).
    fn assert_bad_fit(cal: &Calibration) {
        assert!(
            cal.imaging.rms_px > cal.imaging.expected_rms_px,
            "rms {}",
            cal.imaging.rms_px
        );
        assert!(!cal.quality.good, "rms {}", cal.imaging.rms_px);
    }

    /// A flipped sign of the station's horizontal deviation (Hz read counter-clockwise) is a
    /// bad fit.
    #[test]
    fn flipped_hz_sign_is_a_bad_fit() {
        let mut run = paper_run(&Truth::paper(), &mut Noise::new(4, 0.164, 0.0));
        let hz0 = run.station_at_default.hz;
        for o in &mut run.imaging {
            o.station.hz = 2.0 * hz0 - o.station.hz;
        }
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        assert_bad_fit(&cal);
    }

    /// A flipped sign of α (the table's yaw read the other way) mirrors the spots: refused.
    #[test]
    fn flipped_alpha_sign_is_refused() {
        let mut run = paper_run(&Truth::paper(), &mut Noise::new(5, 0.164, 0.0));
        for o in &mut run.imaging {
            o.table.alpha = -o.table.alpha;
        }
        match calibrate(&run, &CalibrationOptions::default()) {
            Err(CalibrationError::Start(
                StartError::MirroredReadout { .. } | StartError::NoMountingNearNominal { .. },
            )) => {}
            Ok(cal) => assert!(
                !cal.quality.good,
                "a flipped α fitted: rms {}",
                cal.imaging.rms_px
            ),
            Err(e) => panic!("unexpected error {e}"),
        }
    }

    /// A mirrored readout (u reversed) is detected and reported as such.
    #[test]
    fn mirrored_readout_is_detected() {
        let mut run = paper_run(&Truth::paper(), &mut Noise::new(6, 0.164, 0.0));
        for o in &mut run.imaging {
            o.spot.u = 1280.0 - o.spot.u;
        }
        let err = calibrate(&run, &CalibrationOptions::default()).unwrap_err();
        assert!(
            matches!(
                err,
                CalibrationError::Start(
                    StartError::MirroredReadout { .. } | StartError::NoMountingNearNominal { .. }
                )
            ),
            "{err}"
        );
    }

    #[test]
    fn too_few_positions_are_refused() {
        let mut run = paper_run(&Truth::paper(), &mut Noise::none());
        run.imaging.truncate(9);
        let err = calibrate(&run, &CalibrationOptions::default()).unwrap_err();
        assert_eq!(
            err,
            CalibrationError::TooFewPositions {
                count: 9,
                params: 10
            }
        );
    }

    #[test]
    fn a_sweep_varying_only_alpha_is_refused() {
        let mut run = paper_run(&Truth::paper(), &mut Noise::none());
        run.imaging.retain(|o| o.table.beta.abs() < 1e-9);
        let err = calibrate(&run, &CalibrationOptions::default()).unwrap_err();
        assert!(
            matches!(
                err,
                CalibrationError::SweepVariesOneAxis { varied: "α", .. }
            ),
            "{err}"
        );
    }

    /// Gross errors on 3 % of the spots are rejected and named; the rest of the fit is clean.
    #[test]
    fn gross_errors_are_rejected_and_named() {
        let truth = Truth::paper();
        let mut run = paper_run(&truth, &mut Noise::new(8, 0.164, 0.0));
        let bad = [3usize, 40, 77, 101, 150, 199];
        for (k, &i) in bad.iter().enumerate() {
            run.imaging[i].spot.u += 20.0 + 5.0 * k as f64;
            run.imaging[i].spot.v -= 30.0;
        }
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        let rejected: Vec<usize> = cal
            .imaging
            .residuals
            .iter()
            .filter(|r| r.rejected)
            .map(|r| r.id.index)
            .collect();
        assert_eq!(rejected, bad);
        assert!(cal.quality.good, "{:?}", cal.quality);
        assert!(
            (0.2..0.26).contains(&cal.imaging.rms_px),
            "rms {}",
            cal.imaging.rms_px
        );
    }
}
