//! The GeoCOM RPCs the calibration bench uses, each a type with its number, its parameters and
//! the decoding of its reply values (TPS1200+ GeoCOM Reference Manual v1.50; parameter lists
//! cross-checked with GeoComPy and DMPACK). StationAngles are radians, distances metres, times ms.

use super::codec::{FieldError, Fields, Value};
use super::return_code::ReturnCode;
pub use tscal_core::station::StationAngles;

/// One GeoCOM remote procedure: how to encode its request and decode its reply.
pub trait Rpc {
    /// The RPC number on the wire.
    const NUMBER: u16;
    /// The manual's name, for messages.
    const NAME: &'static str;
    /// What a successful (or warning) reply decodes to.
    type Output;
    /// The request parameters in order.
    fn params(&self) -> Vec<Value>;
    /// Decodes the values after the return code. `warning` is the reply's warning code, if
    /// any (some warnings void part of the values, e.g. the distance).
    fn decode(values: &Fields, warning: Option<ReturnCode>) -> Result<Self::Output, FieldError>;
}

macro_rules! wire_enum {
    ($(#[$doc:meta])* $name:ident { $( $(#[$vdoc:meta])* $variant:ident = $code:literal, )* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $( $(#[$vdoc])* $variant, )*
        }

        impl $name {
            /// The wire number.
            pub fn code(self) -> i64 {
                match self { $( Self::$variant => $code, )* }
            }

            /// The value for a wire number, if it is one.
            pub fn from_code(code: i64) -> Option<Self> {
                match code { $( $code => Some(Self::$variant), )* _ => None }
            }

            /// Reads field `index` of a parameter or value list as this enum.
            pub fn from_field(values: &Fields, index: usize) -> Result<Self, FieldError> {
                Self::from_code(values.long(index)?).ok_or_else(|| FieldError::Invalid {
                    index,
                    expected: stringify!($name),
                    found: values.raw(index).unwrap_or_default().to_owned(),
                })
            }
        }
    };
}

wire_enum! {
    /// TMC_INCLINE_PRG: how the instrument obtains the inclination used to correct angles.
    IncMode {
        /// TMC_MEA_INC: measure the inclination now (slow, best).
        Measure = 0,
        /// TMC_AUTO_INC: let the instrument decide (measure or model).
        Auto = 1,
        /// TMC_PLANE_INC: use the inclination plane model.
        Plane = 2,
    }
}

wire_enum! {
    /// TMC_MEASURE_PRG: what `TMC_DoMeasure` starts or stops.
    MeasurePrg {
        /// TMC_STOP: stop the measurement program.
        Stop = 0,
        /// TMC_DEF_DIST: one default distance measurement.
        DefDist = 1,
        /// TMC_CLEAR: stop and clear the distance.
        Clear = 3,
        /// TMC_SIGNAL: signal-strength measurement.
        Signal = 4,
        /// TMC_DO_MEASURE: (re)start the measurement task.
        DoMeasure = 6,
        /// TMC_RTRK_DIST: distance tracking.
        RtrkDist = 8,
        /// TMC_RED_TRK_DIST: reflectorless tracking.
        RedTrkDist = 10,
        /// TMC_FREQUENCY: frequency measurement (test).
        Frequency = 11,
    }
}

wire_enum! {
    /// BAP_PRISMTYPE: the reflector, which sets the prism constant.
    PrismType {
        /// BAP_PRISM_ROUND: Leica round prism.
        Round = 0,
        /// BAP_PRISM_MINI: Leica mini prism.
        Mini = 1,
        /// BAP_PRISM_TAPE: reflector tape.
        Tape = 2,
        /// BAP_PRISM_360: Leica 360° prism.
        P360 = 3,
        /// BAP_PRISM_USER1 (not TPS1200).
        User1 = 4,
        /// BAP_PRISM_USER2 (not TPS1200).
        User2 = 5,
        /// BAP_PRISM_USER3 (not TPS1200).
        User3 = 6,
        /// BAP_PRISM_360_MINI: Leica mini 360° prism.
        Mini360 = 7,
        /// BAP_PRISM_MINI_ZERO: Leica mini zero prism.
        MiniZero = 8,
        /// BAP_PRISM_USER: user-defined prism.
        User = 9,
        /// BAP_PRISM_NDS_TAPE: HDS target.
        NdsTape = 10,
        /// BAP_PRISM_GRZ121: GRZ121 360° prism.
        Grz121 = 11,
        /// BAP_PRISM_MPR122: MPR122 360° prism.
        Mpr122 = 12,
    }
}

