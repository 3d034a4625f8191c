//! The imaging least-squares problem written out for an external solver: the observations as
//! the LM sees them (table rotation, beam deviation, spot), the closed-form start and the
//! tool's own solution, plus the inclinometer sweep's vector pairs. `bench/` reads it to run
//! `scipy.optimize.least_squares` on the identical model and data.
//!
//! JSON, `format = "tscal-imaging-problem"`, `version = 1`; angles in radians, pixels in px,
//! rotations row by row.

use serde::Serialize;
use tscal_core::table::up_in_r;
use tscal_dataset::RotationRows;

use super::beam::BeamCorrection;
use super::calibrate::{Calibration, CalibrationError, imaging_start};
use super::imaging::ImagingParams;
use super::run::CalibrationRun;

/// The `format` field.
pub const PROBLEM_FORMAT: &str = "tscal-imaging-problem";

/// One imaging position as the model uses it ([G] Eqs. 11–13).
#[derive(Debug, Serialize)]
pub struct ProblemPoint {
    /// `r_from_base` at the table's reading.
    pub r_from_base: RotationRows,
    /// `Hz − Hz₀`, rad.
    pub delta_hz_rad: f64,
    /// `90° − V`, rad.
    pub elevation_rad: f64,
    /// Measured spot, px.
    pub u_px: f64,
    /// Measured spot, px.
    pub v_px: f64,
}

/// A parameter state: φ (rad), `c_from_r`, intrinsics (ax, ay, u0, v0, k1, k2).
#[derive(Debug, Serialize)]
pub struct ProblemParams {
    /// Beam yaw φ, rad.
    pub phi_rad: f64,
    /// Camera mounting.
    pub c_from_r: RotationRows,
    /// ax, ay, u0, v0 (px), k1, k2.
    pub intrinsics: [f64; 6],
}

impl ProblemParams {
    fn new(p: &ImagingParams) -> Self {
        Self {
            phi_rad: p.phi,
            c_from_r: RotationRows::from_matrix(&p.c_from_r),
            intrinsics: p.intrinsics.to_array(),
        }
    }
}

/// One inclinometer position: the up vector in `r` ([G] Eq. 16) and as measured ([G] Eq. 4).
#[derive(Debug, Serialize)]
pub struct ProblemTilt {
    /// `r_g`.
    pub up_in_r: [f64; 3],
    /// `i_g`.
    pub up_in_incl: [f64; 3],
}

/// The whole file.
#[derive(Debug, Serialize)]
pub struct ProblemFile {
    /// Always [`PROBLEM_FORMAT`].
    pub format: &'static str,
    /// Always 1.
    pub version: u32,
    /// The imaging positions.
    pub points: Vec<ProblemPoint>,
    /// The closed-form start.
    pub start: ProblemParams,
    /// The tool's solution (plain least squares on every position).
    pub solution: ProblemParams,
    /// The tool's σ of the tangent coordinates `[φ, ω_x, ω_y, ω_z, ax, ay, u0, v0, k1, k2]`.
    pub solution_sigma: Vec<f64>,
    /// The tool's final cost `½ Σ r²` over the spot residuals in px (scipy's convention), px².
    pub solution_cost_px2: f64,
    /// The inclinometer sweep.
    pub inclinometer: Vec<ProblemTilt>,
}

/// The problem of `run` with the tool's `solution` (computed with every position kept).
pub fn problem_file(
    run: &CalibrationRun,
    solution: &Calibration,
) -> Result<ProblemFile, CalibrationError> {
    let (points, start) = imaging_start(run, BeamCorrection::FromStation)?;
    let instrument = tscal_core::inclinometer::Inclinometer {
        range_rad: run.design.inclinometer_range_rad,
    };
    let inclinometer = run
        .inclinometer
        .iter()
        .filter_map(|o| {
            let up_in_incl = instrument.up_in_i(o.tilt).ok()?;
            Some(ProblemTilt {
                up_in_r: up_in_r(o.table.beta, o.table.gamma).into(),
                up_in_incl: up_in_incl.into(),
            })
        })
        .collect();
    Ok(ProblemFile {
        format: PROBLEM_FORMAT,
        version: 1,
        points: points
            .iter()
            .map(|p| ProblemPoint {
                r_from_base: RotationRows::from_matrix(&p.r_from_base),
                delta_hz_rad: p.deviation.delta_hz,
                elevation_rad: p.deviation.elevation,
                u_px: p.spot.u,
                v_px: p.spot.v,
            })
            .collect(),
        start: ProblemParams::new(&start.params),
        solution: ProblemParams::new(&solution.imaging.params),
        solution_sigma: solution.imaging.covariance.std_dev.clone(),
        solution_cost_px2: 0.5
            * solution
                .imaging
                .residuals
                .iter()
                .map(|r| r.du_px * r.du_px + r.dv_px * r.dv_px)
                .sum::<f64>(),
        inclinometer,
    })
}
