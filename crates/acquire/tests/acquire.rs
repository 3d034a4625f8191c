//! `tscal acquire --simulated` over pty pairs: the recording reads back as the simulator's
//! dataset of the same seed would (same scene and positions, readings within the instruments'
//! noise of the truth); every injected fault either is recovered from or stops the run with the
//! expected error, leaving a recording that resumes to a complete run which calibrates; a file
//! cut off anywhere keeps every position completed before the cut; and since each position's
//! noise is its own (`tscal_sim::instruments::VirtualBench`), a resumed run records exactly the
//! numbers of an uninterrupted one.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tscal_acquire::config::{InclinometerProtocol, PortNames};
use tscal_acquire::plan::Plan;
use tscal_acquire::recording::parse_recording;
use tscal_acquire::sequencer::{AcquireError, Outcome, PositionSummary, Progress};
use tscal_acquire::simulated::{self, Quirks, SimulatedBench};
use tscal_acquire::topics::Topic;
use tscal_acquire::{InstrumentsConfig, Target, load_any, read_recording, record};
use tscal_calibration::calibrate::{CalibrationOptions, calibrate};
use tscal_calibration::dataset::run_from_dataset;
use tscal_calibration::file::calibration_file;
use tscal_calibration::verify::verify_variants;
use tscal_dataset::{Position, SensorDataset};
use tscal_drivers::inclinometer::bwsensing::BwConfig;
use tscal_sim::SimConfig;
use tscal_sim::instruments::table::VirtualStage;
use tscal_sim::instruments::ts15::Ts15Quirks;

const SEED: u64 = 7;
/// Per-exchange timeout. A healthy reply that timed out would be retried and draw new noise, so
/// the run would no longer match the reference: at 1 s that happened on a 2-core machine at load
/// 8–12 (debug builds of several crates compiling beside the tests), so 3 s. The drop tests wait
/// for it (a few timeouts each).
const TIMEOUT: Duration = Duration::from_secs(3);
const ARCSEC: f64 = 1.0 / 3600.0;

/// A directory of the test's own, removed when dropped: no two tests, test processes or runs
/// in one checkout share a file.
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("acquire-")
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .unwrap()
}

/// Every `stride`-th position of each run of the seed's plan: the positions of the full
/// plan, few enough for a debug build.
fn reduced_plan(stride: usize) -> Plan {
    Plan::of_simulation(&SimConfig::default(), SEED)
        .unwrap()
        .thinned(stride)
}

fn descriptions() -> BTreeMap<String, String> {
    BTreeMap::from([("table".to_owned(), "virtual table".to_owned())])
}

/// What a test does after each recorded position, given the count so far and the bench.
type AfterPosition<'a> = Box<dyn FnMut(usize, &SimulatedBench) + 'a>;

/// Calls `at` after each recorded position.
struct Hook<'a> {
    bench: &'a SimulatedBench,
    done: usize,
    at: AfterPosition<'a>,
}

impl Progress for Hook<'_> {
    fn start(&mut self, _total: usize, done: usize) {
        self.done = done;
    }
    fn position_done(&mut self, _summary: &PositionSummary) {
        self.done += 1;
        (self.at)(self.done, self.bench);
    }
}

/// Runs (or resumes) `plan` on a fresh simulated bench; `at` may inject faults.
fn run(
    plan: &Plan,
    out: &Path,
    resume: bool,
    stop: &AtomicBool,
    at: impl FnMut(usize, &SimulatedBench),
) -> Result<Outcome, AcquireError> {
    let config = simulated::instruments_config(&SimConfig::default(), TIMEOUT);
    run_with(&config, &Quirks::none(), plan, out, resume, stop, at)
}

/// [`run`] with an instruments configuration and the virtual instruments' quirks.
fn run_with(
    config: &InstrumentsConfig,
    quirks: &Quirks,
    plan: &Plan,
    out: &Path,
    resume: bool,
    stop: &AtomicBool,
    at: impl FnMut(usize, &SimulatedBench),
) -> Result<Outcome, AcquireError> {
    let recovered = resume.then(|| read_recording(out).unwrap());
    let plan = recovered.as_ref().map_or(plan, |r| &r.plan).clone();
    let first_position = recovered.as_ref().map_or(0, |r| r.positions.len() as u64);
    let sim = SimConfig::default();
    let (bench, mut instruments) =
        simulated::start(&sim, config, quirks, SEED, first_position).unwrap();
    let mut hook = Hook {
        bench: &bench,
        done: 0,
        at: Box::new(at),
    };
    let descriptions = descriptions();
    let target = Target {
        out,
        resume: recovered.as_ref(),
        bench: &descriptions,
    };
    record(
        &mut instruments,
        &plan,
        &target,
        &descriptions,
        stop,
        &mut hook,
    )
}

fn never() -> AtomicBool {
    AtomicBool::new(false)
}

