//! The Levenberg–Marquardt iteration (Moré 1978; MINPACK `lmder`'s outer and inner loops).

use faer::Mat;

use super::covariance::{self, Covariance, CovarianceError};
use super::factor::Factor;
use super::robust::{self, RobustReport};
use super::step::{DampedSystem, NormalModel, ScaledModel, levenberg_parameter};
use super::{EvalError, Options, Problem, Robust, StepSolver, Termination};

/// A step is accepted iff its gain ratio ρ = actual / predicted reduction is at least this
/// (MINPACK's 1e-4).
const ACCEPT_RATIO: f64 = 1e-4;

/// The result of [`solve`]: the best parameters found, why the solver stopped, and the
/// statistics at those parameters.
#[derive(Debug, Clone)]
pub struct Solution<P> {
    /// The estimate (the last accepted point).
    pub params: P,
    /// Why the iteration stopped; [`Termination::converged`] tells convergence from caps.
    pub termination: Termination,
    /// Cost `½ Σ_b ρ(‖r_b‖²)` at `params` (`½‖r‖²` without a robust loss).
    pub cost: f64,
    /// Cost at the initial parameters.
    pub initial_cost: f64,
    /// Raw (unweighted) residuals at `params`.
    pub residuals: Vec<f64>,
    /// Accepted steps (outer iterations, Jacobian evaluations after the first).
    pub iterations: usize,
    /// Residual evaluations, the initial one included (each computes the Jacobian too).
    pub evaluations: usize,
    /// Names of the tangent coordinates, as [`Problem::param_names`] gave them.
    pub param_names: Vec<String>,
    /// `s² (JᵀJ)⁻¹` and friends at `params`, or why the data cannot give them.
    pub covariance: Result<Covariance, CovarianceError>,
    /// Block weights at `params`, when a robust loss was used.
    pub robust: Option<RobustReport>,
}

impl<P> Solution<P> {
    /// Root mean square of the raw residuals.
    pub fn rms(&self) -> f64 {
        let m = self.residuals.len().max(1) as f64;
        (self.residuals.iter().map(|r| r * r).sum::<f64>() / m).sqrt()
    }
}

/// Why [`solve`] could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The problem declares no parameters to estimate.
    #[error("the problem has no parameters (tangent dimension 0)")]
    NoParameters,
    /// Fewer residuals than parameters: the parameters cannot all be determined.
    #[error("{residuals} residuals cannot determine {params} parameters")]
    TooFewResiduals {
        /// Residual count m.
        residuals: usize,
        /// Parameter count n.
        params: usize,
    },
    /// `param_names` does not name every tangent coordinate exactly once.
    #[error("param_names gives {names} names for {params} tangent coordinates")]
    NameCount {
        /// Names `param_names` returned.
        names: usize,
        /// Tangent coordinates of the problem (`tangent_dim`).
        params: usize,
    },
    /// [`Problem::blocks`] does not tile the residuals into non-empty consecutive blocks.
    #[error(
        "the residual block layout does not tile the {residuals} residuals into non-empty blocks"
    )]
    BlockLayout {
        /// Residual count m.
        residuals: usize,
    },
    /// An option is out of its range (tolerances ≥ 0, step bound and robust scale > 0).
    #[error("option `{name}` = {value} is out of range")]
    InvalidOption {
        /// The option's field name.
        name: &'static str,
        /// The value given, out of the field's range.
        value: f64,
    },
    /// The residuals or Jacobian cannot be evaluated (or are not finite) at the starting point.
    #[error("the residuals cannot be evaluated at the initial parameters: {0}")]
    InitialEvaluation(EvalError),
}

