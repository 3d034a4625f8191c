//! A virtual Leica TS15 speaking GeoCOM ASCII: the RPCs of `tscal_drivers::geocom::rpc`,
//! ATR and lock state, measurements from the bench physics.
//!
//! Behaviour modelled on the GeoCOM manual: lock needs ATR (`AUT_NOT_ENABLED` otherwise),
//! `AUT_LockIn` needs lock enabled (`MOT_NOT_LOCK`) and a completed fine adjustment
//! (`AUT_NO_TARGET`); while not locked, the telescope keeps pointing where it last was and the
//! distance RPCs answer `TMC_ANGLE_OK` (angles only). A checksummed request gets a checksummed
//! reply; a request with a wrong checksum gets `GRC_COM_SRVR_RX_CHECKSUM_ERROR` with TrId 0.
//! Every reply has the return code the manual's grammar requires after the colon; an unknown
//! RPC is answered `%R1P,0,<TrId>:3081` (`GRC_COM_PROC_UNAVAIL`).
//!
//! [`Ts15Quirks`] make it answer as real stations do: doubles printed with a decimal point,
//! repeat codes at a chosen rate, a start in face II, and collimation and index errors (see
//! `tscal_drivers::geocom::faces` for the model they follow).

use core::f64::consts::{PI, TAU};

use tscal_core::station::StationAngles;
use tscal_drivers::geocom::ReturnCode;
use tscal_drivers::geocom::codec::{self, ParseError, RequestFrame, Value};
use tscal_drivers::geocom::rpc::{
    self, AtrMode, Face, IncMode, LockStatus, MeasurePrg, PosMode, PrismType, Rpc,
};

use super::{Faults, Protocol, SharedPhysics, lock, take_lines};
use crate::noise::{Noise, Stream};

/// The identity the virtual station reports.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct Ts15Identity {
    /// `CSV_GetInstrumentName`.
    pub name: String,
    /// `CSV_GetInstrumentNo`.
    pub serial: i64,
    /// `COM_GetSWVersion` (release, version, subversion).
    pub geocom_version: (i64, i64, i64),
}

impl Default for Ts15Identity {
    fn default() -> Self {
        Self {
            name: "TS15".into(),
            serial: 1_234_567,
            geocom_version: (1, 50, 0),
        }
    }
}

/// How the virtual station departs from a perfect, freshly set-up one. All off by default
/// ([`Ts15Quirks::default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ts15Quirks {
    /// Print every double with a decimal point (`0.0`, `1234.0`) and send
    /// `TMC_GetFullMeas`'s DistTime — a double in the manual — as one, as stations do.
    pub decimals: bool,
    /// Probability that a measuring RPC (`TMC_GetAngle1/5`, `TMC_GetSimpleMea`,
    /// `TMC_GetFullMeas`) is answered with a "repeat the measurement" code instead:
    /// `TMC_BUSY` (1293), or on the distance RPCs half the time `TMC_DIST_ERROR` (1292).
    pub repeat_rate: f64,
    /// Seed of the repeat draws (the same seed answers the same requests alike).
    pub seed: u64,
    /// The face the telescope is in at power-up.
    pub start_face: Face,
    /// Collimation error c, rad: face I reads Hz + c / sin V, face II Hz + π − c / sin V.
    pub collimation_rad: f64,
    /// Vertical index error i, rad: face I reads V + i, face II 2π − V + i.
    pub index_rad: f64,
}

impl Default for Ts15Quirks {
    fn default() -> Self {
        Self {
            decimals: false,
            repeat_rate: 0.0,
            seed: 0,
            start_face: Face::One,
            collimation_rad: 0.0,
            index_rad: 0.0,
        }
    }
}

/// The virtual station's state.
#[derive(Debug, Clone)]
pub struct Ts15 {
    identity: Ts15Identity,
    quirks: Ts15Quirks,
    face: Face,
    repeats: Noise,
    atr_on: bool,
    lock_enabled: bool,
    fine_adjusted: bool,
    lock: LockStatus,
    /// Where the telescope points (the last reading taken while on the prism), as the true
    /// face I direction; [`Ts15::circle_reading`] turns it into what the circles read.
    pointing: StationAngles,
    /// The last distance, `None` until one was measured.
    distance_m: Option<f64>,
}

/// A reply: return code and values.
type Answer = (ReturnCode, Vec<Value>);

impl Ts15 {
    /// A perfect station with `identity`, ATR and lock off, in face I, pointing at Hz = 0,
    /// V = 90°.
    pub fn new(identity: Ts15Identity) -> Self {
        Self::with_quirks(identity, Ts15Quirks::default())
    }

    /// A station with `identity` and `quirks`, ATR and lock off, in `quirks.start_face`,
    /// pointing at Hz = 0, V = 90° (true direction).
    pub fn with_quirks(identity: Ts15Identity, quirks: Ts15Quirks) -> Self {
        Self {
            identity,
            quirks,
            face: quirks.start_face,
            repeats: Noise::new(quirks.seed, Stream::StationRepeats),
            atr_on: false,
            lock_enabled: false,
            fine_adjusted: false,
            lock: LockStatus::LockedOut,
            pointing: StationAngles {
                hz: 0.0,
                v: core::f64::consts::FRAC_PI_2,
            },
            distance_m: None,
        }
    }

