//! The damped Gauss–Newton step in scaled coordinates, and the choice of its damping.
//!
//! With `J D⁻¹ = U Σ Vᵀ` (thin SVD) and `b = Uᵀ r`, the Levenberg–Marquardt step
//! `δ(λ) = argmin ‖J δ + r‖² + λ ‖D δ‖²` is, in scaled coordinates `z = D δ`,
//! `z(λ) = −V c(λ)` with `c_i = σ_i b_i / (σ_i² + λ)`. This is the exact solution of the augmented
//! least-squares problem `[J; √λ D] δ ≈ [−r; 0]` (Moré 1978 §3) for every λ at O(n) cost, and it
//! never forms `JᵀJ`, so it keeps full accuracy at condition numbers 1e5–1e8 where the normal
//! equations lose 10–16 digits ([`ScaledModel`], the default). For problems that are well
//! conditioned after the column scaling, the normal equations by Cholesky give the same step far
//! more cheaply ([`NormalModel`], chosen by [`super::StepSolver`]).

/// What the choice of the Levenberg parameter and the step need from one linearisation, in
/// scaled coordinates `z = D δ` with `A = J D⁻¹` (weighted) and the scaled gradient `g = Aᵀ r`:
/// the damped step `z(λ) = −(AᵀA + λ I)⁻¹ g`, its length and the model's predicted reduction.
/// Two implementations: [`ScaledModel`] (from the SVD of `A`, exact at any conditioning) and
/// [`NormalModel`] (from the normal matrix `AᵀA` by Cholesky, for well-conditioned problems).
pub trait DampedSystem {
    /// `‖g‖ = ‖D⁻¹ Jᵀ r‖`.
    fn gradient_norm(&self) -> f64;

    /// `‖z(λ)‖` and `d‖z‖/dλ`. At λ = 0: the Gauss–Newton step (the minimum-norm one if `A` is
    /// rank deficient) with the right derivative at 0⁺ when that step is the full-rank one, else
    /// a derivative of 0 (unknown); `None` when the system cannot give the λ = 0 step at all.
    fn step_norm(&mut self, lambda: f64) -> Option<(f64, f64)>;

    /// The scaled step `z(λ)` into `z` (zero if the system cannot give it).
    fn step(&mut self, lambda: f64, z: &mut [f64]);

    /// Predicted reduction of `½‖A z + r‖²` for the step `z`: `−gᵀz − ½‖A z‖²`, together with
    /// `−gᵀz` (the directional derivative's magnitude).
    fn predicted(&self, z: &[f64]) -> (f64, f64);

    /// The largest decrease the linear model can give: the predicted reduction of the undamped
    /// (Gauss–Newton) step, `½ gᵀ (AᵀA)⁺ g`; `None` when the system cannot give it.
    fn gauss_newton_reduction(&mut self) -> Option<f64>;
}

/// The per-Jacobian factorisation the step is computed from: singular values `σ_i` of `J D⁻¹`,
/// the residual's coordinates `b_i = u_iᵀ r` in the left singular basis, and the right singular
/// vectors `V` (columns).
#[derive(Debug, Clone, Copy)]
pub struct ScaledModel<'a> {
    /// Singular values of `J D⁻¹` (any order, all ≥ 0).
    pub sigma: &'a [f64],
    /// `Uᵀ r`.
    pub b: &'a [f64],
    /// `V`, n × n, column `i` belonging to `sigma[i]`.
    pub v: faer::MatRef<'a, f64>,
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

    /// Step coefficient `c_i(λ)` (the scaled step is `z = −V c`), given [`Self::rank_floor`].
    fn coefficient(&self, i: usize, lambda: f64, floor: f64) -> f64 {
        let (s, b) = (self.sigma[i], self.b[i]);
        if lambda > 0.0 {
            s * b / (s * s + lambda)
        } else if s > floor {
            b / s
        } else {
            0.0
        }
    }
}

