//! `tscal report sensor DATASET [--plots DIR] [--html REPORT.html] [--calibration CAL.json]`:
//! the calibration and verification reports of a dataset with their figures and one HTML page;
//! `tscal report ntheo`: the same for an N-theodolite calibration and measurement.

use std::path::PathBuf;

use anyhow::Context;

use crate::report::Report as _;
use crate::report::ntheo_page::{Measurement, NtheoReport};
use crate::report::sensor::{InclinometerResiduals, SpotResiduals};
use crate::report::sensor_page::{Correlation, SensorReport, inclinometer_residuals};
use crate::report::{FileIdentity, Provenance};
use tscal_calibration::calibrate::{
    CalibrationOptions, accepted_rms_px, calibrate, residuals_under,
};
use tscal_calibration::file::calibration_file;
use tscal_calibration::report::{CalibrationReport, VerificationReport};
use tscal_calibration::verify::verify_variants;
use tscal_dataset::VersionedFile;
use tscal_dataset::calibration::CalibrationFile;

/// Calibration and verification reports of a dataset, with figures and one HTML page.
///
/// Calibrates the dataset (as `tscal calibrate sensor` does, without writing a calibration
/// file), or with `--calibration` takes a stored one as it is; verifies it at the dataset's
/// verification positions and prints the reports. `--plots DIR` writes the figures as SVG and
/// PNG: the spot residual vectors over the image (drawn ×200, with a scale arrow), the spot
/// residual per imaging position and the inclinometer residual per position (each with its RMS
/// and the stated σ), and the yaw, pitch, roll deviations per verification position for the
/// calibration and for the ideal parameters, beside the paper's mean |dev| ([G] Figs. 7–8).
/// `--html REPORT.html` writes one self-contained page (it opens offline; the figures are
/// inlined): the verdict, the figures, the parameters with σ and their correlation matrix, the
/// residuals per position with rejected and skipped ones marked, the verification per pose, the
/// dataset's path and SHA-256, its instruments, and the tool's version and the date.
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("outputs").required(true).multiple(true).args(["plots", "html"])))]
pub struct ReportSensorArgs {
    /// The dataset (`tscal-sensor-dataset` JSON, or an MCAP recording).
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// Directory for the figures, SVG and PNG (created if needed).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Write the report as one self-contained HTML file.
    #[arg(long, value_name = "REPORT.html")]
    pub html: Option<PathBuf>,
    /// A calibration file to report on instead of calibrating the dataset: the spot residuals
    /// of the dataset's imaging positions under it (px) and its verification.
    #[arg(long, value_name = "CAL.json")]
    pub calibration: Option<PathBuf>,
    /// Replace existing figures or an existing page. Default: refuse, before anything is
    /// written. An output that is one of the inputs (same path, symbolic or hard link) is always
    /// refused.
    #[arg(long)]
    pub force: bool,
    /// Report on a damaged, cut-off or unfinished recording: use the positions read and say
    /// what was skipped. Default: refuse it, saying what was read and that `tscal acquire
    /// --resume RUN.mcap` finishes it.
    #[arg(long)]
    pub accept_damaged: bool,
    /// Print the reports as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The reports, for `--json`.
#[derive(Debug, serde::Serialize)]
struct Reports {
    /// The calibration's own report (absent with `--calibration`: the file is not refitted).
    calibration: Option<CalibrationReport>,
    /// The RMS of the dataset's spot residuals over the accepted positions, px.
    spot_rms_px: f64,
    verification: Option<VerificationReport>,
    /// Every file written (figures and page).
    plots: Vec<String>,
    /// The dataset's path, size and SHA-256.
    dataset: FileIdentity,
    /// The tool, the date and the command line.
    provenance: Provenance,
}

/// Runs the command.
pub fn run(args: &ReportSensorArgs) -> anyhow::Result<()> {
    let (dataset, loaded, skipped) =
        super::load_dataset_and_run(&args.dataset, args.accept_damaged)?;
    super::note_skipped(&args.dataset, skipped.as_deref(), args.json);
    let provenance = Provenance::now();
    let file = FileIdentity::of(&args.dataset)?;
    let stored = args
        .calibration
        .as_deref()
        .map(FileIdentity::of)
        .transpose()?;
    let (cal_file, fit, residuals) = match &args.calibration {
        Some(path) => {
            let cal_file = CalibrationFile::load(path)?;
            let residuals = residuals_under(&loaded.run, &cal_file).with_context(|| {
                format!(
                    "{}: spot residuals under {}",
                    args.dataset.display(),
                    path.display()
                )
            })?;
            (cal_file, None, residuals)
        }
        None => {
            let calibration = calibrate(&loaded.run, &CalibrationOptions::default())
                .with_context(|| format!("{}: calibration failed", args.dataset.display()))?;
            let report = CalibrationReport::new(&calibration, &loaded.run.design, &loaded.skipped);
            let cal_file = calibration_file(&calibration, &args.dataset.display().to_string(), 0);
            let residuals = report.residuals.clone();
            (cal_file, Some((calibration, report)), residuals)
        }
    };
    let spot_rms_px = accepted_rms_px(&residuals);
    let verification = if loaded.run.verification.is_empty() {
        None
    } else {
        Some(verify_variants(&cal_file, &loaded.run).context("verifying")?)
    };
    let correlation = fit.as_ref().map(|(c, _)| Correlation::of(c));
    let inclinometer = fit.as_ref().map(|(c, _)| inclinometer_residuals(c));
    let design = &loaded.run.design;
    let report = fit.as_ref().map(|(_, r)| r);
    let page = SensorReport {
        provenance: &provenance,
        file: Some(&file),
        dataset: &dataset,
        calibration: report,
        stored_calibration: stored.as_ref(),
        correlation: correlation.as_ref(),
        spot: SpotResiduals {
            residuals: &residuals,
            rms_px: spot_rms_px,
            // A stored calibration is not refitted: every accepted residual keeps both its
            // degrees of freedom, σ√2.
            expected_rms_px: report.map_or(
                loaded.run.accuracy.spot_sigma_px * std::f64::consts::SQRT_2,
                |r| r.expected_spot_rms_px,
            ),
            no_spot: &crate::report::sensor::no_spot(&loaded),
            image_px: (f64::from(design.width_px), f64::from(design.height_px)),
        },
        inclinometer: inclinometer.as_deref().zip(report).map(|(residuals, r)| {
            InclinometerResiduals {
                residuals,
                rms_axis_deg: r.inclinometer_rms_axis_deg,
                sigma_deg: loaded.run.accuracy.tilt_sigma_rad.to_degrees(),
            }
        }),
        verification: verification.as_ref(),
        paper: &[],
        truth: &[],
    };
    let inputs: Vec<&std::path::Path> = std::iter::once(args.dataset.as_path())
        .chain(args.calibration.as_deref())
        .collect();
    let written = page.write(
        args.plots.as_deref(),
        args.html.as_deref(),
        &inputs,
        args.force,
    )?;
    let written: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    if args.json {
        return super::print_json(
            "tscal-sensor-report",
            &Reports {
                calibration: report.cloned(),
                spot_rms_px,
                verification,
                plots: written,
                dataset: file,
                provenance,
            },
        );
    }
    match (report, &args.calibration) {
        (Some(report), _) => print!("{report}"),
        (None, Some(path)) => println!(
            "calibration {} (not refitted): spot residual RMS {spot_rms_px:.4} px over the {} accepted of {} imaging positions of {}",
            path.display(),
            residuals.iter().filter(|r| !r.rejected).count(),
            residuals.len(),
            args.dataset.display()
        ),
        (None, None) => {}
    }
    if let Some(v) = &verification {
        print!("{v}");
    }
    print_written(&written);
    Ok(())
}

fn print_written(written: &[String]) {
    for p in written {
        println!("wrote {p}");
    }
}

/// An N-theodolite measurement's report, with figures and one HTML page.
///
/// Measures the angles file with the calibrated system (as `tscal ntheo measure` does) and
/// writes, with `--plots DIR`, the figures as SVG and PNG: the measuring volume from above and
/// from the side ([W] Fig. 9's view) with the stations, the points, their bars and each point's
/// 1σ error ellipsoid, drawn ×N (a 1-2-5 step chosen for the dataset so that a typical
/// ellipsoid is about 30 px long, printed in the title) with a scale arrow; and each bar's
/// measured − nominal length per placement with its 1σ, beside the paper's where the angles
/// file carries them (`reference_mm`, as the Table IV fixture does). `--html REPORT.html` writes
/// one self-contained page with the verdict, the figures, the stations' poses with σ, every
/// point (miss distance, σ, ellipsoid), every bar, the input files' paths and SHA-256, and the
/// tool's version and the date.
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("outputs").required(true).multiple(true).args(["plots", "html"])))]
pub struct ReportNtheoArgs {
    /// The angles to measure (`tscal-ntheo-aims` JSON; its bars are the lengths to report).
    #[arg(value_name = "ANGLES")]
    pub angles: PathBuf,
    /// The system file (`tscal-ntheo-system` JSON).
    #[arg(long, value_name = "SYSTEM.json")]
    pub system: PathBuf,
    /// The aims the system was calibrated from (`tscal-ntheo-aims` JSON): its bars, measured
    /// with the calibrated system, are reported too and drawn in the volume.
    #[arg(long, value_name = "AIMS.json")]
    pub calibration_aims: Option<PathBuf>,
    /// Directory for the figures, SVG and PNG (created if needed).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Write the report as one self-contained HTML file.
    #[arg(long, value_name = "REPORT.html")]
    pub html: Option<PathBuf>,
    /// Replace existing figures or an existing page. Default: refuse, before anything is
    /// written. An output that is one of the inputs (same path, symbolic or hard link) is always
    /// refused.
    #[arg(long)]
    pub force: bool,
    /// Print what was written as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The report's view of a measured angles file.
fn measurement(m: &super::ntheo::Measured) -> Measurement<'_> {
    Measurement {
        aims: &m.aims,
        points: &m.measurement.points,
        lengths: &m.measurement.lengths,
    }
}

