//! The damped Gauss–Newton step in scaled coordinates, from the SVD of the scaled Jacobian.
//!
//! With `J D⁻¹ = U Σ Vᵀ` (thin SVD) and `b = Uᵀ r`, the Levenberg–Marquardt step
//! `δ(λ) = argmin ‖J δ + r‖² + λ ‖D δ‖²` is, in scaled coordinates `z = D δ`,
//! `z(λ) = −V c(λ)` with `c_i = σ_i b_i / (σ_i² + λ)`. This is the exact solution of the augmented
//! least-squares problem `[J; √λ D] δ ≈ [−r; 0]` (Moré 1978 §3) for every λ at O(n) cost, and it
//! never forms `JᵀJ`, so it keeps full accuracy at condition numbers 1e5–1e8 where the normal
//! equations lose 10–16 digits.

/// The per-Jacobian factorisation the step is computed from: singular values `σ_i` of `J D⁻¹`
/// and the residual's coordinates `b_i = u_iᵀ r` in the left singular basis.
#[derive(Debug, Clone, Copy)]
pub struct ScaledModel<'a> {
    /// Singular values of `J D⁻¹` (any order, all ≥ 0).
    pub sigma: &'a [f64],
    /// `Uᵀ r`.
    pub b: &'a [f64],
}

