//! Bounded retries with exponential backoff, and the sleep they wait with — a trait, so tests
//! can make the waiting instant and check the delays.

use std::fmt;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// How often and how patiently a driver repeats an exchange the instrument asked it to repeat.
///
/// Attempt `k` (0-based) of the retries waits `initial_delay · 2^k`, capped at `max_delay`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetryPolicy {
    /// Retries after the first attempt; 0 disables retrying.
    pub retries: u32,
    /// The wait before the first retry.
    #[serde(rename = "initial_delay_ms", with = "crate::duration_ms")]
    pub initial_delay: Duration,
    /// The longest wait between two attempts.
    #[serde(rename = "max_delay_ms", with = "crate::duration_ms")]
    pub max_delay: Duration,
}

impl Default for RetryPolicy {
    /// Five retries, 100 ms doubling to at most 1 s: about 2.5 s in all, longer than a
    /// station's EDM needs to come back from a busy or a lost-signal measurement.
    fn default() -> Self {
        Self {
            retries: 5,
            initial_delay: Duration::from_millis(100),
            max_delay: Duration::from_secs(1),
        }
    }
}

impl RetryPolicy {
    /// No retries at all.
    pub const NONE: Self = Self {
        retries: 0,
        initial_delay: Duration::ZERO,
        max_delay: Duration::ZERO,
    };

    /// The wait before retry number `retry` (0-based).
    pub fn delay(&self, retry: u32) -> Duration {
        let factor = 1u32.checked_shl(retry).unwrap_or(u32::MAX);
        self.initial_delay
            .checked_mul(factor)
            .unwrap_or(self.max_delay)
            .min(self.max_delay)
    }
}

/// Something that waits. Drivers wait through it between retries, so tests can substitute an
/// instant one that records the delays.
pub trait Sleep: Send + fmt::Debug {
    /// Waits `duration`.
    fn sleep(&mut self, duration: Duration);
}

/// Waits with `std::thread::sleep`.
#[derive(Debug, Clone, Copy, Default)]
pub struct ThreadSleep;

impl Sleep for ThreadSleep {
    fn sleep(&mut self, duration: Duration) {
        std::thread::sleep(duration);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_double_up_to_the_cap() {
        let policy = RetryPolicy {
            retries: 6,
            initial_delay: Duration::from_millis(100),
            max_delay: Duration::from_millis(500),
        };
        let delays: Vec<u128> = (0..6).map(|k| policy.delay(k).as_millis()).collect();
        assert_eq!(delays, [100, 200, 400, 500, 500, 500]);
        assert_eq!(policy.delay(40), Duration::from_millis(500));
        assert_eq!(RetryPolicy::NONE.delay(0), Duration::ZERO);
    }

    #[test]
    fn the_policy_is_configured_in_milliseconds() {
        let json = serde_json::to_string(&RetryPolicy::default()).unwrap();
        assert_eq!(
            json,
            r#"{"retries":5,"initial_delay_ms":100,"max_delay_ms":1000}"#
        );
        assert_eq!(
            serde_json::from_str::<RetryPolicy>(&json).unwrap(),
            RetryPolicy::default()
        );
    }
}
