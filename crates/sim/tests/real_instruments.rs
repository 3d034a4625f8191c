#![cfg(unix)]
//! The virtual instruments answering as real ones do: the TS15 with decimals, repeat codes,
//! a start in face II, collimation and index errors, and the return code after the colon of
//! every reply; the Zaber table powering up unreferenced, homing, `warnings`, device scope,
//! broadcast and another resolution. Byte-exact exchanges with the device protocols (the
//! expected lines written out from the GeoCOM and Zaber manuals), and the drivers against the
//! devices over pseudo-terminals.

use crate::pty;

use std::f64::consts::{PI, TAU};
use std::time::Duration;

use pty::{TIMEOUT, lock_on, physics};
use tscal_core::table::TableAngles;
use tscal_drivers::geocom::rpc::*;
use tscal_drivers::geocom::{GeoComClient, GeoComConfig};
use tscal_drivers::retry::RetryPolicy;
use tscal_drivers::serial::SerialSettings;
use tscal_drivers::table::zaber::{
    HomingPolicy, ZaberAxis, ZaberCommands, ZaberConfig, ZaberTable,
};
use tscal_drivers::table::{RotaryTable, TableFailure, TableTiming};
use tscal_drivers::transport::Transport;
use tscal_sim::instruments::table::{VirtualStage, VirtualTable, VirtualTableConfig};
use tscal_sim::instruments::ts15::{Ts15, Ts15Identity, Ts15Quirks};
use tscal_sim::instruments::{BenchPhysics, Faults, Protocol, SharedPhysics, VirtualInstrument};

/// Ten arc seconds, rad.
const TEN_ARCSEC: f64 = 10.0 / 3600.0 * PI / 180.0;

/// The reply lines `protocol` sends to `request` (one line, terminator included).
fn exchange(protocol: &mut impl Protocol, physics: &SharedPhysics, request: &str) -> String {
    let mut rx = request.as_bytes().to_vec();
    let replies = protocol.on_bytes(&mut rx, physics, &Faults::default());
    replies
        .iter()
        .map(|bytes| String::from_utf8_lossy(bytes).into_owned())
        .collect()
}

fn ts15(
    physics: SharedPhysics,
    quirks: Ts15Quirks,
) -> (VirtualInstrument, GeoComClient<serialport::TTYPort>) {
    let mut config = GeoComConfig::new("virtual TS15");
    config.drain_quiet = Duration::from_millis(20);
    config.repeat = RetryPolicy {
        retries: 20,
        initial_delay: Duration::ZERO,
        max_delay: Duration::ZERO,
    };
    pty::ts15(
        physics,
        Ts15::with_quirks(Ts15Identity::default(), quirks),
        config,
    )
}

/// Regression: an unknown RPC was answered `%R1P,3081,5:` with nothing after the colon, which
/// the manual's grammar (and GeoComPy) cannot read. Now: RC_COM 0, the return code 3081
/// (GRC_COM_PROC_UNAVAIL) after the colon.
#[test]
fn an_unknown_rpc_gets_a_return_code() {
    let (_simple, shared) = physics();
    let mut station = Ts15::new(Ts15Identity::default());
    assert_eq!(
        exchange(&mut station, &shared, "%R1Q,4242,5:\r\n"),
        "%R1P,0,5:3081\r\n"
    );
    // A request the station cannot decode: RC_COM 3080, RC 0.
    assert_eq!(
        exchange(&mut station, &shared, "%R1Q,x:\r\n"),
        "%R1P,3080,0:0\r\n"
    );
}

