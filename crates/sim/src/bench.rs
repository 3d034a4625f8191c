//! The bench's instruments: the scene's physics plus each instrument's noise, one position at
//! a time (commanded table angles in, a dataset record and its truth out).
//!
//! Where noise enters, per position and always in this order on the readings stream (a noise
//! set to 0 still consumes its draws, so switching one noise off leaves the others' values
//! unchanged):
//! 1. the table settles at `true = commanded + N(0, σ_positioning)` on each axis;
//! 2. its encoders read `read = true + N(0, σ_reading)` — the dataset's `read` angles;
//! 3. the station reads Hz, V of the true beam plus N(0, σ_angle) each (Hz wrapped into
//!    [0°, 360°)) and the true slope distance plus N(0, σ_mm + σ_ppm · d);
//! 4. the centroid is the true distorted spot plus N(0, σ_px) on each axis (when no frame is
//!    rendered; a rendered frame's noise is its shot and read noise, on its own stream);
//! 5. the inclinometer reads the true tilt plus N(0, σ) on each axis; a reading beyond ±range
//!    saturates at the limit and raises the out-of-range flag, as the instrument does.
//!
//! The virtual instruments read the same scene with the same noise levels one instrument and
//! one reading at a time, each table position on its own streams
//! (`instruments::virtual_bench::VirtualBench`).

use tscal_core::camera::Pixel;
use tscal_core::inclinometer::Tilt;
use tscal_core::station::StationAngles;
use tscal_core::table::TableAngles;
use tscal_dataset::frame::GreyFrame;
use tscal_dataset::{
    ImageRef, InclinometerReading, Position, PositionTruth, Spot, SpotTruth, StationReading,
    TableAnglesDeg, TiltTruth,
};

use crate::config::{RenderConfig, SimConfig};
use crate::error::SimError;
use crate::noise::{Noise, Stream};
use crate::render;
use crate::scene::{Observation, Scene};

const ARCSEC: f64 = core::f64::consts::PI / (180.0 * 3600.0);

/// The instruments' noise levels, in radians, metres and pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct NoiseLevels {
    /// Table positioning, rad.
    pub table_positioning: f64,
    /// Table encoder reading, rad.
    pub table_reading: f64,
    /// Station Hz and V, rad.
    pub station_angle: f64,
    /// Station distance, constant part, m.
    pub station_distance_m: f64,
    /// Station distance, proportional part (ppm × 1e-6).
    pub station_distance_ppm: f64,
    /// Inclinometer, rad.
    pub inclinometer: f64,
    /// Centroid, px.
    pub centroid_px: f64,
}

impl NoiseLevels {
    /// The levels of a configuration.
    pub fn of(config: &SimConfig) -> Self {
        Self {
            table_positioning: config.table.positioning_sigma_arcsec * ARCSEC,
            table_reading: config.table.reading_sigma_arcsec * ARCSEC,
            station_angle: config.station.angle_sigma_arcsec * ARCSEC,
            station_distance_m: config.station.distance_sigma_mm * 1e-3,
            station_distance_ppm: config.station.distance_sigma_ppm * 1e-6,
            inclinometer: config.inclinometer.sigma_deg.to_radians(),
            centroid_px: config.spot.centroid_sigma_px,
        }
    }
}

/// One position's record, its truth, and its frame when one is rendered.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// The dataset record.
    pub position: Position,
    /// The noise-free truth.
    pub truth: PositionTruth,
    /// The rendered frame (window), when rendering and the spot is on the sensor.
    pub frame: Option<GreyFrame>,
}

/// The scene with noisy instruments.
#[derive(Debug, Clone)]
pub struct Bench {
    scene: Scene,
    levels: NoiseLevels,
    inclinometer_range_deg: f64,
    render: Option<RenderConfig>,
    readings: Noise,
    frames: Noise,
    pose: TablePose,
}

/// Where the table stands: its true angles and its encoders' reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TablePose {
    /// The angles the table actually stands at.
    pub true_angles: TableAngles,
    /// What its encoders read.
    pub read_angles: TableAngles,
}

