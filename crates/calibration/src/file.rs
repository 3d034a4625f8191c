//! A calibration as a calibration file (the format is `tscal_dataset::calibration`), and the
//! bench link a file records.

use nalgebra::Matrix3;
use tscal_core::camera::Intrinsics;
use tscal_dataset::calibration::{
    BenchRecord, CALIBRATION_FORMAT, CALIBRATION_VERSION, CalibrationFile, CovarianceRecord,
    FitSummary,
};
use tscal_dataset::{IntrinsicsRecord, RotationRows};

use super::accuracy::{PARAM_COUNT, PARAM_NAMES, ParamCovariance, SensorState};
use super::calibrate::{Calibration, CalibrationParams};
use super::verify::BenchLink;

fn rotation_sigma_deg(covariance: &Matrix3<f64>) -> [f64; 3] {
    core::array::from_fn(|i| covariance[(i, i)].sqrt().to_degrees())
}

/// The covariance record of [`Calibration::parameter_covariance`] ([`PARAM_NAMES`] order).
fn covariance_record(covariance: &ParamCovariance) -> CovarianceRecord {
    let sigma: Vec<f64> = (0..PARAM_COUNT)
        .map(|i| covariance[(i, i)].max(0.0).sqrt())
        .collect();
    let correlation = (0..PARAM_COUNT)
        .map(|i| {
            (0..PARAM_COUNT)
                .map(|j| {
                    let scale = sigma[i] * sigma[j];
                    if scale > 0.0 {
                        (covariance[(i, j)] / scale).clamp(-1.0, 1.0)
                    } else {
                        f64::from(u8::from(i == j))
                    }
                })
                .collect()
        })
        .collect();
    CovarianceRecord {
        names: PARAM_NAMES.iter().map(|n| (*n).to_owned()).collect(),
        sigma,
        correlation,
    }
}

/// The covariance a file records, if it has one of the [`PARAM_NAMES`] parameters.
pub fn file_covariance(file: &CalibrationFile) -> Option<ParamCovariance> {
    let record = file.covariance.as_ref()?;
    if record.names.iter().map(String::as_str).ne(PARAM_NAMES) {
        return None;
    }
    Some(ParamCovariance::from_fn(|i, j| {
        record.correlation[i][j] * record.sigma[i] * record.sigma[j]
    }))
}

/// The state the attitude depends on, as a file records it ([`SensorState`]).
pub fn file_sensor_state(file: &CalibrationFile) -> SensorState {
    SensorState {
        intrinsics: file.intrinsics.to_intrinsics(),
        c_from_r: file.bench.c_from_r.to_matrix(),
        i_from_r: file.bench.i_from_r.to_matrix(),
        phi_rad: file.bench.phi_deg.to_radians(),
        hz0_rad: file.bench.hz0_deg.to_radians(),
        sigmas: tscal_core::calibration::ObservationSigmas {
            beam: file.beam_sigma_rad,
            up: file.up_sigma_rad,
        },
        inclinometer_range_rad: file.inclinometer_range_deg.to_radians(),
    }
}

/// The file for a calibration of the dataset at `source` (its `provenance` is left for the
/// writer to fill in: [`super::provenance::provenance`]).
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
    let sigmas = calibration.observation_sigmas();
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
        beam_sigma_rad: sigmas.beam,
        up_sigma_rad: sigmas.up,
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
        provenance: None,
        verdict: Some(calibration.quality.record()),
        covariance: Some(covariance_record(&calibration.parameter_covariance)),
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
