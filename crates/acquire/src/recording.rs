//! The MCAP recording of a run: writing it position by position (each position closes a chunk
//! and flushes the file, so a crash loses at most the position in progress), and reading back
//! the intact prefix of a complete, interrupted, cut-off or damaged file.
//!
//! File layout: the header (profile `tscal`), three metadata records — `tscal.plan` (`plan`: the
//! plan as JSON), `tscal.instruments` (one entry per instrument: its identity and port) and
//! `tscal.bench` (what `--resume` compares, [`BENCH_METADATA`]) — then one
//! uncompressed chunk per position holding the messages of [`Topic`], then (when the run ended
//! normally, by an instrument fault or on a stop request — Ctrl-C, SIGTERM, SIGHUP) the summary,
//! footer and end magic.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use mcap::records::{MessageHeader, Metadata, Record};
use serde::Serialize;

use super::plan::{Plan, RunKind};
use super::scan::{Damage, NotMcap, scan};
use super::topics::Topic;
use tscal_dataset::{FileError, VersionedFile};

/// The metadata record holding the plan.
pub const PLAN_METADATA: &str = "tscal.plan";
/// The metadata record holding the instruments' identities.
pub const INSTRUMENTS_METADATA: &str = "tscal.instruments";
/// The metadata record holding what makes the bench this bench, for `--resume` to compare:
/// the station's model, serial number and firmware, each instrument's dialect and baud rate
/// (not its port, which may change between sessions), the simulation's seed.
pub const BENCH_METADATA: &str = "tscal.bench";

/// Why a recording cannot be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file could not be created, written, renamed or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (the disk is full, the file was closed under it).
    #[error("{path}: writing MCAP: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        #[source]
        source: Box<mcap::McapError>,
    },
    /// Not an MCAP file at all (no magic, or the header is unreadable).
    #[error("{path}: not an MCAP recording: {source}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What is missing at its start.
        #[source]
        source: NotMcap,
    },
    /// The readable part holds no plan: the file was cut off before its metadata, or was not
    /// written by `tscal acquire`.
    #[error(
        "{path}: no `{PLAN_METADATA}` metadata: not a tscal recording, or cut off at its start"
    )]
    NoPlan {
        /// The file.
        path: PathBuf,
    },
    /// The recorded plan is invalid.
    #[error("{path}: the recorded plan: {source}")]
    Plan {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        source: Box<FileError>,
    },
    /// A `/position` message is not a position record.
    #[error("{path}: message #{index} on /position: {source}")]
    Position {
        /// The file.
        path: PathBuf,
        /// The message's index in the file.
        index: usize,
        /// What serde found.
        #[source]
        source: serde_json::Error,
    },
}

/// Nanoseconds since the Unix epoch, now (0 for a clock before 1970).
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// An MCAP recording being written.
pub struct RecordingWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<Topic, u16>,
    sequence: u32,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .field("sequence", &self.sequence)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter {
    /// Creates (or truncates) `path` and writes the header, the channels and the metadata
    /// (the plan, the instruments' identities, the bench's identity).
    pub fn create(
        path: &Path,
        plan: &Plan,
        instruments: &BTreeMap<String, String>,
        bench: &BTreeMap<String, String>,
    ) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mcap_error = |source| RecordingError::Mcap {
            path: path.to_owned(),
            source: Box::new(source),
        };
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            // Chunks close only on flush: one chunk per position.
            .chunk_size(None)
            .profile("tscal")
            .create(BufWriter::new(file))
            .map_err(mcap_error)?;
        let mut channels = BTreeMap::new();
        for topic in Topic::ALL {
            let schema = writer
                .add_schema(topic.schema_name(), "jsonschema", topic.schema().as_bytes())
                .map_err(mcap_error)?;
            let channel = writer
                .add_channel(schema, topic.name(), "json", &BTreeMap::new())
                .map_err(mcap_error)?;
            channels.insert(topic, channel);
        }
        writer
            .write_metadata(&Metadata {
                name: PLAN_METADATA.to_owned(),
                metadata: BTreeMap::from([("plan".to_owned(), plan.to_json())]),
            })
            .map_err(mcap_error)?;
        writer
            .write_metadata(&Metadata {
                name: INSTRUMENTS_METADATA.to_owned(),
                metadata: instruments.clone(),
            })
            .map_err(mcap_error)?;
        writer
            .write_metadata(&Metadata {
                name: BENCH_METADATA.to_owned(),
                metadata: bench.clone(),
            })
            .map_err(mcap_error)?;
        writer.flush().map_err(mcap_error)?;
        Ok(Self {
            path: path.to_owned(),
            writer,
            channels,
            sequence: 0,
        })
    }

    fn mcap_error(&self, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.path.clone(),
            source: Box::new(source),
        }
    }

    /// Writes one message's bytes (JSON) on `topic`.
    pub fn write_bytes(
        &mut self,
        topic: Topic,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        // Every topic got its channel in `create`.
        let channel_id = self.channels[&topic];
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.mcap_error(e))
    }

    /// Writes one record as JSON on `topic`.
    pub fn write_json<T: Serialize>(
        &mut self,
        topic: Topic,
        log_time_ns: u64,
        message: &T,
    ) -> Result<(), RecordingError> {
        // The message records are plain structs of numbers and strings: serialising cannot
        // fail (serde_json fails only on non-string map keys or a failing Serialize impl).
        let data = serde_json::to_vec(message).expect("plain records always serialise");
        self.write_bytes(topic, log_time_ns, &data)
    }

    /// Closes the current chunk and flushes the file: what was written so far survives a
    /// crash.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.writer.flush().map_err(|e| self.mcap_error(e))
    }

    /// Writes the summary and footer: the file is complete.
    pub fn finish(mut self) -> Result<(), RecordingError> {
        self.writer.finish().map_err(|e| self.mcap_error(e))?;
        Ok(())
    }
}

