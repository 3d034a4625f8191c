//! The run: at start-up the station is prepared (ATR, lock, tracking) and, for face I only,
//! turned into face I; then for every planned position, move the table and wait until it
//! settles, re-lock the station if it lost the prism, read station (in face I, or in both faces
//! reduced to face I), inclinometer and sensor (several samples, averaged: mean, n, spread and
//! the spread of the mean σ/√n kept), and write the position to the recording, flushed.
//! Generic over the instrument traits, so it runs the same over serial ports, ptys or scripted
//! test doubles.
//!
//! Faults: an exchange that failed transiently (timeout, corrupted reply) is retried up to the
//! plan's `retries` times; then, or at once for a permanent failure (closed port, refused
//! command), the run stops with [`AcquireError::Instrument`] naming the instrument, the
//! position and the last reply. The positions already written stay in the recording. A stop
//! request (Ctrl-C) is honoured between positions. Every retry, recovery, re-lock and stop is
//! a `tracing` event (target `tscal_acquire::sequencer`), and every event the
//! [`Instruments::log`] queue captured is written to the recording's `/log` channel before the
//! position it happened at.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;
use tscal_dataset::{InclinometerReading, Position, Spot, StationReading, TableAnglesDeg};

use super::config::Faces;
use super::log::{LogMessage, LogQueue};
use super::plan::{Plan, PlannedPosition};
use super::recording::{FoxgloveTime, PositionMessage, RecordingError, RecordingWriter, now_ns};
use super::samples::{Averaged, average, average_direction};
use super::topics::{RawImageMessage, Topic};
use tscal_drivers::instruments::{
    ExchangeFailure, Inclinometer, RotaryTable, Sensor, SensorSample, Station, StationSample,
    TiltStatus, TwoFaceSample,
};
use tscal_drivers::table::zaber::ZaberAxisInfo;

const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / core::f64::consts::PI;

/// The four instruments of the bench, each behind its trait: the drivers on serial ports
/// (whichever dialect the configuration chooses), on the simulator's ptys, or test doubles.
pub struct Instruments {
    /// The total station.
    pub station: Box<dyn Station>,
    /// The rotary table.
    pub table: Box<dyn RotaryTable>,
    /// The inclinometer.
    pub inclinometer: Box<dyn Inclinometer>,
    /// The attitude sensor.
    pub sensor: Box<dyn Sensor>,
    /// Which faces the station measures in.
    pub faces: Faces,
    /// What a Zaber table's start-up found (identity, scale, flags, homing), for the
    /// recording; `None` for other tables.
    pub table_axes: Option<[ZaberAxisInfo; 3]>,
    /// The captured log the run writes to the recording's `/log` channel (a queue no layer
    /// feeds stays empty, see [`crate::log`]).
    pub log: LogQueue,
}

impl std::fmt::Debug for Instruments {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instruments").finish_non_exhaustive()
    }
}

/// Why a run stopped before its end.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AcquireError {
    /// An instrument failed and retrying did not help (or could not: the port closed, the
    /// command was refused, the prism cannot be found).
    #[error(
        "{position}: {failure} — after {attempts} attempt(s); the positions before it are recorded"
    )]
    Instrument {
        /// The position (`imaging #17 (α 5°, β −12°, γ 0°)`), or `setup` before the first.
        position: String,
        /// The failure of the last attempt (the instrument, the request and its reply).
        failure: Box<ExchangeFailure>,
        /// How many times the exchange was tried.
        attempts: u32,
    },
    /// The recording could not be written.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The recording to resume was made on another bench (another instrument, dialect or
    /// simulation seed): its positions cannot be continued with these instruments.
    #[error(
        "the recording was made on another bench, not resumed: {}",
        differences.join("; ")
    )]
    OtherBench {
        /// What differs, one entry per instrument or setting.
        differences: Vec<String>,
    },
}

/// How a run ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every planned position is recorded.
    Completed {
        /// Positions recorded in this run (not counting resumed ones).
        recorded: usize,
    },
    /// A stop was requested; the positions so far are recorded.
    Interrupted {
        /// Positions recorded in this run.
        recorded: usize,
    },
}

