//! Zaber ASCII scripted sessions and golden lines. The checksum examples (`/1:CF`,
//! `/0 0 5:2B`) and reply layout are from the Zaber ASCII protocol manual and zproto.

use crate::common;

use std::time::Duration;

use common::{ScriptedPort, expect, reply};
use tscal_drivers::table::zaber::{
    self, HomingPolicy, ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable,
};
use tscal_drivers::table::{RotaryTable, TableAngles, TableFailure, TableTiming};
use tscal_drivers::transport::Transport;

/// 1000 native units per radian keeps the PI golden numbers readable.
const UNITS_PER_RAD: f64 = 1000.0;

/// What the scripted Zaber axes report as `limit.cycle.dist`: native units per turn.
const UNITS_PER_TURN: u64 = 6_283_185;
/// Radians per turn.
const TAU: f64 = core::f64::consts::TAU;
/// The message ids the start-up uses: a broadcast, then six per axis.
const START_UP_IDS: u8 = 1 + 3 * 6;

/// Native units for `angle_rad` on the scripted stage (`limit.cycle.dist` / 2π per radian).
fn units(angle_rad: f64) -> i64 {
    (angle_rad * UNITS_PER_TURN as f64 / TAU).round() as i64
}

fn config(checksum: bool) -> ZaberConfig {
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad: 1.0e6,
    };
    ZaberConfig {
        instrument: "table (scripted)".into(),
        axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
        checksum,
        timing: TableTiming {
            timeout: Duration::from_millis(100),
            poll_interval: Duration::ZERO,
            settle_dwell: Duration::ZERO,
        },
        commands: ZaberCommands::default(),
    }
}

/// A command line as the device must receive it, with or without checksum.
fn line(body: &str, checksum: bool) -> String {
    if checksum {
        format!("/{body}:{:02X}\n", zaber::checksum(body))
    } else {
        format!("/{body}\n")
    }
}

/// A reply line as the device sends it, with or without checksum.
fn answer(body: &str, checksum: bool) -> String {
    if checksum {
        format!("@{body}:{:02X}\r\n", zaber::checksum(body))
    } else {
        format!("@{body}\r\n")
    }
}

/// The command the driver must send as its `id`-th message to `device axis`, and the device's
/// answer `reply_tail` (reply flag, status, warning flag, data).
fn exchange_with(
    checksum: bool,
    id: u8,
    device: u8,
    axis: u8,
    command: &str,
    reply_tail: &str,
) -> [common::Step; 2] {
    let command = if command.is_empty() {
        String::new()
    } else {
        format!(" {command}")
    };
    [
        expect(&line(
            &format!("{device} {axis} {id:02}{command}"),
            checksum,
        )),
        reply(&answer(
            &format!("{device:02} {axis} {id:02} {reply_tail}"),
            checksum,
        )),
    ]
}

/// [`exchange_with`] without checksums.
fn exchange(id: u8, device: u8, axis: u8, command: &str, reply_tail: &str) -> [common::Step; 2] {
    exchange_with(false, id, device, axis, command, reply_tail)
}

/// The start-up of [`config`]'s three axes (devices 1 and 2 on the chain), every axis
/// referenced: message ids 1 to [`START_UP_IDS`].
fn start_up(checksum: bool) -> Vec<common::Step> {
    let mut steps = vec![
        expect(&line("0 0 01 get deviceid", checksum)),
        reply(&answer("01 0 01 OK IDLE -- 50081", checksum)),
        reply(&answer("02 0 01 OK IDLE -- 50081", checksum)),
    ];
    let mut id = 1;
    for (device, axis) in [(1, 1), (1, 2), (2, 1)] {
        let mut next = |device, axis, command: &str, tail: &str| {
            id += 1;
            steps.extend(exchange_with(checksum, id, device, axis, command, tail));
        };
        next(device, 0, "get version", "OK IDLE -- 7.25");
        next(device, 0, "get system.serial", "OK IDLE -- 12345");
        next(device, axis, "get peripheralid", "OK IDLE -- 0");
        next(device, axis, "get resolution", "OK IDLE -- 64");
        next(
            device,
            axis,
            "get limit.cycle.dist",
            &format!("OK IDLE -- {UNITS_PER_TURN}"),
        );
        next(device, axis, "warnings", "OK IDLE -- 00");
    }
    steps
}

