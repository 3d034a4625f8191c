//! GeoCOM golden strings and scripted sessions. Protocol constants (RPC numbers, return codes,
//! the CRC test vector) are written out here from the GeoCOM Reference Manual v1.50 and
//! GeoComPy, not taken from the implementation.

use crate::common;

use std::time::Duration;

use common::{ScriptedPort, expect, reply};
use tscal_drivers::geocom::codec::{self, FieldError, ParseError, Value};
use tscal_drivers::geocom::rpc::*;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig, GeoComFailure, ReturnCode};
use tscal_drivers::transport::{Transport, TransportError};

const COM_NULLPROC: u16 = 0;
const COM_GETSWVERSION: u16 = 110;
const TMC_GETANGLE1: u16 = 2003;
const TMC_DOMEASURE: u16 = 2008;
const TMC_GETANGLE5: u16 = 2107;
const TMC_GETSIMPLEMEA: u16 = 2108;
const TMC_GETFULLMEAS: u16 = 2167;
const CSV_GETINSTRUMENTNO: u16 = 5003;
const CSV_GETINSTRUMENTNAME: u16 = 5004;
const MOT_READLOCKSTATUS: u16 = 6021;
const AUT_LOCKIN: u16 = 9013;
const AUT_FINEADJUST: u16 = 9037;
const BAP_SETPRISMTYPE: u16 = 17008;
const AUS_SETUSERATRSTATE: u16 = 18005;
const AUS_SETUSERLOCKSTATE: u16 = 18007;
const AUS_GETUSERLOCKSTATE: u16 = 18008;

#[test]
fn rpc_numbers_match_the_manual() {
    assert_eq!(NullProc::NUMBER, COM_NULLPROC);
    assert_eq!(GetSwVersion::NUMBER, COM_GETSWVERSION);
    assert_eq!(GetAngle1::NUMBER, TMC_GETANGLE1);
    assert_eq!(DoMeasure::NUMBER, TMC_DOMEASURE);
    assert_eq!(GetAngle5::NUMBER, TMC_GETANGLE5);
    assert_eq!(GetSimpleMea::NUMBER, TMC_GETSIMPLEMEA);
    assert_eq!(GetFullMeas::NUMBER, TMC_GETFULLMEAS);
    assert_eq!(GetInstrumentNo::NUMBER, CSV_GETINSTRUMENTNO);
    assert_eq!(GetInstrumentName::NUMBER, CSV_GETINSTRUMENTNAME);
    assert_eq!(ReadLockStatus::NUMBER, MOT_READLOCKSTATUS);
    assert_eq!(LockIn::NUMBER, AUT_LOCKIN);
    assert_eq!(FineAdjust::NUMBER, AUT_FINEADJUST);
    assert_eq!(SetPrismType::NUMBER, BAP_SETPRISMTYPE);
    assert_eq!(SetUserAtrState::NUMBER, AUS_SETUSERATRSTATE);
    assert_eq!(SetUserLockState::NUMBER, AUS_SETUSERLOCKSTATE);
    assert_eq!(GetUserLockState::NUMBER, AUS_GETUSERLOCKSTATE);
}

fn client(port: &mut ScriptedPort) -> GeoComClient<&mut ScriptedPort> {
    let mut config = GeoComConfig::new("TS15 (scripted)");
    config.timeout = Duration::from_millis(100);
    config.drain_quiet = Duration::from_millis(10);
    GeoComClient::new(Transport::new(port), config)
}