wire_enum! {
    /// MOT_LOCK_STATUS: whether the telescope is following the prism.
    LockStatus {
        /// MOT_LOCKED_OUT: not locked; the prism is lost or locking is off.
        LockedOut = 0,
        /// MOT_LOCKED_IN: locked on the prism and following it.
        LockedIn = 1,
        /// MOT_PREDICTION: the prism was lost a moment ago; the motors predict its path.
        Prediction = 2,
    }
}

wire_enum! {
    /// TMC_FACE: which telescope face the angles were taken in.
    Face {
        /// Face I (V < π).
        One = 0,
        /// Face II (V > π).
        Two = 1,
    }
}

wire_enum! {
    /// AUT_POSMODE: how precisely a positioning (or face change) ends.
    PosMode {
        /// AUT_NORMAL: uses the current compensator value (fast).
        Normal = 0,
        /// AUT_PRECISE: measures the inclination at the target (slow, exact).
        Precise = 1,
    }
}

wire_enum! {
    /// AUT_ATRMODE: whether a positioning ends on the angles or on the prism.
    AtrMode {
        /// AUT_POSITION: positions on the given (or mirrored) angles.
        Position = 0,
        /// AUT_TARGET: positions onto the prism with ATR (ATR must be on).
        Target = 1,
    }
}

/// GeoCOM or firmware version triple.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SwVersion {
    /// Release number.
    pub release: i64,
    /// Version number.
    pub version: i64,
    /// Subversion number.
    pub subversion: i64,
}

/// The full angle record of `TMC_GetAngle1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullAngle {
    /// The angles.
    pub angles: StationAngles,
    /// The instrument's estimate of the angle accuracy.
    pub angle_accuracy_rad: f64,
    /// The instrument time of the angle measurement.
    pub angle_time_ms: i64,
    /// Transversal tilt (across the line of sight).
    pub cross_incl_rad: f64,
    /// Longitudinal tilt (along the line of sight).
    pub length_incl_rad: f64,
    /// Accuracy of the inclination.
    pub incl_accuracy_rad: f64,
    /// The instrument time of the inclination measurement.
    pub incl_time_ms: i64,
    /// The telescope face.
    pub face: Face,
}

/// StationAngles plus slope distance (`TMC_GetSimpleMea`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimpleMeasurement {
    /// The angles.
    pub angles: StationAngles,
    /// Slope distance; `None` when the instrument said only the angles are valid
    /// (warnings 1285, 1288, 1289).
    pub slope_distance_m: Option<f64>,
}

/// Everything `TMC_GetFullMeas` returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullMeasurement {
    /// The angles.
    pub angles: StationAngles,
    /// The instrument's estimate of the angle accuracy.
    pub angle_accuracy_rad: f64,
    /// Transversal tilt.
    pub cross_incl_rad: f64,
    /// Longitudinal tilt.
    pub length_incl_rad: f64,
    /// Accuracy of the inclination.
    pub incl_accuracy_rad: f64,
    /// Slope distance; `None` when only the angles are valid (warnings 1285, 1288, 1289).
    pub slope_distance_m: Option<f64>,
    /// The instrument time of the distance measurement. The manual types it as a double, so
    /// a station may send `0.0` as well as `0`.
    pub dist_time_ms: f64,
}

/// True for the warnings that say the distance in the reply is not valid.
fn angles_only(warning: Option<ReturnCode>) -> bool {
    matches!(
        warning,
        Some(
            ReturnCode::TmcAngleOk
                | ReturnCode::TmcAngleNotFullCorr
                | ReturnCode::TmcAngleNoAccGuaranty
        )
    )
}

fn angles(values: &Fields, first: usize) -> Result<StationAngles, FieldError> {
    Ok(StationAngles {
        hz: values.double(first)?,
        v: values.double(first + 1)?,
    })
}

/// Implements [`Rpc`] for a request type whose reply carries no values.
macro_rules! unit_rpc {
    ($name:ident = $number:literal, $wire:literal, |$this:ident| $params:expr) => {
        impl Rpc for $name {
            const NUMBER: u16 = $number;
            const NAME: &'static str = $wire;
            type Output = ();
            fn params(&self) -> Vec<Value> {
                let $this = self;
                $params
            }
            fn decode(_: &Fields, _: Option<ReturnCode>) -> Result<(), FieldError> {
                Ok(())
            }
        }
    };
}

