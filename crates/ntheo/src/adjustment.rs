//! The least-squares problem of the extrinsic calibration ([W] §IV, Eqs. 10–14): every station's
//! pose relative to the first and every target point, given the aims and the bars, as one
//! [`lm`] problem. [`super::bundle`] builds it, screens gross errors with it and reports.
//!
//! - An aim's residual is the target's perpendicular offset from the measured sight line (the
//!   coplanarity of [W] Eq. 11 made metric), expressed as the pair of angle corrections
//!   `(δθ, δφ)` that would move the line onto the target, divided by the angle σ: whitened, so
//!   near and far targets weigh as the tables' noise does and the covariance is the a-priori
//!   one. The whitening is fixed at the adjustment's start (where the target sits along the
//!   line enters it; moving the target by millimetres at metres of range changes it by 1e-3
//!   relative, far below what the σ are known to).
//! - A bar's residual is `(|X_a − X_b| − L)/σ_L` (the certified length as an observed quantity,
//!   not a hard constraint; [W] Eq. 14 with its misprinted signs corrected to `+`).
//! - Rotations are estimated on SO(3) (`R ← Exp(δω) R`), not as nine numbers with [W]'s
//!   orthogonality penalties (Eqs. 12–13).

use faer::MatMut;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

use super::aims::AimSet;
use super::bundle::CalibrateError;
use super::line::Line;
use super::pose::Pose;
use super::station::Station;
use tscal_lm::{self as lm, EvalError, Options, Problem};

/// The estimated state: the poses of stations 1.. (`first_from_station`) and the target points
/// in the first station's frame (mm). Targets left out of an adjustment keep their value.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// `first_from_station` of stations 1, 2, … (the first station is the identity).
    pub poses: Vec<Pose>,
    /// Every target of the aim set, mm.
    pub points_mm: Vec<Vector3<f64>>,
}

impl State {
    /// The pose of station `station` (the identity for the first).
    pub fn pose(&self, station: usize) -> Pose {
        if station == 0 {
            Pose::identity()
        } else {
            self.poses[station - 1]
        }
    }
}

/// One aim as the adjustment uses it: the measured sight line in its station's frame, the basis
/// across it, and the whitening that maps the offset across the line to angle corrections in
/// units of σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The target's index in the aim set.
    pub target: usize,
    /// The aiming station's index (0 is the reference station).
    pub station: usize,
    /// The sight line at the aim's angles, station frame.
    pub line: Line,
    /// Two unit vectors across the line (columns), station frame.
    pub across: Matrix3x2<f64>,
    /// `M⁻¹` with `M` the 2×2 map from `(δθ, δφ)/σ` to the offset along `across` at the target.
    pub whiten: Matrix2<f64>,
}

impl Observation {
    /// The whitened residual of target `x_in_first_mm` seen from a station at `pose`, and its
    /// derivative with respect to the target point (the pose's follows from it).
    fn residual(&self, pose: &Pose, x_in_first_mm: &Vector3<f64>) -> (Vector2<f64>, Matrix2x3) {
        let r_t = pose.first_from_station.inverse();
        let x_in_station = r_t * (x_in_first_mm - pose.translation_mm);
        let offset = self.across.transpose() * (x_in_station - self.line.point_mm);
        let d_point = self.whiten * self.across.transpose() * r_t.matrix();
        (self.whiten * offset, d_point)
    }
}

type Matrix2x3 = nalgebra::Matrix2x3<f64>;

/// A bar as the adjustment uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarTerm {
    /// Indices of its two end targets in the aim set.
    pub ends: [usize; 2],
    /// Certified length, mm.
    pub length_mm: f64,
    /// Its 1σ, mm.
    pub sigma_mm: f64,
}

/// The bundle adjustment of one set of aims and bars from one start.
#[derive(Debug, Clone)]
pub struct Adjustment {
    /// The aims used, in target-then-station order.
    pub observations: Vec<Observation>,
    /// The scale bars this adjustment uses, each fixing one length of the network.
    pub bars: Vec<BarTerm>,
    /// Stations of the system, the reference station included.
    pub station_count: usize,
    /// Every target's name (in aim-set order).
    pub target_names: Vec<String>,
    /// The state the solver starts from (closed form, or an earlier adjustment's solution).
    pub start: State,
    /// For each target, its first tangent column, or `None` if no aim of it is used.
    columns: Vec<Option<usize>>,
}

