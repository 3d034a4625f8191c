//! Acquisition plans (`tscal-acquire-plan`, version 1): the bench the run is for (the sensor's
//! nominal design and the instruments' stated accuracies, copied into the dataset) and the
//! commanded table angles of the three runs of [G] §4, with how to sample each position.
//!
//! ```json
//! { "format": "tscal-acquire-plan", "version": 1,
//!   "samples_per_position": 3, "settle_timeout_s": 30.0, "retries": 2,
//!   "sensor": { …as in the dataset… }, "accuracies": { …as in the dataset… },
//!   "runs": { "imaging": [{"alpha_deg": -15.0, "beta_deg": -12.0, "gamma_deg": 0.0}, …],
//!             "inclinometer": […], "verification": […] } }
//! ```
//!
//! The default pose α = β = γ = 0 is always measured first and is not listed.

use std::path::Path;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use tscal_dataset::{FileError, VersionedFile};
use tscal_dataset::{SensorDesign, StatedAccuracies, TableAnglesDeg};
#[cfg(feature = "simulated")]
use tscal_sim::SimConfig;

/// The `format` field of a plan file.
pub const PLAN_FORMAT: &str = "tscal-acquire-plan";
/// The plan version this crate reads and writes.
pub const PLAN_VERSION: u32 = 1;

/// A whole acquisition plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// Always [`PLAN_FORMAT`].
    pub format: String,
    /// Always [`PLAN_VERSION`].
    pub version: u32,
    /// Readings of each instrument per position, averaged (≥ 1).
    pub samples_per_position: u32,
    /// How long the table may take to settle at a position, s.
    pub settle_timeout_s: f64,
    /// How often a timed-out exchange is retried before the run stops.
    pub retries: u32,
    /// The sensor's nominal design, copied into the dataset.
    pub sensor: SensorDesign,
    /// The instruments' stated accuracies, copied into the dataset.
    pub accuracies: StatedAccuracies,
    /// The commanded positions of the three runs.
    pub runs: PlanRuns,
}

/// The commanded table angles of the three runs, in measuring order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanRuns {
    /// The imaging sweep ([G] §4: 16 × 13 = 208 positions).
    pub imaging: Vec<TableAnglesDeg>,
    /// The inclinometer sweep ([G] §4: 5 × 5 = 25 positions).
    pub inclinometer: Vec<TableAnglesDeg>,
    /// The verification positions ([G] §4: 27 random positions).
    pub verification: Vec<TableAnglesDeg>,
}

/// Which run a position belongs to; the default pose is its own one-position run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunKind {
    /// The default pose α = β = γ = 0.
    Default,
    /// The imaging sweep.
    Imaging,
    /// The inclinometer sweep.
    Inclinometer,
    /// The verification positions.
    Verification,
}

impl RunKind {
    /// The run's name in messages and file names.
    pub fn name(self) -> &'static str {
        match self {
            RunKind::Default => "default",
            RunKind::Imaging => "imaging",
            RunKind::Inclinometer => "inclinometer",
            RunKind::Verification => "verification",
        }
    }
}

/// One position of a plan, in measuring order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedPosition {
    /// The run (sweep) it belongs to.
    pub run: RunKind,
    /// Its id within the run (its index in the plan's list).
    pub id: u32,
    /// The table angles (α, β, γ) the table is moved to, degrees.
    pub commanded: TableAnglesDeg,
}

