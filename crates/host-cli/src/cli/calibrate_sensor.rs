//! `tscal calibrate sensor DATASET --out CAL.json`: the integrated calibration ([G] §3).

use std::path::PathBuf;

use anyhow::Context;

use tscal_calibration::calibrate::{CalibrationOptions, Outliers, calibrate};
use tscal_calibration::file::calibration_file;
use tscal_calibration::provenance::provenance;
use tscal_calibration::report::CalibrationReport;

/// Calibrate the attitude sensor from a dataset ([G] §3).
///
/// Fits the imaging model by Levenberg–Marquardt ([G] Eqs. 11–14),
/// the inclinometer by Procrustes ([G] Eqs. 15–20), c_from_i by [G] Eq. 21. Prints every
/// parameter with its σ, the positions skipped and why (no spot, a flagged inclinometer
/// reading, a rejected outlier), both fits' two-sided χ² tests against the dataset's stated σ,
/// the predicted yaw, pitch and roll σ over the sweeps' working range, and the verdict. A BAD
/// FIT names its likely cause (inclinometer axes swapped or a sign flipped, stated σ too large
/// by ×N, …), exits with status 1 and writes no calibration unless --force.
#[derive(Debug, Clone, clap::Args)]
pub struct CalibrateSensorArgs {
    /// The dataset (`tscal-sensor-dataset` JSON) with the imaging and inclinometer sweeps.
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// Where to write the calibration file (`tscal-sensor-calibration` JSON): the parameters,
    /// their covariance, the verdict, the tool's version, the date, the dataset's path and its
    /// SHA-256.
    #[arg(long, value_name = "CAL.json")]
    pub out: PathBuf,
    /// The sensor's serial number, stored in the calibration and its flash blob.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub sensor_id: u32,
    /// Keep every spot in a plain least-squares fit. Default: a Huber-robust fit rejects spots
    /// whose residual exceeds 5·√2 σ of the stated spot noise, and the rest is refitted.
    #[arg(long)]
    pub keep_outliers: bool,
    /// Replace an existing --out (or --write-problem) file, and write the calibration even when
    /// the verdict is BAD FIT (the file records the verdict; the exit status is still 1).
    /// Default: refuse an existing output before anything runs, and write nothing on BAD FIT.
    /// An output that is the dataset itself (same path, symbolic or hard link) is always refused.
    #[arg(long)]
    pub force: bool,
    /// Calibrate from a damaged, cut-off or unfinished recording: use the positions read and
    /// say in the report what was skipped. Default: refuse it, saying what was read and that
    /// `tscal acquire --resume RUN.mcap` finishes it.
    #[arg(long)]
    pub accept_damaged: bool,
    /// Also write the imaging least-squares problem (observations as the LM sees them, the
    /// closed-form start, the solution) to this file, for external solvers (`bench/`).
    #[arg(long, value_name = "PROBLEM.json")]
    pub write_problem: Option<PathBuf>,
    /// Print the report as JSON (`tscal-calibration-report`) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &CalibrateSensorArgs) -> anyhow::Result<()> {
    let outputs: Vec<&std::path::Path> = std::iter::once(args.out.as_path())
        .chain(args.write_problem.as_deref())
        .collect();
    let _outputs = crate::output::Outputs::claim(&outputs, &[&args.dataset], args.force)?;
    let (loaded, skipped) = super::load_run(&args.dataset, args.accept_damaged)?;
    super::note_skipped(&args.dataset, skipped.as_deref(), args.json);
    let outliers = if args.keep_outliers {
        Outliers::Keep
    } else {
        Outliers::Reject
    };
    let options = CalibrationOptions::default().with_outliers(outliers);
    let calibration = calibrate(&loaded.run, &options)
        .with_context(|| format!("{}: calibration failed", args.dataset.display()))?;
    let report = CalibrationReport::new(&calibration, &loaded.run.design, &loaded.skipped);
    if args.json {
        super::print_json("tscal-calibration-report", &report)?;
    } else {
        super::print_text(&report)?;
    }
    let bad = calibration.quality.problems.first();
    if bad.is_none() || args.force {
        if let Some(path) = &args.write_problem {
            let problem = tscal_calibration::problem_file::problem_file(&loaded.run, &calibration)?;
            crate::output::write(path, tscal_dataset::to_pretty_json(&problem).as_bytes())?;
        }
        let source = args.dataset.display().to_string();
        let bytes = std::fs::read(&args.dataset)
            .with_context(|| format!("reading {}", args.dataset.display()))?;
        let mut file = calibration_file(&calibration, &source, args.sensor_id);
        file.provenance = Some(provenance(
            concat!("tscal ", env!("CARGO_PKG_VERSION")),
            &source,
            &bytes,
        ));
        tscal_dataset::save_file(&args.out, &file)?;
        if !args.json {
            println!("calibration written to {}", args.out.display());
        }
    }
    if let Some(problem) = bad {
        let written = if args.force {
            format!("calibration written to {} (--force)", args.out.display())
        } else {
            "no calibration written (--force writes it)".to_owned()
        };
        anyhow::bail!("{}: BAD FIT, {written}: {problem}", args.dataset.display());
    }
    Ok(())
}