/// `a` and `b` agree to a microradian on every axis.
fn close(a: TableAngles, b: TableAngles) -> bool {
    [a.alpha - b.alpha, a.beta - b.beta, a.gamma - b.gamma]
        .iter()
        .all(|d| d.abs() < 1e-6)
}

#[test]
fn checksum_examples_from_the_manual() {
    assert_eq!(zaber::checksum("1"), 0xCF);
    assert_eq!(zaber::checksum("0 0 5"), 0x2B);
    assert_eq!(zaber::encode_command(0, 0, None, "5", true), "/0 0 5:2B\n");
    assert_eq!(
        zaber::encode_command(1, 1, None, "move abs 10000", false),
        "/1 1 move abs 10000\n"
    );
    assert_eq!(zaber::encode_command(1, 1, Some(7), "", false), "/1 1 07\n");
}

#[test]
fn reply_parsing() {
    let r = zaber::parse_reply("@01 1 OK IDLE -- 0").unwrap();
    assert_eq!(
        (
            r.device,
            r.axis,
            r.accepted,
            r.busy,
            r.flag.as_str(),
            r.data.as_str()
        ),
        (1, 1, true, false, "--", "0")
    );
    let r = zaber::parse_reply("@02 0 RJ IDLE WR BADDATA").unwrap();
    assert!(!r.accepted && !r.is_fault());
    assert!(zaber::parse_reply("@01 1 OK BUSY FS 0").unwrap().is_fault());
    // With a message id, and with a checksum.
    assert_eq!(
        zaber::parse_reply("@01 1 07 OK BUSY -- 12").unwrap().data,
        "12"
    );
    let body = "01 1 OK IDLE -- 12";
    let line = format!("@{body}:{:02X}", zaber::checksum(body));
    assert_eq!(zaber::parse_reply(&line).unwrap().data, "12");
    assert!(matches!(
        zaber::parse_reply("@01 1 OK IDLE -- 12:00"),
        Err(zaber::ParseError::ChecksumMismatch { .. })
    ));
    assert!(matches!(
        zaber::parse_reply("@01 1 OK"),
        Err(zaber::ParseError::TooFewFields(3))
    ));
    assert!(matches!(
        zaber::parse_reply("#01 1 info"),
        Err(zaber::ParseError::NotAReply)
    ));
}

#[test]
fn move_settle_and_read_back() {
    let first = START_UP_IDS;
    let id = |k: u8| first + k;
    let mut script = start_up(false);
    for step in [
        exchange(
            id(1),
            1,
            1,
            &format!("move abs {}", units(1.5)),
            "OK BUSY -- 0",
        ),
        exchange(
            id(2),
            1,
            2,
            &format!("move abs {}", units(-0.25)),
            "OK BUSY -- 0",
        ),
        exchange(id(3), 2, 1, "move abs 0", "OK IDLE -- 0"),
        // First poll: axis 1/1 still moving.
        exchange(id(4), 1, 1, "", "OK BUSY -- 0"),
        exchange(id(5), 1, 2, "", "OK IDLE -- 0"),
        exchange(id(6), 2, 1, "", "OK IDLE -- 0"),
        // Second poll: all idle.
        exchange(id(7), 1, 1, "", "OK IDLE -- 0"),
        exchange(id(8), 1, 2, "", "OK IDLE -- 0"),
        exchange(id(9), 2, 1, "", "OK IDLE -- 0"),
        exchange(
            id(10),
            1,
            1,
            "get pos",
            &format!("OK IDLE -- {}", units(1.5)),
        ),
        exchange(
            id(11),
            1,
            2,
            "get pos",
            &format!("OK IDLE -- {}", units(-0.25)),
        ),
        exchange(id(12), 2, 1, "get pos", "OK IDLE -- 0"),
        exchange(id(13), 1, 1, "stop", "OK IDLE -- 0"),
        exchange(id(14), 1, 2, "stop", "OK IDLE -- 0"),
        exchange(id(15), 2, 1, "stop", "OK IDLE -- 0"),
    ] {
        script.extend(step);
    }
    let mut port = ScriptedPort::new(script);
    let table = ZaberTable::new(Transport::new(&mut port), config(false));
    move_settle_stop(table, 1.5);
    port.finish();
}

