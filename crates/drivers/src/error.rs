//! The error shape every driver shares: what failed (`kind`), on which instrument, for which
//! request, and the raw reply the instrument sent (empty if none came); and whether trying
//! again can help ([`Transient`]), which each driver decides for its own failures so that a
//! caller's retry policy never has to guess from the outside.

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

/// Whether a failure may go away by itself, so that sending the same request again can
/// succeed.
///
/// Transient: a reply lost, late or corrupted on the line, an instrument that is momentarily
/// busy. Not transient: a closed port, a refused command, a configuration that does not fit the
/// instrument, a fault that needs a person. Every driver failure type documents its answer per
/// variant.
pub trait Transient {
    /// True when retrying the same exchange can succeed.
    fn is_transient(&self) -> bool;
}

impl<K: Transient> DriverError<K> {
    /// True when retrying the same exchange can succeed (see [`Transient`]).
    pub fn is_transient(&self) -> bool {
        self.kind.is_transient()
    }
}

impl<K: Transient + fmt::Display> DriverError<K> {
    /// Emits the failure as a `tracing` event — a warning when it is transient (a time-out, a
    /// corrupted frame: the caller may retry), an error otherwise — and returns it. Drivers
    /// whose failures have no more specific event call it where the failure leaves them.
    pub(crate) fn logged(self) -> Self {
        if self.is_transient() {
            tracing::warn!(
                instrument = %self.instrument,
                request = %self.request,
                reply = %self.reply,
                "{}", self.kind,
            );
        } else {
            tracing::error!(
                instrument = %self.instrument,
                request = %self.request,
                reply = %self.reply,
                "{}", self.kind,
            );
        }
        self
    }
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
