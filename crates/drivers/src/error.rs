//! The error shape every driver shares: what failed (`kind`), on which instrument, for which
//! request, and the raw reply the instrument sent (empty if none came).

use std::fmt;

/// A failed exchange with an instrument.
///
/// `kind` is the driver-specific reason (e.g. [`crate::geocom::GeoComFailure`]); the other
/// fields say where it happened so a log line or a stopped run can name the instrument, the
/// request and the last reply without further context. Binary protocols render request and
/// reply as hex, text protocols as escaped text.
#[derive(Debug)]
pub struct DriverError<K> {
    /// The instrument's configured name (e.g. `"TS15 on /dev/ttyUSB0"`).
    pub instrument: String,
    /// The request that was sent, printable.
    pub request: String,
    /// The raw reply received, printable; empty when nothing arrived.
    pub reply: String,
    /// Why the exchange failed.
    pub kind: K,
}

impl<K: fmt::Display> fmt::Display for DriverError<K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} (request `{}`",
            self.instrument, self.kind, self.request
        )?;
        if self.reply.is_empty() {
            write!(f, ", no reply)")
        } else {
            write!(f, ", reply `{}`)", self.reply)
        }
    }
}

impl<K: std::error::Error + 'static> std::error::Error for DriverError<K> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.kind)
    }
}