/// Moves `table` to (α, −0.25, 0), waits until it reports that pose settled, and stops it —
/// the exchange every dialect's scripted session plays.
fn move_settle_stop(mut table: impl RotaryTable, alpha: f64) {
    let target = TableAngles {
        alpha,
        beta: -0.25,
        gamma: 0.0,
    };
    table.move_to(target).unwrap();
    let settled = table.wait_settled(Duration::from_secs(1)).unwrap();
    assert!(close(settled, target), "{settled:?}");
    table.stop().unwrap();
}

/// Info lines, alerts, noise and a late reply to an earlier message id are all skipped.
#[test]
fn late_replies_and_info_lines_are_skipped() {
    let mut script = start_up(false);
    script.extend([
        expect(&format!("/1 1 {} get pos\n", START_UP_IDS + 1)),
        reply("#01 1 01 some info\r\n!01 1 IDLE --\r\n\x07x@01 1 99 OK IDLE -- 5\r\n"),
        reply(&format!("@01 1 {} OK IDLE -- 42\r\n", START_UP_IDS + 1)),
    ]);
    let mut port = ScriptedPort::new(script);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    // Only the α axis is scripted: its reading arrives, then β's request goes unanswered.
    let e = table.position().unwrap_err();
    assert!(matches!(e.kind, TableFailure::Transport(_)), "{e}");
    assert!(e.is_transient());
    assert_eq!(e.request, format!("/1 2 {} get pos", START_UP_IDS + 2));
}

#[test]
fn checksummed_commands() {
    let mut steps = start_up(true);
    for (k, (device, axis, data)) in [(1, 1, 42), (1, 2, -7), (2, 1, 0)].into_iter().enumerate() {
        let id = START_UP_IDS + 1 + k as u8;
        steps.extend(exchange_with(
            true,
            id,
            device,
            axis,
            "get pos",
            &format!("OK IDLE -- {data}"),
        ));
    }
    let id = START_UP_IDS + 4;
    steps.push(expect(&line(&format!("1 1 {id} get pos"), true)));
    steps.push(reply(&format!("@01 1 {id} OK IDLE -- 42\r\n")));
    let mut port = ScriptedPort::new(steps);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(true));
    let position = table.position().unwrap();
    let per_unit = TAU / UNITS_PER_TURN as f64;
    let expected = TableAngles {
        alpha: 42.0 * per_unit,
        beta: -7.0 * per_unit,
        gamma: 0.0,
    };
    assert!(close(position, expected), "{position:?}");
    // With checksums on, a reply without one is refused.
    let e = table.position().unwrap_err();
    assert!(matches!(e.kind, TableFailure::Malformed(_)), "{e}");
    drop(table);
    port.finish();
}

