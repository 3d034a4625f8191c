//! Modbus RTU and BWSENSING scripted transactions. Frames are written out byte by byte from
//! the Modbus over Serial Line spec (test vector `01 03 00 00 00 01 84 0A`) and the BWM826
//! manual (`77 05 00 00 04 09`, BCD `00 02 01 30` = +2.0130°), not built by the driver.

use crate::common;

use std::time::Duration;

use common::{ScriptedPort, Step};
use tscal_drivers::inclinometer::bwsensing::{self, BwConfig, BwInclinometer};
use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometer, ModbusInclinometerConfig, RegisterFormat, RegisterMap,
    WordOrder,
};
use tscal_drivers::inclinometer::{Inclinometer, InclinometerFailure, TiltStatus};
use tscal_drivers::modbus::{self, FrameError, ReadFunction, ReadRequest};
use tscal_drivers::transport::{Transport, TransportError};

const READ_HOLDING: u8 = 0x03;
const READ_INPUT: u8 = 0x04;
const ILLEGAL_DATA_ADDRESS: u8 = 0x02;

fn bytes(b: &[u8]) -> Vec<u8> {
    b.to_vec()
}

#[test]
fn modbus_crc_test_vector() {
    assert_eq!(modbus::crc16(b"123456789"), 0x4B37);
    let request = ReadRequest {
        slave: 1,
        function: ReadFunction::Holding,
        start: 0,
        count: 1,
    };
    assert_eq!(
        request.encode(),
        [0x01, READ_HOLDING, 0x00, 0x00, 0x00, 0x01, 0x84, 0x0A]
    );
    assert_eq!(ReadRequest::parse(&request.encode()), Ok(request));
}

fn int16_map() -> ModbusInclinometerConfig {
    ModbusInclinometerConfig {
        instrument: "inclinometer (scripted)".into(),
        timeout: Duration::from_millis(100),
        map: RegisterMap {
            slave: 0x11,
            function: ReadFunction::Input,
            eta: AngleRegister {
                address: 0x0010,
                format: RegisterFormat::I16,
                deg_per_unit: 0.001,
            },
            mu: AngleRegister {
                address: 0x0011,
                format: RegisterFormat::I16,
                deg_per_unit: 0.001,
            },
            status: Some(0x0012),
            range_rad: 15f64.to_radians(),
        },
    }
}

/// A frame with its CRC appended, low byte first, computed independently here (bitwise
/// CRC-16/MODBUS) so the test does not trust the driver's table.
fn with_crc(body: &[u8]) -> Vec<u8> {
    let mut crc: u16 = 0xFFFF;
    for &b in body {
        crc ^= u16::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xA001
            } else {
                crc >> 1
            };
        }
    }
    let mut frame = body.to_vec();
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

#[test]
fn modbus_int16_map_reads_both_axes_and_status() {
    let request = with_crc(&[0x11, READ_INPUT, 0x00, 0x10, 0x00, 0x03]);
    // η = +1.234°, μ = −0.5° (0xFE0C = −500), status 0; then η = 16° (over range), status 0;
    // then a device flag.
    let mut port = ScriptedPort::new([
        Step::Expect(request.clone()),
        Step::Reply(with_crc(&[
            0x11, READ_INPUT, 0x06, 0x04, 0xD2, 0xFE, 0x0C, 0x00, 0x00,
        ])),
        Step::Expect(request.clone()),
        Step::Reply(with_crc(&[
            0x11, READ_INPUT, 0x06, 0x3E, 0x80, 0x00, 0x00, 0x00, 0x00,
        ])),
        Step::Expect(request.clone()),
        Step::Reply(with_crc(&[
            0x11, READ_INPUT, 0x06, 0x00, 0x00, 0x00, 0x00, 0x00, 0x05,
        ])),
    ]);
    let mut incl = ModbusInclinometer::new(Transport::new(&mut port), int16_map()).unwrap();
    let tilt = incl.read_tilt().unwrap();
    assert!((tilt.tilt.eta - 1.234f64.to_radians()).abs() < 1e-15);
    assert!((tilt.tilt.mu + 0.5f64.to_radians()).abs() < 1e-15);
    assert_eq!(tilt.status, TiltStatus::Valid);
    assert_eq!(incl.read_tilt().unwrap().status, TiltStatus::OverRange);
    assert_eq!(incl.read_tilt().unwrap().status, TiltStatus::DeviceFlag(5));
    drop(incl);
    port.finish();
}

