//! Robust losses over residual blocks, applied by iteratively reweighted least squares.
//!
//! The cost is `F = ½ Σ_b ρ(s_b)` with `s_b = ‖r_b‖²` the squared norm of block `b`. At each
//! linearisation the block's residuals and Jacobian rows are multiplied by `√ρ'(s_b)`, which makes
//! the Gauss–Newton model's gradient exactly `∇F` and drops the `ρ''` term of its Hessian (Triggs
//! et al. 2000, "Bundle adjustment — a modern synthesis", §4.3, the IRLS form). Steps are still
//! accepted by the actual decrease of `F`, so the trust region logic is unchanged.

/// The shape of the robust loss `ρ(s)` of a block's squared norm `s`, with scale `a`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Loss {
    /// Huber: `ρ(s) = s` for `s ≤ a²`, `2a√s − a²` beyond; weight `ρ' = min(1, a/√s)`.
    /// Convex: keeps a unique minimum; outliers keep a weight falling as `1/‖r‖`.
    Huber,
    /// Cauchy: `ρ(s) = a² ln(1 + s/a²)`; weight `ρ' = 1/(1 + s/a²)`. Not convex: gross outliers
    /// get weights falling as `1/‖r‖²`; start it from a reasonable estimate.
    Cauchy,
}

/// A robust loss applied to every residual block (see [`Problem::blocks`](super::Problem::blocks)).
/// Build it with [`Robust::new`] (and [`Robust::with_reject_norm`] for another rejection
/// threshold); the struct may gain fields.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct Robust {
    /// The loss shape.
    pub loss: Loss,
    /// Scale `a`, in residual units (px for spots): blocks with `‖r_b‖ ≤ a` are (nearly) unweighted.
    /// For residuals with per-axis noise σ, `a ≈ 1.5–2 σ·√(block size)` is usual.
    pub scale: f64,
    /// Blocks whose residual norm at the solution exceeds this (residual units) are reported as
    /// rejected.
    pub reject_norm: f64,
}

impl Robust {
    /// `loss` with scale `a`, rejecting blocks beyond `3a`.
    pub fn new(loss: Loss, scale: f64) -> Self {
        Self {
            loss,
            scale,
            reject_norm: 3.0 * scale,
        }
    }

    /// The same loss, reporting as rejected the blocks whose residual norm at the solution
    /// exceeds `reject_norm` (residual units) instead of `3a`. Only the report changes: the
    /// weights, and so the solution, do not depend on it.
    #[must_use]
    pub fn with_reject_norm(mut self, reject_norm: f64) -> Self {
        self.reject_norm = reject_norm;
        self
    }

    /// `ρ(s)`.
    pub fn rho(&self, s: f64) -> f64 {
        let a2 = self.scale * self.scale;
        match self.loss {
            Loss::Huber if s <= a2 => s,
            Loss::Huber => 2.0 * self.scale * s.sqrt() - a2,
            Loss::Cauchy => a2 * (s / a2).ln_1p(),
        }
    }

    /// The IRLS weight `ρ'(s)` in (0, 1].
    pub fn weight(&self, s: f64) -> f64 {
        let a2 = self.scale * self.scale;
        match self.loss {
            Loss::Huber if s <= a2 => 1.0,
            Loss::Huber => self.scale / s.sqrt(),
            Loss::Cauchy => 1.0 / (1.0 + s / a2),
        }
    }
}

/// One residual block's robust weight at the solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockWeight {
    /// Block index (in [`Problem::blocks`](super::Problem::blocks) order).
    pub block: usize,
    /// The block's residual norm `‖r_b‖` (residual units).
    pub norm: f64,
    /// Its IRLS weight `ρ'(‖r_b‖²)`: 1 for a fully trusted block.
    pub weight: f64,
    /// `norm > reject_norm`: treated as a gross error.
    pub rejected: bool,
}

/// Robust-loss outcome: every block's weight at the solution.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustReport {
    /// The loss used.
    pub robust: Robust,
    /// One entry per block, in block order.
    pub blocks: Vec<BlockWeight>,
}

impl RobustReport {
    /// Blocks with weight below 1.
    pub fn down_weighted(&self) -> impl Iterator<Item = &BlockWeight> {
        self.blocks.iter().filter(|b| b.weight < 1.0)
    }

    /// Blocks flagged as gross errors.
    pub fn rejected(&self) -> impl Iterator<Item = &BlockWeight> {
        self.blocks.iter().filter(|b| b.rejected)
    }
}

/// Block weights and the robust cost `½ Σ ρ(s_b)` (or `½‖r‖²` without a loss) of `residuals`.
/// `weights` has one entry per block (`ends`), filled with `ρ'(s_b)` (1 without a loss).
pub(crate) fn weigh(
    robust: Option<&Robust>,
    ends: &[usize],
    residuals: &[f64],
    weights: &mut [f64],
) -> f64 {
    let mut start = 0;
    let mut cost = 0.0;
    for (&end, weight) in ends.iter().zip(weights.iter_mut()) {
        let s: f64 = residuals[start..end].iter().map(|r| r * r).sum();
        match robust {
            Some(robust) => {
                cost += 0.5 * robust.rho(s);
                *weight = robust.weight(s);
            }
            None => {
                cost += 0.5 * s;
                *weight = 1.0;
            }
        }
        start = end;
    }
    cost
}

/// The report of every block's weight for `residuals` at the solution.
pub(crate) fn report(robust: &Robust, ends: &[usize], residuals: &[f64]) -> RobustReport {
    let mut start = 0;
    let blocks = ends
        .iter()
        .enumerate()
        .map(|(block, &end)| {
            let s: f64 = residuals[start..end].iter().map(|r| r * r).sum();
            start = end;
            let norm = s.sqrt();
            BlockWeight {
                block,
                norm,
                weight: robust.weight(s),
                rejected: norm > robust.reject_norm,
            }
        })
        .collect();
    RobustReport {
        robust: *robust,
        blocks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ρ' is the derivative of ρ (central differences), for both losses on both sides of the scale.
    #[test]
    fn weight_is_the_derivative_of_rho() {
        for loss in [Loss::Huber, Loss::Cauchy] {
            let robust = Robust::new(loss, 1.5);
            for s in [0.01, 1.0, 2.0, 2.3, 5.0, 400.0] {
                let h = 1e-6 * s;
                let numeric = (robust.rho(s + h) - robust.rho(s - h)) / (2.0 * h);
                assert!(
                    (numeric - robust.weight(s)).abs() < 1e-6,
                    "{loss:?} at s = {s}"
                );
            }
            assert!((robust.rho(1e-4) - 1e-4).abs() < 1e-8, "ρ(s) ≈ s near 0");
        }
    }
}
