//! `tscal demo`: the paper's bench simulated (seeded), calibrated and verified, beside the
//! paper's numbers ([G] Table 1, §4, Figs. 7–8) and the simulation's truth.

use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};

use anyhow::Context;
use tscal_core::camera::Intrinsics;
use tscal_sim::SimConfig;

use crate::report::Provenance;
use crate::report::Report as _;
use crate::report::sensor::{
    InclinometerResiduals, PAPER_FIG7_MEAN_ABS_DEG, PAPER_FIG8_MEAN_ABS_DEG, SpotResiduals,
};
pub use crate::report::sensor_page::PaperLine;
use crate::report::sensor_page::{Correlation, SensorReport, inclinometer_residuals};
use tscal_calibration::calibrate::{Calibration, CalibrationOptions, calibrate};
use tscal_calibration::dataset::{LoadedRun, run_from_dataset};
use tscal_calibration::file::calibration_file;
use tscal_calibration::report::{CalibrationReport, VerificationReport};
use tscal_calibration::truth::{TruthLine, parameter_errors};
use tscal_calibration::verify::verify_variants;
use tscal_dataset::SensorDataset;

/// Simulate the paper's bench (seeded), calibrate, verify, and compare with the paper.
///
/// Simulates the bench of [G] §4 at the paper's noise (208 imaging, 25 inclinometer and 27
/// verification positions; spot 0.164 px, inclinometer 0.0025°, table and station 1″), calibrates
/// it, verifies it, and prints both reports with the paper's Table 1 and Figs. 7–8 figures and the
/// error of every parameter against the simulation's truth, in units of its own σ. With
/// `--report DIR` it also writes the run's HTML report (`DIR/report.html`, self-contained) and
/// its figures as SVG and PNG (see `tscal report sensor --help`).
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Seed of the simulation (the same seed gives the same run on any machine).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the HTML report (`report.html`) and the figures (SVG and PNG) into this
    /// directory (created if needed).
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Replace an existing report and figures in the --report directory. Default: refuse,
    /// before anything is written.
    #[arg(long)]
    pub force: bool,
    /// Print everything as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Everything the demo shows.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DemoReport {
    /// The simulation's seed.
    pub seed: u64,
    /// The calibration report.
    pub calibration: CalibrationReport,
    /// The verification report.
    pub verification: VerificationReport,
    /// This run beside [G].
    pub paper: Vec<PaperLine>,
    /// Every parameter against the truth.
    pub truth: Vec<TruthLine>,
}

/// A demo run: its report and what the HTML page needs beyond it.
#[derive(Debug, Clone)]
pub struct Demo {
    /// The report.
    pub report: DemoReport,
    /// The simulated dataset.
    pub dataset: SensorDataset,
    /// The dataset as the calibration reads it.
    pub loaded: LoadedRun,
    /// The calibration.
    pub calibration: Calibration,
}

/// Runs the command.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let demo = demo(args.seed)?;
    let written = match &args.report {
        Some(dir) => write_report(&demo, dir, args.force)?,
        None => Vec::new(),
    };
    if args.json {
        super::print_json("tscal-demo-report", &demo.report)
    } else {
        print!("{}", demo.report);
        for path in written {
            println!("wrote {}", path.display());
        }
        Ok(())
    }
}

/// Writes the demo's HTML report (`dir/report.html`) and figures into `dir`.
pub fn write_report(demo: &Demo, dir: &Path, force: bool) -> anyhow::Result<Vec<PathBuf>> {
    let provenance = Provenance::now();
    let report = &demo.report;
    let correlation = Correlation::of(&demo.calibration);
    let inclinometer = inclinometer_residuals(&demo.calibration);
    let design = &demo.loaded.run.design;
    let page = SensorReport {
        provenance: &provenance,
        file: None,
        dataset: &demo.dataset,
        calibration: Some(&report.calibration),
        stored_calibration: None,
        correlation: Some(&correlation),
        spot: SpotResiduals {
            residuals: &report.calibration.residuals,
            rms_px: report.calibration.spot_rms_px,
            expected_rms_px: report.calibration.expected_spot_rms_px,
            no_spot: &crate::report::sensor::no_spot(&demo.loaded),
            image_px: (f64::from(design.width_px), f64::from(design.height_px)),
        },
        inclinometer: Some(InclinometerResiduals {
            residuals: &inclinometer,
            rms_axis_deg: report.calibration.inclinometer_rms_axis_deg,
            sigma_deg: demo.loaded.run.accuracy.tilt_sigma_rad.to_degrees(),
        }),
        verification: Some(&report.verification),
        paper: &report.paper,
        truth: &report.truth,
    };
    page.write(Some(dir), Some(&dir.join("report.html")), &[], force)
}