/// One message read back.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// The channel (instrument or position record) it was written on.
    pub topic: Topic,
    /// Its log time, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// The message body as written: JSON of the topic's schema.
    pub data: Vec<u8>,
}

/// A `/position` message: the dataset record of one position.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct PositionMessage {
    /// When the position was recorded, in Foxglove's time format (for its timeline).
    pub timestamp: FoxgloveTime,
    /// The run (sweep) the position belongs to.
    pub run: RunKind,
    /// The position's index within its run.
    pub id: u32,
    /// The averaged readings of the position, as the dataset file stores them.
    pub position: tscal_dataset::Position,
}

/// Foxglove's `{sec, nsec}` time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct FoxgloveTime {
    /// Whole seconds since the Unix epoch.
    pub sec: u64,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

impl FoxgloveTime {
    /// The time of `ns` nanoseconds since the epoch.
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            // < 1e9 fits u32.
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// What could be read from a recording.
#[derive(Debug, Clone)]
pub struct Recovered {
    /// The recorded plan.
    pub plan: Plan,
    /// The instruments' identities.
    pub instruments: BTreeMap<String, String>,
    /// What makes the bench this bench (see [`BENCH_METADATA`]); `None` in a recording made
    /// before this was recorded.
    pub bench: Option<BTreeMap<String, String>>,
    /// The messages of every completed position, in file order (messages of a position cut
    /// off before its `/position` record are dropped).
    pub messages: Vec<RecordedMessage>,
    /// The completed positions, in measuring order.
    pub positions: Vec<PositionMessage>,
    /// Where reading stopped before the end, when the file is damaged or cut off (`None` for a
    /// complete, intact file).
    pub damage: Option<Damage>,
}

impl Recovered {
    /// The positions the plan has.
    pub fn planned(&self) -> usize {
        self.plan.positions().len()
    }

    /// What was read and what was not, in one line, when the file is damaged, cut off or
    /// incomplete: `read 129 of 261 positions; chunk 131 damaged (CRC mismatch) at byte
    /// 5 312 004; `tscal acquire --resume RUN.mcap` finishes it`. `None` for a complete file
    /// with every planned position.
    pub fn shortfall(&self, path: &Path) -> Option<String> {
        let planned = self.planned();
        if self.damage.is_none() && self.positions.len() >= planned {
            return None;
        }
        let read = format!("read {} of {planned} positions", self.positions.len());
        let why = match &self.damage {
            Some(damage) => damage.to_string(),
            None => "the run was stopped before its end".to_owned(),
        };
        Some(format!(
            "{read}; {why}; `tscal acquire --resume {}` finishes it",
            path.display()
        ))
    }
}

/// Reads the intact prefix of a recording: everything up to the first damaged record or chunk
/// (the end of a cut-off file, an unfinished chunk of a crashed run, a chunk whose CRC does not
/// match). Never panics, whatever the bytes ([`crate::scan`]).
pub fn read_recording(path: &Path) -> Result<Recovered, RecordingError> {
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_recording(&bytes, path)
}

/// [`read_recording`] over bytes in memory; `path` only names the file in errors.
pub fn parse_recording(bytes: &[u8], path: &Path) -> Result<Recovered, RecordingError> {
    let scanned = scan(bytes).map_err(|source| RecordingError::NotMcap {
        path: path.to_owned(),
        source,
    })?;
    let mut topics: BTreeMap<u16, Topic> = BTreeMap::new();
    let mut plan_json = None;
    let mut instruments = BTreeMap::new();
    let mut bench = None;
    let mut messages = Vec::new();
    for record in scanned.records {
        match record {
            Record::Channel(channel) => {
                if let Some(topic) = Topic::from_name(&channel.topic) {
                    topics.insert(channel.id, topic);
                }
            }
            Record::Metadata(metadata) if metadata.name == PLAN_METADATA => {
                plan_json = metadata.metadata.get("plan").cloned();
            }
            Record::Metadata(metadata) if metadata.name == INSTRUMENTS_METADATA => {
                instruments = metadata.metadata;
            }
            Record::Metadata(metadata) if metadata.name == BENCH_METADATA => {
                bench = Some(metadata.metadata);
            }
            Record::Message { header, data } => {
                if let Some(&topic) = topics.get(&header.channel_id) {
                    messages.push(RecordedMessage {
                        topic,
                        log_time_ns: header.log_time,
                        data: data.into_owned(),
                    });
                }
            }
            _ => {}
        }
    }
    let plan_json = plan_json.ok_or_else(|| RecordingError::NoPlan {
        path: path.to_owned(),
    })?;
    let plan = Plan::parse(&plan_json, path).map_err(|source| RecordingError::Plan {
        path: path.to_owned(),
        source: Box::new(source),
    })?;
    let last_done = messages
        .iter()
        .rposition(|m| m.topic == Topic::Position)
        .map_or(0, |i| i + 1);
    messages.truncate(last_done);
    let positions = messages
        .iter()
        .enumerate()
        .filter(|(_, m)| m.topic == Topic::Position)
        .map(|(index, m)| {
            serde_json::from_slice(&m.data).map_err(|source| RecordingError::Position {
                path: path.to_owned(),
                index,
                source,
            })
        })
        .collect::<Result<Vec<PositionMessage>, _>>()?;
    Ok(Recovered {
        plan,
        instruments,
        bench,
        messages,
        positions,
        damage: scanned.damage,
    })
}