/// What the sequencer reports after each position (for a progress bar): the spread of the
/// position's samples about their mean — the residuals of the readings themselves, which show
/// a shaking table, a flickering spot or a drifting station at once (no model is fitted
/// during the run).
#[derive(Debug, Clone, PartialEq)]
pub struct PositionSummary {
    /// The position's label, e.g. `imaging #17 (α 5°, β −12°, γ 0°)`.
    pub label: String,
    /// The station's Hz spread, arcsec.
    pub hz_std_arcsec: f64,
    /// The sensor's centroid spread (the larger axis), px, when it saw a spot.
    pub spot_std_px: Option<f64>,
    /// The inclinometer's spread (the larger axis), degrees.
    pub tilt_std_deg: f64,
    /// Station re-locks at this position.
    pub relocks: u32,
}

/// Receives the run's progress.
pub trait Progress {
    /// The run starts: `total` planned positions, `done` of them already recorded.
    fn start(&mut self, total: usize, done: usize);
    /// One more position is recorded.
    fn position_done(&mut self, summary: &PositionSummary);
}

/// A progress sink that discards everything (library use, tests).
#[derive(Debug, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&mut self, _total: usize, _done: usize) {}
    fn position_done(&mut self, _summary: &PositionSummary) {}
}

/// The `/table` message.
#[derive(Debug, Serialize)]
struct TableMessage {
    timestamp: FoxgloveTime,
    run: &'static str,
    id: u32,
    commanded: TableAnglesDeg,
    read: TableAnglesDeg,
}

/// The `/station` message.
#[derive(Debug, Serialize)]
struct StationMessage {
    timestamp: FoxgloveTime,
    run: &'static str,
    id: u32,
    samples: usize,
    relocks: u32,
    hz_deg: f64,
    v_deg: f64,
    slope_distance_m: f64,
    hz_std_arcsec: f64,
    v_std_arcsec: f64,
    slope_distance_std_mm: f64,
    hz_std_of_mean_arcsec: f64,
    v_std_of_mean_arcsec: f64,
    slope_distance_std_of_mean_mm: f64,
    faces: Faces,
    /// Both faces of every sample (two-face measurement only).
    two_faces: Option<Vec<FacePairMessage>>,
}

/// One two-face sample of the `/station` message.
#[derive(Debug, Serialize)]
struct FacePairMessage {
    face_one: AnglesDeg,
    face_two: AnglesDeg,
    hz_half_difference_arcsec: f64,
    index_error_arcsec: f64,
}

/// A raw circle reading, degrees.
#[derive(Debug, Serialize)]
struct AnglesDeg {
    hz_deg: f64,
    v_deg: f64,
}

impl AnglesDeg {
    fn of(angles: tscal_core::station::StationAngles) -> Self {
        Self {
            hz_deg: angles.hz.to_degrees(),
            v_deg: angles.v.to_degrees(),
        }
    }
}

impl FacePairMessage {
    fn of(sample: &TwoFaceSample) -> Self {
        Self {
            face_one: AnglesDeg::of(sample.face_one),
            face_two: AnglesDeg::of(sample.face_two),
            hz_half_difference_arcsec: sample.hz_half_difference_rad * ARCSEC_PER_RAD,
            index_error_arcsec: sample.index_error_rad * ARCSEC_PER_RAD,
        }
    }
}

/// The `/inclinometer` message.
#[derive(Debug, Serialize)]
struct InclinometerMessage {
    timestamp: FoxgloveTime,
    run: &'static str,
    id: u32,
    samples: usize,
    eta_deg: f64,
    mu_deg: f64,
    eta_std_deg: f64,
    mu_std_deg: f64,
    eta_std_of_mean_deg: f64,
    mu_std_of_mean_deg: f64,
    out_of_range: bool,
}

