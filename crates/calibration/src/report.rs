//! The calibration and verification reports: every parameter with its σ, the residuals, the
//! verdict ([G] §4's figures beside ours), as records for `--json` and as text for people.

use std::fmt::{self, Write as _};

use nalgebra::Matrix3;
use serde::Serialize;

use super::accuracy::{AngleJudgement, Limits};
use super::calibrate::{Calibration, SpotResidual};
use super::dataset::{SkipReason, Skipped};
use super::rotation::rotation_vector;
use super::run::{PositionId, SensorDesign};
use super::verdict::Verdict;
use super::verify::{AngleStats, Verification};

/// The `format` of a calibration report (`tscal calibrate sensor --json`).
pub const CALIBRATION_REPORT_FORMAT: &str = "tscal-calibration-report";
/// The `format` of a verification report (`tscal verify sensor --json`).
pub const VERIFICATION_REPORT_FORMAT: &str = "tscal-verification-report";
/// The version of both report records.
pub const REPORT_VERSION: u32 = 1;

/// How many of the largest residuals the report lists.
const WORST_COUNT: usize = 5;

/// One estimated quantity with its standard deviation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterLine {
    /// The parameter's name.
    pub name: String,
    /// Its value, in `unit`.
    pub value: f64,
    /// Its standard deviation, in `unit`.
    pub sigma: f64,
    /// The unit of both ("deg", "px", "1").
    pub unit: &'static str,
}

/// Everything the calibration states about itself.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Always [`CALIBRATION_REPORT_FORMAT`].
    pub format: &'static str,
    /// Always [`REPORT_VERSION`].
    pub version: u32,
    /// The verdict over both fits: good or bad, the causes and warnings with their figures.
    pub quality: Verdict,
    /// Every parameter with its σ. Rotations are given as the rotation vector (degrees) from
    /// their nominal value: `log(estimate · nominalᵀ)`.
    pub parameters: Vec<ParameterLine>,
    /// The calibrated `c_from_i`, rows.
    pub c_from_i: [[f64; 3]; 3],
    /// RMS spot residual distance over the accepted positions, px.
    pub spot_rms_px: f64,
    /// The same as an angle, degrees.
    pub spot_rms_deg: f64,
    /// The RMS the stated spot σ explains, px.
    pub expected_spot_rms_px: f64,
    /// RMS beam angle of the closed-form start, degrees.
    pub start_rms_deg: f64,
    /// RMS inclinometer residual angle, degrees.
    pub inclinometer_rms_deg: f64,
    /// RMS inclinometer residual per axis (η and μ), degrees.
    pub inclinometer_rms_axis_deg: f64,
    /// Condition number of the column-normalised imaging Jacobian (if the fit computed it).
    pub scaled_condition: Option<f64>,
    /// Condition number of the raw imaging Jacobian, units included (if the fit computed it).
    pub raw_condition: Option<f64>,
    /// Why the final LM stopped.
    pub termination: String,
    /// LM iterations over all stages.
    pub iterations: usize,
    /// Imaging positions used in the final fit.
    pub positions_used: usize,
    /// Positions rejected as gross errors.
    pub rejected: Vec<SpotResidual>,
    /// The largest residuals among the accepted positions.
    pub worst: Vec<SpotResidual>,
    /// Every position whose reading was not used, with the reason (no spot, a flagged tilt, a
    /// rejected outlier), in sweep order.
    pub skipped: Vec<Skipped>,
    /// Every imaging position's residual (for plots and machines).
    pub residuals: Vec<SpotResidual>,
}

fn rotation_lines(
    name: &str,
    estimate: &Matrix3<f64>,
    nominal: &Matrix3<f64>,
    covariance: &Matrix3<f64>,
) -> [ParameterLine; 3] {
    let omega = rotation_vector(&(estimate * nominal.transpose()));
    core::array::from_fn(|i| ParameterLine {
        name: format!("{name}.w{}", ["x", "y", "z"][i]),
        value: omega[i].to_degrees(),
        sigma: covariance[(i, i)].sqrt().to_degrees(),
        unit: "deg",
    })
}

