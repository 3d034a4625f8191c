//! The integrated calibration of the TS-attitude sensor ([G] §3): the imaging model by LM
//! (Eqs. 11–14), the inclinometer by Procrustes (Eqs. 15–20), and their combination (Eq. 21).
//!
//! Steps:
//! 1. refuse data that cannot determine the parameters (too few positions, a sweep whose
//!    *commanded* angles vary only one axis);
//! 2. a closed-form start ([`super::initial`]): ideal intrinsics, φ and `c_from_r` from the
//!    back-projected beams over every proper rotation (no nominal mounting needed); a mirrored
//!    readout is detected here;
//! 3. LM on the pixel residuals (each weighted by √samples); then, unless outliers are kept, a
//!    Huber-robust LM from there, rejection of the positions the robust fit flags as gross
//!    errors, and a final plain LM on the rest, whose `s² (JᵀJ)⁻¹` is the reported covariance
//!    (so the σ are those of an ordinary least-squares fit on the accepted positions). A robust
//!    step that rejects most positions stops and names the likely causes;
//! 4. `i_from_r` from the inclinometer sweep and `c_from_i = c_from_r · i_from_rᵀ`;
//! 5. one verdict over both fits ([`super::verdict`]): two-sided χ² tests against the stated σ,
//!    the likely cause of a failure, and the predicted attitude accuracy over the sweeps'
//!    working range ([`super::accuracy`]).

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, UnprojectError};
use tscal_core::inclinometer::Inclinometer;
use tscal_core::so3;

use tscal_lm::{self as lm, CovarianceError, Loss, Robust, SolveError};

use super::accuracy::{self, AttitudeAccuracy, ParamCovariance, SensorState};
use super::beam::BeamCorrection;
use super::chi_square::ChiSquareTest;
use super::imaging::{ImagingParams, ImagingPoint, TANGENT_DIM};
use super::imaging_problem::ImagingProblem;
use super::inclinometer::{
    Convention, InclinometerFit, InclinometerFitError, calibrate_inclinometer,
};
use super::initial::{Start, StartError, closed_form_start};
use super::run::{CalibrationRun, ImagingObservation, PositionId};
use super::verdict::{Cause, Verdict, Warning};
use tscal_dataset::calibration::{CalibrationFile, MIN_OBSERVATION_SIGMA_RAD};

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
/// False-alarm probability of each fit's two-sided χ² test (half in each tail).
pub const CHI_SQUARE_LEVEL: f64 = 0.001;
/// A fitted mounting further than this from the dataset's nominal one is worth a warning, rad
/// (10°: a third of the field of view); a flipped sign of β is fitted perfectly by a beam from
/// behind (φ + 180°) and a camera turned half round, which is told from a sensor really
/// mounted so by the nominal mounting.
const MAX_MOUNTING_DEVIATION_RAD: f64 = 10.0 * core::f64::consts::PI / 180.0;
/// Spot σ used where the stated one is 0 (noise-free simulated data), px: it sets the robust
/// loss's scale and the expected RMS, which must be positive.
const NOISE_FREE_SPOT_SIGMA_PX: f64 = 1e-6;
/// The same for the inclinometer, rad.
const NOISE_FREE_TILT_SIGMA_RAD: f64 = 1e-9;
/// The fit is bad when more than this share of the positions is rejected: then it is the model,
/// not the spots, that is wrong.
const BAD_FIT_REJECTED_SHARE: f64 = 0.1;
/// The robust step stops the calibration when it rejects more than this share.
const STOP_REJECTED_SHARE: f64 = 0.5;
/// Fewest distinct commanded values of α and of β in the imaging sweep (two fix a direction; β
/// must vary to separate φ from the camera's yaw, α to separate u0 from the camera's yaw).
const MIN_DISTINCT_ANGLES: usize = 2;
/// Commanded angles closer than this count as the same angle, rad (≈ 0.2″).
const SAME_ANGLE_RAD: f64 = 1e-6;
/// The predicted attitude σ may exceed the noise floor by this factor before the sweep is
/// called too narrow.
const NARROW_SWEEP_EXCESS: f64 = 1.5;
/// Largest table angle, degrees, of a sweep that looks written in radians.
const RADIAN_LOOKING_MAX_DEG: f64 = 1.0;
/// Central-difference step of the table and station readings for their share of the spot
/// residual's variance, rad.
const READING_STEP_RAD: f64 = 1e-7;

