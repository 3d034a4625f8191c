//! The messages carried by link frames, in both directions.
//!
//! The order of every enum's variants and of every struct's fields is the wire format
//! (postcard writes a variant as its index and a struct as its fields in order): append, never
//! reorder or insert.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::bytes::ByteBuf;
use super::remote::{PixelShape, StationAnglesShape, TiltShape};
use super::status::{StatusCode, StatusFlags};
use crate::calibration::BLOB_LEN;
use crate::camera::Pixel;
use crate::inclinometer::Tilt;
use crate::station::StationAngles;

/// One frame's content: a sequence number and a message.
///
/// `seq` counts the frames one side sends, from 0 after start-up, wrapping at `u32::MAX`; each
/// direction has its own counter. The receiver counts gaps (lost frames) and uses the sensor's
/// replies' [`Status::reply_to`] to pair answers with requests.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame<M> {
    /// The sender's frame counter.
    pub seq: u32,
    /// The message.
    pub msg: M,
}

/// A frame from the sensor to the host.
pub type SensorFrame = Frame<SensorMessage>;
/// A frame from the host to the sensor.
pub type HostFrame = Frame<HostMessage>;

/// The calibration blob as carried by the link (see [`crate::calibration`] for its layout). It
/// is carried whole: at [`BLOB_LEN`] bytes it fits one frame, so an upload is atomic and needs
/// no chunking. A blob of another length still parses, so the sensor can answer
/// [`StatusCode::CalibrationBadLength`] instead of rejecting the frame.
pub type CalibrationBlob = ByteBuf<BLOB_LEN>;

/// Sensor → host.
///
/// About 1 KiB because of [`RawWindow`]'s inline pixels: without `alloc` there is no `Box`, and
/// a sensor builds one message at a time.
#[allow(
    clippy::large_enum_variant,
    reason = "no allocator to box the raw window"
)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SensorMessage {
    /// Wire tag 0: a measured spot and tilt, one per exposure.
    Observation(Observation),
    /// Wire tag 1: the attitude computed from an observation and a station reading.
    Attitude(Attitude),
    /// Wire tag 2: an answer to a host frame, or an error of the pipeline.
    Status(Status),
    /// Wire tag 3: the pixels around the spot, on request.
    RawWindow(RawWindow),
    /// Wire tag 4: the stored calibration blob, in answer to [`Command::ReadCalibration`].
    Calibration(CalibrationBlob),
}

/// Host → sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum HostMessage {
    /// Wire tag 0: the total station's angles to the sensor's prism.
    StationReading(StationReading),
    /// Wire tag 1: a new calibration blob to check and store; answered by a [`Status`]
    /// (`Ok` or the blob's `Calibration*` error code).
    CalibrationUpload(CalibrationBlob),
    /// Wire tag 2: a command.
    Command(Command),
}

/// A host command. The sensor answers each with a [`Status`] whose `reply_to` is the command
/// frame's `seq`, except where a variant says otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Command {
    /// Wire tag 0: answered by `Status { code: Ok }`.
    Ping,
    /// Wire tag 1: send an [`Observation`] (and, when calibrated, an [`Attitude`]) per exposure.
    StartStreaming,
    /// Wire tag 2: stop sending observations and attitudes.
    StopStreaming,
    /// Wire tag 3: answered by one [`RawWindow`] around the next spot, or by
    /// `Status { code: RawWindowUnavailable }`.
    RequestRawWindow,
    /// Wire tag 4: answered by [`SensorMessage::Calibration`] with the stored blob, or by
    /// `Status { code: CalibrationMissing }`.
    ReadCalibration,
    /// Wire tag 5: answered by `Status { code: Ok }`, then the sensor restarts (its `seq`
    /// starts again at 0).
    Reset,
}

/// The spot's position and the centroid's quality record, for one exposure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpotSummary {
    /// The centroid in distorted (as measured) image coordinates, px.
    #[serde(with = "PixelShape")]
    pub centroid: Pixel,
    /// Sum of the background-subtracted intensities in the window, counts.
    pub energy: f64,
    /// Brightest pixel value, counts.
    pub peak: u16,
    /// Number of saturated pixels in the window.
    pub saturated_px: u16,
    /// Width of the centroid window, px.
    pub window_width: u16,
    /// Height of the centroid window, px.
    pub window_height: u16,
}

