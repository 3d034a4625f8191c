//! File formats shared by the simulator (`tscal-sim`), the acquisition and the calibration.
//!
//! - [`SensorDataset`] — one rotary-table run of the total-station attitude sensor: the sensor's
//!   nominal design, the instruments' stated accuracies, the default-pose reading and the three
//!   runs of \[G\] §4 (imaging sweep, inclinometer sweep, verification), with every position's
//!   commanded and read table angles, the station's reading, the spot and the inclinometer
//!   reading.
//! - [`SensorTruth`] — every true parameter behind a simulated dataset.
//! - [`frame`] — the grey-level spot frames (PGM / PNG, 8 or 12 bit) a dataset may reference.
//!
//! The JSON layout is documented field by field in `docs/dataset.md`. Files name their units in
//! their field names (`hz_deg`, `slope_distance_m`); the accessors here return radians and
//! metres in the core's types. [`load_sensor_dataset`] validates everything it can without the
//! calibration and reports what is wrong with the file, the position and the field.

#![warn(missing_docs)]

mod atomic;
pub mod calibration;
pub mod error;
pub mod frame;
#[doc(hidden)]
pub mod fuzzing;
mod intrinsics;
mod io;
pub mod ntheo;
pub mod rotation;
pub mod sensor;
pub mod truth;
mod validate;

pub use atomic::{Replace, write_atomic};
pub use error::{FieldProblem, FileError, Location, Section};
pub use intrinsics::IntrinsicsRecord;
pub use io::{
    VersionedFile, field_path, load_file, load_sensor_dataset, load_sensor_truth, parse_file,
    parse_sensor_dataset, parse_sensor_truth, save_file, to_pretty_json, write_sensor_dataset,
    write_sensor_truth,
};
pub use rotation::RotationRows;
pub use sensor::{
    ImageRef, InclinometerReading, Position, Runs, SENSOR_DATASET_FORMAT, SENSOR_DATASET_VERSION,
    SensorDataset, SensorDesign, Spot, StatedAccuracies, StationReading, TableAnglesDeg,
};
pub use truth::{
    PositionTruth, RunsTruth, SENSOR_TRUTH_FORMAT, SENSOR_TRUTH_VERSION, SensorTruth, SpotTruth,
    TiltTruth,
};
