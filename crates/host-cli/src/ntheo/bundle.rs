//! The extrinsic calibration ([W] §IV, Eqs. 10–14) as a bundle adjustment: every station's pose
//! relative to the first and every target point, estimated jointly.
//!
//! - Observations: for each target, each station's sight line at its table angles. The residual
//!   of one is the target's perpendicular offset from the line (the coplanarity of [W] Eq. 11
//!   made metric), expressed as the pair of angle corrections `(δθ, δφ)` that would move the line
//!   onto the target, divided by the angle σ: whitened, so the adjustment weighs near and far
//!   targets as the tables' noise does and its covariance is the a-priori one.
//! - Bars: the length residual `(|X_a − X_b| − L)/σ_L` (the scale bar as an observed parameter,
//!   not a hard constraint; [W] Eq. 14 with its misprinted signs corrected to `+`).
//! - Start: closed form ([`super::relative`]), no hand-typed guess.
//! - [W]'s gross-error step: a first adjustment without the bars (the beams' lever arms fix the
//!   scale only weakly), then each bar's length is compared with its certified length after a
//!   common (median) scale; bars off by more than the threshold are rejected and the adjustment
//!   is re-solved with the remaining bars.
//!
//! Rotations are estimated on SO(3) (`R ← Exp(δω) R`), not as nine numbers with [W]'s
//! orthogonality penalties (Eqs. 12–13).

use faer::MatMut;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Matrix6, Vector3};

use super::aims::AimSet;
use super::line::Line;
use super::pose::Pose;
use super::relative::{RelativeError, initial_pose, station_centre};
use super::station::Station;
use super::triangulate::triangulate;
use crate::lm::{self, EvalError, Options, Problem};

/// Settings of the calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct BundleOptions {
    /// 1σ of a table angle, rad.
    pub angle_sigma_rad: f64,
    /// Reject a bar whose leave-one-out length error exceeds this many of its predicted σ
    /// (used unless `reject_mm` is given).
    pub reject_sigma: f64,
    /// Reject a bar whose leave-one-out length error exceeds this, mm ([W]'s "threshold value
    /// set in advance"; the paper gives no figure).
    pub reject_mm: Option<f64>,
    /// Fewest bars that must remain after rejection.
    pub min_bars: usize,
    /// The solver's options.
    pub lm: Options,
}

impl Default for BundleOptions {
    fn default() -> Self {
        Self {
            angle_sigma_rad: super::sim::PAPER_ANGLE_SIGMA_RAD,
            reject_sigma: 4.0,
            reject_mm: None,
            min_bars: 1,
            lm: Options::default(),
        }
    }
}