/// Minimises `½ Σ_b ρ(‖r_b(x)‖²)` from `initial` by Levenberg–Marquardt (see the
/// [module docs](super)). All buffers are allocated here once; the iteration does not allocate
/// (apart from whatever `Problem::retract` does to build a new state).
///
/// Valid for smooth residuals with `m ≥ n`; rank-deficient problems still converge to a
/// minimum-norm-step solution, and [`Solution::covariance`] then names the undeterminable
/// parameters.
pub fn solve<P: Problem>(
    problem: &P,
    initial: P::Params,
    options: &Options,
) -> Result<Solution<P::Params>, SolveError> {
    let m = problem.residual_count();
    let n = problem.tangent_dim();
    let param_names = problem.param_names();
    check_options(options)?;
    if n == 0 {
        return Err(SolveError::NoParameters);
    }
    if m < n {
        return Err(SolveError::TooFewResiduals {
            residuals: m,
            params: n,
        });
    }
    if param_names.len() != n {
        return Err(SolveError::NameCount {
            names: param_names.len(),
            params: n,
        });
    }
    let ends = problem
        .blocks()
        .ends(m)
        .ok_or(SolveError::BlockLayout { residuals: m })?;
    let robust = options.robust.as_ref();
    let max_evaluations = options.max_evaluations.unwrap_or(100 * (n + 1));

    let mut ws = Workspace::new(m, n, ends.len());
    let mut x = initial;
    ws.current
        .evaluate(problem, &x)
        .map_err(SolveError::InitialEvaluation)?;
    let mut evaluations = 1;
    let mut cost = ws.current.weigh(robust, &ends);
    let initial_cost = cost;

    let mut lambda = 0.0;
    let mut radius = 0.0;
    let mut iterations = 0;
    let mut failed_evaluations = 0;
    let termination = 'outer: loop {
        // Linearise at x: weighted residuals and Jacobian, column norms, scaling D.
        let residual_norm = ws.load_weighted(&ends);
        let gradient_cosine = ws.gradient_cosine(residual_norm);
        ws.update_scaling(iterations == 0);
        if gradient_cosine <= options.gtol {
            break Termination::GradientSmall;
        }
        if iterations >= options.max_iterations {
            break Termination::IterationLimit;
        }
        problem.tangent_magnitudes(&x, &mut ws.magnitudes);
        let mut xnorm = ws.scaled_norm_of_magnitudes();
        if iterations == 0 {
            radius = if xnorm > 0.0 {
                options.step_bound * xnorm
            } else {
                options.step_bound
            };
        }
        if ws.linearise(options.step_solver).is_err() {
            break Termination::NoProgress;
        }

        loop {
            let (new_lambda, predicted, descent, attainable) = match options.step_solver {
                StepSolver::Svd => {
                    let mut model = ScaledModel {
                        sigma: &ws.sigma,
                        b: &ws.b,
                        v: ws.factor.v.as_ref(),
                    };
                    damped_step(&mut model, radius, lambda, &mut ws.z)
                }
                StepSolver::NormalEquations => {
                    damped_step(&mut ws.normal, radius, lambda, &mut ws.z)
                }
            };
            lambda = new_lambda;
            let attainable = attainable / cost;
            let step_norm = ws.z.iter().map(|z| z * z).sum::<f64>().sqrt();
            if iterations == 0 {
                radius = radius.min(step_norm);
            }
            if !(predicted > 0.0 && predicted.is_finite()) {
                break 'outer Termination::NoProgress;
            }
            ws.unscale_step();
            let trial = problem.retract(&x, &ws.delta);
            let trial_ok = ws.trial.evaluate(problem, &trial);
            evaluations += 1;

            let (actual, trial_cost) = match trial_ok {
                Ok(()) => {
                    failed_evaluations = 0;
                    let trial_cost = ws.trial.weigh(robust, &ends);
                    let actual = if trial_cost < 100.0 * cost {
                        1.0 - trial_cost / cost
                    } else {
                        -1.0
                    };
                    (actual, trial_cost)
                }
                Err(error) => {
                    failed_evaluations += 1;
                    if failed_evaluations >= options.max_failed_evaluations {
                        break 'outer Termination::EvaluationFailed(error);
                    }
                    (-1.0, f64::INFINITY)
                }
            };
            // Relative quantities (Moré 1978 §4): predicted reduction, and the derivative of the
            // normalised cost along the step, h'(0) = gᵀδ / F.
            let predicted = predicted / cost;
            let slope = -descent / cost;
            let ratio = if predicted > 0.0 {
                actual / predicted
            } else {
                0.0
            };

            if ratio <= 0.25 {
                let mut shrink = if actual >= 0.0 {
                    0.5
                } else {
                    0.5 * slope / (slope + 0.5 * actual)
                };
                if trial_cost >= 100.0 * cost || shrink < 0.1 {
                    shrink = 0.1;
                }
                radius = shrink * radius.min(10.0 * step_norm);
                lambda /= shrink;
            } else if lambda == 0.0 || ratio >= 0.75 {
                radius = 2.0 * step_norm;
                lambda *= 0.5;
            }

            let accepted = ratio >= ACCEPT_RATIO;
            if accepted {
                x = trial;
                cost = trial_cost;
                ws.accept_trial();
                iterations += 1;
                problem.tangent_magnitudes(&x, &mut ws.magnitudes);
                xnorm = ws.scaled_norm_of_magnitudes();
            }

            // MINPACK tests the predicted reduction of the step just taken, which a small trust
            // radius keeps small far from the minimum (the fit then stops short); testing what
            // the undamped step could still gain only stops where the model has nothing left.
            let ftol = options.ftol.max(f64::EPSILON);
            if actual.abs() <= ftol && attainable <= ftol && 0.5 * ratio <= 1.0 {
                break 'outer Termination::CostReductionSmall;
            }
            if radius <= options.xtol.max(f64::EPSILON) * xnorm {
                break 'outer Termination::StepSmall;
            }
            if radius.is_nan() || radius <= 0.0 {
                break 'outer Termination::NoProgress;
            }
            if evaluations >= max_evaluations {
                break 'outer Termination::EvaluationLimit;
            }
            if accepted {
                continue 'outer;
            }
        }
    };

    // Statistics at the final point: weights, weighted Jacobian, covariance.
    let robust_report = robust.map(|robust| robust::report(robust, &ends, &ws.current.residuals));
    let covariance = if options.covariance {
        ws.current.weigh(robust, &ends);
        let residual_norm = ws.load_weighted(&ends);
        covariance::analyze(
            &param_names,
            &mut ws.factor,
            residual_norm * residual_norm,
            options.singular_tolerance,
            options.conditioning,
        )
    } else {
        Err(CovarianceError::NotRequested)
    };
    Ok(Solution {
        params: x,
        termination,
        cost,
        initial_cost,
        residuals: ws.current.residuals,
        iterations,
        evaluations,
        param_names,
        covariance,
        robust: robust_report,
    })
}