impl ScaledModel<'_> {
    /// Largest singular value.
    fn sigma_max(&self) -> f64 {
        self.sigma.iter().fold(0.0, |a: f64, &s| a.max(s))
    }

    /// Threshold below which a singular value counts as zero for the undamped (λ = 0) step,
    /// which is then the minimum-norm pseudo-inverse step.
    fn rank_floor(&self) -> f64 {
        self.sigma_max() * f64::EPSILON * (self.sigma.len().max(1) as f64) * 16.0
    }

    /// Step coefficients `c_i(λ)` (the scaled step is `z = −V c`).
    pub fn coefficients(&self, lambda: f64, c: &mut [f64]) {
        let floor = self.rank_floor();
        for ((c, &s), &b) in c.iter_mut().zip(self.sigma).zip(self.b) {
            *c = if lambda > 0.0 {
                s * b / (s * s + lambda)
            } else if s > floor {
                b / s
            } else {
                0.0
            };
        }
    }

    /// `‖z(λ)‖` and its derivative `d‖z‖/dλ` (for λ > 0).
    fn step_norm(&self, lambda: f64) -> (f64, f64) {
        let floor = self.rank_floor();
        let (mut norm2, mut dnorm2) = (0.0, 0.0);
        for (&s, &b) in self.sigma.iter().zip(self.b) {
            if lambda > 0.0 {
                let den = s * s + lambda;
                let c = s * b / den;
                norm2 += c * c;
                dnorm2 -= 2.0 * c * c / den;
            } else if s > floor {
                norm2 += (b / s) * (b / s);
            }
        }
        let norm = norm2.sqrt();
        let derivative = if norm > 0.0 {
            dnorm2 / (2.0 * norm)
        } else {
            0.0
        };
        (norm, derivative)
    }

    /// Norm of the scaled gradient `‖D⁻¹ Jᵀ r‖ = ‖Σ b‖`.
    pub fn scaled_gradient_norm(&self) -> f64 {
        self.sigma
            .iter()
            .zip(self.b)
            .map(|(s, b)| (s * b) * (s * b))
            .sum::<f64>()
            .sqrt()
    }

    /// Predicted reduction of `½‖J δ + r‖²` (plus nothing: the model's own decrease) for the step
    /// with coefficients `c` at damping λ: `Σ σ_i b_i c_i − ½ Σ σ_i² c_i²`, together with
    /// `−gᵀδ = Σ σ_i b_i c_i` (the directional derivative's magnitude).
    pub fn predicted(&self, c: &[f64]) -> (f64, f64) {
        let (mut linear, mut quadratic) = (0.0, 0.0);
        for ((&s, &b), &c) in self.sigma.iter().zip(self.b).zip(c) {
            linear += s * b * c;
            quadratic += (s * c) * (s * c);
        }
        (linear - 0.5 * quadratic, linear)
    }

    /// The largest decrease the linear model can give, `½ Σ b_i²` over the non-zero singular
    /// values: the predicted reduction of the undamped (Gauss–Newton) step.
    pub fn gauss_newton_reduction(&self) -> f64 {
        let floor = self.rank_floor();
        0.5 * self
            .sigma
            .iter()
            .zip(self.b)
            .filter(|&(&s, _)| s > floor)
            .map(|(_, b)| b * b)
            .sum::<f64>()
    }

    /// Moré's Levenberg parameter (1978 §5, MINPACK `lmpar`): the λ ≥ 0 for which the scaled step
    /// satisfies `|‖z(λ)‖ − Δ| ≤ 0.1 Δ`, or λ = 0 when the Gauss–Newton step already lies
    /// within `1.1 Δ`. A safeguarded Newton iteration on `1/‖z(λ)‖ − 1/Δ` (nearly linear in λ)
    /// inside a shrinking bracket `[lo, hi]`; `previous` (the last λ) is the starting guess.
    /// Valid for any `Δ > 0`; returns 0 when the gradient is zero.
    pub fn levenberg_parameter(&self, delta: f64, previous: f64) -> f64 {
        const MAX_ITERATIONS: usize = 30;
        let (gauss_newton_norm, _) = self.step_norm(0.0);
        let excess = gauss_newton_norm - delta;
        if excess <= 0.1 * delta {
            return 0.0;
        }
        let gradient_norm = self.scaled_gradient_norm();
        if gradient_norm <= 0.0 {
            return 0.0;
        }
        // Lower bound: the Newton step from λ = 0 of the convex decreasing ‖z(λ)‖ − Δ, available
        // when the Gauss–Newton step is the full-rank one (otherwise ‖z(0⁺)‖ ≠ ‖z(0)‖).
        let floor = self.rank_floor();
        let full_rank = self.sigma.iter().all(|&s| s > floor);
        let mut lo = if full_rank {
            // d‖z‖/dλ at 0⁺ = −Σ b_i²/σ_i⁴ / ‖z(0)‖.
            let d0: f64 = self
                .sigma
                .iter()
                .zip(self.b)
                .map(|(s, b)| b * b / (s * s * s * s))
                .sum::<f64>()
                / gauss_newton_norm;
            (excess / d0).max(0.0)
        } else {
            0.0
        };
        // Upper bound: ‖z(λ)‖ ≤ ‖Σ b‖ / λ.
        let mut hi = gradient_norm / delta;
        // (max/min rather than clamp: rounding may leave lo a hair above hi.)
        let mut lambda = previous.max(lo).min(hi);
        if lambda <= 0.0 {
            lambda = gradient_norm / gauss_newton_norm;
        }
        for iteration in 0..MAX_ITERATIONS {
            if lambda <= lo || lambda >= hi {
                lambda = (0.001 * hi).max((lo * hi).sqrt());
            }
            if lambda <= 0.0 {
                lambda = f64::MIN_POSITIVE.max(0.001 * hi);
            }
            let (norm, derivative) = self.step_norm(lambda);
            let fp = norm - delta;
            if fp.abs() <= 0.1 * delta || iteration + 1 == MAX_ITERATIONS || derivative >= 0.0 {
                break;
            }
            if fp > 0.0 {
                lo = lo.max(lambda);
            } else {
                hi = hi.min(lambda);
            }
            // Newton on 1/‖z‖ − 1/Δ: λ ← λ − (‖z‖/Δ)·(‖z‖ − Δ)/(d‖z‖/dλ).
            lambda = lo.max(lambda - (norm / delta) * fp / derivative);
        }
        lambda
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step_length(model: &ScaledModel<'_>, lambda: f64) -> f64 {
        let mut c = vec![0.0; model.sigma.len()];
        model.coefficients(lambda, &mut c);
        c.iter().map(|c| c * c).sum::<f64>().sqrt()
    }

    #[test]
    fn lambda_puts_the_step_on_the_trust_region_boundary() {
        let sigma = [1e4, 3.0, 1e-3];
        let b = [2.0, -1.0, 0.5];
        let model = ScaledModel {
            sigma: &sigma,
            b: &b,
        };
        let gauss_newton = step_length(&model, 0.0);
        for delta in [1e-6, 1e-3, 0.1, 1.0, 100.0, 0.5 * gauss_newton] {
            let lambda = model.levenberg_parameter(delta, 0.0);
            assert!(lambda > 0.0);
            let norm = step_length(&model, lambda);
            assert!(
                (norm - delta).abs() <= 0.1 * delta,
                "Δ = {delta}: ‖z‖ = {norm}"
            );
            // Warm start from a far-off λ reaches the same band.
            let warm = model.levenberg_parameter(delta, 1e9);
            assert!((step_length(&model, warm) - delta).abs() <= 0.1 * delta);
        }
        assert!(
            model.levenberg_parameter(1.1 * gauss_newton, 1.0) <= 0.0,
            "inside the region: λ = 0"
        );
    }

    #[test]
    fn rank_deficient_gauss_newton_step_is_the_minimum_norm_one() {
        let sigma = [2.0, 0.0];
        let b = [4.0, 3.0];
        let model = ScaledModel {
            sigma: &sigma,
            b: &b,
        };
        let mut c = [0.0; 2];
        model.coefficients(0.0, &mut c);
        assert!(
            (c[0] - 2.0).abs() < 1e-15 && c[1].abs() < f64::MIN_POSITIVE,
            "{c:?}"
        );
        let lambda = model.levenberg_parameter(1.0, 0.0);
        assert!((step_length(&model, lambda) - 1.0).abs() <= 0.1);
    }

    #[test]
    fn predicted_reduction_matches_the_quadratic_model() {
        // Diagonal J D⁻¹ = diag(σ), r = b: ½‖r‖² − ½‖Σ z + b‖² with z = −c.
        let sigma = [3.0, 0.5];
        let b = [1.0, -2.0];
        let model = ScaledModel {
            sigma: &sigma,
            b: &b,
        };
        let mut c = [0.0; 2];
        model.coefficients(0.7, &mut c);
        let after: f64 = (0..2).map(|i| (b[i] - sigma[i] * c[i]).powi(2)).sum();
        let before: f64 = b.iter().map(|b| b * b).sum();
        let (reduction, _) = model.predicted(&c);
        assert!((reduction - 0.5 * (before - after)).abs() < 1e-14);
    }
}
