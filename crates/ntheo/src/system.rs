//! A calibrated N-theodolite measuring system: the stations' intrinsics and their poses relative
//! to the first, with covariances; measuring a point triangulates the stations' sight lines in the
//! first station's frame and propagates every error source to a 1σ ellipsoid ([W] §II B, §III C).

use faer::Mat;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};

use super::line::Line;
use super::pose::Pose;
use super::propagate::{Ellipsoid, sandwich};
use super::station::{Angles, INTRINSIC_COUNT, Station};
use super::triangulate::{Intersection, TriangulationError, point_jacobians, triangulate};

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
#[non_exhaustive]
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

/// Central-difference steps for the intrinsics (about 1e-7 of each parameter's natural scale,
/// where the truncation error, O(h²), and rounding, O(ε/h), balance).
const STEP_POINT_MM: f64 = 1e-4;
const STEP_DIRECTION: f64 = 1e-7;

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
    ///
    /// First order, `J Σ Jᵀ`: the point's Jacobian with respect to each of its sight lines
    /// ([`point_jacobians`]) chained with the line's with respect to the table angles (exact
    /// rates), the pose (`R ← Exp(δω) R`, `T ← T + δT`) and the intrinsics (central differences).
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
        let layout = Layout::new(self, aims);
        let mut jacobian = Mat::zeros(3 * aims.len(), layout.covariance.nrows());
        for (p, (a, hit)) in aims.iter().zip(&intersections).enumerate() {
            // `triangulate` succeeded, so its normal matrix is invertible.
            let Some(d_point) = point_jacobians(&self.sight_lines(a), &hit.point_mm) else {
                continue;
            };
            let aimed = a.iter().enumerate().filter_map(|(s, a)| a.map(|a| (s, a)));
            for ((s, angles), (d_p, d_d)) in aimed.zip(d_point) {
                let station = &self.stations[s];
                let r = *station.pose.first_from_station.matrix();
                // ∂X/∂(point, direction) of the line in its station's frame.
                let mut to_x = SMatrix::<f64, 3, 6>::zeros();
                to_x.fixed_view_mut::<3, 3>(0, 0).copy_from(&(d_p * r));
                to_x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(d_d * r));
                // Adds a 3-row block (column-major) at `column` of point p's rows.
                let mut add = |column: usize, block: &[f64]| {
                    for (j, col) in block.chunks(3).enumerate() {
                        for (i, v) in col.iter().enumerate() {
                            jacobian[(3 * p + i, column + j)] += v;
                        }
                    }
                };
                let (line, rates) = station.station.sight_line_with_rates(angles);
                if let Some(column) = layout.angles[p][s] {
                    add(column, (to_x * rates.to_matrix()).as_slice());
                }
                if let Some(column) = layout.intrinsics[s] {
                    let d_line = intrinsics_jacobian(&station.station, angles);
                    add(column, (to_x * d_line).as_slice());
                }
                if let Some(column) = layout.pose[s] {
                    let p_first = r * line.point_mm;
                    let d_first = r * line.direction.into_inner();
                    let d_omega = -(d_p * p_first.cross_matrix() + d_d * d_first.cross_matrix());
                    let mut block = SMatrix::<f64, 3, 6>::zeros();
                    block.fixed_view_mut::<3, 3>(0, 0).copy_from(&d_omega);
                    block.fixed_view_mut::<3, 3>(0, 3).copy_from(&d_p);
                    add(column, block.as_slice());
                }
            }
        }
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
}

/// Where each error source sits in the propagation's parameter vector, and its covariance.
#[derive(Debug)]
struct Layout {
    /// First column of station s's 18 intrinsics, if they have a covariance.
    intrinsics: Vec<Option<usize>>,
    /// First column of station s's 6 pose tangent coordinates, if it has a covariance.
    pose: Vec<Option<usize>>,
    /// First column of (θ, φ) of point p's aim by station s, if aimed and σ > 0.
    angles: Vec<Vec<Option<usize>>>,
    /// The block-diagonal covariance of the whole vector.
    covariance: Mat<f64>,
}

