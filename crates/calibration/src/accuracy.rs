//! The attitude accuracy a calibration gives: its covariance and the instruments' stated noise
//! propagated to yaw, pitch and roll ([G] §4, DESIGN §5), to first order.
//!
//! At one pose the sensor's deviation from the table, `d = angles(link(θ), attitude(θ, o)) − table(o)`
//! ([G] Eqs. 5–10 with DESIGN §5's link), depends on the calibrated parameters θ (13 tangent
//! coordinates: φ, `c_from_r`'s left rotation vector, the six intrinsics, `i_from_r`'s left
//! rotation vector; [`PARAM_NAMES`]) and on the pose's readings o (spot u, v; tilt η, μ;
//! station Hz, V; table α, β, γ). Linearised, `d ≈ A δθ + B δo` with `A`, `B` by central
//! differences of the sensor's own computation, so
//! - the **noise floor** at the pose is `B Σₒ Bᵀ` (a perfect calibration, the stated noise);
//! - the **calibration's part** is `A Σθ Aᵀ`, common to every pose;
//! - the deviation's covariance is their sum.
//!
//! [`predict`] states the per-angle σ over a set of poses (for a calibration over its sweeps'
//! working range, [`working_range`]; for a planned bench, over the plan's); [`judge`] turns the
//! same model into the distribution of a verification's mean |dev| and max |dev| per angle (by
//! drawing from it: the positions share the calibration's error, so neither statistic has a
//! closed form) and compares the measured ones with their upper quantiles.

use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::Serialize;
use tscal_core::calibration::{ObservationSigmas, SensorCalibration as CoreCalibration};
use tscal_core::camera::Intrinsics;
use tscal_core::inclinometer::tilt_from_up;
use tscal_core::so3;
use tscal_core::station::angles_from_beam;
use tscal_core::table::{TableAngles, r_from_base, rz, up_in_r};

use super::beam::{BeamDeviation, wrap_angle};
use super::run::{PositionId, StatedAccuracy, Sweep, VerificationObservation, sigma_divisor};
use super::verify::{BenchLink, VerifyError, attitude, table_angles};

/// Number of calibrated parameters the attitude depends on.
pub const PARAM_COUNT: usize = 13;

/// Their names, with units, in tangent order (the calibration file's covariance uses them).
pub const PARAM_NAMES: [&str; PARAM_COUNT] = [
    "phi_rad",
    "c_from_r.wx_rad",
    "c_from_r.wy_rad",
    "c_from_r.wz_rad",
    "ax_px",
    "ay_px",
    "u0_px",
    "v0_px",
    "k1",
    "k2",
    "i_from_r.wx_rad",
    "i_from_r.wy_rad",
    "i_from_r.wz_rad",
];

/// Covariance of the [`PARAM_NAMES`] coordinates.
pub type ParamCovariance = SMatrix<f64, PARAM_COUNT, PARAM_COUNT>;

/// What a sensor's attitude on the bench depends on: the calibrated parameters and the
/// sensor's fixed settings (Wahba weights, inclinometer range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorState {
    /// Camera intrinsics ([G] Eqs. 1–3).
    pub intrinsics: Intrinsics,
    /// The camera's mounting on the table's internal frame.
    pub c_from_r: Matrix3<f64>,
    /// The inclinometer's mounting (`c_from_i = c_from_r · i_from_rᵀ`, [G] Eq. 21).
    pub i_from_r: Matrix3<f64>,
    /// The beam's yaw in `base` at the default pose, rad.
    pub phi_rad: f64,
    /// The station's Hz at the default pose, rad.
    pub hz0_rad: f64,
    /// The sensor's observation σ (its Wahba weights).
    pub sigmas: ObservationSigmas,
    /// The inclinometer's range, rad.
    pub inclinometer_range_rad: f64,
}

impl SensorState {
    /// The state moved by a tangent step (order [`PARAM_NAMES`]).
    fn retract(&self, delta: &[f64; PARAM_COUNT]) -> Self {
        let mut intrinsics = self.intrinsics.to_array();
        for (p, d) in intrinsics.iter_mut().zip(&delta[4..10]) {
            *p += d;
        }
        Self {
            intrinsics: Intrinsics::from_array(intrinsics),
            c_from_r: so3::exp(&Vector3::new(delta[1], delta[2], delta[3])) * self.c_from_r,
            i_from_r: so3::exp(&Vector3::new(delta[10], delta[11], delta[12])) * self.i_from_r,
            phi_rad: self.phi_rad + delta[0],
            ..*self
        }
    }