/// The result of one adjustment.
#[derive(Debug, Clone)]
pub struct Adjusted {
    /// The adjusted poses and target points.
    pub state: State,
    /// Its covariance (a-priori: `unscaled` trusts the angle σ).
    pub covariance: lm::Covariance,
    /// LM iterations the solve took.
    pub iterations: usize,
    /// The whitened residuals at the solution: two per observation, then one per bar.
    pub residuals: Vec<f64>,
    /// `½ ‖r‖²` at the solution.
    pub cost: f64,
}

impl Adjustment {
    /// The adjustment of the aims whose line in `lines` is `Some` (measured lines in each
    /// station's frame, `lines[target][station]`) and of the bars `bar_indices`, from `start`.
    /// A target with no line left is not estimated (it keeps its start value).
    pub fn new(
        stations: &[Station],
        aims: &AimSet,
        lines: &[Vec<Option<Line>>],
        bar_indices: &[usize],
        start: State,
        angle_sigma_rad: f64,
    ) -> Result<Self, CalibrateError> {
        let target_names: Vec<String> = aims.targets.iter().map(|t| t.name.clone()).collect();
        let mut observations = Vec::new();
        for (t, row) in lines.iter().enumerate() {
            for (s, line) in row.iter().enumerate() {
                let (Some(line), Some(angles)) = (line, aims.targets[t].aims[s]) else {
                    continue;
                };
                let x_in_station = start.pose(s).point_from_first(&start.points_mm[t]);
                let d = line.direction.into_inner();
                let (e1, e2) = super::fit::tangent_basis(&d);
                let across = Matrix3x2::from_columns(&[e1, e2]);
                let (_, rates) = stations[s].sight_line_with_rates(angles);
                let along = line.station_of(&x_in_station);
                // How the line's crossing with the plane across it at the target moves per rad.
                let m_theta = -(across.transpose()
                    * (rates.point_dtheta_mm + rates.direction_dtheta * along));
                let m_phi =
                    -(across.transpose() * (rates.point_dphi_mm + rates.direction_dphi * along));
                let m = Matrix2::from_columns(&[m_theta, m_phi]) * angle_sigma_rad;
                let whiten = m
                    .try_inverse()
                    .filter(|_| m.determinant().abs() > 1e-12 * m.norm_squared())
                    .ok_or_else(|| CalibrateError::InsensitiveAim {
                        name: target_names[t].clone(),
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
        let mut columns = vec![None; lines.len()];
        let mut next = 6 * (stations.len() - 1);
        for obs in &observations {
            if columns[obs.target].is_none() {
                columns[obs.target] = Some(next);
                next += 3;
            }
        }
        let bars = bar_indices
            .iter()
            .map(|&k| {
                let b = &aims.bars[k];
                BarTerm {
                    ends: b.ends,
                    length_mm: b.length_mm,
                    sigma_mm: b.sigma_mm.max(1e-9),
                }
            })
            .collect();
        Ok(Self {
            observations,
            bars,
            station_count: stations.len(),
            target_names,
            start,
            columns,
        })
    }

    /// The first tangent column of target `target`'s point, if it is estimated.
    pub fn point_column(&self, target: usize) -> Option<usize> {
        self.columns[target]
    }

    /// Solves the adjustment with the shared LM and computes the covariance at the solution.
    pub fn solve(&self, options: &Options) -> Result<Adjusted, CalibrateError> {
        let solution = lm::solve(self, self.start.clone(), options)?;
        if !solution.termination.converged() {
            return Err(CalibrateError::NoConvergence(solution.termination));
        }
        Ok(Adjusted {
            state: solution.params,
            covariance: solution.covariance?,
            iterations: solution.iterations,
            residuals: solution.residuals,
            cost: solution.cost,
        })
    }

    /// Solves the adjustment without the covariance (to compare starts): the solution and its
    /// cost `½ ‖r‖²`.
    pub fn solve_without_covariance(
        &self,
        options: &Options,
    ) -> Result<(State, f64), CalibrateError> {
        let options = options.clone().with_covariance(false);
        let solution = lm::solve(self, self.start.clone(), &options)?;
        if !solution.termination.converged() {
            return Err(CalibrateError::NoConvergence(solution.termination));
        }
        Ok((solution.params, solution.cost))
    }

    fn pose_column(&self, station: usize) -> Option<usize> {
        (station > 0).then(|| 6 * (station - 1))
    }

    /// Every estimated target's index.
    fn estimated_targets(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.columns
            .iter()
            .enumerate()
            .filter_map(|(t, c)| c.map(|c| (t, c)))
    }
}

impl Problem for Adjustment {
    type Params = State;

    fn residual_count(&self) -> usize {
        2 * self.observations.len() + self.bars.len()
    }

    fn tangent_dim(&self) -> usize {
        6 * (self.station_count - 1) + 3 * self.estimated_targets().count()
    }

    fn param_names(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.tangent_dim());
        for s in 1..self.station_count {
            for c in ["rx_rad", "ry_rad", "rz_rad", "tx_mm", "ty_mm", "tz_mm"] {
                names.push(format!("station{s}.{c}"));
            }
        }
        for (t, _) in self.estimated_targets() {
            for c in ["x_mm", "y_mm", "z_mm"] {
                names.push(format!("{}.{c}", self.target_names[t]));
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
            let pose = p.pose(obs.station);
            let x = p.points_mm[obs.target];
            let (r, a) = obs.residual(&pose, &x);
            residuals[2 * k] = r.x;
            residuals[2 * k + 1] = r.y;
            let Some(jac) = jacobian.as_mut() else {
                continue;
            };
            // Present: every observed target has a column.
            let col = self.columns[obs.target].unwrap_or_default();
            for i in 0..2 {
                for j in 0..3 {
                    jac[(2 * k + i, col + j)] = a[(i, j)];
                }
            }
            if let Some(pc) = self.pose_column(obs.station) {
                // x_s = Rᵀ (x − T); R ← Exp(δω) R gives ∂x_s/∂δω = Rᵀ [x − T]×.
                let d_omega = a * (x - pose.translation_mm).cross_matrix();
                for i in 0..2 {
                    for j in 0..3 {
                        jac[(2 * k + i, pc + j)] = d_omega[(i, j)];
                        jac[(2 * k + i, pc + 3 + j)] = -a[(i, j)];
                    }
                }
            }
        }
        let base = 2 * self.observations.len();
        for (k, bar) in self.bars.iter().enumerate() {
            let [a, b] = bar.ends;
            let diff = p.points_mm[a] - p.points_mm[b];
            let norm = diff.norm();
            if norm < 1e-9 {
                return Err(EvalError::at_block(
                    base + k,
                    "both ends of a bar at one point",
                ));
            }
            residuals[base + k] = (norm - bar.length_mm) / bar.sigma_mm;
            let Some(jac) = jacobian.as_mut() else {
                continue;
            };
            let u = diff / (norm * bar.sigma_mm);
            for (end, sign) in [(a, 1.0), (b, -1.0)] {
                if let Some(c) = self.columns[end] {
                    for j in 0..3 {
                        jac[(base + k, c + j)] = sign * u[j];
                    }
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
        let mut points_mm = p.points_mm.clone();
        for (t, c) in self.estimated_targets() {
            points_mm[t] += Vector3::new(delta[c], delta[c + 1], delta[c + 2]);
        }
        State { poses, points_mm }
    }

    fn tangent_magnitudes(&self, p: &State, magnitudes: &mut [f64]) {
        for (k, pose) in p.poses.iter().enumerate() {
            magnitudes[6 * k..6 * k + 3].fill(1.0);
            for j in 0..3 {
                magnitudes[6 * k + 3 + j] = pose.translation_mm[j].abs().max(1.0);
            }
        }
        for (t, c) in self.estimated_targets() {
            for j in 0..3 {
                magnitudes[c + j] = p.points_mm[t][j].abs().max(1.0);
            }
        }
    }
}

impl Adjusted {
    /// The covariance block of targets `a` and `b` (both estimated), mm².
    pub fn point_covariance(&self, adjustment: &Adjustment, a: usize, b: usize) -> Matrix3<f64> {
        let cov = &self.covariance.unscaled;
        match (adjustment.point_column(a), adjustment.point_column(b)) {
            (Some(ca), Some(cb)) => Matrix3::from_fn(|i, j| cov[(ca + i, cb + j)]),
            _ => Matrix3::zeros(),
        }
    }

    /// The distance between targets `a` and `b` (mm) and its variance (mm²).
    pub fn length_mm(&self, adjustment: &Adjustment, a: usize, b: usize) -> (f64, f64) {
        let diff = self.state.points_mm[a] - self.state.points_mm[b];
        let length = diff.norm();
        let u = diff / length.max(f64::MIN_POSITIVE);
        let c = |i, j| self.point_covariance(adjustment, i, j);
        let var = (u.transpose() * (c(a, a) + c(b, b) - c(a, b) - c(b, a)) * u)[(0, 0)];
        (length, var.max(0.0))
    }
}
