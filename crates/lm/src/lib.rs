//! A Levenberg–Marquardt least-squares solver on faer, shared by every estimation in tscal
//! (the sensor calibration, [G] §3 Eq. 14, and the N-theodolite bundle adjustment, [W]).
//!
//! The algorithm is Moré's (J. J. Moré, "The Levenberg–Marquardt algorithm: implementation and
//! theory", 1978; MINPACK `lmder`), written here from that paper:
//! - the trust region lives in *scaled* tangent space `‖D δ‖ ≤ Δ`, with `D` the Jacobian's column
//!   norms, each updated as the maximum of its old and new value, so the method does not care
//!   about parameter units (the sensor calibration's raw Jacobian has condition ~1e5,
//!   DESIGN.md §5);
//! - the Levenberg parameter λ is chosen so that `|‖D δ‖ − Δ| ≤ 0.1 Δ`, by Moré's safeguarded
//!   Newton iteration on the secular equation ([`step`]); the damped system
//!   `min ‖J δ + r‖² + λ ‖D δ‖²` is solved exactly for each λ from one SVD of `J D⁻¹` per
//!   Jacobian (a Householder QR, then the SVD of the n × n triangle), which never forms `JᵀJ`
//!   and so never squares the condition number (or, for well-conditioned problems such as the
//!   bundle adjustment, from the normal equations by one Cholesky per λ: [`StepSolver`]);
//! - Δ follows the gain ratio ρ (actual / predicted reduction); a step is accepted iff ρ ≥ 1e-4;
//! - the stopping tests (gradient, step, cost reduction, caps, no progress) are distinct and
//!   reported as a [`Termination`].
//!
//! Parameters are updated geodesically through [`Problem::retract`] (`x ⊞ δ`), so rotations stay on
//! SO(3). An optional robust loss ([`Robust`]: Huber or Cauchy) reweights residual blocks
//! (IRLS, Triggs et al. 2000 "Bundle adjustment — a modern synthesis" §4.3) and reports the
//! down-weighted and rejected blocks. At the solution, [`covariance`] gives `s² (JᵀJ)⁻¹`, standard
//! deviations, correlations and condition numbers, or names the parameters that the data cannot
//! determine.
//!
//! ```
//! use tscal_lm::{solve, EvalError, Options, Problem, Termination};
//!
//! /// Fit y = a·exp(b·t) to samples.
//! struct ExpFit { t: Vec<f64>, y: Vec<f64> }
//!
//! impl Problem for ExpFit {
//!     type Params = [f64; 2];
//!     fn residual_count(&self) -> usize { self.t.len() }
//!     fn tangent_dim(&self) -> usize { 2 }
//!     fn param_names(&self) -> Vec<String> { vec!["a".into(), "b".into()] }
//!     fn evaluate(&self, p: &[f64; 2], r: &mut [f64], jac: Option<faer::MatMut<'_, f64>>)
//!         -> Result<(), EvalError> {
//!         for (i, (&t, &y)) in self.t.iter().zip(&self.y).enumerate() {
//!             r[i] = p[0] * (p[1] * t).exp() - y;
//!         }
//!         if let Some(mut jac) = jac {
//!             for (i, &t) in self.t.iter().enumerate() {
//!                 jac[(i, 0)] = (p[1] * t).exp();
//!                 jac[(i, 1)] = p[0] * t * (p[1] * t).exp();
//!             }
//!         }
//!         Ok(())
//!     }
//!     fn retract(&self, p: &[f64; 2], delta: &[f64]) -> [f64; 2] {
//!         [p[0] + delta[0], p[1] + delta[1]]
//!     }
//! }
//!
//! let t: Vec<f64> = (0..20).map(|i| 0.1 * f64::from(i)).collect();
//! let y = t.iter().map(|t| 2.0 * (-1.5 * t).exp()).collect();
//! let fit = solve(&ExpFit { t, y }, [1.0, 0.0], &Options::default()).unwrap();
//! assert!((fit.params[0] - 2.0).abs() < 1e-10 && (fit.params[1] + 1.5).abs() < 1e-10);
//! assert!(!matches!(fit.termination, Termination::EvaluationFailed(_)));
//! let cov = fit.covariance.as_ref().unwrap();
//! assert_eq!(cov.std_dev.len(), 2);
//! ```

#![warn(missing_docs)]

pub mod covariance;
mod factor;
mod options;
mod problem;
pub mod robust;
mod solve;
pub mod step;

pub use covariance::{Covariance, CovarianceError};
pub use options::{Options, StepSolver, Termination};
pub use problem::{BlockLayout, EvalError, Problem};
pub use robust::{BlockWeight, Loss, Robust, RobustReport};
pub use solve::{Solution, SolveError, solve};
