//! Starting poses of one station relative to another, from targets both aimed at: the
//! coplanarity condition of [W] Eq. 11 (the two sight lines of a target meet).
//!
//! - The closed form: solved linearly for the essential matrix with each station approximated by
//!   a central camera at its axes' crossing point, then scaled by the bars. The offsets of the
//!   beams from that point (a few hundred mm, [W] Table I) make it off by degrees, and with the
//!   minimal eight targets the linear system has no redundancy: for some 5 % of bar placements
//!   it is tens of degrees off, and a bundle adjustment started there ends in a false minimum.
//! - So [`candidate_poses`] adds a search: for every rotation of a fixed grid over SO(3) the
//!   baseline direction that best satisfies the coplanarity of the central approximation (the
//!   smallest eigenvector of `Σ aᵢ aᵢᵀ`, `aᵢ = bᵢ × R cᵢ`, its eigenvalue the residual): the
//!   best few distinct rotations, with the baseline's sign that puts the targets in front and
//!   the exact lines closest, scaled by the bars, join the closed form. The bundle adjustment
//!   (module `bundle`) is run from each, and the lowest cost wins.

use nalgebra::{Matrix3, Rotation3, SMatrix, SymmetricEigen, Unit, Vector3};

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
    /// Too few targets were aimed at by the station and any station placed before it: fewer
    /// than eight intersections leave the linear coplanarity system without a unique solution.
    /// The stations must form a connected set, each sharing eight targets with one before it.
    #[error(
        "station {station}: at most {found} targets aimed at by it and one station placed \
         before it, at least {MIN_COMMON_TARGETS} needed (the stations must be connected by \
         shared targets)"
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
    /// No bar has both ends aimed at by both stations (nor two targets already placed by the
    /// stations placed before), so nothing fixes the scale.
    #[error(
        "station {station}: no bar has both ends aimed at by it and a station placed before it"
    )]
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