/// The recording's dataset has the plan's positions in order, each read within the
/// instruments' noise of the simulator's truth for the same seed.
fn assert_matches_simulation(dataset: &SensorDataset, plan: &Plan) {
    let simulation = tscal_sim::simulate(&SimConfig::default(), SEED).unwrap();
    let truth = &simulation.truth;
    let sim = &simulation.dataset.runs;
    let runs = [
        (
            &dataset.runs.imaging,
            &plan.runs.imaging,
            &sim.imaging,
            &truth.runs.imaging,
        ),
        (
            &dataset.runs.inclinometer,
            &plan.runs.inclinometer,
            &sim.inclinometer,
            &truth.runs.inclinometer,
        ),
        (
            &dataset.runs.verification,
            &plan.runs.verification,
            &sim.verification,
            &truth.runs.verification,
        ),
    ];
    let check = |p: &Position, t: &tscal_dataset::PositionTruth| {
        // 1″ station noise (3 samples averaged) and the table's 1″ positioning error: ≫ 6σ.
        let dhz = (p.station.hz_deg - t.station.hz_deg + 180.0).rem_euclid(360.0) - 180.0;
        assert!(
            dhz.abs() < 10.0 * ARCSEC,
            "position {}: Hz off by {}″",
            p.id,
            dhz / ARCSEC
        );
        assert!(
            (p.station.v_deg - t.station.v_deg).abs() < 10.0 * ARCSEC,
            "position {}",
            p.id
        );
        if let (Some(c), Some(s)) = (p.spot.centroid(), t.spot) {
            assert!(
                (c.u - s.u_px).abs() < 1.0 && (c.v - s.v_px).abs() < 1.0,
                "position {}",
                p.id
            );
        }
    };
    check(&dataset.default_pose, &truth.default_pose);
    for (recorded, planned, simulated, truths) in runs {
        assert_eq!(recorded.len(), planned.len());
        for (p, commanded) in recorded.iter().zip(planned) {
            assert_eq!(p.commanded, *commanded);
            let index = simulated
                .iter()
                .position(|s| s.commanded == *commanded)
                .expect("the simulator measured this position");
            check(p, &truths[index]);
        }
    }
}

#[test]
fn a_simulated_run_records_the_simulators_run_and_reads_back_as_its_dataset() {
    let plan = reduced_plan(4);
    let dir = scratch();
    let out = dir.path().join("simulated.mcap");
    let started = Instant::now();
    let outcome = run(&plan, &out, false, &never(), |_, _| {}).unwrap();
    let positions = plan.positions().len();
    eprintln!(
        "{positions} positions in {:.1} s ({:.0} ms per position)",
        started.elapsed().as_secs_f64(),
        started.elapsed().as_secs_f64() * 1e3 / positions as f64
    );
    assert_eq!(
        outcome,
        Outcome::Completed {
            recorded: positions
        }
    );
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let stats = summary.stats.unwrap();
    assert_eq!(stats.channel_count, 7);
    assert_eq!(stats.metadata_count, 3, "plan, instruments, bench");
    let recovered = read_recording(&out).unwrap();
    assert_eq!(recovered.damage, None);
    assert_eq!(recovered.plan, plan);
    assert!(
        recovered.instruments["station"].starts_with("TS15"),
        "{:?}",
        recovered.instruments
    );
    let dataset = load_any(&out).unwrap();
    assert_matches_simulation(&dataset, &plan);
    // Each position averages 3 readings, and says so; the stated σ of each mean is the
    // spread / √3.
    let runs = &dataset.runs;
    assert!(
        std::iter::once(&dataset.default_pose)
            .chain(&runs.imaging)
            .chain(&runs.inclinometer)
            .chain(&runs.verification)
            .all(|p| p.samples == 3)
    );
    for m in recovered
        .messages
        .iter()
        .filter(|m| m.topic == Topic::Station)
    {
        let station: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let (std, of_mean) = (
            station["hz_std_arcsec"].as_f64().unwrap(),
            station["hz_std_of_mean_arcsec"].as_f64().unwrap(),
        );
        assert!(
            (of_mean - std / 3f64.sqrt()).abs() <= 1e-12 * std,
            "{station}"
        );
    }

    // The sensor's own inclinometer is on /sensor: it reads the tilt the bench's inclinometer
    // reads (the simulator mounts both alike), within their noise (0.0025° each, 3 samples).
    let sensor: Vec<serde_json::Value> = recovered
        .messages
        .iter()
        .filter(|m| m.topic == Topic::Sensor)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert_eq!(sensor.len(), positions);
    for (message, position) in sensor.iter().zip(&recovered.positions) {
        let tilt = position.position.inclinometer;
        assert_eq!(message["tilt_samples"], 3, "{message}");
        if !tilt.out_of_range {
            let eta = message["eta_deg"].as_f64().unwrap();
            let mu = message["mu_deg"].as_f64().unwrap();
            assert!(
                (eta - tilt.eta_deg).abs() < 0.02 && (mu - tilt.mu_deg).abs() < 0.02,
                "{message} vs {tilt:?}"
            );
        }
    }
}

/// The plan of the fault and resume tests: every 4th position of each run of the seed's plan,
/// 52 imaging, 7 inclinometer and 7 verification positions — enough to calibrate.
fn calibratable_plan() -> Plan {
    reduced_plan(4)
}

/// The dataset of an uninterrupted, fault-free run of [`calibratable_plan`], recorded once for
/// every test here.
fn reference() -> &'static SensorDataset {
    static REFERENCE: OnceLock<SensorDataset> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = scratch();
        let out = dir.path().join("reference.mcap");
        run(&calibratable_plan(), &out, false, &never(), |_, _| {}).unwrap();
        load_any(&out).unwrap()
    })
}

