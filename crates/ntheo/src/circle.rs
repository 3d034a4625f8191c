//! The 3-D circle fit of a bead trace ([W] §III A): the closed form of [`super::fit`] refined by
//! the shared Levenberg–Marquardt solver over the centre, the normal (on the unit sphere) and the
//! radius jointly, minimising the points' geometric distances to the circle; or, as an option,
//! the minimum-zone fit [W] uses (the smallest maximum distance).

use faer::MatMut;
use nalgebra::{Matrix3, Unit, Vector3};

use super::fit::{
    Circle, FitError, fit_circle_closed_form, orient_by_rotation_sense, tangent_basis,
};
use tscal_lm::{self as lm, EvalError, Options, Problem};

/// Which criterion the circle fit minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum CircleCriterion {
    /// Least squares of the geometric distances (the default; gives a covariance).
    #[default]
    LeastSquares,
    /// Minimum zone: the smallest maximum geometric distance (Chebyshev), [W]'s choice; reached
    /// by minimising ‖d‖_p for p = 4 … 256 in turn (Lawson's continuation), each from the last.
    /// It reports no σ ([`CircleFit::covariance`] is `None`): the least-squares σ understate its
    /// scatter by 1.3–2 times.
    MinimumZone,
}

/// A refined circle with its residuals and uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct CircleFit {
    /// The circle; its normal is oriented by the table's rotation sense.
    pub circle: Circle,
    /// Each point's geometric distance from the circle, mm.
    pub distances_mm: Vec<f64>,
    /// RMS of `distances_mm`, mm.
    pub rms_mm: f64,
    /// Largest of `distances_mm` (half the zone width), mm.
    pub max_mm: f64,
    /// The fit's uncertainty: the least-squares covariance; `None` for the minimum-zone fit,
    /// whose estimates scatter 1.3–2 times more than the least-squares σ say (χ²/dof 1.9–4.1
    /// against them), so that no σ is reported rather than a wrong one.
    pub covariance: Option<CircleCovariance>,
}

/// The covariance of a least-squares circle fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleCovariance {
    /// Covariance of the centre, mm².
    pub centre_mm2: Matrix3<f64>,
    /// Covariance of the unit normal (rank 2: nothing along the normal itself).
    pub normal: Matrix3<f64>,
    /// 1σ of the radius, mm.
    pub radius_sigma_mm: f64,
}

/// The circle fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CircleError {
    /// The closed-form start failed (too few or degenerate points).
    #[error(transparent)]
    Fit(#[from] FitError),
    /// The solver could not start or its covariance is unavailable (too few points for six
    /// parameters, or they do not determine the circle).
    #[error("circle refinement: {0}")]
    Solver(String),
    /// The angle list does not match the points.
    #[error("{points} points but {angles} table angles")]
    AngleCount {
        /// Points of the bead trace.
        points: usize,
        /// Table angle readings given with them (one per point is needed).
        angles: usize,
    },
}

/// The circle problem: residuals per point, weighted for the p-norm continuation.
#[derive(Debug)]
struct CircleProblem<'a> {
    points: &'a [Vector3<f64>],
    /// p of the p-norm (2 = least squares).
    power: f64,
    /// Distance scale of the p-norm weights (keeps `(d/scale)^(p−2)` representable), mm.
    scale_mm: f64,
}