/// The `/sensor` message: the spot and the sensor's own inclinometer ([G] Eq. 4, the tilt
/// its observation frames carry), each averaged over the exposures that had one.
#[derive(Debug, Serialize)]
struct SensorMessage {
    timestamp: FoxgloveTime,
    run: &'static str,
    id: u32,
    samples: usize,
    spot_samples: usize,
    u_px: Option<f64>,
    v_px: Option<f64>,
    u_std_px: Option<f64>,
    v_std_px: Option<f64>,
    u_std_of_mean_px: Option<f64>,
    v_std_of_mean_px: Option<f64>,
    tilt_samples: usize,
    eta_deg: Option<f64>,
    mu_deg: Option<f64>,
    eta_std_deg: Option<f64>,
    mu_std_deg: Option<f64>,
}

/// Runs the positions of `plan` after the first `already_done`, writing each to `recording`.
/// Stops cleanly between positions when `stop` becomes true.
pub fn run(
    instruments: &mut Instruments,
    plan: &Plan,
    recording: &mut RecordingWriter,
    already_done: usize,
    stop: &AtomicBool,
    progress: &mut dyn Progress,
) -> Result<Outcome, AcquireError> {
    let positions = plan.positions();
    progress.start(positions.len(), already_done.min(positions.len()));
    let mut sequencer = Sequencer { instruments, plan };
    let outcome = sequencer.run(&positions, already_done, recording, stop, progress);
    if let Err(e) = &outcome {
        tracing::error!(error = %e, "the run stops");
    }
    // The log up to the end (or the failure) goes into the file whatever happened.
    write_log(&sequencer.instruments.log, recording)?;
    outcome
}

/// Writes the captured log entries to the `/log` channel.
fn write_log(log: &LogQueue, recording: &mut RecordingWriter) -> Result<(), RecordingError> {
    for entry in log.drain() {
        recording.write_json(Topic::Log, entry.time_ns, &LogMessage::of(&entry))?;
    }
    Ok(())
}

struct Sequencer<'a> {
    instruments: &'a mut Instruments,
    plan: &'a Plan,
}

/// A position's label in messages: run, id and commanded angles.
pub fn label(position: &PlannedPosition) -> String {
    let a = position.commanded;
    format!(
        "{} #{} (α {}°, β {}°, γ {}°)",
        position.run.name(),
        position.id,
        a.alpha_deg,
        a.beta_deg,
        a.gamma_deg
    )
}

