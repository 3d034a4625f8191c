//! Observations for the extrinsic calibration and for measurement: targets, each aimed at by
//! some of the stations, and scale bars joining pairs of targets ([W] §IV, Fig. 6).

use super::station::Angles;

/// One target point and the table angles of every station that aimed at it.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Its name (for reports and for naming lengths).
    pub name: String,
    /// One entry per station of the system, `None` where that station did not aim at it.
    pub aims: Vec<Option<Angles>>,
}

/// A scale bar: two targets at a certified distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// Indices of its two end targets.
    pub ends: [usize; 2],
    /// Certified length, mm.
    pub length_mm: f64,
    /// 1σ of the certified length, mm.
    pub sigma_mm: f64,
}

/// The observations of one calibration (or measurement) session.
#[derive(Debug, Clone, PartialEq)]
pub struct AimSet {
    /// Number of stations every target's `aims` has an entry for.
    pub station_count: usize,
    /// The aimed-at points, each with its aims; bars and reports refer to them by index.
    pub targets: Vec<Target>,
    /// The scale bars between targets, which alone fix the system's scale ([W] Eq. 14).
    pub bars: Vec<Bar>,
}

impl AimSet {
    /// The aims of every target, in target order.
    pub fn aims(&self) -> Vec<Vec<Option<Angles>>> {
        self.targets.iter().map(|t| t.aims.clone()).collect()
    }
}
