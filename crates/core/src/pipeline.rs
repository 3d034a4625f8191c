//! The sensor's attitude in one call (\[G\] Eqs. 1–9): spot → beam in the camera frame, tilt →
//! up in the camera frame, station angles → beam in the station frame, then Wahba.
//!
//! ```text
//!  image window ──► centroid ──► unproject ──────► beam_in_c ──┐
//!  tilt (η, μ) ──► up_in_i ──► c_from_i ──────────► up_in_c ───┼─► Wahba ──► t_from_c
//!  station (Hz, V) ──► beam_in_t, up_in_t = [0, 0, 1] ─────────┘        ──► yaw/pitch/roll
//! ```
//!
//! Use [`Pipeline`] on the sensor: it is built once from the calibration (which precomputes
//! the distortion's inverse) and then called per frame, with no allocation. The closed-form
//! two-vector solver (Markley 2002) is the path used; [`crate::wahba::solve_svd`] gives the
//! same rotation to rounding and serves as its test oracle.

use nalgebra::{Matrix3, Vector3};

use crate::calibration::SensorCalibration;
use crate::camera::{Pixel, UnprojectError, Unprojector};
use crate::centroid::{CentroidConfig, CentroidError, ImageView, Spot, SpotQuality, find_spot};
use crate::inclinometer::{Inclinometer, InclinometerError, Tilt};
use crate::link::StatusCode;
use crate::station::{StationAngles, beam_in_t};
use crate::table::TableAngles;
use crate::wahba::{VectorObservation, WahbaError, solve_two};

/// Where the spot comes from: a centroid measured elsewhere, or an image window to measure.
#[derive(Debug, Clone, Copy)]
pub enum SpotInput<'a> {
    /// An already measured spot centre (distorted pixel coordinates).
    Centroid(Pixel),
    /// An 8-bit frame or a window of it.
    Image8 {
        /// The samples.
        view: ImageView<'a, u8>,
        /// The full frame's (column, row) of the view's first sample; (0, 0) for a whole frame.
        origin_px: (u32, u32),
    },
    /// A 16-bit frame (12-bit cameras) or a window of it.
    Image16 {
        /// The samples.
        view: ImageView<'a, u16>,
        /// The full frame's (column, row) of the view's first sample.
        origin_px: (u32, u32),
    },
}

/// One set of simultaneous measurements.
#[derive(Debug, Clone, Copy)]
pub struct Measurement<'a> {
    /// The laser spot.
    pub spot: SpotInput<'a>,
    /// The inclinometer reading.
    pub tilt: Tilt,
    /// The total station's angles to the prism (sent to the sensor over the link).
    pub station: StationAngles,
}

/// The attitude and how it was obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeResult {
    /// The camera's attitude in the station frame (\[G\] Eq. 6: `t_v = t_from_c · c_v`).
    pub t_from_c: Matrix3<f64>,
    /// Yaw, pitch, roll of `c_from_t = Rx(roll) Ry(pitch) Rz(yaw)`, the Eq. 10
    /// factorisation (see [`TableAngles::from_r_from_base`]).
    pub yaw_pitch_roll: TableAngles,
    /// Intermediate values and quality figures.
    pub quality: AttitudeQuality,
}

/// The intermediate values of one attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeQuality {
    /// The spot centre used, px.
    pub pixel: Pixel,
    /// The centroid's quality record, when the spot was measured from an image (its window is
    /// in the view's coordinates).
    pub spot: Option<SpotQuality>,
    /// The unit beam in the camera frame.
    pub beam_in_c: Vector3<f64>,
    /// The unit up vector in the camera frame.
    pub up_in_c: Vector3<f64>,
    /// The Wahba loss at the solution (weights normalised to sum to one); with perfect
    /// measurements it is zero, and `√(2·loss)` is of the order of the angular misfit in rad.
    pub wahba_loss: f64,
    /// The angle between the beam and the vertical in the camera frame, rad: the attitude is
    /// best determined near π/2 and undetermined at 0 or π.
    pub beam_to_up_rad: f64,
}

