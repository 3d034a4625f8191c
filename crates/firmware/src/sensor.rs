//! The sensor's behaviour on the link: start-up from flash, host frames, exposures.
//!
//! What it sends (the host check in `tests/tests/firmware.rs` holds it to exactly this):
//!
//! - **Start-up** ([`Sensor::start`]): the flash blob is decoded; a `Status` reports `Ok`
//!   (flag `CALIBRATED`) or the blob's error code (then the sensor runs uncalibrated). The
//!   sensor's `seq` starts at 0; it is not streaming and has no station reading.
//! - **Host frames** ([`Sensor::receive`]), fed to the core's link decoder:
//!   `StationReading` is stored, no answer; `CalibrationUpload` is checked and stored, answered by
//!   `Ok` or its error code; `Ping`, `StartStreaming`, `StopStreaming` are answered `Ok`;
//!   `ReadCalibration` by the stored blob or `CalibrationMissing`; `RequestRawWindow` by
//!   `RawWindowUnavailable` (this build keeps no image); `Reset` by `Ok`, then a start-up from
//!   the same flash. A rejected frame gets a `Status` with the link's error code and flag
//!   `HOST_FRAME_REJECTED`, `reply_to` none.
//! - **Exposures** ([`Sensor::expose`]), only while streaming: the centroid (core's
//!   `find_spot`, default configuration) refuses the frame with a `Status` carrying its code,
//!   or gives an `Observation` (flag `STATION_STALE` when no station reading came since the
//!   previous observation, `SPOT_PARTLY_SATURATED` when some spot pixels are saturated
//!   but not enough to refuse the frame). Then, when calibrated: without any station reading a `Status`
//!   `StationNoReading`; else the core's [`Pipeline`] gives an `Attitude`, or a `Status` with
//!   its error's code (an out-of-range tilt, a spot outside the invertible radius…).
//!   Uncalibrated, the observation is all.
//!
//! This matches the conversation in the core's `link` module docs, with one gap: this build
//! keeps no image, so `RequestRawWindow` is always answered `RawWindowUnavailable`.
//!
//! The sensor's clock (`t_us` of status frames) is the last exposure's time, 0 before the first.

use tscal_core::calibration::SensorCalibration;
use tscal_core::camera::Pixel;
use tscal_core::centroid::{CentroidConfig, CentroidError, ImageView, SpotQuality, find_spot};
use tscal_core::link::{
    self, Attitude, CalibrationBlob, Command, Decoder, Frame, HostFrame, HostMessage, LinkError,
    Observation, SensorMessage, SpotSummary, StationReading, Status, StatusCode, StatusFlags,
};
use tscal_core::pipeline::{Measurement, Pipeline, SpotInput};
use tscal_core::station::StationAngles;

use crate::inputs::Exposure;
use crate::report::Console;

/// The sensor's state between records.
#[derive(Debug)]
pub struct Sensor {
    flash: &'static [u8],
    /// The pipeline prepared from the stored calibration, when there is a valid one.
    pipeline: Option<Pipeline>,
    streaming: bool,
    /// The latest station reading and the `seq` of the host frame that carried it.
    station: Option<(StationReading, u32)>,
    /// A station reading arrived since the last observation.
    station_fresh: bool,
    /// The decoder rejected a host frame since the last status frame.
    host_frame_rejected: bool,
    seq: u32,
    clock_us: u64,
    decoder: Decoder<HostMessage>,
}

impl Sensor {
    /// A sensor that has not started yet; [`Sensor::start`] it before anything else.
    pub const fn new() -> Self {
        Self {
            flash: &[],
            pipeline: None,
            streaming: false,
            station: None,
            station_fresh: false,
            host_frame_rejected: false,
            seq: 0,
            clock_us: 0,
            decoder: Decoder::new(),
        }
    }

    /// (Re)starts the sensor with `flash` as its stored calibration blob and reports how it
    /// went. Everything else returns to its state at power-on.
    pub fn start(&mut self, flash: &'static [u8], console: &mut Console) {
        // Field by field rather than `*self = Self::new()`: no second sensor on the stack.
        self.flash = flash;
        self.pipeline = None;
        self.streaming = false;
        self.station = None;
        self.station_fresh = false;
        self.host_frame_rejected = false;
        self.seq = 0;
        self.clock_us = 0;
        self.decoder = Decoder::new();
        let code = self.store_calibration(flash);
        self.status(code, None, console);
    }

    /// Takes bytes arriving from the host and answers every frame they complete.
    pub fn receive(&mut self, bytes: &[u8], console: &mut Console) {
        for &byte in bytes {
            match self.decoder.push(byte) {
                None => {}
                Some(Ok(frame)) => self.handle(frame, console),
                Some(Err(error)) => {
                    self.host_frame_rejected = true;
                    let reply_to = match error {
                        LinkError::Malformed { seq } => seq,
                        _ => None,
                    };
                    self.status(StatusCode::from(error), reply_to, console);
                }
            }
        }
    }

    fn handle(&mut self, frame: HostFrame, console: &mut Console) {
        let reply_to = Some(frame.seq);
        match frame.msg {
            HostMessage::StationReading(reading) if station_angles_valid(reading.angles) => {
                self.station = Some((reading, frame.seq));
                self.station_fresh = true;
            }
            HostMessage::StationReading(_) => {
                self.status(StatusCode::StationInvalid, reply_to, console);
            }
            HostMessage::CalibrationUpload(blob) => {
                let code = self.store_calibration(blob.as_slice());
                self.status(code, reply_to, console);
            }
            HostMessage::Command(command) => self.command(command, reply_to, console),
        }
    }

