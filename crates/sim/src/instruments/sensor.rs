//! A virtual attitude sensor on the core's link (`tscal_core::link`): answers pings, commands
//! and calibration uploads (checked with the core's blob decoder), and while streaming sends one
//! [`Observation`] per exposure period with the spot and tilt from the bench physics (or a
//! `CentroidNoSpot` status when the beam misses the image). Once calibrated and given a station
//! reading, it also sends the [`Attitude`] the core's [`Pipeline`] computes from them — the same
//! code the firmware runs (\[G\] Eqs. 1–9).

use std::time::{Duration, Instant};

use nalgebra::Vector3;
use tscal_core::calibration::{BLOB_LEN, SensorCalibration};
use tscal_core::camera::Pixel;
use tscal_core::centroid::CentroidConfig;
use tscal_core::inclinometer::Tilt;
use tscal_core::link::{
    self, Attitude, AttitudeQuality, AttitudeQuaternion, CalibrationBlob, Command, Decoder,
    HostMessage, MAX_ENCODED_LEN, Observation, RawWindow, SensorFrame, SensorMessage, SpotSummary,
    Status, StatusCode, StatusFlags,
};
use tscal_core::pipeline::{Measurement, Pipeline, SpotInput};
use tscal_core::station::{StationAngles, beam_in_t};

use super::{Faults, Protocol, SharedPhysics, lock};

/// Side of the raw window the virtual sensor renders, px.
const WINDOW_SIDE: u8 = 16;
/// Gaussian spot radius (σ) in the raw window, px.
const SPOT_SIGMA_PX: f64 = 2.0;

/// The virtual sensor's state.
#[derive(Debug)]
pub struct VirtualSensor {
    decoder: Decoder<HostMessage>,
    seq: u32,
    started: Instant,
    /// The last timestamp sent, µs: every message is stamped strictly later.
    last_t_us: Option<u64>,
    exposure_period: Duration,
    streaming: bool,
    next_exposure: Instant,
    calibration: Option<[u8; BLOB_LEN]>,
    pipeline: Option<Pipeline>,
    /// The last station reading and the `seq` of the host frame that carried it.
    station: Option<(u32, StationAngles)>,
    /// No station reading arrived since the previous observation.
    station_stale: bool,
    host_frame_rejected: bool,
}

impl VirtualSensor {
    /// A sensor exposing every `exposure_period` once streaming, with no calibration stored.
    pub fn new(exposure_period: Duration) -> Self {
        let now = Instant::now();
        Self {
            decoder: Decoder::new(),
            seq: 0,
            started: now,
            last_t_us: None,
            exposure_period,
            streaming: false,
            next_exposure: now,
            calibration: None,
            pipeline: None,
            station: None,
            station_stale: true,
            host_frame_rejected: false,
        }
    }

    /// The sensor's clock, µs, strictly increasing from message to message (a host orders
    /// the frames by it: an exposure stamped like the start answer before it would count as
    /// taken before the start).
    fn t_us(&mut self) -> u64 {
        let now = u64::try_from(self.started.elapsed().as_micros()).unwrap_or(u64::MAX);
        let t_us = self
            .last_t_us
            .map_or(now, |last| now.max(last.saturating_add(1)));
        self.last_t_us = Some(t_us);
        t_us
    }

    fn flags(&mut self) -> StatusFlags {
        let mut flags = StatusFlags::empty();
        if self.calibration.is_some() {
            flags = flags.union(StatusFlags::CALIBRATED);
        }
        if self.streaming {
            flags = flags.union(StatusFlags::STREAMING);
        }
        if self.station_stale {
            flags = flags.union(StatusFlags::STATION_STALE);
        }
        if std::mem::take(&mut self.host_frame_rejected) {
            flags = flags.union(StatusFlags::HOST_FRAME_REJECTED);
        }
        flags
    }

