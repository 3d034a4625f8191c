//! `tscal acquire`: run the calibration positions on the bench (or on the simulated bench)
//! and record them to MCAP.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::flag;
use tracing_subscriber::layer::SubscriberExt;

use tscal_acquire::config::{Faces, PortNames};
use tscal_acquire::log::LogQueue;
use tscal_acquire::sequencer::{Outcome, PositionSummary, Progress};
use tscal_acquire::simulated::Quirks;
use tscal_acquire::{
    InstrumentsConfig, Plan, Recovered, Target, VersionedFile, read_recording, record, simulated,
};
use tscal_drivers::table::zaber::{HomingPolicy, ZaberAxisInfo};

use super::LogLevel;

/// `tscal acquire` options.
#[derive(Debug, Args)]
#[command(
    after_help = "Progress: positions done of the plan, time elapsed and estimated time \
left, and on the line below the last position's sample spread — the 1σ of its station Hz, \
spot centroid and inclinometer samples about their own mean (the readings' residuals; no model \
is fitted during the run), with the station's re-locks.

Start-up: the station is turned into face I (or, with --faces two-faces, every position is \
measured in both faces and reduced to face I, which cancels collimation and index errors); a \
Zaber table reports its identity and scale, and unreferenced axes are homed (--no-home: refused). \
Every retry, repeat code, time-out, homing and recovery goes to stderr at --log-level and, from \
info up, into the recording's /log channel (foxglove.Log).

Stopping: Ctrl-C, SIGTERM or SIGHUP finishes the position in progress, writes the file's \
summary and footer, and exits with 130, 143 or 129; a second one stops at once (the file is \
then readable up to the last position). `--resume RUN.mcap` continues it.

Existing recordings are never replaced silently: --out naming an existing file is refused \
unless --resume (continue it) or --force (start over; the old file is kept as RUN.mcap.~1~, \
.~2~, …). Two runs onto one file: the second stops at once, naming the first."
)]
pub struct AcquireArgs {
    /// The plan file (`tscal-acquire-plan`); default: the paper's 208 + 25 + 27 positions.
    /// With --resume the recording's own plan is used; a --plan given too must be the same.
    #[arg(long)]
    pub plan: Option<PathBuf>,
    /// The recording to write. Refused if it exists, unless --force.
    #[arg(long, required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Continue an interrupted, stopped or damaged recording: its intact positions are kept
    /// and the rest measured (repaired in place unless --out names another file). Refused if
    /// the bench differs from the recording's (station model and serial number, instrument
    /// dialects and baud rates, simulation seed), saying what differs.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Start over on an existing --out: the old file is kept as a numbered backup
    /// (`RUN.mcap.~1~`, then `.~2~`, …), never deleted.
    #[arg(long)]
    pub force: bool,
    /// The instruments configuration (`tscal-instruments`: dialects, baud rates, timeouts,
    /// axis addresses, register map; docs/acquisition.md). Default: GeoCOM at 19200 baud, Zaber
    /// ASCII at 115200, Modbus RTU at 9600, the sensor at 115200 (with --simulated: the
    /// simulated bench's, fast timeouts).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Use the simulator's virtual instruments over pty pairs instead of serial ports.
    #[arg(long)]
    pub simulated: bool,
    /// With --simulated: make the virtual instruments behave as real ones do, all at once — a
    /// station that prints decimals, answers 5 % of its measurements with a repeat code
    /// (1292/1293), starts in face II and has 10″ collimation and index errors; a table that
    /// powers up unreferenced at another resolution than configured (the inclinometer line is
    /// 8E1 in any case).
    #[arg(long, requires = "simulated")]
    pub every_quirk: bool,
    /// Which faces to measure every position in (overrides the configuration's `faces`):
    /// face-one, or two-faces (face I and face II reduced to face I and averaged).
    #[arg(long, value_enum)]
    pub faces: Option<FacesArg>,
    /// Refuse to start when a Zaber axis is not referenced (flag WR or WH) instead of homing
    /// it — e.g. when homing would sweep the mounted sensor through its cables.
    #[arg(long)]
    pub no_home: bool,
    /// Print a JSON summary of the run on stdout instead of the human one.
    #[arg(long)]
    pub json: bool,
    /// The simulator's seed (with --simulated).
    #[arg(long, default_value_t = 0, requires = "simulated")]
    pub seed: u64,
    /// The total station's port.
    #[arg(long, required_unless_present = "simulated")]
    pub station: Option<String>,
    /// The rotary table's port.
    #[arg(long, required_unless_present = "simulated")]
    pub table: Option<String>,
    /// The inclinometer's port.
    #[arg(long, required_unless_present = "simulated")]
    pub inclinometer: Option<String>,
    /// The sensor's port.
    #[arg(long, required_unless_present = "simulated")]
    pub sensor: Option<String>,
}