impl DampedSystem for ScaledModel<'_> {
    fn gradient_norm(&self) -> f64 {
        self.sigma
            .iter()
            .zip(self.b)
            .map(|(s, b)| (s * b) * (s * b))
            .sum::<f64>()
            .sqrt()
    }

    fn step_norm(&mut self, lambda: f64) -> Option<(f64, f64)> {
        let floor = self.rank_floor();
        let full_rank = self.sigma.iter().all(|&s| s > floor);
        let (mut norm2, mut dnorm2) = (0.0, 0.0);
        for (&s, &b) in self.sigma.iter().zip(self.b) {
            if lambda > 0.0 || s > floor {
                let den = s * s + lambda;
                let c = s * b / den;
                norm2 += c * c;
                dnorm2 -= 2.0 * c * c / den;
            }
        }
        let norm = norm2.sqrt();
        let derivative = if norm > 0.0 && (lambda > 0.0 || full_rank) {
            dnorm2 / (2.0 * norm)
        } else {
            0.0
        };
        Some((norm, derivative))
    }

    fn step(&mut self, lambda: f64, z: &mut [f64]) {
        let floor = self.rank_floor();
        z.fill(0.0);
        for i in 0..self.sigma.len() {
            let c = self.coefficient(i, lambda, floor);
            for (j, z) in z.iter_mut().enumerate() {
                *z -= self.v[(j, i)] * c;
            }
        }
    }

    fn predicted(&self, z: &[f64]) -> (f64, f64) {
        // With c = −Vᵀz: −gᵀz = Σ σ_i b_i c_i and ‖A z‖² = Σ σ_i² c_i².
        let (mut linear, mut quadratic) = (0.0, 0.0);
        for (i, (&s, &b)) in self.sigma.iter().zip(self.b).enumerate() {
            let c: f64 = -z
                .iter()
                .enumerate()
                .map(|(j, z)| self.v[(j, i)] * z)
                .sum::<f64>();
            linear += s * b * c;
            quadratic += (s * c) * (s * c);
        }
        (linear - 0.5 * quadratic, linear)
    }

    fn gauss_newton_reduction(&mut self) -> Option<f64> {
        let floor = self.rank_floor();
        Some(
            0.5 * self
                .sigma
                .iter()
                .zip(self.b)
                .filter(|&(&s, _)| s > floor)
                .map(|(_, b)| b * b)
                .sum::<f64>(),
        )
    }
}

/// The damped system from the normal matrix `H = AᵀA` and `g = Aᵀ r`, each damped matrix
/// `H + λ I = L Lᵀ` factored by Cholesky (Golub & Van Loan, *Matrix Computations*, 4th ed.,
/// Alg. 4.2.2) in O(n³/6), against the SVD's O(n³)·(a large constant) once per Jacobian.
///
/// Valid where `A` is well conditioned: forming `AᵀA` squares the condition number, so the
/// step keeps about `16 − 2 log₁₀ κ(A)` digits (8 at κ = 1e4), which is ample for the step of
/// an iteration whose fixed point (`Aᵀ r = 0`) does not depend on it. When a Cholesky pivot of
/// `H` itself falls below `16 n ε max H_jj` (κ(A) ≳ 1e7, or rank deficient), the λ = 0 step is
/// taken with a damping of 1e3 times that floor instead: the minimum-norm step, as the SVD's.
#[derive(Debug, Clone)]
pub struct NormalModel {
    n: usize,
    /// `H = AᵀA`, n × n column-major (both triangles).
    h: Vec<f64>,
    /// `g = Aᵀ r`.
    g: Vec<f64>,
    /// The lower Cholesky factor of `H + λ I` for `factored = Some(λ)`, column-major.
    l: Vec<f64>,
    factored: Option<f64>,
    /// Whether that factorisation succeeded.
    positive: bool,
    /// `−(H + λI)⁻¹ g` for the factored λ, and scratch.
    z: Vec<f64>,
    work: Vec<f64>,
    /// The λ = 0 quantities `(‖z‖, d‖z‖/dλ, ½ gᵀH⁻¹g)` once computed for this `H` (`Some(None)`:
    /// `H` is singular), so the λ search and the cost test do not refactor `H` at λ = 0.
    gauss_newton: Option<Option<(f64, f64, f64)>>,
    /// One row's non-zero entries `(column, value)`.
    nonzero: Vec<(usize, f64)>,
}

