//! The extrinsic calibration ([W] §IV, Eqs. 10–14) as a bundle adjustment
//! ([`super::adjustment`]): every station's pose relative to the first and every target point,
//! estimated jointly, with [W]'s gross-error step done statistically.
//!
//! 1. Start: closed form ([`super::relative`]), no hand-typed guess; targets triangulated.
//! 2. The adjustment with every aim and bar, solved, then solved again whitened at its solution
//!    (the whitening of an adjustment is fixed at its start, [`super::adjustment`]).
//! 3. Aim blunders: each aim's residual is tested against its own predicted spread (Baarda's
//!    data snooping on the residual covariance `I − J (JᵀJ)⁻¹ Jᵀ`); the worst beyond the
//!    threshold is rejected and the adjustment re-solved, until none is. A target seen by three
//!    or more stations loses only the faulty aim; a target seen by two has a single redundancy
//!    (its two lines either meet or not), so which station mis-aimed cannot be told and the whole
//!    target is left out (and any bar it ends).
//! 4. Bar blunders ([W] Eq. 14's step): each bar is left out in turn, the others fix the scale,
//!    and its length error is compared with its predicted σ; the worst beyond the threshold is
//!    rejected and the screen repeated.
//! 5. The final adjustment and the report.

use faer::Mat;
use nalgebra::{Matrix2, Matrix3, Matrix6, SymmetricEigen, Vector3};

use super::adjustment::{Adjusted, Adjustment, State};
use super::aims::{AimSet, Bar, Target};
use super::line::Line;
use super::pose::Pose;
use super::relative::{MIN_COMMON_TARGETS, RelativeError, candidate_poses, station_centre};
use super::station::Station;
use super::triangulate::triangulate;
use tscal_lm::{self as lm, Options, Problem};

/// Settings of the extrinsic calibration ([`calibrate`]): the angle noise that weighs the aims,
/// the gross-error thresholds and the solver. Build them from the defaults with the `with_*`
/// methods (the struct may gain fields), e.g.
/// `BundleOptions::default().with_angle_sigma_rad(sigma).with_min_bars(2)`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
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
    /// Reject an aim whose residual, normalised by its own predicted spread (data snooping on
    /// the residual covariance), is beyond this many σ (the χ² of a two-dimensional residual is
    /// compared with the quantile of the same tail probability).
    pub reject_aim_sigma: f64,
    /// A final variance factor (χ²/dof of the whitened residuals) above this is a bad fit, an
    /// error rather than a result: the aims do not fit the stations' model at the stated angle
    /// σ (wrong intrinsics or conventions, a σ far too small, or gross errors left).
    pub max_variance_factor: f64,
    /// The solver's options. The default solves each step by the normal equations
    /// ([`lm::StepSolver::NormalEquations`]): the whitened, column-scaled bundle Jacobian is well
    /// conditioned (κ ≈ 7e3 on [W]'s setup, so the step keeps ~8 digits), and the SVD per
    /// iteration was most of the time. It computes the covariance without the condition
    /// numbers (`conditioning: false`), which nothing here reports and whose two SVDs were then
    /// most of the time.
    pub lm: Options,
}

/// The default [`BundleOptions::max_variance_factor`]: residuals √10 ≈ 3.2 times the stated
/// angle σ on average. With the few degrees of freedom of a calibration (6 for [W]'s four bars)
/// a correct fit exceeds it with probability below 1e-10; the false minima of a bad start have
/// factors of 1e3–1e7.
pub const DEFAULT_MAX_VARIANCE_FACTOR: f64 = 10.0;

impl Default for BundleOptions {
    fn default() -> Self {
        Self {
            angle_sigma_rad: super::paper::PAPER_ANGLE_SIGMA_RAD,
            reject_sigma: 4.0,
            reject_mm: None,
            min_bars: 1,
            reject_aim_sigma: 4.0,
            max_variance_factor: DEFAULT_MAX_VARIANCE_FACTOR,
            lm: Options::default()
                .with_step_solver(lm::StepSolver::NormalEquations)
                .with_conditioning(false),
        }
    }
}

