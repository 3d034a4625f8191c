//! The bundle adjustment's least-squares problem written out for an external solver: every aim
//! as the adjustment uses it (measured sight line, the basis across it, the whitening), the bars,
//! the closed-form start and the tool's own solution. `bench/ntheo_vs_scipy.py` reads it to run
//! `scipy.optimize.least_squares` on the identical residuals from the identical start.
//!
//! JSON, `format = "tscal-ntheo-bundle-problem"`, `version = 1`; mm, rad; matrices row by row.
//! The residuals ([`super::adjustment`]): for an aim of target `X` by station `s` with pose
//! `(R, T)` (`first_from_station`; the first station's is the identity),
//! `r = whiten · acrossᵀ · (Rᵀ (X − T) − point)`; for a bar `(|X_a − X_b| − L) / σ`. The
//! tangent step of a pose is `R ← Exp(δω) R`, `T ← T + δT`; the cost is `½ Σ r²`.

use serde::Serialize;

use super::adjustment::{Adjusted, Adjustment, State};

/// The `format` field.
pub const PROBLEM_FORMAT: &str = "tscal-ntheo-bundle-problem";

/// One aim.
#[derive(Debug, Serialize)]
pub struct ProblemAim {
    /// Target index.
    pub target: usize,
    /// Station index (0 = the first station).
    pub station: usize,
    /// A point of the measured sight line, station frame, mm.
    pub point_mm: [f64; 3],
    /// Its unit direction.
    pub direction: [f64; 3],
    /// The two unit vectors across the line, 3 rows of 2.
    pub across: [[f64; 2]; 3],
    /// The whitening, 2 rows of 2.
    pub whiten: [[f64; 2]; 2],
}

/// One bar.
#[derive(Debug, Serialize)]
pub struct ProblemBar {
    /// Its end targets.
    pub ends: [usize; 2],
    /// Certified length, mm.
    pub length_mm: f64,
    /// 1σ, mm.
    pub sigma_mm: f64,
}

/// A pose of stations 1, 2, ….
#[derive(Debug, Serialize)]
pub struct ProblemPose {
    /// `first_from_station`, 3 rows.
    pub rotation_first_from_station: [[f64; 3]; 3],
    /// mm.
    pub translation_mm: [f64; 3],
}

/// A parameter state.
#[derive(Debug, Serialize)]
pub struct ProblemState {
    /// Poses of stations 1, 2, ….
    pub poses: Vec<ProblemPose>,
    /// Target points, first station's frame, mm.
    pub points_mm: Vec<[f64; 3]>,
}

impl ProblemState {
    fn new(state: &State) -> Self {
        Self {
            poses: state
                .poses
                .iter()
                .map(|p| {
                    let m = p.first_from_station.matrix();
                    ProblemPose {
                        rotation_first_from_station: [0, 1, 2]
                            .map(|i| [0, 1, 2].map(|j| m[(i, j)])),
                        translation_mm: p.translation_mm.into(),
                    }
                })
                .collect(),
            points_mm: state.points_mm.iter().map(|x| (*x).into()).collect(),
        }
    }
}

/// The whole file.
#[derive(Debug, Serialize)]
pub struct ProblemFile {
    /// Always [`PROBLEM_FORMAT`].
    pub format: &'static str,
    /// Always 1.
    pub version: u32,
    /// Number of stations.
    pub station_count: usize,
    /// Target names, in index order.
    pub targets: Vec<String>,
    /// The aims.
    pub aims: Vec<ProblemAim>,
    /// The bars.
    pub bars: Vec<ProblemBar>,
    /// The closed-form start.
    pub start: ProblemState,
    /// The tool's solution.
    pub solution: ProblemState,
    /// The tool's final cost `½ Σ r²`.
    pub solution_cost: f64,
    /// The tool's solver iterations.
    pub solution_iterations: usize,
}

/// The problem file of `adjustment` and its solution.
pub fn problem_file(adjustment: &Adjustment, solution: &Adjusted) -> ProblemFile {
    ProblemFile {
        format: PROBLEM_FORMAT,
        version: 1,
        station_count: adjustment.station_count,
        targets: adjustment.target_names.clone(),
        aims: adjustment
            .observations
            .iter()
            .map(|o| ProblemAim {
                target: o.target,
                station: o.station,
                point_mm: o.line.point_mm.into(),
                direction: o.line.direction.into_inner().into(),
                across: [0, 1, 2].map(|i| [0, 1].map(|j| o.across[(i, j)])),
                whiten: [0, 1].map(|i| [0, 1].map(|j| o.whiten[(i, j)])),
            })
            .collect(),
        bars: adjustment
            .bars
            .iter()
            .map(|b| ProblemBar {
                ends: b.ends,
                length_mm: b.length_mm,
                sigma_mm: b.sigma_mm,
            })
            .collect(),
        start: ProblemState::new(&adjustment.start),
        solution: ProblemState::new(&solution.state),
        solution_cost: solution.cost,
        solution_iterations: solution.iterations,
    }
}
