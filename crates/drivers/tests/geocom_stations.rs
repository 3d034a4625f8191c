//! GeoCOM as real stations answer: doubles where the client expected integers, the manual's
//! "repeat the measurement" codes, the telescope face, two-face measurement, and the return
//! code after the colon of every reply. Scripted byte-exact sessions; the protocol constants
//! are written out here from the GeoCOM Reference Manual v1.50 and GeoComPy, not taken from
//! the implementation.

use crate::common;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{ScriptedPort, expect, reply};
use tscal_drivers::geocom::rpc::*;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig, GeoComFailure, ReturnCode};
use tscal_drivers::retry::{RetryPolicy, Sleep};
use tscal_drivers::transport::Transport;

const TMC_GETANGLE5: u16 = 2107;
const TMC_GETFULLMEAS: u16 = 2167;
const TMC_GETFACE: u16 = 2026;
const AUT_CHANGEFACE: u16 = 9028;
const TMC_DIST_ERROR: u16 = 1292;
const TMC_BUSY: u16 = 1293;
const GRC_COM_PROC_UNAVAIL: u16 = 3081;

/// A sleep that returns at once and remembers what it was asked to wait.
#[derive(Debug, Clone, Default)]
struct Recorder(Arc<Mutex<Vec<Duration>>>);

impl Sleep for Recorder {
    fn sleep(&mut self, duration: Duration) {
        self.0.lock().unwrap().push(duration);
    }
}

impl Recorder {
    fn delays_ms(&self) -> Vec<u128> {
        self.0
            .lock()
            .unwrap()
            .iter()
            .map(Duration::as_millis)
            .collect()
    }
}

fn client(port: &mut ScriptedPort, retries: u32) -> (GeoComClient<&mut ScriptedPort>, Recorder) {
    let mut config = GeoComConfig::new("TS15 (scripted)");
    config.timeout = Duration::from_millis(100);
    config.drain_quiet = Duration::from_millis(10);
    config.repeat = RetryPolicy {
        retries,
        initial_delay: Duration::from_millis(10),
        max_delay: Duration::from_millis(30),
    };
    let sleeper = Recorder::default();
    let ts = GeoComClient::new(Transport::new(port), config).with_sleeper(sleeper.clone());
    (ts, sleeper)
}

/// A `tracing` subscriber that keeps every event's level and message.
#[derive(Debug, Clone, Default)]
struct Events(Arc<Mutex<Vec<(tracing::Level, String)>>>);

impl tracing::Subscriber for Events {
    fn enabled(&self, _: &tracing::Metadata<'_>) -> bool {
        true
    }
    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        tracing::span::Id::from_u64(1)
    }
    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
    fn event(&self, event: &tracing::Event<'_>) {
        struct Message(String);
        impl tracing::field::Visit for Message {
            fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
                if field.name() == "message" {
                    self.0 = format!("{value:?}");
                }
            }
        }
        let mut message = Message(String::new());
        event.record(&mut message);
        self.0
            .lock()
            .unwrap()
            .push((*event.metadata().level(), message.0));
    }
    fn enter(&self, _: &tracing::span::Id) {}
    fn exit(&self, _: &tracing::span::Id) {}
}

#[test]
fn the_new_rpcs_have_the_manuals_numbers() {
    assert_eq!(GetFace::NUMBER, TMC_GETFACE);
    assert_eq!(ChangeFace::NUMBER, AUT_CHANGEFACE);
}

