//! The simulation of [W] §V A: two N-theodolites with Table I's intrinsics, related by the
//! simulated R, T the paper prints, aiming at the ends of 900 mm scale bars in a
//! 6700 × 4100 × 4000 mm volume, with rotary-table angle noise (0.7″ by default, the noise
//! Table II is consistent with; the paper's stated table accuracy, 0.005°, is
//! [`tscal_ntheo::paper::PAPER_ANGLE_SIGMA_RAD`]) and optional gross aiming errors. Four bars (8 points) calibrate
//! (fixed ones, or [`random_bars_mm`] anywhere in the volume); the 18 points of Table II (nine
//! more bars) validate. An optional third station watches the same targets. Everything is in
//! the first (left) station's frame, mm. [`simulate_cmm`] gives a station's CMM data.

use nalgebra::{Rotation3, Vector3};
use tscal_dataset::ntheo::{CMM_FORMAT, CmmFile, SpotPoint, TracePoint, VERSION};
use tscal_ntheo::aims::{AimSet, Bar, Target};
use tscal_ntheo::line::Line;
use tscal_ntheo::paper::{
    TABLE2_ANGLE_SIGMA_RAD, TABLE2_TRUTH_MM, measuring_volume_mm, paper_right_pose, table1_left,
    table1_right,
};
use tscal_ntheo::pose::Pose;
use tscal_ntheo::station::{AimError, Station};

use crate::noise::{Noise, Stream};

/// The nominal length of the paper's simulated bars, mm.
pub const PAPER_BAR_MM: f64 = 900.0;

/// A deliberate aiming blunder: every station aimed at a point `offset_mm` beyond the first end
/// of calibration bar `bar`, along the bar (the laser spots met on the wrong mark: the lines
/// still intersect, so only the bar's length shows it — the gross error [W] Eq. 14 screens for).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrossError {
    /// Index of the calibration bar.
    pub bar: usize,
    /// How far beyond the bar's end the stations aimed, mm.
    pub offset_mm: f64,
}

/// A single-angle blunder: one station's reading of one calibration target is off by this much
/// (a mis-read or mis-typed angle, a table that slipped; the other stations' aims are right, so
/// the sight lines no longer meet).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleBlunder {
    /// Index of the calibration target (`2 · bar + end`).
    pub target: usize,
    /// Index of the station.
    pub station: usize,
    /// Added to θ, rad.
    pub theta_rad: f64,
    /// Added to φ, rad.
    pub phi_rad: f64,
}

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// 1σ of every table angle, rad.
    pub angle_sigma_rad: f64,
    /// 1σ of the bars' certified length, mm (the bars themselves are exact).
    pub bar_sigma_mm: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Add a third station (see [`third_station_pose`]).
    pub three_stations: bool,
    /// Blunders to add.
    pub gross_errors: Vec<GrossError>,
    /// Single-angle blunders to add to the calibration aims.
    pub angle_blunders: Vec<AngleBlunder>,
    /// The calibration bars' true ends (default [`calibration_bars_mm`]).
    pub calibration_bars_mm: Vec<[Vector3<f64>; 2]>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            angle_sigma_rad: TABLE2_ANGLE_SIGMA_RAD,
            bar_sigma_mm: 0.001,
            seed: 1,
            three_stations: false,
            gross_errors: Vec::new(),
            angle_blunders: Vec::new(),
            calibration_bars_mm: calibration_bars_mm().to_vec(),
        }
    }
}

/// A simulated session with its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRun {
    /// The stations' intrinsics (exact).
    pub stations: Vec<Station>,
    /// Their true poses, `first_from_station` (the first is the identity).
    pub truth_poses: Vec<Pose>,
    /// The calibration observations (4 bars).
    pub calibration: AimSet,
    /// True coordinates of the calibration targets (the points actually aimed at), mm.
    pub calibration_truth_mm: Vec<Vector3<f64>>,
    /// The validation observations (the 9 bars of Table II).
    pub validation: AimSet,
    /// True coordinates of the validation targets, mm.
    pub validation_truth_mm: Vec<Vector3<f64>>,
}