impl CalibrationReport {
    /// The report of `calibration` for a sensor of `design`; `skipped` are the positions the
    /// dataset's conversion skipped (the rejected outliers are added here).
    pub fn new(calibration: &Calibration, design: &SensorDesign, skipped: &[Skipped]) -> Self {
        let imaging = &calibration.imaging;
        let cov = &imaging.covariance;
        let p = &calibration.params;
        let block = |o: usize| Matrix3::from_fn(|j, k| cov.matrix[(o + j, o + k)]);
        let mut parameters = vec![ParameterLine {
            name: "phi".into(),
            value: p.phi_rad.to_degrees(),
            sigma: cov.std_dev[0].to_degrees(),
            unit: "deg",
        }];
        parameters.extend(rotation_lines(
            "c_from_r",
            &p.c_from_r,
            &design.nominal_c_from_r,
            &block(1),
        ));
        let intrinsics = p.intrinsics.to_array();
        for (i, (name, unit)) in [
            ("ax", "px"),
            ("ay", "px"),
            ("u0", "px"),
            ("v0", "px"),
            ("k1", "1"),
            ("k2", "1"),
        ]
        .into_iter()
        .enumerate()
        {
            parameters.push(ParameterLine {
                name: name.into(),
                value: intrinsics[i],
                sigma: cov.std_dev[4 + i],
                unit,
            });
        }
        let nominal_i_from_r = design.nominal_c_from_i.transpose() * design.nominal_c_from_r;
        parameters.extend(rotation_lines(
            "i_from_r",
            &p.i_from_r,
            &nominal_i_from_r,
            &calibration.inclinometer.covariance,
        ));
        parameters.extend(rotation_lines(
            "c_from_i",
            &p.c_from_i,
            &design.nominal_c_from_i,
            &calibration.c_from_i_covariance,
        ));
        let mut accepted: Vec<SpotResidual> = imaging
            .residuals
            .iter()
            .filter(|r| !r.rejected)
            .copied()
            .collect();
        accepted.sort_by(|a, b| b.norm_px().total_cmp(&a.norm_px()));
        accepted.truncate(WORST_COUNT);
        let mut skipped: Vec<Skipped> = skipped.to_vec();
        skipped.extend(
            imaging
                .residuals
                .iter()
                .filter(|r| r.rejected)
                .map(|r| Skipped {
                    id: r.id,
                    reason: SkipReason::Outlier {
                        residual_px: r.norm_px(),
                    },
                }),
        );
        skipped.sort_by_key(|s| s.id);
        Self {
            format: CALIBRATION_REPORT_FORMAT,
            version: REPORT_VERSION,
            quality: calibration.quality.clone(),
            parameters,
            c_from_i: core::array::from_fn(|i| core::array::from_fn(|j| p.c_from_i[(i, j)])),
            spot_rms_px: imaging.rms_px,
            spot_rms_deg: imaging.rms_angle_rad.to_degrees(),
            expected_spot_rms_px: imaging.expected_rms_px,
            start_rms_deg: imaging.start_rms_angle_rad.to_degrees(),
            inclinometer_rms_deg: calibration.inclinometer.rms_angle_rad.to_degrees(),
            inclinometer_rms_axis_deg: calibration.inclinometer.rms_axis_rad.to_degrees(),
            scaled_condition: cov.scaled_condition,
            raw_condition: cov.condition,
            termination: format!("{:?}", imaging.termination),
            iterations: imaging.iterations,
            positions_used: imaging.residuals.iter().filter(|r| !r.rejected).count(),
            rejected: imaging
                .residuals
                .iter()
                .filter(|r| r.rejected)
                .copied()
                .collect(),
            worst: accepted,
            skipped,
            residuals: imaging.residuals.clone(),
        }
    }
}

fn format_value(value: f64, unit: &str) -> String {
    match unit {
        "px" => format!("{value:>12.4} px "),
        "deg" => format!("{value:>12.6} °  "),
        _ => format!("{value:>12.6}    "),
    }
}