/// The damped step for trust radius `radius` (warm-started at the last λ) into `z`, with the
/// new λ, the predicted reduction, `−gᵀz`, and the reduction the Gauss–Newton step would
/// predict (infinite when the system cannot give that step, so the cost test waits).
fn damped_step(
    system: &mut dyn DampedSystem,
    radius: f64,
    lambda: f64,
    z: &mut [f64],
) -> (f64, f64, f64, f64) {
    let lambda = levenberg_parameter(system, radius, lambda);
    system.step(lambda, z);
    let (predicted, descent) = system.predicted(z);
    let attainable = system.gauss_newton_reduction().unwrap_or(f64::INFINITY);
    (lambda, predicted, descent, attainable)
}

fn check_options(options: &Options) -> Result<(), SolveError> {
    let non_negative = [
        ("ftol", options.ftol),
        ("xtol", options.xtol),
        ("gtol", options.gtol),
    ];
    for (name, value) in non_negative {
        if !(value >= 0.0 && value.is_finite()) {
            return Err(SolveError::InvalidOption { name, value });
        }
    }
    let mut positive = vec![
        ("step_bound", options.step_bound),
        ("singular_tolerance", options.singular_tolerance),
    ];
    if let Some(robust) = &options.robust {
        positive.push(("robust.scale", robust.scale));
        positive.push(("robust.reject_norm", robust.reject_norm));
    }
    for (name, value) in positive {
        if !(value > 0.0 && value.is_finite()) {
            return Err(SolveError::InvalidOption { name, value });
        }
    }
    Ok(())
}