/// With decimals on, every double carries a decimal point and DistTime is a double, `0.0`.
#[test]
fn decimals_are_sent_where_the_grammar_allows() {
    let (_simple, shared) = physics();
    let plain = Ts15Quirks::default();
    let decimals = Ts15Quirks {
        decimals: true,
        ..plain
    };
    let request = "%R1Q,2167,3:0,1\r\n";
    let line = exchange(
        &mut Ts15::with_quirks(Ts15Identity::default(), plain),
        &shared,
        request,
    );
    // Not locked: angles only (1285), pointing at Hz 0, V π/2, DistTime 0.
    assert_eq!(
        line,
        format!(
            "%R1P,0,3:1285,0,{},0.0000024,0,0,0.0000024,0,0\r\n",
            PI / 2.0
        )
    );
    let line = exchange(
        &mut Ts15::with_quirks(Ts15Identity::default(), decimals),
        &shared,
        request,
    );
    assert_eq!(
        line,
        format!(
            "%R1P,0,3:1285,0.0,{},0.0000024,0.0,0.0,0.0000024,0.0,0.0\r\n",
            PI / 2.0
        )
    );
}

/// Repeat codes come at the configured rate, seeded, and the client rides through them.
#[test]
fn repeat_codes_come_at_the_configured_rate() {
    let (_simple, shared) = physics();
    let quirks = Ts15Quirks {
        repeat_rate: 0.05,
        seed: 7,
        ..Ts15Quirks::default()
    };
    let count = |quirks: Ts15Quirks| {
        let mut station = Ts15::with_quirks(Ts15Identity::default(), quirks);
        let mut codes = Vec::new();
        for tr_id in 1..=2000 {
            let line = exchange(&mut station, &shared, &format!("%R1Q,2167,{tr_id}:0,1\r\n"));
            let rc = line
                .split(':')
                .nth(1)
                .unwrap()
                .split([',', '\r'])
                .next()
                .unwrap();
            codes.push(rc.to_owned());
        }
        codes
    };
    let codes = count(quirks);
    let busy = codes.iter().filter(|c| *c == "1293").count();
    let dist = codes.iter().filter(|c| *c == "1292").count();
    // 5 % of 2000 is 100 ± 10 (binomial σ); both codes appear, about half each.
    assert!((60..=140).contains(&(busy + dist)), "{busy} + {dist}");
    assert!(busy > 20 && dist > 20, "{busy} / {dist}");
    assert_eq!(codes, count(quirks), "the same seed answers alike");

    let (_device, mut ts) = ts15(
        shared,
        Ts15Quirks {
            repeat_rate: 0.3,
            ..quirks
        },
    );
    ts.wake().unwrap();
    for _ in 0..40 {
        ts.call(&GetFullMeas {
            wait_ms: 0,
            inc_mode: IncMode::Auto,
        })
        .unwrap();
    }
    assert!(ts.stats().repeats > 0, "{:?}", ts.stats());
}

/// Regression: a station in face II recorded every position with V ≈ 270°. The face is read,
/// and turned with AUT_ChangeFace.
#[test]
fn a_station_in_face_two_is_found_and_turned() {
    let (simple, shared) = physics();
    let truth = simple.lock().unwrap().station_reading().unwrap().angles;
    let (_device, mut ts) = ts15(
        shared,
        Ts15Quirks {
            start_face: Face::Two,
            ..Ts15Quirks::default()
        },
    );
    ts.wake().unwrap();
    lock_on(&mut ts);
    assert_eq!(ts.face().unwrap(), Face::Two);
    let reading = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert!((reading.v - (TAU - truth.v)).abs() < 1e-12, "{reading:?}");
    assert!(((reading.hz - truth.hz).rem_euclid(TAU) - PI).abs() < 1e-12);
    assert_eq!(
        ts.call(&GetAngle1 {
            inc_mode: IncMode::Auto
        })
        .unwrap()
        .value
        .face,
        Face::Two
    );
    assert!(ts.ensure_face(Face::One, true).unwrap());
    let reading = ts
        .call(&GetAngle5 {
            inc_mode: IncMode::Auto,
        })
        .unwrap()
        .value;
    assert!((reading.v - truth.v).abs() < 1e-12, "{reading:?}");
    assert!((reading.hz - truth.hz).abs() < 1e-12, "{reading:?}");
}