impl NormalModel {
    /// Buffers for n unknowns.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            h: vec![0.0; n * n],
            g: vec![0.0; n],
            l: vec![0.0; n * n],
            factored: None,
            positive: false,
            z: vec![0.0; n],
            work: vec![0.0; n],
            gauss_newton: None,
            nonzero: Vec::with_capacity(n),
        }
    }

    /// Forms `H = AᵀA` and `g = Aᵀ r` for the scaled (weighted) Jacobian `a` (m × n) and the
    /// (weighted) residuals `r` (length m), row by row over each row's non-zero entries (a
    /// bundle adjustment's row touches one target and one pose: 9 of n).
    pub fn load(&mut self, a: faer::MatRef<'_, f64>, r: &[f64]) {
        let n = self.n;
        self.h.fill(0.0);
        self.g.fill(0.0);
        for (i, &ri) in r.iter().enumerate().take(a.nrows()) {
            self.nonzero.clear();
            self.nonzero
                .extend((0..n).map(|j| (j, a[(i, j)])).filter(|&(_, v)| v != 0.0));
            for (p, &(j, aj)) in self.nonzero.iter().enumerate() {
                self.g[j] += aj * ri;
                for &(k, ak) in &self.nonzero[p..] {
                    self.h[j * n + k] += aj * ak;
                }
            }
        }
        // The lower triangle (column j, row k ≥ j at j·n + k) was accumulated; mirror it.
        for j in 0..n {
            for k in j + 1..n {
                self.h[k * n + j] = self.h[j * n + k];
            }
        }
        self.factored = None;
        self.gauss_newton = None;
    }

    /// Factors `H + λ I` (once per λ) and solves for `z(λ)`; false if not positive definite to
    /// working precision.
    fn factor(&mut self, lambda: f64) -> bool {
        if self.factored == Some(lambda) {
            return self.positive;
        }
        let n = self.n;
        let max_diagonal = (0..n).map(|j| self.h[j * n + j]).fold(0.0, f64::max) + lambda;
        let floor = 16.0 * n as f64 * f64::EPSILON * max_diagonal;
        self.factored = Some(lambda);
        self.positive = false;
        for j in 0..n {
            let mut d = self.h[j * n + j] + lambda;
            for k in 0..j {
                d -= self.l[k * n + j] * self.l[k * n + j];
            }
            // (Also refuses a NaN pivot.)
            if d.partial_cmp(&floor) != Some(std::cmp::Ordering::Greater) {
                return false;
            }
            let d = d.sqrt();
            self.l[j * n + j] = d;
            for i in j + 1..n {
                let mut s = self.h[j * n + i];
                for k in 0..j {
                    s -= self.l[k * n + i] * self.l[k * n + j];
                }
                self.l[j * n + i] = s / d;
            }
        }
        self.positive = true;
        // z = −L⁻ᵀ L⁻¹ g.
        self.z.copy_from_slice(&self.g);
        self.forward(true);
        self.backward();
        self.z.iter_mut().for_each(|z| *z = -*z);
        true
    }

    /// `z ← L⁻¹ z` (into `work` instead when `in_place` is false, reading `z`).
    fn forward(&mut self, in_place: bool) {
        let n = self.n;
        let (source, target) = if in_place {
            (None, &mut self.z)
        } else {
            (Some(&self.z), &mut self.work)
        };
        for i in 0..n {
            let s = source.map_or(target[i], |z| z[i])
                - (0..i).map(|k| self.l[k * n + i] * target[k]).sum::<f64>();
            target[i] = s / self.l[i * n + i];
        }
    }

    /// `z ← L⁻ᵀ z`.
    fn backward(&mut self) {
        let n = self.n;
        for i in (0..n).rev() {
            let mut s = self.z[i];
            for k in i + 1..n {
                s -= self.l[i * n + k] * self.z[k];
            }
            self.z[i] = s / self.l[i * n + i];
        }
    }
}

