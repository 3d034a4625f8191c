//! `tscal acquire` as a user runs it with an instruments configuration file: the simulated
//! bench opened through the file's settings, and a mistyped field refused before anything
//! starts.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use tscal_acquire::config::InclinometerProtocol;
use tscal_acquire::{InstrumentsConfig, Plan, read_recording, simulated};
use tscal_drivers::inclinometer::bwsensing::BwConfig;
use tscal_sim::SimConfig;

/// Runs the `tscal` binary.
fn tscal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(args)
        .output()
        .expect("the tscal binary runs")
}

/// The simulated bench's configuration with a BWSENSING inclinometer instead of the Modbus one.
fn bwsensing_config() -> InstrumentsConfig {
    let timeout = Duration::from_secs(3);
    let sim = SimConfig::default();
    let mut config = simulated::instruments_config(&sim, timeout);
    config.inclinometer.serial = tscal_drivers::serial::SerialSettings::bwsensing();
    config.inclinometer.protocol = InclinometerProtocol::Bwsensing(BwConfig {
        instrument: "virtual BWSENSING inclinometer".into(),
        address: 0,
        timeout,
        range_rad: sim.inclinometer.range_deg.to_radians(),
    });
    config
}

/// A directory of the test's own, removed when dropped.
fn scratch(prefix: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(prefix)
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .unwrap()
}

/// A scratch directory and a small simulated plan (seed 7) written into it.
fn scratch_with_plan(prefix: &str) -> (tempfile::TempDir, String) {
    let scratch = scratch(prefix);
    let plan = scratch.path().join("plan.json");
    let small = Plan::of_simulation(&SimConfig::default(), 7)
        .unwrap()
        .thinned(16);
    std::fs::write(&plan, small.to_json()).unwrap();
    let plan = plan.to_str().unwrap().to_owned();
    (scratch, plan)
}

#[test]
fn tscal_acquire_reads_the_instruments_configuration_file() {
    let (scratch, plan) = scratch_with_plan("acquire-config-cli-");
    let dir = scratch.path();
    let (config, out) = (dir.join("instruments.json"), dir.join("run.mcap"));
    std::fs::write(&config, bwsensing_config().to_json()).unwrap();
    let (config, plan, out) = (
        config.to_str().unwrap(),
        plan.as_str(),
        out.to_str().unwrap(),
    );
    let acquire = || {
        tscal(&[
            "acquire",
            "--simulated",
            "--every-quirk",
            "--seed",
            "7",
            "--config",
            config,
            "--plan",
            plan,
            "--out",
            out,
            "--json",
            "--log-level",
            "info",
        ])
    };
    let run = acquire();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let recovered = read_recording(Path::new(out)).unwrap();
    assert!(
        recovered.instruments["inclinometer"].contains("BWSENSING"),
        "{:?}",
        recovered.instruments
    );
    // The JSON summary, and the start-up's log on stderr: the quirky station turned to face I,
    // the unreferenced stage homed.
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["outcome"], "completed", "{summary}");
    assert_eq!(
        summary["recorded_in_this_run"], summary["planned_positions"],
        "{summary}"
    );
    assert_eq!(summary["table_axes"][2]["homed"], true, "{summary}");
    assert!(stderr.contains("turned it to face I"), "{stderr}");
    assert!(stderr.contains("homing an unreferenced axis"), "{stderr}");

    // A mistyped field is refused before anything starts, naming the field.
    let text = bwsensing_config()
        .to_json()
        .replace("\"address\": 0", "\"address\": \"zero\"");
    std::fs::write(config, text).unwrap();
    let run = acquire();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("inclinometer.protocol.bwsensing.address"),
        "{stderr}"
    );
}

