//! `tscal report sensor DATASET --plots DIR [--calibration CAL.json]`: the calibration and
//! verification reports of a dataset with their figures.

use std::path::PathBuf;

use anyhow::Context;

use crate::report::SpotResiduals;
use tscal_calibration::calibrate::{
    CalibrationOptions, SpotResidual, accepted_rms_px, calibrate, residuals_under,
};
use tscal_calibration::file::calibration_file;
use tscal_calibration::report::{CalibrationReport, VerificationReport};
use tscal_calibration::verify::verify_variants;
use tscal_dataset::VersionedFile;
use tscal_dataset::calibration::CalibrationFile;

/// Calibration and verification reports of a dataset, with figures.
///
/// Calibrates the dataset (as `tscal calibrate sensor` does, without writing a calibration
/// file), or with `--calibration` takes a stored one as it is; verifies it at the dataset's
/// verification positions, prints the reports and writes the figures as SVG and PNG: spot residual
/// vectors over the image, residual per position, and the yaw, pitch, roll deviations per
/// verification position for the calibration and for the ideal parameters ([G] Figs. 7–8).
#[derive(Debug, Clone, clap::Args)]
pub struct ReportSensorArgs {
    /// The dataset (`tscal-sensor-dataset` JSON).
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// Directory for the figures (created if needed).
    #[arg(long, value_name = "DIR")]
    pub plots: PathBuf,
    /// A calibration file to report on instead of calibrating the dataset: the spot residuals
    /// of the dataset's imaging positions under it (px) and its verification.
    #[arg(long, value_name = "CAL.json")]
    pub calibration: Option<PathBuf>,
    /// Replace existing figures in the --plots directory. Default: refuse, before anything
    /// runs.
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
    plots: Vec<String>,
}

/// Runs the command.
pub fn run(args: &ReportSensorArgs) -> anyhow::Result<()> {
    let inputs: Vec<&std::path::Path> = std::iter::once(args.dataset.as_path())
        .chain(args.calibration.as_deref())
        .collect();
    let _outputs = crate::report::claim_plots(&args.plots, &inputs, args.force)?;
    let (loaded, skipped) = super::load_run(&args.dataset, args.accept_damaged)?;
    super::note_skipped(&args.dataset, skipped.as_deref(), args.json);
    let (file, report, residuals): (
        CalibrationFile,
        Option<CalibrationReport>,
        Vec<SpotResidual>,
    ) = match &args.calibration {
        Some(path) => {
            let file = CalibrationFile::load(path)?;
            let residuals = residuals_under(&loaded.run, &file).with_context(|| {
                format!(
                    "{}: spot residuals under {}",
                    args.dataset.display(),
                    path.display()
                )
            })?;
            (file, None, residuals)
        }
        None => {
            let calibration = calibrate(&loaded.run, &CalibrationOptions::default())
                .with_context(|| format!("{}: calibration failed", args.dataset.display()))?;
            let report = CalibrationReport::new(&calibration, &loaded.run.design, &loaded.skipped);
            let file = calibration_file(&calibration, &args.dataset.display().to_string(), 0);
            let residuals = report.residuals.clone();
            (file, Some(report), residuals)
        }
    };
    let spot_rms_px = accepted_rms_px(&residuals);
    let verification = if loaded.run.verification.is_empty() {
        None
    } else {
        Some(verify_variants(&file, &loaded.run).context("verifying")?)
    };
    let empty = VerificationReport::new(0, Vec::new(), Vec::new(), None);
    let plots = crate::report::write_plots(
        &args.plots,
        SpotResiduals {
            residuals: &residuals,
            spot_rms_px,
        },
        verification.as_ref().unwrap_or(&empty),
    )?;
    let plots: Vec<String> = plots.iter().map(|p| p.display().to_string()).collect();
    if args.json {
        return super::print_json(&Reports {
            calibration: report,
            spot_rms_px,
            verification,
            plots,
        });
    }
    match (&report, &args.calibration) {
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
    for p in &plots {
        println!("wrote {p}");
    }
    Ok(())
}
