//! A calibrated N-theodolite measuring system: the stations' intrinsics and their poses relative
//! to the first, with covariances; measuring a point triangulates the stations' sight lines in the
//! first station's frame and propagates every error source to a 1σ ellipsoid ([W] §II B, §III C).

use faer::Mat;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};

use super::line::Line;
use super::pose::Pose;
use super::propagate::{Ellipsoid, central_jacobian, sandwich};
use super::station::{Angles, INTRINSIC_COUNT, Station};
use super::triangulate::{Intersection, TriangulationError, triangulate};

/// The 18×18 covariance of a station's intrinsic parameters, in the order of
/// [`Station::to_params`] (mm², mm, unitless²).
pub type IntrinsicsCovariance = SMatrix<f64, INTRINSIC_COUNT, INTRINSIC_COUNT>;

/// One station of a system.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemStation {
    /// A name for reports (e.g. "left").
    pub name: String,
    /// Its intrinsics in its own frame.
    pub station: Station,
    /// Covariance of the intrinsics, if known (from the CMM fits).
    pub intrinsics_covariance: Option<IntrinsicsCovariance>,
    /// Its pose, `first_from_station` (the identity for the first station).
    pub pose: Pose,
    /// The 6×6 covariance of the pose in its tangent space `[δω (rad), δT (mm)]` (see
    /// [`Pose::retracted`]), if known (from the bundle adjustment).
    pub pose_covariance: Option<Matrix6<f64>>,
}

/// A calibrated system.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuringSystem {
    /// The stations, the first defining the frame.
    pub stations: Vec<SystemStation>,
    /// The 1σ error of each table angle reading, rad.
    pub angle_sigma_rad: f64,
}

/// A point measured by the system.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredPoint {
    /// The triangulation, in the first station's frame.
    pub intersection: Intersection,
    /// Its covariance, mm².
    pub covariance_mm2: Matrix3<f64>,
    /// Its 1σ ellipsoid.
    pub ellipsoid: Ellipsoid,
}

/// A measurement cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasureError {
    /// The aim list does not have one entry per station of the system.
    #[error("point {point}: {given} aims given for a system of {stations} stations")]
    WrongAimCount {
        /// Index of the point.
        point: usize,
        /// Entries given.
        given: usize,
        /// Stations in the system.
        stations: usize,
    },
    /// The sight lines do not determine the point (fewer than two stations aimed, or the lines
    /// are parallel).
    #[error("point {point}: {source}")]
    Triangulation {
        /// Index of the point.
        point: usize,
        /// Why.
        source: TriangulationError,
    },
}

/// Finite-difference steps: about 1e-7 of each parameter's natural scale.
const STEP_ANGLE_RAD: f64 = 1e-7;
const STEP_POINT_MM: f64 = 1e-4;
const STEP_DIRECTION: f64 = 1e-7;
const STEP_TRANSLATION_MM: f64 = 1e-4;

impl MeasuringSystem {
    /// The sight lines, in the first station's frame, of the stations that aimed (`Some`).
    pub fn sight_lines(&self, aims: &[Option<Angles>]) -> Vec<Line> {
        self.stations
            .iter()
            .zip(aims)
            .filter_map(|(s, a)| a.map(|a| s.pose.line_to_first(&s.station.sight_line(a))))
            .collect()
    }

    /// Triangulates each point of `aims` (one entry per station, `None` where a station did not
    /// aim) and propagates the angle σ, the intrinsics' and the poses' covariances to the joint
    /// covariance of all the points (3m × 3m, mm²; the points share the system's errors, so they
    /// are correlated — a length between two of them needs the off-diagonal blocks).
    pub fn measure(
        &self,
        aims: &[Vec<Option<Angles>>],
    ) -> Result<(Vec<MeasuredPoint>, Mat<f64>), MeasureError> {
        for (point, a) in aims.iter().enumerate() {
            if a.len() != self.stations.len() {
                return Err(MeasureError::WrongAimCount {
                    point,
                    given: a.len(),
                    stations: self.stations.len(),
                });
            }
        }
        let intersections = self.triangulate_all(aims)?;
        let layout = self.parameter_layout(aims);
        let x0 = layout.values(self, aims);
        let jacobian = central_jacobian(&x0, &layout.steps, |x| {
            let (system, perturbed) = layout.apply(self, aims, x);
            let points = system.triangulate_all(&perturbed)?;
            Ok::<_, MeasureError>(
                points
                    .iter()
                    .flat_map(|p| p.point_mm.iter().copied().collect::<Vec<_>>())
                    .collect(),
            )
        })?;
        let joint = sandwich(&jacobian, &layout.covariance);
        let points = intersections
            .into_iter()
            .enumerate()
            .map(|(k, intersection)| {
                let covariance_mm2 = Matrix3::from_fn(|i, j| joint[(3 * k + i, 3 * k + j)]);
                MeasuredPoint {
                    intersection,
                    ellipsoid: Ellipsoid::from_covariance(&covariance_mm2),
                    covariance_mm2,
                }
            })
            .collect();
        Ok((points, joint))
    }

