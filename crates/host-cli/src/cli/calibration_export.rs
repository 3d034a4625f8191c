//! `tscal calibration export CAL.json --blob OUT.bin`: the sensor's flash blob.

use std::path::PathBuf;

use anyhow::Context;

use tscal_dataset::VersionedFile;
use tscal_dataset::calibration::CalibrationFile;

/// Convert a calibration file to the sensor's flash blob.
///
/// The blob is tscal-core's calibration record (tscal-core `calibration`, format
/// version 1: 160 bytes, little-endian, CRC-32 protected).
#[derive(Debug, Clone, clap::Args)]
pub struct ExportArgs {
    /// The calibration file (`tscal-sensor-calibration` JSON).
    #[arg(value_name = "CAL.json")]
    pub calibration: PathBuf,
    /// Where to write the blob.
    #[arg(long, value_name = "OUT.bin")]
    pub blob: PathBuf,
    /// Replace an existing blob file. Default: refuse, before anything is read. A blob path
    /// that is the calibration file itself is always refused.
    #[arg(long)]
    pub force: bool,
    /// Print what was written as JSON.
    #[arg(long)]
    pub json: bool,
}

/// What was exported.
#[derive(Debug, serde::Serialize)]
struct Exported {
    blob: String,
    bytes: usize,
    sensor_id: u32,
    crc32: String,
}

/// Runs the command.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let _outputs = crate::output::Outputs::claim(&[&args.blob], &[&args.calibration], args.force)?;
    let file = CalibrationFile::load(&args.calibration)?;
    let record = file
        .to_core()
        .with_context(|| format!("{}: not a valid sensor record", args.calibration.display()))?;
    let blob = record.encode();
    crate::output::write(&args.blob, &blob)?;
    // The blob ends with its CRC-32, little-endian (tscal-core's layout table).
    let [.., c0, c1, c2, c3] = blob;
    let crc = u32::from_le_bytes([c0, c1, c2, c3]);
    let exported = Exported {
        blob: args.blob.display().to_string(),
        bytes: blob.len(),
        sensor_id: record.sensor_id(),
        crc32: format!("{crc:#010x}"),
    };
    if args.json {
        super::print_json("tscal-calibration-export", &exported)
    } else {
        println!(
            "wrote {} ({} bytes, sensor {}, CRC-32 {})",
            exported.blob, exported.bytes, exported.sensor_id, exported.crc32
        );
        Ok(())
    }
}
