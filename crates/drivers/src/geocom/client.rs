//! A synchronous GeoCOM client over a [`Transport`]: one request in flight, transaction ids
//! checked, late replies to timed-out requests skipped and drained, the manual's "repeat the
//! measurement" codes repeated with a bounded backoff, and the telescope face read, changed
//! and measured in both positions.
//!
//! Every repeat, time-out and recovery is a `tracing` event (target
//! `tscal_drivers::geocom::client`);
//! the library installs no subscriber.

use std::time::Duration;

use super::codec::{self, EncodeError, FieldError, ParseError, REPLY_PREFIX};
use super::faces::{FaceReading, TwoFace};
use super::return_code::{Class, ReturnCode};
use super::rpc::{AtrMode, ChangeFace, Face, GetFace, PosMode, Rpc};
use crate::error::{DriverError, Transient};
use crate::retry::{RetryPolicy, Sleep, ThreadSleep};
use crate::transport::{Port, Transport, TransportError, printable};

/// Why a GeoCOM call failed.
#[derive(Debug, thiserror::Error)]
pub enum GeoComFailure {
    /// The request could not be encoded (a NaN angle, a non-Latin-1 string). Not transient.
    #[error("cannot encode the request: {0}")]
    Encode(#[from] EncodeError),
    /// The port failed, closed, or no reply came in time ([`TransportError::TimedOut`] is
    /// the client-side `GRC_COM_TIMEDOUT`). Transient as the [`TransportError`] says.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A line starting with `%R1P` arrived but is not a valid reply (corrupted or truncated;
    /// includes checksum mismatches). Transient.
    #[error("malformed reply: {0}")]
    Malformed(#[from] ParseError),
    /// Checksums are configured on but the reply carried none: this firmware does not send
    /// them. Not transient.
    #[error("the reply has no checksum although checksums are enabled")]
    MissingChecksum,
    /// `RC_COM ≠ 0`: the request did not reach the RPC (unknown RPC, bad format, checksum
    /// rejected by the instrument, instrument asleep). Transient as
    /// [`ReturnCode::is_transient`] says (a garbled line or a sleeping instrument is; an
    /// unknown RPC is not).
    #[error("communication error {0}")]
    Communication(ReturnCode),
    /// The RPC ran and failed with this return code. Transient as
    /// [`ReturnCode::is_transient`] says; when it reaches the caller, a repeat code
    /// ([`ReturnCode::asks_repeat`]) has already been repeated as often as the
    /// [`GeoComConfig::repeat`] policy allows.
    #[error("instrument error {0}")]
    Instrument(ReturnCode),
    /// The reply's values do not fit the RPC (another firmware's reply layout). Not
    /// transient.
    #[error("unexpected reply values: {0}")]
    Fields(#[from] FieldError),
}

impl Transient for GeoComFailure {
    fn is_transient(&self) -> bool {
        match self {
            Self::Transport(e) => e.is_transient(),
            Self::Malformed(e) => e.is_transient(),
            Self::Communication(code) | Self::Instrument(code) => code.is_transient(),
            Self::Encode(e) => e.is_transient(),
            Self::Fields(e) => e.is_transient(),
            Self::MissingChecksum => false,
        }
    }
}

/// A failed GeoCOM exchange, with instrument, request and raw reply.
pub type GeoComError = DriverError<GeoComFailure>;

impl GeoComError {
    /// True when no reply came in time — the case a caller usually retries.
    pub fn is_timeout(&self) -> bool {
        matches!(
            self.kind,
            GeoComFailure::Transport(TransportError::TimedOut { .. })
        )
    }
}

/// Settings of a [`GeoComClient`].
#[derive(Debug, Clone)]
pub struct GeoComConfig {
    /// Name used in errors, e.g. `"TS15 on /dev/ttyUSB0"`.
    pub instrument: String,
    /// Send and require CRC-16/ARC checksums (off by default; not every firmware has them).
    pub checksum: bool,
    /// Default reply timeout per call. Motorised and measuring RPCs block on the instrument
    /// until done: GeoComPy recommends ~15 s; use [`GeoComClient::call_with_timeout`] for longer.
    pub timeout: Duration,
    /// After a timeout, input is drained until the line has been quiet this long.
    pub drain_quiet: Duration,
    /// How often a call answered with a repeat code ([`ReturnCode::asks_repeat`]) is sent
    /// again before the code is returned as an error.
    pub repeat: RetryPolicy,
}

impl GeoComConfig {
    /// Defaults for a named instrument: no checksum, 15 s timeout, 100 ms drain quiet time,
    /// the default [`RetryPolicy`] for repeat codes.
    pub fn new(instrument: impl Into<String>) -> Self {
        Self {
            instrument: instrument.into(),
            checksum: false,
            timeout: Duration::from_secs(15),
            drain_quiet: Duration::from_millis(100),
            repeat: RetryPolicy::default(),
        }
    }
}

/// A successful reply: the decoded values and the warning code, if the instrument answered
/// with one of the TMC warnings (1283–1289) instead of `GRC_OK`.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply<T> {
    /// The decoded values.
    pub value: T,
    /// `Some` when the values are valid with a restriction (see [`Class::Warning`]).
    pub warning: Option<ReturnCode>,
}

/// Counts of what the client skipped while waiting for replies.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GeoComStats {
    /// Replies whose transaction id belonged to an earlier request.
    pub stale_replies: u64,
    /// Lines (or line prefixes) that were not GeoCOM replies.
    pub noise_lines: u64,
    /// Calls that timed out.
    pub timeouts: u64,
    /// Bytes discarded by draining after timeouts.
    pub drained_bytes: u64,
    /// Calls sent again because the station answered with a repeat code.
    pub repeats: u64,
}

/// The largest transaction id before wrapping; GeoCOM instruments answer ids above it with
/// negative numbers.
pub const MAX_TR_ID: u16 = 32767;

/// A GeoCOM client on one instrument. Not for pipelining: every call waits for its reply.
///
/// ```no_run
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// use std::time::Duration;
/// use tscal_drivers::geocom::{GeoComClient, GeoComConfig, rpc::{GetAngle5, IncMode}};
/// use tscal_drivers::serial::SerialSettings;
/// use tscal_drivers::transport::Transport;
/// let port = SerialSettings::geocom().open("/dev/ttyUSB0", Duration::from_secs(15))?;
/// let mut ts = GeoComClient::new(Transport::new(port), GeoComConfig::new("TS15"));
/// ts.wake()?;
/// let angles = ts.call(&GetAngle5 { inc_mode: IncMode::Auto })?.value;
/// println!("Hz = {} rad", angles.hz);
/// # Ok(()) }
/// ```
#[derive(Debug)]
pub struct GeoComClient<P> {
    transport: Transport<P>,
    config: GeoComConfig,
    last_tr_id: u16,
    stats: GeoComStats,
    sleeper: Box<dyn Sleep>,
}

impl<P: Port> GeoComClient<P> {
    /// A client over `transport`. Transaction ids start at 1; repeats wait with
    /// [`ThreadSleep`].
    pub fn new(transport: Transport<P>, config: GeoComConfig) -> Self {
        Self {
            transport,
            config,
            last_tr_id: 0,
            stats: GeoComStats::default(),
            sleeper: Box::new(ThreadSleep),
        }
    }