/// The simulation cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A station cannot aim at a target of the scene.
    #[error("station {station} cannot aim at target {target}: {source}")]
    Unreachable {
        /// Station index.
        station: usize,
        /// Target name.
        target: String,
        /// Why.
        source: AimError,
    },
    /// The angle σ is negative or not finite.
    #[error("angle sigma {0} rad is not a non-negative number")]
    BadSigma(f64),
    /// An angle blunder names a calibration target or a station that does not exist.
    #[error("angle blunder on target {target}, station {station}: no such calibration aim")]
    NoSuchAim {
        /// The target asked for.
        target: usize,
        /// The station asked for.
        station: usize,
    },
    /// A gross error names a calibration bar that does not exist.
    #[error("gross error on bar {bar}, but there are {count} calibration bars")]
    NoSuchBar {
        /// The bar asked for.
        bar: usize,
        /// How many there are.
        count: usize,
    },
}

/// The pose of the optional third station: between the two, 1.8 m lower along the vertical axis
/// (y; Table I's vertical axis is −y) and 1 m back, turned 10° about the vertical.
pub fn third_station_pose() -> Pose {
    Pose {
        first_from_station: Rotation3::from_axis_angle(&Vector3::y_axis(), 10f64.to_radians()),
        translation_mm: Vector3::new(2500.0, 1800.0, -1000.0),
    }
}

/// The calibration bars (not given by [W]): four 900 mm bars in the middle of the volume, in
/// four different orientations, as the paper advises (§III C, last paragraph).
pub fn calibration_bars_mm() -> [[Vector3<f64>; 2]; 4] {
    let bar = |start: [f64; 3], dir: [f64; 3]| {
        let start = Vector3::from(start);
        let dir = Vector3::from(dir).normalize();
        [start, start + dir * PAPER_BAR_MM]
    };
    [
        bar([-500.0, -1000.0, 2600.0], [1.0, 0.0, 0.0]),
        bar([1500.0, 600.0, 3200.0], [0.0, 1.0, 0.2]),
        bar([2500.0, -1500.0, 2800.0], [0.6, 0.0, 0.8]),
        bar([500.0, 900.0, 3600.0], [1.0, 1.0, -0.3]),
    ]
}

/// Four 900 mm bars placed at random in [W]'s measuring volume ([`measuring_volume_mm`]):
/// each bar's centre uniform in the volume shrunk by half a bar, its direction uniform on the
/// sphere, so both ends are inside. Seeded (independent of the angle noise of the same seed).
pub fn random_bars_mm(seed: u64) -> Vec<[Vector3<f64>; 2]> {
    let mut noise = Noise::keyed(seed, Stream::NtheoAngles, [PLACEMENT_KEY, 0]);
    let (low, high) = measuring_volume_mm();
    let margin = Vector3::repeat(PAPER_BAR_MM / 2.0);
    (0..4)
        .map(|_| {
            let centre = Vector3::from_fn(|i, _| {
                let (a, b) = (low[i] + margin[i], high[i] - margin[i]);
                a + (b - a) * noise.uniform()
            });
            let z = noise.symmetric(1.0);
            let t = std::f64::consts::TAU * noise.uniform();
            let r = (1.0 - z * z).max(0.0).sqrt();
            let half = Vector3::new(r * t.cos(), r * t.sin(), z) * (PAPER_BAR_MM / 2.0);
            [centre - half, centre + half]
        })
        .collect()
}

/// The key of the placement stream ([`Noise::keyed`] under the N-theodolite stream).
const PLACEMENT_KEY: u64 = 1;
/// The key of the CMM stream.
const CMM_KEY: u64 = 2;
/// The key of the measurement-points stream.
const POINTS_KEY: u64 = 3;

