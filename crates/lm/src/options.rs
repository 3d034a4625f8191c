//! Solver options (MINPACK-like defaults) and the reasons it stops.

use super::{EvalError, Robust};

/// Options of [`solve`](super::solve). The defaults follow MINPACK `lmder` (the Moré radius
/// rules, `100·(n+1)` evaluations) with two changes: tolerances tightened to 1e-10, because
/// metrology fits must not stop short of the solution (MINPACK's √ε ≈ 1.5e-8 and Ceres' 1e-6
/// do; `shared/reference/algorithms.md` §1.3), and an initial step bound of 1 instead of 100
/// (inside MINPACK's recommended 0.1–100): with 100 the first step of NIST's BoxBOD from start 1
/// jumps onto the `b2 → ∞` plateau, and MGH09 from start 1 needs 500 instead of 95 iterations.
///
/// With `ftol` the parameters are within about `√(ftol·(m − n))` of their own standard deviation
/// of the minimum (2e-4 σ for the sensor calibration at the default); set 1e-15 to go to the
/// limit of double precision.
///
/// Outside this crate, build it from the defaults with the `with_*` methods (the struct may gain
/// fields):
///
/// ```
/// use tscal_lm::{Loss, Options, Robust};
///
/// // A Huber loss for 2-D spot residuals of σ ≈ 0.18 px per axis (scale 2σ√2 ≈ 0.5 px),
/// // at most 50 iterations; everything else at its default.
/// let options = Options::default()
///     .with_max_iterations(50)
///     .with_robust(Some(Robust::new(Loss::Huber, 0.5)));
/// assert_eq!(options.max_iterations, 50);
/// assert!(options.covariance && options.robust.is_some());
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Options {
    /// Relative cost reduction tolerance: stop when both the actual and the predicted relative
    /// reduction of the cost in a step are at most `ftol` (MINPACK info 1).
    pub ftol: f64,
    /// Relative step tolerance: stop when the trust radius `Δ ≤ xtol·‖D m‖`, with `m` the
    /// [`tangent magnitudes`](super::Problem::tangent_magnitudes) (MINPACK info 2).
    pub xtol: f64,
    /// Gradient tolerance: stop when the largest cosine between the (weighted) residual vector
    /// and a Jacobian column is at most `gtol` (MINPACK info 4).
    pub gtol: f64,
    /// Initial trust radius as a multiple of `‖D m‖` (MINPACK `factor`).
    pub step_bound: f64,
    /// Cap on outer iterations (Jacobian evaluations after the first).
    pub max_iterations: usize,
    /// Cap on residual evaluations; `None` means MINPACK's `100·(n+1)`.
    pub max_evaluations: Option<usize>,
    /// Consecutive failed trial evaluations ([`EvalError`] or non-finite values) tolerated before
    /// giving up with [`Termination::EvaluationFailed`]; each failure shrinks Δ tenfold.
    pub max_failed_evaluations: usize,
    /// Robust loss over residual blocks; `None` is plain least squares.
    pub robust: Option<Robust>,
    /// Relative singular-value threshold of the column-normalised Jacobian below which the
    /// normal matrix counts as singular at the solution (its parameters undeterminable).
    pub singular_tolerance: f64,
    /// Compute the covariance at the solution (one extra QR and the inverse of its triangle);
    /// if false, [`Solution::covariance`](super::Solution::covariance) is
    /// [`CovarianceError::NotRequested`](super::CovarianceError::NotRequested).
    pub covariance: bool,
    /// With the covariance, also the Jacobian's condition numbers, raw and column-normalised
    /// ([`Covariance::condition`](super::Covariance::condition),
    /// [`Covariance::scaled_condition`](super::Covariance::scaled_condition)): two n × n SVDs,
    /// at n ≈ 30 more than the rest of the covariance. Without them the covariance's existence
    /// is decided by the same test, through a bound where it suffices
    /// ([`super::covariance`]).
    pub conditioning: bool,
    /// How each damped step is solved.
    pub step_solver: StepSolver,
}

/// How the damped system `(AᵀA + λ I) z = −Aᵀ r` of each iteration is solved (`A` the scaled
/// Jacobian; [`super::step`]). Both give the same step up to rounding; they differ in cost and
/// in the conditioning they tolerate. The covariance at the solution is always from the QR of
/// the Jacobian (`R⁻¹R⁻ᵀ`, its existence decided by the singular values of R), whichever solver
/// took the steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum StepSolver {
    /// One SVD of `A` per Jacobian, every λ from it at O(n): exact at any conditioning (the
    /// sensor calibration's raw Jacobian has condition ~1e5). Costs one QR and one n × n SVD per
    /// iteration.
    #[default]
    Svd,
    /// The normal matrix `AᵀA` and one Cholesky factorisation per λ: O(m n²/2 + n³/6) per
    /// iteration, several times cheaper than the SVD at n ≈ 30. Valid when the scaled Jacobian
    /// is well conditioned (κ ≲ 1e6; the step then keeps ≥ 4 digits, and the solution, the zero
    /// of the gradient, does not depend on them). Where the normal matrix is singular to working
    /// precision, its Gauss–Newton step is the minimum-norm one through a tiny damping.
    NormalEquations,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            ftol: 1e-10,
            xtol: 1e-10,
            gtol: 1e-10,
            step_bound: 1.0,
            max_iterations: 200,
            max_evaluations: None,
            max_failed_evaluations: 5,
            robust: None,
            singular_tolerance: 1e-10,
            covariance: true,
            conditioning: true,
            step_solver: StepSolver::Svd,
        }
    }
}

