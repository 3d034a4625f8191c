//! The sensor's one-page report: the verdict, the figures, the parameters with σ and their
//! correlations, the spot and inclinometer residuals per position (rejected and skipped ones
//! marked with the reason), the verification per pose, the dataset's identity and the tool's.

use tscal_calibration::accuracy::Limits;
use tscal_calibration::calibrate::Calibration;
use tscal_calibration::report::{CalibrationReport, VerificationReport, VerificationVariant};
use tscal_calibration::run::PositionId;
use tscal_calibration::truth::TruthLine;
use tscal_dataset::SensorDataset;

use super::figure::{Rendered, render};
use super::html::{Page, RowMark, Table, num, sci, text};
use super::sensor::{
    DeviationFigure, InclinometerFigure, InclinometerResidual, InclinometerResiduals,
    PAPER_FIG7_MEAN_ABS_DEG, PAPER_FIG8_MEAN_ABS_DEG, PerPositionFigure, SpotResidualFigure,
    SpotResiduals,
};
use super::{FileIdentity, Provenance};

/// One line of a comparison with the paper.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PaperLine {
    /// What is compared.
    pub quantity: String,
    /// The paper's value.
    pub paper: f64,
    /// This run's value.
    pub this_run: f64,
}

/// The correlation matrix of the imaging fit's parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Correlation {
    /// Parameter names, in the matrix's order.
    pub names: Vec<String>,
    /// Rows of the matrix (unit diagonal).
    pub rows: Vec<Vec<f64>>,
}

impl Correlation {
    /// The imaging fit's ([G] Eqs. 11–14).
    pub fn of(calibration: &Calibration) -> Self {
        let cov = &calibration.imaging.covariance;
        let n = cov.names.len();
        Self {
            names: cov.names.clone(),
            rows: (0..n)
                .map(|i| (0..n).map(|j| cov.correlation[(i, j)]).collect())
                .collect(),
        }
    }
}

/// The inclinometer fit's residuals in degrees.
pub fn inclinometer_residuals(calibration: &Calibration) -> Vec<InclinometerResidual> {
    calibration
        .inclinometer
        .residuals
        .iter()
        .map(|(id, tilt)| InclinometerResidual {
            id: *id,
            eta_deg: tilt.eta.to_degrees(),
            mu_deg: tilt.mu.to_degrees(),
        })
        .collect()
}

/// Everything the sensor's page shows.
#[derive(Debug, Clone, Copy)]
pub struct SensorReport<'a> {
    /// Who wrote it, when.
    pub provenance: &'a Provenance,
    /// The dataset's file (absent for a simulation held in memory, as in the demo).
    pub file: Option<&'a FileIdentity>,
    /// The dataset (its source, sensor and instruments).
    pub dataset: &'a SensorDataset,
    /// The calibration's own report (absent when a stored calibration is reported on).
    pub calibration: Option<&'a CalibrationReport>,
    /// The stored calibration reported on instead of a fit: its file.
    pub stored_calibration: Option<&'a FileIdentity>,
    /// The correlations of the imaging fit's parameters (with a fit).
    pub correlation: Option<&'a Correlation>,
    /// The spot residuals.
    pub spot: SpotResiduals<'a>,
    /// The inclinometer residuals (with a fit).
    pub inclinometer: Option<InclinometerResiduals<'a>>,
    /// The verification (when the dataset has verification positions).
    pub verification: Option<&'a VerificationReport>,
    /// This run beside the paper (the demo).
    pub paper: &'a [PaperLine],
    /// Every parameter against the simulation's truth (the demo).
    pub truth: &'a [TruthLine],
}

