#![cfg(unix)]
//! Each driver against its virtual instrument over a real pseudo-terminal pair, with every
//! fault switched on once: the driver either recovers or fails with the expected typed error,
//! and works again once the fault is gone (except after the device vanished).

use crate::pty;

use std::f64::consts::FRAC_PI_2;
use std::fmt::Debug;
use std::time::Duration;

use pty::{TIMEOUT, lock_on, physics};
use tscal_core::table::TableAngles;
use tscal_drivers::error::DriverError;
use tscal_drivers::geocom::rpc::*;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig, GeoComFailure, ReturnCode};
use tscal_drivers::inclinometer::bwsensing::{BwConfig, BwInclinometer};
use tscal_drivers::inclinometer::modbus::{
    AngleRegister, ModbusInclinometer, ModbusInclinometerConfig, RegisterFormat, RegisterMap,
};
use tscal_drivers::inclinometer::{Inclinometer, InclinometerFailure, TiltStatus};
use tscal_drivers::modbus::ReadFunction;
use tscal_drivers::serial::SerialSettings;
use tscal_drivers::table::zaber::{ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable};
use tscal_drivers::table::{RotaryTable, TableFailure, TableTiming};
use tscal_drivers::transport::{Transport, TransportError};
use tscal_sim::instruments::inclinometer::VirtualInclinometer;
use tscal_sim::instruments::table::{VirtualTable, VirtualTableConfig};
use tscal_sim::instruments::ts15::{Ts15, Ts15Identity};
use tscal_sim::instruments::{BenchPhysics, Faults, SharedPhysics, VirtualInstrument};

/// How a driver's failures look, for the fault drill.
struct Expectations<K> {
    timed_out: fn(&K) -> bool,
    corrupted: fn(&K) -> bool,
    disconnected: fn(&K) -> bool,
    /// Whether leading garbage is skipped (line and 0x77 protocols) or makes one call fail
    /// with a frame error (Modbus RTU, which has no start byte).
    garbage_is_skipped: bool,
}

fn timed_out(e: &TransportError) -> bool {
    matches!(e, TransportError::TimedOut { .. })
}

fn disconnected(e: &TransportError) -> bool {
    matches!(e, TransportError::Disconnected(_))
}

/// Runs `call` through every fault in turn; `call` is one complete driver operation.
fn drill<T: Debug, K: Debug + std::fmt::Display>(
    faults: &Faults,
    expect: Expectations<K>,
    mut call: impl FnMut() -> Result<T, DriverError<K>>,
) {
    call().expect("healthy instrument");

    faults.drop_replies(1);
    let e = call().expect_err("dropped reply");
    assert!((expect.timed_out)(&e.kind), "dropped reply: {e}");
    call().expect("recovered after a dropped reply");

    faults.set_reply_delay(TIMEOUT * 3 / 2);
    let e = call().expect_err("late reply");
    assert!((expect.timed_out)(&e.kind), "late reply: {e}");
    faults.set_reply_delay(Duration::ZERO);
    call().expect("recovered after a late reply");
    call().expect("the late reply did not confuse the next call");

    faults.garbage_before(1);
    if expect.garbage_is_skipped {
        call().expect("garbage before a reply is skipped");
    } else {
        let e = call().expect_err("garbage shifts the frame");
        assert!((expect.corrupted)(&e.kind), "garbage: {e}");
    }
    call().expect("recovered after garbage");

    faults.corrupt_replies(1);
    let e = call().expect_err("corrupted reply");
    assert!((expect.corrupted)(&e.kind), "corrupted reply: {e}");
    call().expect("recovered after a corrupted reply");

    faults.vanish_after(0);
    std::thread::sleep(Duration::from_millis(20));
    let e = call().expect_err("vanished device");
    assert!((expect.disconnected)(&e.kind), "vanished device: {e}");
}

fn ts15(
    physics: SharedPhysics,
    checksum: bool,
) -> (VirtualInstrument, GeoComClient<serialport::TTYPort>) {
    let mut config = GeoComConfig::new("virtual TS15");
    config.checksum = checksum;
    config.drain_quiet = Duration::from_millis(50);
    pty::ts15(physics, Ts15::new(Ts15Identity::default()), config)
}