/// A station with 10″ collimation and 10″ index error: face I alone is off by c / sin V in Hz
/// and by i in V; the two-face mean is the truth, and the half differences are the errors.
#[test]
fn two_faces_cancel_collimation_and_index_errors() {
    let (simple, shared) = physics();
    let truth = simple.lock().unwrap().station_reading().unwrap().angles;
    let (_device, mut ts) = ts15(
        shared,
        Ts15Quirks {
            collimation_rad: TEN_ARCSEC,
            index_rad: TEN_ARCSEC,
            ..Ts15Quirks::default()
        },
    );
    ts.wake().unwrap();
    lock_on(&mut ts);
    let measure = GetAngle5 {
        inc_mode: IncMode::Auto,
    };
    let face_one = ts.call(&measure).unwrap().value;
    let hz_bias = face_one.hz - truth.hz;
    let v_bias = face_one.v - truth.v;
    assert!(
        (hz_bias - TEN_ARCSEC / truth.v.sin()).abs() < 1e-12,
        "{hz_bias}"
    );
    assert!((v_bias - TEN_ARCSEC).abs() < 1e-12, "{v_bias}");
    let two = ts.measure_two_faces(&measure, true).unwrap();
    assert_eq!(two.final_face, Face::Two);
    assert!((two.mean.hz - truth.hz).abs() < 1e-12, "{:?}", two.mean);
    assert!((two.mean.v - truth.v).abs() < 1e-12, "{:?}", two.mean);
    assert!((two.hz_half_difference_rad - TEN_ARCSEC / truth.v.sin()).abs() < 1e-12);
    assert!((two.index_error_rad - TEN_ARCSEC).abs() < 1e-12);
}

/// Native units per radian of the virtual stage at the factory resolution: an X-RSW-class
/// stage, 1 536 000 microsteps a turn.
const STAGE_UNITS_PER_RAD: f64 = 1_536_000.0 / TAU;

fn table_config(units_per_rad: f64) -> ZaberConfig {
    let axis = |device, axis| ZaberAxis {
        device,
        axis,
        units_per_rad,
    };
    ZaberConfig {
        instrument: "virtual table".into(),
        axes: [axis(1, 1), axis(1, 2), axis(2, 1)],
        checksum: false,
        timing: TableTiming {
            timeout: TIMEOUT,
            poll_interval: Duration::from_millis(5),
            settle_dwell: Duration::ZERO,
        },
        commands: ZaberCommands::default(),
    }
}

fn virtual_table(stage: VirtualStage) -> VirtualTable {
    let config = table_config(STAGE_UNITS_PER_RAD);
    VirtualTable::with_stage(
        VirtualTableConfig {
            axes: config.axes,
            commands: config.commands,
            speed_rad_per_s: 10.0,
            limit_rad: PI,
        },
        stage,
    )
}