/// Every position of `dataset`, in measuring order.
fn positions(dataset: &SensorDataset) -> Vec<&Position> {
    let runs = &dataset.runs;
    std::iter::once(&dataset.default_pose)
        .chain(&runs.imaging)
        .chain(&runs.inclinometer)
        .chain(&runs.verification)
        .collect()
}

/// `dataset` records exactly the reference's numbers at every position but those in `except`
/// (plan indices of positions where a fault made an instrument repeat an exchange, which draws
/// new noise).
fn assert_reference_numbers(dataset: &SensorDataset, except: &[usize]) {
    let (recorded, reference) = (positions(dataset), positions(reference()));
    assert_eq!(recorded.len(), reference.len());
    for (index, (p, r)) in recorded.iter().zip(&reference).enumerate() {
        if !except.contains(&index) {
            assert_eq!(p, r, "position {index}");
        }
    }
}

/// The calibration of a recording, as `tscal calibrate sensor` does it: the fit is good
/// (residuals consistent with the stated noise) and the verification's mean |deviations| are
/// within twice the single-reading noise floor of the paper's bench (DESIGN §5: 0.0033°,
/// 0.0017°, 0.0020°). The readings are averages of 3, but the plan has a quarter of the
/// positions and 7 verification positions, over which a mean |deviation| scatters by ≈ 29 %;
/// what the bound must catch is a recording stitched wrongly (positions shifted, lost or
/// repeated), which calibrates with errors of a hundredth of a degree and more, or not at all.
fn assert_calibrates(recording: &Path) {
    let loaded = run_from_dataset(&load_any(recording).unwrap(), recording).unwrap();
    let calibration = calibrate(&loaded.run, &CalibrationOptions::default()).unwrap();
    assert!(
        calibration.quality.good,
        "{:?}",
        calibration.quality.problems
    );
    let file = calibration_file(&calibration, &recording.display().to_string(), 0);
    let verification = verify_variants(&file, &loaded.run).unwrap();
    let calibrated = &verification.variants[0];
    for (angle, stats, floor_deg) in [
        ("yaw", &calibrated.yaw, 0.0033),
        ("pitch", &calibrated.pitch, 0.0017),
        ("roll", &calibrated.roll, 0.0020),
    ] {
        let mean_abs = stats.mean_abs_deg;
        assert!(mean_abs < 2.0 * floor_deg, "{angle} mean |dev| {mean_abs}°");
    }
}

/// What an injected fault must do to the run.
#[derive(Debug, Clone, Copy)]
enum Expected {
    /// The run recovers and completes.
    Recovers,
    /// The run stops at the faulted position with an error naming this instrument and
    /// containing `reason`.
    Stops {
        instrument: &'static str,
        reason: &'static str,
    },
}

/// The position after which faults are switched on, and the plan index of the position they
/// hit.
const FAULT_AFTER: usize = 4;

/// Runs the calibratable plan with `fault` switched on after position [`FAULT_AFTER`] (and
/// `clear` after the next one), checks the outcome, resumes a stopped run, and checks that the
/// complete recording has the reference's numbers (all of them after a stop; all but the
/// faulted position's after a recovery) and calibrates.
fn fault_drill(
    name: &str,
    fault: fn(&SimulatedBench),
    clear: fn(&SimulatedBench),
    expected: Expected,
) {
    let plan = calibratable_plan();
    let dir = scratch();
    let out = dir.path().join(format!("{name}.mcap"));
    let result = run(&plan, &out, false, &never(), |done, bench| {
        if done == FAULT_AFTER {
            fault(bench);
        } else if done == FAULT_AFTER + 1 {
            clear(bench);
        }
    });
    let total = plan.positions().len();
    match expected {
        Expected::Recovers => {
            assert_eq!(result.unwrap(), Outcome::Completed { recorded: total });
            let dataset = load_any(&out).unwrap();
            assert_reference_numbers(&dataset, &[FAULT_AFTER]);
        }
        Expected::Stops { instrument, reason } => {
            let e = result.unwrap_err();
            let message = e.to_string();
            assert!(
                matches!(&e, AcquireError::Instrument { failure, .. }
                    if failure.instrument.contains(instrument)),
                "{message}"
            );
            assert!(message.contains(reason), "{message}");
            let faulted = tscal_acquire::sequencer::label(&plan.positions()[FAULT_AFTER]);
            assert!(message.contains(&faulted), "{message}");
            let recovered = read_recording(&out).unwrap();
            assert_eq!(recovered.damage, None, "a stopped run finishes its file");
            assert_eq!(recovered.positions.len(), FAULT_AFTER);
            let outcome = run(&plan, &out, true, &never(), |_, _| {}).unwrap();
            assert_eq!(
                outcome,
                Outcome::Completed {
                    recorded: total - FAULT_AFTER
                }
            );
            assert_reference_numbers(&load_any(&out).unwrap(), &[]);
        }
    }
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
    assert_calibrates(&out);
}

fn nothing(_: &SimulatedBench) {}

#[test]
fn a_slow_station_is_waited_for() {
    fault_drill(
        "slow",
        |b| b.station.faults().set_reply_delay(TIMEOUT / 4),
        |b| b.station.faults().set_reply_delay(Duration::ZERO),
        Expected::Recovers,
    );
}

