//! The firmware's test session: what its flash, its link and its hardware deliver, generated
//! deterministically, and the file (`crates/firmware/inputs/session.bin`) the image compiles in.
//!
//! The file format is documented in `crates/firmware/src/inputs.rs`, the firmware's reader; this
//! module is its only writer.

use tscal_core::calibration::{ObservationSigmas, SensorCalibration};
use tscal_core::inclinometer::Tilt;
use tscal_core::link::{self, Command, Frame, HostFrame, HostMessage, StationReading};
use tscal_core::table::TableAngles;
use tscal_dataset::sensor::Spot;
use tscal_sim::noise::{Noise, Stream};
use tscal_sim::render::render_spot;
use tscal_sim::simulate::build_scene;
use tscal_sim::{Bench, RenderConfig, Scene, SimConfig};

/// The input file's magic and format version (see the firmware's `inputs.rs`).
const MAGIC: [u8; 4] = *b"TSFW";
const FORMAT_VERSION: u16 = 1;
const KIND_FLASH_CALIBRATION: u8 = 1;
const KIND_HOST_BYTES: u8 = 2;
const KIND_EXPOSURE: u8 = 3;

/// The generator's seed.
const SEED: u64 = 5;
/// Number of well-formed exposures processed with a calibration.
pub const GOOD_EXPOSURES: usize = 10;

/// One step of the session.
#[derive(Debug, Clone)]
pub enum Step {
    /// The sensor starts with this flash content as its calibration blob.
    FlashCalibration(Vec<u8>),
    /// Frames the host sends; `bytes` are what the link carries (the frames encoded, possibly
    /// corrupted on purpose, in which case `corrupted` is true).
    Host {
        /// The frames as sent.
        frames: Vec<HostFrame>,
        /// Their encoding as it reaches the sensor.
        bytes: Vec<u8>,
        /// A bit of `bytes` was flipped after encoding.
        corrupted: bool,
    },
    /// A camera exposure with the inclinometer reading taken with it.
    Exposure(Exposure),
}

impl Step {
    /// A one-line description for test failures.
    pub fn describe(&self) -> String {
        match self {
            Step::FlashCalibration(blob) => {
                format!("start-up with a {}-byte flash blob", blob.len())
            }
            Step::Host {
                frames, corrupted, ..
            } => {
                let messages: Vec<_> = frames.iter().map(|f| format!("{:?}", f.msg)).collect();
                let damage = if *corrupted { " (corrupted)" } else { "" };
                format!("host frames{damage}: {}", messages.join(", "))
            }
            Step::Exposure(exposure) => format!(
                "exposure at {} µs, tilt ({:e}, {:e}) rad",
                exposure.t_us, exposure.tilt.eta, exposure.tilt.mu
            ),
        }
    }
}

/// A camera exposure's region of interest and the tilt read with it.
#[derive(Debug, Clone)]
pub struct Exposure {
    /// Sensor clock at mid-exposure, µs.
    pub t_us: u64,
    /// Inclinometer reading.
    pub tilt: Tilt,
    /// Image column of the region's first sample, px.
    pub origin_u: u16,
    /// Image row of the region's first sample, px.
    pub origin_v: u16,
    /// Region width, px.
    pub width: u16,
    /// Region height, px.
    pub height: u16,
    /// Row-major 8-bit samples.
    pub samples: Vec<u8>,
}

/// The simulated bench the exposures come from: [G] §4's sensor and noise, 8-bit 40 × 40 px
/// windows around the spot (the centroid's default 33-px window plus room for the window to
/// follow the spot).
fn bench_config() -> SimConfig {
    let mut config = SimConfig::default();
    config.spot.render = Some(RenderConfig {
        bit_depth: 8,
        window_px: Some(40),
        spot_sigma_px: 1.5,
        peak_dn: 180.0,
        background_dn: 12.0,
        gain_e_per_dn: 4.0,
        read_noise_dn: 1.5,
        ..RenderConfig::default()
    });
    config
}

/// The scene's true sensor as its calibration: what a perfect calibration would store.
pub fn calibration_of(scene: &Scene, config: &SimConfig) -> SensorCalibration {
    let focal_length_px = scene.intrinsics.ax;
    let sigmas = ObservationSigmas {
        beam: config.spot.centroid_sigma_px / focal_length_px,
        up: config.inclinometer.sigma_deg.to_radians(),
    };
    SensorCalibration::new(
        0x5CA1,
        scene.intrinsics,
        scene.c_from_r * scene.i_from_r.transpose(),
        sigmas,
        config.inclinometer.range_deg.to_radians(),
    )
    .expect("the simulated sensor's parameters form a valid calibration")
}

