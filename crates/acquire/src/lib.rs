//! The automated calibration run of [G] §4 ("less than 30 minutes without
//! human intervention") over the instruments' serial ports, or over the simulator's virtual
//! instruments, recorded to MCAP.
//!
//! - [`plan`]: the plan file (which positions, how many samples, the bench's design);
//! - [`config`]: the instruments configuration (dialects, baud rates, timeouts, addresses);
//! - the instruments: the traits of `tscal_drivers::instruments`, over real drivers or scripted;
//! - [`sequencer`]: per position move, settle, re-lock, read (one face or two), average,
//!   record;
//! - [`log`]: the drivers' and the sequencer's `tracing` events, captured for the recording;
//! - [`topics`], [`recording`]: the MCAP layout, the writer and the prefix reader;
//! - [`dataset`]: a recording as a `tscal_dataset::SensorDataset`, and [`load_any`];
//! - [`simulated`] (feature `simulated`): the virtual bench over ptys.
//!
//! Resuming (`--resume RUN.mcap`) repairs the file in place: the readable prefix of the old
//! file (every completed position) is copied into `RUN.mcap.partial`, which then replaces
//! `RUN.mcap` (an atomic rename) before the remaining positions are measured into it.

#![warn(missing_docs)]

pub mod config;
pub mod dataset;
pub mod log;
pub mod plan;
pub mod recording;
pub mod samples;
pub mod sequencer;
#[cfg(feature = "simulated")]
pub mod simulated;
pub mod topics;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

pub use config::InstrumentsConfig;
pub use dataset::{LoadError, load_any};
pub use plan::Plan;
pub use recording::{Recovered, read_recording};
pub use sequencer::{AcquireError, Instruments, Outcome, Progress};
pub use tscal_dataset::VersionedFile;

use recording::{RecordingError, RecordingWriter};

/// Where a run writes, and what it continues.
#[derive(Debug, Clone)]
pub struct Target<'a> {
    /// The recording to write.
    pub out: &'a Path,
    /// The readable prefix of an interrupted recording to continue (its plan is the run's).
    pub resume: Option<&'a Recovered>,
}

/// Records a run: writes the header, the plan and the instruments' identities (`station`
/// asked over GeoCOM, `table axes` as a Zaber table's start-up found them; the others as
/// `descriptions` gives them), copies a resumed recording's
/// positions, measures the remaining positions, and finishes the file — also when the run
/// stops on an instrument fault or a stop request, so the file is always complete and valid
/// (only a crash leaves it without its summary, readable up to the last position).
pub fn record(
    instruments: &mut Instruments,
    plan: &Plan,
    target: &Target<'_>,
    descriptions: &BTreeMap<String, String>,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<Outcome, AcquireError> {
    let station = instruments
        .station
        .identity()
        .map_err(|failure| AcquireError::Instrument {
            position: "setup".into(),
            failure: Box::new(failure),
            attempts: 1,
        })?;
    let mut identities = descriptions.clone();
    identities.insert("station".into(), station);
    if let Some(axes) = &instruments.table_axes {
        identities.insert("table axes".into(), config::describe_axes(axes));
    }

    let partial = partial_path(target.out);
    let mut writer = RecordingWriter::create(&partial, plan, &identities)?;
    let done = match target.resume {
        Some(recovered) => {
            for m in &recovered.messages {
                writer.write_bytes(m.topic, m.log_time_ns, &m.data)?;
            }
            recovered.positions.len()
        }
        None => 0,
    };
    writer.flush()?;
    std::fs::rename(&partial, target.out).map_err(|source| RecordingError::Io {
        path: target.out.to_owned(),
        source,
    })?;
    let outcome = sequencer::run(instruments, plan, &mut writer, done, stop, progress);
    // Finish in every case: a stopped run still leaves a complete file.
    let finished = writer.finish();
    let outcome = outcome?;
    finished?;
    Ok(outcome)
}

/// The file a recording is written to before it replaces `out`.
fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.as_os_str().to_owned();
    name.push(".partial");
    PathBuf::from(name)
}
