//! The sensor's calibration record and its flash blob.
//!
//! [`SensorCalibration`] is everything the sensor needs to turn a spot and a tilt reading into an
//! attitude (\[G\] §2.2, DESIGN.md §3): the camera intrinsics (\[G\] Eqs. 1–3), `c_from_i`
//! (\[G\] Eq. 21), the standard deviations of the two vector observations that set the Wahba
//! weights (\[G\] Eq. 7, `p ∝ 1/σ²`), and the inclinometer's range (\[G\] Eq. 4's validity).
//! A value of this type is always valid: [`SensorCalibration::new`] checks every field, so
//! [`SensorCalibration::encode`] never writes a blob that [`SensorCalibration::decode`] refuses.
//!
//! # Flash blob, format version 1
//!
//! Fixed size ([`BLOB_LEN`] = 160 bytes), every number little-endian, `f64` as IEEE-754 binary64:
//!
//! | offset | size | field | unit |
//! |---:|---:|---|---|
//! | 0 | 4 | magic `b"TSCB"` (`54 53 43 42`) | |
//! | 4 | 2 | format version, `u16` = 1 | |
//! | 6 | 2 | total blob length, `u16` = 160 | bytes |
//! | 8 | 4 | sensor id, `u32` | |
//! | 12 | 48 | intrinsics `ax, ay, u0, v0, k1, k2`, 6 × `f64` | px, px, px, px, 1, 1 |
//! | 60 | 72 | `c_from_i`, 9 × `f64`, row-major (`m00 m01 m02 m10 …`) | |
//! | 132 | 8 | `sigma_beam`, `f64` | rad |
//! | 140 | 8 | `sigma_up`, `f64` | rad |
//! | 148 | 8 | `inclinometer_range`, `f64` (readings valid in ±range) | rad |
//! | 156 | 4 | CRC-32/ISO-HDLC of bytes 0..156, `u32` | |
//!
//! The CRC is the common "CRC-32" (zlib, Ethernet): reflected polynomial 0x04C11DB7, init and
//! final XOR 0xFFFF_FFFF, check value `CRC("123456789") = 0xCBF43926`.
//!
//! [`SensorCalibration::decode`] checks, in this order: the slice holds a header, the magic, the
//! version, the length field, the slice length, the CRC, then every field as
//! [`SensorCalibration::new`] does. A newer format version is refused before its length is
//! looked at, so a future layout of another size is reported as a version mismatch.
//!
//! The format version is a property of the blob, not of the record: a decoded record is always
//! the current version ([`FORMAT_VERSION`]); a record read from a host calibration file (serde
//! feature) carries its version in that file's own header.

use crc::{CRC_32_ISO_HDLC, Crc};
use nalgebra::Matrix3;

use crate::camera::Intrinsics;
use crate::inclinometer::Inclinometer;

/// The blob's first four bytes.
pub const MAGIC: [u8; 4] = *b"TSCB";
/// The blob format version this build writes and the only one it reads.
pub const FORMAT_VERSION: u16 = 1;
/// The blob's length in bytes (header, fields and CRC).
pub const BLOB_LEN: usize = 160;
/// Largest tolerated `|(RᵀR − I)ᵢⱼ|` for `c_from_i`. A rotation estimated on SO(3) and
/// stored as `f64` is orthonormal to ~1e-15; anything beyond 1e-9 is not a rotation matrix.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-9;

/// The blob's CRC: CRC-32/ISO-HDLC.
const BLOB_CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// Byte offsets of the blob's fields (see the module table).
mod offset {
    pub const MAGIC: usize = 0;
    pub const VERSION: usize = 4;
    pub const LENGTH: usize = 6;
    pub const HEADER_END: usize = 8;
    pub const SENSOR_ID: usize = 8;
    pub const INTRINSICS: usize = 12;
    pub const CAM_FROM_INCL: usize = 60;
    pub const SIGMA_BEAM: usize = 132;
    pub const SIGMA_UP: usize = 140;
    pub const INCLINOMETER_RANGE: usize = 148;
    pub const CRC: usize = 156;
}