impl fmt::Display for CalibrationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "Sensor calibration ([G] §3)")?;
        writeln!(f, "  {:<14} {:>16} {:>16}", "parameter", "value", "σ")?;
        for line in &self.parameters {
            writeln!(
                f,
                "  {:<14} {} {}",
                line.name,
                format_value(line.value, line.unit),
                format_value(line.sigma, line.unit)
            )?;
        }
        writeln!(
            f,
            "  (rotations: rotation vector from the nominal value, degrees)"
        )?;
        writeln!(f, "  c_from_i =")?;
        for row in &self.c_from_i {
            writeln!(
                f,
                "    [{:>10.6} {:>10.6} {:>10.6}]",
                row[0], row[1], row[2]
            )?;
        }
        writeln!(
            f,
            "  spot residual RMS      {:.4} px = {:.5}° (stated noise explains {:.4} px; start {:.4}°)",
            self.spot_rms_px, self.spot_rms_deg, self.expected_spot_rms_px, self.start_rms_deg
        )?;
        writeln!(
            f,
            "  inclinometer residual  {:.5}° RMS angle, {:.5}° RMS per axis",
            self.inclinometer_rms_deg, self.inclinometer_rms_axis_deg
        )?;
        writeln!(
            f,
            "  positions used {}, rejected {}, skipped in all {}; LM {} iterations, {}; condition {} (scaled {})",
            self.positions_used,
            self.rejected.len(),
            self.skipped.len(),
            self.iterations,
            self.termination,
            condition_text(self.raw_condition),
            condition_text(self.scaled_condition)
        )?;
        let list = |items: &[SpotResidual]| {
            items.iter().fold(String::new(), |mut s, r| {
                let _ = write!(s, " {} ({:.3} px);", r.id, r.norm_px());
                s
            })
        };
        for skipped in &self.skipped {
            writeln!(f, "  skipped {}: {}", skipped.id, skipped.reason)?;
        }
        writeln!(f, "  worst:{}", list(&self.worst))?;
        let q = &self.quality;
        for (what, chi) in [
            ("spots", &q.imaging_chi_square),
            ("inclinometer", &q.inclinometer_chi_square),
        ] {
            writeln!(
                f,
                "  χ² test ({what}): χ²/dof = {:.3} over {} dof, {:+.1} standard deviations from 1 (consistent within {:.3}–{:.3}, level {})",
                chi.variance_ratio,
                chi.dof,
                chi.sigmas_from_noise,
                chi.lower_bound,
                chi.upper_bound,
                chi.level
            )?;
        }
        if let Some(a) = &q.predicted_accuracy {
            writeln!(
                f,
                "  predicted attitude σ over the working range ({} poses): yaw {:.4}°, pitch {:.4}°, roll {:.4}° (noise floor {:.4}°, {:.4}°, {:.4}°)",
                a.poses,
                a.sigma_deg[0],
                a.sigma_deg[1],
                a.sigma_deg[2],
                a.floor_sigma_deg[0],
                a.floor_sigma_deg[1],
                a.floor_sigma_deg[2]
            )?;
        }
        for warning in &q.warnings {
            writeln!(f, "  warning: {warning}")?;
        }
        if q.good {
            writeln!(
                f,
                "  verdict: GOOD — both fits are consistent with the stated noise"
            )
        } else {
            for problem in &q.problems {
                writeln!(f, "  BAD FIT: {problem}")?;
            }
            Ok(())
        }
    }
}

/// mean |dev|, RMS and max |dev| of one angle, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AngleStatsDeg {
    /// Mean absolute deviation, degrees.
    pub mean_abs_deg: f64,
    /// RMS deviation, degrees.
    pub rms_deg: f64,
    /// Largest absolute deviation, degrees.
    pub max_abs_deg: f64,
}

impl From<AngleStats> for AngleStatsDeg {
    fn from(s: AngleStats) -> Self {
        Self {
            mean_abs_deg: s.mean_abs_rad.to_degrees(),
            rms_deg: s.rms_rad.to_degrees(),
            max_abs_deg: s.max_abs_rad.to_degrees(),
        }
    }
}

/// One verification position in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PositionDeviationDeg {
    /// The position.
    pub id: PositionId,
    /// The table's reading (yaw, pitch, roll), degrees.
    pub reference_deg: [f64; 3],
    /// measured − reference (yaw, pitch, roll), degrees.
    pub deviation_deg: [f64; 3],
}

/// One labelled verification.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerificationVariant {
    /// Short label ("calibrated", "ideal, nominal link", …).
    pub label: String,
    /// What the parameters and the link are.
    pub description: String,
    /// Statistics of the yaw deviations (α of [G] Eq. 10), degrees.
    pub yaw: AngleStatsDeg,
    /// Statistics of the pitch deviations (β), degrees.
    pub pitch: AngleStatsDeg,
    /// Statistics of the roll deviations (γ), degrees.
    pub roll: AngleStatsDeg,
    /// Every verification position's deviation, in run order.
    pub positions: Vec<PositionDeviationDeg>,
}