    /// Waits between repeats with `sleeper` instead (tests: an instant, recording one).
    pub fn with_sleeper(mut self, sleeper: impl Sleep + 'static) -> Self {
        self.sleeper = Box::new(sleeper);
        self
    }

    /// The settings.
    pub fn config(&self) -> &GeoComConfig {
        &self.config
    }

    /// What was skipped so far.
    pub fn stats(&self) -> GeoComStats {
        self.stats
    }

    /// Gives the transport back.
    pub fn into_transport(self) -> Transport<P> {
        self.transport
    }

    /// Clears the instrument's receive buffer with a bare LF (manual §2, "recommended after
    /// opening the port"), drains our input, then checks the link with `COM_NullProc`.
    pub fn wake(&mut self) -> Result<(), GeoComError> {
        self.transport
            .write_all(b"\n")
            .map_err(|e| self.error("\\n", "", e.into()))?;
        // Whatever the instrument still had to say before the wake-up is of no interest.
        if let Ok(bytes) = self
            .transport
            .drain(self.config.drain_quiet, self.config.timeout)
        {
            self.stats.drained_bytes += bytes.len() as u64;
        }
        self.call(&super::rpc::NullProc).map(|_| ())
    }

    /// Calls `rpc` with the configured timeout.
    pub fn call<R: Rpc>(&mut self, rpc: &R) -> Result<Reply<R::Output>, GeoComError> {
        self.call_with_timeout(rpc, self.config.timeout)
    }