/// Every RPC the bench uses, in one session, byte for byte: request lines as the manual's
/// examples spell them (`%R1Q,2107:1`, `%R1Q,9037:0.0174533,0.0174533,0`) plus our TrId.
#[test]
fn golden_session_covers_every_rpc() {
    let mut port = ScriptedPort::new([
        expect("%R1Q,0,1:\r\n"),
        reply("%R1P,0,1:0\r\n"),
        expect("%R1Q,5004,2:\r\n"),
        reply("%R1P,0,2:0,\"TS15\"\r\n"),
        expect("%R1Q,5003,3:\r\n"),
        reply("%R1P,0,3:0,1234567\r\n"),
        expect("%R1Q,110,4:\r\n"),
        reply("%R1P,0,4:0,1,50,0\r\n"),
        expect("%R1Q,2003,5:1\r\n"),
        reply(
            "%R1P,0,5:0,0.785300001,1.570700002,0.0000024,4711,0.00001,-0.00002,0.000005,4700,0\r\n",
        ),
        expect("%R1Q,2107,6:0\r\n"),
        reply("%R1P,0,6:0,3.140100003,1.6\r\n"),
        expect("%R1Q,2008,7:8,1\r\n"),
        reply("%R1P,0,7:0\r\n"),
        expect("%R1Q,2108,8:5000,1\r\n"),
        reply("%R1P,0,8:0,0.1,1.55,12.3456\r\n"),
        expect("%R1Q,2167,9:5000,2\r\n"),
        reply("%R1P,0,9:0,0.2,1.56,0.0000024,0.00001,-0.00002,0.000005,12.3457,5120\r\n"),
        expect("%R1Q,17008,10:3\r\n"),
        reply("%R1P,0,10:0\r\n"),
        expect("%R1Q,18005,11:1\r\n"),
        reply("%R1P,0,11:0\r\n"),
        expect("%R1Q,18007,12:1\r\n"),
        reply("%R1P,0,12:0\r\n"),
        expect("%R1Q,18008,13:\r\n"),
        reply("%R1P,0,13:0,1\r\n"),
        expect("%R1Q,9037,14:0.0174533,0.0174533,0\r\n"),
        reply("%R1P,0,14:0\r\n"),
        expect("%R1Q,9013,15:\r\n"),
        reply("%R1P,0,15:0\r\n"),
        expect("%R1Q,6021,16:\r\n"),
        reply("%R1P,0,16:0,1\r\n"),
    ]);
    let mut ts = client(&mut port);
    ts.call(&NullProc).unwrap();
    assert_eq!(ts.call(&GetInstrumentName).unwrap().value, "TS15");
    assert_eq!(ts.call(&GetInstrumentNo).unwrap().value, 1_234_567);
    assert_eq!(
        ts.call(&GetSwVersion).unwrap().value,
        SwVersion {
            release: 1,
            version: 50,
            subversion: 0
        }
    );
    let full = ts
        .call(&GetAngle1 {
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert_eq!(
        full,
        FullAngle {
            angles: StationAngles {
                hz: 0.785300001,
                v: 1.570700002
            },
            angle_accuracy_rad: 0.0000024,
            angle_time_ms: 4711,
            cross_incl_rad: 0.00001,
            length_incl_rad: -0.00002,
            incl_accuracy_rad: 0.000005,
            incl_time_ms: 4700,
            face: Face::One,
        }
    );
    let a5 = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Measure,
        })
        .unwrap();
    assert_eq!(
        a5.value,
        StationAngles {
            hz: 3.140100003,
            v: 1.6
        }
    );
    assert_eq!(a5.warning, None);
    ts.call(&DoMeasure {
        program: MeasurePrg::RtrkDist,
        inc_mode: IncMode::Auto,
    })
    .unwrap();
    let simple = ts
        .call(&GetSimpleMea {
            wait_ms: 5000,
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert_eq!(
        simple,
        SimpleMeasurement {
            angles: StationAngles { hz: 0.1, v: 1.55 },
            slope_distance_m: Some(12.3456)
        }
    );
    let full = ts
        .call(&GetFullMeas {
            wait_ms: 5000,
            inc_mode: IncMode::Plane,
        })
        .unwrap()
        .value;
    assert_eq!(
        full,
        FullMeasurement {
            angles: StationAngles { hz: 0.2, v: 1.56 },
            angle_accuracy_rad: 0.0000024,
            cross_incl_rad: 0.00001,
            length_incl_rad: -0.00002,
            incl_accuracy_rad: 0.000005,
            slope_distance_m: Some(12.3457),
            dist_time_ms: 5120.0,
        }
    );
    ts.call(&SetPrismType {
        prism: PrismType::P360,
    })
    .unwrap();
    ts.call(&SetUserAtrState { on: true }).unwrap();
    ts.call(&SetUserLockState { on: true }).unwrap();
    assert!(ts.call(&GetUserLockState).unwrap().value);
    ts.call(&FineAdjust {
        search_hz_rad: 0.0174533,
        search_v_rad: 0.0174533,
    })
    .unwrap();
    ts.call(&LockIn).unwrap();
    assert_eq!(
        ts.call(&ReadLockStatus).unwrap().value,
        LockStatus::LockedIn
    );
    drop(ts);
    port.finish();
}

const TMC_NO_FULL_CORRECTION: u16 = 1283;
const TMC_ACCURACY_GUARANTEE: u16 = 1284;
const TMC_ANGLE_OK: u16 = 1285;
const TMC_ANGLE_NOT_FULL_CORR: u16 = 1288;
const TMC_ANGLE_NO_ACC_GUARANTY: u16 = 1289;
const TMC_DIST_PPM: u16 = 1291;
const AUT_NO_TARGET: u16 = 8710;
const GRC_NA: u16 = 27;
const COM_PROC_UNAVAIL: u16 = 3081;
const COM_SRVR_RX_CHECKSUM_ERROR: u16 = 3101;

/// The warning class: values arrive, the code is reported, and the three angle-only codes
/// void the distance.
#[test]
fn warnings_carry_values() {
    for (code, distance_valid) in [
        (TMC_NO_FULL_CORRECTION, true),
        (TMC_ACCURACY_GUARANTEE, true),
        (TMC_ANGLE_OK, false),
        (TMC_ANGLE_NOT_FULL_CORR, false),
        (TMC_ANGLE_NO_ACC_GUARANTY, false),
    ] {
        let mut port = ScriptedPort::new([
            expect("%R1Q,2108,1:1000,1\r\n"),
            reply(&format!("%R1P,0,1:{code},0.5,1.5,0\r\n")),
            expect("%R1Q,2107,2:1\r\n"),
            reply(&format!("%R1P,0,2:{code},0.25,1.25\r\n")),
        ]);
        let mut ts = client(&mut port);
        let simple = ts
            .call(&GetSimpleMea {
                wait_ms: 1000,
                inc_mode: IncMode::Auto,
            })
            .unwrap();
        assert_eq!(simple.warning.map(ReturnCode::code), Some(code));
        assert_eq!(simple.value.angles, StationAngles { hz: 0.5, v: 1.5 });
        assert_eq!(
            simple.value.slope_distance_m.is_some(),
            distance_valid,
            "code {code}"
        );
        let angles = ts
            .call(&GetAngle5 {
                inc_mode: IncMode::Auto,
            })
            .unwrap();
        assert_eq!(angles.value, StationAngles { hz: 0.25, v: 1.25 });
        drop(ts);
        port.finish();
    }
}

/// The error classes: an RPC error, a communication error without RC, and a code this driver
/// does not know — each a named failure carrying request and raw reply.
#[test]
fn errors_are_named_and_carry_the_exchange() {
    let mut port = ScriptedPort::new([
        expect("%R1Q,2108,1:1000,1\r\n"),
        reply(&format!("%R1P,0,1:{TMC_DIST_PPM},0.5,1.5,0\r\n")),
        expect("%R1Q,9037,2:0.01,0.01,0\r\n"),
        reply(&format!("%R1P,0,2:{AUT_NO_TARGET}\r\n")),
        expect("%R1Q,18005,3:1\r\n"),
        reply(&format!("%R1P,0,3:{GRC_NA}\r\n")),
        expect("%R1Q,6021,4:\r\n"),
        reply(&format!("%R1P,{COM_PROC_UNAVAIL},4:\r\n")),
        expect("%R1Q,0,5:\r\n"),
        reply("%R1P,0,5:4242\r\n"),
    ]);
    let mut ts = client(&mut port);
    let e = ts
        .call(&GetSimpleMea {
            wait_ms: 1000,
            inc_mode: IncMode::Auto,
        })
        .unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::TmcDistPpm)),
        "{e}"
    );
    assert_eq!(e.instrument, "TS15 (scripted)");
    assert_eq!(e.request, "%R1Q,2108,1:1000,1");
    assert_eq!(e.reply, format!("%R1P,0,1:{TMC_DIST_PPM},0.5,1.5,0"));
    let e = ts
        .call(&FineAdjust {
            search_hz_rad: 0.01,
            search_v_rad: 0.01,
        })
        .unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::AutNoTarget)),
        "{e}"
    );
    let e = ts.call(&SetUserAtrState { on: true }).unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::NotAvailable)),
        "{e}"
    );
    let e = ts.call(&ReadLockStatus).unwrap_err();
    assert!(
        matches!(
            e.kind,
            GeoComFailure::Communication(ReturnCode::ComProcUnavailable)
        ),
        "{e}"
    );
    let e = ts.call(&NullProc).unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::Unknown(4242))),
        "{e}"
    );
    assert!(
        e.to_string().contains("TS15 (scripted)") && e.to_string().contains("%R1Q,0,5:"),
        "{e}"
    );
    drop(ts);
    port.finish();
}