/// Why the paper's plan cannot be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// A plan file cannot be used (unreadable, malformed, another format or version; no
    /// samples, a non-positive or non-finite settle timeout, a non-finite commanded angle).
    #[error(transparent)]
    File(#[from] FileError),
    /// The simulator could not lay out the paper's positions.
    #[cfg(feature = "simulated")]
    #[error("cannot build the paper's plan: {0}")]
    Sim(#[from] tscal_sim::SimError),
}

impl VersionedFile for Plan {
    const FORMAT: &'static str = PLAN_FORMAT;
    const VERSION: u32 = PLAN_VERSION;

    fn check(&self, path: &Path) -> Result<(), FileError> {
        let bad = |field: String, why: &str| FileError::invalid(path, field, why);
        if self.samples_per_position == 0 {
            return Err(bad("samples_per_position".into(), "must be at least 1"));
        }
        if !(self.settle_timeout_s.is_finite() && self.settle_timeout_s > 0.0) {
            return Err(bad("settle_timeout_s".into(), "must be finite and > 0"));
        }
        for position in self.positions() {
            let angles = position.commanded;
            for (field, value) in [
                ("alpha_deg", angles.alpha_deg),
                ("beta_deg", angles.beta_deg),
                ("gamma_deg", angles.gamma_deg),
            ] {
                if !value.is_finite() {
                    let field = format!("runs.{}[{}].{field}", position.run.name(), position.id);
                    return Err(bad(field, "must be a finite angle"));
                }
            }
        }
        Ok(())
    }
}

impl Plan {
    /// The plan of a simulated bench: its design and accuracies and the very positions
    /// `tscal-sim` measures for `seed` (the imaging and inclinometer grids of the
    /// configuration, the verification poses drawn for that seed), so that a simulated
    /// acquisition and `tscal simulate sensor` record the same run.
    #[cfg(feature = "simulated")]
    pub fn of_simulation(config: &SimConfig, seed: u64) -> Result<Self, PlanError> {
        let simulation = tscal_sim::simulate(config, seed)?;
        let commanded = |positions: &[tscal_dataset::Position]| {
            positions.iter().map(|p| p.commanded).collect::<Vec<_>>()
        };
        let runs = &simulation.dataset.runs;
        Ok(Self {
            format: PLAN_FORMAT.to_owned(),
            version: PLAN_VERSION,
            samples_per_position: 3,
            settle_timeout_s: 30.0,
            retries: 2,
            sensor: simulation.dataset.sensor.clone(),
            accuracies: simulation.dataset.accuracies,
            runs: PlanRuns {
                imaging: commanded(&runs.imaging),
                inclinometer: commanded(&runs.inclinometer),
                verification: commanded(&runs.verification),
            },
        })
    }

    /// The paper's plan ([G] §4): 208 imaging, 25 inclinometer and 27 verification positions
    /// on the paper's bench (the verification poses are the simulator's draw for seed 0).
    #[cfg(feature = "simulated")]
    pub fn paper() -> Result<Self, PlanError> {
        Self::of_simulation(&SimConfig::default(), 0)
    }

    /// Every `stride`-th position of each run (the first of each kept): a shorter plan over the
    /// same ranges, for a quick check of a bench. A stride of 0 counts as 1.
    pub fn thinned(&self, stride: usize) -> Self {
        let keep = |list: &[TableAnglesDeg]| list.iter().step_by(stride.max(1)).copied().collect();
        let mut plan = self.clone();
        plan.runs.imaging = keep(&self.runs.imaging);
        plan.runs.inclinometer = keep(&self.runs.inclinometer);
        plan.runs.verification = keep(&self.runs.verification);
        plan
    }

    /// How long the sequencer waits, per attempt, for the table to settle at a position (the
    /// plan's `settle_timeout_s`); a table still moving then is asked again, up to `retries`.
    pub fn settle_timeout(&self) -> Duration {
        // `check` proved it finite and positive; a plan built in code with a bad value waits
        // the shortest time rather than panicking.
        Duration::try_from_secs_f64(self.settle_timeout_s).unwrap_or(Duration::ZERO)
    }

    /// Every position in measuring order: the default pose, then imaging, inclinometer,
    /// verification.
    pub fn positions(&self) -> Vec<PlannedPosition> {
        let zero = TableAnglesDeg {
            alpha_deg: 0.0,
            beta_deg: 0.0,
            gamma_deg: 0.0,
        };
        let mut all = vec![PlannedPosition {
            run: RunKind::Default,
            id: 0,
            commanded: zero,
        }];
        for (run, list) in [
            (RunKind::Imaging, &self.runs.imaging),
            (RunKind::Inclinometer, &self.runs.inclinometer),
            (RunKind::Verification, &self.runs.verification),
        ] {
            all.extend((0u32..).zip(list).map(|(id, &commanded)| PlannedPosition {
                run,
                id,
                commanded,
            }));
        }
        all
    }

    /// The plan as pretty JSON.
    pub fn to_json(&self) -> String {
        tscal_dataset::to_pretty_json(self)
    }
}

#[cfg(all(test, feature = "simulated"))]
mod tests {
    use super::*;

    #[test]
    fn the_paper_plan_has_the_papers_positions_and_reads_back() {
        let plan = Plan::paper().unwrap();
        let runs = &plan.runs;
        assert_eq!(
            (
                runs.imaging.len(),
                runs.inclinometer.len(),
                runs.verification.len()
            ),
            (208, 25, 27)
        );
        assert_eq!(plan.positions().len(), 1 + 208 + 25 + 27);
        assert_eq!(
            Plan::parse(&plan.to_json(), Path::new("plan.json")).unwrap(),
            plan
        );
    }

    #[test]
    fn bad_plans_are_refused_with_the_field() {
        let mut plan = Plan::paper().unwrap();
        plan.runs.inclinometer[4].beta_deg = f64::NAN;
        let e = VersionedFile::check(&plan, Path::new("p.json")).unwrap_err();
        assert!(
            e.to_string().contains("runs.inclinometer[4].beta_deg"),
            "{e}"
        );
        let mut plan = Plan::paper().unwrap();
        plan.samples_per_position = 0;
        let e = Plan::parse(&plan.to_json(), Path::new("p.json")).unwrap_err();
        assert!(e.to_string().contains("samples_per_position"), "{e}");
        let e = Plan::parse(
            &plan.to_json().replace(PLAN_FORMAT, "x"),
            Path::new("p.json"),
        )
        .unwrap_err();
        assert!(matches!(e, FileError::WrongFormat { .. }), "{e}");
    }
}
