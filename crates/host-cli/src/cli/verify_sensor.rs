//! `tscal verify sensor DATASET --calibration CAL.json`: attitude against the table ([G] §4).

use std::path::PathBuf;

use anyhow::Context;

use tscal_calibration::accuracy::Limits;
use tscal_calibration::verify::{VERIFY_LEVEL, verify_with_limits};
use tscal_dataset::VersionedFile;
use tscal_dataset::calibration::CalibrationFile;

/// Verify a sensor calibration against the table ([G] §4).
///
/// At every verification position of the dataset, the attitude from beam
/// and gravity (Wahba, [G] Eqs. 5–9) mapped back to table angles with the calibration's own
/// link (θ₀ = φ̂ − Hz₀, DESIGN §5), compared with the table's readings. Prints mean |dev|, RMS
/// and max of yaw, pitch and roll (degrees) for the calibration and, labelled, for the ideal
/// parameters with the nominal link and with a link fitted to the verification poses.
/// Positions whose readings cannot be used (no spot, a flagged inclinometer reading) are skipped
/// and listed.
///
/// Then judges the calibration: PASS or FAIL per angle, comparing its mean |dev| and max |dev|
/// with the limits the calibration's covariance and the dataset's stated noise predict (their
/// upper quantiles; a right calibration fails an angle with probability 0.001), or with
/// --max-dev-deg. Exits with status 1 on FAIL.
#[derive(Debug, Clone, clap::Args)]
pub struct VerifySensorArgs {
    /// The dataset with the verification positions.
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// The calibration file to verify.
    #[arg(long, value_name = "CAL.json")]
    pub calibration: PathBuf,
    /// Your own limits on max |dev| of yaw, pitch and roll, degrees, instead of the predicted
    /// ones (needed for a version 1 calibration file, which has no covariance).
    #[arg(long, value_name = "YAW,PITCH,ROLL", value_delimiter = ',')]
    pub max_dev_deg: Option<Vec<f64>>,
    /// Verify with a damaged, cut-off or unfinished recording: use the positions read and say
    /// what was skipped. Default: refuse it, saying what was read and that `tscal acquire
    /// --resume RUN.mcap` finishes it.
    #[arg(long)]
    pub accept_damaged: bool,
    /// Print the report as JSON (`tscal-verification-report`) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &VerifySensorArgs) -> anyhow::Result<()> {
    let (loaded, skipped) = super::load_run(&args.dataset, args.accept_damaged)?;
    super::note_skipped(&args.dataset, skipped.as_deref(), args.json);
    let calibration = CalibrationFile::load(&args.calibration)?;
    let limits = match &args.max_dev_deg {
        Some(d) => {
            anyhow::ensure!(
                d.len() == 3 && d.iter().all(|x| x.is_finite() && *x > 0.0),
                "--max-dev-deg: give three positive limits YAW,PITCH,ROLL in degrees"
            );
            Some(Limits::User {
                max_dev_deg: [d[0], d[1], d[2]],
            })
        }
        None => calibration.covariance.as_ref().map(|_| Limits::Predicted {
            level: VERIFY_LEVEL,
        }),
    };
    let mut report = verify_with_limits(&calibration, &loaded.run, limits)
        .with_context(|| format!("{}: verification failed", args.dataset.display()))?;
    let mut skipped = loaded.skipped_in(tscal_calibration::run::Sweep::Verification);
    skipped.append(&mut report.skipped);
    skipped.sort_by_key(|s| s.id);
    report.skipped = skipped;
    if args.json {
        super::print_json("tscal-verification-report", &report)?;
    } else {
        super::print_text(&report)?;
    }
    match &report.judgement {
        Some(j) if !j.pass => {
            let failed: Vec<&str> = [("yaw", j.yaw), ("pitch", j.pitch), ("roll", j.roll)]
                .iter()
                .filter(|(_, a)| !a.pass)
                .map(|(n, _)| *n)
                .collect();
            anyhow::bail!(
                "{}: verification FAIL ({}) with {}",
                args.dataset.display(),
                failed.join(", "),
                args.calibration.display()
            )
        }
        _ => Ok(()),
    }
}
