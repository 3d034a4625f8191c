//! Verification of a calibration against the rotary table ([G] §4, DESIGN §5).
//!
//! At each verification position the sensor's attitude `t_from_c` comes from the beam
//! (`t_v` from the station, `c_v` from the spot) and gravity (`t_g = [0, 0, 1]`,
//! `c_g = c_from_i · i_g`) through the core's Wahba solver ([G] Eqs. 5–9), weighted as the
//! sensor weighs them (`p ∝ 1/σ²`). It is mapped back to table angles with the bench link:
//! `r_from_base = c_from_rᵀ · t_from_cᵀ · t_from_base`, `t_from_base = Rz(θ₀)` in Eq. 10's form,
//! `θ₀ = φ̂ − Hz₀` from the calibration only; then α, β, γ by the Euler inverse of Eq. 10 and
//! compared with the table's readings.
//!
//! For the uncalibrated comparison (Figs. 8) there is no calibrated link; DESIGN §5 asks for two
//! labelled variants: the nominal link (nominal `c_from_r`, φ = 0), and a constant link
//! (θ₀ and `c_from_r`, 4 DOF) fitted to the verification poses themselves.

use nalgebra::{Matrix3, Vector3};
use tscal_core::calibration::SensorCalibration as CoreCalibration;
use tscal_core::camera::UnprojectError;
use tscal_core::inclinometer::InclinometerError;
use tscal_core::table::{TableAngles, r_from_base, rz};
use tscal_core::wahba::{VectorObservation, WahbaError, solve_svd};

use super::accuracy::{Limits, ParamCovariance, judge, linearise};
use super::beam::wrap_angle;
use super::dataset::{SkipReason, Skipped};
use super::file::{file_covariance, file_sensor_state};
use super::procrustes::{ProcrustesError, fit_rotation};
use super::report::VerificationJudgement;
use super::run::{PositionId, VerificationObservation};

/// How the sensor frame is tied to the table for the comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchLink {
    /// The camera's mounting on the table's internal frame.
    pub c_from_r: Matrix3<f64>,
    /// θ₀ of `t_from_base = Rz(θ₀)`, rad.
    pub theta0_rad: f64,
}

/// One verification position's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeDeviation {
    /// The position.
    pub id: PositionId,
    /// The table's reading (the reference), rad.
    pub reference: TableAngles,
    /// The sensor's yaw, pitch, roll, rad.
    pub measured: TableAngles,
    /// measured − reference for (yaw, pitch, roll), wrapped to (−π, π], rad.
    pub deviation_rad: [f64; 3],
}

/// mean |dev|, RMS and max |dev| of one angle over the positions, rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AngleStats {
    /// Mean absolute deviation, rad ([G] Figs. 7–8 report this).
    pub mean_abs_rad: f64,
    /// Root mean square deviation, rad.
    pub rms_rad: f64,
    /// Largest absolute deviation, rad.
    pub max_abs_rad: f64,
}

/// A verification with one set of parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    /// Every position's deviation, in run order.
    pub positions: Vec<AttitudeDeviation>,
    /// Statistics for yaw, pitch, roll.
    pub stats: [AngleStats; 3],
}