    fn status(&mut self, code: StatusCode, reply_to: Option<u32>) -> SensorMessage {
        SensorMessage::Status(Status {
            t_us: self.t_us(),
            code,
            flags: self.flags(),
            reply_to,
        })
    }

    /// Frames one message with the next `seq`.
    fn frame(&mut self, msg: SensorMessage) -> Option<Vec<u8>> {
        let frame = SensorFrame { seq: self.seq, msg };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; MAX_ENCODED_LEN];
        // Every message built here fits a frame; a failure would drop the frame, as a sensor
        // whose encoder failed sends nothing.
        link::encode(&frame, &mut buf).ok().map(<[u8]>::to_vec)
    }

    fn answer(
        &mut self,
        seq: u32,
        msg: HostMessage,
        physics: &SharedPhysics,
    ) -> Vec<SensorMessage> {
        match msg {
            HostMessage::StationReading(reading) => {
                self.station = Some((seq, reading.angles));
                self.station_stale = false;
                Vec::new()
            }
            HostMessage::CalibrationUpload(blob) => {
                let pipeline = SensorCalibration::decode(blob.as_slice())
                    .map_err(StatusCode::from)
                    .and_then(|c| {
                        Pipeline::new(&c, CentroidConfig::DEFAULT).map_err(|e| e.status_code())
                    });
                let code = match pipeline {
                    Ok(pipeline) => {
                        let mut stored = [0u8; BLOB_LEN];
                        stored.copy_from_slice(blob.as_slice());
                        self.calibration = Some(stored);
                        self.pipeline = Some(pipeline);
                        StatusCode::Ok
                    }
                    Err(code) => code,
                };
                vec![self.status(code, Some(seq))]
            }
            HostMessage::Command(command) => match command {
                Command::Ping => vec![self.status(StatusCode::Ok, Some(seq))],
                Command::StartStreaming => {
                    self.streaming = true;
                    self.next_exposure = Instant::now();
                    vec![self.status(StatusCode::Ok, Some(seq))]
                }
                Command::StopStreaming => {
                    self.streaming = false;
                    vec![self.status(StatusCode::Ok, Some(seq))]
                }
                Command::RequestRawWindow => match self.raw_window(physics) {
                    Some(window) => vec![SensorMessage::RawWindow(window)],
                    None => vec![self.status(StatusCode::RawWindowUnavailable, Some(seq))],
                },
                Command::ReadCalibration => {
                    match self.calibration.and_then(|b| CalibrationBlob::new(&b)) {
                        Some(blob) => vec![SensorMessage::Calibration(blob)],
                        None => vec![self.status(StatusCode::CalibrationMissing, Some(seq))],
                    }
                }
                Command::Reset => {
                    let reply = self.status(StatusCode::Ok, Some(seq));
                    self.streaming = false;
                    vec![reply]
                }
            },
        }
    }

    /// A Gaussian spot rendered around the physics' centroid.
    fn raw_window(&mut self, physics: &SharedPhysics) -> Option<RawWindow> {
        let spot = lock(physics).spot()?;
        let half = f64::from(WINDOW_SIDE / 2);
        let (origin_u, origin_v) = (
            (spot.u - half).round().max(0.0),
            (spot.v - half).round().max(0.0),
        );
        let mut pixels = Vec::with_capacity(usize::from(WINDOW_SIDE) * usize::from(WINDOW_SIDE));
        for row in 0..WINDOW_SIDE {
            for col in 0..WINDOW_SIDE {
                let du = origin_u + f64::from(col) - spot.u;
                let dv = origin_v + f64::from(row) - spot.v;
                let value =
                    250.0 * (-(du * du + dv * dv) / (2.0 * SPOT_SIGMA_PX * SPOT_SIGMA_PX)).exp();
                // 0 ≤ value ≤ 250.
                pixels.push(value.round() as u8);
            }
        }
        // Image coordinates of a 1280 × 1024 sensor fit u16.
        RawWindow::new(
            self.t_us(),
            origin_u as u16,
            origin_v as u16,
            WINDOW_SIDE,
            WINDOW_SIDE,
            &pixels,
        )
        .ok()
    }

    /// One exposure: an observation (or the centroid's refusal), then the attitude when the
    /// sensor is calibrated and has a station reading.
    fn exposure(&mut self, physics: &SharedPhysics) -> Vec<SensorMessage> {
        let (spot, tilt) = {
            let mut bench = lock(physics);
            (bench.spot(), bench.tilt())
        };
        let Some(centroid) = spot else {
            return vec![self.status(StatusCode::CentroidNoSpot, None)];
        };
        let t_us = self.t_us();
        let spot = SpotSummary {
            centroid,
            energy: 4.0e4,
            peak: 250,
            saturated_px: 0,
            window_width: u16::from(WINDOW_SIDE),
            window_height: u16::from(WINDOW_SIDE),
        };
        let flags = self.flags();
        let mut messages = vec![SensorMessage::Observation(Observation {
            t_us,
            spot,
            tilt,
            flags,
        })];
        messages.extend(self.attitude(t_us, centroid, tilt));
        self.station_stale = true;
        messages
    }

    fn attitude(&mut self, t_us: u64, centroid: Pixel, tilt: Tilt) -> Option<SensorMessage> {
        let (pipeline, (station_seq, station)) = (self.pipeline.as_ref()?, self.station?);
        let measurement = Measurement {
            spot: SpotInput::Centroid(centroid),
            tilt,
            station,
        };
        Some(match pipeline.attitude(&measurement) {
            Ok(result) => {
                let t_from_c = result.t_from_c;
                let angle = |a: Vector3<f64>, b: Vector3<f64>| a.angle(&b);
                let quality = AttitudeQuality {
                    beam_residual: angle(beam_in_t(station), t_from_c * result.quality.beam_in_c),
                    up_residual: angle(Vector3::z(), t_from_c * result.quality.up_in_c),
                    beam_up_angle: result.quality.beam_to_up_rad,
                };
                SensorMessage::Attitude(Attitude {
                    t_us,
                    station_seq,
                    t_from_c: AttitudeQuaternion::from_rotation(&t_from_c),
                    yaw: result.yaw_pitch_roll.alpha,
                    pitch: result.yaw_pitch_roll.beta,
                    roll: result.yaw_pitch_roll.gamma,
                    wahba_loss: result.quality.wahba_loss,
                    quality,
                })
            }
            Err(e) => self.status(e.status_code(), None),
        })
    }
}

