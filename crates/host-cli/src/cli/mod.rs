//! The `tscal` command line (clap derive): subcommands grouped by instrument.
//!
//! Every command prints a human report by default and a JSON record with `--json`; it returns
//! an error (printed by `main` as one line, exit code 1) when it cannot do its job.

use std::path::Path;

use anyhow::Context;
use clap::{Parser, Subcommand};

use tscal_calibration::dataset::{LoadedRun, run_from_dataset};

pub mod acquire;
pub mod calibrate_sensor;
pub mod calibration_export;
pub mod demo;
pub mod ntheo;
pub mod report;
pub mod simulate_sensor;
pub mod verify_sensor;

/// tscal: calibration and verification of the total-station attitude sensor (Gao et al. 2017)
/// and of the N-theodolite system (Wu et al. 2016).
///
/// Units are in the names of the options (`--distance-m`, `--spot-sigma-px`) and of every field
/// of the files and of the `--json` output; text reports state them beside each figure.
#[derive(Debug, Parser)]
#[command(name = "tscal", version, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// What the drivers and the acquisition log to stderr: every retry, repeat code, time-out,
    /// fault, homing and recovery is a warning or an info line.
    #[arg(long, global = true, value_enum, default_value_t = LogLevel::Warn)]
    pub log_level: LogLevel,
}

/// `--log-level`: the least severe events printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogLevel {
    /// Nothing.
    Off,
    /// Failures that stop a run.
    Error,
    /// Also retries, repeat codes, time-outs and instrument warnings.
    Warn,
    /// Also start-up (identities, scales, homing, face changes), re-locks and recoveries.
    Info,
    /// Also every request's details.
    Debug,
    /// Everything.
    Trace,
}

impl LogLevel {
    fn filter(self) -> tracing_subscriber::filter::LevelFilter {
        use tracing_subscriber::filter::LevelFilter;
        match self {
            LogLevel::Off => LevelFilter::OFF,
            LogLevel::Error => LevelFilter::ERROR,
            LogLevel::Warn => LevelFilter::WARN,
            LogLevel::Info => LevelFilter::INFO,
            LogLevel::Debug => LevelFilter::DEBUG,
            LogLevel::Trace => LevelFilter::TRACE,
        }
    }
}

/// The stderr log layer: events at `level` and more severe, written by `writer`.
pub(crate) fn stderr_log<S, W>(level: LogLevel, writer: W) -> impl tracing_subscriber::Layer<S>
where
    S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
    W: for<'w> tracing_subscriber::fmt::MakeWriter<'w> + 'static,
{
    use tracing_subscriber::Layer;
    tracing_subscriber::fmt::layer()
        .with_writer(writer)
        .with_filter(level.filter())
}

/// The top-level commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a bench run with known truth.
    #[command(subcommand)]
    Simulate(SimulateCommand),
    /// Compute a calibration from a rotary-table run.
    #[command(subcommand)]
    Calibrate(CalibrateCommand),
    /// Verify a calibration against the rotary table.
    #[command(subcommand)]
    Verify(VerifyCommand),
    /// Work with calibration files.
    #[command(subcommand)]
    Calibration(CalibrationCommand),
    /// Write reports and plots.
    #[command(subcommand)]
    Report(ReportCommand),
    /// Simulate the paper's bench (seeded), calibrate, verify, and compare with the paper.
    Demo(demo::DemoArgs),
    /// The N-theodolite system ([W]): intrinsics from CMM data, extrinsics from scale bars,
    /// measurement.
    #[command(subcommand)]
    Ntheo(ntheo::NtheoCommand),
    /// Run the calibration positions on the bench (or the simulated bench), recorded to MCAP.
    Acquire(Box<acquire::AcquireArgs>),
}

// The subcommands' help (short and long) is the doc comment of their argument structs.

/// `tscal simulate …`
#[derive(Debug, Subcommand)]
pub enum SimulateCommand {
    /// Simulate the sensor's rotary-table runs of [G] §4 and write a dataset (and its truth).
    Sensor(Box<simulate_sensor::SimulateSensorArgs>),
    /// The N-theodolite simulation of [W] §V A.
    Ntheo(ntheo::SimulateNtheoArgs),
}

/// `tscal calibrate …`
#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    Sensor(calibrate_sensor::CalibrateSensorArgs),
}

/// `tscal verify …`
#[derive(Debug, Subcommand)]
pub enum VerifyCommand {
    Sensor(verify_sensor::VerifySensorArgs),
}

/// `tscal calibration …`
#[derive(Debug, Subcommand)]
pub enum CalibrationCommand {
    Export(calibration_export::ExportArgs),
}

/// `tscal report …`
#[derive(Debug, Subcommand)]
pub enum ReportCommand {
    Sensor(report::ReportSensorArgs),
    Ntheo(report::ReportNtheoArgs),
}