/// Why a calibration record is invalid, whether built in code or read from a blob or a file.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// A field is NaN or infinite: the calibration that produced it diverged, or the storage
    /// holding it is corrupt.
    #[error("calibration field `{field}` is not finite")]
    NonFinite {
        /// The field's name, e.g. `"intrinsics.k1"` or `"c_from_i"`.
        field: &'static str,
    },
    /// `c_from_i` is not orthonormal: it was not estimated as a rotation, or was edited.
    #[error(
        "c_from_i is not orthonormal: max |RᵀR − I| = {max_deviation:e} > {ORTHONORMAL_TOLERANCE:e}"
    )]
    NotOrthonormal {
        /// The largest entry of `|RᵀR − I|`.
        max_deviation: f64,
    },
    /// `c_from_i` is orthonormal with determinant −1: a reflection. The camera and the
    /// inclinometer frames are both left-handed (DESIGN.md §2), so the rotation between them is
    /// proper; a reflection means a mirrored camera readout was not handled by the calibration.
    #[error("c_from_i is a reflection (det = {determinant}), not a proper rotation")]
    ImproperRotation {
        /// The matrix's determinant.
        determinant: f64,
    },
    /// A finite field outside its physical range: `intrinsics.ax`/`ay` and the sigmas must be
    /// positive, `inclinometer_range` in (0, π/2) (\[G\] Eq. 4 needs |η|, |μ| < 90°).
    #[error("calibration field `{field}` = {value} is outside its valid range")]
    OutOfRange {
        /// The field's name.
        field: &'static str,
        /// The offending value (in the field's unit: px or rad).
        value: f64,
    },
}

/// Why a flash blob was refused by [`SensorCalibration::decode`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BlobError {
    /// The slice has the wrong length: a short flash read or a truncated upload.
    #[error("calibration blob is {found} bytes long, expected {BLOB_LEN}")]
    Length {
        /// The slice's length.
        found: usize,
    },
    /// The first four bytes are not `TSCB`: erased flash (`FF FF FF FF`) or not a calibration.
    #[error("calibration blob magic is {found:02x?}, expected {MAGIC:02x?}")]
    BadMagic {
        /// The four bytes at offset 0.
        found: [u8; 4],
    },
    /// The blob was written by a build with another format version.
    #[error("calibration blob format version {found}, this build reads version {FORMAT_VERSION}")]
    UnsupportedVersion {
        /// The version at offset 4.
        found: u16,
    },
    /// The length field (offset 6) disagrees with the format's length: a corrupt header.
    #[error(
        "calibration blob length field says {found} bytes, version {FORMAT_VERSION} is {BLOB_LEN}"
    )]
    LengthField {
        /// The length field's value.
        found: u16,
    },
    /// The CRC at offset 156 does not match the bytes before it: corrupt flash or a transfer error.
    #[error("calibration blob CRC mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    BadCrc {
        /// The CRC stored in the blob.
        stored: u32,
        /// The CRC of bytes 0..156.
        computed: u32,
    },
    /// The blob is intact but the record it holds is invalid (written by a faulty tool).
    #[error("calibration blob holds an invalid record: {0}")]
    InvalidRecord(#[from] CalibrationError),
}

/// Standard deviations of the two vector observations, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ObservationSigmas {
    /// σ of the beam direction in the camera frame (spot noise over the focal length), rad.
    pub beam: f64,
    /// σ of the up vector in the camera frame (inclinometer noise), rad.
    pub up: f64,
}

/// The weights `p1` (beam) and `p2` (up) of the Wahba loss \[G\] Eq. 7, normalised so that
/// `beam + up = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WahbaWeights {
    /// `p1`, the weight of the beam pair (`t_v`, `c_v`).
    pub beam: f64,
    /// `p2`, the weight of the up pair (`t_g`, `c_g`).
    pub up: f64,
}

/// The sensor's calibration: what the on-sensor pipeline needs besides its measurements.
///
/// Built by the host's calibration (\[G\] §3) and stored in the sensor's flash as a blob
/// ([`encode`](Self::encode) / [`decode`](Self::decode), layout in the module docs). Every value
/// of this type passed [`new`](Self::new)'s checks.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(try_from = "serde_unchecked::SensorCalibration")
)]
pub struct SensorCalibration {
    sensor_id: u32,
    intrinsics: Intrinsics,
    c_from_i: Matrix3<f64>,
    sigmas: ObservationSigmas,
    inclinometer_range: f64,
}

