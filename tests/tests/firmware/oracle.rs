//! What the firmware must send for each step of the session, computed with the host build of
//! the core. This restates the behaviour documented in `crates/firmware/src/sensor.rs` as an
//! independent model, so that the test does not trust the firmware's own bookkeeping.

use std::fmt::Write;

use tscal_core::calibration::SensorCalibration;
use tscal_core::camera::Pixel;
use tscal_core::centroid::{CentroidConfig, ImageView, find_spot};
use tscal_core::link::{
    Attitude, CalibrationBlob, Command, Decoder, Frame, HostMessage, LinkError, Observation,
    SensorFrame, SensorMessage, SpotSummary, StationReading, Status, StatusCode, StatusFlags,
};
use tscal_core::pipeline::{Measurement, Pipeline, SpotInput};

use super::scenario::{Exposure, Step};

/// The modelled sensor.
#[derive(Debug, Default)]
pub struct Sensor {
    flash: Vec<u8>,
    calibration: Option<SensorCalibration>,
    streaming: bool,
    station: Option<(StationReading, u32)>,
    station_fresh: bool,
    host_frame_rejected: bool,
    seq: u32,
    clock_us: u64,
}

impl Sensor {
    /// The frames the sensor must send in answer to `step`.
    pub fn answer(&mut self, step: &Step) -> Vec<SensorFrame> {
        let mut sent = Vec::new();
        match step {
            Step::FlashCalibration(blob) => self.start(blob, &mut sent),
            Step::Host { bytes, .. } => {
                // The host's own decoder splits the bytes into frames and errors, as the
                // sensor's must.
                let mut decoder = Decoder::<HostMessage>::new();
                for received in decoder.feed(bytes).collect::<Vec<_>>() {
                    match received {
                        Ok(frame) => self.handle(frame, &mut sent),
                        Err(error) => {
                            self.host_frame_rejected = true;
                            let reply_to = match error {
                                LinkError::Malformed { seq } => seq,
                                _ => None,
                            };
                            self.status(StatusCode::from(error), reply_to, &mut sent);
                        }
                    }
                }
            }
            Step::Exposure(exposure) => self.expose(exposure, &mut sent),
        }
        sent
    }

    fn start(&mut self, blob: &[u8], sent: &mut Vec<SensorFrame>) {
        *self = Self {
            flash: blob.to_vec(),
            ..Self::default()
        };
        let code = match SensorCalibration::decode(blob) {
            Ok(calibration) => {
                self.calibration = Some(calibration);
                StatusCode::Ok
            }
            Err(error) => StatusCode::from(error),
        };
        self.status(code, None, sent);
    }

    fn handle(&mut self, frame: Frame<HostMessage>, sent: &mut Vec<SensorFrame>) {
        let reply_to = Some(frame.seq);
        match frame.msg {
            HostMessage::StationReading(reading) => {
                let angles = reading.angles;
                if angles.hz.is_finite() && (0.0..=std::f64::consts::PI).contains(&angles.v) {
                    self.station = Some((reading, frame.seq));
                    self.station_fresh = true;
                } else {
                    self.status(StatusCode::StationInvalid, reply_to, sent);
                }
            }
            HostMessage::CalibrationUpload(blob) => {
                let code = match SensorCalibration::decode(blob.as_slice()) {
                    Ok(calibration) => {
                        self.calibration = Some(calibration);
                        StatusCode::Ok
                    }
                    Err(error) => StatusCode::from(error),
                };
                self.status(code, reply_to, sent);
            }
            HostMessage::Command(Command::Ping) => self.status(StatusCode::Ok, reply_to, sent),
            HostMessage::Command(Command::StartStreaming) => {
                self.streaming = true;
                self.status(StatusCode::Ok, reply_to, sent);
            }
            HostMessage::Command(Command::StopStreaming) => {
                self.streaming = false;
                self.status(StatusCode::Ok, reply_to, sent);
            }
            HostMessage::Command(Command::RequestRawWindow) => {
                self.status(StatusCode::RawWindowUnavailable, reply_to, sent);
            }
            HostMessage::Command(Command::ReadCalibration) => match self.calibration {
                Some(calibration) => {
                    let blob = CalibrationBlob::from(calibration.encode());
                    self.send(SensorMessage::Calibration(blob), sent);
                }
                None => self.status(StatusCode::CalibrationMissing, reply_to, sent),
            },
            HostMessage::Command(Command::Reset) => {
                self.status(StatusCode::Ok, reply_to, sent);
                let flash = self.flash.clone();
                self.start(&flash, sent);
            }
        }
    }