/// The whole session, in order. Each step's purpose is in the comment above it; the host check
/// (`firmware.rs`) states what the sensor must answer to each.
pub fn session() -> Vec<Step> {
    let config = bench_config();
    let scene = build_scene(&config, SEED).expect("the default bench builds");
    let good_blob = calibration_of(&scene, &config).encode().to_vec();
    let mut corrupt_blob = good_blob.clone();
    corrupt_blob[20] ^= 0x04; // a bit of intrinsics.ax: only the CRC can tell
    let mut bench = Bench::new(scene, &config, SEED);
    let mut positions = Noise::new(SEED, Stream::Positions);
    let mut host = HostLink::default();
    let mut clock = Clock::default();
    let mut steps = Vec::new();

    // Start-up with a corrupt flash blob: the blob's error, no calibration.
    steps.push(Step::FlashCalibration(corrupt_blob));
    steps.push(host.send(&[HostMessage::Command(Command::StartStreaming)]));
    // Uncalibrated: an observation, and no attitude.
    let (reading, exposure) = measure(&mut bench, &mut positions, &mut clock);
    steps.push(host.send(&[reading]));
    steps.push(Step::Exposure(exposure));

    // Restart with a good blob and stream attitudes.
    steps.push(Step::FlashCalibration(good_blob));
    steps.push(host.send(&[
        HostMessage::Command(Command::Ping),
        HostMessage::Command(Command::StartStreaming),
    ]));
    for _ in 0..GOOD_EXPOSURES {
        let (reading, exposure) = measure(&mut bench, &mut positions, &mut clock);
        steps.push(host.send(&[reading]));
        steps.push(Step::Exposure(exposure));
    }
    // A second exposure on the same station reading: the attitude is flagged stale.
    let (_, exposure) = measure(&mut bench, &mut positions, &mut clock);
    steps.push(Step::Exposure(exposure));

    // A frame without a spot (the laser is off): the centroid's status.
    let (_, mut dark) = measure(&mut bench, &mut positions, &mut clock);
    dark.samples = dark_window(&bench, &config, dark.width);
    steps.push(Step::Exposure(dark));

    // An inclinometer reading beyond its ±15° range: an observation, then the pipeline's status.
    let (reading, mut tilted) = measure(&mut bench, &mut positions, &mut clock);
    tilted.tilt.eta = 20f64.to_radians();
    steps.push(host.send(&[reading]));
    steps.push(Step::Exposure(tilted));

    // A host frame hit by line noise: the link's status; the next good frame is answered.
    steps.push(host.send_corrupted(&[HostMessage::Command(Command::Ping)]));
    steps.push(host.send(&[HostMessage::Command(Command::ReadCalibration)]));
    steps
}

/// Hands out the session's timestamps, 50 ms apart.
#[derive(Debug, Default)]
struct Clock {
    t_us: u64,
}

impl Clock {
    fn tick(&mut self) -> u64 {
        self.t_us += 50_000;
        self.t_us
    }
}

/// One pose of the table inside [G] §4's verification ranges, measured by the bench: the
/// station reading the host forwards, and the exposure with the tilt read with it.
fn measure(bench: &mut Bench, positions: &mut Noise, clock: &mut Clock) -> (HostMessage, Exposure) {
    let commanded = TableAngles {
        alpha: positions.symmetric(15f64.to_radians()),
        beta: positions.symmetric(12f64.to_radians()),
        gamma: positions.symmetric(10f64.to_radians()),
    };
    let measurement = bench
        .measure(0, &commanded, "")
        .expect("the bench measures inside its ranges");
    let position = &measurement.position;
    let reading = HostMessage::StationReading(StationReading {
        t_us: clock.tick(),
        angles: position.station.angles(),
    });
    let (Spot::Image(image), Some(frame)) = (&position.spot, &measurement.frame) else {
        panic!(
            "the verification ranges keep the spot on the sensor: {:?}",
            position.spot
        );
    };
    let exposure = Exposure {
        t_us: clock.tick(),
        tilt: position
            .inclinometer
            .tilt()
            .expect("the verification ranges keep the tilt in range"),
        origin_u: u16::try_from(image.origin_u_px).expect("the sensor is 1280 px wide"),
        origin_v: u16::try_from(image.origin_v_px).expect("the sensor is 1024 px high"),
        width: u16::try_from(frame.width_px()).expect("a 40-px window"),
        height: u16::try_from(frame.height_px()).expect("a 40-px window"),
        samples: eight_bit(frame.pixels()),
    };
    (reading, exposure)
}

