//! The three runs of \[G\] §4 on the simulated bench, and writing them to a directory.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use tscal_core::camera::Pixel;
use tscal_core::so3;
use tscal_core::table::TableAngles;
use tscal_dataset::frame::GreyFrame;
use tscal_dataset::{
    IntrinsicsRecord, Position, PositionTruth, RotationRows, RunsTruth, SENSOR_TRUTH_FORMAT,
    SENSOR_TRUTH_VERSION, SensorDataset, SensorDesign, SensorTruth, StatedAccuracies,
};

use crate::bench::{Bench, Measurement};
use crate::config::{Grid, SimConfig};
use crate::error::SimError;
use crate::mounting;
use crate::noise::{Noise, Stream};
use crate::scene::Scene;

/// Draws allowed per verification position before giving up.
const DRAWS_PER_VERIFICATION_POSITION: u32 = 1000;

/// A simulated dataset with its truth and rendered frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The dataset, as an acquisition would record it.
    pub dataset: SensorDataset,
    /// Every true parameter and noise-free reading.
    pub truth: SensorTruth,
    /// The rendered frames, each with its path relative to the dataset's directory (as
    /// referenced from the dataset).
    pub images: Vec<(String, GreyFrame)>,
}

/// The files a simulation wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrittenFiles {
    /// The dataset file.
    pub dataset: PathBuf,
    /// The truth file, if written.
    pub truth: Option<PathBuf>,
    /// The number of frame files written.
    pub image_count: usize,
}

/// The dataset's file name inside the output directory.
pub const DATASET_FILE: &str = "dataset.json";
/// The truth's file name inside the output directory.
pub const TRUTH_FILE: &str = "truth.json";

impl Simulation {
    /// Writes `dataset.json`, the frames (under `images/`) and, if asked, `truth.json` into
    /// `dir`, creating it if needed.
    pub fn write(&self, dir: &Path, with_truth: bool) -> Result<WrittenFiles, SimError> {
        let create = |path: &Path| {
            std::fs::create_dir_all(path).map_err(|source| SimError::Io {
                path: path.to_owned(),
                source,
            })
        };
        create(dir)?;
        for (file, frame) in &self.images {
            let path = dir.join(file);
            if let Some(parent) = path.parent() {
                create(parent)?;
            }
            frame
                .write(&path)
                .map_err(|source| SimError::Frame { path, source })?;
        }
        let dataset = dir.join(DATASET_FILE);
        tscal_dataset::write_sensor_dataset(&dataset, &self.dataset)?;
        let truth = if with_truth {
            let path = dir.join(TRUTH_FILE);
            tscal_dataset::write_sensor_truth(&path, &self.truth)?;
            Some(path)
        } else {
            None
        };
        Ok(WrittenFiles {
            dataset,
            truth,
            image_count: self.images.len(),
        })
    }
}

/// The sensor's nominal design as the dataset states it.
pub fn design_of(config: &SimConfig) -> SensorDesign {
    let s = &config.sensor;
    SensorDesign {
        image_width_px: s.image_width_px,
        image_height_px: s.image_height_px,
        pixel_pitch_um: s.pixel_pitch_um,
        focal_length_mm: s.focal_length_mm,
        c_from_r_nominal: s.c_from_r_nominal,
        i_from_r_nominal: RotationRows::from_matrix(&Matrix3::identity()),
    }
}

/// The accuracies the dataset states: the configured noise levels.
pub fn accuracies_of(config: &SimConfig) -> StatedAccuracies {
    StatedAccuracies {
        table_angle_sigma_arcsec: config.table.reading_sigma_arcsec,
        station_angle_sigma_arcsec: config.station.angle_sigma_arcsec,
        station_distance_sigma_mm: config.station.distance_sigma_mm,
        station_distance_sigma_ppm: config.station.distance_sigma_ppm,
        inclinometer_sigma_deg: config.inclinometer.sigma_deg,
        inclinometer_range_deg: config.inclinometer.range_deg,
        spot_sigma_px: config.spot.centroid_sigma_px,
    }
}