impl Layout {
    fn new(system: &MeasuringSystem, aims: &[Vec<Option<Angles>>]) -> Self {
        let mut blocks: Vec<Mat<f64>> = Vec::new();
        let mut next = 0;
        let mut take = |block: Mat<f64>| {
            let at = next;
            next += block.nrows();
            blocks.push(block);
            at
        };
        let square = |n: usize, at: &[f64]| Mat::from_fn(n, n, |i, j| at[i + n * j]);
        let mut intrinsics = Vec::new();
        let mut pose = Vec::new();
        for station in &system.stations {
            intrinsics.push(
                station
                    .intrinsics_covariance
                    .map(|c| take(square(INTRINSIC_COUNT, c.as_slice()))),
            );
            pose.push(
                station
                    .pose_covariance
                    .map(|c| take(square(6, c.as_slice()))),
            );
        }
        let v = system.angle_sigma_rad.powi(2);
        let angles = aims
            .iter()
            .map(|a| {
                a.iter()
                    .map(|aim| {
                        (aim.is_some() && v > 0.0)
                            .then(|| take(Mat::from_fn(2, 2, |i, j| if i == j { v } else { 0.0 })))
                    })
                    .collect()
            })
            .collect();
        let mut covariance = Mat::zeros(next, next);
        let mut at = 0;
        for b in &blocks {
            for i in 0..b.nrows() {
                for j in 0..b.ncols() {
                    covariance[(at + i, at + j)] = b[(i, j)];
                }
            }
            at += b.nrows();
        }
        Self {
            intrinsics,
            pose,
            angles,
            covariance,
        }
    }
}

/// The derivative of the sight line at `angles` (point, direction; station frame) with respect
/// to the 18 intrinsics in the order of [`Station::to_params`], by central differences through
/// [`Station::from_params`] (which renormalises the directions, as a file would).
fn intrinsics_jacobian(station: &Station, angles: Angles) -> SMatrix<f64, 6, INTRINSIC_COUNT> {
    let x = station.to_params();
    let mut out = SMatrix::<f64, 6, INTRINSIC_COUNT>::zeros();
    let line_at = |params: &[f64; INTRINSIC_COUNT]| {
        // Steps of 1e-7 cannot push a unit direction outside the 1e-3 tolerance.
        Station::from_params(params).ok().map(|s| {
            let line = s.sight_line(angles);
            let mut v = nalgebra::Vector6::zeros();
            v.fixed_rows_mut::<3>(0).copy_from(&line.point_mm);
            v.fixed_rows_mut::<3>(3).copy_from(&line.direction);
            v
        })
    };
    for k in 0..INTRINSIC_COUNT {
        let h = if k % 6 < 3 {
            STEP_POINT_MM
        } else {
            STEP_DIRECTION
        };
        let (mut plus, mut minus) = (x, x);
        plus[k] += h;
        minus[k] -= h;
        if let (Some(a), Some(b)) = (line_at(&plus), line_at(&minus)) {
            out.set_column(k, &((a - b) / (2.0 * h)));
        }
    }
    out
}