/// Why a verification position gives no attitude.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum VerifyError {
    /// The spot cannot be back-projected with these intrinsics.
    #[error("{id}: the spot cannot be back-projected: {source}")]
    Unproject {
        /// The position.
        id: PositionId,
        /// The camera model's reason.
        source: UnprojectError,
    },
    /// The inclinometer reading is not usable.
    #[error("{id}: {source}")]
    Tilt {
        /// The position.
        id: PositionId,
        /// The inclinometer model's reason.
        source: InclinometerError,
    },
    /// The beam and gravity are parallel (or the solver failed).
    #[error("{id}: no attitude from beam and gravity: {source}")]
    Wahba {
        /// The position.
        id: PositionId,
        /// The solver's reason.
        source: WahbaError,
    },
    /// The parameters do not form a valid sensor record (non-finite, not a rotation, …).
    #[error("the sensor record is invalid: {0}")]
    Record(#[from] tscal_core::calibration::CalibrationError),
    /// No verification positions.
    #[error("the dataset has no verification positions")]
    NoPositions,
    /// The link fit to the verification poses is degenerate.
    #[error("the link cannot be fitted to the verification poses: {0}")]
    LinkFit(#[from] ProcrustesError),
}

/// The sensor's attitude `t_from_c` at one position ([G] Eqs. 5–9), as the sensor computes it.
pub fn attitude(
    sensor: &CoreCalibration,
    obs: &VerificationObservation,
) -> Result<Matrix3<f64>, VerifyError> {
    let id = obs.id;
    let beam_in_cam = sensor
        .intrinsics()
        .unproject(obs.spot)
        .map_err(|source| VerifyError::Unproject { id, source })?;
    let inclinometer = tscal_core::inclinometer::Inclinometer {
        range_rad: sensor.inclinometer_range(),
    };
    let up_in_incl = inclinometer
        .up_in_i(obs.tilt)
        .map_err(|source| VerifyError::Tilt { id, source })?;
    let weights = sensor.wahba_weights();
    let observations = [
        VectorObservation {
            in_ref: tscal_core::station::beam_in_t(obs.station),
            in_body: beam_in_cam,
            weight: weights.beam,
        },
        VectorObservation {
            in_ref: Vector3::z(),
            in_body: sensor.c_from_i() * up_in_incl,
            weight: weights.up,
        },
    ];
    solve_svd(&observations)
        .map(|s| s.ref_from_body)
        .map_err(|source| VerifyError::Wahba { id, source })
}

/// Yaw, pitch, roll of an attitude on the bench: `r_from_base = c_from_rᵀ · t_from_cᵀ · Rz(θ₀)`
/// and the Euler inverse of [G] Eq. 10.
pub fn table_angles(link: &BenchLink, t_from_c: &Matrix3<f64>) -> TableAngles {
    let r_from_base = link.c_from_r.transpose() * t_from_c.transpose() * rz(link.theta0_rad);
    TableAngles::from_r_from_base(&r_from_base)
}

/// The attitudes of every verification position.
pub fn attitudes(
    sensor: &CoreCalibration,
    observations: &[VerificationObservation],
) -> Result<Vec<Matrix3<f64>>, VerifyError> {
    if observations.is_empty() {
        return Err(VerifyError::NoPositions);
    }
    observations.iter().map(|o| attitude(sensor, o)).collect()
}

/// The positions whose readings give an attitude under `sensor`, and those skipped (a spot
/// beyond the distortion's invertible radius, a tilt the model cannot use) with the reason.
pub fn usable_positions(
    sensor: &CoreCalibration,
    observations: &[VerificationObservation],
) -> (Vec<VerificationObservation>, Vec<Skipped>) {
    let mut usable = Vec::new();
    let mut skipped = Vec::new();
    for o in observations {
        match attitude(sensor, o) {
            Ok(_) => usable.push(*o),
            Err(VerifyError::Unproject { id, .. }) => skipped.push(Skipped {
                id,
                reason: SkipReason::SpotNotInvertible,
            }),
            Err(VerifyError::Tilt { id, .. }) => skipped.push(Skipped {
                id,
                reason: SkipReason::TiltNotUsable,
            }),
            // Beam and gravity parallel, or the solver failed: the verification says so.
            Err(_) => usable.push(*o),
        }
    }
    (usable, skipped)
}

/// Compares the attitudes (from [`attitudes`]) with the table through `link`.
pub fn compare(
    link: &BenchLink,
    observations: &[VerificationObservation],
    t_from_c: &[Matrix3<f64>],
) -> Verification {
    let positions: Vec<AttitudeDeviation> = observations
        .iter()
        .zip(t_from_c)
        .map(|(obs, t_from_c)| {
            let measured = table_angles(link, t_from_c);
            let deviation_rad = [
                wrap_angle(measured.alpha - obs.table.alpha),
                wrap_angle(measured.beta - obs.table.beta),
                wrap_angle(measured.gamma - obs.table.gamma),
            ];
            AttitudeDeviation {
                id: obs.id,
                reference: obs.table,
                measured,
                deviation_rad,
            }
        })
        .collect();
    let n = positions.len().max(1) as f64;
    let stats = core::array::from_fn(|axis| {
        let devs = positions.iter().map(|p| p.deviation_rad[axis].abs());
        AngleStats {
            mean_abs_rad: devs.clone().sum::<f64>() / n,
            rms_rad: libm::sqrt(devs.clone().map(|d| d * d).sum::<f64>() / n),
            max_abs_rad: devs.fold(0.0, f64::max),
        }
    });
    Verification { positions, stats }
}

/// Iterations of the alternating link fit (each step is closed-form and never increases the
/// loss; it converges in a handful for bench-sized misalignments).
const LINK_FIT_ITERATIONS: usize = 100;

/// Fits the constant link (θ₀ and `c_from_r`, 4 DOF) to the verification poses themselves:
/// minimises `Σ ‖Rz(θ₀) · base_from_rₖ · r_from_c − t_from_cₖ‖²_F` by alternating the two
/// closed-form partial minimisers (Procrustes for `r_from_c`; for θ₀, with
/// `Rz(θ) = cos θ·P + sin θ·Q + Z`, `θ = atan2(tr(QᵀN), tr(PᵀN))`, `N = Σ t_from_cₖ (base_from_rₖ r_from_c)ᵀ`).
/// Uses the verification data: only for DESIGN §5's labelled uncalibrated comparison.
pub fn fit_link(
    start: &BenchLink,
    observations: &[VerificationObservation],
    t_from_c: &[Matrix3<f64>],
) -> Result<BenchLink, VerifyError> {
    let base_from_r: Vec<Matrix3<f64>> = observations
        .iter()
        .map(|o| r_from_base(&o.table).transpose())
        .collect();
    let p = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
    let q = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut theta0 = start.theta0_rad;
    let mut r_from_c = start.c_from_r.transpose();
    for _ in 0..LINK_FIT_ITERATIONS {
        let m: Matrix3<f64> = base_from_r
            .iter()
            .zip(t_from_c)
            .map(|(b, t)| b.transpose() * rz(theta0).transpose() * t)
            .sum();
        r_from_c = fit_rotation(&m)?.a_from_b;
        let n: Matrix3<f64> = base_from_r
            .iter()
            .zip(t_from_c)
            .map(|(b, t)| t * (b * r_from_c).transpose())
            .sum();
        theta0 = libm::atan2((q.transpose() * n).trace(), (p.transpose() * n).trace());
    }
    Ok(BenchLink {
        c_from_r: r_from_c.transpose(),
        theta0_rad: theta0,
    })
}

/// Smallest observation σ used for the ideal sensor's weights, rad (noise-free data state 0).
const MIN_SIGMA_RAD: f64 = 1e-12;

/// The verification of DESIGN §5 with every variant, labelled: the calibration with its own
/// link, and the ideal (uncalibrated) parameters with the nominal link and with a link fitted to
/// the verification poses. The calibrated variant is judged against the limits its own
/// covariance and the stated noise predict, when the file records a covariance.
pub fn verify_variants(
    calibration: &tscal_dataset::calibration::CalibrationFile,
    run: &super::run::CalibrationRun,
) -> Result<super::report::VerificationReport, VerifyError> {
    let limits = file_covariance(calibration).map(|_| Limits::Predicted {
        level: VERIFY_LEVEL,
    });
    verify_with_limits(calibration, run, limits)
}

/// False-alarm probability per angle of the predicted limits (a right calibration fails one of
/// the three angles with probability at most three times this).
pub const VERIFY_LEVEL: f64 = 0.001;

/// The judgement of the calibrated variant's statistics `stats` at `observations`.
fn judgement_of(
    calibration: &tscal_dataset::calibration::CalibrationFile,
    run: &super::run::CalibrationRun,
    observations: &[VerificationObservation],
    stats: &[AngleStats; 3],
    limits: Limits,
) -> Result<VerificationJudgement, VerifyError> {
    let covariance = file_covariance(calibration).unwrap_or_else(ParamCovariance::zeros);
    let linearised = match limits {
        Limits::Predicted { .. } => {
            let state = file_sensor_state(calibration);
            observations
                .iter()
                .map(|o| linearise(&state, o, &run.accuracy))
                .collect::<Result<Vec<_>, _>>()?
        }
        Limits::User { .. } => Vec::new(),
    };
    let [yaw, pitch, roll] = judge(stats, limits, &linearised, &covariance);
    Ok(VerificationJudgement {
        pass: yaw.pass && pitch.pass && roll.pass,
        limits,
        yaw,
        pitch,
        roll,
    })
}

/// [`verify_variants`] with the calibrated variant judged against `limits` (not judged for
/// `None`).
pub fn verify_with_limits(
    calibration: &tscal_dataset::calibration::CalibrationFile,
    run: &super::run::CalibrationRun,
    limits: Option<Limits>,
) -> Result<super::report::VerificationReport, VerifyError> {
    use super::report::{VerificationReport, VerificationVariant};
    let calibrated = calibration.to_core()?;
    let (usable, skipped) = usable_positions(&calibrated, &run.verification);
    let observations = &usable;
    let t_from_c = attitudes(&calibrated, observations)?;
    let calibrated_link = BenchLink::of_file(calibration);
    let calibrated_verification = compare(&calibrated_link, observations, &t_from_c);
    let judgement = limits
        .map(|l| {
            judgement_of(
                calibration,
                run,
                observations,
                &calibrated_verification.stats,
                l,
            )
        })
        .transpose()?;
    let mut variants = vec![VerificationVariant::new(
        "calibrated",
        "calibrated intrinsics and c_from_i; link c_from_r and θ₀ = φ̂ − Hz₀ from the calibration (no verification data)",
        &calibrated_verification,
    )];
    let design = &run.design;
    let ideal_intrinsics = design.ideal_intrinsics();
    let ideal = CoreCalibration::new(
        calibration.sensor_id,
        ideal_intrinsics,
        design.nominal_c_from_i,
        tscal_core::calibration::ObservationSigmas {
            beam: (run.accuracy.spot_sigma_px / ideal_intrinsics.ax).max(MIN_SIGMA_RAD),
            up: run.accuracy.tilt_sigma_rad.max(MIN_SIGMA_RAD),
        },
        design.inclinometer_range_rad,
    )?;
    let t_from_c_ideal = attitudes(&ideal, observations)?;
    let nominal_link = BenchLink {
        c_from_r: design.nominal_c_from_r,
        theta0_rad: -run.station_at_default.hz,
    };
    variants.push(VerificationVariant::new(
        "ideal, nominal link",
        "ideal intrinsics and c_from_i ([G] Table 1); nominal c_from_r, φ = 0 (θ₀ = −Hz₀)",
        &compare(&nominal_link, observations, &t_from_c_ideal),
    ));
    let fitted_link = fit_link(&nominal_link, observations, &t_from_c_ideal)?;
    variants.push(VerificationVariant::new(
        "ideal, link fitted to poses",
        "ideal intrinsics and c_from_i; θ₀ and c_from_r (4 DOF) fitted to the verification poses themselves",
        &compare(&fitted_link, observations, &t_from_c_ideal),
    ));
    Ok(VerificationReport::new(
        observations.len(),
        skipped,
        variants,
        judgement,
    ))
}