impl SensorCalibration {
    /// Checks and builds a record.
    ///
    /// `c_from_i` maps vectors from the inclinometer frame into the camera frame
    /// (`c_g = c_from_i · i_g`, \[G\] Eq. 5) and must be a proper rotation to
    /// [`ORTHONORMAL_TOLERANCE`]; `inclinometer_range` is the half-range of both tilt axes, rad.
    pub fn new(
        sensor_id: u32,
        intrinsics: Intrinsics,
        c_from_i: Matrix3<f64>,
        sigmas: ObservationSigmas,
        inclinometer_range: f64,
    ) -> Result<Self, CalibrationError> {
        let named_scalars = [
            ("intrinsics.ax", intrinsics.ax),
            ("intrinsics.ay", intrinsics.ay),
            ("intrinsics.u0", intrinsics.u0),
            ("intrinsics.v0", intrinsics.v0),
            ("intrinsics.k1", intrinsics.k1),
            ("intrinsics.k2", intrinsics.k2),
            ("sigmas.beam", sigmas.beam),
            ("sigmas.up", sigmas.up),
            ("inclinometer_range", inclinometer_range),
        ];
        if let Some(&(field, _)) = named_scalars.iter().find(|(_, value)| !value.is_finite()) {
            return Err(CalibrationError::NonFinite { field });
        }
        if c_from_i.iter().any(|entry| !entry.is_finite()) {
            return Err(CalibrationError::NonFinite { field: "c_from_i" });
        }
        let must_be_positive = [
            ("intrinsics.ax", intrinsics.ax),
            ("intrinsics.ay", intrinsics.ay),
            ("sigmas.beam", sigmas.beam),
            ("sigmas.up", sigmas.up),
            ("inclinometer_range", inclinometer_range),
        ];
        if let Some(&(field, value)) = must_be_positive.iter().find(|(_, value)| *value <= 0.0) {
            return Err(CalibrationError::OutOfRange { field, value });
        }
        if inclinometer_range >= core::f64::consts::FRAC_PI_2 {
            return Err(CalibrationError::OutOfRange {
                field: "inclinometer_range",
                value: inclinometer_range,
            });
        }
        let max_deviation = (c_from_i.transpose() * c_from_i - Matrix3::identity()).amax();
        if max_deviation > ORTHONORMAL_TOLERANCE {
            return Err(CalibrationError::NotOrthonormal { max_deviation });
        }
        let determinant = c_from_i.determinant();
        if determinant < 0.0 {
            return Err(CalibrationError::ImproperRotation { determinant });
        }
        Ok(Self {
            sensor_id,
            intrinsics,
            c_from_i,
            sigmas,
            inclinometer_range,
        })
    }

    /// The sensor's serial number.
    pub fn sensor_id(&self) -> u32 {
        self.sensor_id
    }

    /// The camera intrinsics (\[G\] Eqs. 1–3).
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The rotation from the inclinometer frame to the camera frame (\[G\] Eq. 21).
    pub fn c_from_i(&self) -> &Matrix3<f64> {
        &self.c_from_i
    }

    /// The observation standard deviations, rad.
    pub fn sigmas(&self) -> ObservationSigmas {
        self.sigmas
    }

    /// The inclinometer's half-range on both axes, rad.
    pub fn inclinometer_range(&self) -> f64 {
        self.inclinometer_range
    }

    /// The inclinometer model with this sensor's range, for \[G\] Eq. 4.
    pub fn inclinometer(&self) -> Inclinometer {
        Inclinometer {
            range_rad: self.inclinometer_range,
        }
    }

    /// The Wahba weights from the observation variances, `pᵢ ∝ 1/σᵢ²` (DESIGN.md §3, Markley
    /// 1988: `aᵢ = σ_tot²/σᵢ²` with `1/σ_tot² = Σ 1/σⱼ²`), normalised to sum to one. Written as
    /// `p1 = σ_up² / (σ_beam² + σ_up²)`, which is finite for every valid record.
    pub fn wahba_weights(&self) -> WahbaWeights {
        let beam_var = self.sigmas.beam * self.sigmas.beam;
        let up_var = self.sigmas.up * self.sigmas.up;
        let total = beam_var + up_var;
        WahbaWeights {
            beam: up_var / total,
            up: beam_var / total,
        }
    }