#[test]
fn ts15_tracks_the_prism_as_the_table_moves() {
    let (simple, shared) = physics();
    let (_device, mut ts) = ts15(shared, false);
    ts.wake().unwrap();
    // The virtual station tells its configured identity.
    let identity = Ts15Identity::default();
    assert_eq!(ts.call(&GetInstrumentName).unwrap().value, identity.name);
    assert_eq!(ts.call(&GetInstrumentNo).unwrap().value, identity.serial);
    let version = ts.call(&GetSwVersion).unwrap().value;
    assert_eq!(
        (version.release, version.version, version.subversion),
        identity.geocom_version
    );
    // Lock needs ATR, lock-in needs lock and a fine adjustment.
    let e = ts.call(&SetUserLockState { on: true }).unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::AutNotEnabled)),
        "{e}"
    );
    ts.call(&SetUserAtrState { on: true }).unwrap();
    let e = ts.call(&LockIn).unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::MotNotLock)),
        "{e}"
    );
    lock_on(&mut ts);
    assert_eq!(
        ts.call(&ReadLockStatus).unwrap().value,
        LockStatus::LockedIn
    );
    ts.call(&SetPrismType {
        prism: PrismType::Mini360,
    })
    .unwrap();
    ts.call(&DoMeasure {
        program: MeasurePrg::RtrkDist,
        inc_mode: IncMode::Auto,
    })
    .unwrap();

    for alpha in [0.0, 0.3, -0.2] {
        let target = TableAngles {
            alpha,
            beta: 0.05,
            gamma: 0.0,
        };
        let expected = {
            let mut bench = simple.lock().unwrap();
            bench.move_table(&target);
            bench.station_reading().unwrap()
        };
        let full = ts
            .call(&GetFullMeas {
                wait_ms: 1000,
                inc_mode: IncMode::Auto,
            })
            .unwrap();
        assert_eq!(full.warning, None);
        // GeoCOM doubles travel as shortest round-trip decimals: exact.
        assert_eq!(full.value.angles, expected.angles);
        assert_eq!(full.value.slope_distance_m, Some(expected.slope_distance_m));
        let simple_mea = ts
            .call(&GetSimpleMea {
                wait_ms: 1000,
                inc_mode: IncMode::Auto,
            })
            .unwrap()
            .value;
        assert_eq!(simple_mea.angles, expected.angles);
        let one = ts
            .call(&GetAngle1 {
                inc_mode: IncMode::Measure,
            })
            .unwrap()
            .value;
        assert_eq!(one.face, Face::One);
        assert!(one.angles.v < std::f64::consts::PI && (one.angles.v - FRAC_PI_2).abs() < 0.1);
    }
}

#[test]
fn ts15_lost_lock_is_reported_and_recovered() {
    let (_simple, shared) = physics();
    let (device, mut ts) = ts15(shared, false);
    lock_on(&mut ts);
    device.faults().lose_lock();
    let measured = ts
        .call(&GetFullMeas {
            wait_ms: 1000,
            inc_mode: IncMode::Auto,
        })
        .unwrap();
    assert_eq!(measured.warning, Some(ReturnCode::TmcAngleOk));
    assert_eq!(measured.value.slope_distance_m, None);
    assert_eq!(
        ts.call(&ReadLockStatus).unwrap().value,
        LockStatus::LockedOut
    );
    // Lock-in alone is not enough after losing the prism: fine adjust first.
    let e = ts.call(&LockIn).unwrap_err();
    assert!(
        matches!(e.kind, GeoComFailure::Instrument(ReturnCode::AutNoTarget)),
        "{e}"
    );
    ts.call(&FineAdjust {
        search_hz_rad: 0.02,
        search_v_rad: 0.02,
    })
    .unwrap();
    ts.call(&LockIn).unwrap();
    assert_eq!(
        ts.call(&ReadLockStatus).unwrap().value,
        LockStatus::LockedIn
    );
    assert!(
        ts.call(&GetFullMeas {
            wait_ms: 1000,
            inc_mode: IncMode::Auto
        })
        .unwrap()
        .value
        .slope_distance_m
        .is_some()
    );
}

#[test]
fn ts15_fault_drill_with_checksums() {
    let (_simple, shared) = physics();
    let (device, mut ts) = ts15(shared, true);
    lock_on(&mut ts);
    drill(
        device.faults(),
        Expectations {
            timed_out: |k| matches!(k, GeoComFailure::Transport(e) if timed_out(e)),
            corrupted: |k| matches!(k, GeoComFailure::Malformed(_)),
            disconnected: |k| matches!(k, GeoComFailure::Transport(e) if disconnected(e)),
            garbage_is_skipped: true,
        },
        || {
            ts.call(&GetFullMeas {
                wait_ms: 1000,
                inc_mode: IncMode::Auto,
            })
        },
    );
    let stats = ts.stats();
    assert!(stats.timeouts >= 2 && stats.noise_lines >= 1, "{stats:?}");
}