    fn core(&self) -> Result<CoreCalibration, VerifyError> {
        Ok(CoreCalibration::new(
            0,
            self.intrinsics,
            self.c_from_r * self.i_from_r.transpose(),
            self.sigmas,
            self.inclinometer_range_rad,
        )?)
    }

    fn link(&self) -> BenchLink {
        BenchLink {
            c_from_r: self.c_from_r,
            theta0_rad: self.phi_rad - self.hz0_rad,
        }
    }

    /// The deviation (yaw, pitch, roll) from the table at one position, rad.
    fn deviation(&self, obs: &VerificationObservation) -> Result<Vector3<f64>, VerifyError> {
        let measured = table_angles(&self.link(), &attitude(&self.core()?, obs)?);
        Ok(Vector3::new(
            wrap_angle(measured.alpha - obs.table.alpha),
            wrap_angle(measured.beta - obs.table.beta),
            wrap_angle(measured.gamma - obs.table.gamma),
        ))
    }

    /// What the sensor and the station would read at `table` on the calibration's bench
    /// (the beam as at the default pose: the prism's lever arm moves it by milliradians, which
    /// changes the propagated σ by nothing that matters). `None` when the spot would miss the
    /// image or the tilt the inclinometer's range.
    pub fn observation_at(
        &self,
        table: TableAngles,
        width_px: u32,
        height_px: u32,
    ) -> Option<VerificationObservation> {
        let beam_in_base = BeamDeviation {
            delta_hz: 0.0,
            elevation: 0.0,
        }
        .beam_in_base(self.phi_rad);
        let station = angles_from_beam(&(rz(self.phi_rad - self.hz0_rad) * beam_in_base)).ok()?;
        let spot = self
            .intrinsics
            .project(&(self.c_from_r * r_from_base(&table) * beam_in_base))
            .ok()?;
        let on_image = |x: f64, n: u32| (0.0..=f64::from(n) - 1.0).contains(&x);
        let tilt = tilt_from_up(&(self.i_from_r * up_in_r(table.beta, table.gamma))).ok()?;
        let in_range = tilt.eta.abs().max(tilt.mu.abs()) <= self.inclinometer_range_rad;
        (on_image(spot.u, width_px) && on_image(spot.v, height_px) && in_range).then_some(
            VerificationObservation {
                id: PositionId {
                    sweep: Sweep::Verification,
                    index: 0,
                },
                table,
                samples: 1,
                station,
                spot,
                tilt,
            },
        )
    }
}

/// Central-difference steps of the parameters (radians, px, 1): small against their σ, large
/// against rounding.
const PARAM_STEPS: [f64; PARAM_COUNT] = [
    1e-7, 1e-7, 1e-7, 1e-7, 1e-4, 1e-4, 1e-4, 1e-4, 1e-7, 1e-7, 1e-7, 1e-7, 1e-7,
];
/// Central-difference steps of the readings: spot px, then radians.
const SPOT_STEP_PX: f64 = 1e-4;
const ANGLE_STEP_RAD: f64 = 1e-8;

/// A change of one reading of an observation by a step.
pub(crate) type Perturbation<T> = fn(&mut T, f64);

/// One position's linearisation: `d ≈ A δθ + noise` with the noise's covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearised {
    /// ∂d/∂θ, rad per tangent unit.
    pub d_dev_d_param: SMatrix<f64, 3, PARAM_COUNT>,
    /// `B Σₒ Bᵀ`: the deviation's covariance from the position's own readings, rad².
    pub noise: Matrix3<f64>,
}