    fn triangulate_all(
        &self,
        aims: &[Vec<Option<Angles>>],
    ) -> Result<Vec<Intersection>, MeasureError> {
        aims.iter()
            .enumerate()
            .map(|(point, a)| {
                triangulate(&self.sight_lines(a))
                    .map_err(|source| MeasureError::Triangulation { point, source })
            })
            .collect()
    }

    fn parameter_layout(&self, aims: &[Vec<Option<Angles>>]) -> Layout {
        let mut entries = Vec::new();
        for (s, station) in self.stations.iter().enumerate() {
            if station.intrinsics_covariance.is_some() {
                entries.push(Entry::Intrinsics(s));
            }
            if station.pose_covariance.is_some() {
                entries.push(Entry::Pose(s));
            }
        }
        if self.angle_sigma_rad > 0.0 {
            for (p, a) in aims.iter().enumerate() {
                for (s, aim) in a.iter().enumerate() {
                    if aim.is_some() {
                        entries.push(Entry::Angles(p, s));
                    }
                }
            }
        }
        let mut steps = Vec::new();
        let mut blocks: Vec<Mat<f64>> = Vec::new();
        let square = |n: usize, at: &[f64]| Mat::from_fn(n, n, |i, j| at[i + n * j]);
        for entry in &entries {
            match *entry {
                Entry::Intrinsics(s) => {
                    for k in 0..INTRINSIC_COUNT {
                        steps.push(if k % 6 < 3 {
                            STEP_POINT_MM
                        } else {
                            STEP_DIRECTION
                        });
                    }
                    // Present by construction of `entries` above.
                    let cov = self.stations[s].intrinsics_covariance.unwrap_or_default();
                    blocks.push(square(18, cov.as_slice()));
                }
                Entry::Pose(s) => {
                    steps.extend([STEP_ANGLE_RAD; 3]);
                    steps.extend([STEP_TRANSLATION_MM; 3]);
                    let cov = self.stations[s].pose_covariance.unwrap_or_default();
                    blocks.push(square(6, cov.as_slice()));
                }
                Entry::Angles(..) => {
                    steps.extend([STEP_ANGLE_RAD; 2]);
                    let v = self.angle_sigma_rad.powi(2);
                    blocks.push(Mat::from_fn(2, 2, |i, j| if i == j { v } else { 0.0 }));
                }
            }
        }
        let n: usize = blocks.iter().map(|b| b.nrows()).sum();
        let mut covariance = Mat::zeros(n, n);
        let mut at = 0;
        for b in &blocks {
            for i in 0..b.nrows() {
                for j in 0..b.ncols() {
                    covariance[(at + i, at + j)] = b[(i, j)];
                }
            }
            at += b.nrows();
        }
        Layout {
            entries,
            steps,
            covariance,
        }
    }
}

/// What each slice of the propagation's parameter vector holds.
#[derive(Debug, Clone, Copy)]
enum Entry {
    /// The 18 intrinsics of station s.
    Intrinsics(usize),
    /// The 6 tangent coordinates of station s's pose.
    Pose(usize),
    /// (θ, φ) of point p's aim by station s.
    Angles(usize, usize),
}

#[derive(Debug)]
struct Layout {
    entries: Vec<Entry>,
    steps: Vec<f64>,
    covariance: Mat<f64>,
}

impl Layout {
    fn values(&self, system: &MeasuringSystem, aims: &[Vec<Option<Angles>>]) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.steps.len());
        for entry in &self.entries {
            match *entry {
                Entry::Intrinsics(s) => x.extend(system.stations[s].station.to_params()),
                Entry::Pose(_) => x.extend([0.0; 6]),
                Entry::Angles(p, s) => {
                    let a = aims[p][s].unwrap_or(Angles {
                        theta_rad: 0.0,
                        phi_rad: 0.0,
                    });
                    x.extend([a.theta_rad, a.phi_rad]);
                }
            }
        }
        x
    }

    /// The system and aims with the parameter vector `x` substituted.
    fn apply(
        &self,
        system: &MeasuringSystem,
        aims: &[Vec<Option<Angles>>],
        x: &[f64],
    ) -> (MeasuringSystem, Vec<Vec<Option<Angles>>>) {
        let mut system = system.clone();
        let mut aims = aims.to_vec();
        let mut at = 0;
        for entry in &self.entries {
            match *entry {
                Entry::Intrinsics(s) => {
                    let mut p = [0.0; INTRINSIC_COUNT];
                    p.copy_from_slice(&x[at..at + INTRINSIC_COUNT]);
                    // A step of 1e-7 keeps every direction within the unit tolerance.
                    if let Ok(station) = Station::from_params(&p) {
                        system.stations[s].station = station;
                    }
                    at += INTRINSIC_COUNT;
                }
                Entry::Pose(s) => {
                    let mut d = [0.0; 6];
                    d.copy_from_slice(&x[at..at + 6]);
                    system.stations[s].pose = system.stations[s].pose.retracted(&d);
                    at += 6;
                }
                Entry::Angles(p, s) => {
                    aims[p][s] = Some(Angles {
                        theta_rad: x[at],
                        phi_rad: x[at + 1],
                    });
                    at += 2;
                }
            }
        }
        (system, aims)
    }
}

