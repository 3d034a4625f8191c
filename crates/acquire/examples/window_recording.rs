//! Writes a recording of the paper's simulated bench (seed 1: 1 + 208 + 25 + 27 = 261
//! positions) as a sensor that sends its pixels rather than its centroid would leave it: every
//! position with a 64 × 64 8-bit raw window (`/sensor/raw_window`, `foxglove.RawImage`) and no
//! centroid, so `tscal calibrate sensor` takes the spots from the windows with the firmware's
//! centroid. The input of `bench/run_windows_to_calibration.sh`.
//!
//! ```text
//! cargo run --release -p tscal-acquire --features simulated --example window_recording -- OUT.mcap
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;

use tscal_acquire::plan::{Plan, RunKind};
use tscal_acquire::recording::{FoxgloveTime, PositionMessage, RecordingWriter};
use tscal_acquire::topics::{RawImageMessage, Topic};
use tscal_dataset::Spot;
use tscal_sim::{RenderConfig, SimConfig};

const SEED: u64 = 1;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: window_recording OUT.mcap")?,
    );
    let mut config = SimConfig::default();
    // An 8-bit camera: the spot peaks at 200 DN over 16 DN.
    config.spot.render = Some(RenderConfig {
        bit_depth: 8,
        window_px: Some(64),
        peak_dn: 200.0,
        background_dn: 16.0,
        ..RenderConfig::default()
    });
    let simulation = tscal_sim::simulate(&config, SEED)?;
    let plan = Plan::of_simulation(&config, SEED)?;
    let frames: BTreeMap<&str, _> = simulation
        .images
        .iter()
        .map(|(file, frame)| (file.as_str(), frame))
        .collect();
    let identities = BTreeMap::from([(
        "simulation".to_owned(),
        format!("tscal-sim default bench, seed {SEED}, 64 × 64 8-bit raw windows"),
    )]);
    let mut writer = RecordingWriter::create(&out, &plan, &identities, &identities)?;
    let dataset = &simulation.dataset;
    let runs = [
        (
            RunKind::Default,
            std::slice::from_ref(&dataset.default_pose),
        ),
        (RunKind::Imaging, dataset.runs.imaging.as_slice()),
        (RunKind::Inclinometer, dataset.runs.inclinometer.as_slice()),
        (RunKind::Verification, dataset.runs.verification.as_slice()),
    ];
    let mut t = 1_700_000_000_000_000_000u64;
    for (run, positions) in runs {
        for position in positions {
            t += 1_000_000_000;
            let timestamp = FoxgloveTime::from_ns(t);
            let mut position = position.clone();
            if let Spot::Image(image) = &position.spot {
                let frame = frames[image.file.as_str()];
                // 8-bit values fit a byte.
                let pixels: Vec<u8> = frame.pixels().iter().map(|&p| p as u8).collect();
                let window = RawImageMessage::mono8(
                    (image.origin_u_px, image.origin_v_px),
                    frame.width_px(),
                    frame.height_px(),
                    &pixels,
                    timestamp,
                );
                writer.write_json(Topic::RawWindow, t, &window)?;
                position.spot = Spot::NoSpot;
            }
            let id = position.id;
            writer.write_json(
                Topic::Position,
                t,
                &PositionMessage {
                    timestamp,
                    run,
                    id,
                    position,
                },
            )?;
        }
    }
    writer.finish()?;
    println!("{}: {} positions", out.display(), plan.positions().len());
    Ok(())
}