#[test]
fn an_existing_recording_is_refused_kept_with_force_and_resumed_only_on_its_bench() {
    let (scratch, plan) = scratch_with_plan("acquire-existing-");
    let out = scratch.path().join("run.mcap");
    let out_arg = out.to_str().unwrap();
    let acquire = |extra: &[&str]| {
        let mut args = vec!["acquire", "--simulated", "--seed", "7", "--plan", &plan];
        args.extend_from_slice(extra);
        tscal(&args)
    };
    assert!(acquire(&["--out", out_arg]).status.success());
    let complete = std::fs::read(&out).unwrap();

    let refused = acquire(&["--out", out_arg]);
    assert_eq!(refused.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("exists (")
            && stderr.contains("positions, complete")
            && stderr.contains("--resume")
            && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        complete,
        "left byte-identical"
    );

    let forced = acquire(&["--out", out_arg, "--force"]);
    assert!(forced.status.success());
    let backup = scratch.path().join("run.mcap.~1~");
    assert_eq!(
        std::fs::read(&backup).unwrap(),
        complete,
        "kept as a backup"
    );
    assert!(read_recording(&out).unwrap().shortfall(&out).is_none());

    // Another seed is another bench: refused, naming what differs, the file untouched.
    let before = std::fs::read(&out).unwrap();
    let other = tscal(&["acquire", "--simulated", "--seed", "8", "--resume", out_arg]);
    assert_eq!(other.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&other.stderr);
    assert!(
        stderr.contains("another bench") && stderr.contains("seed 7") && stderr.contains("seed 8"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
    // The same bench resumes; the notice goes to stderr although it is not a terminal.
    let same = tscal(&["acquire", "--simulated", "--seed", "7", "--resume", out_arg]);
    assert!(same.status.success());
    assert!(String::from_utf8_lossy(&same.stderr).contains("resuming after"));
}

/// `tscal acquire --simulated --seed 3 --out OUT` (the default plan) started, returned once
/// `out` holds `bytes` bytes.
fn acquiring(out: &Path, bytes: u64) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_tscal"))
        .args(["acquire", "--simulated", "--seed", "3", "--out"])
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while std::fs::metadata(out).map_or(0, |m| m.len()) < bytes {
        assert!(started.elapsed() < Duration::from_secs(30), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

/// Sends `signal` to `child` (through kill(1): the workspace has no unsafe code for libc).
fn send(child: &std::process::Child, signal: i32) {
    let status = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Each stop signal finishes the position in progress and the file (summary and footer), and
/// the exit code is 128 + the signal's number. `bench/run_mcap_signals.sh` checks the same
/// files with the official MCAP reader.
#[cfg(unix)]
#[test]
fn each_stop_signal_finishes_the_recording_and_sets_the_exit_code() {
    let scratch = scratch("acquire-signals-");
    for (signal, name, code) in [(2, "INT", 130), (15, "TERM", 143), (1, "HUP", 129)] {
        let out = scratch.path().join(format!("{name}.mcap"));
        // Signalled once the first positions are in the file.
        let child = acquiring(&out, 40_000);
        send(&child, signal);
        let output = child.wait_with_output().unwrap();
        assert_eq!(output.status.code(), Some(code), "SIG{name}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains("--resume"), "SIG{name}: {stderr}");
        let recovered = read_recording(&out).unwrap();
        assert_eq!(recovered.damage, None, "SIG{name}: a finished file");
        assert!(
            recovered.positions.len() < recovered.planned(),
            "SIG{name}: stopped early"
        );
    }
}

#[test]
fn two_acquisitions_onto_one_file_the_second_stops_naming_the_first() {
    let scratch = scratch("acquire-twice-");
    let out = scratch.path().join("run.mcap");
    let mut first = acquiring(&out, 1);
    let second = tscal(&[
        "acquire",
        "--simulated",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(second.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        stderr.contains("being written by another process")
            && stderr.contains(&format!("pid {}", first.id())),
        "{stderr}"
    );
    send(&first, 15);
    assert_eq!(first.wait().unwrap().code(), Some(143));
    assert_eq!(read_recording(&out).unwrap().damage, None);
}