/// Regression: `TMC_GetFullMeas`'s DistTime is a double in the manual; a station that sends
/// `0.0` used to fail the whole measurement ("should be an integer").
#[test]
fn dist_time_sent_as_a_double_is_read() {
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETFULLMEAS},1:1000,1\r\n")),
        reply("%R1P,0,1:0,0.2,1.56,0.0000024,0.0,0.0,0.000005,12.3457,0.0\r\n"),
    ]);
    let (mut ts, _) = client(&mut port, 0);
    let full = ts
        .call(&GetFullMeas {
            wait_ms: 1000,
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert_eq!(full.slope_distance_m, Some(12.3457));
    assert_eq!(full.dist_time_ms.to_bits(), 0.0f64.to_bits());
    port.finish();
}

/// Regression: TMC_BUSY ("repeat measurement!") used to stop the run. The client sends the
/// request again with a new transaction id after the first backoff delay.
#[test]
fn tmc_busy_is_repeated_after_a_backoff() {
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETANGLE5},1:1\r\n")),
        reply(&format!("%R1P,0,1:{TMC_BUSY}\r\n")),
        expect(&format!("%R1Q,{TMC_GETANGLE5},2:1\r\n")),
        reply(&format!("%R1P,0,2:{TMC_BUSY}\r\n")),
        expect(&format!("%R1Q,{TMC_GETANGLE5},3:1\r\n")),
        reply("%R1P,0,3:0,0.25,1.5\r\n"),
    ]);
    let (mut ts, sleeper) = client(&mut port, 5);
    let angles = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert_eq!(angles, StationAngles { hz: 0.25, v: 1.5 });
    assert_eq!(sleeper.delays_ms(), [10, 20]);
    assert_eq!(ts.stats().repeats, 2);
    drop(ts);
    port.finish();
}

/// Every repeat is a warning and the recovery an info event.
#[test]
fn repeats_and_the_recovery_are_logged() {
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETANGLE5},1:1\r\n")),
        reply(&format!("%R1P,0,1:{TMC_BUSY}\r\n")),
        expect(&format!("%R1Q,{TMC_GETANGLE5},2:1\r\n")),
        reply("%R1P,0,2:0,0.25,1.5\r\n"),
    ]);
    let events = Events::default();
    tracing::subscriber::with_default(events.clone(), || {
        let (mut ts, _) = client(&mut port, 5);
        ts.call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap();
    });
    let events = events.0.lock().unwrap().clone();
    let of = |level| {
        events
            .iter()
            .filter(|(l, _)| *l == level)
            .map(|(_, m)| m.as_str())
            .collect::<Vec<_>>()
    };
    assert_eq!(
        of(tracing::Level::WARN),
        ["the station asks to repeat the measurement; repeating"]
    );
    assert_eq!(
        of(tracing::Level::INFO),
        ["the measurement succeeded after repeating"]
    );
    port.finish();
}

/// TMC_DIST_ERROR is repeated as often as the policy allows, with doubling delays up to the
/// cap, and then returned (still marked transient for the caller's own policy).
#[test]
fn repeats_are_bounded() {
    let mut steps = Vec::new();
    for tr_id in 1..=4 {
        steps.push(expect(&format!("%R1Q,{TMC_GETFULLMEAS},{tr_id}:0,1\r\n")));
        steps.push(reply(&format!("%R1P,0,{tr_id}:{TMC_DIST_ERROR}\r\n")));
    }
    let mut port = ScriptedPort::new(steps);
    let (mut ts, sleeper) = client(&mut port, 3);
    let e = ts
        .call(&GetFullMeas {
            wait_ms: 0,
            inc_mode: IncMode::Auto,
        })
        .unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::TmcDistError)),
        "{e}"
    );
    assert!(e.is_transient());
    assert_eq!(sleeper.delays_ms(), [10, 20, 30]);
    drop(ts);
    port.finish();
}

/// Other failures are not repeated by the client.
#[test]
fn other_codes_are_not_repeated() {
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETANGLE5},1:1\r\n")),
        reply("%R1P,0,1:1290\r\n"),
    ]);
    let (mut ts, sleeper) = client(&mut port, 5);
    let e = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap_err();
    assert!(matches!(
        e.kind,
        GeoComFailure::Instrument(ReturnCode::TmcAngleError)
    ));
    assert!(sleeper.delays_ms().is_empty());
    drop(ts);
    port.finish();
}