impl Sequencer<'_> {
    /// Start-up, then every position after `already_done`.
    fn run(
        &mut self,
        positions: &[PlannedPosition],
        already_done: usize,
        recording: &mut RecordingWriter,
        stop: &AtomicBool,
        progress: &mut dyn Progress,
    ) -> Result<Outcome, AcquireError> {
        self.retry("setup", |i| i.station.prepare())?;
        if self.instruments.faces == Faces::FaceOne {
            // ATR is on since `prepare`: the turn ends on the prism.
            if self.retry("setup", |i| i.station.ensure_face_one())? {
                tracing::info!("the station was in face II; turned it to face I");
            }
        }
        self.retry("setup", |i| i.sensor.ping())?;
        let mut recorded = 0;
        for position in positions.iter().skip(already_done) {
            if stop.load(Ordering::SeqCst) {
                tracing::info!(recorded, "stopped on request");
                return Ok(Outcome::Interrupted { recorded });
            }
            let summary = self.measure(position, recording)?;
            recorded += 1;
            progress.position_done(&summary);
        }
        Ok(Outcome::Completed { recorded })
    }

    /// Runs `exchange`, retrying a transient failure up to the plan's `retries` times.
    fn retry<R>(
        &mut self,
        position: &str,
        mut exchange: impl FnMut(&mut Instruments) -> Result<R, ExchangeFailure>,
    ) -> Result<R, AcquireError> {
        let mut attempts = 0;
        loop {
            attempts += 1;
            match exchange(self.instruments) {
                Ok(value) => {
                    if attempts > 1 {
                        tracing::info!(position, attempts, "recovered");
                    }
                    return Ok(value);
                }
                Err(failure) if failure.transient && attempts <= self.plan.retries => {
                    tracing::warn!(position, attempt = attempts, %failure, "retrying");
                }
                Err(failure) => {
                    return Err(AcquireError::Instrument {
                        position: position.to_owned(),
                        failure: Box::new(failure),
                        attempts,
                    });
                }
            }
        }
    }

    fn measure(
        &mut self,
        position: &PlannedPosition,
        recording: &mut RecordingWriter,
    ) -> Result<PositionSummary, AcquireError> {
        let label = label(position);
        // A plan built in code may say 0; every position gets at least one reading.
        let samples = self.plan.samples_per_position.max(1);
        let target = position.commanded.to_radians();
        let settle = self.plan.settle_timeout();
        self.retry(&label, |i| i.table.move_to(target).map_err(|e| (&e).into()))?;
        let read = self.retry(&label, |i| {
            i.table.wait_settled(settle).map_err(|e| {
                let mut failure = ExchangeFailure::from(&e);
                // Still moving at the deadline: waiting once more may see it arrive.
                failure.transient |=
                    matches!(e.kind, tscal_drivers::table::TableFailure::NotSettled(_));
                failure
            })
        })?;

        let (station, relocks) = self.read_station(&label, samples)?;
        let tilts = self.retry(&label, |i| {
            (0..samples)
                .map(|_| i.inclinometer.read_tilt().map_err(|e| (&e).into()))
                .collect::<Result<Vec<_>, ExchangeFailure>>()
        })?;
        let exposures = self.retry(&label, |i| i.sensor.exposures(samples))?;
        let window = if exposures.iter().any(|s| s.centroid.is_some()) {
            self.retry(&label, |i| i.sensor.raw_window())?
        } else {
            None
        };

        // What happened while measuring this position goes into the file before its record.
        write_log(&self.instruments.log, recording)?;
        let t = now_ns();
        let timestamp = FoxgloveTime::from_ns(t);
        let run = position.run.name();
        let id = position.id;
        let read = TableAnglesDeg::from_radians(&read);
        recording.write_json(
            Topic::Table,
            t,
            &TableMessage {
                timestamp,
                run,
                id,
                commanded: position.commanded,
                read,
            },
        )?;
        let station_record = average_station(&station.samples);
        recording.write_json(
            Topic::Station,
            t,
            &StationMessage {
                timestamp,
                run,
                id,
                samples: station.samples.len(),
                relocks,
                hz_deg: station_record.hz.mean.to_degrees(),
                v_deg: station_record.v.mean.to_degrees(),
                slope_distance_m: station_record.distance.mean,
                hz_std_arcsec: station_record.hz.std * ARCSEC_PER_RAD,
                v_std_arcsec: station_record.v.std * ARCSEC_PER_RAD,
                slope_distance_std_mm: station_record.distance.std * 1e3,
                hz_std_of_mean_arcsec: station_record.hz.std_of_mean() * ARCSEC_PER_RAD,
                v_std_of_mean_arcsec: station_record.v.std_of_mean() * ARCSEC_PER_RAD,
                slope_distance_std_of_mean_mm: station_record.distance.std_of_mean() * 1e3,
                faces: self.instruments.faces,
                two_faces: station
                    .two_faces
                    .as_ref()
                    .map(|pairs| pairs.iter().map(FacePairMessage::of).collect()),
            },
        )?;
        let inclinometer = average_tilts(&tilts, self.plan.accuracies.inclinometer_range_deg);
        recording.write_json(
            Topic::Inclinometer,
            t,
            &InclinometerMessage {
                timestamp,
                run,
                id,
                samples: tilts.len(),
                eta_deg: inclinometer.reading.eta_deg,
                mu_deg: inclinometer.reading.mu_deg,
                eta_std_deg: inclinometer.eta.std,
                mu_std_deg: inclinometer.mu.std,
                eta_std_of_mean_deg: inclinometer.eta.std_of_mean(),
                mu_std_of_mean_deg: inclinometer.mu.std_of_mean(),
                out_of_range: inclinometer.reading.out_of_range,
            },
        )?;
        let spot = average_spot(&exposures);
        let own_tilts: Vec<_> = exposures.iter().filter_map(|s| s.tilt).collect();
        let own_eta: Vec<f64> = own_tilts.iter().map(|t| t.eta.to_degrees()).collect();
        let own_mu: Vec<f64> = own_tilts.iter().map(|t| t.mu.to_degrees()).collect();
        let (own_eta, own_mu) = (average(&own_eta), average(&own_mu));
        recording.write_json(
            Topic::Sensor,
            t,
            &SensorMessage {
                timestamp,
                run,
                id,
                samples: exposures.len(),
                spot_samples: spot.count,
                u_px: spot.u.map(|a| a.mean),
                v_px: spot.v.map(|a| a.mean),
                u_std_px: spot.u.map(|a| a.std),
                v_std_px: spot.v.map(|a| a.std),
                u_std_of_mean_px: spot.u.map(|a| a.std_of_mean()),
                v_std_of_mean_px: spot.v.map(|a| a.std_of_mean()),
                tilt_samples: own_tilts.len(),
                eta_deg: own_eta.map(|a| a.mean),
                mu_deg: own_mu.map(|a| a.mean),
                eta_std_deg: own_eta.map(|a| a.std),
                mu_std_deg: own_mu.map(|a| a.std),
            },
        )?;
        if let Some(window) = &window {
            recording.write_json(Topic::RawWindow, t, &RawImageMessage::of(window, timestamp))?;
        }
        let hz_deg = station_record.hz.mean.to_degrees();
        let record = Position {
            id,
            commanded: position.commanded,
            read,
            station: StationReading {
                // Hz just below 2π can round to 360° in degrees: the reading wraps to 0°.
                hz_deg: if hz_deg >= 360.0 { 0.0 } else { hz_deg },
                v_deg: station_record.v.mean.to_degrees(),
                slope_distance_m: station_record.distance.mean,
            },
            spot: match (spot.u, spot.v) {
                (Some(u), Some(v)) => Spot::Centroid {
                    u_px: u.mean,
                    v_px: v.mean,
                },
                _ => Spot::NoSpot,
            },
            inclinometer: inclinometer.reading,
            // The fewest readings any instrument's value averages (the spot's exposures that saw
            // it may be fewer than the samples taken; without a spot it counts for nothing):
            // the stated σ of every value is at most the per-reading σ / √samples.
            samples: [
                station.samples.len(),
                tilts.len(),
                if spot.u.is_some() {
                    spot.count
                } else {
                    usize::MAX
                },
            ]
            .into_iter()
            .min()
            .and_then(|n| u32::try_from(n).ok())
            .unwrap_or(1)
            .max(1),
        };
        recording.write_json(
            Topic::Position,
            t,
            &PositionMessage {
                timestamp,
                run: position.run,
                id,
                position: record,
            },
        )?;
        recording.flush()?;
        Ok(PositionSummary {
            label,
            hz_std_arcsec: station_record.hz.std * ARCSEC_PER_RAD,
            spot_std_px: spot.u.zip(spot.v).map(|(u, v)| u.std.max(v.std)),
            tilt_std_deg: inclinometer.eta.std.max(inclinometer.mu.std),
            relocks,
        })
    }

    /// `samples` station measurements locked on the prism (each in face I, or in both faces
    /// reduced to face I), re-locking whenever the station reports it lost the prism (at most
    /// `retries + 1` re-locks per position).
    fn read_station(
        &mut self,
        label: &str,
        samples: u32,
    ) -> Result<(StationSamples, u32), AcquireError> {
        let mut relocks = 0;
        if !self.retry(label, |i| i.station.is_locked())? {
            tracing::info!(position = label, "the station lost the prism; re-locking");
            self.retry(label, |i| i.station.lock_on())?;
            relocks += 1;
        }
        let two_faces = self.instruments.faces == Faces::TwoFaces;
        let mut taken = StationSamples {
            samples: Vec::new(),
            two_faces: two_faces.then(Vec::new),
        };
        while taken.samples.len() < samples as usize {
            let sample = if two_faces {
                self.retry(label, |i| i.station.measure_two_faces())?
                    .map(|pair| {
                        taken.two_faces.get_or_insert_with(Vec::new).push(pair);
                        pair.mean
                    })
            } else {
                self.retry(label, |i| i.station.measure())?
            };
            match sample {
                Some(sample) => taken.samples.push(sample),
                None if relocks <= self.plan.retries => {
                    tracing::info!(position = label, "the station lost the prism; re-locking");
                    self.retry(label, |i| i.station.lock_on())?;
                    relocks += 1;
                }
                None => {
                    return Err(AcquireError::Instrument {
                        position: label.to_owned(),
                        failure: Box::new(ExchangeFailure {
                            instrument: "total station".into(),
                            request: "TMC_GetFullMeas".into(),
                            reply: "angles only (TMC_ANGLE_OK)".into(),
                            reason: format!("the prism lock was lost {relocks} times"),
                            transient: false,
                        }),
                        attempts: relocks,
                    });
                }
            }
        }
        Ok((taken, relocks))
    }
}