    /// Follows the prism while locked; loses the lock if the prism cannot be seen.
    fn track(&mut self, physics: &SharedPhysics) -> bool {
        if self.lock != LockStatus::LockedIn {
            return false;
        }
        match lock(physics).station_reading() {
            Some(view) => {
                self.pointing = view.angles;
                self.distance_m = Some(view.slope_distance_m);
                true
            }
            None => {
                self.lose_lock();
                false
            }
        }
    }

    fn lose_lock(&mut self) {
        self.lock = LockStatus::LockedOut;
        self.fine_adjusted = false;
    }

    /// What the circles read for the current pointing in the current face, with the
    /// collimation and index errors.
    fn circle_reading(&self) -> StationAngles {
        let StationAngles { hz, v } = self.pointing;
        let sin_v = libm::sin(v);
        // At the zenith the collimation term is undefined; no bench sights there.
        let c = if sin_v.abs() > 1e-6 {
            self.quirks.collimation_rad / sin_v
        } else {
            0.0
        };
        let i = self.quirks.index_rad;
        match self.face {
            Face::One => StationAngles {
                hz: (hz + c).rem_euclid(TAU),
                v: v + i,
            },
            Face::Two => StationAngles {
                hz: (hz + PI - c).rem_euclid(TAU),
                v: TAU - v + i,
            },
        }
    }

    fn angles(&self) -> [Value; 2] {
        let reading = self.circle_reading();
        [Value::Double(reading.hz), Value::Double(reading.v)]
    }

    /// A repeat code instead of a measurement, at the configured rate.
    fn repeat_code(&mut self, distance: bool) -> Result<(), ReturnCode> {
        if self.quirks.repeat_rate <= 0.0 || self.repeats.uniform() >= self.quirks.repeat_rate {
            return Ok(());
        }
        if distance && self.repeats.uniform() < 0.5 {
            Err(ReturnCode::TmcDistError)
        } else {
            Err(ReturnCode::TmcBusy)
        }
    }

    /// Answers one parsed request.
    fn answer(
        &mut self,
        request: &RequestFrame,
        physics: &SharedPhysics,
    ) -> Result<Answer, ReturnCode> {
        let params = &request.params;
        let inc_mode = |i| IncMode::from_field(params, i).map_err(|_| ReturnCode::InvalidParameter);
        let flag = |i| params.bool(i).map_err(|_| ReturnCode::InvalidParameter);
        let ok = |values| Ok((ReturnCode::Ok, values));
        match request.rpc {
            rpc::NullProc::NUMBER => ok(vec![]),
            rpc::GetInstrumentName::NUMBER => ok(vec![Value::Str(self.identity.name.clone())]),
            rpc::GetInstrumentNo::NUMBER => ok(vec![Value::Long(self.identity.serial)]),
            rpc::GetSwVersion::NUMBER => {
                let (r, v, s) = self.identity.geocom_version;
                ok(vec![Value::Long(r), Value::Long(v), Value::Long(s)])
            }
            rpc::GetAngle5::NUMBER => {
                inc_mode(0)?;
                self.repeat_code(false)?;
                self.track(physics);
                ok(self.angles().to_vec())
            }
            rpc::GetAngle1::NUMBER => {
                inc_mode(0)?;
                self.repeat_code(false)?;
                self.track(physics);
                let [hz, v] = self.angles();
                let face = self.face.code();
                let mut values = vec![hz, v, Value::Double(2.4e-6), Value::Long(0)];
                values.extend([
                    Value::Double(0.0),
                    Value::Double(0.0),
                    Value::Double(2.4e-6),
                ]);
                values.extend([Value::Long(0), Value::Long(face)]);
                ok(values)
            }
            rpc::GetSimpleMea::NUMBER | rpc::GetFullMeas::NUMBER => {
                params.long(0).map_err(|_| ReturnCode::InvalidParameter)?;
                inc_mode(1)?;
                self.repeat_code(true)?;
                let on_prism = self.track(physics);
                let code = if on_prism {
                    ReturnCode::Ok
                } else {
                    ReturnCode::TmcAngleOk
                };
                let distance = Value::Double(if on_prism {
                    self.distance_m.unwrap_or(0.0)
                } else {
                    0.0
                });
                let [hz, v] = self.angles();
                let values = if request.rpc == rpc::GetSimpleMea::NUMBER {
                    vec![hz, v, distance]
                } else {
                    let mut values = vec![
                        hz,
                        v,
                        Value::Double(2.4e-6),
                        Value::Double(0.0),
                        Value::Double(0.0),
                    ];
                    // DistTime is a double in the manual.
                    values.extend([Value::Double(2.4e-6), distance, Value::Double(0.0)]);
                    values
                };
                Ok((code, values))
            }
            rpc::DoMeasure::NUMBER => {
                MeasurePrg::from_field(params, 0).map_err(|_| ReturnCode::InvalidParameter)?;
                inc_mode(1)?;
                ok(vec![])
            }
            rpc::SetPrismType::NUMBER => {
                PrismType::from_field(params, 0).map_err(|_| ReturnCode::InvalidParameter)?;
                ok(vec![])
            }
            rpc::SetUserAtrState::NUMBER => {
                self.atr_on = flag(0)?;
                if !self.atr_on {
                    self.lock_enabled = false;
                    self.lose_lock();
                }
                ok(vec![])
            }
            rpc::SetUserLockState::NUMBER => {
                let on = flag(0)?;
                if on && !self.atr_on {
                    return Err(ReturnCode::AutNotEnabled);
                }
                self.lock_enabled = on;
                if !on {
                    self.lose_lock();
                }
                ok(vec![])
            }
            rpc::GetUserLockState::NUMBER => ok(vec![Value::Bool(self.lock_enabled)]),
            rpc::FineAdjust::NUMBER => {
                params
                    .double(0)
                    .and(params.double(1))
                    .map_err(|_| ReturnCode::InvalidParameter)?;
                if !self.atr_on {
                    return Err(ReturnCode::AutNotEnabled);
                }
                let view = lock(physics)
                    .station_reading()
                    .ok_or(ReturnCode::AutNoTarget)?;
                self.pointing = view.angles;
                self.fine_adjusted = true;
                ok(vec![])
            }
            rpc::LockIn::NUMBER => {
                if !self.lock_enabled {
                    return Err(ReturnCode::MotNotLock);
                }
                if !self.fine_adjusted {
                    return Err(ReturnCode::AutNoTarget);
                }
                self.lock = LockStatus::LockedIn;
                ok(vec![])
            }
            rpc::GetFace::NUMBER => ok(vec![Value::Long(self.face.code())]),
            rpc::ChangeFace::NUMBER => {
                PosMode::from_field(params, 0).map_err(|_| ReturnCode::InvalidParameter)?;
                let atr_mode =
                    AtrMode::from_field(params, 1).map_err(|_| ReturnCode::InvalidParameter)?;
                flag(2)?;
                if atr_mode == AtrMode::Target && !self.atr_on {
                    return Err(ReturnCode::AutNotEnabled);
                }
                // The telescope turns about both axes onto the same sight; a lock survives
                // (ATR re-acquires the prism at the end of the turn).
                self.face = match self.face {
                    Face::One => Face::Two,
                    Face::Two => Face::One,
                };
                ok(vec![])
            }
            rpc::ReadLockStatus::NUMBER => {
                self.track(physics);
                ok(vec![Value::Long(self.lock.code())])
            }
            _ => Err(ReturnCode::ComProcUnavailable),
        }
    }