/// Residuals, Jacobian and block weights at one point.
#[derive(Debug)]
struct Point {
    residuals: Vec<f64>,
    jacobian: Mat<f64>,
    weights: Vec<f64>,
}

impl Point {
    fn new(m: usize, n: usize, blocks: usize) -> Self {
        Self {
            residuals: vec![0.0; m],
            jacobian: Mat::zeros(m, n),
            weights: vec![1.0; blocks],
        }
    }

    /// Residuals and Jacobian at `p` (Jacobian zeroed first), refusing non-finite values.
    fn evaluate<P: Problem>(&mut self, problem: &P, p: &P::Params) -> Result<(), EvalError> {
        self.jacobian.fill(0.0);
        problem.evaluate(p, &mut self.residuals, Some(self.jacobian.as_mut()))?;
        if let Some(i) = self.residuals.iter().position(|r| !r.is_finite()) {
            return Err(EvalError::new(format!(
                "residual {i} is not finite ({})",
                self.residuals[i]
            )));
        }
        for j in 0..self.jacobian.ncols() {
            if let Some(i) = self
                .jacobian
                .col_as_slice(j)
                .iter()
                .position(|a| !a.is_finite())
            {
                return Err(EvalError::new(format!(
                    "Jacobian entry ({i}, {j}) is not finite"
                )));
            }
        }
        Ok(())
    }

    /// The cost at this point; fills the block weights.
    fn weigh(&mut self, robust: Option<&Robust>, ends: &[usize]) -> f64 {
        robust::weigh(robust, ends, &self.residuals, &mut self.weights)
    }
}

/// Every buffer of one solve.
#[derive(Debug)]
struct Workspace {
    /// The current (last accepted) point.
    current: Point,
    /// The point a trial step leads to.
    trial: Point,
    /// `√w ⊙ r`.
    weighted_residuals: Vec<f64>,
    /// Column norms of the weighted Jacobian.
    column_norms: Vec<f64>,
    /// MINPACK's scaling `D` (only grows).
    scaling: Vec<f64>,
    magnitudes: Vec<f64>,
    /// SVD of `√w J D⁻¹`; `factor.a` holds the weighted Jacobian between `load_weighted` and
    /// `factor_scaled` (which overwrites it).
    factor: Factor,
    sigma: Vec<f64>,
    /// `Uᵀ (√w ⊙ r)`.
    b: Vec<f64>,
    /// The normal equations of `√w J D⁻¹` (for [`StepSolver::NormalEquations`]).
    normal: NormalModel,
    /// The scaled step `z = D δ`.
    z: Vec<f64>,
    /// The tangent step `δ = D⁻¹ z`.
    delta: Vec<f64>,
}

impl Workspace {
    fn new(m: usize, n: usize, blocks: usize) -> Self {
        Self {
            current: Point::new(m, n, blocks),
            trial: Point::new(m, n, blocks),
            weighted_residuals: vec![0.0; m],
            column_norms: vec![0.0; n],
            scaling: vec![1.0; n],
            magnitudes: vec![1.0; n],
            factor: Factor::new(m, n),
            sigma: vec![0.0; n],
            b: vec![0.0; n],
            normal: NormalModel::new(n),
            z: vec![0.0; n],
            delta: vec![0.0; n],
        }
    }