/// Regression: the virtual table powered up referenced and knew neither `home`, `warnings`,
/// device scope nor broadcast.
#[test]
fn the_table_powers_up_unreferenced_and_homes() {
    let (_simple, shared) = physics();
    let mut table = virtual_table(VirtualStage::default());
    let mut say = |request: &str| exchange(&mut table, &shared, request);
    assert_eq!(
        say("/1 1 01 move abs 100\n"),
        "@01 1 01 RJ IDLE WR BADDATA\r\n"
    );
    assert_eq!(say("/1 1 02 warnings\n"), "@01 1 02 OK IDLE WR 01 WR\r\n");
    // Homing from 0 to the home position 0 ends at once.
    assert_eq!(say("/1 1 03 home\n"), "@01 1 03 OK IDLE -- 0\r\n");
    assert_eq!(say("/1 1 04 warnings\n"), "@01 1 04 OK IDLE -- 00\r\n");
    // 700 000 units are 2.86 rad: 0.29 s at 10 rad/s, busy through the next exchanges.
    assert_eq!(
        say("/1 1 05 move abs 700000\n"),
        "@01 1 05 OK BUSY -- 0\r\n"
    );
    // Device scope: axis 2 of device 1 is still unreferenced.
    assert_eq!(say("/1 0 06 warnings\n"), "@01 0 06 OK BUSY WR 01 WR\r\n");
    assert_eq!(say("/1 get system.axiscount\n"), "@01 0 OK BUSY WR 2\r\n");
    assert_eq!(say("/2 2 07 get pos\n"), "@02 2 07 RJ IDLE -- BADAXIS\r\n");
    assert_eq!(say("/3 0 08 get deviceid\n"), "");
    // Broadcast: every device answers, in device order.
    assert_eq!(
        say("/get deviceid\n"),
        "@01 0 OK BUSY WR 50081\r\n@02 0 OK IDLE WR 50081\r\n"
    );
    assert_eq!(
        say("/0 0 09 get system.serial\n"),
        "@01 0 09 OK BUSY WR 90001\r\n@02 0 09 OK IDLE WR 90002\r\n"
    );
    assert_eq!(
        say("/1 1 10 get resolution\n"),
        "@01 1 10 OK BUSY -- 64\r\n"
    );
    assert_eq!(
        say("/1 1 11 get limit.cycle.dist\n"),
        "@01 1 11 OK BUSY -- 1536000\r\n"
    );
    // Device-scope home references every axis of the device.
    say("/1 home\n");
    std::thread::sleep(Duration::from_millis(400));
    assert_eq!(say("/1 0 12 warnings\n"), "@01 0 12 OK IDLE -- 00\r\n");
}

/// A stage at another resolution counts other units: the driver takes the scale from the
/// device, homes the unreferenced axes, and the table goes where it is told.
#[test]
fn the_driver_homes_a_stage_of_another_resolution_and_moves_it() {
    let (simple, shared) = physics();
    let stage = VirtualStage {
        resolution: 128,
        ..VirtualStage::default()
    };
    let mut device = VirtualInstrument::spawn("table", virtual_table(stage), shared).unwrap();
    // The configuration still names the factory scale: the device's is used.
    let mut table = ZaberTable::new(
        Transport::new(
            device
                .take_port_with(&SerialSettings::zaber_ascii())
                .unwrap()
                .unwrap(),
        ),
        table_config(STAGE_UNITS_PER_RAD),
    );
    let info = table.connect().unwrap();
    for axis in &info {
        assert_eq!(axis.resolution, 128);
        assert_eq!(axis.units_per_turn, 3_072_000);
        assert_eq!(axis.flags_at_start, ["WR"]);
        assert!(axis.homed);
    }
    let target = TableAngles {
        alpha: 0.3,
        beta: -0.2,
        gamma: 0.1,
    };
    table.move_to(target).unwrap();
    let settled = table.wait_settled(Duration::from_secs(2)).unwrap();
    let pose = simple.lock().unwrap().table;
    let per_unit = TAU / 3_072_000.0;
    for (got, want) in [
        (settled.alpha, target.alpha),
        (pose.alpha, target.alpha),
        (settled.beta, target.beta),
        (pose.beta, target.beta),
        (settled.gamma, target.gamma),
        (pose.gamma, target.gamma),
    ] {
        assert!((got - want).abs() <= per_unit, "{settled:?} {pose:?}");
    }
}

/// With homing refused, the driver stops at start-up naming the axis and its flag.
#[test]
fn the_driver_refuses_an_unreferenced_stage_when_told_not_to_home() {
    let (_simple, shared) = physics();
    let mut device =
        VirtualInstrument::spawn("table", virtual_table(VirtualStage::default()), shared).unwrap();
    let mut table = ZaberTable::new(
        Transport::new(
            device
                .take_port_with(&SerialSettings::zaber_ascii())
                .unwrap()
                .unwrap(),
        ),
        table_config(STAGE_UNITS_PER_RAD),
    )
    .with_homing(HomingPolicy::Refuse);
    let zero = TableAngles {
        alpha: 0.0,
        beta: 0.0,
        gamma: 0.0,
    };
    let e = table.move_to(zero).unwrap_err();
    assert!(
        matches!(&e.kind, TableFailure::NotReferenced { device: 1, axis: 1, flag } if flag == "WR"),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("axis 1 of device 1 is not referenced (WR"),
        "{e}"
    );
}

