//! Zaber ASCII scripted sessions and golden lines. The checksum examples (`/1:CF`,
//! `/0 0 5:2B`) and reply layout are from the Zaber ASCII protocol manual and zproto.

mod common;

use std::time::Duration;

use common::{ScriptedPort, expect, reply};
use tscal_drivers::table::zaber::{self, ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable};
use tscal_drivers::table::{RotaryTable, TableAngles, TableFailure, TableTiming};
use tscal_drivers::transport::Transport;

/// 1000 native units per radian keeps the golden numbers readable.
const UNITS_PER_RAD: f64 = 1000.0;

fn config(checksum: bool) -> ZaberConfig {
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad: UNITS_PER_RAD,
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

/// The command the driver must send as its `id`-th message to `device axis`, and the device's
/// answer `reply_tail` (reply flag, status, warning flag, data), without checksums.
fn exchange(id: u8, device: u8, axis: u8, command: &str, reply_tail: &str) -> [common::Step; 2] {
    let command = if command.is_empty() {
        String::new()
    } else {
        format!(" {command}")
    };
    [
        expect(&format!("/{device} {axis} {id:02}{command}\n")),
        reply(&format!("@{device:02} {axis} {id:02} {reply_tail}\r\n")),
    ]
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
    let script = [
        exchange(1, 1, 1, "move abs 1500", "OK BUSY -- 0"),
        exchange(2, 1, 2, "move abs -250", "OK BUSY -- 0"),
        exchange(3, 2, 1, "move abs 0", "OK IDLE -- 0"),
        // First poll: axis 1/1 still moving.
        exchange(4, 1, 1, "", "OK BUSY -- 0"),
        exchange(5, 1, 2, "", "OK IDLE -- 0"),
        exchange(6, 2, 1, "", "OK IDLE -- 0"),
        // Second poll: all idle.
        exchange(7, 1, 1, "", "OK IDLE -- 0"),
        exchange(8, 1, 2, "", "OK IDLE -- 0"),
        exchange(9, 2, 1, "", "OK IDLE -- 0"),
        exchange(10, 1, 1, "get pos", "OK IDLE -- 1500"),
        exchange(11, 1, 2, "get pos", "OK IDLE -- -250"),
        exchange(12, 2, 1, "get pos", "OK IDLE -- 0"),
        exchange(13, 1, 1, "stop", "OK IDLE -- 0"),
        exchange(14, 1, 2, "stop", "OK IDLE -- 0"),
        exchange(15, 2, 1, "stop", "OK IDLE -- 0"),
    ];
    let mut port = ScriptedPort::new(script.into_iter().flatten());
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
    assert_eq!(table.wait_settled(Duration::from_secs(1)).unwrap(), target);
    table.stop().unwrap();
}

/// Info lines, alerts, noise and a late reply to an earlier message id are all skipped.
#[test]
fn late_replies_and_info_lines_are_skipped() {
    let mut port = ScriptedPort::new([
        expect("/1 1 01 get pos\n"),
        reply("#01 1 01 some info\r\n!01 1 IDLE --\r\n\x07x@01 1 99 OK IDLE -- 5\r\n"),
        reply("@01 1 01 OK IDLE -- 42\r\n"),
    ]);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    // Only the α axis is scripted: its reading arrives, then β's request goes unanswered.
    let e = table.position().unwrap_err();
    assert!(matches!(e.kind, TableFailure::Transport(_)), "{e}");
    assert_eq!(e.request, "/1 2 02 get pos");
}

#[test]
fn checksummed_commands() {
    let mut steps = Vec::new();
    for (body, reply_body) in [
        ("1 1 01 get pos", "01 1 01 OK IDLE -- 42"),
        ("1 2 02 get pos", "01 2 02 OK IDLE -- -7"),
        ("2 1 03 get pos", "02 1 03 OK IDLE -- 0"),
    ] {
        steps.push(expect(&format!("/{body}:{:02X}\n", zaber::checksum(body))));
        steps.push(reply(&format!(
            "@{reply_body}:{:02X}\r\n",
            zaber::checksum(reply_body)
        )));
    }
    steps.push(expect(&format!(
        "/1 1 04 get pos:{:02X}\n",
        zaber::checksum("1 1 04 get pos")
    )));
    steps.push(reply("@01 1 04 OK IDLE -- 42\r\n"));
    let mut port = ScriptedPort::new(steps);
    let mut table = ZaberTable::new(Transport::new(&mut port), config(true));
    let position = table.position().unwrap();
    assert_eq!(
        position,
        TableAngles {
            alpha: 0.042,
            beta: -0.007,
            gamma: 0.0
        }
    );
    // With checksums on, a reply without one is refused.
    let e = table.position().unwrap_err();
    assert!(matches!(e.kind, TableFailure::Malformed(_)), "{e}");
    drop(table);
    port.finish();
}

#[test]
fn rejections_faults_and_bad_targets_are_errors() {
    let script = [
        exchange(1, 1, 1, "move abs 99000", "RJ IDLE -- BADDATA"),
        exchange(2, 1, 1, "move abs 0", "OK IDLE FS 0"),
    ];
    let mut port = ScriptedPort::new(script.into_iter().flatten());
    let mut table = ZaberTable::new(Transport::new(&mut port), config(false));
    let e = table
        .move_to(TableAngles {
            alpha: 99.0,
            beta: 0.0,
            gamma: 0.0,
        })
        .unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::Rejected(reason) if reason == "BADDATA"),
        "{e}"
    );
    assert_eq!(e.request, "/1 1 01 move abs 99000");
    assert_eq!(e.reply, "@01 1 01 RJ IDLE -- BADDATA");
    let e = table
        .move_to(TableAngles {
            alpha: 0.0,
            beta: 0.0,
            gamma: 0.0,
        })
        .unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::Fault(flag) if flag == "FS"),
        "{e}"
    );
    let e = table
        .move_to(TableAngles {
            alpha: f64::NAN,
            beta: 0.0,
            gamma: 0.0,
        })
        .unwrap_err();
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

mod fuzz {
    use proptest::prelude::*;
    use tscal_drivers::table::zaber;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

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
            #![proptest_config(ProptestConfig::with_cases(20_000))]

            #[test]
            fn axis_value_parser_never_panics(lines in proptest::collection::vec(".{0,20}", 0..4)) {
                let _ = pi_gcs::parse_axis_values(&lines, &["1", "2", "3"]);
            }
        }
    }
}
