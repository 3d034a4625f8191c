//! A calibration against a simulation's truth: every parameter's error in units of its own
//! reported σ (the acceptance criterion of DESIGN §5: "judge a calibration on its
//! parameters against their own standard deviations").

use nalgebra::Matrix3;
use tscal_dataset::SensorTruth;

use super::calibrate::Calibration;
use super::rotation::rotation_vector;

/// One parameter against the truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TruthLine {
    /// The parameter (as in the calibration report).
    pub name: String,
    /// estimate − truth, in the parameter's unit (px, 1, or degrees for angles; for a rotation
    /// the component of `log(estimate · truthᵀ)`).
    pub error: f64,
    /// The reported σ, same unit.
    pub sigma: f64,
    /// error / σ.
    pub error_in_sigma: f64,
}

/// The left rotation-vector error `log(estimate · truthᵀ)` in degrees, per axis.
fn rotation_error_deg(estimate: &Matrix3<f64>, truth: &Matrix3<f64>) -> [f64; 3] {
    let omega = rotation_vector(&(estimate * truth.transpose()));
    [omega.x, omega.y, omega.z].map(f64::to_degrees)
}

/// Every estimated parameter's error against `truth` with its σ: φ, `c_from_r`, the six
/// intrinsics, `i_from_r` and `c_from_i`.
pub fn parameter_errors(calibration: &Calibration, truth: &SensorTruth) -> Vec<TruthLine> {
    let p = &calibration.params;
    let sd = &calibration.imaging.covariance.std_dev;
    let sigma_deg = |cov: &Matrix3<f64>, i: usize| cov[(i, i)].sqrt().to_degrees();
    let mut out = Vec::new();
    let mut push = |name: String, error: f64, sigma: f64| {
        out.push(TruthLine {
            name,
            error,
            sigma,
            error_in_sigma: error / sigma,
        });
    };
    push(
        "phi".into(),
        p.phi_rad.to_degrees() - truth.beam_yaw_deg,
        sd[0].to_degrees(),
    );
    let axes = ["x", "y", "z"];
    let c_from_r_error = rotation_error_deg(&p.c_from_r, &truth.c_from_r());
    for (i, axis) in axes.iter().enumerate() {
        push(
            format!("c_from_r.w{axis}"),
            c_from_r_error[i],
            sd[1 + i].to_degrees(),
        );
    }
    let estimate = p.intrinsics.to_array();
    let true_intrinsics = truth.intrinsics().to_array();
    for (i, name) in ["ax", "ay", "u0", "v0", "k1", "k2"].iter().enumerate() {
        push((*name).into(), estimate[i] - true_intrinsics[i], sd[4 + i]);
    }
    let i_from_r_error = rotation_error_deg(&p.i_from_r, &truth.i_from_r.to_matrix());
    let c_from_i_error = rotation_error_deg(&p.c_from_i, &truth.c_from_i.to_matrix());
    for (i, axis) in axes.iter().enumerate() {
        push(
            format!("i_from_r.w{axis}"),
            i_from_r_error[i],
            sigma_deg(&calibration.inclinometer.covariance, i),
        );
    }
    for (i, axis) in axes.iter().enumerate() {
        push(
            format!("c_from_i.w{axis}"),
            c_from_i_error[i],
            sigma_deg(&calibration.c_from_i_covariance, i),
        );
    }
    out
}