impl VerificationVariant {
    /// A labelled record of `verification`.
    pub fn new(label: &str, description: &str, verification: &Verification) -> Self {
        let [yaw, pitch, roll] = verification.stats.map(AngleStatsDeg::from);
        Self {
            label: label.into(),
            description: description.into(),
            yaw,
            pitch,
            roll,
            positions: verification
                .positions
                .iter()
                .map(|p| PositionDeviationDeg {
                    id: p.id,
                    reference_deg: [p.reference.alpha, p.reference.beta, p.reference.gamma]
                        .map(f64::to_degrees),
                    deviation_deg: p.deviation_rad.map(f64::to_degrees),
                })
                .collect(),
        }
    }

    /// The mean |dev| of (yaw, pitch, roll), degrees.
    pub fn mean_abs_deg(&self) -> [f64; 3] {
        [
            self.yaw.mean_abs_deg,
            self.pitch.mean_abs_deg,
            self.roll.mean_abs_deg,
        ]
    }
}

/// The judgement of a verification: PASS or FAIL per angle with both figures and their limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerificationJudgement {
    /// Whether every angle passed.
    pub pass: bool,
    /// Where the limits came from.
    pub limits: Limits,
    /// Yaw.
    pub yaw: AngleJudgement,
    /// Pitch.
    pub pitch: AngleJudgement,
    /// Roll.
    pub roll: AngleJudgement,
}

/// The verification report: every variant side by side, and the calibration's judgement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerificationReport {
    /// Always [`VERIFICATION_REPORT_FORMAT`].
    pub format: &'static str,
    /// Always [`REPORT_VERSION`].
    pub version: u32,
    /// Number of verification positions used.
    pub positions: usize,
    /// Positions skipped, with the reason.
    pub skipped: Vec<Skipped>,
    /// The variants (calibrated first).
    pub variants: Vec<VerificationVariant>,
    /// The calibrated variant judged (absent when there are no limits: a version 1 calibration
    /// file has no covariance to predict them from).
    pub judgement: Option<VerificationJudgement>,
}

impl VerificationReport {
    /// A report of `positions` used positions.
    pub fn new(
        positions: usize,
        skipped: Vec<Skipped>,
        variants: Vec<VerificationVariant>,
        judgement: Option<VerificationJudgement>,
    ) -> Self {
        Self {
            format: VERIFICATION_REPORT_FORMAT,
            version: REPORT_VERSION,
            positions,
            skipped,
            variants,
            judgement,
        }
    }

    /// Whether the calibration passed (true when not judged).
    pub fn passed(&self) -> bool {
        self.judgement.is_none_or(|j| j.pass)
    }
}

impl fmt::Display for VerificationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "Verification ([G] §4) at {} positions: deviation from the table, degrees",
            self.positions
        )?;
        writeln!(
            f,
            "  {:<28} {:>27} {:>27} {:>27}",
            "", "yaw mean|dev| rms max", "pitch mean|dev| rms max", "roll mean|dev| rms max"
        )?;
        for v in &self.variants {
            write!(f, "  {:<28}", v.label)?;
            for s in [v.yaw, v.pitch, v.roll] {
                write!(
                    f,
                    "  {:>8.5} {:>8.5} {:>8.5}",
                    s.mean_abs_deg, s.rms_deg, s.max_abs_deg
                )?;
            }
            writeln!(f)?;
        }
        for v in &self.variants {
            writeln!(f, "  {}: {}", v.label, v.description)?;
        }
        for skipped in &self.skipped {
            writeln!(f, "  skipped {}: {}", skipped.id, skipped.reason)?;
        }
        let Some(j) = &self.judgement else {
            return writeln!(
                f,
                "  not judged: the calibration file records no covariance (version 1); give --max-dev-deg"
            );
        };
        let source = match j.limits {
            Limits::Predicted { level } => format!(
                "limits predicted from the calibration's covariance and the stated noise, false-alarm level {level} per angle"
            ),
            Limits::User { .. } => "the user's limits on max |dev|".to_owned(),
        };
        writeln!(f, "  calibrated, judged ({source}):")?;
        for (name, a) in [("yaw", j.yaw), ("pitch", j.pitch), ("roll", j.roll)] {
            writeln!(
                f,
                "    {name:<5} {}  mean|dev| {:.5}° (limit {:.5}°), max|dev| {:.5}° (limit {:.5}°)",
                if a.pass { "PASS" } else { "FAIL" },
                a.mean_abs_deg,
                a.mean_abs_limit_deg,
                a.max_abs_deg,
                a.max_abs_limit_deg
            )?;
        }
        Ok(())
    }
}

/// A condition number for the text report, or that it was not computed.
fn condition_text(condition: Option<f64>) -> String {
    condition.map_or_else(|| "not computed".to_string(), |c| format!("{c:.2e}"))
}