#[test]
fn rejections_faults_and_bad_targets_are_errors() {
    let mut script = start_up(false);
    let far = format!("move abs {}", units(99.0));
    script.extend(exchange(START_UP_IDS + 1, 1, 1, &far, "RJ IDLE -- BADDATA"));
    script.extend(exchange(
        START_UP_IDS + 2,
        1,
        1,
        "move abs 0",
        "OK IDLE FS 0",
    ));
    // A stage that lost its reference mid-run rejects with WR: the error names the flag.
    script.extend(exchange(
        START_UP_IDS + 3,
        1,
        1,
        "move abs 0",
        "RJ IDLE WR BADDATA",
    ));
    let mut port = ScriptedPort::new(script);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    let at = |alpha| TableAngles {
        alpha,
        beta: 0.0,
        gamma: 0.0,
    };
    let e = table.move_to(at(99.0)).unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::Rejected(reason) if reason == "BADDATA"),
        "{e}"
    );
    assert_eq!(e.request, format!("/1 1 {} {far}", START_UP_IDS + 1));
    assert_eq!(
        e.reply,
        format!("@01 1 {} RJ IDLE -- BADDATA", START_UP_IDS + 1)
    );
    let e = table.move_to(at(0.0)).unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::Fault(flag) if flag == "FS"),
        "{e}"
    );
    assert!(e.to_string().contains("stalled and stopped"), "{e}");
    assert!(!e.is_transient());
    let e = table.move_to(at(0.0)).unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::NotReferenced { device: 1, axis: 1, flag } if flag == "WR"),
        "{e}"
    );
    let e = table.move_to(at(f64::NAN)).unwrap_err();
    assert!(
        matches!(e.kind, TableFailure::TargetOutOfRange { .. }),
        "{e}"
    );
    drop(table);
    port.finish();
}

#[test]
fn a_table_that_never_settles_times_out() {
    let mut steps = Vec::new();
    for poll in 0..2u8 {
        steps.extend(exchange(3 * poll + 1, 1, 1, "", "OK BUSY -- 0"));
        steps.extend(exchange(3 * poll + 2, 1, 2, "", "OK IDLE -- 0"));
        steps.extend(exchange(3 * poll + 3, 2, 1, "", "OK IDLE -- 0"));
    }
    let mut port = ScriptedPort::new(steps);
    let mut cfg = config(false);
    cfg.timing.poll_interval = Duration::from_millis(20);
    let mut table = ZaberTable::new(Transport::new(&mut port), cfg);
    let e = table.wait_settled(Duration::from_millis(10)).unwrap_err();
    assert!(matches!(e.kind, TableFailure::NotSettled(_)), "{e}");
    drop(table);
    port.finish();
}

/// The identity, scale and flag queries of start-up for device 1 axis 1, message ids `first`
/// to `first + 5`, answered with warning flag `flag` on every reply and `flags` to
/// `warnings`.
fn one_axis_queries(first: u8, flag: &str, units_per_turn: u64, flags: &str) -> Vec<common::Step> {
    let mut steps = Vec::new();
    for (k, (axis, command, data)) in [
        (0, "get version", "7.25".to_owned()),
        (0, "get system.serial", "12345".to_owned()),
        (1, "get peripheralid", "0".to_owned()),
        (1, "get resolution", "64".to_owned()),
        (1, "get limit.cycle.dist", units_per_turn.to_string()),
        (1, "warnings", flags.to_owned()),
    ]
    .into_iter()
    .enumerate()
    {
        let tail = format!("OK IDLE {flag} {data}");
        steps.extend(exchange(first + k as u8, 1, axis, command, &tail));
    }
    steps
}

/// The start-up of one axis (device 1, axis 1) as [`one_axis_config`] runs it, up to and
/// including `warnings`, answered with `flags`, for an axis without a reference position
/// (flag `WR`); ids 1 to 7.
fn one_axis_start(units_per_turn: u64, flags: &str) -> Vec<common::Step> {
    let mut steps = vec![
        expect("/0 0 01 get deviceid\n"),
        reply("@01 0 01 OK IDLE WR 50081\r\n"),
    ];
    steps.extend(one_axis_queries(2, "WR", units_per_turn, flags));
    steps
}

/// A table whose three angles are all device 1 axis 1 (enough to script one axis's start-up
/// and then stop at the second axis's broadcast-free queries).
fn one_axis_config(units_per_rad: f64) -> ZaberConfig {
    let mut config = config(false);
    config.axes = [ZaberAxis {
        device: 1,
        axis: 1,
        units_per_rad,
    }; 3];
    config
}

/// An X-RSW-class stage: 1 536 000 microsteps a turn at resolution 64.
const X_RSW_UNITS_PER_TURN: u64 = 1_536_000;