/// One exposure's measurements. Sent only when the centroid succeeded; a refused frame is a
/// [`Status`] with the centroid's code instead.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The sensor's clock at mid-exposure, µs since start-up.
    pub t_us: u64,
    /// The spot.
    pub spot: SpotSummary,
    /// The inclinometer's reading (\[G\] Eq. 4), rad.
    #[serde(with = "TiltShape")]
    pub tilt: Tilt,
    /// The sensor's state.
    pub flags: StatusFlags,
}

/// `t_from_c` as a unit quaternion `q = w + x i + y j + z k`, scalar first.
///
/// Convention (Hamilton product, *active*, the same as nalgebra's `UnitQuaternion`): for a vector
/// `beam_in_c`, `beam_in_t = q ⊗ (0, beam_in_c) ⊗ q*`, i.e. the quaternion's matrix
/// ```text
/// | 1−2(y²+z²)   2(xy−wz)    2(xz+wy)  |
/// | 2(xy+wz)     1−2(x²+z²)  2(yz−wx)  |
/// | 2(xz−wy)     2(yz+wx)    1−2(x²+y²)|
/// ```
/// is the matrix `t_from_c`. Markley's attitude quaternion (JPL / Shuster) is the conjugate of
/// this one. The sign is fixed by `w ≥ 0`. The formula holds whatever the frames' handedness, as
/// long as both frames have the same one (DESIGN.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeQuaternion {
    /// Scalar part.
    pub w: f64,
    /// i component.
    pub x: f64,
    /// j component.
    pub y: f64,
    /// k component.
    pub z: f64,
}

impl AttitudeQuaternion {
    /// The quaternion of the rotation `t_from_c` (Shepperd's method through nalgebra), with
    /// `w ≥ 0`. Valid for a proper rotation matrix; the Wahba solvers return one.
    pub fn from_rotation(t_from_c: &Matrix3<f64>) -> Self {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*t_from_c));
        let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
        Self {
            w: sign * q.w,
            x: sign * q.i,
            y: sign * q.j,
            z: sign * q.k,
        }
    }

    /// The rotation matrix `t_from_c` (the matrix in the type's docs, exact for a unit
    /// quaternion; a non-unit one is used as received, without normalisation).
    pub fn to_rotation(&self) -> Matrix3<f64> {
        let Self { w, x, y, z } = *self;
        Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )
    }
}

/// How well the two observations determined the attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeQuality {
    /// Angle between `t_v` and `t_from_c · c_v`, rad.
    pub beam_residual: f64,
    /// Angle between `t_g` and `t_from_c · c_g`, rad.
    pub up_residual: f64,
    /// Angle between `c_v` and `c_g`, rad: near 0 or π the attitude is poorly determined
    /// about the common direction.
    pub beam_up_angle: f64,
}

/// The attitude of the sensor in the total station's frame for one observation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Attitude {
    /// The `t_us` of the observation it was computed from, µs.
    pub t_us: u64,
    /// The `seq` of the host frame whose [`StationReading`] gave `t_v`.
    pub station_seq: u32,
    /// `t_from_c` (convention in [`AttitudeQuaternion`]).
    pub t_from_c: AttitudeQuaternion,
    /// Yaw α of `t_from_c` in \[G\] Eq. 10's factorisation (DESIGN.md §2), rad.
    pub yaw: f64,
    /// Pitch β, rad.
    pub pitch: f64,
    /// Roll γ, rad.
    pub roll: f64,
    /// The Wahba loss at the solution (\[G\] Eq. 7, with the calibration's weights).
    pub wahba_loss: f64,
    /// The geometry's quality.
    pub quality: AttitudeQuality,
}

/// The sensor's answer to a host frame, or a spontaneous error report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The sensor's clock, µs since start-up.
    pub t_us: u64,
    /// What happened.
    pub code: StatusCode,
    /// The sensor's state.
    pub flags: StatusFlags,
    /// The `seq` of the host frame this answers; `None` for a pipeline error or another
    /// spontaneous report.
    pub reply_to: Option<u32>,
}