/// Simulates, calibrates and verifies the paper's bench with `seed`.
pub fn demo(seed: u64) -> anyhow::Result<Demo> {
    let simulation =
        tscal_sim::simulate(&SimConfig::default(), seed).context("simulating the bench")?;
    let source = format!("tscal-sim seed {seed}");
    let mut dataset = simulation.dataset;
    dataset.source.get_or_insert_with(|| source.clone());
    let loaded = run_from_dataset(&dataset, Path::new(&source))?;
    let calibration =
        calibrate(&loaded.run, &CalibrationOptions::default()).context("calibrating")?;
    let report = CalibrationReport::new(&calibration, &loaded.run.design, &loaded.skipped);
    let file = calibration_file(&calibration, &source, 0);
    let verification = verify_variants(&file, &loaded.run).context("verifying")?;

    let calibrated = &verification.variants[0];
    let fitted = verification.variants.last().unwrap_or(calibrated);
    let value = |name: &str| {
        report
            .parameters
            .iter()
            .find(|p| p.name == name)
            .map_or(f64::NAN, |p| p.value)
    };
    let mut paper = vec![
        PaperLine {
            quantity: "ax [px]".into(),
            paper: Intrinsics::PAPER_TABLE1.ax,
            this_run: value("ax"),
        },
        PaperLine {
            quantity: "ay [px]".into(),
            paper: Intrinsics::PAPER_TABLE1.ay,
            this_run: value("ay"),
        },
        PaperLine {
            quantity: "u0 [px]".into(),
            paper: Intrinsics::PAPER_TABLE1.u0,
            this_run: value("u0"),
        },
        PaperLine {
            quantity: "v0 [px]".into(),
            paper: Intrinsics::PAPER_TABLE1.v0,
            this_run: value("v0"),
        },
        PaperLine {
            quantity: "k1".into(),
            paper: Intrinsics::PAPER_TABLE1.k1,
            this_run: value("k1"),
        },
        PaperLine {
            quantity: "k2".into(),
            paper: Intrinsics::PAPER_TABLE1.k2,
            this_run: value("k2"),
        },
        PaperLine {
            quantity: "spot residual RMS [px]".into(),
            paper: 0.23,
            this_run: report.spot_rms_px,
        },
        PaperLine {
            quantity: "spot residual RMS [deg]".into(),
            paper: 0.0059,
            this_run: report.spot_rms_deg,
        },
        PaperLine {
            quantity: "inclinometer residual RMS per axis [deg]".into(),
            paper: 0.0025,
            this_run: report.inclinometer_rms_axis_deg,
        },
    ];
    let axes = ["yaw", "pitch", "roll"];
    let calibrated_paper = PAPER_FIG7_MEAN_ABS_DEG;
    let uncalibrated_paper = PAPER_FIG8_MEAN_ABS_DEG;
    for (k, axis) in axes.iter().enumerate() {
        paper.push(PaperLine {
            quantity: format!("calibrated mean|dev| {axis} [deg] (Fig. 7)"),
            paper: calibrated_paper[k],
            this_run: calibrated.mean_abs_deg()[k],
        });
    }
    for (k, axis) in axes.iter().enumerate() {
        paper.push(PaperLine {
            quantity: format!("uncalibrated mean|dev| {axis} [deg] (Fig. 8, link fitted to poses)"),
            paper: uncalibrated_paper[k],
            this_run: fitted.mean_abs_deg()[k],
        });
    }

    let truth = parameter_errors(&calibration, &simulation.truth);
    Ok(Demo {
        report: DemoReport {
            seed,
            calibration: report,
            verification,
            paper,
            truth,
        },
        dataset,
        loaded,
        calibration,
    })
}

impl fmt::Display for DemoReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "tscal demo: the bench of Gao et al. 2017 §4, simulated with seed {}",
            self.seed
        )?;
        writeln!(f)?;
        write!(f, "{}", self.calibration)?;
        writeln!(f)?;
        write!(f, "{}", self.verification)?;
        writeln!(f)?;
        writeln!(f, "Against the paper ([G] Table 1, §4, Figs. 7–8)")?;
        writeln!(f, "  {:<66} {:>12} {:>12}", "", "paper", "this run")?;
        for line in &self.paper {
            writeln!(
                f,
                "  {:<66} {:>12.5} {:>12.5}",
                line.quantity, line.paper, line.this_run
            )?;
        }
        writeln!(
            f,
            "  (single-pose noise floor of mean|dev| at this noise, DESIGN §5: 0.0033°, 0.0017°, 0.0020°)"
        )?;
        writeln!(f)?;
        writeln!(f, "Against the simulation's truth (angles in degrees)")?;
        let mut table = String::new();
        for line in &self.truth {
            let _ = writeln!(
                table,
                "  {:<14} error {:>+12.3e}  σ {:>10.3e}  error/σ {:>+6.2}",
                line.name, line.error, line.sigma, line.error_in_sigma
            );
        }
        write!(f, "{table}")
    }
}
