//! A minimal forward model of the paper's bench for the unit tests of this module: exact
//! observations (optionally with a deterministic Gaussian noise) from a known truth. The full
//! simulator is `tscal-sim`; this exists so the calibration's own tests do not depend on it.

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::{Intrinsics, Pixel};
use tscal_core::inclinometer::{Tilt, tilt_from_up};
use tscal_core::so3;
use tscal_core::station::{StationAngles, angles_from_beam};
use tscal_core::table::{TableAngles, r_from_base, rz, up_in_r};

use super::calibrate::CalibrationParams;
use super::imaging::ImagingParams;
use super::run::{
    CalibrationRun, ImagingObservation, InclinometerObservation, PositionId, SensorDesign,
    StatedAccuracy, Sweep, VerificationObservation,
};

/// The truth of the test bench.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub imaging: ImagingParams,
    pub i_from_r: Matrix3<f64>,
    /// θ₀: `t_from_base = Rz(θ₀)`.
    pub theta0: f64,
    pub lever_in_r_m: Vector3<f64>,
    pub distance_m: f64,
}

pub fn nominal_c_from_r() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
}

impl Truth {
    /// Table 1's calibrated intrinsics, a small mounting error, φ = 1°.
    pub fn paper() -> Self {
        Self {
            imaging: ImagingParams {
                phi: 1.0f64.to_radians(),
                c_from_r: so3::exp(&Vector3::new(0.004, -0.006, 0.003)) * nominal_c_from_r(),
                intrinsics: Intrinsics::PAPER_TABLE1,
            },
            i_from_r: so3::exp(&Vector3::new(0.002, 0.003, -0.004)),
            theta0: 0.7,
            lever_in_r_m: Vector3::new(0.03, 0.02, 0.06),
            distance_m: 5.0,
        }
    }

    pub fn sensor(&self, hz0_rad: f64) -> CalibrationParams {
        CalibrationParams {
            intrinsics: self.imaging.intrinsics,
            c_from_i: self.imaging.c_from_r * self.i_from_r.transpose(),
            c_from_r: self.imaging.c_from_r,
            i_from_r: self.i_from_r,
            phi_rad: self.imaging.phi,
            hz0_rad,
        }
    }

    /// The station's reading with the table at `table`.
    fn station(&self, table: &TableAngles) -> StationAngles {
        let prism = |t: &TableAngles| r_from_base(t).transpose() * self.lever_in_r_m;
        let prism0 = prism(&TableAngles {
            alpha: 0.0,
            beta: 0.0,
            gamma: 0.0,
        });
        let phi = self.imaging.phi;
        let station_in_base = prism0 - self.distance_m * Vector3::new(phi.cos(), phi.sin(), 0.0);
        let beam_in_base = prism(table) - station_in_base;
        // The beam from station to prism is never zero (the station is metres away).
        angles_from_beam(&(rz(self.theta0) * beam_in_base)).expect("station is metres away")
    }

    fn spot(&self, table: &TableAngles, station: StationAngles, hz0: f64) -> Pixel {
        let deviation = super::beam::BeamDeviation::from_station(
            station,
            hz0,
            super::beam::BeamCorrection::FromStation,
        );
        let beam =
            self.imaging.c_from_r * r_from_base(table) * deviation.beam_in_base(self.imaging.phi);
        self.imaging
            .intrinsics
            .project(&beam)
            .expect("beam in front of the camera")
    }

    fn tilt(&self, table: &TableAngles) -> Tilt {
        tilt_from_up(&(self.i_from_r * up_in_r(table.beta, table.gamma))).expect("tilt in range")
    }
}

/// A deterministic Gaussian source (xorshift64* and Box–Muller), for repeatable tests.
pub struct Noise {
    state: u64,
    spot_sigma_px: f64,
    tilt_sigma_rad: f64,
}

impl Noise {
    pub fn new(seed: u64, spot_sigma_px: f64, tilt_sigma_rad: f64) -> Self {
        Self {
            state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            spot_sigma_px,
            tilt_sigma_rad,
        }
    }

