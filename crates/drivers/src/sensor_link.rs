//! The host end of the attitude sensor's serial link (`tscal_core::link`): COBS frames with
//! CRC-32 in both directions. Reads the sensor's frames, counting CRC, COBS and other
//! rejections (the core's [`Decoder`]) and gaps in the sensor's sequence numbers; sends station
//! readings, commands and calibration uploads, and pairs the sensor's [`Status`] answers with
//! them through `reply_to`.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use tscal_core::link::{
    self, CalibrationBlob, Command, Decoder, DecoderStats, HostFrame, HostMessage, MAX_ENCODED_LEN,
    RawWindow, SensorFrame, SensorMessage, StationReading, Status, StatusCode,
};
use tscal_core::station::StationAngles;

use crate::error::{DriverError, Transient};
use crate::transport::{Port, Transport, TransportError, hex};

/// Why a sensor link operation failed.
#[derive(Debug, thiserror::Error)]
pub enum SensorLinkFailure {
    /// The port failed, closed, or the sensor did not answer in time (transient as the
    /// [`TransportError`] says).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The message could not be framed (larger than a link frame can carry). Not transient.
    #[error("cannot encode the frame: {0}")]
    Encode(link::LinkError),
    /// The sensor answered with a non-`Ok` status (e.g. `CalibrationBadCrc` for a corrupted
    /// upload, `CalibrationNotOrthonormal` for a blob whose rotation is not proper).
    /// Not transient: the sensor decided on what it received (a corrupted upload is resent
    /// by the caller deliberately, not retried blindly).
    #[error("the sensor refused: {0:?}")]
    Refused(StatusCode),
    /// The sensor answered with a frame the protocol does not allow for this request (a
    /// firmware speaking another link version). Not transient.
    #[error("unexpected answer {0}")]
    UnexpectedAnswer(String),
}

impl Transient for SensorLinkFailure {
    fn is_transient(&self) -> bool {
        match self {
            Self::Transport(e) => e.is_transient(),
            Self::Encode(_) | Self::Refused(_) | Self::UnexpectedAnswer(_) => false,
        }
    }
}

/// How the sensor answered a request.
#[derive(Debug)]
enum Answer {
    /// An `Ok` status with the request's `reply_to`.
    Status(Status),
    /// A data frame (calibration blob, raw window), boxed: a raw window is 1 KiB.
    Data(Box<SensorMessage>),
}

/// A failed sensor link exchange, with instrument, request and raw reply.
pub type SensorLinkError = DriverError<SensorLinkFailure>;

/// What the link has seen so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// The decoder's counters: good frames, CRC, COBS, oversize and malformed rejections.
    pub decoder: DecoderStats,
    /// Times the sensor's `seq` jumped forward by more than one.
    pub seq_gaps: u32,
    /// Frames missing in those jumps (lost or rejected on the way).
    pub lost_frames: u64,
    /// Times the sensor's `seq` restarted at 0 (a reset).
    pub sensor_restarts: u32,
    /// Frames dropped because the queue of unread frames was full.
    pub queue_overflows: u32,
}

/// Settings of a [`SensorLink`].
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLinkConfig {
    /// Name used in errors.
    pub instrument: String,
    /// How long to wait for an answer to a command or upload.
    pub timeout: Duration,
    /// Frames kept while waiting for an answer, before the oldest are dropped.
    pub queue_limit: usize,
}

impl SensorLinkConfig {
    /// Defaults for a named sensor: 2 s answers, 4096 queued frames.
    pub fn new(instrument: impl Into<String>) -> Self {
        Self {
            instrument: instrument.into(),
            timeout: Duration::from_secs(2),
            queue_limit: 4096,
        }
    }
}

/// The host end of the sensor link.
#[derive(Debug)]
pub struct SensorLink<P> {
    transport: Transport<P>,
    config: SensorLinkConfig,
    decoder: Decoder<SensorMessage>,
    next_seq: u32,
    last_sensor_seq: Option<u32>,
    queue: VecDeque<SensorFrame>,
    stats: LinkStats,
    /// The last bytes received, for error messages.
    last_bytes: Vec<u8>,
}

