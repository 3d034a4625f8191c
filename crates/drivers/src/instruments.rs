//! The instruments as an acquisition sees them: one trait per instrument, so a run can be
//! sequenced over any implementation (tests use scripted ones). The rotary table and the
//! inclinometer are [`RotaryTable`] and [`Inclinometer`]; the total station and the sensor are
//! [`Station`] and [`Sensor`] here, implemented for the [`GeoComClient`] and the
//! [`SensorLink`]. Every failure reduces to an [`ExchangeFailure`].

use std::time::{Duration, Instant};

use crate::error::{DriverError, Transient};
use crate::geocom::rpc::Face;
use crate::geocom::rpc::{
    DoMeasure, FineAdjust, GetFullMeas, GetInstrumentName, GetInstrumentNo, GetSwVersion, IncMode,
    LockIn, LockStatus, MeasurePrg, ReadLockStatus, SetUserAtrState, SetUserLockState,
};
use crate::geocom::{GeoComClient, GeoComError};
use crate::sensor_link::{SensorLink, SensorLinkError, SensorLinkFailure};
use crate::transport::Port;
use tscal_core::link::{Command, RawWindow, SensorMessage, StatusCode};

pub use crate::inclinometer::{Inclinometer, InclinometerError, TiltReading, TiltStatus};
pub use crate::table::{RotaryTable, TableAngles, TableError};

use tscal_core::camera::Pixel;
use tscal_core::inclinometer::Tilt;
use tscal_core::station::StationAngles;

/// Search window of `AUT_FineAdjust` when re-locking, rad (about 1.1°: the prism moves less
/// than that between two positions of the paper's grids).
const FINE_ADJUST_WINDOW_RAD: f64 = 0.02;
/// How long the station may wait for a distance, ms.
const DISTANCE_WAIT_MS: i64 = 1000;

/// A failed exchange with any instrument, reduced to what a stopped run reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExchangeFailure {
    /// The instrument's configured name.
    pub instrument: String,
    /// The request, printable.
    pub request: String,
    /// The last reply, printable (empty when nothing came).
    pub reply: String,
    /// The driver's reason.
    pub reason: String,
    /// Whether retrying can help (a timeout, a corrupted reply); a closed port, a refused
    /// command or a missing prism is not retried.
    pub transient: bool,
}

impl std::fmt::Display for ExchangeFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} (request `{}`, ",
            self.instrument, self.reason, self.request
        )?;
        if self.reply.is_empty() {
            write!(f, "no reply)")
        } else {
            write!(f, "last reply `{}`)", self.reply)
        }
    }
}

impl<K: Transient + std::fmt::Display> From<&DriverError<K>> for ExchangeFailure {
    /// The failure of any driver, transient as the driver says ([`Transient`]).
    fn from(e: &DriverError<K>) -> Self {
        Self {
            instrument: e.instrument.clone(),
            request: e.request.clone(),
            reply: e.reply.clone(),
            reason: e.kind.to_string(),
            transient: e.is_transient(),
        }
    }
}

/// One station measurement locked on the prism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationSample {
    /// Hz and V, rad.
    pub angles: StationAngles,
    /// Slope distance, m.
    pub slope_distance_m: f64,
}

/// One sight measured in both faces (`tscal_drivers::geocom::faces`): the raw readings of
/// each face and their reduction to face I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoFaceSample {
    /// The mean of face I and face II reduced to face I, with the mean slope distance.
    pub mean: StationSample,
    /// The raw face I reading.
    pub face_one: StationAngles,
    /// The raw face II reading (V near 2π − V_I).
    pub face_two: StationAngles,
    /// Half the face difference in Hz, `c / sin V` (the collimation error's effect), rad.
    pub hz_half_difference_rad: f64,
    /// The vertical index error, `(V_I + V_II − 2π) / 2`, rad.
    pub index_error_rad: f64,
}

