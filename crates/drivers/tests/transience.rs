//! Each driver says for itself whether a failure is worth retrying.

use std::time::Duration;

use tscal_core::link::StatusCode;
use tscal_drivers::error::{DriverError, Transient};
use tscal_drivers::geocom::{GeoComFailure, ReturnCode};
use tscal_drivers::inclinometer::InclinometerFailure;
use tscal_drivers::modbus::{FrameError, MasterError};
use tscal_drivers::sensor_link::SensorLinkFailure;
use tscal_drivers::table::TableFailure;
use tscal_drivers::transport::TransportError;

fn timed_out() -> TransportError {
    TransportError::TimedOut {
        waited: Duration::from_millis(5),
        partial: Vec::new(),
    }
}

#[test]
fn transport_failures() {
    assert!(timed_out().is_transient());
    assert!(
        TransportError::Overlong {
            limit: 8,
            head: Vec::new()
        }
        .is_transient()
    );
    assert!(!TransportError::Disconnected("EIO".into()).is_transient());
}

#[test]
fn geocom_failures() {
    for (code, transient) in [
        (1293, true),  // TMC_BUSY
        (1292, true),  // TMC_DIST_ERROR
        (13, true),    // GRC_SYSBUSY
        (3101, true),  // GRC_COM_SRVR_RX_CHECKSUM_ERROR
        (3108, true),  // GRC_COM_SRVR_IS_SLEEPING
        (27, false),   // GRC_NA
        (3081, false), // GRC_COM_PROC_UNAVAIL
        (8710, false), // AUT_NO_TARGET
    ] {
        let code = ReturnCode::from_code(code);
        assert_eq!(
            GeoComFailure::Instrument(code).is_transient(),
            transient,
            "{code}"
        );
    }
    assert!(GeoComFailure::Transport(timed_out()).is_transient());
    assert!(!GeoComFailure::MissingChecksum.is_transient());
}

#[test]
fn table_failures() {
    assert!(TableFailure::Rejected("AGAIN".into()).is_transient());
    assert!(!TableFailure::Rejected("BADDATA".into()).is_transient());
    assert!(!TableFailure::Fault("FS".into()).is_transient());
    let not_referenced = TableFailure::NotReferenced {
        device: 1,
        axis: 2,
        flag: "WR".into(),
    };
    assert!(!not_referenced.is_transient());
    assert!(TableFailure::Transport(timed_out()).is_transient());
}

#[test]
fn inclinometer_and_modbus_failures() {
    // 06 SLAVE DEVICE BUSY is "try again"; 02 ILLEGAL DATA ADDRESS is a wrong register map.
    assert!(FrameError::Exception(0x06).is_transient());
    assert!(!FrameError::Exception(0x02).is_transient());
    assert!(
        FrameError::Crc {
            received: 1,
            computed: 2
        }
        .is_transient()
    );
    assert!(MasterError::Frame(FrameError::Exception(0x05)).is_transient());
    assert!(InclinometerFailure::Modbus(FrameError::TooShort(3)).is_transient());
    assert!(!InclinometerFailure::NotFinite.is_transient());
}

#[test]
fn sensor_link_failures_and_the_error_wrapper() {
    assert!(!SensorLinkFailure::Refused(StatusCode::CalibrationBadCrc).is_transient());
    let e = DriverError {
        instrument: "sensor".into(),
        request: "ping".into(),
        reply: String::new(),
        kind: SensorLinkFailure::Transport(timed_out()),
    };
    assert!(e.is_transient());
}