/// Regression: a just-powered stage (`WR`) used to be moved about its arbitrary zero, or to
/// stop the run with a bare `BADDATA`. Start-up reads the flags and homes the axis.
#[test]
fn an_unreferenced_axis_is_homed_at_start_up() {
    let scale = X_RSW_UNITS_PER_TURN as f64 / TAU;
    let mut steps = one_axis_start(X_RSW_UNITS_PER_TURN, "01 WR");
    steps.extend(exchange(8, 1, 1, "home", "OK BUSY WR 0"));
    steps.extend(exchange(9, 1, 1, "", "OK BUSY WR 0"));
    steps.extend(exchange(10, 1, 1, "", "OK IDLE -- 0"));
    steps.extend(exchange(11, 1, 1, "warnings", "OK IDLE -- 00"));
    // The second and third angles are the same axis: its identity again, now referenced.
    for first in [12u8, 18] {
        steps.extend(one_axis_queries(first, "--", X_RSW_UNITS_PER_TURN, "00"));
    }
    let mut port = ScriptedPort::new(steps);
    let mut table = ZaberTable::new(Transport::new(&mut port), one_axis_config(scale));
    let info = table.connect().unwrap();
    assert_eq!(info[0].device_id, "50081");
    assert_eq!(info[0].firmware, "7.25");
    assert_eq!(info[0].serial, "12345");
    assert_eq!(info[0].resolution, 64);
    assert_eq!(info[0].units_per_turn, X_RSW_UNITS_PER_TURN);
    assert_eq!(info[0].flags_at_start, ["WR"]);
    assert!(info[0].homed && !info[1].homed);
    assert!((info[0].units_per_rad - 244_461.992_589).abs() < 1e-3);
    drop(table);
    port.finish();
}

/// With homing refused, start-up stops with an error naming the axis and the flag.
#[test]
fn homing_can_be_refused() {
    let steps = one_axis_start(X_RSW_UNITS_PER_TURN, "02 WR WH");
    let mut port = ScriptedPort::new(steps);
    let scale = X_RSW_UNITS_PER_TURN as f64 / TAU;
    let mut table = ZaberTable::new(Transport::new(&mut port), one_axis_config(scale))
        .with_homing(HomingPolicy::Refuse);
    let e = table.connect().unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::NotReferenced { device: 1, axis: 1, flag } if flag == "WR"),
        "{e}"
    );
    let message = e.to_string();
    assert!(
        message.contains("axis 1 of device 1") && message.contains("WR"),
        "{message}"
    );
    assert!(!e.is_transient());
    drop(table);
    port.finish();
}

/// Regression: the old default of 572 957.8 units/rad (10 000 units a degree) matches no
/// stage; against an X-RSW-class stage it scaled every angle by 2.34. The scale is now the
/// device's own `limit.cycle.dist` / 2π, with the configured value's sign: 0.1 rad on a
/// reversed axis is −24 446 microsteps (1 536 000 · 0.1 / 2π).
#[test]
fn the_scale_is_the_devices_own() {
    let mut steps = one_axis_start(X_RSW_UNITS_PER_TURN, "00");
    for first in [8u8, 14] {
        steps.extend(one_axis_queries(first, "--", X_RSW_UNITS_PER_TURN, "00"));
    }
    for id in 20..23 {
        steps.extend(exchange(id, 1, 1, "move abs -24446", "OK BUSY -- 0"));
    }
    let mut port = ScriptedPort::new(steps);
    let mut table = ZaberTable::new(
        Transport::new(&mut port),
        one_axis_config(-10_000f64.to_degrees()),
    );
    table
        .move_to(TableAngles {
            alpha: 0.1,
            beta: 0.1,
            gamma: 0.1,
        })
        .unwrap();
    let info = table.axes_info().unwrap();
    assert!((info[0].units_per_rad + 244_461.992_589).abs() < 1e-3);
    assert!((info[0].configured_units_per_rad + 572_957.795).abs() < 1e-3);
    drop(table);
    port.finish();
}