/// A total station that tracks the prism.
pub trait Station {
    /// The instrument's identity (model, serial number, firmware), for the recording.
    fn identity(&mut self) -> Result<String, ExchangeFailure>;
    /// Switches on target recognition and lock, and starts tracking distance measurement.
    fn prepare(&mut self) -> Result<(), ExchangeFailure>;
    /// Whether the telescope follows the prism right now.
    fn is_locked(&mut self) -> Result<bool, ExchangeFailure>;
    /// Points at the prism (fine adjustment) and locks on it.
    fn lock_on(&mut self) -> Result<(), ExchangeFailure>;
    /// One measurement; `Ok(None)` when the station answered with angles only (lost the
    /// prism), which calls for a re-lock.
    fn measure(&mut self) -> Result<Option<StationSample>, ExchangeFailure>;
    /// Makes sure the telescope is in face I, turning it onto the prism (`AUT_ChangeFace`
    /// with ATR, which [`Station::prepare`] switched on) if not; returns whether it turned.
    fn ensure_face_one(&mut self) -> Result<bool, ExchangeFailure>;
    /// One measurement in both faces, the station left in the second; `Ok(None)` when either
    /// face answered with angles only (lost the prism), which calls for a re-lock.
    fn measure_two_faces(&mut self) -> Result<Option<TwoFaceSample>, ExchangeFailure>;
}

impl<P: Port> Station for GeoComClient<P> {
    fn identity(&mut self) -> Result<String, ExchangeFailure> {
        let e = |e: GeoComError| ExchangeFailure::from(&e);
        self.wake().map_err(e)?;
        let name = self.call(&GetInstrumentName).map_err(e)?.value;
        let serial = self.call(&GetInstrumentNo).map_err(e)?.value;
        let version = self.call(&GetSwVersion).map_err(e)?.value;
        Ok(format!(
            "{name} serial {serial} GeoCOM {}.{}.{}",
            version.release, version.version, version.subversion
        ))
    }

    fn prepare(&mut self) -> Result<(), ExchangeFailure> {
        let e = |e: GeoComError| ExchangeFailure::from(&e);
        self.call(&SetUserAtrState { on: true }).map_err(e)?;
        self.call(&SetUserLockState { on: true }).map_err(e)?;
        self.call(&DoMeasure {
            program: MeasurePrg::RtrkDist,
            inc_mode: IncMode::Auto,
        })
        .map_err(e)?;
        Ok(())
    }

    fn is_locked(&mut self) -> Result<bool, ExchangeFailure> {
        let status = self
            .call(&ReadLockStatus)
            .map_err(|e| ExchangeFailure::from(&e))?;
        Ok(status.value == LockStatus::LockedIn)
    }

    fn lock_on(&mut self) -> Result<(), ExchangeFailure> {
        let e = |e: GeoComError| ExchangeFailure::from(&e);
        self.call(&FineAdjust {
            search_hz_rad: FINE_ADJUST_WINDOW_RAD,
            search_v_rad: FINE_ADJUST_WINDOW_RAD,
        })
        .map_err(e)?;
        self.call(&LockIn).map_err(e)?;
        Ok(())
    }

    fn measure(&mut self) -> Result<Option<StationSample>, ExchangeFailure> {
        let reply = self
            .call(&GetFullMeas {
                wait_ms: DISTANCE_WAIT_MS,
                inc_mode: IncMode::Auto,
            })
            .map_err(|e| ExchangeFailure::from(&e))?;
        Ok(reply
            .value
            .slope_distance_m
            .map(|slope_distance_m| StationSample {
                angles: reply.value.angles,
                slope_distance_m,
            }))
    }

    fn ensure_face_one(&mut self) -> Result<bool, ExchangeFailure> {
        self.ensure_face(Face::One, true)
            .map_err(|e| ExchangeFailure::from(&e))
    }