/// The calibration cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    /// The aims name a different number of stations than were given.
    #[error("the aims are for {aims} stations but {given} station files were given")]
    StationCount {
        /// In the aims.
        aims: usize,
        /// Given.
        given: usize,
    },
    /// Fewer than two stations: there is nothing to calibrate.
    #[error("an extrinsic calibration needs at least two stations")]
    OneStation,
    /// A target is aimed at by fewer than two stations, so it constrains nothing.
    #[error("target {name:?} is aimed at by {count} station(s); every target needs two")]
    TargetSeenOnce {
        /// Target name.
        name: String,
        /// Stations that aimed at it.
        count: usize,
    },
    /// Fewer bars than needed to fix the scale (none given, or too few left after rejection).
    #[error(
        "{remaining} bar(s) left (of {given}; {rejected} rejected), at least {needed} needed to fix the scale"
    )]
    TooFewBars {
        /// Bars given.
        given: usize,
        /// Rejected as gross errors.
        rejected: usize,
        /// Left.
        remaining: usize,
        /// Needed.
        needed: usize,
    },
    /// The angle σ is not a positive number.
    #[error("angle sigma {0} rad must be positive")]
    BadSigma(f64),
    /// The closed-form start failed.
    #[error(transparent)]
    Start(#[from] RelativeError),
    /// A target's sight lines are parallel at the start.
    #[error("target {name:?}: the sight lines are parallel, so it cannot be triangulated")]
    ParallelSightLines {
        /// Target name.
        name: String,
    },
    /// A sight line does not move when its table angles change (the beam along the vertical
    /// axis), so the angle noise cannot be mapped onto the offset.
    #[error("target {name:?}, station {station}: the sight line is insensitive to one table angle")]
    InsensitiveAim {
        /// Target name.
        name: String,
        /// Station index.
        station: usize,
    },
    /// The solver could not start.
    #[error("solver: {0}")]
    Solver(#[from] lm::SolveError),
    /// The solver did not converge (the message says why).
    #[error("the adjustment did not converge: {0:?}")]
    NoConvergence(lm::Termination),
    /// The covariance at the solution is not available.
    #[error("covariance: {0}")]
    Covariance(#[from] lm::CovarianceError),
}

/// One bar's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct BarReport {
    /// Index in the aim set.
    pub index: usize,
    /// Certified length, mm.
    pub certified_mm: f64,
    /// The length between the two adjusted end points, mm (a rejected bar's ends are still
    /// adjusted as targets, only its length is not used).
    pub length_mm: f64,
    /// `length_mm − certified_mm`.
    pub error_mm: f64,
    /// 1σ of `length_mm` from the adjustment's covariance, mm.
    pub sigma_mm: f64,
    /// The gross-error screen's length error, mm: the length from an adjustment that leaves
    /// this bar out, minus the certified length (`None` for a lone bar, which cannot be
    /// screened).
    pub screening_error_mm: Option<f64>,
    /// 1σ of `screening_error_mm`, mm.
    pub screening_sigma_mm: Option<f64>,
    /// Rejected as a gross error.
    pub rejected: bool,
}

/// One target's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetReport {
    /// Adjusted position in the first station's frame, mm.
    pub point_mm: Vector3<f64>,
    /// Its covariance, mm².
    pub covariance_mm2: Matrix3<f64>,
    /// Perpendicular distance from each station's adjusted sight line (`None` if not aimed), mm.
    pub distances_mm: Vec<Option<f64>>,
    /// Miss distance of the triangulation with the adjusted poses, mm.
    pub miss_mm: f64,
}

/// The result of an extrinsic calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// `first_from_station` for every station (the first is the identity).
    pub poses: Vec<Pose>,
    /// The a-priori 6×6 covariance of each pose in its tangent `[δω (rad), δT (mm)]` (zero for
    /// the first).
    pub pose_covariances: Vec<Matrix6<f64>>,
    /// Targets.
    pub targets: Vec<TargetReport>,
    /// Bars.
    pub bars: Vec<BarReport>,
    /// The a-posteriori variance factor s² of the whitened residuals (≈ 1 when the angle σ is
    /// right).
    pub variance_factor: f64,
    /// RMS of the angle corrections, rad.
    pub rms_angle_rad: f64,
    /// Solver iterations of the final adjustment.
    pub iterations: usize,
}

/// The estimated state: poses of stations 1.. and the target points.
#[derive(Debug, Clone, PartialEq)]
struct State {
    poses: Vec<Pose>,
    points_mm: Vec<Vector3<f64>>,
}

/// One observation's fixed data: the measured line in its station's frame, the basis across it
/// and the whitening that maps an offset to angle corrections in units of σ.
#[derive(Debug, Clone, Copy)]
struct Observation {
    target: usize,
    station: usize,
    line: Line,
    across: Matrix3x2<f64>,
    whiten: Matrix2<f64>,
}

#[derive(Debug)]
struct BundleProblem<'a> {
    observations: Vec<Observation>,
    bars: Vec<(usize, usize, f64, f64)>,
    station_count: usize,
    target_names: &'a [String],
}

impl BundleProblem<'_> {
    fn pose_columns(&self, station: usize) -> Option<usize> {
        (station > 0).then(|| 6 * (station - 1))
    }

    fn point_column(&self, target: usize) -> usize {
        6 * (self.station_count - 1) + 3 * target
    }
}

fn pose_of(state: &State, station: usize) -> Pose {
    if station == 0 {
        Pose::identity()
    } else {
        state.poses[station - 1]
    }
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    v.cross_matrix()
}