impl Default for TablePose {
    /// The default pose, read exactly.
    fn default() -> Self {
        let zero = TableAngles {
            alpha: 0.0,
            beta: 0.0,
            gamma: 0.0,
        };
        Self {
            true_angles: zero,
            read_angles: zero,
        }
    }
}

impl Bench {
    /// A bench over `scene` with the configuration's noise, seeded by `seed`.
    pub fn new(scene: Scene, config: &SimConfig, seed: u64) -> Self {
        Self {
            scene,
            levels: NoiseLevels::of(config),
            inclinometer_range_deg: config.inclinometer.range_deg,
            render: config.spot.render.clone(),
            readings: Noise::new(seed, Stream::Readings),
            frames: Noise::new(seed, Stream::Frames),
            pose: TablePose::default(),
        }
    }

    /// The true scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The table's current pose: the true angles and what its encoders read.
    pub fn pose(&self) -> TablePose {
        self.pose
    }

    /// Moves the table to `commanded`: it settles with its positioning error and its encoders
    /// read with their reading error (steps 1–2 of the module docs). Returns the reading.
    pub fn move_table(&mut self, commanded: &TableAngles) -> TableAngles {
        self.pose = self.levels.settle(&mut self.readings, commanded);
        self.pose.read_angles
    }

    /// What perfect instruments would read at the table's current true pose.
    pub fn observe(&self) -> Result<Observation, SimError> {
        self.scene.observe(&self.pose.true_angles)
    }

    /// Moves the table to `commanded` and records every instrument. `image_file` names the
    /// frame in the record when frames are rendered (relative to the dataset's directory).
    pub fn measure(
        &mut self,
        id: u32,
        commanded: &TableAngles,
        image_file: &str,
    ) -> Result<Measurement, SimError> {
        let read_angles = self.move_table(commanded);
        let true_angles = self.pose.true_angles;
        let observation = self.observe()?;
        let levels = self.levels;
        let station = levels.station(&mut self.readings, &observation);
        let centroid = levels.centroid(&mut self.readings, &observation, &self.scene);
        let inclinometer = levels.inclinometer(
            &mut self.readings,
            &observation,
            self.inclinometer_range_deg,
        );

        let (spot, frame) = match (observation.spot, &self.render) {
            (None, _) => (Spot::NoSpot, None),
            (Some(_), None) => match centroid {
                Some(measured) => (
                    Spot::Centroid {
                        u_px: measured.u,
                        v_px: measured.v,
                    },
                    None,
                ),
                None => (Spot::NoSpot, None),
            },
            (Some(pixel), Some(render)) => {
                let window =
                    render::render_spot(pixel, &self.scene.design, render, &mut self.frames)?;
                let image = ImageRef {
                    file: image_file.to_owned(),
                    origin_u_px: window.origin_u_px,
                    origin_v_px: window.origin_v_px,
                    bit_depth: render.bit_depth,
                };
                (Spot::Image(image), Some(window.frame))
            }
        };

        let position = Position {
            id,
            commanded: TableAnglesDeg::from_radians(commanded),
            read: TableAnglesDeg::from_radians(&read_angles),
            station,
            spot,
            inclinometer,
            samples: 1,
        };
        let truth = PositionTruth {
            id,
            table: TableAnglesDeg::from_radians(&true_angles),
            station: station_reading(observation.station, observation.slope_distance_m),
            beam_in_cam: observation.beam_in_c.into(),
            spot: observation.spot.map(|p| SpotTruth {
                u_px: p.u,
                v_px: p.v,
            }),
            tilt: observation.tilt.map(|t| TiltTruth {
                eta_deg: t.eta.to_degrees(),
                mu_deg: t.mu.to_degrees(),
            }),
        };
        Ok(Measurement {
            position,
            truth,
            frame,
        })
    }
}