    fn expose(&mut self, exposure: &Exposure, sent: &mut Vec<SensorFrame>) {
        self.clock_us = exposure.t_us;
        if !self.streaming {
            return;
        }
        let view = ImageView::new(
            &exposure.samples,
            usize::from(exposure.width),
            usize::from(exposure.height),
            usize::from(exposure.width),
        );
        let spot = match view.and_then(|view| find_spot(&view, &CentroidConfig::DEFAULT)) {
            Ok(spot) => spot,
            Err(error) => return self.status(error.into(), None, sent),
        };
        let centroid = Pixel {
            u: spot.pixel.u + f64::from(exposure.origin_u),
            v: spot.pixel.v + f64::from(exposure.origin_v),
        };
        let summary = SpotSummary::from_quality(centroid, &spot.quality);
        let saturated = StatusFlags::SPOT_PARTLY_SATURATED;
        let observation = Observation {
            t_us: exposure.t_us,
            spot: summary,
            tilt: exposure.tilt,
            flags: match summary.saturated_px {
                0 => self.flags(),
                _ => self.flags().union(saturated),
            },
        };
        self.station_fresh = false;
        self.send(SensorMessage::Observation(observation), sent);

        let Some(calibration) = self.calibration else {
            return;
        };
        let Some((reading, station_seq)) = self.station else {
            return self.status(StatusCode::StationNoReading, None, sent);
        };
        // The host runs the whole pipeline, centroid included, on the same window.
        let pipeline = Pipeline::new(&calibration, CentroidConfig::DEFAULT)
            .expect("a decoded calibration is invertible");
        let measurement = Measurement {
            spot: SpotInput::Image8 {
                view: view.expect("the view was built above"),
                origin_px: (u32::from(exposure.origin_u), u32::from(exposure.origin_v)),
            },
            tilt: exposure.tilt,
            station: reading.angles,
        };
        match pipeline.attitude(&measurement) {
            Ok(result) => {
                assert!(
                    result.quality.pixel == centroid,
                    "the pipeline's centroid {:?} is the observation's {centroid:?}",
                    result.quality.pixel
                );
                let attitude =
                    Attitude::from_result(exposure.t_us, station_seq, reading.angles, &result);
                self.send(SensorMessage::Attitude(attitude), sent);
            }
            Err(error) => self.status(error.status_code(), None, sent),
        }
    }

    fn flags(&self) -> StatusFlags {
        [
            (StatusFlags::CALIBRATED, self.calibration.is_some()),
            (StatusFlags::STREAMING, self.streaming),
            (
                StatusFlags::STATION_STALE,
                self.station.is_some() && !self.station_fresh,
            ),
            (StatusFlags::HOST_FRAME_REJECTED, self.host_frame_rejected),
        ]
        .into_iter()
        .filter(|&(_, on)| on)
        .fold(StatusFlags::empty(), |flags, (bit, _)| flags.union(bit))
    }

    fn status(&mut self, code: StatusCode, reply_to: Option<u32>, sent: &mut Vec<SensorFrame>) {
        let status = Status {
            t_us: self.clock_us,
            code,
            flags: self.flags(),
            reply_to,
        };
        self.host_frame_rejected = false;
        self.send(SensorMessage::Status(status), sent);
    }

    fn send(&mut self, msg: SensorMessage, sent: &mut Vec<SensorFrame>) {
        sent.push(Frame { seq: self.seq, msg });
        self.seq = self.seq.wrapping_add(1);
    }
}

/// A readable account of how two frames differ: the frames, and for each `f64` field that is
/// not bit-identical the two values, their difference and its size in ULPs.
pub fn differences(got: &SensorFrame, want: &SensorFrame) -> String {
    let mut report = format!("firmware: {got:#?}\nhost:     {want:#?}\n");
    for ((name, a), (_, b)) in float_fields(got).into_iter().zip(float_fields(want)) {
        if a.to_bits() != b.to_bits() {
            let ulps = (a.to_bits() as i64).wrapping_sub(b.to_bits() as i64);
            let _ = writeln!(
                report,
                "  {name}: {a:e} vs {b:e}, difference {:e} ({ulps} ULP)",
                a - b
            );
        }
    }
    report
}

/// The `f64` fields of a frame, named.
fn float_fields(frame: &SensorFrame) -> Vec<(&'static str, f64)> {
    match &frame.msg {
        SensorMessage::Observation(o) => vec![
            ("spot.centroid.u", o.spot.centroid.u),
            ("spot.centroid.v", o.spot.centroid.v),
            ("spot.energy", o.spot.energy),
            ("tilt.eta", o.tilt.eta),
            ("tilt.mu", o.tilt.mu),
        ],
        SensorMessage::Attitude(a) => vec![
            ("t_from_c.w", a.t_from_c.w),
            ("t_from_c.x", a.t_from_c.x),
            ("t_from_c.y", a.t_from_c.y),
            ("t_from_c.z", a.t_from_c.z),
            ("yaw", a.yaw),
            ("pitch", a.pitch),
            ("roll", a.roll),
            ("wahba_loss", a.wahba_loss),
            ("quality.beam_residual", a.quality.beam_residual),
            ("quality.up_residual", a.quality.up_residual),
            ("quality.beam_up_angle", a.quality.beam_up_angle),
        ],
        SensorMessage::Status(_) | SensorMessage::RawWindow(_) | SensorMessage::Calibration(_) => {
            Vec::new()
        }
    }
}