/// A run stopped by a signal: the recording is complete up to the last position; the process
/// exits with 128 + the signal's number (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Stopped {
    /// The signal's number.
    pub signal: i32,
    /// What was recorded and how to continue.
    pub message: String,
}

impl Stopped {
    /// The process's exit status.
    pub fn exit_code(&self) -> u8 {
        u8::try_from(128 + self.signal).unwrap_or(u8::MAX)
    }
}

/// The signals that stop a run after the position in progress.
const STOP_SIGNALS: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// The name of a stop signal, for messages.
fn signal_name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT (Ctrl-C)",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

/// Installs the stop signals' handlers: the first sets `stop` and records which signal came;
/// a second one while `stop` is set takes the signal's default action (the process ends at
/// once).
fn on_stop_signals(stop: &Arc<AtomicBool>, which: &Arc<AtomicUsize>) -> anyhow::Result<()> {
    for signal in STOP_SIGNALS {
        let install = || -> std::io::Result<()> {
            flag::register_conditional_default(signal, Arc::clone(stop))?;
            // Signal numbers are small and positive.
            flag::register_usize(signal, Arc::clone(which), signal as usize)?;
            flag::register(signal, Arc::clone(stop))?;
            Ok(())
        };
        install().with_context(|| format!("cannot install the {} handler", signal_name(signal)))?;
    }
    Ok(())
}

/// The first free numbered backup name of `path`: `RUN.mcap.~1~`, `RUN.mcap.~2~`, …
fn backup_path(path: &Path) -> PathBuf {
    (1u32..)
        .map(|n| {
            let mut name = path.as_os_str().to_owned();
            name.push(format!(".~{n}~"));
            PathBuf::from(name)
        })
        .find(|candidate| std::fs::symlink_metadata(candidate).is_err())
        // 2³² backups of one file do not exist.
        .unwrap_or_else(|| path.with_extension("mcap.backup"))
}

/// What an existing recording holds, for the refusal: `261 of 261 positions, complete`.
fn describe_existing(path: &Path) -> String {
    match read_recording(path) {
        Ok(r) => match r.shortfall(path) {
            None => format!(
                "{} of {} positions, complete",
                r.positions.len(),
                r.planned()
            ),
            Some(_) => format!(
                "{} of {} positions, unfinished",
                r.positions.len(),
                r.planned()
            ),
        },
        Err(_) => "not a readable recording".to_owned(),
    }
}

/// What makes the bench this bench for `--resume` to compare ([`Target::bench`]): the
/// configuration's descriptions without the port names (a simulated run adds its seed).
fn bench_identity(config: &InstrumentsConfig) -> BTreeMap<String, String> {
    let any_port = "a port".to_owned();
    config.descriptions(&PortNames {
        station: any_port.clone(),
        table: any_port.clone(),
        inclinometer: any_port.clone(),
        sensor: any_port,
    })
}

/// `--faces`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FacesArg {
    /// Face I only.
    FaceOne,
    /// Both faces at every position.
    TwoFaces,
}