#[test]
fn return_code_classes() {
    use tscal_drivers::geocom::Class;
    assert_eq!(ReturnCode::from_code(0).class(), Class::Ok);
    for code in [1283, 1284, 1285, 1288, 1289] {
        assert_eq!(
            ReturnCode::from_code(code).class(),
            Class::Warning,
            "{code}"
        );
    }
    for code in [
        1, 2, 27, 1286, 1287, 1290, 1293, 1799, 3077, 3110, 8704, 8716, 65535,
    ] {
        assert_eq!(ReturnCode::from_code(code).class(), Class::Error, "{code}");
        assert_eq!(ReturnCode::from_code(code).code(), code);
    }
    assert_eq!(ReturnCode::from_code(3077), ReturnCode::ComTimedOut);
    assert_eq!(ReturnCode::from_code(1799), ReturnCode::MotNotLock);
    assert_eq!(
        ReturnCode::from_code(COM_SRVR_RX_CHECKSUM_ERROR),
        ReturnCode::ComServerRxChecksum
    );
}

/// GeoComPy's documented vector: CRC-16/ARC(`%R1P,0,11:0`) = 22896.
#[test]
fn checksum_golden_vector() {
    assert_eq!(codec::checksum("%R1P,0,11:0"), 22896);
    assert_eq!(
        codec::encode_reply(0, 11, 0, &[], true).unwrap(),
        "%R1P,0,11,22896:0\r\n"
    );
    let frame = codec::parse_reply("%R1P,0,11,22896:0").unwrap();
    assert!(frame.has_checksum);
    assert_eq!(frame.tr_id, Some(11));
    assert_eq!(
        codec::parse_reply("%R1P,0,11,22897:0"),
        Err(ParseError::ChecksumMismatch {
            received: 22897,
            computed: 22896
        })
    );
}

