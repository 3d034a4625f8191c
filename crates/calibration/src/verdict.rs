//! The verdict on a calibration: one over both fits, with the likely cause of a failure named
//! and its figures, as data (for `--json` and reports) and as sentences.
//!
//! A calibration is a **bad fit** when any cause is found: the imaging or the inclinometer fit
//! fails its two-sided χ² test against the stated σ ([`super::chi_square`]), a reading or table
//! convention explains the inclinometer sweep and the stated one does not, the imaging sweep is
//! fitted only with the camera facing away from its nominal mounting where a reversed β would
//! put it on the nominal one, too many spots are rejected, or the fit did not converge.
//! **Warnings** do not make a fit bad: a mounting far from the dataset's nominal one (the
//! calibration does not need it), and a sweep whose predicted attitude accuracy is well above
//! the noise floor.

use std::fmt;

use serde::Serialize;
pub use tscal_dataset::calibration::VerdictKind;

use super::accuracy::AttitudeAccuracy;
use super::chi_square::{ChiSquareOutcome, ChiSquareTest};
use super::inclinometer::Convention;

/// Why a calibration is a bad fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "cause", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Cause {
    /// The spot residuals are above or below what the stated spot σ explains.
    ImagingNoise {
        /// The test.
        test: ChiSquareTest,
        /// RMS residual distance over the accepted positions, px.
        rms_px: f64,
        /// The RMS the stated σ explains, px.
        expected_rms_px: f64,
    },
    /// The inclinometer residuals are above or below what the stated σ explains, and no other
    /// convention explains them.
    InclinometerNoise {
        /// The test.
        test: ChiSquareTest,
        /// RMS residual per axis, degrees.
        rms_axis_deg: f64,
        /// The stated σ per reading (inclinometer and table reading combined), degrees.
        stated_sigma_deg: f64,
    },
    /// Read in another convention the inclinometer sweep fits (or fits with the mounting near
    /// the nominal one), in the stated one it does not.
    InclinometerConvention {
        /// The convention that fits.
        convention: Convention,
        /// The convention in words ("η's sign flipped", …).
        description: String,
        /// RMS residual per axis in the stated convention, degrees.
        stated_rms_axis_deg: f64,
        /// RMS residual per axis in the other one, degrees.
        alternative_rms_axis_deg: f64,
        /// Angle of `i_from_r` from the nominal mounting in the stated convention, degrees.
        stated_mounting_deviation_deg: f64,
        /// The same in the other one, degrees.
        alternative_mounting_deviation_deg: f64,
    },
    /// The imaging fit puts the camera half round from its nominal mounting (φ + 180°), where a
    /// reversed sign of β would give the nominal mounting and the same residuals: both fit the
    /// spots exactly alike, and the nominal mounting says which is meant.
    TableBetaSign {
        /// Angle of the fitted `c_from_r` from the nominal one, degrees.
        mounting_deviation_deg: f64,
        /// The same for the β-reversed alternative, degrees.
        alternative_deviation_deg: f64,
    },
    /// Too many spots were rejected as gross errors: the model, not the spots, is wrong.
    ManyRejected {
        /// Rejected positions.
        rejected: usize,
        /// Imaging positions.
        positions: usize,
    },
    /// The final LM did not converge.
    NotConverged {
        /// How it stopped.
        termination: String,
    },
}

/// What the calibration warns about without calling the fit bad.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "warning", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Warning {
    /// A fitted mounting is far from the dataset's nominal one.
    MountingFarFromNominal {
        /// `"c_from_r"` or `"i_from_r"`.
        mounting: &'static str,
        /// The angle between them, degrees.
        angle_deg: f64,
    },
    /// The sweep determines an angle much worse than the noise floor.
    NarrowSweep {
        /// `"yaw"`, `"pitch"` or `"roll"`.
        angle: &'static str,
        /// The predicted σ over the working range, degrees.
        sigma_deg: f64,
        /// The noise floor's σ, degrees.
        floor_sigma_deg: f64,
        /// What to widen.
        advice: &'static str,
    },
}

/// The verdict (see the module's doc).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Whether the fit is good (`verdict` is [`VerdictKind::Good`]).
    pub good: bool,
    /// Good or bad fit.
    pub verdict: VerdictKind,
    /// The imaging fit's χ² test against the stated spot σ.
    pub imaging_chi_square: ChiSquareTest,
    /// The inclinometer fit's χ² test against the stated inclinometer and table σ.
    pub inclinometer_chi_square: ChiSquareTest,
    /// Why the fit is bad (empty when good).
    pub causes: Vec<Cause>,
    /// The causes as sentences, in the same order.
    pub problems: Vec<String>,
    /// What deserves attention though the fit is good.
    pub warnings: Vec<Warning>,
    /// The predicted attitude accuracy over the sweeps' working range (none when no pose of
    /// the range can be imaged).
    pub predicted_accuracy: Option<AttitudeAccuracy>,
}