    fn command(&mut self, command: Command, reply_to: Option<u32>, console: &mut Console) {
        match command {
            Command::Ping => self.status(StatusCode::Ok, reply_to, console),
            Command::StartStreaming | Command::StopStreaming => {
                self.streaming = command == Command::StartStreaming;
                self.status(StatusCode::Ok, reply_to, console);
            }
            Command::RequestRawWindow => {
                self.status(StatusCode::RawWindowUnavailable, reply_to, console);
            }
            Command::ReadCalibration => match &self.pipeline {
                Some(pipeline) => {
                    let blob = CalibrationBlob::from(pipeline.calibration().encode());
                    self.send(&SensorMessage::Calibration(blob), console);
                }
                None => self.status(StatusCode::CalibrationMissing, reply_to, console),
            },
            Command::Reset => {
                self.status(StatusCode::Ok, reply_to, console);
                self.start(self.flash, console);
            }
        }
    }

    /// Decodes and stores a calibration blob; on failure the stored one is kept. Returns the
    /// status code answering it.
    fn store_calibration(&mut self, blob: &[u8]) -> StatusCode {
        let calibration = match SensorCalibration::decode(blob) {
            Ok(calibration) => calibration,
            Err(error) => return error.into(),
        };
        match Pipeline::new(&calibration, CENTROID) {
            Ok(pipeline) => {
                self.pipeline = Some(pipeline);
                StatusCode::Ok
            }
            Err(error) => error.status_code(),
        }
    }

    /// Processes one exposure (see the module docs for what it sends).
    pub fn expose(&mut self, exposure: &Exposure<'_>, console: &mut Console) {
        self.clock_us = exposure.t_us;
        if !self.streaming {
            return;
        }
        let (centroid, quality) = match measure_spot(exposure) {
            Ok(spot) => spot,
            Err(error) => return self.status(error.into(), None, console),
        };
        let spot = SpotSummary::from_quality(centroid, &quality);
        let mut flags = self.flags();
        if spot.saturated_px > 0 {
            flags = flags.union(StatusFlags::SPOT_PARTLY_SATURATED);
        }
        let observation = Observation {
            t_us: exposure.t_us,
            spot,
            tilt: exposure.tilt,
            flags,
        };
        self.station_fresh = false;
        self.send(&SensorMessage::Observation(observation), console);

        let Some(pipeline) = &self.pipeline else {
            return;
        };
        let Some((reading, station_seq)) = self.station else {
            return self.status(StatusCode::StationNoReading, None, console);
        };
        let measurement = Measurement {
            spot: SpotInput::Centroid(centroid),
            tilt: exposure.tilt,
            station: reading.angles,
        };
        match pipeline.attitude(&measurement) {
            Ok(result) => {
                let attitude =
                    Attitude::from_result(exposure.t_us, station_seq, reading.angles, &result);
                self.send(&SensorMessage::Attitude(attitude), console);
            }
            Err(error) => self.status(error.status_code(), None, console),
        }
    }

    /// The state bits for a frame sent now.
    fn flags(&self) -> StatusFlags {
        let mut flags = StatusFlags::empty();
        let mut set = |bit: StatusFlags, on: bool| {
            if on {
                flags = flags.union(bit);
            }
        };
        set(StatusFlags::CALIBRATED, self.pipeline.is_some());
        set(StatusFlags::STREAMING, self.streaming);
        set(
            StatusFlags::STATION_STALE,
            self.station.is_some() && !self.station_fresh,
        );
        set(StatusFlags::HOST_FRAME_REJECTED, self.host_frame_rejected);
        flags
    }

    fn status(&mut self, code: StatusCode, reply_to: Option<u32>, console: &mut Console) {
        let status = Status {
            t_us: self.clock_us,
            code,
            flags: self.flags(),
            reply_to,
        };
        self.host_frame_rejected = false;
        self.send(&SensorMessage::Status(status), console);
    }

    /// Encodes `msg` as the next frame and writes it out.
    fn send(&mut self, msg: &SensorMessage, console: &mut Console) {
        // A borrowed message serializes exactly as the message: no copy of it on the stack.
        let frame = Frame { seq: self.seq, msg };
        self.seq = self.seq.wrapping_add(1);
        let mut buffer = [0u8; ENCODE_BUFFER_LEN];
        // Every message this build sends fits ENCODE_BUFFER_LEN (see there); were one not to,
        // the frame is lost and the host sees a gap in `seq`.
        if let Ok(bytes) = link::encode(&frame, &mut buffer) {
            console.frame(bytes);
        }
    }
}

/// The encoding buffer, bytes: enough for every message this build sends — the largest is
/// `Calibration` (a 160-byte blob: at most 175 bytes encoded, delimiters included) — but not for a full
/// `RawWindow` (`link::MAX_ENCODED_LEN`), which this build never sends. Keeps 0.8 KiB off the
/// stack.
const ENCODE_BUFFER_LEN: usize = 256;

/// The centroid's configuration: the core's defaults (a 25 × 25 px window).
const CENTROID: CentroidConfig = CentroidConfig::DEFAULT;

/// The spot of an exposure in full-frame pixel coordinates, with the centroid's quality record.
fn measure_spot(exposure: &Exposure<'_>) -> Result<(Pixel, SpotQuality), CentroidError> {
    let view = ImageView::new(
        exposure.samples,
        exposure.width,
        exposure.height,
        exposure.width,
    )?;
    let spot = find_spot(&view, &CENTROID)?;
    let centroid = Pixel {
        u: spot.pixel.u + f64::from(exposure.origin_u),
        v: spot.pixel.v + f64::from(exposure.origin_v),
    };
    Ok((centroid, spot.quality))
}

/// A station reading the pipeline accepts: finite angles, V in [0, π].
fn station_angles_valid(angles: StationAngles) -> bool {
    angles.hz.is_finite() && (0.0..=core::f64::consts::PI).contains(&angles.v)
}