/// 10 000 units per radian: positions read back to 1e-4 rad.
const UNITS_PER_RAD: f64 = 10_000.0;

fn table_config(checksum: bool) -> ZaberConfig {
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad: UNITS_PER_RAD,
    };
    ZaberConfig {
        instrument: "virtual table".into(),
        axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
        checksum,
        timing: TableTiming {
            timeout: TIMEOUT,
            poll_interval: Duration::from_millis(5),
            settle_dwell: Duration::ZERO,
        },
        commands: ZaberCommands::default(),
    }
}

fn table(
    physics: SharedPhysics,
    checksum: bool,
) -> (VirtualInstrument, ZaberTable<serialport::TTYPort>) {
    let config = table_config(checksum);
    let virtual_config = VirtualTableConfig {
        axes: config.axes,
        commands: config.commands.clone(),
        speed_rad_per_s: 10.0,
        limit_rad: 3.2,
    };
    let mut device =
        VirtualInstrument::spawn("table", VirtualTable::new(virtual_config), physics).unwrap();
    let driver = ZaberTable::new(
        Transport::new(
            device
                .take_port_with(&SerialSettings::zaber_ascii())
                .unwrap()
                .unwrap(),
        ),
        config,
    );
    (device, driver)
}

#[test]
fn table_moves_the_bench_and_other_instruments_see_it() {
    let (simple, shared) = physics();
    let (_table_device, mut table) = table(shared.clone(), false);
    let (_incl_device, mut incl) = modbus_inclinometer(shared);
    let target = TableAngles {
        alpha: 0.5,
        beta: -0.1,
        gamma: 0.05,
    };
    table.move_to(target).unwrap();
    let settled = table.wait_settled(Duration::from_secs(2)).unwrap();
    for (got, want) in [
        (settled.alpha, 0.5),
        (settled.beta, -0.1),
        (settled.gamma, 0.05),
    ] {
        assert!((got - want).abs() <= 0.5 / UNITS_PER_RAD, "{settled:?}");
    }
    assert_eq!(
        simple.lock().unwrap().table,
        TableAngles {
            alpha: 0.5,
            beta: -0.1,
            gamma: 0.05
        }
    );
    // up_in_r = [−sin β, sin γ cos β, cos γ cos β] ([G] Eq. 16) → η = −β, μ = asin(sin γ cos β).
    let tilt = incl.read_tilt().unwrap().tilt;
    assert!((tilt.eta - 0.1).abs() < 1e-5, "{tilt:?}");
    assert!(
        (tilt.mu - (0.05f64.sin() * 0.1f64.cos()).asin()).abs() < 1e-5,
        "{tilt:?}"
    );
    // A target beyond the travel is rejected; stop answers.
    let e = table
        .move_to(TableAngles {
            alpha: 4.0,
            beta: 0.0,
            gamma: 0.0,
        })
        .unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::Rejected(r) if r == "BADDATA"),
        "{e}"
    );
    table.stop().unwrap();
}

#[test]
fn table_fault_drill_with_checksums() {
    let (_simple, shared) = physics();
    let (device, mut table) = table(shared, true);
    drill(
        device.faults(),
        Expectations {
            timed_out: |k| matches!(k, TableFailure::Transport(e) if timed_out(e)),
            corrupted: |k| matches!(k, TableFailure::Malformed(_)),
            disconnected: |k| matches!(k, TableFailure::Transport(e) if disconnected(e)),
            garbage_is_skipped: true,
        },
        || table.position(),
    );
}

fn register_map() -> RegisterMap {
    RegisterMap {
        slave: 7,
        function: ReadFunction::Holding,
        eta: AngleRegister {
            address: 0x20,
            format: RegisterFormat::I32(tscal_drivers::inclinometer::modbus::WordOrder::HighFirst),
            deg_per_unit: 1e-6,
        },
        mu: AngleRegister {
            address: 0x22,
            format: RegisterFormat::I32(tscal_drivers::inclinometer::modbus::WordOrder::HighFirst),
            deg_per_unit: 1e-6,
        },
        status: Some(0x24),
        range_rad: 15f64.to_radians(),
    }
}