impl Problem for CircleProblem<'_> {
    type Params = Circle;

    fn residual_count(&self) -> usize {
        2 * self.points.len()
    }

    fn tangent_dim(&self) -> usize {
        6
    }

    fn param_names(&self) -> Vec<String> {
        [
            "centre.x_mm",
            "centre.y_mm",
            "centre.z_mm",
            "normal.a",
            "normal.b",
            "radius_mm",
        ]
        .map(String::from)
        .to_vec()
    }

    fn evaluate(
        &self,
        c: &Circle,
        residuals: &mut [f64],
        mut jacobian: Option<MatMut<'_, f64>>,
    ) -> Result<(), EvalError> {
        let n = c.normal.into_inner();
        let (a, b) = tangent_basis(&n);
        for (k, x) in self.points.iter().enumerate() {
            let rel = x - c.centre_mm;
            let height = n.dot(&rel);
            let across = rel - n * height;
            let rho = across.norm();
            if rho < 1e-12 {
                return Err(EvalError::at_block(2 * k, "point on the circle's axis"));
            }
            let e = across / rho;
            let u = [height, rho - c.radius_mm];
            // ∂u/∂(centre, normal a, normal b, radius), 2 × 6.
            let du = [
                [-n.x, -n.y, -n.z, rel.dot(&a), rel.dot(&b), 0.0],
                [
                    -e.x,
                    -e.y,
                    -e.z,
                    -height * e.dot(&a),
                    -height * e.dot(&b),
                    -1.0,
                ],
            ];
            // Residual w·u with w = (d/s)^((p−2)/2): Σ‖w u‖² = Σ d^p / s^(p−2).
            let d2 = u[0] * u[0] + u[1] * u[1];
            let half = 0.5 * (self.power - 2.0);
            let w = if half == 0.0 {
                1.0
            } else {
                (d2.sqrt() / self.scale_mm).powf(half)
            };
            residuals[2 * k] = w * u[0];
            residuals[2 * k + 1] = w * u[1];
            if let Some(jac) = jacobian.as_mut() {
                // ∂(w u) = w (I + (p−2)/2 · u uᵀ/d²) ∂u.
                let g = if d2 > 0.0 { half / d2 } else { 0.0 };
                for i in 0..2 {
                    for j in 0..6 {
                        let mixed = u[i] * (u[0] * du[0][j] + u[1] * du[1][j]) * g;
                        jac[(2 * k + i, j)] = w * (du[i][j] + mixed);
                    }
                }
            }
        }
        Ok(())
    }

    fn retract(&self, c: &Circle, delta: &[f64]) -> Circle {
        let n = c.normal.into_inner();
        let (a, b) = tangent_basis(&n);
        Circle {
            centre_mm: c.centre_mm + Vector3::new(delta[0], delta[1], delta[2]),
            normal: Unit::new_normalize(n + a * delta[3] + b * delta[4]),
            radius_mm: c.radius_mm + delta[5],
        }
    }

    fn tangent_magnitudes(&self, c: &Circle, magnitudes: &mut [f64]) {
        for (m, x) in magnitudes.iter_mut().zip(c.centre_mm.iter()) {
            *m = x.abs().max(1.0);
        }
        magnitudes[3] = 1.0;
        magnitudes[4] = 1.0;
        magnitudes[5] = c.radius_mm.max(1.0);
    }
}

fn run(
    problem: &CircleProblem<'_>,
    start: Circle,
    covariance: bool,
) -> Result<lm::Solution<Circle>, CircleError> {
    let options = Options::default().with_covariance(covariance);
    let solution =
        lm::solve(problem, start, &options).map_err(|e| CircleError::Solver(e.to_string()))?;
    if let lm::Termination::EvaluationFailed(e) = &solution.termination {
        return Err(CircleError::Solver(e.to_string()));
    }
    Ok(solution)
}

/// Fits a 3-D circle to a bead trace, `angles_rad` being the table's readings at the points (for
/// the normal's sign). Needs ≥ 4 points (7 for a covariance with redundancy).
pub fn fit_circle(
    points: &[Vector3<f64>],
    angles_rad: &[f64],
    criterion: CircleCriterion,
) -> Result<CircleFit, CircleError> {
    if points.len() != angles_rad.len() {
        return Err(CircleError::AngleCount {
            points: points.len(),
            angles: angles_rad.len(),
        });
    }
    let start = fit_circle_closed_form(points)?;
    let least_squares = CircleProblem {
        points,
        power: 2.0,
        scale_mm: 1.0,
    };
    let ls = run(&least_squares, start, true)?;
    let cov = ls
        .covariance
        .map_err(|e| CircleError::Solver(e.to_string()))?;
    let mut circle = ls.params;
    if criterion == CircleCriterion::MinimumZone {
        for power in [4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0] {
            let scale_mm = points
                .iter()
                .map(|x| distance(&circle, x))
                .fold(0.0, f64::max)
                .max(1e-12);
            let problem = CircleProblem {
                points,
                power,
                scale_mm,
            };
            circle = run(&problem, circle, false)?.params;
        }
    }
    let circle = orient_by_rotation_sense(circle, points, angles_rad)?;
    let distances_mm: Vec<f64> = points.iter().map(|x| distance(&circle, x)).collect();
    let n = distances_mm.len() as f64;
    let m = &cov.matrix;
    let (a, b) = tangent_basis(&ls.params.normal);
    let basis = nalgebra::Matrix3x2::from_columns(&[a, b]);
    let tangent = nalgebra::Matrix2::new(m[(3, 3)], m[(3, 4)], m[(4, 3)], m[(4, 4)]);
    let covariance = (criterion == CircleCriterion::LeastSquares).then(|| CircleCovariance {
        centre_mm2: Matrix3::from_fn(|i, j| m[(i, j)]),
        normal: basis * tangent * basis.transpose(),
        radius_sigma_mm: m[(5, 5)].max(0.0).sqrt(),
    });
    Ok(CircleFit {
        rms_mm: (distances_mm.iter().map(|d| d * d).sum::<f64>() / n).sqrt(),
        max_mm: distances_mm.iter().copied().fold(0.0, f64::max),
        distances_mm,
        covariance,
        circle,
    })
}

