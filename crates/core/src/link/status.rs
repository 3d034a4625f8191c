//! The sensor's status codes and flags, as carried by [`Status`](super::Status) frames.

use core::fmt;

use serde::de::Unexpected;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::LinkError;
use crate::calibration::{BlobError, CalibrationError};
use crate::camera::UnprojectError;
use crate::centroid::CentroidError;
use crate::inclinometer::InclinometerError;
use crate::wahba::WahbaError;

/// What went wrong (or `Ok`), one code per failure class of the core and the firmware.
///
/// On the wire the code is the `u16` below (postcard varint), stable across versions: codes are
/// only ever added. The high byte is the class (0x01 centroid, 0x02 inclinometer, 0x03 camera,
/// 0x04 Wahba, 0x05 station reading, 0x06 calibration blob, 0x07 link). A frame carrying a code
/// this build does not know is rejected as [`LinkError::Malformed`].
///
/// Each variant names the core error it stands for; the `From` impls below are the mapping
/// (centroid, inclinometer, camera, Wahba, calibration and link errors), and the pipeline's
/// `PipelineError::status_code` goes through them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
#[non_exhaustive]
pub enum StatusCode {
    /// No error; the answer to a ping or an accepted command.
    Ok = 0x0000,
    /// No spot above the threshold (`CentroidError::NoSpot`): beam blocked or off the sensor.
    CentroidNoSpot = 0x0101,
    /// More than one spot (`CentroidError::TwoSpots`): a reflection or stray light.
    CentroidMultipleSpots = 0x0102,
    /// Too many saturated pixels (`CentroidError::Saturated`): exposure too long.
    CentroidSaturated = 0x0103,
    /// The spot's window is cut by the image border (`CentroidError::WindowClipped`).
    CentroidWindowAtBorder = 0x0104,
    /// The image buffer or the centroid's configuration is inconsistent (`CentroidError::ZeroSize`,
    /// `StrideTooSmall`, `SliceTooShort`, `InvalidConfig`, `ImageSmallerThanWindow`): a firmware
    /// bug, not a measurement.
    CentroidInvalidImage = 0x0105,
    /// The spot reaches the window's background ring (`CentroidError::SpotLargerThanWindow`):
    /// defocused, or the window is too small for it.
    CentroidSpotLargerThanWindow = 0x0106,
    /// A tilt reading outside the inclinometer's range (`InclinometerError::OutOfRange`).
    InclinometerOutOfRange = 0x0201,
    /// `sin²η + sin²μ > 1`: no attitude gives these readings (`InclinometerError::Inconsistent`).
    InclinometerInconsistent = 0x0202,
    /// A non-finite tilt reading (`InclinometerError::NotFinite`).
    InclinometerNotFinite = 0x0203,
    /// The inclinometer did not answer or failed its own CRC (firmware's SPI driver).
    InclinometerReadFailed = 0x0204,
    /// The up vector is below the inclinometer's xy plane (`InclinometerError::UpsideDown`).
    InclinometerUpsideDown = 0x0205,
    /// The spot lies outside the region where the distortion can be inverted
    /// (`UnprojectError::OutsideInvertibleRadius`).
    UnprojectOutsideRadius = 0x0301,
    /// The intrinsics make the camera model meaningless (`UnprojectError::InvalidIntrinsics`).
    UnprojectInvalidIntrinsics = 0x0302,
    /// A non-finite pixel or beam in the camera model (`UnprojectError::NotFinite`).
    UnprojectNotFinite = 0x0303,
    /// The beam and up vectors are parallel in the camera or station frame, so the attitude is
    /// undetermined (`WahbaError::ParallelObservations`).
    WahbaParallel = 0x0401,
    /// A zero or non-finite vector, a weight that is not positive and finite, or fewer than two
    /// observations (`WahbaError::DegenerateVector`, `InvalidWeight`, `TooFewObservations`).
    WahbaDegenerate = 0x0402,
    /// The 3 × 3 SVD did not converge (`WahbaError::SvdFailed`).
    WahbaSvdFailed = 0x0403,
    /// No station reading has been received since start-up: no beam vector `t_v`.
    StationNoReading = 0x0501,
    /// A station reading with non-finite angles or V outside [0, π] (checked by the firmware
    /// before [`beam_in_t`](crate::station::beam_in_t)).
    StationInvalid = 0x0502,
    /// No valid calibration is stored: the sensor streams observations, not attitudes.
    CalibrationMissing = 0x0601,
    /// The blob has the wrong length ([`BlobError::Length`] or [`BlobError::LengthField`]).
    CalibrationBadLength = 0x0602,
    /// The blob's magic is wrong ([`BlobError::BadMagic`]): erased flash or not a blob.
    CalibrationBadMagic = 0x0603,
    /// The blob's format version is not this firmware's ([`BlobError::UnsupportedVersion`]).
    CalibrationBadVersion = 0x0604,
    /// The blob's CRC does not match ([`BlobError::BadCrc`]).
    CalibrationBadCrc = 0x0605,
    /// The blob holds a non-finite field ([`CalibrationError::NonFinite`]).
    CalibrationNonFinite = 0x0606,
    /// The blob's `c_from_i` is not a proper rotation ([`CalibrationError::NotOrthonormal`],
    /// [`CalibrationError::ImproperRotation`]).
    CalibrationNotOrthonormal = 0x0607,
    /// A blob field is outside its physical range ([`CalibrationError::OutOfRange`]).
    CalibrationOutOfRange = 0x0608,
    /// A host frame passed its CRC but is not a message this firmware knows
    /// ([`LinkError::Malformed`]): an unknown command or a newer host.
    UnknownMessage = 0x0701,
    /// A host frame failed its CRC or was too short to hold one ([`LinkError::Crc`],
    /// [`LinkError::TooShort`]): line noise.
    LinkCrc = 0x0702,
    /// A host frame was not valid COBS ([`LinkError::Cobs`]).
    LinkCobs = 0x0703,
    /// A host frame was longer than the sensor's buffer ([`LinkError::Oversize`]).
    LinkOversize = 0x0704,
    /// A raw window was requested but there is no image with a spot to cut it from.
    RawWindowUnavailable = 0x0705,
}