#[test]
fn checksummed_session() {
    let request = "%R1Q,0,1:";
    let crc = codec::checksum(request);
    let reply_line = "%R1P,0,1:0";
    let reply_crc = codec::checksum(reply_line);
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,0,1,{crc}:\r\n")),
        reply(&format!("%R1P,0,1,{reply_crc}:0\r\n")),
        expect(&format!("%R1Q,0,2,{}:\r\n", codec::checksum("%R1Q,0,2:"))),
        reply("%R1P,0,2:0\r\n"),
        expect(&format!("%R1Q,0,3,{}:\r\n", codec::checksum("%R1Q,0,3:"))),
        reply("%R1P,0,3,1:0\r\n"),
    ]);
    let ts = client(&mut port);
    let mut config = ts.config().clone();
    config.checksum = true;
    let mut ts = GeoComClient::new(ts.into_transport(), config);
    ts.call(&NullProc).unwrap();
    assert!(matches!(
        ts.call(&NullProc).unwrap_err().kind,
        GeoComFailure::MissingChecksum
    ));
    assert!(matches!(
        ts.call(&NullProc).unwrap_err().kind,
        GeoComFailure::Malformed(ParseError::ChecksumMismatch { received: 1, .. })
    ));
    drop(ts);
    port.finish();
}