impl Protocol for VirtualSensor {
    fn on_bytes(
        &mut self,
        rx: &mut Vec<u8>,
        physics: &SharedPhysics,
        _faults: &Faults,
    ) -> Vec<Vec<u8>> {
        let bytes = std::mem::take(rx);
        let received: Vec<_> = self.decoder.feed(&bytes).collect();
        let mut messages = Vec::new();
        let mut reset = false;
        for result in received {
            match result {
                Ok(frame) => {
                    reset |= frame.msg == HostMessage::Command(Command::Reset);
                    messages.extend(self.answer(frame.seq, frame.msg, physics));
                }
                Err(e) => {
                    self.host_frame_rejected = true;
                    messages.push(self.status(StatusCode::from(e), None));
                }
            }
        }
        let frames: Vec<Vec<u8>> = messages.into_iter().filter_map(|m| self.frame(m)).collect();
        if reset {
            // The sensor restarts after answering: its frame counter starts again.
            self.seq = 0;
        }
        frames
    }

    fn on_tick(&mut self, physics: &SharedPhysics, _faults: &Faults) -> Vec<Vec<u8>> {
        let now = Instant::now();
        if !self.streaming || now < self.next_exposure {
            return Vec::new();
        }
        self.next_exposure = now + self.exposure_period;
        let messages = self.exposure(physics);
        messages.into_iter().filter_map(|m| self.frame(m)).collect()
    }
}