impl Problem for BundleProblem<'_> {
    type Params = State;

    fn residual_count(&self) -> usize {
        2 * self.observations.len() + self.bars.len()
    }

    fn tangent_dim(&self) -> usize {
        6 * (self.station_count - 1) + 3 * self.target_names.len()
    }

    fn param_names(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.tangent_dim());
        for s in 1..self.station_count {
            for c in ["rx_rad", "ry_rad", "rz_rad", "tx_mm", "ty_mm", "tz_mm"] {
                names.push(format!("station{s}.{c}"));
            }
        }
        for t in self.target_names {
            for c in ["x_mm", "y_mm", "z_mm"] {
                names.push(format!("{t}.{c}"));
            }
        }
        names
    }

    fn evaluate(
        &self,
        p: &State,
        residuals: &mut [f64],
        mut jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        for (k, obs) in self.observations.iter().enumerate() {
            let pose = pose_of(p, obs.station);
            let x = p.points_mm[obs.target];
            let r_t = pose.first_from_station.inverse();
            let x_in_station = r_t * (x - pose.translation_mm);
            let offset = obs.across.transpose() * (x_in_station - obs.line.point_mm);
            let r = obs.whiten * offset;
            residuals[2 * k] = r.x;
            residuals[2 * k + 1] = r.y;
            if let Some(jac) = jacobian.as_mut() {
                let a = obs.whiten * obs.across.transpose() * r_t.matrix();
                let col = self.point_column(obs.target);
                for i in 0..2 {
                    for j in 0..3 {
                        jac[(2 * k + i, col + j)] = a[(i, j)];
                    }
                }
                if let Some(pc) = self.pose_columns(obs.station) {
                    // x_s = Rᵀ (x − T); R ← Exp(δω) R gives ∂x_s/∂δω = Rᵀ [x − T]×.
                    let d_omega = a * skew(&(x - pose.translation_mm));
                    for i in 0..2 {
                        for j in 0..3 {
                            jac[(2 * k + i, pc + j)] = d_omega[(i, j)];
                            jac[(2 * k + i, pc + 3 + j)] = -a[(i, j)];
                        }
                    }
                }
            }
        }
        let base = 2 * self.observations.len();
        for (k, &(a, b, length, sigma)) in self.bars.iter().enumerate() {
            let diff = p.points_mm[a] - p.points_mm[b];
            let norm = diff.norm();
            if norm < 1e-9 {
                return Err(EvalError::at_block(
                    base + k,
                    "both ends of a bar at one point",
                ));
            }
            residuals[base + k] = (norm - length) / sigma;
            if let Some(jac) = jacobian.as_mut() {
                let u = diff / (norm * sigma);
                let (ca, cb) = (self.point_column(a), self.point_column(b));
                for j in 0..3 {
                    jac[(base + k, ca + j)] = u[j];
                    jac[(base + k, cb + j)] = -u[j];
                }
            }
        }
        Ok(())
    }

    fn retract(&self, p: &State, delta: &[f64]) -> State {
        let poses = p
            .poses
            .iter()
            .enumerate()
            .map(|(k, pose)| {
                let mut d = [0.0; 6];
                d.copy_from_slice(&delta[6 * k..6 * k + 6]);
                pose.retracted(&d)
            })
            .collect();
        let base = 6 * p.poses.len();
        let points_mm = p
            .points_mm
            .iter()
            .enumerate()
            .map(|(k, x)| {
                x + Vector3::new(
                    delta[base + 3 * k],
                    delta[base + 3 * k + 1],
                    delta[base + 3 * k + 2],
                )
            })
            .collect();
        State { poses, points_mm }
    }

    fn tangent_magnitudes(&self, p: &State, magnitudes: &mut [f64]) {
        for (k, pose) in p.poses.iter().enumerate() {
            magnitudes[6 * k..6 * k + 3].fill(1.0);
            for j in 0..3 {
                magnitudes[6 * k + 3 + j] = pose.translation_mm[j].abs().max(1.0);
            }
        }
        let base = 6 * p.poses.len();
        for (k, x) in p.points_mm.iter().enumerate() {
            for j in 0..3 {
                magnitudes[base + 3 * k + j] = x[j].abs().max(1.0);
            }
        }
    }
}

