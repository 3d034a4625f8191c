//! A calibrated N-theodolite measuring system: the stations' intrinsics and their poses relative
//! to the first, with covariances; measuring a point triangulates the stations' sight lines in the
//! first station's frame and propagates every error source to a 1σ ellipsoid ([W] §II B, §III C).
//!
//! The error sources are the table angles (independent from aim to aim), each station's
//! intrinsics (18×18, from the CMM fits) and the poses of stations 1, 2, … (their joint
//! covariance from the bundle adjustment: with three or more stations the poses are correlated).
//! The last two are shared by every point, so points are correlated. [`MeasuringSystem::measure`]
//! never forms the joint covariance of all the points: each point's own 3×3 covariance is
//! computed from its sensitivities alone, and a cross-covariance only for the pairs asked for
//! (a length), so time and memory are linear in the points.

use faer::Mat;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};

use super::line::Line;
use super::pose::Pose;
use super::propagate::Ellipsoid;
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
}

/// A calibrated system.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuringSystem {
    /// The stations, the first defining the frame.
    pub stations: Vec<SystemStation>,
    /// The joint covariance of the poses of stations 1, 2, … (6(N − 1) square; station k's
    /// tangent `[δω (rad), δT (mm)]` of [`Pose::retracted`] at rows `6(k − 1)..6k`), if known
    /// (from the bundle adjustment). `None`: the poses are taken as exact.
    pub pose_covariance: Option<Mat<f64>>,
    /// The 1σ error of each table angle reading, rad.
    pub angle_sigma_rad: f64,
}

/// A miss beyond this many of its predicted σ says the system does not describe the angles
/// (`tscal ntheo measure` warns). Far beyond chance even over 10⁵ points (a 10σ normal
/// deviate has probability 1.5e-23), and far below what wrong intrinsics, poses or
/// conventions give ([W] Table IV's lines miss by about 100σ).
pub const MISS_WARNING_SIGMA: f64 = 10.0;

/// How far apart two stations' sight lines of one point pass, with its predicted 1σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMiss {
    /// The two stations (indices into [`MeasuringSystem::stations`]).
    pub stations: [usize; 2],
    /// The length of the lines' common perpendicular, mm.
    pub miss_mm: f64,
    /// 1σ of that length predicted from every error source, mm. A miss many times this says
    /// the system does not describe these angles (wrong intrinsics, poses or conventions).
    pub sigma_mm: f64,
}

impl PairMiss {
    /// `miss_mm / sigma_mm` (infinite for a miss with zero predicted σ).
    pub fn ratio(&self) -> f64 {
        if self.sigma_mm > 0.0 {
            self.miss_mm / self.sigma_mm
        } else if self.miss_mm > 0.0 {
            f64::INFINITY
        } else {
            0.0
        }
    }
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
    /// The miss of every pair of stations that aimed at the point, with its σ.
    pub misses: Vec<PairMiss>,
}

impl MeasuredPoint {
    /// The pair whose miss is the most standard deviations, if two or more stations aimed.
    pub fn worst_miss(&self) -> Option<&PairMiss> {
        self.misses
            .iter()
            .max_by(|a, b| a.ratio().total_cmp(&b.ratio()))
    }
}

/// A length between two measured points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredLength {
    /// The two points (indices into the measured points).
    pub ends: [usize; 2],
    /// The distance between them, mm.
    pub length_mm: f64,
    /// Its 1σ from the points' joint covariance (shared system errors included), mm.
    pub sigma_mm: f64,
}

/// The points of one measurement and the lengths asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Every point, in the order of the aims.
    pub points: Vec<MeasuredPoint>,
    /// The lengths of the pairs asked for, in their order.
    pub lengths: Vec<MeasuredLength>,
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
    /// A length names a point that is not measured, or the same point twice.
    #[error("length {pair}: ends {ends:?} are not two different points of {count}")]
    BadPair {
        /// Index of the pair.
        pair: usize,
        /// The ends given.
        ends: [usize; 2],
        /// Points measured.
        count: usize,
    },
    /// The pose covariance is not 6(N − 1) square.
    #[error(
        "the pose covariance is {rows}×{cols}, a system of {stations} stations needs {needed}×{needed}"
    )]
    PoseCovarianceSize {
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// Stations of the system.
        stations: usize,
        /// 6(N − 1).
        needed: usize,
    },
}