#[test]
fn an_inclinometer_slower_than_the_timeout_stops_the_run_and_it_resumes() {
    fault_drill(
        "too-slow",
        |b| {
            b.inclinometer
                .faults()
                .set_reply_delay(TIMEOUT + TIMEOUT / 4)
        },
        nothing,
        Expected::Stops {
            instrument: "inclinometer",
            reason: "3 attempt(s)",
        },
    );
}

#[test]
fn a_dropped_station_reply_is_retried() {
    fault_drill(
        "dropped",
        |b| b.station.faults().drop_replies(1),
        nothing,
        Expected::Recovers,
    );
}

#[test]
fn a_station_that_keeps_dropping_replies_stops_the_run_and_it_resumes() {
    fault_drill(
        "timeouts",
        |b| b.station.faults().drop_replies(100),
        nothing,
        Expected::Stops {
            instrument: "TS15",
            reason: "3 attempt(s)",
        },
    );
}

#[test]
fn a_dropped_sensor_frame_is_retried() {
    fault_drill(
        "sensor-dropped",
        |b| b.sensor.faults().drop_replies(1),
        nothing,
        Expected::Recovers,
    );
}

#[test]
fn garbage_before_a_table_reply_is_skipped() {
    fault_drill(
        "garbage",
        |b| b.table.faults().garbage_before(1),
        nothing,
        Expected::Recovers,
    );
}

#[test]
fn a_corrupted_inclinometer_reply_is_retried() {
    fault_drill(
        "crc",
        |b| b.inclinometer.faults().corrupt_replies(1),
        nothing,
        Expected::Recovers,
    );
}

#[test]
fn an_inclinometer_line_that_keeps_corrupting_stops_the_run_and_it_resumes() {
    fault_drill(
        "crc-persistent",
        |b| b.inclinometer.faults().corrupt_replies(100),
        nothing,
        Expected::Stops {
            instrument: "inclinometer",
            reason: "3 attempt(s)",
        },
    );
}

#[test]
fn a_lost_lock_is_relocked() {
    fault_drill(
        "lost-lock",
        |b| b.station.faults().lose_lock(),
        nothing,
        Expected::Recovers,
    );
}

#[test]
fn a_vanished_table_stops_the_run_and_it_resumes() {
    fault_drill(
        "vanished-table",
        |b| b.table.faults().vanish_after(1),
        nothing,
        Expected::Stops {
            instrument: "table",
            reason: "1 attempt(s)",
        },
    );
}

#[test]
fn a_vanished_sensor_stops_the_run_and_it_resumes() {
    fault_drill(
        "vanished-sensor",
        |b| b.sensor.faults().vanish_after(0),
        nothing,
        Expected::Stops {
            instrument: "sensor",
            reason: "1 attempt(s)",
        },
    );
}

/// The byte ranges of the chunks holding messages in a finished recording — one per
/// position (the first chunk, with the schemas and channels, holds no message).
fn position_chunks(bytes: &[u8]) -> Vec<std::ops::Range<usize>> {
    let summary = mcap::Summary::read(bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let mut chunks: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|c| !c.message_index_offsets.is_empty())
        .map(|c| {
            let start = usize::try_from(c.chunk_start_offset).unwrap();
            start..start + usize::try_from(c.chunk_length).unwrap()
        })
        .collect();
    chunks.sort_unstable_by_key(|c| c.start);
    chunks
}

#[test]
fn a_file_cut_anywhere_keeps_every_position_completed_before_the_cut() {
    let dir = scratch();
    let out = dir.path().join("cut.mcap");
    let plan = reduced_plan(16);
    run(&plan, &out, false, &never(), |_, _| {}).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    let chunks = position_chunks(&bytes);
    assert_eq!(
        chunks.len(),
        plan.positions().len(),
        "one chunk per position"
    );
    // Cuts at every chunk's start, inside it, just before, at and just after its end.
    let cuts = chunks
        .iter()
        .flat_map(|c| [c.start, c.start + c.len() / 2, c.end - 1, c.end, c.end + 1]);
    for cut in cuts {
        let recovered = parse_recording(&bytes[..cut], &out).unwrap();
        let complete = chunks.iter().filter(|c| c.end <= cut).count();
        assert_eq!(recovered.positions.len(), complete, "cut at byte {cut}");
        assert!(recovered.damage.is_some(), "cut at byte {cut}");
    }
}

/// Bytes 9..17 of a recording (the header record's length) set to 0xff: a length near 2⁶⁴,
/// which made the mcap crate's reader overflow and panic. A clean error, naming the file.
#[test]
fn a_record_length_near_two_to_the_64_is_a_clean_error() {
    let dir = scratch();
    let out = dir.path().join("ff.mcap");
    run(&reduced_plan(16), &out, false, &never(), |_, _| {}).unwrap();
    let mut bytes = std::fs::read(&out).unwrap();
    bytes[9..17].fill(0xff);
    let error = parse_recording(&bytes, &out).unwrap_err().to_string();
    assert!(
        error.contains("ff.mcap") && error.contains("not an MCAP recording"),
        "{error}"
    );
    // The same length on every record in turn: never a panic, the positions before it kept.
    let clean = std::fs::read(&out).unwrap();
    let chunks = position_chunks(&clean);
    for (k, chunk) in chunks.iter().enumerate() {
        let mut bytes = clean.clone();
        bytes[chunk.start + 1..chunk.start + 9].fill(0xff);
        let recovered = parse_recording(&bytes, &out).unwrap();
        assert_eq!(recovered.positions.len(), k, "length of chunk {k} damaged");
        let damage = recovered.damage.expect("damage reported").to_string();
        assert!(damage.contains("is cut off"), "{damage}");
    }
}