/// COM_NullProc (0): a link check that does nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NullProc;
unit_rpc!(NullProc = 0, "COM_NullProc", |_this| Vec::new());

/// TMC_DoMeasure (2008): start or stop the distance measurement program; fetch the result
/// with [`GetSimpleMea`] or [`GetFullMeas`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DoMeasure {
    /// What to start or stop.
    pub program: MeasurePrg,
    /// How to obtain the inclination.
    pub inc_mode: IncMode,
}
unit_rpc!(DoMeasure = 2008, "TMC_DoMeasure", |this| vec![
    Value::Long(this.program.code()),
    Value::Long(this.inc_mode.code())
]);

/// BAP_SetPrismType (17008): select the reflector (and so the prism constant).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetPrismType {
    /// The reflector.
    pub prism: PrismType,
}
unit_rpc!(SetPrismType = 17008, "BAP_SetPrismType", |this| vec![
    Value::Long(this.prism.code())
]);

/// AUS_SetUserAtrState (18005): switch automatic target recognition on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetUserAtrState {
    /// ATR on.
    pub on: bool,
}
unit_rpc!(SetUserAtrState = 18005, "AUS_SetUserAtrState", |this| vec![
    Value::Bool(this.on)
]);

/// AUS_SetUserLockState (18007): switch prism lock (tracking) on or off. ATR must be on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetUserLockState {
    /// Lock on.
    pub on: bool,
}
unit_rpc!(
    SetUserLockState = 18007,
    "AUS_SetUserLockState",
    |this| vec![Value::Bool(this.on)]
);

/// AUT_FineAdjust (9037): centre the telescope on the prism with ATR, searching within the
/// given window if it is not in the field of view (fixed 5 s timeout on the instrument).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FineAdjust {
    /// Horizontal search range.
    pub search_hz_rad: f64,
    /// Vertical search range.
    pub search_v_rad: f64,
}
unit_rpc!(FineAdjust = 9037, "AUT_FineAdjust", |this| vec![
    Value::Double(this.search_hz_rad),
    Value::Double(this.search_v_rad),
    Value::Bool(false)
]);

/// AUT_ChangeFace (9028): turn the telescope to the other face (Hz + π, V mirrored). With
/// [`AtrMode::Target`] the station ends on the prism again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChangeFace {
    /// How precisely the turn ends.
    pub pos_mode: PosMode,
    /// Whether it ends on the prism (ATR) or on the mirrored angles.
    pub atr_mode: AtrMode,
}
unit_rpc!(ChangeFace = 9028, "AUT_ChangeFace", |this| vec![
    Value::Long(this.pos_mode.code()),
    Value::Long(this.atr_mode.code()),
    Value::Bool(false)
]);

/// AUT_LockIn (9013): start following the prism. Lock must be enabled and a fine adjustment
/// done first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockIn;
unit_rpc!(LockIn = 9013, "AUT_LockIn", |_this| Vec::new());

/// Implements [`Rpc`] for a parameterless query whose values decode with `$decode`.
macro_rules! query_rpc {
    ($name:ident = $number:literal, $wire:literal, $output:ty, |$values:ident| $decode:expr) => {
        impl Rpc for $name {
            const NUMBER: u16 = $number;
            const NAME: &'static str = $wire;
            type Output = $output;
            fn params(&self) -> Vec<Value> {
                Vec::new()
            }
            fn decode($values: &Fields, _: Option<ReturnCode>) -> Result<$output, FieldError> {
                $decode
            }
        }
    };
}

/// CSV_GetInstrumentName (5004): the instrument's model name, e.g. `"TS15"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetInstrumentName;

query_rpc!(
    GetInstrumentName = 5004,
    "CSV_GetInstrumentName",
    String,
    |values| values.string(0)
);

/// CSV_GetInstrumentNo (5003): the instrument's serial number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetInstrumentNo;

query_rpc!(
    GetInstrumentNo = 5003,
    "CSV_GetInstrumentNo",
    i64,
    |values| values.long(0)
);

/// COM_GetSWVersion (110): the GeoCOM version the instrument speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetSwVersion;

query_rpc!(
    GetSwVersion = 110,
    "COM_GetSWVersion",
    SwVersion,
    |values| Ok(SwVersion {
        release: values.long(0)?,
        version: values.long(1)?,
        subversion: values.long(2)?,
    })
);