/// Calibrates the poses of `stations[1..]` relative to `stations[0]` from `aims`.
pub fn calibrate(
    stations: &[Station],
    aims: &AimSet,
    options: &BundleOptions,
) -> Result<Calibration, CalibrateError> {
    let sigma = options.angle_sigma_rad;
    if !(sigma > 0.0 && sigma.is_finite()) {
        return Err(CalibrateError::BadSigma(sigma));
    }
    if aims.station_count != stations.len() {
        return Err(CalibrateError::StationCount {
            aims: aims.station_count,
            given: stations.len(),
        });
    }
    if stations.len() < 2 {
        return Err(CalibrateError::OneStation);
    }
    let names: Vec<String> = aims.targets.iter().map(|t| t.name.clone()).collect();
    // Measured sight lines in each station's own frame.
    let lines: Vec<Vec<Option<Line>>> = aims
        .targets
        .iter()
        .map(|t| {
            t.aims
                .iter()
                .zip(stations)
                .map(|(a, s)| a.map(|a| s.sight_line(a)))
                .collect()
        })
        .collect();
    for (t, l) in aims.targets.iter().zip(&lines) {
        let count = l.iter().flatten().count();
        if count < 2 {
            return Err(CalibrateError::TargetSeenOnce {
                name: t.name.clone(),
                count,
            });
        }
    }
    if aims.bars.len() < options.min_bars.max(1) {
        return Err(CalibrateError::TooFewBars {
            given: aims.bars.len(),
            rejected: 0,
            remaining: aims.bars.len(),
            needed: options.min_bars.max(1),
        });
    }
    let start = initial_state(stations, aims, &lines)?;

    let all: Vec<usize> = (0..aims.bars.len()).collect();
    let full = adjust(stations, aims, &lines, &names, &all, start, options)?;
    let (kept, screening) = screen_bars(stations, aims, &lines, &names, &full, options)?;
    if kept.len() < options.min_bars.max(1) {
        return Err(CalibrateError::TooFewBars {
            given: aims.bars.len(),
            rejected: aims.bars.len() - kept.len(),
            remaining: kept.len(),
            needed: options.min_bars.max(1),
        });
    }
    let fixed = if kept.len() == all.len() {
        full
    } else {
        adjust(stations, aims, &lines, &names, &kept, full.state, options)?
    };
    Ok(report(
        stations, aims, &lines, &kept, &screening, fixed, sigma,
    ))
}

/// A bar's screening outcome: its length from an adjustment that leaves it out, minus its
/// certified length, and the 1σ of that difference.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Screening {
    error_mm: f64,
    sigma_mm: f64,
}

/// [W]'s gross-error step (Eq. 14) made statistical: each bar in turn is left out, the others
/// fix the scale, and its length error is compared with its predicted σ (Baarda-style data
/// snooping); the worst bar beyond the threshold is rejected and the screen repeated, until none
/// is beyond it. A single bar cannot be screened (nothing else fixes the scale).
fn screen_bars(
    stations: &[Station],
    aims: &AimSet,
    lines: &[Vec<Option<Line>>],
    names: &[String],
    full: &Adjusted,
    options: &BundleOptions,
) -> Result<(Vec<usize>, Vec<Option<Screening>>), CalibrateError> {
    let mut kept: Vec<usize> = (0..aims.bars.len()).collect();
    let mut screening = vec![None; aims.bars.len()];
    while kept.len() >= 2 {
        let mut worst: Option<(usize, f64)> = None;
        for &bar in &kept {
            let others: Vec<usize> = kept.iter().copied().filter(|&k| k != bar).collect();
            let loo = adjust(
                stations,
                aims,
                lines,
                names,
                &others,
                full.state.clone(),
                options,
            )?;
            let b = &aims.bars[bar];
            let (length, var) = loo.length_mm(b.ends[0], b.ends[1], stations.len());
            let s = Screening {
                error_mm: length - b.length_mm,
                sigma_mm: (var + b.sigma_mm.powi(2)).sqrt(),
            };
            screening[bar] = Some(s);
            let excess = match options.reject_mm {
                Some(limit) => s.error_mm.abs() / limit,
                None => s.error_mm.abs() / (options.reject_sigma * s.sigma_mm),
            };
            if excess > 1.0 && worst.is_none_or(|(_, e)| excess > e) {
                worst = Some((bar, excess));
            }
        }
        match worst {
            Some((bar, _)) => kept.retain(|&k| k != bar),
            None => break,
        }
    }
    Ok((kept, screening))
}

