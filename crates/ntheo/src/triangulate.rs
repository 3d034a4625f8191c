//! The point where two or more sight lines (nearly) meet: for two lines the midpoint of their
//! common perpendicular ([W] §IV, "midpoint coordinate of common perpendicular"), for more the
//! least-squares point, with the miss distance.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::line::Line;

/// Below this effective intersection angle the lines are treated as parallel. At 1 µrad a
/// rotary-table error of 0.005° (87 µrad, [W]'s σ) moves the point along the lines by about
/// 87 times the range: the intersection carries no information.
pub const MIN_INTERSECTION_ANGLE_RAD: f64 = 1e-6;

/// The lines do not determine a point.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TriangulationError {
    /// Fewer than two lines: one sight line fixes a line, not a point.
    #[error("{count} sight line(s) given; a point needs at least two")]
    TooFewLines {
        /// How many were given.
        count: usize,
    },
    /// The lines are (nearly) parallel, so they meet nowhere or everywhere along their length
    /// (the stations aim at a point too far away, or the same station was given twice).
    #[error(
        "sight lines are nearly parallel (effective intersection angle {angle_rad:e} rad, \
         minimum {MIN_INTERSECTION_ANGLE_RAD:e})"
    )]
    NearlyParallel {
        /// The effective intersection angle found.
        angle_rad: f64,
    },
}

/// A triangulated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Intersection {
    /// The point minimising the sum of squared perpendicular distances to the lines, mm.
    pub point_mm: Vector3<f64>,
    /// The perpendicular distance of the point from each line, mm, in the order given.
    pub distances_mm: Vec<f64>,
    /// The miss distance: twice the RMS of `distances_mm`, which for two lines is exactly the
    /// length of their common perpendicular, mm.
    pub miss_mm: f64,
    /// The effective intersection angle: √(2 λ_min) of the normal matrix `Σ (I − d dᵀ)`, which
    /// for two lines at angle α is 2 sin(α/2) ≈ α, rad.
    pub angle_rad: f64,
}

/// The least-squares intersection of `lines`: minimises `Σ |(I − d dᵀ)(x − p)|²`, i.e. solves
/// `Σ (I − d dᵀ) x = Σ (I − d dᵀ) p`. For two skew lines this is the midpoint of the common
/// perpendicular. Valid for any lines whose effective intersection angle exceeds
/// [`MIN_INTERSECTION_ANGLE_RAD`].
pub fn triangulate(lines: &[Line]) -> Result<Intersection, TriangulationError> {
    if lines.len() < 2 {
        return Err(TriangulationError::TooFewLines { count: lines.len() });
    }
    let mut normal = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for line in lines {
        let d = line.direction.into_inner();
        let projector = Matrix3::identity() - d * d.transpose();
        normal += projector;
        rhs += projector * line.point_mm;
    }
    let eigen = SymmetricEigen::new(normal);
    let lambda_min = eigen.eigenvalues.min().max(0.0);
    let angle_rad = (2.0 * lambda_min).sqrt();
    if angle_rad < MIN_INTERSECTION_ANGLE_RAD {
        return Err(TriangulationError::NearlyParallel { angle_rad });
    }
    // Solve through the eigen-decomposition: λ_min > 5e-13 here, so every division is finite.
    let coeffs = eigen.eigenvectors.transpose() * rhs;
    let scaled = coeffs.component_div(&eigen.eigenvalues);
    let point_mm = eigen.eigenvectors * scaled;
    let distances_mm: Vec<f64> = lines.iter().map(|l| l.distance_to(&point_mm)).collect();
    let mean_sq = distances_mm.iter().map(|d| d * d).sum::<f64>() / lines.len() as f64;
    Ok(Intersection {
        point_mm,
        distances_mm,
        miss_mm: 2.0 * mean_sq.sqrt(),
        angle_rad,
    })
}