/// The linearisation of the deviation at `obs` (see the module's doc), with the position's
/// reading σ: the stated per-reading σ over √samples.
pub fn linearise(
    state: &SensorState,
    obs: &VerificationObservation,
    accuracy: &StatedAccuracy,
) -> Result<Linearised, VerifyError> {
    let mut d_dev_d_param = SMatrix::<f64, 3, PARAM_COUNT>::zeros();
    for (k, step) in PARAM_STEPS.iter().enumerate() {
        let mut delta = [0.0; PARAM_COUNT];
        delta[k] = *step;
        let plus = state.retract(&delta).deviation(obs)?;
        delta[k] = -step;
        let minus = state.retract(&delta).deviation(obs)?;
        d_dev_d_param.set_column(k, &((plus - minus) / (2.0 * step)));
    }
    let divisor = sigma_divisor(obs.samples);
    let readings: [(f64, f64, Perturbation<VerificationObservation>); 9] = [
        (SPOT_STEP_PX, accuracy.spot_sigma_px, |o, h| o.spot.u += h),
        (SPOT_STEP_PX, accuracy.spot_sigma_px, |o, h| o.spot.v += h),
        (ANGLE_STEP_RAD, accuracy.tilt_sigma_rad, |o, h| {
            o.tilt.eta += h
        }),
        (ANGLE_STEP_RAD, accuracy.tilt_sigma_rad, |o, h| {
            o.tilt.mu += h
        }),
        (ANGLE_STEP_RAD, accuracy.station_sigma_rad, |o, h| {
            o.station.hz += h
        }),
        (ANGLE_STEP_RAD, accuracy.station_sigma_rad, |o, h| {
            o.station.v += h
        }),
        (ANGLE_STEP_RAD, accuracy.table_sigma_rad, |o, h| {
            o.table.alpha += h
        }),
        (ANGLE_STEP_RAD, accuracy.table_sigma_rad, |o, h| {
            o.table.beta += h
        }),
        (ANGLE_STEP_RAD, accuracy.table_sigma_rad, |o, h| {
            o.table.gamma += h
        }),
    ];
    let mut noise = Matrix3::zeros();
    for (step, sigma, perturb) in readings {
        let (mut plus, mut minus) = (*obs, *obs);
        perturb(&mut plus, step);
        perturb(&mut minus, -step);
        let column = (state.deviation(&plus)? - state.deviation(&minus)?) / (2.0 * step);
        let sigma = sigma / divisor;
        noise += column * column.transpose() * (sigma * sigma);
    }
    Ok(Linearised {
        d_dev_d_param,
        noise,
    })
}

/// The predicted accuracy of yaw, pitch and roll over a set of poses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttitudeAccuracy {
    /// RMS over the poses of each angle's predicted σ (calibration and noise), degrees.
    pub sigma_deg: [f64; 3],
    /// The same for the noise floor alone (a perfect calibration), degrees.
    pub floor_sigma_deg: [f64; 3],
    /// How many poses it is predicted over.
    pub poses: usize,
}

impl AttitudeAccuracy {
    /// `sigma / floor` per angle (1 for a calibration that adds nothing to the noise).
    pub fn excess(&self) -> [f64; 3] {
        core::array::from_fn(|i| self.sigma_deg[i] / self.floor_sigma_deg[i].max(f64::MIN_POSITIVE))
    }
}

/// The predicted accuracy at `poses` (module doc): per angle, the RMS over the poses of
/// `√(A Σθ Aᵀ + B Σₒ Bᵀ)` and of the floor `√(B Σₒ Bᵀ)`. `None` for no poses.
pub fn predict(
    state: &SensorState,
    covariance: &ParamCovariance,
    accuracy: &StatedAccuracy,
    poses: &[VerificationObservation],
) -> Result<Option<AttitudeAccuracy>, VerifyError> {
    if poses.is_empty() {
        return Ok(None);
    }
    let (mut total, mut floor) = ([0.0; 3], [0.0; 3]);
    for obs in poses {
        let lin = linearise(state, obs, accuracy)?;
        let calibration = lin.d_dev_d_param * covariance * lin.d_dev_d_param.transpose();
        for axis in 0..3 {
            total[axis] += calibration[(axis, axis)] + lin.noise[(axis, axis)];
            floor[axis] += lin.noise[(axis, axis)];
        }
    }
    let rms_deg = |sum: f64| libm::sqrt(sum / poses.len() as f64).to_degrees();
    Ok(Some(AttitudeAccuracy {
        sigma_deg: total.map(rms_deg),
        floor_sigma_deg: floor.map(rms_deg),
        poses: poses.len(),
    }))
}

/// The poses of a calibration's working range: every combination of the low end, middle and
/// high end of α and β (from the imaging sweep) and of γ (from the inclinometer sweep), rad,
/// kept where the spot lands on the image and the tilt within the inclinometer's range.
pub fn working_range(
    state: &SensorState,
    ranges: [(f64, f64); 3],
    width_px: u32,
    height_px: u32,
) -> Vec<VerificationObservation> {
    let three = |(lo, hi): (f64, f64)| [lo, 0.5 * (lo + hi), hi];
    let mut out = Vec::new();
    for alpha in three(ranges[0]) {
        for beta in three(ranges[1]) {
            for gamma in three(ranges[2]) {
                let table = TableAngles { alpha, beta, gamma };
                if let Some(mut obs) = state.observation_at(table, width_px, height_px) {
                    obs.id.index = out.len();
                    out.push(obs);
                }
            }
        }
    }
    out
}

/// Draws of the predicted verification statistics (enough that the 0.05 % quantile rests on
/// ten draws).
const DRAWS: usize = 20_000;
/// Seed of the draws: the judgement is deterministic.
const DRAW_SEED: u64 = 0x005E_ED0F_7E57;