/// Why a run could not be calibrated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// Fewer imaging positions than unknowns: the imaging model is not determined.
    #[error(
        "the imaging sweep has {count} usable positions; the {params} parameters of the imaging model need at least {params}"
    )]
    TooFewPositions {
        /// Positions given.
        count: usize,
        /// Parameters to determine.
        params: usize,
    },
    /// The imaging sweep's commanded angles move only one table axis: φ, the camera's yaw and
    /// u0 (α fixed) or the camera's tilt and v0 (β fixed) cannot be told apart.
    #[error(
        "the imaging sweep varies only {varied}: the commanded {fixed} takes {distinct} distinct value(s); both α and β must vary"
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
    /// The robust step rejected most positions: the stated spot σ is far too small for the
    /// data, or the model cannot describe them at all (table angles not in degrees, another
    /// sensor's data).
    #[error(
        "the robust fit rejected {rejected} of {positions} imaging positions as gross errors: the plain fit's \
         residual RMS is {plain_rms_px:.3} px against a stated spot σ of {stated_sigma_px} px per axis \
         (RMS {expected_rms_px:.3} px expected){radians}; likely the stated σ is far too small{or_radians}"
    )]
    RobustRejectedMost {
        /// Positions rejected.
        rejected: usize,
        /// Imaging positions.
        positions: usize,
        /// The plain (non-robust) fit's RMS residual distance, px.
        plain_rms_px: f64,
        /// The stated spot σ, px.
        stated_sigma_px: f64,
        /// The RMS the stated σ would give, px.
        expected_rms_px: f64,
        /// The largest table angle of the sweep, degrees (with its sentence), when it looks
        /// like radians.
        radians: String,
        /// The second cause's words, when it applies.
        or_radians: &'static str,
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

/// The imaging fit: estimate, covariance, residuals, how the LM ended.
#[derive(Debug, Clone)]
pub struct ImagingFit {
    /// The imaging parameters at the final LM solution ([G] Eqs. 11–14).
    pub params: ImagingParams,
    /// The closed-form start.
    pub start: ImagingParams,
    /// RMS beam angle of the start, rad.
    pub start_rms_angle_rad: f64,
    /// Covariance of the tangent coordinates ([`PARAM_NAMES`](super::imaging::PARAM_NAMES)
    /// order), from the final fit.
    pub covariance: lm::Covariance,
    /// Every position's residual at the estimate, rejected ones included, in sweep order.
    pub residuals: Vec<SpotResidual>,
    /// RMS residual distance over the accepted positions, px ([G] §4's "0.23 pixel").
    pub rms_px: f64,
    /// RMS residual angle over the accepted positions, rad ([G] §4's "0.0059°").
    pub rms_angle_rad: f64,
    /// RMS expected from the stated spot σ, `σ √(2 − n/N)`, px.
    pub expected_rms_px: f64,
    /// `Σ nₖ |rₖ|² / vₖ` over the accepted positions, with vₖ the per-reading variance of a
    /// spot residual per axis (the stated spot σ² plus the table's and station's share).
    pub chi_square_statistic: f64,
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
    /// Covariance of the parameters the attitude depends on ([`accuracy::PARAM_NAMES`]): the
    /// imaging block and the inclinometer block (independent fits).
    pub parameter_covariance: ParamCovariance,
    /// The verdict over both fits.
    pub quality: Verdict,
}

impl Calibration {
    /// The sensor's Wahba weights as the calibration file records them: the spot residual σ
    /// over the mean scale factor and the inclinometer residual σ, rad.
    pub fn observation_sigmas(&self) -> tscal_core::calibration::ObservationSigmas {
        let i = &self.params.intrinsics;
        tscal_core::calibration::ObservationSigmas {
            beam: (self.imaging.covariance.s2.sqrt() / (0.5 * (i.ax + i.ay)))
                .max(MIN_OBSERVATION_SIGMA_RAD),
            up: self
                .inclinometer
                .rms_axis_rad
                .max(MIN_OBSERVATION_SIGMA_RAD),
        }
    }

    /// The state the attitude on the bench depends on ([`accuracy`]).
    pub fn sensor_state(&self) -> SensorState {
        let p = &self.params;
        SensorState {
            intrinsics: p.intrinsics,
            c_from_r: p.c_from_r,
            i_from_r: p.i_from_r,
            phi_rad: p.phi_rad,
            hz0_rad: p.hz0_rad,
            sigmas: self.observation_sigmas(),
            inclinometer_range_rad: self.inclinometer_range_rad,
        }
    }
}

/// Calibrates a run ([G] §3, see the module's doc).
pub fn calibrate(
    run: &CalibrationRun,
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    check_imaging_sweep(run)?;
    let (points, start) = imaging_start(run, options.beam_correction)?;
    let noise_free = run.accuracy.spot_sigma_px <= 0.0;
    let spot_sigma_px = run.accuracy.spot_sigma_px.max(NOISE_FREE_SPOT_SIGMA_PX);
    let sigma_block = spot_sigma_px * core::f64::consts::SQRT_2;

    let plain = lm::Options::default();
    let mut fit = lm::solve(&ImagingProblem { points: &points }, start.params, &plain)?;
    let plain_rms_px = fit.rms() * core::f64::consts::SQRT_2;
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
        let n_rejected = points.len() - kept.len();
        if n_rejected as f64 > STOP_REJECTED_SHARE * points.len() as f64 || kept.len() < TANGENT_DIM
        {
            return Err(rejected_most(run, n_rejected, plain_rms_px, spot_sigma_px));
        }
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
    let chi_square_statistic = imaging_chi_square(run, options, &params, &points, &residuals);
    let imaging = ImagingFit {
        params,
        start: start.params,
        start_rms_angle_rad: start.rms_angle_rad,
        covariance,
        residuals,
        rms_px,
        rms_angle_rad,
        expected_rms_px,
        chi_square_statistic,
        termination: fit.termination.clone(),
        iterations,
    };

    let instrument = Inclinometer {
        range_rad: run.design.inclinometer_range_rad,
    };
    let inclinometer = calibrate_inclinometer(&run.inclinometer, instrument)?;
    let c_from_i = params.c_from_r * inclinometer.i_from_r.transpose();
    let cov_c_from_r = rotation_block(&imaging.covariance);
    let c_from_i_covariance =
        cov_c_from_r + c_from_i * inclinometer.covariance * c_from_i.transpose();
    let mut parameter_covariance = ParamCovariance::zeros();
    for j in 0..TANGENT_DIM {
        for k in 0..TANGENT_DIM {
            parameter_covariance[(j, k)] = imaging.covariance.matrix[(j, k)];
        }
    }
    parameter_covariance
        .fixed_view_mut::<3, 3>(TANGENT_DIM, TANGENT_DIM)
        .copy_from(&inclinometer.covariance);
    let placeholder = Verdict::new(
        imaging_test(&imaging, noise_free),
        inclinometer_test(run, &inclinometer),
        Vec::new(),
        Vec::new(),
        None,
    );
    let mut calibration = Calibration {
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
        parameter_covariance,
        quality: placeholder,
    };
    calibration.quality = judge(run, &calibration, instrument, noise_free);
    Ok(calibration)
}

/// The error of a robust step that rejected most positions, with the likely causes' figures.
fn rejected_most(
    run: &CalibrationRun,
    rejected: usize,
    plain_rms_px: f64,
    spot_sigma_px: f64,
) -> CalibrationError {
    let largest_deg = run
        .imaging
        .iter()
        .flat_map(|o| [o.commanded.alpha, o.commanded.beta])
        .fold(0.0f64, |m, a| m.max(a.abs()))
        .to_degrees();
    let radian_looking = largest_deg <= RADIAN_LOOKING_MAX_DEG;
    CalibrationError::RobustRejectedMost {
        rejected,
        positions: run.imaging.len(),
        plain_rms_px,
        stated_sigma_px: run.accuracy.spot_sigma_px,
        expected_rms_px: spot_sigma_px * core::f64::consts::SQRT_2,
        radians: if radian_looking {
            format!(
                "; the sweep's table angles reach only {largest_deg:.3}° (radians written in a `_deg` field?)"
            )
        } else {
            String::new()
        },
        or_radians: if radian_looking {
            ", or the table angles are not in degrees"
        } else {
            ""
        },
    }
}

/// `Σ nₖ |rₖ|² / vₖ` over the accepted positions: vₖ is one reading's variance of the spot
/// residual per axis, the stated spot σ² plus the share of the table's and the station's reading
/// noise (propagated through the model at the solution by central differences).
fn imaging_chi_square(
    run: &CalibrationRun,
    options: &CalibrationOptions,
    params: &ImagingParams,
    points: &[ImagingPoint],
    residuals: &[SpotResidual],
) -> f64 {
    let spot_var = run
        .accuracy
        .spot_sigma_px
        .max(NOISE_FREE_SPOT_SIGMA_PX)
        .powi(2);
    let hz0 = run.station_at_default.hz;
    let readings: [(f64, accuracy::Perturbation<ImagingObservation>); 4] = [
        (run.accuracy.table_sigma_rad, |o, h| o.table.alpha += h),
        (run.accuracy.table_sigma_rad, |o, h| o.table.beta += h),
        (run.accuracy.station_sigma_rad, |o, h| o.station.hz += h),
        (run.accuracy.station_sigma_rad, |o, h| o.station.v += h),
    ];
    let pixel = |o: &ImagingObservation| {
        ImagingPoint::new(o, hz0, options.beam_correction)
            .model_pixel(params)
            .ok()
    };
    run.imaging
        .iter()
        .zip(points)
        .zip(residuals)
        .filter(|(_, r)| !r.rejected)
        .map(|((obs, point), r)| {
            let mut extra = 0.0;
            for (sigma, perturb) in readings {
                let (mut plus, mut minus) = (*obs, *obs);
                perturb(&mut plus, READING_STEP_RAD);
                perturb(&mut minus, -READING_STEP_RAD);
                if let (Some(p), Some(m)) = (pixel(&plus), pixel(&minus)) {
                    let (du, dv) = (
                        (p.u - m.u) / (2.0 * READING_STEP_RAD),
                        (p.v - m.v) / (2.0 * READING_STEP_RAD),
                    );
                    extra += 0.5 * (du * du + dv * dv) * sigma * sigma;
                }
            }
            point.weight * point.weight * (r.du_px * r.du_px + r.dv_px * r.dv_px)
                / (spot_var + extra)
        })
        .sum()
}

/// The imaging fit's χ² test (one-sided for noise-free data, whose stated σ is 0).
fn imaging_test(imaging: &ImagingFit, noise_free: bool) -> ChiSquareTest {
    ChiSquareTest::new(
        imaging.chi_square_statistic,
        imaging.covariance.dof,
        CHI_SQUARE_LEVEL,
        !noise_free,
    )
}

/// One reading's variance of an inclinometer residual per axis: the stated tilt σ² plus the
/// table's reading σ² (η follows β and μ follows γ with unit slope to first order).
fn tilt_variance(run: &CalibrationRun) -> f64 {
    run.accuracy
        .tilt_sigma_rad
        .max(NOISE_FREE_TILT_SIGMA_RAD)
        .powi(2)
        + run.accuracy.table_sigma_rad.powi(2)
}

/// The inclinometer fit's χ² test.
fn inclinometer_test(run: &CalibrationRun, fit: &InclinometerFit) -> ChiSquareTest {
    ChiSquareTest::new(
        fit.weighted_sum_sq_rad2 / tilt_variance(run),
        fit.dof,
        CHI_SQUARE_LEVEL,
        run.accuracy.tilt_sigma_rad > 0.0,
    )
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

/// Refuses imaging sweeps that cannot determine the model (before any fitting). The one-axis
/// guard counts the *commanded* angles: the read ones differ by encoder noise.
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
    let alphas = distinct(run.imaging.iter().map(|o| o.commanded.alpha).collect());
    let betas = distinct(run.imaging.iter().map(|o| o.commanded.beta).collect());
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

/// The verdict over both fits (see [`super::verdict`]).
fn judge(
    run: &CalibrationRun,
    calibration: &Calibration,
    instrument: Inclinometer,
    noise_free: bool,
) -> Verdict {
    let imaging = &calibration.imaging;
    let mut causes = Vec::new();
    let mut warnings = Vec::new();
    let imaging_chi = imaging_test(imaging, noise_free);
    if imaging_chi.failed() {
        causes.push(Cause::ImagingNoise {
            test: imaging_chi,
            rms_px: imaging.rms_px,
            expected_rms_px: imaging.expected_rms_px,
        });
    }
    let nominal = &run.design.nominal_c_from_r;
    let deviation = so3::angle_between(&imaging.params.c_from_r, nominal);
    if deviation > MAX_MOUNTING_DEVIATION_RAD {
        // β reversed is fitted exactly by φ + 180° and c_from_r · Rz(π) (Rz(π) = Rz(π)ᵀ).
        let half_turn = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
        let alias = so3::angle_between(&(imaging.params.c_from_r * half_turn), nominal);
        if alias <= MAX_MOUNTING_DEVIATION_RAD {
            causes.push(Cause::TableBetaSign {
                mounting_deviation_deg: deviation.to_degrees(),
                alternative_deviation_deg: alias.to_degrees(),
            });
        } else {
            warnings.push(Warning::MountingFarFromNominal {
                mounting: "c_from_r",
                angle_deg: deviation.to_degrees(),
            });
        }
    }
    let positions = imaging.residuals.len();
    let n_rejected = imaging.residuals.iter().filter(|r| r.rejected).count();
    if n_rejected as f64 > BAD_FIT_REJECTED_SHARE * positions as f64 {
        causes.push(Cause::ManyRejected {
            rejected: n_rejected,
            positions,
        });
    }
    if !imaging.termination.converged() {
        causes.push(Cause::NotConverged {
            termination: format!("{:?}", imaging.termination),
        });
    }
    let inclinometer_chi = inclinometer_test(run, &calibration.inclinometer);
    judge_inclinometer(
        run,
        &calibration.inclinometer,
        &inclinometer_chi,
        instrument,
        &mut causes,
        &mut warnings,
    );
    let predicted_accuracy = predicted_accuracy(run, calibration);
    if let Some(accuracy) = &predicted_accuracy {
        for (axis, (angle, advice)) in [
            ("yaw", "widen α (and β) of the imaging sweep"),
            ("pitch", "widen β of the imaging sweep"),
            (
                "roll",
                "widen the imaging sweep, and γ of the inclinometer sweep",
            ),
        ]
        .into_iter()
        .enumerate()
        {
            if accuracy.excess()[axis] > NARROW_SWEEP_EXCESS {
                warnings.push(Warning::NarrowSweep {
                    angle,
                    sigma_deg: accuracy.sigma_deg[axis],
                    floor_sigma_deg: accuracy.floor_sigma_deg[axis],
                    advice,
                });
            }
        }
    }
    Verdict::new(
        imaging_chi,
        inclinometer_chi,
        causes,
        warnings,
        predicted_accuracy,
    )
}

/// The inclinometer's part of the verdict: a failed χ² test, or a mounting far from nominal,
/// explained by another reading or table convention when one fits.
fn judge_inclinometer(
    run: &CalibrationRun,
    fit: &InclinometerFit,
    test: &ChiSquareTest,
    instrument: Inclinometer,
    causes: &mut Vec<Cause>,
    warnings: &mut Vec<Warning>,
) {
    let nominal = run.design.nominal_c_from_i.transpose() * run.design.nominal_c_from_r;
    let deviation = so3::angle_between(&fit.i_from_r, &nominal);
    let far = deviation > MAX_MOUNTING_DEVIATION_RAD;
    if !test.failed() && !far {
        return;
    }
    // Of the conventions that fit, the one whose mounting is nearest the nominal one (the
    // fewest changes among equals): a swap of η and μ fits a flipped η too, turned by 90°.
    let alternative = Convention::alternatives()
        .into_iter()
        .filter_map(|convention| {
            let other =
                calibrate_inclinometer(&convention.apply(&run.inclinometer), instrument).ok()?;
            let other_deviation = so3::angle_between(&other.i_from_r, &nominal);
            let fits = !inclinometer_test(run, &other).failed();
            let better = test.failed() || other_deviation <= MAX_MOUNTING_DEVIATION_RAD;
            (fits && better).then_some((convention, other, other_deviation))
        })
        .fold(
            None,
            |best: Option<(Convention, InclinometerFit, f64)>, c| match best {
                Some(b) if b.2 <= c.2 + 1e-6 => Some(b),
                _ => Some(c),
            },
        );
    match alternative {
        Some((convention, other, other_deviation)) => causes.push(Cause::InclinometerConvention {
            convention,
            description: convention.to_string(),
            stated_rms_axis_deg: fit.rms_axis_rad.to_degrees(),
            alternative_rms_axis_deg: other.rms_axis_rad.to_degrees(),
            stated_mounting_deviation_deg: deviation.to_degrees(),
            alternative_mounting_deviation_deg: other_deviation.to_degrees(),
        }),
        None if test.failed() => causes.push(Cause::InclinometerNoise {
            test: *test,
            rms_axis_deg: fit.rms_axis_rad.to_degrees(),
            stated_sigma_deg: libm::sqrt(tilt_variance(run)).to_degrees(),
        }),
        None => warnings.push(Warning::MountingFarFromNominal {
            mounting: "i_from_r",
            angle_deg: deviation.to_degrees(),
        }),
    }
}

/// The predicted attitude accuracy over the sweeps' working range: α and β from the imaging
/// sweep's commanded angles, γ from the inclinometer sweep's table readings.
fn predicted_accuracy(run: &CalibrationRun, calibration: &Calibration) -> Option<AttitudeAccuracy> {
    let range = |values: &mut dyn Iterator<Item = f64>| {
        values.fold(None, |r: Option<(f64, f64)>, v| {
            Some(r.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))))
        })
    };
    let alpha = range(&mut run.imaging.iter().map(|o| o.commanded.alpha))?;
    let beta = range(&mut run.imaging.iter().map(|o| o.commanded.beta))?;
    let gamma = range(&mut run.inclinometer.iter().map(|o| o.table.gamma)).unwrap_or((0.0, 0.0));
    let state = calibration.sensor_state();
    let poses = accuracy::working_range(
        &state,
        [alpha, beta, gamma],
        run.design.width_px,
        run.design.height_px,
    );
    accuracy::predict(
        &state,
        &calibration.parameter_covariance,
        &run.accuracy,
        &poses,
    )
    .ok()
    .flatten()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testbench::{Noise, Truth, paper_run};
    use tscal_core::so3;

    use crate::verdict::{Cause, Warning};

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
            Err(CalibrationError::Start(StartError::MirroredReadout { .. })) => {}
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
                CalibrationError::Start(StartError::MirroredReadout { .. })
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

    /// The one-axis guard counts the commanded angles: encoder noise on the read β does not
    /// hide that β was never moved.
    #[test]
    fn a_sweep_varying_only_alpha_is_refused() {
        let mut run = paper_run(&Truth::paper(), &mut Noise::none());
        run.imaging.retain(|o| o.table.beta.abs() < 1e-9);
        for (k, o) in run.imaging.iter_mut().enumerate() {
            o.table.beta = 1e-5 * (k as f64 - 8.0);
        }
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
        let mut run = paper_run(&truth, &mut Noise::new(8, 0.164, 0.0025f64.to_radians()));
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

    fn paper_noise_run(seed: u64) -> CalibrationRun {
        paper_run(
            &Truth::paper(),
            &mut Noise::new(seed, 0.164, 0.0025f64.to_radians()),
        )
    }

    /// The inclinometer cause named for a run whose inclinometer sweep `mutate` changes.
    fn inclinometer_cause(mutate: impl Fn(&mut crate::run::InclinometerObservation)) -> String {
        let mut run = paper_noise_run(21);
        run.inclinometer.iter_mut().for_each(mutate);
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        assert!(!cal.quality.good, "judged good");
        let described: Vec<String> = cal
            .quality
            .causes
            .iter()
            .filter_map(|c| match c {
                Cause::InclinometerConvention { description, .. } => Some(description.clone()),
                _ => None,
            })
            .collect();
        assert_eq!(described.len(), 1, "{:?}", cal.quality.problems);
        assert!(
            cal.quality.problems[0].starts_with("inclinometer axes swapped or a sign flipped"),
            "{:?}",
            cal.quality.problems
        );
        described[0].clone()
    }

    /// η's sign flipped, η and μ swapped, and the table's β and γ swapped in the inclinometer
    /// sweep: each a bad fit with the convention that fits named.
    #[test]
    fn a_mirrored_or_swapped_inclinometer_is_named() {
        assert_eq!(
            inclinometer_cause(|o| o.tilt.eta = -o.tilt.eta),
            "η's sign flipped"
        );
        assert_eq!(
            inclinometer_cause(|o| (o.tilt.eta, o.tilt.mu) = (o.tilt.mu, o.tilt.eta)),
            "the inclinometer's η and μ swapped"
        );
        assert_eq!(
            inclinometer_cause(|o| (o.table.beta, o.table.gamma) = (o.table.gamma, o.table.beta)),
            "the table's β and γ swapped"
        );
    }

    /// Any proper mounting calibrates: the dataset's nominal camera mounting rolled by every
    /// multiple of 90° about the optical axis, or transposed, changes nothing but a warning.
    #[test]
    fn any_proper_mounting_calibrates() {
        let run = paper_noise_run(22);
        let reference = calibrate(&run, &CalibrationOptions::default()).unwrap();
        let nominal = run.design.nominal_c_from_r;
        let rolls = (1..4).map(|k| {
            so3::exp(&(Vector3::z() * (f64::from(k) * core::f64::consts::FRAC_PI_2))) * nominal
        });
        for wrong_nominal in rolls.chain([nominal.transpose()]) {
            let mut moved = run.clone();
            moved.design.nominal_c_from_r = wrong_nominal;
            let cal = calibrate(&moved, &CalibrationOptions::default()).unwrap();
            assert!(cal.quality.good, "{:?}", cal.quality.problems);
            assert!(
                (cal.imaging.rms_px - reference.imaging.rms_px).abs() < 1e-9,
                "rms {} vs {}",
                cal.imaging.rms_px,
                reference.imaging.rms_px
            );
            assert!(
                cal.quality.warnings.iter().any(|w| matches!(
                    w,
                    Warning::MountingFarFromNominal {
                        mounting: "c_from_r",
                        ..
                    }
                )),
                "{:?}",
                cal.quality.warnings
            );
        }
    }

    /// The χ² test has two sides: a stated spot σ six times too large is a bad fit that says
    /// by how much.
    #[test]
    fn a_stated_sigma_far_too_large_is_named() {
        let mut run = paper_noise_run(23);
        run.accuracy.spot_sigma_px *= 6.0;
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        assert!(!cal.quality.good);
        let problem = &cal.quality.problems[0];
        assert!(problem.contains("too large by ×"), "{problem}");
        let factor = cal.quality.imaging_chi_square.stated_sigma_factor();
        assert!((5.0..7.0).contains(&factor), "×{factor}");
    }

    /// Positions that average three readings, with the per-reading σ stated: the χ² test divides
    /// it by √3 and stays within ±3 standard deviations.
    #[test]
    fn averaged_positions_state_the_sigma_of_their_mean() {
        let third = 1.0 / 3.0f64.sqrt();
        let mut run = paper_run(
            &Truth::paper(),
            &mut Noise::new(24, 0.164 * third, 0.0025f64.to_radians() * third),
        );
        run.imaging.iter_mut().for_each(|o| o.samples = 3);
        run.inclinometer.iter_mut().for_each(|o| o.samples = 3);
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        for chi in [
            cal.quality.imaging_chi_square,
            cal.quality.inclinometer_chi_square,
        ] {
            assert!(chi.sigmas_from_noise.abs() < 3.0, "{chi:?}");
        }
        assert!(cal.quality.good, "{:?}", cal.quality.problems);
    }

    /// A stated spot σ of 0 on noisy data: the robust step rejects nearly everything and stops,
    /// naming the stated σ with the figures.
    #[test]
    fn a_robust_step_that_rejects_most_names_the_stated_sigma() {
        let mut run = paper_noise_run(25);
        run.accuracy.spot_sigma_px = 0.0;
        let err = calibrate(&run, &CalibrationOptions::default()).unwrap_err();
        assert!(
            matches!(err, CalibrationError::RobustRejectedMost { .. }),
            "{err}"
        );
        let text = err.to_string();
        assert!(text.contains("the stated σ is far too small"), "{text}");
        assert!(!text.contains("radians"), "{text}");
    }

    /// Table angles written in radians in a `_deg` field: the robust step stops and says the
    /// angles may not be in degrees.
    #[test]
    fn angles_in_radians_are_suspected() {
        let mut run = paper_noise_run(26);
        for o in &mut run.imaging {
            for a in [
                &mut o.table.alpha,
                &mut o.table.beta,
                &mut o.commanded.alpha,
                &mut o.commanded.beta,
            ] {
                *a = a.to_radians();
            }
        }
        match calibrate(&run, &CalibrationOptions::default()) {
            Err(err @ CalibrationError::RobustRejectedMost { .. }) => {
                assert!(err.to_string().contains("not in degrees"), "{err}");
            }
            Err(CalibrationError::Start(StartError::MirroredReadout { .. })) => {}
            Ok(cal) => assert!(!cal.quality.good, "judged good"),
            Err(e) => panic!("unexpected error {e}"),
        }
    }

    /// A ±5°/±4° imaging sweep: the fit is at its own bound, but the predicted yaw σ is well
    /// above the noise floor, and the calibration says so.
    #[test]
    fn a_narrow_sweep_warns() {
        let mut run = paper_noise_run(27);
        run.imaging.retain(|o| {
            o.table.alpha.abs() <= 5.5f64.to_radians() && o.table.beta.abs() <= 4.5f64.to_radians()
        });
        let cal = calibrate(&run, &CalibrationOptions::default()).unwrap();
        assert!(
            cal.quality
                .warnings
                .iter()
                .any(|w| matches!(w, Warning::NarrowSweep { angle: "yaw", .. })),
            "{:?} {:?}",
            cal.quality.warnings,
            cal.quality.predicted_accuracy
        );
        let full = calibrate(&paper_noise_run(27), &CalibrationOptions::default()).unwrap();
        assert!(
            full.quality.warnings.is_empty(),
            "{:?} {:?}",
            full.quality.warnings,
            full.quality.predicted_accuracy
        );
    }
}