#[test]
fn modbus_float_map_with_swapped_words() {
    let mut config = int16_map();
    config.map.function = ReadFunction::Holding;
    config.map.eta = AngleRegister {
        address: 0,
        format: RegisterFormat::F32(WordOrder::LowFirst),
        deg_per_unit: 1.0,
    };
    config.map.mu = AngleRegister {
        address: 2,
        format: RegisterFormat::F32(WordOrder::HighFirst),
        deg_per_unit: 1.0,
    };
    config.map.status = None;
    // 2.5f32 = 0x4020_0000, −1.0f32 = 0xBF80_0000.
    let mut port = ScriptedPort::new([
        Step::Expect(with_crc(&[0x11, READ_HOLDING, 0x00, 0x00, 0x00, 0x04])),
        Step::Reply(with_crc(&[
            0x11,
            READ_HOLDING,
            0x08,
            0x00,
            0x00,
            0x40,
            0x20,
            0xBF,
            0x80,
            0x00,
            0x00,
        ])),
    ]);
    let mut incl = ModbusInclinometer::new(Transport::new(&mut port), config).unwrap();
    let tilt = incl.read_tilt().unwrap();
    assert!((tilt.tilt.eta - 2.5f64.to_radians()).abs() < 1e-15);
    assert!((tilt.tilt.mu + 1f64.to_radians()).abs() < 1e-15);
    drop(incl);
    port.finish();
}

#[test]
fn modbus_errors_are_typed_and_carry_the_frames() {
    let request = with_crc(&[0x11, READ_INPUT, 0x00, 0x10, 0x00, 0x03]);
    let mut bad_crc = with_crc(&[0x11, READ_INPUT, 0x06, 0, 0, 0, 0, 0, 0]);
    bad_crc[9] ^= 0xFF;
    let mut port = ScriptedPort::new([
        Step::Expect(request.clone()),
        Step::Reply(with_crc(&[0x11, READ_INPUT | 0x80, ILLEGAL_DATA_ADDRESS])),
        Step::Expect(request.clone()),
        Step::Reply(bad_crc),
        Step::Expect(request.clone()),
        Step::Reply(with_crc(&[0x12, READ_INPUT, 0x06, 0, 0, 0, 0, 0, 0])),
        Step::Expect(request.clone()),
        // silence
    ]);
    let mut incl = ModbusInclinometer::new(Transport::new(&mut port), int16_map()).unwrap();
    let e = incl.read_tilt().unwrap_err();
    assert!(
        matches!(
            e.kind,
            InclinometerFailure::Modbus(FrameError::Exception(ILLEGAL_DATA_ADDRESS))
        ),
        "{e}"
    );
    assert_eq!(e.request, tscal_drivers::transport::hex(&request));
    assert!(e.reply.starts_with("11 84 02"), "{}", e.reply);
    let e = incl.read_tilt().unwrap_err();
    assert!(
        matches!(e.kind, InclinometerFailure::Modbus(FrameError::Crc { .. })),
        "{e}"
    );
    let e = incl.read_tilt().unwrap_err();
    assert!(
        matches!(
            e.kind,
            InclinometerFailure::Modbus(FrameError::WrongSlave {
                expected: 0x11,
                found: 0x12
            })
        ),
        "{e}"
    );
    last_request_times_out(incl);
    port.finish();
}

/// The script's last request goes unanswered: the read times out.
fn last_request_times_out(mut incl: impl Inclinometer) {
    let e = incl.read_tilt().unwrap_err();
    assert!(
        matches!(
            e.kind,
            InclinometerFailure::Transport(TransportError::TimedOut { .. })
        ),
        "{e}"
    );
}