    fn measure_two_faces(&mut self) -> Result<Option<TwoFaceSample>, ExchangeFailure> {
        let faces = GeoComClient::measure_two_faces(
            self,
            &GetFullMeas {
                wait_ms: DISTANCE_WAIT_MS,
                inc_mode: IncMode::Auto,
            },
            true,
        )
        .map_err(|e| ExchangeFailure::from(&e))?;
        let (Some(_), Some(_)) = (
            faces.face_one.slope_distance_m,
            faces.face_two.slope_distance_m,
        ) else {
            return Ok(None);
        };
        Ok(faces
            .slope_distance_m
            .map(|slope_distance_m| TwoFaceSample {
                mean: StationSample {
                    angles: faces.mean,
                    slope_distance_m,
                },
                face_one: faces.face_one.angles,
                face_two: faces.face_two.angles,
                hz_half_difference_rad: faces.hz_half_difference_rad,
                index_error_rad: faces.index_error_rad,
            }))
    }
}

/// One exposure of the attitude sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSample {
    /// The sensor's clock, µs.
    pub t_us: u64,
    /// The spot's centroid, or `None` when the sensor saw no spot.
    pub centroid: Option<Pixel>,
    /// The sensor's own inclinometer reading, when it sent one.
    pub tilt: Option<Tilt>,
}

/// The attitude sensor on its link.
pub trait Sensor {
    /// Checks the link (ping).
    fn ping(&mut self) -> Result<(), ExchangeFailure>;
    /// `count` exposures taken after this call (earlier, queued ones are skipped).
    fn exposures(&mut self, count: u32) -> Result<Vec<SensorSample>, ExchangeFailure>;
    /// The pixels around the spot, or `None` when the sensor has none to send.
    fn raw_window(&mut self) -> Result<Option<RawWindow>, ExchangeFailure>;
}

impl<P: Port> Sensor for SensorLink<P> {
    fn ping(&mut self) -> Result<(), ExchangeFailure> {
        self.command(Command::Ping)
            .map(|_| ())
            .map_err(|e| ExchangeFailure::from(&e))
    }

    fn exposures(&mut self, count: u32) -> Result<Vec<SensorSample>, ExchangeFailure> {
        let e = |e: SensorLinkError| ExchangeFailure::from(&e);
        let started = self.command(Command::StartStreaming).map_err(e)?;
        let mut samples = Vec::new();
        // The sensor's clock orders its frames: anything stamped before the start answer
        // was exposed before the table settled.
        let after = started.t_us;
        let deadline = Instant::now() + EXPOSURE_TIMEOUT;
        while samples.len() < count as usize {
            let wait = deadline.saturating_duration_since(Instant::now());
            let frame = self.next_frame(wait).map_err(e)?;
            let sample = match frame.msg {
                SensorMessage::Observation(obs) if obs.t_us > after => SensorSample {
                    t_us: obs.t_us,
                    centroid: Some(obs.spot.centroid),
                    tilt: Some(obs.tilt),
                },
                SensorMessage::Status(status)
                    if status.reply_to.is_none()
                        && status.code == StatusCode::CentroidNoSpot
                        && status.t_us > after =>
                {
                    SensorSample {
                        t_us: status.t_us,
                        centroid: None,
                        tilt: None,
                    }
                }
                _ => continue,
            };
            samples.push(sample);
        }
        self.command(Command::StopStreaming).map_err(e)?;
        Ok(samples)
    }

    fn raw_window(&mut self) -> Result<Option<RawWindow>, ExchangeFailure> {
        match self.request_raw_window() {
            Ok(window) => Ok(Some(window)),
            Err(e)
                if matches!(
                    e.kind,
                    SensorLinkFailure::Refused(StatusCode::RawWindowUnavailable)
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(ExchangeFailure::from(&e)),
        }
    }
}

/// How long the sensor may take to deliver the exposures of one position.
const EXPOSURE_TIMEOUT: Duration = Duration::from_secs(5);