#[test]
fn a_missing_device_and_a_faulty_axis_stop_the_start_up() {
    let mut port = ScriptedPort::new([
        expect("/0 0 01 get deviceid\n"),
        reply("@02 0 01 OK IDLE -- 50081\r\n"),
    ]);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    let e = table.connect().unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::DeviceMissing { device: 1, found } if found == &[2]),
        "{e}"
    );
    drop(table);
    port.finish();

    let mut steps = one_axis_start(X_RSW_UNITS_PER_TURN, "00");
    steps.truncate(steps.len() - 1);
    steps.push(reply("@01 1 07 OK IDLE FS 02 FS WR\r\n"));
    let mut port = ScriptedPort::new(steps);
    let scale = X_RSW_UNITS_PER_TURN as f64 / TAU;
    let mut table = ZaberTable::new(Transport::new(&mut port), one_axis_config(scale));
    let e = table.connect().unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::Fault(flag) if flag == "FS"),
        "{e}"
    );
    drop(table);
    port.finish();
}

/// Every scope of the manual's command grammar, as the virtual table reads it.
#[test]
fn commands_of_every_scope_parse() {
    let parsed = |text: &str| {
        let c = zaber::parse_command(text).unwrap();
        (c.device, c.axis, c.id, c.words.join(" "))
    };
    assert_eq!(parsed("/"), (0, 0, None, String::new()));
    assert_eq!(parsed("/get deviceid"), (0, 0, None, "get deviceid".into()));
    assert_eq!(
        parsed("/0 0 12 get deviceid"),
        (0, 0, Some(12), "get deviceid".into())
    );
    assert_eq!(parsed("/1 home"), (1, 0, None, "home".into()));
    assert_eq!(parsed("/1 0 warnings"), (1, 0, None, "warnings".into()));
    assert_eq!(parsed("/1 2 07 get pos"), (1, 2, Some(7), "get pos".into()));
    assert_eq!(
        parsed("/1 1 move abs 100"),
        (1, 1, None, "move abs 100".into())
    );
}

/// A broadcast collects the reply of every device on the chain.
#[test]
fn a_broadcast_collects_every_device() {
    let mut port = ScriptedPort::new([
        expect("/0 0 01 get system.serial\n"),
        reply("@01 0 01 OK IDLE -- 111\r\n@03 0 01 OK IDLE -- 333\r\n"),
        reply("@02 0 01 OK IDLE -- 222\r\n"),
    ]);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    let replies = table.broadcast("get system.serial").unwrap();
    let serials: Vec<(u8, &str)> = replies
        .iter()
        .map(|r| (r.device, r.data.as_str()))
        .collect();
    assert_eq!(serials, [(1, "111"), (3, "333"), (2, "222")]);
    drop(table);
    port.finish();
}

/// The homing policy is configured by name, with its timeout in milliseconds.
#[test]
fn the_homing_policy_is_configured_by_name() {
    let home = HomingPolicy::Home {
        timeout: Duration::from_secs(30),
    };
    let json = serde_json::to_string(&home).unwrap();
    assert_eq!(json, r#"{"home":{"timeout_ms":30000}}"#);
    assert_eq!(serde_json::from_str::<HomingPolicy>(&json).unwrap(), home);
    assert_eq!(
        serde_json::from_str::<HomingPolicy>(r#""refuse""#).unwrap(),
        HomingPolicy::Refuse
    );
}

/// A command to a whole device (axis 0), answered by the device.
#[test]
fn a_device_scope_command() {
    let mut port = ScriptedPort::new(exchange(1, 2, 0, "get deviceid", "OK IDLE -- 50081"));
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    let reply = table.command(2, 0, "get deviceid").unwrap();
    assert_eq!(
        (reply.device, reply.axis, reply.data.as_str()),
        (2, 0, "50081")
    );
    drop(table);
    port.finish();
}

mod fuzz {
    use proptest::prelude::*;
    use tscal_drivers::table::zaber;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(20_000)))]

        #[test]
        fn parsers_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..60)) {
            let text = String::from_utf8_lossy(&bytes);
            for line in [text.to_string(), format!("@{text}"), format!("@01 1 {text}"), format!("/{text}")] {
                let _ = zaber::parse_reply(&line);
                let _ = zaber::parse_command(&line);
            }
        }

        #[test]
        fn reply_round_trips(device in 0u8..100, axis in 0u8..10, id in proptest::option::of(0u8..100), accepted: bool, busy: bool,
                             flag in "[A-Z-]{2}", data in "[A-Z0-9-]{1,8}( [0-9]{1,4}){0,2}", checksum: bool) {
            let reply = zaber::Reply { device, axis, id, accepted, busy, flag, data };
            let line = zaber::encode_reply(&reply, checksum);
            prop_assert_eq!(zaber::parse_reply(line.trim_end()).unwrap(), reply);
        }
    }
}