fn distance(circle: &Circle, x: &Vector3<f64>) -> f64 {
    let [h, r] = circle.deviation_mm(x);
    h.hypot(r)
}

#[cfg(test)]
mod tests {
    use super::super::fit::tests::{circle_strategy, trace};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn least_squares_recovers_a_noise_free_circle((truth, angles) in circle_strategy()) {
            let points = trace(&truth, &angles);
            let fit = fit_circle(&points, &angles, CircleCriterion::LeastSquares).unwrap();
            prop_assert!((fit.circle.centre_mm - truth.centre_mm).norm() < 1e-9);
            prop_assert!((fit.circle.normal.into_inner() - truth.normal.into_inner()).norm() < 1e-11);
            prop_assert!((fit.circle.radius_mm - truth.radius_mm).abs() < 1e-9);
            prop_assert!(fit.max_mm < 1e-9);
        }
    }

    /// A trace with deterministic ±1 µm zig-zag radial errors: the minimum-zone circle's largest
    /// distance must not exceed the least-squares one, and both stay near the truth.
    #[test]
    fn the_minimum_zone_fit_narrows_the_zone() {
        let truth = Circle {
            centre_mm: Vector3::new(300.0, 290.0, -535.0),
            normal: Unit::new_normalize(Vector3::new(0.0003, -0.0005, 1.0)),
            radius_mm: 80.0,
        };
        let angles: Vec<f64> = (0..36).map(|k| f64::from(k) * 10f64.to_radians()).collect();
        let mut points = trace(&truth, &angles);
        for (k, p) in points.iter_mut().enumerate() {
            let out = (*p - truth.centre_mm).normalize();
            let bump = if k % 5 == 0 {
                3e-3
            } else {
                1e-3 * (k as f64 * 1.7).sin()
            };
            *p += out * bump;
        }
        let ls = fit_circle(&points, &angles, CircleCriterion::LeastSquares).unwrap();
        let mz = fit_circle(&points, &angles, CircleCriterion::MinimumZone).unwrap();
        assert!(mz.max_mm < ls.max_mm, "zone {} vs {}", mz.max_mm, ls.max_mm);
        assert!((mz.circle.centre_mm - truth.centre_mm).norm() < 5e-3);
        assert!(ls.rms_mm < mz.rms_mm + 1e-12);
    }

    #[test]
    fn the_normal_follows_the_rotation_sense() {
        let truth = Circle {
            centre_mm: Vector3::zeros(),
            normal: Vector3::z_axis(),
            radius_mm: 50.0,
        };
        let angles: Vec<f64> = (0..10).map(|k| f64::from(k) * 0.3).collect();
        let points = trace(&truth, &angles);
        let reversed: Vec<f64> = angles.iter().map(|a| -a).collect();
        let fwd = fit_circle(&points, &angles, CircleCriterion::LeastSquares).unwrap();
        let back = fit_circle(&points, &reversed, CircleCriterion::LeastSquares).unwrap();
        assert!(fwd.circle.normal.z > 0.99 && back.circle.normal.z < -0.99);
    }
}