impl From<FacesArg> for Faces {
    fn from(faces: FacesArg) -> Self {
        match faces {
            FacesArg::FaceOne => Faces::FaceOne,
            FacesArg::TwoFaces => Faces::TwoFaces,
        }
    }
}

/// The `--json` summary.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    recording: String,
    /// `completed` or `interrupted`.
    outcome: &'static str,
    recorded_in_this_run: usize,
    planned_positions: usize,
    elapsed_s: f64,
    faces: Faces,
    /// What a Zaber table's start-up found.
    table_axes: Option<&'a [ZaberAxisInfo; 3]>,
    /// Warnings and errors logged during the run (each is on the recording's /log channel).
    warnings: usize,
}

/// Reply timeout of the simulated instruments without --config.
const SIMULATED_TIMEOUT: Duration = Duration::from_secs(2);

/// The indicatif bar: positions done of the plan, time elapsed and estimated time left, and
/// the last position's sample spread (its readings' residuals about their own mean).
struct Bar(ProgressBar);

/// The bar's template: the bar on one line, the last position's spread on the next, each
/// within 80 columns.
const BAR_TEMPLATE: &str = "{bar:30} {pos}/{len} positions, {elapsed} elapsed, {eta} left\n{msg}";

/// The bar's message after a position: the spread (1 σ) of its samples of each instrument,
/// within 80 columns.
fn position_message(summary: &PositionSummary) -> String {
    let spot = summary
        .spot_std_px
        .map_or("no spot".to_owned(), |s| format!("spot σ {s:.3} px"));
    // The label without its angles (`imaging #17`): the angles are the plan's.
    let name = summary
        .label
        .split_once(" (")
        .map_or(summary.label.as_str(), |(name, _)| name);
    let message = format!(
        "{name}: Hz σ {:.2}″, {spot}, tilt σ {:.4}°, re-locks {}",
        summary.hz_std_arcsec, summary.tilt_std_deg, summary.relocks
    );
    message.chars().take(80).collect()
}

/// Writes log lines above the progress bar (suspending it), so neither garbles the other.
#[derive(Debug, Clone)]
struct AboveBar(ProgressBar);

impl std::io::Write for AboveBar {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.suspend(|| std::io::stderr().write_all(buf))?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for AboveBar {
    type Writer = AboveBar;
    fn make_writer(&'a self) -> Self::Writer {
        self.clone()
    }
}

impl Progress for Bar {
    fn start(&mut self, total: usize, done: usize) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
        self.0.reset_eta();
    }

    fn position_done(&mut self, summary: &PositionSummary) {
        self.0.inc(1);
        self.0.set_message(position_message(summary));
    }
}