/// How a triangulated point moves with each line: for every line, `(∂X/∂point, ∂X/∂direction)`
/// (3×3 each) at the least-squares point `x_mm` of `lines` ([`triangulate`]).
///
/// From `N X = Σ P_i p_i` with `P_i = I − d_i d_iᵀ`, `N = Σ P_i`: `∂X/∂p_i = N⁻¹ P_i`, and,
/// since `δP_i = −(δd dᵀ + d δdᵀ)`, `∂X/∂d_i = −N⁻¹ ((d·(p − X)) I + d (p − X)ᵀ)`. The direction
/// derivative is along any change of `d` (a unit-preserving one is the caller's). Valid where
/// [`triangulate`] succeeds (N is then invertible); `None` if N is singular.
pub fn point_jacobians(
    lines: &[Line],
    x_mm: &Vector3<f64>,
) -> Option<Vec<(Matrix3<f64>, Matrix3<f64>)>> {
    let projector = |line: &Line| {
        let d = line.direction.into_inner();
        Matrix3::identity() - d * d.transpose()
    };
    let normal: Matrix3<f64> = lines.iter().map(projector).sum();
    let inverse = normal.try_inverse()?;
    Some(
        lines
            .iter()
            .map(|line| {
                let d = line.direction.into_inner();
                let offset = line.point_mm - x_mm;
                let d_point = inverse * projector(line);
                let d_direction =
                    -inverse * (Matrix3::identity() * d.dot(&offset) + d * offset.transpose());
                (d_point, d_direction)
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;
    use proptest::prelude::*;

    fn dir() -> impl Strategy<Value = Unit<Vector3<f64>>> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 0.1)
            .prop_map(|(x, y, z)| Unit::new_normalize(Vector3::new(x, y, z)))
    }

    proptest! {
        #[test]
        fn lines_through_a_point_meet_there(
            x in (-5e3..5e3f64, -5e3..5e3f64, -5e3..5e3f64),
            dirs in proptest::collection::vec(dir(), 2..5),
            along in proptest::collection::vec(-3e3..3e3f64, 5),
        ) {
            let x = Vector3::new(x.0, x.1, x.2);
            let lines: Vec<Line> = dirs.iter().zip(&along)
                .map(|(d, s)| Line::new(x - d.into_inner() * *s, *d)).collect();
            prop_assume!(lines.windows(2).all(|w| w[0].direction.dot(&w[1].direction).abs() < 0.99));
            let hit = triangulate(&lines).unwrap();
            prop_assert!((hit.point_mm - x).norm() < 1e-8);
            prop_assert!(hit.miss_mm < 1e-8);
        }

        #[test]
        fn two_skew_lines_give_the_midpoint_of_the_common_perpendicular(
            a in dir(), b in dir(), gap in 0.1..50.0f64,
            mid in (-5e3..5e3f64, -5e3..5e3f64, -5e3..5e3f64),
            sa in -3e3..3e3f64, sb in -3e3..3e3f64,
        ) {
            let n = a.cross(&b);
            prop_assume!(n.norm() > 0.1);
            let n = n.normalize();
            let mid = Vector3::new(mid.0, mid.1, mid.2);
            let la = Line::new(mid + n * (gap / 2.0) + a.into_inner() * sa, a);
            let lb = Line::new(mid - n * (gap / 2.0) + b.into_inner() * sb, b);
            let hit = triangulate(&[la, lb]).unwrap();
            prop_assert!((hit.point_mm - mid).norm() < 1e-8);
            prop_assert!((hit.miss_mm - gap).abs() < 1e-8);
        }
    }

    proptest! {
        #[test]
        fn point_jacobians_match_central_differences(
            points in proptest::collection::vec((-3e3..3e3f64, -3e3..3e3f64, -3e3..3e3f64), 3),
            dirs in proptest::collection::vec(dir(), 3),
            count in 2usize..4,
        ) {
            let lines: Vec<Line> = points.iter().zip(&dirs).take(count)
                .map(|(p, d)| Line::new(Vector3::new(p.0, p.1, p.2), *d)).collect();
            let Ok(hit) = triangulate(&lines) else { return Ok(()); };
            prop_assume!(hit.angle_rad > 0.1);
            let jacobians = point_jacobians(&lines, &hit.point_mm).unwrap();
            let h = 1e-4;
            for (i, (d_point, d_direction)) in jacobians.iter().enumerate() {
                for k in 0..3 {
                    let moved = |sign: f64, what: usize| {
                        let mut l = lines.clone();
                        let mut e = Vector3::zeros();
                        e[k] = sign * h;
                        if what == 0 {
                            l[i].point_mm += e;
                        } else {
                            // Not unit: the formula holds for any change of d.
                            l[i].direction = Unit::new_unchecked(l[i].direction.into_inner() + e * 1e-3);
                        }
                        // The least-squares point of the raw projectors, as the formula assumes.
                        let n: Matrix3<f64> = l.iter().map(|l| {
                            let d = l.direction.into_inner();
                            Matrix3::identity() - d * d.transpose()
                        }).sum();
                        let rhs: Vector3<f64> = l.iter().map(|l| {
                            let d = l.direction.into_inner();
                            (Matrix3::identity() - d * d.transpose()) * l.point_mm
                        }).sum();
                        n.try_inverse().unwrap() * rhs
                    };
                    let num_p = (moved(1.0, 0) - moved(-1.0, 0)) / (2.0 * h);
                    let num_d = (moved(1.0, 1) - moved(-1.0, 1)) / (2.0 * h * 1e-3);
                    let scale = 1.0 + d_direction.norm();
                    prop_assert!((d_point.column(k) - num_p).norm() < 1e-6, "{} vs {}", d_point.column(k), num_p);
                    prop_assert!((d_direction.column(k) - num_d).norm() < 1e-5 * scale, "{} vs {}", d_direction.column(k), num_d);
                }
            }
        }
    }

    #[test]
    fn parallel_and_single_lines_are_refused() {
        let a = Line::new(Vector3::zeros(), Vector3::x_axis());
        let b = Line::new(Vector3::new(0.0, 10.0, 0.0), Vector3::x_axis());
        assert!(matches!(
            triangulate(&[a, b]),
            Err(TriangulationError::NearlyParallel { .. })
        ));
        assert_eq!(
            triangulate(&[a]),
            Err(TriangulationError::TooFewLines { count: 1 })
        );
    }
}