    /// Writes the flash blob (layout in the module docs).
    pub fn encode(&self) -> [u8; BLOB_LEN] {
        let mut blob = [0u8; BLOB_LEN];
        blob[offset::MAGIC..offset::VERSION].copy_from_slice(&MAGIC);
        blob[offset::VERSION..offset::LENGTH].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        // BLOB_LEN = 160 fits a u16.
        blob[offset::LENGTH..offset::HEADER_END].copy_from_slice(&(BLOB_LEN as u16).to_le_bytes());
        blob[offset::SENSOR_ID..offset::INTRINSICS].copy_from_slice(&self.sensor_id.to_le_bytes());
        let Intrinsics {
            ax,
            ay,
            u0,
            v0,
            k1,
            k2,
        } = self.intrinsics;
        let row_major = self.c_from_i.transpose();
        let tail = [self.sigmas.beam, self.sigmas.up, self.inclinometer_range];
        let floats = [ax, ay, u0, v0, k1, k2]
            .into_iter()
            .chain(row_major.iter().copied())
            .chain(tail);
        for (chunk, value) in blob[offset::INTRINSICS..offset::CRC]
            .chunks_exact_mut(8)
            .zip(floats)
        {
            chunk.copy_from_slice(&value.to_le_bytes());
        }
        let crc = BLOB_CRC.checksum(&blob[..offset::CRC]);
        blob[offset::CRC..].copy_from_slice(&crc.to_le_bytes());
        blob
    }

    /// Reads and checks a flash blob (layout and order of the checks in the module docs).
    pub fn decode(bytes: &[u8]) -> Result<Self, BlobError> {
        let too_short = BlobError::Length { found: bytes.len() };
        let header = bytes.get(..offset::HEADER_END).ok_or(too_short)?;
        let magic = [header[0], header[1], header[2], header[3]];
        if magic != MAGIC {
            return Err(BlobError::BadMagic { found: magic });
        }
        let version = u16::from_le_bytes([header[offset::VERSION], header[offset::VERSION + 1]]);
        if version != FORMAT_VERSION {
            return Err(BlobError::UnsupportedVersion { found: version });
        }
        let length = u16::from_le_bytes([header[offset::LENGTH], header[offset::LENGTH + 1]]);
        if usize::from(length) != BLOB_LEN {
            return Err(BlobError::LengthField { found: length });
        }
        let blob: &[u8; BLOB_LEN] = bytes.try_into().map_err(|_| too_short)?;
        let stored = u32::from_le_bytes(bytes_at(blob, offset::CRC));
        let computed = BLOB_CRC.checksum(&blob[..offset::CRC]);
        if stored != computed {
            return Err(BlobError::BadCrc { stored, computed });
        }
        let float = |at: usize| f64::from_le_bytes(bytes_at(blob, at));
        let intrinsic = |i: usize| float(offset::INTRINSICS + 8 * i);
        let intrinsics = Intrinsics {
            ax: intrinsic(0),
            ay: intrinsic(1),
            u0: intrinsic(2),
            v0: intrinsic(3),
            k1: intrinsic(4),
            k2: intrinsic(5),
        };
        let c_from_i =
            Matrix3::from_row_iterator((0..9).map(|i| float(offset::CAM_FROM_INCL + 8 * i)));
        let sigmas = ObservationSigmas {
            beam: float(offset::SIGMA_BEAM),
            up: float(offset::SIGMA_UP),
        };
        Ok(Self::new(
            u32::from_le_bytes(bytes_at(blob, offset::SENSOR_ID)),
            intrinsics,
            c_from_i,
            sigmas,
            float(offset::INCLINOMETER_RANGE),
        )?)
    }
}

/// The `N` bytes at `at`. Every caller passes a field offset from the layout, so
/// `at + N ≤ BLOB_LEN` and the indexing cannot go out of bounds.
fn bytes_at<const N: usize>(blob: &[u8; BLOB_LEN], at: usize) -> [u8; N] {
    core::array::from_fn(|i| blob[at + i])
}

#[cfg(feature = "serde")]
mod serde_unchecked {
    //! The record as read from a file, before [`super::SensorCalibration::new`] checks it.
    use super::{CalibrationError, Intrinsics, Matrix3, ObservationSigmas};

    #[derive(Debug, serde::Deserialize)]
    pub struct SensorCalibration {
        sensor_id: u32,
        intrinsics: Intrinsics,
        c_from_i: Matrix3<f64>,
        sigmas: ObservationSigmas,
        inclinometer_range: f64,
    }

    impl TryFrom<SensorCalibration> for super::SensorCalibration {
        type Error = CalibrationError;
        fn try_from(record: SensorCalibration) -> Result<Self, CalibrationError> {
            Self::new(
                record.sensor_id,
                record.intrinsics,
                record.c_from_i,
                record.sigmas,
                record.inclinometer_range,
            )
        }
    }
}

#[cfg(test)]
mod tests;
