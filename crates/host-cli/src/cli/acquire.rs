//! `tscal acquire`: run the calibration positions on the bench (or on the simulated bench)
//! and record them to MCAP.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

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
the run), with the station's re-locks. Ctrl-C stops after the position in progress."
)]
pub struct AcquireArgs {
    /// The plan file (`tscal-acquire-plan`); default: the paper's 208 + 25 + 27 positions.
    #[arg(long, conflicts_with = "resume")]
    pub plan: Option<PathBuf>,
    /// The recording to write.
    #[arg(long, required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Continue an interrupted recording (repaired in place unless --out names another file).
    #[arg(long)]
    pub resume: Option<PathBuf>,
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
    let recovered: Option<Recovered> = match &args.resume {
        Some(path) => Some(read_recording(path)?),
        None => None,
    };
    let plan = match (&recovered, &args.plan) {
        (Some(r), _) => r.plan.clone(),
        (None, Some(path)) => Plan::load(path)?,
        (None, None) if args.simulated => {
            Plan::of_simulation(&tscal_sim::SimConfig::default(), args.seed)?
        }
        (None, None) => Plan::paper()?,
    };
    let out = args
        .out
        .clone()
        .or_else(|| args.resume.clone())
        .context("--out is required")?;
    let config = args
        .config
        .as_deref()
        .map(InstrumentsConfig::load)
        .transpose()?;

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .context("cannot install the Ctrl-C handler")?;
    }
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template(BAR_TEMPLATE).context("progress template")?);
    let mut progress = Bar(bar.clone());
    if let Some(r) = &recovered
        && let Some(damage) = &r.damage
    {
        bar.println(format!(
            "resuming after {} recorded position(s); the old file ended: {damage}",
            r.positions.len()
        ));
    }
    let target = Target {
        out: &out,
        resume: recovered.as_ref(),
    };
    let sim = tscal_sim::SimConfig::default();
    let (_bench, mut instruments, descriptions) = if args.simulated {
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
        (Some(bench), instruments, descriptions)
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
        (None, config.open(&names)?, config.descriptions(&names))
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
        }
        Outcome::Interrupted { recorded } => {
            println!(
                "{}: stopped on request after {recorded} position(s); continue with `tscal acquire --resume {}`",
                out.display(),
                out.display()
            );
        }
    }
    Ok(())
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
