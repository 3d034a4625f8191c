//! A calibration as a calibration file (the format is `tscal_dataset::calibration`), and the
//! bench link a file records.

use nalgebra::Matrix3;
use tscal_core::camera::Intrinsics;
use tscal_dataset::calibration::{
    BenchRecord, CALIBRATION_FORMAT, CALIBRATION_VERSION, CalibrationFile, FitSummary,
    MIN_OBSERVATION_SIGMA_RAD,
};
use tscal_dataset::{IntrinsicsRecord, RotationRows};

use super::calibrate::{Calibration, CalibrationParams};
use super::verify::BenchLink;

fn rotation_sigma_deg(covariance: &Matrix3<f64>) -> [f64; 3] {
    core::array::from_fn(|i| covariance[(i, i)].sqrt().to_degrees())
}

/// The file for a calibration of the dataset at `source`.
pub fn calibration_file(
    calibration: &Calibration,
    source: &str,
    sensor_id: u32,
) -> CalibrationFile {
    let p: &CalibrationParams = &calibration.params;
    let imaging = &calibration.imaging;
    let sd = &imaging.covariance.std_dev;
    let rotation_cov = |offset: usize| {
        Matrix3::from_fn(|j, k| imaging.covariance.matrix[(offset + j, offset + k)])
    };
    let mean_scale = 0.5 * (p.intrinsics.ax + p.intrinsics.ay);
    let used = imaging.residuals.iter().filter(|r| !r.rejected).count();
    CalibrationFile {
        format: CALIBRATION_FORMAT.to_owned(),
        version: CALIBRATION_VERSION,
        source: source.to_owned(),
        sensor_id,
        intrinsics: IntrinsicsRecord::from_intrinsics(&p.intrinsics),
        intrinsics_sigma: IntrinsicsRecord::from_intrinsics(&Intrinsics::from_array(
            core::array::from_fn(|i| sd[4 + i]),
        )),
        c_from_i: RotationRows::from_matrix(&p.c_from_i),
        c_from_i_sigma_deg: rotation_sigma_deg(&calibration.c_from_i_covariance),
        beam_sigma_rad: (imaging.covariance.s2.sqrt() / mean_scale).max(MIN_OBSERVATION_SIGMA_RAD),
        up_sigma_rad: calibration
            .inclinometer
            .rms_axis_rad
            .max(MIN_OBSERVATION_SIGMA_RAD),
        inclinometer_range_deg: calibration.inclinometer_range_rad.to_degrees(),
        bench: BenchRecord {
            c_from_r: RotationRows::from_matrix(&p.c_from_r),
            c_from_r_sigma_deg: rotation_sigma_deg(&rotation_cov(1)),
            i_from_r: RotationRows::from_matrix(&p.i_from_r),
            i_from_r_sigma_deg: rotation_sigma_deg(&calibration.inclinometer.covariance),
            phi_deg: p.phi_rad.to_degrees(),
            phi_sigma_deg: sd[0].to_degrees(),
            hz0_deg: p.hz0_rad.to_degrees(),
        },
        fit: FitSummary {
            spot_rms_px: imaging.rms_px,
            spot_rms_deg: imaging.rms_angle_rad.to_degrees(),
            inclinometer_rms_deg: calibration.inclinometer.rms_angle_rad.to_degrees(),
            imaging_positions_used: used,
            imaging_rejected: imaging
                .residuals
                .iter()
                .filter(|r| r.rejected)
                .map(|r| r.id.index)
                .collect(),
            inclinometer_positions: calibration.inclinometer.residuals.len(),
        },
    }
}

impl BenchLink {
    /// The bench link a calibration file records: `c_from_r` and θ₀ = φ − Hz₀ (DESIGN §5).
    pub fn of_file(file: &CalibrationFile) -> Self {
        Self {
            c_from_r: file.bench.c_from_r.to_matrix(),
            theta0_rad: (file.bench.phi_deg - file.bench.hz0_deg).to_radians(),
        }
    }
}