/// TMC_GetAngle1 (2003): angles with accuracy, inclination and face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetAngle1 {
    /// How to obtain the inclination.
    pub inc_mode: IncMode,
}

impl Rpc for GetAngle1 {
    const NUMBER: u16 = 2003;
    const NAME: &'static str = "TMC_GetAngle1";
    type Output = FullAngle;
    fn params(&self) -> Vec<Value> {
        vec![Value::Long(self.inc_mode.code())]
    }
    fn decode(values: &Fields, _: Option<ReturnCode>) -> Result<FullAngle, FieldError> {
        Ok(FullAngle {
            angles: angles(values, 0)?,
            angle_accuracy_rad: values.double(2)?,
            angle_time_ms: values.long(3)?,
            cross_incl_rad: values.double(4)?,
            length_incl_rad: values.double(5)?,
            incl_accuracy_rad: values.double(6)?,
            incl_time_ms: values.long(7)?,
            face: Face::from_field(values, 8)?,
        })
    }
}

/// TMC_GetAngle5 (2107): just Hz and V.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetAngle5 {
    /// How to obtain the inclination.
    pub inc_mode: IncMode,
}

impl Rpc for GetAngle5 {
    const NUMBER: u16 = 2107;
    const NAME: &'static str = "TMC_GetAngle5";
    type Output = StationAngles;
    fn params(&self) -> Vec<Value> {
        vec![Value::Long(self.inc_mode.code())]
    }
    fn decode(values: &Fields, _: Option<ReturnCode>) -> Result<StationAngles, FieldError> {
        angles(values, 0)
    }
}

/// TMC_GetSimpleMea (2108): angles and the last measured slope distance, waiting up to
/// `wait_ms` for the distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetSimpleMea {
    /// How long the instrument waits for the distance.
    pub wait_ms: i64,
    /// How to obtain the inclination.
    pub inc_mode: IncMode,
}

impl Rpc for GetSimpleMea {
    const NUMBER: u16 = 2108;
    const NAME: &'static str = "TMC_GetSimpleMea";
    type Output = SimpleMeasurement;
    fn params(&self) -> Vec<Value> {
        vec![Value::Long(self.wait_ms), Value::Long(self.inc_mode.code())]
    }
    fn decode(
        values: &Fields,
        warning: Option<ReturnCode>,
    ) -> Result<SimpleMeasurement, FieldError> {
        let slope_distance_m = values.double(2)?;
        Ok(SimpleMeasurement {
            angles: angles(values, 0)?,
            slope_distance_m: (!angles_only(warning)).then_some(slope_distance_m),
        })
    }
}

/// TMC_GetFullMeas (2167, TPS1200 and later): angles, inclination, distance and timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetFullMeas {
    /// How long the instrument waits for the distance.
    pub wait_ms: i64,
    /// How to obtain the inclination.
    pub inc_mode: IncMode,
}

impl Rpc for GetFullMeas {
    const NUMBER: u16 = 2167;
    const NAME: &'static str = "TMC_GetFullMeas";
    type Output = FullMeasurement;
    fn params(&self) -> Vec<Value> {
        vec![Value::Long(self.wait_ms), Value::Long(self.inc_mode.code())]
    }
    fn decode(values: &Fields, warning: Option<ReturnCode>) -> Result<FullMeasurement, FieldError> {
        let slope_distance_m = values.double(6)?;
        Ok(FullMeasurement {
            angles: angles(values, 0)?,
            angle_accuracy_rad: values.double(2)?,
            cross_incl_rad: values.double(3)?,
            length_incl_rad: values.double(4)?,
            incl_accuracy_rad: values.double(5)?,
            slope_distance_m: (!angles_only(warning)).then_some(slope_distance_m),
            dist_time_ms: values.double(7)?,
        })
    }
}

/// TMC_GetFace (2026): the telescope face the station is in now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetFace;

query_rpc!(GetFace = 2026, "TMC_GetFace", Face, |values| {
    Face::from_field(values, 0)
});

/// AUS_GetUserLockState (18008): whether prism lock is enabled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GetUserLockState;

query_rpc!(
    GetUserLockState = 18008,
    "AUS_GetUserLockState",
    bool,
    |values| values.bool(0)
);

/// MOT_ReadLockStatus (6021): whether the telescope is locked on the prism right now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadLockStatus;

query_rpc!(
    ReadLockStatus = 6021,
    "MOT_ReadLockStatus",
    LockStatus,
    |values| LockStatus::from_field(values, 0)
);