#[test]
fn register_maps_too_wide_are_refused() {
    let mut config = int16_map();
    config.map.mu.address = 0x0010 + 200;
    assert!(ModbusInclinometer::new(Transport::new(ScriptedPort::new([])), config).is_err());
}

#[test]
fn bwsensing_golden_frames() {
    assert_eq!(
        bwsensing::decode_bcd_deg([0x00, 0x02, 0x01, 0x30]),
        Some(2.013)
    );
    assert_eq!(
        bwsensing::decode_bcd_deg([0x10, 0x00, 0x51, 0x20]),
        Some(-0.512)
    );
    assert_eq!(
        bwsensing::decode_bcd_deg([0x10, 0x26, 0x87, 0x60]),
        Some(-26.876)
    );
    assert_eq!(bwsensing::decode_bcd_deg([0x20, 0x00, 0x00, 0x00]), None);
    assert_eq!(bwsensing::decode_bcd_deg([0x0A, 0x00, 0x00, 0x00]), None);
    assert_eq!(
        bwsensing::encode_bcd_deg(-26.876),
        Some([0x10, 0x26, 0x87, 0x60])
    );
    let request = bwsensing::Frame {
        address: 0,
        command: 0x04,
        data: Vec::new(),
    };
    assert_eq!(request.encode(), [0x77, 0x05, 0x00, 0x00, 0x04, 0x09]);
}

/// The manual's example reply with Z = 0: the sum 0x11 + 0x84 + … + 0x20 = 0x149 → CS 0x49.
const GOLDEN_REPLY: [u8; 18] = [
    0x77, 0x11, 0x00, 0x00, 0x84, 0x00, 0x02, 0x01, 0x30, 0x10, 0x00, 0x51, 0x20, 0x00, 0x00, 0x00,
    0x00, 0x49,
];

fn bw_config() -> BwConfig {
    BwConfig {
        instrument: "BWM826 (scripted)".into(),
        address: 0,
        timeout: Duration::from_millis(100),
        range_rad: 15f64.to_radians(),
    }
}

#[test]
fn bwsensing_reads_x_and_y_and_skips_leading_garbage() {
    let request = bytes(&[0x77, 0x05, 0x00, 0x00, 0x04, 0x09]);
    let mut noisy = vec![0x00, 0xFF, 0x13];
    noisy.extend_from_slice(&GOLDEN_REPLY);
    let mut port = ScriptedPort::new([
        Step::Expect(request.clone()),
        Step::Reply(GOLDEN_REPLY.to_vec()),
        Step::Expect(request.clone()),
        Step::Reply(noisy),
    ]);
    let mut incl = BwInclinometer::new(Transport::new(&mut port), bw_config());
    for _ in 0..2 {
        let tilt = incl.read_tilt().unwrap();
        assert!((tilt.tilt.eta - 2.013f64.to_radians()).abs() < 1e-15);
        assert!((tilt.tilt.mu + 0.512f64.to_radians()).abs() < 1e-15);
        assert_eq!(tilt.status, TiltStatus::Valid);
    }
    drop(incl);
    port.finish();
}