impl Options {
    /// Sets [`ftol`](Self::ftol): the relative cost-reduction tolerance (dimensionless).
    #[must_use]
    pub fn with_ftol(mut self, ftol: f64) -> Self {
        self.ftol = ftol;
        self
    }

    /// Sets [`xtol`](Self::xtol): the relative step tolerance (dimensionless).
    #[must_use]
    pub fn with_xtol(mut self, xtol: f64) -> Self {
        self.xtol = xtol;
        self
    }

    /// Sets [`gtol`](Self::gtol): the gradient tolerance (a cosine).
    #[must_use]
    pub fn with_gtol(mut self, gtol: f64) -> Self {
        self.gtol = gtol;
        self
    }

    /// Sets [`step_bound`](Self::step_bound): the initial trust radius in units of `‖D m‖`.
    #[must_use]
    pub fn with_step_bound(mut self, step_bound: f64) -> Self {
        self.step_bound = step_bound;
        self
    }

    /// Sets [`max_iterations`](Self::max_iterations): the cap on Jacobian evaluations.
    #[must_use]
    pub fn with_max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }

    /// Sets [`max_evaluations`](Self::max_evaluations): the cap on residual evaluations
    /// (`None`: MINPACK's `100·(n+1)`).
    #[must_use]
    pub fn with_max_evaluations(mut self, max_evaluations: Option<usize>) -> Self {
        self.max_evaluations = max_evaluations;
        self
    }

    /// Sets [`max_failed_evaluations`](Self::max_failed_evaluations): how many consecutive
    /// unevaluable trial points end the solve.
    #[must_use]
    pub fn with_max_failed_evaluations(mut self, max_failed_evaluations: usize) -> Self {
        self.max_failed_evaluations = max_failed_evaluations;
        self
    }

    /// Sets [`robust`](Self::robust): the robust loss (`None`: plain least squares).
    #[must_use]
    pub fn with_robust(mut self, robust: Option<Robust>) -> Self {
        self.robust = robust;
        self
    }

    /// Sets [`singular_tolerance`](Self::singular_tolerance): the relative singular value of the
    /// column-normalised Jacobian below which parameters count as undeterminable.
    #[must_use]
    pub fn with_singular_tolerance(mut self, singular_tolerance: f64) -> Self {
        self.singular_tolerance = singular_tolerance;
        self
    }

    /// Sets [`covariance`](Self::covariance): whether the covariance is computed at the solution.
    #[must_use]
    pub fn with_covariance(mut self, covariance: bool) -> Self {
        self.covariance = covariance;
        self
    }

    /// Sets [`conditioning`](Self::conditioning): whether the covariance also carries the
    /// Jacobian's two condition numbers (two n × n SVDs more).
    #[must_use]
    pub fn with_conditioning(mut self, conditioning: bool) -> Self {
        self.conditioning = conditioning;
        self
    }

    /// Sets [`step_solver`](Self::step_solver): how each damped step is solved.
    #[must_use]
    pub fn with_step_solver(mut self, step_solver: StepSolver) -> Self {
        self.step_solver = step_solver;
        self
    }
}

/// Why the solver stopped. The first three are convergence; the others mean the returned
/// parameters are the best found but not certified optimal.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// The gradient is orthogonal to the residual to within `gtol` (or is zero: the residuals
    /// vanished).
    GradientSmall,
    /// The trust radius shrank below `xtol` relative to the parameters' scale.
    StepSmall,
    /// The actual and predicted relative cost reductions are below `ftol`.
    CostReductionSmall,
    /// `max_iterations` reached.
    IterationLimit,
    /// `max_evaluations` reached.
    EvaluationLimit,
    /// The model predicts no decrease although the gradient is not small, or the trust radius
    /// collapsed to machine precision: the problem is singular or badly scaled there.
    NoProgress,
    /// `max_failed_evaluations` consecutive trial points could not be evaluated; the last error.
    EvaluationFailed(EvalError),
}

impl Termination {
    /// Whether this is one of the convergence tests (gradient, step, cost reduction).
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Termination::GradientSmall | Termination::StepSmall | Termination::CostReductionSmall
        )
    }
}
