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

#[test]
fn tscal_acquire_reads_the_instruments_configuration_file() {
    let scratch = tempfile::Builder::new()
        .prefix("acquire-config-cli-")
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .unwrap();
    let dir = scratch.path();
    let (config, plan, out) = (
        dir.join("instruments.json"),
        dir.join("plan.json"),
        dir.join("run.mcap"),
    );
    std::fs::write(&config, bwsensing_config().to_json()).unwrap();
    std::fs::write(
        &plan,
        Plan::of_simulation(&SimConfig::default(), 7)
            .unwrap()
            .thinned(16)
            .to_json(),
    )
    .unwrap();
    let (config, plan, out) = (
        config.to_str().unwrap(),
        plan.to_str().unwrap(),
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