#[test]
fn bwsensing_errors() {
    let request = bytes(&[0x77, 0x05, 0x00, 0x00, 0x04, 0x09]);
    let mut bad_sum = GOLDEN_REPLY;
    bad_sum[17] = 0x48;
    let mut bad_bcd = GOLDEN_REPLY;
    bad_bcd[5] = 0x0A;
    bad_bcd[17] = bad_bcd[17].wrapping_add(0x0A);
    let mut port = ScriptedPort::new([
        Step::Expect(request.clone()),
        Step::Reply(bad_sum.to_vec()),
        Step::Expect(request.clone()),
        Step::Reply(bad_bcd.to_vec()),
        Step::Expect(request.clone()),
        Step::Reply(vec![0x77, 0x11, 0x00]), // cut off
    ]);
    let mut incl = BwInclinometer::new(Transport::new(&mut port), bw_config());
    let e = incl.read_tilt().unwrap_err();
    assert!(
        matches!(
            e.kind,
            InclinometerFailure::Bwsensing(bwsensing::FrameError::Checksum {
                received: 0x48,
                computed: 0x49
            })
        ),
        "{e}"
    );
    assert_eq!(e.request, "77 05 00 00 04 09");
    let e = incl.read_tilt().unwrap_err();
    assert!(
        matches!(
            e.kind,
            InclinometerFailure::Bwsensing(bwsensing::FrameError::BadBcd(_))
        ),
        "{e}"
    );
    last_request_times_out(incl);
    port.finish();
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(20_000)))]

        #[test]
        fn frame_parsers_never_panic(frame in proptest::collection::vec(any::<u8>(), 0..40)) {
            let _ = ReadRequest::parse(&frame);
            let request = ReadRequest { slave: 1, function: ReadFunction::Input, start: 0, count: 3 };
            let _ = request.parse_reply(&frame);
            let _ = bwsensing::Frame::parse(&frame);
            let _ = bwsensing::decode_angles(&frame);
        }

        #[test]
        fn bcd_round_trips(tenths_of_millideg in -9_999_999i32..=9_999_999) {
            let deg = f64::from(tenths_of_millideg) / 10_000.0;
            let encoded = bwsensing::encode_bcd_deg(deg).unwrap();
            prop_assert_eq!(bwsensing::decode_bcd_deg(encoded), Some(deg));
        }

        #[test]
        fn modbus_reply_round_trips(registers in proptest::collection::vec(any::<u16>(), 1..125), slave: u8) {
            let count = u16::try_from(registers.len()).unwrap();
            let request = ReadRequest { slave, function: ReadFunction::Holding, start: 7, count };
            prop_assert_eq!(request.parse_reply(&request.encode_reply(&registers)), Ok(registers));
        }
    }

    // Each case waits out a 1 ms timeout; fewer cases keep this to seconds, and the parsers
    // themselves are fuzzed with 20 000 cases above.
    proptest! {
        #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(2_000)))]

        #[test]
        fn drivers_never_panic_on_random_replies(reply in proptest::collection::vec(any::<u8>(), 0..30)) {
            let request = with_crc(&[0x11, READ_INPUT, 0x00, 0x10, 0x00, 0x03]);
            let mut config = int16_map();
            config.timeout = Duration::from_millis(1);
            let mut port = ScriptedPort::new([Step::Expect(request), Step::Reply(reply.clone())]);
            let _ = ModbusInclinometer::new(Transport::new(&mut port), config).unwrap().read_tilt();
            let mut bw = bw_config();
            bw.timeout = Duration::from_millis(1);
            let mut port = ScriptedPort::new([Step::Expect(bytes(&[0x77, 0x05, 0x00, 0x00, 0x04, 0x09])), Step::Reply(reply)]);
            let _ = BwInclinometer::new(Transport::new(&mut port), bw).read_tilt();
        }

    }
}

/// A register map as a user writes it in a configuration file.
#[test]
fn register_map_from_a_config_file() {
    let json = r#"{
        "instrument": "SUBSEA-2 on /dev/ttyUSB2",
        "timeout_ms": 500,
        "map": {
            "slave": 17,
            "function": "Input",
            "eta": { "address": 16, "format": "I16", "deg_per_unit": 0.001 },
            "mu": { "address": 17, "format": "I16", "deg_per_unit": 0.001 },
            "status": 18,
            "range_rad": 0.2617993877991494
        }
    }"#;
    let mut expected = int16_map();
    expected.instrument = "SUBSEA-2 on /dev/ttyUSB2".into();
    expected.timeout = Duration::from_millis(500);
    let parsed: ModbusInclinometerConfig = serde_json::from_str(json).unwrap();
    assert_eq!(parsed, expected);
    let float_map = r#"{ "address": 0, "format": { "F32": "LowFirst" }, "deg_per_unit": 1.0 }"#;
    let register: AngleRegister = serde_json::from_str(float_map).unwrap();
    assert_eq!(register.format, RegisterFormat::F32(WordOrder::LowFirst));
}