    /// The reply line to one request line (`None` for an empty line: the wake-up LF).
    fn reply_to(&mut self, line: &str, physics: &SharedPhysics) -> Option<String> {
        if line.is_empty() {
            return None;
        }
        let request = match codec::parse_request(line) {
            Ok(request) => request,
            // A communication failure: RC_COM says it, the RC after the colon is 0.
            Err(ParseError::ChecksumMismatch { .. }) => {
                return encode_values(ReturnCode::ComServerRxChecksum.code(), 0, 0, &[], false);
            }
            Err(_) => {
                return encode_values(ReturnCode::ComCantDecodeRequest.code(), 0, 0, &[], false);
            }
        };
        let tr_id = i32::from(request.tr_id.unwrap_or(0));
        match self.answer(&request, physics) {
            Ok((code, values)) => {
                let values = if self.quirks.decimals {
                    values.into_iter().map(with_decimal_point).collect()
                } else {
                    values
                };
                encode_values(0, tr_id, code.code(), &values, request.has_checksum)
            }
            // Also an unknown RPC (GRC_COM_PROC_UNAVAIL): `%R1P,0,<TrId>:3081`.
            Err(code) => encode_values(0, tr_id, code.code(), &[], request.has_checksum),
        }
    }
}

/// A double as a station prints it, always with a decimal point.
fn with_decimal_point(value: Value) -> Value {
    match value {
        Value::Double(x) => Value::Decimal(x),
        other => other,
    }
}

fn encode_values(
    rc_com: u16,
    tr_id: i32,
    rc: u16,
    values: &[Value],
    checksum: bool,
) -> Option<String> {
    // Values come from the physics; a non-finite one would be a physics bug, answered as an
    // instrument error rather than a crash.
    codec::encode_reply(rc_com, tr_id, rc, values, checksum)
        .or_else(|_| {
            codec::encode_reply(
                rc_com,
                tr_id,
                ReturnCode::InvalidResult.code(),
                &[],
                checksum,
            )
        })
        .ok()
}

impl Protocol for Ts15 {
    fn on_bytes(
        &mut self,
        rx: &mut Vec<u8>,
        physics: &SharedPhysics,
        faults: &Faults,
    ) -> Vec<Vec<u8>> {
        if faults.take_lock_lost() {
            self.lose_lock();
        }
        take_lines(rx)
            .iter()
            .filter_map(|line| self.reply_to(line, physics))
            .map(String::into_bytes)
            .collect()
    }
}