/// `count` points uniform in [W]'s measuring volume, seeded.
pub fn volume_points_mm(count: usize, seed: u64) -> Vec<Vector3<f64>> {
    let mut noise = Noise::keyed(seed, Stream::NtheoAngles, [POINTS_KEY, 0]);
    let (low, high) = measuring_volume_mm();
    (0..count)
        .map(|_| Vector3::from_fn(|i, _| low[i] + (high[i] - low[i]) * noise.uniform()))
        .collect()
}

/// `count` points uniform in the measuring volume aimed at by every station of `run` with
/// angle noise σ `angle_sigma_rad` (seeded by `seed`), and a length between each consecutive
/// pair (its true value as the nominal one): the input of a measurement at scale.
pub fn measurement_points(
    run: &SimRun,
    count: usize,
    seed: u64,
    angle_sigma_rad: f64,
) -> Result<AimSet, SimError> {
    let mut noise = Noise::keyed(seed, Stream::NtheoAngles, [POINTS_KEY, 1]);
    let points = volume_points_mm(count, seed);
    let targets = points
        .iter()
        .enumerate()
        .map(|(k, x)| {
            let mut t = observe(&run.stations, &run.truth_poses, format!("P{}", k + 1), x)?;
            for a in t.aims.iter_mut().flatten() {
                a.theta_rad += noise.gaussian(angle_sigma_rad);
                a.phi_rad += noise.gaussian(angle_sigma_rad);
            }
            Ok(t)
        })
        .collect::<Result<Vec<_>, SimError>>()?;
    let bars = (0..count / 2)
        .map(|b| Bar {
            ends: [2 * b, 2 * b + 1],
            length_mm: (points[2 * b] - points[2 * b + 1]).norm(),
            sigma_mm: 0.001,
        })
        .collect();
    Ok(AimSet {
        station_count: run.stations.len(),
        targets,
        bars,
    })
}

/// What a CMM measures of a station ([W] §III A): a bead on each table probed as that table
/// turns, and laser spots along the beam at θ = φ = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmmConfig {
    /// 1σ of every probed coordinate, mm.
    pub sigma_mm: f64,
    /// The vertical table's readings: `count` steps of `step_deg` from 0.
    pub vertical_steps: (usize, f64),
    /// The horizontal table's readings: `count` steps of `step_deg` centred on 0.
    pub horizontal_steps: (usize, f64),
    /// Spots along the beam: `count` at `spacing_mm` from the sight point outward.
    pub beam_spots: (usize, f64),
    /// Seed of the probing noise.
    pub seed: u64,
}

impl Default for CmmConfig {
    /// 1 µm probing ([W] §III C's CMM accuracy), 36 vertical readings 10° apart, 13 horizontal
    /// 5° apart, 8 spots 100 mm apart.
    fn default() -> Self {
        Self {
            sigma_mm: 0.001,
            vertical_steps: (36, 10.0),
            horizontal_steps: (13, 5.0),
            beam_spots: (8, 100.0),
            seed: 1,
        }
    }
}