/// How a quantity of `R` components computed from one point's aims moves with every error
/// source: the covariance its own angle readings give (independent of every other point's), and
/// its derivatives with respect to the shared sources (intrinsics, poses).
#[derive(Debug, Clone)]
struct Sensitivity<const R: usize> {
    /// The covariance from the point's own table readings.
    angles: SMatrix<f64, R, R>,
    /// `∂/∂intrinsics` for each station whose intrinsics have a covariance (station, block).
    intrinsics: Vec<(usize, SMatrix<f64, R, INTRINSIC_COUNT>)>,
    /// `∂/∂pose tangent` for each station ≥ 1, if the system has a pose covariance.
    poses: Vec<(usize, SMatrix<f64, R, 6>)>,
}

impl Sensitivity<3> {
    /// The sensitivity of `u · x` for this point `x`.
    fn along(&self, u: &Vector3<f64>) -> Sensitivity<1> {
        let ut = u.transpose();
        Sensitivity {
            angles: ut * self.angles * u,
            intrinsics: self.intrinsics.iter().map(|(s, j)| (*s, ut * j)).collect(),
            poses: self.poses.iter().map(|(s, j)| (*s, ut * j)).collect(),
        }
    }
}

impl Sensitivity<1> {
    /// The sensitivity of `self − other` for quantities of two different points (their angle
    /// errors are independent, so those variances add).
    fn minus(mut self, other: &Self) -> Self {
        self.angles += other.angles;
        for (s, j) in &other.intrinsics {
            match self.intrinsics.iter_mut().find(|(t, _)| t == s) {
                Some((_, mine)) => *mine -= j,
                None => self.intrinsics.push((*s, -j)),
            }
        }
        for (s, j) in &other.poses {
            match self.poses.iter_mut().find(|(t, _)| t == s) {
                Some((_, mine)) => *mine -= j,
                None => self.poses.push((*s, -j)),
            }
        }
        self
    }
}

/// One aim's sight line and its rates, the terms every sensitivity of the point is built from.
#[derive(Debug, Clone)]
struct AimTerms {
    station: usize,
    /// The sight line in the first station's frame.
    line_first: Line,
    /// ∂(point, direction)/∂(θ, φ), station frame.
    rates: SMatrix<f64, 6, 2>,
    /// ∂(point, direction)/∂intrinsics, station frame, if the intrinsics have a covariance.
    d_intrinsics: Option<SMatrix<f64, 6, INTRINSIC_COUNT>>,
}

/// A point's triangulation and the sensitivity of its coordinates.
#[derive(Debug, Clone)]
struct PointTerms {
    intersection: Intersection,
    aims: Vec<AimTerms>,
    sensitivity: Sensitivity<3>,
}

impl MeasuringSystem {
    /// The sight lines, in the first station's frame, of the stations that aimed (`Some`).
    pub fn sight_lines(&self, aims: &[Option<Angles>]) -> Vec<Line> {
        self.stations
            .iter()
            .zip(aims)
            .filter_map(|(s, a)| a.map(|a| s.pose.line_to_first(&s.station.sight_line(a))))
            .collect()
    }

    /// The 6×6 block of the pose covariance between stations `a` and `b` (both ≥ 1), if the
    /// system has one.
    pub fn pose_covariance_block(&self, a: usize, b: usize) -> Option<Matrix6<f64>> {
        let c = self.pose_covariance.as_ref()?;
        (a >= 1 && b >= 1 && 6 * a <= c.nrows() && 6 * b <= c.ncols())
            .then(|| Matrix6::from_fn(|i, j| c[(6 * (a - 1) + i, 6 * (b - 1) + j)]))
    }