impl NormalModel {
    /// `(‖z(λ)‖, d‖z‖/dλ)` at the factored λ (after a successful [`NormalModel::factor`]).
    fn factored_norm(&mut self) -> (f64, f64) {
        let norm = self.z.iter().map(|z| z * z).sum::<f64>().sqrt();
        if norm <= 0.0 {
            return (0.0, 0.0);
        }
        // dz/dλ = −(H + λI)⁻¹ z, so d‖z‖/dλ = −‖L⁻¹ z‖² / ‖z‖.
        self.forward(false);
        let q2: f64 = self.work.iter().map(|q| q * q).sum();
        (norm, -q2 / norm)
    }

    /// The damping used in place of λ = 0 when `H` is singular to working precision: `g = Aᵀr`
    /// has no component in `H`'s null space, so `−(H + μ I)⁻¹ g` is then the minimum-norm
    /// Gauss–Newton step (the SVD's) to working precision.
    fn singular_shift(&self) -> f64 {
        let n = self.n;
        let max_diagonal = (0..n).map(|j| self.h[j * n + j]).fold(0.0, f64::max);
        1e3 * 16.0 * n as f64 * f64::EPSILON * max_diagonal
    }

    /// Factors for the requested λ, at λ = 0 falling back to [`NormalModel::singular_shift`];
    /// whether the factorisation used is the full-rank one at λ.
    fn factor_or_shift(&mut self, lambda: f64) -> Option<bool> {
        if self.factor(lambda) {
            Some(true)
        } else if lambda == 0.0 && self.factor(self.singular_shift()) {
            Some(false)
        } else {
            None
        }
    }

    /// The λ = 0 quantities, computed once per `H`.
    fn gauss_newton(&mut self) -> Option<(f64, f64, f64)> {
        if let Some(cached) = self.gauss_newton {
            return cached;
        }
        let result = self.factor_or_shift(0.0).map(|full_rank| {
            let (norm, derivative) = self.factored_norm();
            let reduction = -0.5 * self.g.iter().zip(&self.z).map(|(g, z)| g * z).sum::<f64>();
            // The right derivative at 0⁺ is that of the full-rank step only.
            (norm, if full_rank { derivative } else { 0.0 }, reduction)
        });
        self.gauss_newton = Some(result);
        result
    }
}

impl DampedSystem for NormalModel {
    fn gradient_norm(&self) -> f64 {
        self.g.iter().map(|g| g * g).sum::<f64>().sqrt()
    }

    fn step_norm(&mut self, lambda: f64) -> Option<(f64, f64)> {
        if lambda == 0.0 {
            return self
                .gauss_newton()
                .map(|(norm, derivative, _)| (norm, derivative));
        }
        self.factor(lambda).then(|| self.factored_norm())
    }

    fn step(&mut self, lambda: f64, z: &mut [f64]) {
        if self.factor_or_shift(lambda).is_some() {
            z.copy_from_slice(&self.z);
        } else {
            z.fill(0.0);
        }
    }

    fn predicted(&self, z: &[f64]) -> (f64, f64) {
        let n = self.n;
        let linear = -self.g.iter().zip(z).map(|(g, z)| g * z).sum::<f64>();
        let quadratic: f64 = (0..n)
            .map(|j| z[j] * (0..n).map(|k| self.h[k * n + j] * z[k]).sum::<f64>())
            .sum();
        (linear - 0.5 * quadratic, linear)
    }

    fn gauss_newton_reduction(&mut self) -> Option<f64> {
        self.gauss_newton().map(|(_, _, reduction)| reduction)
    }
}