/// A reply that arrives after its request timed out is skipped by its TrId; noise before a
/// reply on the same line is ignored; a half line left by a timeout is drained.
#[test]
fn stale_replies_and_noise_are_skipped() {
    let mut port = ScriptedPort::new([
        expect("%R1Q,2107,1:1\r\n"),
        reply("%R1P,0,1:0,0.1"), // cut off: no terminator, so the call times out
        expect("%R1Q,2107,2:1\r\n"),
        reply("%R1P,0,1:0,0.1,1.5\r\n"), // late reply to request 1
        reply("\x07\x1b#!garbage\r\n"),
        reply("~~%R1P,0,2:0,0.2,1.5\r\n"),
    ]);
    let mut ts = client(&mut port);
    let e = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap_err();
    assert!(e.is_timeout(), "{e}");
    assert_eq!(e.reply, "%R1P,0,1:0,0.1");
    // The drain before the second call throws the half line away, so it cannot merge with
    // what follows.
    let angles = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert_eq!(angles, StationAngles { hz: 0.2, v: 1.5 });
    let stats = ts.stats();
    assert_eq!(
        (stats.timeouts, stats.stale_replies, stats.noise_lines),
        (1, 1, 2)
    );
    assert_eq!(stats.drained_bytes, "%R1P,0,1:0,0.1".len() as u64);
    drop(ts);
    port.finish();
}

#[test]
fn transaction_ids_wrap_before_overflow() {
    let mut steps = Vec::new();
    for id in (1..=32767).chain(1..=2) {
        steps.push(expect(&format!("%R1Q,0,{id}:\r\n")));
        steps.push(reply(&format!("%R1P,0,{id}:0\r\n")));
    }
    let mut port = ScriptedPort::new(steps);
    let mut ts = client(&mut port);
    for _ in 0..32769 {
        ts.call(&NullProc).unwrap();
    }
    drop(ts);
    port.finish();
}

#[test]
fn wake_sends_a_bare_line_feed_first() {
    let mut port = ScriptedPort::new([
        expect("\n"),
        expect("%R1Q,0,1:\r\n"),
        reply("%R1P,0,1:0\r\n"),
    ]);
    client(&mut port).wake().unwrap();
    port.finish();
}

#[test]
fn a_reply_of_the_wrong_shape_is_a_field_error() {
    let mut port = ScriptedPort::new([
        expect("%R1Q,2107,1:1\r\n"),
        reply("%R1P,0,1:0,0.1,\"x\"\r\n"),
    ]);
    let e = client(&mut port)
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap_err();
    assert!(
        matches!(
            e.kind,
            GeoComFailure::Fields(FieldError::Invalid { index: 1, .. })
        ),
        "{e}"
    );
    port.finish();
}

#[test]
fn a_silent_instrument_times_out() {
    let mut port = ScriptedPort::new([expect("%R1Q,0,1:\r\n")]);
    let e = client(&mut port).call(&NullProc).unwrap_err();
    assert!(
        matches!(
            e.kind,
            GeoComFailure::Transport(TransportError::TimedOut { .. })
        ),
        "{e}"
    );
    assert!(e.reply.is_empty());
    port.finish();
}

#[test]
fn non_finite_parameters_are_refused() {
    let mut port = ScriptedPort::new([]);
    let e = client(&mut port)
        .call(&FineAdjust {
            search_hz_rad: f64::NAN,
            search_v_rad: 0.01,
        })
        .unwrap_err();
    assert!(matches!(e.kind, GeoComFailure::Encode(_)), "{e}");
    port.finish();
}