    /// Triangulates each point of `aims` (one entry per station, `None` where a station did not
    /// aim) with its 1σ ellipsoid and the miss of every pair of its sight lines with its σ,
    /// and the length of every pair of points in `pairs` with its σ.
    ///
    /// First order, `J Σ Jᵀ`: a point's Jacobian with respect to each of its sight lines
    /// ([`point_jacobians`]) chained with the line's with respect to the table angles (exact
    /// rates), the pose (`R ← Exp(δω) R`, `T ← T + δT`) and the intrinsics
    /// ([`Station::sight_line_intrinsics_jacobian`]). Time and memory are linear in the points
    /// and pairs (no joint covariance of all points is formed; see
    /// [`MeasuringSystem::joint_covariance`] for that).
    pub fn measure(
        &self,
        aims: &[Vec<Option<Angles>>],
        pairs: &[[usize; 2]],
    ) -> Result<Measurement, MeasureError> {
        self.check(aims)?;
        for (pair, &[a, b]) in pairs.iter().enumerate() {
            if a == b || a >= aims.len() || b >= aims.len() {
                return Err(MeasureError::BadPair {
                    pair,
                    ends: [a, b],
                    count: aims.len(),
                });
            }
        }
        let points = aims
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let terms = self.point_terms(k, a)?;
                let covariance_mm2 =
                    terms.sensitivity.angles + self.shared(&terms.sensitivity, &terms.sensitivity);
                let misses = self.misses(&terms);
                Ok(MeasuredPoint {
                    intersection: terms.intersection,
                    ellipsoid: Ellipsoid::from_covariance(&covariance_mm2),
                    covariance_mm2,
                    misses,
                })
            })
            .collect::<Result<Vec<_>, MeasureError>>()?;
        let lengths = pairs
            .iter()
            .map(|&[a, b]| {
                // Recomputed rather than kept for every point: memory stays O(1) per point.
                let (ta, tb) = (
                    self.point_terms(a, &aims[a])?,
                    self.point_terms(b, &aims[b])?,
                );
                let diff = ta.intersection.point_mm - tb.intersection.point_mm;
                let length_mm = diff.norm();
                let sigma_mm = match diff.try_normalize(1e-12) {
                    Some(u) => {
                        let g = ta.sensitivity.along(&u).minus(&tb.sensitivity.along(&u));
                        (g.angles + self.shared(&g, &g))[(0, 0)].max(0.0).sqrt()
                    }
                    None => 0.0,
                };
                Ok(MeasuredLength {
                    ends: [a, b],
                    length_mm,
                    sigma_mm,
                })
            })
            .collect::<Result<Vec<_>, MeasureError>>()?;
        Ok(Measurement { points, lengths })
    }

    /// The joint covariance of all the points of `aims` (3m × 3m, mm²), for a few points: it is
    /// O(m²) in memory, which [`MeasuringSystem::measure`] avoids.
    pub fn joint_covariance(&self, aims: &[Vec<Option<Angles>>]) -> Result<Mat<f64>, MeasureError> {
        self.check(aims)?;
        let terms = aims
            .iter()
            .enumerate()
            .map(|(k, a)| self.point_terms(k, a))
            .collect::<Result<Vec<_>, _>>()?;
        let mut joint = Mat::zeros(3 * aims.len(), 3 * aims.len());
        for (a, ta) in terms.iter().enumerate() {
            for (b, tb) in terms.iter().enumerate() {
                let mut c = self.shared(&ta.sensitivity, &tb.sensitivity);
                if a == b {
                    c += ta.sensitivity.angles;
                }
                for i in 0..3 {
                    for j in 0..3 {
                        joint[(3 * a + i, 3 * b + j)] = c[(i, j)];
                    }
                }
            }
        }
        Ok(joint)
    }

    fn check(&self, aims: &[Vec<Option<Angles>>]) -> Result<(), MeasureError> {
        for (point, a) in aims.iter().enumerate() {
            if a.len() != self.stations.len() {
                return Err(MeasureError::WrongAimCount {
                    point,
                    given: a.len(),
                    stations: self.stations.len(),
                });
            }
        }
        let needed = 6 * self.stations.len().saturating_sub(1);
        if let Some(c) = self
            .pose_covariance
            .as_ref()
            .filter(|c| c.nrows() != needed || c.ncols() != needed)
        {
            return Err(MeasureError::PoseCovarianceSize {
                rows: c.nrows(),
                cols: c.ncols(),
                stations: self.stations.len(),
                needed,
            });
        }
        Ok(())
    }

    /// Point `point`'s triangulation and the sensitivity of its coordinates.
    fn point_terms(
        &self,
        point: usize,
        aims: &[Option<Angles>],
    ) -> Result<PointTerms, MeasureError> {
        let terms: Vec<AimTerms> = aims
            .iter()
            .enumerate()
            .filter_map(|(s, a)| a.map(|a| (s, a)))
            .map(|(s, angles)| {
                let station = &self.stations[s];
                let (line, rates) = station.station.sight_line_with_rates(angles);
                AimTerms {
                    station: s,
                    line_first: station.pose.line_to_first(&line),
                    rates: rates.to_matrix(),
                    d_intrinsics: station
                        .intrinsics_covariance
                        .map(|_| station.station.sight_line_intrinsics_jacobian(angles)),
                }
            })
            .collect();
        let lines: Vec<Line> = terms.iter().map(|t| t.line_first).collect();
        let intersection =
            triangulate(&lines).map_err(|source| MeasureError::Triangulation { point, source })?;
        // `triangulate` succeeded, so the normal matrix is invertible.
        let d_point =
            point_jacobians(&lines, &intersection.point_mm).ok_or(MeasureError::Triangulation {
                point,
                source: TriangulationError::NearlyParallel {
                    angle_rad: intersection.angle_rad,
                },
            })?;
        let sensitivity = self.sensitivity(&terms, &d_point);
        Ok(PointTerms {
            intersection,
            aims: terms,
            sensitivity,
        })
    }

    /// The miss of every pair of a point's sight lines with its σ. For lines i, j with unit
    /// common normal n and feet at `p + t d`, the signed miss `n·(p_i − p_j)` moves by
    /// `n·(δp_i + t_i δd_i) − n·(δp_j + t_j δd_j)` (the turn of n does not change it to first
    /// order).
    fn misses(&self, point: &PointTerms) -> Vec<PairMiss> {
        let mut out = Vec::new();
        for (i, a) in point.aims.iter().enumerate() {
            for b in &point.aims[i + 1..] {
                let (la, lb) = (&a.line_first, &b.line_first);
                let Some(n) = la.direction.cross(&lb.direction).try_normalize(1e-12) else {
                    continue;
                };
                let w = la.point_mm - lb.point_mm;
                let c = la.direction.dot(&lb.direction);
                let (dw_a, dw_b) = (la.direction.dot(&w), lb.direction.dot(&w));
                let den = 1.0 - c * c;
                let (t_a, t_b) = ((c * dw_b - dw_a) / den, (dw_b - c * dw_a) / den);
                let nt = n.transpose();
                let blocks = [(nt, nt * t_a), (-nt, -nt * t_b)];
                let g = self.sensitivity(&[a.clone(), b.clone()], &blocks);
                let variance = (g.angles + self.shared(&g, &g))[(0, 0)];
                out.push(PairMiss {
                    stations: [a.station, b.station],
                    miss_mm: n.dot(&w).abs(),
                    sigma_mm: variance.max(0.0).sqrt(),
                });
            }
        }
        out
    }

    /// The sensitivity of a quantity whose derivatives with respect to each aim's sight line in
    /// the first frame are `blocks[k] = (∂/∂point, ∂/∂direction)`.
    fn sensitivity<const R: usize>(
        &self,
        aims: &[AimTerms],
        blocks: &[(SMatrix<f64, R, 3>, SMatrix<f64, R, 3>)],
    ) -> Sensitivity<R> {
        let mut out = Sensitivity {
            angles: SMatrix::zeros(),
            intrinsics: Vec::new(),
            poses: Vec::new(),
        };
        let variance = self.angle_sigma_rad.powi(2);
        for (aim, (d_p, d_d)) in aims.iter().zip(blocks) {
            let station = &self.stations[aim.station];
            let r = *station.pose.first_from_station.matrix();
            // ∂/∂(point, direction) of the line in its station's frame.
            let mut to_station = SMatrix::<f64, R, 6>::zeros();
            to_station
                .fixed_view_mut::<R, 3>(0, 0)
                .copy_from(&(d_p * r));
            to_station
                .fixed_view_mut::<R, 3>(0, 3)
                .copy_from(&(d_d * r));
            let m = to_station * aim.rates;
            out.angles += m * m.transpose() * variance;
            if let Some(d_line) = &aim.d_intrinsics {
                out.intrinsics.push((aim.station, to_station * d_line));
            }
            if aim.station > 0 && self.pose_covariance.is_some() {
                // R ← Exp(δω) R turns R p and R d (not the translation).
                let p = aim.line_first.point_mm - station.pose.translation_mm;
                let d = aim.line_first.direction.into_inner();
                let d_omega = -(d_p * p.cross_matrix() + d_d * d.cross_matrix());
                let mut block = SMatrix::<f64, R, 6>::zeros();
                block.fixed_view_mut::<R, 3>(0, 0).copy_from(&d_omega);
                block.fixed_view_mut::<R, 3>(0, 3).copy_from(d_p);
                out.poses.push((aim.station, block));
            }
        }
        out
    }

    /// The covariance between two quantities through the shared error sources.
    fn shared<const A: usize, const B: usize>(
        &self,
        x: &Sensitivity<A>,
        y: &Sensitivity<B>,
    ) -> SMatrix<f64, A, B> {
        let mut c = SMatrix::<f64, A, B>::zeros();
        for (s, jx) in &x.intrinsics {
            let Some(cov) = &self.stations[*s].intrinsics_covariance else {
                continue;
            };
            for (_, jy) in y.intrinsics.iter().filter(|(t, _)| t == s) {
                c += jx * cov * jy.transpose();
            }
        }
        for (s, jx) in &x.poses {
            for (t, jy) in &y.poses {
                if let Some(block) = self.pose_covariance_block(*s, *t) {
                    c += jx * block * jy.transpose();
                }
            }
        }
        c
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
    let d_angles = station.sight_line_with_rates(angles).1.to_matrix();
    let d_intrinsics = station.sight_line_intrinsics_jacobian(angles);
    d_angles * d_angles.transpose() * angle_sigma_rad.powi(2)
        + d_intrinsics * intrinsics_covariance * d_intrinsics.transpose()
}

