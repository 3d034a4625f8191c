//! The sensor firmware (`crates/firmware`) against the host build of `tscal-core`.
//!
//! - `checked_in_inputs_are_the_generators_output` (always runs): the session compiled into the
//!   image, `crates/firmware/inputs/session.bin`, is exactly what [`scenario::session`] generates.
//!   After changing the generator, rewrite the file with
//!   `TSCAL_BLESS=1 cargo test -p tscal-e2e --test firmware`.
//! - `firmware_answers_like_the_host_core` (ignored by default: it needs the image's output
//!   under qemu, which `.ci/firmware-check.sh` produces and passes in `TSCAL_FIRMWARE_OUTPUT`):
//!   every link frame the firmware sent is decoded with the host's decoder and must be, byte for
//!   byte, the frame the host build of the core computes from the same inputs. Bytes equal means
//!   every `f64` field equal to the last bit: the MCU's soft-float `f64` arithmetic
//!   (compiler-builtins) and the host's SSE2 are both IEEE-754 binary64 with round-to-nearest,
//!   Rust never fuses or reorders float operations, and `libm-force` puts every elementary function
//!   through the same pure-Rust libm on both, so the same code performs the same operations.

mod scenario;

use std::path::{Path, PathBuf};
use std::{env, fs};

use tscal_core::link::{self, Decoder, SensorFrame, SensorMessage, StatusCode};

/// The input file the firmware compiles in.
fn inputs_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates/firmware/inputs/session.bin")
}

#[test]
fn checked_in_inputs_are_the_generators_output() {
    let generated = scenario::encode(&scenario::session());
    let path = inputs_path();
    if env::var_os("TSCAL_BLESS").is_some() {
        fs::write(&path, &generated).expect("the firmware's inputs directory is writable");
    }
    let checked_in = fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        checked_in == generated,
        "{} ({} bytes) is not the generator's output ({} bytes); run \
         `TSCAL_BLESS=1 cargo test -p tscal-e2e --test firmware` and commit the file",
        path.display(),
        checked_in.len(),
        generated.len()
    );
}

/// The firmware's console output, split per input record.
#[derive(Debug, Default)]
struct FirmwareOutput {
    /// The encoded frames answering each record, in order.
    records: Vec<Vec<Vec<u8>>>,
    stack_high_water_bytes: Option<usize>,
    ended: bool,
}

impl FirmwareOutput {
    /// Parses the lines of `crates/firmware/src/report.rs`'s format; other lines are ignored.
    fn parse(text: &str) -> Self {
        let mut output = Self::default();
        for (number, line) in text.lines().enumerate() {
            let (key, value) = line.split_once(' ').unwrap_or((line, ""));
            let at = || format!("firmware output line {}: {line:?}", number + 1);
            match key {
                "record" => {
                    let index: usize = value.parse().unwrap_or_else(|_| panic!("{}", at()));
                    assert_eq!(
                        index,
                        output.records.len(),
                        "{}: records out of order",
                        at()
                    );
                    output.records.push(Vec::new());
                }
                "frame" => {
                    let bytes = hex(value).unwrap_or_else(|| panic!("{}: bad hex", at()));
                    let record = output.records.last_mut();
                    record
                        .unwrap_or_else(|| panic!("{}: frame before any record", at()))
                        .push(bytes);
                }
                "stack-high-water-bytes" => output.stack_high_water_bytes = value.parse().ok(),
                "end" => output.ended = true,
                "input-error" => panic!("the firmware could not read its inputs: {}", at()),
                _ => {}
            }
        }
        output
    }
}

fn hex(text: &str) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) {
        return None;
    }
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(text.get(i..i + 2)?, 16).ok())
        .collect()
}

/// Decodes one `frame` line with the host's decoder: exactly one good frame.
fn decode(bytes: &[u8]) -> SensorFrame {
    let mut decoder = Decoder::<SensorMessage>::new();
    let frames: Vec<_> = decoder.feed(bytes).collect();
    match frames.as_slice() {
        [Ok(frame)] => *frame,
        other => panic!("a frame line must hold one good frame, got {other:?} from {bytes:02x?}"),
    }
}

fn encode(frame: &SensorFrame) -> Vec<u8> {
    let mut buffer = [0u8; link::MAX_ENCODED_LEN];
    link::encode(frame, &mut buffer)
        .expect("sensor frames fit")
        .to_vec()
}

#[test]
#[ignore = "needs the firmware's output under qemu: run .ci/firmware-check.sh"]
fn firmware_answers_like_the_host_core() {
    let path = env::var_os("TSCAL_FIRMWARE_OUTPUT").expect(
        "TSCAL_FIRMWARE_OUTPUT names the firmware's console output (.ci/firmware-check.sh)",
    );
    let text = fs::read_to_string(&path).expect("the firmware's output is readable");
    let output = FirmwareOutput::parse(&text);
    assert!(output.ended, "the firmware did not finish its session");

    let steps = scenario::session();
    assert_eq!(
        output.records.len(),
        steps.len(),
        "one record marker per input record"
    );
    let mut oracle = oracle::Sensor::default();
    for (index, (step, sent)) in steps.iter().zip(&output.records).enumerate() {
        let expected = oracle.answer(step);
        let sent_frames: Vec<SensorFrame> = sent.iter().map(|bytes| decode(bytes)).collect();
        assert_eq!(
            sent_frames.len(),
            expected.len(),
            "record {index} ({}): the firmware sent {sent_frames:#?}, the host expects {expected:#?}",
            step.describe()
        );
        for (sent_bytes, (got, want)) in sent.iter().zip(sent_frames.iter().zip(&expected)) {
            assert!(
                *sent_bytes == encode(want),
                "record {index} ({}): frames differ\n{}",
                step.describe(),
                oracle::differences(got, want)
            );
        }
    }
    assert_session_covered(&output);
    eprintln!(
        "firmware: {} records, {} frames, bit-identical to the host; stack high water {:?} bytes",
        steps.len(),
        output.records.iter().map(Vec::len).sum::<usize>(),
        output.stack_high_water_bytes
    );
}

mod oracle;

/// The session exercises, whatever the oracle says, attitudes for the good exposures and the
/// error status of each bad input.
fn assert_session_covered(output: &FirmwareOutput) {
    let frames: Vec<SensorFrame> = output.records.iter().flatten().map(|b| decode(b)).collect();
    let attitudes = frames
        .iter()
        .filter(|f| matches!(f.msg, SensorMessage::Attitude(_)))
        .count();
    // Every good exposure and the one on a stale station reading give an attitude.
    assert_eq!(attitudes, scenario::GOOD_EXPOSURES + 1, "attitudes sent");
    let codes: Vec<StatusCode> = frames
        .iter()
        .filter_map(|f| match f.msg {
            SensorMessage::Status(status) => Some(status.code),
            _ => None,
        })
        .collect();
    for code in [
        StatusCode::CalibrationBadCrc,
        StatusCode::CentroidNoSpot,
        StatusCode::InclinometerOutOfRange,
        StatusCode::LinkCrc,
    ] {
        assert!(codes.contains(&code), "no {code} status among {codes:?}");
    }
}