/// Encodings of manual §3.2.1: strings with escapes, bytes in single quotes, hex longs.
#[test]
fn value_encodings() {
    let line = codec::encode_reply(
        0,
        0,
        0,
        &[
            Value::Str("a\"b\\c%d~e,f\u{e9}\n".into()),
            Value::Byte(0x2f),
            Value::Long(-7),
            Value::Bool(true),
        ],
        false,
    )
    .unwrap();
    assert_eq!(
        line,
        "%R1P,0,0:0,\"a\\\"b\\\\c\\%d\\~e,f\\xE9\\x0A\",'2F',-7,1\r\n"
    );
    let frame = codec::parse_reply(line.trim_end()).unwrap();
    assert_eq!(frame.values.string(0).unwrap(), "a\"b\\c%d~e,f\u{e9}\n");
    assert_eq!(frame.values.byte(1).unwrap(), 0x2f);
    assert_eq!(frame.values.long(2).unwrap(), -7);
    assert!(frame.values.bool(3).unwrap());
    // The manual's CSV_GetDateTime example, and hexadecimal integers.
    let frame = codec::parse_reply("%R1P,0,0:0,1996,'07','19','10','13','2f'").unwrap();
    assert_eq!(frame.values.long(0).unwrap(), 1996);
    assert_eq!(frame.values.byte(5).unwrap(), 0x2f);
    assert_eq!(
        codec::parse_reply("%R1P,0,0:0,0x1F")
            .unwrap()
            .values
            .long(0)
            .unwrap(),
        31
    );
    assert!(
        codec::parse_reply("%R1P,0,0:0,inf")
            .unwrap()
            .values
            .double(0)
            .is_err()
    );
    assert_eq!(
        codec::encode_request(9037, 3, &[Value::Str("\u{263a}".into())], false),
        Err(codec::EncodeError::NotLatin1 {
            index: 0,
            ch: '\u{263a}'
        })
    );
}

