//! GeoCOM return codes (`RC_COM` and `RC` fields of a reply), after the TPS1200+ / TS30
//! GeoCOM Reference Manual v1.50, cross-checked with GeoComPy's `grc.py` and DMPACK's
//! `dm_geocom_error.f90`.

/// Whether a return code means success, success with a restriction, or failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// `GRC_OK`.
    Ok,
    /// The call succeeded and its values are present, but with a restriction (TMC 1283–1289:
    /// not fully corrected, accuracy not guaranteed, or angles only). The caller decides.
    Warning,
    /// The call failed; any values in the reply are not valid.
    Error,
}

macro_rules! return_codes {
    ($( $(#[$doc:meta])* $variant:ident = $code:literal, $class:ident; )*) => {
        /// A GeoCOM return code. Codes this driver does not name come back as
        /// [`ReturnCode::Unknown`] with their number, and count as errors.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[non_exhaustive]
        pub enum ReturnCode {
            $( $(#[$doc])* $variant, )*
            /// A code missing from this table (newer firmware, other subsystems).
            Unknown(u16),
        }

        impl ReturnCode {
            /// The named code for a wire number.
            pub fn from_code(code: u16) -> Self {
                match code {
                    $( $code => Self::$variant, )*
                    other => Self::Unknown(other),
                }
            }

            /// The wire number.
            pub fn code(self) -> u16 {
                match self {
                    $( Self::$variant => $code, )*
                    Self::Unknown(code) => code,
                }
            }

            /// How a caller must treat the code.
            pub fn class(self) -> Class {
                match self {
                    $( Self::$variant => Class::$class, )*
                    Self::Unknown(_) => Class::Error,
                }
            }
        }
    };
}

return_codes! {
    /// GRC_OK: the function completed.
    Ok = 0, Ok;
    /// GRC_UNDEFINED: unknown error, result unspecified.
    Undefined = 1, Error;
    /// GRC_IVPARAM: a parameter was out of range or of the wrong type.
    InvalidParameter = 2, Error;
    /// GRC_IVRESULT: the instrument computed an invalid result.
    InvalidResult = 3, Error;
    /// GRC_FATAL: fatal instrument error.
    Fatal = 4, Error;
    /// GRC_NOT_IMPL: the function is not implemented on this instrument.
    NotImplemented = 5, Error;
    /// GRC_TIME_OUT: the function ran out of time on the instrument.
    TimeOut = 6, Error;
    /// GRC_SET_INCOMPL: the subsystem's parameter setup is incomplete.
    SetupIncomplete = 7, Error;
    /// GRC_ABORT: the function was aborted (e.g. by the operator).
    Abort = 8, Error;
    /// GRC_NOMEMORY: the instrument ran out of memory.
    NoMemory = 9, Error;
    /// GRC_NOTINIT: the subsystem is not initialised.
    NotInitialised = 10, Error;
    /// GRC_SHUT_DOWN: the subsystem is shut down.
    ShutDown = 12, Error;
    /// GRC_SYSBUSY: the system is busy with another process.
    SystemBusy = 13, Error;
    /// GRC_HWFAILURE: hardware failure.
    HardwareFailure = 14, Error;
    /// GRC_LOW_POWER: the power supply is too low for the operation.
    LowPower = 16, Error;
    /// GRC_BATT_EMPTY: the battery is empty.
    BatteryEmpty = 18, Error;
    /// GRC_OUT_OF_TEMP: the instrument is outside its temperature range.
    OutOfTemperature = 21, Error;
    /// GRC_INSTRUMENT_TILT: the instrument is tilted beyond the compensator range.
    InstrumentTilt = 22, Error;
    /// GRC_SLEEP_MODE: the instrument went to sleep.
    SleepMode = 25, Error;
    /// GRC_NOTOK: the function did not complete.
    NotOk = 26, Error;
    /// GRC_NA: the function or licence (e.g. GeoCOM robotics for ATR/lock) is not available.
    NotAvailable = 27, Error;
    /// GRC_OVERFLOW: an overflow occurred.
    Overflow = 28, Error;
    /// GRC_STOPPED: the function was stopped.
    Stopped = 29, Error;
    /// TMC_NO_FULL_CORRECTION: values valid, but not all corrections (e.g. inclination) applied.
    TmcNoFullCorrection = 1283, Warning;
    /// TMC_ACCURACY_GUARANTEE: values valid, accuracy not guaranteed (compensator settling).
    TmcAccuracyGuarantee = 1284, Warning;
    /// TMC_ANGLE_OK: only the angles are valid; there is no valid distance.
    TmcAngleOk = 1285, Warning;
    /// TMC_ANGLE_NOT_FULL_CORR: only angles valid, and those not fully corrected.
    TmcAngleNotFullCorr = 1288, Warning;
    /// TMC_ANGLE_NO_ACC_GUARANTY: only angles valid, accuracy not guaranteed.
    TmcAngleNoAccGuaranty = 1289, Warning;
    /// TMC_ANGLE_ERROR: no angle measurement (instrument moving or sensor fault).
    TmcAngleError = 1290, Error;
    /// TMC_DIST_PPM: wrong PPM or mm setting on the EDM.
    TmcDistPpm = 1291, Error;
    /// TMC_DIST_ERROR: no distance measured (no target, beam interrupted).
    TmcDistError = 1292, Error;
    /// TMC_BUSY: the measurement system is busy; retry.
    TmcBusy = 1293, Error;
    /// TMC_SIGNAL_ERROR: no EDM signal (signal mode only).
    TmcSignalError = 1294, Error;
    /// MOT_UNREADY: the motorisation is not ready.
    MotUnready = 1792, Error;
    /// MOT_BUSY: the motorisation is handling another task.
    MotBusy = 1793, Error;
    /// MOT_NOT_OCONST: the motorisation is not in velocity mode.
    MotNotOconst = 1794, Error;
    /// MOT_NOT_CONFIG: the motorisation is in the wrong mode or busy.
    MotNotConfig = 1795, Error;
    /// MOT_NOT_POSIT: the motorisation is not in positioning mode.
    MotNotPosit = 1796, Error;
    /// MOT_NOT_BUSY: the motorisation is handling no task.
    MotNotBusy = 1798, Error;
    /// MOT_NOT_LOCK: the motorisation is not in tracking (lock) mode.
    MotNotLock = 1799, Error;
    /// MOT_V_ENCODER: vertical encoder or motor error.
    MotVEncoder = 1801, Error;
    /// MOT_HZ_ENCODER: horizontal encoder or motor error.
    MotHzEncoder = 1802, Error;
    /// MOT_HZ_V_ENCODER: horizontal and vertical encoder or motor error.
    MotHzVEncoder = 1803, Error;
    /// GRC_COM_CANT_ENCODE: the client could not encode the arguments.
    ComCantEncode = 3073, Error;
    /// GRC_COM_CANT_DECODE: the client could not decode the results.
    ComCantDecode = 3074, Error;
    /// GRC_COM_CANT_SEND: hardware error while sending.
    ComCantSend = 3075, Error;
    /// GRC_COM_CANT_RECV: hardware error while receiving.
    ComCantRecv = 3076, Error;
    /// GRC_COM_TIMEDOUT: the request timed out.
    ComTimedOut = 3077, Error;
    /// GRC_COM_WRONG_FORMAT: packet format error (the instrument did not understand the line).
    ComWrongFormat = 3078, Error;
    /// GRC_COM_VER_MISMATCH: GeoCOM version mismatch between client and server.
    ComVersionMismatch = 3079, Error;
    /// GRC_COM_CANT_DECODE_REQ: the instrument could not decode the request's arguments.
    ComCantDecodeRequest = 3080, Error;
    /// GRC_COM_PROC_UNAVAIL: unknown RPC number on this instrument.
    ComProcUnavailable = 3081, Error;
    /// GRC_COM_CANT_ENCODE_REP: the instrument could not encode its results.
    ComCantEncodeReply = 3082, Error;
    /// GRC_COM_SYSTEM_ERR: unspecified system error on the instrument.
    ComSystemError = 3083, Error;
    /// GRC_COM_FAILED: unspecified communication error.
    ComFailed = 3085, Error;
    /// GRC_COM_TR_ID_MISMATCH: transaction id mismatch.
    ComTrIdMismatch = 3093, Error;
    /// GRC_COM_NOT_GEOCOM: the instrument did not recognise the protocol.
    ComNotGeocom = 3094, Error;
    /// GRC_COM_OVERRUN: the instrument's receive buffer overflowed (requests were pipelined).
    ComOverrun = 3100, Error;
    /// GRC_COM_SRVR_RX_CHECKSUM_ERROR: the instrument received a request with a bad checksum.
    ComServerRxChecksum = 3101, Error;
    /// GRC_COM_CLNT_RX_CHECKSUM_ERROR: the client received a reply with a bad checksum.
    ComClientRxChecksum = 3102, Error;
    /// GRC_COM_SRVR_IS_SLEEPING: the instrument is asleep; wait and retry.
    ComServerSleeping = 3108, Error;
    /// GRC_COM_SRVR_IS_OFF: the instrument has shut down.
    ComServerOff = 3109, Error;
    /// GRC_COM_NO_CHECKSUM: this instrument does not support checksums in ASCII mode.
    ComNoChecksum = 3110, Error;
    /// AUT_TIMEOUT: the position was not reached in time.
    AutTimeout = 8704, Error;
    /// AUT_DETENT_ERROR: positioning impossible because of a mounted EDM.
    AutDetentError = 8705, Error;
    /// AUT_ANGLE_ERROR: angle measurement error during positioning.
    AutAngleError = 8706, Error;
    /// AUT_MOTOR_ERROR: motorisation error.
    AutMotorError = 8707, Error;
    /// AUT_INCACC: the position was not exactly reached.
    AutIncAcc = 8708, Error;
    /// AUT_DEV_ERROR: deviation measurement error.
    AutDeviationError = 8709, Error;
    /// AUT_NO_TARGET: ATR found no prism in the search window.
    AutNoTarget = 8710, Error;
    /// AUT_MULTIPLE_TARGETS: ATR saw more than one prism.
    AutMultipleTargets = 8711, Error;
    /// AUT_BAD_ENVIRONMENT: bad environment conditions (sunlight, reflections).
    AutBadEnvironment = 8712, Error;
    /// AUT_DETECTOR_ERROR: error in target acquisition.
    AutDetectorError = 8713, Error;
    /// AUT_NOT_ENABLED: target acquisition (ATR) is not enabled.
    AutNotEnabled = 8714, Error;
    /// AUT_CALACC: ATR calibration failed.
    AutCalAcc = 8715, Error;
    /// AUT_ACCURACY: the target position was not exactly reached.
    AutAccuracy = 8716, Error;
    /// AUT_DIST_STARTED: a distance measurement has been started (information).
    AutDistStarted = 8717, Error;
    /// AUT_NO_WORKING_AREA: the working area is not set.
    AutNoWorkingArea = 8720, Error;
    /// AUT_NO_DATA: no data available.
    AutNoData = 8722, Error;
}

impl ReturnCode {
    /// True for the codes the manual answers with "repeat the measurement": `TMC_BUSY`
    /// (1293, "TMC is currently busy. Repeat measurement!") and `TMC_DIST_ERROR` (1292,
    /// "Error in distance measurement, target not found. Repeat sighting and measurement!"),
    /// both routine while the station tracks a moving prism. The client repeats these itself
    /// ([`crate::retry::RetryPolicy`]).
    pub fn asks_repeat(self) -> bool {
        matches!(self, Self::TmcBusy | Self::TmcDistError)
    }

    /// True when the same request can succeed later: the repeat codes, a busy or sleeping
    /// instrument (`GRC_SYSBUSY`, `MOT_BUSY`, `GRC_COM_SRVR_IS_SLEEPING`), and the
    /// communication failures a disturbed line produces (a garbled or checksum-failed request
    /// or reply, a receive-buffer overrun, a time-out). Not transient: everything that names a
    /// missing feature, licence, target or setting, or a hardware fault.
    pub fn is_transient(self) -> bool {
        self.asks_repeat()
            || matches!(
                self,
                Self::SystemBusy
                    | Self::MotBusy
                    | Self::ComCantDecode
                    | Self::ComTimedOut
                    | Self::ComWrongFormat
                    | Self::ComCantDecodeRequest
                    | Self::ComTrIdMismatch
                    | Self::ComOverrun
                    | Self::ComServerRxChecksum
                    | Self::ComClientRxChecksum
                    | Self::ComServerSleeping
            )
    }
}

impl std::fmt::Display for ReturnCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{self:?} ({})", self.code())
    }
}