/// Simulated CMM data of `station` (named `name`): the bead of the vertical table 120 mm off
/// its axis (and 40 mm along it), that of the horizontal table 80 mm off its axis, probed at the
/// readings of `config` with Gaussian noise on every coordinate; the horizontal table's bead is
/// probed at θ = 0 and the vertical's at φ = 0, the spots at θ = φ = 0. The readings are the
/// model angles (identity reading convention).
pub fn simulate_cmm(station: &Station, name: &str, config: &CmmConfig) -> CmmFile {
    let mut noise = Noise::keyed(config.seed, Stream::NtheoAngles, [CMM_KEY, 0]);
    let mut probe = |x: Vector3<f64>| x.map(|v| v + noise.gaussian(config.sigma_mm));
    let offset = |axis: &Line, radius_mm: f64, along_mm: f64| {
        let d = axis.direction.into_inner();
        let helper = if d.x.abs() < 0.6 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let across = (helper - d * d.dot(&helper)).normalize();
        axis.point_mm + across * radius_mm + d * along_mm
    };
    let mut trace = |axis: &Line, bead: Vector3<f64>, angles_deg: Vec<f64>| -> Vec<TracePoint> {
        let bead = Line::new(bead, axis.direction);
        angles_deg
            .into_iter()
            .map(|a| {
                let p = probe(bead.rotated_about(axis, a.to_radians()).point_mm);
                TracePoint {
                    angle_deg: a,
                    x_mm: p.x,
                    y_mm: p.y,
                    z_mm: p.z,
                }
            })
            .collect()
    };
    let (nv, sv) = config.vertical_steps;
    let (nh, sh) = config.horizontal_steps;
    let vertical_trace = trace(
        &station.vertical,
        offset(&station.vertical, 120.0, 40.0),
        (0..nv).map(|k| sv * k as f64).collect(),
    );
    let half = (nh.saturating_sub(1)) as f64 / 2.0;
    let horizontal_trace = trace(
        &station.horizontal,
        offset(&station.horizontal, 80.0, 0.0),
        (0..nh).map(|k| sh * (k as f64 - half)).collect(),
    );
    let (ns, spacing) = config.beam_spots;
    let beam_spots = (0..ns)
        .map(|k| {
            let p = probe(
                station.sight.point_mm
                    + station.sight.direction.into_inner() * (spacing * k as f64),
            );
            SpotPoint {
                x_mm: p.x,
                y_mm: p.y,
                z_mm: p.z,
            }
        })
        .collect();
    CmmFile {
        format: CMM_FORMAT.to_owned(),
        version: VERSION,
        station: name.to_owned(),
        vertical_trace,
        horizontal_trace,
        beam_spots,
    }
}

/// The aims of every station at `x_mm` (first station's frame), exact.
fn observe(
    stations: &[Station],
    poses: &[Pose],
    name: String,
    x_mm: &Vector3<f64>,
) -> Result<Target, SimError> {
    let aims = stations
        .iter()
        .zip(poses)
        .enumerate()
        .map(|(s, (station, pose))| {
            station
                .aim(&pose.point_from_first(x_mm))
                .map(Some)
                .map_err(|source| SimError::Unreachable {
                    station: s,
                    target: name.clone(),
                    source,
                })
        })
        .collect::<Result<Vec<_>, SimError>>()?;
    Ok(Target { name, aims })
}

/// Runs the simulation: [`Scene::new`] then [`Scene::run`] with the configuration's seed.
pub fn simulate(config: &SimConfig) -> Result<SimRun, SimError> {
    Ok(Scene::new(config)?.run(config.seed))
}

/// A simulated scene without its noise: the stations, poses, targets and the exact table angles
/// that aim at them (found once, by [`Station::aim`]), so that many noisy sessions of the same
/// scene ([`Scene::run`]) cost only the noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The session with exact angles (and any gross error of the configuration in the aimed
    /// points).
    exact: SimRun,
    /// 1σ of every table angle, rad.
    angle_sigma_rad: f64,
    /// Single-angle blunders added after the noise.
    angle_blunders: Vec<AngleBlunder>,
}