impl BundleOptions {
    /// Sets [`angle_sigma_rad`](Self::angle_sigma_rad): the 1σ of a table angle reading, rad,
    /// which weighs every aim.
    #[must_use]
    pub fn with_angle_sigma_rad(mut self, angle_sigma_rad: f64) -> Self {
        self.angle_sigma_rad = angle_sigma_rad;
        self
    }

    /// Sets [`reject_sigma`](Self::reject_sigma): the bar rejection threshold in units of each
    /// bar's predicted σ (used when no [`reject_mm`](Self::reject_mm) is given).
    #[must_use]
    pub fn with_reject_sigma(mut self, reject_sigma: f64) -> Self {
        self.reject_sigma = reject_sigma;
        self
    }

    /// Sets [`reject_mm`](Self::reject_mm): a fixed bar rejection threshold, mm, in place of the
    /// σ-based one (`None`: use [`reject_sigma`](Self::reject_sigma)).
    #[must_use]
    pub fn with_reject_mm(mut self, reject_mm: Option<f64>) -> Self {
        self.reject_mm = reject_mm;
        self
    }

    /// Sets [`min_bars`](Self::min_bars): the fewest bars that must remain after rejection.
    #[must_use]
    pub fn with_min_bars(mut self, min_bars: usize) -> Self {
        self.min_bars = min_bars;
        self
    }

    /// Sets [`reject_aim_sigma`](Self::reject_aim_sigma): the aim rejection threshold of the data
    /// snooping, in σ of each aim's own predicted residual spread.
    #[must_use]
    pub fn with_reject_aim_sigma(mut self, reject_aim_sigma: f64) -> Self {
        self.reject_aim_sigma = reject_aim_sigma;
        self
    }

    /// Sets [`max_variance_factor`](Self::max_variance_factor): the largest final variance
    /// factor that is still a result.
    #[must_use]
    pub fn with_max_variance_factor(mut self, max_variance_factor: f64) -> Self {
        self.max_variance_factor = max_variance_factor;
        self
    }

    /// Sets [`lm`](Self::lm): the solver's options for every adjustment of the calibration.
    #[must_use]
    pub fn with_lm(mut self, lm: Options) -> Self {
        self.lm = lm;
        self
    }
}

/// The calibration cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrateError {
    /// The aims name a different number of stations than were given.
    #[error("the aims are for {aims} stations but {given} station files were given")]
    StationCount {
        /// Stations the aim set names.
        aims: usize,
        /// Station intrinsics passed to the calibration.
        given: usize,
    },
    /// Fewer than two stations: there is nothing to calibrate.
    #[error("an extrinsic calibration needs at least two stations")]
    OneStation,
    /// A target is aimed at by fewer than two stations, so it constrains nothing.
    #[error("target {name:?} is aimed at by {count} station(s); every target needs two")]
    TargetSeenOnce {
        /// The target's name in the aims file.
        name: String,
        /// Stations that aimed at it (0 or 1).
        count: usize,
    },
    /// Fewer bars than needed to fix the scale (none given, or too few left after rejection).
    #[error(
        "{remaining} bar(s) left (of {given}; {rejected} rejected), at least {needed} needed to fix the scale"
    )]
    TooFewBars {
        /// Bars in the aim set.
        given: usize,
        /// Bars rejected as gross errors (or lost with a rejected end target).
        rejected: usize,
        /// Bars still used: `given − rejected`.
        remaining: usize,
        /// The least number of bars that must remain ([`BundleOptions::min_bars`], at least 1).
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
        /// The target's name in the aims file.
        name: String,
    },
    /// A sight line does not move when its table angles change (the beam along the vertical
    /// axis), so the angle noise cannot be mapped onto the offset.
    #[error("target {name:?}, station {station}: the sight line is insensitive to one table angle")]
    InsensitiveAim {
        /// The target's name in the aims file.
        name: String,
        /// The station's index in the aim set (0 is the reference station).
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
    /// The adjustment converged, but its residuals are far larger than the angle σ says they
    /// should be: the aims do not fit the stations (wrong intrinsics or reading conventions,
    /// swapped station files, a σ far too small, gross errors the screens did not catch).
    #[error(
        "BAD FIT: variance factor {variance_factor:.3e} (limit {limit}; {dof} degrees of \
         freedom), rms angle correction {rms_angle_deg:.4}° against a stated σ of \
         {sigma_deg:.4}°: the aims do not fit the stations' model"
    )]
    BadFit {
        /// The final variance factor (χ²/dof).
        variance_factor: f64,
        /// [`BundleOptions::max_variance_factor`].
        limit: f64,
        /// The adjustment's degrees of freedom.
        dof: usize,
        /// RMS of the angle corrections, degrees.
        rms_angle_deg: f64,
        /// The stated angle σ, degrees.
        sigma_deg: f64,
    },
}

