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
}

impl Topic {
    /// Every topic, in the order their channels are created.
    pub const ALL: [Topic; 6] = [
        Topic::Table,
        Topic::Station,
        Topic::Inclinometer,
        Topic::Sensor,
        Topic::RawWindow,
        Topic::Position,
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
        }
    }

    /// The JSON schema of the topic's messages.
    pub fn schema(self) -> String {
        let properties = match self {
            Topic::Table => vec![("commanded", ANGLES), ("read", ANGLES)],
            Topic::Station => vec![
                ("samples", INTEGER),
                ("relocks", INTEGER),
                ("hz_deg", NUMBER),
                ("v_deg", NUMBER),
                ("slope_distance_m", NUMBER),
                ("hz_std_arcsec", NUMBER),
                ("v_std_arcsec", NUMBER),
                ("slope_distance_std_mm", NUMBER),
            ],
            Topic::Inclinometer => vec![
                ("samples", INTEGER),
                ("eta_deg", NUMBER),
                ("mu_deg", NUMBER),
                ("eta_std_deg", NUMBER),
                ("mu_std_deg", NUMBER),
                ("out_of_range", BOOLEAN),
            ],
            Topic::Sensor => vec![
                ("samples", INTEGER),
                ("spot_samples", INTEGER),
                ("u_px", NULLABLE_NUMBER),
                ("v_px", NULLABLE_NUMBER),
                ("u_std_px", NULLABLE_NUMBER),
                ("v_std_px", NULLABLE_NUMBER),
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