fn modbus_inclinometer(
    physics: SharedPhysics,
) -> (VirtualInstrument, ModbusInclinometer<serialport::TTYPort>) {
    let mut device = VirtualInstrument::spawn(
        "inclinometer",
        VirtualInclinometer::Modbus(register_map()),
        physics,
    )
    .unwrap();
    let config = ModbusInclinometerConfig {
        instrument: "virtual inclinometer".into(),
        timeout: TIMEOUT,
        map: register_map(),
    };
    let driver = ModbusInclinometer::new(
        Transport::new(
            device
                .take_port_with(&SerialSettings::modbus_rtu())
                .unwrap()
                .unwrap(),
        ),
        config,
    )
    .unwrap();
    (device, driver)
}

fn inclinometer_expectations() -> Expectations<InclinometerFailure> {
    Expectations {
        timed_out: |k| matches!(k, InclinometerFailure::Transport(e) if timed_out(e)),
        corrupted: |k| {
            matches!(
                k,
                InclinometerFailure::Modbus(_) | InclinometerFailure::Bwsensing(_)
            )
        },
        disconnected: |k| matches!(k, InclinometerFailure::Transport(e) if disconnected(e)),
        garbage_is_skipped: false,
    }
}

#[test]
fn modbus_inclinometer_fault_drill() {
    let (simple, shared) = physics();
    let (device, mut incl) = modbus_inclinometer(shared);
    simple.lock().unwrap().move_table(&TableAngles {
        alpha: 0.0,
        beta: 0.3,
        gamma: 0.0,
    });
    // 0.3 rad ≈ 17.2° is beyond the ±15° range: flagged by the device's status register.
    assert_eq!(incl.read_tilt().unwrap().status, TiltStatus::DeviceFlag(1));
    simple.lock().unwrap().move_table(&TableAngles {
        alpha: 0.0,
        beta: 0.01,
        gamma: 0.0,
    });
    drill(device.faults(), inclinometer_expectations(), || {
        incl.read_tilt()
    });
}

#[test]
fn bwsensing_inclinometer_fault_drill() {
    let (simple, shared) = physics();
    let mut device = VirtualInstrument::spawn(
        "BWM826",
        VirtualInclinometer::Bwsensing { address: 3 },
        shared,
    )
    .unwrap();
    let config = BwConfig {
        instrument: "virtual BWM826".into(),
        address: 3,
        timeout: TIMEOUT,
        range_rad: 15f64.to_radians(),
    };
    let mut incl = BwInclinometer::new(
        Transport::new(
            device
                .take_port_with(&SerialSettings::bwsensing())
                .unwrap()
                .unwrap(),
        ),
        config,
    );
    simple.lock().unwrap().move_table(&TableAngles {
        alpha: 0.0,
        beta: -0.02,
        gamma: 0.01,
    });
    let reading = incl.read_tilt().unwrap();
    // BCD carries 1e-4°.
    assert!(
        (reading.tilt.eta - 0.02).abs() < 1e-4f64.to_radians(),
        "{reading:?}"
    );
    assert_eq!(reading.status, TiltStatus::Valid);
    let mut expect = inclinometer_expectations();
    expect.garbage_is_skipped = true;
    drill(device.faults(), expect, || incl.read_tilt());
}

