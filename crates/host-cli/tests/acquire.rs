//! `tscal acquire --simulated` end to end over pty pairs: the recording reads back as the
//! simulator's dataset of the same seed would (same scene and positions, readings within the
//! instruments' noise of the truth), and every injected fault either is recovered from or
//! stops the run with the expected error, leaving a recording that resumes to a complete run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tscal::acquire::plan::Plan;
use tscal::acquire::sequencer::{AcquireError, Outcome, PositionSummary, Progress};
use tscal::acquire::simulated::{self, SimulatedBench};
use tscal::acquire::{Target, load_any, read_recording, record};
use tscal_dataset::{Position, SensorDataset};
use tscal_sim::SimConfig;

const SEED: u64 = 7;
/// Per-exchange timeout: generous for a loaded 2-core machine, short enough for drop tests.
const TIMEOUT: Duration = Duration::from_millis(400);
const ARCSEC: f64 = 1.0 / 3600.0;

fn out_path(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("acquire");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let _ = std::fs::remove_file(&path);
    path
}

/// Every `stride`-th position of each run of the seed's plan: the positions of the full
/// plan, few enough for a debug build.
fn reduced_plan(stride: usize) -> Plan {
    let mut plan = Plan::of_simulation(&SimConfig::default(), SEED).unwrap();
    let keep = |list: &mut Vec<_>| {
        *list = list.iter().step_by(stride).copied().collect();
    };
    keep(&mut plan.runs.imaging);
    keep(&mut plan.runs.inclinometer);
    keep(&mut plan.runs.verification);
    plan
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
    let recovered = resume.then(|| read_recording(out).unwrap());
    let plan = recovered.as_ref().map_or(plan, |r| &r.plan).clone();
    let session = recovered.as_ref().map_or(0, |r| r.positions.len() as u64);
    let (bench, mut instruments) =
        simulated::start(&SimConfig::default(), SEED, session, TIMEOUT).unwrap();
    let mut hook = Hook {
        bench: &bench,
        done: 0,
        at: Box::new(at),
    };
    let target = Target {
        out,
        resume: recovered.as_ref(),
    };
    record(
        &mut instruments,
        &plan,
        &target,
        &descriptions(),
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
    let out = out_path("simulated.mcap");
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
    assert_eq!(stats.channel_count, 6);
    assert_eq!(stats.metadata_count, 2);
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
}

#[test]
fn a_dropped_or_corrupted_reply_is_retried_and_a_lost_lock_relocked() {
    let plan = reduced_plan(16);
    let out = out_path("recovers.mcap");
    let outcome = run(&plan, &out, false, &never(), |done, bench| match done {
        2 => bench.station.faults().drop_replies(1),
        3 => bench.inclinometer.faults().corrupt_replies(1),
        4 => bench.table.faults().garbage_before(1),
        5 => bench.station.faults().lose_lock(),
        6 => bench.sensor.faults().drop_replies(1),
        _ => {}
    })
    .unwrap();
    assert_eq!(
        outcome,
        Outcome::Completed {
            recorded: plan.positions().len()
        }
    );
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
}

/// Stops the run on a fault, then checks the file and resumes it to the end.
fn stops_then_resumes(name: &str, fault: fn(&SimulatedBench), instrument: &str) {
    let plan = reduced_plan(16);
    let out = out_path(name);
    let e = run(&plan, &out, false, &never(), |done, bench| {
        if done == 4 {
            fault(bench);
        }
    })
    .unwrap_err();
    let message = e.to_string();
    assert!(
        matches!(&e, AcquireError::Instrument { failure, .. } if failure.instrument.contains(instrument)),
        "{message}"
    );
    // The message names the position the run stopped at.
    let fifth = tscal::acquire::sequencer::label(&plan.positions()[4]);
    assert!(message.contains(&fifth), "{message}");
    let recovered = read_recording(&out).unwrap();
    assert_eq!(
        recovered.positions.len(),
        4,
        "the positions before the fault are recorded"
    );
    assert_eq!(recovered.damage, None, "a stopped run finishes its file");

    let outcome = run(&plan, &out, true, &never(), |_, _| {}).unwrap();
    assert_eq!(
        outcome,
        Outcome::Completed {
            recorded: plan.positions().len() - 4
        }
    );
    assert_matches_simulation(&load_any(&out).unwrap(), &plan);
}

#[test]
fn a_vanished_table_stops_the_run_and_the_recording_resumes() {
    stops_then_resumes(
        "vanished.mcap",
        |b| b.table.faults().vanish_after(1),
        "table",
    );
}

#[test]
fn a_station_that_keeps_timing_out_stops_the_run_and_the_recording_resumes() {
    stops_then_resumes(
        "timeouts.mcap",
        |b| b.station.faults().drop_replies(100),
        "TS15",
    );
}

#[test]
fn ctrl_c_stops_after_the_position_and_a_cut_off_file_resumes() {
    let plan = reduced_plan(16);
    let out = out_path("interrupted.mcap");
    let stop = never();
    let outcome = run(&plan, &out, false, &stop, |done, _| {
        if done == 6 {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(outcome, Outcome::Interrupted { recorded: 6 });
    let bytes = std::fs::read(&out).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "a complete file"
    );

    // A crash cuts the file: keep 70 %, then resume from what is readable.
    std::fs::write(&out, &bytes[..bytes.len() * 7 / 10]).unwrap();
    let recovered = read_recording(&out).unwrap();
    assert!(recovered.damage.is_some());
    let kept = recovered.positions.len();
    assert!((1..6).contains(&kept), "{kept} positions survive the cut");
    let outcome = run(&plan, &out, true, &never(), |_, _| {}).unwrap();
    assert_eq!(
        outcome,
        Outcome::Completed {
            recorded: plan.positions().len() - kept
        }
    );
    let dataset = load_any(&out).unwrap();
    assert_matches_simulation(&dataset, &plan);
}
