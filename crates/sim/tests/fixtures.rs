//! The checked-in sensor fixtures (`fixtures/sensor/`) are what the simulator writes for their
//! seed and configuration: a golden test of the simulator's output. The structure (every key,
//! string, flag, count) must match exactly and every number to 1e-9 relative: the last bits of
//! a number may move when the core's arithmetic is reordered, which is not a change of the
//! simulation (byte identity of two runs is `noise.rs`'s test).
//!
//! Regenerate after an intended change with `TSCAL_UPDATE_FIXTURES=1 cargo test -p tscal-sim
//! --test suite fixtures::`, and say why in the commit.

use std::path::{Path, PathBuf};

use serde_json::Value;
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
    for (file, fresh) in [
        ("dataset.json", to_pretty_json(&simulation.dataset)),
        ("truth.json", to_pretty_json(&simulation.truth)),
    ] {
        let stored = std::fs::read_to_string(dir.join(file)).expect("fixture file");
        let (stored, fresh): (Value, Value) = (
            serde_json::from_str(&stored).expect("JSON"),
            serde_json::from_str(&fresh).expect("JSON"),
        );
        assert_close(&stored, &fresh, &format!("{name}/{file}"));
    }
    // And they load through the public loaders.
    let dataset = load_sensor_dataset(&dir.join("dataset.json")).expect("loads");
    let truth = load_sensor_truth(&dir.join("truth.json")).expect("loads");
    assert_eq!(
        dataset.runs.imaging.len(),
        simulation.dataset.runs.imaging.len()
    );
    assert_eq!(
        truth.runs.verification.len(),
        simulation.truth.runs.verification.len()
    );
}

/// Same structure, numbers equal to 1e-9 relative.
fn assert_close(stored: &Value, fresh: &Value, at: &str) {
    match (stored, fresh) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().expect("f64"), b.as_f64().expect("f64"));
            assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{at}: {a} vs {b}");
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{at}: length");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert_close(x, y, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            assert!(a.keys().eq(b.keys()), "{at}: keys");
            for (key, x) in a {
                assert_close(x, &b[key], &format!("{at}.{key}"));
            }
        }
        _ => assert_eq!(stored, fresh, "{at}"),
    }
}

#[test]
fn the_paper_bench_fixture_is_the_simulators_output() {
    check("paper-seed42", &SimConfig::default());
}

#[test]
fn the_noise_free_fixture_is_the_simulators_output() {
    check("noise-free-seed42", &SimConfig::default().noise_free());
}
