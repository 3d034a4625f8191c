//! The checked-in sensor fixtures (`fixtures/sensor/`) are exactly what the simulator writes
//! for their seed and configuration: a golden test of the simulator's output, byte for byte,
//! and so of its determinism across machines.
//!
//! Regenerate after an intended change with `TSCAL_UPDATE_FIXTURES=1 cargo test -p tscal-sim
//! --test fixtures`, and say why in the commit.

use std::path::{Path, PathBuf};

use tscal_dataset::{load_sensor_dataset, load_sensor_truth, to_pretty_json};
use tscal_sim::{SimConfig, simulate};

/// The fixtures' seed.
const SEED: u64 = 42;

fn fixture_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/sensor")
        .join(name)
}

fn check(name: &str, config: &SimConfig) {
    let dir = fixture_dir(name);
    let simulation = simulate(config, SEED).expect("simulates");
    if std::env::var_os("TSCAL_UPDATE_FIXTURES").is_some() {
        simulation.write(&dir, true).expect("writes the fixture");
    }
    let dataset = std::fs::read_to_string(dir.join("dataset.json")).expect("fixture dataset");
    let truth = std::fs::read_to_string(dir.join("truth.json")).expect("fixture truth");
    assert!(
        dataset == to_pretty_json(&simulation.dataset),
        "{name}/dataset.json differs from the simulator's output"
    );
    assert!(
        truth == to_pretty_json(&simulation.truth),
        "{name}/truth.json differs from the simulator's output"
    );
    // And they load through the public loaders.
    assert_eq!(
        load_sensor_dataset(&dir.join("dataset.json")).expect("loads"),
        simulation.dataset
    );
    assert_eq!(
        load_sensor_truth(&dir.join("truth.json")).expect("loads"),
        simulation.truth
    );
}

#[test]
fn the_paper_bench_fixture_is_the_simulators_output() {
    check("paper-seed42", &SimConfig::default());
}

#[test]
fn the_noise_free_fixture_is_the_simulators_output() {
    check("noise-free-seed42", &SimConfig::default().noise_free());
}
