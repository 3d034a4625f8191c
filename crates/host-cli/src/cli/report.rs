//! `tscal report sensor DATASET --plots DIR`: the calibration and verification reports of a
//! dataset with their figures.

use std::path::PathBuf;

use anyhow::Context;

use crate::sensor::calibrate::{CalibrationOptions, calibrate};
use crate::sensor::file::CalibrationFile;
use crate::sensor::report::{CalibrationReport, VerificationReport};
use crate::sensor::verify::verify_variants;

/// Calibration and verification reports of a dataset, with figures.
///
/// Calibrates the dataset (as `tscal calibrate sensor` does, without writing a calibration
/// file), verifies it at the dataset's verification positions, prints both reports and writes the
/// figures as SVG: spot residual vectors over the image, residual per position, and the yaw,
/// pitch, roll deviations per verification position for the calibration and for the ideal
/// parameters ([G] Figs. 7–8).
#[derive(Debug, Clone, clap::Args)]
pub struct ReportSensorArgs {
    /// The dataset (`tscal-sensor-dataset` JSON).
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// Directory for the figures (created if needed).
    #[arg(long, value_name = "DIR")]
    pub plots: PathBuf,
    /// Print the reports as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Both reports, for `--json`.
#[derive(Debug, serde::Serialize)]
struct Reports {
    calibration: CalibrationReport,
    verification: Option<VerificationReport>,
    plots: Vec<String>,
}

/// Runs the command.
pub fn run(args: &ReportSensorArgs) -> anyhow::Result<()> {
    let loaded = super::load_run(&args.dataset)?;
    let calibration = calibrate(&loaded.run, &CalibrationOptions::default())
        .with_context(|| format!("{}: calibration failed", args.dataset.display()))?;
    let report = CalibrationReport::new(&calibration, &loaded.run.design, &loaded.no_spot);
    let file = CalibrationFile::new(&calibration, &args.dataset.display().to_string(), 0);
    let verification = if loaded.run.verification.is_empty() {
        None
    } else {
        Some(verify_variants(&file, &loaded.run).context("verifying")?)
    };
    let empty = VerificationReport {
        positions: 0,
        variants: Vec::new(),
    };
    let plots = crate::report::write_plots(
        &args.plots,
        &report,
        verification.as_ref().unwrap_or(&empty),
    )?;
    let plots: Vec<String> = plots.iter().map(|p| p.display().to_string()).collect();
    if args.json {
        super::print_json(&Reports {
            calibration: report,
            verification,
            plots,
        })
    } else {
        print!("{report}");
        if let Some(v) = &verification {
            print!("{v}");
        }
        for p in &plots {
            println!("wrote {p}");
        }
        Ok(())
    }
}
