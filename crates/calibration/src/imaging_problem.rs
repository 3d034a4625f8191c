//! The imaging calibration as a least-squares problem for the shared LM ([G] Eq. 14).

use tscal_lm::{BlockLayout, EvalError, Problem};

use super::imaging::{ImagingParams, ImagingPoint, PARAM_NAMES, TANGENT_DIM};

/// `min Σ nₖ |measured − modelled pixel|²` over the positions of the imaging sweep (nₖ the
/// position's sample count); one residual block (u, v) per position.
#[derive(Debug, Clone, Copy)]
pub struct ImagingProblem<'a> {
    /// The positions, in block order.
    pub points: &'a [ImagingPoint],
}

impl Problem for ImagingProblem<'_> {
    type Params = ImagingParams;

    fn residual_count(&self) -> usize {
        2 * self.points.len()
    }

    fn tangent_dim(&self) -> usize {
        TANGENT_DIM
    }

    fn param_names(&self) -> Vec<String> {
        PARAM_NAMES.iter().map(|s| (*s).to_owned()).collect()
    }

    fn evaluate(
        &self,
        p: &ImagingParams,
        residuals: &mut [f64],
        mut jacobian: Option<faer::MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        if !(p.intrinsics.ax > 0.0 && p.intrinsics.ay > 0.0) {
            // A sign change of a scale factor would mirror the image: outside the model.
            return Err(EvalError::new(format!(
                "scale factors must be positive (ax = {}, ay = {})",
                p.intrinsics.ax, p.intrinsics.ay
            )));
        }
        for (k, point) in self.points.iter().enumerate() {
            let (residual, block) = point
                .residual_with_jacobian(p)
                .map_err(|e| EvalError::at_block(k, format!("{}: {e}", point.id)))?;
            // Weighted by √samples: every block then has the per-reading σ.
            let w = point.weight;
            residuals[2 * k] = w * residual[0];
            residuals[2 * k + 1] = w * residual[1];
            if let Some(jacobian) = jacobian.as_mut() {
                for row in 0..2 {
                    for col in 0..TANGENT_DIM {
                        jacobian[(2 * k + row, col)] = w * block[(row, col)];
                    }
                }
            }
        }
        Ok(())
    }

    fn retract(&self, p: &ImagingParams, delta: &[f64]) -> ImagingParams {
        let mut step = [0.0; TANGENT_DIM];
        step.copy_from_slice(&delta[..TANGENT_DIM]);
        p.retract(&step)
    }

    fn blocks(&self) -> BlockLayout {
        BlockLayout::Uniform(2)
    }

    fn tangent_magnitudes(&self, p: &ImagingParams, magnitudes: &mut [f64]) {
        // φ and the rotation vector are angles (1 rad); scale factors and principal point in
        // px by their size; the distortion coefficients are dimensionless, of order 1 at most.
        let i = p.intrinsics;
        let m = [
            1.0,
            1.0,
            1.0,
            1.0,
            i.ax.abs(),
            i.ay.abs(),
            i.u0.abs(),
            i.v0.abs(),
            1.0,
            1.0,
        ];
        magnitudes.copy_from_slice(&m);
    }
}