/// Runs `tscal report ntheo`.
pub fn run_ntheo(args: &ReportNtheoArgs) -> anyhow::Result<()> {
    let measured = super::ntheo::measure_files(&args.angles, &args.system)?;
    let calibration = args
        .calibration_aims
        .as_deref()
        .map(|aims| super::ntheo::measure_files(aims, &args.system))
        .transpose()?;
    let provenance = Provenance::now();
    let files = [
        Some(&args.angles),
        Some(&args.system),
        args.calibration_aims.as_ref(),
    ]
    .into_iter()
    .flatten()
    .map(|p| FileIdentity::of(p))
    .collect::<anyhow::Result<Vec<_>>>()?;
    let report = NtheoReport {
        provenance: &provenance,
        files: &files,
        system: &measured.system,
        measured: measurement(&measured),
        calibration: calibration.as_ref().map(measurement),
    };
    let inputs: Vec<&std::path::Path> = [&args.angles, &args.system]
        .into_iter()
        .chain(args.calibration_aims.as_ref())
        .map(PathBuf::as_path)
        .collect();
    let written = report.write(
        args.plots.as_deref(),
        args.html.as_deref(),
        &inputs,
        args.force,
    )?;
    let written: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    if args.json {
        return super::print_json(
            "tscal-ntheo-report",
            &serde_json::json!({
                "bars": report.bar_deviations(),
                "written": written,
                "files": files,
                "provenance": provenance,
            }),
        );
    }
    for bar in report.bar_deviations() {
        println!(
            "bar {}: measured − nominal {:+.3} ± {:.3} mm{}",
            bar.label,
            bar.deviation_mm,
            bar.sigma_mm,
            bar.paper_mm
                .map_or(String::new(), |p| format!(" (paper {p:+.3} mm)"))
        );
    }
    print_written(&written);
    Ok(())
}