mod pi_gcs {
    use super::*;
    use tscal_drivers::table::pi_gcs::{GcsAxis, GcsCommands, PiGcsConfig, PiGcsTable};

    /// GCS's "controller was stopped by command", from the PI error table.
    const PI_CNTR_STOP: &str = "10";
    /// GCS's "position out of limits".
    const PI_CNTR_POS_OUT_OF_LIMITS: &str = "7";

    fn config() -> PiGcsConfig {
        let axis = |id: &str| GcsAxis {
            id: id.into(),
            units_per_rad: UNITS_PER_RAD,
        };
        PiGcsConfig {
            instrument: "PI C-884 (scripted)".into(),
            axes: [axis("1"), axis("2"), axis("3")],
            timing: TableTiming {
                timeout: Duration::from_millis(100),
                poll_interval: Duration::ZERO,
                settle_dwell: Duration::ZERO,
            },
            commands: GcsCommands::default(),
        }
    }

    #[test]
    fn move_settle_read_and_stop() {
        let mut port = ScriptedPort::new([
            expect("MOV 1 500 2 -250 3 0\n"),
            expect("ERR?\n"),
            reply("0\n"),
            expect("ONT? 1 2 3\n"),
            reply("1=0 \n2=1 \n3=1\n"),
            expect("ONT? 1 2 3\n"),
            reply("1=1 \n2=1 \n3=1\n"),
            expect("POS? 1 2 3\n"),
            reply("1=500.0 \n2=-250 \n3=0.0\n"),
            expect("STP\n"),
            expect("ERR?\n"),
            reply(&format!("{PI_CNTR_STOP}\n")),
        ]);
        let table = PiGcsTable::new(Transport::new(&mut port), config());
        move_settle_stop(table, 0.5);
        port.finish();
    }

    #[test]
    fn controller_errors_and_bad_replies() {
        let mut port = ScriptedPort::new([
            expect("MOV 1 99000 2 0 3 0\n"),
            expect("ERR?\n"),
            reply(&format!("{PI_CNTR_POS_OUT_OF_LIMITS}\n")),
            expect("POS? 1 2 3\n"),
            reply("1=0 \nA=0 \n3=0\n"),
            expect("POS? 1 2 3\n"),
            reply("1=0 \n2=zero \n3=0\n"),
        ]);
        let mut table = PiGcsTable::new(Transport::new(&mut port), config());
        let e = table
            .move_to(TableAngles {
                alpha: 99.0,
                beta: 0.0,
                gamma: 0.0,
            })
            .unwrap_err();
        assert!(
            matches!(&e.kind, TableFailure::Rejected(r) if r == "GCS error 7"),
            "{e}"
        );
        assert_eq!(e.request, "MOV 1 99000 2 0 3 0");
        let e = table.position().unwrap_err();
        assert!(matches!(e.kind, TableFailure::MalformedGcs(_)), "{e}");
        let e = table.position().unwrap_err();
        assert!(matches!(e.kind, TableFailure::MalformedGcs(_)), "{e}");
        drop(table);
        port.finish();
    }

    mod fuzz {
        use proptest::prelude::*;
        use tscal_drivers::table::pi_gcs;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(20_000)))]

            #[test]
            fn axis_value_parser_never_panics(lines in proptest::collection::vec(".{0,20}", 0..4)) {
                let _ = pi_gcs::parse_axis_values(&lines, &["1", "2", "3"]);
            }
        }
    }
}
