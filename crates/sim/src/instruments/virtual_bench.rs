//! The simulator's noisy bench as the virtual instruments observe it: the scene of a seed with
//! the configuration's noise levels ([`crate::bench`], steps 1–5), one reading per call, and the
//! noise of every table position drawn from streams of its own.
//!
//! The k-th table position of a run (counted from `first_position`) draws its table settling
//! error and every station, inclinometer and centroid reading at it from
//! [`Noise::keyed`]`(seed, VirtualReadings, [k, instrument])`. So the numbers recorded at a
//! position depend only on the seed, the position's index and how many readings of each
//! instrument were taken there — not on the timing of the threads, nor on what happened at
//! earlier positions. An interrupted run resumed at position k (a bench started with
//! `first_position` = k) records what the uninterrupted run would have recorded.
//!
//! What counts as a position: the readings between one settling of the table and the next.
//! A table that arrives several times before anything is read (its axes commanded one after
//! another, a move command sent again) settles each time with the same draws — those of the
//! position the readings will belong to.

use tscal_core::camera::Pixel;
use tscal_core::inclinometer::Tilt;
use tscal_core::table::TableAngles;

use super::physics::{BenchPhysics, StationView};
use crate::bench::{NoiseLevels, TablePose};
use crate::config::SimConfig;
use crate::noise::{Noise, Stream};
use crate::scene::{Observation, Scene};

/// The instruments' keys in [`Noise::keyed`].
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
enum Instrument {
    Table = 0,
    Station = 1,
    Inclinometer = 2,
    Sensor = 3,
}

/// The noisy bench behind the virtual instruments (see the module docs).
#[derive(Debug, Clone)]
pub struct VirtualBench {
    scene: Scene,
    levels: NoiseLevels,
    seed: u64,
    pose: TablePose,
    /// The index of the position the next readings belong to.
    position: u64,
    /// The table settled since the last reading: the next reading starts a new position.
    settled_since_reading: bool,
    station: Noise,
    inclinometer: Noise,
    sensor: Noise,
}

impl VirtualBench {
    /// The bench of `scene` with `config`'s noise levels, drawing for `seed`; its first table
    /// position is the run's `first_position` (0 for a new run, the count of recorded positions
    /// when resuming).
    pub fn new(scene: Scene, config: &SimConfig, seed: u64, first_position: u64) -> Self {
        // Readings before the first settling (an instrument queried at power-up) have a key
        // of their own, which no position uses.
        let before_any = u64::MAX;
        Self {
            scene,
            levels: NoiseLevels::of(config),
            seed,
            pose: TablePose::default(),
            position: first_position,
            settled_since_reading: false,
            station: Self::stream(seed, before_any, Instrument::Station),
            inclinometer: Self::stream(seed, before_any, Instrument::Inclinometer),
            sensor: Self::stream(seed, before_any, Instrument::Sensor),
        }
    }

    fn stream(seed: u64, position: u64, instrument: Instrument) -> Noise {
        Noise::keyed(seed, Stream::VirtualReadings, [position, instrument as u64])
    }

    /// The true scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The table's current pose: the true angles and what its encoders read.
    pub fn pose(&self) -> TablePose {
        self.pose
    }

    /// What perfect instruments see now; the first look after the table settled opens the
    /// position's reading streams.
    fn observe(&mut self) -> Option<Observation> {
        if std::mem::take(&mut self.settled_since_reading) {
            let (seed, k) = (self.seed, self.position);
            self.station = Self::stream(seed, k, Instrument::Station);
            self.inclinometer = Self::stream(seed, k, Instrument::Inclinometer);
            self.sensor = Self::stream(seed, k, Instrument::Sensor);
            self.position += 1;
        }
        self.scene.observe(&self.pose.true_angles).ok()
    }
}

impl BenchPhysics for VirtualBench {
    fn move_table(&mut self, commanded: &TableAngles) -> TableAngles {
        // Every settling before the position's first reading draws the same numbers.
        let mut table = Self::stream(self.seed, self.position, Instrument::Table);
        self.pose = self.levels.settle(&mut table, commanded);
        self.settled_since_reading = true;
        self.pose.read_angles
    }

    fn station_reading(&mut self) -> Option<StationView> {
        let observation = self.observe()?;
        let reading = self.levels.station(&mut self.station, &observation);
        Some(StationView {
            angles: reading.angles(),
            slope_distance_m: reading.slope_distance_m,
        })
    }

    fn tilt(&mut self) -> Tilt {
        // Upside down has no tilt: report one beyond any range, which the instrument flags.
        let beyond_any_range = Tilt {
            eta: core::f64::consts::FRAC_PI_2,
            mu: core::f64::consts::FRAC_PI_2,
        };
        self.observe()
            .and_then(|observation| self.levels.tilt(&mut self.inclinometer, &observation))
            .unwrap_or(beyond_any_range)
    }

    fn spot(&mut self) -> Option<Pixel> {
        let observation = self.observe()?;
        self.levels
            .centroid(&mut self.sensor, &observation, &self.scene)
    }
}