/// One position after another on a rig with every quirk at once — decimals, repeat codes at
/// 5 %, face II at power-up, 10″ collimation and index errors, an unreferenced table at 128
/// microsteps a step, an 8E1 inclinometer — through the drivers: the station is turned to face
/// I, the table homed and scaled by the device, and the two-face mean of every sight is the
/// truth while face I alone is off by the errors.
#[test]
fn a_rig_with_every_quirk_measures_the_truth() {
    use tscal_drivers::inclinometer::Inclinometer;
    use tscal_drivers::inclinometer::modbus::ModbusInclinometer;
    use tscal_sim::instruments::rig::{RigConfig, VirtualRig};

    let (simple, shared) = physics();
    let config = RigConfig::with_every_quirk(11);
    let mut rig = VirtualRig::spawn(&config, &shared).unwrap();
    let mut geocom = GeoComConfig::new("rig TS15");
    geocom.drain_quiet = Duration::from_millis(20);
    geocom.repeat = RetryPolicy {
        retries: 20,
        initial_delay: Duration::ZERO,
        max_delay: Duration::ZERO,
    };
    geocom.timeout = TIMEOUT;
    let port = |device: &mut VirtualInstrument, settings: &SerialSettings| {
        Transport::new(device.take_port_with(settings).unwrap().unwrap())
    };
    let mut ts = GeoComClient::new(port(&mut rig.ts15, &SerialSettings::geocom()), geocom);
    let mut table = ZaberTable::new(
        port(&mut rig.table, &SerialSettings::zaber_ascii()),
        config.zaber_config(TIMEOUT),
    );
    let mut incl = ModbusInclinometer::new(
        port(&mut rig.inclinometer, &config.inclinometer_serial),
        config.inclinometer_config(TIMEOUT),
    )
    .unwrap();

    ts.wake().unwrap();
    lock_on(&mut ts);
    assert!(
        ts.ensure_face(Face::One, true).unwrap(),
        "started in face II"
    );
    let info = table.connect().unwrap();
    assert!(info.iter().all(|axis| axis.homed && axis.resolution == 128));
    let measure = GetFullMeas {
        wait_ms: 1000,
        inc_mode: IncMode::Auto,
    };
    let per_unit = 1.0 / (2.0 * tscal_sim::instruments::rig::STAGE_UNITS_PER_RAD);
    for k in 0..12 {
        let target = TableAngles {
            alpha: 0.002 * f64::from(k),
            beta: -0.001 * f64::from(k),
            gamma: 0.0005 * f64::from(k),
        };
        table.move_to(target).unwrap();
        let settled = table.wait_settled(Duration::from_secs(2)).unwrap();
        assert!(
            (settled.alpha - target.alpha).abs() <= per_unit,
            "{settled:?}"
        );
        let truth = simple.lock().unwrap().station_reading().unwrap();
        let two = ts.measure_two_faces(&measure, true).unwrap();
        assert!(
            (two.mean.hz - truth.angles.hz).abs() < 1e-12,
            "{:?}",
            two.mean
        );
        assert!(
            (two.mean.v - truth.angles.v).abs() < 1e-12,
            "{:?}",
            two.mean
        );
        assert_eq!(two.slope_distance_m, Some(truth.slope_distance_m));
        let face_one_error = two.face_one.angles.v - truth.angles.v;
        assert!(
            (face_one_error - TEN_ARCSEC).abs() < 1e-12,
            "{face_one_error}"
        );
        assert!(two.face_one.dist_time_ms.abs() < f64::EPSILON);
        incl.read_tilt().unwrap();
    }
    assert!(ts.stats().repeats > 0, "{:?}", ts.stats());
}
