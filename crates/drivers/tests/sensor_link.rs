//! Sensor link scripted sessions. The frame format belongs to `tscal_core::link` (golden-tested
//! there); these tests build the device's frames with it and check what the host driver sends,
//! how it pairs answers with requests, and how it counts gaps and rejected frames.

use crate::common;

use std::time::Duration;

use common::{ScriptedPort, Step};
use tscal_core::camera::Pixel;
use tscal_core::inclinometer::Tilt;
use tscal_core::link::{
    self, Command, HostFrame, HostMessage, MAX_ENCODED_LEN, Observation, SensorFrame,
    SensorMessage, SpotSummary, StationReading, Status, StatusCode, StatusFlags,
};
use tscal_core::station::StationAngles;
use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig, SensorLinkFailure};
use tscal_drivers::transport::{Transport, TransportError};

fn bytes<M: serde::Serialize>(seq: u32, msg: M) -> Vec<u8> {
    let mut buf = [0u8; MAX_ENCODED_LEN];
    link::encode(&link::Frame { seq, msg }, &mut buf)
        .unwrap()
        .to_vec()
}

fn host(seq: u32, msg: HostMessage) -> Step {
    Step::Expect(bytes(seq, msg))
}

fn sensor(seq: u32, msg: SensorMessage) -> Step {
    Step::Reply(bytes(seq, msg))
}

fn status(code: StatusCode, reply_to: u32) -> SensorMessage {
    SensorMessage::Status(Status {
        t_us: 5,
        code,
        flags: StatusFlags::empty(),
        reply_to: Some(reply_to),
    })
}

fn observation(t_us: u64) -> SensorMessage {
    SensorMessage::Observation(Observation {
        t_us,
        spot: SpotSummary {
            centroid: Pixel {
                u: 640.25,
                v: 511.5,
            },
            energy: 1e4,
            peak: 200,
            saturated_px: 0,
            window_width: 15,
            window_height: 15,
        },
        tilt: Tilt {
            eta: 0.001,
            mu: -0.002,
        },
        flags: StatusFlags::STREAMING,
    })
}

fn link(port: &mut ScriptedPort) -> SensorLink<&mut ScriptedPort> {
    let mut config = SensorLinkConfig::new("sensor (scripted)");
    config.timeout = Duration::from_millis(100);
    SensorLink::new(Transport::new(port), config)
}

#[test]
fn answers_are_paired_by_reply_to_and_other_frames_queued() {
    let ping = HostMessage::Command(Command::Ping);
    let start = HostMessage::Command(Command::StartStreaming);
    let reading = HostMessage::StationReading(StationReading {
        t_us: 99,
        angles: StationAngles { hz: 0.5, v: 1.5 },
    });
    let mut port = ScriptedPort::new([
        host(0, ping),
        sensor(0, status(StatusCode::Ok, 0)),
        host(1, start),
        // An observation and a stale answer to an older request arrive before the answer.
        sensor(1, observation(10)),
        sensor(2, status(StatusCode::Ok, 0)),
        sensor(3, status(StatusCode::Ok, 1)),
        host(2, reading),
        sensor(4, observation(20)),
    ]);
    let mut sensor_link = link(&mut port);
    assert_eq!(
        sensor_link.command(Command::Ping).unwrap().reply_to,
        Some(0)
    );
    assert_eq!(
        sensor_link
            .command(Command::StartStreaming)
            .unwrap()
            .reply_to,
        Some(1)
    );
    assert_eq!(
        sensor_link
            .send_station_angles(StationAngles { hz: 0.5, v: 1.5 }, 99)
            .unwrap(),
        2
    );
    let timeout = Duration::from_millis(50);
    assert_eq!(
        sensor_link.next_frame(timeout).unwrap(),
        SensorFrame {
            seq: 1,
            msg: observation(10)
        }
    );
    assert_eq!(sensor_link.next_frame(timeout).unwrap().seq, 2);
    assert_eq!(
        sensor_link.next_frame(timeout).unwrap(),
        SensorFrame {
            seq: 4,
            msg: observation(20)
        }
    );
    let e = sensor_link.next_frame(timeout).unwrap_err();
    assert!(
        matches!(
            e.kind,
            SensorLinkFailure::Transport(TransportError::TimedOut { .. })
        ),
        "{e}"
    );
    assert_eq!(sensor_link.stats().seq_gaps, 0);
    drop(sensor_link);
    port.finish();
}

#[test]
fn refusals_gaps_restarts_and_rejected_frames_are_counted() {
    let mut corrupted = bytes(3, observation(30));
    let middle = corrupted.len() / 2;
    corrupted[middle] ^= 0x10;
    let mut port = ScriptedPort::new([
        host(0, HostMessage::Command(Command::Ping)),
        sensor(0, status(StatusCode::CalibrationBadCrc, 0)),
        sensor(1, observation(10)),
        // seq 2 lost, seq 3 corrupted, then garbage, then 4.
        Step::Reply(corrupted),
        Step::Reply(vec![0xFF, 0x13, 0x07]),
        sensor(4, observation(40)),
        // The sensor restarts.
        sensor(0, observation(1)),
    ]);
    let mut sensor_link = link(&mut port);
    let e = sensor_link.command(Command::Ping).unwrap_err();
    assert!(
        matches!(
            e.kind,
            SensorLinkFailure::Refused(StatusCode::CalibrationBadCrc)
        ),
        "{e}"
    );
    assert!(
        e.request.contains("seq 0") && e.request.contains("Ping"),
        "{}",
        e.request
    );
    let timeout = Duration::from_millis(50);
    for expected_seq in [1, 4, 0] {
        assert_eq!(sensor_link.next_frame(timeout).unwrap().seq, expected_seq);
    }
    let stats = sensor_link.stats();
    assert_eq!(
        (stats.seq_gaps, stats.lost_frames, stats.sensor_restarts),
        (1, 2, 1),
        "{stats:?}"
    );
    assert_eq!(
        stats.decoder.crc_errors + stats.decoder.cobs_errors,
        2,
        "{stats:?}"
    );
    assert_eq!(stats.decoder.frames, 4);
    drop(sensor_link);
    port.finish();
}

#[test]
fn host_frames_are_numbered_from_zero() {
    let frames = [
        HostFrame {
            seq: 0,
            msg: HostMessage::Command(Command::StopStreaming),
        },
        HostFrame {
            seq: 1,
            msg: HostMessage::Command(Command::Reset),
        },
    ];
    let mut port = ScriptedPort::new(frames.iter().map(|f| host(f.seq, f.msg)));
    let mut sensor_link = link(&mut port);
    assert_eq!(sensor_link.send(frames[0].msg).unwrap(), 0);
    assert_eq!(sensor_link.send(frames[1].msg).unwrap(), 1);
    drop(sensor_link);
    port.finish();
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(5_000)))]

        #[test]
        fn random_bytes_never_panic(noise in proptest::collection::vec(any::<u8>(), 0..300)) {
            let mut port = ScriptedPort::new([Step::Reply(noise), sensor(9, observation(1))]);
            let mut config = SensorLinkConfig::new("fuzz");
            config.timeout = Duration::from_millis(1);
            let mut sensor_link = SensorLink::new(Transport::new(&mut port), config);
            // Whatever the noise, the decoder resynchronises on the frame's leading 0x00.
            let mut seen_good = false;
            while let Ok(frame) = sensor_link.next_frame(Duration::from_millis(1)) {
                seen_good |= frame.seq == 9;
            }
            prop_assert!(seen_good);
        }
    }
}