/// A verification variant's figure: its file stem, a short label for table headings, and the
/// figure of [G] it reproduces with the paper's mean |dev|, if any.
type VariantFigure = (&'static str, &'static str, Option<(&'static str, [f64; 3])>);

/// The labels `verify_variants` gives, each with its [`VariantFigure`].
const VARIANT_FIGURES: [(&str, VariantFigure); 3] = [
    (
        "calibrated",
        (
            "fig7_calibrated",
            "calibrated",
            Some(("Fig. 7", PAPER_FIG7_MEAN_ABS_DEG)),
        ),
    ),
    (
        "ideal, link fitted to poses",
        (
            "fig8_ideal_fitted_link",
            "ideal, fitted link",
            Some(("Fig. 8", PAPER_FIG8_MEAN_ABS_DEG)),
        ),
    ),
    (
        "ideal, nominal link",
        (
            "verification_ideal_nominal_link",
            "ideal, nominal link",
            None,
        ),
    ),
];

/// The figure of a verification variant.
fn variant_figure(variant: &VerificationVariant) -> VariantFigure {
    VARIANT_FIGURES
        .iter()
        .find(|(label, _)| *label == variant.label)
        .map_or(("verification_other", "other", None), |(_, f)| *f)
}

impl super::Report for SensorReport<'_> {
    fn figures(&self) -> anyhow::Result<Vec<Rendered>> {
        let mut figures = vec![
            render(&SpotResidualFigure(self.spot))?,
            render(&PerPositionFigure(self.spot))?,
        ];
        if let Some(inclinometer) = self.inclinometer {
            figures.push(render(&InclinometerFigure(inclinometer))?);
        }
        for variant in self.verification.iter().flat_map(|v| &v.variants) {
            let (name, _, paper) = variant_figure(variant);
            figures.push(render(&DeviationFigure {
                name,
                variant,
                paper,
            })?);
        }
        Ok(figures)
    }

    fn html(&self, figures: &[Rendered]) -> String {
        let mut page = Page::new("Sensor calibration report", &self.provenance.line());
        self.verdict(&mut page);
        self.dataset_section(&mut page);
        page.figures(figures);
        self.parameters(&mut page);
        self.spot_section(&mut page);
        self.inclinometer_section(&mut page);
        self.verification_section(&mut page);
        self.paper_section(&mut page);
        self.provenance.section(&mut page);
        page.finish()
    }
}

impl SensorReport<'_> {
    /// The verdict, from the report records only (the fit's quality, the verification's
    /// figures).
    fn verdict(&self, page: &mut Page) {
        page.section("verdict", "Verdict");
        match (self.calibration, self.stored_calibration) {
            (Some(report), _) => {
                let quality = &report.quality;
                if quality.good {
                    page.verdict(true, "Calibration: the fit is consistent with the stated noise.");
                } else {
                    for problem in &quality.problems {
                        page.verdict(false, &format!("BAD FIT: {problem}"));
                    }
                }
                for warning in &quality.warnings {
                    page.paragraph(&format!("Warning: {warning}"));
                }
                for (fit, chi) in [
                    ("spot residuals (imaging fit)", &quality.imaging_chi_square),
                    ("inclinometer residuals", &quality.inclinometer_chi_square),
                ] {
                    page.paragraph(&format!(
                        "Two-sided χ² test of the {fit}: s²/σ² = {:.3} over {} degrees of freedom, {:+.1} standard deviations from the stated noise's 1 (good between {:.3} and {:.3}, false-alarm level {}).",
                        chi.variance_ratio,
                        chi.dof,
                        chi.sigmas_from_noise,
                        chi.lower_bound,
                        chi.upper_bound,
                        chi.level
                    ));
                }
                if let Some(accuracy) = &quality.predicted_accuracy {
                    let [y, p, r] = accuracy.sigma_deg;
                    let [fy, fp, fr] = accuracy.floor_sigma_deg;
                    page.paragraph(&format!(
                        "Predicted attitude accuracy over the sweeps' working range ({} poses): σ yaw {y:.4}°, pitch {p:.4}°, roll {r:.4}° (noise floor {fy:.4}°, {fp:.4}°, {fr:.4}°).",
                        accuracy.poses
                    ));
                }
            }
            (None, Some(file)) => page.paragraph(&format!(
                "Stored calibration {} reported on as it is (not refitted): spot residual RMS {:.4} px over the accepted positions; the stated spot σ explains {:.4} px.",
                file.line(),
                self.spot.rms_px,
                self.spot.expected_rms_px
            )),
            (None, None) => {}
        }
        if let Some(calibrated) = self
            .verification
            .and_then(|v| v.variants.iter().find(|v| v.label == "calibrated"))
        {
            let [y, p, r] = calibrated.mean_abs_deg();
            let [py, pp, pr] = PAPER_FIG7_MEAN_ABS_DEG;
            page.paragraph(&format!(
                "Verification, calibrated: mean |dev| yaw {y:.4}°, pitch {p:.4}°, roll {r:.4}° (the paper's Fig. 7: {py:.4}°, {pp:.4}°, {pr:.4}°)."
            ));
        }
    }

    fn dataset_section(&self, page: &mut Page) {
        page.section("dataset", "Dataset and instruments");
        let d = self.dataset;
        let s = &d.sensor;
        let a = &d.accuracies;
        let mut items = Vec::new();
        if let Some(file) = self.file {
            items.push(("file".to_owned(), file.line()));
        }
        items.extend([
            (
                "source".to_owned(),
                d.source.clone().unwrap_or_else(|| "not stated".to_owned()),
            ),
            (
                "camera".to_owned(),
                format!(
                    "{} × {} px, pixel pitch {} µm, focal length {} mm",
                    s.image_width_px, s.image_height_px, s.pixel_pitch_um, s.focal_length_mm
                ),
            ),
            (
                "stated accuracies (1σ)".to_owned(),
                format!(
                    "spot {} px; inclinometer {}° (range ±{}°); table {}″; station angles {}″, distance {} mm + {} ppm",
                    a.spot_sigma_px,
                    a.inclinometer_sigma_deg,
                    a.inclinometer_range_deg,
                    a.table_angle_sigma_arcsec,
                    a.station_angle_sigma_arcsec,
                    a.station_distance_sigma_mm,
                    a.station_distance_sigma_ppm
                ),
            ),
            (
                "positions".to_owned(),
                format!(
                    "imaging {} ({} without a spot), inclinometer {}, verification {}",
                    self.spot.residuals.len() + self.spot.no_spot.len(),
                    self.spot.no_spot.len(),
                    self.inclinometer.map_or(0, |i| i.residuals.len()),
                    self.verification.map_or(0, |v| v.positions)
                ),
            ),
        ]);
        if let Some(file) = self.stored_calibration {
            items.push(("calibration".to_owned(), file.line()));
        }
        page.definitions("instruments", &items);
    }

    fn parameters(&self, page: &mut Page) {
        let Some(report) = self.calibration else {
            return;
        };
        page.section("parameters", "Parameters");
        let mut table = Table::new(
            "parameter-table",
            "Every parameter with its standard deviation; rotations as the rotation vector from the nominal value",
            &["parameter", "value", "σ", "unit"],
        );
        for p in &report.parameters {
            let decimals = if p.unit == "px" { 4 } else { 7 };
            table.row(vec![
                text(p.name.clone()),
                num(p.value, decimals),
                sci(p.sigma, 3),
                text(p.unit),
            ]);
        }
        page.table(&table);
        let mut c_from_i = Table::new("c-from-i", "c_from_i (rows)", &["", "x", "y", "z"]);
        for (row, name) in report.c_from_i.iter().zip(["x", "y", "z"]) {
            c_from_i.row(vec![
                text(name),
                num(row[0], 8),
                num(row[1], 8),
                num(row[2], 8),
            ]);
        }
        page.table(&c_from_i);
        let mut fit = Table::new("fit-table", "The fits", &["quantity", "value"]);
        for (quantity, value) in [
            (
                "spot residual RMS",
                format!("{:.4} px = {:.5}°", report.spot_rms_px, report.spot_rms_deg),
            ),
            (
                "spot RMS the stated σ explains",
                format!("{:.4} px", report.expected_spot_rms_px),
            ),
            (
                "inclinometer residual RMS",
                format!(
                    "{:.5}° angle, {:.5}° per axis",
                    report.inclinometer_rms_deg, report.inclinometer_rms_axis_deg
                ),
            ),
            (
                "imaging positions",
                format!(
                    "{} used, {} rejected, {} skipped",
                    report.positions_used,
                    report.rejected.len(),
                    report.skipped.len()
                ),
            ),
            (
                "LM",
                format!("{} iterations, {}", report.iterations, report.termination),
            ),
            (
                "condition number (raw, scaled)",
                format!(
                    "{}, {}",
                    report
                        .raw_condition
                        .map_or_else(|| "not computed".to_owned(), |c| format!("{c:.2e}")),
                    report
                        .scaled_condition
                        .map_or_else(|| "not computed".to_owned(), |c| format!("{c:.2e}"))
                ),
            ),
        ] {
            fit.row(vec![text(quantity), text(value)]);
        }
        page.table(&fit);
        if let Some(correlation) = self.correlation {
            let mut header = vec![""];
            header.extend(correlation.names.iter().map(String::as_str));
            let mut table = Table::new(
                "correlation",
                "Correlation matrix of the imaging fit's parameters",
                &header,
            );
            for (name, row) in correlation.names.iter().zip(&correlation.rows) {
                let mut cells = vec![text(name.clone())];
                cells.extend(row.iter().map(|r| num(*r, 3)));
                table.row(cells);
            }
            page.table(&table);
        }
    }

    fn spot_section(&self, page: &mut Page) {
        page.section("spot-residuals", "Spot residuals per imaging position");
        let mut rows: Vec<(usize, RowMark, Vec<super::html::Cell>)> = self
            .spot
            .residuals
            .iter()
            .map(|r| {
                let (mark, status) = if r.rejected {
                    (RowMark::Rejected, "rejected: gross error (robust step)")
                } else {
                    (RowMark::Plain, "used")
                };
                (
                    r.id.index,
                    mark,
                    vec![
                        num(r.id.index as f64, 0),
                        num(r.u_px, 2),
                        num(r.v_px, 2),
                        num(r.du_px, 4),
                        num(r.dv_px, 4),
                        num(r.norm_px(), 4),
                        text(status),
                    ],
                )
            })
            .collect();
        rows.extend(self.spot.no_spot.iter().map(|p: &PositionId| {
            (
                p.index,
                RowMark::Skipped,
                vec![
                    num(p.index as f64, 0),
                    text("—"),
                    text("—"),
                    text("—"),
                    text("—"),
                    text("—"),
                    text("skipped: the camera saw no spot"),
                ],
            )
        }));
        rows.sort_by_key(|(index, _, _)| *index);
        let mut table = Table::new(
            "spot-table",
            "Spot residual (measured − model) per imaging position",
            &[
                "position", "u [px]", "v [px]", "du [px]", "dv [px]", "|r| [px]", "status",
            ],
        )
        .scrolling();
        for (_, mark, cells) in rows {
            table.marked_row(mark, cells);
        }
        page.table(&table);
    }

    fn inclinometer_section(&self, page: &mut Page) {
        page.section(
            "inclinometer-residuals",
            "Inclinometer residuals per position",
        );
        let Some(inclinometer) = self.inclinometer else {
            page.paragraph("A stored calibration holds no inclinometer fit to report on.");
            return;
        };
        let mut table = Table::new(
            "inclinometer-table",
            "Inclinometer residual (measured − model) per position",
            &["position", "η residual [deg]", "μ residual [deg]", "status"],
        )
        .scrolling();
        for r in inclinometer.residuals {
            table.row(vec![
                num(r.id.index as f64, 0),
                num(r.eta_deg, 6),
                num(r.mu_deg, 6),
                text("used"),
            ]);
        }
        page.table(&table);
    }

    fn verification_section(&self, page: &mut Page) {
        page.section("verification", "Verification per pose");
        let Some(verification) = self.verification else {
            page.paragraph("The dataset has no verification positions.");
            return;
        };
        let mut summary = Table::new(
            "verification-summary",
            "Deviation from the table, degrees: mean |dev|, RMS and max per angle, beside the paper's mean |dev|",
            &[
                "variant",
                "yaw mean",
                "yaw RMS",
                "yaw max",
                "pitch mean",
                "pitch RMS",
                "pitch max",
                "roll mean",
                "roll RMS",
                "roll max",
                "paper mean (yaw, pitch, roll)",
            ],
        );
        for v in &verification.variants {
            let mut cells = vec![text(v.label.clone())];
            for s in [v.yaw, v.pitch, v.roll] {
                cells.extend([
                    num(s.mean_abs_deg, 5),
                    num(s.rms_deg, 5),
                    num(s.max_abs_deg, 5),
                ]);
            }
            cells.push(match variant_figure(v).2 {
                Some((figure, p)) => text(format!("{figure}: {}, {}, {}", p[0], p[1], p[2])),
                None => text("—"),
            });
            summary.row(cells);
        }
        page.table(&summary);
        if let Some(j) = &verification.judgement {
            let source = match j.limits {
                Limits::Predicted { level } => format!(
                    "predicted from the calibration's covariance and the stated noise (false-alarm level {level} per angle)"
                ),
                Limits::User { .. } => "given by the user (--max-dev-deg)".to_owned(),
            };
            let mut judged = Table::new(
                "verification-judgement",
                &format!("The calibrated verification beside its limits, degrees: {source}"),
                &[
                    "angle",
                    "mean |dev|",
                    "mean |dev| limit",
                    "max |dev|",
                    "max |dev| limit",
                    "judgement",
                ],
            );
            for (name, a) in [("yaw", j.yaw), ("pitch", j.pitch), ("roll", j.roll)] {
                judged.row(vec![
                    text(name),
                    num(a.mean_abs_deg, 5),
                    num(a.mean_abs_limit_deg, 5),
                    num(a.max_abs_deg, 5),
                    num(a.max_abs_limit_deg, 5),
                    text(if a.pass { "PASS" } else { "FAIL" }),
                ]);
            }
            page.table(&judged);
        }
        for v in &verification.variants {
            page.paragraph(&format!("{}: {}", v.label, v.description));
        }
        let Some(first) = verification.variants.first() else {
            return;
        };
        let mut header = vec![
            "position".to_owned(),
            "table yaw [deg]".to_owned(),
            "table pitch [deg]".to_owned(),
            "table roll [deg]".to_owned(),
        ];
        for v in &verification.variants {
            for axis in ["yaw", "pitch", "roll"] {
                header.push(format!("{} {axis} [deg]", variant_figure(v).1));
            }
        }
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        let mut table = Table::new(
            "verification-table",
            "Deviation (measured − table) per verification pose, for every variant",
            &header,
        )
        .scrolling();
        for (k, pose) in first.positions.iter().enumerate() {
            let mut cells = vec![
                num(pose.id.index as f64, 0),
                num(pose.reference_deg[0], 4),
                num(pose.reference_deg[1], 4),
                num(pose.reference_deg[2], 4),
            ];
            for v in &verification.variants {
                let d = v
                    .positions
                    .get(k)
                    .map_or([f64::NAN; 3], |p| p.deviation_deg);
                cells.extend(d.map(|x| num(x, 5)));
            }
            table.row(cells);
        }
        page.table(&table);
    }

    fn paper_section(&self, page: &mut Page) {
        if self.paper.is_empty() && self.truth.is_empty() {
            return;
        }
        page.section("paper", "Against the paper and the truth");
        if !self.paper.is_empty() {
            let mut table = Table::new(
                "paper-table",
                "This run beside [G] Table 1, §4 and Figs. 7–8",
                &["quantity", "paper", "this run"],
            );
            for line in self.paper {
                table.row(vec![
                    text(line.quantity.clone()),
                    num(line.paper, 5),
                    num(line.this_run, 5),
                ]);
            }
            page.table(&table);
        }
        if !self.truth.is_empty() {
            let mut table = Table::new(
                "truth-table",
                "Every parameter against the simulation's truth (angles in degrees)",
                &["parameter", "error", "σ", "error / σ"],
            );
            for line in self.truth {
                table.row(vec![
                    text(line.name.clone()),
                    sci(line.error, 3),
                    sci(line.sigma, 3),
                    num(line.error_in_sigma, 2),
                ]);
            }
            page.table(&table);
        }
    }
}