    /// Calls `rpc`, waiting at most `timeout` for each reply. Replies carrying another
    /// transaction id are skipped; after a timeout the next call first waits for the line to
    /// go quiet and discards what arrives (see [`Transport::discard_stale`]). A reply with a
    /// repeat code ([`ReturnCode::asks_repeat`]) is answered by sending the request again
    /// (with a new transaction id) after the [`GeoComConfig::repeat`] backoff; when the
    /// retries are used up, the code is the error.
    pub fn call_with_timeout<R: Rpc>(
        &mut self,
        rpc: &R,
        timeout: Duration,
    ) -> Result<Reply<R::Output>, GeoComError> {
        let policy = self.config.repeat;
        let mut retry = 0;
        loop {
            match self.call_once(rpc, timeout) {
                Err(e)
                    if matches!(e.kind, GeoComFailure::Instrument(code) if code.asks_repeat())
                        && retry < policy.retries =>
                {
                    let delay = policy.delay(retry);
                    retry += 1;
                    self.stats.repeats += 1;
                    tracing::warn!(
                        instrument = %self.config.instrument,
                        rpc = R::NAME,
                        code = %e.kind,
                        retry,
                        retries = policy.retries,
                        delay_ms = delay.as_millis() as u64,
                        "the station asks to repeat the measurement; repeating",
                    );
                    self.sleeper.sleep(delay);
                }
                Err(e) => {
                    if retry > 0 {
                        tracing::error!(
                            instrument = %self.config.instrument,
                            rpc = R::NAME,
                            retries = retry,
                            error = %e,
                            "giving up after repeating",
                        );
                    }
                    return Err(e);
                }
                Ok(reply) => {
                    if retry > 0 {
                        tracing::info!(
                            instrument = %self.config.instrument,
                            rpc = R::NAME,
                            retries = retry,
                            "the measurement succeeded after repeating",
                        );
                    }
                    return Ok(reply);
                }
            }
        }
    }

    /// The face the telescope is in now (`TMC_GetFace`).
    pub fn face(&mut self) -> Result<Face, GeoComError> {
        self.call(&GetFace).map(|reply| reply.value)
    }

    /// Turns the telescope to the other face (`AUT_ChangeFace`, normal positioning; with
    /// `on_prism` the station ends on the prism with ATR, which must be on).
    pub fn change_face(&mut self, on_prism: bool) -> Result<(), GeoComError> {
        let change = ChangeFace {
            pos_mode: PosMode::Normal,
            atr_mode: if on_prism {
                AtrMode::Target
            } else {
                AtrMode::Position
            },
        };
        self.call(&change)?;
        tracing::info!(instrument = %self.config.instrument, "changed face");
        Ok(())
    }

    /// Makes sure the telescope is in `face`, turning it if not (see
    /// [`GeoComClient::change_face`]). Returns whether it turned.
    pub fn ensure_face(&mut self, face: Face, on_prism: bool) -> Result<bool, GeoComError> {
        let now = self.face()?;
        if now == face {
            return Ok(false);
        }
        tracing::info!(
            instrument = %self.config.instrument,
            from = ?now,
            to = ?face,
            "the station is in the other face; turning it",
        );
        self.change_face(on_prism)?;
        Ok(true)
    }

    /// Measures the same sight in both faces with `rpc`: in the face the station is in now,
    /// then — after [`GeoComClient::change_face`] — in the other, and reduces them
    /// ([`TwoFace::reduce`]: Hz_II − π, 2π − V_II, averaged with face I). The station is left
    /// in the second face ([`TwoFace::final_face`]), so a sequence of sights alternates I–II,
    /// II–I and turns once per sight.
    pub fn measure_two_faces<R>(
        &mut self,
        rpc: &R,
        on_prism: bool,
    ) -> Result<TwoFace<R::Output>, GeoComError>
    where
        R: Rpc,
        R::Output: FaceReading,
    {
        let first_face = self.face()?;
        let first = self.call(rpc)?.value;
        self.change_face(on_prism)?;
        let second = self.call(rpc)?.value;
        Ok(match first_face {
            Face::One => TwoFace::reduce(first, second, Face::Two),
            Face::Two => TwoFace::reduce(second, first, Face::One),
        })
    }