/// An unknown RPC answered as the grammar requires, `%R1P,0,<TrId>:3081`: an instrument
/// error that no retry mends.
#[test]
fn an_unknown_rpc_is_a_permanent_error() {
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETFACE},1:\r\n")),
        reply(&format!("%R1P,0,1:{GRC_COM_PROC_UNAVAIL}\r\n")),
    ]);
    let (mut ts, _) = client(&mut port, 5);
    let e = ts.face().unwrap_err();
    assert!(
        matches!(
            e.kind,
            GeoComFailure::Instrument(ReturnCode::ComProcUnavailable)
        ),
        "{e}"
    );
    assert!(!e.is_transient());
    drop(ts);
    port.finish();
}

#[test]
fn the_face_is_read_and_changed() {
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETFACE},1:\r\n")),
        reply("%R1P,0,1:0,1\r\n"),
        // PosMode 0 (AUT_NORMAL), ATRMode 1 (AUT_TARGET), bDummy 0.
        expect(&format!("%R1Q,{AUT_CHANGEFACE},2:0,1,0\r\n")),
        reply("%R1P,0,2:0\r\n"),
        expect(&format!("%R1Q,{TMC_GETFACE},3:\r\n")),
        reply("%R1P,0,3:0,0\r\n"),
    ]);
    let (mut ts, _) = client(&mut port, 0);
    assert!(ts.ensure_face(Face::One, true).unwrap());
    assert!(!ts.ensure_face(Face::One, true).unwrap());
    drop(ts);
    port.finish();
}

/// A station in face II measures the sight there first, turns, measures in face I, and the
/// result is the face I mean: face II Hz 3.6416 − π = 0.5000, 2π − 4.7124 = 1.5708.
#[test]
fn two_face_measurement_from_face_two() {
    let (hz_one, v_one) = (0.5002, 1.5710);
    let (hz_two, v_two) = (3.641_392_653_589_793, 4.712_385_307_179_586);
    let mut port = ScriptedPort::new([
        expect(&format!("%R1Q,{TMC_GETFACE},1:\r\n")),
        reply("%R1P,0,1:0,1\r\n"),
        expect(&format!("%R1Q,{TMC_GETANGLE5},2:1\r\n")),
        reply(&format!("%R1P,0,2:0,{hz_two},{v_two}\r\n")),
        expect(&format!("%R1Q,{AUT_CHANGEFACE},3:0,0,0\r\n")),
        reply("%R1P,0,3:0\r\n"),
        expect(&format!("%R1Q,{TMC_GETANGLE5},4:1\r\n")),
        reply(&format!("%R1P,0,4:0,{hz_one},{v_one}\r\n")),
    ]);
    let (mut ts, _) = client(&mut port, 0);
    let two = ts
        .measure_two_faces(
            &GetAngle5 {
                inc_mode: IncMode::Auto,
            },
            false,
        )
        .unwrap();
    assert_eq!(
        two.face_one,
        StationAngles {
            hz: hz_one,
            v: v_one
        }
    );
    assert_eq!(
        two.face_two,
        StationAngles {
            hz: hz_two,
            v: v_two
        }
    );
    assert_eq!(two.final_face, Face::One);
    // Face II reduced: Hz 0.499800, V 1.570800 (to 1e-12).
    let reduced_hz = hz_two - core::f64::consts::PI;
    let reduced_v = core::f64::consts::TAU - v_two;
    assert!((two.mean.hz - (hz_one + reduced_hz) / 2.0).abs() < 1e-12);
    assert!((two.mean.v - (v_one + reduced_v) / 2.0).abs() < 1e-12);
    assert!((two.hz_half_difference_rad - (hz_one - reduced_hz) / 2.0).abs() < 1e-12);
    assert!((two.index_error_rad - (v_one - reduced_v) / 2.0).abs() < 1e-12);
    drop(ts);
    port.finish();
}
