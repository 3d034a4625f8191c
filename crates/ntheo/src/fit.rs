//! Geometric fits to CMM points for the intrinsic calibration ([W] §III A): a plane, a 3-D
//! circle (the trace of a bead as a table turns: centre = a point of the axis, normal = its
//! direction) and a 3-D line (the laser spots along the beam). The closed forms here start the
//! least-squares refinement in [`super::circle`].

use nalgebra::{Matrix2, Matrix3, Matrix6, SymmetricEigen, Unit, Vector2, Vector3};

use super::line::Line;

/// A fit cannot be made from the points given.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// Too few points for the shape (a circle needs 4 for redundancy, a line 3).
    #[error("{got} points given; the fit needs at least {needed}")]
    TooFewPoints {
        /// The fewest points the fit takes.
        needed: usize,
        /// Points given.
        got: usize,
    },
    /// A point has a NaN or infinite coordinate.
    #[error("point {index} has a non-finite coordinate")]
    NotFinite {
        /// Index of the point.
        index: usize,
    },
    /// The points do not span the shape: a bead trace that is (nearly) a straight line or a
    /// single point (the table did not turn), or laser spots all at one place.
    #[error("the points are degenerate for this fit ({what})")]
    Degenerate {
        /// Which condition failed, in words (points on a line, all spots at one place, ...).
        what: &'static str,
    },
}

fn check(points: &[Vector3<f64>], needed: usize) -> Result<(), FitError> {
    if points.len() < needed {
        return Err(FitError::TooFewPoints {
            needed,
            got: points.len(),
        });
    }
    match points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        Some(index) => Err(FitError::NotFinite { index }),
        None => Ok(()),
    }
}

/// The centroid and the eigen-decomposition of the scatter matrix of `points`, eigenvalues
/// sorted ascending (the plane normal is the first eigenvector, a line's direction the last).
/// Same as the SVD of the centred points (the eigenvalues are the squared singular values);
/// the fixed-size symmetric eigen-solver is accurate for the ratios CMM data give (1e10).
fn principal_axes(points: &[Vector3<f64>]) -> (Vector3<f64>, [f64; 3], [Vector3<f64>; 3]) {
    let centroid = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p - centroid) * (p - centroid).transpose())
        .sum();
    let eigen = SymmetricEigen::new(scatter);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    (
        centroid,
        order.map(|k| eigen.eigenvalues[k]),
        order.map(|k| eigen.eigenvectors.column(k).into_owned()),
    )
}

/// A 3-D circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, mm.
    pub centre_mm: Vector3<f64>,
    /// Unit normal of its plane.
    pub normal: Unit<Vector3<f64>>,
    /// Radius, mm.
    pub radius_mm: f64,
}

impl Circle {
    /// The (out-of-plane, radial) deviation of `x_mm` from the circle, mm; its norm is the
    /// distance from the point to the nearest point of the circle.
    pub fn deviation_mm(&self, x_mm: &Vector3<f64>) -> [f64; 2] {
        let rel = x_mm - self.centre_mm;
        let height = self.normal.dot(&rel);
        let radial = (rel - self.normal.into_inner() * height).norm();
        [height, radial - self.radius_mm]
    }

    /// This circle as a rotation axis: the centre and the normal.
    pub fn axis(&self) -> Line {
        Line::new(self.centre_mm, self.normal)
    }
}

/// The closed-form circle: the least-squares plane (centroid and smallest principal axis,
/// [W] §III A), then Kåsa's algebraic circle `x² + y² + D x + E y + F = 0` in that plane.
/// Exact on noise-free points; biased by O(σ²/r) on noisy ones, hence only a starting value.
/// The normal's sign is not yet fixed (see [`orient_by_rotation_sense`]).
pub fn fit_circle_closed_form(points: &[Vector3<f64>]) -> Result<Circle, FitError> {
    check(points, 4)?;
    let (centroid, values, axes) = principal_axes(points);
    if values[1] <= 1e-12 * values[2].max(f64::MIN_POSITIVE) {
        return Err(FitError::Degenerate {
            what: "points on a line or at one place, not a circle",
        });
    }
    let [normal, u, w] = axes;
    let mut normal_eq = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    let scale = values[2].sqrt() / (points.len() as f64).sqrt();
    for p in points {
        let rel = (p - centroid) / scale;
        let (x, y) = (u.dot(&rel), w.dot(&rel));
        let row = Vector3::new(x, y, 1.0);
        normal_eq += row * row.transpose();
        rhs -= row * (x * x + y * y);
    }
    let solution = normal_eq.lu().solve(&rhs).ok_or(FitError::Degenerate {
        what: "circle equations singular",
    })?;
    let centre_2d = Vector2::new(-0.5 * solution.x, -0.5 * solution.y);
    let radius_sq = centre_2d.norm_squared() - solution.z;
    if radius_sq.is_nan() || radius_sq <= 0.0 {
        return Err(FitError::Degenerate {
            what: "no real circle through the points",
        });
    }
    Ok(Circle {
        centre_mm: centroid + (u * centre_2d.x + w * centre_2d.y) * scale,
        normal: Unit::new_normalize(normal),
        radius_mm: radius_sq.sqrt() * scale,
    })
}

