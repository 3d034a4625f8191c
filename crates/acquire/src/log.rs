//! The run's log in the recording: the `tracing` events of the drivers and the sequencer
//! (every retry, repeat code, fault, time-out, homing and recovery), captured by a
//! [`RecordingLayer`] and written by the sequencer to the `/log` channel as `foxglove.Log`
//! messages, which Foxglove's Log panel lists beside the instruments' channels.
//!
//! The host installs the layer beside its stderr formatter:
//!
//! ```
//! use tracing_subscriber::layer::SubscriberExt;
//! let queue = tscal_acquire::log::LogQueue::default();
//! let subscriber = tracing_subscriber::registry().with(queue.layer(tracing::Level::INFO));
//! tracing::subscriber::with_default(subscriber, || tracing::warn!(attempt = 2, "retrying"));
//! let entries = queue.drain();
//! assert_eq!(entries[0].message, "retrying attempt=2");
//! ```

use std::fmt::Write as _;
use std::sync::{Arc, Mutex, PoisonError};

use serde::Serialize;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

use super::recording::{FoxgloveTime, now_ns};

/// Entries kept while nothing drains the queue; the oldest are dropped beyond it.
const QUEUE_LIMIT: usize = 10_000;

/// One captured event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEntry {
    /// When it happened, ns since the Unix epoch.
    pub time_ns: u64,
    /// Its level.
    pub level: Level,
    /// The module that emitted it (`tscal_drivers::geocom::client`).
    pub target: String,
    /// The message, followed by the event's fields as `name=value`.
    pub message: String,
    /// The source file, when known.
    pub file: Option<String>,
    /// The source line, when known.
    pub line: Option<u32>,
}

/// Where a [`RecordingLayer`] puts its entries until the sequencer writes them, and how many
/// warnings and errors it saw. Cloning shares the queue; a default queue that no layer holds
/// stays empty.
#[derive(Debug, Clone, Default)]
pub struct LogQueue(Arc<Mutex<Queue>>);

#[derive(Debug, Default)]
struct Queue {
    entries: Vec<LogEntry>,
    warnings: usize,
}

impl LogQueue {
    /// A layer that captures events at `level` and more severe into this queue.
    pub fn layer(&self, level: Level) -> RecordingLayer {
        RecordingLayer {
            queue: self.clone(),
            level,
        }
    }

    /// Takes every entry captured so far.
    pub fn drain(&self) -> Vec<LogEntry> {
        std::mem::take(&mut self.lock().entries)
    }

    /// How many warnings and errors were captured since the queue was made.
    pub fn warnings(&self) -> usize {
        self.lock().warnings
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Queue> {
        // A panic while pushing leaves a consistent vector.
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn push(&self, entry: LogEntry) {
        let mut queue = self.lock();
        if entry.level <= Level::WARN {
            queue.warnings += 1;
        }
        if queue.entries.len() >= QUEUE_LIMIT {
            queue.entries.remove(0);
        }
        queue.entries.push(entry);
    }
}

/// A `tracing_subscriber` layer that captures events into a [`LogQueue`].
#[derive(Debug, Clone)]
pub struct RecordingLayer {
    queue: LogQueue,
    level: Level,
}

impl<S: Subscriber> Layer<S> for RecordingLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let metadata = event.metadata();
        // tracing orders levels by verbosity: TRACE is the greatest.
        if *metadata.level() > self.level {
            return;
        }
        let mut text = Text::default();
        event.record(&mut text);
        self.queue.push(LogEntry {
            time_ns: now_ns(),
            level: *metadata.level(),
            target: metadata.target().to_owned(),
            message: text.finish(),
            file: metadata.file().map(str::to_owned),
            line: metadata.line(),
        });
    }
}

/// The message and the fields of an event, as text.
#[derive(Debug, Default)]
struct Text {
    message: String,
    fields: String,
}

impl Text {
    fn finish(self) -> String {
        match (self.message.is_empty(), self.fields.is_empty()) {
            (_, true) => self.message,
            (true, false) => self.fields,
            (false, false) => format!("{} {}", self.message, self.fields),
        }
    }
}

impl Visit for Text {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message.push_str(value);
        } else {
            self.record_debug(field, &format_args!("{value}"));
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            // Writing to a String cannot fail.
            let _ = write!(self.message, "{value:?}");
        } else {
            if !self.fields.is_empty() {
                self.fields.push(' ');
            }
            let _ = write!(self.fields, "{}={value:?}", field.name());
        }
    }
}

/// A `/log` message (`foxglove.Log`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LogMessage {
    /// When the event happened.
    pub timestamp: FoxgloveTime,
    /// `foxglove.LogLevel`: 1 debug, 2 info, 3 warning, 4 error (5 fatal is not used).
    pub level: u8,
    /// The message and its fields.
    pub message: String,
    /// The module that emitted it.
    pub name: String,
    /// The source file (empty when unknown).
    pub file: String,
    /// The source line (0 when unknown).
    pub line: u32,
}

impl LogMessage {
    /// The message of `entry`.
    pub fn of(entry: &LogEntry) -> Self {
        let level = match entry.level {
            Level::TRACE | Level::DEBUG => 1,
            Level::INFO => 2,
            Level::WARN => 3,
            Level::ERROR => 4,
        };
        Self {
            timestamp: FoxgloveTime::from_ns(entry.time_ns),
            level,
            message: entry.message.clone(),
            name: entry.target.clone(),
            file: entry.file.clone().unwrap_or_default(),
            line: entry.line.unwrap_or(0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    #[test]
    fn events_at_or_above_the_level_are_captured_with_their_fields() {
        let queue = LogQueue::default();
        let subscriber = tracing_subscriber::registry().with(queue.layer(Level::INFO));
        tracing::subscriber::with_default(subscriber, || {
            tracing::debug!("not captured");
            tracing::warn!(instrument = "TS15", code = 1293, "repeating");
            tracing::error!(reason = %"closed", "gave up");
        });
        let entries = queue.drain();
        assert_eq!(entries.len(), 2, "{entries:?}");
        assert_eq!(entries[0].message, "repeating instrument=TS15 code=1293");
        assert_eq!(entries[0].level, Level::WARN);
        assert_eq!(entries[1].message, "gave up reason=closed");
        let message = LogMessage::of(&entries[1]);
        assert_eq!((message.level, message.line > 0), (4, true));
        assert!(message.name.contains("log"), "{}", message.name);
        assert!(queue.drain().is_empty());
        assert_eq!(queue.warnings(), 2);
    }
}
