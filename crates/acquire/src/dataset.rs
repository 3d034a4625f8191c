//! A recording as a sensor dataset (`tscal_dataset::SensorDataset`), and [`load_any`], which
//! reads either a recording or a JSON dataset, so the calibration and the verification take
//! both.
//!
//! A position recorded without a centroid but with a raw window (`/sensor/raw_window`, a
//! sensor that sends its pixels rather than the spot) gets the firmware's centroid of that
//! window, computed here (`tscal_calibration::frames`); [`dataset_of_recording_windows`] does
//! that for every position that has a window.

use std::path::{Path, PathBuf};

use std::collections::BTreeMap;

use tscal_calibration::frames::{FrameCentroids, spot_of_frame};
use tscal_dataset::frame::GreyFrame;
use tscal_dataset::{FileError, SensorDataset, Spot};

use super::plan::RunKind;
use super::recording::{RecordingError, Recovered, read_recording};
use super::scan::MAGIC;
use super::topics::{RawImageMessage, Topic};

/// Why a run file cannot be loaded as a dataset.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// A JSON dataset that does not load (its error names the file, position and field).
    #[error(transparent)]
    Dataset(#[from] FileError),
    /// A recording that cannot be read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The recording has no default-pose record: it was cut off before its first position.
    #[error(
        "{path}: the recording holds no position (it stopped before the default pose was measured)"
    )]
    NoDefaultPose {
        /// The file.
        path: PathBuf,
    },
    /// A damaged or incomplete recording whose intact positions do not make a dataset (a
    /// sweep is empty, the default pose is missing).
    #[error("{path}: {shortfall}; the positions read do not make a dataset: {source}")]
    Incomplete {
        /// The file.
        path: PathBuf,
        /// What was read and what was not ([`Recovered::shortfall`]).
        shortfall: String,
        /// Why the positions read are not a dataset.
        #[source]
        source: Box<LoadError>,
    },
    /// A raw window message that is not a `mono8` `foxglove.RawImage` of the sensor.
    #[error("{path}: raw window {index}: {why}")]
    BadWindow {
        /// The file.
        path: PathBuf,
        /// The window's index among the recording's windows.
        index: usize,
        /// What is wrong with it.
        why: String,
    },
    /// The file could not be opened to look at its first bytes.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// The dataset a recording holds: the plan's sensor design and accuracies and every
/// completed position in its run. A cut-off recording gives the positions before the cut; it
/// is validated like a JSON dataset (`docs/dataset.md`).
pub fn dataset_of_recording(
    recovered: &Recovered,
    path: &Path,
) -> Result<SensorDataset, LoadError> {
    dataset_with_spots(recovered, path, Windows::WhereNoCentroid).map(|(dataset, _)| dataset)
}

/// [`dataset_of_recording`] with every spot that has a raw window recomputed from it on the
/// host with the firmware's centroid, and what the windows' centroids found (quality, unusable
/// windows).
pub fn dataset_of_recording_windows(
    recovered: &Recovered,
    path: &Path,
) -> Result<(SensorDataset, FrameCentroids), LoadError> {
    dataset_with_spots(recovered, path, Windows::Everywhere)
}

/// Which positions get the centroid of their raw window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Windows {
    /// Those recorded without a centroid.
    WhereNoCentroid,
    /// All that have one.
    Everywhere,
}

fn dataset_with_spots(
    recovered: &Recovered,
    path: &Path,
    use_windows: Windows,
) -> Result<(SensorDataset, FrameCentroids), LoadError> {
    let windows = raw_windows(recovered, path)?;
    let mut found = FrameCentroids::default();
    let mut spot_of = |p: &super::recording::PositionMessage, log_time_ns: u64| {
        let recorded = &p.position.spot;
        let wanted =
            use_windows == Windows::Everywhere || !matches!(recorded, Spot::Centroid { .. });
        match windows.get(&log_time_ns) {
            Some((frame, u, v)) if wanted => {
                let name = format!("{} #{} raw window", p.run.name(), p.id);
                spot_of_frame(&name, frame, *u, *v, &mut found)
            }
            _ => recorded.clone(),
        }
    };
    let position_times: Vec<u64> = recovered
        .messages
        .iter()
        .filter(|m| m.topic == Topic::Position)
        .map(|m| m.log_time_ns)
        .collect();
    let mut positions = recovered.positions.iter().zip(&position_times);
    let (default_pose, default_time) = positions
        .find(|(p, _)| p.run == RunKind::Default)
        .ok_or_else(|| LoadError::NoDefaultPose {
            path: path.to_owned(),
        })?;
    let plan = &recovered.plan;
    let mut default_position = default_pose.position.clone();
    default_position.spot = spot_of(default_pose, *default_time);
    let mut dataset = SensorDataset::new(plan.sensor.clone(), plan.accuracies, default_position);
    dataset.source = Some(match recovered.instruments.get("station") {
        Some(station) => format!("tscal acquire ({station})"),
        None => "tscal acquire".to_owned(),
    });
    for (p, &time) in recovered.positions.iter().zip(&position_times) {
        let run = match p.run {
            RunKind::Default => continue,
            RunKind::Imaging => &mut dataset.runs.imaging,
            RunKind::Inclinometer => &mut dataset.runs.inclinometer,
            RunKind::Verification => &mut dataset.runs.verification,
        };
        let mut position = p.position.clone();
        position.spot = spot_of(p, time);
        run.push(position);
    }
    // The dataset crate validates on parsing; its JSON form is the one place the checks run.
    let json = tscal_dataset::to_pretty_json(&dataset);
    Ok((tscal_dataset::parse_sensor_dataset(&json, path)?, found))
}