/// Builds the true scene of a configuration: the mounting misalignment and the spot's
/// placement are drawn from the seed's setup stream.
pub fn build_scene(config: &SimConfig, seed: u64) -> Result<Scene, SimError> {
    let s = &config.sensor;
    let intrinsics = s.intrinsics.to_intrinsics();
    if !(intrinsics.to_array().iter().all(|p| p.is_finite())
        && intrinsics.ax > 0.0
        && intrinsics.ay > 0.0)
    {
        return Err(SimError::Config {
            field: "sensor.intrinsics",
            why: "must be finite with positive scale factors",
        });
    }
    if !s.c_from_r_nominal.is_rotation() {
        return Err(SimError::Config {
            field: "sensor.c_from_r_nominal",
            why: "must be a proper rotation",
        });
    }
    let c_from_i =
        so3::project_to_so3(&s.c_from_i_unprojected.to_matrix()).ok_or(SimError::Config {
            field: "sensor.c_from_i_unprojected",
            why: "has no nearest rotation (not finite)",
        })?;
    let mut setup = Noise::new(seed, Stream::Setup);
    let target = Pixel {
        u: f64::from(s.image_width_px) / 2.0 + setup.symmetric(s.default_spot_offset_max_px),
        v: f64::from(s.image_height_px) / 2.0 + setup.symmetric(s.default_spot_offset_max_px),
    };
    let beam_yaw = s.beam_yaw_deg.to_radians();
    let beam_at_default_in_r = Vector3::new(libm::cos(beam_yaw), libm::sin(beam_yaw), 0.0);
    let c_from_r = mounting::true_c_from_r(
        &s.c_from_r_nominal.to_matrix(),
        &beam_at_default_in_r,
        &intrinsics,
        target,
        s.mount_roll_max_deg.to_radians(),
        &mut setup,
    )?;
    let mut scene = Scene::new(
        design_of(config),
        intrinsics,
        c_from_r,
        c_from_i.transpose() * c_from_r,
        Vector3::from(s.lever_arm_in_r_m),
        beam_yaw,
        config.station.distance_m,
        config.station.hz_at_default_deg.to_radians(),
    )?;
    scene.mirrored_readout = s.mirrored_readout;
    Ok(scene)
}

/// Runs the default pose and the three runs of \[G\] §4 on the configured bench.
pub fn simulate(config: &SimConfig, seed: u64) -> Result<Simulation, SimError> {
    let scene = build_scene(config, seed)?;
    let verification_poses = verification_poses(config, &scene, seed)?;
    let mut bench = Bench::new(scene, config, seed);
    let extension = config
        .spot
        .render
        .as_ref()
        .map_or("png", |r| r.file_format.extension());
    let mut images = Vec::new();
    let mut measure = |run: &str, id: u32, commanded: TableAngles| {
        let file = format!("images/{run}-{id:04}.{extension}");
        let measurement = bench.measure(id, &commanded, &file)?;
        let Measurement {
            position,
            truth,
            frame,
        } = measurement;
        if let Some(frame) = frame {
            images.push((file, frame));
        }
        Ok::<(Position, PositionTruth), SimError>((position, truth))
    };

    let zero = TableAngles {
        alpha: 0.0,
        beta: 0.0,
        gamma: 0.0,
    };
    let (default_pose, default_truth) = measure("default", 0, zero)?;

    let runs = &config.runs;
    let imaging_poses = grid_poses(
        runs.imaging_beta,
        runs.imaging_alpha,
        "runs.imaging",
        |beta, alpha| TableAngles {
            alpha,
            beta,
            gamma: 0.0,
        },
    )?;
    let inclinometer_poses = grid_poses(
        runs.inclinometer_beta,
        runs.inclinometer_gamma,
        "runs.inclinometer",
        |beta, gamma| TableAngles {
            alpha: 0.0,
            beta,
            gamma,
        },
    )?;

    let mut run = |name: &str, poses: Vec<TableAngles>| {
        let mut positions = Vec::with_capacity(poses.len());
        let mut truths = Vec::with_capacity(poses.len());
        for (id, pose) in (0u32..).zip(poses) {
            let (position, truth) = measure(name, id, pose)?;
            positions.push(position);
            truths.push(truth);
        }
        Ok::<_, SimError>((positions, truths))
    };
    let (imaging, imaging_truth) = run("imaging", imaging_poses)?;
    let (inclinometer, inclinometer_truth) = run("inclinometer", inclinometer_poses)?;
    let (verification, verification_truth) = run("verification", verification_poses)?;

    let mut dataset = SensorDataset::new(design_of(config), accuracies_of(config), default_pose);
    dataset.source = Some(format!("tscal-sim seed {seed}"));
    dataset.runs.imaging = imaging;
    dataset.runs.inclinometer = inclinometer;
    dataset.runs.verification = verification;

    let scene = bench.scene();
    let c_from_i = scene.c_from_r * scene.i_from_r.transpose();
    let truth = SensorTruth {
        format: SENSOR_TRUTH_FORMAT.to_owned(),
        version: SENSOR_TRUTH_VERSION,
        seed,
        intrinsics: IntrinsicsRecord::from_intrinsics(&scene.intrinsics),
        c_from_r: RotationRows::from_matrix(&scene.c_from_r),
        i_from_r: RotationRows::from_matrix(&scene.i_from_r),
        c_from_i: RotationRows::from_matrix(&c_from_i),
        c_from_r_misalignment_deg: so3::angle_between(
            &scene.c_from_r,
            &config.sensor.c_from_r_nominal.to_matrix(),
        )
        .to_degrees(),
        beam_yaw_deg: scene.beam_yaw.to_degrees(),
        theta0_deg: scene.theta0.to_degrees(),
        station_hz_at_default_deg: default_truth.station.hz_deg,
        lever_arm_in_r_m: scene.lever_arm_in_r.into(),
        station_in_base_m: scene.station_in_base.into(),
        mirrored_readout: scene.mirrored_readout,
        default_pose: default_truth,
        runs: RunsTruth {
            imaging: imaging_truth,
            inclinometer: inclinometer_truth,
            verification: verification_truth,
        },
    };
    Ok(Simulation {
        dataset,
        truth,
        images,
    })
}