/// One bar's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct BarReport {
    /// The bar's index in [`AimSet::bars`].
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
    /// screened, and for a bar that lost an end to a rejected target).
    pub screening_error_mm: Option<f64>,
    /// 1σ of `screening_error_mm`, mm.
    pub screening_sigma_mm: Option<f64>,
    /// Not used in the final adjustment: rejected as a gross error, or an end target rejected.
    pub rejected: bool,
}

/// One target's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetReport {
    /// Adjusted position in the first station's frame, mm (for a rejected target: its
    /// triangulation with the adjusted poses).
    pub point_mm: Vector3<f64>,
    /// Its covariance, mm² (zero for a rejected target, which the adjustment does not estimate).
    pub covariance_mm2: Matrix3<f64>,
    /// Perpendicular distance from each station's adjusted sight line (`None` if not aimed), mm.
    pub distances_mm: Vec<Option<f64>>,
    /// Miss distance of the triangulation with the adjusted poses, mm.
    pub miss_mm: f64,
    /// Left out of the adjustment as a gross error.
    pub rejected: bool,
}

/// An aim rejected as a blunder.
#[derive(Debug, Clone, PartialEq)]
pub struct RejectedAim {
    /// The target's index in [`AimSet::targets`].
    pub target: usize,
    /// The station whose aim was rejected, or `None` when the target was aimed at by only two
    /// stations: its two aims then explain the misclosure equally, so the target was left out.
    pub station: Option<usize>,
    /// The aim's test statistic `rᵀ Q⁺ r` (χ² with `dof` degrees of freedom if the aim is good).
    pub chi2: f64,
    /// Its degrees of freedom (the rank of the aim's residual covariance `Q`, 1 or 2).
    pub dof: usize,
    /// The critical value it exceeded.
    pub critical: f64,
    /// The aim's angle corrections `(δθ, δφ)` at the adjustment that rejected it, rad.
    pub residual_rad: [f64; 2],
}

/// The result of an extrinsic calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// `first_from_station` for every station (the first is the identity).
    pub poses: Vec<Pose>,
    /// The a-priori 6×6 covariance of each pose in its tangent `[δω (rad), δT (mm)]` (zero for
    /// the first): the diagonal blocks of `joint_pose_covariance`.
    pub pose_covariances: Vec<Matrix6<f64>>,
    /// The joint a-priori covariance of the poses of stations 1, 2, … (6(N − 1) square): the
    /// poses are estimated together, so with three or more stations they are correlated.
    pub joint_pose_covariance: Mat<f64>,
    /// Every target's adjusted point, in [`AimSet::targets`] order.
    pub targets: Vec<TargetReport>,
    /// Every bar's adjusted length against its certified one, in [`AimSet::bars`] order.
    pub bars: Vec<BarReport>,
    /// Aims rejected as blunders, in the order they were found.
    pub rejected_aims: Vec<RejectedAim>,
    /// The a-posteriori variance factor s² of the whitened residuals (≈ 1 when the angle σ is
    /// right).
    pub variance_factor: f64,
    /// RMS of the angle corrections, rad.
    pub rms_angle_rad: f64,
    /// Solver iterations of the final adjustment.
    pub iterations: usize,
}