impl StatusCode {
    /// Every code, in wire order.
    pub const ALL: [StatusCode; 33] = [
        Self::Ok,
        Self::CentroidNoSpot,
        Self::CentroidMultipleSpots,
        Self::CentroidSaturated,
        Self::CentroidWindowAtBorder,
        Self::CentroidInvalidImage,
        Self::CentroidSpotLargerThanWindow,
        Self::InclinometerOutOfRange,
        Self::InclinometerInconsistent,
        Self::InclinometerNotFinite,
        Self::InclinometerReadFailed,
        Self::InclinometerUpsideDown,
        Self::UnprojectOutsideRadius,
        Self::UnprojectInvalidIntrinsics,
        Self::UnprojectNotFinite,
        Self::WahbaParallel,
        Self::WahbaDegenerate,
        Self::WahbaSvdFailed,
        Self::StationNoReading,
        Self::StationInvalid,
        Self::CalibrationMissing,
        Self::CalibrationBadLength,
        Self::CalibrationBadMagic,
        Self::CalibrationBadVersion,
        Self::CalibrationBadCrc,
        Self::CalibrationNonFinite,
        Self::CalibrationNotOrthonormal,
        Self::CalibrationOutOfRange,
        Self::UnknownMessage,
        Self::LinkCrc,
        Self::LinkCobs,
        Self::LinkOversize,
        Self::RawWindowUnavailable,
    ];

    /// The code's wire value.
    pub const fn code(self) -> u16 {
        self as u16
    }

    /// The code with wire value `code`, if this build knows it.
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|known| known.code() == code)
    }
}

impl fmt::Display for StatusCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self:?} ({:#06x})", self.code())
    }
}

impl Serialize for StatusCode {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u16(self.code())
    }
}

impl<'de> Deserialize<'de> for StatusCode {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let code = u16::deserialize(deserializer)?;
        Self::from_code(code).ok_or_else(|| {
            serde::de::Error::invalid_value(
                Unexpected::Unsigned(code.into()),
                &"a status code known to this build",
            )
        })
    }
}

impl From<CentroidError> for StatusCode {
    fn from(error: CentroidError) -> Self {
        match error {
            CentroidError::NoSpot { .. } => Self::CentroidNoSpot,
            CentroidError::TwoSpots { .. } => Self::CentroidMultipleSpots,
            CentroidError::Saturated { .. } => Self::CentroidSaturated,
            CentroidError::WindowClipped { .. } => Self::CentroidWindowAtBorder,
            CentroidError::SpotLargerThanWindow { .. } => Self::CentroidSpotLargerThanWindow,
            CentroidError::ZeroSize { .. }
            | CentroidError::StrideTooSmall { .. }
            | CentroidError::SliceTooShort { .. }
            | CentroidError::InvalidConfig { .. }
            | CentroidError::ImageSmallerThanWindow { .. } => Self::CentroidInvalidImage,
        }
    }
}

