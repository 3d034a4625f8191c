//! `tscal ntheo …` and `tscal simulate ntheo`: the N-theodolite system's intrinsic calibration
//! from CMM data, extrinsic calibration from scale-bar aims, measurement, and the paper's
//! simulation. File formats: `docs/ntheo.md`.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde_json::json;

use super::print_json;

use tscal_dataset::ntheo::{ReadingConvention, TRUTH_FORMAT, TruthFile, TruthPoint, VERSION};
use tscal_ntheo::aims::AimSet;
use tscal_ntheo::bundle::{BundleOptions, Calibration, calibrate, first_adjustment};
use tscal_ntheo::circle::CircleCriterion;
use tscal_ntheo::files::{self, AimsData, StationData, SystemData, truth_pose};
use tscal_ntheo::intrinsics::calibrate_intrinsics;
use tscal_ntheo::problem_file::problem_file;
use tscal_ntheo::system::{
    MISS_WARNING_SIGMA, Measurement, MeasuringSystem, PairMiss, SystemStation,
};
use tscal_sim::ntheo::{
    AngleBlunder, CmmConfig, GrossError, SimConfig, calibration_bars_mm, measurement_points,
    random_bars_mm, simulate, simulate_cmm,
};

/// The N-theodolite commands.
#[derive(Debug, clap::Subcommand)]
pub enum NtheoCommand {
    /// Fit a station's three axes to CMM data (bead traces and laser spots; points in mm) and
    /// write a station file with the 18 intrinsics and their covariance.
    Intrinsics {
        /// The CMM data (`tscal-ntheo-cmm` JSON).
        cmm: PathBuf,
        /// Where to write the station file (`tscal-ntheo-station` JSON).
        #[arg(long)]
        out: PathBuf,
        /// Fit the bead circles by minimum zone (smallest maximum distance, as [W] does)
        /// instead of least squares (the default). No σ are then reported, and the station file
        /// has no covariance: the least-squares σ understate the minimum-zone fit's scatter.
        #[arg(long)]
        min_zone: bool,
        /// Replace existing output files. Default: refuse, before anything runs. An output
        /// that is one of the inputs is always refused.
        #[arg(long)]
        force: bool,
        /// Print the report as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Calibrate the stations' poses relative to the first from targets on scale bars (bundle
    /// adjustment with gross-error rejection of bars) and write a system file.
    Calibrate {
        /// The aims (`tscal-ntheo-aims` JSON): every station's table readings at every target,
        /// and the bars. It may also be the last path after `--stations`' files
        /// (`--stations L.json R.json AIMS.json`).
        aims: Option<PathBuf>,
        /// The station files, in the order of the aims file's `stations` (at least two; the
        /// first defines the frame). Each file's `name` must be the aims' station name at its
        /// position: swapped files or one file given twice are refused.
        #[arg(long, num_args = 2.., required = true)]
        stations: Vec<PathBuf>,
        /// Certified bar length in mm, for every bar (overrides the aims file's `length_mm`).
        #[arg(long)]
        bar_mm: Option<f64>,
        /// 1σ of the certified bar length in mm (overrides the aims file).
        #[arg(long)]
        bar_sigma_mm: Option<f64>,
        /// 1σ of a table reading in degrees (overrides the aims file; its default is 0.005°).
        #[arg(long)]
        angle_sigma_deg: Option<f64>,
        /// Reject a bar whose length, predicted by an adjustment without it, is off by more than
        /// this many of its predicted σ ([W] Eq. 14's gross-error step, done one bar at a time).
        #[arg(long, default_value_t = 4.0)]
        reject_sigma: f64,
        /// Reject an aim whose residual, tested against its own predicted spread, is beyond
        /// this many σ (a target seen by two stations is then left out whole).
        #[arg(long, default_value_t = 4.0)]
        reject_aim_sigma: f64,
        /// Reject by an absolute threshold in mm instead of `--reject-sigma`.
        #[arg(long)]
        reject_mm: Option<f64>,
        /// Fewest bars that must remain after rejection.
        #[arg(long, default_value_t = 1)]
        min_bars: usize,
        /// The largest variance factor (χ²/dof of the residuals in units of the angle σ) that
        /// is still a result; above it the command fails with BAD FIT (the aims do not fit the
        /// stations, or the angle σ is far too small).
        #[arg(long, default_value_t = tscal_ntheo::bundle::DEFAULT_MAX_VARIANCE_FACTOR)]
        max_variance_factor: f64,
        /// Where to write the system file (`tscal-ntheo-system` JSON).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the first bundle adjustment (every aim and bar, from the closed-form
        /// start) as a least-squares problem with the tool's solution, for external solvers
        /// (`tscal-ntheo-bundle-problem` JSON; `bench/`).
        #[arg(long)]
        write_problem: Option<PathBuf>,
        /// Replace existing output files. Default: refuse, before anything runs. An output
        /// that is one of the inputs is always refused.
        #[arg(long)]
        force: bool,
        /// Print the report as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Triangulate targets with a calibrated system: coordinates in the first station's frame
    /// (mm) with 1σ ellipsoid and the miss distance with its predicted σ (a warning when misses
    /// are far beyond it), the lengths of the file's bars with σ, and the file's corrections.
    Measure {
        /// The angles (`tscal-ntheo-aims` JSON; bars are lengths to report, `length_mm` their
        /// nominal value).
        angles: PathBuf,
        /// The system file (`tscal-ntheo-system` JSON).
        #[arg(long)]
        system: PathBuf,
        /// Print the report as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// `tscal simulate ntheo`: the simulation of [W] §V A.
#[derive(Debug, clap::Args)]
pub struct SimulateNtheoArgs {
    /// Directory to write the station, aims and truth files into (created if missing).
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Replace existing files in the directory. Default: refuse, before anything runs.
    #[arg(long)]
    pub force: bool,
    /// 1σ of every table angle, degrees. The default, 0.7″, is the noise [W]'s Table II is
    /// consistent with; the paper's stated table accuracy is 0.005.
    #[arg(long, default_value_t = tscal_ntheo::paper::TABLE2_ANGLE_SIGMA_RAD.to_degrees())]
    pub sigma_deg: f64,
    /// 1σ of the bars' certified length, mm.
    #[arg(long, default_value_t = 0.001)]
    pub bar_sigma_mm: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Add a third station watching the same targets.
    #[arg(long)]
    pub three_stations: bool,
    /// A gross aiming error: both stations aim at a point this many mm beyond the first end of
    /// calibration bar `--gross-bar`, along the bar.
    #[arg(long)]
    pub gross_mm: Option<f64>,
    /// The calibration bar (0–3) that gets the gross error.
    #[arg(long, default_value_t = 0)]
    pub gross_bar: usize,
    /// A single-angle blunder: add this many degrees to one station's horizontal reading of
    /// calibration target `--blunder-target` (0–7), by station `--blunder-station`.
    #[arg(long)]
    pub blunder_deg: Option<f64>,
    /// The calibration target (0–7: bar · 2 + end) whose aim gets the blunder.
    #[arg(long, default_value_t = 0)]
    pub blunder_target: usize,
    /// The station (0 = left) whose aim gets the blunder.
    #[arg(long, default_value_t = 0)]
    pub blunder_station: usize,
    /// Place the four calibration bars at random in the measuring volume (seeded by this)
    /// instead of the fixed placements.
    #[arg(long)]
    pub random_bars: Option<u64>,
    /// Also write `measure-aims.json`: this many points uniform in the measuring volume, with
    /// noisy aims and a length between each consecutive pair (for `ntheo measure` at scale).
    #[arg(long)]
    pub measure_points: Option<usize>,
    /// Print a JSON summary (`{out_dir, files, stations, calibration_targets,
    /// validation_targets}`) instead of the human one.
    #[arg(long)]
    pub json: bool,
}

/// Runs an N-theodolite command.
pub fn run(cmd: &NtheoCommand) -> anyhow::Result<()> {
    match cmd {
        NtheoCommand::Intrinsics {
            cmm,
            out,
            min_zone,
            force,
            json,
        } => {
            let _outputs = crate::output::Outputs::claim(&[out], &[cmm], *force)?;
            run_intrinsics(cmm, out, *min_zone, *json)
        }
        NtheoCommand::Calibrate {
            aims,
            stations,
            bar_mm,
            bar_sigma_mm,
            angle_sigma_deg,
            reject_sigma,
            reject_aim_sigma,
            reject_mm,
            min_bars,
            max_variance_factor,
            out,
            write_problem,
            force,
            json,
        } => {
            let (aims, stations) = aims_and_stations(aims.as_deref(), stations)?;
            let outputs: Vec<&Path> = out
                .iter()
                .chain(write_problem)
                .map(PathBuf::as_path)
                .collect();
            let inputs: Vec<&Path> = std::iter::once(aims.as_path())
                .chain(stations.iter().map(PathBuf::as_path))
                .collect();
            let _outputs = crate::output::Outputs::claim(&outputs, &inputs, *force)?;
            let options = CalibrateArgs {
                bar_mm: *bar_mm,
                bar_sigma_mm: *bar_sigma_mm,
                angle_sigma_deg: *angle_sigma_deg,
                reject_sigma: *reject_sigma,
                reject_aim_sigma: *reject_aim_sigma,
                reject_mm: *reject_mm,
                min_bars: *min_bars,
                max_variance_factor: *max_variance_factor,
            };
            let outputs = CalibrateOutputs {
                system: out.as_deref(),
                problem: write_problem.as_deref(),
                json: *json,
            };
            run_calibrate(&aims, stations, &options, &outputs)
        }
        NtheoCommand::Measure {
            angles,
            system,
            json,
        } => run_measure(angles, system, *json),
    }
}

/// The aims file and the station files: AIMS given on its own, or as the last path after
/// `--stations` (as the usage line reads).
fn aims_and_stations<'a>(
    aims: Option<&Path>,
    stations: &'a [PathBuf],
) -> anyhow::Result<(PathBuf, &'a [PathBuf])> {
    match (aims, stations) {
        (Some(aims), _) => Ok((aims.to_owned(), stations)),
        (None, [rest @ .., last]) if rest.len() >= 2 => Ok((last.clone(), rest)),
        (None, _) => bail!(
            "no AIMS file: give it before --stations, or as the last path after the station \
             files (--stations L.json R.json AIMS.json)"
        ),
    }
}

fn read(path: &Path) -> anyhow::Result<String> {
    fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    crate::output::write(path, text.as_bytes())
}

fn run_intrinsics(cmm: &Path, out: &Path, min_zone: bool, json: bool) -> anyhow::Result<()> {
    let data = files::parse_cmm(&read(cmm)?, cmm)?;
    let criterion = if min_zone {
        CircleCriterion::MinimumZone
    } else {
        CircleCriterion::LeastSquares
    };
    let (station, report) = calibrate_intrinsics(&data, criterion)
        .with_context(|| format!("fitting {}", cmm.display()))?;
    write(out, &files::write_station(&station))?;
    let sigma = |c: &nalgebra::Matrix3<f64>| [0, 1, 2].map(|i| c[(i, i)].max(0.0).sqrt());
    let axes = [
        ("vertical", &report.vertical),
        ("horizontal", &report.horizontal),
    ];
    if json {
        let mut value = json!({ "station": station.name, "out": out.display().to_string() });
        for (name, fit) in axes {
            let c = fit.covariance.as_ref();
            value[name] = json!({
                "point_mm": fit.circle.centre_mm.as_slice(),
                "point_sigma_mm": c.map(|c| sigma(&c.centre_mm2)),
                "direction": fit.circle.normal.as_slice(),
                "direction_sigma": c.map(|c| sigma(&c.normal)),
                "radius_mm": fit.circle.radius_mm,
                "radius_sigma_mm": c.map(|c| c.radius_sigma_mm),
                "rms_mm": fit.rms_mm,
                "max_mm": fit.max_mm,
            });
        }
        let c = &report.sight.covariance;
        value["sight"] = json!({
            "point_mm": report.sight.line.point_mm.as_slice(),
            "point_sigma_mm": ([0, 1, 2].map(|i| c[(i, i)].max(0.0).sqrt())),
            "direction": report.sight.line.direction.as_slice(),
            "direction_sigma": ([3, 4, 5].map(|i| c[(i, i)].max(0.0).sqrt())),
            "rms_mm": report.sight.rms_mm,
        });
        return print_json("tscal-ntheo-intrinsics-report", &value);
    }
    println!("station {} -> {}", station.name, out.display());
    for (name, fit) in axes {
        let p = fit.circle.centre_mm;
        let d = fit.circle.normal;
        let (sp, sd) = match &fit.covariance {
            Some(c) => {
                let (sp, sd) = (sigma(&c.centre_mm2), sigma(&c.normal));
                (
                    format!(" ± ({:.4}, {:.4}, {:.4})", sp[0], sp[1], sp[2]),
                    format!(" ± ({:.1e}, {:.1e}, {:.1e})", sd[0], sd[1], sd[2]),
                )
            }
            None => (String::new(), " (no σ: minimum zone)".to_owned()),
        };
        println!(
            "{name:>10} axis: point ({:.4}, {:.4}, {:.4}) mm{sp}; direction ({:.6}, {:.6}, \
             {:.6}){sd}; radius {:.4} mm; rms {:.4} mm, max {:.4} mm",
            p.x, p.y, p.z, d.x, d.y, d.z, fit.circle.radius_mm, fit.rms_mm, fit.max_mm
        );
    }
    let l = &report.sight.line;
    println!(
        "{:>10} axis: point ({:.4}, {:.4}, {:.4}) mm; direction ({:.6}, {:.6}, {:.6}); rms {:.4} mm",
        "sight",
        l.point_mm.x,
        l.point_mm.y,
        l.point_mm.z,
        l.direction.x,
        l.direction.y,
        l.direction.z,
        report.sight.rms_mm
    );
    Ok(())
}

/// The calibration's overrides.
#[derive(Debug, Clone, Copy)]
struct CalibrateArgs {
    bar_mm: Option<f64>,
    bar_sigma_mm: Option<f64>,
    angle_sigma_deg: Option<f64>,
    reject_sigma: f64,
    reject_aim_sigma: f64,
    reject_mm: Option<f64>,
    min_bars: usize,
    max_variance_factor: f64,
}

fn read_stations(paths: &[PathBuf]) -> anyhow::Result<Vec<StationData>> {
    paths
        .iter()
        .map(|p| Ok(files::parse_station(&read(p)?, p)?))
        .collect()
}

/// Where the calibration's results go.
#[derive(Debug, Clone, Copy)]
struct CalibrateOutputs<'a> {
    system: Option<&'a Path>,
    problem: Option<&'a Path>,
    json: bool,
}

fn run_calibrate(
    aims_path: &Path,
    station_paths: &[PathBuf],
    args: &CalibrateArgs,
    outputs: &CalibrateOutputs<'_>,
) -> anyhow::Result<()> {
    let mut aims = files::parse_aims(&read(aims_path)?, aims_path)?;
    let stations = read_stations(station_paths)?;
    let names: Vec<&str> = stations.iter().map(|s| s.name.as_str()).collect();
    files::match_stations(&aims.stations, &names).with_context(|| {
        format!(
            "the station files ({}) do not match {}",
            paths_list(station_paths),
            aims_path.display()
        )
    })?;
    override_bars(&mut aims, args)?;
    let conventions: Vec<ReadingConvention> = stations.iter().map(|s| s.readings).collect();
    let set = aims.to_aim_set(&conventions)?;
    let options = BundleOptions::default()
        .with_angle_sigma_rad(aims.angle_sigma_rad)
        .with_reject_sigma(args.reject_sigma)
        .with_reject_aim_sigma(args.reject_aim_sigma)
        .with_reject_mm(args.reject_mm)
        .with_min_bars(args.min_bars)
        .with_max_variance_factor(args.max_variance_factor);
    let intrinsics: Vec<_> = stations.iter().map(|s| s.station).collect();
    let calibration = calibrate(&intrinsics, &set, &options)?;
    let system = system_of(&stations, &calibration, aims.angle_sigma_rad);
    if let Some(out) = outputs.system {
        write(out, &files::write_system(&system))?;
    }
    if let Some(path) = outputs.problem {
        let adjustment = first_adjustment(&intrinsics, &set, &options)?;
        let solution = adjustment.solve(&options.lm)?;
        let problem = problem_file(&adjustment, &solution);
        write(path, &serde_json::to_string_pretty(&problem)?)?;
    }
    report_calibration(&aims, &set, &calibration, outputs)
}

fn paths_list(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Where the system went, in words.
fn system_destination(out: Option<&Path>) -> String {
    match out {
        Some(path) => format!("system written to {}", path.display()),
        None => "system not written (no --out given): this report is the only result".to_owned(),
    }
}

fn override_bars(aims: &mut AimsData, args: &CalibrateArgs) -> anyhow::Result<()> {
    if let Some(sigma) = args.angle_sigma_deg {
        if !(sigma > 0.0 && sigma.is_finite()) {
            bail!("--angle-sigma-deg {sigma} must be positive");
        }
        aims.angle_sigma_rad = sigma.to_radians();
    }
    for bar in &mut aims.bars {
        if let Some(l) = args.bar_mm {
            if !(l > 0.0 && l.is_finite()) {
                bail!("--bar-mm {l} is not a length");
            }
            bar.length_mm = Some(l);
        }
        if let Some(s) = args.bar_sigma_mm {
            if !(s > 0.0 && s.is_finite()) {
                bail!("--bar-sigma-mm {s} must be positive");
            }
            bar.sigma_mm = s;
        }
    }
    Ok(())
}

fn system_of(
    stations: &[StationData],
    calibration: &Calibration,
    angle_sigma_rad: f64,
) -> SystemData {
    SystemData {
        system: MeasuringSystem {
            stations: stations
                .iter()
                .zip(&calibration.poses)
                .map(|(s, pose)| SystemStation {
                    name: s.name.clone(),
                    station: s.station,
                    intrinsics_covariance: s.covariance,
                    pose: *pose,
                })
                .collect(),
            pose_covariance: Some(calibration.joint_pose_covariance.clone()),
            angle_sigma_rad,
        },
        readings: stations.iter().map(|s| s.readings).collect(),
    }
}

fn report_calibration(
    aims: &AimsData,
    set: &AimSet,
    calibration: &Calibration,
    outputs: &CalibrateOutputs<'_>,
) -> anyhow::Result<()> {
    let json = outputs.json;
    let name = |k: usize| set.targets[k].name.clone();
    let poses: Vec<serde_json::Value> = calibration
        .poses
        .iter()
        .zip(&calibration.pose_covariances)
        .zip(&aims.stations)
        .map(|((pose, cov), station)| {
            let m = pose.first_from_station.matrix();
            json!({
                "station": station,
                "rotation_first_from_station": ([0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))),
                "rotation_sigma_rad": ([0, 1, 2].map(|i| cov[(i, i)].max(0.0).sqrt())),
                "translation_mm": pose.translation_mm.as_slice(),
                "translation_sigma_mm": ([3, 4, 5].map(|i| cov[(i, i)].max(0.0).sqrt())),
            })
        })
        .collect();
    let targets: Vec<serde_json::Value> = calibration
        .targets
        .iter()
        .enumerate()
        .map(|(k, t)| {
            json!({
                "name": name(k),
                "x_mm": t.point_mm.as_slice(),
                "sigma_mm": ([0, 1, 2].map(|i| t.covariance_mm2[(i, i)].max(0.0).sqrt())),
                "miss_mm": t.miss_mm,
                "distances_mm": t.distances_mm,
                "rejected": t.rejected,
            })
        })
        .collect();
    let bars: Vec<serde_json::Value> = calibration
        .bars
        .iter()
        .map(|b| {
            let ends = set.bars[b.index].ends;
            json!({
                "ends": [name(ends[0]), name(ends[1])],
                "certified_mm": b.certified_mm,
                "length_mm": b.length_mm,
                "error_mm": b.error_mm,
                "sigma_mm": b.sigma_mm,
                "screening_error_mm": b.screening_error_mm,
                "screening_sigma_mm": b.screening_sigma_mm,
                "rejected": b.rejected,
            })
        })
        .collect();
    let station_name = |s: Option<usize>| s.map(|s| aims.stations[s].clone());
    let rejected_aims: Vec<serde_json::Value> = calibration
        .rejected_aims
        .iter()
        .map(|a| {
            json!({
                "target": name(a.target),
                "station": station_name(a.station),
                "chi2": a.chi2,
                "dof": a.dof,
                "critical": a.critical,
                "residual_deg": a.residual_rad.map(f64::to_degrees),
            })
        })
        .collect();
    if json {
        return print_json(
            "tscal-ntheo-calibration-report",
            &json!({
                "poses": poses,
                "targets": targets,
                "bars": bars,
                "rejected_aims": rejected_aims,
                "variance_factor": calibration.variance_factor,
                "rms_angle_deg": calibration.rms_angle_rad.to_degrees(),
                "iterations": calibration.iterations,
                "system_file": outputs.system.map(|p| p.display().to_string()),
            }),
        );
    }
    for (pose, (cov, station)) in calibration
        .poses
        .iter()
        .zip(calibration.pose_covariances.iter().zip(&aims.stations))
        .skip(1)
    {
        let m = pose.first_from_station.matrix();
        println!("{} -> {} (first_from_station):", station, aims.stations[0]);
        for i in 0..3 {
            println!(
                "  R [{:>11.8} {:>11.8} {:>11.8}]   T {:>12.4} mm ± {:.4}",
                m[(i, 0)],
                m[(i, 1)],
                m[(i, 2)],
                pose.translation_mm[i],
                cov[(3 + i, 3 + i)].max(0.0).sqrt()
            );
        }
        println!(
            "  rotation σ (about x, y, z of the first frame): {:.2e} {:.2e} {:.2e} rad",
            cov[(0, 0)].max(0.0).sqrt(),
            cov[(1, 1)].max(0.0).sqrt(),
            cov[(2, 2)].max(0.0).sqrt()
        );
    }
    println!("targets (first station's frame):");
    for (k, t) in calibration.targets.iter().enumerate() {
        println!(
            "  {:>8} ({:>10.4}, {:>10.4}, {:>10.4}) mm   miss {:.4} mm{}",
            name(k),
            t.point_mm.x,
            t.point_mm.y,
            t.point_mm.z,
            t.miss_mm,
            if t.rejected { "  REJECTED" } else { "" }
        );
    }
    for a in &calibration.rejected_aims {
        let by = match a.station {
            Some(s) => format!("station {}'s aim", aims.stations[s]),
            None => "both aims (two stations: the faulty one cannot be told)".to_owned(),
        };
        println!(
            "rejected: target {}, {by}: χ² {:.1} > {:.1} ({} dof), angle corrections ({:+.4}°, {:+.4}°)",
            name(a.target),
            a.chi2,
            a.critical,
            a.dof,
            a.residual_rad[0].to_degrees(),
            a.residual_rad[1].to_degrees()
        );
    }
    println!("bars:");
    for b in &calibration.bars {
        let ends = set.bars[b.index].ends;
        println!(
            "  {:>8}–{:<8} {:.4} mm (certified {:.4}): error {:+.4} ± {:.4} mm, left out {}{}",
            name(ends[0]),
            name(ends[1]),
            b.length_mm,
            b.certified_mm,
            b.error_mm,
            b.sigma_mm,
            match (b.screening_error_mm, b.screening_sigma_mm) {
                (Some(e), Some(s)) => format!("{e:+.4} ± {s:.4} mm"),
                _ => "not screened".to_owned(),
            },
            if b.rejected { "  REJECTED" } else { "" }
        );
    }
    println!(
        "variance factor {:.3}, rms angle correction {:.5}°, {} iterations",
        calibration.variance_factor,
        calibration.rms_angle_rad.to_degrees(),
        calibration.iterations
    );
    println!("{}", system_destination(outputs.system));
    Ok(())
}

/// An angles file measured with a system file.
pub(crate) struct Measured {
    /// The angles file.
    pub aims: AimsData,
    /// The system file.
    pub system: SystemData,
    /// Every target of the angles file, triangulated, and each of its bars' lengths.
    pub measurement: Measurement,
}

/// Reads `angles` and `system_path` (their station names must match) and measures every
/// target and bar of the angles file.
pub(crate) fn measure_files(angles: &Path, system_path: &Path) -> anyhow::Result<Measured> {
    let aims = files::parse_aims(&read(angles)?, angles)?;
    let system = files::parse_system(&read(system_path)?, system_path)?;
    let names: Vec<&str> = system
        .system
        .stations
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    files::match_stations(&aims.stations, &names).with_context(|| {
        format!(
            "the stations of {} do not match {}",
            system_path.display(),
            angles.display()
        )
    })?;
    let targets = aims.to_targets(&system.readings);
    let pairs: Vec<[usize; 2]> = aims.bars.iter().map(|b| b.ends).collect();
    let measurement = system.system.measure(&targets, &pairs)?;
    Ok(Measured {
        aims,
        system,
        measurement,
    })
}

fn run_measure(angles: &Path, system_path: &Path, json: bool) -> anyhow::Result<()> {
    let Measured {
        aims,
        system,
        measurement: measured,
    } = measure_files(angles, system_path)?;
    let names: Vec<&str> = system
        .system
        .stations
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    let target_name = |k: usize| aims.targets[k].0.as_str();
    let station_name = |s: usize| aims.stations[s].as_str();
    let corrections: Vec<String> = aims
        .corrections
        .iter()
        .map(|c| {
            format!(
                "point {}, station {}, {} reading: printed {}°, used {}° ({})",
                target_name(c.target),
                station_name(c.station),
                if c.vertical { "vertical" } else { "horizontal" },
                c.printed_deg,
                c.used_deg,
                c.why
            )
        })
        .collect();
    let far: Vec<(usize, &PairMiss)> = measured
        .points
        .iter()
        .enumerate()
        .filter_map(|(k, p)| p.worst_miss().map(|m| (k, m)))
        .filter(|(_, m)| m.ratio() > MISS_WARNING_SIGMA)
        .collect();
    let warning = far
        .iter()
        .max_by(|a, b| a.1.ratio().total_cmp(&b.1.ratio()))
        .map(|(k, m)| {
            format!(
                "{} of {} points miss by more than {MISS_WARNING_SIGMA}σ of their predicted miss \
                 (worst: point {}, {:.3} mm = {:.0}σ between {} and {}): the system's intrinsics, \
                 poses or reading conventions do not describe these angles",
                far.len(),
                measured.points.len(),
                target_name(*k),
                m.miss_mm,
                m.ratio(),
                station_name(m.stations[0]),
                station_name(m.stations[1])
            )
        });
    if json {
        let pts: Vec<_> = measured
            .points
            .iter()
            .enumerate()
            .map(|(k, p)| {
                json!({
                    "name": target_name(k),
                    "x_mm": p.intersection.point_mm.as_slice(),
                    "miss_mm": p.intersection.miss_mm,
                    "sigma_mm": ([0, 1, 2].map(|i| p.covariance_mm2[(i, i)].max(0.0).sqrt())),
                    "covariance_mm2": ([0, 1, 2].map(|i| [0, 1, 2].map(|j| p.covariance_mm2[(i, j)]))),
                    "ellipsoid_semi_axes_mm": p.ellipsoid.semi_axes_mm,
                    "ellipsoid_axes": (p.ellipsoid.axes.map(|a| [a.x, a.y, a.z])),
                    "misses": p.misses.iter().map(|m| json!({
                        "stations": [station_name(m.stations[0]), station_name(m.stations[1])],
                        "miss_mm": m.miss_mm,
                        "sigma_mm": m.sigma_mm,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        let ls: Vec<_> = measured
            .lengths
            .iter()
            .zip(&aims.bars)
            .map(|(l, bar)| {
                json!({
                    "ends": (bar.ends.map(|k| target_name(k).to_owned())),
                    "length_mm": l.length_mm,
                    "sigma_mm": l.sigma_mm,
                    "nominal_mm": bar.length_mm,
                    "deviation_mm": bar.length_mm.map(|n| l.length_mm - n),
                    "reference_mm": bar.reference_mm,
                    "minus_reference_mm": bar.reference_mm.map(|r| l.length_mm - r),
                })
            })
            .collect();
        return print_json(
            "tscal-ntheo-measurement",
            &json!({
                "points": pts,
                "lengths": ls,
                "corrections": corrections,
                "warning": warning,
            }),
        );
    }
    for c in &corrections {
        println!("corrected: {c}");
    }
    println!("points ({}'s frame, mm):", names[0]);
    for (k, p) in measured.points.iter().enumerate() {
        let x = p.intersection.point_mm;
        let e = p.ellipsoid.semi_axes_mm;
        let miss = p.worst_miss().map_or(String::new(), |m| {
            format!("  (σ {:.4}, {:.0}σ)", m.sigma_mm, m.ratio())
        });
        println!(
            "  {:>8} ({:>10.4}, {:>10.4}, {:>10.4})  miss {:.4}{miss}  1σ ellipsoid {:.4} × {:.4} × {:.4}",
            target_name(k),
            x.x,
            x.y,
            x.z,
            p.intersection.miss_mm,
            e[0],
            e[1],
            e[2]
        );
    }
    if !measured.lengths.is_empty() {
        println!("lengths (mm):");
    }
    for (l, bar) in measured.lengths.iter().zip(&aims.bars) {
        let mut dev = bar.length_mm.map_or(String::new(), |n| {
            format!("  nominal {n:.3}, deviation {:+.3}", l.length_mm - n)
        });
        if let Some(r) = bar.reference_mm {
            dev.push_str(&format!("  reference {r:.3} ({:+.3})", l.length_mm - r));
        }
        println!(
            "  {:>8}–{:<8} {:.3} ± {:.3}{dev}",
            target_name(bar.ends[0]),
            target_name(bar.ends[1]),
            l.length_mm,
            l.sigma_mm
        );
    }
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// Runs `tscal simulate ntheo`: writes `left.json`, `right.json` (and `third.json`), their CMM
/// data `cmm-left.json`, … (for `ntheo intrinsics`), `calibration-aims.json`,
/// `validation-aims.json`, `truth.json` and, with `--measure-points`, `measure-aims.json`
/// into the output directory.
pub fn run_simulate(args: &SimulateNtheoArgs) -> anyhow::Result<()> {
    if !(args.sigma_deg >= 0.0 && args.sigma_deg.is_finite()) {
        bail!(
            "--sigma-deg {} must be a non-negative number",
            args.sigma_deg
        );
    }
    let config = SimConfig {
        angle_sigma_rad: args.sigma_deg.to_radians(),
        bar_sigma_mm: args.bar_sigma_mm,
        seed: args.seed,
        three_stations: args.three_stations,
        gross_errors: args
            .gross_mm
            .map(|g| GrossError {
                bar: args.gross_bar,
                offset_mm: g,
            })
            .into_iter()
            .collect(),
        angle_blunders: args
            .blunder_deg
            .map(|deg| AngleBlunder {
                target: args.blunder_target,
                station: args.blunder_station,
                theta_rad: deg.to_radians(),
                phi_rad: 0.0,
            })
            .into_iter()
            .collect(),
        calibration_bars_mm: match args.random_bars {
            Some(seed) => random_bars_mm(seed),
            None => calibration_bars_mm().to_vec(),
        },
    };
    fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("creating {}", args.out_dir.display()))?;
    let station_count = if args.three_stations { 3 } else { 2 };
    let names: Vec<String> = ["left", "right", "third"]
        .iter()
        .take(station_count)
        .map(|s| (*s).to_owned())
        .collect();
    let files: Vec<String> = names
        .iter()
        .flat_map(|name| [format!("{name}.json"), format!("cmm-{name}.json")])
        .chain(
            [
                "calibration-aims.json",
                "validation-aims.json",
                "truth.json",
            ]
            .map(String::from),
        )
        .chain(args.measure_points.map(|_| "measure-aims.json".to_owned()))
        .collect();
    let paths: Vec<PathBuf> = files.iter().map(|f| args.out_dir.join(f)).collect();
    let outputs: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    let _outputs = crate::output::Outputs::claim(&outputs, &[], args.force)?;
    let run = simulate(&config)?;
    for (name, station) in names.iter().zip(&run.stations) {
        let data = StationData {
            name: name.clone(),
            station: *station,
            covariance: None,
            readings: ReadingConvention::default(),
        };
        write(
            &args.out_dir.join(format!("{name}.json")),
            &files::write_station(&data),
        )?;
    }
    for (k, (name, station)) in names.iter().zip(&run.stations).enumerate() {
        let cmm = simulate_cmm(
            station,
            name,
            &CmmConfig {
                seed: args.seed.wrapping_add(k as u64),
                ..CmmConfig::default()
            },
        );
        write(
            &args.out_dir.join(format!("cmm-{name}.json")),
            &serde_json::to_string_pretty(&cmm)?,
        )?;
    }
    let sigma = config.angle_sigma_rad;
    write(
        &args.out_dir.join("calibration-aims.json"),
        &files::write_aims(&names, sigma, &run.calibration),
    )?;
    if let Some(count) = args.measure_points {
        let set = measurement_points(&run, count, args.seed, sigma)?;
        write(
            &args.out_dir.join("measure-aims.json"),
            &files::write_aims(&names, sigma, &set),
        )?;
    }
    write(
        &args.out_dir.join("validation-aims.json"),
        &files::write_aims(&names, sigma, &run.validation),
    )?;
    let truth = TruthFile {
        format: TRUTH_FORMAT.to_owned(),
        version: VERSION,
        angle_sigma_deg: args.sigma_deg,
        seed: args.seed,
        poses: names
            .iter()
            .zip(&run.truth_poses)
            .map(|(n, p)| truth_pose(n, p))
            .collect(),
        points: run
            .calibration
            .targets
            .iter()
            .zip(&run.calibration_truth_mm)
            .chain(run.validation.targets.iter().zip(&run.validation_truth_mm))
            .map(|(t, x)| TruthPoint {
                name: t.name.clone(),
                x_mm: (*x).into(),
            })
            .collect(),
    };
    write(
        &args.out_dir.join("truth.json"),
        &serde_json::to_string_pretty(&truth)?,
    )?;
    if args.json {
        return super::print_json(
            "tscal-ntheo-simulation",
            &serde_json::json!({
                "out_dir": args.out_dir.display().to_string(),
                "files": files,
                "stations": run.stations.len(),
                "calibration_targets": run.calibration.targets.len(),
                "validation_targets": run.validation.targets.len(),
            }),
        );
    }
    println!(
        "wrote {} stations, {} calibration and {} validation targets to {}",
        run.stations.len(),
        run.calibration.targets.len(),
        run.validation.targets.len(),
        args.out_dir.display()
    );
    Ok(())
}