impl Scene {
    /// The scene of `config` (its `seed` is not used).
    pub fn new(config: &SimConfig) -> Result<Self, SimError> {
        if !(config.angle_sigma_rad >= 0.0 && config.angle_sigma_rad.is_finite()) {
            return Err(SimError::BadSigma(config.angle_sigma_rad));
        }
        let bars = config.calibration_bars_mm.clone();
        if let Some(g) = config.gross_errors.iter().find(|g| g.bar >= bars.len()) {
            return Err(SimError::NoSuchBar {
                bar: g.bar,
                count: bars.len(),
            });
        }
        let mut stations = vec![table1_left(), table1_right()];
        let mut truth_poses = vec![Pose::identity(), paper_right_pose()];
        if config.three_stations {
            stations.push(table1_right());
            truth_poses.push(third_station_pose());
        }
        if let Some(b) = config
            .angle_blunders
            .iter()
            .find(|b| b.target >= 2 * bars.len() || b.station >= stations.len())
        {
            return Err(SimError::NoSuchAim {
                target: b.target,
                station: b.station,
            });
        }
        let observe =
            |name: String, x_mm: &Vector3<f64>| observe(&stations, &truth_poses, name, x_mm);
        // The certified lengths are the bars'; the aimed points include any blunder.
        let certified: Vec<f64> = bars.iter().map(|b| (b[0] - b[1]).norm()).collect();
        let mut aimed = bars;
        for g in &config.gross_errors {
            let [a, b] = aimed[g.bar];
            aimed[g.bar][0] = a + (a - b).normalize() * g.offset_mm;
        }
        let calibration_truth_mm: Vec<Vector3<f64>> = aimed.iter().flatten().copied().collect();
        let calibration_targets = calibration_truth_mm
            .iter()
            .enumerate()
            .map(|(k, x)| observe(format!("C{}{}", k / 2 + 1, ["a", "b"][k % 2]), x))
            .collect::<Result<Vec<_>, _>>()?;
        let validation_truth_mm: Vec<Vector3<f64>> =
            TABLE2_TRUTH_MM.iter().map(|p| Vector3::from(*p)).collect();
        let validation_targets = validation_truth_mm
            .iter()
            .enumerate()
            .map(|(k, x)| observe(format!("V{}", k + 1), x))
            .collect::<Result<Vec<_>, _>>()?;
        let bars_of = |lengths: &[f64]| -> Vec<Bar> {
            lengths
                .iter()
                .enumerate()
                .map(|(b, length_mm)| Bar {
                    ends: [2 * b, 2 * b + 1],
                    length_mm: *length_mm,
                    sigma_mm: config.bar_sigma_mm,
                })
                .collect()
        };
        let validation_lengths: Vec<f64> = validation_truth_mm
            .chunks(2)
            .map(|p| (p[0] - p[1]).norm())
            .collect();
        let station_count = stations.len();
        Ok(Self {
            exact: SimRun {
                calibration: AimSet {
                    station_count,
                    bars: bars_of(&certified),
                    targets: calibration_targets,
                },
                validation: AimSet {
                    station_count,
                    bars: bars_of(&validation_lengths),
                    targets: validation_targets,
                },
                stations,
                truth_poses,
                calibration_truth_mm,
                validation_truth_mm,
            },
            angle_sigma_rad: config.angle_sigma_rad,
            angle_blunders: config.angle_blunders.clone(),
        })
    }