    /// Fills `factor.a = √w J`, `weighted_residuals = √w r` and the column norms from the current
    /// point's residuals, Jacobian and block weights; returns `‖√w r‖`.
    fn load_weighted(&mut self, ends: &[usize]) -> f64 {
        let mut start = 0;
        for (&end, &w) in ends.iter().zip(&self.current.weights) {
            let root = w.sqrt();
            for (wr, r) in self.weighted_residuals[start..end]
                .iter_mut()
                .zip(&self.current.residuals[start..end])
            {
                *wr = root * r;
            }
            start = end;
        }
        for j in 0..self.current.jacobian.ncols() {
            let source = self.current.jacobian.col_as_slice(j);
            let target = self.factor.a.col_as_slice_mut(j);
            let mut start = 0;
            for (&end, &w) in ends.iter().zip(&self.current.weights) {
                let root = w.sqrt();
                for (t, s) in target[start..end].iter_mut().zip(&source[start..end]) {
                    *t = root * s;
                }
                start = end;
            }
            self.column_norms[j] = target.iter().map(|a| a * a).sum::<f64>().sqrt();
        }
        self.weighted_residuals
            .iter()
            .map(|r| r * r)
            .sum::<f64>()
            .sqrt()
    }

    /// MINPACK's gradient test quantity: `max_j |a_jᵀ r| / (‖a_j‖ ‖r‖)` over non-zero columns
    /// (0 when the residuals vanish).
    fn gradient_cosine(&self, residual_norm: f64) -> f64 {
        if residual_norm <= 0.0 {
            return 0.0;
        }
        (0..self.column_norms.len())
            .filter(|&j| self.column_norms[j] > 0.0)
            .map(|j| {
                let dot: f64 = self
                    .factor
                    .a
                    .col_as_slice(j)
                    .iter()
                    .zip(&self.weighted_residuals)
                    .map(|(a, r)| a * r)
                    .sum();
                dot.abs() / (self.column_norms[j] * residual_norm)
            })
            .fold(0.0, f64::max)
    }

    /// `D = ‖a_j‖` at the first iteration (1 for a zero column), then `max(D, ‖a_j‖)`.
    fn update_scaling(&mut self, first: bool) {
        for (d, &norm) in self.scaling.iter_mut().zip(&self.column_norms) {
            *d = if first {
                if norm > 0.0 { norm } else { 1.0 }
            } else {
                d.max(norm)
            };
        }
    }

    /// `‖D ⊙ magnitudes‖`, MINPACK's `‖D x‖`.
    fn scaled_norm_of_magnitudes(&self) -> f64 {
        self.scaling
            .iter()
            .zip(&self.magnitudes)
            .map(|(d, x)| (d * x) * (d * x))
            .sum::<f64>()
            .sqrt()
    }

    /// Scales `factor.a`'s columns by `D⁻¹` and prepares the damped system: the SVD (`sigma`,
    /// `b = Uᵀ (√w r)`, `V` in `factor`) or the normal equations.
    fn linearise(&mut self, solver: StepSolver) -> Result<(), faer::linalg::svd::SvdError> {
        for (j, &d) in self.scaling.iter().enumerate() {
            self.factor
                .a
                .col_as_slice_mut(j)
                .iter_mut()
                .for_each(|a| *a /= d);
        }
        if solver == StepSolver::NormalEquations {
            self.normal
                .load(self.factor.a.as_ref(), &self.weighted_residuals);
            return Ok(());
        }
        self.factor.rhs.copy_from_slice(&self.weighted_residuals);
        self.factor.factor(true, true)?;
        self.factor.projected_rhs(&mut self.b);
        for (i, sigma) in self.sigma.iter_mut().enumerate() {
            *sigma = self.factor.sigma[i];
        }
        Ok(())
    }

    /// `δ = D⁻¹ z`.
    fn unscale_step(&mut self) {
        for ((delta, z), d) in self.delta.iter_mut().zip(&self.z).zip(&self.scaling) {
            *delta = z / d;
        }
    }

    /// The trial point becomes the current one.
    fn accept_trial(&mut self) {
        std::mem::swap(&mut self.current, &mut self.trial);
    }
}
