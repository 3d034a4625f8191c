//! A virtual Leica TS15 speaking GeoCOM ASCII: the RPCs of `tscal_drivers::geocom::rpc`,
//! ATR and lock state, measurements from the bench physics.
//!
//! Behaviour modelled on the GeoCOM manual: lock needs ATR (`AUT_NOT_ENABLED` otherwise),
//! `AUT_LockIn` needs lock enabled (`MOT_NOT_LOCK`) and a completed fine adjustment
//! (`AUT_NO_TARGET`); while not locked, the telescope keeps pointing where it last was and the
//! distance RPCs answer `TMC_ANGLE_OK` (angles only). A checksummed request gets a checksummed
//! reply; a request with a wrong checksum gets `GRC_COM_SRVR_RX_CHECKSUM_ERROR` with TrId 0.

use tscal_core::station::StationAngles;
use tscal_drivers::geocom::ReturnCode;
use tscal_drivers::geocom::codec::{self, ParseError, RequestFrame, Value};
use tscal_drivers::geocom::rpc::{self, IncMode, LockStatus, MeasurePrg, PrismType, Rpc};

use super::{Faults, Protocol, SharedPhysics, lock, take_lines};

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

/// The virtual station's state.
#[derive(Debug, Clone)]
pub struct Ts15 {
    identity: Ts15Identity,
    atr_on: bool,
    lock_enabled: bool,
    fine_adjusted: bool,
    lock: LockStatus,
    /// Where the telescope points (the last reading taken while on the prism).
    pointing: StationAngles,
    /// The last distance, `None` until one was measured.
    distance_m: Option<f64>,
}

/// A reply: return code and values.
type Answer = (ReturnCode, Vec<Value>);

impl Ts15 {
    /// A station with `identity`, ATR and lock off, pointing at Hz = 0, V = 90°.
    pub fn new(identity: Ts15Identity) -> Self {
        Self {
            identity,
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

    fn angles(&self) -> [Value; 2] {
        [
            Value::Double(self.pointing.hz),
            Value::Double(self.pointing.v),
        ]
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
                self.track(physics);
                ok(self.angles().to_vec())
            }
            rpc::GetAngle1::NUMBER => {
                inc_mode(0)?;
                self.track(physics);
                let [hz, v] = self.angles();
                let face = i64::from(self.pointing.v > core::f64::consts::PI);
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
                    values.extend([Value::Double(2.4e-6), distance, Value::Long(0)]);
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
            Err(ParseError::ChecksumMismatch { .. }) => {
                return encode(ReturnCode::ComServerRxChecksum.code(), 0, None, false);
            }
            Err(_) => return encode(ReturnCode::ComCantDecodeRequest.code(), 0, None, false),
        };
        let tr_id = i32::from(request.tr_id.unwrap_or(0));
        match self.answer(&request, physics) {
            Ok((code, values)) => {
                encode_values(0, tr_id, code.code(), &values, request.has_checksum)
            }
            // An unknown RPC fails at the communication layer, without an RC.
            Err(ReturnCode::ComProcUnavailable) => encode(
                ReturnCode::ComProcUnavailable.code(),
                tr_id,
                None,
                request.has_checksum,
            ),
            Err(code) => encode_values(0, tr_id, code.code(), &[], request.has_checksum),
        }
    }
}

fn encode(rc_com: u16, tr_id: i32, rc: Option<u16>, checksum: bool) -> Option<String> {
    codec::encode_reply(rc_com, tr_id, rc, &[], checksum).ok()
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
    codec::encode_reply(rc_com, tr_id, Some(rc), values, checksum)
        .or_else(|_| {
            codec::encode_reply(
                rc_com,
                tr_id,
                Some(ReturnCode::InvalidResult.code()),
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
