//! `tscal verify sensor DATASET --calibration CAL.json`: attitude against the table ([G] §4).

use std::path::PathBuf;

use anyhow::Context;

use tscal_calibration::verify::verify_variants;
use tscal_dataset::VersionedFile;
use tscal_dataset::calibration::CalibrationFile;

/// Verify a sensor calibration against the table ([G] §4).
///
/// At every verification position of the dataset, the attitude from beam
/// and gravity (Wahba, [G] Eqs. 5–9) mapped back to table angles with the calibration's own
/// link (θ₀ = φ̂ − Hz₀, DESIGN §5), compared with the table's readings. Prints mean |dev|, RMS
/// and max of yaw, pitch and roll (degrees) for the calibration and, labelled, for the ideal
/// parameters with the nominal link and with a link fitted to the verification poses.
#[derive(Debug, Clone, clap::Args)]
pub struct VerifySensorArgs {
    /// The dataset with the verification positions.
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// The calibration file to verify.
    #[arg(long, value_name = "CAL.json")]
    pub calibration: PathBuf,
    /// Verify with a damaged, cut-off or unfinished recording: use the positions read and say
    /// what was skipped. Default: refuse it, saying what was read and that `tscal acquire
    /// --resume RUN.mcap` finishes it.
    #[arg(long)]
    pub accept_damaged: bool,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &VerifySensorArgs) -> anyhow::Result<()> {
    let (loaded, skipped) = super::load_run(&args.dataset, args.accept_damaged)?;
    super::note_skipped(&args.dataset, skipped.as_deref(), args.json);
    let calibration = CalibrationFile::load(&args.calibration)?;
    let report = verify_variants(&calibration, &loaded.run)
        .with_context(|| format!("{}: verification failed", args.dataset.display()))?;
    if args.json {
        super::print_json(&report)
    } else {
        print!("{report}");
        Ok(())
    }
}