/// Why one measurement gave no attitude.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The spot could not be measured.
    #[error("spot: {0}")]
    Centroid(#[from] CentroidError),
    /// The spot is where the camera model cannot be inverted.
    #[error("camera: {0}")]
    Unproject(#[from] UnprojectError),
    /// The inclinometer reading is unusable.
    #[error("inclinometer: {0}")]
    Inclinometer(#[from] InclinometerError),
    /// The beam and the vertical give no attitude.
    #[error("attitude: {0}")]
    Wahba(#[from] WahbaError),
    /// A station angle is NaN or infinite, or V is outside [0, π].
    #[error("station angles are not finite or V is outside [0, π]")]
    InvalidStationAngles,
}

impl PipelineError {
    /// The link's status code for this failure (see [`StatusCode`]).
    pub fn status_code(&self) -> StatusCode {
        match *self {
            Self::Centroid(e) => e.into(),
            Self::Unproject(e) => e.into(),
            Self::Inclinometer(e) => e.into(),
            Self::Wahba(e) => e.into(),
            Self::InvalidStationAngles => StatusCode::StationInvalid,
        }
    }
}

/// The on-sensor attitude computation, prepared from a calibration.
#[derive(Debug, Clone, Copy)]
pub struct Pipeline {
    calibration: SensorCalibration,
    unprojector: Unprojector,
    inclinometer: Inclinometer,
    centroid: CentroidConfig,
}

impl Pipeline {
    /// Prepares the pipeline. Fails only if the calibration's intrinsics cannot be inverted at
    /// all (a valid [`SensorCalibration`] always can).
    pub fn new(
        calibration: &SensorCalibration,
        centroid: CentroidConfig,
    ) -> Result<Self, PipelineError> {
        Ok(Self {
            calibration: *calibration,
            unprojector: Unprojector::new(calibration.intrinsics())?,
            inclinometer: calibration.inclinometer(),
            centroid,
        })
    }

    /// The calibration the pipeline runs with.
    pub fn calibration(&self) -> &SensorCalibration {
        &self.calibration
    }

    /// The spot centre of a measurement: measured from the image, or passed through.
    pub fn spot(
        &self,
        spot: &SpotInput<'_>,
    ) -> Result<(Pixel, Option<SpotQuality>), PipelineError> {
        let in_frame = |s: Spot, (col, row): (u32, u32)| {
            let pixel = Pixel {
                u: s.pixel.u + f64::from(col),
                v: s.pixel.v + f64::from(row),
            };
            (pixel, Some(s.quality))
        };
        Ok(match *spot {
            SpotInput::Centroid(pixel) => (pixel, None),
            SpotInput::Image8 { view, origin_px } => {
                in_frame(find_spot(&view, &self.centroid)?, origin_px)
            }
            SpotInput::Image16 { view, origin_px } => {
                in_frame(find_spot(&view, &self.centroid)?, origin_px)
            }
        })
    }

    /// The attitude from one measurement (\[G\] Eqs. 1–9).
    pub fn attitude(&self, m: &Measurement<'_>) -> Result<AttitudeResult, PipelineError> {
        let station_ok = m.station.hz.is_finite()
            && m.station.v.is_finite()
            && (0.0..=core::f64::consts::PI).contains(&m.station.v);
        if !station_ok {
            return Err(PipelineError::InvalidStationAngles);
        }
        let (pixel, spot) = self.spot(&m.spot)?;
        let beam_in_c = self.unprojector.unproject(pixel)?;
        let up_in_c = self.calibration.c_from_i() * self.inclinometer.up_in_i(m.tilt)?;
        let weights = self.calibration.wahba_weights();
        let beam = VectorObservation {
            in_ref: beam_in_t(m.station),
            in_body: beam_in_c,
            weight: weights.beam,
        };
        let up = VectorObservation {
            in_ref: Vector3::new(0.0, 0.0, 1.0),
            in_body: up_in_c,
            weight: weights.up,
        };
        let solution = solve_two(&beam, &up)?;
        let t_from_c = solution.ref_from_body;
        Ok(AttitudeResult {
            t_from_c,
            yaw_pitch_roll: TableAngles::from_r_from_base(&t_from_c.transpose()),
            quality: AttitudeQuality {
                pixel,
                spot,
                beam_in_c,
                up_in_c,
                wahba_loss: solution.loss,
                beam_to_up_rad: libm::acos(beam_in_c.dot(&up_in_c).clamp(-1.0, 1.0)),
            },
        })
    }
}