/// Closed-form candidates for the pose `other_from_station` of a station relative to another
/// (`other`, already placed) from pairs of sight lines of common targets (`(line in other, line
/// in station)`, each in its own station's frame) and scale constraints (`(pair index a, pair
/// index b, length mm)`): the closed form ([W] Eq. 11 as an essential matrix) first, if it
/// exists, then the best [`GRID_CANDIDATES`] rotations of the grid search (module docs).
/// `station` is the station's index, for the errors.
pub fn candidate_poses(
    station: usize,
    centres: (Vector3<f64>, Vector3<f64>),
    pairs: &[(Line, Line)],
    bars: &[(usize, usize, f64)],
) -> Result<Vec<Pose>, RelativeError> {
    if pairs.len() < MIN_COMMON_TARGETS {
        return Err(RelativeError::TooFewCommonTargets {
            station,
            found: pairs.len(),
        });
    }
    if bars.is_empty() {
        return Err(RelativeError::NoScale { station });
    }
    let bearings: Vec<(Vector3<f64>, Vector3<f64>)> = pairs
        .iter()
        .map(|(a, b)| (a.direction.into_inner(), b.direction.into_inner()))
        .collect();
    let mut out = Vec::new();
    if let Some((rotation, baseline)) =
        essential_matrix(&bearings).and_then(|e| decompose(&e, &bearings))
    {
        out.extend(scaled_pose(rotation, baseline, centres, pairs, bars));
    }
    // Rank the grid by the central approximation's coplanarity residual (cheap: no
    // triangulation), then place the best distinct rotations with the sign of the baseline
    // that puts the targets in front and the exact lines closest.
    let mut scored: Vec<(f64, Rotation3<f64>, Vector3<f64>)> = rotation_grid()
        .into_iter()
        .map(|rotation| {
            let mut normal = Matrix3::zeros();
            for (b0, bk) in &bearings {
                if let Some(a) = b0.cross(&(rotation * bk)).try_normalize(1e-9) {
                    normal += a * a.transpose();
                }
            }
            let eigen = SymmetricEigen::new(normal);
            let (k_min, lambda) = eigen.eigenvalues.argmin();
            (
                lambda,
                rotation,
                eigen.eigenvectors.column(k_min).into_owned(),
            )
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut picked = 0;
    for (_, rotation, baseline) in scored {
        if picked == GRID_CANDIDATES {
            break;
        }
        let start = Pose {
            first_from_station: rotation,
            translation_mm: Vector3::zeros(),
        };
        if !out
            .iter()
            .all(|p: &Pose| rotation_angle(p, &start) > DISTINCT_ROTATION_RAD)
        {
            continue;
        }
        let best = [1.0, -1.0]
            .iter()
            .filter_map(|sign| scaled_pose(rotation, baseline * *sign, centres, pairs, bars))
            .map(|pose| (start_cost(&pose, pairs), pose))
            .min_by(|(a, _), (b, _)| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        if let Some((_, pose)) = best {
            out.push(pose);
            picked += 1;
        }
    }
    if out.is_empty() {
        return Err(RelativeError::Degenerate { station });
    }
    Ok(out)
}

/// How many rotations of the grid search join the closed form as starts.
pub const GRID_CANDIDATES: usize = 3;

/// Grid candidates closer than this to an earlier candidate are the same start, rad (20°).
const DISTINCT_ROTATION_RAD: f64 = 0.35;

/// The angle between the rotations of two poses, rad.
fn rotation_angle(a: &Pose, b: &Pose) -> f64 {
    (a.first_from_station.inverse() * b.first_from_station).angle()
}

/// A grid over SO(3): the identity and rotations by 30°, 60°, …, 180° about 50 axes spread over
/// the sphere (a Fibonacci lattice), 301 rotations, none farther than about 25° from another.
fn rotation_grid() -> Vec<Rotation3<f64>> {
    const AXES: usize = 50;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut out = vec![Rotation3::identity()];
    for k in 0..AXES {
        let z = 1.0 - (2 * k + 1) as f64 / AXES as f64;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let t = golden * k as f64;
        let axis = Unit::new_normalize(Vector3::new(r * t.cos(), r * t.sin(), z));
        for step in 1..=6 {
            out.push(Rotation3::from_axis_angle(
                &axis,
                f64::from(step) * 30f64.to_radians(),
            ));
        }
    }
    out
}

/// A start's score: the targets behind either station, and the sum of the squared miss
/// distances of the exact lines over their ranges (rad²).
fn start_cost(pose: &Pose, pairs: &[(Line, Line)]) -> (usize, f64) {
    let mut behind = 0;
    let mut cost = 0.0;
    for (a, b) in pairs {
        let b_first = pose.line_to_first(b);
        match triangulate(&[*a, b_first]) {
            Ok(hit) => {
                let (ra, rb) = (
                    a.station_of(&hit.point_mm),
                    b_first.station_of(&hit.point_mm),
                );
                if ra <= 0.0 || rb <= 0.0 {
                    behind += 1;
                }
                cost += (hit.miss_mm / ra.abs().min(rb.abs()).max(1.0)).powi(2);
            }
            Err(_) => behind += 1,
        }
    }
    (behind, cost)
}

/// The pose with `rotation` and the baseline along `baseline` (between the stations' centres),
/// its length fixed by the bars (the median ratio of certified to triangulated lengths,
/// iterated since the offsets of the beams make the lengths not quite proportional).
fn scaled_pose(
    rotation: Rotation3<f64>,
    baseline: Vector3<f64>,
    centres: (Vector3<f64>, Vector3<f64>),
    pairs: &[(Line, Line)],
    bars: &[(usize, usize, f64)],
) -> Option<Pose> {
    let (c0, ck) = centres;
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
            return None;
        }
        ratios.sort_by(f64::total_cmp);
        scale *= ratios[ratios.len() / 2];
        if !scale.is_finite() {
            return None;
        }
    }
    Some(pose_at(scale))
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