impl From<InclinometerError> for StatusCode {
    fn from(error: InclinometerError) -> Self {
        match error {
            InclinometerError::OutOfRange { .. } => Self::InclinometerOutOfRange,
            InclinometerError::NotFinite { .. } => Self::InclinometerNotFinite,
            InclinometerError::Inconsistent => Self::InclinometerInconsistent,
            InclinometerError::UpsideDown => Self::InclinometerUpsideDown,
        }
    }
}

impl From<UnprojectError> for StatusCode {
    fn from(error: UnprojectError) -> Self {
        match error {
            UnprojectError::OutsideInvertibleRadius { .. } => Self::UnprojectOutsideRadius,
            UnprojectError::NotFinite => Self::UnprojectNotFinite,
            UnprojectError::InvalidIntrinsics => Self::UnprojectInvalidIntrinsics,
        }
    }
}

impl From<WahbaError> for StatusCode {
    fn from(error: WahbaError) -> Self {
        match error {
            WahbaError::ParallelObservations => Self::WahbaParallel,
            WahbaError::TooFewObservations { .. }
            | WahbaError::DegenerateVector { .. }
            | WahbaError::InvalidWeight { .. } => Self::WahbaDegenerate,
            WahbaError::SvdFailed => Self::WahbaSvdFailed,
        }
    }
}

impl From<CalibrationError> for StatusCode {
    fn from(error: CalibrationError) -> Self {
        match error {
            CalibrationError::NonFinite { .. } => Self::CalibrationNonFinite,
            CalibrationError::NotOrthonormal { .. } | CalibrationError::ImproperRotation { .. } => {
                Self::CalibrationNotOrthonormal
            }
            CalibrationError::OutOfRange { .. } => Self::CalibrationOutOfRange,
        }
    }
}

impl From<BlobError> for StatusCode {
    fn from(error: BlobError) -> Self {
        match error {
            BlobError::Length { .. } | BlobError::LengthField { .. } => Self::CalibrationBadLength,
            BlobError::BadMagic { .. } => Self::CalibrationBadMagic,
            BlobError::UnsupportedVersion { .. } => Self::CalibrationBadVersion,
            BlobError::BadCrc { .. } => Self::CalibrationBadCrc,
            BlobError::InvalidRecord(record) => record.into(),
        }
    }
}

impl From<LinkError> for StatusCode {
    /// The code the sensor reports for a host frame its decoder rejected. The encoder's errors
    /// (`MessageTooLarge`, `BufferTooSmall`) are firmware bugs, reported as `LinkOversize`.
    fn from(error: LinkError) -> Self {
        match error {
            LinkError::Malformed { .. } => Self::UnknownMessage,
            LinkError::Crc { .. } | LinkError::TooShort { .. } => Self::LinkCrc,
            LinkError::Cobs => Self::LinkCobs,
            LinkError::Oversize | LinkError::MessageTooLarge | LinkError::BufferTooSmall { .. } => {
                Self::LinkOversize
            }
        }
    }
}

/// Sensor state bits carried by observations and status frames. Unknown bits are kept as
/// received, so a host can log them even when it does not know their meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct StatusFlags(u16);

impl StatusFlags {
    /// A valid calibration is loaded; without it the sensor sends no attitudes.
    pub const CALIBRATED: Self = Self(1 << 0);
    /// Observations (and attitudes, when calibrated) are being streamed.
    pub const STREAMING: Self = Self(1 << 1);
    /// No station reading arrived since the previous observation: an attitude computed now
    /// uses the older reading named by its `station_seq`.
    pub const STATION_STALE: Self = Self(1 << 2);
    /// Some spot pixels are saturated, fewer than the centroid's refusal threshold.
    pub const SPOT_PARTLY_SATURATED: Self = Self(1 << 3);
    /// The sensor's decoder rejected a host frame since the previous status frame.
    pub const HOST_FRAME_REJECTED: Self = Self(1 << 4);

    /// No bit set.
    pub const fn empty() -> Self {
        Self(0)
    }

    /// The flags with the raw bits `bits`, known or not.
    pub const fn from_bits(bits: u16) -> Self {
        Self(bits)
    }

    /// The raw bits.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Every bit of `other` is set in `self`.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// The bits of both.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }
}