/// The circle with its normal turned so that the table's positive rotation, the order of
/// increasing `angles_rad` along `points`, is right-handed about it (the convention of
/// [`super::station::Angles`]).
pub fn orient_by_rotation_sense(
    mut circle: Circle,
    points: &[Vector3<f64>],
    angles_rad: &[f64],
) -> Result<Circle, FitError> {
    let sense: f64 = points
        .windows(2)
        .zip(angles_rad.windows(2))
        .map(|(p, a)| {
            let turn = (p[0] - circle.centre_mm).cross(&(p[1] - circle.centre_mm));
            circle.normal.dot(&turn) * (a[1] - a[0]).signum()
        })
        .sum();
    if sense.abs() <= f64::EPSILON * circle.radius_mm.powi(2) {
        return Err(FitError::Degenerate {
            what: "table angles do not change along the trace, so the rotation sense is unknown",
        });
    }
    if sense < 0.0 {
        circle.normal = -circle.normal;
    }
    Ok(circle)
}

/// A fitted 3-D line with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFit {
    /// The line through the centroid of the points, directed from the first point toward the
    /// last (for laser spots: list them from the laser outward, so this is the propagation
    /// direction).
    pub line: Line,
    /// Each point's perpendicular distance from the line, mm.
    pub residuals_mm: Vec<f64>,
    /// RMS of `residuals_mm`, mm.
    pub rms_mm: f64,
    /// Covariance of (point, direction), mm² and unitless², from the residual scatter:
    /// `s²/N` across the line for the centroid, `s²/Σt²` for the direction (t the positions
    /// along the line), uncorrelated at the centroid.
    pub covariance: Matrix6<f64>,
}

/// The orthogonal-distance least-squares line: centroid and largest principal axis ([W] §III A
/// "linear fitting"). Valid for ≥ 3 points that are not all at one place.
pub fn fit_line(points: &[Vector3<f64>]) -> Result<LineFit, FitError> {
    check(points, 3)?;
    let (centroid, values, axes) = principal_axes(points);
    if values[2] <= 0.0 {
        return Err(FitError::Degenerate {
            what: "all laser spots at one place",
        });
    }
    let mut direction = axes[2];
    // points.len() ≥ 3 was checked.
    if direction.dot(&(points[points.len() - 1] - points[0])) < 0.0 {
        direction = -direction;
    }
    let line = Line::new(centroid, Unit::new_normalize(direction));
    let residuals_mm: Vec<f64> = points.iter().map(|p| line.distance_to(p)).collect();
    let sum_sq: f64 = residuals_mm.iter().map(|r| r * r).sum();
    let n = points.len() as f64;
    let rms_mm = (sum_sq / n).sqrt();
    // 2 residual components per point, 4 line parameters.
    let s2 = if points.len() > 2 {
        sum_sq / (2.0 * n - 4.0)
    } else {
        0.0
    };
    let across = Matrix3::identity() - direction * direction.transpose();
    let spread: f64 = points.iter().map(|p| line.station_of(p).powi(2)).sum();
    let mut covariance = Matrix6::zeros();
    covariance
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(across * (s2 / n)));
    covariance
        .fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(across * (s2 / spread)));
    Ok(LineFit {
        line,
        residuals_mm,
        rms_mm,
        covariance,
    })
}