/// Moré's Levenberg parameter (1978 §5, MINPACK `lmpar`): the λ ≥ 0 for which the scaled step
/// satisfies `|‖z(λ)‖ − Δ| ≤ 0.1 Δ`, or λ = 0 when the Gauss–Newton step already lies within
/// `1.1 Δ`. A safeguarded Newton iteration on `1/‖z(λ)‖ − 1/Δ` (nearly linear in λ) inside a
/// shrinking bracket `[lo, hi]`; `previous` (the last λ) is the starting guess. Valid for any
/// `Δ > 0`; returns 0 when the gradient is zero.
pub fn levenberg_parameter(system: &mut dyn DampedSystem, delta: f64, previous: f64) -> f64 {
    const MAX_ITERATIONS: usize = 30;
    let gradient_norm = system.gradient_norm();
    if gradient_norm <= 0.0 {
        return 0.0;
    }
    // Without a Gauss–Newton step (normal matrix singular), only damped steps: lo = 0.
    let (gauss_newton_norm, d0) = system.step_norm(0.0).unwrap_or((f64::INFINITY, 0.0));
    let excess = gauss_newton_norm - delta;
    if excess <= 0.1 * delta {
        return 0.0;
    }
    // Lower bound: the Newton step from λ = 0 of the convex decreasing ‖z(λ)‖ − Δ, available
    // when the Gauss–Newton step is the full-rank one (otherwise ‖z(0⁺)‖ ≠ ‖z(0)‖).
    let mut lo = if d0 < 0.0 && excess.is_finite() {
        (excess / -d0).max(0.0)
    } else {
        0.0
    };
    // Upper bound: ‖z(λ)‖ ≤ ‖g‖ / λ.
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
        // λ > 0: both systems give the damped step.
        let (norm, derivative) = system.step_norm(lambda).unwrap_or((0.0, 0.0));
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

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    fn step_length(model: &mut dyn DampedSystem, lambda: f64) -> f64 {
        let mut z = vec![0.0; 3];
        model.step(lambda, &mut z);
        z.iter().map(|z| z * z).sum::<f64>().sqrt()
    }

    /// The SVD model of `A = diag(σ)` (V = I, U = I, so b = r) and the normal model of the same.
    fn both(sigma: &[f64], b: &[f64]) -> (Mat<f64>, NormalModel) {
        let n = sigma.len();
        let a = Mat::from_fn(n, n, |i, j| if i == j { sigma[i] } else { 0.0 });
        let mut normal = NormalModel::new(n);
        normal.load(a.as_ref(), b);
        (Mat::identity(n, n), normal)
    }

    #[test]
    fn lambda_puts_the_step_on_the_trust_region_boundary() {
        // κ = 1e7 for the SVD; the normal equations take their Gauss–Newton step regularised
        // beyond κ ≈ 1e7 (a pivot below 16 n ε max H_jj), so they get κ = 1e5.
        let b = [2.0, -1.0, 0.5];
        let (sigma_svd, sigma_normal) = ([1e4, 3.0, 1e-3], [1e2, 3.0, 1e-3]);
        let (v, _) = both(&sigma_svd, &b);
        let (_, mut normal) = both(&sigma_normal, &b);
        let mut svd = ScaledModel {
            sigma: &sigma_svd,
            b: &b,
            v: v.as_ref(),
        };
        let systems: [&mut dyn DampedSystem; 2] = [&mut svd, &mut normal];
        for model in systems {
            let gauss_newton = step_length(model, 0.0);
            for delta in [1e-6, 1e-3, 0.1, 1.0, 100.0, 0.5 * gauss_newton] {
                let lambda = levenberg_parameter(model, delta, 0.0);
                assert!(lambda > 0.0);
                let norm = step_length(model, lambda);
                assert!(
                    (norm - delta).abs() <= 0.1 * delta,
                    "Δ = {delta}: ‖z‖ = {norm}"
                );
                // Warm start from a far-off λ reaches the same band.
                let warm = levenberg_parameter(model, delta, 1e9);
                assert!((step_length(model, warm) - delta).abs() <= 0.1 * delta);
            }
            assert!(
                levenberg_parameter(model, 1.1 * gauss_newton, 1.0) <= 0.0,
                "inside the region: λ = 0"
            );
        }
    }

    #[test]
    fn both_systems_give_the_same_step_and_model() {
        // A full 4 × 3 matrix: its SVD by faer, against the normal equations.
        let a = Mat::from_fn(4, 3, |i, j| {
            ((i * 3 + j) as f64 * 0.7).sin() + (i == j) as u8 as f64
        });
        let r = [0.3, -1.2, 0.8, 2.0];
        let svd = a.thin_svd().unwrap();
        let sigma: Vec<f64> = (0..3).map(|i| svd.S()[i]).collect();
        let b: Vec<f64> = (0..3)
            .map(|i| (0..4).map(|k| svd.U()[(k, i)] * r[k]).sum())
            .collect();
        let mut exact = ScaledModel {
            sigma: &sigma,
            b: &b,
            v: svd.V(),
        };
        let mut normal = NormalModel::new(3);
        normal.load(a.as_ref(), &r);
        for lambda in [0.0, 1e-3, 0.5, 20.0] {
            let (mut z1, mut z2) = ([0.0; 3], [0.0; 3]);
            exact.step(lambda, &mut z1);
            normal.step(lambda, &mut z2);
            for (x, y) in z1.iter().zip(&z2) {
                assert!((x - y).abs() < 1e-12, "λ = {lambda}: {z1:?} vs {z2:?}");
            }
            let (n1, d1) = exact.step_norm(lambda).unwrap();
            let (n2, d2) = normal.step_norm(lambda).unwrap();
            assert!((n1 - n2).abs() < 1e-12 && (d1 - d2).abs() < 1e-10 * d1.abs());
            let (p1, l1) = exact.predicted(&z1);
            let (p2, l2) = normal.predicted(&z1);
            assert!((p1 - p2).abs() < 1e-12 && (l1 - l2).abs() < 1e-12);
            // The derivative against a central difference.
            if lambda > 0.0 {
                let h = 1e-6 * lambda;
                let plus = normal.step_norm(lambda + h).unwrap().0;
                let minus = normal.step_norm(lambda - h).unwrap().0;
                assert!(((plus - minus) / (2.0 * h) - d2).abs() < 1e-6 * d2.abs());
            }
        }
        let g1 = exact.gauss_newton_reduction().unwrap();
        let g2 = normal.gauss_newton_reduction().unwrap();
        assert!(
            (g1 - g2).abs() < 1e-12
                && (exact.gradient_norm() - normal.gradient_norm()).abs() < 1e-12
        );
    }

    #[test]
    fn rank_deficient_gauss_newton_step_is_the_minimum_norm_one() {
        let sigma = [2.0, 0.0];
        let b = [4.0, 3.0];
        let v = Mat::identity(2, 2);
        let mut model = ScaledModel {
            sigma: &sigma,
            b: &b,
            v: v.as_ref(),
        };
        let mut z = [0.0; 2];
        model.step(0.0, &mut z);
        assert!(
            (z[0] + 2.0).abs() < 1e-15 && z[1].abs() < f64::MIN_POSITIVE,
            "{z:?}"
        );
        let lambda = levenberg_parameter(&mut model, 1.0, 0.0);
        model.step(lambda, &mut z);
        assert!((z.iter().map(|z| z * z).sum::<f64>().sqrt() - 1.0).abs() <= 0.1);
        // The normal equations give the same minimum-norm step through the singular shift.
        let (_, mut normal) = both(&sigma, &b);
        normal.step(0.0, &mut z);
        assert!((z[0] + 2.0).abs() < 1e-9 && z[1].abs() < 1e-9, "{z:?}");
        assert!((normal.gauss_newton_reduction().unwrap() - 8.0).abs() < 1e-9);
        let lambda = levenberg_parameter(&mut normal, 1.0, 0.0);
        normal.step(lambda, &mut z);
        assert!((z.iter().map(|z| z * z).sum::<f64>().sqrt() - 1.0).abs() <= 0.1);
    }

    #[test]
    fn predicted_reduction_matches_the_quadratic_model() {
        // Diagonal A = diag(σ), r = b: ½‖r‖² − ½‖A z + b‖².
        let sigma = [3.0, 0.5];
        let b = [1.0, -2.0];
        let (v, mut normal) = both(&sigma, &b);
        let mut svd = ScaledModel {
            sigma: &sigma,
            b: &b,
            v: v.as_ref(),
        };
        let systems: [&mut dyn DampedSystem; 2] = [&mut svd, &mut normal];
        for model in systems {
            let mut z = [0.0; 2];
            model.step(0.7, &mut z);
            let after: f64 = (0..2).map(|i| (b[i] + sigma[i] * z[i]).powi(2)).sum();
            let before: f64 = b.iter().map(|b| b * b).sum();
            let (reduction, _) = model.predicted(&z);
            assert!((reduction - 0.5 * (before - after)).abs() < 1e-14);
        }
    }
}