/// The closed-form start: each station against the first, then the targets triangulated.
fn initial_state(
    stations: &[Station],
    aims: &AimSet,
    lines: &[Vec<Option<Line>>],
) -> Result<State, CalibrateError> {
    let c0 = station_centre(&stations[0]);
    let mut poses = Vec::with_capacity(stations.len() - 1);
    for (k, station) in stations.iter().enumerate().skip(1) {
        let common: Vec<usize> = (0..lines.len())
            .filter(|&t| lines[t][0].is_some() && lines[t][k].is_some())
            .collect();
        let pairs: Vec<(Line, Line)> = common
            .iter()
            .filter_map(|&t| Some((lines[t][0]?, lines[t][k]?)))
            .collect();
        let bars: Vec<(usize, usize, f64)> = aims
            .bars
            .iter()
            .filter_map(|b| {
                let a = common.iter().position(|&t| t == b.ends[0])?;
                let c = common.iter().position(|&t| t == b.ends[1])?;
                Some((a, c, b.length_mm))
            })
            .collect();
        poses.push(initial_pose(
            k,
            (c0, station_centre(station)),
            &pairs,
            &bars,
        )?);
    }
    let all_poses: Vec<Pose> = std::iter::once(Pose::identity())
        .chain(poses.iter().copied())
        .collect();
    let points_mm = aims
        .targets
        .iter()
        .zip(lines)
        .map(|(t, l)| {
            let in_first: Vec<Line> = l
                .iter()
                .zip(&all_poses)
                .filter_map(|(line, pose)| line.map(|line| pose.line_to_first(&line)))
                .collect();
            triangulate(&in_first).map(|h| h.point_mm).map_err(|_| {
                CalibrateError::ParallelSightLines {
                    name: t.name.clone(),
                }
            })
        })
        .collect::<Result<_, _>>()?;
    Ok(State { poses, points_mm })
}

#[derive(Debug)]
struct Adjusted {
    state: State,
    solution_cov: lm::Covariance,
    iterations: usize,
    residuals: Vec<f64>,
    observation_count: usize,
}

impl Adjusted {
    /// The covariance block of targets `a` and `b`, mm².
    fn point_covariance(&self, a: usize, b: usize, station_count: usize) -> Matrix3<f64> {
        let base = 6 * (station_count - 1);
        let cov = &self.solution_cov.unscaled;
        Matrix3::from_fn(|i, j| cov[(base + 3 * a + i, base + 3 * b + j)])
    }

    /// The distance between targets `a` and `b` (mm) and its variance (mm²).
    fn length_mm(&self, a: usize, b: usize, station_count: usize) -> (f64, f64) {
        let diff = self.state.points_mm[a] - self.state.points_mm[b];
        let length = diff.norm();
        let u = diff / length.max(f64::MIN_POSITIVE);
        let c = |i, j| self.point_covariance(i, j, station_count);
        let var = (u.transpose() * (c(a, a) + c(b, b) - c(a, b) - c(b, a)) * u)[(0, 0)];
        (length, var.max(0.0))
    }
}