/// The measured sight line of every aim, `[target][station]`, in its station's frame.
type SightLines = Vec<Vec<Option<Line>>>;

/// Checks the inputs and computes every aim's sight line.
fn checked_lines(
    stations: &[Station],
    aims: &AimSet,
    options: &BundleOptions,
) -> Result<SightLines, CalibrateError> {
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
    let lines: SightLines = aims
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
    check_bar_count(aims.bars.len(), aims.bars.len(), options)?;
    Ok(lines)
}

fn check_bar_count(
    given: usize,
    kept: usize,
    options: &BundleOptions,
) -> Result<(), CalibrateError> {
    let needed = options.min_bars.max(1);
    if kept < needed {
        return Err(CalibrateError::TooFewBars {
            given,
            rejected: given - kept,
            remaining: kept,
            needed,
        });
    }
    Ok(())
}

/// The first adjustment of a calibration: every aim and every bar, from the closed-form start.
/// This is the bundle adjustment proper; [`calibrate`] solves it and then screens for blunders.
pub fn first_adjustment(
    stations: &[Station],
    aims: &AimSet,
    options: &BundleOptions,
) -> Result<Adjustment, CalibrateError> {
    let lines = checked_lines(stations, aims, options)?;
    first_adjustment_of(stations, aims, &lines, options)
}

fn first_adjustment_of(
    stations: &[Station],
    aims: &AimSet,
    lines: &SightLines,
    options: &BundleOptions,
) -> Result<Adjustment, CalibrateError> {
    let start = initial_state(stations, aims, lines, options)?;
    let all: Vec<usize> = (0..aims.bars.len()).collect();
    Adjustment::new(stations, aims, lines, &all, start, options.angle_sigma_rad)
}

/// Calibrates the poses of `stations[1..]` relative to `stations[0]` from `aims`.
pub fn calibrate(
    stations: &[Station],
    aims: &AimSet,
    options: &BundleOptions,
) -> Result<Calibration, CalibrateError> {
    let mut lines = checked_lines(stations, aims, options)?;
    let first = first_adjustment_of(stations, aims, &lines, options)?;
    // The whitening is fixed at an adjustment's start; the closed-form start is off by up to
    // degrees, so the adjustment is solved once more whitened at its own solution (the targets'
    // ranges along the lines then agree with the final ones to ~1e-6 relative).
    let all: Vec<usize> = (0..aims.bars.len()).collect();
    let (mut adjustment, mut adjusted) = adjust(
        stations,
        aims,
        &lines,
        &all,
        &first.solve(&options.lm)?.state,
        options,
    )?;

    let mut rejected_aims = Vec::new();
    let mut kept = all;
    while let Some(blunder) = worst_aim(&adjustment, &adjusted, options)? {
        let row = &mut lines[blunder.target];
        match blunder.station {
            Some(s) => row[s] = None,
            None => row.iter_mut().for_each(|l| *l = None),
        }
        rejected_aims.push(blunder);
        kept.retain(|&b| {
            aims.bars[b]
                .ends
                .iter()
                .all(|&t| lines[t].iter().any(Option::is_some))
        });
        check_bar_count(aims.bars.len(), kept.len(), options)?;
        (adjustment, adjusted) = adjust(stations, aims, &lines, &kept, &adjusted.state, options)?;
    }

    let screened = kept.clone();
    let screening = screen_bars(stations, aims, &lines, &mut kept, &adjusted.state, options)?;
    check_bar_count(aims.bars.len(), kept.len(), options)?;
    if kept.len() != screened.len() {
        (adjustment, adjusted) = adjust(stations, aims, &lines, &kept, &adjusted.state, options)?;
    }
    let variance_factor = adjusted.covariance.s2;
    // A NaN factor is a bad fit too.
    if variance_factor.is_nan() || variance_factor > options.max_variance_factor {
        let calibration = report(
            stations,
            aims,
            &checked_lines(stations, aims, options)?,
            &kept,
            &screening,
            rejected_aims,
            &adjustment,
            adjusted,
            options.angle_sigma_rad,
        );
        return Err(CalibrateError::BadFit {
            variance_factor,
            limit: options.max_variance_factor,
            dof: adjustment.residual_count() - adjustment.tangent_dim(),
            rms_angle_deg: calibration.rms_angle_rad.to_degrees(),
            sigma_deg: options.angle_sigma_rad.to_degrees(),
        });
    }
    Ok(report(
        stations,
        aims,
        &checked_lines(stations, aims, options)?,
        &kept,
        &screening,
        rejected_aims,
        &adjustment,
        adjusted,
        options.angle_sigma_rad,
    ))
}

