//! Serde for [`Duration`] fields of configuration files as whole milliseconds, so files name
//! their unit (`"timeout_ms": 15000`) instead of serde's `{secs, nanos}` object.
//!
//! Use as `#[serde(rename = "timeout_ms", with = "crate::duration_ms")]`.

use std::time::Duration;

use serde::{Deserialize, Deserializer, Serializer};

/// Writes the duration as integer milliseconds (sub-millisecond parts are dropped).
pub fn serialize<S: Serializer>(duration: &Duration, serializer: S) -> Result<S::Ok, S::Error> {
    serializer.serialize_u64(u64::try_from(duration.as_millis()).unwrap_or(u64::MAX))
}

/// Reads integer milliseconds.
pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Duration, D::Error> {
    u64::deserialize(deserializer).map(Duration::from_millis)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Settings {
        #[serde(rename = "timeout_ms", with = "super")]
        timeout: Duration,
    }

    #[test]
    fn durations_are_written_in_milliseconds() {
        let settings = Settings {
            timeout: Duration::from_millis(1500),
        };
        let json = serde_json::to_string(&settings).unwrap();
        assert_eq!(json, r#"{"timeout_ms":1500}"#);
        assert_eq!(serde_json::from_str::<Settings>(&json).unwrap(), settings);
        assert!(serde_json::from_str::<Settings>(r#"{"timeout_ms":-1}"#).is_err());
    }
}