/// Runs a parsed command line, logging to stderr at its `--log-level`.
pub fn run(cli: &Cli) -> anyhow::Result<()> {
    use tracing_subscriber::layer::SubscriberExt;
    // A second run in one process (tests) keeps the first subscriber: same stderr.
    let _ = tracing::subscriber::set_global_default(
        tracing_subscriber::registry().with(stderr_log(cli.log_level, std::io::stderr)),
    );
    match &cli.command {
        Command::Simulate(SimulateCommand::Sensor(args)) => simulate_sensor::run(args),
        Command::Calibrate(CalibrateCommand::Sensor(args)) => calibrate_sensor::run(args),
        Command::Verify(VerifyCommand::Sensor(args)) => verify_sensor::run(args),
        Command::Calibration(CalibrationCommand::Export(args)) => calibration_export::run(args),
        Command::Report(ReportCommand::Sensor(args)) => report::run(args),
        Command::Report(ReportCommand::Ntheo(args)) => report::run_ntheo(args),
        Command::Demo(args) => demo::run(args),
        Command::Ntheo(cmd) => ntheo::run(cmd),
        Command::Simulate(SimulateCommand::Ntheo(args)) => ntheo::run_simulate(args),
        Command::Acquire(args) => acquire::run(args, cli.log_level),
    }
}

/// Loads and converts a sensor dataset or an acquisition recording (MCAP), naming the file in
/// every error. A recording that is damaged, cut off or stopped before its end is refused
/// with what was read and how to finish it, unless `accept_damaged`; then its intact
/// positions are used and the second value says what was skipped (for the report).
pub(crate) fn load_run(
    path: &Path,
    accept_damaged: bool,
) -> anyhow::Result<(LoadedRun, Option<String>)> {
    let (_, run, shortfall) = load_dataset_and_run(path, accept_damaged)?;
    Ok((run, shortfall))
}

/// [`load_run`], with the dataset it was converted from. Spots given as frames are centroided on
/// the host with the firmware's centroid; a line on stderr says how many frames were unusable.
pub(crate) fn load_dataset_and_run(
    path: &Path,
    accept_damaged: bool,
) -> anyhow::Result<(tscal_dataset::SensorDataset, LoadedRun, Option<String>)> {
    let loaded = tscal_acquire::load_run_file(path);
    let shortfall = match &loaded {
        Ok(loaded) => loaded.shortfall.clone(),
        Err(_) => None,
    };
    if let Some(shortfall) = &shortfall
        && !accept_damaged
    {
        anyhow::bail!(
            "{}: {shortfall}; --accept-damaged uses the positions read",
            path.display()
        );
    }
    let mut dataset = loaded?.dataset;
    let frames = tscal_calibration::frames::centroids_from_frames(&mut dataset, path)?;
    if !frames.unusable.is_empty() {
        eprintln!(
            "{}: {} of {} frame(s) unusable (skipped): first {}: {}",
            path.display(),
            frames.unusable.len(),
            frames.unusable.len() + frames.measured.len(),
            frames.unusable[0].frame,
            frames.unusable[0].reason
        );
    }
    let run = run_from_dataset(&dataset, path)
        .with_context(|| format!("{}: cannot calibrate", path.display()))?;
    Ok((dataset, run, shortfall))
}

/// The `--accept-damaged` note: printed at the top of a text report, on stderr beside a JSON
/// one (which stays one JSON record).
pub(crate) fn note_skipped(path: &Path, skipped: Option<&str>, json: bool) {
    if let Some(skipped) = skipped {
        let note = format!(
            "note: {} is damaged or incomplete, used as it is (--accept-damaged): {skipped}",
            path.display()
        );
        if json {
            eprintln!("{note}");
        } else {
            println!("{note}");
        }
    }
}

/// The version of the `--json` records that do not carry one of their own.
pub(crate) const JSON_VERSION: u32 = 1;

/// Prints `value` as pretty JSON on stdout ([`print_text`]). An object is a record named
/// `format` at version [`JSON_VERSION`], unless it carries its own `format` and `version`
/// (the calibration and verification reports do), so that a program reading it knows what it
/// reads.
pub(crate) fn print_json<T: serde::Serialize>(format: &str, value: &T) -> anyhow::Result<()> {
    let mut value = serde_json::to_value(value).context("writing JSON")?;
    if let Some(record) = value.as_object_mut() {
        record
            .entry("format")
            .or_insert_with(|| format.to_owned().into());
        record
            .entry("version")
            .or_insert_with(|| JSON_VERSION.into());
    }
    let mut text = serde_json::to_string_pretty(&value).context("writing JSON")?;
    text.push('\n');
    print_text(&text)
}

/// Prints `text` on stdout; a closed pipe (`tscal … | head`) is not an error, so that a
/// command whose report comes before its output file still writes the file.
pub(crate) fn print_text(text: &impl std::fmt::Display) -> anyhow::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match write!(stdout, "{text}").and_then(|()| stdout.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("writing to stdout"))
        }
        _ => Ok(()),
    }
}