/// One angle's verdict in a verification: the measured statistics beside the limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AngleJudgement {
    /// Whether both statistics are within their limits.
    pub pass: bool,
    /// Measured mean |dev|, degrees.
    pub mean_abs_deg: f64,
    /// Its limit, degrees.
    pub mean_abs_limit_deg: f64,
    /// Measured max |dev|, degrees.
    pub max_abs_deg: f64,
    /// Its limit, degrees.
    pub max_abs_limit_deg: f64,
}

/// Where the limits came from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Limits {
    /// The upper quantiles of the statistics as the calibration's covariance and the stated
    /// noise predict them, each at probability `1 − level/2` (so a right calibration fails an
    /// angle with probability at most `level`).
    Predicted {
        /// False-alarm probability per angle.
        level: f64,
    },
    /// The user's limits on max |dev| (and so on mean |dev|), degrees.
    User {
        /// Yaw, pitch, roll limits, degrees.
        max_dev_deg: [f64; 3],
    },
}

/// A standard normal source (SplitMix64 and Box–Muller), deterministic.
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        libm::sqrt(-2.0 * libm::log(a)) * libm::cos(core::f64::consts::TAU * b)
    }
}

/// The upper quantiles at probability `p` of (mean |d|, max |d|) per angle, for deviations
/// `dₖ = Aₖ δθ + nₖ` with δθ ~ N(0, Σθ) shared and nₖ ~ N(0, noiseₖ) independent.
fn predicted_quantiles(
    linearised: &[Linearised],
    covariance: &ParamCovariance,
    p: f64,
) -> [(f64, f64); 3] {
    // Σθ = V Λ Vᵀ; δθ = V √Λ z (negative rounding in Λ clamped to 0).
    let eigen = covariance.symmetric_eigen();
    let root = eigen.eigenvectors
        * SMatrix::<f64, PARAM_COUNT, PARAM_COUNT>::from_diagonal(
            &eigen.eigenvalues.map(|l| libm::sqrt(l.max(0.0))),
        );
    let mut rng = Gaussian(DRAW_SEED);
    let k = linearised.len().max(1);
    core::array::from_fn(|axis| {
        // Plain arrays in the hot loop: it runs DRAWS × positions times.
        let shared: Vec<[f64; PARAM_COUNT]> = linearised
            .iter()
            .map(|l| (l.d_dev_d_param.row(axis) * root).transpose().into())
            .collect();
        let own: Vec<f64> = linearised
            .iter()
            .map(|l| libm::sqrt(l.noise[(axis, axis)].max(0.0)))
            .collect();
        let (mut means, mut maxes) = (Vec::with_capacity(DRAWS), Vec::with_capacity(DRAWS));
        let mut z = [0.0; PARAM_COUNT];
        for _ in 0..DRAWS {
            z.iter_mut().for_each(|x| *x = rng.next());
            let (mut sum, mut max) = (0.0f64, 0.0f64);
            for (b, s) in shared.iter().zip(&own) {
                let common: f64 = b.iter().zip(&z).map(|(x, y)| x * y).sum();
                let d = (common + s * rng.next()).abs();
                sum += d;
                max = max.max(d);
            }
            means.push(sum / k as f64);
            maxes.push(max);
        }
        (upper_quantile(&mut means, p), upper_quantile(&mut maxes, p))
    })
}

/// The empirical quantile at probability `p` of `values` (sorted in place).
fn upper_quantile(values: &mut [f64], p: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    let index = (libm::ceil(p * values.len() as f64) as usize).clamp(1, values.len()) - 1;
    values[index]
}

/// Judges a verification: each angle's measured mean |dev| and max |dev| (rad) against
/// `limits`; for predicted limits the linearisation of every position is needed.
pub fn judge(
    measured: &[super::verify::AngleStats; 3],
    limits: Limits,
    linearised: &[Linearised],
    covariance: &ParamCovariance,
) -> [AngleJudgement; 3] {
    let limits_rad: [(f64, f64); 3] = match limits {
        Limits::Predicted { level } => {
            predicted_quantiles(linearised, covariance, 1.0 - 0.5 * level)
        }
        Limits::User { max_dev_deg } => max_dev_deg.map(|d| (d.to_radians(), d.to_radians())),
    };
    core::array::from_fn(|axis| {
        let (mean_limit, max_limit) = limits_rad[axis];
        let m = measured[axis];
        AngleJudgement {
            pass: m.mean_abs_rad <= mean_limit && m.max_abs_rad <= max_limit,
            mean_abs_deg: m.mean_abs_rad.to_degrees(),
            mean_abs_limit_deg: mean_limit.to_degrees(),
            max_abs_deg: m.max_abs_rad.to_degrees(),
            max_abs_limit_deg: max_limit.to_degrees(),
        }
    })
}