/// A position's station readings: each sample (the reduced mean for two faces), and the
/// two-face pairs they came from.
struct StationSamples {
    samples: Vec<StationSample>,
    two_faces: Option<Vec<TwoFaceSample>>,
}

struct StationAverage {
    hz: Averaged,
    v: Averaged,
    distance: Averaged,
}

fn average_station(samples: &[StationSample]) -> StationAverage {
    let hz: Vec<f64> = samples.iter().map(|s| s.angles.hz).collect();
    let v: Vec<f64> = samples.iter().map(|s| s.angles.v).collect();
    let d: Vec<f64> = samples.iter().map(|s| s.slope_distance_m).collect();
    let none = Averaged {
        mean: f64::NAN,
        std: f64::NAN,
        n: 0,
    };
    // `measure` takes at least one sample of each instrument: `none` is never used.
    StationAverage {
        hz: average_direction(&hz).unwrap_or(none),
        v: average(&v).unwrap_or(none),
        distance: average(&d).unwrap_or(none),
    }
}

struct TiltAverage {
    reading: InclinometerReading,
    /// η, degrees (the mean unsaturated).
    eta: Averaged,
    /// μ, degrees.
    mu: Averaged,
}

/// The mean tilt; flagged when any sample was flagged, the flagged mean saturating at the
/// range as the instrument's own output does.
fn average_tilts(
    tilts: &[tscal_drivers::inclinometer::TiltReading],
    range_deg: f64,
) -> TiltAverage {
    let eta: Vec<f64> = tilts.iter().map(|t| t.tilt.eta.to_degrees()).collect();
    let mu: Vec<f64> = tilts.iter().map(|t| t.tilt.mu.to_degrees()).collect();
    let out_of_range = tilts.iter().any(|t| t.status != TiltStatus::Valid);
    let none = Averaged {
        mean: 0.0,
        std: 0.0,
        n: 0,
    };
    let (eta, mu) = (average(&eta).unwrap_or(none), average(&mu).unwrap_or(none));
    let saturate = |x: f64| {
        if out_of_range {
            x.clamp(-range_deg, range_deg)
        } else {
            x
        }
    };
    TiltAverage {
        reading: InclinometerReading {
            eta_deg: saturate(eta.mean),
            mu_deg: saturate(mu.mean),
            out_of_range,
        },
        eta,
        mu,
    }
}

struct SpotAverage {
    count: usize,
    u: Option<Averaged>,
    v: Option<Averaged>,
}

/// The mean centroid over the exposures that saw the spot, when at least half of them did.
fn average_spot(exposures: &[SensorSample]) -> SpotAverage {
    let centroids: Vec<_> = exposures.iter().filter_map(|s| s.centroid).collect();
    let count = centroids.len();
    if count == 0 || 2 * count < exposures.len() {
        return SpotAverage {
            count,
            u: None,
            v: None,
        };
    }
    let u: Vec<f64> = centroids.iter().map(|p| p.u).collect();
    let v: Vec<f64> = centroids.iter().map(|p| p.v).collect();
    SpotAverage {
        count,
        u: average(&u),
        v: average(&v),
    }
}
