//! What a least-squares problem tells the solver: residuals, Jacobian, tangent-space retraction.

/// A nonlinear least-squares problem `min ½ Σ_b ρ(‖r_b(x)‖²)` over a parameter state that may
/// live on a manifold (rotations): the solver steps in the tangent space and maps back with
/// [`Problem::retract`].
pub trait Problem {
    /// The parameter state (may hold rotations: updates are geodesic, see [`Problem::retract`]).
    type Params: Clone;

    /// Number of residuals `m` (rows of the Jacobian). Must not be smaller than
    /// [`Problem::tangent_dim`].
    fn residual_count(&self) -> usize;

    /// Tangent-space dimension `n` (number of Jacobian columns).
    fn tangent_dim(&self) -> usize;

    /// Names of the tangent coordinates, for reports ("phi", "c_from_r.wx", "ax", ...);
    /// exactly [`Problem::tangent_dim`] of them.
    fn param_names(&self) -> Vec<String>;

    /// Residuals at `p` into `residuals` (length [`Problem::residual_count`]). If `jacobian` is
    /// `Some`, fill it (residual_count × tangent_dim, arriving zeroed so only non-zero entries
    /// need writing) with the derivative of the residuals w.r.t. the tangent step at `p`, i.e.
    /// `∂ r(retract(p, δ)) / ∂ δ` at `δ = 0`.
    ///
    /// Return an error when `p` is outside the model's domain (a point behind the camera, a
    /// distortion that no longer inverts); the solver then treats the trial step as failed and
    /// shrinks its trust region. Non-finite residuals or Jacobian entries are treated the same.
    fn evaluate(
        &self,
        p: &Self::Params,
        residuals: &mut [f64],
        jacobian: Option<faer::MatMut<'_, f64>>,
    ) -> Result<(), EvalError>;

    /// `x ⊞ δ`: apply a tangent step (a rotation vector applied on the left or right of a
    /// rotation, additive for scalars). `delta` has length [`Problem::tangent_dim`].
    fn retract(&self, p: &Self::Params, delta: &[f64]) -> Self::Params;

    /// How the residuals group into blocks for the robust loss (a spot = 2 residuals, an
    /// inclinometer reading = 3, ...). Default: every residual is its own block.
    fn blocks(&self) -> BlockLayout {
        BlockLayout::Uniform(1)
    }

    /// Typical magnitude of each tangent coordinate at `p`, for the relative step test
    /// (`xtol`: MINPACK's `Δ ≤ xtol·‖D x‖` with `x` replaced by these magnitudes, since a
    /// manifold state has no coordinate vector). Return `|x_j|` for an additive scalar and 1
    /// (radian) for a rotation-vector coordinate. Default: all 1, which makes `xtol` an absolute
    /// tolerance in the tangent coordinates' units (weighted by the column scaling).
    fn tangent_magnitudes(&self, p: &Self::Params, magnitudes: &mut [f64]) {
        let _ = p;
        magnitudes.fill(1.0);
    }
}

/// How consecutive residuals group into blocks, each robustified as one (by the block's squared
/// norm) and reported as one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BlockLayout {
    /// Blocks of this many residuals each; the residual count must be a multiple of it.
    Uniform(usize),
    /// Block `k` holds residuals `ends[k-1]..ends[k]` (with `ends[-1] = 0`); strictly increasing,
    /// the last equal to the residual count.
    Ends(Vec<usize>),
}

impl BlockLayout {
    /// The blocks' end indices for `residual_count` residuals, or `None` if the layout does not
    /// tile `0..residual_count` exactly with non-empty blocks.
    pub fn ends(&self, residual_count: usize) -> Option<Vec<usize>> {
        match self {
            BlockLayout::Uniform(size) => {
                if *size == 0 || !residual_count.is_multiple_of(*size) {
                    return None;
                }
                Some((1..=residual_count / size).map(|k| k * size).collect())
            }
            BlockLayout::Ends(ends) => {
                let increasing = ends.windows(2).all(|w| w[0] < w[1]);
                let tiles =
                    ends.first().is_some_and(|&e| e > 0) && ends.last() == Some(&residual_count);
                (increasing && tiles).then(|| ends.clone())
            }
        }
    }
}

/// A residual evaluation failed: the parameters are outside the model's domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{cause}", block.map(|b| format!("residual block {b}: ")).unwrap_or_default())]
pub struct EvalError {
    /// The residual block (observation) where the model broke down, if known.
    pub block: Option<usize>,
    /// What went wrong, physically ("spot model point behind the camera", ...).
    pub cause: String,
}

impl EvalError {
    /// An evaluation error not tied to one block.
    pub fn new(cause: impl Into<String>) -> Self {
        Self {
            block: None,
            cause: cause.into(),
        }
    }

    /// An evaluation error at residual block `block`.
    pub fn at_block(block: usize, cause: impl Into<String>) -> Self {
        Self {
            block: Some(block),
            cause: cause.into(),
        }
    }
}
