//! The recording's channels: one per instrument, plus the position record the reader turns
//! into the dataset. Every message is JSON with a JSON schema (Foxglove decodes both, see
//! `shared/reference/instrument-protocols.md` §3.1); raw spot windows use Foxglove's
//! well-known `foxglove.RawImage` schema so the image panel shows them.
//!
//! | topic | schema | one message per position |
//! | --- | --- | --- |
//! | `/table` | `tscal.TableReading` | commanded and settled angles |
//! | `/station` | `tscal.StationReading` | Hz, V, distance: mean and standard deviation of the samples, re-locks |
//! | `/inclinometer` | `tscal.InclinometerReading` | η, μ: mean and standard deviation, out-of-range flag |
//! | `/sensor` | `tscal.SensorReading` | the sensor's centroid and its own inclinometer's η, μ (mean, standard deviation), sample counts |
//! | `/sensor/raw_window` | `foxglove.RawImage` | the pixels around the spot (`mono8`), when the sensor sends them |
//! | `/position` | `tscal.Position` | the dataset record of the position (`docs/dataset.md`), written last |
//! | `/log` | `foxglove.Log` | every retry, repeat, fault, time-out, homing and recovery ([`crate::log`]), written before each position's record |

use serde::{Deserialize, Serialize};
use tscal_core::link::RawWindow;

use super::recording::FoxgloveTime;

/// The `/sensor/raw_window` message (`foxglove.RawImage`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RawImageMessage {
    /// When the window was read.
    pub timestamp: FoxgloveTime,
    /// `sensor window at u <col> v <row>`: the window's first pixel on the sensor.
    pub frame_id: String,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Always `mono8`.
    pub encoding: String,
    /// Bytes per row (the width).
    pub step: u32,
    /// The pixels, row-major, base64.
    pub data: String,
}

impl RawImageMessage {
    /// The message of a window the sensor sent.
    pub fn of(window: &RawWindow, timestamp: FoxgloveTime) -> Self {
        Self::mono8(
            (window.origin_u(), window.origin_v()),
            u32::from(window.width()),
            u32::from(window.height()),
            window.pixels(),
            timestamp,
        )
    }

    /// The message of a `width` × `height` 8-bit window whose first pixel is at `origin_px`
    /// (column, row) of the sensor.
    pub fn mono8(
        origin_px: (impl std::fmt::Display, impl std::fmt::Display),
        width: u32,
        height: u32,
        pixels: &[u8],
        timestamp: FoxgloveTime,
    ) -> Self {
        use base64::Engine;
        Self {
            timestamp,
            frame_id: format!("sensor window at u {} v {}", origin_px.0, origin_px.1),
            width,
            height,
            encoding: "mono8".into(),
            step: width,
            data: base64::engine::general_purpose::STANDARD.encode(pixels),
        }
    }

    /// The window's first pixel on the sensor (column, row), from `frame_id`.
    pub fn origin_px(&self) -> Option<(u32, u32)> {
        let (u, v) = self
            .frame_id
            .strip_prefix("sensor window at u ")?
            .split_once(" v ")?;
        Some((u.parse().ok()?, v.parse().ok()?))
    }
}

/// A channel of the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    /// The rotary table.
    Table,
    /// The total station.
    Station,
    /// The inclinometer.
    Inclinometer,
    /// The attitude sensor's observations.
    Sensor,
    /// The attitude sensor's raw spot windows.
    RawWindow,
    /// The complete record of a position; its presence marks the position as done.
    Position,
    /// The run's log.
    Log,
}

impl Topic {
    /// Every topic, in the order their channels are created.
    pub const ALL: [Topic; 7] = [
        Topic::Table,
        Topic::Station,
        Topic::Inclinometer,
        Topic::Sensor,
        Topic::RawWindow,
        Topic::Position,
        Topic::Log,
    ];