impl<P: Port> SensorLink<P> {
    /// A link over `transport`. Host frames are numbered from 0.
    pub fn new(transport: Transport<P>, config: SensorLinkConfig) -> Self {
        Self {
            transport,
            config,
            decoder: Decoder::new(),
            next_seq: 0,
            last_sensor_seq: None,
            queue: VecDeque::new(),
            stats: LinkStats::default(),
            last_bytes: Vec::new(),
        }
    }

    /// The counters.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            decoder: self.decoder.stats(),
            ..self.stats
        }
    }

    /// Sends one host message and returns the `seq` it went out with.
    pub fn send(&mut self, msg: HostMessage) -> Result<u32, SensorLinkError> {
        let seq = self.next_seq;
        let frame = HostFrame { seq, msg };
        let mut buf = [0u8; MAX_ENCODED_LEN];
        let bytes = link::encode(&frame, &mut buf)
            .map_err(|e| self.error(&msg, seq, SensorLinkFailure::Encode(e)))?;
        self.transport
            .write_all(bytes)
            .map_err(|e| self.error(&msg, seq, e.into()))?;
        self.next_seq = seq.wrapping_add(1);
        Ok(seq)
    }

    /// Forwards the station's angles (the host's clock `t_us` at the reading); not answered.
    pub fn send_station_angles(
        &mut self,
        angles: StationAngles,
        t_us: u64,
    ) -> Result<u32, SensorLinkError> {
        self.send(HostMessage::StationReading(StationReading { t_us, angles }))
    }

    /// Uploads a calibration blob and waits for the sensor to accept it.
    pub fn upload_calibration(&mut self, blob: CalibrationBlob) -> Result<Status, SensorLinkError> {
        self.request_status(HostMessage::CalibrationUpload(blob))
    }

    /// Sends a command answered by a [`Status`] (ping, start/stop streaming, reset) and waits
    /// for it. The two commands answered by data have their own methods:
    /// [`SensorLink::read_calibration`], [`SensorLink::request_raw_window`].
    pub fn command(&mut self, command: Command) -> Result<Status, SensorLinkError> {
        self.request_status(HostMessage::Command(command))
    }

    /// Reads the sensor's stored calibration blob.
    pub fn read_calibration(&mut self) -> Result<CalibrationBlob, SensorLinkError> {
        let msg = HostMessage::Command(Command::ReadCalibration);
        match self.request(msg, |m| matches!(m, SensorMessage::Calibration(_)))? {
            Answer::Data(data) => match *data {
                SensorMessage::Calibration(blob) => Ok(blob),
                other => Err(self.unexpected(&msg, Answer::Data(Box::new(other)))),
            },
            other => Err(self.unexpected(&msg, other)),
        }
    }

    /// Asks for the pixels around the next spot.
    pub fn request_raw_window(&mut self) -> Result<RawWindow, SensorLinkError> {
        let msg = HostMessage::Command(Command::RequestRawWindow);
        match self.request(msg, |m| matches!(m, SensorMessage::RawWindow(_)))? {
            Answer::Data(data) => match *data {
                SensorMessage::RawWindow(window) => Ok(window),
                other => Err(self.unexpected(&msg, Answer::Data(Box::new(other)))),
            },
            other => Err(self.unexpected(&msg, other)),
        }
    }

    /// Sends `msg`, whose only answer is a status, and waits for it.
    fn request_status(&mut self, msg: HostMessage) -> Result<Status, SensorLinkError> {
        match self.request(msg, |_| false)? {
            Answer::Status(status) => Ok(status),
            other => Err(self.unexpected(&msg, other)),
        }
    }

    fn unexpected(&self, msg: &HostMessage, answer: Answer) -> SensorLinkError {
        let seq = self.next_seq.wrapping_sub(1);
        self.error(
            msg,
            seq,
            SensorLinkFailure::UnexpectedAnswer(format!("{answer:?}")),
        )
    }

    /// Sends `msg` and waits for its answer: the status frame with `reply_to == seq` (an error
    /// unless `Ok`), or the first frame for which `is_data` holds. Other frames arriving
    /// meanwhile stay queued for [`SensorLink::next_frame`].
    fn request(
        &mut self,
        msg: HostMessage,
        is_data: fn(&SensorMessage) -> bool,
    ) -> Result<Answer, SensorLinkError> {
        let seq = self.send(msg)?;
        let deadline = Instant::now() + self.config.timeout;
        loop {
            let answer = self.queue.iter().position(|frame| match &frame.msg {
                SensorMessage::Status(status) => status.reply_to == Some(seq),
                other => is_data(other),
            });
            match answer.and_then(|i| self.queue.remove(i)).map(|f| f.msg) {
                Some(SensorMessage::Status(status)) if status.code == StatusCode::Ok => {
                    return Ok(Answer::Status(status));
                }
                Some(SensorMessage::Status(status)) => {
                    return Err(self.error(&msg, seq, SensorLinkFailure::Refused(status.code)));
                }
                Some(data) => return Ok(Answer::Data(Box::new(data))),
                None => self
                    .fill(deadline)
                    .map_err(|e| self.error(&msg, seq, e.into()))?,
            }
        }
    }

    /// The next good frame from the sensor, waiting up to `timeout`. Rejected frames are
    /// counted and skipped.
    pub fn next_frame(&mut self, timeout: Duration) -> Result<SensorFrame, SensorLinkError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(frame) = self.queue.pop_front() {
                return Ok(frame);
            }
            self.fill(deadline).map_err(|e| {
                DriverError {
                    instrument: self.config.instrument.clone(),
                    request: "read frame".into(),
                    reply: hex(&self.last_bytes),
                    kind: e.into(),
                }
                .logged()
            })?;
        }
    }

    /// Reads what arrives before `deadline` and queues every good frame in it.
    fn fill(&mut self, deadline: Instant) -> Result<(), TransportError> {
        let bytes = self
            .transport
            .read_some(deadline.saturating_duration_since(Instant::now()))?;
        self.last_bytes = bytes.iter().rev().take(64).rev().copied().collect();
        let instrument = &self.config.instrument;
        let frames: Vec<SensorFrame> = self
            .decoder
            .feed(&bytes)
            .filter_map(|frame| {
                frame
                    .map_err(|e| tracing::debug!(%instrument, error = ?e, "rejected a frame"))
                    .ok()
            })
            .collect();
        for frame in frames {
            self.count_seq(frame.seq);
            self.enqueue(frame);
        }
        Ok(())
    }

    fn count_seq(&mut self, seq: u32) {
        if let Some(last) = self.last_sensor_seq {
            let expected = last.wrapping_add(1);
            if seq == 0 && last != u32::MAX {
                self.stats.sensor_restarts += 1;
                tracing::warn!(instrument = %self.config.instrument, last, "the sensor restarted");
            } else if seq != expected {
                self.stats.seq_gaps += 1;
                let lost = seq.wrapping_sub(expected);
                self.stats.lost_frames += u64::from(lost);
                tracing::warn!(instrument = %self.config.instrument, lost, "frames lost");
            }
        }
        self.last_sensor_seq = Some(seq);
    }

    fn enqueue(&mut self, frame: SensorFrame) {
        if self.queue.len() >= self.config.queue_limit {
            self.queue.pop_front();
            self.stats.queue_overflows += 1;
        }
        self.queue.push_back(frame);
    }

    fn error(&self, msg: &HostMessage, seq: u32, kind: SensorLinkFailure) -> SensorLinkError {
        let request = match msg {
            HostMessage::StationReading(r) => format!(
                "seq {seq} StationReading(hz {}, v {})",
                r.angles.hz, r.angles.v
            ),
            HostMessage::CalibrationUpload(blob) => format!(
                "seq {seq} CalibrationUpload({} bytes)",
                blob.as_slice().len()
            ),
            HostMessage::Command(c) => format!("seq {seq} Command({c:?})"),
        };
        DriverError {
            instrument: self.config.instrument.clone(),
            request,
            reply: hex(&self.last_bytes),
            kind,
        }
        .logged()
    }
}