/// The adjustment of the aims left in `lines` and the bars `bars` from `start`, solved.
fn adjust(
    stations: &[Station],
    aims: &AimSet,
    lines: &SightLines,
    bars: &[usize],
    start: &State,
    options: &BundleOptions,
) -> Result<(Adjustment, Adjusted), CalibrateError> {
    let adjustment = Adjustment::new(
        stations,
        aims,
        lines,
        bars,
        start.clone(),
        options.angle_sigma_rad,
    )?;
    let adjusted = adjustment.solve(&options.lm)?;
    Ok((adjustment, adjusted))
}

/// The aim whose residual is the most significant blunder beyond the threshold, if any: each
/// aim's test statistic `T = rᵀ Q⁺ r`, with `Q = I − J_i (JᵀJ)⁻¹ J_iᵀ` the covariance of its
/// whitened residual, is χ² with rank(Q) degrees of freedom for a good aim (Baarda's data
/// snooping); the one with the largest `T / critical` is returned.
fn worst_aim(
    adjustment: &Adjustment,
    adjusted: &Adjusted,
    options: &BundleOptions,
) -> Result<Option<RejectedAim>, CalibrateError> {
    let m = adjustment.residual_count();
    let n = adjustment.tangent_dim();
    let mut residuals = vec![0.0; m];
    let mut jacobian = Mat::zeros(m, n);
    adjustment
        .evaluate(&adjusted.state, &mut residuals, Some(jacobian.as_mut()))
        .map_err(|e| CalibrateError::Solver(lm::SolveError::InitialEvaluation(e)))?;
    let cov = &adjusted.covariance.unscaled;
    let k = options.reject_aim_sigma;
    // The two-sided tail probability of a k σ normal deviate, and the χ² quantiles with it.
    let alpha = libm::erfc(k / std::f64::consts::SQRT_2);
    let critical = |dof: usize| if dof == 1 { k * k } else { -2.0 * alpha.ln() };
    let mut worst: Option<(f64, RejectedAim)> = None;
    for (i, obs) in adjustment.observations.iter().enumerate() {
        let rows = [2 * i, 2 * i + 1];
        // S = J_i C J_iᵀ, the part of the residual's unit covariance the adjustment absorbs.
        let s = Matrix2::from_fn(|a, b| {
            let mut sum = 0.0;
            for p in 0..n {
                let ja = jacobian[(rows[a], p)];
                if ja == 0.0 {
                    continue;
                }
                for q in 0..n {
                    sum += ja * cov[(p, q)] * jacobian[(rows[b], q)];
                }
            }
            sum
        });
        let q = Matrix2::identity() - s;
        let eigen = SymmetricEigen::new(0.5 * (q + q.transpose()));
        let r = nalgebra::Vector2::new(residuals[rows[0]], residuals[rows[1]]);
        let mut chi2 = 0.0;
        let mut dof = 0;
        for j in 0..2 {
            let lambda = eigen.eigenvalues[j];
            if lambda > 1e-6 {
                chi2 += eigen.eigenvectors.column(j).dot(&r).powi(2) / lambda;
                dof += 1;
            }
        }
        if dof == 0 {
            continue;
        }
        let excess = chi2 / critical(dof);
        if excess > 1.0 && worst.as_ref().is_none_or(|(e, _)| excess > *e) {
            let aimed = adjustment
                .observations
                .iter()
                .filter(|o| o.target == obs.target)
                .count();
            worst = Some((
                excess,
                RejectedAim {
                    target: obs.target,
                    station: (aimed > 2).then_some(obs.station),
                    chi2,
                    dof,
                    critical: critical(dof),
                    residual_rad: [r.x, r.y].map(|v| v * options.angle_sigma_rad),
                },
            ));
        }
    }
    Ok(worst.map(|(_, aim)| aim))
}

