//! A closed-form starting pose of one station relative to the first, from targets both aimed
//! at: the coplanarity condition of [W] Eq. 11 (the two sight lines of a target meet), solved
//! linearly for the essential matrix with each station approximated by a central camera at its
//! axes' crossing point, then scaled by the bars. It is only a start: the offsets of the beams
//! from that point (a few hundred mm, [W] Table I) make it off by degrees, and the bundle
//! adjustment (module `bundle`) removes that.

use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector3};

use super::line::Line;
use super::pose::Pose;
use super::station::Station;
use super::triangulate::triangulate;

/// The linear essential-matrix solution needs eight targets.
pub const MIN_COMMON_TARGETS: usize = 8;

/// No starting pose can be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RelativeError {
    /// Too few targets were aimed at by both stations: fewer than eight intersections leave the
    /// linear coplanarity system without a unique solution.
    #[error(
        "station {station}: {found} targets aimed at by it and the first station, \
         at least {MIN_COMMON_TARGETS} needed"
    )]
    TooFewCommonTargets {
        /// The station's index (≥ 1; 0 is the reference station).
        station: usize,
        /// Targets aimed at by both it and the first station.
        found: usize,
    },
    /// The targets are in a configuration that does not determine the relative orientation
    /// (all on one line or one plane through a station, or every sight line parallel).
    #[error("station {station}: the targets do not determine the relative orientation")]
    Degenerate {
        /// The station.
        station: usize,
    },
    /// No bar has both ends aimed at by both stations, so nothing fixes the scale.
    #[error("station {station}: no bar has both ends aimed at by it and the first station")]
    NoScale {
        /// The station.
        station: usize,
    },
}

/// The point a station's sight lines pass closest to, from its intrinsics alone: the midpoint of
/// the common perpendicular of its vertical and horizontal axes (the vertical axis point if
/// those are parallel, which no working N-theodolite has).
pub fn station_centre(station: &Station) -> Vector3<f64> {
    triangulate(&[station.vertical, station.horizontal])
        .map_or(station.vertical.point_mm, |hit| hit.point_mm)
}

/// The starting `first_from_station` pose of a station from pairs of sight lines of common
/// targets (`(line in first, line in station)`, each in its own station's frame) and bars
/// (`(pair index a, pair index b, length mm)`), by [W] Eq. 11 linearised as an essential matrix.
pub fn initial_pose(
    station: usize,
    centres: (Vector3<f64>, Vector3<f64>),
    pairs: &[(Line, Line)],
    bars: &[(usize, usize, f64)],
) -> Result<Pose, RelativeError> {
    if pairs.len() < MIN_COMMON_TARGETS {
        return Err(RelativeError::TooFewCommonTargets {
            station,
            found: pairs.len(),
        });
    }
    if bars.is_empty() {
        return Err(RelativeError::NoScale { station });
    }
    let (c0, ck) = centres;
    let bearings: Vec<(Vector3<f64>, Vector3<f64>)> = pairs
        .iter()
        .map(|(a, b)| (a.direction.into_inner(), b.direction.into_inner()))
        .collect();
    let essential = essential_matrix(&bearings).ok_or(RelativeError::Degenerate { station })?;
    let (rotation, baseline) =
        decompose(&essential, &bearings).ok_or(RelativeError::Degenerate { station })?;
    // x_first = R (x_station − c_k) + s t + c_0  ⇒  T = s t + c_0 − R c_k.
    let pose_at = |scale: f64| Pose {
        first_from_station: rotation,
        translation_mm: baseline * scale + c0 - rotation * ck,
    };
    let mut scale = 1000.0;
    for _ in 0..8 {
        let pose = pose_at(scale);
        let mut ratios: Vec<f64> = bars
            .iter()
            .filter_map(|&(a, b, length)| {
                let point = |k: usize| {
                    triangulate(&[pairs[k].0, pose.line_to_first(&pairs[k].1)])
                        .ok()
                        .map(|h| h.point_mm)
                };
                let l = (point(a)? - point(b)?).norm();
                (l > 1e-9).then_some(length / l)
            })
            .collect();
        if ratios.is_empty() {
            return Err(RelativeError::Degenerate { station });
        }
        ratios.sort_by(f64::total_cmp);
        scale *= ratios[ratios.len() / 2];
    }
    Ok(pose_at(scale))
}

/// The essential matrix `E` with `b_firstᵀ E b_station = 0` for every pair, by the linear
/// eight-point method (null vector of the stacked constraints), projected onto the essential
/// manifold (singular values 1, 1, 0).
fn essential_matrix(bearings: &[(Vector3<f64>, Vector3<f64>)]) -> Option<Matrix3<f64>> {
    let mut normal = SMatrix::<f64, 9, 9>::zeros();
    for (b0, bk) in bearings {
        let row = SMatrix::<f64, 9, 1>::from_fn(|i, _| b0[i / 3] * bk[i % 3]);
        normal += row * row.transpose();
    }
    let eigen = SymmetricEigen::new(normal);
    let (k_min, _) = eigen.eigenvalues.argmin();
    let mut sorted: Vec<f64> = eigen.eigenvalues.iter().copied().collect();
    sorted.sort_by(f64::total_cmp);
    // A second (near-)zero eigenvalue means the constraints leave a family of solutions.
    if sorted[1] <= 1e-12 * sorted[8] {
        return None;
    }
    let e = eigen.eigenvectors.column(k_min);
    let m = Matrix3::from_fn(|i, j| e[3 * i + j]);
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    Some(u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)) * v_t)
}

/// The rotation and unit baseline of an essential matrix `E = [t]× R`: of the four candidates,
/// the one that puts the most targets in front of both stations.
fn decompose(
    essential: &Matrix3<f64>,
    bearings: &[(Vector3<f64>, Vector3<f64>)],
) -> Option<(nalgebra::Rotation3<f64>, Vector3<f64>)> {
    let svd = essential.svd(true, true);
    let (mut u, mut v_t) = (svd.u?, svd.v_t?);
    if u.determinant() < 0.0 {
        u = -u;
    }
    if v_t.determinant() < 0.0 {
        v_t = -v_t;
    }
    #[rustfmt::skip]
    let w = Matrix3::new(
        0.0, -1.0, 0.0,
        1.0, 0.0, 0.0,
        0.0, 0.0, 1.0,
    );
    let t = u.column(2).into_owned();
    let candidates = [
        (u * w * v_t, t),
        (u * w * v_t, -t),
        (u * w.transpose() * v_t, t),
        (u * w.transpose() * v_t, -t),
    ];
    candidates
        .into_iter()
        .map(|(r, t)| {
            let rotation = nalgebra::Rotation3::from_matrix_unchecked(r);
            let in_front = bearings
                .iter()
                .filter(|(b0, bk)| {
                    // Depths λ (first) and μ (station) of λ b0 = t + μ R bk, least squares.
                    let rb = rotation * bk;
                    let a = Matrix3::from_columns(&[*b0, -rb, b0.cross(&rb)]);
                    a.lu().solve(&t).is_some_and(|x| x.x > 0.0 && x.y > 0.0)
                })
                .count();
            (in_front, rotation, t)
        })
        .max_by_key(|(n, _, _)| *n)
        .map(|(_, r, t)| (r, t))
}