mod sensor {
    use super::*;
    use tscal_core::calibration::{ObservationSigmas, SensorCalibration};
    use tscal_core::camera::Intrinsics;
    use tscal_core::link::{CalibrationBlob, Command, SensorMessage, StatusCode};
    use tscal_core::station::StationAngles;
    use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig, SensorLinkFailure};
    use tscal_sim::instruments::sensor::VirtualSensor;

    fn link(physics: SharedPhysics) -> (VirtualInstrument, SensorLink<serialport::TTYPort>) {
        let sensor = VirtualSensor::new(Duration::from_millis(10));
        let mut device = VirtualInstrument::spawn("sensor", sensor, physics).unwrap();
        let mut config = SensorLinkConfig::new("virtual sensor");
        config.timeout = TIMEOUT;
        let link = SensorLink::new(
            Transport::new(
                device
                    .take_port_with(&SerialSettings::sensor_link())
                    .unwrap()
                    .unwrap(),
            ),
            config,
        );
        (device, link)
    }

    fn blob() -> CalibrationBlob {
        let calibration = SensorCalibration::new(
            42,
            Intrinsics::ideal(0.05, 5.3e-6, 1280, 1024),
            nalgebra::Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0),
            ObservationSigmas {
                beam: 1e-5,
                up: 4e-5,
            },
            15f64.to_radians(),
        )
        .unwrap();
        CalibrationBlob::new(&calibration.encode()).unwrap()
    }

    #[test]
    fn commands_uploads_and_streaming() {
        let (simple, shared) = physics();
        let (_device, mut link) = link(shared);
        link.command(Command::Ping).unwrap();
        let e = link.read_calibration().unwrap_err();
        assert!(
            matches!(
                e.kind,
                SensorLinkFailure::Refused(StatusCode::CalibrationMissing)
            ),
            "{e}"
        );
        link.upload_calibration(blob()).unwrap();
        let mut corrupted = blob().as_slice().to_vec();
        corrupted[100] ^= 0x40;
        let e = link
            .upload_calibration(CalibrationBlob::new(&corrupted).unwrap())
            .unwrap_err();
        assert!(
            matches!(
                e.kind,
                SensorLinkFailure::Refused(StatusCode::CalibrationBadCrc)
            ),
            "{e}"
        );
        // The stored blob is still the good one.
        assert_eq!(link.read_calibration().unwrap(), blob());
        let window = link.request_raw_window().unwrap();
        assert_eq!((window.width(), window.height()), (16, 16));
        assert!(
            window.pixels().iter().any(|&p| p > 200),
            "the spot is in the window"
        );

        simple.lock().unwrap().move_table(&TableAngles {
            alpha: 0.01,
            beta: 0.02,
            gamma: -0.01,
        });
        let (spot, tilt) = {
            let mut bench = simple.lock().unwrap();
            (bench.spot().unwrap(), bench.tilt())
        };
        link.command(Command::StartStreaming).unwrap();
        link.send_station_angles(StationAngles { hz: 1.0, v: 1.5 }, 123)
            .unwrap();
        let mut observations = 0;
        while observations < 5 {
            if let SensorMessage::Observation(obs) = link.next_frame(TIMEOUT).unwrap().msg {
                assert_eq!(obs.spot.centroid, spot);
                assert_eq!(obs.tilt, tilt);
                observations += 1;
            }
        }
        link.command(Command::StopStreaming).unwrap();
        let stats = link.stats();
        assert_eq!(
            (stats.seq_gaps, stats.decoder.crc_errors),
            (0, 0),
            "{stats:?}"
        );
    }

    /// With the true calibration uploaded and the station's angles forwarded, the sensor's
    /// attitude is the bench's true `t_from_c = base_from_r · r_from_c` (θ₀ = 0, so t = base).
    #[test]
    fn the_sensor_computes_the_attitude_once_calibrated() {
        let (simple, shared) = physics();
        let (_device, mut link) = link(shared);
        let table = TableAngles {
            alpha: 0.02,
            beta: -0.01,
            gamma: 0.015,
        };
        let (station, expected) = {
            let mut bench = simple.lock().unwrap();
            bench.move_table(&table);
            let r_from_base = tscal_core::table::r_from_base(&table);
            (
                bench.station_reading().unwrap().angles,
                r_from_base.transpose() * bench.c_from_r.transpose(),
            )
        };
        link.upload_calibration(blob()).unwrap();
        let station_seq = link.send_station_angles(station, 7).unwrap();
        link.command(Command::StartStreaming).unwrap();
        let attitude = loop {
            if let SensorMessage::Attitude(a) = link.next_frame(TIMEOUT).unwrap().msg {
                break a;
            }
        };
        assert_eq!(attitude.station_seq, station_seq);
        let error = (attitude.t_from_c.to_rotation() - expected).amax();
        assert!(error < 1e-9, "t_from_c off by {error}: {attitude:?}");
        assert!(
            attitude.quality.beam_residual < 1e-9 && attitude.quality.up_residual < 1e-9,
            "{attitude:?}"
        );
    }

    #[test]
    fn sensor_link_fault_drill() {
        let (_simple, shared) = physics();
        let (device, mut link) = link(shared);
        drill(
            device.faults(),
            Expectations {
                timed_out: |k| matches!(k, SensorLinkFailure::Transport(e) if timed_out(e)),
                // A corrupted frame is dropped by the CRC: its command then times out.
                corrupted: |k| matches!(k, SensorLinkFailure::Transport(e) if timed_out(e)),
                disconnected: |k| matches!(k, SensorLinkFailure::Transport(e) if disconnected(e)),
                garbage_is_skipped: true,
            },
            || link.command(Command::Ping),
        );
        let stats = link.stats();
        assert!(
            stats.decoder.crc_errors + stats.decoder.cobs_errors >= 2,
            "{stats:?}"
        );
        // The dropped and the corrupted status frames leave gaps in the sensor's seq.
        assert!(stats.seq_gaps >= 2 && stats.lost_frames >= 2, "{stats:?}");
    }
}