/// One adjustment with the bars `bar_indices`, whitening fixed from `start`.
fn adjust(
    stations: &[Station],
    aims: &AimSet,
    lines: &[Vec<Option<Line>>],
    names: &[String],
    bar_indices: &[usize],
    start: State,
    options: &BundleOptions,
) -> Result<Adjusted, CalibrateError> {
    let mut observations = Vec::new();
    for (t, row) in lines.iter().enumerate() {
        for (s, line) in row.iter().enumerate() {
            let (Some(line), Some(angles)) = (line, aims.targets[t].aims[s]) else {
                continue;
            };
            let pose = pose_of(&start, s);
            let x_in_station = pose.point_from_first(&start.points_mm[t]);
            let d = line.direction.into_inner();
            let (e1, e2) = super::fit::tangent_basis(&d);
            let across = Matrix3x2::from_columns(&[e1, e2]);
            let (_, rates) = stations[s].sight_line_with_rates(angles);
            let along = line.station_of(&x_in_station);
            // How the line's crossing with the plane across it at the target moves per radian.
            let m_theta =
                -(across.transpose() * (rates.point_dtheta_mm + rates.direction_dtheta * along));
            let m_phi =
                -(across.transpose() * (rates.point_dphi_mm + rates.direction_dphi * along));
            let m = Matrix2::from_columns(&[m_theta, m_phi]) * options.angle_sigma_rad;
            let whiten = m
                .try_inverse()
                .filter(|_| m.determinant().abs() > 1e-12 * m.norm_squared())
                .ok_or_else(|| CalibrateError::InsensitiveAim {
                    name: names[t].clone(),
                    station: s,
                })?;
            observations.push(Observation {
                target: t,
                station: s,
                line: *line,
                across,
                whiten,
            });
        }
    }
    let bars = bar_indices
        .iter()
        .map(|&k| {
            let b = &aims.bars[k];
            (b.ends[0], b.ends[1], b.length_mm, b.sigma_mm.max(1e-9))
        })
        .collect();
    let problem = BundleProblem {
        observations,
        bars,
        station_count: stations.len(),
        target_names: names,
    };
    let solution = lm::solve(&problem, start, &options.lm)?;
    if !solution.termination.converged() {
        return Err(CalibrateError::NoConvergence(solution.termination));
    }
    let solution_cov = solution.covariance?;
    Ok(Adjusted {
        state: solution.params,
        solution_cov,
        iterations: solution.iterations,
        observation_count: problem.observations.len(),
        residuals: solution.residuals,
    })
}