/// One digit changed inside a chunk's message: the chunk's CRC no longer matches, and the
/// reader says which chunk and where, keeps the positions before it, and says how to finish.
#[test]
fn a_flipped_byte_in_a_chunk_is_reported_with_its_position() {
    let dir = scratch();
    let out = dir.path().join("flipped.mcap");
    let plan = reduced_plan(16);
    run(&plan, &out, false, &never(), |_, _| {}).unwrap();
    let mut bytes = std::fs::read(&out).unwrap();
    let chunks = position_chunks(&bytes);
    let damaged = 3;
    let chunk = &chunks[damaged];
    // A digit inside the position's JSON (the chunk's last bytes are its message).
    let digit = (chunk.start..chunk.end)
        .rev()
        .find(|&i| bytes[i].is_ascii_digit())
        .expect("the message has digits");
    bytes[digit] = if bytes[digit] == b'9' {
        b'1'
    } else {
        bytes[digit] + 1
    };
    let recovered = parse_recording(&bytes, &out).unwrap();
    assert_eq!(recovered.positions.len(), damaged);
    // Chunk 1 holds the schemas and channels: position k (from 0) is in chunk k + 2.
    let expected = format!(
        "read {damaged} of {} positions; chunk {} damaged (CRC mismatch) at byte {}; `tscal acquire --resume {}` finishes it",
        plan.positions().len(),
        damaged + 2,
        tscal_acquire::scan::grouped(chunk.start as u64),
        out.display()
    );
    assert_eq!(
        recovered.shortfall(&out).as_deref(),
        Some(expected.as_str())
    );
    // Loading it as a dataset gives the intact positions and says what is missing.
    std::fs::write(&out, &bytes).unwrap();
    let loaded = tscal_acquire::load_run_file(&out).unwrap();
    assert_eq!(loaded.shortfall.as_deref(), Some(expected.as_str()));
}

/// A byte changed outside the chunks (the header's profile) is caught by the data section's
/// CRC.
#[test]
fn a_flipped_byte_outside_the_chunks_is_caught_by_the_data_section_crc() {
    let dir = scratch();
    let out = dir.path().join("header.mcap");
    run(&reduced_plan(16), &out, false, &never(), |_, _| {}).unwrap();
    let mut bytes = std::fs::read(&out).unwrap();
    let at = bytes
        .windows(5)
        .position(|w| w == b"tscal")
        .expect("the header's profile");
    bytes[at] = b'T';
    let recovered = parse_recording(&bytes, &out).unwrap();
    let damage = recovered.damage.expect("damage found").to_string();
    assert!(
        damage.contains("data section's CRC does not match"),
        "{damage}"
    );
}