/// Runs `tscal acquire`, logging to stderr at `log_level`.
pub fn run(args: &AcquireArgs, log_level: LogLevel) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .or_else(|| args.resume.clone())
        .context("--out is required")?;
    let in_place = args
        .resume
        .as_deref()
        .is_some_and(|resume| crate::output::same_file(resume, &out));
    let inputs: Vec<&Path> = [args.plan.as_deref(), args.config.as_deref()]
        .into_iter()
        .flatten()
        .chain(args.resume.as_deref().filter(|_| !in_place))
        .collect();
    // The lock only: whether an existing file may be replaced is decided below.
    let _outputs = crate::output::Outputs::claim(&[&out], &inputs, true)?;
    let recovered: Option<Recovered> = match &args.resume {
        Some(path) => Some(read_recording(path)?),
        None => None,
    };
    let given_plan = args.plan.as_deref().map(Plan::load).transpose()?;
    let plan = match (&recovered, given_plan) {
        (Some(r), Some(given)) if given != r.plan => bail!(
            "{} is not the plan {} was recorded with; resume without --plan",
            args.plan.as_deref().unwrap_or(Path::new("")).display(),
            out.display()
        ),
        (Some(r), _) => r.plan.clone(),
        (None, Some(plan)) => plan,
        (None, None) if args.simulated => {
            Plan::of_simulation(&tscal_sim::SimConfig::default(), args.seed)?
        }
        (None, None) => Plan::paper()?,
    };
    let config = args
        .config
        .as_deref()
        .map(InstrumentsConfig::load)
        .transpose()?;
    let exists = std::fs::symlink_metadata(&out).is_ok();
    if exists && !in_place && !args.force {
        bail!(
            "{} exists ({}); continue it with `tscal acquire --resume {}`, or start over with --force (the old file is kept as {})",
            out.display(),
            describe_existing(&out),
            out.display(),
            backup_path(&out).display()
        );
    }

    let stop = Arc::new(AtomicBool::new(false));
    let which = Arc::new(AtomicUsize::new(0));
    on_stop_signals(&stop, &which)?;
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template(BAR_TEMPLATE).context("progress template")?);
    let mut progress = Bar(bar.clone());
    // The run's log: stderr at --log-level (above the bar), and from info up into the
    // recording; counted for the summary.
    let log = LogQueue::default();
    let subscriber = tracing_subscriber::registry()
        .with(super::stderr_log(log_level, AboveBar(bar.clone())))
        .with(log.layer(tracing::Level::INFO));
    let _log_guard = tracing::subscriber::set_default(subscriber);
    if let Some(r) = &recovered {
        // On stderr in every case (the bar draws only on a terminal).
        let ended = match &r.damage {
            Some(damage) => format!("; the old file ended: {damage}"),
            None => String::new(),
        };
        eprintln!(
            "resuming after {} of {} position(s){ended}",
            r.positions.len(),
            r.planned()
        );
    }
    let sim = tscal_sim::SimConfig::default();
    let adjust = |mut config: InstrumentsConfig| {
        if let Some(faces) = args.faces {
            config.station.faces = faces.into();
        }
        if args.no_home {
            config.table.homing = HomingPolicy::Refuse;
        }
        config
    };
    let started = Instant::now();
    let (_bench, mut instruments, descriptions, bench) = if args.simulated {
        let done = recovered.as_ref().map_or(0, |r| r.positions.len());
        let config = adjust(
            config.unwrap_or_else(|| simulated::instruments_config(&sim, SIMULATED_TIMEOUT)),
        );
        let quirks = if args.every_quirk {
            Quirks::every(args.seed)
        } else {
            Quirks::none()
        };
        let (bench, instruments) =
            simulated::start(&sim, &config, &quirks, args.seed, done as u64)?;
        let names = PortNames {
            station: "a pty".into(),
            table: "a pty".into(),
            inclinometer: "a pty".into(),
            sensor: "a pty".into(),
        };
        let mut descriptions = config.descriptions(&names);
        for description in descriptions.values_mut() {
            description.insert_str(0, "virtual (tscal-sim) ");
        }
        let simulation = format!(
            "tscal-sim default bench, seed {}{}",
            args.seed,
            if args.every_quirk {
                ", every real-instrument quirk"
            } else {
                ""
            }
        );
        descriptions.insert("simulation".to_owned(), simulation.clone());
        let mut identity = bench_identity(&config);
        identity.insert("simulation".to_owned(), simulation);
        (Some(bench), instruments, descriptions, identity)
    } else {
        let (Some(station), Some(table), Some(inclinometer), Some(sensor)) =
            (&args.station, &args.table, &args.inclinometer, &args.sensor)
        else {
            bail!(
                "--station, --table, --inclinometer and --sensor are required without --simulated"
            );
        };
        let names = PortNames {
            station: station.clone(),
            table: table.clone(),
            inclinometer: inclinometer.clone(),
            sensor: sensor.clone(),
        };
        let config = adjust(config.unwrap_or_else(InstrumentsConfig::serial_default));
        let identity = bench_identity(&config);
        (
            None,
            config.open(&names)?,
            config.descriptions(&names),
            identity,
        )
    };
    // Whatever start-up logged (homing, flags, scales) goes into the recording.
    instruments.log = log.clone();
    if exists && !in_place {
        let backup = backup_path(&out);
        std::fs::rename(&out, &backup)
            .with_context(|| format!("keeping {} as {}", out.display(), backup.display()))?;
        eprintln!("kept the old {} as {}", out.display(), backup.display());
    }
    let target = Target {
        out: &out,
        resume: recovered.as_ref(),
        bench: &bench,
    };
    let outcome = record(
        &mut instruments,
        &plan,
        &target,
        &descriptions,
        &stop,
        &mut progress,
    );
    // The bar goes: the summary starts on its own line.
    bar.finish_and_clear();
    let outcome = outcome?;
    let recorded = match outcome {
        Outcome::Completed { recorded } | Outcome::Interrupted { recorded } => recorded,
    };
    let warnings = match log.warnings() {
        0 => String::new(),
        n => format!(", {n} warning(s) logged (on its /log channel)"),
    };
    if args.json {
        super::print_json(
            "tscal-acquire-summary",
            &Summary {
                recording: out.display().to_string(),
                outcome: match outcome {
                    Outcome::Completed { .. } => "completed",
                    Outcome::Interrupted { .. } => "interrupted",
                },
                recorded_in_this_run: recorded,
                planned_positions: plan.positions().len(),
                elapsed_s: started.elapsed().as_secs_f64(),
                faces: instruments.faces,
                table_axes: instruments.table_axes.as_ref(),
                warnings: log.warnings(),
            },
        )?;
    } else if let Outcome::Completed { .. } = outcome {
        println!(
            "{}: complete, {recorded} position(s) recorded in this run in {:.0} s{warnings}",
            out.display(),
            started.elapsed().as_secs_f64()
        );
    }
    match outcome {
        Outcome::Completed { .. } => Ok(()),
        Outcome::Interrupted { recorded } => {
            let signal = match which.load(Ordering::SeqCst) {
                0 => SIGINT,
                // A signal number, stored by the handler.
                n => i32::try_from(n).unwrap_or(SIGINT),
            };
            Err(Stopped {
                signal,
                message: format!(
                    "{}: stopped by {} after {recorded} position(s) in this run{warnings}, the file finished; continue with `tscal acquire --resume {}`",
                    out.display(),
                    signal_name(signal),
                    out.display()
                ),
            }
            .into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_shows_the_last_positions_spread() {
        let summary = PositionSummary {
            label: "imaging #17 (α 5°, β -12°, γ 0°)".into(),
            hz_std_arcsec: 0.61,
            spot_std_px: Some(0.1234),
            tilt_std_deg: 0.00251,
            relocks: 1,
        };
        assert_eq!(
            position_message(&summary),
            "imaging #17: Hz σ 0.61″, spot σ 0.123 px, tilt σ 0.0025°, re-locks 1"
        );
        let summary = PositionSummary {
            spot_std_px: None,
            ..summary
        };
        assert!(position_message(&summary).contains("no spot"));
        assert!(ProgressStyle::with_template(BAR_TEMPLATE).is_ok());
    }

    #[test]
    fn the_progress_lines_fit_80_columns_at_their_widest() {
        let widest = PositionSummary {
            label: "verification #26 (α -179.99°, β -19.99°, γ -19.99°)".into(),
            hz_std_arcsec: 1234.56,
            spot_std_px: Some(1234.567),
            tilt_std_deg: 12.3456,
            relocks: 12,
        };
        let message = position_message(&widest);
        assert!(message.chars().count() <= 80, "{message}");
        // The bar's line: 30 columns of bar, 3 + 3 digits of positions, indicatif's
        // `{elapsed}` and `{eta}` (at most "59m 59s" each below an hour, "1h 2m" above).
        let bar_line = format!(
            "{} {}/{} positions, {} elapsed, {} left",
            "#".repeat(30),
            999,
            999,
            "59m 59s",
            "59m 59s"
        );
        assert!(bar_line.chars().count() <= 80, "{bar_line}");
        let (first, second) = BAR_TEMPLATE.split_once('\n').unwrap();
        assert!(first.starts_with("{bar:30} {pos}/{len} positions") && second == "{msg}");
    }
}