/// One acquisition position through all four drivers on the rig: move, settle, lock, read the
/// station, the inclinometer and a sensor observation — all consistent with the same physics.
#[test]
fn one_position_through_the_whole_rig() {
    use tscal_core::link::{Command, SensorMessage};
    use tscal_drivers::sensor_link::{SensorLink, SensorLinkConfig};
    use tscal_sim::instruments::rig::{RigConfig, VirtualRig};

    let (simple, shared) = physics();
    let config = RigConfig::default();
    let mut rig = VirtualRig::spawn(&config, &shared).unwrap();
    let port = |device: &mut VirtualInstrument| Transport::new(device.take_port().unwrap());
    let mut geocom = GeoComConfig::new("rig TS15");
    geocom.timeout = TIMEOUT;
    let mut ts = GeoComClient::new(port(&mut rig.ts15), geocom);
    let mut table = ZaberTable::new(port(&mut rig.table), config.zaber_config(TIMEOUT));
    let mut incl = ModbusInclinometer::new(
        port(&mut rig.inclinometer),
        config.inclinometer_config(TIMEOUT),
    )
    .unwrap();
    let mut link_config = SensorLinkConfig::new("rig sensor");
    link_config.timeout = TIMEOUT;
    let mut sensor = SensorLink::new(port(&mut rig.sensor), link_config);

    lock_on(&mut ts);
    sensor.command(Command::StartStreaming).unwrap();
    let target = TableAngles {
        alpha: 0.02,
        beta: -0.015,
        gamma: 0.0,
    };
    table.move_to(target).unwrap();
    let settled = table.wait_settled(Duration::from_secs(2)).unwrap();
    assert!(
        (settled.alpha - 0.02).abs() < 1.0 / STAGE_UNITS,
        "{settled:?}"
    );
    let (view, spot, tilt) = {
        let mut bench = simple.lock().unwrap();
        (
            bench.station_reading().unwrap(),
            bench.spot().unwrap(),
            bench.tilt(),
        )
    };
    let measured = ts
        .call(&GetFullMeas {
            wait_ms: 1000,
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert_eq!(measured.angles, view.angles);
    sensor.send_station_angles(measured.angles, 1).unwrap();
    let reading = incl.read_tilt().unwrap();
    assert!(
        (reading.tilt.eta - tilt.eta).abs() < 1e-6f64.to_radians(),
        "{reading:?}"
    );
    // Observations taken before the move show the old pose; wait for one at the new pose.
    let deadline = std::time::Instant::now() + Duration::from_secs(2);
    loop {
        assert!(
            std::time::Instant::now() < deadline,
            "no observation at the new pose"
        );
        if let SensorMessage::Observation(obs) = sensor.next_frame(TIMEOUT).unwrap().msg
            && obs.spot.centroid == spot
        {
            break;
        }
    }
}

const STAGE_UNITS: f64 = tscal_sim::instruments::rig::STAGE_UNITS_PER_RAD;

mod fuzz {
    use super::*;
    use proptest::prelude::*;
    use tscal_sim::instruments::Protocol;
    use tscal_sim::instruments::sensor::VirtualSensor;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(tscal_testkit::cases(3_000)))]

        /// Every virtual device takes whatever the host sends without panicking.
        #[test]
        fn virtual_devices_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..120)) {
            let (_simple, shared) = physics();
            let faults = Faults::default();
            let config = tscal_sim::instruments::rig::RigConfig::default();
            let mut devices: Vec<Box<dyn Protocol>> = vec![
                Box::new(Ts15::new(Ts15Identity::default())),
                Box::new(VirtualTable::new(config.table.clone())),
                Box::new(VirtualInclinometer::Modbus(config.inclinometer_map.clone())),
                Box::new(VirtualInclinometer::Bwsensing { address: 0 }),
                Box::new(VirtualSensor::new(Duration::from_millis(1))),
            ];
            let text = String::from_utf8_lossy(&bytes).into_owned();
            for device in &mut devices {
                for input in [bytes.clone(), format!("%R1Q,{text}\r\n").into_bytes(), format!("/1 1 {text}\n").into_bytes()] {
                    let mut rx = input;
                    let _ = device.on_bytes(&mut rx, &shared, &faults);
                    let _ = device.on_tick(&shared, &faults);
                }
            }
        }
    }
}