impl NoiseLevels {
    /// Where the table settles when commanded to `commanded` and what its encoders read
    /// (steps 1–2 of the module docs).
    pub(crate) fn settle(&self, noise: &mut Noise, commanded: &TableAngles) -> TablePose {
        let true_angles = TableAngles {
            alpha: commanded.alpha + noise.gaussian(self.table_positioning),
            beta: commanded.beta + noise.gaussian(self.table_positioning),
            gamma: commanded.gamma + noise.gaussian(self.table_positioning),
        };
        let read_angles = TableAngles {
            alpha: true_angles.alpha + noise.gaussian(self.table_reading),
            beta: true_angles.beta + noise.gaussian(self.table_reading),
            gamma: true_angles.gamma + noise.gaussian(self.table_reading),
        };
        TablePose {
            true_angles,
            read_angles,
        }
    }

    /// The station's reading of the prism (step 3).
    pub(crate) fn station(&self, noise: &mut Noise, observation: &Observation) -> StationReading {
        let hz = observation.station.hz + noise.gaussian(self.station_angle);
        let v = observation.station.v + noise.gaussian(self.station_angle);
        let distance_sigma =
            self.station_distance_m + self.station_distance_ppm * observation.slope_distance_m;
        let distance = observation.slope_distance_m + noise.gaussian(distance_sigma);
        let hz = hz.rem_euclid(core::f64::consts::TAU);
        // rem_euclid of a tiny negative value can round to exactly 2π.
        let hz = if hz >= core::f64::consts::TAU {
            0.0
        } else {
            hz
        };
        station_reading(StationAngles { hz, v }, distance)
    }

    /// The measured centroid: the true spot plus noise (step 4), or `None` when the camera sees
    /// no spot. Always draws its two deviates.
    pub(crate) fn centroid(
        &self,
        noise: &mut Noise,
        observation: &Observation,
        scene: &Scene,
    ) -> Option<Pixel> {
        let sigma = self.centroid_px;
        let noise = [noise.gaussian(sigma), noise.gaussian(sigma)];
        let pixel = observation.spot?;
        let measured = Pixel {
            u: pixel.u + noise[0],
            v: pixel.v + noise[1],
        };
        // Noise can push a spot at the very edge off the array: the camera then sees no whole
        // spot.
        scene.design.contains(measured).then_some(measured)
    }

    /// The inclinometer's noisy tilt before its range is applied (step 5), `None` upside
    /// down. Always draws its two deviates.
    pub(crate) fn tilt(&self, noise: &mut Noise, observation: &Observation) -> Option<Tilt> {
        let sigma = self.inclinometer;
        let noise = [noise.gaussian(sigma), noise.gaussian(sigma)];
        observation.tilt.map(|tilt| Tilt {
            eta: tilt.eta + noise[0],
            mu: tilt.mu + noise[1],
        })
    }

    /// The inclinometer's record: the noisy tilt, saturated at ±`range_deg` with the flag
    /// raised beyond it.
    fn inclinometer(
        &self,
        noise: &mut Noise,
        observation: &Observation,
        range_deg: f64,
    ) -> InclinometerReading {
        // The range is stated in degrees; saturating in degrees reports exactly ±range.
        let Some(tilt) = self.tilt(noise, observation) else {
            // Upside down: both axes far beyond any range.
            return InclinometerReading {
                eta_deg: range_deg,
                mu_deg: range_deg,
                out_of_range: true,
            };
        };
        let (eta_deg, mu_deg) = (tilt.eta.to_degrees(), tilt.mu.to_degrees());
        InclinometerReading {
            eta_deg: eta_deg.clamp(-range_deg, range_deg),
            mu_deg: mu_deg.clamp(-range_deg, range_deg),
            out_of_range: eta_deg.abs() > range_deg || mu_deg.abs() > range_deg,
        }
    }
}

fn station_reading(angles: StationAngles, slope_distance_m: f64) -> StationReading {
    let hz_deg = angles.hz.to_degrees();
    StationReading {
        // Hz just below 2π can round to 360° in degrees: the reading wraps to 0°.
        hz_deg: if hz_deg >= 360.0 { 0.0 } else { hz_deg },
        v_deg: angles.v.to_degrees(),
        slope_distance_m,
    }
}