    pub fn none() -> Self {
        Self::new(1, 0.0, 0.0)
    }

    fn uniform(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        ((self.state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gauss(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (core::f64::consts::TAU * b).cos()
    }
}

fn grid(from_deg: f64, to_deg: f64, step_deg: f64) -> Vec<f64> {
    let n = ((to_deg - from_deg) / step_deg).round() as usize;
    (0..=n)
        .map(|k| (from_deg + step_deg * k as f64).to_radians())
        .collect()
}

/// The paper's runs: 16 × 13 imaging positions, 5 × 5 inclinometer positions, and a
/// verification grid of 27 positions.
pub fn paper_run(truth: &Truth, noise: &mut Noise) -> CalibrationRun {
    let zero = TableAngles {
        alpha: 0.0,
        beta: 0.0,
        gamma: 0.0,
    };
    let station_at_default = truth.station(&zero);
    let hz0 = station_at_default.hz;
    let mut imaging = Vec::new();
    for beta in grid(-12.0, 12.0, 2.0) {
        for alpha in grid(-15.0, 15.0, 2.0) {
            let table = TableAngles {
                alpha,
                beta,
                gamma: 0.0,
            };
            let station = truth.station(&table);
            let spot = truth.spot(&table, station, hz0);
            let spot = Pixel {
                u: spot.u + noise.spot_sigma_px * noise.gauss(),
                v: spot.v + noise.spot_sigma_px * noise.gauss(),
            };
            let id = PositionId {
                sweep: Sweep::Imaging,
                index: imaging.len(),
            };
            imaging.push(ImagingObservation {
                id,
                table,
                commanded: table,
                samples: 1,
                station,
                spot,
            });
        }
    }
    let mut inclinometer = Vec::new();
    for beta in grid(-10.0, 10.0, 5.0) {
        for gamma in grid(-10.0, 10.0, 5.0) {
            let table = TableAngles {
                alpha: 0.0,
                beta,
                gamma,
            };
            let tilt = truth.tilt(&table);
            let tilt = Tilt {
                eta: tilt.eta + noise.tilt_sigma_rad * noise.gauss(),
                mu: tilt.mu + noise.tilt_sigma_rad * noise.gauss(),
            };
            let id = PositionId {
                sweep: Sweep::Inclinometer,
                index: inclinometer.len(),
            };
            inclinometer.push(InclinometerObservation {
                id,
                table,
                samples: 1,
                tilt,
            });
        }
    }
    let mut verification = Vec::new();
    for (k, alpha) in grid(-12.0, 12.0, 12.0).into_iter().enumerate() {
        for (j, beta) in grid(-9.0, 9.0, 9.0).into_iter().enumerate() {
            for gamma in grid(-8.0, 8.0, 8.0) {
                let table = TableAngles {
                    alpha: alpha + 0.01 * j as f64,
                    beta: beta + 0.005 * k as f64,
                    gamma,
                };
                let station = truth.station(&table);
                let spot = truth.spot(&table, station, hz0);
                let id = PositionId {
                    sweep: Sweep::Verification,
                    index: verification.len(),
                };
                verification.push(VerificationObservation {
                    id,
                    table,
                    samples: 1,
                    station,
                    spot,
                    tilt: truth.tilt(&table),
                });
            }
        }
    }
    CalibrationRun {
        design: SensorDesign {
            focal_length_m: 12e-3,
            pixel_pitch_m: 5.3e-6,
            width_px: 1280,
            height_px: 1024,
            nominal_c_from_r: nominal_c_from_r(),
            nominal_c_from_i: nominal_c_from_r(),
            inclinometer_range_rad: 15.0f64.to_radians(),
        },
        accuracy: StatedAccuracy {
            spot_sigma_px: 0.164,
            tilt_sigma_rad: 0.0025f64.to_radians(),
            table_sigma_rad: 0.0,
            station_sigma_rad: 0.0,
        },
        station_at_default,
        imaging,
        inclinometer,
        verification,
    }
}