/// The covariance of a sight line (point, direction; mm², unitless²) at `angles`, from the angle
/// σ and the intrinsics' covariance: [W] Eqs. 5–7 with the full `J Σ Jᵀ`.
pub fn sight_line_covariance(
    station: &Station,
    angles: Angles,
    angle_sigma_rad: f64,
    intrinsics_covariance: &IntrinsicsCovariance,
) -> Matrix6<f64> {
    let d_angles = station.sight_line_with_rates(angles).1.to_matrix();
    let d_intrinsics = intrinsics_jacobian(station, angles);
    d_angles * d_angles.transpose() * angle_sigma_rad.powi(2)
        + d_intrinsics * intrinsics_covariance * d_intrinsics.transpose()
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
    use super::super::paper;
    use super::super::station::tests::skewed_station;
    use super::*;
    use proptest::prelude::*;

    /// The paper's simulated system (Table I stations, §V A's pose) with a covariance on every
    /// error source, and its exact aims at Table II's validation points.
    fn paper_system() -> (MeasuringSystem, Vec<Vec<Option<Angles>>>) {
        let stations = [paper::table1_left(), paper::table1_right()];
        let poses = [Pose::identity(), paper::paper_right_pose()];
        let aims: Vec<Vec<Option<Angles>>> = paper::TABLE2_TRUTH_MM
            .iter()
            .map(|x| {
                let x = Vector3::from(*x);
                stations
                    .iter()
                    .zip(&poses)
                    .map(|(station, pose)| Some(station.aim(&pose.point_from_first(&x)).unwrap()))
                    .collect()
            })
            .collect();
        let intrinsics = IntrinsicsCovariance::from_fn(|i, j| {
            let v = if i % 6 < 3 { 1e-6 } else { 1e-10 };
            if i == j {
                v
            } else if i / 3 == j / 3 {
                0.3 * v
            } else {
                0.0
            }
        });
        let pose = Matrix6::from_fn(|i, j| match (i < 3, j < 3, i == j) {
            (true, true, true) => 1e-9,
            (false, false, true) => 1.0,
            (true, false, _) | (false, true, _) => 1e-5,
            _ => 0.0,
        });
        let system = MeasuringSystem {
            stations: stations
                .iter()
                .zip(&poses)
                .enumerate()
                .map(|(k, (station, p))| SystemStation {
                    name: format!("s{k}"),
                    station: *station,
                    intrinsics_covariance: Some(intrinsics),
                    pose: *p,
                    pose_covariance: (k > 0).then_some(pose),
                })
                .collect(),
            angle_sigma_rad: 1e-4,
        };
        (system, aims)
    }

    /// The points' joint covariance with the Jacobian by central differences of the whole
    /// triangulation over every error source, in [`Layout`]'s order, independently of
    /// `measure`'s chain rule.
    fn numeric_joint(system: &MeasuringSystem, aims: &[Vec<Option<Angles>>]) -> Mat<f64> {
        let layout = Layout::new(system, aims);
        let n = layout.covariance.nrows();
        // Steps: 1e-4 mm for lengths, 1e-7 for angles and directions.
        let mut steps = vec![1e-7; n];
        for c in layout.intrinsics.iter().flatten() {
            for k in 0..INTRINSIC_COUNT {
                if k % 6 < 3 {
                    steps[c + k] = 1e-4;
                }
            }
        }
        for c in layout.pose.iter().flatten() {
            steps[c + 3..c + 6].fill(1e-4);
        }
        let perturbed = |k: usize, sign: f64| -> Vec<f64> {
            let h = sign * steps[k];
            let mut system = system.clone();
            let mut aims = aims.to_vec();
            for (s, station) in system.stations.iter_mut().enumerate() {
                if let Some(c) =
                    layout.intrinsics[s].filter(|c| (*c..c + INTRINSIC_COUNT).contains(&k))
                {
                    let mut params = station.station.to_params();
                    params[k - c] += h;
                    station.station = Station::from_params(&params).unwrap();
                }
                if let Some(c) = layout.pose[s].filter(|c| (*c..c + 6).contains(&k)) {
                    let mut d = [0.0; 6];
                    d[k - c] = h;
                    station.pose = station.pose.retracted(&d);
                }
            }
            for (p, row) in layout.angles.iter().enumerate() {
                for (s, c) in row.iter().enumerate() {
                    if let (Some(c), Some(a)) = (c, aims[p][s].as_mut()) {
                        if k == *c {
                            a.theta_rad += h;
                        } else if k == c + 1 {
                            a.phi_rad += h;
                        }
                    }
                }
            }
            system
                .triangulate_all(&aims)
                .unwrap()
                .iter()
                .flat_map(|p| p.point_mm.iter().copied().collect::<Vec<_>>())
                .collect()
        };
        let mut jacobian = Mat::zeros(3 * aims.len(), n);
        for k in 0..n {
            let (plus, minus) = (perturbed(k, 1.0), perturbed(k, -1.0));
            for i in 0..plus.len() {
                jacobian[(i, k)] = (plus[i] - minus[i]) / (2.0 * steps[k]);
            }
        }
        sandwich(&jacobian, &layout.covariance)
    }

    #[test]
    fn the_analytic_propagation_matches_central_differences() {
        let (system, aims) = paper_system();
        let (_, joint) = system.measure(&aims).unwrap();
        let numeric = numeric_joint(&system, &aims);
        let mut worst: f64 = 0.0;
        for i in 0..joint.nrows() {
            for j in 0..joint.ncols() {
                let scale = (joint[(i, i)] * joint[(j, j)]).sqrt();
                worst = worst.max((joint[(i, j)] - numeric[(i, j)]).abs() / scale);
            }
        }
        assert!(
            worst < 1e-5,
            "largest difference {worst:e} of the correlation scale"
        );
    }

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