/// Two unit vectors completing `n` to an orthonormal basis (a computational basis for the
/// tangent plane of the sphere at `n`, not a physical axis).
pub fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.6 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let a = (helper - n * n.dot(&helper)).normalize();
    let b = n.cross(&a);
    (a, b)
}

/// The 2×2 matrix `[aᵀ; bᵀ] M [a b]` of a 3×3 matrix in the tangent basis.
pub fn in_tangent_plane(m: &Matrix3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix2<f64> {
    Matrix2::new(
        a.dot(&(m * a)),
        a.dot(&(m * b)),
        b.dot(&(m * a)),
        b.dot(&(m * b)),
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn circle_strategy() -> impl Strategy<Value = (Circle, Vec<f64>)> {
        (
            (-500.0..500.0f64, -500.0..500.0f64, -500.0..500.0f64),
            (-1.0..1.0f64, -1.0..1.0f64, 0.2..1.0f64),
            20.0..200.0f64,
            -3.0..3.0f64,
            1.0..6.2f64,
            5usize..40,
        )
            .prop_map(|(c, n, r, start, span, count)| {
                let circle = Circle {
                    centre_mm: Vector3::new(c.0, c.1, c.2),
                    normal: Unit::new_normalize(Vector3::new(n.0, n.1, n.2)),
                    radius_mm: r,
                };
                let angles = (0..count)
                    .map(|k| start + span * k as f64 / (count - 1) as f64)
                    .collect();
                (circle, angles)
            })
    }

    /// Points of `circle` at `angles_rad`, turning right-handedly about its normal.
    pub(crate) fn trace(circle: &Circle, angles_rad: &[f64]) -> Vec<Vector3<f64>> {
        let (a, b) = tangent_basis(&circle.normal);
        angles_rad
            .iter()
            .map(|t| circle.centre_mm + (a * t.cos() + b * t.sin()) * circle.radius_mm)
            .collect()
    }

    proptest! {
        #[test]
        fn the_closed_form_circle_is_exact_on_noise_free_points((truth, angles) in circle_strategy()) {
            let points = trace(&truth, &angles);
            let fit = fit_circle_closed_form(&points).unwrap();
            let fit = orient_by_rotation_sense(fit, &points, &angles).unwrap();
            prop_assert!((fit.centre_mm - truth.centre_mm).norm() < 1e-8);
            prop_assert!((fit.normal.into_inner() - truth.normal.into_inner()).norm() < 1e-10);
            prop_assert!((fit.radius_mm - truth.radius_mm).abs() < 1e-8);
        }

        #[test]
        fn the_line_fit_is_exact_on_noise_free_points(
            p in (-500.0..500.0f64, -500.0..500.0f64, -500.0..500.0f64),
            d in (-1.0..1.0f64, -1.0..1.0f64, 0.2..1.0f64),
            stations in proptest::collection::vec(-300.0..900.0f64, 3..12),
        ) {
            let d = Vector3::new(d.0, d.1, d.2).normalize();
            let mut stations = stations;
            stations.sort_by(f64::total_cmp);
            prop_assume!(stations[stations.len() - 1] - stations[0] > 10.0);
            let p = Vector3::new(p.0, p.1, p.2);
            let points: Vec<_> = stations.iter().map(|s| p + d * *s).collect();
            let fit = fit_line(&points).unwrap();
            prop_assert!((fit.line.direction.into_inner() - d).norm() < 1e-10);
            prop_assert!(fit.line.distance_to(&p) < 1e-9);
            prop_assert!(fit.rms_mm < 1e-9);
        }
    }

    #[test]
    fn degenerate_inputs_are_refused() {
        let on_a_line: Vec<_> = (0..6)
            .map(|k| Vector3::new(f64::from(k), 0.0, 0.0))
            .collect();
        assert!(matches!(
            fit_circle_closed_form(&on_a_line),
            Err(FitError::Degenerate { .. })
        ));
        assert_eq!(
            fit_line(&on_a_line[..2]),
            Err(FitError::TooFewPoints { needed: 3, got: 2 })
        );
        let same = vec![Vector3::new(1.0, 2.0, 3.0); 4];
        assert!(matches!(fit_line(&same), Err(FitError::Degenerate { .. })));
        let mut bad = on_a_line.clone();
        bad[3].y = f64::NAN;
        assert_eq!(fit_line(&bad), Err(FitError::NotFinite { index: 3 }));
    }
}