#[test]
fn request_parsing_for_the_virtual_instrument() {
    let frame = codec::parse_request("%R1Q,2108,7:5000,1\r").unwrap();
    assert_eq!(
        (frame.rpc, frame.tr_id, frame.has_checksum),
        (2108, Some(7), false)
    );
    assert_eq!(frame.params.long(0).unwrap(), 5000);
    let frame = codec::parse_request("%R1Q,2107:1").unwrap();
    assert_eq!((frame.rpc, frame.tr_id), (2107, None));
    assert_eq!(
        codec::parse_request("%R1P,0,0:0"),
        Err(ParseError::WrongPrefix { expected: "%R1Q" })
    );
    assert_eq!(
        codec::parse_request("%R1Q,0,1"),
        Err(ParseError::MissingColon)
    );
    assert_eq!(
        codec::parse_request("%R1Q,0,1:1,,2"),
        Err(ParseError::EmptyField { position: 11 })
    );
    assert_eq!(
        codec::parse_request("%R1Q,0,1:\"abc"),
        Err(ParseError::UnterminatedString { position: 9 })
    );
    assert!(matches!(
        codec::parse_request("%R1Q,99999,1:"),
        Err(ParseError::BadHeader { field: "RPC", .. })
    ));
    assert!(matches!(
        codec::parse_request("%R1Q,1,2,3,4:"),
        Err(ParseError::TooManyHeaderFields { count: 4, max: 3 })
    ));
    assert_eq!(
        codec::parse_reply("%R1P,0,1:"),
        Err(ParseError::MissingReturnCode)
    );
    assert_eq!(
        codec::parse_reply("%R1P,0,-32768:0").unwrap().tr_id,
        Some(-32768)
    );
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    fn value() -> impl Strategy<Value = Value> {
        prop_oneof![
            any::<bool>().prop_map(Value::Bool),
            any::<i64>().prop_map(Value::Long),
            any::<f64>()
                .prop_filter("finite", |x| x.is_finite())
                .prop_map(Value::Double),
            any::<f64>()
                .prop_filter("finite", |x| x.is_finite())
                .prop_map(Value::Decimal),
            any::<u8>().prop_map(Value::Byte),
            proptest::collection::vec(any::<u8>(), 0..20)
                .prop_map(|bytes| Value::Str(bytes.into_iter().map(char::from).collect())),
        ]
    }

    fn read_back(fields: &codec::Fields, index: usize, like: &Value) -> Value {
        match like {
            Value::Bool(_) => Value::Bool(fields.bool(index).unwrap()),
            Value::Long(_) => Value::Long(fields.long(index).unwrap()),
            Value::Double(_) => Value::Double(fields.double(index).unwrap()),
            Value::Decimal(_) => Value::Decimal(fields.double(index).unwrap()),
            Value::Byte(_) => Value::Byte(fields.byte(index).unwrap()),
            Value::Str(_) => Value::Str(fields.string(index).unwrap()),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(20_000)))]

        #[test]
        fn parsers_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
            let line = String::from_utf8_lossy(&bytes);
            for text in [line.to_string(), format!("%R1P,{line}"), format!("%R1Q,{line}"), format!("%R1P,0,1:{line}")] {
                let _ = codec::parse_request(&text);
                if let Ok(frame) = codec::parse_reply(&text) {
                    for i in 0..frame.values.len() + 1 {
                        let _ = (frame.values.double(i), frame.values.long(i), frame.values.bool(i));
                        let _ = (frame.values.byte(i), frame.values.string(i));
                    }
                }
            }
        }

        #[test]
        fn reply_encoding_round_trips(
            values in proptest::collection::vec(value(), 0..8),
            rc in any::<u16>(),
            tr_id in any::<u16>(),
            with_checksum in any::<bool>(),
        ) {
            let line = codec::encode_reply(0, i32::from(tr_id), rc, &values, with_checksum).unwrap();
            let frame = codec::parse_reply(line.trim_end_matches("\r\n")).unwrap();
            prop_assert_eq!(frame.rc, Some(rc));
            prop_assert_eq!(frame.tr_id, Some(i32::from(tr_id)));
            prop_assert_eq!(frame.has_checksum, with_checksum);
            prop_assert_eq!(frame.values.len(), values.len());
            for (i, v) in values.iter().enumerate() {
                prop_assert_eq!(&read_back(&frame.values, i, v), v);
            }
        }

        #[test]
        fn request_encoding_round_trips(
            values in proptest::collection::vec(value(), 0..8),
            rpc in any::<u16>(),
            tr_id in any::<u16>(),
            with_checksum in any::<bool>(),
        ) {
            let line = codec::encode_request(rpc, tr_id, &values, with_checksum).unwrap();
            let frame = codec::parse_request(line.trim_end_matches("\r\n")).unwrap();
            prop_assert_eq!((frame.rpc, frame.tr_id, frame.has_checksum), (rpc, Some(tr_id), with_checksum));
            for (i, v) in values.iter().enumerate() {
                prop_assert_eq!(&read_back(&frame.params, i, v), v);
            }
        }

        #[test]
        fn client_never_panics_on_random_replies(bytes in proptest::collection::vec(any::<u8>(), 0..60)) {
            let mut reply_bytes = b"%R1P,0,1:".to_vec();
            reply_bytes.extend_from_slice(&bytes);
            reply_bytes.extend_from_slice(b"\r\n");
            let mut port = ScriptedPort::new([common::expect("%R1Q,2167,1:0,1\r\n"), common::Step::Reply(reply_bytes)]);
            let mut config = GeoComConfig::new("fuzz");
            config.timeout = Duration::from_millis(1);
            config.drain_quiet = Duration::from_millis(1);
            let mut ts = GeoComClient::new(Transport::new(&mut port), config);
            let _ = ts.call(&GetFullMeas { wait_ms: 0, inc_mode: IncMode::Auto });
        }
    }
}
