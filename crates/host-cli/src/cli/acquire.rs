//! `tscal acquire`: run the calibration positions on the bench (or on the simulated bench)
//! and record them to MCAP.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serialport::TTYPort;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::inclinometer::modbus::{ModbusInclinometer, ModbusInclinometerConfig};
use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig};
use tscal_drivers::table::TableTiming;
use tscal_drivers::table::zaber::{ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable};
use tscal_drivers::transport::Transport;

use crate::acquire::sequencer::{Outcome, PositionSummary, Progress};
use crate::acquire::{
    Instruments, Plan, Recovered, SerialInstruments, Target, read_recording, record, simulated,
};

/// `tscal acquire` options.
#[derive(Debug, Args)]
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
    /// Use the simulator's virtual instruments over pty pairs instead of serial ports.
    #[arg(long)]
    pub simulated: bool,
    /// The simulator's seed (with --simulated).
    #[arg(long, default_value_t = 0, requires = "simulated")]
    pub seed: u64,
    /// The total station's port (GeoCOM, 19200 baud).
    #[arg(long, required_unless_present = "simulated")]
    pub station: Option<String>,
    /// The rotary table's port (Zaber ASCII, 115200 baud).
    #[arg(long, required_unless_present = "simulated")]
    pub table: Option<String>,
    /// The inclinometer's port (Modbus RTU, 9600 baud).
    #[arg(long, required_unless_present = "simulated")]
    pub inclinometer: Option<String>,
    /// The sensor's port (tscal link, 115200 baud).
    #[arg(long, required_unless_present = "simulated")]
    pub sensor: Option<String>,
    /// The rotary table's resolution, native steps per degree (every axis).
    #[arg(long, default_value_t = 10_000.0)]
    pub table_steps_per_deg: f64,
    /// Reply timeout of every exchange, seconds.
    #[arg(long, default_value_t = 2.0)]
    pub timeout_s: f64,
}

/// The indicatif bar: positions done, estimated time left, last spreads.
struct Bar(ProgressBar);

impl Progress for Bar {
    fn start(&mut self, total: usize, done: usize) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
        self.0.reset_eta();
    }

    fn position_done(&mut self, summary: &PositionSummary) {
        self.0.inc(1);
        let spot = summary
            .spot_std_px
            .map_or("no spot".to_owned(), |s| format!("spot σ {s:.3} px"));
        self.0.set_message(format!(
            "{}: Hz σ {:.2}″, {spot}, {} re-lock(s)",
            summary.label, summary.hz_std_arcsec, summary.relocks
        ));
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
    let timeout = Duration::try_from_secs_f64(args.timeout_s)
        .ok()
        .filter(|t| !t.is_zero())
        .context("--timeout-s must be a positive number of seconds")?;

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .context("cannot install the Ctrl-C handler")?;
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} positions, {eta} left  {wide_msg}")
            .context("progress template")?,
    );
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
    let outcome = if args.simulated {
        let done = recovered.as_ref().map_or(0, |r| r.positions.len());
        let (_bench, mut instruments) = simulated::start(
            &tscal_sim::SimConfig::default(),
            args.seed,
            done as u64,
            timeout,
        )?;
        let descriptions = BTreeMap::from([
            (
                "table".to_owned(),
                "virtual Zaber table (tscal-sim)".to_owned(),
            ),
            (
                "inclinometer".to_owned(),
                "virtual Modbus inclinometer (tscal-sim)".to_owned(),
            ),
            (
                "sensor".to_owned(),
                "virtual attitude sensor (tscal-sim)".to_owned(),
            ),
            (
                "simulation".to_owned(),
                format!("tscal-sim default bench, seed {}", args.seed),
            ),
        ]);
        record(
            &mut instruments,
            &plan,
            &target,
            &descriptions,
            &stop,
            &mut progress,
        )
    } else {
        let mut instruments = open_serial(args, timeout, &plan)?;
        let descriptions = BTreeMap::from([
            (
                "table".to_owned(),
                format!("Zaber ASCII on {}", args.table.as_deref().unwrap_or("")),
            ),
            (
                "inclinometer".to_owned(),
                format!(
                    "Modbus RTU on {}",
                    args.inclinometer.as_deref().unwrap_or("")
                ),
            ),
            (
                "sensor".to_owned(),
                format!("tscal link on {}", args.sensor.as_deref().unwrap_or("")),
            ),
        ]);
        record(
            &mut instruments,
            &plan,
            &target,
            &descriptions,
            &stop,
            &mut progress,
        )
    };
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

fn open_port(name: &str, baud: u32) -> anyhow::Result<TTYPort> {
    serialport::new(name, baud)
        .open_native()
        .with_context(|| format!("cannot open {name}"))
}

/// The drivers on the four serial ports. The inclinometer's register map is the simulator's
/// (slave 1, η and μ as 32-bit holding registers at 0x20 and 0x22 in 1e-6°, status at 0x24).
fn open_serial(
    args: &AcquireArgs,
    timeout: Duration,
    plan: &Plan,
) -> anyhow::Result<SerialInstruments> {
    let (Some(station), Some(table), Some(inclinometer), Some(sensor)) =
        (&args.station, &args.table, &args.inclinometer, &args.sensor)
    else {
        bail!("--station, --table, --inclinometer and --sensor are required without --simulated");
    };
    if !(args.table_steps_per_deg.is_finite() && args.table_steps_per_deg > 0.0) {
        bail!("--table-steps-per-deg must be a positive number");
    }
    let mut station_config = GeoComConfig::new(format!("total station on {station}"));
    station_config.timeout = timeout.max(Duration::from_secs(15));
    let units_per_rad = args.table_steps_per_deg.to_degrees();
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad,
    };
    let table_config = ZaberConfig {
        instrument: format!("rotary table on {table}"),
        axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
        checksum: false,
        timing: TableTiming {
            timeout,
            poll_interval: Duration::from_millis(50),
            settle_dwell: Duration::from_millis(500),
        },
        commands: ZaberCommands::default(),
    };
    let mut sensor_config = SensorLinkConfig::new(format!("sensor on {sensor}"));
    sensor_config.timeout = timeout;
    Ok(Instruments {
        station: GeoComClient::new(Transport::new(open_port(station, 19_200)?), station_config),
        table: ZaberTable::new(Transport::new(open_port(table, 115_200)?), table_config),
        inclinometer: ModbusInclinometer::new(
            Transport::new(open_port(inclinometer, 9_600)?),
            ModbusInclinometerConfig {
                instrument: format!("inclinometer on {inclinometer}"),
                timeout,
                map: simulated::register_map(plan.accuracies.inclinometer_range_deg),
            },
        )
        .map_err(|_| anyhow::anyhow!("the inclinometer register map is invalid"))?,
        sensor: SensorLink::new(Transport::new(open_port(sensor, 115_200)?), sensor_config),
    })
}