/// The total station's reading, forwarded by the host.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StationReading {
    /// The host's clock when the station answered, µs (the host's epoch; the sensor only logs it).
    pub t_us: u64,
    /// Hz and V (DESIGN.md §2), rad.
    #[serde(with = "StationAnglesShape")]
    pub angles: StationAngles,
}

/// The largest raw window side, px.
pub const MAX_WINDOW_SIDE: u8 = 32;
/// The largest raw window, px.
pub const MAX_WINDOW_PIXELS: usize = MAX_WINDOW_SIDE as usize * MAX_WINDOW_SIDE as usize;

/// Why a [`RawWindow`] cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RawWindowError {
    /// Width or height is 0 or above [`MAX_WINDOW_SIDE`].
    #[error("raw window of {width}×{height} px, sides must be 1..={MAX_WINDOW_SIDE}")]
    BadSize {
        /// Requested width, px.
        width: u8,
        /// Requested height, px.
        height: u8,
    },
    /// The pixel count is not width × height.
    #[error("raw window of {width}×{height} px given {pixels} pixels")]
    PixelCount {
        /// Width, px.
        width: u8,
        /// Height, px.
        height: u8,
        /// Pixels given.
        pixels: usize,
    },
}

/// A window of 8-bit pixels cut from the image around the spot, row-major, for the host to
/// display or record (a 16-bit sensor sends its 8 most significant bits).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawWindowParts")]
pub struct RawWindow {
    t_us: u64,
    origin_u: u16,
    origin_v: u16,
    width: u8,
    height: u8,
    pixels: ByteBuf<MAX_WINDOW_PIXELS>,
}

impl RawWindow {
    /// A window whose top-left pixel is at column `origin_u`, row `origin_v` of the image,
    /// exposed at `t_us` (µs, sensor clock); `pixels` holds `width × height` values row by row.
    pub fn new(
        t_us: u64,
        origin_u: u16,
        origin_v: u16,
        width: u8,
        height: u8,
        pixels: &[u8],
    ) -> Result<Self, RawWindowError> {
        let side_ok = |side: u8| (1..=MAX_WINDOW_SIDE).contains(&side);
        if !side_ok(width) || !side_ok(height) {
            return Err(RawWindowError::BadSize { width, height });
        }
        let pixel_count_error = RawWindowError::PixelCount {
            width,
            height,
            pixels: pixels.len(),
        };
        if pixels.len() != usize::from(width) * usize::from(height) {
            return Err(pixel_count_error);
        }
        Ok(Self {
            t_us,
            origin_u,
            origin_v,
            width,
            height,
            // Cannot fail: width × height ≤ MAX_WINDOW_PIXELS was checked above.
            pixels: ByteBuf::new(pixels).ok_or(pixel_count_error)?,
        })
    }

    /// The exposure time, µs since the sensor's start-up.
    pub fn t_us(&self) -> u64 {
        self.t_us
    }

    /// Column of the window's top-left pixel in the image, px.
    pub fn origin_u(&self) -> u16 {
        self.origin_u
    }

    /// Row of the window's top-left pixel in the image, px.
    pub fn origin_v(&self) -> u16 {
        self.origin_v
    }

    /// Width, px.
    pub fn width(&self) -> u8 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u8 {
        self.height
    }

    /// The `width × height` pixels, row-major.
    pub fn pixels(&self) -> &[u8] {
        self.pixels.as_slice()
    }
}

/// [`RawWindow`]'s wire fields before [`RawWindow::new`] checks them.
#[derive(Deserialize)]
struct RawWindowParts {
    t_us: u64,
    origin_u: u16,
    origin_v: u16,
    width: u8,
    height: u8,
    pixels: ByteBuf<MAX_WINDOW_PIXELS>,
}

impl TryFrom<RawWindowParts> for RawWindow {
    type Error = RawWindowError;
    fn try_from(parts: RawWindowParts) -> Result<Self, RawWindowError> {
        Self::new(
            parts.t_us,
            parts.origin_u,
            parts.origin_v,
            parts.width,
            parts.height,
            parts.pixels.as_slice(),
        )
    }
}