fn report(
    stations: &[Station],
    aims: &AimSet,
    lines: &[Vec<Option<Line>>],
    kept: &[usize],
    screening: &[Option<Screening>],
    adjusted: Adjusted,
    angle_sigma_rad: f64,
) -> Calibration {
    let cov = &adjusted.solution_cov.unscaled;
    let n = stations.len();
    let mut poses = vec![Pose::identity()];
    poses.extend(adjusted.state.poses.iter().copied());
    let mut pose_covariances = vec![Matrix6::zeros()];
    for k in 0..stations.len() - 1 {
        pose_covariances.push(Matrix6::from_fn(|i, j| cov[(6 * k + i, 6 * k + j)]));
    }
    let targets = adjusted
        .state
        .points_mm
        .iter()
        .enumerate()
        .map(|(t, x)| {
            let in_first: Vec<Option<Line>> = lines[t]
                .iter()
                .zip(&poses)
                .map(|(l, p)| l.map(|l| p.line_to_first(&l)))
                .collect();
            let present: Vec<Line> = in_first.iter().flatten().copied().collect();
            TargetReport {
                point_mm: *x,
                covariance_mm2: adjusted.point_covariance(t, t, n),
                distances_mm: in_first
                    .iter()
                    .map(|l| l.map(|l| l.distance_to(x)))
                    .collect(),
                miss_mm: triangulate(&present).map_or(f64::NAN, |h| h.miss_mm),
            }
        })
        .collect();
    let bars = aims
        .bars
        .iter()
        .enumerate()
        .map(|(index, b)| {
            let (length_mm, var) = adjusted.length_mm(b.ends[0], b.ends[1], n);
            BarReport {
                index,
                certified_mm: b.length_mm,
                length_mm,
                error_mm: length_mm - b.length_mm,
                sigma_mm: var.sqrt(),
                screening_error_mm: screening[index].map(|s| s.error_mm),
                screening_sigma_mm: screening[index].map(|s| s.sigma_mm),
                rejected: !kept.contains(&index),
            }
        })
        .collect();
    let angle_sq: f64 = adjusted.residuals[..2 * adjusted.observation_count]
        .iter()
        .map(|r| r * r)
        .sum();
    Calibration {
        poses,
        pose_covariances,
        targets,
        bars,
        variance_factor: adjusted.solution_cov.s2,
        rms_angle_rad: (angle_sq / (2 * adjusted.observation_count).max(1) as f64).sqrt()
            * angle_sigma_rad,
        iterations: adjusted.iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::super::sim::{GrossError, SimConfig, SimRun, simulate};
    use super::*;

    fn noise_free(three_stations: bool) -> SimRun {
        simulate(&SimConfig {
            angle_sigma_rad: 0.0,
            three_stations,
            ..SimConfig::default()
        })
        .unwrap()
    }

    /// The angle between two rotations, from ‖R_a − R_b‖_F = 2√2 sin(θ/2) (no acos near 1).
    fn rotation_error_rad(a: &Pose, b: &Pose) -> f64 {
        let f = (a.first_from_station.matrix() - b.first_from_station.matrix()).norm();
        2.0 * (f / (2.0 * std::f64::consts::SQRT_2)).min(1.0).asin()
    }

    #[test]
    fn noise_free_aims_recover_the_poses_and_targets_exactly() {
        for three in [false, true] {
            let run = noise_free(three);
            let cal =
                calibrate(&run.stations, &run.calibration, &BundleOptions::default()).unwrap();
            for (est, truth) in cal.poses.iter().zip(&run.truth_poses) {
                assert!(
                    rotation_error_rad(est, truth) < 1e-10,
                    "{}",
                    rotation_error_rad(est, truth)
                );
                let dt = (est.translation_mm - truth.translation_mm).norm();
                assert!(dt < 1e-9, "translation off by {dt} mm");
            }
            for (t, x) in cal.targets.iter().zip(&run.calibration_truth_mm) {
                assert!(
                    (t.point_mm - x).norm() < 1e-9,
                    "{}",
                    (t.point_mm - x).norm()
                );
            }
            assert!(
                cal.bars
                    .iter()
                    .all(|b| !b.rejected && b.error_mm.abs() < 1e-9)
            );
        }
    }

    #[test]
    fn a_mis_aimed_bar_is_rejected_and_the_rest_kept() {
        let run = simulate(&SimConfig {
            seed: 7,
            gross_errors: vec![GrossError {
                bar: 2,
                offset_mm: 10.0,
            }],
            ..SimConfig::default()
        })
        .unwrap();
        let cal = calibrate(&run.stations, &run.calibration, &BundleOptions::default()).unwrap();
        let rejected: Vec<usize> = cal
            .bars
            .iter()
            .filter(|b| b.rejected)
            .map(|b| b.index)
            .collect();
        let screen: Vec<_> = cal
            .bars
            .iter()
            .map(|b| (b.screening_error_mm, b.screening_sigma_mm))
            .collect();
        assert_eq!(rejected, vec![2], "{screen:?}");
    }

    #[test]
    fn bad_inputs_are_clear_errors() {
        let run = noise_free(false);
        let options = BundleOptions::default();
        // A target only one station aimed at.
        let mut once = run.calibration.clone();
        once.targets[3].aims[1] = None;
        assert!(matches!(
            calibrate(&run.stations, &once, &options),
            Err(CalibrateError::TargetSeenOnce { count: 1, .. })
        ));
        // No bars: nothing fixes the scale.
        let mut no_bars = run.calibration.clone();
        no_bars.bars.clear();
        assert!(matches!(
            calibrate(&run.stations, &no_bars, &options),
            Err(CalibrateError::TooFewBars { remaining: 0, .. })
        ));
        // Fewer bars than asked for.
        let strict = BundleOptions {
            min_bars: 5,
            ..BundleOptions::default()
        };
        assert!(matches!(
            calibrate(&run.stations, &run.calibration, &strict),
            Err(CalibrateError::TooFewBars { needed: 5, .. })
        ));
        // Too few common targets for the closed-form start.
        let mut few = run.calibration.clone();
        few.targets.truncate(6);
        few.bars.truncate(3);
        assert!(matches!(
            calibrate(&run.stations, &few, &options),
            Err(CalibrateError::Start(RelativeError::TooFewCommonTargets {
                found: 6,
                ..
            }))
        ));
        // Station files that do not match the aims.
        assert!(matches!(
            calibrate(&run.stations[..1], &run.calibration, &options),
            Err(CalibrateError::StationCount { aims: 2, given: 1 })
        ));
    }
}
