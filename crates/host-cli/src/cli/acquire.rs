//! `tscal acquire`: run the calibration positions on the bench (or on the simulated bench)
//! and record them to MCAP.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::flag;

use tscal_acquire::config::PortNames;
use tscal_acquire::sequencer::{Outcome, PositionSummary, Progress};
use tscal_acquire::{
    InstrumentsConfig, Plan, Recovered, Target, VersionedFile, read_recording, record, simulated,
};

/// `tscal acquire` options.
#[derive(Debug, Args)]
#[command(
    after_help = "Progress: positions done of the plan, time elapsed and estimated time \
left, and the last position's sample spread — the 1σ of its station Hz, spot centroid and \
inclinometer samples about their own mean (the readings' residuals; no model is fitted during \
the run), with the station's re-locks.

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
/// configuration's descriptions without the port names, and the simulation's seed.
fn bench_identity(
    config: &InstrumentsConfig,
    simulated_seed: Option<u64>,
) -> BTreeMap<String, String> {
    let any_port = "a port".to_owned();
    let mut bench = config.descriptions(&PortNames {
        station: any_port.clone(),
        table: any_port.clone(),
        inclinometer: any_port.clone(),
        sensor: any_port,
    });
    if let Some(seed) = simulated_seed {
        bench.insert(
            "simulation".to_owned(),
            format!("tscal-sim default bench, seed {seed}"),
        );
    }
    bench
}

/// Reply timeout of the simulated instruments without --config.
const SIMULATED_TIMEOUT: Duration = Duration::from_secs(2);

/// The indicatif bar: positions done of the plan, time elapsed and estimated time left, and
/// the last position's sample spread (its readings' residuals about their own mean).
struct Bar(ProgressBar);

/// The bar's template.
const BAR_TEMPLATE: &str =
    "{bar:30} {pos}/{len} positions, {elapsed} elapsed, {eta} left  {wide_msg}";

/// The bar's message after a position: the spread (1 σ) of its samples of each instrument.
fn position_message(summary: &PositionSummary) -> String {
    let spot = summary
        .spot_std_px
        .map_or("no spot".to_owned(), |s| format!("spot σ {s:.3} px"));
    format!(
        "last: {}: Hz σ {:.2}″, {spot}, tilt σ {:.4}°, {} re-lock(s)",
        summary.label, summary.hz_std_arcsec, summary.tilt_std_deg, summary.relocks
    )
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

/// Runs `tscal acquire`.
pub fn run(args: &AcquireArgs) -> anyhow::Result<()> {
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
    let (_bench, mut instruments, descriptions, bench) = if args.simulated {
        let done = recovered.as_ref().map_or(0, |r| r.positions.len());
        let config =
            config.unwrap_or_else(|| simulated::instruments_config(&sim, SIMULATED_TIMEOUT));
        let (bench, instruments) = simulated::start(&sim, &config, args.seed, done as u64)?;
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
        descriptions.insert(
            "simulation".to_owned(),
            format!("tscal-sim default bench, seed {}", args.seed),
        );
        let identity = bench_identity(&config, Some(args.seed));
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
        let config = config.unwrap_or_else(InstrumentsConfig::serial_default);
        let identity = bench_identity(&config, None);
        (
            None,
            config.open(&names)?,
            config.descriptions(&names),
            identity,
        )
    };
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
    bar.finish();
    match outcome? {
        Outcome::Completed { recorded } => {
            println!(
                "{}: complete, {recorded} position(s) recorded in this run",
                out.display()
            );
            Ok(())
        }
        Outcome::Interrupted { recorded } => {
            let signal = match which.load(Ordering::SeqCst) {
                0 => SIGINT,
                // A signal number, stored by the handler.
                n => i32::try_from(n).unwrap_or(SIGINT),
            };
            Err(Stopped {
                signal,
                message: format!(
                    "{}: stopped by {} after {recorded} position(s) in this run, the file finished; continue with `tscal acquire --resume {}`",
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
            "last: imaging #17 (α 5°, β -12°, γ 0°): Hz σ 0.61″, spot σ 0.123 px, tilt σ 0.0025°, 1 re-lock(s)"
        );
        let summary = PositionSummary {
            spot_std_px: None,
            ..summary
        };
        assert!(position_message(&summary).contains("no spot"));
        assert!(ProgressStyle::with_template(BAR_TEMPLATE).is_ok());
    }
}