impl Verdict {
    /// The verdict of the causes and warnings found.
    pub fn new(
        imaging_chi_square: ChiSquareTest,
        inclinometer_chi_square: ChiSquareTest,
        causes: Vec<Cause>,
        warnings: Vec<Warning>,
        predicted_accuracy: Option<AttitudeAccuracy>,
    ) -> Self {
        let good = causes.is_empty();
        Self {
            good,
            verdict: if good {
                VerdictKind::Good
            } else {
                VerdictKind::BadFit
            },
            imaging_chi_square,
            inclinometer_chi_square,
            problems: causes.iter().map(ToString::to_string).collect(),
            causes,
            warnings,
            predicted_accuracy,
        }
    }

    /// The record a calibration file keeps.
    pub fn record(&self) -> tscal_dataset::calibration::VerdictRecord {
        tscal_dataset::calibration::VerdictRecord {
            verdict: self.verdict,
            causes: self.problems.clone(),
            warnings: self.warnings.iter().map(ToString::to_string).collect(),
        }
    }
}

fn chi_sentence(f: &mut fmt::Formatter<'_>, what: &str, test: &ChiSquareTest) -> fmt::Result {
    match test.outcome {
        ChiSquareOutcome::BelowNoise => write!(
            f,
            "the {what} residuals are far below the stated noise (χ²/dof {:.3} < {:.3} over {} dof): \
             the stated σ is too large by ×{:.1}",
            test.variance_ratio,
            test.lower_bound,
            test.dof,
            test.stated_sigma_factor()
        ),
        _ => write!(
            f,
            "the {what} residuals exceed the stated noise (χ²/dof {:.3} > {:.3} over {} dof, {:+.1} \
             standard deviations)",
            test.variance_ratio, test.upper_bound, test.dof, test.sigmas_from_noise
        ),
    }
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ImagingNoise {
                test,
                rms_px,
                expected_rms_px,
            } => {
                chi_sentence(f, "spot", test)?;
                write!(
                    f,
                    "; RMS {rms_px:.3} px where the stated σ explains {expected_rms_px:.3} px"
                )?;
                if test.outcome == ChiSquareOutcome::AboveNoise {
                    write!(
                        f,
                        ": the model does not describe the data (beam correction, a sign convention \
                         of the table or station angles) or the stated σ is too small"
                    )?;
                }
                Ok(())
            }
            Self::InclinometerNoise {
                test,
                rms_axis_deg,
                stated_sigma_deg,
            } => {
                chi_sentence(f, "inclinometer", test)?;
                write!(
                    f,
                    "; RMS {rms_axis_deg:.5}° per axis where {stated_sigma_deg:.5}° is stated"
                )
            }
            Self::InclinometerConvention {
                description,
                stated_rms_axis_deg,
                alternative_rms_axis_deg,
                stated_mounting_deviation_deg,
                alternative_mounting_deviation_deg,
                ..
            } => write!(
                f,
                "inclinometer axes swapped or a sign flipped: read with {description} the inclinometer \
                 sweep fits ({alternative_rms_axis_deg:.5}° RMS per axis, i_from_r \
                 {alternative_mounting_deviation_deg:.1}° from nominal), as stated it gives \
                 {stated_rms_axis_deg:.5}° and i_from_r {stated_mounting_deviation_deg:.1}° from nominal"
            ),
            Self::TableBetaSign {
                mounting_deviation_deg,
                alternative_deviation_deg,
            } => write!(
                f,
                "the table's β is read with the opposite sign (or the nominal mounting faces the other \
                 way): the spots fit only with the camera {mounting_deviation_deg:.1}° from its nominal \
                 mounting, facing back along the beam (φ + 180°); with β reversed the same fit puts it \
                 {alternative_deviation_deg:.1}° from nominal"
            ),
            Self::ManyRejected {
                rejected,
                positions,
            } => write!(
                f,
                "{rejected} of {positions} positions were rejected as gross errors: the model, not \
                 the spots, is wrong"
            ),
            Self::NotConverged { termination } => {
                write!(f, "the imaging fit did not converge: {termination}")
            }
        }
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MountingFarFromNominal {
                mounting,
                angle_deg,
            } => write!(
                f,
                "the fitted {mounting} is {angle_deg:.1}° from the dataset's nominal one (the \
                 calibration does not need it; the ideal-parameter comparison of the verification uses it)"
            ),
            Self::NarrowSweep {
                angle,
                sigma_deg,
                floor_sigma_deg,
                advice,
            } => write!(
                f,
                "this sweep determines {angle} to {sigma_deg:.4}° (σ over its working range; the noise \
                 floor is {floor_sigma_deg:.4}°); {advice}"
            ),
        }
    }
}