    /// The MCAP topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Table => "/table",
            Topic::Station => "/station",
            Topic::Inclinometer => "/inclinometer",
            Topic::Sensor => "/sensor",
            Topic::RawWindow => "/sensor/raw_window",
            Topic::Position => "/position",
            Topic::Log => "/log",
        }
    }

    /// The topic of an MCAP topic name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The schema's name.
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::Table => "tscal.TableReading",
            Topic::Station => "tscal.StationReading",
            Topic::Inclinometer => "tscal.InclinometerReading",
            Topic::Sensor => "tscal.SensorReading",
            Topic::RawWindow => "foxglove.RawImage",
            Topic::Position => "tscal.Position",
            Topic::Log => "foxglove.Log",
        }
    }

    /// The JSON schema of the topic's messages.
    pub fn schema(self) -> String {
        let properties = match self {
            Topic::Table => vec![("commanded", ANGLES), ("read", ANGLES)],
            Topic::Station => vec![
                ("samples", INTEGER),
                ("relocks", INTEGER),
                (
                    "faces",
                    r#"{"type":"string","enum":["face_one","two_faces"]}"#,
                ),
                ("hz_deg", NUMBER),
                ("v_deg", NUMBER),
                ("slope_distance_m", NUMBER),
                ("hz_std_arcsec", NUMBER),
                ("v_std_arcsec", NUMBER),
                ("slope_distance_std_mm", NUMBER),
                ("hz_std_of_mean_arcsec", NUMBER),
                ("v_std_of_mean_arcsec", NUMBER),
                ("slope_distance_std_of_mean_mm", NUMBER),
                ("two_faces", FACE_PAIRS),
            ],
            Topic::Inclinometer => vec![
                ("samples", INTEGER),
                ("eta_deg", NUMBER),
                ("mu_deg", NUMBER),
                ("eta_std_deg", NUMBER),
                ("mu_std_deg", NUMBER),
                ("eta_std_of_mean_deg", NUMBER),
                ("mu_std_of_mean_deg", NUMBER),
                ("out_of_range", BOOLEAN),
            ],
            Topic::Sensor => vec![
                ("samples", INTEGER),
                ("spot_samples", INTEGER),
                ("u_px", NULLABLE_NUMBER),
                ("v_px", NULLABLE_NUMBER),
                ("u_std_px", NULLABLE_NUMBER),
                ("v_std_px", NULLABLE_NUMBER),
                ("u_std_of_mean_px", NULLABLE_NUMBER),
                ("v_std_of_mean_px", NULLABLE_NUMBER),
                ("tilt_samples", INTEGER),
                ("eta_deg", NULLABLE_NUMBER),
                ("mu_deg", NULLABLE_NUMBER),
                ("eta_std_deg", NULLABLE_NUMBER),
                ("mu_std_deg", NULLABLE_NUMBER),
            ],
            Topic::RawWindow => {
                return format!(
                    r#"{{"title":"foxglove.RawImage","type":"object","properties":{{"timestamp":{TIME},"frame_id":{STRING},"width":{INTEGER},"height":{INTEGER},"encoding":{STRING},"step":{INTEGER},"data":{{"type":"string","contentEncoding":"base64"}}}}}}"#
                );
            }
            Topic::Log => {
                return format!(
                    r#"{{"title":"foxglove.Log","type":"object","properties":{{"timestamp":{TIME},"level":{{"type":"integer","description":"1 debug, 2 info, 3 warning, 4 error, 5 fatal"}},"message":{STRING},"name":{STRING},"file":{STRING},"line":{INTEGER}}}}}"#
                );
            }
            Topic::Position => vec![(
                "position",
                r#"{"type":"object","description":"a dataset position, docs/dataset.md"}"#,
            )],
        };
        let mut fields = vec![
            format!(r#""timestamp":{TIME}"#),
            format!(r#""run":{STRING}"#),
            format!(r#""id":{INTEGER}"#),
        ];
        fields.extend(
            properties
                .iter()
                .map(|(name, ty)| format!(r#""{name}":{ty}"#)),
        );
        format!(
            r#"{{"title":"{}","type":"object","properties":{{{}}}}}"#,
            self.schema_name(),
            fields.join(",")
        )
    }
}

const NUMBER: &str = r#"{"type":"number"}"#;
const NULLABLE_NUMBER: &str = r#"{"type":["number","null"]}"#;
const INTEGER: &str = r#"{"type":"integer"}"#;
const BOOLEAN: &str = r#"{"type":"boolean"}"#;
const STRING: &str = r#"{"type":"string"}"#;
const TIME: &str =
    r#"{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}}"#;
/// Each sample's raw face I and face II readings and their half differences (two-face
/// measurement only; `null` in face I).
const FACE_PAIRS: &str = r#"{"type":["array","null"],"items":{"type":"object","properties":{"face_one":{"type":"object","properties":{"hz_deg":{"type":"number"},"v_deg":{"type":"number"}}},"face_two":{"type":"object","properties":{"hz_deg":{"type":"number"},"v_deg":{"type":"number"}}},"hz_half_difference_arcsec":{"type":"number"},"index_error_arcsec":{"type":"number"}}}}"#;
const ANGLES: &str = r#"{"type":"object","properties":{"alpha_deg":{"type":"number"},"beta_deg":{"type":"number"},"gamma_deg":{"type":"number"}}}"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_a_json_object_schema_named_as_its_topic_says() {
        for topic in Topic::ALL {
            let schema: serde_json::Value = serde_json::from_str(&topic.schema()).unwrap();
            assert_eq!(schema["type"], "object", "{topic:?}");
            assert_eq!(schema["title"], topic.schema_name(), "{topic:?}");
            assert!(schema["properties"]["timestamp"].is_object(), "{topic:?}");
            assert_eq!(Topic::from_name(topic.name()), Some(topic));
        }
    }
}