/// A window of background and noise only: the bench's renderer with the laser off.
fn dark_window(bench: &Bench, config: &SimConfig, side: u16) -> Vec<u8> {
    let scene = bench.scene();
    let render = RenderConfig {
        peak_dn: 0.0,
        window_px: Some(u32::from(side)),
        ..config
            .spot
            .render
            .clone()
            .expect("the bench renders frames")
    };
    let centre = tscal_core::camera::Pixel {
        u: scene.intrinsics.u0,
        v: scene.intrinsics.v0,
    };
    let mut noise = Noise::new(SEED, Stream::Frames);
    let window = render_spot(centre, &scene.design, &render, &mut noise)
        .expect("the bench's render configuration is valid");
    eight_bit(window.frame.pixels())
}

/// The samples of an 8-bit frame (stored as `u16` by the dataset) as bytes.
fn eight_bit(pixels: &[u16]) -> Vec<u8> {
    pixels
        .iter()
        .map(|&p| u8::try_from(p).expect("an 8-bit frame holds values up to 255"))
        .collect()
}

/// The host's side of the link: numbers its frames.
#[derive(Debug, Default)]
struct HostLink {
    seq: u32,
}

impl HostLink {
    fn frames(&mut self, messages: &[HostMessage]) -> Vec<HostFrame> {
        messages
            .iter()
            .map(|&msg| {
                let frame = Frame { seq: self.seq, msg };
                self.seq += 1;
                frame
            })
            .collect()
    }

    fn send(&mut self, messages: &[HostMessage]) -> Step {
        let frames = self.frames(messages);
        let bytes = encode_all(&frames);
        Step::Host {
            frames,
            bytes,
            corrupted: false,
        }
    }

    fn send_corrupted(&mut self, messages: &[HostMessage]) -> Step {
        let frames = self.frames(messages);
        let mut bytes = encode_all(&frames);
        // Flip a bit in the middle of the (single) frame's stuffed bytes; it stays non-zero, so
        // the delimiters are intact and the CRC must catch it.
        let middle = bytes.len() / 2;
        bytes[middle] ^= if bytes[middle] == 0x01 { 0x02 } else { 0x01 };
        Step::Host {
            frames,
            bytes,
            corrupted: true,
        }
    }
}

fn encode_all(frames: &[HostFrame]) -> Vec<u8> {
    let mut buffer = [0u8; link::MAX_ENCODED_LEN];
    let mut bytes = Vec::new();
    for frame in frames {
        let encoded = link::encode(frame, &mut buffer).expect("a host frame always fits");
        bytes.extend_from_slice(encoded);
    }
    bytes
}

/// The session as the firmware's input file.
pub fn encode(steps: &[Step]) -> Vec<u8> {
    let mut file = Vec::new();
    file.extend_from_slice(&MAGIC);
    file.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    let count = u16::try_from(steps.len()).expect("a session has fewer than 65536 steps");
    file.extend_from_slice(&count.to_le_bytes());
    for step in steps {
        let (kind, payload) = match step {
            Step::FlashCalibration(blob) => (KIND_FLASH_CALIBRATION, blob.clone()),
            Step::Host { bytes, .. } => (KIND_HOST_BYTES, bytes.clone()),
            Step::Exposure(exposure) => (KIND_EXPOSURE, exposure_payload(exposure)),
        };
        file.push(kind);
        let len = u16::try_from(payload.len()).expect("a record is shorter than 64 KiB");
        file.extend_from_slice(&len.to_le_bytes());
        file.extend_from_slice(&payload);
    }
    file
}

fn exposure_payload(exposure: &Exposure) -> Vec<u8> {
    let mut payload = Vec::new();
    payload.extend_from_slice(&exposure.t_us.to_le_bytes());
    payload.extend_from_slice(&exposure.tilt.eta.to_le_bytes());
    payload.extend_from_slice(&exposure.tilt.mu.to_le_bytes());
    payload.extend_from_slice(&exposure.origin_u.to_le_bytes());
    payload.extend_from_slice(&exposure.origin_v.to_le_bytes());
    payload.extend_from_slice(&exposure.width.to_le_bytes());
    payload.extend_from_slice(&exposure.height.to_le_bytes());
    payload.extend_from_slice(&exposure.samples);
    payload
}