/// A bar's screening outcome: its length from an adjustment that leaves it out, minus its
/// certified length, and the 1σ of that difference.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Screening {
    error_mm: f64,
    sigma_mm: f64,
}

/// [W]'s gross-error step (Eq. 14) made statistical: each bar of `kept` in turn is left out,
/// the others fix the scale, and its length error is compared with its predicted σ
/// (Baarda-style data snooping); the worst bar beyond the threshold is removed from `kept` and
/// the screen repeated, until none is beyond it. A single bar cannot be screened (nothing else
/// fixes the scale).
fn screen_bars(
    stations: &[Station],
    aims: &AimSet,
    lines: &SightLines,
    kept: &mut Vec<usize>,
    start: &State,
    options: &BundleOptions,
) -> Result<Vec<Option<Screening>>, CalibrateError> {
    let mut screening = vec![None; aims.bars.len()];
    while kept.len() >= 2 {
        let mut worst: Option<(usize, f64)> = None;
        for &bar in kept.iter() {
            let others: Vec<usize> = kept.iter().copied().filter(|&k| k != bar).collect();
            let (adjustment, loo) = adjust(stations, aims, lines, &others, start, options)?;
            let b = &aims.bars[bar];
            let (length, var) = loo.length_mm(&adjustment, b.ends[0], b.ends[1]);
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
    Ok(screening)
}

/// The start: the stations placed one at a time, each against a station placed before it with
/// which it shares the most targets (at least [`MIN_COMMON_TARGETS`]; any connected set of
/// stations works), from the best of several closed-form candidates ([`candidate_poses`]): the
/// two stations' bundle adjustment is solved from each and the lowest cost kept. Then the targets
/// are triangulated.
fn initial_state(
    stations: &[Station],
    aims: &AimSet,
    lines: &SightLines,
    options: &BundleOptions,
) -> Result<State, CalibrateError> {
    let n = stations.len();
    let mut placed: Vec<Option<Pose>> = vec![None; n];
    placed[0] = Some(Pose::identity());
    while let Some(unplaced) = placed.iter().position(Option::is_none) {
        // The best (placed j, unplaced k) pair: the most common targets.
        let mut best: Option<(usize, usize, Vec<usize>)> = None;
        for k in (0..n).filter(|&k| placed[k].is_none()) {
            for j in (0..n).filter(|&j| placed[j].is_some()) {
                let common: Vec<usize> = (0..lines.len())
                    .filter(|&t| lines[t][j].is_some() && lines[t][k].is_some())
                    .collect();
                if best.as_ref().is_none_or(|b| common.len() > b.2.len()) {
                    best = Some((j, k, common));
                }
            }
        }
        // `unplaced` exists and station 0 is placed, so some pair was considered.
        let (j, k, common) = best.unwrap_or((0, unplaced, Vec::new()));
        if common.len() < MIN_COMMON_TARGETS {
            return Err(CalibrateError::Start(RelativeError::TooFewCommonTargets {
                station: k,
                found: common.len(),
            }));
        }
        let known = known_points(lines, &placed);
        let relative = best_relative_pose(stations, aims, lines, (j, k), &common, &known, options)?;
        let pose_j = placed[j].unwrap_or_else(Pose::identity);
        placed[k] = Some(pose_j.compose(&relative));
    }
    let all_poses: Vec<Pose> = placed
        .iter()
        .map(|p| p.unwrap_or_else(Pose::identity))
        .collect();
    let points_mm = aims
        .targets
        .iter()
        .zip(lines)
        .map(|(t, l)| {
            triangulate(&lines_in_first(l, &all_poses))
                .map(|h| h.point_mm)
                .map_err(|_| CalibrateError::ParallelSightLines {
                    name: t.name.clone(),
                })
        })
        .collect::<Result<_, _>>()?;
    Ok(State {
        poses: all_poses[1..].to_vec(),
        points_mm,
    })
}

/// The targets seen by two or more of the placed stations, triangulated in the first frame.
fn known_points(lines: &SightLines, placed: &[Option<Pose>]) -> Vec<Option<Vector3<f64>>> {
    lines
        .iter()
        .map(|row| {
            let present: Vec<Line> = row
                .iter()
                .zip(placed)
                .filter_map(|(l, p)| Some(p.as_ref()?.line_to_first(l.as_ref()?)))
                .collect();
            (present.len() >= 2)
                .then(|| triangulate(&present).ok().map(|h| h.point_mm))
                .flatten()
        })
        .collect()
}

/// The pose `j_from_k` of station k relative to the placed station j from their common
/// targets: the two stations' adjustment (common targets, the bars between them or, when none
/// is, the distances between targets the placed stations already fix) solved from every
/// candidate of [`candidate_poses`]; the lowest cost wins.
fn best_relative_pose(
    stations: &[Station],
    aims: &AimSet,
    lines: &SightLines,
    (j, k): (usize, usize),
    common: &[usize],
    known: &[Option<Vector3<f64>>],
    options: &BundleOptions,
) -> Result<Pose, CalibrateError> {
    let position = |t: usize| common.iter().position(|&c| c == t);
    let mut bars: Vec<Bar> = aims
        .bars
        .iter()
        .filter_map(|b| {
            Some(Bar {
                ends: [position(b.ends[0])?, position(b.ends[1])?],
                ..*b
            })
        })
        .collect();
    if bars.is_empty() {
        // Distances between targets already placed fix the scale as bars would.
        let fixed: Vec<(usize, Vector3<f64>)> = common
            .iter()
            .enumerate()
            .filter_map(|(i, &t)| Some((i, known[t]?)))
            .collect();
        bars = fixed
            .windows(2)
            .map(|w| Bar {
                ends: [w[0].0, w[1].0],
                length_mm: (w[0].1 - w[1].1).norm(),
                sigma_mm: DEFAULT_PLACED_SIGMA_MM,
            })
            .collect();
    }
    let pairs: Vec<(Line, Line)> = common
        .iter()
        .filter_map(|&t| Some((lines[t][j]?, lines[t][k]?)))
        .collect();
    let scales: Vec<(usize, usize, f64)> = bars
        .iter()
        .map(|b| (b.ends[0], b.ends[1], b.length_mm))
        .collect();
    let candidates = candidate_poses(
        k,
        (station_centre(&stations[j]), station_centre(&stations[k])),
        &pairs,
        &scales,
    )?;
    let pair_stations = [stations[j], stations[k]];
    let pair_aims = AimSet {
        station_count: 2,
        targets: common
            .iter()
            .map(|&t| Target {
                name: aims.targets[t].name.clone(),
                aims: vec![aims.targets[t].aims[j], aims.targets[t].aims[k]],
            })
            .collect(),
        bars,
    };
    let pair_lines: SightLines = pairs
        .iter()
        .map(|(a, b)| vec![Some(*a), Some(*b)])
        .collect();
    let all: Vec<usize> = (0..pair_aims.bars.len()).collect();
    let mut best: Option<(f64, Pose)> = None;
    let mut last_error = None;
    for candidate in candidates {
        let poses = [Pose::identity(), candidate];
        let points_mm = pair_lines
            .iter()
            .map(|row| {
                triangulate(&lines_in_first(row, &poses))
                    .map(|h| h.point_mm)
                    .unwrap_or_default()
            })
            .collect();
        let start = State {
            poses: vec![candidate],
            points_mm,
        };
        let adjustment = Adjustment::new(
            &pair_stations,
            &pair_aims,
            &pair_lines,
            &all,
            start,
            options.angle_sigma_rad,
        )?;
        match adjustment.solve_without_covariance(&options.lm) {
            Ok((state, cost)) => {
                if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                    best = Some((cost, state.poses[0]));
                }
            }
            Err(e) => last_error = Some(e),
        }
    }
    match (best, last_error) {
        (Some((_, pose)), _) => Ok(pose),
        (None, Some(e)) => Err(e),
        (None, None) => Err(CalibrateError::Start(RelativeError::Degenerate {
            station: k,
        })),
    }
}

/// The 1σ given to a distance between two targets already placed when it stands in for a bar
/// in a start, mm (only the start uses it; the final adjustment uses the real bars).
const DEFAULT_PLACED_SIGMA_MM: f64 = 0.01;

/// A target's sight lines that are present, in the first station's frame.
fn lines_in_first(row: &[Option<Line>], poses: &[Pose]) -> Vec<Line> {
    row.iter()
        .zip(poses)
        .filter_map(|(line, pose)| line.map(|line| pose.line_to_first(&line)))
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn report(
    stations: &[Station],
    aims: &AimSet,
    all_lines: &SightLines,
    kept: &[usize],
    screening: &[Option<Screening>],
    rejected_aims: Vec<RejectedAim>,
    adjustment: &Adjustment,
    adjusted: Adjusted,
    angle_sigma_rad: f64,
) -> Calibration {
    let cov = &adjusted.covariance.unscaled;
    let mut poses = vec![Pose::identity()];
    poses.extend(adjusted.state.poses.iter().copied());
    let mut pose_covariances = vec![Matrix6::zeros()];
    for k in 0..stations.len() - 1 {
        pose_covariances.push(Matrix6::from_fn(|i, j| cov[(6 * k + i, 6 * k + j)]));
    }
    let n = 6 * (stations.len() - 1);
    let joint_pose_covariance = Mat::from_fn(n, n, |i, j| cov[(i, j)]);
    let targets = all_lines
        .iter()
        .enumerate()
        .map(|(t, row)| {
            let present = lines_in_first(row, &poses);
            let rejected = adjustment.point_column(t).is_none();
            let triangulated = triangulate(&present);
            let point_mm = match (&triangulated, rejected) {
                (Ok(hit), true) => hit.point_mm,
                _ => adjusted.state.points_mm[t],
            };
            TargetReport {
                point_mm,
                covariance_mm2: adjusted.point_covariance(adjustment, t, t),
                distances_mm: row
                    .iter()
                    .zip(&poses)
                    .map(|(l, p)| l.map(|l| p.line_to_first(&l).distance_to(&point_mm)))
                    .collect(),
                miss_mm: triangulated.map_or(f64::NAN, |h| h.miss_mm),
                rejected,
            }
        })
        .collect();
    let bars = aims
        .bars
        .iter()
        .enumerate()
        .map(|(index, b)| {
            let (length_mm, var) = adjusted.length_mm(adjustment, b.ends[0], b.ends[1]);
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
    let observation_count = adjustment.observations.len();
    let angle_sq: f64 = adjusted.residuals[..2 * observation_count]
        .iter()
        .map(|r| r * r)
        .sum();
    Calibration {
        poses,
        pose_covariances,
        joint_pose_covariance,
        targets,
        bars,
        rejected_aims,
        variance_factor: adjusted.covariance.s2,
        rms_angle_rad: (angle_sq / (2 * observation_count).max(1) as f64).sqrt() * angle_sigma_rad,
        iterations: adjusted.iterations,
    }
}