    /// One session of the scene: every table angle (calibration targets first, then the
    /// validation ones; per target station by station, θ then φ) gets its noise from `seed`,
    /// then the blunders are added.
    pub fn run(&self, seed: u64) -> SimRun {
        let mut run = self.exact.clone();
        let mut noise = Noise::new(seed, Stream::NtheoAngles);
        for set in [&mut run.calibration, &mut run.validation] {
            for aim in set
                .targets
                .iter_mut()
                .flat_map(|t| t.aims.iter_mut())
                .flatten()
            {
                aim.theta_rad += noise.gaussian(self.angle_sigma_rad);
                aim.phi_rad += noise.gaussian(self.angle_sigma_rad);
            }
        }
        for b in &self.angle_blunders {
            // Checked in `new`: the target and station exist and every simulated aim is present.
            if let Some(aim) = run.calibration.targets[b.target].aims[b.station].as_mut() {
                aim.theta_rad += b.theta_rad;
                aim.phi_rad += b.phi_rad;
            }
        }
        run
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_free_aims_pass_through_the_truth() {
        let run = simulate(&SimConfig {
            angle_sigma_rad: 0.0,
            three_stations: true,
            ..SimConfig::default()
        })
        .unwrap();
        for (set, truth) in [
            (&run.calibration, &run.calibration_truth_mm),
            (&run.validation, &run.validation_truth_mm),
        ] {
            for (target, x) in set.targets.iter().zip(truth) {
                for (s, aim) in target.aims.iter().enumerate() {
                    let line =
                        run.truth_poses[s].line_to_first(&run.stations[s].sight_line(aim.unwrap()));
                    assert!(line.distance_to(x) < 1e-9, "{} station {s}", target.name);
                }
            }
        }
    }

    /// `fixtures/ntheo/cmm-left.json`, the sample for `tscal ntheo intrinsics`, is the simulated
    /// CMM data of Table III's left station (default [`CmmConfig`]), every number to 1e-9
    /// relative. Regenerate with `TSCAL_UPDATE_FIXTURES=1 cargo test -p tscal-sim --lib
    /// sample_cmm`.
    #[test]
    fn the_sample_cmm_fixture_is_the_simulation_of_table_3_left() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/ntheo");
        let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
        let station = tscal_ntheo::files::parse_station(
            &read("table3-left.json"),
            &dir.join("table3-left.json"),
        )
        .unwrap()
        .station;
        let fresh = simulate_cmm(&station, "left", &CmmConfig::default());
        if std::env::var_os("TSCAL_UPDATE_FIXTURES").is_some() {
            let text = serde_json::to_string_pretty(&fresh).unwrap() + "\n";
            std::fs::write(dir.join("cmm-left.json"), text).unwrap();
        }
        let stored: CmmFile = serde_json::from_str(&read("cmm-left.json")).unwrap();
        let numbers = |f: &CmmFile| -> Vec<f64> {
            let trace = |t: &[TracePoint]| {
                t.iter()
                    .flat_map(|p| [p.angle_deg, p.x_mm, p.y_mm, p.z_mm])
                    .collect::<Vec<_>>()
            };
            let mut v = trace(&f.vertical_trace);
            v.extend(trace(&f.horizontal_trace));
            v.extend(f.beam_spots.iter().flat_map(|p| [p.x_mm, p.y_mm, p.z_mm]));
            v
        };
        assert_eq!(stored.station, fresh.station);
        let (a, b) = (numbers(&stored), numbers(&fresh));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{x} vs {y}");
        }
    }

    #[test]
    fn random_placements_stay_in_the_volume() {
        let (low, high) = measuring_volume_mm();
        for seed in 0..20 {
            for [a, b] in random_bars_mm(seed) {
                assert!(((a - b).norm() - PAPER_BAR_MM).abs() < 1e-9);
                for x in [a, b] {
                    assert!((0..3).all(|i| (low[i]..=high[i]).contains(&x[i])));
                }
            }
        }
    }

    #[test]
    fn the_validation_points_are_nine_bars_of_900_mm() {
        for pair in TABLE2_TRUTH_MM.chunks(2) {
            let length = (Vector3::from(pair[0]) - Vector3::from(pair[1])).norm();
            assert!((length - PAPER_BAR_MM).abs() < 0.1, "{length}");
        }
    }

    #[test]
    fn the_paper_rotation_is_close_to_its_printed_matrix() {
        let r = paper_right_pose().first_from_station;
        assert!((r.matrix()[(0, 1)] - 0.2241).abs() < 2e-3);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_configurations_are_refused() {
        let bad_sigma = SimConfig {
            angle_sigma_rad: -1.0,
            ..SimConfig::default()
        };
        assert_eq!(simulate(&bad_sigma), Err(SimError::BadSigma(-1.0)));
        let bad_bar = SimConfig {
            gross_errors: vec![GrossError {
                bar: 9,
                offset_mm: 5.0,
            }],
            ..SimConfig::default()
        };
        assert!(matches!(
            simulate(&bad_bar),
            Err(SimError::NoSuchBar { bar: 9, .. })
        ));
    }
}
