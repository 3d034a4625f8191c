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
#[doc(hidden)]
pub mod fuzzing;
pub mod log;
pub mod plan;
pub mod recording;
pub mod samples;
pub mod scan;
pub mod sequencer;
#[cfg(feature = "simulated")]
pub mod simulated;
pub mod topics;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

pub use config::InstrumentsConfig;
pub use dataset::{LoadError, LoadedRunFile, load_any, load_run_file};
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
    /// What makes the bench this bench, recorded as [`recording::BENCH_METADATA`] (with the
    /// station's identity added, as asked over GeoCOM): each instrument's dialect and baud rate
    /// without its port, the simulation's seed. A resumed recording must have been made on the
    /// same bench.
    pub bench: &'a BTreeMap<String, String>,
}

/// The differences between the bench a recording was made on and the bench now, one line each
/// (`station: recorded "TS15 serial 1", now "TS16 serial 2"`); empty for the same bench. A
/// recording made before the bench was recorded is compared by its station alone.
pub fn bench_differences(recovered: &Recovered, now: &BTreeMap<String, String>) -> Vec<String> {
    let station_only;
    let recorded = match &recovered.bench {
        Some(bench) => bench,
        None => {
            station_only = recovered
                .instruments
                .get("station")
                .map(|s| BTreeMap::from([("station".to_owned(), s.clone())]))
                .unwrap_or_default();
            &station_only
        }
    };
    let keys: std::collections::BTreeSet<&String> = if recovered.bench.is_some() {
        recorded.keys().chain(now.keys()).collect()
    } else {
        recorded.keys().collect()
    };
    let shown = |v: Option<&String>| v.map_or("nothing".to_owned(), |v| format!("{v:?}"));
    keys.into_iter()
        .filter(|key| recorded.get(*key) != now.get(*key))
        .map(|key| {
            format!(
                "{key}: recorded {}, now {}",
                shown(recorded.get(key)),
                shown(now.get(key))
            )
        })
        .collect()
}

/// Records a run: writes the header, the plan and the instruments' identities (`station`
/// asked over GeoCOM, `table axes` as a Zaber table's start-up found them; the others as
/// `descriptions` gives them), copies a resumed recording's positions (after checking it was
/// made on the same bench, [`bench_differences`]), measures the remaining positions, and
/// finishes the file — also when the run stops on an instrument fault or a stop request, so the
/// file is always complete and valid (only a crash leaves it without its summary, readable up
/// to the last position).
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
    let mut bench = target.bench.clone();
    identities.insert("station".into(), station.clone());
    bench.insert("station".into(), station);
    if let Some(axes) = &instruments.table_axes {
        identities.insert("table axes".into(), config::describe_axes(axes));
        bench.insert("table axes".into(), config::describe_axes(axes));
    }
    if let Some(recovered) = target.resume {
        let differences = bench_differences(recovered, &bench);
        if !differences.is_empty() {
            return Err(AcquireError::OtherBench { differences });
        }
    }

    let partial = partial_path(target.out);
    let mut writer = RecordingWriter::create(&partial, plan, &identities, &bench)?;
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