/// Every raw window of the recording, decoded, with its origin on the sensor, by the log time
/// of the position it belongs to (both are written with the same time).
fn raw_windows(
    recovered: &Recovered,
    path: &Path,
) -> Result<BTreeMap<u64, (GreyFrame, u32, u32)>, LoadError> {
    use base64::Engine;
    let mut windows = BTreeMap::new();
    for (index, m) in recovered
        .messages
        .iter()
        .filter(|m| m.topic == Topic::RawWindow)
        .enumerate()
    {
        let bad = |why: String| LoadError::BadWindow {
            path: path.to_owned(),
            index,
            why,
        };
        let message: RawImageMessage =
            serde_json::from_slice(&m.data).map_err(|e| bad(e.to_string()))?;
        if message.encoding != "mono8" || message.step != message.width {
            return Err(bad(format!(
                "encoding {} with step {} for width {}: only packed mono8 is written",
                message.encoding, message.step, message.width
            )));
        }
        let origin = message
            .origin_px()
            .ok_or_else(|| bad(format!("frame_id `{}` names no origin", message.frame_id)))?;
        let pixels = base64::engine::general_purpose::STANDARD
            .decode(&message.data)
            .map_err(|e| bad(format!("data: {e}")))?;
        let frame = GreyFrame::from_pixels(
            message.width,
            message.height,
            8,
            pixels.into_iter().map(u16::from).collect(),
        )
        .map_err(|e| bad(e.to_string()))?;
        windows.insert(m.log_time_ns, (frame, origin.0, origin.1));
    }
    Ok(windows)
}

/// A run file's dataset, and what a recording's dataset lacks.
#[derive(Debug, Clone)]
pub struct LoadedRunFile {
    /// The dataset (of a recording: its intact positions).
    pub dataset: SensorDataset,
    /// For a recording that is damaged, cut off or stopped before its end: what was read and
    /// what was not ([`Recovered::shortfall`]). `None` for a JSON dataset or a complete
    /// recording.
    pub shortfall: Option<String>,
}

/// Loads a run from either kind of file, as [`load_any`] does, and says what a damaged or
/// incomplete recording lacks.
pub fn load_run_file(path: &Path) -> Result<LoadedRunFile, LoadError> {
    if is_recording(path)? {
        let recovered = read_recording(path)?;
        let shortfall = recovered.shortfall(path);
        let dataset =
            dataset_of_recording(&recovered, path).map_err(|source| match &shortfall {
                Some(shortfall) => LoadError::Incomplete {
                    path: path.to_owned(),
                    shortfall: shortfall.clone(),
                    source: Box::new(source),
                },
                None => source,
            })?;
        Ok(LoadedRunFile { dataset, shortfall })
    } else {
        Ok(LoadedRunFile {
            dataset: tscal_dataset::load_sensor_dataset(path)?,
            shortfall: None,
        })
    }
}

/// Loads a run from either kind of file: an MCAP recording of `tscal acquire` (recognised by
/// its magic bytes, whatever its extension) or a JSON sensor dataset. A damaged or incomplete
/// recording gives its intact positions ([`load_run_file`] says what is missing).
pub fn load_any(path: &Path) -> Result<SensorDataset, LoadError> {
    load_run_file(path).map(|loaded| loaded.dataset)
}

/// Whether the file starts with the MCAP magic.
fn is_recording(path: &Path) -> Result<bool, LoadError> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let read = std::fs::File::open(path)
        .and_then(|mut f| {
            let mut n = 0;
            while n < head.len() {
                match f.read(&mut head[n..])? {
                    0 => break,
                    k => n += k,
                }
            }
            Ok(n)
        })
        .map_err(|source| LoadError::Io {
            path: path.to_owned(),
            source,
        })?;
    Ok(head[..read] == MAGIC[..])
}