#[test]
fn ctrl_c_stops_after_the_position_and_a_cut_off_file_resumes_to_the_uninterrupted_run() {
    let plan = calibratable_plan();
    let dir = scratch();
    let out = dir.path().join("interrupted.mcap");
    let stop = never();
    let outcome = run(&plan, &out, false, &stop, |done, _| {
        if done == 9 {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(outcome, Outcome::Interrupted { recorded: 9 });
    let bytes = std::fs::read(&out).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "a complete file"
    );

    // A crash cuts the file inside the 7th position's chunk: 6 positions survive.
    let chunks = position_chunks(&bytes);
    std::fs::write(&out, &bytes[..chunks[6].end - 10]).unwrap();
    let recovered = read_recording(&out).unwrap();
    assert!(recovered.damage.is_some());
    assert_eq!(recovered.positions.len(), 6);
    let outcome = run(&plan, &out, true, &never(), |_, _| {}).unwrap();
    assert_eq!(
        outcome,
        Outcome::Completed {
            recorded: plan.positions().len() - 6
        }
    );
    let dataset = load_any(&out).unwrap();
    assert_reference_numbers(&dataset, &[]);
    assert_calibrates(&out);
}

/// The simulated bench's configuration with a BWSENSING inclinometer instead of the Modbus one.
fn bwsensing_config() -> InstrumentsConfig {
    let sim = SimConfig::default();
    let mut config = simulated::instruments_config(&sim, TIMEOUT);
    config.inclinometer.serial = tscal_drivers::serial::SerialSettings::bwsensing();
    config.inclinometer.protocol = InclinometerProtocol::Bwsensing(BwConfig {
        instrument: "virtual BWSENSING inclinometer".into(),
        address: 0,
        timeout: TIMEOUT,
        range_rad: sim.inclinometer.range_deg.to_radians(),
    });
    config
}

#[test]
fn a_configured_bench_opened_by_port_names_records_a_run() {
    let sim = SimConfig::default();
    let config = bwsensing_config();
    let mut bench = simulated::spawn(&sim, &config, &Quirks::none(), SEED, 0).unwrap();
    // The host ends stay open here; the drivers open the same ptys again by name.
    let ports = bench.take_ports(&config).unwrap().unwrap();
    let name = |port: &serialport::TTYPort| serialport::SerialPort::name(port).unwrap();
    let names = PortNames {
        station: name(&ports.station),
        table: name(&ports.table),
        inclinometer: name(&ports.inclinometer),
        sensor: name(&ports.sensor),
    };
    let mut instruments = config.open(&names).unwrap();
    let plan = reduced_plan(16);
    let dir = scratch();
    let out = dir.path().join("configured.mcap");
    let descriptions = config.descriptions(&names);
    let target = Target {
        out: &out,
        resume: None,
        bench: &descriptions,
    };
    let outcome = record(
        &mut instruments,
        &plan,
        &target,
        &descriptions,
        &never(),
        &mut tscal_acquire::sequencer::NoProgress,
    )
    .unwrap();
    assert_eq!(
        outcome,
        Outcome::Completed {
            recorded: plan.positions().len()
        }
    );
    let recovered = read_recording(&out).unwrap();
    let inclinometer = &recovered.instruments["inclinometer"];
    assert!(
        inclinometer.starts_with("BWSENSING on /dev/") && inclinometer.ends_with("at 9600 8N1"),
        "{inclinometer}"
    );
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
    drop(ports);
}

#[path = "../../../fuzz/corpus_check.rs"]
mod corpus_check;

/// The fuzz target's minimised corpus (`fuzz/corpus/mcap_recording/`), run through the same check as
/// the fuzzer, so that every test run covers it without one.
#[test]
fn mcap_recording_corpus() {
    corpus_check::run("mcap_recording", tscal_acquire::fuzzing::mcap_recording);
}

/// The plan of the quirk tests: every 16th position of each run.
fn quirk_plan() -> Plan {
    reduced_plan(16)
}

/// The simulated bench's configuration.
fn sim_config() -> InstrumentsConfig {
    simulated::instruments_config(&SimConfig::default(), TIMEOUT)
}

/// Records `plan` on a bench with `quirks` through `config`, with the run's log captured as
/// `tscal acquire` captures it, and reads the recording back.
fn record_quirky(
    name: &str,
    config: &InstrumentsConfig,
    quirks: &Quirks,
    plan: &Plan,
) -> (
    tempfile::TempDir,
    std::path::PathBuf,
    tscal_acquire::Recovered,
) {
    use tracing_subscriber::layer::SubscriberExt;
    let dir = scratch();
    let out = dir.path().join(format!("{name}.mcap"));
    let log = tscal_acquire::log::LogQueue::default();
    let subscriber = tracing_subscriber::registry().with(log.layer(tracing::Level::INFO));
    let outcome = tracing::subscriber::with_default(subscriber, || {
        let sim = SimConfig::default();
        let (_bench, mut instruments) = simulated::start(&sim, config, quirks, SEED, 0).unwrap();
        instruments.log = log.clone();
        let descriptions = descriptions();
        let target = Target {
            out: &out,
            resume: None,
            bench: &descriptions,
        };
        record(
            &mut instruments,
            plan,
            &target,
            &descriptions,
            &never(),
            &mut tscal_acquire::sequencer::NoProgress,
        )
    });
    assert_eq!(
        outcome.unwrap(),
        Outcome::Completed {
            recorded: plan.positions().len()
        }
    );
    let recovered = read_recording(&out).unwrap();
    (dir, out, recovered)
}

/// The messages of the recording's `/log` channel.
fn log_lines(recovered: &tscal_acquire::Recovered) -> Vec<String> {
    recovered
        .messages
        .iter()
        .filter(|m| m.topic == Topic::Log)
        .map(|m| {
            let message: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            message["message"].as_str().unwrap().to_owned()
        })
        .collect()
}

fn station_quirks(quirks: Ts15Quirks) -> Quirks {
    Quirks {
        station: quirks,
        ..Quirks::none()
    }
}

#[test]
fn a_station_that_sends_decimals_is_read() {
    let quirks = station_quirks(Ts15Quirks {
        decimals: true,
        ..Ts15Quirks::default()
    });
    let plan = quirk_plan();
    let (_dir, out, _) = record_quirky("decimals", &sim_config(), &quirks, &plan);
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
}

#[test]
fn repeat_codes_are_repeated_and_logged_into_the_recording() {
    let quirks = station_quirks(Ts15Quirks {
        repeat_rate: 0.2,
        seed: SEED,
        ..Ts15Quirks::default()
    });
    let plan = quirk_plan();
    let (_dir, out, recovered) = record_quirky("repeats", &sim_config(), &quirks, &plan);
    let lines = log_lines(&recovered);
    let repeats = lines
        .iter()
        .filter(|l| l.contains("asks to repeat the measurement"))
        .count();
    // About 18 positions × 3 measurements at 20 %: about 10.
    assert!(repeats >= 3, "{lines:#?}");
    assert!(
        lines
            .iter()
            .any(|l| l.contains("TMC_BUSY") || l.contains("1293")),
        "{lines:#?}"
    );
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
}

#[test]
fn a_station_in_face_two_is_turned_to_face_one_before_the_first_position() {
    let quirks = station_quirks(Ts15Quirks {
        start_face: tscal_drivers::geocom::rpc::Face::Two,
        ..Ts15Quirks::default()
    });
    let plan = quirk_plan();
    let (_dir, out, recovered) = record_quirky("face-two", &sim_config(), &quirks, &plan);
    let lines = log_lines(&recovered);
    assert!(
        lines.iter().any(|l| l.contains("turned it to face I")),
        "{lines:#?}"
    );
    // V in face I (≈ 90°, not ≈ 270°) at every position, as the simulation's.
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
}

#[test]
fn an_unreferenced_table_of_another_resolution_is_homed_and_read_at_its_own_scale() {
    let quirks = Quirks {
        stage: VirtualStage {
            resolution: 128,
            referenced_at_power_up: false,
            ..VirtualStage::default()
        },
        ..Quirks::none()
    };
    let plan = quirk_plan();
    let (_dir, out, recovered) = record_quirky("stage", &sim_config(), &quirks, &plan);
    let axes = &recovered.instruments["table axes"];
    // 128 microsteps a step: twice the factory 64's native units per turn.
    assert_eq!(axes.matches(", homed").count(), 3, "{axes}");
    assert_eq!(axes.matches("128 microsteps/step").count(), 3, "{axes}");
    let scales: Vec<f64> = axes
        .split(" units/rad")
        .filter_map(|before| before.rsplit("= ").next()?.parse().ok())
        .collect();
    assert_eq!(scales.len(), 3, "{axes}");
    for scale in scales {
        assert!((scale / 2e12 - 1.0).abs() < 1e-12, "{axes}");
    }
    assert!(
        log_lines(&recovered)
            .iter()
            .any(|l| l.contains("homing an unreferenced axis")),
        "the homing is in the recording's log"
    );
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
}

#[test]
fn with_homing_refused_an_unreferenced_table_stops_the_start_naming_the_axis() {
    let mut config = sim_config();
    config.table.homing = tscal_drivers::table::zaber::HomingPolicy::Refuse;
    let quirks = Quirks {
        stage: VirtualStage::default(),
        ..Quirks::none()
    };
    let e = simulated::start(&SimConfig::default(), &config, &quirks, SEED, 0).unwrap_err();
    let message = e.to_string();
    assert!(
        message.contains("axis 1 of device 1 is not referenced (WR"),
        "{message}"
    );
}

#[test]
fn the_inclinometer_line_is_set_up_8e1() {
    let config = sim_config();
    let names = PortNames {
        station: "s".into(),
        table: "t".into(),
        inclinometer: "i".into(),
        sensor: "x".into(),
    };
    let descriptions = config.descriptions(&names);
    assert_eq!(descriptions["inclinometer"], "Modbus RTU on i at 19200 8E1");
    // A pty cannot enforce parity (tscal_drivers::serial): the settings are applied as to a
    // real port and the run goes through.
    let plan = reduced_plan(64);
    record_quirky("8e1", &config, &Quirks::none(), &plan);
}

/// What a recording calibrates to: the calibrated verification's mean |deviation| (yaw,
/// pitch, roll), degrees, and the largest parameter error against the simulation's truth in
/// units of its own σ.
#[derive(Debug, Clone, Copy)]
struct Figures {
    mean_abs_deg: [f64; 3],
    worst_error_in_sigma: f64,
}

fn figures(recording: &Path) -> Figures {
    let loaded = run_from_dataset(&load_any(recording).unwrap(), recording).unwrap();
    let calibration = calibrate(&loaded.run, &CalibrationOptions::default()).unwrap();
    let file = calibration_file(&calibration, &recording.display().to_string(), 0);
    let verification = verify_variants(&file, &loaded.run).unwrap();
    let v = &verification.variants[0];
    let truth = tscal_sim::simulate(&SimConfig::default(), SEED)
        .unwrap()
        .truth;
    let worst_error_in_sigma = tscal_calibration::truth::parameter_errors(&calibration, &truth)
        .iter()
        .map(|line| line.error_in_sigma.abs())
        .fold(0.0, f64::max);
    Figures {
        mean_abs_deg: [
            v.yaw.mean_abs_deg,
            v.pitch.mean_abs_deg,
            v.roll.mean_abs_deg,
        ],
        worst_error_in_sigma,
    }
}

/// A clean run of the calibratable plan, recorded once for the comparisons below.
fn clean_figures() -> Figures {
    static CLEAN: OnceLock<Figures> = OnceLock::new();
    *CLEAN.get_or_init(|| {
        let (_dir, out, _) = record_quirky(
            "clean",
            &sim_config(),
            &Quirks::none(),
            &calibratable_plan(),
        );
        figures(&out)
    })
}

/// Whether `quirky` calibrates as well as `clean`: every mean |deviation| within the scatter
/// of a mean over 7 verification positions (≈ 29 % of it, see [`assert_calibrates`]: 3σ ≈
/// 0.9 × the clean figure, and at least 0.001° where the clean figure is tiny) of the clean
/// one, and no parameter further from the truth than 4 of its σ.
fn as_well_as(quirky: Figures, clean: Figures) -> bool {
    quirky
        .mean_abs_deg
        .iter()
        .zip(clean.mean_abs_deg)
        .all(|(q, c)| (q - c).abs() <= (0.9 * c).max(0.001))
        && quirky.worst_error_in_sigma <= 4.0
}

#[test]
fn every_quirk_at_once_records_a_run_that_calibrates_as_a_clean_one() {
    let plan = calibratable_plan();
    let (_dir, out, recovered) =
        record_quirky("every-quirk", &sim_config(), &Quirks::every(SEED), &plan);
    assert!(recovered.instruments["table axes"].contains("homed"));
    assert_calibrates(&out);
    let (quirky, clean) = (figures(&out), clean_figures());
    eprintln!("every quirk: {quirky:?}; clean: {clean:?}");
    assert!(as_well_as(quirky, clean), "{quirky:?} vs {clean:?}");
}

/// The mean of recorded minus true station readings (Hz, V) over every position, arcsec.
fn station_bias_arcsec(recording: &Path) -> [f64; 2] {
    let dataset = load_any(recording).unwrap();
    let simulation = tscal_sim::simulate(&SimConfig::default(), SEED).unwrap();
    let (sim, truth) = (&simulation.dataset, &simulation.truth);
    use std::slice::from_ref;
    let runs = [
        (
            from_ref(&dataset.default_pose),
            from_ref(&sim.default_pose),
            from_ref(&truth.default_pose),
        ),
        (
            &dataset.runs.imaging[..],
            &sim.runs.imaging[..],
            &truth.runs.imaging[..],
        ),
        (
            &dataset.runs.inclinometer[..],
            &sim.runs.inclinometer[..],
            &truth.runs.inclinometer[..],
        ),
        (
            &dataset.runs.verification[..],
            &sim.runs.verification[..],
            &truth.runs.verification[..],
        ),
    ];
    let (mut sums, mut count) = ([0.0; 2], 0.0);
    for (recorded, simulated, truths) in runs {
        for p in recorded {
            let index = simulated
                .iter()
                .position(|s| s.commanded == p.commanded)
                .expect("the simulator measured this position");
            let t = &truths[index];
            let dhz = (p.station.hz_deg - t.station.hz_deg + 180.0).rem_euclid(360.0) - 180.0;
            sums[0] += dhz * 3600.0;
            sums[1] += (p.station.v_deg - t.station.v_deg) * 3600.0;
            count += 1.0;
        }
    }
    sums.map(|s| s / count)
}

/// Two-face measurement on a station with 10″ collimation and 10″ index error records the
/// readings of a perfect station and calibrates as well as one; in face I alone the readings
/// carry the errors (Hz + c / sin V, V + i). On this bench the calibration absorbs most of
/// them (the offsets are nearly constant over the ±15° sweeps: the constant parts go into Hz₀
/// and the camera's mounting), so face I alone calibrates nearly as well; seed 7, every 4th
/// position: verification mean |dev| (yaw, pitch, roll) 0.00218°, 0.00161°, 0.00107° for the
/// perfect station, 0.00218°, 0.00164°, 0.00107° for two faces, 0.00231°, 0.00161°, 0.00107°
/// for face I alone.
#[test]
fn two_faces_cancel_collimation_and_index_errors_and_face_one_alone_does_not() {
    let plan = calibratable_plan();
    let errors = station_quirks(Ts15Quirks {
        collimation_rad: (10.0f64 / 3600.0).to_radians(),
        index_rad: (10.0f64 / 3600.0).to_radians(),
        ..Ts15Quirks::default()
    });
    let mut two_faces = sim_config();
    two_faces.station.faces = tscal_acquire::config::Faces::TwoFaces;
    let (_d1, out, recovered) = record_quirky("two-faces", &two_faces, &errors, &plan);
    let two = figures(&out);
    // Both faces are recorded, and their half differences are the station's errors (within
    // the 1″ reading noise: 0.7″ on a half difference, so 3″ is > 4σ).
    let station: serde_json::Value = recovered
        .messages
        .iter()
        .find(|m| m.topic == Topic::Station)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .unwrap();
    let pair = &station["two_faces"][0];
    assert!(
        (pair["index_error_arcsec"].as_f64().unwrap() - 10.0).abs() < 3.0,
        "{station}"
    );
    assert!(
        pair["face_two"]["v_deg"].as_f64().unwrap() > 180.0,
        "{station}"
    );
    let (_d2, out, _) = record_quirky("face-one-errors", &sim_config(), &errors, &plan);
    let one = figures(&out);
    let one_bias = station_bias_arcsec(&out);
    let clean = clean_figures();
    eprintln!(
        "perfect station: {clean:?}\ntwo faces, 10″ + 10″: {two:?}\nface I, 10″ + 10″: {one:?}"
    );
    assert!(as_well_as(two, clean), "{two:?} vs {clean:?}");
    assert!(as_well_as(one, clean), "{one:?} vs {clean:?}");
    // The readings' bias: 1″ noise per reading, 3 readings, 66 positions: ±0.1″ on a mean.
    let two_bias = station_bias_arcsec(&_d1.path().join("two-faces.mcap"));
    eprintln!("mean reading − truth (Hz, V): two faces {two_bias:?}″, face I {one_bias:?}″");
    assert!(two_bias.iter().all(|b| b.abs() < 1.0), "{two_bias:?}");
    assert!((one_bias[1] - 10.0).abs() < 1.0, "{one_bias:?}");
    // Hz carries c / sin V with V within 90° ± 3° here.
    assert!((one_bias[0] - 10.0).abs() < 1.0, "{one_bias:?}");
}