/// The covariance of a sight line (point, direction; mm², unitless²) at `angles`, from the angle
/// σ and the intrinsics' covariance: [W] Eqs. 5–7 with the full `J Σ Jᵀ`.
pub fn sight_line_covariance(
    station: &Station,
    angles: Angles,
    angle_sigma_rad: f64,
    intrinsics_covariance: &IntrinsicsCovariance,
) -> Matrix6<f64> {
    let mut x = vec![angles.theta_rad, angles.phi_rad];
    x.extend(station.to_params());
    let mut steps = vec![STEP_ANGLE_RAD; 2];
    steps.extend((0..INTRINSIC_COUNT).map(|k| {
        if k % 6 < 3 {
            STEP_POINT_MM
        } else {
            STEP_DIRECTION
        }
    }));
    let jacobian = central_jacobian(&x, &steps, |x| {
        let mut p = [0.0; INTRINSIC_COUNT];
        p.copy_from_slice(&x[2..]);
        let station = Station::from_params(&p).map_err(|_| ())?;
        let line = station.sight_line(Angles {
            theta_rad: x[0],
            phi_rad: x[1],
        });
        Ok::<_, ()>(
            line.point_mm
                .iter()
                .chain(line.direction.iter())
                .copied()
                .collect(),
        )
    });
    let Ok(jacobian) = jacobian else {
        // Steps of 1e-7 cannot push a unit direction outside the 1e-3 tolerance.
        return Matrix6::zeros();
    };
    let mut cov = Mat::zeros(20, 20);
    cov[(0, 0)] = angle_sigma_rad.powi(2);
    cov[(1, 1)] = angle_sigma_rad.powi(2);
    for i in 0..INTRINSIC_COUNT {
        for j in 0..INTRINSIC_COUNT {
            cov[(2 + i, 2 + j)] = intrinsics_covariance[(i, j)];
        }
    }
    let out = sandwich(&jacobian, &cov);
    Matrix6::from_fn(|i, j| out[(i, j)])
}

/// The covariance of the distance between points `a` and `b` of a joint covariance from
/// [`MeasuringSystem::measure`], mm².
pub fn length_variance_mm2(points: &[MeasuredPoint], joint: &Mat<f64>, a: usize, b: usize) -> f64 {
    let diff: Vector3<f64> = points[a].intersection.point_mm - points[b].intersection.point_mm;
    let Some(u) = diff.try_normalize(1e-12) else {
        return 0.0;
    };
    let mut g = Mat::zeros(1, joint.nrows());
    for k in 0..3 {
        g[(0, 3 * a + k)] = u[k];
        g[(0, 3 * b + k)] = -u[k];
    }
    sandwich(&g, joint)[(0, 0)]
}

#[cfg(test)]
mod tests {
    use super::super::station::tests::skewed_station;
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn the_angle_part_of_the_sight_line_covariance_matches_the_rates(
            station in skewed_station(), theta in -3.0..3.0f64, phi in -1.5..1.5f64,
        ) {
            let angles = Angles { theta_rad: theta, phi_rad: phi };
            let sigma = 1e-4;
            let cov = sight_line_covariance(&station, angles, sigma, &IntrinsicsCovariance::zeros());
            let (_, r) = station.sight_line_with_rates(angles);
            let jt: Vec<f64> = r.point_dtheta_mm.iter().chain(r.direction_dtheta.iter()).copied().collect();
            let jp: Vec<f64> = r.point_dphi_mm.iter().chain(r.direction_dphi.iter()).copied().collect();
            for i in 0..6 {
                for j in 0..6 {
                    let expected = sigma * sigma * (jt[i] * jt[j] + jp[i] * jp[j]);
                    prop_assert!((cov[(i, j)] - expected).abs() < 1e-6 * (1.0 + expected.abs()) * 1e-3);
                }
            }
        }
    }
}