#[cfg(test)]
mod tests {
    use super::super::paper;
    use super::super::station::tests::skewed_station;
    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    /// The paper's simulated system (Table I stations, §V A's pose) and a third station, with a
    /// covariance on every error source (the poses' joint covariance with cross blocks), and
    /// aims at Table II's validation points that miss by millimetres (the second station's θ and
    /// the third's φ off by 1 mrad, so the misses are far from zero and differentiable).
    fn paper_system() -> (MeasuringSystem, Vec<Vec<Option<Angles>>>) {
        let stations = [
            paper::table1_left(),
            paper::table1_right(),
            paper::table1_right(),
        ];
        let third = Pose {
            first_from_station: Rotation3::from_axis_angle(&Vector3::y_axis(), 10f64.to_radians()),
            translation_mm: Vector3::new(2500.0, 1800.0, -1000.0),
        };
        let poses = [Pose::identity(), paper::paper_right_pose(), third];
        let aims: Vec<Vec<Option<Angles>>> = paper::TABLE2_TRUTH_MM
            .iter()
            .enumerate()
            .map(|(k, x)| {
                let x = Vector3::from(*x);
                stations
                    .iter()
                    .zip(&poses)
                    .enumerate()
                    .map(|(s, (station, pose))| {
                        let mut a = station.aim(&pose.point_from_first(&x)).unwrap();
                        match s {
                            1 => a.theta_rad += 1e-3,
                            2 => a.phi_rad -= 1e-3,
                            _ => {}
                        }
                        // Every third point is not aimed at by the third station.
                        (s != 2 || k % 3 != 0).then_some(a)
                    })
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
        let block = Matrix6::from_fn(|i, j| match (i < 3, j < 3, i == j) {
            (true, true, true) => 1e-9,
            (false, false, true) => 1.0,
            (true, false, _) | (false, true, _) => 1e-5,
            _ => 0.0,
        });
        let scale = [[1.0, 0.4], [0.4, 1.0]];
        let pose_covariance =
            Mat::from_fn(12, 12, |i, j| scale[i / 6][j / 6] * block[(i % 6, j % 6)]);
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
                })
                .collect(),
            pose_covariance: Some(pose_covariance),
            angle_sigma_rad: 1e-4,
        };
        (system, aims)
    }

    /// One error source of the numeric propagation.
    #[derive(Debug, Clone, Copy)]
    enum Source {
        Angle {
            point: usize,
            station: usize,
            phi: bool,
        },
        Intrinsic {
            station: usize,
            k: usize,
        },
        Pose {
            station: usize,
            k: usize,
        },
    }

    /// Every source with its step, and their covariance.
    fn sources(
        system: &MeasuringSystem,
        aims: &[Vec<Option<Angles>>],
    ) -> (Vec<(Source, f64)>, Mat<f64>) {
        let mut list = Vec::new();
        for (point, row) in aims.iter().enumerate() {
            for (station, a) in row.iter().enumerate() {
                if a.is_some() {
                    for phi in [false, true] {
                        list.push((
                            Source::Angle {
                                point,
                                station,
                                phi,
                            },
                            1e-7,
                        ));
                    }
                }
            }
        }
        for station in 0..system.stations.len() {
            for k in 0..INTRINSIC_COUNT {
                let h = if k % 6 < 3 { 1e-4 } else { 1e-7 };
                list.push((Source::Intrinsic { station, k }, h));
            }
        }
        for station in 1..system.stations.len() {
            for k in 0..6 {
                list.push((Source::Pose { station, k }, if k < 3 { 1e-7 } else { 1e-4 }));
            }
        }
        let n = list.len();
        let cov = Mat::from_fn(n, n, |i, j| match (list[i].0, list[j].0) {
            (Source::Angle { .. }, Source::Angle { .. }) if i == j => {
                system.angle_sigma_rad.powi(2)
            }
            (Source::Intrinsic { station: s, k }, Source::Intrinsic { station: t, k: l })
                if s == t =>
            {
                system.stations[s].intrinsics_covariance.unwrap()[(k, l)]
            }
            (Source::Pose { station: s, k }, Source::Pose { station: t, k: l }) => {
                system.pose_covariance_block(s, t).unwrap()[(k, l)]
            }
            _ => 0.0,
        });
        (list, cov)
    }

    /// `f` of the system and aims with one source moved by `h`.
    fn moved<T>(
        system: &MeasuringSystem,
        aims: &[Vec<Option<Angles>>],
        source: Source,
        h: f64,
        f: impl Fn(&MeasuringSystem, &[Vec<Option<Angles>>]) -> T,
    ) -> T {
        let mut system = system.clone();
        let mut aims = aims.to_vec();
        match source {
            Source::Angle {
                point,
                station,
                phi,
            } => {
                let a = aims[point][station].as_mut().unwrap();
                if phi {
                    a.phi_rad += h
                } else {
                    a.theta_rad += h
                }
            }
            Source::Intrinsic { station, k } => {
                let s = &mut system.stations[station].station;
                let mut params = s.to_params();
                params[k] += h;
                *s = Station::from_params(&params).unwrap();
            }
            Source::Pose { station, k } => {
                let mut d = [0.0; 6];
                d[k] = h;
                let p = &mut system.stations[station].pose;
                *p = p.retracted(&d);
            }
        }
        f(&system, &aims)
    }

    /// The covariance of `f` (a vector) by central differences over every source.
    fn numeric_covariance(
        system: &MeasuringSystem,
        aims: &[Vec<Option<Angles>>],
        f: impl Fn(&MeasuringSystem, &[Vec<Option<Angles>>]) -> Vec<f64>,
    ) -> Mat<f64> {
        let (list, cov) = sources(system, aims);
        let m = f(system, aims).len();
        let mut jacobian = Mat::zeros(m, list.len());
        for (k, (source, h)) in list.iter().enumerate() {
            let plus = moved(system, aims, *source, *h, &f);
            let minus = moved(system, aims, *source, -*h, &f);
            for i in 0..m {
                jacobian[(i, k)] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        &jacobian * &cov * jacobian.transpose()
    }

    fn points_of(system: &MeasuringSystem, aims: &[Vec<Option<Angles>>]) -> Vec<f64> {
        aims.iter()
            .flat_map(|a| {
                triangulate(&system.sight_lines(a))
                    .unwrap()
                    .point_mm
                    .iter()
                    .copied()
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    fn worst_relative(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        let mut worst: f64 = 0.0;
        for i in 0..a.nrows() {
            for j in 0..a.ncols() {
                let scale = (a[(i, i)] * a[(j, j)]).sqrt();
                worst = worst.max((a[(i, j)] - b[(i, j)]).abs() / scale);
            }
        }
        worst
    }

    #[test]
    fn the_analytic_propagation_matches_central_differences() {
        let (system, aims) = paper_system();
        let joint = system.joint_covariance(&aims).unwrap();
        let numeric = numeric_covariance(&system, &aims, points_of);
        let worst = worst_relative(&joint, &numeric);
        assert!(
            worst < 1e-5,
            "largest difference {worst:e} of the correlation scale"
        );
        // `measure` gives the same diagonal blocks and lengths without the joint matrix.
        let pairs = [[0, 1], [4, 9], [2, 17]];
        let m = system.measure(&aims, &pairs).unwrap();
        for (k, p) in m.points.iter().enumerate() {
            for i in 0..3 {
                for j in 0..3 {
                    let want = joint[(3 * k + i, 3 * k + j)];
                    assert!(
                        (p.covariance_mm2[(i, j)] - want).abs()
                            <= 1e-12 * joint[(3 * k, 3 * k)].max(1.0)
                    );
                }
            }
        }
        for (l, &[a, b]) in m.lengths.iter().zip(&pairs) {
            let u =
                (m.points[a].intersection.point_mm - m.points[b].intersection.point_mm).normalize();
            let c = |x: usize, y: usize| Matrix3::from_fn(|i, j| joint[(3 * x + i, 3 * y + j)]);
            let var = (u.transpose() * (c(a, a) + c(b, b) - c(a, b) - c(b, a)) * u)[(0, 0)];
            assert!(
                (l.sigma_mm - var.sqrt()).abs() < 1e-9 * var.sqrt(),
                "{} vs {}",
                l.sigma_mm,
                var.sqrt()
            );
        }
    }

    #[test]
    fn the_miss_sigma_matches_central_differences() {
        let (system, aims) = paper_system();
        let m = system.measure(&aims, &[]).unwrap();
        let misses = |system: &MeasuringSystem, aims: &[Vec<Option<Angles>>]| -> Vec<f64> {
            aims.iter()
                .flat_map(|a| {
                    let lines: Vec<(usize, Line)> = system
                        .stations
                        .iter()
                        .zip(a)
                        .enumerate()
                        .filter_map(|(s, (st, a))| {
                            a.map(|a| (s, st.pose.line_to_first(&st.station.sight_line(a))))
                        })
                        .collect();
                    let mut out = Vec::new();
                    for i in 0..lines.len() {
                        for j in i + 1..lines.len() {
                            out.push(triangulate(&[lines[i].1, lines[j].1]).unwrap().miss_mm);
                        }
                    }
                    out
                })
                .collect()
        };
        let numeric = numeric_covariance(&system, &aims, misses);
        let ours: Vec<&PairMiss> = m.points.iter().flat_map(|p| &p.misses).collect();
        assert_eq!(ours.len(), numeric.nrows());
        let values = misses(&system, &aims);
        for (k, pair) in ours.iter().enumerate() {
            assert!((pair.miss_mm - values[k]).abs() < 1e-9);
            // Far from zero on the scale of the steps (1e-7 rad at metres: 1e-3 mm), where |s| is smooth.
            assert!(pair.miss_mm > 0.05, "miss {}", pair.miss_mm);
            let want = numeric[(k, k)].sqrt();
            assert!(
                (pair.sigma_mm - want).abs() < 1e-5 * want,
                "{} vs {want}",
                pair.sigma_mm
            );
        }
    }

    #[test]
    fn bad_pairs_and_a_mis_sized_pose_covariance_are_refused() {
        let (mut system, aims) = paper_system();
        assert!(matches!(
            system.measure(&aims, &[[3, 3]]),
            Err(MeasureError::BadPair { pair: 0, .. })
        ));
        assert!(matches!(
            system.measure(&aims, &[[0, 99]]),
            Err(MeasureError::BadPair { .. })
        ));
        system.pose_covariance = Some(Mat::zeros(6, 6));
        assert!(matches!(
            system.measure(&aims, &[]),
            Err(MeasureError::PoseCovarianceSize { needed: 12, .. })
        ));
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