    /// One request and its reply, without repeats.
    fn call_once<R: Rpc>(
        &mut self,
        rpc: &R,
        timeout: Duration,
    ) -> Result<Reply<R::Output>, GeoComError> {
        // A failing discard is not this call's error; the read below will report it.
        if let Ok(count) = self
            .transport
            .discard_stale(self.config.drain_quiet, self.config.timeout)
        {
            self.stats.drained_bytes += count as u64;
            if count > 0 {
                tracing::debug!(
                    instrument = %self.config.instrument,
                    bytes = count,
                    "discarded stale input before the request",
                );
            }
        }
        let tr_id = self.next_tr_id();
        let request = codec::encode_request(R::NUMBER, tr_id, &rpc.params(), self.config.checksum)
            .map_err(|e| self.error(&format!("{} {:?}", R::NAME, rpc.params()), "", e.into()))?;
        let shown_request = request.trim_end().to_owned();
        self.transport
            .write_all(request.as_bytes())
            .map_err(|e| self.error(&shown_request, "", e.into()))?;
        let (line, frame) = self
            .await_reply(tr_id, timeout)
            .map_err(|(reply, kind)| self.error(&shown_request, &reply, kind))?;
        let fail = |kind| self.error(&shown_request, &line, kind);
        if self.config.checksum && !frame.has_checksum {
            return Err(fail(GeoComFailure::MissingChecksum));
        }
        if frame.rc_com != 0 {
            return Err(fail(GeoComFailure::Communication(ReturnCode::from_code(
                frame.rc_com,
            ))));
        }
        // parse_reply guarantees an RC when RC_COM = 0.
        let code = ReturnCode::from_code(frame.rc.unwrap_or_default());
        let warning = match code.class() {
            Class::Ok => None,
            Class::Warning => Some(code),
            Class::Error => return Err(fail(GeoComFailure::Instrument(code))),
        };
        let value = R::decode(&frame.values, warning).map_err(|e| fail(e.into()))?;
        Ok(Reply { value, warning })
    }

    /// Reads lines until the reply with `tr_id` arrives. On failure returns the last raw line.
    fn await_reply(
        &mut self,
        tr_id: u16,
        timeout: Duration,
    ) -> Result<(String, codec::ReplyFrame), (String, GeoComFailure)> {
        let deadline = std::time::Instant::now() + timeout;
        let mut last_line = String::new();
        loop {
            let remaining = deadline.saturating_duration_since(std::time::Instant::now());
            let line = match self.transport.read_line(remaining) {
                Ok(line) => line,
                Err(e) => {
                    if let TransportError::TimedOut { partial, .. } = &e {
                        self.stats.timeouts += 1;
                        tracing::warn!(
                            instrument = %self.config.instrument,
                            tr_id,
                            waited_ms = timeout.as_millis() as u64,
                            partial = %printable(partial),
                            "no reply in time",
                        );
                        if !partial.is_empty() {
                            last_line = printable(partial);
                        }
                    }
                    return Err((last_line, e.into()));
                }
            };
            // Noise before a reply on the same line (e.g. garbage after a power glitch) is
            // skipped: the reply is what follows the last `%R1P`.
            let Some(start) = line.rfind(REPLY_PREFIX) else {
                if !line.is_empty() {
                    self.stats.noise_lines += 1;
                }
                last_line = line;
                continue;
            };
            if start > 0 {
                self.stats.noise_lines += 1;
            }
            let reply = &line[start..];
            let frame = match codec::parse_reply(reply) {
                Ok(frame) => frame,
                Err(e) => return Err((line.clone(), e.into())),
            };
            if frame.tr_id != Some(i32::from(tr_id)) {
                self.stats.stale_replies += 1;
                tracing::debug!(
                    instrument = %self.config.instrument,
                    expected = tr_id,
                    reply = %reply,
                    "skipped a late reply to an earlier request",
                );
                last_line = line;
                continue;
            }
            return Ok((reply.to_owned(), frame));
        }
    }

    fn next_tr_id(&mut self) -> u16 {
        self.last_tr_id = if self.last_tr_id >= MAX_TR_ID {
            1
        } else {
            self.last_tr_id + 1
        };
        self.last_tr_id
    }

    fn error(&self, request: &str, reply: &str, kind: GeoComFailure) -> GeoComError {
        DriverError {
            instrument: self.config.instrument.clone(),
            request: request.to_owned(),
            reply: reply.to_owned(),
            kind,
        }
    }
}