/// The poses of a two-axis grid, outer axis first.
fn grid_poses(
    outer: Grid,
    inner: Grid,
    field: &'static str,
    pose: impl Fn(f64, f64) -> TableAngles,
) -> Result<Vec<TableAngles>, SimError> {
    let bad = || SimError::Config {
        field,
        why: "a grid needs a positive step and to ≥ from",
    };
    let outer = outer.values_deg().ok_or_else(bad)?;
    let inner = inner.values_deg().ok_or_else(bad)?;
    Ok(outer
        .iter()
        .flat_map(|&o| {
            let pose = &pose;
            inner
                .iter()
                .map(move |&i| pose(o.to_radians(), i.to_radians()))
        })
        .collect())
}

/// Random verification poses, uniform in the configured ranges, redrawn until the true spot
/// at the commanded pose is at least the margin inside the sensor. The 1″ positioning error
/// moves the spot by about 0.01 px, far inside any sensible margin.
fn verification_poses(
    config: &SimConfig,
    scene: &Scene,
    seed: u64,
) -> Result<Vec<TableAngles>, SimError> {
    let runs = &config.runs;
    let mut noise = Noise::new(seed, Stream::Positions);
    let margin = runs.verification_edge_margin_px;
    let design = &scene.design;
    let well_inside = |p: Pixel| {
        let inside = |x: f64, n: u32| x >= margin - 0.5 && x <= f64::from(n) - 0.5 - margin;
        inside(p.u, design.image_width_px) && inside(p.v, design.image_height_px)
    };
    let mut poses = Vec::new();
    let mut attempts = 0u32;
    while poses.len() < runs.verification_count as usize {
        let pose = TableAngles {
            alpha: noise
                .symmetric(runs.verification_alpha_max_deg)
                .to_radians(),
            beta: noise.symmetric(runs.verification_beta_max_deg).to_radians(),
            gamma: noise
                .symmetric(runs.verification_gamma_max_deg)
                .to_radians(),
        };
        attempts += 1;
        if scene.observe(&pose)?.spot.is_some_and(well_inside) {
            poses.push(pose);
        } else if attempts > DRAWS_PER_VERIFICATION_POSITION * runs.verification_count {
            return Err(SimError::NoVerificationPosition { attempts });
        }
    }
    Ok(poses)
}
